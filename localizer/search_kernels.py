"""Compiled coarse search of :func:`localizer.spectrum.measure_peaks` (numba): one call per block of chirps.

:func:`search_windows` does, for every chirp and tag window, what the numpy reference
(``measure_peaks(..., compiled=False)``) does with its padded (B, n_rx, T, W) arrays, without
materialising them (issue 16 item 6, docs/localizer.md "Speed"):

1. the channel-summed power of every search bin: the cosine window applied to the unwindowed
   spectrum (a 3- or 5-tap convolution), the calibration times centring factor (a complex64 product
   with FMA, as numpy computes it on x86-64-v3) and |.|^2 summed over the Rx in order -- one
   vectorized pass per Rx row over contiguous float32 data (:func:`_row_powers`);
2. the noise per beamformed bin, the median of those powers over the window (:func:`_select_kth`: an
   exact selection from a bracket about the running median of the same window over the chirps
   before, narrowed by interpolation; quickselect when the bracket misses);
3. the pair search (:func:`_first_peak`, :func:`_partner`): the ``preselect`` bins of most power,
   their 24 beams, the partner in the same beam. Only the few bins it reads get their complex values
   (:func:`_bin_values`, the same arithmetic as step 1): the bins whose power bound n_rx * sum|x|^2
   (Cauchy-Schwarz, |steering| = 1) can still reach the best cell -- a tone's main lobe -- and the
   partner bins whose mid-frequency can lie within the tolerance of f_m (~10 once the tag is tracked).

Why fused and pruned (issue 16 item 6): the unfused kernels wrote the calibrated complex bins of
every window (7 MB of fresh pages per 128-chirp block) and beamformed the partner over the whole
window; the channel-summed powers are all the noise and the preselection need. Why the loop
shapes: the windowed bin's stencil is the same on re and im, so it runs over the interleaved floats
(no deinterleaving shuffles); indices are unsigned and no array views are made in the loops
(negative-index wrapping blocks vectorization; a view's reference count is an atomic add).

Every value is the numpy reference's bit for bit (the same float32 operations in the same order,
only vectorized across bins or beams); the pruning skips only cells that cannot be chosen, so the
chosen bins, beams, scores and noise are identical (``tests/test_peak_kernels.py``).

Compiled on first use and cached on disk (``cache=True``, ``error_model="numpy"``, no fastmath).

References
----------
DragonFly paper, section 3.1 (eq. 3); :mod:`localizer.spectrum` for the search itself.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.extending import intrinsic

_JIT = dict(cache=True, error_model="numpy")  # no fastmath: IEEE arithmetic, as numpy's
_BRACKET_LO, _BRACKET_HI = 0.88, 1.13  # about the running median: holds the next chirp's ~99 % of the time
_RANK_MAX = 48  # up to this many values in the bracket: selection by counting, else quickselect
_BOUND = 1.001  # slack on the Cauchy-Schwarz bound of a beamformed power (float32 rounding is ~1e-6)


@intrinsic
def _fma32(typingctx, a, b, c):
    """a * b + c in single precision, rounded once (LLVM's fma; vectorizes to vfmadd)."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        f = ir.FloatType()
        return builder.call(builder.module.declare_intrinsic("llvm.fma", [f], ir.FunctionType(f, [f, f, f])), args)
    return sig, codegen


@intrinsic
def _prefetch(typingctx, arr, b, i, j):
    """Prefetch the cache line of arr[b, i, j] (LLVM's prefetch: read, high locality, data cache); no effect on
    the values."""
    sig = types.void(arr, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, list(args[1:]), wraparound=False)
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [cgutils.voidptr_t, i32, i32,
                                                                                             i32]), "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, cgutils.voidptr_t), i32(0), i32(1), i32(1)])
        return context.get_dummy_value()
    return sig, codegen


