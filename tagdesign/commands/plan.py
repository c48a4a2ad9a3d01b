"""``tagdesign plan --tags N``: a collision-free frequency plan for a fleet of tags, its BOM and capacity."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from firmware_config.ltc6906 import SERIES, format_ohms
from firmware_config.plan import PlanRequirements, capacity_report, plan_tags
from firmware_config.radar import BUILTIN_PROFILES, get_profile

from ._args import add_force, number
from ._outputs import Outputs, check_new_directory

ORDER = 61

PLAN_FILES = ("frequency-plan.json", "frequency-plan-bom.csv", "frequency-plan-spectrum.png")
"""What ``plan --out DIR`` writes into DIR (nothing else there is touched)."""
DISTANCE_M = number(gt=0.0, le=1.0e5, unit="m")
SPEED_MPS = number(ge=0.0, le=1.0e4, unit="m/s")


def register(sub: argparse._SubParsersAction) -> None:
    # the defaults, without constructing (and so validating, which imports scipy) a PlanRequirements
    d = argparse.Namespace(**{f.name: f.default for f in dataclasses.fields(PlanRequirements)})
    p = sub.add_parser("plan", help="collision-free modulation frequencies, resistors and BOM for N tags",
                       description="Assign each of N tags an LTC6906 frequency whose IF band (f_m ± beat at max range, "
                       "Doppler, oscillator window, FFT main lobe) and folded odd-harmonic images never hit another tag's "
                       "band or the clutter band; print the plan, the capacity and the radar's limits (eq. 9, 11); "
                       "with --out write frequency-plan.json (for the localizer), frequency-plan-bom.csv and a spectrum plot.")
    p.add_argument("--tags", type=number(ge=1, le=10_000, integer=True), required=True, help="number of tags")
    p.add_argument("--radar", default="dragonfly-24ghz", help=f"radar profile ({', '.join(BUILTIN_PROFILES)})")
    p.add_argument("--max-range-m", type=DISTANCE_M, default=d.max_range_m, help=f"farthest tag, m (default {d.max_range_m:g})")
    p.add_argument("--max-speed-mps", type=SPEED_MPS, default=d.max_speed_mps,
                   help=f"fastest radial speed, m/s (default {d.max_speed_mps:g})")
    p.add_argument("--max-accel-mps2", type=number(ge=0.0, le=1.0e5, unit="m/s²"), default=d.max_accel_mps2,
                   help=f"largest radial acceleration, m/s² (default {d.max_accel_mps2:g})")
    p.add_argument("--clutter-range-m", type=number(ge=0.0, le=1.0e5, unit="m"), default=None, help="range of strong clutter, m (default: max range)")
    p.add_argument("--max-harmonic", type=number(ge=1, le=999, integer=True), default=d.max_harmonic,
                   help=f"highest odd harmonic kept clear (default {d.max_harmonic})")
    p.add_argument("--window", default=d.window, help=f"localizer's FFT window (default {d.window})")
    p.add_argument("--f-min-khz", type=number(gt=0.0, le=1.0e6, unit="kHz"), default=None, help="lowest allowed f_m, kHz")
    p.add_argument("--f-max-khz", type=number(gt=0.0, le=1.0e6, unit="kHz"), default=None, help="highest allowed f_m, kHz")
    p.add_argument("--series", default="E96", type=str.upper, choices=list(SERIES), help="R_SET series (default E96)")
    p.add_argument("--supply-v", type=number(gt=0.0, le=100.0, unit="V"), default=1.8, help="oscillator supply, V (default 1.8)")
    p.add_argument("--out", type=Path, default=None,
                   help="directory for frequency-plan.json, -bom.csv and the plot (created; an existing one of "
                        "these files is replaced only with --force, other files stay)")
    add_force(p, "the plan files in --out DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from firmware_config.export import write_plan

    prof = get_profile(args.radar)
    if args.out is not None:   # refused before the work
        check_new_directory(args.out, "--out", args.force, PLAN_FILES)
    req = PlanRequirements(max_range_m=args.max_range_m, max_speed_mps=args.max_speed_mps,
                           max_accel_mps2=args.max_accel_mps2, clutter_range_m=args.clutter_range_m,
                           window=args.window, max_harmonic=args.max_harmonic,
                           f_min_hz=None if args.f_min_khz is None else args.f_min_khz * 1e3,
                           f_max_hz=None if args.f_max_khz is None else args.f_max_khz * 1e3)
    plan = plan_tags(prof, args.tags, req, series=args.series, supply_v=args.supply_v, warn=False)
    chk = prof.check(req.max_range_m, req.max_speed_mps, req.max_accel_mps2, warn=False)
    g = plan.geometry
    print(f"frequency plan: {len(plan.tags)} tag(s) on radar {prof.name} (capacity {plan.capacity} under these assumptions)")
    print(f"  max range {req.max_range_m:g} m, max speed {req.max_speed_mps:g} m/s, max accel {req.max_accel_mps2:g} m/s², "
          f"harmonics up to {req.max_harmonic}, {args.series} resistors, {req.window} window")
    print(f"  sideband per tag ±{g.sideband_hz / 1e3:.3f} kHz (beat {g.beat_hz / 1e3:.3f} + Doppler {g.doppler_hz / 1e3:.3f} + "
          f"main lobe {g.main_lobe_hz / 1e3:.3f}); clutter band up to {g.clutter_band_hz[1] / 1e3:.3f} kHz; "
          f"IF band {g.if_bandwidth_hz / 1e3:g} kHz")
    print(f"\n  {'id':<8s} {'f_m kHz':>10s} {'N':>3s} {'DIV':>5s} {'R_SET':>10s} {'window kHz':>21s} {'band kHz':>21s}")
    for t in plan.tags:
        print(f"  {t.id:<8s} {t.f_mod_hz / 1e3:10.4f} {t.divider_n:3d} {t.div_pin:>5s} {format_ohms(t.r_set_ohm):>10s} "
              f"{t.window_hz[0] / 1e3:10.3f}-{t.window_hz[1] / 1e3:<10.3f} {t.band_hz[0] / 1e3:10.3f}-{t.band_hz[1] / 1e3:<10.3f}")
    f = chk.figures
    print(f"\nradar {prof.name}: range resolution {f['range_resolution_m']:.3f} m, R_MAX {f['unambiguous_range_m']:.1f} m, "
          f"T_C {f['tx_to_tx_s'] * 1e3:.3f} ms, velocity ambiguity (eq. 9) {f['velocity_ambiguity_mps']:.4f} m/s, "
          f"a_max (eq. 11) {f['max_acceleration_mps2']:.3f} m/s², beat at {req.max_range_m:g} m "
          f"{f['beat_at_max_range_hz'] / 1e3:.3f} kHz")
    for n in plan.notes:
        print(f"warning: {n}", file=sys.stderr)
    if prof.name == "dragonfly-24ghz":
        print(f"\npaper comparison: {capacity_report(prof, req, args.series, args.supply_v).assumption}")
    if args.out is not None:
        from firmware_config.export import write_spectrum_plot

        with Outputs(force=args.force) as outs:   # the three files appear together, or not at all
            scratch = outs.directory(args.out, "--out", PLAN_FILES)
            j, b = write_plan(plan, scratch)
            png = write_spectrum_plot(plan, scratch / PLAN_FILES[2])
            wrote = ", ".join(str(outs.final(x)) for x in (j, b))
        print(f"\nwrote {wrote} and {outs.final(png)}")
    return 0
