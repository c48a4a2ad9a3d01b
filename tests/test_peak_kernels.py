"""The compiled peak search and fit (localizer.peak_kernels) compute what the numpy reference does.

``measure_peaks(..., compiled=False)`` is the numpy code the pipeline ran before issue 16 item 6's
compiled kernels; ``compiled=True`` (the default) must give the same detections, the same search
decisions and noise figures bit for bit (the complex64 products reproduce numpy's FMA arithmetic), and
the same fitted frequencies, direction cosines, phases and SNRs to ~1e-12 (only the order of the
double-precision sums differs). Cases: real sampling with a strong clutter tone (the leakage model's
joint fit fires), a calibration with phases (separate lower-sideband bins), complex sampling (no
partner deflation), a Hann refinement window (no leakage model, three-term kernel), and the leakage
test with each channel's tone at its own beat frequency (``sweep_fraction``).
"""

from __future__ import annotations

import numpy as np
import pytest

from firmware_config.radar import C0, get_profile
from localizer.spectrum import TagWindow, measure_peaks, raw_spectra, window_from_rect
from synth import sph_to_xyz, tag_chirp

PR = get_profile("dragonfly-24ghz")
LAM_C = C0 / PR.center_frequency_hz
B_HZ = PR.sample_rate_hz / PR.n_samples


def _windows():
    return [TagWindow(int((fm - 20e3) / B_HZ), int((fm + 20e3) / B_HZ) + 1, fm / B_HZ, 1500.0 / B_HZ)
            for fm in (150e3, 250e3)]


def _chirps(complex_sampling=False, gains=None, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(3):
        pos = [sph_to_xyz(6.0 + 0.4 * k, 12.0 - 5 * k, 2.0), sph_to_xyz(4.0 + 0.3 * k, -20.0, -3.0)]
        x = tag_chirp(PR, pos, [150e3, 250e3], 0, complex_sampling=complex_sampling) * 0.02
        t = np.arange(PR.n_samples) / PR.sample_rate_hz
        # a strong static reflector's tone well below the tags: its unwindowed leakage fires the leakage model
        clutter = 3.0 * np.exp(2j * np.pi * 21.3e3 * t + 1j * rng.uniform(0, 2 * np.pi, PR.n_rx)[:, None])
        x = x + (clutter if complex_sampling else clutter.real)
        if gains is not None:
            x = (gains[:, None] * x) if complex_sampling else x
        noise = rng.standard_normal(x.shape) * 1e-3
        out.append(x + (noise + 1j * rng.standard_normal(x.shape) * 1e-3 if complex_sampling else noise))
    return np.array(out)


def _both(x, refine_window="rect", calibration=None, sweep_fraction=0.0):
    up, lo = raw_spectra(x)
    ref = raw_spectra(x, refine_window)
    kw = dict(centred=False, refine=ref, refine_window=refine_window, calibration=calibration, min_snr_db=15.0,
              sweep_fraction=sweep_fraction)
    a = measure_peaks(up, lo, _windows(), PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples, compiled=False, **kw)
    b = measure_peaks(up, lo, _windows(), PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples, compiled=True, **kw)
    return a, b


@pytest.mark.parametrize("case", ["real-clutter", "calibration-phases", "complex", "hann-refine", "channel-offsets"])
def test_compiled_peaks_equal_the_numpy_reference(case):
    g = None
    if case == "calibration-phases":
        g = np.exp(1j * np.linspace(-0.6, 0.8, PR.n_rx))
    x = _chirps(complex_sampling=(case == "complex"))
    # channel-offsets: the leakage test's tones at each channel's beat frequency (B_s / f_c of the profile)
    sweep = PR.bandwidth_hz / PR.center_frequency_hz if case == "channel-offsets" else 0.0
    a, b = _both(x, refine_window="hann" if case == "hann-refine" else "rect", calibration=g, sweep_fraction=sweep)
    assert a.detected.all() and np.array_equal(a.detected, b.detected)
    if case in ("real-clutter", "channel-offsets"):  # the leakage model fired: the joint fit is exercised
        assert np.isfinite(a.leak_up_db).any() or np.isfinite(a.leak_lo_db).any()
    for name, tol in (("f_up_hz", 1e-9), ("f_lo_hz", 1e-9), ("u_up", 1e-12), ("u_lo", 1e-12),
                      ("snr_up_db", 1e-9), ("snr_lo_db", 1e-9), ("leak_up_db", 1e-9), ("leak_lo_db", 1e-9)):
        va, vb = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isfinite(va), np.isfinite(vb)), name
        fin = np.isfinite(va)
        assert np.max(np.abs(va[fin] - vb[fin]), initial=0.0) <= tol, name
    for name in ("phase_up", "phase_lo"):
        d = np.angle(np.exp(1j * (getattr(a, name) - getattr(b, name))))
        assert np.max(np.abs(d)) <= 1e-12, name


def test_noise_median_selection_is_np_partition():
    from localizer.peak_kernels import _kth_smallest

    rng = np.random.default_rng(5)
    for n in (1, 2, 7, 64, 301):
        v = rng.standard_normal(n).astype(np.float32)
        v[: n // 3] = v[0]  # ties
        work = np.empty(n, dtype=np.float32)
        for k in {0, n // 2, n - 1}:
            assert _kth_smallest(v, k, work) == np.partition(v, k)[k]


@pytest.mark.parametrize("compiled", [True, False])
def test_search_from_the_unwindowed_spectrum_is_the_windowed_search(compiled):
    """The pipeline's one-FFT path: Hann bins derived inside the search give what window_from_rect's bins give."""
    x = _chirps(seed=2)
    rect = raw_spectra(x, "rect")
    up = window_from_rect(rect[0], "hann", 1, rect[0].shape[-1] - 1)
    lo = up
    args = (_windows(), PR.rx_array()[:, 0], LAM_C, PR.sample_rate_hz, PR.n_samples)
    kw = dict(centred=False, refine=rect, refine_window="rect", min_snr_db=15.0, compiled=compiled)
    a = measure_peaks(up, lo, *args, **kw)
    b = measure_peaks(rect[0], rect[1], *args, search_from_rect=True, **kw)
    assert a.detected.all() and np.array_equal(a.detected, b.detected)
    for name in ("f_up_hz", "f_lo_hz", "u_up", "u_lo", "phase_up", "phase_lo", "snr_up_db", "snr_lo_db"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name  # the same arithmetic: bit for bit
