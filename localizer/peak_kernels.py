"""Compiled search and fit of :func:`localizer.spectrum.measure_peaks` (numba).

Three calls per block of chirps replace ~150 numpy calls on arrays of a few peaks, whose per-call
overhead was most of the live chirp's time (issue 16 item 6, docs/localizer.md "Speed"):

* :func:`window_bins`: each tag window's search bins (the cosine window applied to the unwindowed
  spectrum, calibration and centring), their channel-summed powers and the noise median;
* :func:`search_pairs`: the preselected beams and the partner search of every chirp and tag;
* :func:`detect_and_fit`: detection, each peak's bins (:func:`gather_bins`), the fit
  (:func:`localizer.fit_kernels.fit_peaks`: frequency and direction Newton steps, the other tags' and
  the partner sideband's tones subtracted, the chi-square test of the local leakage model and, where it
  fires, the joint tone-and-leakage fit, pair by pair) and the results.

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
from llvmlite import ir
from numba import njit, types
from numba.core.extending import intrinsic

_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as numpy's


@intrinsic
def _fma32(typingctx, a, b, c):
    """a * b + c in single precision, rounded once (LLVM's fma)."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        f = ir.FloatType()
        return builder.call(builder.module.declare_intrinsic("llvm.fma", [f], ir.FunctionType(f, [f, f, f])), args)
    return sig, codegen


@njit(**_JIT)
def _cmul64(x, y):
    """complex64 product as numpy computes it with FMA (x86-64-v3): re = fma(xr, yr, -(xi yi)), im = fma(xr, yi, xi yr)."""
    return np.complex64(complex(_fma32(x.real, y.real, -(x.imag * y.imag)), _fma32(x.real, y.imag, x.imag * y.real)))


@njit(**_JIT)
def search_pairs(xu, xl, psum_u, psum_l, lo, nk, centre, tol, s_up, s_lo, preselect, guard):
    """The coarse pair search of :func:`localizer.spectrum.measure_peaks` (``preselect`` > 0), every chirp and tag.

    Candidate A: the strongest upper-sideband cell (bin, beam) above f_m - tol among the ``preselect``
    bins of most channel-summed power, its partner the strongest bin of the lower sideband in the
    same beam, at least ``guard`` bins below and with (f_up + f_lo)/2 within tol + 1/2 bin of f_m;
    candidate B the same from the lower sideband. The pair whose weaker peak is stronger wins.

    Parameters
    ----------
    xu, xl : ndarray of complex64, shape (B, n_rx, T, W)
        Calibrated, centred search-window bins of each tag (padded to W; xl may be xu).
    psum_u, psum_l : ndarray of float32, shape (B, T, W)
        Their channel-summed powers.
    lo, nk : ndarray of int64, shape (T,)
        First bin and width of each window.
    centre, tol : ndarray of float, shape (T,)
        f_m and its tolerance (bins).
    s_up, s_lo : ndarray of complex64, shape (n_beams, n_rx)
        Beamformers.
    preselect, guard : int

    Returns
    -------
    score : ndarray of float32, shape (B, T)
        Beamformed power of the pair's weaker peak (-1 if none).
    i1, k1, k2, sgn : ndarray of int64, shape (B, T)
        Beam, column of the first and of the second peak, +1 if the first is the upper sideband.
    """
    bsz, n_rx, nt, wd = xu.shape
    n_beams = s_up.shape[0]
    score = np.empty((bsz, nt), dtype=np.float32)
    i1_o = np.zeros((bsz, nt), dtype=np.int64)
    k1_o = np.zeros((bsz, nt), dtype=np.int64)
    k2_o = np.zeros((bsz, nt), dtype=np.int64)
    sg_o = np.ones((bsz, nt), dtype=np.int64)
    top = np.empty(preselect, dtype=np.int64)
    topv = np.empty(preselect, dtype=np.float32)
    neg = np.float32(-1.0)
    for b in range(bsz):
        for t in range(nt):
            best = neg
            for cand in range(2):
                upper_first = cand == 0
                x1 = xu if upper_first else xl
                x2 = xl if upper_first else xu
                s1 = s_up if upper_first else s_lo
                s2 = s_lo if upper_first else s_up
                ps = psum_u if upper_first else psum_l
                edge = centre[t] - tol[t] if upper_first else centre[t] + tol[t]
                # the preselected bins: the largest channel sums in the region (-1 outside it)
                for q in range(preselect):
                    topv[q] = np.float32(-np.inf)
                    top[q] = 0
                for col in range(wd):
                    kb = float(lo[t] + col)
                    inreg = col < nk[t] and (kb >= edge if upper_first else kb <= edge)
                    v = ps[b, t, col] if inreg else neg
                    if v > topv[preselect - 1]:
                        q = preselect - 1
                        while q > 0 and v > topv[q - 1]:
                            topv[q] = topv[q - 1]
                            top[q] = top[q - 1]
                            q -= 1
                        topv[q] = v
                        top[q] = col
                p1 = neg
                i1 = 0
                k1 = top[0]
                for q in range(preselect):
                    col = top[q]
                    kb = float(lo[t] + col)
                    inreg = col < nk[t] and (kb >= edge if upper_first else kb <= edge)
                    for beam in range(n_beams):
                        acc = np.complex64(0)
                        for i in range(n_rx):
                            acc += x1[b, i, t, col] * s1[beam, i]
                        pw = acc.real * acc.real + acc.imag * acc.imag if inreg else neg
                        if pw > p1:
                            p1 = pw
                            i1 = beam
                            k1 = col
                # the partner: the strongest bin of the other sideband in the same beam
                p2 = neg
                k2 = 0
                first = True
                for col in range(wd):
                    kk = lo[t] + col
                    k1b = lo[t] + k1
                    ok = kk <= k1b - guard if upper_first else kk >= k1b + guard
                    mid = 0.5 * (kk + k1b)
                    ok = ok and abs(mid - centre[t]) <= tol[t] + 0.5 and col < nk[t]
                    if ok:
                        acc = np.complex64(0)
                        for i in range(n_rx):
                            acc += s2[i1, i] * x2[b, i, t, col]
                        pw = acc.real * acc.real + acc.imag * acc.imag
                    else:
                        pw = neg
                    if first or pw > p2:
                        p2 = pw
                        k2 = col
                        first = False
                sc = min(p1, p2)
                if cand == 0 or sc > best:
                    best = sc
                    score[b, t] = sc
                    i1_o[b, t] = i1
                    k1_o[b, t] = k1
                    k2_o[b, t] = k2
                    sg_o[b, t] = 1 if upper_first else -1
    return score, i1_o, k1_o, k2_o, sg_o


@njit(**_JIT)
def _kth_smallest(v, kth, work):
    """The kth smallest value of v (0-based; np.partition's v[kth]), by quickselect on a copy in ``work``."""
    nv = v.size
    for i in range(nv):
        work[i] = v[i]
    lo, hi = 0, nv - 1
    while lo < hi:
        pivot = work[(lo + hi) // 2]
        i, j = lo, hi
        while i <= j:
            while work[i] < pivot:
                i += 1
            while work[j] > pivot:
                j -= 1
            if i <= j:
                work[i], work[j] = work[j], work[i]
                i += 1
                j -= 1
        if kth <= j:
            hi = j
        elif kth >= i:
            lo = i
        else:
            break
    return work[kth]


@njit(**_JIT)
def window_bins(upper, lower, fac_u, fac_l, lo, nk, wd, separate, med, n_win, c0, c1, c2):
    """The search arrays of :func:`localizer.spectrum.measure_peaks`: calibrated, centred window bins, their
    channel-summed powers and the noise per beamformed bin (median / ``med``), bit for bit numpy's.

    upper, lower (B, n_rx, n_bins) complex64, windowed on the fly when ``n_win`` > 0: bin k of the
    cosine-sum-windowed spectrum is c0 X_k + sum_m c_m (X_{k-m} + X_{k+m}) (m < n_win <= 3; c_m = (-1)^m a_m / 2
    in single precision, the roundings of :func:`localizer.spectrum.window_from_rect`); fac_u, fac_l
    (n_rx, n_bins) complex64 (calibration times centring); lo, nk (T,) window starts and widths; wd the padded width; ``separate``: the lower
    sideband gets its own bins (complex sampling or a calibration with phases). Returns
    xu, xl (B, n_rx, T, wd) complex64 (xl is xu unless separate), psum_u, psum_l (B, T, wd) float32 and
    noise (B, T) float32.
    """
    bsz, n_rx, _ = upper.shape
    nt = lo.size
    xu = np.zeros((bsz, n_rx, nt, wd), dtype=np.complex64)
    xl = np.zeros((bsz, n_rx, nt, wd), dtype=np.complex64) if separate else xu
    psum_u = np.zeros((bsz, nt, wd), dtype=np.float32)
    psum_l = np.zeros((bsz, nt, wd), dtype=np.float32) if separate else psum_u
    noise = np.empty((bsz, nt), dtype=np.float32)
    med32 = np.float32(med)
    work = np.empty(wd, dtype=np.float32)
    lower_is_upper = lower.ctypes.data == upper.ctypes.data  # real sampling: one windowed value per bin
    for b in range(bsz):
        for t in range(nt):
            for i in range(n_rx):
                for c in range(nk[t]):
                    k = lo[t] + c
                    w = upper[b, i, k]
                    if n_win > 0:
                        re = c0 * w.real
                        im = c0 * w.imag
                        if n_win > 1:
                            re = re + c1 * (upper[b, i, k - 1].real + upper[b, i, k + 1].real)
                            im = im + c1 * (upper[b, i, k - 1].imag + upper[b, i, k + 1].imag)
                        if n_win > 2:
                            re = re + c2 * (upper[b, i, k - 2].real + upper[b, i, k + 2].real)
                            im = im + c2 * (upper[b, i, k - 2].imag + upper[b, i, k + 2].imag)
                        w = np.complex64(complex(re, im))
                    v = _cmul64(w, fac_u[i, k])
                    xu[b, i, t, c] = v
                    pw = v.real * v.real + v.imag * v.imag
                    psum_u[b, t, c] = pw if i == 0 else psum_u[b, t, c] + pw
                    if separate:
                        if n_win > 0 and lower_is_upper:
                            wl = w
                        else:
                            wl = lower[b, i, k]
                            if n_win > 0:
                                re = c0 * wl.real
                                im = c0 * wl.imag
                                if n_win > 1:
                                    re = re + c1 * (lower[b, i, k - 1].real + lower[b, i, k + 1].real)
                                    im = im + c1 * (lower[b, i, k - 1].imag + lower[b, i, k + 1].imag)
                                if n_win > 2:
                                    re = re + c2 * (lower[b, i, k - 2].real + lower[b, i, k + 2].real)
                                    im = im + c2 * (lower[b, i, k - 2].imag + lower[b, i, k + 2].imag)
                                wl = np.complex64(complex(re, im))
                        v = _cmul64(wl, fac_l[i, k])
                        xl[b, i, t, c] = v
                        pw = v.real * v.real + v.imag * v.imag
                        psum_l[b, t, c] = pw if i == 0 else psum_l[b, t, c] + pw
            noise[b, t] = _kth_smallest(psum_u[b, t, :nk[t]], nk[t] // 2, work) / med32  # upper middle
    return xu, xl, psum_u, psum_l, noise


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


def detect_and_fit(score, i1, k1, k2, sgnf, noise_a, lo, tags, min_snr_db, r_up, r_lo, g_u, g_l, cvec, ugrid, xr,
                   wavelength_m, conv_u, conv_l, paired, deflate, use_leak, span, n, iterations, h, rect_var_den,
                   sample_rate_hz, k0c, consts, det_o, f_o, u_o, ph_o, snr_o, leak_o):
    """Detection, peak bins, fit and results of :func:`localizer.spectrum.measure_peaks` after :func:`search_pairs`.

    A tag is detected on a chirp when its pair's weaker peak is ``min_snr_db`` above the noise (single
    precision, as numpy has it). Each detected pair's bins are gathered (:func:`gather_bins`) and fitted
    (:func:`localizer.fit_kernels.fit_peaks`, pair by pair; ``paired``: real sampling, the partner's tone is
    deflated), and its frequencies (Hz), direction cosines, phases, SNRs (dB, against noise plus the leakage
    left) and measured leakage (dB) written into the result arrays ``*_o[0]`` (upper) and ``*_o[1]`` (lower),
    shape (2, B, n_tags), at column tags[t]; det_o[b, tags[t]] the detections.

    Two compiled calls, :func:`detect_peaks` here and :func:`localizer.fit_kernels.fit_and_store`, joined in
    Python: numba's disk cache checks only the source file of the function it caches, so a compiled function
    that called into another module would keep running that module's old code after it changed.
    """
    from .fit_kernels import fit_and_store

    zs, k0, u0, kappa, partner, conv, noise, rows, upper, col = detect_peaks(
        score, i1, k1, k2, sgnf, noise_a, lo, tags, min_snr_db, r_up, r_lo, g_u, g_l, cvec, ugrid, xr, wavelength_m,
        conv_u, conv_l, paired, span, det_o)
    if zs.shape[0]:
        fit_and_store(zs, k0, u0, kappa, partner, conv, noise, rows, upper, col, n, iterations, h, deflate and paired,
                      use_leak, rect_var_den, sample_rate_hz, k0c, consts, f_o, u_o, ph_o, snr_o, leak_o)


@njit(**_JIT)
def detect_peaks(score, i1, k1, k2, sgnf, noise_a, lo, tags, min_snr_db, r_up, r_lo, g_u, g_l, cvec, ugrid, xr,
                 wavelength_m, conv_u, conv_l, paired, span, det_o):
    """The detections (det_o) and the detected peaks' bins and fit inputs of :func:`detect_and_fit`.

    Returns zs (P, n_rx, 2 span + 1), k0, u0 (P,), kappa (P, n_rx), partner (P,), conv (P, n_rx), noise
    (P,) float32, rows (P,), upper (P,) and the tag column of each pair (P / 2,): pairs of peaks (upper,
    lower) of the detected (tag, chirp) cells, tag-major (P = 0 when none).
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
    return zs, k0, u0, kappa, partner, conv, noise, rows, upper, col
