"""Compiled tracking half of :meth:`localizer.pipeline.Localizer.process_block` (numba).

After the peak fit, a block of chirps was tracked one (chirp, tag) at a time in Python: the
layout corrections, :meth:`localizer.elevation.ElevationTracker.update` with its two Kalman filters,
the virtual-array azimuth, the position solve and the fix columns -- ~0.2 ms per chirp for 4 tags,
a third of the batched pipeline (issue 16 item 6, docs/localizer.md "Speed"). Three kernels do that
arithmetic on explicit state arrays, one call each per block:

* :func:`prepare_block`: per tag, the modulation-frequency EWMA, the start-up direction and the
  Tx-phase move to the reference column (:meth:`localizer.array_geometry.TagArrayState.tx_phase`),
  i.e. what the pipeline hands the elevation tracker;
* :func:`run_elevation`: the tracker's steady-state step (:meth:`ElevationTracker._step`) over one
  tag's chirps of the block, state packed as in :func:`pack_tracker`; it returns to Python on every
  rare event -- a gap, a running-bias alarm (the branch re-check), a restart -- *before* changing
  any state for that chirp, and the Python reference then handles the chirp; the start-up
  (:meth:`ElevationTracker._initialise`, its numeric core compiled in :mod:`localizer.startup_kernels`)
  and flush are Python's;
* :func:`fix_columns`: the virtual-array azimuth (:meth:`TagArrayState.pair_u`, :func:`combine_u`),
  the position solve (:func:`localizer.tracker.solve_positions`) and the angles and sigmas of the
  fixes.

The Python code stays the reference (the live path, one chirp per call, still runs it): these
kernels are the same operations in the same order on IEEE doubles (no fastmath; powers through
``pow`` as CPython computes ``x ** n``, the exponents passed at run time so that LLVM does not fold
them into products), so the fixes equal the reference's (``tests/test_track_kernels.py``,
``tests/test_pipeline_equality.py``). Run-time flags are arguments, never literals, so each kernel
compiles once (cached on disk).

References
----------
DragonFly paper, section 3.2 (Algorithm 1) and section 3.3 (the Kalman filters and the exception
hypotheses); :mod:`localizer.elevation`, :mod:`localizer.kalman`, :mod:`localizer.array_geometry`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as the Python reference
_HELP = dict(_JIT, no_cpython_wrapper=True)  # called from the kernels only: no Python wrapper to compile
PI = math.pi

# -- packed elevation-tracker state (float64 vector), see pack_tracker -----------------------------
KX = 0  # radial filter x[0:3]
KP = 3  # radial filter P, 3x3 row-major (9)
KT = 12  # radial filter time
EX = 13  # elevation filter x[0:2]
EP = 15  # elevation filter P, 2x2 row-major (4)
ET = 19  # elevation filter time
LAST = 20  # per role r: LAST + 3 r = (has, t, theta)
PREV = 26  # (has, tx, t, theta)
PBR = 30  # (has, prev_beta_rate)
BNM, NB, NR, ND, IM, IN = 32, 33, 34, 35, 36, 37  # beta noise median, noise beta/range/delta, innov mean, n
LT = 38  # (has, last_t)
NEXC = 40  # exceptions counted by the kernel
HN = 41  # entries of the beta-noise history
N_STATE = 42
N_HIST = 21

# -- parameters (float64 vector), see tracker_params ------------------------------------------------
(C_K, C_TC, C_ATH, C_DTX, C_LAM, C_DOP, C_NA, C_GATE, C_MRI, C_CS, C_CF, C_MTS, C_MSE, C_SMOOTH, C_GAP,
 C_RS, C_PS, C_RF, C_PF, C_JERK, C_EPSD, C_TWO, C_THREE, C_FOUR, C_FIVE) = range(25)
N_PARAMS = 25


def tracker_params(trk) -> np.ndarray:
    """The parameters of :func:`run_elevation` for an initialised :class:`ElevationTracker` ``trk``."""
    c = trk.config
    p = np.empty(N_PARAMS)
    p[:] = (trk.k_phase, trk.tx_to_tx_s, trk.accel_threshold, trk.d_tx_m, trk.wavelength_m, trk.doppler_s,
            trk.noise_adapt, c.noisy_beta_gate_rad, c.max_range_innovation_m, c.consistency_sigmas,
            c.consistency_floor_m, c.max_tangential_speed_mps, c.max_sin_elevation, float(bool(c.smooth_range)),
            c.max_gap_s, c.range_sigma_m, c.phase_sigma_rad, c.range_floor_m, c.phase_floor_rad,
            trk.radial.jerk_psd, trk.elev.accel_psd, 2.0, 3.0, 4.0, 5.0)
    return p


def pack_tracker(trk, s: np.ndarray, hist: np.ndarray) -> None:
    """Copy an initialised :class:`ElevationTracker`'s state into ``s`` (N_STATE) and ``hist`` (N_HIST)."""
    kf, ef = trk.radial, trk.elev
    last = [0.0] * 6
    for r, (t, th) in trk.last.items():
        last[3 * r:3 * r + 3] = (1.0, t, th)
    prev, pbr, lt, h = trk.prev, trk.prev_beta_rate, trk.last_t, trk.beta_hist
    # one list in the layout of the KX... constants, copied at once
    s[:] = (list(kf.x) + kf.P[0] + kf.P[1] + kf.P[2] + [kf.t_s] + list(ef.x) + ef.P[0] + ef.P[1] + [ef.t_s] + last
            + ([0.0, 0.0, 0.0, 0.0] if prev is None else [1.0, prev[0], prev[1], prev[2]])
            + ([0.0, 0.0] if pbr is None else [1.0, pbr])
            + [trk.beta_noise_median, trk.noise_beta, trk.noise_range, trk.noise_delta, trk.innov_mean, trk.innov_n]
            + ([0.0, 0.0] if lt is None else [1.0, lt]) + [0.0, len(h)])
    hist[:len(h)] = h


