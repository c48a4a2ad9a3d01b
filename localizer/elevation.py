"""Elevation with time-divided MIMO: Algorithm 1, Doppler disambiguation and exception handling.

Notation (SI, radians). For chirp k with Tx index j_k (0 or 1) at time t_k the pipeline measures the
radial phase theta_k = (phase_up - phase_lo) / 2, known modulo pi (paper eq. 6 and the text below
it). With the peak phases referenced to the middle of the chirp and to the Rx centroid
(:mod:`localizer.spectrum`),

    theta_k = rho(t_k) + j_k E(t_k) + const   (mod pi),

where rho = 4 pi R / lambda_c is the round-trip phase of the Tx0 path (R the range, lambda_c the
wavelength at the chirp centre f0 + B/2) and E = 2 pi (|p - tx1| - |p - tx0|) / lambda_c the phase
between the two Tx paths, -2 pi d_TX sin(Phi) / lambda_c in the far field for Tx1 d_TX above Tx0.

* beta_k = theta_k - theta_{k-2}: the velocity-induced phase (eq. 8), 4 pi (R_k - R_{k-2}) / lambda_c
  (plus the small elevation change on Tx1 chirps), known mod pi; unwrapped by choosing the
  candidate within pi/2 of its predecessor (the paper) or of the Kalman prediction.
* alpha_k = theta_k - theta_{k-1} (eq. 7) holds +-E plus the motion between the two chirps.
* delta_k = +-(alpha_k - motion phase) = E (mod pi) (Algorithm 1, lines 10-16; the motion phase is
  beta_k / 2 at constant velocity, (3 beta_k - beta_{k-1}) / 4 at constant acceleration).
* unwrapping delta tracks E beyond the unambiguous elevation range |sin Phi| < lambda_c / (4 d_TX).

The pi ambiguity of beta leaves two hypotheses, pi/2 apart in delta (eq. 10). Each also fixes the
radial velocity v = lambda_c beta / (8 pi T_C) up to multiples of lambda_c / (8 T_C) (0.23 m/s for
the paper's radar, eq. 9), and the chirp's range is Doppler-shifted by v f_c / S (range-Doppler
coupling of a 3.4 ms chirp: 0.33 m per m/s). The tracker settles the hypothesis -- and the
integer velocity ambiguity -- with the ranges of the first chirps: only the right velocity makes
the measured ranges follow the integrated velocity (:func:`resolve_velocity_ambiguity`).

Exception handling (paper section 3.3): a Kalman filter with an acceleration state-transition
model tracks the radial motion (state [R, v, a], measured through the range and beta) and a
constant-velocity Kalman filter tracks E (state [E, dE/dt]). When the beta candidate nearest
the prediction implies an acceleration above the threshold, both hypotheses beta and beta +- pi are
scored by the likelihood of their radial velocity (first filter) and of the elevation they imply
(second filter); the product picks the phase.

References
----------
DragonFly paper, section 3.2 (eq. 4-11, Algorithm 1, Figures 3-4) and section 3.3.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PI = math.pi


def wrap_pi(x):
    """Wrap phases to [-pi/2, pi/2) (values known modulo pi)."""
    return np.mod(np.asarray(x) + PI / 2, PI) - PI / 2


def _wrap_pi_f(x: float) -> float:
    return (x + PI / 2) % PI - PI / 2


def nearest_branch(meas: float, pred: float, period: float = PI) -> float:
    """The value meas + m * period (integer m) nearest to ``pred``."""
    return meas + period * round((pred - meas) / period)


def max_acceleration_mps2(f0_hz: float, tx_to_tx_s: float) -> float:
    """Largest acceleration the pi/2 beta rule follows, a_max = c / (16 f0 T_C^2) (paper eq. 11).

    Parameters
    ----------
    f0_hz : float
        Carrier frequency (Hz); the paper uses the lowest chirp frequency.
    tx_to_tx_s : float
        Time between consecutive (alternating-Tx) chirps T_C (s).

    Returns
    -------
    float
        a_max (m/s^2); 16.9 m/s^2 at 24 GHz and 6.8 ms.
    """
    return 299_792_458.0 / (16.0 * f0_hz * tx_to_tx_s ** 2)


def velocity_ambiguity_mps(wavelength_m: float, tx_to_tx_s: float) -> float:
    """Radial-velocity ambiguity of beta, lambda / (8 T_C) = c / (8 f0 T_C) (paper eq. 9), m/s."""
    return wavelength_m / (8.0 * tx_to_tx_s)


def unambiguous_elevation_deg(wavelength_m: float, d_tx_m: float) -> float:
    """Half-width of the elevation range delta identifies without unwrapping, asin(lambda/(4 d_TX)) (deg).

    delta is known modulo pi (phi_R is), i.e. sin(Phi) modulo lambda / (2 d_TX): +-7.2 deg for
    Tx 2 lambda apart. Tracking (unwrapping) extends it.
    """
    return math.degrees(math.asin(min(1.0, wavelength_m / (4.0 * d_tx_m))))


@dataclass
class Algorithm1Result:
    """Output of :func:`algorithm1` (arrays over chirps; NaN where undefined).

    Attributes
    ----------
    beta : ndarray
        Unwrapped velocity-induced phase beta_k = theta_k - theta_{k-2} (rad).
    alpha : ndarray
        Raw elevation phase alpha_k (rad, mod pi).
    delta : ndarray
        Unwrapped elevation phase delta_k = E (rad), on the branch nearest ``delta_prior``.
    sin_elevation : ndarray
        -delta lambda / (2 pi d_TX).
    velocity_mps : ndarray
        lambda beta / (8 pi T_C), up to the ambiguity of :func:`velocity_ambiguity_mps`.
    """

    beta: np.ndarray
    alpha: np.ndarray
    delta: np.ndarray
    sin_elevation: np.ndarray
    velocity_mps: np.ndarray


def algorithm1(theta: np.ndarray, tx_index: np.ndarray, wavelength_m: float, d_tx_m: float, tx_to_tx_s: float,
               *, beta0: float | None = None, delta_prior: float = 0.0, acceleration_model: bool = True,
               extrapolate: bool = False, beta_unwrapped: np.ndarray | None = None) -> Algorithm1Result:
    """The paper's Algorithm 1 on a sequence of radial phases of alternating Tx chirps.

    Parameters
    ----------
    theta : ndarray, shape (K,)
        Radial phases phi_R,k (rad, mod pi) of consecutive chirps, T_C apart.
    tx_index : ndarray of int, shape (K,)
        Tx of each chirp (alternating 0/1).
    wavelength_m : float
        lambda_c (m).
    d_tx_m : float
        Height of Tx1 above Tx0 (m).
    tx_to_tx_s : float
        T_C (s).
    beta0 : float, optional
        Initial branch of beta (rad); default: the measured beta_2 wrapped to [-pi/2, pi/2).
        beta0 selects one of the two hypotheses of eq. 10.
    delta_prior : float
        delta is put on the branch whose first value is nearest this (rad); 0 = boresight.
    acceleration_model : bool
        Motion phase between chirps (3 beta_k - beta_{k-1}) / 4 (exact at constant acceleration)
        instead of the paper's beta_k / 2 (exact at constant velocity).
    extrapolate : bool
        Pick beta within pi/2 of 2 beta_{k-1} - beta_{k-2} (constant acceleration) instead of
        beta_{k-1} (the paper): the limit becomes a jerk instead of eq. 11's acceleration.
    beta_unwrapped : ndarray, optional
        Already unwrapped beta per chirp (NaN for the first two): skips the unwrapping.

    Returns
    -------
    Algorithm1Result

    References
    ----------
    DragonFly paper, Algorithm 1, eq. 7-11.
    """
    th = np.asarray(theta, dtype=float)
    tx = np.asarray(tx_index, dtype=int)
    k_n = th.size
    beta = np.full(k_n, np.nan)
    alpha = np.full(k_n, np.nan)
    delta = np.full(k_n, np.nan)
    prev = prev2 = None
    given = None if beta_unwrapped is None else np.asarray(beta_unwrapped, dtype=float)
    for k in range(2, k_n):
        b = _wrap_pi_f(th[k] - th[k - 2])
        if given is not None:
            b = float(given[k])
        elif prev is None:
            b = b if beta0 is None else nearest_branch(b, beta0)
        elif prev2 is not None and extrapolate:
            b = nearest_branch(b, 2.0 * prev - prev2)  # constant-acceleration prediction: limited by jerk
        else:
            b = nearest_branch(b, prev)  # the candidate less than pi/2 from its predecessor (eq. 11)
        beta[k] = b
        a = _wrap_pi_f(th[k] - th[k - 1])
        alpha[k] = a
        if prev is not None and acceleration_model:
            motion = (3.0 * b - prev) / 4.0
        else:
            motion = b / 2.0
        s = 1.0 if tx[k] == 1 else -1.0  # Tx1 after Tx0: alpha = E + motion; Tx0 after Tx1: alpha = -E + motion
        delta[k] = _wrap_pi_f(s * (a - motion))
        prev2, prev = prev, b
    ok = ~np.isnan(delta)
    if ok.any():
        d = delta[ok]
        un = np.unwrap(d, period=PI)
        un += PI * round((delta_prior - un[0]) / PI)
        delta[ok] = un
    sin_el = -delta * wavelength_m / (2 * PI * d_tx_m)
    vel = beta * wavelength_m / (8 * PI * tx_to_tx_s)
    return Algorithm1Result(beta=beta, alpha=alpha, delta=delta, sin_elevation=sin_el, velocity_mps=vel)


def resolve_velocity_ambiguity(t_s: np.ndarray, range_meas_m: np.ndarray, v_rel_mps: np.ndarray,
                               doppler_s: float, ambiguity_mps: float) -> tuple[int, float, float]:
    """The integer j making v = v_rel + j dv consistent with a sequence of Doppler-shifted ranges.

    The chirp measures r_k = R(t_k) + kappa v(t_k) (kappa = f_c / S, range-Doppler coupling) and
    R(t_k) = R_0 + integral of v. With v = v_rel + j dv,
    r_k - kappa v_rel,k - int v_rel = R_0 + j dv (t_k - t_0 + kappa): a straight-line fit gives j.

    Parameters
    ----------
    t_s, range_meas_m, v_rel_mps : ndarray, shape (K,)
        Chirp times (s), measured ranges (m) and the unwrapped-beta velocities (m/s).
    doppler_s : float
        kappa = f_c / S (s).
    ambiguity_mps : float
        dv (m/s).

    Returns
    -------
    j : int
        Velocity branch.
    j_real : float
        Unrounded estimate (a confidence indicator: near-half values are doubtful).
    r0_m : float
        Fitted range at t_s[0] without Doppler shift (m).
    """
    t = np.asarray(t_s, float) - float(t_s[0])
    v = np.asarray(v_rel_mps, float)
    integ = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    y = np.asarray(range_meas_m, float) - doppler_s * v - integ
    a = np.vstack([np.ones_like(t), ambiguity_mps * (t + doppler_s)]).T
    (r0, jr), *_ = np.linalg.lstsq(a, y, rcond=None)
    return int(round(jr)), float(jr), float(r0)


def resolve_branches(t_s: np.ndarray, range_meas_m: np.ndarray, v_rel_mps: np.ndarray, doppler_s: float,
                     ambiguity_mps: float, step_s: float) -> tuple[int, int, float]:
    """Velocity branch j and acceleration branch m of a beta sequence, from the ranges.

    The pi/2 rule of eq. 11 unwraps beta wrongly by pi on every chirp when the acceleration
    exceeds its limit; a constant acceleration a then shows as a - m * dv / T_C. With
    v = v_rel + j dv + m dv (t - t_0) / T_C the Doppler-shifted ranges obey
    r - kappa v_rel - int v_rel = R_0 + j dv (t + kappa) + m (dv / T_C) (t^2 / 2 + kappa t).

    Parameters
    ----------
    t_s, range_meas_m, v_rel_mps : ndarray
        Chirp times (s), measured ranges (m), velocities of the unwrapped beta (m/s).
    doppler_s : float
        kappa = f_c / S (s).
    ambiguity_mps : float
        dv = lambda / (8 T_C) (m/s).
    step_s : float
        T_C (s).

    Returns
    -------
    j, m : int
    r0_m : float
    """
    t = np.asarray(t_s, float) - float(t_s[0])
    v = np.asarray(v_rel_mps, float)
    integ = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    y = np.asarray(range_meas_m, float) - doppler_s * v - integ
    da = ambiguity_mps / step_s
    a = np.vstack([np.ones_like(t), ambiguity_mps * (t + doppler_s), da * (0.5 * t * t + doppler_s * t)]).T
    (_, _, mr), *_ = np.linalg.lstsq(a, y, rcond=None)
    m = int(round(mr))  # the acceleration branch is coarse (2 a_max apart): settle it first
    y = y - m * da * (0.5 * t * t + doppler_s * t)
    (r0, jr), *_ = np.linalg.lstsq(a[:, :2], y, rcond=None)
    return int(round(jr)), m, float(r0)


# ---------------------------------------------------------------------------------------------
# Kalman filters with explicit state (pure floats: a chirp lasts 3.4 ms, these run per tag)
# ---------------------------------------------------------------------------------------------
@dataclass
class RadialKalman:
    """Radial-motion Kalman filter, acceleration state-transition model (paper section 3.3).

    State x = [R (m), v (m/s), a (m/s^2)], covariance P (3x3 nested lists), white-jerk process
    noise of spectral density ``jerk_psd`` (m^2/s^5). Measurements: the Doppler-shifted range
    R + kappa v, and the unwrapped velocity-induced phase (4 pi / lambda)(v dt - a dt^2 / 2) over
    the last dt seconds. Pure Python floats: at 3 states this is several times faster than
    numpy's small-matrix calls, which matters at one update per tag per chirp.
    """

    x: list
    P: list
    t_s: float
    jerk_psd: float

    def predict(self, t_s: float) -> None:
        """Propagate the state to ``t_s`` (s) with the constant-acceleration model."""
        dt = t_s - self.t_s
        if dt == 0.0:
            return
        q = self.jerk_psd
        h2 = 0.5 * dt * dt
        x0, x1, x2 = self.x
        self.x = [x0 + dt * x1 + h2 * x2, x1 + dt * x2, x2]
        (a, b, c), (_, e, f), (_, _, i) = self.P  # symmetric
        # F P F' for F = [[1, dt, h2], [0, 1, dt], [0, 0, 1]], written out
        r0 = (a + dt * b + h2 * c, b + dt * e + h2 * f, c + dt * f + h2 * i)
        r1 = (b + dt * c, e + dt * f, f + dt * i)
        r2 = (c, f, i)
        p00 = r0[0] + dt * r0[1] + h2 * r0[2] + q * dt ** 5 / 20
        p01 = r0[1] + dt * r0[2] + q * dt ** 4 / 8
        p02 = r0[2] + q * dt ** 3 / 6
        p11 = r1[1] + dt * r1[2] + q * dt ** 3 / 3
        p12 = r1[2] + q * dt * dt / 2
        p22 = r2[2] + q * dt
        self.P = [[p00, p01, p02], [p01, p11, p12], [p02, p12, p22]]
        self.t_s = t_s

    def innovation(self, h: list, z: float, r: float) -> tuple[float, float]:
        """Innovation z - h x and its variance h P h' + r for a scalar measurement."""
        P = self.P
        ph = [P[0][0] * h[0] + P[0][1] * h[1] + P[0][2] * h[2], P[1][0] * h[0] + P[1][1] * h[1] + P[1][2] * h[2],
              P[2][0] * h[0] + P[2][1] * h[1] + P[2][2] * h[2]]
        x = self.x
        return z - (h[0] * x[0] + h[1] * x[1] + h[2] * x[2]), h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + r

    def update(self, h: list, z: float, r: float) -> float:
        """Scalar-measurement update; returns the normalised innovation squared."""
        P = self.P
        ph = [P[0][0] * h[0] + P[0][1] * h[1] + P[0][2] * h[2], P[1][0] * h[0] + P[1][1] * h[1] + P[1][2] * h[2],
              P[2][0] * h[0] + P[2][1] * h[1] + P[2][2] * h[2]]
        x = self.x
        s = h[0] * ph[0] + h[1] * ph[1] + h[2] * ph[2] + r
        y = z - (h[0] * x[0] + h[1] * x[1] + h[2] * x[2])
        k0, k1, k2 = ph[0] / s, ph[1] / s, ph[2] / s
        self.x = [x[0] + k0 * y, x[1] + k1 * y, x[2] + k2 * y]
        p01 = P[0][1] - 0.5 * (k0 * ph[1] + k1 * ph[0])  # symmetrized: keeps P a covariance
        p02 = P[0][2] - 0.5 * (k0 * ph[2] + k2 * ph[0])
        p12 = P[1][2] - 0.5 * (k1 * ph[2] + k2 * ph[1])
        p00 = P[0][0] - k0 * ph[0]
        p11 = P[1][1] - k1 * ph[1]
        p22 = P[2][2] - k2 * ph[2]
        self.P = [[p00 if p00 > 1e-12 else 1e-12, p01, p02],
                  [p01, p11 if p11 > 1e-12 else 1e-12, p12],
                  [p02, p12, p22 if p22 > 1e-12 else 1e-12]]
        return y * y / s


