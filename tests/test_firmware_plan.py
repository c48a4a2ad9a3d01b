"""Frequency plans: achievability, and no overlaps - checked here independently of the planner's code.

The independent check rebuilds every band from first principles (beat 2RS/c, Doppler 2 v f0/c,
Hann main lobe 2/T, the plan's own oscillator window after checking it is at least the datasheet's)
and folds harmonic images by the aliasing rule "apparent frequency = distance to the nearest
multiple of f_S", evaluated on a dense grid of points - not the planner's interval-splitting fold.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from eseries import E96, E192, find_nearest

from firmware_config.errors import FirmwareConfigError
from firmware_config.plan import (FrequencyPlan, PlanRequirements, PlanWarning, capacity_report, fold_interval,
                                  load_plan, main_lobe_bins, plan_for_frequencies, plan_tags)
from firmware_config.radar import C0, get_profile

SERIES_KEY = {"E96": E96, "E192": E192}


def independent_violations(doc: dict, max_range_m: float, max_speed_mps: float, max_harmonic: int,
                           resistor_tol: float, step_hz: float = 10.0) -> list[str]:
    """Every overlap of a plan JSON document, computed without the planner's functions."""
    prof = doc["radar_profile"]
    fs, n, b, f0 = prof["sample_rate_hz"], prof["n_samples"], prof["bandwidth_hz"], prof["f0_hz"]
    t_chirp = n / fs
    slope = b / t_chirp
    s = 2 * max_range_m * slope / C0 + 2 * max_speed_mps * f0 / C0 + 2.0 / t_chirp  # Hann: null at 2 bins
    clutter_hi = 2 * max_range_m * slope / C0 + 2 * max_speed_mps * f0 / C0 + 2.0 / t_chirp
    out = []
    bands = []
    for t in doc["tags"]:
        lo, hi = t["window_hz"]
        f = t["f_mod_hz"]
        # the window must at least hold the resistor tolerance and the datasheet's 0.65 %
        if not (lo <= f / (1 + resistor_tol) * (1 - 0.0065) and hi >= f / (1 - resistor_tol) * (1 + 0.0065)):
            out.append(f"{t['id']}: window {lo}-{hi} narrower than the datasheet allows")
        bands.append((lo - s, hi + s, t["id"]))
    for lo, hi, tid in bands:
        if lo <= clutter_hi:
            out.append(f"{tid}: fundamental in clutter")
        if hi >= fs / 2:
            out.append(f"{tid}: fundamental beyond Nyquist")
    srt = sorted(bands)
    for (a0, a1, ai), (b0, b1, bi) in zip(srt, srt[1:]):
        if b0 < a1:
            out.append(f"{ai}/{bi}: fundamental bands overlap")
    for t in doc["tags"]:
        lo, hi = t["window_hz"]
        for k in range(3, max_harmonic + 1, 2):
            pts = np.arange(k * lo - s, k * hi + s + step_hz, step_hz)
            pts = np.append(pts, [k * lo - s, k * hi + s])
            apparent = np.abs(pts - fs * np.round(pts / fs))  # real sampling aliasing rule
            for blo, bhi, bid in bands:
                inside = (apparent > blo) & (apparent < bhi)
                if inside.any():
                    out.append(f"{t['id']} harmonic {k} lands in {bid}'s band at {apparent[inside][0]:.0f} Hz")
            if (apparent < clutter_hi).any():
                out.append(f"{t['id']} harmonic {k} lands in the clutter band")
    return out


def achievable(doc: dict) -> None:
    for t in doc["tags"]:
        key = SERIES_KEY[t["r_set_series"]]
        r, n = t["r_set_ohm"], t["divider_n"]
        assert find_nearest(key, r) == pytest.approx(r), f"{r} is not an {t['r_set_series']} value"
        assert 100e3 <= r <= 1e6 and n in (1, 3, 10)
        assert {1: "GND", 3: "OPEN", 10: "V+"}[n] == t["div_pin"]
        assert t["f_mod_hz"] == pytest.approx(1e6 / n * 100e3 / r, rel=1e-12)


def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


