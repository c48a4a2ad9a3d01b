"""Compiled numeric core of the elevation tracker's start-up (numba).

:meth:`localizer.elevation.ElevationTracker._initialise` settles a tag's velocity branch from its
first ``init_chirps`` chirps: Algorithm 1 twice, the acceleration and velocity branches from
straight-line and quadratic fits of the Doppler-corrected ranges
(:func:`localizer.algorithm1.resolve_branches`, :func:`~localizer.algorithm1.resolve_velocity_ambiguity`),
the consistency search over the neighbouring branches (``ElevationTracker._branch``), and the
starting state of the two Kalman filters. In Python and numpy that is ~100 calls on ~80-element
arrays (~20 ``np.linalg.lstsq``, medians, ``np.gradient``, ``np.polyfit``, ``np.unwrap``,
``np.interp``): ~1.3 ms per tag, a third of the batched pipeline's tracking half (issue 16
item 6). :func:`startup_core` does the same arithmetic in one call:

* the means are numpy's pairwise sums (:func:`_pairwise_sum`, bit for bit), the medians the same
  order statistics, ``np.gradient``, ``np.unwrap`` and ``np.interp`` the same formulas;
* the least-squares fits, whose results the reference rounds to integer branches (j, m), are
  closed forms on centred columns; the two straight lines whose slope and intercept start the
  filters (``np.polyfit`` in the reference) are closed forms too, equal to ~1e-13 relative.

The Python method stays the reference (``ElevationTracker.compiled_startup = False``), and takes over
whenever the kernel returns -1 (fewer than 8 usable chirps, or a non-finite range or SNR), where the
reference's numpy corner cases (empty fits, NaN medians) would be reproduced only by copying them.
``tests/test_startup_kernels.py`` checks both paths against each other.

References
----------
DragonFly paper, section 3.2 (Algorithm 1, eq. 9-11); :mod:`localizer.algorithm1`, :mod:`localizer.elevation`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .track_kernels import algorithm1_loop

_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as the Python reference
_HELP = dict(_JIT, no_cpython_wrapper=True)
PI = math.pi

# parameters (float64 vector), see startup_params
(P_LAM, P_DEFF, P_TC, P_DOP, P_DV, P_ACC, P_ROBUST, P_PRIOR, P_CS, P_CF, P_RF, P_VMAX, P_DTX, P_NRX, P_TEN,
 P_SIX) = range(16)
N_PARAMS = 16
# results (float64 vector)
(R_STATUS, R_J, R_M, R_ACC, R_VNOW, R_RLAST, R_ELAST, R_ERATE, R_SNR) = range(9)
N_RESULTS = 9
MIN_CHIRPS = 8  # usable chirps below which the Python reference runs


def startup_params(trk) -> np.ndarray:
    """The parameters of :func:`startup_core` for the :class:`~localizer.elevation.ElevationTracker` ``trk``."""
    c = trk.config
    p = np.empty(N_PARAMS)
    prior = -2 * PI * trk.d_tx_m * math.sin(math.radians(c.elevation_prior_deg)) / trk.wavelength_m
    p[:] = (trk.wavelength_m, max(trk.d_tx_m, 1e-9), trk.tx_to_tx_s, trk.doppler_s, trk.dv,
            float(bool(c.acceleration_model)), float(bool(c.robust_gap_unwrap)), prior, c.consistency_sigmas,
            c.consistency_floor_m, c.range_floor_m, c.max_speed_mps, trk.d_tx_m, float(trk.n_rx), 10.0, 6.0)
    return p


@njit(**_HELP)
def _block_sum(a, lo, n):
    """numpy's pairwise summation of a[lo:lo + n], n <= 128 (eight interleaved partial sums)."""
    if n < 8:
        s = 0.0
        for i in range(lo, lo + n):
            s += a[i]
        return s
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        b = lo + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    s = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        s += a[lo + i]
        i += 1
    return s


