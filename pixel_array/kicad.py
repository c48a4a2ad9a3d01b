"""A KiCad 6+ project of the tag board (``.kicad_pcb`` + ``.kicad_pro``), written with kiutils.

The board carries everything the Gerbers carry, as KiCad objects engineers can edit and re-check:
one footprint per patch (a rectangular pad on F.Cu), per switch and per support part (pads with
their nets on B.Cu), the feed lines, stubs and circuit tracks as tracks, the probe vias as through
vias, the ground and circuit vias as blind vias In1.Cu–B.Cu, the mounting holes as NPTH footprints,
the ground plane as a GND zone on In1.Cu and the outline on Edge.Cuts. The board house's rules go
into the project's design settings, so KiCad's own DRC checks the same limits as
:func:`pixel_array.fab.drc`.

KiCad only makes boards with an even number of copper layers: the three-layer tag is a four-layer
KiCad board with In2.Cu left empty (L1 = F.Cu, L2 = In1.Cu, L3 = B.Cu). Tracks have round ends
(KiCad's only track shape); the feed-line and stub ends lie inside their via pads and drain pad.

Frame: KiCad's y axis points down; a board point (x, y) in m (lens axis at the origin, top view)
is written at X = 50 mm + x + W/2, Y = 50 mm + H/2 − y.
"""

from __future__ import annotations

import json
import math
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .fab import FabRules, drill_holes

ORIGIN_MM = 50.0
"""Offset of the board's lower-left corner on KiCad's page (mm)."""


