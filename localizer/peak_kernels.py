"""Compiled search and fit of :func:`localizer.spectrum.measure_peaks` (numba).

Two calls per block of chirps replace ~150 numpy calls on arrays of a few peaks, whose per-call
overhead was most of the live chirp's time (issue 16 item 6, docs/localizer.md "Speed"):

* :func:`localizer.search_kernels.search_windows` (re-exported): each tag window's channel-summed
  search powers (the cosine window applied to the unwindowed spectrum, calibration and centring),
  the noise median, the preselected beams and the partner search of every chirp and tag;
* :func:`detect_and_fit`: detection, each peak's bins (:func:`gather_bins`), the fit
  (:func:`fit_peaks`: frequency and direction Newton steps, the partner sideband's deflation, the
  chi-square test of the local leakage model and the joint tone-and-leakage fit, pair by pair) and
  the results.

The arithmetic is that of the numpy reference (``measure_peaks(..., compiled=False)``,
:func:`localizer.tone_fit.fit_peaks_reference`): the single-precision stages bit for bit (complex64
products with FMA as numpy computes them, the same sums and roundings), the double-precision fit up
to the order of its sums and algebraically equal forms (~1e-15 relative; ``tests/test_peak_kernels.py``).

Compiled on first use and cached on disk (``cache=True``, no fastmath); only
:mod:`localizer.spectrum`'s compiled path imports this module (and numba).

References
----------
DragonFly paper, section 3.1 (eq. 3); :mod:`localizer.tone_fit` for the model.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the single-precision helpers and the coarse search live in localizer.search_kernels (re-exported here)
from .search_kernels import _cmul64, _fma32, _kth_smallest, search_windows  # noqa: F401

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
def _tone_sub(out, e, amp, x, u, kappa, base_q, base_p, conv, half, n, a, phr, phi, ct, st, w, k):
    """out[e, i, s] -= amp exp(-i kappa_i u) conv_i K((base_q + x) - (base_p + s)), s = -half..half: the partner's
    fitted tone (coarse bin base_q) in a peak's bins (coarse bin base_p). w (n_rx,), k (2 half + 1,): work arrays."""
    for i in range(out.shape[1]):
        t = -(kappa[i] * u)
        w[i] = amp * complex(math.cos(t), math.sin(t)) * conv[i]
    _kernel_row((base_q + x) - base_p, half, n, a, phr, phi, ct, st, k)
    for i in range(out.shape[1]):
        for s in range(2 * half + 1):
            out[e, i, s] -= w[i] * k[s]


