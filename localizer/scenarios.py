"""Simulation scenarios: tag trajectories, clutter, multipath, receiver impairments (SI units).

A :class:`Scenario` is a frozen description of what a radar sees: tags (each with its modulation
frequency, modulated RCS, oscillator offset and trajectory), clutter reflectors, reflecting
planes (multipath), receiver impairments and the radar profile. :data:`SCENARIOS` maps a name to
a factory ``factory(seed, duration_s=None, **options) -> Scenario``; the seed fixes every random
choice of the scenario (a drone's flight path, clutter placement), while the seed given to
:func:`localizer.simulate.simulate_chirps` fixes noise, oscillator start phases and channel errors.

Trajectories are small frozen dataclasses with ``state(t_s) -> (pos_m (n, 3), vel_mps (n, 3))``,
evaluated in closed form (no integration), in the radar frame: x right, y boresight, z up.

References
----------
DragonFly paper, section 5 (drone at ~7 m; tags at 100-600 kHz; co-polarized TinyRad baseline
tag at 300 Hz OOK), section 7.2 (vehicle drive-by up to 10 m/s; ramp up to 4 m/s^2), section 7.4
(four tags at ~4 m), Table 2 (RCS 0.01 m^2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from firmware_config.errors import FirmwareConfigError
from firmware_config.radar import RadarProfile, get_profile

from .errors import LocalizerError
from .frontend import FrontEnd

from .trajectories import Vec3  # noqa: F401
from .trajectories import (Trajectory, _t, spherical_to_cartesian, Static, ConstantVelocity, ConstantAcceleration, SumOfSines, Vibrating, TiltAttitude, Offset)  # noqa: F401  (re-exported)


@dataclass(frozen=True)
class Tag:
    """One backscatter tag.

    Parameters
    ----------
    id : Any
        Tag id (as in the frequency plan).
    f_mod_hz : float
        Nominal square-wave modulation frequency (Hz).
    trajectory : Trajectory
        Position and velocity vs time.
    rcs_m2 : float
        Modulated RCS of one fundamental sideband (m^2): the RCS whose radar-equation power is
        that of the tone at f_mod + f_b (the same again at f_mod - f_b; tagdesign.link's
        convention, ``predicted_rcs_m2``); Table 2: 0.01 m^2.
    osc_offset_hz : float
        Oscillator frequency error: the tag really switches at f_mod_hz + osc_offset_hz (Hz).
    osc_drift_hz_per_s : float
        Linear drift of the oscillator frequency (Hz/s, e.g. warming up): f(t) = f_mod_hz +
        osc_offset_hz + drift t; the phase is its exact integral.
    duty : float
        Fraction of each modulation period in the first state (0 < duty < 1; 0.5 = square wave).
    dc_fraction : float
        Unmodulated field relative to the square-wave amplitude: 0 for a two-state switch
        balanced about zero (DragonFly), 1 for on-off keying (field 0 or 2x).
    phase0_rad : float or None
        Modulation phase at t = 0 (rad); None draws one from the simulation seed.
    snr_db : float, callable or None
        Explicit per-chirp SNR of this tag (dB), overriding the radar equation, or a function
        ``snr_db(t_s) -> dB`` of the chirp's mid time for a per-chirp profile; see
        :func:`localizer.simulate.expected_snr_db` for the definition.
    co_polarized : bool
        True if the tag returns the radar's transmitted polarization (then a cross-polarized
        radar rejects it by the profile's cross_pol_rejection_db); DragonFly tags are cross-polarizing.
    attitude : callable or None
        ``attitude(t_s) -> (roll_rad, pitch_rad)`` arrays: the tag's roll about the line of sight and
        its pitch (boresight tilted off the radar), e.g. :class:`TiltAttitude` of a multirotor. A
        cross-polarizing tag's returned field goes as cos 2ψ with the roll ψ (null at 45°,
        ``tagdesign.link.roll_factor``); a co-polarized one does not depend on roll.
    tilt_rcs_factor : callable or None
        ``f(off_axis_rad) -> RCS factor`` of the tag's pattern (e.g. from ``tagdesign.link.predicted_rcs_m2``
        relative to boresight) applied to the pitch; None: the pitch does not change the RCS.
    """

    id: Any
    f_mod_hz: float
    trajectory: Any
    rcs_m2: float = 0.01
    osc_offset_hz: float = 0.0
    duty: float = 0.5
    dc_fraction: float = 0.0
    phase0_rad: float | None = None
    snr_db: float | Callable[[float], float] | None = None
    co_polarized: bool = False
    osc_drift_hz_per_s: float = 0.0
    attitude: Any = None
    tilt_rcs_factor: Callable[[float], float] | None = None

    def attitude_field_factor(self, t_s: float) -> float:
        """The returned field's factor from the tag's attitude at ``t_s`` (1 without one), signed."""
        if self.attitude is None:
            return 1.0
        roll, pitch = (float(np.ravel(v)[0]) for v in self.attitude(np.array([t_s])))
        f = 1.0 if self.co_polarized else math.cos(2.0 * roll)
        if self.tilt_rcs_factor is not None:
            f *= math.sqrt(max(float(self.tilt_rcs_factor(abs(pitch))), 0.0))
        return f


@dataclass(frozen=True)
class Reflector:
    """A clutter point reflector (static or moving) of RCS ``rcs_m2`` (m^2), unmodulated.

    ``co_polarized=True`` (ordinary objects) means a cross-polarized radar suppresses it by the
    profile's cross_pol_rejection_db.
    """

    trajectory: Any
    rcs_m2: float
    co_polarized: bool = True


@dataclass(frozen=True)
class Plane:
    """A flat reflector (floor or wall) making image-method multipath copies of every tag.

    Parameters
    ----------
    point_m : (x, y, z)
        Any point of the plane (m).
    normal : (x, y, z)
        Plane normal (any length).
    reflection_coefficient : complex
        Field reflection coefficient Γ of one bounce (e.g. -0.5 for a floor at grazing incidence).
    cross_path_gain : float
        Relative amplitude of the two mixed paths (out direct, back bounced and vice versa):
        1 for a tag that scatters equally in every direction, 0 for a perfect retroreflector,
        which only returns energy along the incoming path.
    """

    point_m: Vec3
    normal: Vec3
    reflection_coefficient: complex = -0.5
    cross_path_gain: float = 1.0

    def mirror(self, pts: np.ndarray) -> np.ndarray:
        """Mirror images of points ``pts`` (..., 3) in the plane (m)."""
        n = np.asarray(self.normal, float)
        n = n / np.linalg.norm(n)
        d = np.einsum("...j,j->...", np.asarray(pts, float) - np.asarray(self.point_m, float), n)
        return pts - 2.0 * d[..., None] * n


@dataclass(frozen=True)
class Impairments:
    """Receiver impairments and ADC settings.

    Parameters
    ----------
    noise : bool
        Add thermal receiver noise kT0 * NF * bandwidth.
    temperature_k : float
        Noise reference temperature T0 (K).
    if_gain_db : float
        Power gain from the antenna port to the ADC input (dB) (sets the ADC's use of its range).
    load_ohm : float
        Impedance on which powers are converted to volts (Ohm).
    adc_quantize : bool
        Quantize to the profile's adc_bits over ±adc_full_scale_v (int16 codes); False keeps float volts.
    adc_full_scale_v : float
        ADC full scale (peak, V).
    rx_gain_error_db_rms, rx_phase_error_deg_rms : float
        RMS gain (dB) and phase (deg) errors of the Rx channels (the capture's true calibration).
    tx_gain_error_db_rms, tx_phase_error_deg_rms : float
        Same for the Tx channels.
    calibration_error_deg_rms : float
        RMS phase error of the calibration *stored in the capture* relative to the true one (deg):
        the residual error left after calibrating with it (0: the file holds the truth).
    if_filter : {"bandlimit", "butterworth"}
        Anti-alias model: "bandlimit" keeps only spectral components below the Nyquist frequency
        (an ideal brick-wall filter, flat, zero phase); "butterworth" applies an analog
        Butterworth low-pass (magnitude and phase) to every component and to the noise, and lets
        what it passes above Nyquist alias.
    if_filter_order : int
        Butterworth order.
    if_filter_cutoff_hz : float or None
        Butterworth -3 dB frequency (Hz); None = 0.9 * f_S/2.
    max_harmonics : int
        Most square-wave harmonics synthesized as tones per tag; a tag needing more (slow-time
        modulation such as 300 Hz OOK) is sampled as an exact square wave in time instead.
    frontend : FrontEnd
        Front-end impairments that make strong returns leak (IF high-pass and TDM switch-on
        transient, Tx-to-Rx coupling, phase noise, chirp nonlinearity, compression):
        :mod:`localizer.frontend`; all off by default.
    """

    noise: bool = True
    temperature_k: float = 290.0
    if_gain_db: float = 60.0
    load_ohm: float = 50.0
    adc_quantize: bool = True
    adc_full_scale_v: float = 1.0
    rx_gain_error_db_rms: float = 0.0
    rx_phase_error_deg_rms: float = 0.0
    tx_gain_error_db_rms: float = 0.0
    tx_phase_error_deg_rms: float = 0.0
    calibration_error_deg_rms: float = 0.0
    if_filter: str = "bandlimit"
    if_filter_order: int = 4
    if_filter_cutoff_hz: float | None = None
    max_harmonics: int = 128
    frontend: FrontEnd = field(default_factory=FrontEnd)


@dataclass(frozen=True)
class Scenario:
    """Everything the simulator needs (SI units).

    Parameters
    ----------
    name : str
        Scenario name.
    profile : RadarProfile
        The radar.
    tags : tuple of Tag
    clutter : tuple of Reflector
    multipath : tuple of Plane
    impairments : Impairments
    snr_db : float, callable or None
        Per-chirp SNR override for every tag without its own (dB, or ``f(t_s) -> dB``); None uses
        the radar equation.
    duration_s : float
        Default capture duration (s).
    description : str
    """

    name: str
    profile: RadarProfile
    tags: tuple[Tag, ...]
    clutter: tuple[Reflector, ...] = ()
    multipath: tuple[Plane, ...] = ()
    impairments: Impairments = field(default_factory=Impairments)
    snr_db: float | Callable[[float], float] | None = None
    duration_s: float = 1.0
    description: str = ""

    def plan(self) -> dict:
        """The frequency plan of the scenario's tags (nominal frequencies), in the plan format."""
        return {"format": "tagdesign-frequency-plan", "version": 1,
                "tags": [{"id": t.id, "f_mod_hz": float(t.f_mod_hz)} for t in self.tags]}

    def with_changes(self, **changes: Any) -> "Scenario":
        """A copy with some fields replaced."""
        return replace(self, **changes)


# --- scenario factories -------------------------------------------------------------------------

def _profile(radar: str | RadarProfile | None, default: str) -> RadarProfile:
    if isinstance(radar, RadarProfile):
        return radar
    try:
        return get_profile(radar or default)
    except FirmwareConfigError as exc:
        raise LocalizerError(str(exc)) from None


def _room_clutter(rng: np.random.Generator, n: int = 12, floor_z_m: float = -1.5, range_m: tuple = (1.5, 12.0),
                  log_rcs: tuple = (-1.0, 1.0)) -> tuple[Reflector, ...]:
    """Static clutter of a room: ``n`` reflectors of 10^log_rcs m^2 (default 0.1-10) at ``range_m``, ±60° azimuth."""
    out = []
    for _ in range(n):
        r = rng.uniform(*range_m)
        az = rng.uniform(-60, 60)
        z = rng.uniform(floor_z_m, 1.5)
        el = math.degrees(math.asin(max(-1.0, min(1.0, z / r))))
        out.append(Reflector(Static(spherical_to_cartesian(r, az, el)), rcs_m2=float(10 ** rng.uniform(*log_rcs))))
    return tuple(out)


def _floor(z_m: float = -1.5, gamma: complex = -0.5, cross_path_gain: float = 1.0) -> Plane:
    return Plane(point_m=(0.0, 0.0, z_m), normal=(0.0, 0.0, 1.0), reflection_coefficient=gamma,
                 cross_path_gain=cross_path_gain)


def _common(profile: RadarProfile, snr_db: float | None, duration_s: float | None, default_s: float) -> tuple:
    if duration_s is not None and not (duration_s > 0):
        raise LocalizerError(f"duration_s = {duration_s!r}; allowed: > 0 s")
    return profile, snr_db, float(duration_s if duration_s is not None else default_s)


def static_scenario(seed: int, duration_s: float | None = None, *, positions_m: tuple[Vec3, ...] | None = None,
                    f_mod_hz: tuple[float, ...] | None = None, radar: str | RadarProfile | None = None,
                    snr_db: float | None = None, clutter: bool = True, rcs_m2: float = 0.01) -> Scenario:
    """Static tags at given positions (default one tag at 7 m, 10° azimuth, 5° elevation) in a room.

    Parameters
    ----------
    seed : int
        Fixes the clutter placement.
    duration_s : float, optional
        Default 0.5 s.
    positions_m : tuple of (x, y, z), optional
        Tag positions (m).
    f_mod_hz : tuple of float, optional
        Their modulation frequencies (Hz); default 250 kHz, 325 kHz, ...
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 0.5)
    pos = positions_m or (spherical_to_cartesian(7.0, 10.0, 5.0),)
    fm = f_mod_hz or tuple(250e3 + 75e3 * i for i in range(len(pos)))
    if len(fm) != len(pos):
        raise LocalizerError(f"static scenario: {len(pos)} positions but {len(fm)} modulation frequencies")
    tags = tuple(Tag(id=i, f_mod_hz=float(f), trajectory=Static(tuple(map(float, p))), rcs_m2=rcs_m2)
                 for i, (p, f) in enumerate(zip(pos, fm)))
    return Scenario("static", prof, tags, clutter=_room_clutter(rng) if clutter else (), snr_db=snr, duration_s=dur,
                    description="static tags in a cluttered room")


def bench_scenario(seed: int, duration_s: float | None = None, *, distance_m: float = 3.0, azimuth_deg: float = 0.0,
                   elevation_deg: float = 0.0, f_mod_hz: float = 250e3, rcs_m2: float = 0.01,
                   radar: str | RadarProfile | None = None, snr_db: float | None = None,
                   clutter: bool = False, impairments: Impairments | None = None) -> Scenario:
    """One static tag on a bench at a distance, azimuth and elevation with a chosen f_mod and RCS.

    Parameters
    ----------
    distance_m, azimuth_deg, elevation_deg : float
        Tag position (m, deg, deg).
    f_mod_hz : float
        Modulation frequency (Hz).
    rcs_m2 : float
        Modulated RCS (m^2).
    clutter : bool
        Add room clutter (seeded).
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 0.2)
    tag = Tag(id=0, f_mod_hz=float(f_mod_hz), rcs_m2=float(rcs_m2),
              trajectory=Static(spherical_to_cartesian(distance_m, azimuth_deg, elevation_deg)))
    return Scenario("bench", prof, (tag,), clutter=_room_clutter(rng) if clutter else (), snr_db=snr,
                    impairments=impairments or Impairments(), duration_s=dur,
                    description=f"bench: one static tag at {distance_m} m, az {azimuth_deg}°, el {elevation_deg}°")


def constant_velocity_scenario(seed: int, duration_s: float | None = None, *, start_m: Vec3 = (-1.0, 5.0, 0.2),
                               velocity_mps: Vec3 = (0.5, 1.0, 0.1), f_mod_hz: float = 250e3,
                               radar: str | RadarProfile | None = None, snr_db: float | None = None) -> Scenario:
    """One tag at constant velocity (default 1.1 m/s, mostly radial, from 5 m) in a room."""
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 2.0)
    tag = Tag(id=0, f_mod_hz=f_mod_hz, trajectory=ConstantVelocity(start_m, velocity_mps))
    return Scenario("constant-velocity", prof, (tag,), clutter=_room_clutter(rng), snr_db=snr, duration_s=dur,
                    description="one tag at constant velocity")