def _uid(*parts) -> str:
    """A reproducible KiCad tstamp from the object's identity (same board -> same file)."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "tagdesign/" + "/".join(map(str, parts))))


def symbol_uuid(ref: str) -> str:
    """The schematic symbol's uuid of reference ``ref``; the footprint's ``path`` is ``/`` + this (KiCad's link)."""
    return _uid("sym", ref)


@dataclass(frozen=True)
class Component:
    """One part as the KiCad project shows it: the same reference, value, footprint and pins on PCB and schematic.

    Attributes
    ----------
    ref, value : str
        Reference designator and Value field (a DNP position's value ends in " (DNP)", as on the PCB).
    lib : str
        Footprint library id (``tagdesign:<name>``): the PCB footprint's and the schematic's Footprint field.
    kind : str
        'patch', 'switch', 'part' (support circuit), 'hole' (mounting hole, no pins) or 'offboard' (ordered, not placed).
    pins : tuple of (pin, net)
        Every pad/pin in order; net '' for a pad on no net (the connector's mounting pads).
    mpn, manufacturer, description : str
        As in the BOM ('' for items not in the BOM).
    in_bom, on_board, fitted : bool
    pixel : str
        The pixel a patch or switch belongs to.
    """

    ref: str
    value: str
    lib: str
    kind: str
    pins: tuple[tuple[str, str], ...]
    mpn: str = ""
    manufacturer: str = ""
    description: str = ""
    in_bom: bool = True
    on_board: bool = True
    fitted: bool = True
    pixel: str = ""


_SWITCH_PIN = {"gate pad": "1", "drain pad": "2", "source pad": "3"}
SWITCH_PIN_FUNCTION = {"1": "gate", "2": "drain", "3": "source", "4": "source"}
"""The switch footprint's pad numbers and the FET terminal each one is (netlist, assembly drawing)."""


def switch_pads(layout) -> dict[str, list[tuple[str, Any, str]]]:
    """Pixel -> [(pin, polygon, net)] of each switch: 1 gate (GATE), 2 drain (PIX_<pixel>), 3 and 4 sources (GND)."""
    out: dict[str, list[tuple[str, Any, str]]] = {}
    for poly in layout.bottom:
        if poly.kind not in _SWITCH_PIN:
            continue
        pads = out.setdefault(poly.pixel, [])
        pin = _SWITCH_PIN[poly.kind]
        if poly.kind == "source pad" and any(p == "3" for p, _, _ in pads):
            pin = "4"
        net = {"gate pad": "GATE", "source pad": "GND"}.get(poly.kind, f"PIX_{poly.pixel}")
        pads.append((pin, poly, net))
    return out


def components(layout, circuit) -> list[Component]:
    """Every part of the KiCad project, PCB and schematic alike, in the PCB's order (patches, switches, support
    circuit, mounting holes), then the items that are ordered but not placed (the cell)."""
    out: list[Component] = []
    for k, poly in enumerate(layout.top):
        out.append(Component(f"AE{k + 1}", f"patch {poly.pixel}", "tagdesign:Patch", "patch",
                             (("1", f"PIX_{poly.pixel}"),), description=f"microstrip patch of {poly.pixel} (copper on L1)",
                             in_bom=False, pixel=poly.pixel))
    parts = {p.ref: p for p in circuit.parts}
    sw = switch_pads(layout)
    for pl in layout.placements:
        p = parts.get(pl["designator"])
        pins = tuple(sorted(((pin, net) for pin, _, net in sw.get(pl["pixel"], [])), key=lambda t: t[0]))
        out.append(Component(pl["designator"], layout.footprint.part, "tagdesign:CE3520K3", "switch", pins,
                             p.mpn if p else layout.footprint.part, p.manufacturer if p else "",
                             p.description if p else "", pixel=pl["pixel"]))
    for p in circuit.placed_parts():
        if p.pixel:
            continue
        out.append(Component(p.ref, p.value + ("" if p.fitted else " (DNP)"), f"tagdesign:{p.package.split()[0]}",
                             "part", tuple((pad.pin, pad.net) for pad in p.pads), p.mpn, p.manufacturer,
                             p.description, fitted=p.fitted))
    for h in layout.holes_of("mounting"):
        d = round(h.diameter * 1e3, 4)
        out.append(Component(h.pixel, f"M2.5 mounting hole {d:g} mm", "tagdesign:MountingHole", "hole", (),
                             description="non-plated mounting hole", in_bom=False))
    for p in circuit.parts:
        if not p.on_board:
            # the cell's + and − reach the board through the connector's pins 1 and 2 (J1)
            j1 = {pad.pin: pad.net for pad in parts["J1"].pads} if "J1" in parts else {}
            out.append(Component(p.ref, p.value, "", "offboard", (("1", j1.get("1", "VBAT")), ("2", j1.get("2", "GND"))),
                                 p.mpn, p.manufacturer, p.description, on_board=False, fitted=p.fitted))
    return out


def schematic_uuid(name: str) -> str:
    """The root sheet's uuid of project ``name`` (the ``.kicad_sch``'s uuid and the ``.kicad_pro``'s ``sheets``)."""
    return _uid("sheet", name)


def write_kicad_project(layout, circuit, out_dir: str | Path, name: str = "tag", rules: FabRules = FabRules()
                        ) -> dict[str, Path]:
    """Write ``{name}.kicad_pcb``, ``{name}.kicad_sch``, ``{name}.kicad_pro`` and the project's symbol library
    (``tagdesign.kicad_sym`` + ``sym-lib-table``) into ``out_dir``.

    Parameters
    ----------
    layout : pixel_array.board.BoardLayout
    circuit : pixel_array.circuit.TagCircuit
    out_dir : str or Path
    name : str
        Project name.
    rules : FabRules
        Written into the project's design rules.

    Returns
    -------
    dict
        ``pcb``, ``sch``, ``pro``, ``sym_lib`` and ``sym_lib_table`` paths.
    """
    from kiutils.board import Board
    from kiutils.footprint import DrillDefinition, Footprint, Pad
    from kiutils.items.brditems import LayerToken, Segment, Via
    from kiutils.items.common import Net, Position
    from kiutils.items.gritems import GrLine
    from kiutils.items.zones import Hatch, Zone, ZonePolygon

    W, H = layout.width_m, layout.height_m
    comp = {c.ref: c for c in components(layout, circuit)}

    def P(x_m: float, y_m: float, angle: float | None = None) -> Position:
        return Position(X=round(ORIGIN_MM + (x_m + W / 2) * 1e3, 5), Y=round(ORIGIN_MM + (H / 2 - y_m) * 1e3, 5),
                        angle=angle)

    b = Board.create_new()
    b.layers.insert(1, LayerToken(ordinal=1, name="In1.Cu", type="power"))
    b.layers.insert(2, LayerToken(ordinal=2, name="In2.Cu", type="signal"))
    b.general.thickness = round(layout.thickness_m * 1e3, 4)
    nets: dict[str, int] = {}

    def net(n: str) -> Net:
        if n not in nets:
            nets[n] = len(nets) + 1
            b.nets.append(Net(number=nets[n], name=n))
        return Net(number=nets[n], name=n)

    for n in ["GND", "GATE"] + [f"PIX_{p}" for p in layout.pixel_ids]:
        net(n)

    def rect_pad(num, cx_m, cy_m, w_m, h_m, angle_deg, layers, n, fp_x, fp_y):
        pos = P(cx_m, cy_m)
        o = P(fp_x, fp_y)
        return Pad(number=str(num), type="smd", shape="rect",
                   position=Position(X=round(pos.X - o.X, 5), Y=round(pos.Y - o.Y, 5), angle=round(angle_deg, 4)),
                   size=Position(X=round(w_m * 1e3, 5), Y=round(h_m * 1e3, 5)), layers=layers,
                   net=net(n) if n else None, tstamp=_uid("pad", fp_x, fp_y, num))

    def footprint(ref, value, x_m, y_m, side, pads, lib):
        fp = Footprint.create_new(library_id=lib, value=value, reference=ref)
        fp.path = "/" + symbol_uuid(ref)  # the schematic symbol this footprint belongs to (KiCad's link)
        fp.properties = {"Sheetfile": f"{name}.kicad_sch", "Sheetname": ""}
        fp.layer = "F.Cu" if side == "top" else "B.Cu"
        fp.position = P(x_m, y_m)
        fp.tstamp = _uid("fp", ref)
        fp.tedit = "0"  # reproducible files
        fp.pads = pads
        for item in fp.graphicItems:  # texts on the part's own fab layer (the Gerber legend has the references)
            if hasattr(item, "layer") and item.layer:
                item.layer = ("B." if side == "bottom" else "F.") + "Fab"
                if hasattr(item, "effects") and item.effects is not None:
                    item.effects.font.height = item.effects.font.width = 0.5
                    item.effects.font.thickness = 0.08
        b.footprints.append(fp)

    # patches
    for k, poly in enumerate(layout.top):
        c = poly.xy.mean(axis=0)
        s = layout.patch_side_m
        ref = f"AE{k + 1}"
        footprint(ref, comp[ref].value, c[0], c[1], "top",
                  [rect_pad(1, c[0], c[1], s, s, 0.0, ["F.Cu", "F.Mask"], f"PIX_{poly.pixel}", c[0], c[1])],
                  comp[ref].lib)
    # switches: the pads of layout.bottom, grouped by pixel
    sw_pads = switch_pads(layout)
    for pl in layout.placements:
        pads = []
        for pin, poly, n in sw_pads.get(pl["pixel"], []):
            c = poly.xy.mean(axis=0)
            e = np.diff(poly.xy[:3], axis=0)
            w, h = float(np.hypot(*e[0])), float(np.hypot(*e[1]))
            ang = math.degrees(math.atan2(e[0][1], e[0][0]))
            pads.append(rect_pad(pin, c[0], c[1], w, h, ang, ["B.Cu", "B.Mask", "B.Paste"], n, pl["x_m"], pl["y_m"]))
        footprint(pl["designator"], comp[pl["designator"]].value, pl["x_m"], pl["y_m"], "bottom", pads,
                  comp[pl["designator"]].lib)
    # support circuit
    for p in circuit.placed_parts():
        if p.pixel:
            continue
        pads = []
        for pad, poly in p.pad_polygons():
            c = poly.mean(axis=0)
            pads.append(rect_pad(pad.pin, c[0], c[1], pad.w_m, pad.h_m, p.rotation_deg,
                                 ["B.Cu", "B.Mask", "B.Paste"], pad.net, p.x_m, p.y_m))
        footprint(p.ref, comp[p.ref].value, p.x_m, p.y_m, "bottom", pads, comp[p.ref].lib)
    # mounting holes
    for h in layout.holes_of("mounting"):
        d = round(h.diameter * 1e3, 4)
        pad = Pad(number="", type="np_thru_hole", shape="circle", position=Position(X=0, Y=0),
                  size=Position(X=d, Y=d), drill=DrillDefinition(diameter=d), layers=["*.Cu", "*.Mask"],
                  tstamp=_uid("mh", h.pixel))
        footprint(h.pixel, comp[h.pixel].value, h.x, h.y, "top", [pad], comp[h.pixel].lib)
    # tracks: feed lines and stubs along their centre lines, the circuit's polylines
    for poly in layout.bottom:
        if poly.kind not in ("feed line", "stub"):
            continue
        xy = poly.xy
        a, c2 = (xy[0] + xy[3]) / 2, (xy[1] + xy[2]) / 2
        w = float(np.hypot(*(xy[3] - xy[0])))
        b.traceItems.append(Segment(start=P(*a), end=P(*c2), width=round(w * 1e3, 5), layer="B.Cu",
                                    net=nets[f"PIX_{poly.pixel}"], tstamp=_uid("seg", poly.pixel, poly.kind)))
    for k, t in enumerate(circuit.tracks):
        for j, (p0, p1) in enumerate(zip(t.points[:-1], t.points[1:])):
            b.traceItems.append(Segment(start=P(*p0), end=P(*p1), width=round(t.width_m * 1e3, 5), layer="B.Cu",
                                        net=net(t.net).number, tstamp=_uid("trk", k, j)))
    # vias
    for k, h in enumerate(drill_holes(layout, circuit)):
        if h.span == "npth":
            continue
        layers = ["F.Cu", "B.Cu"] if h.span == "through" else ["In1.Cu", "B.Cu"]
        b.traceItems.append(Via(type=None if h.span == "through" else "blind", position=P(h.x_m, h.y_m),
                                size=round(h.pad_m * 1e3, 5), drill=round(h.drill_m * 1e3, 5), layers=layers,
                                removeUnusedLayers=True, keepEndLayers=True, net=net(h.net).number,
                                tstamp=_uid("via", k)))
    # ground plane
    e = float(layout.info.get("plane_pullback_m", 0.5e-3))
    corners = [(-W / 2 + e, -H / 2 + e), (W / 2 - e, -H / 2 + e), (W / 2 - e, H / 2 - e), (-W / 2 + e, H / 2 - e)]
    clearance = (layout.antipad_m - min(h.drill_m for h in drill_holes(layout) if h.span == "through")) / 2
    b.zones.append(Zone(net=nets["GND"], netName="GND", layers=["In1.Cu"], tstamp=_uid("zone"), name="ground plane",
                        hatch=Hatch(style="edge", pitch=0.5), connectPads="yes", clearance=round(clearance * 1e3, 4),
                        minThickness=0.1, polygons=[ZonePolygon(coordinates=[P(*q) for q in corners])]))
    # outline
    o = [(-W / 2, -H / 2), (W / 2, -H / 2), (W / 2, H / 2), (-W / 2, H / 2)]
    for k in range(4):
        b.graphicItems.append(GrLine(start=P(*o[k]), end=P(*o[(k + 1) % 4]), layer="Edge.Cuts", width=0.05,
                                     tstamp=_uid("edge", k)))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pcb = out / f"{name}.kicad_pcb"
    b.to_file(str(pcb))
    from .kicad_sch import write_schematic, write_symbol_library

    sch = write_schematic(list(comp.values()), out / f"{name}.kicad_sch", root_uuid=schematic_uuid(name),
                          symbol_uuid=symbol_uuid, pixel_xy=dict(zip(layout.pixel_ids, map(tuple, layout.pixel_xy_m))),
                          title=f"{name}: tag board", comments=(
                              f"PCB: {name}.kicad_pcb (same references, values, footprints and nets)",
                              f"board house rules: {rules.name}", "written by tagdesign (pixel_array.kicad_sch)"),
                          notes=tuple(circuit.notes))
    pro = out / f"{name}.kicad_pro"
    pro.write_text(json.dumps(_project(name, rules, clearance), indent=2) + "\n", encoding="utf-8")
    return {"pcb": pcb, "sch": sch, "pro": pro, **write_symbol_library(list(comp.values()), out)}


def _project(name: str, rules: FabRules, plane_clearance_m: float) -> dict[str, Any]:
    """A minimal KiCad 6 project: the root schematic sheet, the board house's rules in the board design settings (mm)."""
    r = {"min_clearance": rules.min_space_m * 1e3, "min_track_width": rules.min_trace_m * 1e3,
         "min_through_hole_diameter": rules.min_drill_m * 1e3, "min_via_diameter":
         (rules.min_drill_m + 2 * rules.min_annular_ring_m) * 1e3, "min_via_annular_width": rules.min_annular_ring_m * 1e3,
         "min_copper_edge_clearance": rules.min_edge_clearance_m * 1e3, "min_hole_clearance": rules.min_space_m * 1e3,
         "min_hole_to_hole": rules.min_space_m * 1e3, "allow_blind_buried_vias": "blind" in rules.via_types,
         "allow_microvias": False, "solder_mask_clearance": rules.mask_expansion_m * 1e3}
    return {"meta": {"filename": f"{name}.kicad_pro", "version": 1},
            "sheets": [[schematic_uuid(name), ""]],
            "schematic": {"legacy_lib_dir": "", "legacy_lib_list": []},
            "board": {"design_settings": {"rules": r, "defaults": {}, "diff_pair_dimensions": [], "track_widths": [],
                                          "via_dimensions": []}},
            "net_settings": {"classes": [{"name": "Default", "clearance": rules.min_space_m * 1e3,
                                          "track_width": max(rules.min_trace_m * 1e3, 0.15), "via_diameter": 0.45,
                                          "via_drill": 0.2}], "meta": {"version": 2}},
            "text_variables": {"BOARD_HOUSE": rules.name, "PLANE_CLEARANCE_MM": f"{plane_clearance_m * 1e3:g}"}}
