"""Bench verification on simulated captures with known truth (tagdesign.verify).

Every capture is simulated from first principles by localizer.simulate (a bench scenario: one
static tag at a chosen distance, azimuth, elevation, f_mod and modulated RCS); a few tens of chirps each.
"""

from __future__ import annotations

import csv
import math
import tomllib

import numpy as np
import pytest

from firmware_config.ltc6906 import output_frequency_hz, planned_setting
from firmware_config.ltc6906_diagnose import frequency_window_hz, ideal_settings, resistor_hypotheses
from localizer.bench_spectrum import AveragedSpectrum, noise_per_bin
from localizer.scenarios import make_scenario
from localizer.simulate import simulate_to_capture
from tagdesign import link
from tagdesign import verify as V
from tagdesign.design import default_design_path, load_design, parse_design
from tagdesign.models import build_models

N_CHIRPS = 30


@pytest.fixture(scope="module")
def design():
    return load_design()


@pytest.fixture(scope="module")
def planned(design):
    return planned_setting(design.tag.f_mod_hz, design.oscillator)


@pytest.fixture(scope="module")
def models(design):
    return build_models(design)


@pytest.fixture(scope="module")
def rcs_design(design, models):
    return float(link.predicted_rcs_m2(design, link=link.design_link(design, models)))


def _sim(path, f_mod_hz, rcs_m2, distance_m=3.0, az=10.0, el=5.0, seed=1, n=N_CHIRPS, radar=None):
    kw = {"radar": radar} if radar is not None else {}
    sc = make_scenario("bench", seed=seed, distance_m=distance_m, azimuth_deg=az, elevation_deg=el,
                       f_mod_hz=f_mod_hz, rcs_m2=rcs_m2, **kw)
    simulate_to_capture(sc, path, seed=seed, n_chirps=n)
    return path


@pytest.fixture(scope="module")
def good_capture(tmp_path_factory, planned, rcs_design):
    return _sim(tmp_path_factory.mktemp("v") / "good.h5", planned.achieved_hz, rcs_design)


def test_right_resistor_passes(design, good_capture, planned, models):
    v = V.verify_capture(design, good_capture, V.BenchGeometry(3.0, 10.0, 5.0), models=models)
    assert v.passed, [c.reason for c in v.checks if c.passed is False]
    keys = {c.key: c for c in v.checks}
    assert {"modulation_frequency", "range", "azimuth", "elevation", "detection", "snr", "rcs", "max_range"} <= set(keys)
    assert keys["modulation_frequency"].measured == pytest.approx(planned.achieved_hz / 1e3, abs=0.05)
    assert keys["range"].measured == pytest.approx(3.0, abs=0.02)
    assert keys["azimuth"].measured == pytest.approx(10.0, abs=0.3)
    assert keys["elevation"].measured == pytest.approx(5.0, abs=0.5)
    assert keys["detection"].measured == pytest.approx(100.0)
    assert keys["range"].spread < 0.02
    # measured (chirp-averaged sideband power over the noise per bin) and predicted (link budget)
    # SNR are the same quantity, firmware_config.radar_equation.SNR_CONVENTION: they agree
    assert keys["snr"].measured == pytest.approx(keys["snr"].expected, abs=0.5)
    # the implied range of a tag as strong as designed is the design's range
    mr = keys["max_range"]
    assert mr.passed is None and mr.measured == pytest.approx(mr.expected, rel=0.05)


def test_tolerance_from_design_file_is_used(design, good_capture):
    # 0.1 mm of range tolerance cannot be met with 30 noisy chirps: the same capture now fails that check only
    data = tomllib.loads(default_design_path().read_text(encoding="utf-8"))
    data.setdefault("verify", {})["range_tolerance_m"] = 1e-5
    d2 = parse_design(data)
    assert V.verify_settings(d2).range_tolerance_m == 1e-5
    v = V.verify_capture(d2, good_capture, V.BenchGeometry(3.0, 10.0, 5.0))
    failed = [c.key for c in v.checks if c.passed is False]
    assert failed == ["range"]


