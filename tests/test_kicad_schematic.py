"""The board's KiCad 6 schematic, read back with a plain S-expression parser written here (not kiutils, which
wrote it) and compared with the PCB (read with kiutils) and the BOM CSV: the same parts, fields and nets."""

from __future__ import annotations

import csv
import json
import os
import re
import shutil
import subprocess
import time

import pytest

from lens.cad import MOUNTING_HOLE_DIAMETER_M, mounting_hole_positions
from pixel_array import board, circuit, grid, patch, switch

F_HZ = 24e9


def _layout():
    pt = patch.square_patch(F_HZ, 3.66, 0.508e-3, 0.0037)
    st = switch.quarter_wave_stub(F_HZ, 3.66, 0.254e-3, 0.0037)
    g = grid.grid_by_count(7.35e-3, 29)
    return board.board_layout(g.ids, g.xy_m, pt, st, mounting_holes_xy_m=mounting_hole_positions(74.6e-3, 60e-3),
                              mounting_hole_diameter_m=MOUNTING_HOLE_DIAMETER_M)


@pytest.fixture(scope="module", params=[(1.8, 1), (3.0, 10)], ids=["ldo-div1", "cell-div10"])
def project(request, tmp_path_factory):
    """The paper's board written as a KiCad project and a BOM: with the 1.8 V LDO and DIV to GND, and straight from
    the 3 V cell (no U1/C2, VBAT is the supply) with DIV to V+ (R2 DNP)."""
    from pixel_array import kicad

    supply_v, n = request.param
    lay = _layout()
    c = circuit.tag_circuit(lay, r_set_ohm=402e3, divider_n=n, supply_v=supply_v)
    out = tmp_path_factory.mktemp("kicad")
    t0 = time.perf_counter()
    files = kicad.write_kicad_project(lay, c, out, name="tag")
    dt = time.perf_counter() - t0
    bom = circuit.write_bom(c, out / "bom.csv")
    return files, bom, c, dt


# --------------------------------------------------------------------------------------------
# An independent S-expression reader
# --------------------------------------------------------------------------------------------
_TOKEN = re.compile(r'\s*(?:(\()|(\))|"((?:[^"\\]|\\.)*)"|([^\s()"]+))', re.S)


class Q(str):
    """A quoted string (distinguished from a bare atom)."""


def parse_sexpr(text: str):
    stack, cur, pos = [], None, 0
    text = text.rstrip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        assert m, f"unparseable at {pos}: {text[pos:pos + 40]!r}"
        pos = m.end()
        if m.group(1):
            stack.append([])
        elif m.group(2):
            assert stack, f"unbalanced ')' at {pos}"
            cur = stack.pop()
            if stack:
                stack[-1].append(cur)
            else:
                assert pos == len(text), "text after the top-level expression"
                return cur
        elif m.group(3) is not None:
            stack[-1].append(Q(re.sub(r"\\(.)", lambda mm: {"n": "\n"}.get(mm.group(1), mm.group(1)), m.group(3))))
        else:
            stack[-1].append(m.group(4))
    raise AssertionError("unbalanced '(': the file ends inside an expression")


def kids(node, name):
    return [x for x in node[1:] if isinstance(x, list) and x and x[0] == name]


def one(node, name):
    k = kids(node, name)
    assert len(k) == 1, (name, node[:2])
    return k[0]


