"""The exact model of a windowed tone and its least-squares fit (frequency, direction, leakage).

The interpolation stage of :mod:`localizer.spectrum`, in numpy: the cosine-sum windows and their
analytic DTFT (:func:`window_kernel`), the Newton refinements of a peak's frequency
(:func:`refine_frequency`) and direction cosine (:func:`refine_direction`), and the local model of
the clutter's leakage into an unwindowed spectrum with the joint tone-and-leakage fit
(:func:`leakage_basis`, :func:`fit_tone_with_leakage`; issue 16, docs/localizer.md), and the other
tags' fitted tones that are subtracted from each peak's bins before the leakage test: known, not
leakage (:func:`known_tones`); the test's tone in each Rx channel sits at that channel's own beat
frequency, offset from the array's by the geometry (:func:`channel_offsets`, to second order with
:func:`rect_kernel_derivatives`): a strong clean tag no longer reads as leakage, and the offsets,
known, add no degree of freedom to the test. The pipeline runs the same computations compiled, peak pair by peak
pair (:mod:`localizer.fit_kernels`); these are the reference they are tested against, and the
building blocks of the other users.

Every name here is also importable from :mod:`localizer.spectrum`.

References
----------
DragonFly paper, section 3.1 (eq. 3, Figure 2).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from .errors import LocalizerError

WINDOW_COEFFS: dict[str, tuple[float, ...]] = {
    "hann": (0.5, 0.5),
    "hamming": (0.54, 0.46),
    "blackman": (0.42, 0.5, 0.08),
    "rect": (1.0,),
}
"""Cosine-sum windows w_t = sum_m (-1)^m a_m cos(2 pi m t / N), periodic (t = 0..N-1)."""


def _coeffs(name: str) -> tuple[float, ...]:
    try:
        return WINDOW_COEFFS[name]
    except KeyError:
        raise LocalizerError(f"window = {name!r}; allowed: {', '.join(WINDOW_COEFFS)}") from None


def cosine_window(name: str, n: int) -> np.ndarray:
    """A periodic cosine-sum window.

    Parameters
    ----------
    name : str
        One of :data:`WINDOW_COEFFS` (``hann``, ``hamming``, ``blackman``, ``rect``).
    n : int
        Length (samples).

    Returns
    -------
    ndarray, shape (n,)
        Window values (dimensionless).
    """
    a = _coeffs(name)
    t = np.arange(n)
    w = np.zeros(n)
    for m, am in enumerate(a):
        w += (-1) ** m * am * np.cos(2 * np.pi * m * t / n)
    return w


def enbw_bins(name: str, n: int) -> float:
    """Equivalent noise bandwidth of a window, N sum(w^2) / (sum w)^2 (bins); 1.5 for Hann."""
    w = cosine_window(name, n)
    return float(n * np.sum(w * w) / np.sum(w) ** 2)


def _dirichlet_c(x: np.ndarray, n: int) -> np.ndarray:
    """Centred Dirichlet kernel sin(pi x) / sin(pi x / n) (n at x = 0)."""
    s = np.sin(np.pi * x / n)
    small = np.abs(s) < 1e-12
    if not small.any():  # the usual case: no bin at the tone itself
        return np.sin(np.pi * x) / s
    safe = np.where(small, 1.0, s)
    return np.where(small, float(n), np.sin(np.pi * x) / safe)


def window_kernel(x: np.ndarray, n: int, name: str = "hann") -> np.ndarray:
    """Centred DTFT of the window: sum_t w_t exp(2 pi i x (t - (n-1)/2) / n).

    This is the spectrum, at a bin ``x`` bins below the tone, of a unit complex tone whose phase
    is referenced to the middle of the chirp (the exact model used to interpolate peaks).

    Parameters
    ----------
    x : ndarray
        Tone frequency minus bin frequency (bins, any shape).
    n : int
        Transform length (samples).
    name : str
        Window name.

    Returns
    -------
    ndarray of complex, same shape as x
    """
    a = _coeffs(name)
    x = np.asarray(x, dtype=float)
    k = a[0] * _dirichlet_c(x, n).astype(complex)
    for m in range(1, len(a)):
        ph = np.exp(1j * np.pi * m / n)
        k = k + 0.5 * a[m] * (np.conj(ph) * _dirichlet_c(x + m, n) + ph * _dirichlet_c(x - m, n))
    return k


@functools.lru_cache(maxsize=None)
def leakage_basis(n: int, span: int, half: int, degree: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local leakage basis around a peak, in centred bins, and its least-squares projector.

    A tone f_c far from bin k leaks X_k = A (1 - e^{2 pi i f_c}) / (1 - e^{2 pi i (f_c - k) / N}) into an
    unwindowed spectrum whose phase is referenced to the chirp start: a smooth function of k (the
    record-boundary discontinuity of the clutter, 1/f). Centred (phase at mid-chirp) it is
    e^{i pi s (N-1)/N} times a smooth function of the offset s from the peak's bin; any sum of
    distant tones (and their real-sampling images) has the same form. The basis is that factor
    times (s / L)^d, d = 0..degree.

    Parameters
    ----------
    n : int
        FFT length N.
    span : int
        L: offsets s = -L..L.
    half : int
        h: the fit uses |s| <= h; the leakage is fitted on h + 2 <= |s| <= L.
    degree : int
        Polynomial degree (2: the leakage of a tone D bins away is modelled to ~(L/D)^3).

    Returns
    -------
    basis : ndarray of complex, shape (2L+1, degree+1)
    projector : ndarray of complex, shape (degree+1, 2L+1)
        Least-squares coefficients from the outer bins (zero weight on |s| <= h + 1).
    outer : ndarray of bool, shape (2L+1,)
    """
    s = np.arange(-span, span + 1)
    b = np.exp(1j * np.pi * s * (n - 1) / n)[:, None] * (s[:, None] / span) ** np.arange(degree + 1)[None, :]
    outer = np.abs(s) >= half + 2
    bo = b[outer]
    proj = np.zeros((degree + 1, s.size), dtype=complex)
    proj[:, outer] = np.linalg.solve(bo.conj().T @ bo, bo.conj().T)
    return b, proj, outer