@njit(**_JIT)
def _cmul64(x, y):
    """complex64 product as numpy computes it with FMA (x86-64-v3): re = fma(xr, yr, -(xi yi)), im = fma(xr, yi, xi yr)."""
    return np.complex64(complex(_fma32(x.real, y.real, -(x.imag * y.imag)), _fma32(x.real, y.imag, x.imag * y.real)))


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
def _rank_select(w, m, kth):
    """The kth smallest of w[:m] by counting (branch-free, O(m^2 / SIMD width)): the largest value with at most
    kth values below it."""
    best = w[0]
    found = False
    for j in range(m):
        x = w[j]
        below = 0
        for r in range(m):
            below += w[r] < x
        if below <= kth and (not found or x > best):
            best = x
            found = True
    return best


@njit(inline="always", **_JIT)
def _gather(src, s0, n, lo, hi, dst, d0):
    """Count src[s0:s0+n] below lo and copy those in [lo, hi] to dst[d0:] (branch-free; dst needs n + 1 values)."""
    n_lo = 0
    m = 0
    for i in range(n):
        x = src[s0 + i]
        n_lo += x < lo
        dst[d0 + m] = x
        m += (x >= lo) & (x <= hi)
    return n_lo, m


@njit(**_JIT)
def _select_kth(v, nv, kth, hint, work):
    """The kth smallest of v[:nv] (np.partition's, NaN largest), exactly; ``hint`` a guess of it (e.g. a running
    median of the same window over the chirps before; NaN: none).

    A branch-free pass counts the values below [0.88 hint, 1.13 hint] and gathers those inside (~55 of 220
    for a noise floor); when the kth lies among them, the bracket is narrowed around the rank's place by
    interpolation (the values in it are nearly uniform) to a handful, selected by counting
    (:func:`_rank_select`). Whatever the pivots, the count below each bracket keeps the rank exact; a
    bracket that misses falls back to quickselect (:func:`_kth_smallest`). ``work`` holds >= 6 nv + 6 values.
    """
    if hint == hint and hint > 0:
        lo = np.float32(_BRACKET_LO) * hint
        hi = np.float32(_BRACKET_HI) * hint
        n_lo, m = _gather(v, 0, nv, lo, hi, work, 0)
        if n_lo <= kth < n_lo + m:
            r = kth - n_lo
            base = 0
            for _ in range(3):
                if m <= 12:
                    break
                f = (r + 0.5) / m
                d = max(3.0, np.sqrt(m)) / m
                p_a = np.float32(lo + (hi - lo) * max(f - d, 0.0))
                p_b = np.float32(lo + (hi - lo) * min(f + d, 1.0))
                c, m2 = _gather(work, base, m, p_a, p_b, work, base + m)
                if not (c <= r < c + m2) or m2 >= m:
                    break  # keep the bracket (any pivot keeps the count exact; a miss or no progress costs time)
                base += m
                m = m2
                r -= c
                lo = p_a
                hi = p_b
            if m <= _RANK_MAX:
                return _rank_select(work[base:base + m], m, r)
            return _kth_smallest(work[base:base + m], r, work[base + m:base + 2 * m])
    return _kth_smallest(v[:nv], kth, work)


