"""Spectrum and peak interpolation: FFT bins, the exact window model, off-grid tones, conventions."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.fft as sfft

from firmware_config.radar import C0, get_profile
from localizer.errors import LocalizerError
from localizer.spectrum import (TagWindow, centring, cosine_window, enbw_bins, measure_peaks, raw_spectra,
                                sideband_spectra, window_kernel, zeropad_peaks)
from synth import sph_to_xyz, tag_chirp

PR = get_profile("dragonfly-24ghz")
LAM_C = C0 / PR.center_frequency_hz


def _window(fm=250e3, half_hz=20e3, tol_hz=1500.0):
    b = PR.sample_rate_hz / PR.n_samples
    return TagWindow(int((fm - half_hz) / b), int((fm + half_hz) / b) + 1, fm / b, tol_hz / b)


def _measure(x, **kw):
    up, lo = raw_spectra(x[None])
    return measure_peaks(up, lo, [_window()], PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples,
                         centred=False, refine=raw_spectra(x[None], "rect"), refine_window="rect", **kw)


def test_tone_lands_in_its_bin():
    n, fs = 4096, 1.2e6
    k = 853
    t = np.arange(n) / fs
    x = np.cos(2 * np.pi * k * fs / n * t)
    up, _ = sideband_spectra(x[None], "hann")
    p = np.abs(up[0]) ** 2
    assert int(np.argmax(p)) == k
    # a Hann window puts exactly a quarter of the peak amplitude in each neighbour
    assert abs(abs(up[0, k - 1]) / abs(up[0, k]) - 0.5) < 1e-9


@pytest.mark.parametrize("name", ["hann", "hamming", "blackman", "rect"])
def test_window_kernel_is_the_exact_windowed_dtft(name):
    n = 256
    w = cosine_window(name, n)
    kappa = 40.37  # off-grid tone (bins)
    t = np.arange(n)
    x = w * np.exp(2j * np.pi * kappa * t / n)
    bins = np.arange(36, 45)
    xc = sfft.fft(x)[bins] * centring(n, n)[bins] * np.exp(1j * np.pi * kappa * (n - 1) / n) ** 0
    # the model: exp(i pi kappa (N-1)/N) (phase at the record's middle) times K(kappa - k)
    model = np.exp(1j * np.pi * kappa * (n - 1) / n) * window_kernel(kappa - bins, n, name)
    assert np.allclose(xc, model, atol=1e-9 * n)


def test_enbw_of_hann():
    assert enbw_bins("hann", 4096) == pytest.approx(1.5, rel=1e-6)
    with pytest.raises(LocalizerError, match="window"):
        cosine_window("kaiser", 8)


def test_interpolator_recovers_an_off_grid_tone():
    """Noise-free tag: range, direction cosine and radial phase to far better than a zero-padded bin."""
    p = sph_to_xyz(7.3, 21.0, 0.0)
    x = tag_chirp(PR, [p], [250e3], 0)
    pk = _measure(x)
    assert pk.detected[0, 0]
    tx, c = PR.tx_array()[0], PR.rx_array().mean(axis=0)
    d = (np.linalg.norm(p - tx) + np.linalg.norm(p - c)) / 2
    r = 0.5 * (pk.f_up_hz[0, 0] - pk.f_lo_hz[0, 0]) * C0 / (2 * PR.slope_hz_per_s)
    # 16384-point zero padding quantizes each peak to 73 Hz, i.e. up to 7.5 cm of range; this is ~100x finer
    # (the other sideband's leakage into the rectangular-window fit is deflated)
    assert abs(r - d) < 1e-4
    u_c = (p[0] - c[0]) / np.linalg.norm(p - c)
    assert abs(pk.u_up[0, 0] - u_c) < 2e-4 and abs(pk.u_lo[0, 0] - u_c) < 2e-4
    # half the phase difference = round-trip phase at the chirp centre frequency (mod pi)
    theta = 0.5 * (pk.phase_up[0, 0] - pk.phase_lo[0, 0])
    psi = 2 * np.pi * PR.center_frequency_hz * 2 * d / C0
    err = np.mod(theta - psi + np.pi / 2, np.pi) - np.pi / 2
    assert abs(err) < 0.02


def test_complex_sampling_gives_the_same_peaks():
    p = sph_to_xyz(6.0, -15.0, 0.0)
    xr = tag_chirp(PR, [p], [250e3], 0, complex_sampling=False)
    xc = tag_chirp(PR, [p], [250e3], 0, complex_sampling=True)
    a, b = _measure(xr), _measure(xc)
    assert b.detected[0, 0]
    assert b.f_up_hz[0, 0] == pytest.approx(a.f_up_hz[0, 0], abs=0.05)
    assert b.f_lo_hz[0, 0] == pytest.approx(a.f_lo_hz[0, 0], abs=0.05)
    assert b.u_up[0, 0] == pytest.approx(a.u_up[0, 0], abs=1e-4)
    d = np.angle(np.exp(1j * ((b.phase_up - b.phase_lo) - (a.phase_up - a.phase_lo))))[0, 0]
    assert abs(d) < 0.02


def test_channel_calibration_is_divided_out():
    rng = np.random.default_rng(3)
    g = np.exp(1j * rng.normal(0, 0.5, PR.n_rx)) * (1 + 0.1 * rng.standard_normal(PR.n_rx))
    p = sph_to_xyz(7.0, 12.0, 0.0)
    clean = tag_chirp(PR, [p], [250e3], 0, complex_sampling=True)
    # the gain multiplies the complex baseband; the real I channel is its real part
    x = (g[:, None] * clean).real
    ref = _measure(tag_chirp(PR, [p], [250e3], 0))
    up, lo = raw_spectra(x[None])
    w = [_window()]
    raw = measure_peaks(up, lo, w, PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples, centred=False)
    cal = measure_peaks(up, lo, w, PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples, centred=False,
                        calibration=g)
    assert abs(cal.u_up[0, 0] - ref.u_up[0, 0]) < 1e-3 < abs(raw.u_up[0, 0] - ref.u_up[0, 0])


def test_no_detection_in_noise_and_threshold():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((PR.n_rx, PR.n_samples))
    pk = _measure(x, min_snr_db=15.0)
    assert not pk.detected.any()


def test_zeropad_reference_matches_on_grid():
    p = sph_to_xyz(7.0, 10.0, 0.0)
    x = tag_chirp(PR, [p], [250e3], 0)
    w = _window()
    zp = zeropad_peaks(x, [w], PR.rx_array()[1, 0] - PR.rx_array()[0, 0], LAM_C, PR.sample_rate_hz)
    fine = _measure(x)
    # the literal 16384 x 1024 estimator is within its grid step of the interpolator
    assert abs(zp.f_up_hz[0, 0] - fine.f_up_hz[0, 0]) <= PR.sample_rate_hz / 16384
    assert abs(zp.u_up[0, 0] - fine.u_up[0, 0]) <= 2 * 2 / 1024 * 2 + 0.01
