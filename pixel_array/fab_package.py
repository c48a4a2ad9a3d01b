"""The board's fabrication package: fab drawing (SVG + PDF), stack-up (JSON), netlist (CSV) and every file at once.

:func:`write_fab_package` writes, into one directory: the Gerber X2 layers and the Excellon drill
files per span (:mod:`pixel_array.fab`), the fab drawing, the stack-up, the netlist, the BOM and
the pick-and-place file (:mod:`pixel_array.circuit`), the DXF layers (:mod:`pixel_array.board`) and
the KiCad project (:mod:`pixel_array.kicad`).

The fab drawing is what a board house reads first: outline and drill map with one symbol per drill
span, the drill table (size, count, plating, span), the stack-up with thicknesses and εr, and the
notes that make this board unusual (an odd layer count, blind vias by controlled-depth drilling, bare
patches under the lens, controlled-impedance lines on L3).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from .fab import SPANS, FabRules, drill_holes, stackup

SYMBOLS = {"through": ("o", "C0"), "blind": ("x", "C3"), "npth": ("s", "k")}


def write_stackup(layout, path: str | Path, rules: FabRules = FabRules()) -> Path:
    """The stack-up and the board house's rules as JSON (thicknesses in mm)."""
    p = Path(path)
    doc = {"board_mm": [layout.width_m * 1e3, layout.height_m * 1e3], "thickness_mm": layout.thickness_m * 1e3,
           "copper_layers": 3, "layers": stackup(layout, rules),
           "drill_spans": {k: list(v) for k, v in SPANS.items()}, "rules": rules.to_summary()}
    p.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return p


def write_netlist(layout, circuit, path: str | Path) -> Path:
    """Netlist CSV: one row per pad of every part on the board (net, reference, pin, pin function).

    The rows come from :func:`pixel_array.kicad.components`, the list the KiCad PCB and schematic are
    written from, so a reference's pin numbers here are its footprint's pad numbers there (a switch:
    1 gate, 2 drain, 3 and 4 source). The cell (ordered, not on the board) and pads on no net are
    left out.

    Parameters
    ----------
    layout : BoardLayout
        The board (:mod:`pixel_array.layout`).
    circuit : Circuit
        The support circuit (:mod:`pixel_array.circuit`).
    path : str or Path
        CSV to write.

    Returns
    -------
    Path
        ``path``.
    """
    from .kicad import SWITCH_PIN_FUNCTION, components

    rows = set()
    for comp in components(layout, circuit):
        if not comp.on_board:
            continue
        for pin, net in comp.pins:
            if net:
                fn = SWITCH_PIN_FUNCTION.get(pin, "") if comp.kind == "switch" else ""
                rows.add((net, comp.ref, pin, fn))
    p = Path(path)
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["Net", "Reference", "Pin", "Pin function"])
        for r in sorted(rows):
            w.writerow(r)
    return p