@njit(**_JIT)
def _row_powers(xs, b, i, fr, fi, base, nk, n_win, c0, c1, c2, ps, t, y):
    """ps[t, c] += |v_c|^2, c < nk: v_c = (window of Rx i's spectrum at bin base + c) x (fr + i fi)[i, base + c].

    xs (B, n_rx, 2 n_bins): the unwindowed spectra as float32 (re, im interleaved); fr, fi (n_rx, n_bins): the
    calibration-times-centring factors; y: work array (>= 2 nk). The windowed bin is c0 X_k +
    c1 (X_{k-1} + X_{k+1}) + c2 (X_{k-2} + X_{k+2}) for ``n_win`` = 2 or 3 window terms (X_k for 0; the
    cosine-sum windows have 2 or 3, :data:`localizer.tone_fit.WINDOW_COEFFS`): the same operations on re
    and im, so it runs over the interleaved floats as one stencil (no shuffles); then the product (:func:`_cmul64`'s) and the power, one deinterleave of y. Both loops
    run over contiguous data with no branch and unsigned indices (no negative-index wrap, no array views
    and their reference counts): they vectorize (8 floats per AVX2 operation).
    """
    ub = np.uint64(b)
    ui = np.uint64(i)
    one = np.uint64(1)
    two = np.uint64(2)
    m = np.uint64(2 * nk)
    if n_win == 0:
        o = np.uint64(2 * base)
        for j in range(m):
            y[j] = xs[ub, ui, o + j]
    elif n_win == 2:
        o = np.uint64(2 * (base - 1))
        for j in range(m):
            y[j] = c0 * xs[ub, ui, o + j + two] + c1 * (xs[ub, ui, o + j] + xs[ub, ui, o + j + np.uint64(4)])
    else:
        o = np.uint64(2 * (base - 2))
        for j in range(m):
            y[j] = (c0 * xs[ub, ui, o + j + np.uint64(4)]
                    + c1 * (xs[ub, ui, o + j + two] + xs[ub, ui, o + j + np.uint64(6)])
                    + c2 * (xs[ub, ui, o + j] + xs[ub, ui, o + j + np.uint64(8)]))
    f0 = np.uint64(base)
    ut = np.uint64(t)
    for c in range(np.uint64(nk)):
        re = y[two * c]
        im = y[two * c + one]
        a = fr[ui, f0 + c]
        q = fi[ui, f0 + c]
        vr = _fma32(re, a, -(im * q))
        vi = _fma32(re, q, im * a)
        ps[ut, c] += vr * vr + vi * vi


@njit(**_JIT)
def _prefetch_windows(xs, b, lo, nk, reach):
    """Ask the cache for chirp b's window bins (lo - reach .. lo + nk + reach of every Rx row), one prefetch per
    64-byte line: read while the chirp before is searched, they are in cache when its turn comes (the block's
    spectra, 17 MB, are not)."""
    for i in range(xs.shape[1]):
        for t in range(lo.size):
            a = 2 * max(lo[t] - reach, 0)
            e = min(2 * (lo[t] + nk[t] + reach), xs.shape[2] - 1)
            for j in range(a, e, 16):
                _prefetch(xs, b, i, j)
            _prefetch(xs, b, i, e)


@njit(inline="always", **_JIT)
def _bin_values(xs, b, fr, fi, k, n_win, c0, c1, c2, vr, vi):
    """vr[i] + i vi[i]: bin k of Rx i, windowed and calibrated as in :func:`_row_powers` (xs (B, n_rx, 2 n_bins))."""
    j = 2 * k
    for i in range(xs.shape[1]):
        re = xs[b, i, j]
        im = xs[b, i, j + 1]
        if n_win > 0:
            re = c0 * re
            im = c0 * im
            if n_win > 1:
                re = re + c1 * (xs[b, i, j - 2] + xs[b, i, j + 2])
                im = im + c1 * (xs[b, i, j - 1] + xs[b, i, j + 3])
            if n_win > 2:
                re = re + c2 * (xs[b, i, j - 4] + xs[b, i, j + 4])
                im = im + c2 * (xs[b, i, j - 3] + xs[b, i, j + 5])
        vr[i] = _fma32(re, fr[i, k], -(im * fi[i, k]))
        vi[i] = _fma32(re, fi[i, k], im * fr[i, k])


@njit(inline="always", **_JIT)
def _region(base, n_t, edge, upper_first):
    """Columns [r_a, r_b) of a window (bins base + col, col < n_t) with bin >= edge (upper first) or <= edge."""
    r_a = 0
    r_b = n_t
    if not edge == edge:
        return 0, 0  # NaN edge: no bin is in the region
    if upper_first:
        if edge > base:
            r_a = min(int(np.ceil(min(edge - base, float(n_t)))), n_t)
        while r_a > 0 and float(base + r_a - 1) >= edge:
            r_a -= 1
        while r_a < n_t and not float(base + r_a) >= edge:
            r_a += 1
    else:
        r_b = max(min(int(np.floor(max(edge - base, -1.0))) + 1, n_t), 0)
        while r_b < n_t and float(base + r_b) <= edge:
            r_b += 1
        while r_b > 0 and not float(base + r_b - 1) <= edge:
            r_b -= 1
    return r_a, r_b


