"""Compiled least-squares fit of the peaks (numba): :func:`fit_peaks`, called by
:func:`localizer.peak_kernels.detect_and_fit`.

The arithmetic of :func:`localizer.tone_fit.fit_peaks_reference` (the numpy reference), pair by pair,
up to the order of the double-precision sums and algebraically equal forms (~1e-15 relative;
``tests/test_peak_kernels.py``):

1. each peak's tone fitted on its 2h+1 bins from the start grid (:func:`_fit_tone`);
2. with the leakage model, the *other* peaks of the same chirp (the other tags' sidebands) subtracted
   with their step-1 tones (:func:`localizer.tone_fit.known_tones`) from every peak's fit bins and
   leakage coefficients: they are known, not leakage. Their rectangular-window sidelobes (tags 256-768
   bins apart, 50-55 dB) were what made the leakage test fire on ~90 % of a four-tag capture's peaks,
   each then paying the joint fit;
3. the partner sideband's tone subtracted (real sampling) and the fit repeated from where it was;
4. the chi-square test of the local leakage model on the outer bins, the peak's and its partner's
   tones removed with their per-channel amplitudes (an array-model mismatch of a strong tag --
   wavefront curvature, calibration residual -- is not leakage) and, with ``sweep`` = B_s / f_c, each
   channel's tone at its own beat frequency x + d_n (:func:`localizer.tone_fit.channel_offsets`: the Rx
   positions shift the delay, hence the beat frequency; to second order in d_n from the coefficients of
   K, K' and K'', :func:`_rect_proj3`), computed in the leakage coefficients' space (three numbers per
   channel, no projected bins);
5. only where it fires, the joint tone-and-leakage fit on the projected 2L+1 bins (grid start, two
   passes), and once more where both sidebands of a pair fired, each with its partner's refitted tone.

Compiled on first use and cached on disk (``cache=True``, no fastmath); run-time flags are arguments
(one signature per kernel).

References
----------
DragonFly paper, section 3.1 (eq. 3); :mod:`localizer.tone_fit` for the model; docs/localizer.md
("Clutter leakage", "Speed").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_EPS = 1e-3  # finite-difference step of the frequency Newton (bins), as in localizer.tone_fit
_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as numpy's


@njit(**_JIT)
def _kernel_row(x0, half, n, a, phr, phi, ct, st, out):
    """out[c] = window_kernel(x0 - j, n, window) for the offsets j = c - half = -half..half.

    a: window coefficients; ph = exp(i pi m / n); ct, st: cos and sin(pi j / n) for j = -T..T (index j + T).
    sin(pi (x0 - j)) = (-1)^j sin(pi x0) and sin(pi (x0 - j) / n) by the angle sum: three sines per row.
    """
    t0 = (ct.size - 1) // 2
    sx = math.sin(math.pi * x0)
    sa = math.sin(math.pi * x0 / n)
    ca = math.cos(math.pi * x0 / n)
    for c in range(2 * half + 1):
        j = c - half
        num = -sx if (j & 1) else sx
        den = sa * ct[t0 + j] - ca * st[t0 + j]
        re = a[0] * (float(n) if abs(den) < 1e-12 else num / den)
        im = 0.0
        for m in range(1, a.size):
            nm = -num if (m & 1) else num
            den1 = sa * ct[t0 + j - m] - ca * st[t0 + j - m]  # x + m
            den2 = sa * ct[t0 + j + m] - ca * st[t0 + j + m]  # x - m
            d1 = float(n) if abs(den1) < 1e-12 else nm / den1
            d2 = float(n) if abs(den2) < 1e-12 else nm / den2
            cm = 0.5 * a[m]
            re = re + cm * (phr[m] * d1 + phr[m] * d2)
            im = im + cm * (-phi[m] * d1 + phi[m] * d2)
        out[c] = complex(re, im)


@njit(**_JIT)
def _rect_row(sx, sa, ca, half, n, ct, st, out):
    """out[c] = K(x0 - j), j = c - half: :func:`_kernel_row` of the rectangular window (a = (1,)), real; sx =
    sin(pi x0), sa, ca = sin and cos(pi x0 / n)."""
    t0 = (ct.size - 1) // 2
    for c in range(2 * half + 1):
        j = c - half
        num = -sx if (j & 1) else sx
        den = sa * ct[t0 + j] - ca * st[t0 + j]
        out[c] = float(n) if abs(den) < 1e-12 else num / den


@njit(**_JIT)
def _known_trig(f0q, k0q, k0p, tq, tp):
    """(sin(pi x0), sin(pi x0 / n), cos(pi x0 / n)) for x0 = f0q - k0p, the known tone q's offset from peak p's coarse
    bin, from per-peak sines (no library call per pair): tq = (sin(pi (f0q - k0q)), sin, cos(pi f0q / n)), tp = (sin,
    cos(pi k0p / n)); k0q - k0p is an integer (its parity flips sin(pi x0)). Equal to the direct sines to ~1e-13
    relative (the direct ones lose that much in the argument pi (f0q - k0p) ~ 1e3 rad)."""
    sx = -tq[0] if (int(k0q - k0p) & 1) else tq[0]
    return sx, tq[1] * tp[1] - tq[2] * tp[0], tq[2] * tp[1] + tq[1] * tp[0]


@njit(**_JIT)
def _rect_proj3(x0, span, n, ct, st, jo, proj, out):
    """out[r, b] = sum_jj proj[b, jo[jj]] K^(r)(x0 - (jo[jj] - span)), r = 0, 1, 2: the leakage coefficients of the
    rectangular-window kernel K(t) = sin(pi t) / sin(pi t / n) and of its first two derivatives in t, from the outer
    bins jo only (:func:`localizer.tone_fit.rect_kernel_derivatives`, the same formulas)."""
    t0 = (ct.size - 1) // 2
    sx = math.sin(math.pi * x0)
    cx = math.cos(math.pi * x0)
    sa = math.sin(math.pi * x0 / n)
    ca = math.cos(math.pi * x0 / n)
    w = math.pi / n
    for r in range(3):
        for b in range(out.shape[1]):
            out[r, b] = 0j
    for jj in range(jo.size):
        c = jo[jj]
        j = c - span
        f = -sx if (j & 1) else sx
        f1 = math.pi * (-cx if (j & 1) else cx)
        g = sa * ct[t0 + j] - ca * st[t0 + j]  # sin(pi (x0 - j) / n)
        if abs(g) < 1e-12:  # the tone on this bin: the limits
            k0v = float(n)
            k1v = 0.0
            k2v = -(math.pi ** 2) * n / 3.0 * (1.0 - 1.0 / (n * n))
        else:
            g1 = w * (ca * ct[t0 + j] + sa * st[t0 + j])  # d/dt sin(pi t / n)
            ig = 1.0 / g
            k0v = f / g
            k1v = (f1 - k0v * g1) * ig
            # f'' = -pi^2 f, g'' = -w^2 g: K'' = (f'' - 2 K' g' - K g'') / g
            k2v = (-(math.pi ** 2) * f - 2.0 * k1v * g1 + k0v * (w * w) * g) * ig
        for b in range(out.shape[1]):
            pb = proj[b, c]
            out[0, b] += complex(pb.real * k0v, pb.imag * k0v)
            out[1, b] += complex(pb.real * k1v, pb.imag * k1v)
            out[2, b] += complex(pb.real * k2v, pb.imag * k2v)


@njit(**_JIT)
def _tone_sub(out, e, amp, x, ev, base_q, base_p, conv, half, n, a, phr, phi, ct, st, w, k):
    """out[e, i, s] -= amp exp(-i kappa_i u) conv_i K((base_q + x) - (base_p + s)), s = -half..half: the partner's
    fitted tone (coarse bin base_q) in a peak's bins (coarse bin base_p); ev = exp(i kappa u) (n_rx,).
    w (n_rx,), k (2 half + 1,): work arrays."""
    for i in range(out.shape[1]):
        w[i] = amp * ev[i].conjugate() * conv[i]
    _kernel_row((base_q + x) - base_p, half, n, a, phr, phi, ct, st, k)
    for i in range(out.shape[1]):
        for s in range(2 * half + 1):
            out[e, i, s] -= w[i] * k[s]


@njit(**_JIT)
def _small_sin_cos(a):
    """sin(a), cos(a) for |a| < 0.1 by their series (to the last bits of a double: the next terms are < 1e-19)."""
    a2 = a * a
    sn = a * (1.0 - a2 / 6.0 * (1.0 - a2 / 20.0 * (1.0 - a2 / 42.0 * (1.0 - a2 / 72.0))))
    cs = 1.0 - a2 / 2.0 * (1.0 - a2 / 12.0 * (1.0 - a2 / 30.0 * (1.0 - a2 / 56.0 * (1.0 - a2 / 90.0))))
    return sn, cs


@njit(**_JIT)
def _fit_tone(zz, e, x, u, ev, kappa, half, passes, use_grid, project, leak_norm, q_l, qc_l, grid, kgc, kgn, iterations,
              n, a, phr, phi, ct, st, d, zb, k, y, t_d):
    """Least-squares fit of one tone to the bins zz[e] (n_rx, 2 half + 1), from (x, u); returns (x, u, amp).

    ev (n_rx,): exp(i kappa u) at the starting u on entry, at the returned u on exit (the steering factors of
    one direction are computed once: the bins' beamforming and the first direction step share them, and the
    amplitude's are the next pass's and the next fit's).

    Per pass (:func:`localizer.tone_fit.refine_frequency`, :func:`~localizer.tone_fit.refine_direction`): the
    bins beamformed at u; the frequency from the best point of the start grid (``use_grid``), then Newton
    on |sum conj(K) zb|^2 / sum |K|^2 (central differences); the channel values matched to K; the
    direction by Newton on |sum y exp(i kappa u)|^2. With ``project`` the data are first projected onto
    the complement of the leakage subspace (orthonormal basis q_l (M, D), qc_l its conjugate: the joint
    tone-and-leakage fit, :func:`localizer.tone_fit.fit_tone_with_leakage`; ``leak_norm`` alone: zz is
    already projected); the kernel's projection then only enters its norm (|P K|^2 = |K|^2 - |Q^H K|^2;
    conj(P K) . zb = conj(K) . zb for projected data).
    d (n_rx, M), zb, k (M), y (n_rx), t_d (D): work arrays.
    """
    n_rx = zz.shape[1]
    m = 2 * half + 1
    nd = q_l.shape[1]
    real_k = a.size == 1
    for i in range(n_rx):
        for c in range(m):
            d[i, c] = zz[e, i, c]
        if project:  # d = zz perp^T = zz - (zz conj(Q)) Q^T
            for b in range(nd):
                s = 0j
                for r in range(m):
                    s += zz[e, i, r] * qc_l[r, b]
                t_d[b] = s
            for c in range(m):
                s = 0j
                for b in range(nd):
                    s += q_l[c, b] * t_d[b]
                d[i, c] -= s
    g = np.empty(3)
    for _ in range(passes):
        for c in range(m):
            s = 0j
            for i in range(n_rx):
                s += d[i, c] * ev[i]  # the steering undone
            zb[c] = s
        if use_grid:
            best = -1.0
            for q in range(grid.size):
                s = 0j
                for c in range(m):
                    s += kgc[q, c] * zb[c]
                v = (s.real * s.real + s.imag * s.imag) / kgn[q]
                if v > best:
                    best = v
                    x = grid[q]
        nrm = 1.0
        n_eval = 3 * iterations + 1  # three objective values per Newton step, then the kernel at the result
        for it in range(n_eval):
            last = it == n_eval - 1
            xx = x if last else x + ((it % 3) - 1.0) * _EPS
            _kernel_row(xx, half, n, a, phr, phi, ct, st, k)
            nrm = 0.0
            if real_k:  # the rectangular window's kernel is real: the same products without the zero parts
                for c in range(m):
                    nrm += k[c].real * k[c].real
                if project or leak_norm:
                    for b in range(nd):
                        sr = 0.0
                        si = 0.0
                        for r in range(m):
                            sr += qc_l[r, b].real * k[r].real
                            si += qc_l[r, b].imag * k[r].real
                        nrm -= sr * sr + si * si
                if last:
                    break
                sr = 0.0
                si = 0.0
                for c in range(m):
                    sr += k[c].real * zb[c].real
                    si += k[c].real * zb[c].imag
                g[it % 3] = (sr * sr + si * si) / nrm
            else:
                for c in range(m):
                    nrm += k[c].real * k[c].real + k[c].imag * k[c].imag
                if project or leak_norm:
                    for b in range(nd):
                        s = 0j
                        for r in range(m):
                            s += qc_l[r, b] * k[r]
                        nrm -= s.real * s.real + s.imag * s.imag
                if last:
                    break
                s = 0j
                for c in range(m):
                    s += k[c].conjugate() * zb[c]
                g[it % 3] = (s.real * s.real + s.imag * s.imag) / nrm
            if it % 3 == 2:
                d1 = (g[2] - g[0]) / (2 * _EPS)
                d2 = (g[2] - 2 * g[1] + g[0]) / _EPS ** 2
                if d2 < 0:
                    step = -d1 / d2
                else:
                    step = 0.05 if d1 > 0 else (-0.05 if d1 < 0 else 0.0)
                x = min(max(x + min(max(step, -0.125), 0.125), -1.0), 1.0)
        for i in range(n_rx):
            if real_k:
                sr = 0.0
                si = 0.0
                for c in range(m):
                    sr += d[i, c].real * k[c].real
                    si += d[i, c].imag * k[c].real
                y[i] = complex(sr, si) / nrm
            else:
                s = 0j
                for c in range(m):
                    s += d[i, c] * k[c].conjugate()
                y[i] = s / nrm
        for it in range(iterations + 1):
            b0 = 0j
            b1 = 0j
            b2 = 0j
            for i in range(n_rx):
                ei = ev[i]  # exp(i kappa_i u) at the current u (kept up to date below)
                b0 += y[i] * ei
                b1 += complex(-kappa[i] * y[i].imag, kappa[i] * y[i].real) * ei
                b2 += (-(kappa[i] ** 2) * y[i]) * ei
            cb0 = b0.conjugate()
            f1 = 2 * (cb0 * b1).real
            f2 = 2 * (b1.real * b1.real + b1.imag * b1.imag + (cb0 * b2).real)
            # Newton inside the main lobe; outside it (not concave) climb by a fixed step
            if f2 < 0:
                step = -f1 / f2
            else:
                step = 0.05 if f1 > 0 else (-0.05 if f1 < 0 else 0.0)
            u_new = min(max(u + min(max(step, -0.1), 0.1), -1.0), 1.0)
            du = u_new - u
            u = u_new
            # the steering factors at the new u: a small turn exp(i kappa_i du) by its series (Newton's late steps),
            # else afresh (the same values to ~1e-15; one pair of library sines per channel and step saved)
            for i in range(n_rx):
                a_i = kappa[i] * du
                if a_i == 0.0:
                    continue
                if abs(a_i) < 0.1:
                    sn, cs = _small_sin_cos(a_i)
                    ev[i] = ev[i] * complex(cs, sn)
                else:
                    t = kappa[i] * u
                    ev[i] = complex(math.cos(t), math.sin(t))
    amp = 0j
    for i in range(n_rx):
        amp += y[i] * ev[i]
    return x, u, amp / n_rx


@njit(**_JIT)
def _project_row(v, q_l, qc_l, t_d, out):
    """out = v - Q Q^H v: the complement of the leakage subspace (orthonormal basis q_l (M, D), qc_l = conj(q_l))."""
    nd = q_l.shape[1]
    m = v.size
    for b in range(nd):
        s = 0j
        for r in range(m):
            s += v[r] * qc_l[r, b]
        t_d[b] = s
    for c in range(m):
        s = 0j
        for b in range(nd):
            s += q_l[c, b] * t_d[b]
        out[c] = v[c] - s


@njit(**_JIT)
def fit_peaks(zs, k0, u0, kappa, partner, conv, noise, n, iterations, h, deflate, use_leak, known, rect_var_den, rows,
              upper, sweep, a, phr, phi, ct, st, proj, gram, n_out, q_l, qc_l, lgrid, lkgc, lkgn, grid, kgc, kgn):
    """Fit every peak of a block: :func:`localizer.tone_fit.fit_peaks_reference`, pair by pair.

    Parameters
    ----------
    zs : ndarray of complex128, shape (P, n_rx, 2L+1)
        Centred, calibrated bins around each coarse peak (offsets -L..L).
    k0, u0 : ndarray of float, shape (P,)
        Coarse bins and direction cosines.
    kappa : ndarray of float, shape (P, n_rx)
        -sign 2 pi x_n / lambda per peak.
    partner : ndarray of int64, shape (P,)
        The other sideband's peak of the same chirp and tag (real sampling), or -1.
    conv : ndarray of complex128, shape (P, n_rx)
        Converts the other sideband's calibration to this peak's.
    noise : ndarray of float32, shape (P,)
        Noise power of one beamformed bin of the search spectrum.
    n : int
        FFT length.
    iterations, h : int
        Newton iterations; fit half-width (bins).
    deflate, use_leak, known : bool
        Partner deflation; leakage model; the other tags' tones subtracted (with ``use_leak``; ``rows`` valid).
    rect_var_den : float
        n_rx times the search window's mean square.
    rows : ndarray of int64, shape (P,)
        Chirp of each peak (>= 0).
    upper : ndarray of bool, shape (P,)
        Upper-sideband peaks.
    sweep : float
        B_s / f_c: the leakage test's tones at each channel's beat frequency
        (:func:`localizer.tone_fit.channel_offsets`); 0: one frequency for all channels.
    a, phr, phi : ndarray of float
        Refinement window coefficients and cos, sin (pi m / n).
    ct, st : ndarray of float
        cos and sin (pi j / n), j = -T..T (T >= L + number of window terms).
    proj, gram : ndarray of complex128
        Leakage coefficients' least-squares projector (D, 2L+1) and the Gram matrix B^H B (D, D) of the
        leakage basis on its n_out outer bins (the fitted leakage power is c^H G c).
    n_out : int
    q_l, qc_l, lgrid, lkgc, lkgn : ndarray
        Orthonormal basis of the leakage subspace (2L+1, D) and its conjugate, start grid, its conjugated
        projected kernels (G, 2L+1) and their norms (the joint tone-and-leakage fit).
    grid, kgc, kgn : ndarray
        Start grid of the plain fit, its conjugated kernels (G, 2h+1) and norms.

    Returns
    -------
    x, u, amp, leak_meas, leak_ratio : ndarray, shape (P,)
        As :func:`localizer.tone_fit.fit_peaks_reference`.
    """
    npk, n_rx, m = zs.shape
    span = (m - 1) // 2
    nj = 2 * h + 1
    # run-time flags and counts: a literal argument (True, 1, 2) would compile _fit_tone once per value
    yes = npk >= 0
    n_pass = np.empty(2, dtype=np.int64)
    n_pass[0] = 1
    n_pass[1] = 2
    e0 = n_pass[0] - 1  # 0, as a run-time int
    min_sep = float(nj)  # known tones closer than the fit's bins are the peak itself, found twice
    x_o = np.zeros(npk)
    u_o = np.empty(npk)
    a_o = np.empty(npk, dtype=np.complex128)
    lm_o = np.empty(npk)
    lr_o = np.zeros(npk)
    ys = np.empty((npk, n_rx), dtype=np.complex128)
    evs = np.empty((npk, n_rx), dtype=np.complex128)  # exp(i kappa u) of each peak at its current u
    zf = np.empty((2, n_rx, nj), dtype=np.complex128)
    zc = np.empty((2, n_rx, m), dtype=np.complex128)
    res = np.empty((2, n_rx, m), dtype=np.complex128)
    pz = np.empty((2, n_rx, m), dtype=np.complex128)
    d = np.empty((n_rx, m), dtype=np.complex128)
    zb = np.empty(m, dtype=np.complex128)
    k = np.empty(m, dtype=np.complex128)
    kp = np.zeros(m, dtype=np.complex128)
    y = np.empty(n_rx, dtype=np.complex128)
    w = np.empty(n_rx, dtype=np.complex128)
    xs = np.empty(2)
    us = np.empty(2)
    amps = np.empty(2, dtype=np.complex128)
    pk = np.empty(2, dtype=np.int64)
    excess = np.zeros(2)
    on = np.zeros(2, dtype=np.bool_)
    sel = np.zeros(2, dtype=np.bool_)
    nd = proj.shape[0]
    dof = nd * n_rx
    coef = np.empty((n_rx, nd), dtype=np.complex128)
    cz = np.empty((2, n_rx, nd), dtype=np.complex128)
    n_jo = 0  # the bins the leakage coefficients use (proj's non-zero columns: the outer bins)
    for j in range(m if use_leak else 0):
        for b in range(nd):
            if proj[b, j] != 0:
                n_jo += 1
                break
    jo = np.empty(n_jo, dtype=np.int64)
    n_jo = 0
    for j in range(m if use_leak else 0):
        for b in range(nd):
            if proj[b, j] != 0:
                jo[n_jo] = j
                n_jo += 1
                break
    p3 = np.empty((3, nd), dtype=np.complex128)
    q3 = np.empty((3, nd), dtype=np.complex128)
    pkk = np.empty(nd, dtype=np.complex128)
    kr = np.empty(m)
    t_d = np.empty(q_l.shape[1], dtype=np.complex128)
    thr = 1.0 + 4.0 / math.sqrt(dof)
    paired = npk > 0
    for p in range(npk):
        lm_o[p] = -np.inf
        u_o[p] = u0[p]
        if partner[p] < 0:
            paired = False
    known = known and use_leak and npk > 1
    # stage 0: each peak's 2h+1 bins from the start grid (frequency and direction are decoupled for one tone:
    # one pass)
    for p in range(npk):
        for i in range(n_rx):
            for j in range(nj):
                zf[0, i, j] = zs[p, i, span - h + j]
        for i in range(n_rx):
            t = kappa[p, i] * u0[p]
            evs[p, i] = complex(math.cos(t), math.sin(t))
        x_o[p], u_o[p], a_o[p] = _fit_tone(zf, e0, 0.0, u0[p], evs[p], kappa[p], h, n_pass[0], yes, not yes, not yes,
                                           q_l, qc_l, grid, kgc, kgn, iterations, n, a, phr, phi, ct, st, d, zb, k, y,
                                           t_d)
        for i in range(n_rx):
            ys[p, i] = y[i]
    # the known tones: every peak's stage-0 tone per channel, and the peaks of each chirp in ascending order
    nrow = 1
    for p in range(npk):
        nrow = max(nrow, rows[p] + 1) if known else 1
    start = np.zeros(nrow + 1, dtype=np.int64)
    order = np.empty(npk if known else 0, dtype=np.int64)
    av = np.empty((npk if known else 0, n_rx), dtype=np.complex128)
    f0 = np.empty(npk if known else 0)
    trq = np.empty((npk if known else 0, 3))  # the sines of _known_trig, per peak
    trp = np.empty((npk if known else 0, 2))
    if known:
        for p in range(npk):
            start[rows[p] + 1] += 1
            f0[p] = k0[p] + x_o[p]
            trq[p, 0] = math.sin(math.pi * (f0[p] - k0[p]))
            trq[p, 1] = math.sin(math.pi * f0[p] / n)
            trq[p, 2] = math.cos(math.pi * f0[p] / n)
            trp[p, 0] = math.sin(math.pi * k0[p] / n)
            trp[p, 1] = math.cos(math.pi * k0[p] / n)
            for i in range(n_rx):
                av[p, i] = a_o[p] * evs[p, i].conjugate()
        for r in range(nrow):
            start[r + 1] += start[r]
        fill = start.copy()
        for p in range(npk):
            order[fill[rows[p]]] = p
            fill[rows[p]] += 1
    for p0 in range(npk):
        q0 = partner[p0]
        if q0 >= 0 and q0 < p0:
            continue  # fitted with its pair
        npair = 1 if q0 < 0 else 2
        pk[0] = p0
        pk[1] = q0
        # each peak's fit bins and leakage coefficients (proj z per channel, on the outer bins where proj is not
        # zero) less the other tags' tones of its chirp; all its 2L+1 bins only if the test fires (below)
        for e in range(npair):
            p = pk[e]
            for i in range(n_rx):
                for j in range(nj):
                    zf[e, i, j] = zs[p, i, span - h + j]
                for b in range(nd if use_leak else 0):
                    s = 0j
                    for jj in range(jo.size):
                        s += proj[b, jo[jj]] * zs[p, i, jo[jj]]
                    cz[e, i, b] = s
            if not known:
                continue
            r = rows[p]
            for idx in range(start[r], start[r + 1]):
                q = order[idx]
                if (q == p or (paired and q == partner[p]) or (not paired and upper[q] != upper[p])
                        or abs(f0[q] - f0[p]) < min_sep):
                    continue  # (closer than the fit's bins: one tone found twice)
                # the rectangular kernel is real: complex-by-real products (the same values as by complex(k, 0))
                sx, sa, ca = _known_trig(f0[q], k0[q], k0[p], trq[q], trp[p])
                _rect_row(sx, sa, ca, span, n, ct, st, kr)
                for b in range(nd):
                    s = 0j
                    for jj in range(jo.size):
                        pb = proj[b, jo[jj]]
                        kv = kr[jo[jj]]
                        s += complex(pb.real * kv, pb.imag * kv)
                    pkk[b] = s
                for i in range(n_rx):
                    wi = av[q, i] * conv[p, i] if upper[q] != upper[p] else av[q, i]
                    for j in range(nj):
                        kv = kr[span - h + j]
                        zf[e, i, j] -= complex(wi.real * kv, wi.imag * kv)
                    for b in range(nd):
                        cz[e, i, b] -= wi * pkk[b]
        # stage 1 (real sampling, or known tones removed): each sideband leaks into its partner's bins, so the
        # partner's fitted tone is subtracted, and the fit repeated from where it was
        if (npair == 2 and deflate) or known:
            for e in range(npair):
                p = pk[e]
                xs[e], us[e], amps[e] = x_o[p], u_o[p], a_o[p]
            if npair == 2 and deflate:
                for e in range(2):
                    p, q = pk[e], pk[1 - e]
                    _tone_sub(zf, e, amps[1 - e], xs[1 - e], evs[q], k0[q], k0[p], conv[p], h, n, a, phr, phi, ct,
                              st, w, k)
            for e in range(npair):
                p = pk[e]
                x_o[p], u_o[p], a_o[p] = _fit_tone(zf, e, xs[e], us[e], evs[p], kappa[p], h, n_pass[0], not yes,
                                                   not yes, not yes, q_l, qc_l, grid, kgc, kgn, iterations, n, a, phr,
                                                   phi, ct, st, d, zb, k, y, t_d)
                for i in range(n_rx):
                    ys[p, i] = y[i]
        if not use_leak:
            continue
        # the test, in the leakage coefficients' space: c = proj (z - y_p K_p - conv y_q K_q) per channel
        for e in range(npair):
            p = pk[e]
            q = pk[1 - e]
            # each channel's tone at its own beat frequency x + d_i (tone_fit.channel_offsets), to second order in
            # d_i (|d_i| < 0.02 bin): the coefficients of K, K' and K'' once per peak
            kbp = 0.0
            kbq = 0.0
            for i in range(n_rx):
                kbp += kappa[p, i]
                kbq += kappa[q, i] if npair == 2 else 0.0
            kbp /= n_rx
            kbq /= n_rx
            _rect_proj3(x_o[p], span, n, ct, st, jo, proj, p3)
            if npair == 2:
                _rect_proj3((k0[q] + x_o[q]) - k0[p], span, n, ct, st, jo, proj, q3)
            for i in range(n_rx):
                dp = (-sweep / (2 * math.pi)) * (kappa[p, i] - kbp) * u_o[p]
                dq = (-sweep / (2 * math.pi)) * (kappa[q, i] - kbq) * u_o[q] if npair == 2 else 0.0
                hp = 0.5 * dp * dp
                hq = 0.5 * dq * dq
                for b in range(nd):
                    s = cz[e, i, b] - ys[p, i] * ((p3[0, b] + dp * p3[1, b]) + hp * p3[2, b])
                    if npair == 2:
                        s -= (ys[pk[1 - e], i] * conv[p, i]) * ((q3[0, b] + dq * q3[1, b]) + hq * q3[2, b])
                    coef[i, b] = s
            lp = 0.0
            for i in range(n_rx):
                for b in range(nd):  # |B c|^2 on the outer bins = c^H G c
                    s = 0j
                    for b2 in range(nd):
                        s += gram[b, b2] * coef[i, b2]
                    lp += (coef[i, b].conjugate() * s).real
            # the noise figures in single precision, as measured; noise alone gives lp ~ rect_var * dof
            rv = np.float32(noise[p] / np.float32(rect_var_den))
            rvd = np.float32(rv * np.float32(dof))
            excess[e] = lp / float(max(rvd, np.float32(0.0)))
            on[e] = excess[e] > thr
            if on[e]:
                den = np.float32(np.float32(n_rx * n_out) * max(rv, np.float32(0.0)))
                lm_o[p] = 10 * math.log10(max(lp - float(rvd), 1e-300) / float(den))
            else:  # what is left below the test's threshold stays in the floor
                lr_o[p] = max(excess[e] - 1.0, 0.0) * dof / (n_rx * n_out)
        # where it fired: the tone and the leakage fitted jointly on all 2L+1 bins (projected), the partner's
        # current tone subtracted (for both partners before either is refitted); again (the same fit) where both
        # fired, with the partner's refitted tone
        for rnd in range(2 if npair == 2 else 1):
            any_on = False
            for e in range(npair):
                sel[e] = on[e] and (rnd == 0 or on[1 - e])
                any_on = any_on or sel[e]
            if not any_on:
                break
            for e in range(npair):
                if not sel[e]:
                    continue
                p = pk[e]
                if rnd == 0:  # all 2L+1 bins less the known tones, projected
                    for i in range(n_rx):
                        for c in range(m):
                            zc[e, i, c] = zs[p, i, c]
                    r = rows[p] if known else 0
                    for idx in range(start[r], start[r + 1] if known else start[r]):
                        q = order[idx]
                        if (q == p or (paired and q == partner[p]) or (not paired and upper[q] != upper[p])
                                or abs(f0[q] - f0[p]) < min_sep):
                            continue
                        sx, sa, ca = _known_trig(f0[q], k0[q], k0[p], trq[q], trp[p])
                        _rect_row(sx, sa, ca, span, n, ct, st, kr)
                        for i in range(n_rx):
                            wi = av[q, i] * conv[p, i] if upper[q] != upper[p] else av[q, i]
                            for c in range(m):
                                zc[e, i, c] -= complex(wi.real * kr[c], wi.imag * kr[c])
                    for i in range(n_rx):
                        _project_row(zc[e, i], q_l, qc_l, t_d, pz[e, i])
                for i in range(n_rx):
                    for c in range(m):
                        res[e, i, c] = pz[e, i, c]
                if npair == 2:
                    q = pk[1 - e]
                    _kernel_row((k0[q] + x_o[q]) - k0[p], span, n, a, phr, phi, ct, st, k)
                    _project_row(k, q_l, qc_l, t_d, kp)
                    for i in range(n_rx):
                        wi = a_o[q] * evs[q, i].conjugate() * conv[p, i]
                        for c in range(m):
                            res[e, i, c] -= wi * kp[c]
            for e in range(npair):
                if sel[e]:
                    p = pk[e]
                    x_o[p], u_o[p], a_o[p] = _fit_tone(res, e, 0.0, u_o[p], evs[p], kappa[p], span, n_pass[1], yes,
                                                       not yes, yes,
                                                       q_l, qc_l, lgrid, lkgc, lkgn, iterations, n, a, phr, phi, ct,
                                                       st, d, zb, k, y, t_d)
    return x_o, u_o, a_o, lm_o, lr_o


@njit(**_JIT)
def fit_and_store(zs, k0, u0, kappa, partner, conv, noise, rows, upper, col, n, iterations, h, deflate, use_leak,
                  rect_var_den, sweep, sample_rate_hz, k0c, consts, f_o, u_o, ph_o, snr_o, leak_o):
    """:func:`fit_peaks` on the peaks of :func:`localizer.peak_kernels.detect_peaks`, and the results written
    (frequency Hz, direction cosine, phase, SNR dB against noise plus the leakage left, measured leakage dB)
    into ``*_o[0]`` (upper) and ``*_o[1]`` (lower), shape (2, B, n_tags), at chirp rows[p] and column col[p // 2]."""
    npk, n_rx, _ = zs.shape
    (a, phr, phi, ct, st, proj, gram, n_out, q_l, qc_l, lgrid, lkgc, lkgn, grid, kgc, kgn) = consts
    x, u, amp, lm, lr = fit_peaks(zs, k0, u0, kappa, partner, conv, noise, n, iterations, h, deflate, use_leak,
                                  use_leak, rect_var_den, rows, upper, sweep, a, phr, phi, ct, st, proj, gram, n_out,
                                  q_l, qc_l, lgrid, lkgc, lkgn, grid, kgc, kgn)
    for p in range(npk):
        e = 0 if upper[p] else 1
        b = rows[p]
        c = col[p // 2]
        pw = abs(amp[p] * k0c * n_rx) ** 2
        snr_o[e, b, c] = 10 * math.log10(max(pw, 1e-30) / max(float(noise[p]) * (1.0 + lr[p]), 1e-30))
        f_o[e, b, c] = (k0[p] + x[p]) * sample_rate_hz / n
        u_o[e, b, c] = u[p]
        ph_o[e, b, c] = math.atan2(amp[p].imag, amp[p].real)
        leak_o[e, b, c] = lm[p]
