"""Millimetro (Soltanaghaei et al., MobiCom 2021) as a localizer back-end.

Slow-time on/off tag at f_m (toggles between chirps); per frame of M chirps: range FFT, Doppler
FFT, a clutter weight over Doppler columns, a family of Doppler-shifted square-wave templates
(velocities ±7.2 m/s), the strongest regional maximum of the template score over (velocity, range),
then an angle FFT over the virtual channels scored with the same template. This follows the public
MATLAB code as described in ``shared/reference/baselines.md`` section 1, step by step.

Deliberate choices about the quirks listed there (each is a :class:`MillimetroConfig` flag):

* Range-bin offset (reported range (offset-1) bins below the peak, AoA read one bin above):
  **fixed** by default -- range and AoA both use the peak bin; ``reproduce_index_quirk=True``
  reproduces it.
* Last frame's velocity reused for every frame's AoA template: **fixed** by default (each frame
  uses its own v̂); ``reproduce_last_velocity=True`` reproduces it in :func:`localize_frames`.
* Angle axis m_u = u - 127.5 (half a bin off for an odd 255-point centred FFT): **fixed**
  (m_u = u - 127).
* First sample of each chirp is a counter and dropped: our captures carry no counter, so
  ``drop_first_sample=False`` by default.
* Template shift does not wrap (no aliasing model), velocity grid limited to ±7.2 m/s, no range
  interpolation, symmetric (MATLAB ``hann``) windows with zero end taps, min-max normalisation,
  logistic clutter weight (slope 400, centre 0.03): **reproduced** -- they are the method.

Angle sign: the IF phase of a path of delay τ is +2π f0 τ (paper eq. 1), so across virtual
elements at x_k the tag's positive-beat bin carries -2π x_k sin(az)/λ; azimuth is positive towards
+x (radar frame of CONVENTIONS.md).

References
----------
DragonFly paper section 2 (eq. 1-2, slow time / Doppler), section 7.2 and Fig. 19 (Millimetro on
an ADI TinyRad, 80 x 256 µs chirps), Table 1. Soltanaghaei et al., MobiCom 2021,
doi:10.1145/3447993.3448627; code thortonking/Millimetro_22.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Iterable, Sequence

import numpy as np
import scipy.fft
from scipy import ndimage
from scipy.signal import windows

from firmware_config.radar import RadarProfile

from ..errors import LocalizerError
from ._common import C0, BaselineFix, peak_to_median_db, uniform_spacing_m, virtual_channels

METHOD = "millimetro"


@dataclass(frozen=True)
class MillimetroConfig:
    """Millimetro processing settings (SI; defaults are the published code's).

    Parameters
    ----------
    n_range_fft : int
        Range FFT length (1024).
    n_doppler_fft : int
        Doppler FFT length (256); longer frames are truncated, as ``fft(x, 256)`` does.
    n_angle_fft : int
        Angle FFT length over the virtual channels (255).
    r_min_m : float
        Smallest range kept (0.1 m).
    r_user_m : float
        User maximum range (m); 50 m for the mobility set (8 m for the others).
    r_peak_min_m : float
        Range where the peak search starts (0.3 m).
    v_max_mps, v_step_mps : float
        Template velocity grid ±v_max in steps of v_step (7.2 m/s, 0.05 m/s: 289 values).
    weight_slope, weight_centre : float
        Logistic clutter weight w = 1/(1+exp(slope (d - centre))) (400, 0.03).
    smooth_taps : int
        Triangular smoothing of the column sums (17 taps).
    template_floor : float
        Relative floor below which template entries are zeroed (0.1).
    kernel_real_min : float
        Doppler kernel entries with real part below this are zeroed (0.6).
    edge_exclusion : int
        Regional maxima within this many indices of the score-map edge are discarded (5).
    drop_first_sample : bool
        Drop each chirp's first sample (the TinyRad counter); False for our captures.
    reproduce_index_quirk : bool
        Reproduce the published range/AoA bin offset (see module docstring).
    reproduce_last_velocity : bool
        Reuse the last frame's velocity for every frame's AoA template.
    """

    n_range_fft: int = 1024
    n_doppler_fft: int = 256
    n_angle_fft: int = 255
    r_min_m: float = 0.1
    r_user_m: float = 50.0
    r_peak_min_m: float = 0.3
    v_max_mps: float = 7.2
    v_step_mps: float = 0.05
    weight_slope: float = 400.0
    weight_centre: float = 0.03
    smooth_taps: int = 17
    template_floor: float = 0.1
    kernel_real_min: float = 0.6
    edge_exclusion: int = 5
    drop_first_sample: bool = False
    reproduce_index_quirk: bool = False
    reproduce_last_velocity: bool = False

    def with_changes(self, **kw) -> "MillimetroConfig":
        """A copy with some fields replaced."""
        return replace(self, **kw)

    @property
    def velocities_mps(self) -> np.ndarray:
        """The template velocity grid (m/s)."""
        n = int(round(self.v_max_mps / self.v_step_mps))
        return np.arange(-n, n + 1) * self.v_step_mps


@dataclass(frozen=True)
class RangeDoppler:
    """One frame's range-Doppler cube and the quantities the templates are scored against.

    Attributes
    ----------
    spectrum : ndarray, complex, shape (Q, J, C)
        Range x Doppler (unshifted bins) x virtual channel (sorted along x).
    power : ndarray, shape (Q, J)
        Min-max normalised magnitude summed over channels, P[q, j].
    weight : ndarray, shape (J,)
        Clutter weight w[j].
    range_m : ndarray, shape (Q,)
        Range of each kept bin (m).
    doppler_hz : ndarray, shape (J,)
        Slow-time frequency of each Doppler bin, unshifted: j/(J T_rep), j >= J/2 negative (Hz).
    t_rep_s : float
        Slow-time sampling period (s).
    n_slow : int
        Slow-time samples M per channel.
    element_spacing_m : float
        Virtual-array spacing (m).
    """

    spectrum: np.ndarray
    power: np.ndarray
    weight: np.ndarray
    range_m: np.ndarray
    doppler_hz: np.ndarray
    t_rep_s: float
    n_slow: int
    element_spacing_m: float


def _hann(n: int) -> np.ndarray:
    """MATLAB ``hann(n)`` (symmetric, zero end taps)."""
    return windows.hann(n, sym=True) if n > 1 else np.ones(1)


def arrange_frame(frame: np.ndarray, profile: RadarProfile, tx_index: Sequence[int] | None = None
                  ) -> tuple[np.ndarray, float, np.ndarray]:
    """Arrange a multi-chirp frame as slow time x virtual channel x fast time.

    Consecutive chirps that cycle through the active Tx of ``profile.tx_schedule`` form one
    slow-time sample with n_tx x n_rx channels, like the published code's 4 * (number of Tx)
    channels; channels are ordered by virtual x position.

    Parameters
    ----------
    frame : ndarray, shape (n_chirps, n_rx, n_samples)
        IF samples (real or complex).
    profile : RadarProfile
        Radar the frame was taken with.
    tx_index : sequence of int, optional
        Tx index of each chirp; default: the schedule's active Tx in order, from the first chirp.

    Returns
    -------
    cube : ndarray, shape (M, C, n_samples)
    t_rep_s : float
        Slow-time period: one full Tx schedule (s).
    x_m : ndarray, shape (C,)
        Virtual x positions of the channels (m).

    Raises
    ------
    LocalizerError
        If the frame shape does not match the profile or the Tx order does not follow the schedule.
    """
    frame = np.asarray(frame)
    if frame.ndim != 3 or frame.shape[1] != profile.n_rx:
        raise LocalizerError(f"frame shape {frame.shape}: expected (n_chirps, {profile.n_rx}, n_samples) for profile "
                             f"{profile.name!r}")
    active = [t for t in profile.tx_schedule if t >= 0]
    n_act = len(active)
    if tx_index is None:
        tx_index = [active[i % n_act] for i in range(frame.shape[0])]
    tx_index = np.asarray(tx_index, dtype=int)
    start = int(np.argmax(tx_index == active[0])) if n_act > 1 else 0
    m = (frame.shape[0] - start) // n_act
    if m < 2:
        raise LocalizerError(f"frame of {frame.shape[0]} chirps: Millimetro needs at least 2 full Tx cycles "
                             f"({2 * n_act} chirps) for profile {profile.name!r}")
    sel = frame[start:start + m * n_act]
    got = tx_index[start:start + m * n_act].reshape(m, n_act)
    if not np.all(got == np.asarray(active)[None, :]):
        raise LocalizerError(f"frame Tx order {tx_index[:8].tolist()}...: does not follow the profile's schedule "
                             f"{list(profile.tx_schedule)}")
    cube = sel.reshape(m, n_act * profile.n_rx, frame.shape[2])  # (m, slot*rx, k): slot-major
    order, x_m = virtual_channels(profile, active)
    return cube[:, order, :], float(profile.cycle_s), x_m


def range_doppler(frame: np.ndarray, profile: RadarProfile, config: MillimetroConfig = MillimetroConfig(),
                  tx_index: Sequence[int] | None = None, calibration: np.ndarray | None = None) -> RangeDoppler:
    """Steps 1-4: range FFT, Doppler FFT, normalised power map and clutter weight.

    Parameters
    ----------
    frame : ndarray, shape (n_chirps, n_rx, n_samples)
        IF samples of one frame.
    profile : RadarProfile
        Radar profile (f_S, B, chirp time, antennas, schedule).
    config : MillimetroConfig
    tx_index : sequence of int, optional
        Tx of each chirp.
    calibration : ndarray, complex, shape (C,), optional
        Per-virtual-channel complex calibration (sorted order); default ones.

    Returns
    -------
    RangeDoppler
    """
    cube, t_rep, x_m = arrange_frame(frame, profile, tx_index)
    if config.drop_first_sample:
        cube = cube[..., 1:]
    m, c, k = cube.shape
    d = uniform_spacing_m(x_m, profile)
    cal = np.ones(c) if calibration is None else np.asarray(calibration)
    slope = profile.slope_hz_per_s
    nr = config.n_range_fft
    r_axis = np.arange(nr) * profile.sample_rate_hz * C0 / (2.0 * slope * nr)
    r_max = min(config.r_user_m, profile.n_samples * C0 / (4.0 * profile.bandwidth_hz))
    keep = np.nonzero((r_axis >= config.r_min_m) & (r_axis <= r_max) & (np.arange(nr) < nr // 2 + 1))[0]
    x = cube * _hann(k)[None, None, :] * cal[None, :, None]
    rng = scipy.fft.fft(x, n=nr, axis=2)[:, :, keep]  # (m, c, q)
    nd = config.n_doppler_fft
    rng = rng * _hann(m)[:, None, None]
    dop = scipy.fft.fft(rng, n=nd, axis=0)  # (j, c, q); fft(x, n) truncates if m > n
    spec = np.transpose(dop, (2, 0, 1))  # (q, j, c)
    mag = np.abs(spec)
    lo, hi = float(mag.min()), float(mag.max())
    mag = (mag - lo) / (hi - lo) if hi > lo else np.zeros_like(mag)
    power = mag.sum(axis=2)
    weight = clutter_weight(power, config)
    doppler = np.arange(nd) / (nd * t_rep)
    return RangeDoppler(spec, power, weight, r_axis[keep], doppler, t_rep, min(m, nd), d)


def clutter_weight(power: np.ndarray, config: MillimetroConfig = MillimetroConfig()) -> np.ndarray:
    """Step 4: logistic weight over Doppler columns that kills range-spread (clutter) columns.

    d[j] = Σ_q P[q, j], smoothed by a normalised triangular window, min-max normalised, then
    w[j] = 1 / (1 + exp(slope (d[j] - centre))).

    Parameters
    ----------
    power : ndarray, shape (Q, J)
    config : MillimetroConfig

    Returns
    -------
    ndarray, shape (J,), values in (0, 1)
    """
    dsum = power.sum(axis=0)
    tri = windows.triang(config.smooth_taps)
    dsm = np.convolve(dsum, tri / tri.sum(), mode="same")
    lo, hi = dsm.min(), dsm.max()
    dn = (dsm - lo) / (hi - lo) if hi > lo else np.zeros_like(dsm)
    return 1.0 / (1.0 + np.exp(np.clip(config.weight_slope * (dn - config.weight_centre), -700, 700)))


@lru_cache(maxsize=64)
def _templates_cached(f_mod_hz: float, n_slow: int, t_rep_s: float, wavelength_m: float, nd: int,
                      v_key: tuple, floor: float, kmin: float) -> np.ndarray:
    vel = np.asarray(v_key)
    n = np.arange(n_slow)
    sq = np.where(np.sin(2 * np.pi * f_mod_hz * n * t_rep_s) >= 0, 1.0, -1.0)
    s = np.abs(np.fft.fft(sq, nd))
    s = s / s.max()
    s[s < floor] = 0.0
    s = s * 100.0 / s.sum()
    tk = np.arange(n_slow + 1) * t_rep_s
    out = np.zeros((len(vel), nd))
    for i, v in enumerate(vel):
        fd = 2.0 * abs(v) / wavelength_m
        ker = np.fft.fft(np.cos(2 * np.pi * fd * tk), nd)[: nd // 2]
        ker = ker / ker[np.argmax(np.abs(ker))]
        ker = np.where(ker.real < kmin, 0.0, ker.real)
        if v >= 0:
            t = np.convolve(s, ker)[:nd]
        else:
            t = np.convolve(s[::-1], ker)[:nd][::-1]
        mx = t.max()
        if mx > 0:
            t = t / mx
            t[t < floor] = 0.0
        out[i] = t
    out.setflags(write=False)
    return out


def templates(f_mod_hz: float, n_slow: int, t_rep_s: float, wavelength_m: float,
              config: MillimetroConfig = MillimetroConfig()) -> np.ndarray:
    """Step 5 (a)-(d): the Doppler-shifted square-wave templates T_v[j] (each max 1).

    Parameters
    ----------
    f_mod_hz : float
        Tag toggle frequency f_m = 1/(2P) (Hz).
    n_slow : int
        Slow-time samples M.
    t_rep_s : float
        Slow-time period (s).
    wavelength_m : float
        λ = c/f0 (m); f_D = 2v/λ (paper eq. 2).
    config : MillimetroConfig

    Returns
    -------
    ndarray, shape (V, J)
        One template per velocity of ``config.velocities_mps``; unshifted Doppler bins.
    """
    return _templates_cached(float(f_mod_hz), int(n_slow), float(t_rep_s), float(wavelength_m),
                             int(config.n_doppler_fft), tuple(config.velocities_mps.tolist()),
                             float(config.template_floor), float(config.kernel_real_min))


@dataclass(frozen=True)
class Detection:
    """Steps 6-7 result for one tag: the chosen (velocity, range) cell."""

    v_index: int
    q_index: int
    velocity_mps: float
    range_m: float
    score: float
    snr_db: float


def detect(rd: RangeDoppler, f_mod_hz: float, profile: RadarProfile,
           config: MillimetroConfig = MillimetroConfig()) -> Detection:
    """Steps 6-7: template score C(v, q) and its strongest interior regional maximum.

    Parameters
    ----------
    rd : RangeDoppler
    f_mod_hz : float
        Tag toggle frequency (Hz).
    profile : RadarProfile
    config : MillimetroConfig

    Returns
    -------
    Detection
    """
    tpl = templates(f_mod_hz, rd.n_slow, rd.t_rep_s, profile.wavelength_m, config)
    tp = 3.0 * tpl / (tpl.sum(axis=1, keepdims=True) + 1e-4) * rd.weight[None, :]
    score = tp @ rd.power.T  # (V, Q)
    q0 = int(np.argmin(np.abs(rd.range_m - config.r_peak_min_m)))
    sub = score[:, q0:]
    is_max = (ndimage.maximum_filter(sub, size=3, mode="nearest") == sub) & (sub > 0)
    vi, qi = np.nonzero(is_max)
    if len(vi) == 0:
        vi, qi = np.unravel_index([int(np.argmax(sub))], sub.shape)
    e = config.edge_exclusion
    inner = (vi >= e) & (vi < sub.shape[0] - e) & (qi >= e) & (qi < sub.shape[1] - e)
    if np.any(inner):
        vi, qi = vi[inner], qi[inner]
    best = int(np.argmax(sub[vi, qi]))
    v_i, q_i = int(vi[best]), int(qi[best])
    q_peak = q0 + q_i
    # published: the index into the cropped map is read on the full range axis, q0 bins low
    q_rep = q_i if config.reproduce_index_quirk else q_peak
    peak = float(sub[v_i, q_i])
    return Detection(v_i, q_peak, float(config.velocities_mps[v_i]), float(rd.range_m[q_rep]), peak,
                     peak_to_median_db(peak, sub))


def azimuth(rd: RangeDoppler, q_index: int, v_index: int, f_mod_hz: float, profile: RadarProfile,
            config: MillimetroConfig = MillimetroConfig()) -> float:
    """Step 8: azimuth from a 255-point angle FFT scored with the base template (rad).

    Parameters
    ----------
    rd : RangeDoppler
    q_index : int
        Range bin of the detection (index into ``rd.range_m``).
    v_index : int
        Template velocity index whose template scores the angle spectrum.
    f_mod_hz : float
    profile : RadarProfile
    config : MillimetroConfig

    Returns
    -------
    float
        Azimuth (rad), positive towards +x; NaN with a single channel.
    """
    c = rd.spectrum.shape[2]
    if c < 2:
        return math.nan
    if config.reproduce_index_quirk:  # published: AoA read one bin above the peak
        q_index = min(q_index + 1, rd.spectrum.shape[0] - 1)
    tpl = templates(f_mod_hz, rd.n_slow, rd.t_rep_s, profile.wavelength_m, config)[v_index]
    x = rd.spectrum[q_index] * _hann(c)[None, :]  # (J, C)
    na = config.n_angle_fft
    a = np.abs(scipy.fft.fftshift(scipy.fft.fft(x, n=na, axis=1), axes=1))
    sc = (a * (tpl * rd.weight)[:, None]).sum(axis=0)
    u = int(np.argmax(sc))
    m_u = u - (na // 2)  # fftshift of an odd length: index 0 is -(na-1)/2
    s = -m_u * profile.wavelength_m / (na * rd.element_spacing_m)
    return float(np.arcsin(np.clip(s, -1.0, 1.0)))


def localize_frame(frame: np.ndarray, profile: RadarProfile, f_mod_hz: float | Sequence[float], *,
                   config: MillimetroConfig = MillimetroConfig(), tx_index: Sequence[int] | None = None,
                   t_s: float = 0.0, tags: Sequence[str] | None = None) -> list[BaselineFix]:
    """Millimetro on one frame: one fix per tag modulation frequency.

    Parameters
    ----------
    frame : ndarray, shape (n_chirps, n_rx, n_samples)
        IF samples of one frame (the paper's Fig. 19: 80 chirps of 256 µs).
    profile : RadarProfile
    f_mod_hz : float or sequence of float
        Toggle frequency of each tag (Hz); tags must differ in f_m (one template family each).
    config : MillimetroConfig
    tx_index : sequence of int, optional
        Tx of each chirp.
    t_s : float
        Time of the frame's centre (s), copied into the fixes.
    tags : sequence of str, optional
        Tag labels; default ``f"{f_m:g}Hz"``.

    Returns
    -------
    list of BaselineFix
        Range (bin centre), azimuth, velocity; elevation NaN (Millimetro is 2D).
    """
    fms = [float(f_mod_hz)] if np.isscalar(f_mod_hz) else [float(f) for f in f_mod_hz]
    labels = list(tags) if tags is not None else [f"{f:g}Hz" for f in fms]
    rd = range_doppler(frame, profile, config, tx_index)
    n_chirps = np.asarray(frame).shape[0]
    out = []
    for fm, lab in zip(fms, labels):
        det = detect(rd, fm, profile, config)
        az = azimuth(rd, det.q_index, det.v_index, fm, profile, config)
        out.append(BaselineFix(t_s, lab, det.range_m, az, math.nan, det.snr_db, det.velocity_mps, METHOD,
                               sampling_time_s=n_chirps * profile.chirp_period_s,
                               extra={"v_index": det.v_index, "q_index": det.q_index}))
    return out


def localize_frames(frames: Iterable, profile: RadarProfile, f_mod_hz: float | Sequence[float], *,
                    config: MillimetroConfig = MillimetroConfig(), tags: Sequence[str] | None = None,
                    calibration: np.ndarray | None = None, n_frames: int | None = None,
                    progress=None) -> list[BaselineFix]:
    """Millimetro on a sequence of independent frames (one fix per tag per frame).

    Frames are consumed one at a time (an iterator keeps memory flat), except with
    ``config.reproduce_last_velocity``: then the AoA of every frame is recomputed with the last
    frame's velocity template, as the published code does, which keeps every frame's cube.

    Parameters
    ----------
    frames : iterable
        Each an ndarray (n_chirps, n_rx, n_samples) -- its fixes get the frame index as time -- or
        a :class:`localizer.capture.Chunk` (``samples``, ``t_s``, ``tx_index``, ``start``): its
        fixes get the centre of its sampling window as time and its first chirp's index.
    profile : RadarProfile
    f_mod_hz : float or sequence of float
        Tag toggle frequencies (Hz).
    config : MillimetroConfig
    tags : sequence of str, optional
    calibration : ndarray, complex, shape (C,), optional
        Per-virtual-channel factor multiplied into the range spectrum (sorted channel order).
    n_frames : int, optional
        Number of frames, for progress reports.
    progress : callable(done, total, what), optional

    Returns
    -------
    list of BaselineFix
    """
    fms = [float(f_mod_hz)] if np.isscalar(f_mod_hz) else [float(f) for f in f_mod_hz]
    labels = list(tags) if tags is not None else [f"{f:g}Hz" for f in fms]
    if n_frames is None and hasattr(frames, "__len__"):
        n_frames = len(frames)
    dur = profile.n_samples / profile.sample_rate_hz
    out: list[BaselineFix] = []
    kept = []  # (rd, detection, f_m, fix) for the published last-velocity AoA
    for i, fr in enumerate(frames):
        if hasattr(fr, "samples"):
            x, txi, first = fr.samples, fr.tx_index, int(fr.start)
            t = 0.5 * (float(fr.t_s[0]) + float(fr.t_s[-1]) + dur)
        else:
            x, txi, first, t = fr, None, 0, float(i)
        rd = range_doppler(x, profile, config, txi, calibration=calibration)
        for fm, lab in zip(fms, labels):
            det = detect(rd, fm, profile, config)
            az = azimuth(rd, det.q_index, det.v_index, fm, profile, config)
            fix = BaselineFix(t, lab, det.range_m, az, math.nan, det.snr_db, det.velocity_mps, METHOD,
                              sampling_time_s=np.asarray(x).shape[0] * profile.chirp_period_s, chirp_index=first)
            out.append(fix)
            if config.reproduce_last_velocity:
                kept.append((rd, det, fm, fix))
        if progress is not None:
            progress(i + 1, n_frames if n_frames is not None else i + 1, "millimetro frames")
    if config.reproduce_last_velocity and kept:
        last = {k[3].tag: k[1].v_index for k in kept[-len(fms):]}
        out = [replace(fix, azimuth_rad=azimuth(rd, det.q_index, last[fix.tag], fm, profile, config))
               for rd, det, fm, fix in kept]
    return out
