"""``tagdesign track`` end to end: CSV, error statistics, trajectory PNG, bad input."""

from __future__ import annotations

import json

import pytest

from localizer.pipeline import read_track_csv
from tagdesign.commands.track import parse_tag_args


@pytest.fixture(scope="module")
def two_tag_capture(tmp_path_factory):
    from localizer.scenarios import make_scenario
    from localizer.simulate import simulate_to_capture

    d = tmp_path_factory.mktemp("cap")
    sc = make_scenario("static", seed=4, duration_s=0.1, positions_m=((1.0, 6.0, 0.3), (-1.5, 4.0, -0.2)),
                       f_mod_hz=(250e3, 325e3))
    return simulate_to_capture(sc, d / "two.h5", seed=4)


def test_track_end_to_end(cli, two_tag_capture, tmp_path):
    out = tmp_path / "track.csv"
    rc, so, se = cli("track", two_tag_capture, "--out", out)
    assert rc == 0, se
    cols = read_track_csv(out)
    assert set(cols["tag"]) == {"0", "1"}
    for c in ("t_s", "tag", "range_m", "azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m", "snr_db"):
        assert c in cols
    sel = cols["tag"] == "0"
    assert abs(cols["x_m"][sel].mean() - 1.0) < 0.02 and abs(cols["y_m"][sel].mean() - 6.0) < 0.02
    assert "error statistics" in so and "3D" in so
    st = json.loads(out.with_suffix(".stats.json").read_text())
    assert st["3d_m"]["median"] < 0.02 and set(st["tags"]) == {"0", "1"}
    assert st["range_m"]["p90"] >= st["range_m"]["median"]
    png = out.with_suffix(".png")
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_track_with_explicit_tags(cli, two_tag_capture, tmp_path):
    out = tmp_path / "one.csv"
    rc, so, se = cli("track", two_tag_capture, "--out", out, "--tags", "1=325kHz")
    assert rc == 0, se
    cols = read_track_csv(out)
    assert set(cols["tag"]) == {"1"}


def test_track_bad_input(cli, tmp_path):
    rc, so, se = cli("track", tmp_path / "missing.h5", "--out", tmp_path / "x.csv")
    assert rc == 2 and "error:" in se and "Traceback" not in se
    rc, so, se = cli("track", tmp_path / "missing.h5", "--out", tmp_path / "x.csv", "--tags", "nofreq")
    assert rc == 2 and "ID=FREQ" in se
    bad = tmp_path / "plan.json"
    bad.write_text("{not json")
    rc, so, se = cli("track", tmp_path / "missing.h5", "--out", tmp_path / "x.csv", "--plan", bad)
    assert rc == 2 and "plan" in se


def test_parse_tag_args():
    assert parse_tag_args(["a=250e3", "b=325kHz", "c=0.4MHz"]) == [
        {"id": "a", "f_mod_hz": 250e3}, {"id": "b", "f_mod_hz": 325e3}, {"id": "c", "f_mod_hz": 400e3}]
