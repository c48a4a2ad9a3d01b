"""``tagdesign build`` never deletes or overwrites a file it did not write (issue 15, item 2).

Builds here run only the fast steps (``design``, ``oscillator``); the manifest logic does not depend on
which steps ran, nor on whether they ran in forked processes: the builds run in-process (``--jobs 1``),
except the parallel build's own test (a fork of the test session costs ~0.3 s a build).
"""

from __future__ import annotations

import json

import pytest

from tagdesign import manifest as mf
from tagdesign.build import run_build
from tagdesign.design import load_design
from tagdesign.errors import DesignError

FAST = ("design", "oscillator")


def _build(cli, out, *extra):
    jobs = () if "--jobs" in extra else ("--jobs", "1")
    return cli("build", "--out", out, "--quiet", *jobs, *extra)


def test_directory_with_summary_json_but_no_manifest_is_not_a_build(tmp_path, cli):
    proj = tmp_path / "proj"
    proj.mkdir()
    (proj / "summary.json").write_text("{}")
    (proj / "thesis.tex").write_text("precious")
    for force in ((), ("--force",)):
        rc, _, err = _build(cli, proj, "--only", "design", *force)
        assert rc == 2 and "not a tagdesign build" in err and len(err.strip().splitlines()) == 2  # 'building' + error
    assert (proj / "thesis.tex").read_text() == "precious" and (proj / "summary.json").read_text() == "{}"


def test_manifest_lists_every_file_with_size_and_hash(tmp_path, cli):
    out = tmp_path / "b"
    rc, _, err = _build(cli, out, "--only", *FAST)
    assert rc == 0, err
    m = mf.read_manifest(out)
    on_disk = mf.scan_files(out)
    assert set(m["files"]) == on_disk and {"report.md", "summary.json", "design.toml"} <= on_disk
    for rel, e in m["files"].items():
        assert mf.file_entry(out / rel) == e
    assert set(m["steps"]) == {*FAST, mf.REPORT_ENTRY}
    assert not (tmp_path / "b.partial").exists() and not (tmp_path / "b.old").exists()