def unpack_tracker(trk, s: np.ndarray, hist: np.ndarray) -> None:
    """Write the state of ``s``/``hist`` back into ``trk`` (the inverse of :func:`pack_tracker`)."""
    v = s.tolist()
    kf, ef = trk.radial, trk.elev
    kf.x = v[KX:KX + 3]
    kf.P = [v[KP:KP + 3], v[KP + 3:KP + 6], v[KP + 6:KP + 9]]
    kf.t_s = v[KT]
    ef.x = v[EX:EX + 2]
    ef.P = [v[EP:EP + 2], v[EP + 2:EP + 4]]
    ef.t_s = v[ET]
    trk.last = {r: (v[LAST + 3 * r + 1], v[LAST + 3 * r + 2]) for r in (0, 1) if v[LAST + 3 * r]}
    trk.prev = (int(v[PREV + 1]), v[PREV + 2], v[PREV + 3]) if v[PREV] else None
    trk.prev_beta_rate = v[PBR + 1] if v[PBR] else None
    trk.beta_noise_median, trk.noise_beta, trk.noise_range, trk.noise_delta = v[BNM], v[NB], v[NR], v[ND]
    trk.innov_mean, trk.innov_n = v[IM], int(v[IN])
    trk.last_t = v[LT + 1] if v[LT] else None
    trk.n_exceptions += int(v[NEXC])
    s[NEXC] = 0.0
    trk.beta_hist = hist[:int(v[HN])].tolist()


@njit(**_HELP)
def _wrap_pi(x):
    return (x + PI / 2) % PI - PI / 2


@njit(**_HELP)
def _nearest(meas, pred):
    return meas + PI * np.rint((pred - meas) / PI)


@njit(**_HELP)
def _hist_sort(hist, srt, n):
    """srt[:n] = sorted(hist[:n]) by insertion sort (np.sort costs seconds to compile); srt[N_HIST] = 1.0 if
    no value is NaN (the copy can then be kept sorted incrementally, :func:`_hist_push`), else 0.0."""
    ok = 1.0
    for i in range(n):
        v = hist[i]
        if math.isnan(v):
            ok = 0.0
        j = i
        while j > 0 and srt[j - 1] > v:
            srt[j] = srt[j - 1]
            j -= 1
        srt[j] = v
    srt[N_HIST] = ok