def constant_acceleration_scenario(seed: int, duration_s: float | None = None, *, accel_mps2: float = 4.0,
                                   start_m: Vec3 = (0.5, 8.0, 0.5), direction: Vec3 = (0.1, -0.98, -0.15),
                                   v0_mps: float = 0.0, f_mod_hz: float = 250e3,
                                   radar: str | RadarProfile | None = None, snr_db: float | None = None) -> Scenario:
    """A tag sliding down a ramp at constant acceleration (paper section 7.2, up to 4 m/s^2 and beyond).

    Parameters
    ----------
    accel_mps2 : float
        Acceleration magnitude along ``direction`` (m/s^2); eq. 11 limits the paper's radar to
        c / (16 f0 T_C^2) ≈ 16.9 m/s^2.
    start_m, direction : (x, y, z)
        Start position (m) and direction of travel (default towards the radar, down the ramp).
    v0_mps : float
        Initial speed along ``direction`` (m/s).
    duration_s : float, optional
        Default: the time to travel 4 m (at least 0.5 s).
    """
    rng = np.random.default_rng(seed)
    u = np.asarray(direction, float)
    u = u / np.linalg.norm(u)
    default = max(0.5, (-v0_mps + math.sqrt(v0_mps ** 2 + 8.0 * max(accel_mps2, 1e-9))) / max(accel_mps2, 1e-9))
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, default)
    traj = ConstantAcceleration(start_m, tuple(v0_mps * u), tuple(accel_mps2 * u))
    tag = Tag(id=0, f_mod_hz=f_mod_hz, trajectory=traj)
    return Scenario("constant-acceleration", prof, (tag,), clutter=_room_clutter(rng), snr_db=snr, duration_s=dur,
                    description=f"ramp: constant acceleration {accel_mps2} m/s^2")