@njit(**_HELP)
def _pairwise_sum(a):
    """``np.sum`` of a contiguous float64 array, bit for bit: numpy's pairwise summation (blocks of <= 128
    halved at multiples of 8), its recursion unrolled on a stack (a recursive kernel does not load from
    numba's cache)."""
    n = a.size
    if n <= 128:
        return _block_sum(a, 0, n)
    seg_lo, seg_n, seg_st = np.empty(64, np.int64), np.empty(64, np.int64), np.empty(64, np.int64)
    vals = np.empty(64)
    sp, nv = 1, 0
    seg_lo[0], seg_n[0], seg_st[0] = 0, n, 0
    while sp:
        lo, m, st = seg_lo[sp - 1], seg_n[sp - 1], seg_st[sp - 1]
        if m <= 128:
            sp -= 1
            vals[nv] = _block_sum(a, lo, m)
            nv += 1
        elif st:  # both halves summed: combine
            sp -= 1
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
        else:
            seg_st[sp - 1] = 1
            n2 = m // 2
            n2 -= n2 % 8
            seg_lo[sp], seg_n[sp], seg_st[sp] = lo, n2, 0
            seg_lo[sp + 1], seg_n[sp + 1], seg_st[sp + 1] = lo + n2, m - n2, 0
            sp += 2
    return vals[0]


@njit(**_HELP)
def _mean(a):
    return _pairwise_sum(a) / a.size


@njit(**_HELP)
def _median(a):
    """np.median of a (finite values): insertion sort of a copy (np.sort costs seconds to compile)."""
    n = a.size
    w = np.empty(n)
    for i in range(n):
        v = a[i]
        j = i
        while j > 0 and w[j - 1] > v:
            w[j] = w[j - 1]
            j -= 1
        w[j] = v
    h = n // 2
    if n % 2:
        return w[h]
    return (w[h - 1] + w[h]) / 2


@njit(**_HELP)
def _integral(v, t):
    """[0, cumsum(0.5 (v[1:] + v[:-1]) diff(t))]: the trapezoid integral of v at each t."""
    n = v.size
    out = np.empty(n)
    acc = 0.0
    if n:
        out[0] = 0.0
    for i in range(1, n):
        acc += 0.5 * (v[i] + v[i - 1]) * (t[i] - t[i - 1])
        out[i] = acc
    return out


@njit(**_HELP)
def _line(x, y):
    """Least-squares line y = a x + b (closed form on centred columns): (a, b)."""
    xm, ym = _mean(x), _mean(y)
    sxx = 0.0
    sxy = 0.0
    for i in range(x.size):
        dx = x[i] - xm
        sxx += dx * dx
        sxy += dx * (y[i] - ym)
    a = sxy / sxx
    return a, ym - a * xm


@njit(**_HELP)
def _quadratic_coefficient(x1, x2, y):
    """Coefficient of x2 in the least-squares fit y = c0 + c1 x1 + c2 x2 (closed form, centred columns)."""
    m1, m2, my = _mean(x1), _mean(x2), _mean(y)
    s11 = s12 = s22 = s1y = s2y = 0.0
    for i in range(y.size):
        a, b, c = x1[i] - m1, x2[i] - m2, y[i] - my
        s11 += a * a
        s12 += a * b
        s22 += b * b
        s1y += a * c
        s2y += b * c
    return (s11 * s2y - s12 * s1y) / (s11 * s22 - s12 * s12)


@njit(**_HELP)
def _interp(x, xp, fp, out):
    """np.interp(x, xp, fp) into out (numpy's formula: slope from the bracketing pair, exact at the nodes)."""
    n = xp.size
    for i in range(x.size):
        xv = x[i]
        if xv > xp[n - 1]:
            out[i] = fp[n - 1]
        elif xv < xp[0]:
            out[i] = fp[0]
        else:
            lo, hi = 0, n - 1  # xp[lo] <= xv, the last such index
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if xp[mid] <= xv:
                    lo = mid
                else:
                    hi = mid
            if xp[hi] <= xv:
                lo = hi
            if lo == n - 1 or xp[lo] == xv:
                out[i] = fp[lo]
            else:
                slope = (fp[lo + 1] - fp[lo]) / (xp[lo + 1] - xp[lo])
                val = slope * (xv - xp[lo]) + fp[lo]
                if math.isnan(val):
                    val = slope * (xv - xp[lo + 1]) + fp[lo + 1]
                    if math.isnan(val) and fp[lo] == fp[lo + 1]:
                        val = fp[lo]
                out[i] = val