@njit(**_HELP)
def _hist_push(hist, srt, n, value):
    """Append ``value`` to the beta-noise history hist[:n] (the last N_HIST) and return (n, sorted(hist)[n // 2]).

    ``srt`` (N_HIST + 1) holds a sorted copy of the history, valid while srt[N_HIST] = 1: the oldest
    value is removed from it and the new one inserted (the same multiset, so the same order
    statistic as sorting the history each chirp); otherwise it is rebuilt by :func:`_hist_sort`.
    """
    full = n == N_HIST
    old = hist[0]
    if full:
        for j in range(N_HIST - 1):
            hist[j] = hist[j + 1]
        hist[N_HIST - 1] = value
    else:
        hist[n] = value
        n += 1
    keep = srt[N_HIST] != 0.0 and not math.isnan(value)
    if keep and full:
        p = -1
        for i in range(N_HIST):
            if srt[i] == old:
                p = i
                break
        if p < 0:
            keep = False
        else:
            for i in range(p, N_HIST - 1):
                srt[i] = srt[i + 1]
    if keep:
        j = n - 1
        while j > 0 and srt[j - 1] > value:
            srt[j] = srt[j - 1]
            j -= 1
        srt[j] = value
    else:
        _hist_sort(hist, srt, n)
    return n, srt[n // 2]


@njit(**_HELP)
def _adapt(cur, innov, pv, cap, a):
    e = innov * innov
    e = (e if e < cap else cap) - pv
    return (1 - a) * cur + (a * e if e > 0.0 else 0.0)


@njit(**_HELP)
def _kf_innovation(s, h0, h1, h2, z, r):
    """RadialKalman.innovation: (z - h x, h P h' + r)."""
    ph0 = s[KP] * h0 + s[KP + 1] * h1 + s[KP + 2] * h2
    ph1 = s[KP + 3] * h0 + s[KP + 4] * h1 + s[KP + 5] * h2
    ph2 = s[KP + 6] * h0 + s[KP + 7] * h1 + s[KP + 8] * h2
    return z - (h0 * s[KX] + h1 * s[KX + 1] + h2 * s[KX + 2]), h0 * ph0 + h1 * ph1 + h2 * ph2 + r


@njit(**_HELP)
def _kf_update(s, h0, h1, h2, z, r):
    """RadialKalman.update, operation for operation."""
    ph0 = s[KP] * h0 + s[KP + 1] * h1 + s[KP + 2] * h2
    ph1 = s[KP + 3] * h0 + s[KP + 4] * h1 + s[KP + 5] * h2
    ph2 = s[KP + 6] * h0 + s[KP + 7] * h1 + s[KP + 8] * h2
    sv = h0 * ph0 + h1 * ph1 + h2 * ph2 + r
    y = z - (h0 * s[KX] + h1 * s[KX + 1] + h2 * s[KX + 2])
    k0, k1, k2 = ph0 / sv, ph1 / sv, ph2 / sv
    s[KX], s[KX + 1], s[KX + 2] = s[KX] + k0 * y, s[KX + 1] + k1 * y, s[KX + 2] + k2 * y
    p01 = s[KP + 1] - 0.5 * (k0 * ph1 + k1 * ph0)
    p02 = s[KP + 2] - 0.5 * (k0 * ph2 + k2 * ph0)
    p12 = s[KP + 5] - 0.5 * (k1 * ph2 + k2 * ph1)
    p00 = s[KP] - k0 * ph0
    p11 = s[KP + 4] - k1 * ph1
    p22 = s[KP + 8] - k2 * ph2
    s[KP], s[KP + 1], s[KP + 2] = (p00 if p00 > 1e-12 else 1e-12), p01, p02
    s[KP + 3], s[KP + 4], s[KP + 5] = p01, (p11 if p11 > 1e-12 else 1e-12), p12
    s[KP + 6], s[KP + 7], s[KP + 8] = p02, p12, (p22 if p22 > 1e-12 else 1e-12)


@njit(**_HELP)
def _kf_predict(s, t, c):
    """RadialKalman.predict."""
    dt = t - s[KT]
    if dt == 0.0:
        return
    q = c[C_JERK]
    h2 = 0.5 * dt * dt
    x0, x1, x2 = s[KX], s[KX + 1], s[KX + 2]
    s[KX], s[KX + 1], s[KX + 2] = x0 + dt * x1 + h2 * x2, x1 + dt * x2, x2
    a, b, cc, e, f, i = s[KP], s[KP + 1], s[KP + 2], s[KP + 4], s[KP + 5], s[KP + 8]
    r00, r01, r02 = a + dt * b + h2 * cc, b + dt * e + h2 * f, cc + dt * f + h2 * i
    r11, r12 = e + dt * f, f + dt * i
    r22 = i
    p00 = r00 + dt * r01 + h2 * r02 + q * dt ** c[C_FIVE] / 20
    p01 = r01 + dt * r02 + q * dt ** c[C_FOUR] / 8
    p02 = r02 + q * dt ** c[C_THREE] / 6
    p11 = r11 + dt * r12 + q * dt ** c[C_THREE] / 3
    p12 = r12 + q * dt * dt / 2
    p22 = r22 + q * dt
    s[KP], s[KP + 1], s[KP + 2] = p00, p01, p02
    s[KP + 3], s[KP + 4], s[KP + 5] = p01, p11, p12
    s[KP + 6], s[KP + 7], s[KP + 8] = p02, p12, p22
    s[KT] = t


@njit(**_HELP)
def _ef_predict(s, t, c):
    """ElevationKalman.predict."""
    dt = t - s[ET]
    if dt == 0.0:
        return
    q = c[C_EPSD]
    p00, p01, p10, p11 = s[EP], s[EP + 1], s[EP + 2], s[EP + 3]
    s[EX] = s[EX] + dt * s[EX + 1]
    n00 = p00 + dt * (p10 + p01) + dt * dt * p11 + q * dt ** c[C_THREE] / 3
    n01 = p01 + dt * p11 + q * dt * dt / 2
    n11 = p11 + q * dt
    s[EP], s[EP + 1], s[EP + 2], s[EP + 3] = n00, n01, n01, n11
    s[ET] = t


@njit(**_HELP)
def _ef_likelihood(s, z, r, c):
    v = s[EP] + r
    v = v if v > 1e-12 else 1e-12  # max(P00 + r, 1e-12)
    return math.exp(-0.5 * (z - s[EX]) ** c[C_TWO] / v) / math.sqrt(2 * PI * v)


@njit(**_HELP)
def _ef_update(s, z, r):
    p00, p01, p10, p11 = s[EP], s[EP + 1], s[EP + 2], s[EP + 3]
    sv = p00 + r
    k0, k1 = p00 / sv, p10 / sv
    y = z - s[EX]
    s[EX], s[EX + 1] = s[EX] + k0 * y, s[EX + 1] + k1 * y
    q00, q01, q11 = p00 - k0 * p00, p01 - k0 * p01, p11 - k1 * p01
    s[EP], s[EP + 1], s[EP + 2], s[EP + 3] = (q00 if q00 > 1e-12 else 1e-12), q01, q01, (q11 if q11 > 1e-12 else 1e-12)


@njit(**_HELP)
def _delta(s, tx, t, theta, beta, c):
    """ElevationTracker._delta (beta NaN: None); (value, valid)."""
    if s[PREV] == 0.0 or int(s[PREV + 1]) == tx:
        return 0.0, False
    dt = t - s[PREV + 2]
    if math.isnan(beta):
        motion = c[C_K] * (s[KX + 1] * dt - 0.5 * s[KX + 2] * dt * dt)
    else:
        if s[LAST + 3 * tx] != 0.0:
            dts = t - s[LAST + 3 * tx + 1]
        else:
            dts = 2 * dt
        motion = beta * dt / dts + c[C_K] * 0.5 * s[KX + 2] * dt * (dts - dt)
    a = _wrap_pi(theta - s[PREV + 3])
    sg = 1.0 if tx == 1 else -1.0
    return _wrap_pi(sg * (a - motion)), True


@njit(**_HELP)
def _step(s, hist, srt, c, t, tx, theta, r_meas, snr_db, out):
    """ElevationTracker._step on the packed state; False (state partly changed) where Python must decide.

    ``out`` receives (sin_el, v, range, exception, range_chirp, sigma_sin); ``srt`` is the sorted copy of
    ``hist`` (:func:`_hist_push`).
    """
    scale = 10.0 ** (-(snr_db - 20.0) / 20.0)
    rs = c[C_RS] * scale
    ps = c[C_PS] * scale
    rs = rs if rs > c[C_RF] else c[C_RF]
    ps = ps if ps > c[C_PF] else c[C_PF]
    _kf_predict(s, t, c)
    _ef_predict(s, t, c)
    kph, tc, ath = c[C_K], c[C_TC], c[C_ATH]
    two = c[C_TWO]
    exception = False
    if s[LAST + 3 * tx] != 0.0:
        dt = t - s[LAST + 3 * tx + 1]
        h0, h1, h2 = 0.0, kph * dt, -0.5 * kph * dt * dt
        e_term = 0.0
        pred_kf = h1 * s[KX + 1] + h2 * s[KX + 2] + e_term
        raw = _wrap_pi(theta - s[LAST + 3 * tx + 2])
        r_beta = 2 * ps * ps
        if s[NB] > r_beta:
            r_beta = s[NB]
        b_kf = _nearest(raw, pred_kf)
        n_c = 1
        c1 = 0.0
        noisy = s[BNM] > PI / 8
        if s[PBR] != 0.0 and not noisy:
            b_paper = _nearest(raw, s[PBR + 1] * dt + e_term)
            if b_paper != b_kf:
                c1 = b_paper
                n_c = 2
        a_implied = abs(b_kf - pred_kf) / (kph * dt * tc)
        if n_c == 1 and a_implied > ath and not noisy:
            c1 = b_kf + (PI if b_kf < pred_kf else -PI)
            n_c = 2
        b = b_kf
        if n_c > 1 and c[C_DTX] > 0 and s[PREV] != 0.0:
            exception = True
            s[NEXC] += 1.0
            _, s_b = _kf_innovation(s, h0, h1, h2, b_kf, r_beta)
            s_b += (kph * dt * tc * ath) ** two
            best_l = -1.0
            for ci in range(n_c):
                cand = b_kf if ci == 0 else c1
                l_r = math.exp(-0.5 * (cand - pred_kf) ** two / s_b)
                d_cand, ok = _delta(s, tx, t, theta, cand - e_term, c)
                if ok:
                    rv = 3 * ps * ps
                    rv = rv if rv >= s[ND] else s[ND]  # max(3 ps^2, noise_delta)
                    l_e = _ef_likelihood(s, _nearest(d_cand, s[EX]), rv, c)
                else:
                    l_e = 1.0
                if l_r * l_e > best_l:
                    b, best_l = cand, l_r * l_e
            if b != b_kf:
                dv = (b - pred_kf) / (kph * dt)
                s[KP + 4] += dv * dv
                s[KP + 8] += (dv / tc) ** two
        y, s_pred = _kf_innovation(s, h0, h1, h2, b - e_term, 0.0)
        s[NB] = _adapt(s[NB], y, s_pred, (PI / 2) ** 2, c[C_NA])
        n_h, med = _hist_push(hist, srt, int(s[HN]), abs(y))
        s[HN] = n_h
        s[BNM] = med * 1.4826  # sorted(hist)[n // 2]
        if not (noisy and abs(y) > c[C_GATE]):
            _kf_update(s, h0, h1, h2, b - e_term, r_beta)
        s[PBR], s[PBR + 1] = 1.0, (b - e_term) / dt
    dop = c[C_DOP]
    y, s_pred = _kf_innovation(s, 1.0, dop, 0.0, r_meas, 0.0)
    diverged = abs(y) > c[C_MRI]
    s[IM] += 0.1 * (y - s[IM])
    s[IN] += 1.0
    sig_mean = 0.23 * math.sqrt(s_pred + s[NR] + rs * rs)
    lim = c[C_CS] * sig_mean
    lim = lim if lim >= c[C_CF] else c[C_CF]  # max(cs sigma, floor)
    if s[IN] > 20 and abs(s[IM]) > lim:
        return False  # a running-bias alarm: the branch re-check is Python's
    s[NR] = _adapt(s[NR], y, s_pred, 0.09, c[C_NA])
    rr = rs * rs
    _kf_update(s, 1.0, dop, 0.0, r_meas, rr if rr > s[NR] else s[NR])
    se = np.nan
    dtx, lam = c[C_DTX], c[C_LAM]
    if dtx > 0:
        d, ok = _delta(s, tx, t, theta, np.nan, c)
        if ok:
            d = _nearest(d, s[EX])
            s[ND] = _adapt(s[ND], d - s[EX], s[EP], (PI / 2) ** 2, c[C_NA])
            rd = 3 * ps * ps
            _ef_update(s, d, rd if rd > s[ND] else s[ND])
            x0 = s[KX]
            e_max = 2 * PI * dtx / lam * c[C_MTS] / (x0 if x0 >= 0.5 else 0.5)
            if abs(s[EX + 1]) > e_max:
                s[EX + 1] = e_max if s[EX + 1] > 0 else -e_max
        se = -s[EX] * lam / (2 * PI * dtx)
    s[LAST + 3 * tx], s[LAST + 3 * tx + 1], s[LAST + 3 * tx + 2] = 1.0, t, theta
    s[PREV], s[PREV + 1], s[PREV + 2], s[PREV + 3] = 1.0, tx, t, theta
    v = s[KX + 1]
    r_chirp = r_meas - dop * v
    if abs(se) > c[C_MSE] or diverged:
        return False  # a restart: Python's
    out[0] = se
    out[1] = v
    out[2] = s[KX] if c[C_SMOOTH] != 0.0 else r_chirp
    out[3] = 1.0 if exception else 0.0
    out[4] = r_chirp
    out[5] = (math.sqrt(s[EP]) * lam / (2 * PI * dtx)) if dtx > 0 else np.nan
    return True


@njit(**_JIT)
def run_elevation(s, hist, c, t, role, theta, r_meas, snr_db, k0, out, valid):
    """ElevationTracker.update for chirps k0, k0+1, ... of one tag while no rare event occurs.

    Parameters
    ----------
    s, hist : ndarray
        Packed state of an initialised tracker (:func:`pack_tracker`), updated in place.
    c : ndarray
        :func:`tracker_params`.
    t, role, theta, r_meas, snr_db : ndarray, shape (K,)
        The tracker's inputs per chirp (s, 0/1, rad with NaN for a rejected chirp, m, dB).
    k0 : int
        First chirp to process.
    out : ndarray, shape (K, 6)
        Per processed chirp: sin elevation, velocity (m/s), range (m), exception, range of the
        chirp (m), sigma of sin elevation.
    valid : ndarray of bool, shape (K,)
        Set where a chirp produced an output.

    Returns
    -------
    int
        The first chirp not processed (K when all were): a gap, a bias alarm or a restart, which
        the Python reference handles from the state as it was before that chirp.
    """
    snap = np.empty(N_STATE)
    snap_h = np.empty(N_HIST)
    srt = np.empty(N_HIST + 1)  # the beta-noise history sorted (its median), kept up to date chirp by chirp (local:
    # a chirp handed back to Python leaves with the function)
    _hist_sort(hist, srt, int(s[HN]))
    n = t.size
    for k in range(k0, n):
        tk = t[k]
        if s[LT] != 0.0:
            gap = tk - s[LT + 1]
            if not (0.0 <= gap <= c[C_GAP]):
                return k
        if math.isnan(theta[k]):
            s[LT], s[LT + 1] = 1.0, tk
            valid[k] = False
            continue
        for j in range(N_STATE):
            snap[j] = s[j]
        for j in range(N_HIST):
            snap_h[j] = hist[j]
        s[LT], s[LT + 1] = 1.0, tk
        if not _step(s, hist, srt, c, tk, role[k], theta[k], r_meas[k], snr_db[k], out[k]):
            for j in range(N_STATE):
                s[j] = snap[j]
            for j in range(N_HIST):
                hist[j] = snap_h[j]
            return k
        valid[k] = True
    return n


@njit(**_JIT)
def prepare_block(det, u_axis, r_meas, theta, fmod, role, tx, tx_geo, centroid, lam, ax0, ax2, d_tx,
                  f_est, n_det, st_u, st_has_u, st_w, first, gain, theta_t, kind):
    """The pipeline's per-(chirp, tag) preparation for the elevation trackers, all tags of a block.

    Parameters
    ----------
    det : ndarray of bool, shape (B, T)
        Detected pairs.
    u_axis, r_meas, theta, fmod : ndarray, shape (B, T)
        Rx-axis direction cosine, range (m), radial phase with the Tx calibration removed (rad) and
        (f_up + f_lo) / 2 (Hz).
    role, tx : ndarray of int, shape (B,)
        Tx height role (0/1, -1 for an upper Tx without elevation) and Tx of each chirp.
    tx_geo : ndarray, shape (n_tx, 7)
        Per Tx: its position (3), its reference-column twin (3) and 1 if they differ (m).
    centroid : ndarray, shape (3,)
        Rx centroid (m).
    lam, ax0, ax2, d_tx : float
        lambda_c (m), the Rx axis's x and z components, the Tx height difference (m).
    f_est, n_det : ndarray, shape (T,)
        TagTracker f_mod_hz and n_detections, updated in place (:meth:`TagTracker.observe_fmod`).
    st_u, st_has_u, st_w : ndarray, shape (T,)
        TagArrayState u (valid where st_has_u), w; u updated in place for tags whose ``first`` is set.
    first : ndarray of bool, shape (T,)
        The tag has no fix yet (its direction is blended in from each chirp).
    gain : ndarray, shape (T,)
        TagArrayState gain.
    theta_t : ndarray, shape (B, T)
        Out: theta moved to the reference column (rad).
    kind : ndarray of int8, shape (B, T)
        Out: 0 no input for the tracker, 1 a measurement, 2 a disturbed pair (slot only); set
        beforehand to 2 where the pair is imbalanced, 1 elsewhere.
    """
    nb, nt = det.shape
    for ti in range(nt):
        for b in range(nb):
            if not det[b, ti]:
                kind[b, ti] = 0
                continue
            n_det[ti] += 1.0
            wgt = 1.0 / n_det[ti]
            wgt = wgt if wgt > 0.05 else 0.05  # max(0.05, 1 / n)
            f_est[ti] += wgt * (fmod[b, ti] - f_est[ti])
            rl = role[b]
            if rl < 0:
                kind[b, ti] = 0
                continue
            if first[ti]:
                uu = (u_axis[b, ti] - ax2 * st_w[ti]) / ax0
                if math.isfinite(uu):
                    if st_has_u[ti]:
                        st_u[ti] = st_u[ti] + gain[ti] * (uu - st_u[ti])
                    else:
                        st_u[ti] = uu
                        st_has_u[ti] = True
            theta_t[b, ti] = theta[b, ti] - _tx_phase(tx_geo, tx[b], r_meas[b, ti], st_u[ti] if st_has_u[ti] else 0.0,
                                                      st_w[ti], centroid, lam)


@njit(**_HELP)
def _tx_phase(tx_geo, tx, range_m, u, w, centroid, lam):
    """TagArrayState.tx_phase at direction (u, w)."""
    if tx >= tx_geo.shape[0] or tx_geo[tx, 6] == 0.0:
        return 0.0
    q = 1.0 - u * u - w * w
    v = math.sqrt(q if q > 1e-6 else 1e-6)
    r = range_m if range_m > 0.05 else 0.05
    p0, p1, p2 = centroid[0] + r * u, centroid[1] + r * v, centroid[2] + r * w
    a, b, e = p0 - tx_geo[tx, 0], p1 - tx_geo[tx, 1], p2 - tx_geo[tx, 2]
    d1 = math.sqrt(a * a + b * b + e * e)
    a, b, e = p0 - tx_geo[tx, 3], p1 - tx_geo[tx, 4], p2 - tx_geo[tx, 5]
    d2 = math.sqrt(a * a + b * b + e * e)
    return 2 * PI * (d1 - d2) / lam


@njit(**_HELP)
def _npmax(a, b):
    """np.maximum(a, b) for scalars (NaN propagates)."""
    if a != a or b != b:
        return a + b
    return a if a >= b else b


@njit(**_JIT)
def fix_columns(tag, t, tx, u_axis, theta, sin_el, vel, rng, sig_sin, sig_u, d_tx, tx_geo, tx_role, tx_x, centroid,
                mid, lam, ax0, ax2, wr, n_rx, pair_dt, two, st_u, st_has_u, st_w, last_t, last_th, last_has, gain,
                out):
    """Virtual-array azimuth, position and the angle columns of the fixes, rows in the trackers' output order.

    Parameters
    ----------
    tag, tx : ndarray of int, shape (R,)
        Tag and Tx of each row.
    t, u_axis, theta : ndarray, shape (R,)
        Chirp time (s), Rx-axis direction cosine and radial phase (Tx calibration removed, rad).
    sin_el, vel, rng, sig_sin : ndarray, shape (R,)
        The elevation trackers' sin elevation (NaN if unknown), velocity (m/s), range (m) and sigma
        of sin elevation.
    sig_u : ndarray, shape (R,)
        1-sigma Rx-array direction cosine.
    d_tx : float
        Tx height difference (m), 0 without elevation.
    tx_geo : ndarray, shape (n_tx, 7)
        As in :func:`prepare_block`.
    tx_role : ndarray of int, shape (n_tx,)
    tx_x : ndarray, shape (n_tx,)
        Tx x coordinates (m).
    centroid, mid : ndarray, shape (3,)
        Rx centroid and elevation reference (Geometry.tx_mid_m) (m).
    lam, ax0, ax2 : float
        lambda_c (m), Rx axis x and z components.
    wr : float
        :func:`localizer.array_geometry.rx_u_variance_weight`.
    n_rx : int
    pair_dt : float
        Oldest virtual-array partner chirp (s).
    two : float
        2.0 (at run time: ``x ** two`` is CPython's ``x ** 2``).
    st_u, st_has_u, st_w, last_t, last_th, last_has, gain : ndarray
        TagArrayState per tag (u, has u, w, per Tx last (t, theta) and whether set, gain), updated.
    out : ndarray, shape (R, 8)
        Out: x, y, z (NaN without elevation), range (m), azimuth (deg), elevation (deg, NaN without),
        sigma azimuth, sigma elevation (deg).
    """
    deg, rad = 180.0 / PI, PI / 180.0
    n_tx = tx_geo.shape[0]
    for i in range(tag.size):
        ti, k = tag[i], tx[i]
        w = 0.0
        known = math.isfinite(sin_el[i]) and d_tx != 0.0
        if known:
            w = sin_el[i]
        w = -0.999 if w < -0.999 else (0.999 if w > 0.999 else w)
        u = (u_axis[i] - ax2 * w) / ax0
        sig_f = 1.0
        if st_has_u[ti] and math.isfinite(vel[i]):
            best = np.int64(-1)  # not a literal: one specialization of _tx_phase
            for kk in range(n_tx):
                if not last_has[ti, kk]:
                    continue
                dsep = 0.0 if tx_role[k] != tx_role[kk] else tx_x[k] - tx_x[kk]
                tk = last_t[ti, kk]
                if kk == k or abs(dsep) < 1e-9 or not (0 < t[i] - tk <= pair_dt):
                    continue
                if best < 0 or tk > last_t[ti, best]:
                    best = kk
            if best >= 0:
                tk, thk = last_t[ti, best], last_th[ti, best]
                dsep = tx_x[k] - tx_x[best]
                motion = 4 * PI * vel[i] * (t[i] - tk) / lam
                kw = 2 * PI / lam
                resid = ((theta[i] - _tx_phase(tx_geo, k, rng[i], st_u[ti], st_w[ti], centroid, lam))
                         - (thk - _tx_phase(tx_geo, best, rng[i], st_u[ti], st_w[ti], centroid, lam)) - motion)
                resid = (resid + PI / 2) % PI - PI / 2
                u_pair = st_u[ti] - resid / (kw * dsep)
                wp = 2.0 * n_rx * dsep ** two
                u = (wr * u + wp * u_pair) / (wr + wp)
                sig_f = math.sqrt(wr / (wr + wp))
        last_t[ti, k], last_th[ti, k], last_has[ti, k] = t[i], theta[i], True
        if math.isfinite(u):
            if st_has_u[ti]:
                st_u[ti] = st_u[ti] + gain[ti] * (u - st_u[ti])
            else:
                st_u[ti] = u
                st_has_u[ti] = True
        st_w[ti] = w
        # position (localizer.tracker.solve_positions, numpy semantics)
        r = rng[i]
        t0, t1, t2 = tx_geo[k, 0], tx_geo[k, 1], tx_geo[k, 2]
        c0, c1, c2 = centroid[0], centroid[1], centroid[2]
        m0, m1, m2 = mid[0], mid[1], mid[2]
        px = u * r + c0
        py = math.sqrt(_npmax(1e-12, 1.0 - u * u - w * w)) * r
        pz = w * r + m2
        for _ in range(4):
            a, b, e = px - c0, py - c1, pz - c2
            rc = math.sqrt(a * a + b * b + e * e)
            a, b, e = px - m0, py - m1, pz - m2
            rm = math.sqrt(a * a + b * b + e * e)
            px = c0 + u * rc
            pz = m2 + w * rm
            a, b, e = px - t0, py - t1, pz - t2
            rt = math.sqrt(a * a + b * b + e * e)
            a, b, e = px - c0, py - c1, pz - c2
            rc = math.sqrt(a * a + b * b + e * e)
            d = 0.5 * (rt + rc)
            dd = 0.5 * ((py - t1) / rt + (py - c1) / rc)
            py = _npmax(1e-6, py + (r - d) / _npmax(dd, 1e-3))
        rr = math.sqrt(px * px + py * py + pz * pz)
        az = math.atan2(px, py) * deg
        el = math.asin(min(max(pz / rr, -1.0), 1.0)) * deg if known else np.nan
        cos_az = math.cos(az * rad)
        cos_el = math.cos((el if known else 0.0) * rad)
        out[i, 0], out[i, 1], out[i, 2] = px, py, (pz if known else np.nan)
        out[i, 3], out[i, 4], out[i, 5] = rr, az, el
        ce = cos_az * cos_el
        out[i, 6] = (sig_u[i] * sig_f / (ce if ce > 1e-6 else 1e-6)) * deg
        out[i, 7] = (sig_sin[i] / (cos_el if cos_el > 1e-6 else 1e-6)) * deg if known else np.nan


@njit(**_JIT)
def algorithm1_loop(th, tx, given, has_given, beta0, has_beta0, acceleration_model, extrapolate, robust_gaps,
                    beta, alpha, delta):
    """The chirp loop of :func:`localizer.algorithm1.algorithm1` (its ``compiled=True``), operation for operation.

    ``given`` is ``beta_unwrapped`` (used where ``has_given``), ``beta0`` the initial branch (used where
    ``has_beta0``); ``beta``, ``alpha``, ``delta`` (NaN-filled, shape (K,)) receive the results
    before delta's unwrapping.
    """
    n = th.size
    prev = prev2 = 0.0
    has_prev = has_prev2 = False
    incs = np.empty(3)  # the last (up to 3) per-chirp increments between accepted betas
    n_inc = np.int64(0)  # not a literal 0: one specialization of _median3
    hk = np.empty(3, np.int64)  # the last (up to 3) accepted (chirp, beta)
    hb = np.empty(3)
    n_h = 0
    for k in range(2, n):
        if math.isnan(th[k]) or math.isnan(th[k - 2]) or (has_given and math.isnan(given[k])):
            continue
        b = _wrap_pi(th[k] - th[k - 2])
        if has_given:
            b = given[k]
        elif not has_prev:
            if has_beta0:
                b = _nearest(b, beta0)
        elif has_prev2 and extrapolate:
            b = _nearest(b, 2.0 * prev - prev2)
        elif robust_gaps and hk[n_h - 1] != k - 1 and n_h >= 3:
            inc = _median3(incs, n_inc)
            r0, r1, r2 = hb[0] - inc * hk[0], hb[1] - inc * hk[1], hb[2] - inc * hk[2]
            lo, hi = (r0, r1) if r0 <= r1 else (r1, r0)
            ref = lo if r2 < lo else (hi if r2 > hi else r2)  # median of three
            b = _nearest(b, ref + inc * (k - 1))
        else:
            b = _nearest(b, prev)
        if n_h:
            v = (b - hb[n_h - 1]) / (k - hk[n_h - 1])
            if n_inc == 3:
                incs[0], incs[1], incs[2] = incs[1], incs[2], v
            else:
                incs[n_inc] = v
                n_inc += 1
        if n_h == 3:
            hk[0], hk[1], hk[2] = hk[1], hk[2], k
            hb[0], hb[1], hb[2] = hb[1], hb[2], b
        else:
            hk[n_h], hb[n_h] = k, b
            n_h += 1
        beta[k] = b
        if math.isnan(th[k - 1]):
            prev2, has_prev2 = prev, has_prev
            prev, has_prev = b, True
            continue
        a = _wrap_pi(th[k] - th[k - 1])
        alpha[k] = a
        if has_prev and acceleration_model:
            motion = (3.0 * b - prev) / 4.0
        else:
            motion = b / 2.0
        s = 1.0 if tx[k] == 1 else -1.0
        delta[k] = _wrap_pi(s * (a - motion))
        prev2, has_prev2 = prev, has_prev
        prev, has_prev = b, True


@njit(**_HELP)
def _median3(a, n):
    """np.median of a[:n], n in 1..3."""
    if n == 1:
        return a[0]
    if n == 2:
        return (a[0] + a[1]) / 2
    lo, hi = (a[0], a[1]) if a[0] <= a[1] else (a[1], a[0])
    return lo if a[2] < lo else (hi if a[2] > hi else a[2])
