"""Each Rx channel's beat frequency in the leakage test (localizer.tone_fit.channel_offsets).

Rx n's path differs by x_n u, so its beat frequency by S x_n u / c: checked against the FFT of the
dechirped tones synthesized from the delays, and on the test itself -- a strong clean tone with those
offsets makes the one-frequency test fire on most peaks, the per-channel model on about its designed
false-alarm rate.
"""

from __future__ import annotations

import numpy as np

from localizer.tone_fit import _mean_square, channel_offsets, fit_peaks_compiled, refine_frequency, window_kernel

C0 = 299792458.0
N, FS = 4096, 1.2e6
F0, B = 24.0e9, 250e6  # the dragonfly-24ghz profile: the whole chirp is sampled
S_HZ_S = B / (N / FS)
F_C = F0 + B / 2
LAM = C0 / F_C
N_RX = 8
XR = np.arange(N_RX) * LAM / 2
SWEEP = S_HZ_S * N / FS / F_C


def test_offsets_are_the_channels_beat_frequencies():
    u = 0.4
    tau = 2 * 6.0 / C0 - XR * u / C0  # Rx n nearer the tag by x_n u
    t = np.arange(N) / FS
    z = np.exp(2j * np.pi * (F0 + S_HZ_S * t)[None, :] * tau[:, None])  # the dechirped phase, per channel
    spec = np.fft.fft(z, axis=-1)
    k0 = int(round(S_HZ_S * tau[0] * N / FS))
    j = np.arange(-2, 3)
    # centred (mid-chirp phase) bins, then each channel's frequency from its own bins
    zc = spec[:, k0 + j] * np.exp(1j * np.pi * (k0 + j) * (N - 1) / N)[None, :]
    x = refine_frequency(zc, np.zeros(N_RX), N, "rect", iterations=6)
    f_bins = k0 + x
    assert np.allclose(f_bins, S_HZ_S * tau * N / FS, atol=1e-6)  # the estimator is exact for a pure tone
    kappa = 2 * np.pi * XR / LAM  # an upper-sideband peak's kappa in measure_peaks' convention
    want = f_bins - f_bins.mean()
    got = channel_offsets(kappa[None, :], np.array([u]), SWEEP)[0]
    assert np.max(np.abs(got - want)) <= 1e-6
    assert np.ptp(want) > 0.01  # ~0.018 bin across the array at u = 0.4: what the test must not call leakage


def test_strong_clean_tone_does_not_fire_the_test_with_channel_offsets():
    rng = np.random.default_rng(7)
    p, span = 400, 12
    s = np.arange(-span, span + 1)
    u = rng.uniform(-0.5, 0.5, p)
    kappa = np.tile(2 * np.pi * XR / LAM, (p, 1))
    dx = channel_offsets(kappa, u, SWEEP)
    amp = 1e3 / N * np.exp(2j * np.pi * rng.uniform(size=p))  # 60 dB per channel over unit noise per bin
    zs = amp[:, None, None] * np.exp(-1j * kappa * u[:, None])[:, :, None] * window_kernel(
        rng.uniform(-0.5, 0.5, p)[:, None, None] + dx[:, :, None] - s, N, "rect")
    zs = zs + (rng.standard_normal(zs.shape) + 1j * rng.standard_normal(zs.shape)) / np.sqrt(2)
    noise = np.full(p, N_RX * _mean_square("hann"), dtype=np.float32)
    fired = []
    for sw in (0.0, SWEEP):
        lm = fit_peaks_compiled(zs, np.full(p, 900.0), u + rng.normal(0, 0.01, p), kappa, np.full(p, -1),
                                np.ones((p, N_RX), complex), noise, N, "rect", "hann", 3, 2, False, True, sweep=sw)[3]
        fired.append(int(np.isfinite(lm).sum()))
    assert fired[0] >= 40  # one frequency for all channels: ~25 % (a deterministic residual, not leakage)
    assert fired[1] <= 3  # designed 4.6e-4 per peak


def test_bad_sweep_fraction_is_one_clear_error():
    import pytest

    from localizer.errors import LocalizerError
    from localizer.spectrum import TagWindow, measure_peaks

    z = np.zeros((1, N_RX, 64), dtype=complex)
    with pytest.raises(LocalizerError, match="sweep_fraction"):
        measure_peaks(z, z, [TagWindow(10, 50, 30.0, 2.0)], XR, LAM, FS, N, sweep_fraction=float("nan"))