@dataclass
class ElevationKalman:
    """Elevation-phase Kalman filter, constant-velocity state-transition model (paper section 3.3).

    State x = [E (rad), dE/dt (rad/s)], covariance P (2x2 nested lists), white-acceleration
    process noise ``accel_psd`` (rad^2/s^3). Measurement: the unwrapped delta (rad).
    """

    x: list
    P: list
    t_s: float
    accel_psd: float

    def predict(self, t_s: float) -> None:
        """Propagate to ``t_s`` (s)."""
        dt = t_s - self.t_s
        if dt == 0.0:
            return
        q = self.accel_psd
        (p00, p01), (p10, p11) = self.P
        self.x = [self.x[0] + dt * self.x[1], self.x[1]]
        n00 = p00 + dt * (p10 + p01) + dt * dt * p11 + q * dt ** 3 / 3
        n01 = p01 + dt * p11 + q * dt * dt / 2
        n11 = p11 + q * dt
        self.P = [[n00, n01], [n01, n11]]
        self.t_s = t_s

    def likelihood(self, z: float, r: float) -> float:
        """Gaussian likelihood of a measurement z (rad) with variance r."""
        s = max(self.P[0][0] + r, 1e-12)
        return math.exp(-0.5 * (z - self.x[0]) ** 2 / s) / math.sqrt(2 * PI * s)

    def update(self, z: float, r: float) -> None:
        """Update with delta = z (rad), variance r (rad^2)."""
        (p00, p01), (p10, p11) = self.P
        s = p00 + r
        k0, k1 = p00 / s, p10 / s
        y = z - self.x[0]
        self.x = [self.x[0] + k0 * y, self.x[1] + k1 * y]
        q00, q01, q11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
        self.P = [[q00 if q00 > 1e-12 else 1e-12, q01], [q01, q11 if q11 > 1e-12 else 1e-12]]


