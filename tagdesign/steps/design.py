"""Build step 0: record the design (a copy of the file) and its derived figures."""

from __future__ import annotations

from ..build import BuildContext, BuildStep, StepResult
from ..design import default_design_text
from ..figures import derived_figures
from ..report import table


def run(ctx: BuildContext) -> StepResult:
    d = ctx.design
    text = d.source.read_text(encoding="utf-8") if d.source else default_design_text()
    ctx.path("design.toml").write_text(text, encoding="utf-8")
    figs = derived_figures(d)
    r = d.radar
    summary = {
        "tag": {"frequency_ghz": d.tag.frequency_hz / 1e9, "f_mod_khz": d.tag.f_mod_hz / 1e3,
                "wavelength_mm": d.tag.wavelength_m * 1e3},
        "radar": {"profile": r.name, "f0_ghz": r.f0_hz / 1e9, "bandwidth_mhz": r.bandwidth_hz / 1e6,
                  "range_resolution_m": r.range_resolution_m, "radar_unambiguous_range_m": r.unambiguous_range_m,
                  "tx_to_tx_ms": r.tx_to_tx_s * 1e3, "cycle_ms": r.cycle_s * 1e3,
                  "velocity_ambiguity_mps": r.velocity_ambiguity_mps, "max_acceleration_mps2": r.max_acceleration_mps2},
    }
    md = ["The design as built (a copy is in `design.toml`).\n"]
    for sec, rows in figs.items():
        md.append(f"**{sec}**\n")
        md.append(table(rows))
    return StepResult(summary=summary, report_md="\n".join(md), artifacts=["design.toml"], title="Design")


STEP = BuildStep(name="design", order=0, run=run, description="design copy and derived figures",
                 heavy_imports=())