@njit(**_JIT)
def _beams_of_bin(xs, b, fr, fi, k, n_win, c0, c1, c2, s_r, s_i, vr, vi, acr, aci, p1, i1):
    """The beamformed powers of bin k (every beam of s (n_rx, n_beams)); returns the first beam stronger than p1
    and its power, or (p1, i1) unchanged. acc += x s in complex64 as numba multiplies it, beams in parallel."""
    _bin_values(xs, b, fr, fi, k, n_win, c0, c1, c2, vr, vi)
    n_beams = s_r.shape[1]
    zero = np.float32(0.0)
    for beam in range(n_beams):
        acr[beam] = zero
        aci[beam] = zero
    for i in range(vr.size):
        xr_i = vr[i]
        xi_i = vi[i]
        for beam in range(n_beams):
            acr[beam] += xr_i * s_r[i, beam] - xi_i * s_i[i, beam]
            aci[beam] += xr_i * s_i[i, beam] + xi_i * s_r[i, beam]
    for beam in range(n_beams):
        pw = acr[beam] * acr[beam] + aci[beam] * aci[beam]
        if pw > p1:
            p1 = pw
            i1 = beam
    return p1, i1


@njit(**_JIT)
def _first_peak(xs, b, fr, fi, s_r, s_i, ps, base, r_a, r_b, wd, n_win, c0, c1, c2, preselect, top, topv, vr, vi,
                acr, aci):
    """The strongest cell (power, beam, column) among the ``preselect`` columns of most channel-summed power ps in
    the region [r_a, r_b) (the reference: ties to the lower column; free slots take the first columns outside the
    region, power -1; then each bin's beams in that order, the first strictly stronger cell wins).

    Fast path: the region's strongest column is beamformed first (it is the first preselected one); a column
    whose bound n_rx ps (Cauchy-Schwarz, |steering| = 1) cannot reach that cell's power can neither win nor
    precede a column that can, so only the few that can (a tone's main lobe) are ranked and beamformed. Many
    such columns (no tone) or a NaN: the reference's procedure, skipping the bins whose bound cannot beat the
    best cell so far.
    """
    n_rx = vr.size
    neg = np.float32(-1.0)
    col0 = -1
    m0 = np.float32(-np.inf)
    for col in range(r_a, r_b):
        v = ps[col]
        if v > m0:
            m0 = v
            col0 = col
    if col0 >= 0:
        p1, i1 = _beams_of_bin(xs, b, fr, fi, base + col0, n_win, c0, c1, c2, s_r, s_i, vr, vi, acr, aci, neg, 0)
        k1 = col0
        p_0 = p1
        kb = n_rx * _BOUND
        n_l = 0  # the other columns whose bound can reach p_0: counted branch-free
        for col in range(r_a, r_b):
            n_l += (col != col0) & (not (kb * ps[col] < p_0))
        if n_l == 0:
            return p1, i1, k1
        if n_l <= top.size:
            # those columns precede every other one in the reference's order (their ps is larger), col0 first:
            # the first ``preselect`` of them, in that order (ps descending, ties to the lower column), are the
            # preselected bins that can still win; each is beamformed unless its bound falls below p1 by then
            n_l = 0
            clean = True
            for col in range(r_a, r_b):
                v = ps[col]
                if col != col0 and not (kb * v < p_0):
                    clean = clean and v == v
                    q = n_l
                    while q > 0 and v > topv[q - 1]:
                        topv[q] = topv[q - 1]
                        top[q] = top[q - 1]
                        q -= 1
                    topv[q] = v
                    top[q] = col
                    n_l += 1
            if clean:  # (a NaN power is never preselected: the reference's procedure below)
                for q in range(min(n_l, preselect - 1)):
                    if kb * topv[q] < p1:
                        continue
                    pn, i1 = _beams_of_bin(xs, b, fr, fi, base + top[q], n_win, c0, c1, c2, s_r, s_i, vr, vi, acr,
                                           aci, p1, i1)
                    if pn > p1:
                        p1 = pn
                        k1 = top[q]
                return p1, i1, k1
    for q in range(preselect):
        topv[q] = np.float32(-np.inf)
        top[q] = 0
    n_top = 0
    for col in range(r_a, r_b):
        v = ps[col]
        if v > topv[preselect - 1]:
            q = preselect - 1
            while q > 0 and v > topv[q - 1]:
                topv[q] = topv[q - 1]
                top[q] = top[q - 1]
                q -= 1
            topv[q] = v
            top[q] = col
            n_top = min(n_top + 1, preselect)
    col = 0
    while n_top < preselect and col < wd:
        if col < r_a or col >= r_b:
            topv[n_top] = neg
            top[n_top] = col
            n_top += 1
        col += 1
    p1 = neg
    i1 = 0
    k1 = top[0]
    for q in range(preselect):
        col = top[q]
        if col < r_a or col >= r_b or n_rx * _BOUND * topv[q] < p1:
            continue  # outside the region (power -1), or no beam of this bin can beat p1
        pn, i1 = _beams_of_bin(xs, b, fr, fi, base + col, n_win, c0, c1, c2, s_r, s_i, vr, vi, acr, aci, p1, i1)
        if pn > p1:
            p1 = pn
            k1 = col
    return p1, i1, k1