@njit(**_HELP)
def _gradient(f, x):
    """np.gradient(f, x), edge order 1 (numpy's reduction to a scalar spacing when x is evenly spaced)."""
    n = f.size
    out = np.empty(n)
    d0 = x[1] - x[0]
    uniform = True
    for i in range(1, n - 1):
        if x[i + 1] - x[i] != d0:
            uniform = False
            break
    for i in range(1, n - 1):
        if uniform:
            out[i] = (f[i + 1] - f[i - 1]) / (2. * d0)
        else:
            dx1, dx2 = x[i] - x[i - 1], x[i + 1] - x[i]
            a = -(dx2) / (dx1 * (dx1 + dx2))
            b = (dx2 - dx1) / (dx1 * dx2)
            c = dx1 / (dx2 * (dx1 + dx2))
            out[i] = a * f[i - 1] + b * f[i] + c * f[i + 1]
    out[0] = (f[1] - f[0]) / d0
    out[n - 1] = (f[n - 1] - f[n - 2]) / (d0 if uniform else x[n - 1] - x[n - 2])
    return out


@njit(**_HELP)
def _velocity_at(v_rel, steps, tk, mm, dv, tc_s):
    """ElevationTracker._branch's velocity_at: acceleration branch mm's velocity at the chirps (j = 0)."""
    n = v_rel.size
    v_m = np.empty(n)
    step = mm * dv
    for i in range(n):
        v_m[i] = v_rel[i] + step * steps[i]
    if n <= 2:
        return v_m
    g = _gradient(v_m, tk)
    for i in range(n):
        v_m[i] = v_m[i] + g[i] * tc_s
    return v_m


@njit(**_HELP)
def _corrected(tt, r, v, dop):
    """r - kappa v - integral of v over tt."""
    integ = _integral(v, tt)
    y = np.empty(r.size)
    for i in range(r.size):
        y[i] = r[i] - dop * v[i] - integ[i]
    return y


@njit(**_HELP)
def _velocity_branch(tk, r, v, dop, dv):
    """The j of :func:`localizer.algorithm1.resolve_velocity_ambiguity` (its line fit in closed form)."""
    tt = tk - tk[0]
    y = _corrected(tt, r, v, dop)
    x = np.empty(tt.size)
    for i in range(tt.size):
        x[i] = dv * (tt[i] + dop)
    return np.rint(_line(x, y)[0])


@njit(**_HELP)
def _fit_rms(tk, r, v, dop):
    """RMS of ElevationTracker._fit_residual."""
    y = _corrected(tk, r, v, dop)
    ym = _mean(y)
    sq = np.empty(y.size)
    for i in range(y.size):
        d = y[i] - ym
        sq[i] = d * d
    return math.sqrt(_mean(sq))


@njit(**_HELP)
def _absmax(v):
    m = 0.0
    for x in v:
        a = abs(x)
        if a > m or math.isnan(a):
            m = a
    return m


@njit(**_HELP)
def _finish_delta(delta, prior):
    """The unwrapping of delta in :func:`localizer.algorithm1._finish` (np.unwrap, period pi)."""
    half = PI / 2
    first = -1
    prev_raw = 0.0
    corr = 0.0
    for i in range(delta.size):
        d = delta[i]
        if math.isnan(d):
            continue
        if first < 0:
            first = i
            prev_raw = d
            continue
        dd = d - prev_raw
        ddmod = (dd - -half) % PI + -half
        if ddmod == -half and dd > 0:
            ddmod = half
        pc = ddmod - dd
        if abs(dd) < half:
            pc = 0.0
        corr += pc
        prev_raw = d
        delta[i] = d + corr
    if first >= 0:
        shift = PI * np.rint((prior - delta[first]) / PI)
        for i in range(first, delta.size):
            if not math.isnan(delta[i]):
                delta[i] += shift


