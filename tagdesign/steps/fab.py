"""Build step 30: the tag as something to order and machine — the circuit, every fit check, the
fabrication package (Gerber X2, Excellon per span, KiCad, DXF, fab drawing, stack-up, BOM,
pick-and-place, netlist) and the machinist's drawings of the lens and holder.

Reads the build's models (``ctx.models``); needs no other step's data (it can run in its own process). R_SET and the
divider come from :func:`firmware_config.ltc6906.choose_setting` with the design's ``[oscillator]``
settings (:func:`tagdesign.fitcheck.circuit_inputs`), the rules from ``[fab]``, the switch model from
the gate drive (:func:`pixel_array.circuit.switch_for_drive`).

When a part cannot be made (:func:`pixel_array.fit.fit_checks` finds a problem) no fabrication file
is written: the step warns, naming every problem (``tagdesign check`` exits 2 on the same list).
"""

from __future__ import annotations

import math
import warnings

from ..build import BuildContext, BuildStep, StepResult
from ..report import table


def run(ctx: BuildContext) -> StepResult:
    from lens import drawings
    from pixel_array import circuit as circuit_mod
    from pixel_array.fab_package import write_fab_package
    from pixel_array.switch import crosspol_modulation_efficiency

    from ..fitcheck import design_fit

    d = ctx.design
    m = ctx.models
    from lens.cad import holder_params

    geom, dist = m.lens_geometry, m.board_distance_m
    hp = holder_params(geom, dist, d.board.width_m, d.board.height_m)  # as the lens step's (which ran it, or failed)
    rules = d.fab.rules()
    ctx.progress(0, 4, "fabrication: fit checks")
    rep = design_fit(d, m)
    arts: list[str] = []
    warn_list: list[str] = []
    for w in rep.warnings:
        warnings.warn(f"fab: {w}", stacklevel=2)
        warn_list.append(f"fab: {w}")
    ctx.progress(1, 4, "fabrication: lens and holder drawings")
    ld = drawings.lens_drawing(geom, ctx.path("lens/lens-drawing"), material=d.lens.material.name, board_distance_m=dist)
    hd = drawings.holder_drawing(hp, geom, dist, ctx.path("lens/holder-drawing"))
    arts += [f"lens/{p.name}" for p in list(ld.values()) + list(hd.values())]
    summary = {"fit_ok": rep.ok, "problems": list(rep.problems), "drc_violations": len(rep.violations),
               "rules": rules.to_summary(),
               "holder": {"seat": hp.seat_kind, "contact_diameter_mm": 2 * hp.contact_radius_mm,
                          "contact_z_mm": hp.contact_z_mm, "back_vertex_mm": dist * 1e3,
                          "axial_tolerance_mm": hp.axial_tolerance_mm, "clamp_ring": hp.clamp_ring}}
    if not rep.ok:
        for p in rep.problems:
            msg = f"fab: cannot be made: {p}"
            warnings.warn(msg, stacklevel=2)
            warn_list.append(msg)
        md = ["**The board cannot be made as designed; no fabrication file was written.**\n"]
        md += [f"* {p}\n" for p in rep.problems]
        summary["warnings"] = warn_list
        return StepResult(summary=summary, report_md="\n".join(md), artifacts=arts, data=rep, title="Fabrication")
    c = rep.circuit
    ctx.progress(2, 4, "fabrication: switch states for the gate drive")
    z_gate = circuit_mod.gate_line_impedance_ohm(c.gate_trace_width_m, m.stub.height_m, m.stub.eps_r,
                                                 d.tag.frequency_hz)
    sw, sel = circuit_mod.switch_for_drive(c.gate_drive, on_path=d.switch.s2p_on, off_path=d.switch.s2p_off,
                                          stub=m.stub, gate_termination_ohm=z_gate, part=d.switch.part)
    for w in sel["warnings"]:
        warnings.warn(f"fab: {w}", stacklevel=2)
        warn_list.append(f"fab: {w}")
    f = d.tag.frequency_hz
    eta_fix, eta_gate = crosspol_modulation_efficiency(m.switch_model, f), crosspol_modulation_efficiency(sw, f)
    ctx.progress(3, 4, "fabrication: Gerber, Excellon, KiCad, DXF, fab drawing")
    res = write_fab_package(rep.layout, c, ctx.path("fab"), rules=rules, title=f"tagdesign {d.name}",
                            kicad_name=d.name)
    for group in res.values():
        arts += [str(p.relative_to(ctx.out_dir)) for p in group.values()]
    ctx.progress(4, 4, "fabrication")
    placed = c.placed_parts()
    gd = c.gate_drive
    summary.update({
        "parts": len(c.parts), "parts_on_board": len(placed), "parts_fitted": sum(p.fitted for p in placed),
        "gate_drive": gd.to_summary(), "switch_on_file": sel["on"].name, "switch_off_file": sel["off"].name,
        "switch_on_vgs_v": sel["on_vgs_v"], "switch_off_vgs_v": sel["off_vgs_v"],
        "gate_line_impedance_ohm": z_gate, "gate_net_length_mm": c.gate_length_m * 1e3,
        "crosspol_modulation_efficiency_gate_line": eta_gate, "crosspol_modulation_efficiency_fixture": eta_fix,
        "r_set_ohm": c.info["r_set_ohm"], "divider_n": c.info["divider_n"],
        "regulator": c.info["regulator"] or "none",
        "switch_state_notes": list(sel["notes"]),
        "outputs": {grp: {k: str(v.relative_to(ctx.out_dir)) for k, v in files.items()} for grp, files in res.items()},
        "warnings": warn_list,
    })
    mpn = {p.ref: p.mpn for p in c.parts}
    md = [
        f"Everything needed to order the board and machine the holder. {len(placed)} parts on the board "
        f"({sum(p.fitted for p in placed)} fitted), all on the bottom side; the cell ({c.info['cell']}) plugs into J1.\n",
        "**Circuit**\n",
        table([
            ("oscillator", f"U2 {mpn['U2']}, R_SET R1 = {c.info['r_set_ohm'] / 1e3:.4g} kΩ ({mpn['R1']}), "
             f"DIV {c.info['div_strap']} (N = {c.info['divider_n']})", ""),
            ("supply", f"{gd.supply_v:g} V " + (f"from U1 {c.info['regulator']}" if c.info["regulator"] else
                                               f"directly from the {c.info['cell_v']:g} V cell"), ""),
            ("gate drive", gd.topology, ""),
            ("OFF level vs worst-case cut-off (−1.3 V) / abs. max (−3 V)",
             f"{gd.off_margin_v:+.2f} / {gd.abs_max_margin_v:+.2f}", "V"),
            ("switch states used (ON / OFF)", f"{sel['on'].name} / {sel['off'].name}", ""),
            ("gate net: length, width, impedance", f"{c.gate_length_m * 1e3:.0f} mm, {c.gate_trace_width_m * 1e3:g} mm, "
             f"{z_gate:.1f} Ω", ""),
            ("cross-pol. modulation efficiency, gate on the gate line / on 50 Ω",
             f"{eta_gate:.4f} / {eta_fix:.4f} ({10 * math.log10(eta_gate / eta_fix):+.2f} dB)", ""),
        ]),
        "The gate net runs on the bottom layer only, behind the ground plane (row buses between the pixel rows, "
        "a spine right of the array): the patch layer and the beam model are unchanged.\n",
        "**Design rules** "
        f"(`[fab]`, {rules.name}: trace/space {rules.min_trace_m * 1e3:g}/{rules.min_space_m * 1e3:g} mm, drill "
        f"{rules.min_drill_m * 1e3:g} mm, annular ring {rules.min_annular_ring_m * 1e3:g} mm, vias "
        f"{', '.join(rules.via_types)}): {len(rep.violations)} violations.\n",
    ]
    md += [f"Switch OFF state: {n}.\n" for n in sel["notes"]]
    md += [
        "**Lens seat**\n",
        f"{hp.seat_kind}: contact Ø{2 * hp.contact_radius_mm:.3f} mm at z = {hp.contact_z_mm:.3f} mm; the back vertex "
        f"is held {dist * 1e3:.3f} ± {hp.axial_tolerance_mm:.3f} mm above the patch plane.\n",
        "**Fabrication files**\n",
        table([(what, " · ".join(f"[{p.name}]({p.relative_to(ctx.out_dir).as_posix()})" for p in res[grp].values()))
               for grp, what in (("gerber", "Gerber X2 (copper, mask, paste, legend, outline)"),
                                 ("drill", "Excellon, one file per span"), ("kicad", "KiCad 6 project"),
                                 ("docs", "fab drawing, stack-up, netlist, BOM, pick-and-place"),
                                 ("dxf", "DXF per layer"))]
              + [("lens and holder drawings", " · ".join(f"[{p.name}](lens/{p.name})"
                                                         for p in list(ld.values()) + list(hd.values())))],
              header=("output", "files")),
        "**Warnings of this step**: " + ("none" if not warn_list else "") + "\n",
    ]
    md += [f"* {w}\n" for w in warn_list]
    return StepResult(summary=summary, report_md="\n".join(md), artifacts=arts, data=rep, title="Fabrication")


STEP = BuildStep(name="fab", order=30, run=run,
                 description="circuit, fit checks, Gerber/Excellon/KiCad/DXF, fab drawing, BOM, lens and holder drawings",
                 heavy_imports=("matplotlib.pyplot",))
