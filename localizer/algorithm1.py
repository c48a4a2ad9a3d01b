"""Algorithm 1 of the paper (pure): elevation and radial velocity from the radial phases of time-divided MIMO chirps.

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
the paper's radar; eq. 9 gives the same modulus at the paper's carrier f0,
:func:`firmware_config.radar.velocity_ambiguity_mps`), and the chirp's range is Doppler-shifted by
v f_c / S (range-Doppler coupling of a 3.4 ms chirp: 0.33 m per m/s). The ranges of the first
chirps settle the hypothesis -- and the integer velocity ambiguity -- because only the right
velocity makes the measured ranges follow the integrated velocity
(:func:`resolve_velocity_ambiguity`, :func:`resolve_branches`).

The streaming tracker that uses these (Kalman filters, section 3.3 exception handling) is
:mod:`localizer.elevation`; the filters themselves are :mod:`localizer.kalman`.

References
----------
DragonFly paper, section 3.2 (eq. 4-11, Algorithm 1, Figures 3-4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PI = math.pi


def wrap_pi(x: float) -> float:
    """Wrap a phase known modulo pi to [-pi/2, pi/2) (rad; a Python float, for the per-chirp path)."""
    return (x + PI / 2) % PI - PI / 2


def nearest_branch(meas: float, pred: float, period: float = PI) -> float:
    """The value meas + m * period (integer m) nearest to ``pred``."""
    return meas + period * round((pred - meas) / period)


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
        lambda beta / (8 pi T_C) (m/s), up to multiples of lambda / (8 T_C).
    """

    beta: np.ndarray
    alpha: np.ndarray
    delta: np.ndarray
    sin_elevation: np.ndarray
    velocity_mps: np.ndarray


def algorithm1(theta: np.ndarray, tx_index: np.ndarray, wavelength_m: float, d_tx_m: float, tx_to_tx_s: float,
               *, beta0: float | None = None, delta_prior: float = 0.0, acceleration_model: bool = True,
               extrapolate: bool = False, beta_unwrapped: np.ndarray | None = None,
               robust_gaps: bool = False, compiled: bool = False) -> Algorithm1Result:
    """The paper's Algorithm 1 on a sequence of radial phases of alternating Tx chirps.

    Parameters
    ----------
    theta : ndarray, shape (K,)
        Radial phases phi_R,k (rad, mod pi) of consecutive chirps, T_C apart; NaN marks a rejected
        chirp (no beta or delta uses it).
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
        Already unwrapped beta per chirp (NaN for the first two): skips the unwrapping; NaN entries
        get no delta.
    robust_gaps : bool
        Unwrap a beta that follows a rejected chirp (NaN phase) against the median of the last three
        betas about their median increment instead of the last beta (the pi/2 rule is unchanged
        between consecutive chirps). One chirp whose radial phase is off by e (a disturbed sideband
        pair the power-balance gate let through) spoils beta_k by +e and beta_{k+2} by -e; with the
        chirp between them rejected, the plain rule compares the two (2e apart) and slips a velocity
        branch once e > pi/4.
    compiled : bool
        Run the chirp loop compiled (:func:`localizer.track_kernels.algorithm1_loop`, numba: the
        same operations, ~20x faster; the elevation tracker's start-up uses it); False: this
        function's Python loop, the reference.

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
    if compiled:
        from .track_kernels import algorithm1_loop
        th_c = np.ascontiguousarray(th)  # one specialization of the kernel
        algorithm1_loop(th_c, np.ascontiguousarray(tx, dtype=np.int64),
                        th_c if given is None else np.ascontiguousarray(given), given is not None,
                        0.0 if beta0 is None else float(beta0), beta0 is not None, bool(acceleration_model),
                        bool(extrapolate), bool(robust_gaps), beta, alpha, delta)
        return _finish(beta, alpha, delta, delta_prior, wavelength_m, d_tx_m, tx_to_tx_s)
    incs: list[float] = []  # per-chirp increments between consecutive accepted betas
    hist: list[tuple[int, float]] = []  # the last accepted (chirp, beta)
    for k in range(2, k_n):
        if math.isnan(th[k]) or math.isnan(th[k - 2]) or (given is not None and math.isnan(given[k])):
            continue  # a rejected chirp (NaN phase): no beta; the unwrapping goes on from the last one
        b = wrap_pi(th[k] - th[k - 2])
        if given is not None:
            b = float(given[k])
        elif prev is None:
            b = b if beta0 is None else nearest_branch(b, beta0)
        elif prev2 is not None and extrapolate:
            b = nearest_branch(b, 2.0 * prev - prev2)  # constant-acceleration prediction: limited by jerk
        elif robust_gaps and hist[-1][0] != k - 1 and len(hist) >= 3:
            # across a rejected chirp: the reference is the last three betas' median about the median
            # increment, not the last beta (a phase spoilt by +e makes beta_k + e and beta_{k+2} - e)
            inc = float(np.median(incs[-3:]))
            ref = float(np.median([bj - inc * kj for kj, bj in hist[-3:]]))
            b = nearest_branch(b, ref + inc * (k - 1))
        else:
            b = nearest_branch(b, prev)  # the candidate less than pi/2 from its predecessor (eq. 11)
        if hist:
            incs.append((b - hist[-1][1]) / (k - hist[-1][0]))
        hist.append((k, b))
        del hist[:-3], incs[:-3]
        beta[k] = b
        if math.isnan(th[k - 1]):
            prev2, prev = prev, b
            continue
        a = wrap_pi(th[k] - th[k - 1])
        alpha[k] = a
        if prev is not None and acceleration_model:
            motion = (3.0 * b - prev) / 4.0
        else:
            motion = b / 2.0
        s = 1.0 if tx[k] == 1 else -1.0  # Tx1 after Tx0: alpha = E + motion; Tx0 after Tx1: alpha = -E + motion
        delta[k] = wrap_pi(s * (a - motion))
        prev2, prev = prev, b
    return _finish(beta, alpha, delta, delta_prior, wavelength_m, d_tx_m, tx_to_tx_s)


def _finish(beta: np.ndarray, alpha: np.ndarray, delta: np.ndarray, delta_prior: float, wavelength_m: float,
            d_tx_m: float, tx_to_tx_s: float) -> Algorithm1Result:
    """Unwrap delta onto the branch nearest ``delta_prior``; elevation and velocity (end of :func:`algorithm1`)."""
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