@njit(**_JIT)
def _partner(xs, b, fr, fi, s_r, s_i, ps, base, n_t, wd, k1, i1, centre, tol, guard, upper_first, n_win, c0, c1, c2,
             vr, vi):
    """The partner of the first peak (column k1, beam i1): the strongest bin of the other sideband in beam i1 at
    least ``guard`` bins beyond k1 with the pair's mid-frequency within tol + 1/2 of f_m (the reference: the first
    strongest column; -1 and column 0 if none). Only the columns whose mid-frequency can fit are visited (each
    tested as the reference does), and of those only the ones whose bound n_rx ps can reach the power of the
    column of most ps; returns (power, column)."""
    n_rx = vr.size
    neg = np.float32(-1.0)
    k1b = base + k1
    c_a = max(int(np.floor(2.0 * (centre - tol - 0.5) - k1b)) - base - 1, 0)
    c_b = min(int(np.ceil(2.0 * (centre + tol + 0.5) - k1b)) - base + 1, wd - 1)
    seed = -1
    sv = np.float32(-np.inf)
    for col in range(c_a, c_b + 1):
        if _partner_ok(base + col, k1b, col, n_t, centre, tol, guard, upper_first) and ps[col] > sv:
            sv = ps[col]
            seed = col
    p_seed = neg
    if seed >= 0:
        p_seed = _beam_power(xs, b, fr, fi, base + seed, n_win, c0, c1, c2, s_r, s_i, i1, vr, vi)
    p2 = neg
    k2 = 0
    for col in range(c_a, c_b + 1):
        if not _partner_ok(base + col, k1b, col, n_t, centre, tol, guard, upper_first):
            continue  # power -1: taken only as the first column's value, which p2 already is
        if col == seed:
            pw = p_seed
        elif n_rx * _BOUND * ps[col] < p_seed:
            continue  # below the seed's power: never the strongest
        else:
            pw = _beam_power(xs, b, fr, fi, base + col, n_win, c0, c1, c2, s_r, s_i, i1, vr, vi)
        if col == 0 or pw > p2:
            p2 = pw
            k2 = col
    return p2, k2