def read_schematic(path):
    """Symbols (ref -> dict of fields, lib, flags) and nets (name -> {(ref, pin)}) of a flat KiCad 6 schematic.

    Connectivity as KiCad resolves it for this kind of sheet: pin connection points, wire end points, label anchors,
    no-connect marks and power-symbol pins that coincide are one node; a wire joins its two ends; a node's net is
    named by its labels and power symbols (each node must carry exactly one name).
    """
    root = parse_sexpr(path.read_text(encoding="utf-8"))
    assert root[0] == "kicad_sch"
    libs = {}
    for s in one(root, "lib_symbols")[1:]:
        pins = []
        for unit in kids(s, "symbol"):
            for p in kids(unit, "pin"):
                at = one(p, "at")
                pins.append((str(one(p, "number")[1]), p[1], float(at[1]), float(at[2])))
        libs[str(s[1])] = {"pins": pins, "power": bool(kids(s, "power"))}
    parent = {}

    def node(pt):
        k = (round(float(pt[0]), 3), round(float(pt[1]), 3))
        parent.setdefault(k, k)
        return k

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    def union(a, b):
        parent[find(a)] = find(b)

    symbols, pin_nodes, names, no_connect = {}, {}, [], set()
    for s in kids(root, "symbol"):
        lib_id = str(one(s, "lib_id")[1])
        at = one(s, "at")
        x, y, ang = float(at[1]), float(at[2]), float(at[3]) if len(at) > 3 else 0.0
        props = {str(p[1]): str(p[2]) for p in kids(s, "property")}
        lib = libs[lib_id]
        ref = props["Reference"]
        symbols[ref] = {"lib": lib_id, "props": props, "uuid": str(one(s, "uuid")[1]), "power": lib["power"],
                        "in_bom": one(s, "in_bom")[1] == "yes", "on_board": one(s, "on_board")[1] == "yes",
                        "pins": [p[0] for p in lib["pins"]], "etypes": {p[0]: p[1] for p in lib["pins"]}}
        for num, _, px, py in lib["pins"]:
            if (px, py) != (0.0, 0.0):
                assert ang == 0 and not kids(s, "mirror"), f"{ref}: rotated symbols only with their pins at the origin"
            n = node((x + px, y - py))
            pin_nodes[(ref, num)] = n
            if lib["power"] and lib["pins"][0][1] == "power_in":
                names.append((n, props["Value"]))
    segments = []
    for w in kids(root, "wire"):
        a, b = [node(xy[1:3]) for xy in kids(one(w, "pts"), "xy")]
        union(a, b)
        segments.append((a, b))
    for lab in kids(root, "label"):
        at = one(lab, "at")
        names.append((node(at[1:3]), str(lab[1])))
    for nc in kids(root, "no_connect"):
        no_connect.add(node(one(nc, "at")[1:3]))
    assert not kids(root, "global_label") and not kids(root, "hierarchical_label") and not kids(root, "sheet")
    # nothing touches a wire between its ends (KiCad would join it there; this reader would not)
    for k in parent:
        for a, b in segments:
            if k in (a, b):
                continue
            if (a[0] == b[0] == k[0] and min(a[1], b[1]) < k[1] < max(a[1], b[1])) or (
                    a[1] == b[1] == k[1] and min(a[0], b[0]) < k[0] < max(a[0], b[0])):
                raise AssertionError(f"{k} lies inside the wire {a}-{b}")
    cluster_names = {}
    for n, name in names:
        cluster_names.setdefault(find(n), set()).add(name)
    for r, ns in cluster_names.items():
        assert len(ns) == 1, f"one node carries several net names: {ns}"
    nets, unconnected = {}, set()
    for (ref, num), n in pin_nodes.items():
        r = find(n)
        if r in cluster_names:
            nets.setdefault(next(iter(cluster_names[r])), set()).add((ref, num))
        else:
            unconnected.add((ref, num, n in no_connect))
    return root, symbols, nets, unconnected


def read_pcb(path):
    from kiutils.board import Board

    b = Board.from_file(str(path))
    fps, nets = {}, {}
    for fp in b.footprints:
        ref = fp.properties.get("Reference") or next(t.text for t in fp.graphicItems if getattr(t, "type", "") == "reference")
        val = next(t.text for t in fp.graphicItems if getattr(t, "type", "") == "value")
        fps[ref] = {"value": val, "lib": fp.libId, "path": fp.path, "pads": {p.number for p in fp.pads if p.number}}
        for p in fp.pads:
            if p.number:
                nets.setdefault(p.net.name if p.net else "", set()).add((ref, p.number))
    return fps, nets


# --------------------------------------------------------------------------------------------
def test_schematic_file_is_kicad6(project):
    files, _, _, dt = project
    text = files["sch"].read_text(encoding="utf-8")
    assert files["sch"].parent == files["pcb"].parent and files["sch"].stem == files["pcb"].stem
    m = re.match(r"\(kicad_sch \(version (\d{8})\) \(generator eeschema\)", text)
    assert m and 20211014 <= int(m.group(1)) <= 20211123, text[:80]  # KiCad 6.0 writes 20211123; KiCad 7 20230121
    assert "(dnp" not in text and "(instances" not in text and "exclude_from_sim" not in text  # KiCad 7/8 tokens
    root = parse_sexpr(text)
    libs = {str(s[1]) for s in one(root, "lib_symbols")[1:]}
    used = {str(one(s, "lib_id")[1]) for s in kids(root, "symbol")}
    assert used == libs  # every symbol embedded, none missing, none unused
    # KiCad 6 takes the references from symbol_instances: one per symbol, with the symbol's own fields
    inst = {str(p[1]): {k: str(one(p, k)[1]) for k in ("reference", "value", "footprint")}
            for p in kids(one(root, "symbol_instances"), "path")}
    for s in kids(root, "symbol"):
        props = {str(p[1]): str(p[2]) for p in kids(s, "property")}
        i = inst.pop("/" + str(one(s, "uuid")[1]))
        assert (i["reference"], i["value"], i["footprint"]) == (props["Reference"], props["Value"], props["Footprint"])
        for p in kids(s, "property"):
            assert len(one(p, "at")) == 4, p[:3]  # KiCad 6 needs the angle of every field
    assert not inst
    pro = json.loads(files["pro"].read_text())
    assert pro["sheets"] == [[str(one(root, "uuid")[1]), ""]]
    # the project's own library holds the same symbols (same pins), and its table names it (ERC finds every library)
    table = parse_sexpr(files["sym_lib_table"].read_text())
    (entry,) = kids(table, "lib")
    assert str(one(entry, "name")[1]) == "tagdesign" and str(one(entry, "uri")[1]) == "${KIPRJMOD}/tagdesign.kicad_sym"
    assert files["sym_lib"].parent == files["sch"].parent and files["sym_lib"].name == "tagdesign.kicad_sym"
    slib = parse_sexpr(files["sym_lib"].read_text())
    assert slib[0] == "kicad_symbol_lib" and one(slib, "version")[1] == "20211014"

    def pins(sym):
        return sorted((str(one(p, "number")[1]), p[1], tuple(one(p, "at")[1:])) for u in kids(sym, "symbol")
                      for p in kids(u, "pin"))

    in_lib = {str(s[1]): pins(s) for s in kids(slib, "symbol")}
    for s in one(root, "lib_symbols")[1:]:
        nick, name = str(s[1]).split(":")
        assert nick == "tagdesign" and in_lib[name] == pins(s), name
    assert dt < 1.0  # PCB + schematic + project