@pytest.mark.parametrize("r_ohm, n, changes", [(453e3, 1, ["R_SET"]), (402e3, 3, ["DIV"])])
def test_wrong_resistor_fails_and_names_it(tmp_path, design, planned, rcs_design, r_ohm, n, changes, models):
    f = output_frequency_hz(r_ohm, n)
    cap = _sim(tmp_path / "wrong.h5", f, rcs_design, seed=3)
    v = V.verify_capture(design, cap, V.BenchGeometry(3.0, 10.0, 5.0), models=models)
    c = v.check("modulation_frequency")
    assert c.passed is False and not v.passed
    assert c.measured == pytest.approx(f / 1e3, rel=1e-3)
    assert c.details["likely_r_set_ohm"] == pytest.approx(r_ohm)
    assert c.details["likely_divider_n"] == n
    assert c.details["hypotheses"][0]["changes"] == changes
    assert f"{r_ohm / 1e3:.0f} kΩ" in c.reason
    # the rest of the tag still works: it is found at the bench position
    assert v.check("range").passed and v.check("rcs").passed


def test_resistor_hypotheses_closed_form(planned):
    # every hypothesis's window holds the frequency and its nominal is exactly 1e11 / (N R)
    f = 1e11 / 365e3
    hyps = resistor_hypotheses(f, planned)
    assert hyps and hyps[0].r_set_ohm == 365e3 and hyps[0].divider_n == 1
    for h in hyps:
        assert h.window_hz[0] <= f <= h.window_hz[1]
        assert h.f_nominal_hz == pytest.approx(1e11 / (h.divider_n * h.r_set_ohm))
    # the exact R_SET per strapping: 1e11 / (N f), only inside 100 kΩ-1 MΩ
    assert ideal_settings(f) == [(1, pytest.approx(365e3)), (3, pytest.approx(365e3 / 3))]   # N = 10: 36.5 kΩ
    assert ideal_settings(30e3) == [(10, pytest.approx(1e11 / 3e5))]     # N = 1, 3: 3.33 MΩ, 1.11 MΩ
    # the acceptance window: the plan's worst case, or nominal ± a fraction
    assert frequency_window_hz(planned) == tuple(planned.window_hz)
    lo, hi = frequency_window_hz(planned, 0.02)
    assert (lo, hi) == (pytest.approx(0.98 * planned.achieved_hz), pytest.approx(1.02 * planned.achieved_hz))


def test_noise_per_bin_removes_the_median_bias():
    # M averaged exponential (chi-square 2) noise powers of mean 2.5: the median of their mean is
    # biased low by gamma.median(M)/M (0.918 for M = 4); the estimate is the mean itself
    rng = np.random.default_rng(11)
    m, nb, mean = 4, 16385, 2.5
    p = rng.exponential(mean, size=(m, nb)).mean(axis=0)
    spec = AveragedSpectrum(np.arange(nb) * 1e3, p, p, m, m, 1.0, 2 * (nb - 1), False)
    assert noise_per_bin(spec, 1, nb - 1) == pytest.approx(mean, rel=0.02)
    assert float(np.median(p[1:-1])) == pytest.approx(0.918 * mean, rel=0.02)   # the raw median: 8 % low


def test_weaker_tag_fails_rcs(tmp_path, design, planned, rcs_design, models):
    cap = _sim(tmp_path / "weak.h5", planned.achieved_hz, rcs_design / 2.0, seed=4)
    v = V.verify_capture(design, cap, V.BenchGeometry(3.0, 10.0, 5.0), models=models)
    c = v.check("rcs")
    assert c.passed is False
    assert c.measured - c.expected == pytest.approx(-3.01, abs=0.5)
    assert "weaker than designed" in c.reason
    assert v.check("modulation_frequency").passed and v.check("range").passed
    mr = v.check("max_range")
    assert mr.measured == pytest.approx(mr.expected * 0.5 ** 0.25, rel=0.05)   # R ∝ σ^¼


def test_reference_calibration_recovers_rcs(tmp_path, design, planned, models):
    # The real radar transmits 3 dB less than its profile says (7 dBm, not 10): the uncalibrated
    # estimate is ~3 dB low, the reference calibration is not fooled.
    weak_radar = design.radar.with_changes(tx_power_dbm=design.radar.tx_power_dbm - 3.0)
    true_rcs = 2.0e-4
    ref = _sim(tmp_path / "ref.h5", 300e3, 0.01, distance_m=2.0, az=0.0, el=0.0, seed=5, radar=weak_radar)
    dut = _sim(tmp_path / "dut.h5", planned.achieved_hz, true_rcs, distance_m=4.5, az=0.0, el=0.0, seed=6,
               radar=weak_radar)
    r = V.measure_reference(ref, -20.0, 2.0)
    assert r.pair.f_mod_hz == pytest.approx(300e3, abs=50.0)
    assert r.pair.range_m == pytest.approx(2.0, abs=0.05)
    v = V.verify_capture(design, dut, V.BenchGeometry(4.5, 0.0, 0.0), reference=r, models=models)
    cal = v.check("rcs").measured
    assert abs(cal - 10 * math.log10(true_rcs)) < 1.0
    v0 = V.verify_capture(design, dut, V.BenchGeometry(4.5, 0.0, 0.0), models=models)
    unc = v0.check("rcs").measured
    assert unc - 10 * math.log10(true_rcs) == pytest.approx(-3.0, abs=0.7)
    assert "calibrated by the reference" in v.check("rcs").details["calibration"]


