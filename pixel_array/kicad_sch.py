"""The tag board's schematic (``.kicad_sch``, KiCad 6), beside the ``.kicad_pcb`` of :mod:`pixel_array.kicad`.

One flat sheet (no hierarchy) an engineer can review and run ERC on, with exactly the parts, values,
footprints and nets of the board:

* every part of :func:`pixel_array.kicad.components` as a symbol whose Reference, Value, Footprint,
  MPN and Manufacturer fields are the PCB's and the BOM's (a DNP position's value ends in " (DNP)"
  as on the PCB, and its ``Fitted`` field says ``no (DNP)`` as the BOM does); the patches and the
  mounting holes are symbols too (not in the BOM), the cell BT1 is in the BOM but not on the board;
* the per-pixel switch cells (patch AE + switch Q of one pixel) in a grid that follows the pixels'
  positions on the board (top view), the support circuit in three groups beside it (power,
  oscillator, gate drive);
* connections by local net labels (the PCB's net names: GATE, PIX_<pixel>, OUT, DIV, SET) and power
  symbols for the supply and ground nets (GND, VBAT, VDD), each on a 2.54 mm wire stub from the pin;
  a PWR_FLAG on every power net that no power-output pin drives (ERC), no-connect flags on the pads
  that are on no net (the connector's mounting pads);
* every symbol embedded in ``lib_symbols`` (no external library is needed to open the sheet) and the
  KiCad 6 ``symbol_instances`` (references); the same symbols in the project's own library
  ``tagdesign.kicad_sym`` with its ``sym-lib-table`` (:func:`write_symbol_library`), so that KiCad's ERC
  finds the library every symbol names; each symbol's uuid is the PCB footprint's ``path``, so
  KiCad links symbol and footprint (Tools > Update PCB from Schematic finds every part).

Coordinates are KiCad's schematic millimetres (y down) on a 2.54 mm (100 mil) grid; library symbols
are drawn y up, as KiCad's symbol editor does. Only the power symbols are rotated (their one pin is at
their origin), so every other pin's connection point is the symbol position plus (x, −y) of the pin.

References
----------
.. [KiCadSch] KiCad schematic file format (S-expression), version 20211123 (KiCad 6.0):
   dev-docs.kicad.org/en/file-formats/sexpr-schematic.
.. [LTC6906] Linear Technology LTC6906 data sheet 6906fc: 1 OUT, 2 GND, 3 DIV, 4 SET, 5 GRD, 6 V+.
.. [MCP1700] Microchip MCP1700 data sheet DS21826, SOT-23A: 1 GND, 2 VOUT, 3 VIN.
"""

from __future__ import annotations

import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

U = 2.54
"""The schematic grid (mm, 100 mil)."""
STUB_MM = 2.54
"""Length of the wire from a pin to its label or power symbol (mm)."""
POWER_NETS = ("GND", "VBAT", "VDD")
"""Nets drawn with power symbols (ground and the supplies); every other net has net labels."""
SCH_VERSION = "20211123"
"""The schematic format version KiCad 6.0 writes (KiCad 6 opens this and every earlier version)."""
SYM_LIB_VERSION = "20211014"
"""The symbol-library format version KiCad 6.0 writes (``.kicad_sym``)."""
FONT_MM = 1.27
LIB = "tagdesign"


# --------------------------------------------------------------------------------------------
# Library symbols
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SymPin:
    """A symbol pin: number, name, electrical type, connection point (mm, y up), angle (deg) toward the body, length."""

    number: str
    name: str
    etype: str
    x: float
    y: float
    angle: float
    length: float = U
    hidden: bool = False


