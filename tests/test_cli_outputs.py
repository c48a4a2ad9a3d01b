"""The one overwrite rule of every command that writes, and the bounded numeric options (in-process CLI).

Overwrite rule (docs/robustness.md): an existing output the command did not write stops it with exit 2,
one ``error:`` line naming the path and saying to pass ``--force``; ``--force`` replaces regular files
only; a failing command leaves nothing behind (no output, no scratch file) and an earlier file untouched.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from tagdesign.commands._outputs import Outputs, check_new_directory
from tagdesign.errors import DesignError


def _one_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def _no_scratch(d) -> None:
    left = [p.name for p in d.rglob("*") if ".partial" in p.name]
    assert not left, f"scratch left behind: {left}"


# --- bounded numbers: plan, sweep, verify, link, emulate, oscillator ---------------------------------------------------
HOSTILE = [
    # (command prefix, option, value, words the one error line must hold besides option and value)
    (("plan",), "--tags", "0", "integer >= 1"),
    (("plan",), "--tags", "2.5", "not an integer"),
    (("plan", "--tags", "2"), "--max-range-m", "nan", "> 0"),
    (("plan", "--tags", "2"), "--max-range-m", "-3", "> 0"),
    (("plan", "--tags", "2"), "--max-speed-mps", "inf", ">= 0"),
    (("plan", "--tags", "2"), "--max-accel-mps2", "-1", ">= 0"),
    (("plan", "--tags", "2"), "--clutter-range-m", "1e300", "<= 100000"),
    (("plan", "--tags", "2"), "--max-harmonic", "0", "integer >= 1"),
    (("plan", "--tags", "2"), "--f-min-khz", "-inf", "> 0"),
    (("plan", "--tags", "2"), "--f-max-khz", "nan", "> 0"),
    (("plan", "--tags", "2"), "--supply-v", "0", "> 0"),
    (("sweep",), "--drop-db", "nan", "< 100"),
    (("sweep",), "--drop-db", "100", "< 100"),
    (("sweep",), "--step-deg", "0", ">= 0.01"),
    (("sweep",), "--step-deg", "inf", "<= 5"),
    (("link",), "--distance-m", "0", "> 0"),
    (("link",), "--distance-m", "nan", "> 0"),
    (("link",), "--azimuth-deg", "90", "< 90"),
    (("link",), "--elevation-deg", "-inf", "> -90"),
    (("link",), "--roll-deg", "181", "<= 180"),
    (("verify", "D", "--capture", "C"), "--distance-m", "nan", "> 0"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--azimuth-deg", "95", "< 90"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--tag-elevation-deg", "nan", "> -90"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--reference-rcs-dbsm", "61", "<= 60"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--reference-distance-m", "-2", "> 0"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--port-chirps", "0", "integer >= 1"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--port-timeout-s", "inf", "> 0"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--min-detection-fraction", "1.5", "<= 1"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--s11-max-db", "3", "<= 0"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--rcs-tolerance-db", "nan", "> 0"),
    (("verify", "D", "--capture", "C", "--distance-m", "3"), "--f-mod-tolerance-pct", "0", "> 0"),    (("emulate", "--pty", "--scenario", "static"), "--corrupt", "2", "<= 1 (a fraction of frames)"),
    (("emulate", "--pty", "--scenario", "static"), "--drop", "nan", ">= 0"),
    (("emulate", "--pty", "--scenario", "static"), "--garbage", "-0.1", ">= 0"),
    (("emulate", "--pty", "--scenario", "static"), "--drop-max-bytes", "0", "integer >= 1 and <= 16777216"),
    (("emulate", "--pty", "--scenario", "static"), "--garbage-max-bytes", "1e3", "not an integer"),
    (("emulate", "--pty", "--scenario", "static"), "--seed", "-1", "integer >= 0"),
    (("emulate", "--pty", "--scenario", "static"), "--fault-seed", "1.5", "not an integer"),
    (("emulate", "--pty", "--scenario", "static"), "--duration", "0", "> 0"),
    (("emulate", "--pty", "--scenario", "static"), "--speed", "-1", ">= 0"),
    (("emulate", "--pty", "--scenario", "static"), "--disconnect-after", "-1", "integer >= 0"),
    (("emulate", "--pty", "--scenario", "static"), "--reader-timeout", "inf", "> 0"),
    (("emulate", "--pty", "--scenario", "static"), "--baudrate", "0", "integer >= 50"),
    (("emulate", "--dca1000", "--capture", "C"), "--loss", "1", "< 1"),
    (("emulate", "--dca1000", "--capture", "C"), "--reorder", "nan", ">= 0"),
    (("emulate", "--dca1000", "--capture", "C"), "--packet-bytes", "1", "integer >= 2"),
    (("emulate", "--dca1000", "--capture", "C"), "--rate-mbps", "0", "> 0"),
    (("oscillator", "250k"), "--supply-v", "6", "<= 5.5"),
    (("oscillator", "250k"), "--supply-v", "0", "> 0"),
    (("oscillator", "250k"), "--resistor-tolerance-pct", "0", "> 0"),
    (("oscillator", "250k"), "--resistor-tolerance-pct", "21", "<= 20"),
    (("oscillator", "250k"), "--temp-min-c", "-300", ">= -273.15"),
    (("oscillator", "250k"), "--temp-max-c", "nan", "<= 300"),
    (("oscillator", "250k"), "--cell-capacity-mah", "0", "> 0"),
    (("oscillator", "250k"), "--load-pf", "-1", ">= 0"),
    (("track", "C", "--out", "t.csv", "--method", "millimetro"), "--frame-chirps", "0", "integer >= 1"),
    (("track", "C", "--out", "t.csv", "--method", "millimetro"), "--millimetro-v-max-mps", "nan", "> 0"),
    (("track", "--dca1000"), "--dca1000-idle-s", "-1", "> 0"),
]


@pytest.mark.parametrize("prefix, option, value, words", HOSTILE,
                         ids=[f"{p[0]}{o}={v}" for p, o, v, _ in HOSTILE])
def test_hostile_number_is_one_error_naming_option_value_and_range(cli, tmp_path, prefix, option, value, words):
    args = [{"D": "design.toml", "C": "cap.h5"}.get(a, a) for a in prefix]
    rc, so, se = cli(*args, f"{option}={value}", cwd=tmp_path)
    assert rc == 2, so + se
    line = _one_error(se)
    assert option in line and value in line and "allowed" in line and words in line, line
    assert not any(tmp_path.iterdir()), "a refused command wrote something"


# --- the overwrite rule, command by command ------------------------------------------------------
@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    from localizer.scenarios import make_scenario
    from localizer.simulate import simulate_to_capture

    d = tmp_path_factory.mktemp("outcap")
    return simulate_to_capture(make_scenario("bench", seed=1, duration_s=0.01), d / "bench.h5", seed=1)


def test_track_out_refuses_an_existing_csv_and_its_stats_unless_force(cli, tmp_path, capture):
    out = tmp_path / "t.csv"
    out.write_text("mine\n")
    rc, _, se = cli("track", capture, "--out", out)
    line = _one_error(se)
    assert rc == 2 and str(out) in line and "--force" in line and out.read_text() == "mine\n"
    out.unlink()
    (tmp_path / "t.stats.json").write_text("my stats")       # the capture has truth: stats and plot are outputs too
    rc, _, se = cli("track", capture, "--out", out)
    assert rc == 2 and "t.stats.json" in _one_error(se) and not out.exists()
    assert (tmp_path / "t.stats.json").read_text() == "my stats"
    _no_scratch(tmp_path)
    rc, so, se = cli("track", capture, "--out", out, "--force")
    assert rc == 0, se
    assert out.read_text().startswith("t_s,") and json.loads((tmp_path / "t.stats.json").read_text())["n_fixes"] > 0
    _no_scratch(tmp_path)


def test_track_force_on_a_capture_without_truth_leaves_no_stale_stats(cli, tmp_path):
    """Every track --out writes its CSV, .stats.json and .png: an earlier run's statistics against a ground truth
    never sit beside the CSV of a capture that has none (refused without --force, replaced with it)."""
    from fault_inputs import small_capture

    bare = small_capture(tmp_path / "bare.h5", truth=False)
    out = tmp_path / "t.csv"
    out.write_text("t_s,tag\n")                            # an earlier run on a capture with truth (as written)
    (tmp_path / "t.stats.json").write_text(json.dumps({"ground_truth": True, "n_fixes": 1}))
    png = b"\x89PNG\r\n\x1a\nearlier"
    (tmp_path / "t.png").write_bytes(png)
    rc, _, se = cli("track", bare, "--out", out, "--tags", "A=250k")
    assert rc == 2 and str(out) in _one_error(se)       # the CSV first; the stats and plot are refused alike
    out.unlink()
    rc, _, se = cli("track", bare, "--out", out, "--tags", "A=250k")
    assert rc == 2 and "t.stats.json" in _one_error(se)
    rc, so, se = cli("track", bare, "--out", out, "--tags", "A=250k", "--force")
    assert rc == 0, se
    st = json.loads((tmp_path / "t.stats.json").read_text())
    n_rows = len(out.read_text().splitlines()) - 1
    assert st["ground_truth"] is False and st["error_statistics"] is None and st["n_fixes"] == n_rows
    assert sum(st["fixes_per_tag"].values()) == n_rows and "no ground truth" in so
    assert (tmp_path / "t.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / "t.png").read_bytes() != png
    _no_scratch(tmp_path)


def test_force_replaces_regular_files_only(cli, tmp_path, capture):
    d = tmp_path / "t.csv"
    d.mkdir()
    rc, _, se = cli("track", capture, "--out", d, "--force")
    assert rc == 2 and "not a regular file" in _one_error(se) and d.is_dir()


def test_simulate_plot_png_is_an_output_too(cli, tmp_path):
    png = tmp_path / "c.png"
    png.write_bytes(b"my picture")
    args = ("simulate", "--scenario", "bench", "--out", tmp_path / "c.h5", "--duration-s", "0.01", "--quiet", "--plot")
    rc, _, se = cli(*args)
    assert rc == 2 and str(png) in _one_error(se) and png.read_bytes() == b"my picture"
    assert not (tmp_path / "c.h5").exists()
    rc, _, se = cli(*args, "--force")
    assert rc == 0, se
    assert png.read_bytes()[:4] == b"\x89PNG"
    _no_scratch(tmp_path)


def test_import_refuses_existing_unless_force_and_a_failed_import_leaves_nothing(cli, tmp_path):
    from firmware_config.radar import get_profile

    p = get_profile("tinyrad-24ghz")
    a = tmp_path / "a.npy"
    np.save(a, np.zeros((2, p.n_rx, p.n_samples), dtype=np.int16))
    out = tmp_path / "a.h5"
    out.write_bytes(b"mine")
    rc, _, se = cli("import", "--numpy", a, "--radar", "tinyrad-24ghz", "--out", out)
    assert rc == 2 and "--force" in _one_error(se) and out.read_bytes() == b"mine"
    rc, so, se = cli("import", "--numpy", a, "--radar", "tinyrad-24ghz", "--out", out, "--force")
    assert rc == 0, se
    assert out.read_bytes()[:4] == b"\x89HDF" and f"wrote {out}" in so
    bad = tmp_path / "bad.npy"
    np.save(bad, np.zeros((2, p.n_rx + 1, p.n_samples)))
    rc, _, se = cli("import", "--numpy", bad, "--radar", "tinyrad-24ghz", "--out", tmp_path / "b.h5")
    assert rc == 2 and not (tmp_path / "b.h5").exists()
    _no_scratch(tmp_path)


def test_init_refuses_and_says_force(cli, tmp_path):
    f = tmp_path / "t.toml"
    f.write_text("# mine\n")
    rc, _, se = cli("init", f)
    assert rc == 2 and "--force" in _one_error(se) and f.read_text() == "# mine\n"
    rc, _, se = cli("init", f, "--force")
    assert rc == 0 and "[lens]" in f.read_text()
    _no_scratch(tmp_path)


def test_plan_out_dir_keeps_other_files_and_refuses_its_own_names(cli, tmp_path):
    d = tmp_path / "plan"
    d.mkdir()
    (d / "notes.txt").write_text("mine")
    (d / "frequency-plan.json").write_text("my plan")
    rc, _, se = cli("plan", "--tags", "2", "--out", d)
    assert rc == 2 and "frequency-plan.json" in _one_error(se) and "--force" in se
    assert sorted(x.name for x in d.iterdir()) == ["frequency-plan.json", "notes.txt"]
    rc, _, se = cli("plan", "--tags", "2", "--out", d, "--force")
    assert rc == 0, se
    assert len(json.loads((d / "frequency-plan.json").read_text())["tags"]) == 2
    assert (d / "notes.txt").read_text() == "mine" and (d / "frequency-plan-spectrum.png").exists()
    _no_scratch(tmp_path)


def test_plan_that_fails_creates_no_directory(cli, tmp_path):
    rc, _, se = cli("plan", "--tags", "500", "--out", tmp_path / "p")
    assert rc == 2 and "only" in se
    assert not any(tmp_path.iterdir())


def test_verify_out_refuses_an_earlier_report_before_any_work(cli, tmp_path, capture):
    from tagdesign.design import default_design_path

    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "report.md").write_text("my report")
    rc, _, se = cli("verify", default_design_path(), "--capture", capture, "--distance-m", "3", "--out", rep)
    line = _one_error(se)
    assert rc == 2 and "report.md" in line and "--force" in line and (rep / "report.md").read_text() == "my report"


def test_sweep_out_refuses_an_earlier_csv(cli, tmp_path):
    d = tmp_path / "sw"
    d.mkdir()
    (d / "sweep.csv").write_text("mine")
    rc, _, se = cli("sweep", "--out", d, "--pitch-mm", "7.35", "--pixel-counts", "1", "--focal-mm", "20",
                    "--aperture-mm", "16")
    assert rc == 2 and "sweep.csv" in _one_error(se) and (d / "sweep.csv").read_text() == "mine"


def test_fullwave_reuses_only_its_own_directory(tmp_path):
    import argparse

    from tagdesign.commands import fullwave as F

    def check(out):
        F._check(argparse.Namespace(out=out))

    check(tmp_path / "new")                              # new
    (tmp_path / "empty").mkdir()
    check(tmp_path / "empty")                            # empty
    own = tmp_path / "own"
    own.mkdir()
    F._mark(own)
    (own / "runs").mkdir()
    check(own)                                           # marked by an earlier (maybe interrupted) run
    fake = tmp_path / "fake"
    fake.mkdir()
    (fake / "fullwave.json").write_text('{"thesis": 1}')   # a file of that name is not enough
    with pytest.raises(DesignError, match="not a fullwave output"):
        check(fake)
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "fullwave.json").write_text(json.dumps({"meep_version": "1.25", "rows": []}))
    check(legacy)                                        # written before the marker existed


# --- Outputs itself -------------------------------------------------------------------------------
def test_outputs_commit_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    with pytest.raises(RuntimeError):
        with Outputs() as outs:
            outs.file(a, "--a").write_text("A")
            outs.file(b, "--b").write_text("B")
            raise RuntimeError("the command failed")
    assert not any(tmp_path.iterdir())
    with Outputs() as outs:
        ta = outs.file(a, "--a")
        ta.write_text("A")
        assert ta.name == "a.txt" and ta != a               # the scratch keeps the real name
        d = outs.directory(tmp_path / "d", "--d")
        (d / "sub").mkdir()
        (d / "sub" / "x.csv").write_text("x")
        assert outs.final(d / "sub" / "x.csv") == tmp_path / "d" / "sub" / "x.csv"
    assert a.read_text() == "A" and (tmp_path / "d" / "sub" / "x.csv").read_text() == "x"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt", "d"]


def test_outputs_refuse_at_commit_what_appeared_meanwhile(tmp_path):
    d = tmp_path / "d"
    with pytest.raises(DesignError, match="--force"):
        with Outputs() as outs:
            s = outs.directory(d, "--out")
            (s / "plot.png").write_bytes(b"new")
            (s / "table.csv").write_bytes(b"new")
            d.mkdir()
            (d / "plot.png").write_bytes(b"user's")     # a name only known once the command ran
    assert (d / "plot.png").read_bytes() == b"user's" and not (d / "table.csv").exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == ["d"]


def test_check_new_directory_never_creates(tmp_path):
    check_new_directory(tmp_path / "x", "--out", False, ("a.csv",))
    assert not (tmp_path / "x").exists()
    with pytest.raises(DesignError, match="does not exist"):
        check_new_directory(tmp_path / "no" / "x", "--out", False)