@pytest.mark.parametrize("kw", [
    dict(),
    dict(max_range_m=10.0, max_speed_mps=2.0, max_harmonic=9),
    dict(max_range_m=5.0, max_speed_mps=1.0, max_harmonic=5, series="E192"),
])
def test_planned_fleet_is_achievable_and_overlap_free(kw):
    series = kw.pop("series", "E96")
    req = PlanRequirements(**kw)
    prof = get_profile("dragonfly-24ghz")
    cap = quiet(plan_tags, prof, 1, req, series=series).capacity
    plan = quiet(plan_tags, prof, cap, req, series=series)
    assert len(plan.tags) == cap >= 1
    doc = json.loads(plan.to_json())
    assert doc["format"] == "tagdesign-frequency-plan" and doc["version"] == 1 and doc["radar"] == prof.name
    achievable(doc)
    tol = {"E96": 0.01, "E192": 0.005}[series]
    assert independent_violations(doc, req.max_range_m, req.max_speed_mps, req.max_harmonic, tol) == []
    assert plan.conflicts() == []


def test_independent_check_catches_a_bad_plan():
    # the checker itself must be able to fail: two tags 1 kHz apart, and one whose 3rd harmonic folds onto 300 kHz
    prof = get_profile("dragonfly-24ghz")
    with pytest.warns(PlanWarning):
        plan = quiet_warn(plan_for_frequencies, prof, {"a": 250e3, "b": 251e3, "c": 300e3})
    doc = json.loads(plan.to_json())
    v = independent_violations(doc, 50.0, 10.0, 3, 0.01)
    assert any("a/b" in x or "b/c" in x for x in v)
    assert any("c harmonic 3 lands in c's band" in x for x in v)
    assert plan.conflicts()


