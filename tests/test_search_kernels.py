"""The fused compiled search (localizer.search_kernels) decides what the numpy reference decides.

``measure_peaks(..., compiled=False)`` searches its padded (B, n_rx, T, W) arrays with numpy; the
compiled path computes only the channel-summed powers, a bracketed median and the few complex bins its
pruned search reads. The cases here are the ones its shortcuts branch on: windows with no tone (the
first peak's ranked path gives up, the partner's bound prunes little), a tone between two bins (two
columns can win), the untracked (wide) f_m tolerance, a three-term window (Blackman) and a
calibration with phases. With a threshold of -100 dB every (chirp, tag) is "detected", so the fit
starts from the search's chosen bins and beam and its SNR is against the search's noise: a different
choice or noise would move the fitted values far beyond the tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_config.radar import C0, get_profile
from localizer.spectrum import TagWindow, measure_peaks, raw_spectra
from synth import sph_to_xyz, tag_chirp

PR = get_profile("dragonfly-24ghz")
LAM_C = C0 / PR.center_frequency_hz
B_HZ = PR.sample_rate_hz / PR.n_samples


def _block(n_chirps=6, amp=0.002, seed=3):
    """Chirps with a weak tag at 150 kHz (between two bins), nothing at 250 kHz, and noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_chirps):
        pos = [sph_to_xyz(5.0 + 0.0123 * k, 8.0, 1.0)]
        x = tag_chirp(PR, pos, [150e3 + 0.5 * B_HZ], 0) * amp
        out.append(x + rng.standard_normal(x.shape) * 1e-3)
    return np.array(out)


def _windows(tol_hz):
    return [TagWindow(int((fm - 20e3) / B_HZ), int((fm + 20e3) / B_HZ) + 1, fm / B_HZ, tol_hz / B_HZ)
            for fm in (150e3, 250e3)]


@pytest.mark.parametrize("window, tol_hz, phases", [("hann", 1500.0, False), ("hann", 12e3, False),
                                                     ("blackman", 1500.0, False), ("hann", 1500.0, True)])
def test_compiled_search_decides_as_the_numpy_search(window, tol_hz, phases):
    x = _block()
    rect = raw_spectra(x, "rect")
    cal = np.exp(1j * np.linspace(-0.6, 0.8, PR.n_rx)) if phases else None
    args = (_windows(tol_hz), PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples)
    kw = dict(window=window, centred=False, refine=rect, refine_window="rect", min_snr_db=-100.0,
              search_from_rect=True, calibration=cal)
    a = measure_peaks(rect[0], rect[1], *args, compiled=False, **kw)
    b = measure_peaks(rect[0], rect[1], *args, compiled=True, **kw)
    assert a.detected.all() and b.detected.all()
    # the fits of noise-only peaks are ill-conditioned: the order of the double-precision sums (the fit's
    # kernels, not the search) moves them by ~1e-9; another bin, beam or noise figure would move them by
    # ~1e2 Hz, ~1e-2 and ~1e-1 dB
    for name, tol in (("f_up_hz", 1e-6), ("f_lo_hz", 1e-6), ("snr_up_db", 1e-6), ("snr_lo_db", 1e-6),
                      ("u_up", 1e-9), ("u_lo", 1e-9)):
        assert np.max(np.abs(getattr(a, name) - getattr(b, name))) <= tol, name


def test_bracketed_median_is_np_partition():
    from localizer.search_kernels import _select_kth

    rng = np.random.default_rng(11)
    work = np.empty(6 * 400 + 6, dtype=np.float32)
    for n in (1, 2, 5, 13, 64, 220, 400):
        v = (rng.chisquare(16, n) / 16).astype(np.float32)
        v[: n // 4] = v[-1]  # ties
        k = n // 2
        true = np.partition(v, k)[k]
        # good, poor, far-off, absent and non-positive hints: the value never depends on the hint
        for hint in (true, true * 1.05, true * 0.7, true * 40.0, np.nan, 0.0, -1.0):
            assert _select_kth(v, n, k, np.float32(hint), work) == true, (n, hint)
        for kth in {0, n - 1, n // 3}:
            assert _select_kth(v, n, kth, np.float32(np.median(v)), work) == np.partition(v, kth)[kth]
    flat = np.full(400, 0.75, dtype=np.float32)  # all in every bracket: the narrowing makes no progress
    assert _select_kth(flat, 400, 200, np.float32(0.75), work) == np.float32(0.75)


def test_spectrum_into_a_kept_array_is_the_same_spectrum():
    x = _block(n_chirps=3).astype(np.float32)
    ref = raw_spectra(x, "rect")[0]
    out = np.full(ref.shape, np.nan + 0j, dtype=np.complex64)
    up, lo = raw_spectra(x, "rect", out=out)
    assert up is out and lo is out and np.array_equal(out, ref)
    # an array of another shape or type is not written: a new one is returned
    odd = np.zeros((2,) + ref.shape[1:], dtype=np.complex64)
    assert np.array_equal(raw_spectra(x, "rect", out=odd)[0], ref) and not odd.any()
