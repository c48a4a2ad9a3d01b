"""The known tones of the fit (localizer.tone_fit.known_tones): the other peaks' fitted tones in a peak's bins.

Checked against an independent computation, the FFT of the tones synthesized in the time domain, and
for which peaks count: the same chirp only, neither the peak itself nor its partner, the other sideband
type only with real sampling (converted to the peak's calibration), and never a tone within the fit's
bins of the peak (one tone found twice).
"""

from __future__ import annotations

import numpy as np

from localizer.tone_fit import known_tones

N = 4096
SPAN, H = 12, 2


def _centred_fft_of_tone(freq_bins: float, amp_per_channel: np.ndarray) -> np.ndarray:
    """Centred (mid-chirp phase) unwindowed spectrum of complex tones a_i exp(2 pi i f (t - (N-1)/2) / N), (n_rx, N)."""
    t = np.arange(N)
    s = amp_per_channel[:, None] * np.exp(2j * np.pi * freq_bins * (t - (N - 1) / 2) / N)
    return np.fft.fft(s, axis=-1) * np.exp(1j * np.pi * np.arange(N) * (N - 1) / N)


def test_known_tones_are_the_other_peaks_tones_in_the_peaks_bins():
    rng = np.random.default_rng(3)
    n_rx = 3
    k0 = np.array([700.0, 713.0, 960.0, 975.0, 1200.0, 701.0])
    x = np.array([0.21, -0.33, 0.05, 0.4, -0.12, 0.0])
    u = rng.uniform(-0.5, 0.5, k0.size)
    amp = rng.standard_normal(k0.size) + 1j * rng.standard_normal(k0.size)
    kappa = rng.uniform(-20, 20, (k0.size, n_rx))
    rows = np.array([0, 0, 0, 0, 1, 0])
    upper = np.array([True, False, True, False, True, True])
    partner = np.array([1, 0, 3, 2, -1, -1])
    conv = np.exp(1j * rng.uniform(-1, 1, (k0.size, n_rx)))  # the other sideband type's calibration to this peak's
    out = known_tones(x, u, amp, k0, kappa, partner, conv, rows, upper, True, N, "rect", SPAN, H)
    s = np.arange(-SPAN, SPAN + 1)
    spectra = [_centred_fft_of_tone(k0[q] + x[q], amp[q] * np.exp(-1j * kappa[q] * u[q])) for q in range(k0.size)]
    # peak 0 (chirp 0, upper): tones 2 (upper) and 3 (lower, converted); not itself, its partner 1, peak 4
    # (chirp 1) or peak 5 (0.79 bin away: the same tone found twice)
    want = spectra[2][:, (k0[0] + s).astype(int)] + conv[0][:, None] * spectra[3][:, (k0[0] + s).astype(int)]
    assert np.max(np.abs(out[0] - want)) <= 1e-9 * np.max(np.abs(want))
    # peak 4 is alone in its chirp
    assert np.all(out[4] == 0)
    # complex sampling: only the same sideband's tones share a spectrum, no conversion
    out_c = known_tones(x, u, amp, k0, kappa, np.full(k0.size, -1), conv, rows, upper, False, N, "rect", SPAN, H)
    want_c = spectra[2][:, (k0[0] + s).astype(int)]
    assert np.max(np.abs(out_c[0] - want_c)) <= 1e-9 * np.max(np.abs(want_c))
