"""Compiled search and fit of :func:`localizer.spectrum.measure_peaks` (numba).

Two stages per block of chirps replace ~150 numpy calls on arrays of a few peaks, whose per-call
overhead was most of the live chirp's time (issue 16 item 6, docs/localizer.md "Speed"):

* :func:`localizer.search_kernels.search_windows` (re-exported): each tag window's channel-summed
  search powers (the cosine window applied to the unwindowed spectrum, calibration and centring),
  the noise median, the preselected beams and the partner search of every chirp and tag;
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
from numba import njit

# the single-precision helpers and the coarse search live in localizer.search_kernels (re-exported here)
from .search_kernels import _cmul64, _fma32, _kth_smallest, search_windows  # noqa: F401

_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as numpy's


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
                   wavelength_m, conv_u, conv_l, paired, deflate, use_leak, span, n, iterations, h, rect_var_den, sweep,
                   sample_rate_hz, k0c, consts, det_o, f_o, u_o, ph_o, snr_o, leak_o):
    """Detection, peak bins, fit and results of :func:`localizer.spectrum.measure_peaks` after :func:`localizer.search_kernels.search_windows`.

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
                      use_leak, rect_var_den, sweep, sample_rate_hz, k0c, consts, f_o, u_o, ph_o, snr_o, leak_o)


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
