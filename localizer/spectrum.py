"""Per-chirp spectra and the two sideband peaks of each tag (DragonFly intra-chirp 2D localization).

A tag switching its RCS at f_m multiplies the beat tone f_b of its range by a square wave, so the
IF of one chirp holds two tones, f_m + f_b and f_m - f_b, whose phases across the Rx channels are
mirror images of each other (paper eq. 3). This module turns one chirp (or a batch of chirps) into

1. windowed spectra over fast time for every Rx channel (``scipy.fft``),
2. a coarse 2D (frequency x direction-cosine) search for each tag's pair of peaks inside the
   tag's frequency window, with a detection threshold on the post-FFT SNR,
3. an interpolated estimate of each peak's frequency, direction cosine and phase.

Window. A periodic cosine-sum window (default Hann): its sidelobes fall as 1/f^3, so the -30 dB
(after cross-polarisation) clutter hundreds of bins below the tag windows and the tag's own other
sideband a few bins away leak negligibly into a peak, at an SNR loss of 1.76 dB (ENBW 1.5 bins).

Interpolation. Instead of the paper's 16384 x 1024 zero-padded 2D FFT, each peak is refined by
maximising the exact model of a windowed tone -- the analytic DTFT of the cosine-sum window
(:func:`window_kernel`) -- fitted by least squares to the 2h+1 FFT bins around the coarse peak
and all Rx channels (Newton iterations in frequency and direction cosine). For a single tone in
noise this is exact at infinite SNR (no interpolation bias), costs a few hundred flops per peak,
and is limited only by noise (see :mod:`localizer.bounds` for the Cramer-Rao bound).

Phase conventions. Every peak phase is referenced to the *middle* of the chirp (sample (N-1)/2)
and to the *centroid* of the Rx array, which decorrelates it from the frequency and direction
estimates. With these references the half difference of the two peaks' phases is the round-trip
propagation phase 2 pi f_c tau at the middle of the chirp, f_c = f0 + B/2 (see
:mod:`localizer.elevation`). The upper sideband of a tag in direction cosine u = x / R has the
channel phase -2 pi x_n u / lambda_c; the lower sideband has the opposite sign (eq. 3).

Real sampling (the paper's radar): the spectrum of the I channel is Hermitian; the positive
frequencies hold both sidebands (f_m - f_b stays positive for ranges below f_m c / (2 S)).
Complex sampling (I + jQ, positive beat frequency for positive range): the lower sideband is at
-(f_m - f_b); it is conjugated so that both cases give the same sideband data.

References
----------
DragonFly paper, section 3.1 (eq. 3, Figure 2) and section 5 ("Sampling time": 4096 points x 8
channels, zero padded to 16384 x 1024).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.fft as sfft

from .errors import LocalizerError
from .tone_fit import (WINDOW_COEFFS, _coeffs, _dirichlet_c, _grid_kernel, _leakage_projector, cosine_window,  # noqa: F401
                       enbw_bins, fit_peaks_compiled, fit_peaks_reference, fit_tone_with_leakage, leakage_basis,
                       refine_direction, refine_frequency, window_kernel)


def raw_spectra(samples: np.ndarray, window: str = "hann", out: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Windowed fast-time FFT of one chirp or a batch, phase referenced to the chirp *start*.

    The cheap half of :func:`sideband_spectra`: :func:`measure_peaks` applies the centring and
    the calibration only to the bins it uses.

    Parameters
    ----------
    samples : ndarray, shape (..., n_rx, n_samples)
        IF samples (V), real or complex. Computed in single precision (complex64).
    window : str
        Window name.
    out : ndarray of complex64, shape (..., n_rx, n_samples // 2 + 1), optional
        Real samples: the array the spectrum is written into (and returned), e.g. one kept by the
        caller from block to block. A fresh 17 MB result per 128-chirp block costs the kernel's
        zeroing of new pages, ~40 % of the FFT's own time (issue 16 item 6); the values are the
        same (the same pocketfft transform). Ignored for complex samples.

    Returns
    -------
    upper, lower : ndarray of complex64, shape (..., n_rx, n_samples // 2 + 1)
        See :func:`sideband_spectra` (without centring or calibration).
    """
    x = np.asarray(samples)
    n = x.shape[-1]
    nb = n // 2 + 1
    w = None if window == "rect" else cosine_window(window, n).astype(np.float32)
    if np.iscomplexobj(x):
        xc = x.astype(np.complex64, copy=False)
        full = sfft.fft(xc if w is None else xc * w, axis=-1)
        return full[..., :nb], np.conj(full[..., (-np.arange(nb)) % n])
    xr = x.astype(np.float32, copy=False)
    spec = _rfft32(xr if w is None else xr * w, out)
    return spec, spec