def random_flight(rng: np.random.Generator, center_m: Vec3 = (0.0, 7.0, 0.0), max_speed_mps: float = 3.0,
                  max_accel_mps2: float = 5.0, max_excursion_m: Vec3 = (2.0, 1.5, 1.0), duration_s: float = 34.0,
                  n_components: int = 4) -> SumOfSines:
    """A seeded smooth random 3D flight (sum of sines) scaled so speed and acceleration peak near limits.

    Each axis gets ``n_components`` sines of 0.03-0.4 Hz with random amplitudes and phases; all
    amplitudes are then scaled by one factor so that, over ``duration_s``, the peak speed is
    ``max_speed_mps`` or the peak acceleration ``max_accel_mps2`` (whichever binds first), and each
    axis' excursion stays within ``max_excursion_m``.

    Returns
    -------
    SumOfSines
    """
    f = rng.uniform(0.03, 0.4, size=(3, n_components))
    a = rng.uniform(0.2, 1.0, size=(3, n_components)) / np.arange(1, n_components + 1)
    ph = rng.uniform(0, 2 * np.pi, size=(3, n_components))
    for ax in range(3):  # per-axis excursion bound (sum of amplitudes)
        a[ax] *= max_excursion_m[ax] / a[ax].sum()
    trial = SumOfSines(center_m, tuple(map(tuple, a)), tuple(map(tuple, f)), tuple(map(tuple, ph)))
    t = np.linspace(0, duration_s, max(200, int(duration_s * 50)))
    _, v = trial.state(t)
    acc = trial.acceleration(t)
    k = min(1.0, max_speed_mps / np.linalg.norm(v, axis=1).max(), max_accel_mps2 / np.linalg.norm(acc, axis=1).max())
    if k < 1.0:  # shrink excursions to respect the speed/acceleration caps; then raise speed by frequency
        a = a * k
    trial = SumOfSines(center_m, tuple(map(tuple, a)), tuple(map(tuple, f)), tuple(map(tuple, ph)))
    _, v = trial.state(t)
    acc = trial.acceleration(t)
    # time-scale (multiplying frequencies by s multiplies speed by s and acceleration by s^2) up to the caps
    s = min(max_speed_mps / np.linalg.norm(v, axis=1).max(), math.sqrt(max_accel_mps2 / np.linalg.norm(acc, axis=1).max()))
    f = f * s
    return SumOfSines(center_m, tuple(map(tuple, a)), tuple(map(tuple, f)), tuple(map(tuple, ph)))