@njit(**_JIT)
def startup_core(t, tx, th, r, snr, idx, p, ok, vi, rng, se, sig, res):
    """The numeric core of ``ElevationTracker._initialise`` on its buffered chirps.

    Parameters
    ----------
    t, th, r, snr : ndarray of float64, shape (K,)
        Chirp times (s), radial phases (rad, NaN: rejected), measured ranges (m), SNRs (dB).
    tx, idx : ndarray of int64, shape (K,)
        Tx role of each chirp and the caller's index (negative: no output).
    p : ndarray, shape (N_PARAMS,)
        :func:`startup_params`.
    ok : ndarray of bool, shape (K,)
        Out: the chirps with a velocity (a beta of their own).
    vi, rng, se, sig : ndarray, shape (K,)
        Out: velocity (m/s), Doppler-corrected range (m), sin elevation and its start-up sigma per chirp.
    res : ndarray, shape (N_RESULTS,)
        Out: status (1: initialised; 0: no consistent branch, the caller restarts; -1: the caller
        runs the Python reference), j, m, the radial filter's acceleration, velocity and range, the
        elevation filter's delta and rate, the median SNR.
    """
    n = t.size
    lam, d_eff, tc_s, dop, dv = p[P_LAM], p[P_DEFF], p[P_TC], p[P_DOP], p[P_DV]
    acc_model, robust = p[P_ACC] != 0.0, p[P_ROBUST] != 0.0
    res[:] = np.nan
    res[R_STATUS] = -1.0
    beta = np.full(n, np.nan)
    alpha = np.full(n, np.nan)
    delta = np.full(n, np.nan)
    algorithm1_loop(th, tx, th, False, 0.0, False, acc_model, False, robust, beta, alpha, delta)
    k8 = 8 * PI * tc_s
    ok[:] = False
    n_ok = 0
    first = -1
    for i in range(n):
        if not math.isnan(beta[i] * lam / k8):
            ok[i] = True
            n_ok += 1
            if first < 0:
                first = i
        if not (math.isfinite(r[i]) and math.isfinite(snr[i]) and math.isfinite(t[i])):
            return
    if n_ok < MIN_CHIRPS:
        return
    tk, rk, vk = np.empty(n_ok), np.empty(n_ok), np.empty(n_ok)
    steps = np.empty(n, np.int64)
    sk = np.empty(n_ok, np.int64)
    j = 0
    for i in range(n):
        steps[i] = np.int64(np.rint((t[i] - t[0]) / tc_s)) - first
        if ok[i]:
            tk[j], rk[j], vk[j], sk[j] = t[i], r[i], beta[i] * lam / k8, steps[i]
            j += 1
    # resolve_branches: the acceleration branch from the quadratic fit
    tt = tk - tk[0]
    y = _corrected(tt, rk, vk, dop)
    da = dv / tc_s
    x1, x2 = np.empty(n_ok), np.empty(n_ok)
    for i in range(n_ok):
        x1[i] = dv * (tt[i] + dop)
        x2[i] = da * (0.5 * tt[i] * tt[i] + dop * tt[i])
    m0 = np.int64(np.rint(_quadratic_coefficient(x1, x2, y)))
    if abs(m0) > 3:
        m0 = 0
    # ElevationTracker._branch
    d2 = np.empty(n_ok - 2)
    for i in range(n_ok - 2):
        d2[i] = rk[i + 2] - 2 * rk[i + 1] + rk[i]
    med = _median(d2)
    for i in range(n_ok - 2):
        d2[i] = abs(d2[i] - med)
    sig_r = max(_median(d2) * 1.4826 / math.sqrt(p[P_SIX]), p[P_RF])
    tol = max(p[P_CS] * sig_r, p[P_CF])
    v0 = _velocity_at(vk, sk, tk, m0, dv, tc_s)
    j0 = np.int64(_velocity_branch(tk, rk, v0, dop, dv))
    has_best = False
    best_rms, best_j, best_m = 0.0, j0, m0
    v = np.empty(n_ok)
    for mi in range(3):
        mm = m0 if mi == 0 else (m0 - 1 if mi == 1 else m0 + 1)
        n_j = 5 if mi == 0 else 1
        if mi == 0:
            vm = v0
        else:
            vm = _velocity_at(vk, sk, tk, mm, dv, tc_s)
        for ji in range(n_j):
            if mi == 0:
                jj = j0 + (0, -1, 1, -2, 2)[ji]
            else:
                jj = np.int64(_velocity_branch(tk, rk, vm, dop, dv))
            step = jj * dv
            for i in range(n_ok):
                v[i] = vm[i] + step
            rms = _fit_rms(tk, rk, v, dop)
            if _absmax(v) > p[P_VMAX]:
                continue
            if not has_best or rms < best_rms:
                has_best, best_rms, best_j, best_m = True, rms, jj, mm
        if has_best and best_j == j0 and best_m == m0 and best_rms <= tol:
            break
    res[R_J], res[R_M] = best_j, best_m
    if not has_best or best_rms > tol:
        res[R_STATUS] = 0.0
        return
    # Algorithm 1 again on the chosen branch
    given = np.full(n, np.nan)
    for i in range(n):
        if ok[i]:
            given[i] = beta[i] + PI * (best_j + best_m * steps[i])
    beta[:] = np.nan
    alpha[:] = np.nan
    delta[:] = np.nan
    algorithm1_loop(th, tx, given, True, 0.0, False, acc_model, False, False, beta, alpha, delta)
    _finish_delta(delta, p[P_PRIOR])
    tcv, vok = np.empty(n_ok), np.empty(n_ok)
    j = 0
    for i in range(n):
        if ok[i]:
            tcv[j], vok[j] = t[i] - tc_s, beta[i] * lam / k8
            j += 1
    _interp(t, tcv, vok, vi)
    # the filter starts from the newest motion: a line through the last ~0.15 s of velocities
    lo = max(0, n_ok - 22)
    xs = np.empty(n_ok - lo)
    for i in range(lo, n_ok):
        xs[i - lo] = tcv[i] - t[n - 1]
    acc, v_now = _line(xs, vok[lo:])
    for i in range(n):
        if t[i] > tcv[n_ok - 1]:
            vi[i] = vok[n_ok - 1] + acc * (t[i] - tcv[n_ok - 1])
        rng[i] = r[i] - dop * vi[i]
    integ = _integral(vi, t)
    w = np.empty(n)
    for i in range(n):
        w[i] = rng[i] - integ[i]
    res[R_RLAST] = _mean(w) + integ[n - 1]
    res[R_ACC], res[R_VNOW] = acc, v_now
    res[R_SNR] = _median(snr)
    n_d = 0
    for i in range(n):
        if not math.isnan(delta[i]):
            n_d += 1
    res[R_ELAST] = p[P_PRIOR]
    res[R_ERATE] = 0.0
    if n_d:
        td, dd = np.empty(n_d), np.empty(n_d)
        j = 0
        for i in range(n):
            if not math.isnan(delta[i]):
                td[j], dd[j] = t[i], delta[i]
                j += 1
        res[R_ELAST] = dd[n_d - 1]
        if n_d > 3:
            lo = max(0, n_d - 22)
            res[R_ERATE] = _line(td[lo:], dd[lo:])[0]
    # sin elevation per chirp; chirps without a delta of their own: the elevation around them
    d_tx = p[P_DTX]
    n_fin = 0
    for i in range(n):
        se[i] = -delta[i] * lam / (2 * PI * d_eff)
        if math.isfinite(se[i]):
            n_fin += 1
    if d_tx > 0 and 0 < n_fin < n:
        tf, sf, tn = np.empty(n_fin), np.empty(n_fin), np.empty(n - n_fin)
        a = b = 0
        for i in range(n):
            if math.isfinite(se[i]):
                tf[a], sf[a] = t[i], se[i]
                a += 1
            else:
                tn[b] = t[i]
                b += 1
        filled = np.empty(n - n_fin)
        _interp(tn, tf, sf, filled)
        b = 0
        for i in range(n):
            if not math.isfinite(se[i]):
                se[i] = filled[b]
                b += 1
    first_se = np.nan
    for i in range(n):
        if d_tx <= 0 or math.isnan(se[i]):
            se[i] = np.nan
        elif idx[i] >= 0 and math.isnan(first_se):
            first_se = se[i]
        # the start-up sigma: the three-chirp Cramer-Rao bound (ElevationTracker._sigma_sin_crb)
        if d_tx <= 0:
            sig[i] = np.nan
        else:
            var_theta = 1.0 / (4.0 * p[P_TEN] ** (snr[i] / p[P_TEN]) * p[P_NRX])
            sig[i] = math.sqrt(1.5 * var_theta) * lam / (2 * PI * d_tx)
    # the first two chirps have no delta: reuse the first available value
    for i in range(n):
        if idx[i] < 0:
            continue
        if math.isnan(se[i]):
            se[i] = first_se
        else:
            break
    res[R_STATUS] = 1.0
