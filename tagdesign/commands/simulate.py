"""``tagdesign simulate --scenario NAME --out FILE.h5``: simulate a radar capture from first principles."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import sys
import time
from pathlib import Path

from ..errors import DesignError
from ..progress import stderr_progress
from ._args import POSITIVE_S, SEED, SNR_DB, add_force, check_new_file
from ._outputs import Outputs

MAX_CAPTURE_BYTES = 64 * 2**30
"""Largest capture ``simulate`` writes (bytes of samples): 64 GiB, about 2 h of the DragonFly radar."""

ORDER = 60


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a radar capture (HDF5) of a scenario",
                       description="Synthesize the raw IF samples a MIMO FMCW radar records for a scenario (tags, "
                       "clutter, multipath, receiver noise, ADC) and write them, with the radar profile, the "
                       "frequency plan and the ground truth, to a capture file (docs/capture-format.md).")
    p.add_argument("--scenario", metavar="NAME", help="scenario name (see --list)")
    p.add_argument("--out", type=Path, metavar="FILE.h5", help="capture file to write")
    p.add_argument("--duration-s", type=POSITIVE_S, default=None,
                   help="capture duration (s, > 0); default: the scenario's. The capture it implies must fit on "
                        "the disk and stay within 64 GiB of samples")
    p.add_argument("--seed", type=SEED, default=0, help="random seed of the scenario and the simulation (default 0)")
    p.add_argument("--snr-db", type=SNR_DB, default=None,
                   help="per-chirp SNR of every tag (dB; post-FFT, one Rx, upper fundamental peak) instead of the "
                        "link budget")
    p.add_argument("--radar", metavar="NAME", default=None, help="built-in radar profile: dragonfly-24ghz (default), tinyrad-24ghz, hawkeye-24ghz, "
                   "iwr6843-60ghz, awr1843-77ghz, xwr1642-77ghz (docs/radars.md)")
    p.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario option, e.g. --set distance_m=3 --set azimuth_deg=20 (Python literals); "
                        "--list shows each scenario's options")
    p.add_argument("--design", type=Path, default=None,
                   help="design file: simulate its radar (unless --radar) and set every tag's RCS to the design's "
                        "predicted modulated RCS towards boresight (tagdesign.link)")
    p.add_argument("--plot", action="store_true",
                   help="also write FILE.png: the first chirp's spectrum with the plan's tag tones, and the truth")
    p.add_argument("--list", action="store_true", help="list the scenarios and their --set options, and exit")
    add_force(p, "FILE.h5 (and with --plot FILE.png)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def _parse_options(items: list[str]) -> dict:
    out = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or not key.strip().isidentifier():
            raise DesignError("command line", "--set", it, "KEY=VALUE with a Python identifier as KEY",
                              problem="malformed option")
        try:
            out[key.strip()] = ast.literal_eval(val.strip())
        except (ValueError, SyntaxError):
            out[key.strip()] = val.strip()     # a bare word is a string
    return out


def capture_bytes(profile, duration_s: float) -> tuple[int, int]:
    """(sampled chirps, bytes of samples) a capture of ``duration_s`` (s) holds, computed without iterating.

    Every ``chirp_period_s`` slot whose sampling window ends by ``duration_s`` counts, times the
    schedule's share of active slots; a sample is int16 (2 bytes), twice for I/Q.
    """
    import math

    t_sample = profile.n_samples / profile.sample_rate_hz
    slots = max(0, math.floor((duration_s - t_sample) / profile.chirp_period_s + 1e-9) + 1)
    sched = profile.tx_schedule
    active = sum(1 for s in sched if s >= 0)
    n = slots // len(sched) * active + sum(1 for s in sched[: slots % len(sched)] if s >= 0)
    per_chirp = profile.n_rx * profile.n_samples * 2 * (2 if profile.complex_sampling else 1)
    return n, n * per_chirp


def _check_size(out: Path, profile, duration_s: float) -> None:
    """Refuse a duration whose capture would exceed :data:`MAX_CAPTURE_BYTES` or the free disk space (exit 2)."""
    import shutil

    n, size = capture_bytes(profile, duration_s)
    try:
        free = shutil.disk_usage(out.parent if str(out.parent) else Path(".")).free
    except OSError:
        free = None
    limit = MAX_CAPTURE_BYTES if free is None else min(MAX_CAPTURE_BYTES, free)
    if size > limit:
        what = "64 GiB" if limit == MAX_CAPTURE_BYTES else f"the {free / 2**30:.1f} GiB free on {out.parent or '.'}"
        raise DesignError("command line", "--duration-s", duration_s,
                          f"a duration whose capture fits in {what} (radar {profile.name}: "
                          f"{size / max(n, 1) / 1e3:.0f} kB per chirp; at most {limit / max(size / duration_s, 1):.4g} s)",
                          problem=f"the capture would hold {n} chirps = {size / 2**30:.1f} GiB")


def run(args: argparse.Namespace) -> int:
    from localizer.scenarios import SCENARIO_HELP, SCENARIOS, make_scenario, scenario_options
    from localizer.simulate import expected_snr_db, simulate_to_capture

    if args.list:
        w = max(map(len, SCENARIOS))
        for name in SCENARIOS:
            print(f"{name:<{w}}  {SCENARIO_HELP.get(name, '')}")
            opts = scenario_options(name) or {}
            print(f"{'':<{w}}  --set " + ", ".join(f"{k}={v!r}" for k, v in opts.items()))
        return 0
    if not args.scenario or not args.out:
        raise DesignError("command line", "--scenario/--out", None, "--scenario NAME --out FILE.h5 (or --list)",
                          problem="missing option")
    opts = _parse_options(args.options)
    check_new_file(args.out, "--out", force=args.force)  # refuse early, before any work
    if args.plot:
        check_new_file(args.out.with_suffix(".png"), "--out (its --plot .png)", force=args.force)
    design = None
    if args.design is not None:
        from ..design import load_design

        design = load_design(args.design)
        if not args.radar:
            opts["radar"] = design.radar
    if args.radar:
        opts["radar"] = args.radar
    if args.snr_db is not None:
        opts["snr_db"] = args.snr_db
    sc = make_scenario(args.scenario, seed=args.seed, duration_s=args.duration_s, **opts)
    if design is not None:
        from ..link import predicted_rcs_m2

        rcs = float(predicted_rcs_m2(design))
        sc = sc.with_changes(tags=tuple(dataclasses.replace(t, rcs_m2=rcs) for t in sc.tags))
        print(f"tag RCS from {design.source_label}: {rcs:.4g} m^2 per sideband (boresight)", file=sys.stderr)
    p = sc.profile
    _check_size(args.out, p, sc.duration_s)
    n = capture_bytes(p, sc.duration_s)[0]
    print(f"scenario {sc.name!r}: {sc.description}; radar {p.name}; {len(sc.tags)} tag(s); "
          f"{sc.duration_s:g} s = {n} sampled chirps of {p.n_rx} x {p.n_samples}", file=sys.stderr)
    t0 = time.perf_counter()
    prog = (lambda *a: None) if args.quiet else stderr_progress()
    # written under a scratch name, renamed to --out only when complete (an interrupted run leaves nothing)
    with Outputs(force=args.force) as outs:
        tmp = outs.file(args.out, "--out")
        png_tmp = outs.file(args.out.with_suffix(".png"), "--out (its --plot .png)") if args.plot else None
        simulate_to_capture(sc, tmp, seed=args.seed, progress=prog)
        dt = time.perf_counter() - t0
        size_mb = tmp.stat().st_size / 1e6
        if png_tmp is not None:
            from localizer.plots import capture_quicklook

            capture_quicklook(tmp, png_tmp)
    for i, t in enumerate(sc.tags):
        print(f"  tag {t.id!r}: f_mod {t.f_mod_hz / 1e3:.3f} kHz, per-chirp SNR at start {expected_snr_db(sc, i):.1f} dB")
    print(f"wrote {args.out} ({n} chirps, {size_mb:.1f} MB) in {dt:.1f} s ({n / max(dt, 1e-9):.0f} chirps/s)")
    if png_tmp is not None:
        print(f"wrote {args.out.with_suffix('.png')}")
    return 0
