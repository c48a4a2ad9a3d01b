"""The 'fab' build step: circuit, fit checks and the fabrication package of the default design."""

from __future__ import annotations

import json

import pytest

from tagdesign.design import load_design


@pytest.fixture(scope="module")
def built(default_build):
    """The fab step of the session's full build of the default design (tests/conftest.py), with the build's
    warnings (every step's)."""
    out, summary, results = default_build
    return out, results["fab"], list(summary["warnings"])


def test_fab_step_writes_the_package(built):
    out, res, caught = built
    f = res.summary
    assert f["fit_ok"] and f["drc_violations"] == 0 and f["parts_on_board"] == 29 + 12
    for rel in ("fab/gerber/board-F_Cu.gbr", "fab/gerber/board-blind-2-3.drl", "fab/kicad/dragonfly-24ghz.kicad_pcb",
                "fab/kicad/dragonfly-24ghz.kicad_sch", "fab/kicad/tagdesign.kicad_sym", "fab/kicad/sym-lib-table",
                "fab/fab-drawing.pdf", "fab/bom.csv", "fab/pick-and-place.csv", "lens/lens-drawing.pdf",
                "lens/holder-drawing.svg", "fab/dxf/board-drill-blind.dxf"):
        assert (out / rel).is_file() and rel in res.artifacts, rel
    # the 1.8 V drive's -1.55 V and the -2.5 V OFF file are both past the -1.3 V worst-case cut-off: the same,
    # pinched-off state, a note and no warning
    assert not any("switch" in w for w in f["warnings"]) and not any("switch" in w for w in caught)
    assert any("-1.55 V" in n and "-2.5 V" in n for n in f["switch_state_notes"])
    # every fabrication file is linked from the report, with the DRC result
    for rel in ("fab/gerber/board-F_Cu.gbr", "fab/gerber/board-blind-2-3.drl", "fab/bom.csv", "fab/pick-and-place.csv",
                "lens/holder-drawing.pdf"):
        assert f"]({rel})" in res.report_md, rel
    assert f["outputs"]["docs"]["bom"] == "fab/bom.csv"
    assert f["gate_drive"]["vgs_off_v"] == pytest.approx(-1.55)
    assert f["holder"]["axial_tolerance_mm"] < 0.05
    assert "0 violations" in res.report_md and "Ø47.000" in res.report_md
    json.dumps(f)  # serialisable


def test_check_runs_the_fit_checks(tmp_path, capsys):
    from tagdesign.cli import main
    from tagdesign.design import default_design_text

    assert main(["check"]) == 0
    assert "every part can be made" in capsys.readouterr().out
    p = tmp_path / "p1.toml"
    text = default_design_text()
    assert "pitch_mm = 7.35" in text
    p.write_text(text.replace("pitch_mm = 7.35", "pitch_mm = 1.0"))
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    first = err.splitlines()[0]
    assert "cannot be made: patches overlap" in first and "pitch_mm >= 2.886" in first


def test_parallel_build_matches_the_step_order(tmp_path):
    from tagdesign.build import run_build

    out = tmp_path / "out"
    s = run_build(load_design(), out, only=["design", "oscillator", "fab"], jobs=2)
    assert list(s["build_time_s"]) == ["design", "fab", "oscillator"]
    assert any("2.25 V" in w for w in s["warnings"])  # a warning from a forked step reaches summary.json
    text = (out / "report.md").read_text()
    assert text.index("## Warnings") < text.index("## Design") < text.index("## Fabrication") < text.index("## Build times")
    assert (out / "fab/gerber/board-F_Cu.gbr").is_file()


def test_parallel_build_raises_the_steps_input_error(tmp_path):
    from tagdesign.build import run_build
    from tagdesign.design import default_design_text
    from tagdesign.errors import DesignError

    p = tmp_path / "big.toml"
    p.write_text(default_design_text().replace("aperture_mm = 49.0", "aperture_mm = 58.0"))
    with pytest.warns(UserWarning), pytest.raises(DesignError, match="holder cannot be built"):
        run_build(load_design(p), tmp_path / "out", only=["design", "lens", "oscillator"], jobs=2)
    assert "step 'lens'" in (tmp_path / "out.partial" / "BUILD_FAILED.txt").read_text()