def drone_scenario(seed: int, duration_s: float | None = None, *, distance_m: float = 7.0, floor_bounce: bool = True,
                   phase_error_deg_rms: float = 3.0, vibration: bool = False, vibration_amplitude_m: float = 2e-4,
                   vibration_hz: float = 40.0, f_mod_hz: float = 250e3,
                   radar: str | RadarProfile | None = None, snr_db: float | None = None,
                   ideal: bool = False, floor_cross_path_gain: float = 0.3) -> Scenario:
    """A drone-like random 3D flight ~7 m from the radar (paper section 7.1).

    Speeds up to ~3 m/s, accelerations up to ~5 m/s^2, room clutter, the drone's body as a moving
    co-polarized reflector beside the tag, a floor bounce (floor 1.5 m below the radar), a few
    degrees of residual channel phase error (true Rx phase errors of 10° rms of which the stored
    calibration misses ``phase_error_deg_rms``), optional vibration.

    Parameters
    ----------
    vibration, vibration_amplitude_m, vibration_hz : bool, float, float
        Add a sinusoidal vibration of the tag along all three axes (m, Hz); its peak acceleration
        A (2π f)² is 12.6 m/s² by default (0.2 mm at 40 Hz, 0.75 × the eq. 11 limit of 16.9 m/s²);
        raise the amplitude to exercise the exception handling.
    ideal : bool
        Drop clutter, multipath, channel errors and vibration (thermal noise and the ADC stay).
    floor_cross_path_gain : float
        Amplitude of the two mixed floor paths (out direct, back bounced, and vice versa) relative
        to an isotropic scatterer. The DragonFly tag is a retro-directive lens: at 7 m with the floor
        1.5 m below, the direct and floor-image directions are ~24 deg apart, outside a pixel's ~15 deg
        beam, so the mixed paths are weak; 0.3 (about -10 dB) is the default. 1.0 is the worst case
        of a tag that scatters equally in every direction.
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 34.0)
    path: Any = random_flight(rng, center_m=(0.0, distance_m, 0.0), duration_s=dur)
    if vibration and not ideal:
        a = float(vibration_amplitude_m) / math.sqrt(3.0)   # per axis, so the 3D amplitude is as given
        path = Vibrating(path, amplitude_m=(a, a, a), freq_hz=float(vibration_hz), phase_rad=float(rng.uniform(0, 2 * np.pi)))
    # the drone rolls and pitches as it accelerates (TiltAttitude of the flight, not of the vibration)
    tag = Tag(id=0, f_mod_hz=f_mod_hz, trajectory=path, osc_offset_hz=float(rng.normal(0, 200.0)),
              attitude=None if ideal else TiltAttitude(path if not isinstance(path, Vibrating) else path.base))
    if ideal:
        return Scenario("drone-ideal", prof, (tag,), snr_db=snr, duration_s=dur,
                        description="drone-like flight at ~7 m, no clutter, multipath or channel errors")
    clutter = _room_clutter(rng) + (Reflector(Offset(path, (0.0, 0.05, 0.08)), rcs_m2=0.05),)
    imp = Impairments(rx_gain_error_db_rms=0.5, rx_phase_error_deg_rms=10.0, tx_phase_error_deg_rms=10.0,
                      calibration_error_deg_rms=phase_error_deg_rms)
    return Scenario("drone", prof, (tag,), clutter=clutter, multipath=(_floor(cross_path_gain=floor_cross_path_gain),) if floor_bounce else (),
                    impairments=imp, snr_db=snr, duration_s=dur,
                    description="drone-like flight at ~7 m with clutter, the drone body, a floor bounce and "
                                f"{phase_error_deg_rms}° rms residual channel phase error")


def drive_by_scenario(seed: int, duration_s: float | None = None, *, speed_mps: float = 10.0, lane_y_m: float = 10.0,
                      height_m: float = -1.0, f_mod_hz: float = 250e3, radar: str | RadarProfile | None = None,
                      snr_db: float | None = None) -> Scenario:
    """A vehicle passing the radar at ``speed_mps`` (10 m/s) on a lane ``lane_y_m`` ahead (section 7.2).

    The tag crosses from x = -v T/2 to +v T/2; the car body is a 10 m^2 co-polarized reflector
    moving with it; road-side static clutter.
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 2.4)
    start = (-0.5 * speed_mps * dur, lane_y_m, height_m)
    traj = ConstantVelocity(start, (speed_mps, 0.0, 0.0))
    tag = Tag(id=0, f_mod_hz=f_mod_hz, trajectory=traj, osc_offset_hz=float(rng.normal(0, 200.0)))
    clutter = _room_clutter(rng, n=8, floor_z_m=-1.5) + (Reflector(Offset(traj, (0.0, 0.8, -0.3)), rcs_m2=10.0),)
    return Scenario("drive-by", prof, (tag,), clutter=clutter, multipath=(_floor(-1.5, -0.3),), snr_db=snr,
                    duration_s=dur, description=f"vehicle drive-by at {speed_mps} m/s, lane at {lane_y_m} m")


