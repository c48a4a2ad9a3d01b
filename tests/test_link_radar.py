"""Link budget: radar equation, receiver noise, FFT processing gain, detection and the loss-budget machinery,
checked against closed forms, the paper's Table 2 and independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from firmware_config.radar import get_profile
from tagdesign import link as L


def test_eq14_reproduces_table2_79m_not_85m():
    r = L.table2_max_range_m()
    assert r == pytest.approx(79.3, abs=0.05)
    # the paper's text says "about 85 m"; Table 2's values do not give that
    assert abs(r - L.PAPER_MAX_RANGE_STATED_M) > 5.0
    # independent evaluation in dB: 40 log10 R = Pt + Gt + Gr + 20log λ + 10log σ - 30log 4π - Pr
    lhs = 10 + 10 + 12 + 20 * math.log10(0.0125) + 10 * math.log10(0.01) - 30 * math.log10(4 * math.pi) + 135
    assert r == pytest.approx(10 ** (lhs / 40), rel=1e-9)


def test_radar_equation_inverses_are_consistent():
    pt, gt, gr, lam = 0.01, 10.0, 15.8, 0.0124
    d = np.array([1.0, 7.0, 50.0])
    pr = L.received_power_w(pt, gt, gr, lam, 0.02, d)
    assert np.allclose(L.rcs_from_received_power(pr, d, pt, gt, gr, lam), 0.02)
    assert np.allclose(L.max_range_m(pt, gt, gr, lam, 0.02, pr), d)
    # R^-4: doubling the distance costs 12.04 dB
    assert L.lin_to_db(pr[0] / L.received_power_w(pt, gt, gr, lam, 0.02, 2.0)) == pytest.approx(40 * math.log10(2))


def test_rcs_from_measurement_with_reference_target():
    pt, gt, gr, lam = 0.01, 10.0, 15.8, 0.0124
    unknown_gain = 3.7e5  # receiver chain gain the calibration must cancel
    p_ref = unknown_gain * L.received_power_w(pt, gt, gr, lam, 0.1, 3.0)
    p_tag = unknown_gain * L.received_power_w(pt, gt, gr, lam, 0.0123, 11.0)
    assert L.rcs_from_measurement(p_tag, 11.0, p_ref, 3.0, 0.1) == pytest.approx(0.0123, rel=1e-12)
    with pytest.raises(ValueError, match="ref_power"):
        L.rcs_from_measurement(1.0, 1.0, 0.0, 1.0, 1.0)


def test_flat_plate_rcs_through_gain_path():
    lam = 0.0125
    for a in (1e-4, 0.0025, 0.04):
        g = 4 * math.pi * a / lam**2
        assert L.rcs_from_gain(g, lam) == pytest.approx(4 * math.pi * a**2 / lam**2, rel=1e-12)
        # and through the modulated-RCS path with an empty (lossless) budget
        assert L.modulated_rcs_m2(g, lam, L.LossBudget()) == pytest.approx(4 * math.pi * a**2 / lam**2, rel=1e-12)


def test_noise_floor_textbook():
    # 1 MHz, NF 10 dB: -174 + 10 + 60 = -104 dBm (kT0 = -173.98 dBm/Hz)
    assert L.thermal_noise_dbm(1e6, 10.0) == pytest.approx(-174 + 10 + 60, abs=0.03)
    for b, nf in ((1.0, 0.0), (293.0, 12.0), (20e6, 3.5)):
        assert L.thermal_noise_dbm(b, nf) == pytest.approx(-174 + nf + 10 * math.log10(b), abs=0.03)


@pytest.mark.parametrize("window,enbw", [("rectangular", 1.0), ("hann", 1.5), ("hamming", 1.363), ("blackman", 1.727)])
def test_window_enbw_matches_harris(window, enbw):
    cg, b = L.window_figures(4096, window)
    assert b == pytest.approx(enbw, abs=2e-3)
    if window == "hann":
        assert cg == pytest.approx(0.5, abs=1e-6)


def test_processing_gain_measured_on_noise_and_tone():
    """The per-bin SNR of a simulated chirp matches the noise floor minus the processing gain."""
    rng = np.random.default_rng(5)
    n, fs = 1024, 1.0e6
    k = 100.5 - 0.5  # on a bin
    t = np.arange(n) / fs
    w = signal.get_window("hann", n, fftbins=True)
    for complex_sampling in (True, False):
        a = 1.0
        if complex_sampling:
            s = a * np.exp(2j * np.pi * k * fs / n * t)
            p_sig = a**2
        else:
            s = a * np.cos(2 * np.pi * k * fs / n * t)
            p_sig = a**2 / 2
        snr_in = 0.01  # -20 dB over the sampled band
        sig2 = p_sig / snr_in
        trials = 400
        if complex_sampling:
            noise = rng.normal(scale=math.sqrt(sig2 / 2), size=(trials, n)) + 1j * rng.normal(scale=math.sqrt(sig2 / 2), size=(trials, n))
        else:
            noise = rng.normal(scale=math.sqrt(sig2), size=(trials, n))
        sig_bin = abs(np.fft.fft(s * w)[int(k)]) ** 2
        noise_bin = np.mean(abs(np.fft.fft(noise * w, axis=1)[:, int(k)]) ** 2)
        measured_gain_db = L.lin_to_db(sig_bin / noise_bin / snr_in)
        assert measured_gain_db == pytest.approx(L.processing_gain_db(n, "hann", complex_sampling), abs=0.3)


def test_receiver_figures_for_paper_radar():
    rx = L.receiver_figures(get_profile("dragonfly-24ghz"), window="hann")
    # real sampling: IF noise bandwidth f_S/2; per-bin noise = kT0 F ENBW / T
    assert rx.if_bandwidth_hz == pytest.approx(0.6e6)
    assert rx.noise_per_bin_dbm == pytest.approx(-174 + 12 + 10 * math.log10(1.5 / (4096 / 1.2e6)), abs=0.03)
    assert rx.min_detectable_dbm == pytest.approx(rx.noise_per_bin_dbm + 3.01 + rx.required_snr_db, abs=0.01)


def test_required_snr_against_albersheim_and_pfa():
    pfa, pd = 1e-6, 0.9
    a = math.log(0.62 / pfa)
    b = math.log(pd / (1 - pd))
    albersheim_db = 10 * math.log10(a + 0.12 * a * b + 1.7 * b)
    assert L.required_snr_db(pfa, pd) == pytest.approx(albersheim_db, abs=0.3)
    # with no signal the detector fires at the false-alarm rate
    assert L.detection_probability(0.0, 1e-3) == pytest.approx(1e-3, rel=1e-6)
    # Monte Carlo of the square-law detector at the required SNR
    rng = np.random.default_rng(1)
    snr = L.db_to_lin(L.required_snr_db(1e-3, 0.8))
    z = math.sqrt(snr) + (rng.normal(size=20000) + 1j * rng.normal(size=20000)) / math.sqrt(2)
    assert np.mean(abs(z) ** 2 > L.threshold_factor(1e-3)) == pytest.approx(0.8, abs=0.015)
    with pytest.raises(ValueError):
        L.required_snr_db(0.5, 0.4)


def test_square_wave_fundamental_derived_and_simulated():
    assert L.square_wave_sideband_fraction(0.5) == pytest.approx((2 / math.pi) ** 2)
    # independent: FFT of a switched reflection between Γ_on = +1 and Γ_off = -1 (η_mod = 1)
    n = 1 << 12
    for duty in (0.5, 0.25):
        d = (np.arange(n) % 64 < duty * 64).astype(float)
        gamma = -1.0 + 2.0 * d
        c = np.fft.fft(gamma) / n
        sideband_power = abs(c[n // 64]) ** 2
        assert sideband_power == pytest.approx(L.square_wave_sideband_fraction(duty), rel=2e-3)


def test_budget_terms_multiply_to_total_and_replace():
    terms = (L.BudgetTerm.from_db("lens_loss", "lens", -0.4, "x"),
             L.BudgetTerm("patch_efficiency", "patch", 0.7, "y"),
             L.BudgetTerm("square_wave_fundamental", "sq", L.square_wave_sideband_fraction(), "derived"))
    b = L.LossBudget(terms)
    assert b.total == pytest.approx(np.prod([t.factor for t in terms]))
    assert b.total_db == pytest.approx(sum(t.db for t in terms))
    rows = b.rows()
    assert rows[-1][0] == "total" and rows[-1][3] == pytest.approx(sum(r[3] for r in rows[:-1]))
    m = b.replace("patch_efficiency", value_db=-3.0, source="bench.s1p")
    assert m.get("patch_efficiency").measured and m.get("patch_efficiency").source == "bench.s1p"
    assert m.total_db == pytest.approx(b.total_db - b.get("patch_efficiency").db - 3.0)
    assert m.keys() == b.keys()
    with pytest.raises(ValueError, match="source"):
        b.replace("lens_loss", factor=0.9, source="")
    with pytest.raises(ValueError):
        L.BudgetTerm("x", "x", 0.0, "s")
    assert b.without("lens_loss").total == pytest.approx(b.total / b.get("lens_loss").factor)


def test_coverage_angle_of_known_pattern():
    ang = np.radians(np.linspace(-70, 70, 1401))
    # cos^4 range pattern: half at cos = 0.5^0.25 -> +-32.765 deg
    v = np.cos(ang) ** 4
    expect = 2 * math.acos(0.5**0.25)
    assert L.coverage_angle_rad(ang, v) == pytest.approx(expect, abs=1e-4)
    # a side lobe above half does not count if a dip below half separates it
    v2 = np.where(abs(ang) < 0.1, 1.0, 0.2) + np.where(abs(ang - 0.5) < 0.05, 0.8, 0.0)
    assert L.coverage_angle_rad(ang, v2) == pytest.approx(0.2, abs=2e-3)


def test_physical_constants_are_scipys():
    """C0 and k are written out (exact SI values, no scipy.constants import per command): they equal scipy's."""
    from scipy import constants

    from firmware_config.radar_equation import C0, K_BOLTZMANN

    assert C0 == constants.c and K_BOLTZMANN == constants.k