@njit(inline="always", **_JIT)
def _partner_ok(kk, k1b, col, n_t, centre, tol, guard, upper_first):
    """Whether bin kk can be the partner of the first peak at bin k1b (the reference's test, in float64)."""
    ok = kk <= k1b - guard if upper_first else kk >= k1b + guard
    mid = 0.5 * (kk + k1b)
    return ok and abs(mid - centre) <= tol + 0.5 and col < n_t


@njit(**_JIT)
def _beam_power(xs, b, fr, fi, k, n_win, c0, c1, c2, s_r, s_i, beam, vr, vi):
    """|sum_i s_i x_i|^2 of bin k in one beam (acc += s x, complex64 as numba multiplies it)."""
    _bin_values(xs, b, fr, fi, k, n_win, c0, c1, c2, vr, vi)
    ar = np.float32(0.0)
    ai = np.float32(0.0)
    for i in range(vr.size):
        sr = s_r[i, beam]
        si = s_i[i, beam]
        ar += sr * vr[i] - si * vi[i]
        ai += sr * vi[i] + si * vr[i]
    return ar * ar + ai * ai


@njit(**_JIT)
def search_windows(up, lw, fu_r, fu_i, fl_r, fl_i, lo, nk, wd, separate, med, n_win, c0, c1, c2, centre, tol,
                   bu_r, bu_i, bl_r, bl_i, preselect, guard):
    """Noise and coarse pair search of every chirp and tag window (:func:`localizer.spectrum.measure_peaks`).

    Candidate A: the strongest upper-sideband cell (bin, beam) above f_m - tol among the ``preselect``
    bins of most channel-summed power, its partner the strongest bin of the lower sideband in the
    same beam, at least ``guard`` bins below and with (f_up + f_lo)/2 within tol + 1/2 bin of f_m;
    candidate B the same from the lower sideband. The pair whose weaker peak is stronger wins.

    Parameters
    ----------
    up, lw : ndarray of float32, shape (B, n_rx, 2 n_bins)
        Unwindowed upper and lower sideband spectra (complex64 viewed as float32; lw may be up).
    fu_r, fu_i, fl_r, fl_i : ndarray of float32, shape (n_rx, n_bins)
        Real and imaginary parts of each sideband's calibration times centring.
    lo, nk : ndarray of int64, shape (T,)
        First bin and width of each window (lo >= 3, lo + nk + 3 <= n_bins); wd >= max(nk) the padded width.
    separate : bool
        The lower sideband has its own bins (complex sampling or a calibration with phases).
    med : float
        Median / mean of the channel-summed noise power (noise = median / med).
    n_win : int
        Window terms (0: the spectra are used as they are); c0, c1, c2 float32 coefficients
        ((-1)^m a_m / 2 for m > 0, :func:`localizer.spectrum.window_from_rect`'s roundings).
    centre, tol : ndarray of float, shape (T,)
        f_m and its tolerance (bins).
    bu_r, bu_i, bl_r, bl_i : ndarray of float32, shape (n_rx, n_beams)
        Real and imaginary parts of the upper and lower beamformers (transposed).
    preselect, guard : int

    Returns
    -------
    score : ndarray of float32, shape (B, T)
        Beamformed power of the pair's weaker peak (-1 if none).
    i1, k1, k2, sgn : ndarray of int64, shape (B, T)
        Beam, column of the first and of the second peak, +1 if the first is the upper sideband.
    noise : ndarray of float32, shape (B, T)
        Noise power of one beamformed bin.
    """
    bsz, n_rx, _ = up.shape
    nt = lo.size
    n_beams = bu_r.shape[1]
    score = np.empty((bsz, nt), dtype=np.float32)
    i1_o = np.zeros((bsz, nt), dtype=np.int64)
    k1_o = np.zeros((bsz, nt), dtype=np.int64)
    k2_o = np.zeros((bsz, nt), dtype=np.int64)
    sg_o = np.ones((bsz, nt), dtype=np.int64)
    noise = np.empty((bsz, nt), dtype=np.float32)
    med32 = np.float32(med)
    ps_u2 = np.empty((nt, wd), dtype=np.float32)
    ps_l2 = np.empty((nt, wd), dtype=np.float32) if separate else ps_u2
    work = np.empty(6 * wd + 6, dtype=np.float32)  # _select_kth's brackets
    hint = np.full(nt, np.float32(np.nan), dtype=np.float32)
    top = np.empty(max(preselect, 8), dtype=np.int64)  # >= preselect: _first_peak's ranked columns
    topv = np.empty(max(preselect, 8), dtype=np.float32)
    vr = np.empty(n_rx, dtype=np.float32)
    vi = np.empty(n_rx, dtype=np.float32)
    acr = np.empty(n_beams, dtype=np.float32)
    aci = np.empty(n_beams, dtype=np.float32)
    zero = np.float32(0.0)
    y = np.empty(2 * wd, dtype=np.float32)
    reach = max(n_win - 1, 0)
    _prefetch_windows(up, 0, lo, nk, reach)
    for b in range(bsz):
        if b + 1 < bsz:
            _prefetch_windows(up, b + 1, lo, nk, reach)
            if separate and lw.ctypes.data != up.ctypes.data:
                _prefetch_windows(lw, b + 1, lo, nk, reach)
        ps_u2[:, :] = zero
        ps_l2[:, :] = zero
        for i in range(n_rx):  # one sweep along each Rx row through all the windows
            for t in range(nt):
                _row_powers(up, b, i, fu_r, fu_i, lo[t], nk[t], n_win, c0, c1, c2, ps_u2, t, y)
                if separate:
                    _row_powers(lw, b, i, fl_r, fl_i, lo[t], nk[t], n_win, c0, c1, c2, ps_l2, t, y)
        for t in range(nt):
            n_t = nk[t]
            base = lo[t]
            ps_u = ps_u2[t]
            ps_l = ps_l2[t]
            m_t = _select_kth(ps_u, n_t, n_t // 2, hint[t], work)  # upper middle
            hint[t] = m_t if not hint[t] == hint[t] else np.float32(0.5) * (hint[t] + m_t)  # a running median
            noise[b, t] = m_t / med32
            best = np.float32(-1.0)
            for cand in range(2):
                upper_first = cand == 0
                edge = centre[t] - tol[t] if upper_first else centre[t] + tol[t]
                r_a, r_b = _region(base, n_t, edge, upper_first)
                # the first peak's sideband and the partner's (no array aliases: each costs reference counting)
                if upper_first:
                    p1, i1, k1 = _first_peak(up, b, fu_r, fu_i, bu_r, bu_i, ps_u, base, r_a, r_b, wd, n_win, c0, c1,
                                             c2, preselect, top, topv, vr, vi, acr, aci)
                    p2, k2 = _partner(lw, b, fl_r, fl_i, bl_r, bl_i, ps_l, base, n_t, wd, k1, i1, centre[t], tol[t],
                                      guard, upper_first, n_win, c0, c1, c2, vr, vi)
                else:
                    p1, i1, k1 = _first_peak(lw, b, fl_r, fl_i, bl_r, bl_i, ps_l, base, r_a, r_b, wd, n_win, c0, c1,
                                             c2, preselect, top, topv, vr, vi, acr, aci)
                    p2, k2 = _partner(up, b, fu_r, fu_i, bu_r, bu_i, ps_u, base, n_t, wd, k1, i1, centre[t], tol[t],
                                      guard, upper_first, n_win, c0, c1, c2, vr, vi)
                sc = min(p1, p2)
                if cand == 0 or sc > best:
                    best = sc
                    score[b, t] = sc
                    i1_o[b, t] = i1
                    k1_o[b, t] = k1
                    k2_o[b, t] = k2
                    sg_o[b, t] = 1 if upper_first else -1
    return score, i1_o, k1_o, k2_o, sg_o, noise