def four_tags_scenario(seed: int, duration_s: float | None = None, *, distance_m: float = 4.0,
                       f_mod_hz: tuple[float, ...] = (200e3, 275e3, 350e3, 425e3),
                       radar: str | RadarProfile | None = None, snr_db: float | None = None) -> Scenario:
    """Four tags moving at once, each on its own random path, ~4 m from the radar (section 7.4).

    Two "people" each hold two tags 0.5 m apart; each person's path is a random flight (speeds to
    1.5 m/s); the hands move independently on top. Frequencies 200/275/350/425 kHz keep every
    tag's third harmonic away from the others.
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "dragonfly-24ghz"), snr_db, duration_s, 10.0)
    tags = []
    for i, fm in enumerate(f_mod_hz):
        person_x = -0.8 if i < 2 else 0.8
        hand_x = -0.25 if i % 2 == 0 else 0.25
        path = random_flight(rng, center_m=(person_x + hand_x, distance_m, 0.0), max_speed_mps=1.5,
                             max_accel_mps2=4.0, max_excursion_m=(0.4, 0.6, 0.4), duration_s=dur)
        tags.append(Tag(id=i, f_mod_hz=float(fm), trajectory=path, osc_offset_hz=float(rng.normal(0, 200.0))))
    return Scenario("four-tags", prof, tuple(tags), clutter=_room_clutter(rng), snr_db=snr, duration_s=dur,
                    description="four tags at ~4 m moving simultaneously with different frequencies")


def baseline_walk_scenario(seed: int, duration_s: float | None = None, *, speed_mps: float = 0.6,
                           start_range_m: float = 4.0, f_mod_hz: float = 300.0, radar: str | RadarProfile | None = None,
                           snr_db: float | None = None, walking: bool = True) -> Scenario:
    """Co-polarized slow-time OOK tag (300 Hz) carried at 0.6 m/s, TinyRad radar (paper section 7.2, Fig. 19).

    For the Millimetro/Hawkeye baselines: the 256-µs-chirp ``tinyrad-24ghz`` profile, continuous
    chirps; a co-polarized on-off-keyed tag; the person carrying it (1 m^2, moving) and atrium
    clutter. ``walking=False`` gives the static version (the tag and person standing still).
    """
    rng = np.random.default_rng(seed)
    prof, snr, dur = _common(_profile(radar, "tinyrad-24ghz"), snr_db, duration_s, 0.2)
    start = spherical_to_cartesian(start_range_m, 5.0, 0.0)
    u = np.asarray(start) / np.linalg.norm(start)
    traj: Any = ConstantVelocity(start, tuple(speed_mps * u)) if walking else Static(start)
    tag = Tag(id=0, f_mod_hz=f_mod_hz, trajectory=traj, dc_fraction=1.0, co_polarized=True)
    person = Reflector(Offset(traj, (0.1, 0.25, -0.3)), rcs_m2=1.0)
    # an atrium (clutter from 3 m out) and 50 dB IF gain: a co-polarized radar sees clutter unattenuated
    clutter = _room_clutter(rng, range_m=(3.0, 15.0), log_rcs=(-1.0, 0.5)) + (person,)
    return Scenario("baseline-walk" if walking else "baseline-static", prof, (tag,),
                    clutter=clutter, snr_db=snr, duration_s=dur, impairments=Impairments(if_gain_db=50.0),
                    description=f"TinyRad, co-polarized {f_mod_hz} Hz OOK tag, "
                                + (f"walked at {speed_mps} m/s" if walking else "static"))


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "static": static_scenario,
    "bench": bench_scenario,
    "constant-velocity": constant_velocity_scenario,
    "constant-acceleration": constant_acceleration_scenario,
    "drone": drone_scenario,
    "drone-ideal": lambda seed, duration_s=None, **kw: drone_scenario(seed, duration_s, ideal=True, **kw),
    "drone-vibration": lambda seed, duration_s=None, **kw: drone_scenario(seed, duration_s, vibration=True, **kw),
    "drive-by": drive_by_scenario,
    "four-tags": four_tags_scenario,
    "baseline-walk": baseline_walk_scenario,
    "baseline-static": lambda seed, duration_s=None, **kw: baseline_walk_scenario(seed, duration_s, walking=False, **kw),
}
"""Scenario name -> factory(seed, duration_s=None, **options) -> Scenario."""

SCENARIO_HELP: dict[str, str] = {
    "static": "static tag(s) at given positions in a cluttered room (default 7 m, az 10°, el 5°)",
    "bench": "one static tag at a chosen distance/azimuth/elevation, f_mod and RCS (no clutter)",
    "constant-velocity": "one tag at constant velocity (~1.1 m/s)",
    "constant-acceleration": "ramp at constant acceleration (accel_mps2, default 4 m/s^2)",
    "drone": "random 3D flight at ~7 m, clutter, floor bounce, 3° residual channel phase error (34 s)",
    "drone-ideal": "the same flight without clutter, multipath or channel errors",
    "drone-vibration": "the drone scenario with 0.2 mm, 40 Hz vibration of the tag (12.6 m/s^2 peak)",
    "drive-by": "vehicle drive-by at 10 m/s, 10 m ahead",
    "four-tags": "four tags at ~4 m moving at once (200/275/350/425 kHz)",
    "baseline-walk": "TinyRad, co-polarized 300 Hz OOK tag walked at 0.6 m/s (Millimetro/Hawkeye)",
    "baseline-static": "TinyRad, co-polarized 300 Hz OOK tag standing still",
}


_FIXED = {"drone-ideal": ("ideal",), "drone-vibration": ("vibration",), "baseline-static": ("walking",)}
"""Options a named variant sets itself (not settable with ``--set``)."""
_BASE = {"drone-ideal": drone_scenario, "drone-vibration": drone_scenario, "baseline-static": baseline_walk_scenario}


CLUTTER_OPTIONS = ("strong_clutter", "clutter_to_tag_db")
"""Options every scenario takes (strong static clutter, :func:`localizer.scenarios_clutter.with_strong_clutter`)."""


def scenario_options(name: str) -> dict[str, Any] | None:
    """The keyword options of scenario ``name`` and their defaults (what ``simulate --set KEY=VALUE`` accepts).

    None if they cannot be listed (a factory taking any keyword); the scenario then checks them itself.

    Raises
    ------
    LocalizerError
        For an unknown name.
    """
    import inspect

    if name not in SCENARIOS:
        raise LocalizerError(f"scenario {name!r} is unknown; allowed: {', '.join(SCENARIOS)}")
    fn = _BASE.get(name, SCENARIOS[name])
    params = inspect.signature(fn).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        # a scene built on another scenario (localizer.scenarios_clutter): that one's options
        try:
            cv = inspect.getclosurevars(fn).nonlocals
        except (TypeError, ValueError):
            cv = {}
        base = cv.get("base")
        if not (isinstance(base, str) and base in SCENARIOS and base != name):
            return None
        opts = scenario_options(base) or {}
        opts.update({k: v for k, v in (cv.get("fixed") or {}).items() if k in opts})
        opts.update({"strong_clutter": cv.get("kind"), "clutter_to_tag_db": cv.get("ratio")})
        if "frontend" in fn.__code__.co_consts:   # the scene's own front-end option (harsh / ideal)
            opts["frontend"] = "harsh"
        return opts
    opts = {k: p.default for k, p in params.items()
            if p.kind is inspect.Parameter.KEYWORD_ONLY and k not in _FIXED.get(name, ())}
    for k in CLUTTER_OPTIONS:
        opts.setdefault(k, None)
    return opts


def _check_option(name: str, key: str, value: Any, default: Any) -> None:
    """Refuse a value whose type does not fit the option's default (numbers finite, tuples of numbers)."""
    import math

    def finite(v: Any) -> bool:
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)

    shown = repr(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    if isinstance(default, bool):
        ok, want = isinstance(value, bool), "True or False"
    elif isinstance(default, (int, float)):
        ok, want = finite(value), "a finite number"
    elif isinstance(default, tuple) and default and all(finite(v) for v in default):
        ok = isinstance(value, (tuple, list)) and len(value) == len(default) and all(finite(v) for v in value)
        want = f"a tuple of {len(default)} finite numbers"
    elif isinstance(default, str):
        ok, want = isinstance(value, str), "a string"
    else:   # None or a structured default (positions, impairments): the scenario checks the value itself
        return
    if not ok:
        raise LocalizerError(f"scenario {name!r}: --set {key}={shown}: wrong type; allowed: {want} "
                             f"(default {default!r})")


def make_scenario(name: str, seed: int = 0, duration_s: float | None = None, **options: Any) -> Scenario:
    """Build a registered scenario by name.

    Every scenario also takes ``strong_clutter`` (``"large"`` or ``"cabinets"``) and
    ``clutter_to_tag_db``: strong co-polarized static clutter added by
    :func:`localizer.scenarios_clutter.with_strong_clutter`.

    Raises
    ------
    LocalizerError
        For an unknown name or option (naming the valid ones), a value of the wrong type, or one the
        scenario cannot use.
    """
    import difflib

    valid = scenario_options(name)
    import inspect

    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD
                    for p in inspect.signature(_BASE.get(name, SCENARIOS[name])).parameters.values())
    if valid is not None and not takes_any:   # a scene built on another scenario: that one checks the rest
        for key, value in options.items():
            if key not in valid:
                close = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.6)
                hint = f"did you mean {close[0]}? " if close else ""
                raise LocalizerError(f"scenario {name!r}: --set {key}: unknown option; {hint}"
                                     f"allowed: {', '.join(valid)}")
            _check_option(name, key, value, valid[key])
    from .scenarios_clutter import CLUTTER_SCENARIOS, with_strong_clutter

    extra = {}
    if name not in CLUTTER_SCENARIOS:  # those take the two options themselves
        extra = {k: options.pop(k) for k in CLUTTER_OPTIONS if k in options}
    try:
        sc = SCENARIOS[name](seed, duration_s, **options)
    except LocalizerError:
        raise
    except (TypeError, ValueError, ArithmeticError) as exc:
        msg = str(exc)
        msg = msg if len(msg) <= 200 else msg[:197] + "..."
        raise LocalizerError(f"scenario {name!r}: options {sorted(options)}: {msg}") from None
    if extra.get("strong_clutter"):
        sc = with_strong_clutter(sc, str(extra["strong_clutter"]), seed, extra.get("clutter_to_tag_db"))
    return sc


from . import scenarios_clutter  # noqa: E402,F401  (registers the strong-clutter scenes of issue 16)
