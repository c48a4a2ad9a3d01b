"""``tagdesign sweep [FILE] --out DIR``: field of view, overlap and minimum gain against pixel count, pitch,
focal length and aperture (CSV + plots)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import DesignError
from ..progress import stderr_progress
from ._args import add_force, number
from ._outputs import Outputs, check_new_directory

ORDER = 40


def _values(text: str | None, option: str, scale: float, integer: bool = False) -> tuple | None:
    """Parse "a,b,c" or "START:STOP:N" (N values, inclusive) into a tuple (scaled to SI)."""
    if text is None:
        return None
    allowed = "comma-separated numbers > 0 (e.g. 3.675,5,7.35) or START:STOP:N (N evenly spaced values)"
    try:
        if ":" in text:
            a, b, n = text.split(":")
            if not 1 <= int(n) <= 10000:   # before allocating: 1:2:10000000000 asked for 80 GB
                raise DesignError("command line", option, text, allowed + ", at most 10000 values",
                                  problem="out of range")
            vals = np.linspace(float(a), float(b), int(n))
        else:
            vals = np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise DesignError("command line", option, text, allowed) from None
    if len(vals) == 0 or not np.all(np.isfinite(vals)) or np.any(vals <= 0) or len(vals) > 10000:
        raise DesignError("command line", option, text, allowed, problem="out of range")
    if integer:
        if np.any(np.abs(vals - np.round(vals)) > 1e-9):
            raise DesignError("command line", option, text, "comma-separated whole numbers >= 1")
        return tuple(int(round(v)) for v in vals)
    return tuple(float(v) * scale for v in vals)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="sweep field of view and overlap against pixel count, pitch, focal length, aperture",
                       description="Vectorized sweep of the pixel-array beam model (paper section 4.2): for every "
                       "combination of pitch, pixel count (or array radius), lens focal length and aperture, the peak "
                       "gain, overlap (crossover) level, minimum gain and ripple in the field and the coverage angle "
                       "within --drop-db of the peak (azimuth plane). Writes DIR/sweep.csv and PNG plots. Ranges default "
                       "to the design's values and a span around them. Lists are 'a,b,c' or 'START:STOP:N'.")
    p.add_argument("file", type=Path, nargs="?", help="design file (.toml); default: built-in DragonFly design")
    p.add_argument("--out", type=Path, default=Path("sweep"),
                   help="output directory (default: sweep; an existing sweep.csv or plot in it is replaced only "
                        "with --force, other files stay)")
    p.add_argument("--pitch-mm", help="grid pitches (mm)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--pixel-counts", help="pixel counts (innermost lattice rings; 1,5,9,13,21,25,29,37,... are symmetric)")
    g.add_argument("--extent-mm", help="array radii h (mm): every lattice pixel within h of the axis")
    p.add_argument("--focal-mm", help="lens design focal lengths F (mm)")
    p.add_argument("--aperture-mm", help="lens apertures D (mm)")
    p.add_argument("--drop-db", type=number(gt=0.0, lt=100.0, unit="dB"), default=6.0, help="coverage threshold below the peak (dB, default 6: half range)")
    p.add_argument("--step-deg", type=number(ge=0.01, le=5.0, unit="deg"), default=0.5, help="azimuth sampling (deg, default 0.5)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_force(p, "the sweep's files in --out DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pixel_array import sweep as sw

    from ..design import load_design  # imported on use: `tagdesign --help` stays fast
    from ..models import default_sweep_spec

    d = load_design(args.file)
    out = Path(args.out)
    spec = default_sweep_spec(d)
    ch: dict = {"drop_db": float(args.drop_db), "az_step_rad": math.radians(args.step_deg)}
    for opt, key, scale in (("pitch_mm", "pitches_m", 1e-3), ("focal_mm", "focal_lengths_m", 1e-3),
                            ("aperture_mm", "apertures_m", 1e-3)):
        v = _values(getattr(args, opt), "--" + opt.replace("_", "-"), scale)
        if v is not None:
            ch[key] = v
    counts = _values(args.pixel_counts, "--pixel-counts", 1.0, integer=True)
    extents = _values(args.extent_mm, "--extent-mm", 1e-3)
    if counts is not None:
        ch.update(pixel_counts=counts, extents_m=None)
    elif extents is not None:
        ch.update(pixel_counts=None, extents_m=extents)
    spec = replace(spec, **ch)
    if spec.n_points > 2_000_000:
        raise DesignError("command line", "sweep size", spec.n_points, "at most 2,000,000 design points")
    check_new_directory(out, "--out", args.force, ("sweep.csv",))   # the plots are checked before they move in
    prog = (lambda *a: None) if args.quiet else stderr_progress()
    print(f"sweeping {spec.n_points} design points of {d.name!r} into {out}/", file=sys.stderr)
    t0 = time.perf_counter()
    res = sw.run_sweep(spec, progress=prog)
    with Outputs(force=args.force) as outs:   # the CSV and the plots appear together, or not at all
        scratch = outs.directory(out, "--out", ("sweep.csv",))
        csv_path = sw.write_csv(res, scratch / "sweep.csv")
        plots = sw.plot_sweep(res, scratch, d.lens.focal_length_m, d.lens.aperture_m, pitch_m=d.array.pitch_m,
                              pixel_count=d.array.pixel_count)
        csv_path, plots = outs.final(csv_path), [outs.final(p) for p in plots]
    el = time.perf_counter() - t0
    c = res.columns
    print(f"wrote {csv_path} and {', '.join(str(p) for p in plots)}")
    print(f"{res.n_points} design points ({int(c['valid'].sum())} valid) in {el:.1f} s "
          f"({res.points_per_second():.0f} points/s in the analytic model, {res.timings_s['lens_tables']:.1f} s of lens ray traces)")
    ok = c["valid"]
    if np.any(ok):
        k = int(np.nanargmax(np.where(ok, c["field_of_view_deg"], -np.inf)))
        lim = bool(c["coverage_at_cut_limit"][k])
        print(f"widest coverage: {'>= ' if lim else ''}{c['field_of_view_deg'][k]:.1f} deg within {spec.drop_db:g} dB "
              + ("(reaches the ±90° ends of the cut) " if lim else "") +
              f"(pitch {c['pitch_mm'][k]:g} mm, {int(c['pixel_count'][k])} pixels, F {c['focal_length_mm'][k]:g} mm, "
              f"D {c['aperture_mm'][k]:g} mm, peak {c['peak_gain_dbi'][k]:.1f} dBi)")
    return 0