@dataclass(frozen=True)
class ElevationConfig:
    """Settings of the elevation tracker (SI).

    Attributes
    ----------
    init_chirps : int
        Chirps collected before the velocity ambiguity (and so the hypothesis of eq. 10) is resolved
        (80: 0.55 s, long enough to average the range wobble of unresolved multipath).
    elevation_prior_deg : float
        Initial elevation is taken on the branch nearest this (deg): the tag must start within
        +-asin(lambda / (4 d_TX)) of it (+-7.2 deg for the paper's radar).
    range_sigma_m : float
        Range measurement noise at 20 dB per-channel SNR (m), scaled by 1/amplitude SNR; larger
        than the Cramer-Rao 4 mm (8 Rx, paper profile) to allow for multipath.
    phase_sigma_rad : float
        Radial-phase noise at 20 dB per-channel SNR (rad), scaled likewise (Cramer-Rao: 0.018 rad).
    range_floor_m, phase_floor_rad : float
        Lower limits of those noises (m, rad) at high SNR.
    jerk_psd : float
        Radial filter process noise (m^2/s^5).
    elevation_accel_psd : float
        Elevation filter process noise (rad^2/s^3).
    accel_threshold_mps2 : float or None
        Acceleration above which the beta choice goes to the hypothesis test; default half of eq. 11.
    max_gap_s : float
        A tag missing longer than this restarts the tracker.
    acceleration_model : bool
        Motion phase from the radial filter (constant acceleration) instead of beta/2.
    noise_adapt : float
        Forgetting factor of the adaptive measurement noise (innovation EWMA; ~1/noise_adapt chirps):
        multipath that the SNR does not show (an unresolved floor bounce) makes the filters smooth more.
    smooth_range : bool
        Report the radial filter's range (Doppler-free, smoothed with the phase-derived velocity)
        instead of each chirp's Doppler-corrected range.
    max_sin_elevation : float
        A track whose |sin(elevation)| exceeds this restarts (0.87: 60 deg).
    max_tangential_speed_mps : float
        Bound on the elevation filter's rate, as a speed across the line of sight (m/s).
    noisy_beta_gate_rad : float
        When the radial phase is noisier than pi/8 (median), beta innovations beyond this are not
        used (rad).
    max_range_innovation_m : float
        A track whose measured range departs this far from the radial filter's prediction restarts
        (a wrong velocity branch drifts by 0.23 m/s; multipath moves a chirp's range by ~0.15 m).
    """

    init_chirps: int = 80
    elevation_prior_deg: float = 0.0
    range_sigma_m: float = 0.01
    phase_sigma_rad: float = 0.03
    range_floor_m: float = 0.003
    phase_floor_rad: float = 0.01
    jerk_psd: float = 400.0
    elevation_accel_psd: float = 400.0
    accel_threshold_mps2: float | None = None
    max_gap_s: float = 0.1
    acceleration_model: bool = True
    noise_adapt: float = 0.05
    smooth_range: bool = True
    max_sin_elevation: float = 0.87
    max_range_innovation_m: float = 0.4
    max_tangential_speed_mps: float = 15.0
    noisy_beta_gate_rad: float = 1.0


