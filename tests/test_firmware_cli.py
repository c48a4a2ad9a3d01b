"""`tagdesign oscillator`, `tagdesign plan` and the oscillator build step, through the command line."""

from __future__ import annotations

import csv
import json

import pytest

from firmware_config.plan import load_plan
from test_firmware_plan import achievable, independent_violations


@pytest.mark.parametrize("freq", ["250k", "250kHz", "250000"])
def test_oscillator_250k_forms(cli, freq):
    rc, out, err = cli("oscillator", freq)
    assert rc == 0, err
    assert "402 kΩ" in out and "(DIV pin to GND)" in out and "248.756 kHz" in out
    assert "2.25 V" in err  # the paper's 1.8 V supply is flagged, not silent


def test_oscillator_json(cli):
    rc, out, err = cli("oscillator", "250k", "--json", "--supply-v", "3.3", "--cell", "CR2450")
    assert rc == 0, err
    d = json.loads(out)
    assert d["setting"]["divider_n"] == 1 and d["setting"]["r_set_ohm"] == 402e3 and d["setting"]["notes"] == []
    assert d["power"]["cell"] == "CR2450"


@pytest.mark.parametrize("args,word", [(["5MHz"], "cannot"), (["2k"], "below"), (["banana"], "not understood"),
                                       (["250k", "--series", "E7"], "invalid choice"),
                                       (["250k", "--supply-v", "7"], "5.5 V")])
def test_oscillator_bad_input_exits_2(cli, args, word):
    rc, out, err = cli("oscillator", *args)
    assert rc == 2
    assert "error:" in err and word in err and "Traceback" not in err


def test_plan_writes_a_valid_overlap_free_plan(cli, tmp_path):
    out_dir = tmp_path / "plan"
    rc, out, err = cli("plan", "--tags", "3", "--max-range-m", "20", "--max-speed-mps", "5", "--out", out_dir)
    assert rc == 0, err
    assert "capacity" in out and "1500" in out and "eq. 9" in out
    doc = json.loads((out_dir / "frequency-plan.json").read_text())
    assert doc["format"] == "tagdesign-frequency-plan" and len(doc["tags"]) == 3
    achievable(doc)
    assert independent_violations(doc, 20.0, 5.0, doc["requirements"]["max_harmonic"], 0.01) == []
    rows = list(csv.DictReader((out_dir / "frequency-plan-bom.csv").open(encoding="utf-8")))
    assert [r["tag_id"] for r in rows] == ["tag-01", "tag-02", "tag-03"]
    for r, t in zip(rows, doc["tags"]):
        assert float(r["r_set_ohm"]) == t["r_set_ohm"] and r["div_pin"] == t["div_pin"]
    assert (out_dir / "frequency-plan-spectrum.png").stat().st_size > 10_000
    assert len(load_plan(out_dir / "frequency-plan.json").tags) == 3


@pytest.mark.parametrize("args,word", [(["--tags", "500"], "only"), (["--tags", "0"], "integer >= 1"),
                                       (["--tags", "2", "--radar", "nope"], "allowed"),
                                       (["--tags", "2", "--max-range-m", "-3"], "--max-range-m"),
                                       (["--tags", "2", "--window", "nowin"], "window"),
                                       (["--tags", "x"], "not an integer")])
def test_plan_bad_input_exits_2(cli, args, word):
    rc, out, err = cli("plan", *args)
    assert rc == 2
    assert "error:" in err and word in err and "Traceback" not in err


def test_plan_warns_on_violated_acceleration(cli):
    rc, out, err = cli("plan", "--tags", "1", "--max-accel-mps2", "30")
    assert rc == 0, err
    assert "warning:" in err and "eq. 11" in err


def test_build_writes_oscillator_settings(cli, tmp_path):
    out_dir = tmp_path / "b"
    rc, out, err = cli("build", "--out", out_dir, "--only", "design", "oscillator", "--quiet")
    assert rc == 0, err
    summary = json.loads((out_dir / "summary.json").read_text())
    s = summary["oscillator"]
    assert s["divider_n"] == 1 and s["r_set_ohm"] == 402e3 and s["div_pin"] == "GND"
    # the radar's own figures appear once, in the design section (eq. 9 and 11 at f0)
    radar = summary["design"]["radar"]
    assert radar["velocity_ambiguity_mps"] == pytest.approx(0.2287, abs=0.0002)
    assert radar["max_acceleration_mps2"] == pytest.approx(16.75, abs=0.01)
    assert radar["radar_unambiguous_range_m"] == pytest.approx(1227.9, abs=0.1)
    assert not {"velocity_ambiguity_mps", "max_range_m", "range_resolution_m"} & set(s)
    assert s["supply_in_datasheet_range"] is False and s["plan_conflicts"] == []
    assert s["f_mod_achieved_khz"] == pytest.approx(100e3 / 402e3 * 1e3)
    plan = load_plan(out_dir / "oscillator" / "frequency-plan.json")
    assert plan.tags[0].id == "tag-01" and plan.tags[0].f_mod_hz == 250e3
    report = (out_dir / "report.md").read_text()
    assert "Oscillator and frequency plan" in report and "spectrum-occupancy.png" in report


def test_design_oscillator_keys_reach_the_build(tmp_path):
    import tomllib
    import warnings

    from firmware_config.ltc6906 import implied_load_capacitance_f
    from tagdesign.build import run_build
    from tagdesign.design import default_design_text, parse_design

    c_pf = implied_load_capacitance_f() * 1e12
    text = default_design_text().replace("# load_capacitance_pf = 0.0", f"load_capacitance_pf = {c_pf!r}")
    text = text.replace("supply_v = 1.8 ", "supply_v = 1.8 ").replace("# cell = \"CR2032\"", "cell = \"CR2450\"")
    d = parse_design(tomllib.loads(text))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        summ = run_build(d, tmp_path / "b", only=["oscillator"])["oscillator"]
    # 250 kHz target -> 248.76 kHz with 402 kΩ; the implied load was computed at exactly 250 kHz
    assert summ["tag_power_uw"] == pytest.approx(68.0, rel=0.01)
    assert summ["cell"] == "CR2450" and summ["cell_capacity_mah"] == 620