@njit(**_JIT)
def _fit_tone(zz, e, x, u, kappa, half, passes, use_grid, project, leak_norm, q_l, qc_l, grid, kgc, kgn, iterations, n,
              a, phr, phi, ct, st, d, zb, k, y, t_d):
    """Least-squares fit of one tone to the bins zz[e] (n_rx, 2 half + 1), from (x, u); returns (x, u, amp).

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
        for i in range(n_rx):
            t = kappa[i] * u
            y[i] = complex(math.cos(t), math.sin(t))  # y: the steering undone, for now
        for c in range(m):
            s = 0j
            for i in range(n_rx):
                s += d[i, c] * y[i]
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
        for _ in range(iterations + 1):
            b0 = 0j
            b1 = 0j
            b2 = 0j
            for i in range(n_rx):
                t = kappa[i] * u
                ei = complex(math.cos(t), math.sin(t))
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
            u = min(max(u + min(max(step, -0.1), 0.1), -1.0), 1.0)
    amp = 0j
    for i in range(n_rx):
        t = kappa[i] * u
        amp += y[i] * complex(math.cos(t), math.sin(t))
    return x, u, amp / n_rx


@njit(**_JIT)
def fit_peaks(zs, k0, u0, kappa, partner, conv, noise, n, iterations, h, deflate, use_leak, rect_var_den, a, phr, phi,
              ct, st, proj, gram, n_out, q_l, qc_l, lgrid, lkgc, lkgn, grid, kgc, kgn):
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
        Converts the partner's calibration to this peak's.
    noise : ndarray of float32, shape (P,)
        Noise power of one beamformed bin of the search spectrum.
    n : int
        FFT length.
    iterations, h : int
        Newton iterations; fit half-width (bins).
    deflate, use_leak : bool
        Partner deflation; leakage model.
    rect_var_den : float
        n_rx times the search window's mean square.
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
    one = np.ones(n_rx, dtype=np.complex128)
    x_o = np.zeros(npk)
    u_o = np.empty(npk)
    a_o = np.empty(npk, dtype=np.complex128)
    lm_o = np.empty(npk)
    lr_o = np.zeros(npk)
    zf = np.empty((2, n_rx, nj), dtype=np.complex128)
    res = np.empty((2, n_rx, m), dtype=np.complex128)
    d = np.empty((n_rx, m), dtype=np.complex128)
    zb = np.empty(m, dtype=np.complex128)
    k = np.empty(m, dtype=np.complex128)
    y = np.empty(n_rx, dtype=np.complex128)
    w = np.empty(n_rx, dtype=np.complex128)
    xs = np.empty(2)
    us = np.empty(2)
    amps = np.empty(2, dtype=np.complex128)
    pk = np.empty(2, dtype=np.int64)
    excess = np.zeros(2)
    on = np.zeros(2, dtype=np.bool_)
    nd = proj.shape[0]
    dof = nd * n_rx
    coef = np.empty((n_rx, nd), dtype=np.complex128)
    pz = np.empty((2, n_rx, m), dtype=np.complex128)
    cz = np.empty((2, n_rx, nd), dtype=np.complex128)
    pkern = np.empty(nd, dtype=np.complex128)
    t_d = np.empty(q_l.shape[1], dtype=np.complex128)
    thr = 1.0 + 4.0 / math.sqrt(dof)
    for p in range(npk):
        lm_o[p] = -np.inf
        u_o[p] = u0[p]
    for p0 in range(npk):
        q0 = partner[p0]
        if q0 >= 0 and q0 < p0:
            continue  # fitted with its pair
        npair = 1 if q0 < 0 else 2
        pk[0] = p0
        pk[1] = q0
        # stage 0: the fit's 2h+1 bins from the start grid (frequency and direction are decoupled for one
        # tone: one pass); stage 1 (real sampling): each sideband leaks into its partner's bins, so the
        # partner's fitted tone is subtracted and the fit repeated from where it was
        for stage in range(2 if (npair == 2 and deflate) else 1):
            for e in range(npair):
                p = pk[e]
                xs[e], us[e], amps[e] = x_o[p], u_o[p], a_o[p]
                for i in range(n_rx):
                    for j in range(nj):
                        zf[e, i, j] = zs[p, i, span - h + j]
            if stage == 1:
                for e in range(2):
                    p, q = pk[e], pk[1 - e]
                    _tone_sub(zf, e, amps[1 - e], xs[1 - e], us[1 - e], kappa[q], k0[q], k0[p], conv[p], h, n, a,
                              phr, phi, ct, st, w, k)
            for e in range(npair):
                p = pk[e]
                x_o[p], u_o[p], a_o[p] = _fit_tone(zf, e, xs[e], us[e], kappa[p], h, n_pass[0], stage == 0, not yes,
                                                   not yes, q_l, qc_l, grid, kgc, kgn, iterations, n, a, phr, phi, ct,
                                                   st, d, zb, k, y, t_d)
        if not use_leak:
            continue
        # the rounds are linear in the bins: project them once, P zs (the joint fit's data) and proj zs (the
        # leakage coefficients of the test), and remove the tones' projections round by round
        for e in range(npair):
            p = pk[e]
            for i in range(n_rx):
                for b in range(nd):
                    s = 0j
                    for j in range(m):
                        s += zs[p, i, j] * qc_l[j, b]
                    t_d[b] = s
                for j in range(m):
                    s = 0j
                    for b in range(nd):
                        s += q_l[j, b] * t_d[b]
                    pz[e, i, j] = zs[p, i, j] - s
                for b in range(nd):
                    s = 0j
                    for j in range(m):
                        s += zs[p, i, j] * proj[b, j]
                    cz[e, i, b] = s
        for _ in range(3):
            any_on = False
            # each peak's bins less its partner's current tone (the joint fit's data, for both partners before
            # either is refitted); the test's residual also less its own tone
            for e in range(npair):
                p = pk[e]
                for i in range(n_rx):
                    for b in range(nd):
                        coef[i, b] = cz[e, i, b]
                    for j in range(m):
                        res[e, i, j] = pz[e, i, j]
                for tone in range(npair):  # the partner's tone (fit data and test), then the peak's own (test)
                    q = pk[1 - e] if (npair == 2 and tone == 0) else p
                    if npair == 2 and tone == 0:
                        _kernel_row((k0[q] + x_o[q]) - k0[p], span, n, a, phr, phi, ct, st, k)
                    else:
                        _kernel_row(x_o[p], span, n, a, phr, phi, ct, st, k)
                    for b in range(nd):
                        s = 0j
                        s2 = 0j
                        for j in range(m):
                            s += proj[b, j] * k[j]
                            s2 += qc_l[j, b] * k[j]
                        pkern[b] = s
                        t_d[b] = s2
                    partner_tone = npair == 2 and tone == 0
                    for i in range(n_rx):
                        t = -(kappa[q, i] * u_o[q])
                        wi = a_o[q] * complex(math.cos(t), math.sin(t)) * (conv[p, i] if partner_tone else 1.0)
                        for b in range(nd):
                            coef[i, b] -= wi * pkern[b]
                        if partner_tone:
                            for j in range(m):
                                s = 0j
                                for b in range(nd):
                                    s += q_l[j, b] * t_d[b]
                                res[e, i, j] -= wi * (k[j] - s)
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
                    any_on = True
                else:
                    lm_o[p] = -np.inf
            if not any_on:
                break
            # peaks with leakage: the tone and the leakage fitted jointly on all 2L+1 bins (data projected)
            for e in range(npair):
                if on[e]:
                    p = pk[e]
                    x_o[p], u_o[p], a_o[p] = _fit_tone(res, e, 0.0, u_o[p], kappa[p], span, n_pass[1], yes, not yes,
                                                       yes, q_l, qc_l, lgrid, lkgc, lkgn, iterations, n, a, phr, phi,
                                                       ct, st, d, zb, k, y, t_d)
        for e in range(npair):
            if not on[e]:  # what is left below the test's threshold stays in the floor
                lr_o[pk[e]] = max(excess[e] - 1.0, 0.0) * dof / (n_rx * n_out)
    return x_o, u_o, a_o, lm_o, lr_o


@njit(**_JIT)
def gather_bins(r_up, r_lo, rows, k0, upper_peak, span, g_u, g_l, cvec):
    """zs[p, i, s] = r[rows_p, i, k_s] g_i cvec[k_s] (complex64 products, then complex128), k_s = clip(k0_p + s - span):
    the bins of each peak for the fit, from ``r_up`` (upper-sideband peaks, gain g_u) or ``r_lo`` (g_l)."""
    npk = rows.size
    n_rx = r_up.shape[1]
    nb = r_up.shape[2]
    m = 2 * span + 1
    zs = np.empty((npk, n_rx, m), dtype=np.complex128)
    for p in range(npk):
        for s in range(m):
            k = min(max(k0[p] + s - span, 0), nb - 1)
            for i in range(n_rx):
                if upper_peak[p]:
                    v = _cmul64(_cmul64(r_up[rows[p], i, k], g_u[i]), cvec[k])
                else:
                    v = _cmul64(_cmul64(r_lo[rows[p], i, k], g_l[i]), cvec[k])
                zs[p, i, s] = complex(v.real, v.imag)
    return zs


@njit(**_JIT)
def detect_and_fit(score, i1, k1, k2, sgnf, noise_a, lo, tags, min_snr_db, r_up, r_lo, g_u, g_l, cvec, ugrid, xr,
                   wavelength_m, conv_u, conv_l, paired, deflate, use_leak, span, n, iterations, h, rect_var_den,
                   sample_rate_hz, k0c, consts, det_o, f_o, u_o, ph_o, snr_o, leak_o):
    """Detection, peak bins, fit and results of :func:`localizer.spectrum.measure_peaks` after :func:`localizer.search_kernels.search_windows`.

    A tag is detected on a chirp when its pair's weaker peak is ``min_snr_db`` above the noise (single
    precision, as numpy has it). Each detected pair's bins are gathered (:func:`gather_bins`) and fitted
    (:func:`fit_peaks`, pair by pair; ``paired``: real sampling, the partner's tone is deflated), and its
    frequencies (Hz), direction cosines, phases, SNRs (dB, against noise plus the leakage left) and
    measured leakage (dB) written into the result arrays ``*_o[0]`` (upper) and ``*_o[1]`` (lower), shape
    (2, B, n_tags), at column tags[t]; det_o[b, tags[t]] the detections.
    """
    bsz, nt = score.shape
    n_rx = r_up.shape[1]
    thr = np.float32(min_snr_db)
    tiny = np.float32(1e-30)
    npair = 0
    for t in range(nt):
        for b in range(bsz):
            q = max(score[b, t], tiny) / max(noise_a[b, t], tiny)
            det = np.float32(10.0) * np.log10(q) >= thr
            det_o[b, tags[t]] = det
            if det:
                npair += 1
    if npair == 0:
        return
    npk = 2 * npair
    rows = np.empty(npk, dtype=np.int64)
    k0i = np.empty(npk, dtype=np.int64)
    upper = np.empty(npk, dtype=np.bool_)
    u0 = np.empty(npk)
    noise = np.empty(npk, dtype=np.float32)
    partner = np.full(npk, -1, dtype=np.int64)
    col = np.empty(npair, dtype=np.int64)
    p = 0
    for t in range(nt):
        for b in range(bsz):
            if det_o[b, tags[t]]:
                up_first = sgnf[b, t] > 0
                for e in range(2):  # upper, then lower
                    rows[p + e] = b
                    k0i[p + e] = lo[t] + ((k1[b, t] if up_first else k2[b, t]) if e == 0 else
                                          (k2[b, t] if up_first else k1[b, t]))
                    upper[p + e] = e == 0
                    u0[p + e] = ugrid[i1[b, t]]
                    noise[p + e] = noise_a[b, t]
                if paired:
                    partner[p] = p + 1
                    partner[p + 1] = p
                col[p // 2] = tags[t]
                p += 2
    zs = gather_bins(r_up, r_lo, rows, k0i, upper, span, g_u, g_l, cvec)
    kappa = np.empty((npk, n_rx))
    conv = np.ones((npk, n_rx), dtype=np.complex128)
    k0 = np.empty(npk)
    for p in range(npk):
        s = -1.0 if upper[p] else 1.0
        k0[p] = float(k0i[p])
        for i in range(n_rx):
            kappa[p, i] = (-s * 2) * math.pi * xr[i] / wavelength_m
            if paired:  # the partner's data are calibrated by g (upper) or conj(g) (lower)
                conv[p, i] = conv_u[i] if not upper[p] else conv_l[i]
    (a, phr, phi, ct, st, proj, gram, n_out, q_l, qc_l, lgrid, lkgc, lkgn, grid, kgc, kgn) = consts
    x, u, amp, lm, lr = fit_peaks(zs, k0, u0, kappa, partner, conv, noise, n, iterations, h, deflate and paired,
                                  use_leak, rect_var_den, a, phr, phi, ct, st, proj, gram, n_out, q_l, qc_l, lgrid,
                                  lkgc, lkgn, grid, kgc, kgn)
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