def test_schematic_nets_equal_the_pcb_pads(project):
    files, _, c, _ = project
    _, symbols, nets, unconnected = read_schematic(files["sch"])
    fps, pcb_nets = read_pcb(files["pcb"])
    on_board = {r for r, s in symbols.items() if s["on_board"] and not r.startswith("#")}
    assert on_board == set(fps)
    sch_nets = {n: {rp for rp in m if rp[0] in on_board} for n, m in nets.items()}
    sch_nets = {n: m for n, m in sch_nets.items() if m}
    no_net = pcb_nets.pop("", set())
    assert sch_nets == pcb_nets
    # the pads on no net (the connector's mounting pads) are exactly the pins marked no-connect
    assert {(r, p) for r, p, nc in unconnected} == no_net and all(nc for _, _, nc in unconnected) and no_net
    for ref, fp in fps.items():  # every pad is a pin of the symbol and back; KiCad links them by the path
        assert set(symbols[ref]["pins"]) == fp["pads"], ref
        assert fp["path"] == "/" + symbols[ref]["uuid"]
    vdd = "VDD" if c.info["regulator"] else "VBAT"
    assert ("U2", "6") in nets[vdd] and ("U2", "5") in nets["GND"] and len(nets["GATE"]) == 29 + 3
    assert nets["VBAT"] >= {("BT1", "1"), ("J1", "1")} and ("BT1", "2") in nets["GND"]  # the cell, off the board


def test_netlist_csv_equals_the_pcb_pads(project, tmp_path):
    """netlist.csv names the PCB's own pad numbers on the PCB's nets (it named the switch pins G/D/S before)."""
    import csv

    from pixel_array.fab_package import write_netlist

    files, _, c, _ = project
    fps, pcb_nets = read_pcb(files["pcb"])
    pcb_nets.pop("", None)
    rows = list(csv.DictReader(open(write_netlist(_layout(), c, tmp_path / "netlist.csv"), encoding="utf-8")))
    got: dict = {}
    for r in rows:
        got.setdefault(r["Net"], set()).add((r["Reference"], r["Pin"]))
    assert got == pcb_nets
    fn = {(r["Reference"], r["Pin"]): r["Pin function"] for r in rows}
    assert fn[("Q1", "1")] == "gate" and fn[("Q1", "2")] == "drain" and fn[("Q1", "3")] == fn[("Q1", "4")] == "source"
    assert ("Q1", "1") in got["GATE"] and ("Q1", "3") in got["GND"] and ("Q1", "4") in got["GND"]


def test_schematic_fields_equal_the_bom_and_pcb(project):
    files, bom, c, _ = project
    _, symbols, _, _ = read_schematic(files["sch"])
    fps, _ = read_pcb(files["pcb"])
    parts = {r: s for r, s in symbols.items() if not r.startswith("#")}
    for ref, fp in fps.items():
        assert parts[ref]["props"]["Value"] == fp["value"] and parts[ref]["props"]["Footprint"] == fp["lib"], ref
    rows = list(csv.DictReader(open(bom, encoding="utf-8")))
    bom_refs = {r: row for row in rows for r in row["References"].split()}
    assert {r for r, s in parts.items() if s["in_bom"]} == set(bom_refs)
    for ref, row in bom_refs.items():
        p = parts[ref]["props"]
        assert p["MPN"] == row["MPN"] and p["Manufacturer"] == row["Manufacturer"], ref
        assert p["Value"].removesuffix(" (DNP)") == row["Value"] and p["Fitted"] == row["Fitted"], ref
        assert p["Value"].endswith(" (DNP)") == (row["Fitted"] == "no (DNP)"), ref
    assert not parts["BT1"]["on_board"] and parts["BT1"]["in_bom"]
    dnp = "R3" if c.info["divider_n"] == 1 else "R2"
    assert parts[dnp]["props"]["Fitted"] == "no (DNP)"
    assert {r for r in parts if r.startswith("U")} == ({"U1", "U2"} if c.info["regulator"] else {"U2"})