def write_fab_drawing(layout, circuit, stem: str | Path, rules: FabRules = FabRules(), title: str = "tag board"
                      ) -> dict[str, Path]:
    """Fab drawing: outline and drill map (one symbol per span), drill table, stack-up, notes (SVG + PDF)."""
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI selects Agg)

    W, H = layout.width_m * 1e3, layout.height_m * 1e3
    holes = drill_holes(layout, circuit)
    fig = plt.figure(figsize=(16.54, 11.69))
    ax = fig.add_axes([0.03, 0.38, 0.55, 0.58])
    ax.set_aspect("equal")
    ax.plot([0, W, W, 0, 0], [0, 0, H, H, 0], "k", lw=1)
    table = {}
    for span, (m, col) in SYMBOLS.items():
        hs = [h for h in holes if h.span == span]
        if not hs:
            continue
        xy = np.array([[h.x_m + layout.width_m / 2, h.y_m + layout.height_m / 2] for h in hs]) * 1e3
        ax.scatter(xy[:, 0], xy[:, 1], marker=m, s=10 if span != "npth" else 40, c=col, lw=0.6,
                   label=f"{span}: {'-'.join(SPANS[span])}")
        for h in hs:
            key = (span, round(h.drill_m * 1e3, 3))
            table[key] = table.get(key, 0) + 1
    for poly in layout.top:
        q = (poly.xy + [layout.width_m / 2, layout.height_m / 2]) * 1e3
        ax.fill(q[:, 0], q[:, 1], fc="none", ec="0.6", lw=0.4)
    ax.set_xlim(-3, W + 3)
    ax.set_ylim(-3, H + 3)
    ax.set_xlabel("x (mm) from the lower-left corner, top view")
    ax.set_ylabel("y (mm)")
    ax.legend(loc="upper right", fontsize=8, title="drill map")
    ax.set_title(f"{title}: {W:g} × {H:g} mm, {layout.thickness_m * 1e3:.3f} mm, 3 copper layers")
    tx = fig.add_axes([0.62, 0.38, 0.36, 0.58])
    tx.axis("off")
    drill_rows = [[span, f"{d:.3f}", str(n), "plated" if span != "npth" else "non-plated", "-".join(SPANS[span])]
                  for (span, d), n in sorted(table.items())]
    t1 = tx.table(cellText=drill_rows, colLabels=["span", "drill (mm)", "count", "plating", "layers"],
                  loc="upper center", cellLoc="center")
    t1.auto_set_font_size(False)
    t1.set_fontsize(8)
    st_rows = [[r["layer"], r["material"][:46], f"{r['thickness_mm']:.3f}",
                f"{r['eps_r']:.2f}" if "eps_r" in r else ""] for r in stackup(layout, rules)]
    t2 = tx.table(cellText=st_rows, colLabels=["layer", "material", "t (mm)", "εr"], loc="center", cellLoc="left",
                  colWidths=[0.32, 0.5, 0.1, 0.08])
    t2.auto_set_font_size(False)
    t2.set_fontsize(7)
    r = rules
    stub = layout.stub
    notes = [
        f"1. laminate {layout.substrate_name}; three copper layers (odd count): L1 patches, L2 ground plane, L3 circuit.",
        "2. build: core L1 | dielectric 1 | L2, then dielectric 2 and L3 foil laminated on; blind vias L3 -> L2 by"
        " controlled-depth drilling (aspect ratio",
        f"   {layout.bottom_dielectric_m / min((h.drill_m for h in holes if h.span == 'blind'), default=1.0):.2f}:1)"
        " and plating, then the probe vias drilled through L1-L3 and plated.",
        f"3. board house rules: trace/space {r.min_trace_m * 1e3:g}/{r.min_space_m * 1e3:g} mm, drill ≥ "
        f"{r.min_drill_m * 1e3:g} mm, annular ring ≥ {r.min_annular_ring_m * 1e3:g} mm, copper to edge ≥ "
        f"{r.min_edge_clearance_m * 1e3:g} mm ({r.name}).",
        f"4. controlled impedance: L3 feed lines and stubs {stub.width_m * 1e3:.3f} mm over L2 through "
        f"{stub.height_m * 1e3:g} mm = {stub.z0_line_ohm:.1f} Ω ±10 %.",
        "5. finish ENIG both sides; no solder mask on L1 over the patches (F.Mask openings); vias tented on L3.",
        "6. vias not filled; keep the probe-via anti-pads on L2 as drawn (do not let the plane flood them).",
        "7. legend on L3 only; L1 carries the title outside the lens area.",
        "8. files: Gerber X2 (board-*.gbr), Excellon per span (board-PTH-1-3.drl, board-blind-2-3.drl, board-NPTH.drl),"
        " origin lower-left corner, mm.",
    ]
    fig.text(0.03, 0.03, "\n".join(notes), fontsize=8.5, va="bottom", family="monospace")
    out = {}
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    for ext in ("svg", "pdf"):
        p = stem.with_suffix("." + ext)
        fig.savefig(p, format=ext)
        out[ext] = p
    plt.close(fig)
    return out


def write_fab_package(layout, circuit, out_dir: str | Path, rules: FabRules = FabRules(), title: str = "tag",
                      kicad_name: str = "tag") -> dict[str, Any]:
    """Every fabrication file of the board into ``out_dir`` (subfolders ``gerber/`` and ``kicad/``).

    Returns
    -------
    dict
        Group -> {name: path}: ``gerber``, ``drill``, ``dxf``, ``kicad``, ``docs`` (fab drawing, stack-up,
        netlist, BOM, pick-and-place).
    """
    from . import circuit as circuit_mod
    from .board import write_dxf_layers
    from .fab import write_excellon, write_gerbers
    from .kicad import write_kicad_project

    out = Path(out_dir)
    g = out / "gerber"
    res: dict[str, Any] = {"gerber": write_gerbers(layout, circuit, g, rules=rules, title=title),
                           "drill": write_excellon(layout, circuit, g),
                           "dxf": write_dxf_layers(layout, out / "dxf", circuit=circuit),
                           "kicad": write_kicad_project(layout, circuit, out / "kicad", name=kicad_name, rules=rules)}
    dwg = write_fab_drawing(layout, circuit, out / "fab-drawing", rules, title)
    res["docs"] = {"fab_drawing_svg": dwg["svg"], "fab_drawing_pdf": dwg["pdf"],
                   "stackup": write_stackup(layout, out / "stackup.json", rules),
                   "netlist": write_netlist(layout, circuit, out / "netlist.csv"),
                   "bom": circuit_mod.write_bom(circuit, out / "bom.csv"),
                   "pick_and_place": circuit_mod.write_pick_and_place(layout, circuit, out / "pick-and-place.csv")}
    return res