def test_rebuild_needs_force_and_keeps_user_files(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", *FAST)[0] == 0
    (out / "thesis.tex").write_text("mine")
    (out / "oscillator" / "notes.txt").write_text("mine too")
    before = (out / "design.toml").read_bytes()
    rc, _, err = _build(cli, out, "--only", *FAST)
    assert rc == 2 and "--force" in err
    rc, _, err = _build(cli, out, "--only", "design", "--force")   # a whole-manifest replacement of these steps
    assert rc == 0, err
    assert (out / "thesis.tex").read_text() == "mine" and (out / "oscillator" / "notes.txt").read_text() == "mine too"
    assert (out / "design.toml").read_bytes() == before
    assert "thesis.tex" not in mf.read_manifest(out)["files"]


def test_only_updates_those_steps_in_place_and_merges_summary(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", *FAST)[0] == 0
    osc = {rel: (out / rel).read_bytes() for rel in mf.read_manifest(out)["steps"]["oscillator"]["files"]}
    assert osc
    rc, _, err = _build(cli, out, "--only", "design", "--force")
    assert rc == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert "oscillator" in s and "design" in s and set(s["build_time_s"]) == set(FAST)
    assert list(s).index("design") < list(s).index("oscillator")        # step order, not run order
    assert {rel: (out / rel).read_bytes() for rel in osc} == osc          # the other step's files untouched
    rep = (out / "report.md").read_text()
    assert "## Design" in rep and "## Oscillator" in rep
    m = mf.read_manifest(out)
    assert set(m["steps"]["oscillator"]["files"]) == set(osc) and set(m["files"]) == mf.scan_files(out)


def test_only_rejects_unknown_step_with_did_you_mean(tmp_path, cli):
    rc, _, err = _build(cli, tmp_path / "b", "--only", "lenz")
    assert rc == 2 and "did you mean lens?" in err and "Traceback" not in err
    assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()


def test_changed_build_file_blocks_the_rebuild(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", "design")[0] == 0
    (out / "report.md").write_text("my edits")
    rc, _, err = _build(cli, out, "--only", "design", "--force")
    assert rc == 2 and "changed since the build wrote it" in err
    assert (out / "report.md").read_text() == "my edits"


def test_user_file_in_the_way_of_a_new_step_blocks_the_commit(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", "design")[0] == 0
    (out / "oscillator").mkdir()
    (out / "oscillator" / "frequency-plan.json").write_text("mine")
    rc, _, err = _build(cli, out, "--only", "oscillator", "--force")
    assert rc == 2 and "in the way" in err
    assert (out / "oscillator" / "frequency-plan.json").read_text() == "mine"


@pytest.mark.parametrize("suffix", ["partial", "old"])
def test_foreign_scratch_directories_are_never_removed(tmp_path, cli, suffix):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", "design")[0] == 0
    foreign = tmp_path / f"b.{suffix}"
    foreign.mkdir()
    (foreign / "data.csv").write_text("mine")
    rc, _, err = _build(cli, out, "--only", "design", "--force")
    assert rc == 2 and f"b.{suffix}" in err and "is not the build's" in err
    assert (foreign / "data.csv").read_text() == "mine"


def test_own_scratch_directories_are_cleaned_up(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", "design")[0] == 0
    for suffix, marker in (("partial", mf.PARTIAL_MARKER), ("old", mf.OLD_MARKER)):   # as a kill -9 leaves them
        d = tmp_path / f"b.{suffix}"
        d.mkdir()
        mf.write_marker(d, marker, "test")
        (d / "half-written.step").write_text("x")
    rc, _, err = _build(cli, out, "--only", "design", "--force")
    assert rc == 0, err
    assert not (tmp_path / "b.partial").exists() and not (tmp_path / "b.old").exists()


def test_only_on_a_build_of_another_design_is_refused(tmp_path, cli):
    out = tmp_path / "b"
    assert _build(cli, out, "--only", "design")[0] == 0
    other = tmp_path / "other.toml"
    other.write_text(load_design().source.read_text().replace('name = "dragonfly-24ghz"', 'name = "other"'))
    rc, _, err = cli("build", other, "--out", out, "--quiet", "--only", "design", "--force")
    assert rc == 2 and "another design" in err


@pytest.mark.parametrize("bad", ['{"format": "x"}', "not json", json.dumps(
    {"format": mf.MANIFEST_FORMAT, "version": 1, "files": {"../escape": {"size": 1, "sha256": "0"}}, "steps": {}})])
def test_invalid_manifest_is_not_a_build(tmp_path, bad):
    out = tmp_path / "b"
    out.mkdir()
    (out / mf.MANIFEST_NAME).write_text(bad)
    (out / "keep.txt").write_text("mine")
    with pytest.raises(DesignError, match="not a tagdesign build"):
        run_build(load_design(), out, only=["design"], force=True)
    assert (out / "keep.txt").read_text() == "mine"


def test_out_that_is_a_file_is_refused(tmp_path, cli):
    f = tmp_path / "b"
    f.write_text("mine")
    rc, _, err = _build(cli, f, "--only", "design", "--force")
    assert rc == 2 and f.read_text() == "mine"


def test_files_are_attributed_to_their_steps_in_a_parallel_build(tmp_path, cli):
    out = tmp_path / "b"
    rc, _, err = _build(cli, out, "--only", *FAST, "--jobs", "2")
    assert rc == 0, err
    steps = mf.read_manifest(out)["steps"]
    assert steps["design"]["files"] == ["design.toml"]
    assert steps["oscillator"]["files"] and all(f.startswith("oscillator/") for f in steps["oscillator"]["files"])
    assert sorted(steps[mf.REPORT_ENTRY]["files"]) == ["report.md", "summary.json"]
    assert mf.MISC_ENTRY not in steps