@dataclass
class ElevationOutput:
    """One chirp's result from :class:`ElevationTracker`.

    Attributes
    ----------
    t_s : float
        Chirp time (s).
    sin_elevation : float
        sin(Phi) from the Tx pair (NaN if unknown).
    radial_velocity_mps : float
        Radial velocity (m/s).
    range_m : float
        Range (m): the radial filter's, or this chirp's Doppler-corrected r - kappa v.
    range_chirp_m : float
        This chirp's Doppler-corrected range r - kappa v (m).
    exception : bool
        True if the hypothesis test of section 3.3 chose beta on this chirp.
    index : int
        Caller's index of the chirp (to match the measurement).
    """

    t_s: float
    sin_elevation: float
    radial_velocity_mps: float
    range_m: float
    exception: bool
    index: int
    range_chirp_m: float = math.nan


@dataclass
class ElevationTracker:
    """Streaming elevation, radial velocity and Doppler-corrected range for one tag.

    Parameters
    ----------
    wavelength_m : float
        lambda_c = c / (f0 + B/2) (m).
    d_tx_m : float
        Height of Tx1 above Tx0 (m); 0 disables elevation (single Tx or horizontal Tx pair).
    tx_to_tx_s : float
        T_C (s).
    doppler_s : float
        Range-Doppler coupling kappa = f_c / S (s): a chirp measures R + kappa v.
    config : ElevationConfig

    Notes
    -----
    :meth:`update` returns a list: empty while the first ``init_chirps`` chirps are collected, then
    the results for all of them at once, then one per chirp.
    """

    wavelength_m: float
    d_tx_m: float
    tx_to_tx_s: float
    doppler_s: float
    config: ElevationConfig = field(default_factory=ElevationConfig)

    def __post_init__(self) -> None:
        self.reset()
        a_max = max_acceleration_mps2(299_792_458.0 / self.wavelength_m, self.tx_to_tx_s)
        self.accel_threshold = (self.config.accel_threshold_mps2 if self.config.accel_threshold_mps2 is not None
                                else 0.5 * a_max)
        self.dv = velocity_ambiguity_mps(self.wavelength_m, self.tx_to_tx_s)
        self.k_phase = 4 * PI / self.wavelength_m  # rad of round-trip phase per metre of range
        self.n_exceptions = 0
        self.n_restarts = 0
        self.noise_adapt = self.config.noise_adapt

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the track (after a gap)."""
        self.buffer: list[tuple] = []
        self.radial: RadialKalman | None = None
        self.elev: ElevationKalman | None = None
        self.last: dict[int, tuple[float, float]] = {}  # tx -> (t, theta) of the last chirp on that Tx
        self.prev: tuple[int, float, float] | None = None  # (tx, t, theta) of the previous chirp
        self.prev_beta_rate: float | None = None  # last unwrapped motion-only beta per second (rad/s)
        self.beta_hist: list[float] = []
        self.beta_noise_median = 0.0
        self.noise_beta = 0.0  # adaptive measurement-noise variances (rad^2, m^2, rad^2): multipath
        self.noise_range = 0.0
        self.noise_delta = 0.0
        self.last_t: float | None = None

    @property
    def initialized(self) -> bool:
        """True once the velocity branch is resolved."""
        return self.radial is not None

    def _sigmas(self, snr_db: float) -> tuple[float, float]:
        scale = 10 ** (-(snr_db - 20.0) / 20.0)
        # floors: model errors (tau^2, Doppler within the chirp, multipath) outlast any SNR, and keep
        # the filters' covariances well conditioned
        rs = self.config.range_sigma_m * scale
        ps = self.config.phase_sigma_rad * scale
        return (rs if rs > self.config.range_floor_m else self.config.range_floor_m,
                ps if ps > self.config.phase_floor_rad else self.config.phase_floor_rad)

    # -- initialisation ------------------------------------------------------------------------
    def _initialise(self) -> list[ElevationOutput]:
        buf = self.buffer
        t = np.array([b[0] for b in buf])
        tx = np.array([b[1] for b in buf])
        th = np.array([b[2] for b in buf])
        r = np.array([b[3] for b in buf])
        res = algorithm1(th, tx, self.wavelength_m, max(self.d_tx_m, 1e-9), self.tx_to_tx_s,
                         acceleration_model=self.config.acceleration_model)
        v_rel = res.velocity_mps
        ok = ~np.isnan(v_rel)
        tk = t[ok]
        steps = np.cumsum(ok) - 1
        _, m, _ = resolve_branches(tk, r[ok], v_rel[ok], self.doppler_s, self.dv, self.tx_to_tx_s)
        if abs(m) > 3:  # not a constant acceleration beyond eq. 11
            m = 0
        v_m = v_rel[ok] + m * self.dv * steps[ok]
        # beta_k is the mean velocity over [t_{k-2}, t_k]: move it to t_k with the local slope
        v_at = v_m + np.gradient(v_m, tk) * self.tx_to_tx_s if ok.sum() > 2 else v_m
        j, _, _ = resolve_velocity_ambiguity(tk, r[ok], v_at, self.doppler_s, self.dv)
        # v = v_rel + j dv (+ m dv per chirp): an odd j flips beta by pi, the other hypothesis of eq. 10
        beta_fixed = np.where(ok, res.beta + PI * (j + m * steps), np.nan)
        prior = -2 * PI * self.d_tx_m * math.sin(math.radians(self.config.elevation_prior_deg)) / self.wavelength_m
        res = algorithm1(th, tx, self.wavelength_m, max(self.d_tx_m, 1e-9), self.tx_to_tx_s, beta_unwrapped=beta_fixed,
                         delta_prior=prior, acceleration_model=self.config.acceleration_model)
        v = res.velocity_mps
        # beta_k is the mean velocity over [t_{k-2}, t_k], i.e. the velocity at t_{k-1}
        tc = t[ok] - self.tx_to_tx_s
        vi = np.interp(t, tc, v[ok])
        # the filter starts from the newest motion: a line through the last ~0.15 s of velocities
        last = slice(max(0, int(ok.sum()) - 22), None)
        line = np.polyfit((tc - t[-1])[last], v[ok][last], 1)
        acc, v_now = float(line[0]), float(line[1])
        # beyond the last beta (the newest chirp): extrapolate with the fitted acceleration
        after = t > tc[-1]
        vi[after] = v[ok][-1] + acc * (t[after] - tc[-1])
        rng = r - self.doppler_s * vi
        # range at the last chirp from a fit of the corrected ranges against the integrated velocity
        integ = np.concatenate([[0.0], np.cumsum(0.5 * (vi[1:] + vi[:-1]) * np.diff(t))])
        r_last = float(np.mean(rng - integ) + integ[-1])
        rs, ps = self._sigmas(float(np.median([b[4] for b in buf])))
        p0 = (rs / math.sqrt(len(buf))) ** 2 + 1e-6
        self.radial = RadialKalman(x=[r_last, v_now, acc], P=[[p0, 0.0, 0.0], [0.0, 0.02 ** 2, 0.0], [0.0, 0.0, 4.0]],
                                   t_s=float(t[-1]), jerk_psd=self.config.jerk_psd)
        d_ok = ~np.isnan(res.delta)
        e_last = float(res.delta[d_ok][-1]) if d_ok.any() else prior
        e_rate = (float(np.polyfit(t[d_ok][-22:], res.delta[d_ok][-22:], 1)[0]) if d_ok.sum() > 3 else 0.0)
        self.elev = ElevationKalman(x=[e_last, e_rate], P=[[ps ** 2 * 2, 0.0], [0.0, 4.0]],
                                    t_s=float(t[-1]), accel_psd=self.config.elevation_accel_psd)
        self.prev_beta_rate = self.k_phase * v_now
        self.last = {}
        for b in buf:
            self.last[b[1]] = (b[0], b[2])
        self.prev = (buf[-1][1], buf[-1][0], buf[-1][2])
        out = []
        for i, b in enumerate(buf):
            se = float(res.sin_elevation[i]) if self.d_tx_m > 0 and not np.isnan(res.sin_elevation[i]) else math.nan
            out.append(ElevationOutput(t_s=b[0], sin_elevation=se, radial_velocity_mps=float(vi[i]),
                                       range_m=float(rng[i]), exception=False, index=b[5],
                                       range_chirp_m=float(rng[i])))
        # the first two chirps have no delta: reuse the first available value
        first = next((o.sin_elevation for o in out if not math.isnan(o.sin_elevation)), math.nan)
        for o in out:
            if math.isnan(o.sin_elevation):
                o.sin_elevation = first
            else:
                break
        self.buffer = []
        return out

    def flush(self) -> list[ElevationOutput]:
        """Release the chirps still buffered for initialisation (end of a capture or stream)."""
        if not self.buffer:
            return []
        if len(self.buffer) >= 6:
            return self._initialise()
        out = [ElevationOutput(t_s=b[0], sin_elevation=math.nan, radial_velocity_mps=math.nan, range_m=b[3],
                               exception=False, index=b[5], range_chirp_m=b[3]) for b in self.buffer]
        self.buffer = []
        return out

    # -- per chirp -----------------------------------------------------------------------------
    def update(self, t_s: float, tx_index: int, theta: float, range_meas_m: float, snr_db: float = 20.0,
               index: int = 0) -> list[ElevationOutput]:
        """Feed one chirp's measurement.

        Parameters
        ----------
        t_s : float
            Chirp time (s).
        tx_index : int
            Tx of the chirp (0 or 1).
        theta : float
            Radial phase (phase_up - phase_lo) / 2, Tx calibration removed (rad, mod pi).
        range_meas_m : float
            Range from half the peak difference, Doppler-shifted (m).
        snr_db : float
            Post-FFT SNR of the weaker peak (dB), to weight the measurement.
        index : int
            Caller's index, returned with the output.

        Returns
        -------
        list of ElevationOutput
        """
        pending: list[ElevationOutput] = []
        if self.last_t is not None and not (0.0 <= t_s - self.last_t <= self.config.max_gap_s):
            # a gap (or time running backwards: a new stream) ends the track
            pending = self.flush()
            self.reset()
        self.last_t = t_s
        if not self.initialized:
            self.buffer.append((t_s, int(tx_index), theta, range_meas_m, snr_db, index))
            if len(self.buffer) >= max(6, self.config.init_chirps):
                return pending + self._initialise()
            return pending
        o = self._step(t_s, int(tx_index), theta, range_meas_m, snr_db, index)
        return pending if o is None else pending + [o]

    def _step(self, t: float, tx: int, theta: float, r_meas: float, snr_db: float, index: int) -> ElevationOutput | None:
        kf, ef = self.radial, self.elev
        rs, ps = self._sigmas(snr_db)
        kf.predict(t)
        ef.predict(t)
        exception = False
        same = self.last.get(tx)
        if same is not None:
            dt = t - same[0]
            h = [0.0, self.k_phase * dt, -0.5 * self.k_phase * dt * dt]
            # Tx1's beta also holds the elevation change E(t) - E(t - dt) (a few mrad for a drone); like
            # Algorithm 1 it is not corrected: feeding the elevation filter's rate back into the radial
            # filter closes a loop between the two filters.
            e_term = 0.0
            pred_kf = h[1] * kf.x[1] + h[2] * kf.x[2] + e_term
            raw = _wrap_pi_f(theta - same[1])
            r_beta = 2 * ps * ps
            if self.noise_beta > r_beta:
                r_beta = self.noise_beta
            b_kf = nearest_branch(raw, pred_kf)
            cands = [b_kf]
            # phase noise beyond ~pi/8 (unresolved multipath; judged on the median |innovation|, which
            # an acceleration spike does not move): one chirp cannot tell the branches apart
            noisy = self.beta_noise_median > PI / 8
            if self.prev_beta_rate is not None and not noisy:
                # the paper's rule: the candidate within pi/2 of its predecessor
                b_paper = nearest_branch(raw, self.prev_beta_rate * dt + e_term)
                if b_paper != b_kf:
                    cands.append(b_paper)
            # acceleration implied by the innovation: dv = (b - pred) / (k dt) accrued over ~T_C
            a_implied = abs(b_kf - pred_kf) / (self.k_phase * dt * self.tx_to_tx_s)
            if len(cands) == 1 and a_implied > self.accel_threshold and not noisy:
                cands.append(b_kf + (PI if b_kf < pred_kf else -PI))
            b = b_kf
            if len(cands) > 1 and self.d_tx_m > 0 and self.prev is not None:
                # section 3.3: score each hypothesis by its radial velocity (radial filter, widened
                # by the acceleration it would take) and by the elevation it implies (elevation filter)
                exception = True
                self.n_exceptions += 1
                _, s_b = kf.innovation(h, b_kf, r_beta)
                s_b += (self.k_phase * dt * self.tx_to_tx_s * self.accel_threshold) ** 2
                best_l = -1.0
                for c in cands:
                    l_r = math.exp(-0.5 * (c - pred_kf) ** 2 / s_b)
                    d_cand = self._delta(tx, t, theta, kf, c - e_term)
                    l_e = (ef.likelihood(nearest_branch(d_cand, ef.x[0]), max(3 * ps * ps, self.noise_delta))
                           if d_cand is not None else 1.0)
                    if l_r * l_e > best_l:
                        b, best_l = c, l_r * l_e
                if b != b_kf:  # the radial filter was wrong: let it follow the chosen branch
                    dv = (b - pred_kf) / (self.k_phase * dt)
                    kf.P[1][1] += dv * dv
                    kf.P[2][2] += (dv / self.tx_to_tx_s) ** 2
            y, s_pred = kf.innovation(h, b - e_term, 0.0)
            self.noise_beta = self._adapt(self.noise_beta, y, s_pred, (PI / 2) ** 2)
            hist = self.beta_hist
            hist.append(abs(y))
            if len(hist) > 21:
                del hist[0]
            self.beta_noise_median = sorted(hist)[len(hist) // 2] * 1.4826
            # in that noise, a beta near the ambiguity (|innovation| > gate) is as likely on the wrong
            # branch as on the right one: the filter coasts instead of half-following it
            if not (noisy and abs(y) > self.config.noisy_beta_gate_rad):
                kf.update(h, b - e_term, r_beta)
            self.prev_beta_rate = (b - e_term) / dt
        hr = [1.0, self.doppler_s, 0.0]
        y, s_pred = kf.innovation(hr, r_meas, 0.0)
        diverged = abs(y) > self.config.max_range_innovation_m
        self.noise_range = self._adapt(self.noise_range, y, s_pred, 0.09)
        kf.update(hr, r_meas, rs * rs if rs * rs > self.noise_range else self.noise_range)
        se = math.nan
        if self.d_tx_m > 0:
            d = self._delta(tx, t, theta, kf, None)
            if d is not None:
                d = nearest_branch(d, ef.x[0])
                self.noise_delta = self._adapt(self.noise_delta, d - ef.x[0], ef.P[0][0], (PI / 2) ** 2)
                rd = 3 * ps * ps
                ef.update(d, rd if rd > self.noise_delta else self.noise_delta)
                # the elevation cannot turn faster than the tag's tangential speed allows
                e_max = 2 * PI * self.d_tx_m / self.wavelength_m * self.config.max_tangential_speed_mps / max(kf.x[0], 0.5)
                if abs(ef.x[1]) > e_max:
                    ef.x[1] = e_max if ef.x[1] > 0 else -e_max
            se = -ef.x[0] * self.wavelength_m / (2 * PI * self.d_tx_m)
        self.last[tx] = (t, theta)
        self.prev = (tx, t, theta)
        v = kf.x[1]
        r_chirp = r_meas - self.doppler_s * v
        if abs(se) > self.config.max_sin_elevation or diverged:
            # the elevation track left the physical range, or the ranges no longer follow the
            # velocity (a run of branch slips): start again from this chirp
            self.n_restarts += 1
            self.reset()
            self.last_t = t
            self.buffer.append((t, tx, theta, r_meas, snr_db, index))  # reported after the new start
            return None
        return ElevationOutput(t_s=t, sin_elevation=se, radial_velocity_mps=v,
                               range_m=kf.x[0] if self.config.smooth_range else r_chirp,
                               exception=exception, index=index, range_chirp_m=r_chirp)

    def _adapt(self, current: float, innov: float, predicted_var: float, cap: float) -> float:
        """EWMA estimate of a measurement-noise variance from innovations (innov^2 - predicted)."""
        a = self.noise_adapt
        e = innov * innov
        e = (e if e < cap else cap) - predicted_var
        return (1 - a) * current + (a * e if e > 0.0 else 0.0)

    def _delta(self, tx: int, t: float, theta: float, kf: RadialKalman, beta: float | None) -> float | None:
        """delta (mod pi) from this chirp and the previous one on the other Tx."""
        if self.prev is None or self.prev[0] == tx:
            return None
        dt = t - self.prev[1]
        if beta is None:
            motion = self.k_phase * (kf.x[1] * dt - 0.5 * kf.x[2] * dt * dt)
        else:
            # motion between the two chirps implied by a candidate beta over the same-Tx interval
            same = self.last.get(tx)
            dts = t - same[0] if same is not None else 2 * dt
            motion = beta * dt / dts + self.k_phase * 0.5 * kf.x[2] * dt * (dts - dt)
        a = _wrap_pi_f(theta - self.prev[2])
        s = 1.0 if tx == 1 else -1.0
        return _wrap_pi_f(s * (a - motion))