def test_turntable_reproduces_pattern(tmp_path, design, planned, models):
    dl = link.design_link(design, models)
    d = tmp_path / "tt"
    d.mkdir()
    # within the coverage: at 60 deg the modelled RCS is 39 dB below the peak (the beams of the
    # full-wave-corrected model end near 45 deg), below what a 3 m bench capture detects
    angles = np.arange(-45.0, 45.1, 15.0)
    rows = []
    for i, a in enumerate(angles):
        # a tag rotated by +a sees the radar at -a in its frame
        rcs = float(dl.rcs_m2(math.radians(-a), 0.0))
        _sim(d / f"az_{i:02d}.h5", planned.achieved_hz, rcs, distance_m=3.0, az=0.0, el=0.0, seed=10 + i, n=16)
        rows.append(("azimuth", f"{a:g}", f"az_{i:02d}.h5"))
    with (d / "angles.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["plane", "angle_deg", "file"])
        w.writerows(rows)
    v = V.verify_turntable(design, d, 3.0, models=models)
    assert len(v.turntable) == angles.size
    pat = v.check("rcs_pattern_azimuth")
    assert pat.measured < 0.5          # rms dB difference from the simulated (model) pattern
    cov = v.check("coverage_azimuth")
    assert cov.passed and abs(cov.measured - cov.expected) < 3.0
    meas = np.array([10 * math.log10(p.rcs_m2) for p in v.turntable])
    model = np.array([10 * math.log10(float(dl.rcs_m2(math.radians(-a), 0.0))) for a in angles])
    assert np.max(np.abs(meas - model)) < 1.0


def test_turntable_roll_follows_cos_2psi(tmp_path, design, planned, models):
    """A roll scan about the line of sight (tag on boresight): the cross-polarized return goes as cos² 2ψ."""
    dl = link.design_link(design, models)
    d = tmp_path / "roll"
    d.mkdir()
    angles = np.array([0.0, 20.0, 30.0, 60.0])
    rows = []
    for i, a in enumerate(angles):
        rcs = float(dl.rcs_m2(0.0, 0.0)) * math.cos(2 * math.radians(a)) ** 2
        _sim(d / f"roll_{i:02d}.h5", planned.achieved_hz, rcs, distance_m=3.0, az=0.0, el=0.0, seed=40 + i, n=16)
        rows.append(("roll", f"{a:g}", f"roll_{i:02d}.h5"))
    with (d / "angles.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["plane", "angle_deg", "file"])
        w.writerows(rows)
    v = V.verify_turntable(design, d, 3.0, models=models)
    assert v.check("rcs_pattern_roll").measured < 0.5
    m = v.turntable_model["roll"]
    k = int(np.argmin(np.abs(m["angles_deg"] - 45.0)))
    assert m["rcs_lens_m2"][k] < 1e-12 * m["rcs_lens_m2"].max()  # the 45° null
    meas = np.array([p.rcs_m2 for p in sorted(v.turntable, key=lambda p: p.angle_deg)])
    assert 10 * math.log10(meas[0] / meas[2]) == pytest.approx(-10 * math.log10(math.cos(math.radians(60)) ** 2), abs=1.0)


def test_turntable_csv_errors(tmp_path, design):
    from tagdesign.errors import DesignError

    (tmp_path / "angles.csv").write_text("plane,angle_deg,file\nsideways,10,a.h5\n")
    with pytest.raises(DesignError, match="azimuth, elevation or roll"):
        V.read_turntable_csv(tmp_path)
    (tmp_path / "angles.csv").write_text("plane,angle_deg,file\nazimuth,10,missing.h5\n")
    with pytest.raises(DesignError, match="file not found"):
        V.read_turntable_csv(tmp_path)


def test_absent_tag_fails_cleanly(tmp_path, design, planned, models):
    cap = _sim(tmp_path / "far.h5", planned.achieved_hz, 1e-9, distance_m=3.0, seed=7, n=10)
    v = V.verify_capture(design, cap, V.BenchGeometry(3.0), models=models)
    c = v.check("modulation_frequency")
    assert c.passed is False and "no f_m ± f_b pair" in c.reason
    assert v.check("detection").measured == 0.0