def fit_tone_with_leakage(zz: np.ndarray, x0: np.ndarray, u0: np.ndarray, kappa: np.ndarray, n: int,
                          window: str, basis: np.ndarray, iterations: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint least-squares fit of one tone and a smooth leakage, per channel, on all 2L+1 bins of each peak.

    The data of channel n at offsets s = -L..L is modelled as A_n K(x - s) + B(s) c_n: the tone
    (:func:`window_kernel`) plus the leakage basis B of :func:`leakage_basis` with free per-channel
    coefficients c_n. Projecting every channel onto the complement of B's columns removes the
    leakage whatever its size; the tone's frequency then maximises the beamformed projected
    periodogram |sum_s conj(K_perp(x, s)) z_perp(s)|^2 / sum_s |K_perp|^2 (a 1/8-bin grid over +-1 bin,
    then Newton), its direction the per-channel projected amplitudes (:func:`refine_direction`).
    Unlike fitting the leakage on the outer bins and subtracting it, this needs no starting tone: a
    leakage far above the tag does not pull the fit (the strong-clutter scenes of issue 16 leak up
    to +17 dB above a 20 dB tag's peak, docs/simulator.md).

    Parameters
    ----------
    zz : ndarray of complex, shape (P, n_rx, 2L+1)
        Centred bins around each coarse peak (other known tones already subtracted).
    x0, u0 : ndarray, shape (P,)
        Starting frequency offset (bins; only its sign-free use: the grid covers +-1 bin) and direction cosine.
    kappa : ndarray, shape (P, n_rx)
        -sign * 2 pi x_n / lambda (see :func:`refine_direction`).
    n : int
        FFT length.
    window : str
        Window of the bins (``rect`` in the pipeline).
    basis : ndarray of complex, shape (2L+1, D)
        Leakage basis (:func:`leakage_basis`).
    iterations : int
        Newton iterations.

    Returns
    -------
    x, u, amp : ndarray, shape (P,)
        Frequency offset (bins), direction cosine and per-channel tone amplitude (phase at mid-chirp).
    """
    m = basis.shape[0]
    half = (m - 1) // 2
    s = np.arange(-half, half + 1)
    # Hermitian projector onto the complement of the leakage subspace, and the start grid's projected
    # kernels (constant for a basis: cached)
    perp_t, grid, kgc_t, kg_norm = _leakage_projector(basis.tobytes(), basis.shape, n, window)
    zp = zz @ perp_t
    n_rx = zz.shape[1]

    def kern(xx: np.ndarray) -> np.ndarray:
        return window_kernel(xx[:, None] - s, n, window) @ perp_t

    def score(xx: np.ndarray, zb: np.ndarray) -> np.ndarray:
        k = kern(xx)
        return np.abs(np.sum(np.conj(k) * zb, axis=-1)) ** 2 / np.sum(np.abs(k) ** 2, axis=-1)

    u = np.asarray(u0, dtype=float).copy()
    eps = 1e-3
    for _ in range(2):  # frequency given direction, direction given frequency
        zb = np.einsum("pnm,pn->pm", zp, np.exp(1j * kappa * u[:, None]))
        gg = np.abs(zb @ kgc_t) ** 2 / kg_norm
        x = grid[np.argmax(gg, axis=1)]
        for _ in range(iterations):
            gm, g0, gp = score(x - eps, zb), score(x, zb), score(x + eps, zb)
            d1 = (gp - gm) / (2 * eps)
            d2 = (gp - 2 * g0 + gm) / eps ** 2
            step = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, -1.0), np.sign(d1) * 0.05)
            x = np.minimum(np.maximum(x + np.minimum(np.maximum(step, -0.125), 0.125), -1.0), 1.0)
        k = kern(x)
        y = np.einsum("pnm,pm->pn", zp, np.conj(k)) / np.sum(np.abs(k) ** 2, axis=-1)[:, None]
        u = refine_direction(y, u, kappa, iterations + 1)
    amp = np.sum(y * np.exp(1j * kappa * u[:, None]), axis=-1) / n_rx
    return x, u, amp


@functools.lru_cache(maxsize=16)
def _leakage_projector(basis_bytes: bytes, shape: tuple, n: int, window: str
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(perp^T, start grid, conj(K_perp(grid))^T, |K_perp(grid)|^2) of :func:`fit_tone_with_leakage` (cached)."""
    basis = np.frombuffer(basis_bytes, dtype=complex).reshape(shape)
    m = shape[0]
    half = (m - 1) // 2
    s = np.arange(-half, half + 1)
    q, _ = np.linalg.qr(basis)
    perp = np.eye(m) - q @ q.conj().T
    grid = np.linspace(-1.0, 1.0, 17)
    kg = window_kernel(grid[:, None] - s, n, window) @ perp.T  # (G, M)
    out = (perp.T, grid, np.conj(kg).T, np.sum(np.abs(kg) ** 2, axis=-1)[None, :])
    for a in out:
        a.flags.writeable = False
    return out


def refine_frequency(z: np.ndarray, x0: np.ndarray, n: int, window: str, iterations: int = 3,
                     grid_start: bool = True) -> np.ndarray:
    """Frequency of a windowed tone from bins around its peak (Newton on the exact model).

    Maximises |sum_j conj(K(x - j)) z_j|^2 / sum_j |K(x - j)|^2, the least-squares fit of one
    windowed tone (:func:`window_kernel`) to the bins z_j at offsets j = -h..h from the coarse bin.

    Parameters
    ----------
    z : ndarray of complex, shape (P, 2h+1)
        Centred-phase bins around each coarse peak.
    x0 : ndarray, shape (P,)
        Starting offset (bins) from the central bin.
    n : int
        FFT length (samples).
    window : str
        Window name.
    iterations : int
        Newton iterations.

    Returns
    -------
    ndarray, shape (P,)
        Offset of the tone from the central bin (bins), clipped to +-1.
    """
    h = (z.shape[-1] - 1) // 2
    j = np.arange(-h, h + 1)
    eps = 1e-3
    x = np.asarray(x0, dtype=float).copy()

    p = x.size

    def g3(xx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # the objective at x - eps, x, x + eps in one evaluation (rows stacked)
        k = window_kernel(np.concatenate((xx - eps, xx, xx + eps))[:, None] - j, n, window).reshape(3, p, -1)
        v = np.abs((np.conj(k) * z).sum(axis=-1)) ** 2 / (np.abs(k) ** 2).sum(axis=-1)
        return v[0], v[1], v[2]

    # start from the best of a 1/8-bin grid: a narrow (rectangular) main lobe is concave only
    # within ~0.4 bin of the tone, where Newton then converges in a few steps
    if grid_start:
        grid, kgc, kgn = _grid_kernel(n, window, h)
        gg = np.abs(np.einsum("gj,pj->pg", kgc, z)) ** 2 / kgn
        x = grid[np.argmax(gg, axis=1)]
    for _ in range(iterations):
        gm, g0, gp = g3(x)
        d1 = (gp - gm) / (2 * eps)
        d2 = (gp - 2 * g0 + gm) / eps ** 2
        step = np.where(d2 < 0, -d1 / np.where(d2 < 0, d2, -1.0), np.sign(d1) * 0.05)
        x = np.minimum(np.maximum(x + np.minimum(np.maximum(step, -0.125), 0.125), -1.0), 1.0)
    return x


@functools.lru_cache(maxsize=32)
def _grid_kernel(n: int, window: str, h: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 1/8-bin start grid of :func:`refine_frequency`, its conjugated kernels and their norms (cached)."""
    j = np.arange(-h, h + 1)
    grid = np.linspace(-1.0, 1.0, 17)
    kg = window_kernel(grid[None, :, None] - j[None, None, :], n, window)  # (1, G, J)
    out = (grid, np.conj(kg[0]), np.sum(np.abs(kg[0]) ** 2, axis=-1))
    for a in out:
        a.flags.writeable = False
    return out


def refine_direction(y: np.ndarray, u0: np.ndarray, kappa: np.ndarray, iterations: int = 3) -> np.ndarray:
    """Direction cosine maximising |sum_n y_n exp(i kappa_n u)|^2 (Newton, analytic derivatives).

    Parameters
    ----------
    y : ndarray of complex, shape (P, n_rx)
        Per-channel peak values.
    u0 : ndarray, shape (P,)
        Starting direction cosines.
    kappa : ndarray, shape (P, n_rx) or (n_rx,)
        -sign * 2 pi x_n / lambda (rad per unit direction cosine), so that exp(i kappa u)
        undoes the steering phase.
    iterations : int

    Returns
    -------
    ndarray, shape (P,)
        Direction cosines, clipped to [-1, 1].
    """
    u = np.asarray(u0, dtype=float).copy()
    ik = 1j * kappa
    ky1 = ik * y  # the u-independent factors of the derivatives' terms (same products, same order)
    ky2 = -(kappa ** 2) * y
    for _ in range(iterations):
        e = np.exp(ik * u[:, None])
        b0 = (y * e).sum(axis=-1)
        b1 = (ky1 * e).sum(axis=-1)
        b2 = (ky2 * e).sum(axis=-1)
        cb0 = np.conj(b0)
        f1 = 2 * (cb0 * b1).real
        f2 = 2 * (np.abs(b1) ** 2 + (cb0 * b2).real)
        # Newton inside the main lobe; outside it (not concave) climb by a fixed step
        step = np.where(f2 < 0, -f1 / np.where(f2 < 0, f2, -1.0), 0.05 * np.sign(f1))
        u = np.minimum(np.maximum(u + np.minimum(np.maximum(step, -0.1), 0.1), -1.0), 1.0)
    return u


def fit_peaks_reference(zs: np.ndarray, k0: np.ndarray, u0: np.ndarray, kappa: np.ndarray, partner: np.ndarray,
                        conv: np.ndarray, noise: np.ndarray, n: int, window: str, search_window: str, iterations: int,
                        h: int, deflate: bool, use_leak: bool, rows: np.ndarray | None = None,
                        upper: np.ndarray | None = None, sweep: float = 0.0
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The interpolation stage of :func:`localizer.spectrum.measure_peaks` for a block of peaks, in numpy.

    Per peak: one pass of the tone fit on its 2h+1 bins (grid start, frequency Newton on the
    beamformed bins, direction Newton on the frequency-matched channel values). With the leakage
    model (``use_leak``) the other peaks of the same chirp -- the other tags' sidebands, fitted, hence
    known -- are subtracted from every peak's 2L+1 bins (:func:`known_tones`). With real sampling
    (``deflate``) the partner sideband's fitted tone is subtracted too; then one more pass from where
    the first ended. With the leakage model, one chi-square test of the leakage fitted on the outer
    bins after the peak's and its partner's tones are removed *with their per-channel amplitudes*
    (the tones' array-model mismatch -- wavefront curvature, calibration residual -- is not leakage),
    and where it fires the joint tone-and-leakage fit (:func:`fit_tone_with_leakage`), repeated once
    where both sidebands of a pair fired, each with its partner's refitted tone.
    :func:`localizer.fit_kernels.fit_peaks` computes the same, compiled, pair by pair.

    Parameters
    ----------
    zs : ndarray of complex, shape (P, n_rx, 2L+1)
        Centred, calibrated bins around each coarse peak (offsets -L..L; L = h without the leakage model).
    k0, u0 : ndarray, shape (P,)
        Coarse bins and direction cosines.
    kappa : ndarray, shape (P, n_rx)
        -sign 2 pi x_n / lambda per peak (:func:`refine_direction`).
    partner : ndarray of int, shape (P,)
        The other sideband's peak of the same chirp and tag, or -1 (complex sampling).
    conv : ndarray of complex, shape (P, n_rx)
        Converts the partner's calibration (the other sideband's) to this peak's.
    noise : ndarray of float32, shape (P,)
        Noise power of one beamformed bin of the search spectrum.
    n : int
        FFT length.
    window, search_window : str
        Window of ``zs`` and of the search spectrum (``noise``).
    iterations, h : int
        Newton iterations; fit half-width (bins).
    deflate, use_leak : bool
    rows : ndarray of int, shape (P,), optional
        Chirp of each peak (default: every peak its own chirp, no other tags' tones).
    upper : ndarray of bool, shape (P,), optional
        Whether each peak is an upper sideband (needed with ``rows``).
    sweep : float
        B_s / f_c: the bandwidth swept over the N samples over the centre frequency (0: one beat
        frequency for all channels); the test's tones at each channel's beat frequency (:func:`channel_offsets`).

    Returns
    -------
    x, u, amp, leak_meas, leak_ratio : ndarray, shape (P,)
        Offsets from k0 (bins), direction cosines, per-channel amplitudes (complex, phase at
        mid-chirp), the measured leakage over the noise per bin (dB, -inf if none) and the leakage
        left in the floor (fraction of the noise per bin).
    """
    if use_leak and window != "rect":
        raise LocalizerError(f"window = {window!r} with the leakage model; allowed: 'rect' (the model is of an "
                             "unwindowed spectrum)")
    npk, n_rx, m = zs.shape
    span = (m - 1) // 2
    j = np.arange(-h, h + 1)
    jspan = np.arange(-span, span + 1)
    z = zs[:, :, span - h:span + h + 1]  # the fit's bins (P, n_rx, 2h+1)
    x = np.zeros(npk)
    u = np.asarray(u0, dtype=float)

    def fit(zz: np.ndarray, x: np.ndarray, u: np.ndarray, passes: int, grid_start: bool = True):
        for _ in range(passes):  # alternate frequency (beamformed) and direction (frequency-matched)
            zb = np.einsum("pnj,pn->pj", zz, np.exp(1j * kappa * u[:, None]))
            x = refine_frequency(zb, x, n, window, iterations, grid_start)
            kern = window_kernel(x[:, None] - j, n, window)
            y = np.einsum("pnj,pj->pn", zz, np.conj(kern)) / np.sum(np.abs(kern) ** 2, axis=-1)[:, None]
            u = refine_direction(y, u, kappa, iterations + 1)
        amp = np.sum(y * np.exp(1j * kappa * u[:, None]), axis=-1) / n_rx  # per-channel tone amplitude
        return x, u, amp, y

    x, u, amp, y = fit(z, x, u, 1)  # frequency and direction are decoupled for one tone: one pass
    paired = bool(np.all(partner >= 0)) and npk > 0

    def tone(xx, uu, aa, offs, q=None):
        """Model of peak q's tone (default: each peak's own) in each peak's bins at offsets ``offs``."""
        if q is None:
            kern = window_kernel(xx[:, None] - offs, n, window)
            return (aa[:, None] * np.exp(-1j * kappa * uu[:, None]))[:, :, None] * kern[:, None, :]
        kern = window_kernel((k0[q] + xx[q])[:, None] - (k0[:, None] + offs), n, window)
        return (aa[q][:, None] * np.exp(-1j * kappa[q] * uu[q][:, None]) * conv)[:, :, None] * kern[:, None, :]

    known = use_leak and rows is not None and npk > 1
    if known:
        # the other tags' tones of the same chirp: fitted, hence known, not leakage (their rectangular-window
        # sidelobes, 256-768 bins away, are what made the test fire on most peaks of a multi-tag capture)
        zs = zs - known_tones(x, u, amp, k0, kappa, partner, conv, rows, upper, paired, n, window, span, h)
        z = zs[:, :, span - h:span + h + 1]
    if (paired and deflate) or known:
        # Real sampling: each sideband leaks into its partner's bins (2 f_b away), most with a
        # rectangular refinement window. Subtract the partner's fitted tone and fit again.
        zfit = z - tone(x, u, amp, j, partner) if (paired and deflate) else z
        x, u, amp, y = fit(zfit, x, u, 1, grid_start=False)
    rect_var = noise / (n_rx * _mean_square(search_window))
    leak_ratio = np.zeros(npk)  # leakage power per bin left in the fit's bins / noise per bin
    leak_meas = np.full(npk, -np.inf)
    if use_leak:
        basis, proj, outer = leakage_basis(n, span, h)
        n_out = int(outer.sum())
        dof = proj.shape[0] * n_rx
        # the test: the peak's and its partner's tones removed with their per-channel amplitudes y
        # each channel's tone at its own beat frequency x + d_n (:func:`channel_offsets`), to second order in d_n
        d = channel_offsets(kappa, u, sweep)[:, :, None]

        def shifted(t: np.ndarray, dd: np.ndarray) -> np.ndarray:
            k, k1, k2 = rect_kernel_derivatives(t, n)
            return (k[:, None, :] + dd * k1[:, None, :]) + (0.5 * dd * dd) * k2[:, None, :]

        resid = zs - y[:, :, None] * shifted(x[:, None] - jspan, d)
        if paired:
            kq = shifted((k0[partner] + x[partner])[:, None] - (k0[:, None] + jspan), d[partner])
            resid = resid - (y[partner] * conv)[:, :, None] * kq
        coef = resid @ proj.T  # (P, n_rx, D)
        fitted = coef @ basis[outer].T
        lp = np.sum(fitted.real ** 2 + fitted.imag ** 2, axis=(1, 2))  # fitted leakage power, outer bins
        # noise alone gives lp ~ rect_var * dof (chi-square with 2 dof degrees of freedom)
        excess = lp / np.maximum(rect_var * dof, 1e-300)
        on = excess > 1.0 + 4.0 / math.sqrt(dof)
        leak_meas = np.where(on, 10 * np.log10(np.maximum(lp - rect_var * dof, 1e-300)
                                                / (n_rx * n_out * np.maximum(rect_var, 1e-300))), -np.inf)
        # peaks with leakage: the tone and the leakage fitted jointly on all 2L+1 bins (fit_tone_with_leakage),
        # the partner's current tone subtracted first; again where the partner was refitted too
        for rnd in range(2 if paired else 1):
            sel = np.nonzero(on & (on[partner] if rnd else True))[0]
            if not sel.size:
                break
            zj = zs[sel] - (tone(x, u, amp, jspan, partner)[sel] if paired else 0.0)
            xs, us, amps = fit_tone_with_leakage(zj, x[sel], u[sel], kappa[sel], n, window, basis, iterations)
            x, u, amp = x.copy(), u.copy(), amp.copy()
            x[sel], u[sel], amp[sel] = xs, us, amps
        # what is left below the test's threshold stays in the floor
        leak_ratio = np.where(on, 0.0, np.maximum(excess - 1.0, 0.0) * dof / (n_rx * n_out))
    return x, u, amp, leak_meas, leak_ratio


def rect_kernel_derivatives(t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rectangular window's kernel K(t) = sin(pi t) / sin(pi t / n) (:func:`window_kernel` of ``rect``, real)
    and its first two derivatives in t (per bin of frequency), at any t; at t = 0 their limits n, 0 and
    -pi^2 n (1 - 1/n^2) / 3.

    With g = sin(pi t / n), g' = (pi / n) cos(pi t / n), f = sin(pi t): K' = (f' - K g') / g,
    K'' = (f'' - 2 K' g' - K g'') / g, f'' = -pi^2 f, g'' = -(pi / n)^2 g.
    """
    t = np.asarray(t, dtype=float)
    w = np.pi / n
    f = np.sin(np.pi * t)
    f1 = np.pi * np.cos(np.pi * t)
    g = np.sin(w * t)
    g1 = w * np.cos(w * t)
    small = np.abs(g) < 1e-12
    gs = np.where(small, 1.0, g)
    k = f / gs
    k1 = (f1 - k * g1) / gs
    k2 = (-(np.pi ** 2) * f - 2.0 * k1 * g1 + k * (w * w) * g) / gs
    return (np.where(small, float(n), k), np.where(small, 0.0, k1),
            np.where(small, -(np.pi ** 2) * n / 3.0 * (1.0 - 1.0 / (n * n)), k2))


def channel_offsets(kappa: np.ndarray, u: np.ndarray, sweep: float) -> np.ndarray:
    """Each Rx channel's beat-frequency offset from the array's mean (bins), shape (P, n_rx).

    Rx n's path differs by x_n u from the reference's, so its delay by dtau_n and its beat
    frequency by S dtau_n (S the chirp slope): in bins, B_s dtau_n with B_s = S N / f_S the bandwidth
    swept over the N samples. The same delay gives the steering phase -kappa_n u = 2 pi f_c dtau_n
    (either sideband: both flip sign together), so the offset is -(B_s / f_c) kappa_n u / (2 pi);
    the mean over the channels is the fitted frequency itself. A few thousandths of a bin at 15 deg for
    8 Rx at lambda/2 and B_s / f_c ~ 1 %, it leaves a residual in the leakage test's outer bins that
    stands out of the noise above ~50 dB per-chirp SNR (docs/localizer.md "Clutter leakage"). Known from
    the geometry, it adds no degree of freedom: the test's noise law is unchanged.

    Parameters
    ----------
    kappa : ndarray, shape (P, n_rx)
        -sign 2 pi x_n / lambda (rad per unit direction cosine).
    u : ndarray, shape (P,)
        Direction cosines.
    sweep : float
        B_s / f_c (dimensionless).
    """
    kc = kappa - kappa.mean(axis=1, keepdims=True)
    return (-sweep / (2 * np.pi)) * kc * np.asarray(u, dtype=float)[:, None]


def known_pairs(rows: np.ndarray, upper: np.ndarray, partner: np.ndarray, paired: bool, freq: np.ndarray,
                min_sep: float) -> tuple[np.ndarray, np.ndarray]:
    """(p, q) index pairs, p-major and q ascending: peak q's tone lies in peak p's spectrum -- the same chirp and,
    with complex sampling, the same sideband (the other sideband's tones are in the other half of the spectrum) --,
    q is neither p nor p's partner (deflated apart), and the two fitted frequencies ``freq`` (bins) are at least
    ``min_sep`` apart (closer, they are one tone found twice, e.g. by two tags' overlapping windows)."""
    same = (rows[:, None] == rows[None, :]) & ~np.eye(rows.size, dtype=bool)
    same &= np.abs(freq[:, None] - freq[None, :]) >= min_sep
    if not paired:
        same &= upper[:, None] == upper[None, :]
    else:
        same[np.arange(rows.size), partner] = False
    return np.nonzero(same)


def known_tones(x: np.ndarray, u: np.ndarray, amp: np.ndarray, k0: np.ndarray, kappa: np.ndarray, partner: np.ndarray,
                conv: np.ndarray, rows: np.ndarray, upper: np.ndarray, paired: bool, n: int, window: str, span: int,
                h: int) -> np.ndarray:
    """The fitted tones of the other peaks of each peak's chirp, in its bins s = -L..L, shape (P, n_rx, 2L+1).

    Peak q's model amp_q exp(-i kappa_q u_q) K((k0_q + x_q) - (k0_p + s)) (:func:`window_kernel`) in peak p's
    calibration (times ``conv[p]`` when q is of the other sideband type), summed over the pairs of
    :func:`known_pairs` in their order (two fitted frequencies closer than the fit's 2h+1 bins are one tone).
    """
    op, oq = known_pairs(rows, upper, partner, paired, k0 + x, 2 * h + 1)
    out = np.zeros((x.size, kappa.shape[1], 2 * span + 1), dtype=complex)
    if op.size:
        s = np.arange(-span, span + 1)
        cv = np.where((upper[oq] == upper[op])[:, None], 1.0 + 0j, conv[op])
        kern = window_kernel((k0[oq] + x[oq])[:, None] - (k0[op][:, None] + s), n, window)  # (E, 2L+1)
        w = amp[oq][:, None] * np.exp(-1j * kappa[oq] * u[oq][:, None]) * cv  # (E, n_rx)
        np.add.at(out, op, w[:, :, None] * kern[:, None, :])
    return out


def _mean_square(window: str) -> float:
    """Mean square of a cosine-sum window, a_0^2 + sum_m a_m^2 / 2 (0.375 for Hann)."""
    a = _coeffs(window)
    return float(sum(a0 * a0 for a0 in a[:1]) + sum(0.5 * am * am for am in a[1:]))


def fit_peaks_compiled(zs: np.ndarray, k0: np.ndarray, u0: np.ndarray, kappa: np.ndarray, partner: np.ndarray,
                       conv: np.ndarray, noise: np.ndarray, n: int, window: str, search_window: str, iterations: int,
                       h: int, deflate: bool, use_leak: bool, rows: np.ndarray | None = None,
                       upper: np.ndarray | None = None, sweep: float = 0.0
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fit_peaks_reference`, compiled (:func:`localizer.fit_kernels.fit_peaks`; same arguments and results)."""
    from .fit_kernels import fit_peaks  # numba: imported (and compiled or loaded from its cache) on first use

    if use_leak and window != "rect":
        raise LocalizerError(f"window = {window!r} with the leakage model; allowed: 'rect' (the model is of an "
                             "unwindowed spectrum)")
    npk, n_rx, m = zs.shape
    span = (m - 1) // 2
    c = np.ascontiguousarray
    known = rows is not None
    rows = np.zeros(npk, dtype=np.int64) if rows is None else c(rows, dtype=np.int64)
    upper = np.ones(npk, dtype=bool) if upper is None else c(upper, dtype=bool)
    return fit_peaks(c(zs, dtype=np.complex128), c(k0, dtype=float), c(u0, dtype=float), c(kappa, dtype=float),
                     c(partner, dtype=np.int64), c(conv, dtype=np.complex128), c(noise, dtype=np.float32), int(n),
                     int(iterations), int(h), bool(deflate), bool(use_leak), known,
                     float(n_rx * _mean_square(search_window)), rows, upper, float(sweep),
                     *_compiled_constants(int(n), window, int(h), int(span), bool(use_leak)))


@functools.lru_cache(maxsize=16)
def _compiled_constants(n: int, window: str, h: int, span: int, use_leak: bool) -> tuple:
    """The constants of :func:`localizer.peak_kernels.fit_peaks`, arrays C-contiguous and read-only (one compiled signature)."""
    a = np.array(_coeffs(window), dtype=float)
    ph = np.exp(1j * np.pi * np.arange(a.size) / n)
    tt = np.arange(-(span + a.size), span + a.size + 1)
    grid, kgc, kgn = _grid_kernel(n, window, h)
    if use_leak:
        basis, proj, outer = leakage_basis(n, span, h)
        _, lgrid, kgc_t, kg_norm = _leakage_projector(basis.tobytes(), basis.shape, n, window)
        q, _ = np.linalg.qr(basis)  # perp = I - q q^H, as in _leakage_projector
        bo = basis[outer]
        leak = (proj, bo.conj().T @ bo, int(outer.sum()), q, np.conj(q), lgrid, kgc_t.T, kg_norm[0])
    else:
        z = np.zeros((1, 1), dtype=complex)
        leak = (z, z, 1, z, z, np.zeros(1), z, np.zeros(1))
    out = tuple(v if isinstance(v, int) else np.array(v, order="C")
                for v in (a, ph.real, ph.imag, np.cos(np.pi * tt / n), np.sin(np.pi * tt / n)) + leak + (grid, kgc, kgn))
    for v in out:
        if not isinstance(v, int):
            v.flags.writeable = False
    return out
