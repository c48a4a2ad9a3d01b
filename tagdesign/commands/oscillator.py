"""``tagdesign oscillator FREQ``: LTC6906 divider and R_SET for one tag, its frequency window, power and battery life."""

from __future__ import annotations

import argparse
import json

from firmware_config.ltc6906 import (CELLS, SERIES, Tolerances, choose_setting, format_ohms, get_cell,
                                     parse_frequency, power_budget)

from ._args import number

ORDER = 60

SUPPLY_V = number(gt=0.0, le=5.5, unit="V; the LTC6906 maximum is 5.5 V, below 2.25 V a warning")
TOLERANCE_PCT = number(gt=0.0, le=20.0, unit="%")
TEMP_C = number(ge=-273.15, le=300.0, unit="°C")
CAPACITY_MAH = number(gt=0.0, le=1.0e6, unit="mAh")
LOAD_PF = number(ge=0.0, le=1.0e6, unit="pF")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("oscillator", help="LTC6906 divider and R_SET for one modulation frequency",
                       description="Choose the LTC6906 divider N (DIV strapping) and a standard R_SET for a tag's "
                       "modulation frequency, and report the achieved frequency, its worst-case window, supply current, "
                       "tag power and battery life. Exit 2 on bad input (e.g. a frequency outside 10 kHz-1 MHz).")
    p.add_argument("frequency", help="target frequency: 250k, 250kHz, 0.25MHz or 250000 (Hz)")
    p.add_argument("--series", default="E96", type=str.upper, choices=list(SERIES), help="R_SET series (default E96)")
    p.add_argument("--supply-v", type=SUPPLY_V, default=1.8, help="oscillator supply in V (default 1.8, as in the paper)")
    p.add_argument("--prefer", choices=("power", "error"), default="power",
                   help="power: smallest N whose error is within the series' step (default); error: smallest error")
    p.add_argument("--resistor-tolerance-pct", type=TOLERANCE_PCT, default=None, help="R_SET tolerance (default: the series')")
    p.add_argument("--temp-min-c", type=TEMP_C, default=0.0, help="lowest temperature in °C (default 0)")
    p.add_argument("--temp-max-c", type=TEMP_C, default=70.0, help="highest temperature in °C (default 70)")
    p.add_argument("--cell", default="CR2032", choices=list(CELLS), help="battery for the life estimate")
    p.add_argument("--cell-capacity-mah", type=CAPACITY_MAH, default=None, help="override the cell's capacity (mAh)")
    p.add_argument("--load-pf", type=LOAD_PF, default=0.0, help="capacitance the output drives, pF (default 0)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from firmware_config.errors import FirmwareConfigError

    f = parse_frequency(args.frequency)
    if args.temp_max_c < args.temp_min_c:
        raise FirmwareConfigError(f"--temp-max-c {args.temp_max_c:g} is below --temp-min-c {args.temp_min_c:g}; "
                                  "allowed: --temp-min-c <= --temp-max-c")
    tol = Tolerances(resistor_tolerance=None if args.resistor_tolerance_pct is None else args.resistor_tolerance_pct / 100,
                     temp_min_c=args.temp_min_c, temp_max_c=args.temp_max_c)
    s = choose_setting(f, args.series, args.supply_v, tol, prefer=args.prefer, warn=False)
    pb = power_budget(s, get_cell(args.cell, args.cell_capacity_mah), load_capacitance_f=args.load_pf * 1e-12)
    import sys

    for n in s.notes + pb.notes:
        print(f"warning: {n}", file=sys.stderr)
    if args.json:
        print(json.dumps({"setting": s.to_dict(), "power": pb.to_dict()}, indent=2, ensure_ascii=False))
        return 0
    br = s.tolerance_breakdown
    rows = [
        ("target frequency", f"{s.target_hz / 1e3:.6g}", "kHz"),
        ("divider N", f"{s.divider_n}", f"(DIV pin to {s.div_pin})" if s.div_pin != "OPEN" else "(DIV pin open)"),
        ("R_SET", format_ohms(s.r_set_ohm), f"{s.series}, {br['resistor'] * 100:g} %"),
        ("achieved frequency", f"{s.achieved_hz / 1e3:.6g}", "kHz"),
        ("error", f"{s.error * 100:+.3f}", "%"),
        ("worst-case window", f"{s.window_hz[0] / 1e3:.5g} - {s.window_hz[1] / 1e3:.5g}", "kHz"),
        ("  window half-width", f"±{br['total'] * 100:.3g}", "%"),
        ("  = resistor + TCR + oscillator + extra",
         f"{br['resistor'] * 100:.3g} + {br['resistor_tcr'] * 100:.3g} + {br['oscillator'] * 100:.3g} + {br['extra'] * 100:.3g}",
         "%"),
        ("master oscillator N·f", f"{s.master_frequency_hz / 1e3:.6g}", "kHz"),
        ("supply", f"{s.supply_v:g}", "V"),
        ("oscillator current (typ.)", f"{pb.oscillator_current_a * 1e6:.3g}", "µA"),
        ("tag power at the rail", f"{pb.tag_power_w * 1e6:.3g}", "µW"),
        (f"battery life ({pb.cell.name}, {pb.cell.capacity_mah:g} mAh)", f"{pb.battery_life_s / 86400:.4g}", "days"),
    ]
    print(f"LTC6906 for f_m = {s.target_hz / 1e3:g} kHz")
    for label, v, unit in rows:
        print(f"  {label:<40s} {v:>22s} {unit}")
    return 0