@dataclass
class SymDef:
    """A library symbol: pins, graphics (('rect', x0, y0, x1, y1) / ('poly', [(x, y), ...], filled) /
    ('circle', x, y, r)), reference prefix and where the symbol's fields go ('right' or 'above')."""

    name: str
    prefix: str
    pins: list[SymPin]
    graphics: list[tuple] = field(default_factory=list)
    power: bool = False
    show_pin_names: bool = False
    show_pin_numbers: bool = True
    fields_at: str = "right"
    description: str = ""

    @property
    def lib_id(self) -> str:
        return f"{LIB}:{self.name}"

    def bbox(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of body and pins in library coordinates (mm, y up)."""
        xs, ys = [0.0], [0.0]
        for g in self.graphics:
            if g[0] == "rect":
                xs += [g[1], g[3]]
                ys += [g[2], g[4]]
            elif g[0] == "poly":
                xs += [p[0] for p in g[1]]
                ys += [p[1] for p in g[1]]
            elif g[0] == "circle":
                xs += [g[1] - g[3], g[1] + g[3]]
                ys += [g[2] - g[3], g[2] + g[3]]
        for p in self.pins:
            xs.append(p.x)
            ys.append(p.y)
        return min(xs), min(ys), max(xs), max(ys)


def _two_pin(name, prefix, graphics, n1="1", n2="2", desc=""):
    """A vertical two-terminal symbol: pin n1 on top, n2 below (connection points at ±3.81 mm)."""
    return SymDef(name, prefix, [SymPin(n1, "~", "passive", 0, 3.81, 270, 1.27 if name == "R" else 3.048),
                                 SymPin(n2, "~", "passive", 0, -3.81, 90, 1.27 if name == "R" else 3.048)],
                  graphics, description=desc)


def _box(name, prefix, left, right, bottom, half_w, half_h, desc=""):
    """An IC box: ``left``/``right``/``bottom`` lists of (number, name, type) from the top / from the left."""
    pins = []
    for side, lst in (("l", left), ("r", right)):
        for k, (num, nm, et) in enumerate(lst):
            y = half_h - U * (k + 1)
            pins.append(SymPin(num, nm, et, -half_w - U if side == "l" else half_w + U, y, 0 if side == "l" else 180))
    for k, (num, nm, et) in enumerate(bottom):
        x = -U * (len(bottom) - 1) + 2 * U * k
        pins.append(SymPin(num, nm, et, x, -half_h - U, 90))
    return SymDef(name, prefix, pins, [("rect", -half_w, -half_h, half_w, half_h)], show_pin_names=True,
                  fields_at="above", description=desc)


def symbol_library() -> dict[str, SymDef]:
    """The symbols of the tag board, by name (power symbols included)."""
    lib = {
        "R": _two_pin("R", "R", [("rect", -1.016, -2.54, 1.016, 2.54)], desc="resistor"),
        "C": _two_pin("C", "C", [("poly", [(-2.032, 0.762), (2.032, 0.762)], False),
                                 ("poly", [(-2.032, -0.762), (2.032, -0.762)], False)], desc="capacitor"),
        "Battery_Cell": _two_pin("Battery_Cell", "BT", [("rect", -2.286, 1.524, 2.286, 1.778),
                                                        ("rect", -1.524, 0.762, 1.524, 1.27),
                                                        ("poly", [(0, 1.778), (0, 2.54)], False),
                                                        ("poly", [(0, 0.762), (0, -2.54)], False),
                                                        ("poly", [(0.508, 3.048), (1.524, 3.048)], False),
                                                        ("poly", [(1.016, 3.556), (1.016, 2.54)], False)],
                                 desc="single cell (pin 1 +, pin 2 −)"),
        "D_Schottky": SymDef("D_Schottky", "D", [SymPin("A", "A", "passive", -3.81, 0, 0),
                                                 SymPin("K", "K", "passive", 3.81, 0, 180)],
                             [("poly", [(-1.27, 1.27), (-1.27, -1.27), (1.27, 0), (-1.27, 1.27)], False),
                              ("poly", [(1.905, 1.27), (1.905, 1.016), (1.27, 1.016), (1.27, -1.016),
                                        (0.635, -1.016), (0.635, -1.27)], False)],
                             description="Schottky diode (A anode, K cathode)"),
        "Patch": SymDef("Patch", "AE", [SymPin("1", "~", "passive", 0, -2.54, 90)],
                        [("poly", [(0, 0), (0, 3.81)], False), ("poly", [(-1.905, 3.81), (0, 1.27), (1.905, 3.81),
                                                                         (-1.905, 3.81)], False)],
                        description="microstrip patch antenna (copper on L1)"),
        "CE3520K3": SymDef("CE3520K3", "Q", [SymPin("1", "G", "passive", -5.08, 0, 0),
                                             SymPin("2", "D", "passive", 2.54, 5.08, 270),
                                             SymPin("3", "S", "passive", 2.54, -5.08, 90),
                                             SymPin("4", "S", "passive", 5.08, -5.08, 90)],
                           [("poly", [(-2.54, 0), (-1.27, 0)], False), ("poly", [(-1.27, -1.905), (-1.27, 1.905)], False),
                            ("poly", [(-0.508, -2.54), (-0.508, 2.54)], False),
                            ("poly", [(-0.508, 1.905), (2.54, 1.905), (2.54, 2.54)], False),
                            ("poly", [(-0.508, -1.905), (5.08, -1.905), (5.08, -2.54)], False),
                            ("poly", [(2.54, -1.905), (2.54, -2.54)], False),
                            ("poly", [(-0.508, -1.905), (0.635, -1.397), (0.635, -2.413), (-0.508, -1.905)], True)],
                           description="K-band HJ-FET (depletion mode): 1 G, 2 D, 3 and 4 S"),
        "MountingHole": SymDef("MountingHole", "H", [], [("circle", 0, 0, 1.27)], description="mounting hole"),
        "LTC6906": _box("LTC6906", "U", [("6", "V+", "power_in"), ("3", "DIV", "input"), ("4", "SET", "passive")],
                        [("1", "OUT", "output")], [("2", "GND", "power_in"), ("5", "GRD", "passive")], 7.62, 7.62,
                        "micropower resistor-set oscillator [LTC6906]"),
        "MCP1700": _box("MCP1700", "U", [("3", "VIN", "power_in")], [("2", "VOUT", "power_out")],
                        [("1", "GND", "power_in")], 7.62, 5.08, "low-Iq LDO, SOT-23A [MCP1700]"),
        "Conn_01x02_MP": _box("Conn_01x02_MP", "J", [("1", "1", "passive"), ("2", "2", "passive")],
                              [("MP1", "MP", "passive"), ("MP2", "MP", "passive")], [], 5.08, 3.81,
                              "2-pin connector with two mounting pads"),
        "PWR_FLAG": SymDef("PWR_FLAG", "#FLG", [SymPin("1", "pwr", "power_out", 0, 0, 90, 0)],
                           [("poly", [(0, 0), (0, 1.27), (-1.016, 1.905), (0, 2.54), (1.016, 1.905), (0, 1.27)], False)],
                           power=True, show_pin_numbers=False, description="marks a net as driven (ERC)"),
    }
    for n in POWER_NETS:
        gnd = n == "GND"
        g = ([("poly", [(0, 0), (0, -1.27), (1.27, -1.27), (0, -2.54), (-1.27, -1.27), (0, -1.27)], False)] if gnd else
             [("poly", [(0, 0), (0, 2.54)], False), ("poly", [(-0.762, 1.27), (0, 2.54), (0.762, 1.27)], False)])
        lib[n] = SymDef(n, "#PWR", [SymPin("1", n, "power_in", 0, 0, 270 if gnd else 90, 0, hidden=True)], g,
                        power=True, show_pin_numbers=False, description=f"power symbol: net {n}")
    return lib


def _generic(c) -> SymDef:
    """A box with every pin of a part no symbol above fits (left side, in pin order)."""
    return _box(f"generic_{c.ref}", "".join(ch for ch in c.ref if ch.isalpha()) or "X",
                [(pin, pin, "passive") for pin, _ in c.pins], [], [], 5.08, U * (len(c.pins) + 1) / 2,
                f"{c.description or c.ref}")


def symbol_for(c, lib: dict[str, SymDef]) -> SymDef:
    """The library symbol of a component (its pin numbers must be the footprint's pad numbers)."""
    name = {"patch": "Patch", "switch": "CE3520K3", "hole": "MountingHole", "offboard": "Battery_Cell"}.get(c.kind)
    if name is None:
        key = f"{c.mpn} {c.value}".upper()
        pre = "".join(ch for ch in c.ref if ch.isalpha())
        name = ("LTC6906" if "LTC6906" in key else "MCP1700" if "MCP1700" in key else
                {"R": "R", "C": "C", "D": "D_Schottky", "J": "Conn_01x02_MP"}.get(pre))
    s = lib.get(name) if name else None
    if s is None or sorted(p.number for p in s.pins) != sorted(pin for pin, _ in c.pins):
        s = _generic(c)
        lib[s.name] = s
    return s


# --------------------------------------------------------------------------------------------
# Placement
# --------------------------------------------------------------------------------------------
def _snap(v: float) -> float:
    return round(round(v / U) * U, 4)


def _label_w(text: str) -> float:
    """Approximate width of a label or field text (mm)."""
    return 0.95 * FONT_MM * len(text) + 1.5


@dataclass
class _Sheet:
    """Everything placed on the sheet, in KiCad-neutral form (positions in mm, y down)."""

    symbols: list[dict] = field(default_factory=list)
    wires: list[tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=list)
    labels: list[tuple[str, float, float, float]] = field(default_factory=list)
    no_connects: list[tuple[float, float]] = field(default_factory=list)
    junctions: list[tuple[float, float]] = field(default_factory=list)
    texts: list[tuple[str, float, float, float]] = field(default_factory=list)
    power_points: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    n_power: int = 0
    xmax: float = 0.0
    ymax: float = 0.0

    def grow(self, x: float, y: float) -> None:
        self.xmax, self.ymax = max(self.xmax, x), max(self.ymax, y)


def _pin_end(pos: tuple[float, float], p: SymPin) -> tuple[float, float]:
    return round(pos[0] + p.x, 4), round(pos[1] - p.y, 4)


def _outward(p: SymPin) -> tuple[float, float]:
    """Screen direction (y down) from the pin's connection point away from the body."""
    a = math.radians(p.angle)
    return round(-math.cos(a), 6), round(math.sin(a), 6)


def _dir_angle(d: tuple[float, float]) -> float:
    """Screen direction -> KiCad angle (0 right, 90 up, 180 left, 270 down)."""
    key = (d[0] or 0.0, d[1] or 0.0)  # -0.0 -> 0.0
    return {(1.0, 0.0): 0.0, (0.0, -1.0): 90.0, (-1.0, 0.0): 180.0, (0.0, 1.0): 270.0}[key]


def _power(sh: _Sheet, net: str, pt: tuple[float, float], d: tuple[float, float]) -> None:
    """A power symbol of ``net`` at ``pt``, its graphic pointing along ``d`` (screen)."""
    natural = (0.0, 1.0) if net == "GND" else (0.0, -1.0)
    ang = (_dir_angle(d) - _dir_angle(natural)) % 360
    sh.n_power += 1
    sh.symbols.append({"lib": net, "ref": f"#PWR{sh.n_power:03d}", "value": net, "pos": pt, "angle": ang,
                       "fields": {"Value": (pt[0] + 3.81 * d[0], pt[1] + 3.81 * d[1] + (0.0 if d[1] else -1.27))},
                       "in_bom": False, "on_board": True})
    sh.power_points.setdefault(net, []).append((pt, d))
    sh.grow(pt[0] + 5, pt[1] + 5)


def _attach(sh: _Sheet, pos, p: SymPin, net: str) -> None:
    """Wire stub + label / power symbol / no-connect flag at one pin."""
    e = _pin_end(pos, p)
    if not net:
        sh.no_connects.append(e)
        return
    d = _outward(p)
    s = (round(e[0] + STUB_MM * d[0], 4), round(e[1] + STUB_MM * d[1], 4))
    sh.wires.append((e, s))
    if net in POWER_NETS:
        _power(sh, net, s, d)
    else:
        sh.labels.append((net, s[0], s[1], _dir_angle(d)))
        sh.grow(s[0] + (_label_w(net) if d[0] > 0 else 0), s[1] + 2)


def _place(sh: _Sheet, c, s: SymDef, pos: tuple[float, float], *, wire_pins: bool = True) -> None:
    """Place a component's symbol at ``pos`` with its fields; attach every pin (``wire_pins``)."""
    x0, y0, x1, y1 = s.bbox()
    if s.fields_at == "above":
        f = {"Reference": (pos[0] + x0 + U, pos[1] - y1 - 3.81), "Value": (pos[0] + x0 + U, pos[1] - y1 - 1.27)}
    else:
        f = {"Reference": (pos[0] + max(x1, 1.27) + 1.27, pos[1] - 1.27),
             "Value": (pos[0] + max(x1, 1.27) + 1.27, pos[1] + 1.27)}
    sh.symbols.append({"lib": s.name, "comp": c, "ref": c.ref, "value": c.value, "pos": pos, "angle": 0.0,
                       "fields": f, "in_bom": c.in_bom, "on_board": c.on_board})
    sh.grow(pos[0] + x1 + _label_w(c.value) + 3, pos[1] - y0 + 3)
    if wire_pins:
        nets = dict(c.pins)
        for p in s.pins:
            _attach(sh, pos, p, nets[p.number])


def _extent(s: SymDef, c) -> tuple[float, float, float, float]:
    """(left, up, right, down) reach of a placed symbol with its stubs, labels and fields from its position (mm)."""
    x0, y0, x1, y1 = s.bbox()
    left, right, up, down = -x0, x1 + _label_w(c.value) + 2.54, y1 + (5.08 if s.fields_at == "above" else 0), -y0
    nets = dict(c.pins)
    for p in s.pins:
        d = _outward(p)
        reach = STUB_MM + (5.08 if nets.get(p.number) in POWER_NETS else _label_w(nets.get(p.number, "")))
        if d[0] < 0:
            left = max(left, -p.x + reach)
        elif d[0] > 0:
            right = max(right, p.x + reach)
        elif d[1] < 0:
            up = max(up, p.y + reach)
        else:
            down = max(down, -p.y + reach)
    return left, up, right, down


GROUPS = (("Power: cell on J1, LDO U1 (when the supply is below the cell voltage)", ("BT1", "J1", "C1", "U1", "C2")),
          ("Oscillator: LTC6906, R_SET, DIV strap (a DNP position is marked), decoupling", ("U2", "R1", "R2", "R3", "C3")),
          ("Gate drive: coupling capacitor, Schottky clamp, bleed resistor onto the gate net",
           ("C4", "D1", "R4")))


def _layout(comps, pixel_xy: dict[str, tuple[float, float]], lib: dict[str, SymDef], notes) -> _Sheet:
    sh = _Sheet()
    x_org, y_org = 25.4, 38.1
    # the switch cells, in the pixels' board positions (top view): patch above its switch
    sw = {c.pixel: c for c in comps if c.kind == "switch"}
    ae = {c.pixel: c for c in comps if c.kind == "patch"}
    cell_w, cell_h = 12 * U, 11 * U
    px = [p for p in sw if p in ae and p in pixel_xy]
    placed: set[str] = set()
    if px:
        xs = sorted({round(pixel_xy[p][0] * 4e3) for p in px})
        ys = sorted({round(pixel_xy[p][1] * 4e3) for p in px}, reverse=True)
        sh.texts.append((f"Pixel switch cells ({len(px)}), placed as the pixels sit on the board (top view): "
                         "patch AE on the switch's drain, gate on the gate net, sources to ground", x_org, y_org - 7.62, 0))
        for p in px:
            col, row = xs.index(round(pixel_xy[p][0] * 4e3)), ys.index(round(pixel_xy[p][1] * 4e3))
            cx, cy = _snap(x_org + col * cell_w + 6 * U), _snap(y_org + row * cell_h + 6 * U)
            q, a = sw[p], ae[p]
            sq, sa = symbol_for(q, lib), symbol_for(a, lib)
            _place(sh, q, sq, (cx, cy), wire_pins=False)
            nets = dict(q.pins)
            pins = {pp.number: pp for pp in sq.pins}
            if set(pins) == {"1", "2", "3", "4"} and sa.name == "Patch" and nets["3"] == nets["4"]:
                d_end = _pin_end((cx, cy), pins["2"])
                apos = (d_end[0], _snap(d_end[1] - U - (-sa.pins[0].y)))
                _place(sh, a, sa, apos, wire_pins=False)
                a_end = _pin_end(apos, sa.pins[0])
                sh.wires.append((a_end, d_end))
                if dict(a.pins)["1"] != nets["2"]:  # never: the patch and the drain are one net
                    raise ValueError(f"schematic: {a.ref} and {q.ref} drain are on different nets")
                sh.labels.append((nets["2"], d_end[0], d_end[1], 0.0))
                s3, s4 = _pin_end((cx, cy), pins["3"]), _pin_end((cx, cy), pins["4"])
                sh.wires.append((s3, s4))
                g = (s3[0], round(s3[1] + STUB_MM, 4))
                sh.wires.append((s3, g))
                sh.junctions.append(s3)
                _power(sh, nets["3"], g, (0.0, 1.0)) if nets["3"] in POWER_NETS else sh.labels.append(
                    (nets["3"], g[0], g[1], 270.0))
                _attach(sh, (cx, cy), pins["1"], nets["1"])
            else:  # a switch or patch of another shape: every pin on its own label
                _place(sh, a, sa, (cx, _snap(cy - 4 * U)))
                for pp in sq.pins:
                    _attach(sh, (cx, cy), pp, nets[pp.number])
            placed |= {q.ref, a.ref}
        sh.grow(x_org + len(xs) * cell_w, y_org + len(ys) * cell_h)
    # the support circuit: functional groups in rows right of the cells
    rest = [c for c in comps if c.ref not in placed]
    by_ref = {c.ref: c for c in rest}
    groups = [(t, [by_ref[r] for r in refs if r in by_ref]) for t, refs in GROUPS]
    grouped = {c.ref for _, cs in groups for c in cs}
    holes = [c for c in rest if c.kind == "hole"]
    others = [c for c in rest if c.ref not in grouped and c.kind != "hole"]
    if others:
        groups.append(("Other parts", others))
    if holes:
        groups.append(("Mounting holes (no connection)", holes))
    gx = _snap(max(sh.xmax, x_org) + 4 * U) if px else x_org
    gy = y_org
    for title, cs in groups:
        if not cs:
            continue
        sh.texts.append((title, gx, gy - 2.54, 0))
        ext = [(_extent(symbol_for(c, lib), c), c) for c in cs]
        up = max(e[1] for e, _ in ext)
        down = max(e[3] for e, _ in ext)
        x = gx
        y = _snap(gy + up + 2.54)
        for (left, _, right, _), c in ext:
            pos = (_snap(x + left + 1.27), y)
            _place(sh, c, symbol_for(c, lib), pos)
            x = pos[0] + right + 2.54
        sh.grow(x, y + down)
        gy = _snap(y + down + 5 * U)
    # PWR_FLAG on every power net that no power-output pin drives: a power symbol and the flag, side by side
    driven = set()
    for sym in sh.symbols:
        c = sym.get("comp")
        if c is None:
            continue
        nets = dict(c.pins)
        driven |= {nets[p.number] for p in lib[sym["lib"]].pins if p.etype == "power_out" and nets.get(p.number)}
    flags = [n for n in sorted(sh.power_points) if n not in driven]
    if flags:
        sh.texts.append(("Power flags (ERC): these nets are driven by the cell", gx, gy - 2.54, 0))
        for k, net in enumerate(flags):
            pt = (_snap(gx + 5.08 + 15.24 * k), _snap(gy + 7.62))
            d = (0.0, 1.0) if net == "GND" else (0.0, -1.0)
            _power(sh, net, pt, d)
            sh.symbols.append({"lib": "PWR_FLAG", "ref": f"#FLG{k + 1:02d}", "value": "PWR_FLAG", "pos": pt,
                               "angle": 0.0 if net == "GND" else 180.0,
                               "fields": {"Value": (pt[0] + 1.27, pt[1] - 4.5 * d[1])}, "in_bom": False, "on_board": True})
        gy = _snap(gy + 11 * U)
    if notes:
        lines = [ln for n in notes for ln in textwrap.wrap(n, 90, initial_indent="• ", subsequent_indent="  ")]
        sh.texts.append(("Circuit notes:\n" + "\n".join(lines), gx, gy, 0))
        sh.grow(gx + 0.8 * FONT_MM * max(len(ln) for ln in lines), gy + 2.2 * (len(lines) + 2))
    return sh


# --------------------------------------------------------------------------------------------
# Writing (kiutils)
# --------------------------------------------------------------------------------------------
_PAPERS = (("A4", 297, 210), ("A3", 420, 297), ("A2", 594, 420), ("A1", 841, 594), ("A0", 1189, 841))


def _kiutils_symbol(s: SymDef, nickname: str | None = LIB):
    from kiutils.items.common import Effects, Fill, Font, Position, Property, Stroke
    from kiutils.items.syitems import SyCircle, SyPolyLine, SyRect
    from kiutils.symbol import Symbol, SymbolPin

    def eff(hide=False):
        return Effects(font=Font(height=FONT_MM, width=FONT_MM), hide=hide)

    sym = Symbol(libraryNickname=nickname, entryName=s.name, inBom=True, onBoard=True,
                 isPower=s.power, hidePinNumbers=not s.show_pin_numbers, pinNames=True,
                 pinNamesHide=not s.show_pin_names, pinNamesOffset=0.254 if s.show_pin_names else 0)
    sym.properties = [Property(key="Reference", value=s.prefix, id=0, position=Position(0, 5.08, 0), effects=eff(s.power)),
                      Property(key="Value", value=s.name, id=1, position=Position(0, -5.08, 0), effects=eff()),
                      Property(key="Footprint", value="", id=2, position=Position(0, 0, 0), effects=eff(True)),
                      Property(key="Datasheet", value="", id=3, position=Position(0, 0, 0), effects=eff(True)),
                      Property(key="ki_description", value=s.description, id=4, position=Position(0, 0, 0),
                               effects=eff(True))]
    body = Symbol(entryName=s.name, unitId=0, styleId=1)
    for g in s.graphics:
        st = Stroke(width=0.254 if not s.power else 0, type="default")
        if g[0] == "rect":
            body.graphicItems.append(SyRect(start=Position(g[1], g[4]), end=Position(g[3], g[2]), stroke=st,
                                            fill=Fill(type="background")))
        elif g[0] == "poly":
            body.graphicItems.append(SyPolyLine(points=[Position(x, y) for x, y in g[1]], stroke=st,
                                                fill=Fill(type="outline" if g[2] else "none")))
        elif g[0] == "circle":
            body.graphicItems.append(SyCircle(center=Position(g[1], g[2]), radius=g[3], stroke=st,
                                              fill=Fill(type="none")))
    pins = Symbol(entryName=s.name, unitId=1, styleId=1)
    for p in s.pins:
        pins.pins.append(SymbolPin(electricalType=p.etype, graphicalStyle="line", position=Position(p.x, p.y, p.angle),
                                   length=p.length, name=p.name, number=p.number, hide=p.hidden,
                                   nameEffects=eff(), numberEffects=eff()))
    sym.units = [body, pins]
    return sym


def write_schematic(comps, path: str | Path, *, root_uuid: str, symbol_uuid, pixel_xy: dict, title: str = "tag board",
                    comments: tuple[str, ...] = (), notes: tuple[str, ...] = ()) -> Path:
    """Write the board's schematic.

    Parameters
    ----------
    comps : list of pixel_array.kicad.Component
        Every part, as on the PCB (:func:`pixel_array.kicad.components`).
    path : str or Path
        The ``.kicad_sch`` file.
    root_uuid : str
        The sheet's uuid (the project's ``sheets`` entry).
    symbol_uuid : callable
        Reference -> symbol uuid (the PCB footprint's path is ``/`` + this).
    pixel_xy : dict
        Pixel id -> board position (m): the switch cells follow it.
    title : str
        Title block.
    comments : tuple of str
        Title-block comments (at most 4).
    notes : tuple of str
        Circuit notes written on the sheet (computed numbers, e.g. the gate-drive levels).

    Returns
    -------
    Path
    """
    from kiutils.items.common import Effects, Font, Justify, PageSettings, Position, Property, TitleBlock
    from kiutils.items.schitems import (Connection, HierarchicalSheetInstance, Junction, LocalLabel, NoConnect,
                                        SchematicSymbol, SymbolInstance, Text)
    from kiutils.schematic import Schematic

    from .kicad import _uid

    def _pos(x, y, angle=None):
        return Position(round(x, 4), round(y, 4), angle)

    lib = symbol_library()
    sh = _layout(comps, pixel_xy, lib, notes)
    sch = Schematic(version=SCH_VERSION, generator="eeschema")
    sch.uuid = root_uuid
    w, h = sh.xmax, sh.ymax
    # the smallest sheet whose frame (10 mm) holds the drawing clear of the title block (110 x 35 mm, lower right)
    paper = next((PageSettings(paperSize=n) for n, pw, ph in _PAPERS if (w + 12.7 <= pw and h + 45 <= ph)
                  or (w + 120 <= pw and h + 12.7 <= ph)), None)
    sch.paper = paper or PageSettings(paperSize="User", width=math.ceil((w + 12.7) / 10) * 10,
                                      height=math.ceil((h + 45) / 10) * 10)
    sch.titleBlock = TitleBlock(title=title, comments={k + 1: c for k, c in enumerate(comments[:4])})
    used = []
    for sym in sh.symbols:
        if sym["lib"] not in used:
            used.append(sym["lib"])
    sch.libSymbols = [_kiutils_symbol(lib[n]) for n in used]

    def eff(hide=False, justify=None):
        return Effects(font=Font(height=FONT_MM, width=FONT_MM), hide=hide,
                       justify=Justify(horizontally=justify) if justify else Justify())

    for sym in sh.symbols:
        s = lib[sym["lib"]]
        c = sym.get("comp")
        ref = sym["ref"]
        uid = symbol_uuid(ref) if c is not None else _uid("sch", "power", ref)
        x, y = sym["pos"]
        ss = SchematicSymbol(libraryNickname=LIB, entryName=s.name,
                             position=_pos(x, y, sym["angle"]), unit=1, inBom=sym["in_bom"], onBoard=sym["on_board"],
                             uuid=uid)
        f = sym["fields"]
        rp = f.get("Reference", (x, y - 3.81))
        vp = f.get("Value", (x, y + 3.81))
        props = [Property(key="Reference", value=ref, id=0, position=_pos(*rp, 0), effects=eff(s.power, "left")),
                 Property(key="Value", value=sym["value"], id=1, position=_pos(*vp, 0), effects=eff(False, "left")),
                 Property(key="Footprint", value=c.lib if c else "", id=2, position=_pos(x, y, 0), effects=eff(True)),
                 Property(key="Datasheet", value="", id=3, position=_pos(x, y, 0), effects=eff(True))]
        if c is not None:
            extra = [("MPN", c.mpn), ("Manufacturer", c.manufacturer), ("Description", c.description)]
            if c.in_bom:
                extra.append(("Fitted", ("yes" if c.on_board else "yes (off board)") if c.fitted else "no (DNP)"))
            if c.pixel:
                extra.append(("Pixel", c.pixel))
            for k, (key, val) in enumerate(extra):
                props.append(Property(key=key, value=val, id=4 + k, position=_pos(x, y, 0), effects=eff(True)))
        ss.properties = props
        ss.pins = {p.number: _uid("sch", "pin", ref, p.number) for p in s.pins}
        sch.schematicSymbols.append(ss)
        sch.symbolInstances.append(SymbolInstance(path=f"/{uid}", reference=ref, unit=1, value=sym["value"],
                                                  footprint=c.lib if c else ""))
    for k, (a, b) in enumerate(sh.wires):
        sch.graphicalItems.append(Connection(type="wire", points=[_pos(*a), _pos(*b)], uuid=_uid("sch", "w", k)))
    for k, pt in enumerate(sh.junctions):
        sch.junctions.append(Junction(position=_pos(*pt), diameter=0, uuid=_uid("sch", "j", k)))
    for k, pt in enumerate(sh.no_connects):
        sch.noConnects.append(NoConnect(position=_pos(*pt), uuid=_uid("sch", "nc", k)))
    for k, (net, x, y, ang) in enumerate(sh.labels):
        sch.labels.append(LocalLabel(text=net, position=_pos(x, y, ang), uuid=_uid("sch", "l", k),
                                     effects=eff(False, "right" if ang in (180.0, 270.0) else "left")))
    for k, (t, x, y, ang) in enumerate(sh.texts):
        sch.texts.append(Text(text=t.replace("\n", "\\n"), position=_pos(x, y, ang), uuid=_uid("sch", "t", k),
                              effects=eff(False, "left")))  # KiCad 6 reads newlines in a text as "\n" only
    sch.sheetInstances = [HierarchicalSheetInstance(instancePath="/", page="1")]
    out = Path(path)
    out.write_text(sch.to_sexpr(), encoding="utf-8")
    return out


def write_symbol_library(comps, out_dir: str | Path) -> dict[str, Path]:
    """The project's own symbol library: ``tagdesign.kicad_sym`` and the ``sym-lib-table`` that names it.

    The same symbols as the schematic's ``lib_symbols`` (power symbols included), so that KiCad finds the
    library every symbol names (ERC: no "library not in the configuration" warning) and the symbol editor
    can open them.

    Parameters
    ----------
    comps : list of pixel_array.kicad.Component
    out_dir : str or Path
        The project directory.

    Returns
    -------
    dict
        ``sym_lib`` and ``sym_lib_table`` paths.
    """
    from kiutils.symbol import SymbolLib

    lib = symbol_library()
    names = list(lib)
    for c in comps:
        s = symbol_for(c, lib)
        if s.name not in names:
            names.append(s.name)
    sl = SymbolLib(version=SYM_LIB_VERSION, generator="kicad_symbol_editor")
    sl.symbols = [_kiutils_symbol(lib[n], nickname=None) for n in names]
    d = Path(out_dir)
    p = d / f"{LIB}.kicad_sym"
    p.write_text(sl.to_sexpr(), encoding="utf-8")
    t = d / "sym-lib-table"
    t.write_text(f'(sym_lib_table\n  (lib (name "{LIB}")(type "KiCad")(uri "${{KIPRJMOD}}/{LIB}.kicad_sym")(options "")'
                 '(descr "tagdesign: the tag board\'s symbols"))\n)\n', encoding="utf-8")
    return {"sym_lib": p, "sym_lib_table": t}