def _rfft32(x: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """scipy.fft.rfft of float32 ``x`` along the last axis, into ``out`` when it fits (C-contiguous complex64 of
    the result's shape): scipy's own pocketfft binding, which takes an output array (scipy.fft.rfft does not)."""
    if out is not None and _R2C is not None and out.dtype == np.complex64 and out.flags.c_contiguous \
            and out.shape == x.shape[:-1] + (x.shape[-1] // 2 + 1,) and not np.shares_memory(out, x):
        return _R2C(x, (x.ndim - 1,), True, 0, out, 1)
    return sfft.rfft(x, axis=-1)


def _r2c_binding():
    """pocketfft's r2c(a, axes, forward, inorm, out, nthreads), if this scipy has it and it gives scipy.fft.rfft's
    values bit for bit (checked once); else None (then every call allocates its result)."""
    try:
        from scipy.fft._pocketfft import pypocketfft

        r2c = pypocketfft.r2c
        x = np.cos(np.arange(2 * 24, dtype=np.float32) * np.float32(0.7)).reshape(2, 24)
        o = np.empty((2, 13), dtype=np.complex64)
        ok = r2c(x, (1,), True, 0, o, 1) is o and np.array_equal(o, sfft.rfft(x, axis=-1))
        return r2c if ok else None
    except Exception:  # a private binding: any change of it falls back to the public call
        return None


_R2C = _r2c_binding()


def window_from_rect(rect: np.ndarray, window: str, lo: int, hi: int, out: np.ndarray | None = None) -> np.ndarray:
    """Bins lo..hi-1 of the windowed FFT computed from the unwindowed one (no second FFT).

    For a periodic cosine-sum window w_t = sum_m (-1)^m a_m cos(2 pi m t / N) the windowed spectrum
    is exactly sum_m (-1)^m (a_m / 2) (X[k - m] + X[k + m]) (a_0 X[k] for m = 0).

    Parameters
    ----------
    rect : ndarray of complex, shape (..., n_bins)
        Unwindowed spectrum, phase referenced to the chirp start (:func:`raw_spectra` with ``rect``).
    window : str
        Window name.
    lo, hi : int
        Bin range; needs lo >= M and hi <= n_bins - M for an M-term window.
    out : ndarray, optional
        Array to fill (same shape as ``rect``); only bins lo..hi-1 are written.

    Returns
    -------
    ndarray
        ``out`` (a new uninitialised array if not given) with bins lo..hi-1 set.
    """
    a = _coeffs(window)
    m_max = len(a) - 1
    if lo < m_max or hi > rect.shape[-1] - m_max:
        raise LocalizerError(f"window_from_rect: bins {lo}..{hi} too close to 0 or Nyquist for window {window!r}")
    if out is None:
        out = np.empty_like(rect)
    acc = a[0] * rect[..., lo:hi]
    for m in range(1, len(a)):
        acc = acc + ((-1) ** m * 0.5 * a[m]) * (rect[..., lo - m:hi - m] + rect[..., lo + m:hi + m])
    out[..., lo:hi] = acc
    return out


def centring(n: int, nb: int | None = None) -> np.ndarray:
    """Factors exp(i pi k (N-1) / N) moving bin k's phase reference to the middle of the chirp (read-only, cached)."""
    return _centring(int(n), int(n // 2 + 1 if nb is None else nb), np.complex128)


@functools.lru_cache(maxsize=32)
def _centring(n: int, nb: int, dtype: type) -> np.ndarray:
    c = np.exp(1j * np.pi * np.arange(nb) * (n - 1) / n).astype(dtype)
    c.flags.writeable = False
    return c


def sideband_spectra(samples: np.ndarray, window: str = "hann", calibration: np.ndarray | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Windowed fast-time spectra of one chirp or a batch, for the upper and the lower sideband.

    Parameters
    ----------
    samples : ndarray, shape (..., n_rx, n_samples)
        IF samples (V): real (I channel) or complex (I + jQ).
    window : str
        Window name (:data:`WINDOW_COEFFS`).
    calibration : ndarray of complex, shape (n_rx,), optional
        Per-Rx complex gain g of each channel's complex baseband relative to an ideal one (the
        capture's ``calibration``): the f_m + f_b sideband is divided by g, the f_m - f_b one by
        conj(g) (for real sampling the lower sideband is the image of the baseband's -(f_m - f_b)
        component).

    Returns
    -------
    upper, lower : ndarray of complex, shape (..., n_rx, n_samples // 2 + 1)
        Spectra at frequencies k f_S / N (k = 0..N/2), phase referenced to the middle of the
        chirp. ``upper`` holds the f_m + f_b sideband; ``lower`` the f_m - f_b one (for real
        sampling the same bins, calibrated with conj(g); for complex sampling the conjugated
        negative frequencies).
    """
    up, lo = raw_spectra(samples, window)
    n = np.asarray(samples).shape[-1]
    c = centring(n)
    g = np.ones(up.shape[-2]) if calibration is None else np.asarray(calibration, dtype=complex).reshape(-1)
    # the channel gain multiplies the complex baseband: the upper sideband sees g, the lower conj(g)
    return up * c / g[:, None], lo * c / np.conj(g)[:, None]


def steering(x_rel_m: np.ndarray, u: np.ndarray, wavelength_m: float, sign: float = -1.0) -> np.ndarray:
    """Steering vectors exp(sign * 2 pi i x_n u / lambda) (upper sideband: sign = -1).

    Parameters
    ----------
    x_rel_m : ndarray, shape (n_rx,)
        Rx x coordinates relative to the phase reference (m).
    u : ndarray, shape (...)
        Direction cosines along x (dimensionless).
    wavelength_m : float
        Wavelength (m).
    sign : float
        -1 for the upper sideband, +1 for the lower (eq. 3).

    Returns
    -------
    ndarray of complex, shape (..., n_rx)
    """
    return np.exp(sign * 2j * np.pi * np.asarray(u)[..., None] * np.asarray(x_rel_m) / wavelength_m)


@dataclass(frozen=True)
class TagWindow:
    """Where to look for one tag in the spectrum (bins of the N-point fast-time FFT).

    Attributes
    ----------
    lo_bin, hi_bin : int
        First and one-past-last bin of the search window (covers both sidebands).
    centre_bin : float
        Expected modulation frequency f_m (bins).
    tol_bins : float
        Allowed |(f_up + f_lo)/2 - f_m| (bins): the oscillator's frequency uncertainty.
    """

    lo_bin: int
    hi_bin: int
    centre_bin: float
    tol_bins: float


@dataclass
class PeakPairs:
    """Measured sideband pairs, arrays of shape (n_chirps, n_tags).

    Attributes
    ----------
    detected : bool ndarray
        Both peaks above the detection threshold and consistent.
    f_up_hz, f_lo_hz : float ndarray
        Interpolated frequencies of the f_m + f_b and f_m - f_b peaks (Hz).
    u_up, u_lo : float ndarray
        Direction cosine x / R from each peak's angle spectrum.
    phase_up, phase_lo : float ndarray
        Peak phases (rad), referenced to the middle of the chirp and the Rx centroid.
    snr_up_db, snr_lo_db : float ndarray
        Post-FFT SNR of each peak (windowed bin; dB), against the noise plus the leakage left in
        the fit's bins.
    leak_up_db, leak_lo_db : float ndarray
        Leakage power measured around each peak (before its removal) over the noise power per bin
        (dB; -inf when none stands out of the noise).
    """

    detected: np.ndarray
    f_up_hz: np.ndarray
    f_lo_hz: np.ndarray
    u_up: np.ndarray
    u_lo: np.ndarray
    phase_up: np.ndarray
    phase_lo: np.ndarray
    snr_up_db: np.ndarray
    snr_lo_db: np.ndarray
    leak_up_db: np.ndarray | None = None
    leak_lo_db: np.ndarray | None = None



@functools.lru_cache(maxsize=32)
def _beams(xr: tuple, wavelength_m: float, n_beams: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coarse direction-cosine grid and its upper/lower-sideband beamformers (n_beams, n_rx), complex64 (cached)."""
    ugrid = np.linspace(-1.0, 1.0, n_beams)
    s_up = np.conj(steering(np.array(xr), ugrid, wavelength_m, -1.0)).astype(np.complex64)
    out = (ugrid, s_up, np.conj(s_up))
    for a in out:
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=32)
def _gains(cal_bytes: bytes | None, n_rx: int, n_samples: int, n_bins: int, centred: bool) -> tuple:
    """Centring, single-precision Rx gains g, whether they have phases, 1/g and 1/conj(g) (n_rx, 1) and those
    times the centring (n_rx, n_bins) for :func:`measure_peaks` (cached per calibration; read-only)."""
    if centred:
        cvec = np.ones(n_bins, dtype=np.complex64)
        g = np.ones(n_rx, dtype=np.complex64)
    else:
        cvec = _centring(n_samples, n_bins, np.complex64)
        g = (np.ones(n_rx) if cal_bytes is None else np.frombuffer(cal_bytes, dtype=complex)).astype(np.complex64)
    cal_phase = bool(np.any(np.abs(np.angle(g)) > 1e-6))  # then the lower sideband needs its own beams
    gu = (1.0 / g)[:, None]
    gl = (1.0 / np.conj(g))[:, None]
    out = (cvec, g, cal_phase, gu, gl, (gu * cvec).astype(np.complex64), (gl * cvec).astype(np.complex64))
    for a in out:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=32)
def _gains_split(cal_bytes: bytes | None, n_rx: int, n_samples: int, n_bins: int, centred: bool, separate: bool
                 ) -> tuple:
    """Real and imaginary parts (float32, contiguous, read-only) of :func:`_gains`' upper and lower factors (the
    upper's twice unless ``separate``): the compiled search's split layout (cached)."""
    fac_u, fac_l = _gains(cal_bytes, n_rx, n_samples, n_bins, centred)[5:]
    out = tuple(np.ascontiguousarray(p(f)) for f in (fac_u, fac_l if separate else fac_u) for p in (np.real, np.imag))
    for a in out:
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=32)
def _beams_split(rx_x: tuple, wavelength_m: float, n_beams: int) -> tuple:
    """Real and imaginary parts of :func:`_rx_beams`' upper and lower beamformers, transposed (n_rx, n_beams),
    float32 (cached, read-only)."""
    s_up, s_lo = _rx_beams(rx_x, wavelength_m, n_beams)[2:]
    out = tuple(np.ascontiguousarray(p(s.T)) for s in (s_up, s_lo) for p in (np.real, np.imag))
    for a in out:
        a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=32)
def _rx_beams(rx_x: tuple, wavelength_m: float, n_beams: int) -> tuple:
    """Rx coordinates about their mean and the coarse beams of :func:`_beams` (cached)."""
    xr = np.asarray(rx_x, dtype=float) - float(np.mean(rx_x))
    xr.flags.writeable = False
    return (xr,) + _beams(tuple(xr.tolist()), wavelength_m, n_beams)


@functools.lru_cache(maxsize=16)
def _peak_gain(n: int, window: str) -> complex:
    """K(0): a unit tone's bin value in the window's spectrum (cached)."""
    return complex(window_kernel(np.zeros(1), n, window)[0])


@functools.lru_cache(maxsize=None)
def _noise_median_factor(n_rx: int) -> float:
    """Median / mean of a chi-square with 2 n_rx degrees of freedom (channel-summed noise power)."""
    from scipy.special import gammaincinv

    return float(2.0 * gammaincinv(n_rx, 0.5) / (2 * n_rx))


def measure_peaks(upper: np.ndarray, lower: np.ndarray, windows: list[TagWindow], rx_x_m: np.ndarray,
                  wavelength_m: float, sample_rate_hz: float, n_samples: int, *, window: str = "hann",
                  min_snr_db: float = 15.0, n_beams: int = 24, half_bins: int = 2, guard_bins: int = 2,
                  iterations: int = 3, calibration: np.ndarray | None = None, centred: bool = True,
                  refine: tuple[np.ndarray, np.ndarray] | None = None, refine_window: str | None = None,
                  deflate: bool = True, preselect: int = 4, leakage_span: int = 12, compiled: bool = True,
                  search_from_rect: bool = False, sweep_fraction: float = 0.0) -> PeakPairs:
    """Find and interpolate every tag's two sideband peaks in a batch of chirps.

    Parameters
    ----------
    upper, lower : ndarray of complex, shape (B, n_rx, n_bins)
        Sideband spectra: :func:`sideband_spectra` (``centred=True``) or :func:`raw_spectra`
        (``centred=False``; centring and ``calibration`` are then applied to the bins used).
    windows : list of TagWindow
        One search window per tag.
    rx_x_m : ndarray, shape (n_rx,)
        Rx x coordinates (m).
    wavelength_m : float
        Wavelength for the angle spectrum, c / (f0 + B/2) (m).
    sample_rate_hz : float
        ADC sample rate (Hz).
    n_samples : int
        Samples per chirp N.
    window : str
        Fast-time window name.
    min_snr_db : float
        Detection threshold on the post-FFT SNR of the weaker peak (dB), against the noise per
        bin estimated from the median channel-summed power in the tag's window.
    n_beams : int
        Coarse direction-cosine grid size over [-1, 1] (3x oversampled for 8 Rx at lambda/2).
    half_bins : int
        Bins each side of a coarse peak used by the interpolator (h).
    guard_bins : int
        Minimum separation of the two peaks (bins): tags closer than ~guard c / (4 B) are not found.
    iterations : int
        Newton iterations of the interpolator.
    calibration : ndarray of complex, shape (n_rx,), optional
        Per-Rx gains to divide out (only with ``centred=False``).
    centred : bool
        Whether the spectra are already centred and calibrated.
    refine : (upper, lower), optional
        Spectra of the same chirps with another window (same centring convention) for the
        interpolation stage only, e.g. rectangular: the peak search keeps the low-leakage window
        while the final fit uses the window that attains the Cramér–Rao bound for a tone in
        white noise (the unwindowed periodogram maximum is the ML estimator).
    refine_window : str, optional
        Window of ``refine`` (default: ``window``).
    deflate : bool
        Real sampling: subtract each sideband's fitted leakage from its partner's bins and refit
        (removes the bias of the other sideband, 2 f_b away).
    preselect : int
        Beamform only this many bins per sideband, those with the most channel-summed power, then
        the partner's beam over the window (~10x less work than beamforming every bin on every
        beam); 0 searches every (bin, beam) cell.
    leakage_span : int
        Half-width L (bins) of the local leakage model (:func:`fit_leakage`): strong tones far from
        the tag (static clutter at kHz) leak into an unwindowed spectrum as a function that is
        smooth in the uncentred bins; it is fitted per channel, after removing the other tags' fitted
        tones (known, not leakage) and the tag's own two tones, on the bins h+2..L either side of each
        peak, and where it stands out of the noise (a chi-square test) the tone and the leakage are
        fitted jointly on all 2L+1 bins (:func:`localizer.tone_fit.fit_peaks_reference`). 0 disables it.
    search_from_rect : bool
        ``upper`` and ``lower`` are the unwindowed spectra: the search window's bins are derived from
        them (:func:`window_from_rect`, the same arithmetic; the pipeline's one-FFT path).
    sweep_fraction : float
        B_s / f_c: the bandwidth swept over the N samples (chirp slope times N / f_S) over the
        centre frequency. With it the leakage test models each Rx channel's tone at that channel's
        beat frequency (:func:`localizer.tone_fit.channel_offsets`: the Rx positions shift the delay,
        hence the beat frequency, by a few thousandths of a bin), which a strong clean tag otherwise
        leaves in the outer bins as a false "leakage"; 0: one beat frequency for all channels.
    compiled : bool
        Search with :func:`localizer.search_kernels.search_windows` (with ``preselect``; numba: the
        same decisions and noise bit for bit, computing only the powers and the few complex bins its
        pruned search reads) and fit the peaks with the compiled kernel
        (:func:`localizer.tone_fit.fit_peaks_compiled`); False: the numpy reference
        (:func:`localizer.tone_fit.fit_peaks_reference`). Same results to ~1e-15 relative (the order
        of floating-point sums differs).

    Returns
    -------
    PeakPairs
        Arrays of shape (B, n_tags).

    References
    ----------
    DragonFly paper, eq. 3 and Figure 2.
    """
    if not (math.isfinite(sweep_fraction) and abs(sweep_fraction) < 1.0):
        raise LocalizerError(f"sweep_fraction = {sweep_fraction!r}; allowed: |B_s / f_c| < 1 (finite)")
    if upper.ndim == 2:
        upper, lower = upper[None], lower[None]
    same = lower is upper
    bsz, n_rx, n_bins = upper.shape
    wcoef = np.zeros(3, dtype=np.float32)
    n_win = 0
    if search_from_rect and window != "rect":
        a_w = _coeffs(window)
        n_win = len(a_w)
        wcoef[:n_win] = [a_w[0]] + [(-1) ** m * 0.5 * a_w[m] for m in range(1, n_win)]
    cal = None if (centred or calibration is None) else np.asarray(calibration, dtype=complex).reshape(-1)
    cal_key = None if cal is None else cal.tobytes()
    cvec, g, cal_phase, gu, gl, fac_u, fac_l = _gains(cal_key, n_rx, int(n_samples), int(n_bins), bool(centred))
    rx_key = tuple(np.asarray(rx_x_m, dtype=float).tolist())
    xr, ugrid, s_up, s_lo = _rx_beams(rx_key, float(wavelength_m), int(n_beams))
    med = _noise_median_factor(n_rx)
    nt = len(windows)
    shape = (bsz, nt)
    # results (quantity, sideband, chirp, tag): frequency, direction cosine, phase, SNR, leakage
    res = np.full((5, 2) + shape, np.nan)
    out = PeakPairs(np.zeros(shape, dtype=bool), *res.reshape((10,) + shape))
    h = half_bins
    rows = np.arange(bsz)
    span = max(int(leakage_span), h) if leakage_span else h
    use_leak = bool(leakage_span) and (refine_window or window) == "rect" and span >= h + 4
    jspan = np.arange(-span, span + 1)
    # the search of all tags at once: every tag's window of bins lo..hi-1, padded to the widest (masked)
    tags, los, nks = [], [], []
    for t, win in enumerate(windows):
        lo = max(win.lo_bin, h + 1)
        hi = min(win.hi_bin, n_bins - h - 1)
        if hi - lo < 2 * guard_bins + 2:
            continue
        tags.append(t)
        los.append(lo)
        nks.append(hi - lo)
    if tags:
        nw = len(tags)
        wmax = max(nks)
        lo_a = np.array(los)[:, None]
        nk_a = np.array(nks)
        c_a = np.array([windows[t].centre_bin for t in tags])[:, None]
        tol_a = np.array([windows[t].tol_bins for t in tags])[:, None]
        # the compiled noise and pair search (localizer.search_kernels), then the detection and fit
        # (localizer.peak_kernels); needs the window's taps inside the spectrum
        if compiled and preselect and min(los) >= max(n_win - 1, 0) and max(los[i] + nks[i] for i in range(nw)) \
                + max(n_win - 1, 0) <= n_bins:
            from .search_kernels import search_windows

            c = np.ascontiguousarray  # one compiled signature (a copy only for sliced complex-sampling spectra)
            sep = not (same and not cal_phase)  # the lower sideband has its own bins
            up_f = c(upper, dtype=np.complex64).view(np.float32)
            lw_f = c(lower, dtype=np.complex64).view(np.float32) if sep else up_f
            fur, fui, flr, fli = _gains_split(cal_key, n_rx, int(n_samples), int(n_bins), bool(centred), sep)
            bur, bui, blr, bli = _beams_split(rx_key, float(wavelength_m), int(n_beams))
            *cand, noise_a = search_windows(
                up_f, lw_f, fur, fui, flr, fli, np.array(los, dtype=np.int64), np.array(nks, dtype=np.int64),
                int(wmax), sep, med, n_win, *(np.float32(v) for v in wcoef), c_a[:, 0].astype(float),
                tol_a[:, 0].astype(float), bur, bui, blr, bli, int(preselect), int(guard_bins))
            return _detect_and_fit_compiled(out, res, cand, noise_a, lo_a[:, 0], tags, min_snr_db, refine, upper,
                                            lower, gu, gl, cvec, ugrid, xr, wavelength_m, g, same, deflate, use_leak,
                                            span, n_samples, iterations, h, window, refine_window, sample_rate_hz,
                                            float(sweep_fraction))
        if n_win:  # the numpy search reads windowed arrays
            upper, lower = _windowed_windows(upper, lower, window, windows, half_bins)
            same = lower is upper
        col = np.arange(wmax)[None, :]
        valid = col < nk_a[:, None]  # (T, W)
        kk = lo_a + col  # bin numbers (T, W)
        # calibration and centring of each window's bins, written into the padded array (B, n_rx, T, W);
        # slices, not a gather: a slice's product is the one of the per-tag search, bit for bit
        xu = np.zeros((bsz, n_rx, nw, wmax), dtype=np.complex64)
        xl = xu if (same and not cal_phase) else np.zeros_like(xu)
        for w_i, (lo, nk) in enumerate(zip(los, nks)):
            np.multiply(upper[:, :, lo:lo + nk], (gu * cvec[lo:lo + nk]).astype(np.complex64),
                        out=xu[:, :, w_i, :nk])
            if xl is not xu:
                np.multiply(lower[:, :, lo:lo + nk], (gl * cvec[lo:lo + nk]).astype(np.complex64),
                            out=xl[:, :, w_i, :nk])
        # noise power of one beamformed bin = channel-summed noise power (|steering| = 1)
        psum = np.sum(xu.real ** 2 + xu.imag ** 2, axis=1)  # (B, T, W)
        # median over each window's own bins (upper middle)
        noise_a = np.empty((bsz, nw), dtype=psum.dtype)
        for w_i, nk in enumerate(nks):
            noise_a[:, w_i] = np.partition(psum[:, w_i, :nk], nk // 2, axis=1)[:, nk // 2] / med
        tcol = np.arange(nw)[None, :, None]
        rr = rows[:, None, None]
        if not preselect:
            bu = np.einsum("mn,bntk->btmk", s_up, xu)  # (B, T, n_beams, W)
            pu = bu.real ** 2 + bu.imag ** 2
            bl = bu[:, :, ::-1] if xl is xu else np.einsum("mn,bntk->btmk", s_lo, xl)
            pl = pu[:, :, ::-1] if xl is xu else bl.real ** 2 + bl.imag ** 2
        # candidate A: strongest upper-sideband cell above f_m - tol, partner in the same beam of `lower`;
        # candidate B: strongest lower-sideband cell below f_m + tol, partner in the same beam of `upper`
        cands = []
        for x1, x2, s1, s2, region, sgn_first in ((xu, xl, s_up, s_lo, (kk >= c_a - tol_a) & valid, +1),
                                                   (xl, xu, s_lo, s_up, (kk <= c_a + tol_a) & valid, -1)):
            if preselect:
                # beamform only the few bins with the most channel-summed power (a tone well above
                # the noise in the beamformed spectrum is also the top of the channel sum)
                ps = psum if x1 is xu else np.sum(x1.real ** 2 + x1.imag ** 2, axis=1)
                m1 = np.where(region[None], ps, -1.0)
                top = np.argpartition(m1, wmax - preselect, axis=-1)[..., wmax - preselect:]  # (B, T, K)
                g1 = x1[rr, :, tcol, top]  # (B, T, K, n_rx)
                bb = np.matmul(g1, s1.T)  # (B, T, K, n_beams)
                pp = bb.real ** 2 + bb.imag ** 2
                pp = np.where(region[tcol, top][..., None], pp, -1.0).reshape(bsz, nw, -1)
                flat = pp.argmax(axis=-1)  # (B, T)
                ki, i1 = np.divmod(flat, n_beams)
                k1 = np.take_along_axis(top, ki[..., None], axis=-1)[..., 0]
                p1 = np.take_along_axis(pp, flat[..., None], axis=-1)[..., 0]
                # the partner's beam over the whole window
                b2 = np.einsum("btn,bntk->btk", s2[i1], x2)
                row2 = b2.real ** 2 + b2.imag ** 2
            else:
                first, second = (pu, pl) if sgn_first > 0 else (pl, pu)
                fmax = np.maximum.reduce(first, axis=2)  # (B, T, W): best beam per bin
                k1 = np.where(region[None], fmax, -1.0).argmax(axis=-1)
                i1 = np.take_along_axis(first, k1[:, :, None, None], axis=-1)[..., 0].argmax(axis=-1)
                p1 = np.take_along_axis(fmax, k1[..., None], axis=-1)[..., 0]
                row2 = np.take_along_axis(second, i1[:, :, None, None], axis=2)[:, :, 0]  # (B, T, W)
            k1b = k1[..., None] + lo_a[None]  # bin of the first peak (B, T, 1)
            if sgn_first > 0:
                ok = kk[None] <= k1b - guard_bins
            else:
                ok = kk[None] >= k1b + guard_bins
            mid = 0.5 * (kk[None] + k1b)
            ok &= (np.abs(mid - c_a[None]) <= tol_a[None] + 0.5) & valid[None]  # (f_up + f_lo)/2 = f_m within tolerance
            m2 = np.where(ok, row2, -1.0)
            k2 = m2.argmax(axis=-1)
            p2 = np.take_along_axis(m2, k2[..., None], axis=-1)[..., 0]
            cands.append((np.minimum(p1, p2), i1, k1, k2, np.full((bsz, nw), sgn_first)))
        take = cands[1][0] > cands[0][0]
        score_a, i1_a, k1_a, k2_a, sgnf_a = (np.where(take, b, a) for a, b in zip(*cands))
        k_up_a = np.where(sgnf_a > 0, k1_a, k2_a) + lo_a.T
        k_lo_a = np.where(sgnf_a > 0, k2_a, k1_a) + lo_a.T
        snr_min_a = 10 * np.log10(np.maximum(score_a, 1e-30) / np.maximum(noise_a, 1e-30))
        det_a = snr_min_a >= min_snr_db
        out.detected[:, tags] = det_a
    if not tags or not det_a.any():
        return out
    r_up, r_lo = refine if refine is not None else (upper, lower)
    # the detected peaks, tag by tag: for tag t with n_t detections at offset S_t, its upper peaks take
    # rows 2 S_t .. 2 S_t + n_t - 1 and its lower peaks the next n_t rows
    wi, bi = np.nonzero(det_a.T)  # tag-major
    n_det = np.bincount(wi, minlength=nw)
    s_t = np.concatenate(([0], np.cumsum(n_det)[:-1]))
    d = np.arange(wi.size)
    pos_up = s_t[wi] + d
    pos_lo = pos_up + n_det[wi]
    npk = 2 * wi.size
    k0i = np.empty(npk, dtype=k_up_a.dtype)
    k0i[pos_up] = k_up_a[bi, wi]
    k0i[pos_lo] = k_lo_a[bi, wi]
    rows_p = np.empty(npk, dtype=bi.dtype)
    rows_p[pos_up] = bi
    rows_p[pos_lo] = bi
    sgn = np.empty(npk)
    sgn[pos_up] = -1.0
    sgn[pos_lo] = 1.0
    u = np.empty(npk)
    u[pos_up] = u[pos_lo] = ugrid[i1_a[bi, wi]]
    noise = np.empty(npk, dtype=noise_a.dtype)  # single precision, as measured
    noise[pos_up] = noise[pos_lo] = noise_a[bi, wi]
    if compiled:
        from .peak_kernels import gather_bins

        c = np.ascontiguousarray
        zs = gather_bins(c(r_up, dtype=np.complex64), c(r_lo, dtype=np.complex64), rows_p.astype(np.int64),
                         k0i.astype(np.int64), sgn < 0, int(span), c(gu[:, 0]), c(gl[:, 0]), cvec)
    else:
        zs = _gather_bins(r_up, r_lo, rows_p, bi, pos_up, pos_lo, k0i, jspan, sgn, gu, gl, cvec, n_bins, n_rx)
    k0 = k0i.astype(float)
    kappa = -sgn[:, None] * 2 * np.pi * xr[None, :] / wavelength_m
    search_window, window = window, refine_window or window
    partner = np.full(npk, -1)
    conv = np.ones((npk, n_rx), dtype=complex)
    if same:
        partner[pos_up] = pos_lo
        partner[pos_lo] = pos_up
        # partner data calibrated by g (upper) or conj(g) (lower): convert to this peak's calibration
        conv = np.where(sgn[partner][:, None] < 0, (g / np.conj(g))[None, :], (np.conj(g) / g)[None, :])
    fit = fit_peaks_compiled if compiled else fit_peaks_reference
    x, u, amp, leak_meas, leak_ratio = fit(zs, k0, u, kappa, partner, conv, noise, n_samples, window, search_window,
                                           iterations, h, same and deflate, use_leak, rows_p, sgn < 0,
                                           float(sweep_fraction))
    k0c = _peak_gain(int(n_samples), search_window)  # SNR in the search spectrum's units
    peak_power = np.abs(amp * k0c * n_rx) ** 2
    snr = 10 * np.log10(np.maximum(peak_power, 1e-30) / np.maximum(noise * (1.0 + leak_ratio), 1e-30))
    freq = (k0 + x) * sample_rate_hz / n_samples
    phase = np.angle(amp)
    ti = np.asarray(tags)[wi]
    for f_a, u_a, ph_a, snr_a, leak_a, pos in ((out.f_up_hz, out.u_up, out.phase_up, out.snr_up_db, out.leak_up_db, pos_up),
                                               (out.f_lo_hz, out.u_lo, out.phase_lo, out.snr_lo_db, out.leak_lo_db, pos_lo)):
        f_a[bi, ti], u_a[bi, ti], ph_a[bi, ti], snr_a[bi, ti], leak_a[bi, ti] = \
            freq[pos], u[pos], phase[pos], snr[pos], leak_meas[pos]
    return out


def _detect_and_fit_compiled(out, res, cand, noise_a, los, tags, min_snr_db, refine, upper, lower, gu, gl, cvec, ugrid,
                             xr, wavelength_m, g, same, deflate, use_leak, span, n_samples, iterations, h, window,
                             refine_window, sample_rate_hz, sweep) -> PeakPairs:
    """The compiled rest of :func:`measure_peaks` after the pair search (:func:`localizer.peak_kernels.detect_and_fit`)."""
    from .peak_kernels import detect_and_fit
    from .tone_fit import _compiled_constants, _mean_square

    c = np.ascontiguousarray
    r_up, r_lo = refine if refine is not None else (upper, lower)
    search_window, fit_window = window, refine_window or window
    conv_u, conv_l = _partner_conversion(g.tobytes())
    detect_and_fit(*cand, noise_a, los.astype(np.int64), np.array(tags, dtype=np.int64), float(min_snr_db),
                   c(r_up, dtype=np.complex64), c(r_lo, dtype=np.complex64), c(gu[:, 0]), c(gl[:, 0]), cvec, ugrid, xr,
                   float(wavelength_m), conv_u, conv_l, bool(same), bool(deflate), bool(use_leak), int(span),
                   int(n_samples), int(iterations), int(h), float(g.size * _mean_square(search_window)), float(sweep),
                   float(sample_rate_hz), _peak_gain(int(n_samples), search_window),
                   _compiled_constants(int(n_samples), fit_window, int(h), int(span), bool(use_leak)),
                   out.detected, *res)  # the results are written into out's arrays (views of res)
    return out


@functools.lru_cache(maxsize=32)
def _partner_conversion(g_bytes: bytes) -> tuple[np.ndarray, np.ndarray]:
    """g / conj(g) and conj(g) / g in single precision, as complex128 (cached): a partner's calibration to a lower-
    or an upper-sideband peak's."""
    g = np.frombuffer(g_bytes, dtype=np.complex64)
    out = ((g / np.conj(g)).astype(complex), (np.conj(g) / g).astype(complex))
    for a in out:
        a.flags.writeable = False
    return out


def _windowed_windows(rect_up: np.ndarray, rect_lo: np.ndarray, window: str, windows: list[TagWindow], h: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The windowed spectra's bins around the tags' windows from the unwindowed ones (:func:`window_from_rect`,
    one call per run of overlapping windows; other bins are left uninitialised)."""
    m = len(_coeffs(window)) - 1
    nb = rect_up.shape[-1]
    spans = sorted((max(m, w.lo_bin - h - 1), min(nb - m, w.hi_bin + h + 1)) for w in windows)
    runs: list = []
    for a, b in spans:
        if runs and a <= runs[-1][1]:
            runs[-1][1] = max(runs[-1][1], b)
        elif a < b:
            runs.append([a, b])
    up = np.empty_like(rect_up)
    lo = up if rect_lo is rect_up else np.empty_like(rect_lo)
    for a, b in runs:
        window_from_rect(rect_up, window, a, b, out=up)
        if lo is not up:
            window_from_rect(rect_lo, window, a, b, out=lo)
    return up, lo


def _gather_bins(r_up, r_lo, rows_p, bi, pos_up, pos_lo, k0i, jspan, sgn, gu, gl, cvec, n_bins, n_rx):
    """Each peak's bins k0 - L..k0 + L, calibrated and centred (P, n_rx, 2L+1), complex128 (numpy)."""
    kj = np.clip(k0i[:, None] + jspan, 0, n_bins - 1)  # (P, 2L+1)
    gg = np.where((sgn < 0)[:, None, None], gu[None], gl[None])  # (P, n_rx, 1)
    if r_lo is r_up:
        zz = r_up[rows_p[:, None], :, kj]  # (P, 2L+1, n_rx)
    else:
        zz = np.empty((k0i.size, kj.shape[1], n_rx), dtype=np.result_type(r_up, r_lo))
        zz[pos_up] = r_up[bi[:, None], :, kj[pos_up]]
        zz[pos_lo] = r_lo[bi[:, None], :, kj[pos_lo]]
    return (np.swapaxes(zz, 1, 2) * gg * cvec[kj][:, None, :]).astype(np.complex128)


def zeropad_peaks(samples: np.ndarray, windows: list[TagWindow], rx_spacing_m: float, wavelength_m: float,
                  sample_rate_hz: float, *, n_fast: int = 16384, n_angle: int = 1024, window: str = "hann",
                  calibration: np.ndarray | None = None, guard_bins: int = 2) -> PeakPairs:
    """The paper's literal estimator: a zero-padded 2D FFT (n_fast x n_angle) and grid peaks.

    Used by the benchmark to compare time and accuracy with :func:`measure_peaks`. Real samples
    of a uniform linear Rx array only; no detection threshold (every tag is reported).

    Parameters
    ----------
    samples : ndarray, shape (n_rx, n_samples)
        One chirp (V), real.
    windows : list of TagWindow
        Search windows in bins of the *unpadded* N-point FFT.
    rx_spacing_m : float
        Rx spacing d_RX (m).
    wavelength_m, sample_rate_hz : float
        Wavelength (m) and sample rate (Hz).
    n_fast, n_angle : int
        Zero-padded sizes (paper: 16384 and 1024).

    Returns
    -------
    PeakPairs
        Shape (1, n_tags); phases referenced to the chirp start and Rx 0.

    References
    ----------
    DragonFly paper, section 5 "Sampling time".
    """
    x = np.asarray(samples, dtype=float)
    n_rx, n = x.shape
    w = cosine_window(window, n)
    spec = sfft.rfft(x * w, n=n_fast, axis=-1)
    ang_lo = None
    if calibration is not None:
        g = np.asarray(calibration, dtype=complex).reshape(-1, 1)
        ang_lo = sfft.fftshift(sfft.fft(spec / np.conj(g), n=n_angle, axis=0), axes=0)
        spec = spec / g
    ang = sfft.fftshift(sfft.fft(spec, n=n_angle, axis=0), axes=0)  # (n_angle, n_fast/2+1)
    if ang_lo is None:
        ang_lo = ang
    p = np.abs(ang) ** 2
    p_lo = np.abs(ang_lo) ** 2
    # angle bin q (centred) <-> spatial frequency q/n_angle cycles per element = -u d / lambda (upper)
    q = np.arange(n_angle) - n_angle // 2
    u_of_q = -q / n_angle * wavelength_m / rx_spacing_m
    r = n_fast // n
    nt = len(windows)
    out = PeakPairs(np.ones((1, nt), dtype=bool), *(np.full((1, nt), np.nan) for _ in range(8)))
    for t, win in enumerate(windows):
        lo, hi = win.lo_bin * r, win.hi_bin * r
        c = win.centre_bin * r
        sub = p[:, lo:hi]
        kk = np.arange(lo, hi)
        m = np.where((kk >= c)[None, :], sub, -1)
        iq, ik = np.unravel_index(np.argmax(m), m.shape)
        k_up = lo + ik
        iq_lo = (n_angle - iq) % n_angle  # mirrored beam for the lower sideband
        row = np.where(kk <= k_up - guard_bins * r, p_lo[iq_lo, lo:hi], -1)
        k_lo = lo + int(np.argmax(row))
        out.f_up_hz[0, t] = k_up * sample_rate_hz / n_fast
        out.f_lo_hz[0, t] = k_lo * sample_rate_hz / n_fast
        out.u_up[0, t] = u_of_q[iq]
        out.u_lo[0, t] = -u_of_q[iq_lo]
        out.phase_up[0, t] = np.angle(ang[iq, k_up])
        out.phase_lo[0, t] = np.angle(ang_lo[iq_lo, k_lo])
    return out