def quiet_warn(fn, *a, **k):
    """Silence the 1.8 V supply warning only."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*2.25 V datasheet minimum.*")
        return fn(*a, **k)


def test_plan_json_roundtrip_and_load(tmp_path):
    plan = quiet(plan_tags, "dragonfly-24ghz", 3)
    p = plan.save(tmp_path / "plan.json")
    back = load_plan(p)
    assert isinstance(back, FrequencyPlan)
    assert [t.id for t in back.tags] == ["tag-01", "tag-02", "tag-03"]
    for a, b in zip(plan.tags, back.tags):
        assert a.f_mod_hz == b.f_mod_hz and tuple(a.window_hz) == tuple(b.window_hz) and a.r_set_ohm == b.r_set_ohm
    assert back.profile == plan.profile
    assert back.tag_for_frequency(back.tags[1].f_mod_hz + 10e3).id == "tag-02"
    assert back.tag_for_frequency(1e3) is None
    assert back.conflicts() == []


def test_load_plan_errors(tmp_path):
    with pytest.raises(FirmwareConfigError, match="cannot read"):
        load_plan(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something-else"}')
    with pytest.raises(FirmwareConfigError, match="tagdesign-frequency-plan"):
        load_plan(bad)
    bad.write_text("{not json")
    with pytest.raises(FirmwareConfigError, match="not valid JSON"):
        load_plan(bad)


def test_plan_for_frequencies_keeps_given_frequencies():
    plan = quiet(plan_for_frequencies, "dragonfly-24ghz", {"left": 150e3, "right": 450e3})
    assert [t.id for t in plan.tags] == ["left", "right"]
    assert plan.tags[0].f_mod_hz == 150e3
    for t in plan.tags:
        assert t.window_hz[0] <= t.f_mod_hz <= t.window_hz[1]
        assert t.band_hz[0] < t.window_hz[0] and t.band_hz[1] > t.window_hz[1]
    with pytest.raises(FirmwareConfigError, match="1 MHz"):
        plan_for_frequencies("dragonfly-24ghz", {"x": 5e6})


def test_too_many_tags_is_a_clear_error():
    with pytest.raises(FirmwareConfigError, match="only .* fit"):
        quiet(plan_tags, "dragonfly-24ghz", 500)


def test_fold_and_main_lobe_closed_forms():
    assert main_lobe_bins("boxcar") == 1.0 and main_lobe_bins("hann") == 2.0 and main_lobe_bins("blackman") == 3.0
    fs = 1.2e6
    assert fold_interval(700e3, 710e3, fs) == [pytest.approx((490e3, 500e3))]
    assert fold_interval(590e3, 610e3, fs) == [pytest.approx((590e3, 600e3)), pytest.approx((590e3, 600e3))]
    assert fold_interval(1.25e6, 1.26e6, fs) == [pytest.approx((50e3, 60e3))]
    assert fold_interval(700e3, 710e3, fs, complex_sampling=True) == [pytest.approx((-500e3, -490e3))]


def test_capacity_report_compares_with_the_paper():
    rep = quiet(capacity_report, "dragonfly-24ghz")
    assert rep.capacity >= 1 and rep.capacity_no_harmonics >= rep.capacity
    assert rep.paper_tags == 1500
    res = 1.2e6 / 4096
    assert rep.paper_spacing_hz == pytest.approx(500e3 / 1500)
    assert rep.paper_spacing_bins == pytest.approx(500e3 / 1500 / res)
    assert rep.one_bin_slots_in_paper_band == int(500e3 // res)
    assert "1500" in rep.assumption and "bin" in rep.assumption
    # a tag at 50 m occupies far more than one bin: the fundamental band alone is > 100 bins
    assert rep.fundamental_band_width_hz > 100 * res


def test_minimal_plan_dicts_from_other_tools_load():
    doc = {"format": "tagdesign-frequency-plan", "version": 1, "tags": [{"id": 0, "f_mod_hz": 250000.0}]}
    plan = FrequencyPlan.from_dict(doc)
    assert plan.tags[0].id == "0" and plan.tags[0].window_hz == (250e3, 250e3)
    with pytest.raises(FirmwareConfigError, match="f_mod_hz"):
        FrequencyPlan.from_dict({"format": "tagdesign-frequency-plan", "version": 1, "tags": [{"id": "a"}]})
    with pytest.raises(FirmwareConfigError, match="version"):
        FrequencyPlan.from_dict({"format": "tagdesign-frequency-plan", "version": 2, "tags": []})


@pytest.mark.parametrize("seed", [0, 1])
def test_sampled_if_of_the_fleet_keeps_every_band_clean(seed):
    """Physics check: synthesize the real IF of square-wave tags (all harmonics, aliased by sampling)
    at the worst range and speed, oscillators anywhere in their windows; within each tag's band the
    other tags' strongest component stays >= 12 dB below the tag's own peak (the plan keeps the
    3rd harmonic out; 5th and higher are at most 1/5 = -14 dB)."""
    from scipy import fft, signal

    prof = get_profile("dragonfly-24ghz")
    req = PlanRequirements()
    plan = quiet(plan_tags, prof, quiet(plan_tags, prof, 1, req).capacity, req)
    rng = np.random.default_rng(seed)
    n, fs = prof.n_samples, prof.sample_rate_hz
    t = np.arange(n) / fs
    slope = prof.bandwidth_hz * fs / n
    win = signal.get_window("hann", n)
    freqs = fft.rfftfreq(n, 1 / fs)
    spectra = []
    for tag in plan.tags:
        f_osc = rng.uniform(*tag.window_hz)
        v = rng.choice([-1.0, 1.0]) * req.max_speed_mps
        f_beat = 2 * req.max_range_m * slope / C0 + 2 * v * prof.f0_hz / C0
        x = np.sign(np.sin(2 * np.pi * f_osc * t + rng.uniform(0, 2 * np.pi))) * np.cos(
            2 * np.pi * f_beat * t + rng.uniform(0, 2 * np.pi))
        spectra.append(fft.rfft(x * win))
    spectra = np.array(spectra)
    for j, tag in enumerate(plan.tags):
        band = (freqs >= tag.band_hz[0]) & (freqs <= tag.band_hz[1])
        own = np.abs(spectra[j, band]).max()
        others = np.abs(spectra[np.arange(len(plan.tags)) != j].sum(axis=0)[band]).max()
        assert others < 0.25 * own, f"{tag.id}: intrusion {20 * np.log10(others / own):.1f} dB"