def test_schematic_passes_the_basic_electrical_rules(project):
    """What KiCad's ERC checks first: every pin connected or marked, every power input driven by one power output."""
    files, _, _, _ = project
    _, symbols, nets, unconnected = read_schematic(files["sch"])
    assert all(nc for _, _, nc in unconnected)
    for name, members in nets.items():
        types = [symbols[r]["etypes"][p] for r, p in members]
        assert len(members) >= 2, name
        if "power_in" in types:
            assert types.count("power_out") == 1, (name, types)  # a PWR_FLAG or the LDO's VOUT, never both
        assert types.count("output") + types.count("power_out") <= 1, (name, types)


def _xdo(env, *args):
    return subprocess.run(["xdotool", *args], env=env, capture_output=True, text=True, timeout=30).stdout


def _titles(env):
    return _xdo(env, "search", "--name", ".", "getwindowname", "%@")


def _wait_for(env, pred, tries=60):
    for _ in range(tries):
        time.sleep(0.5)
        t = _titles(env)
        if "Configure KiCad Settings" in t:  # first start: take the defaults
            _xdo(env, "key", "Return")
        if pred(t):
            return t
    return _titles(env)


@pytest.mark.skipif(os.environ.get("TAGDESIGN_KICAD_GUI") != "1" or not all(
    shutil.which(x) for x in ("eeschema", "Xvfb", "xdotool")), reason="set TAGDESIGN_KICAD_GUI=1 with KiCad 6, Xvfb "
                    "and xdotool installed to have eeschema itself open the schematic and run its ERC (~15 s)")
def test_eeschema_opens_the_schematic_and_its_erc_is_clean(project, tmp_path):
    """KiCad 6 has no command line for schematics: open the file in eeschema on a virtual display, read the window
    titles (a load error shows an 'Error' dialog and '[no schematic loaded]'), run the ERC from its dialog and save
    its report through the dialog's Save button (found from the dialog's geometry)."""
    files = project[0]
    home = tmp_path / "home"
    (home / ".config/kicad/6.0").mkdir(parents=True)
    (home / ".config/kicad/6.0/sym-lib-table").write_text("(sym_lib_table)\n")  # only the project's own library
    (home / ".config/kicad/6.0/fp-lib-table").write_text("(fp_lib_table)\n")
    disp = ":%d" % (90 + os.getpid() % 100)
    env = dict(os.environ, DISPLAY=disp, HOME=str(home))
    xvfb = subprocess.Popen(["Xvfb", disp, "-screen", "0", "1600x1200x24"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    ee = None
    rpt = tmp_path / "erc.rpt"
    try:
        time.sleep(1.0)
        ee = subprocess.Popen(["eeschema", str(files["sch"])], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
        titles = _wait_for(env, lambda t: "Schematic Editor" in t and "Loading" not in t)
        time.sleep(1.0)
        titles = _titles(env)
        assert "tag [" in titles and "— Schematic Editor" in titles, titles
        assert "Error" not in titles and "no schematic loaded" not in titles, titles
        _xdo(env, "key", "alt+i")                  # Inspect > Electrical Rules Checker
        time.sleep(0.7)
        _xdo(env, "key", "Return")
        _wait_for(env, lambda t: "Electrical Rules Checker" in t, 20)
        _xdo(env, "key", "Return")                 # Run ERC is the dialog's default button
        time.sleep(4.0)
        win = _xdo(env, "search", "--name", "Electrical Rules Checker").split()[0]
        geo = _xdo(env, "getwindowgeometry", win)
        (x, y), (w, h) = [tuple(map(int, m)) for m in re.findall(r"(\d+)[,x](\d+)", geo)[:2]]
        _xdo(env, "mousemove", str(x + w - 62), str(y + h - 77), "click", "1")  # Save...
        _wait_for(env, lambda t: "Save Report to File" in t, 20)
        _xdo(env, "key", "ctrl+a")
        _xdo(env, "type", "--delay", "10", str(rpt))
        _xdo(env, "key", "Return")
        for _ in range(20):
            if rpt.exists() and "ERC messages" in rpt.read_text():
                break
            time.sleep(0.5)
        text = rpt.read_text()
        assert re.search(r"ERC messages: 0\s+Errors 0\s+Warnings 0", text), text
    finally:
        for p in (ee, xvfb):
            if p is not None:
                p.terminate()
                p.wait(timeout=10)
