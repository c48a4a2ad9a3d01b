"""``tagdesign fullwave [DESIGN] --out DIR``: the Meep full-wave reference of the pixel beams vs the analytic model."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..errors import DesignError
from ._args import number

ORDER = 45
OWN_MARKER = ".tagdesign-fullwave"
"""Marks ``--out DIR`` as a ``tagdesign fullwave`` output (written before the first run), so a later run may
reuse it; any other non-empty directory is refused."""
RESOLUTION = number(ge=0.3, le=20.0, unit="cells per mm")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fullwave", help="full-wave (Meep FDTD) reference of each pixel's beam vs the analytic model",
                       description="Simulate the design's lens, holder and board in 3D FDTD (Meep) with a feed at "
                       "each distinct pixel position (the grid's symmetry), and write a table and plots of the "
                       "analytic vs full-wave peak gain and beam direction per pixel into DIR. Needs Meep for the "
                       "system Python: apt-get install -y python3-meep python3-matplotlib. Runs are Dask tasks "
                       "(a local cluster, or --scheduler ADDRESS). Minutes per pixel on 2 cores at 1.5 cells/mm.")
    p.add_argument("file", type=Path, nargs="?", help="design file (.toml); default: built-in DragonFly design")
    p.add_argument("--out", type=Path, required=True,
                   help="output directory: new, empty, or an earlier `tagdesign fullwave` output (its "
                        f"{OWN_MARKER} marker), whose files are replaced; any other directory is refused")
    p.add_argument("--resolution", type=RESOLUTION, default=1.5, help="FDTD cells per mm (default 1.5)")
    p.add_argument("--convergence-resolution", type=RESOLUTION, default=None,
                   help="also run the centre pixel at this resolution (cells/mm) and report the change")
    p.add_argument("--convergence-pixels", choices=("centre", "all"), default="centre",
                   help="which pixels the convergence check reruns (default centre; 'all' also checks each pixel's "
                   "gain relative to the centre and its beam direction)")
    p.add_argument("--pixels", choices=("all", "centre"), default="all", help="every distinct pixel or the centre one")
    p.add_argument("--no-holder", action="store_true", help="leave the printed holder out of the model")
    p.add_argument("--no-feed-alone", action="store_true", help="skip the run of the feed without the lens")
    p.add_argument("--scheduler", help="address of a running Dask scheduler (default: a local cluster)")
    p.add_argument("--workers", type=number(ge=1, le=1024, integer=True), default=None, help="local Dask workers (default: CPU count)")
    p.add_argument("--python", help="interpreter with Meep (default /usr/bin/python3 or $TAGDESIGN_MEEP_PYTHON)")
    p.set_defaults(func=run)


def is_own_output(out: Path) -> bool:
    """Whether ``out`` is a directory an earlier ``tagdesign fullwave`` wrote: it holds the marker
    :data:`OWN_MARKER` (a small JSON file naming the format), or — written before the marker
    existed — a ``fullwave.json`` that parses as this command's document (``meep_version`` and ``rows``)."""
    import json
    import os
    import stat

    from ..manifest import MANIFEST_FORMAT

    for name, ok in ((OWN_MARKER, lambda d: d.get("format") == MANIFEST_FORMAT and d.get("marker") == "fullwave"),
                     ("fullwave.json", lambda d: "meep_version" in d and isinstance(d.get("rows"), list))):
        f = out / name
        try:
            st = os.lstat(f)
            if not stat.S_ISREG(st.st_mode) or st.st_size > (16 << 20):
                continue
            doc = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):
            continue
        if isinstance(doc, dict) and ok(doc):
            return True
    return False


def _check(args: argparse.Namespace) -> None:
    out = args.out
    if out.is_symlink() or (out.exists() and (not out.is_dir() or (any(out.iterdir()) and not is_own_output(out)))):
        raise DesignError("command line", "--out", str(out),
                          "a new or empty directory, or an earlier `tagdesign fullwave` output "
                          f"(holding its {OWN_MARKER} marker)",
                          problem="exists and is not a fullwave output (never written into)")
    if not out.exists() and not out.parent.is_dir():
        raise DesignError("command line", "--out", str(out), "a directory whose parent exists",
                          problem=f"directory {out.parent} does not exist")


def _mark(out: Path) -> None:
    """Create ``out`` if needed and mark it as this command's (before any run writes into it)."""
    import json
    import os

    from ..manifest import MANIFEST_FORMAT

    out.mkdir(exist_ok=True)
    m = out / OWN_MARKER
    if not m.exists():
        m.write_text(json.dumps({"format": MANIFEST_FORMAT, "marker": "fullwave", "pid": os.getpid()}) + "\n",
                     encoding="utf-8")


def run(args: argparse.Namespace) -> int:
    from ..design import load_design
    from ..fullwave import compare
    from ..fullwave.run import FullwaveError

    _check(args)
    d = load_design(args.file)
    _mark(args.out)
    try:
        doc = compare.reference(d, args.out, resolution_per_mm=args.resolution,
                                convergence_resolution_per_mm=args.convergence_resolution, scheduler=args.scheduler,
                                n_workers=args.workers, python=args.python, holder=not args.no_holder,
                                feed_alone=not args.no_feed_alone, pixels=args.pixels,
                                convergence_pixels=args.convergence_pixels,
                                progress=lambda s: print(s, file=sys.stderr, flush=True),
                                command_line=["tagdesign", "fullwave"] + [a for a in sys.argv[2:]])
    except FullwaveError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{d.source_label}: full-wave reference of {d.name!r} (Meep {doc['meep_version']}, "
          f"{doc['resolution_per_mm']:g} cells/mm)")
    print(compare.markdown_table(doc["rows"]))
    if "boresight_rcs_fullwave_minus_analytic_db" in doc:
        print(f"boresight RCS, full-wave minus analytic: {doc['boresight_rcs_fullwave_minus_analytic_db']:+.2f} dB")
    if "beam_pull" in doc:
        bp = doc["beam_pull"]
        print(f"beam directions: the full-wave beam centres fit [lens] beam_pull_per_rad2 = "
              f"{bp['fitted_pull_per_rad2']:.3f} (the model used {bp['model_pull_per_rad2']:.3f}; residual at most "
              f"{bp['max_abs_residual_deg']:.2f} deg after the fit)")
    if "feed_alone" in doc:
        fa = doc["feed_alone"]
        print(f"feed alone: full-wave {fa['fullwave_directivity_dbi']:.2f} dBi, patch model "
              f"{fa['patch_model_directivity_dbi']:.2f} dBi")
    if "convergence" in doc:
        c = doc["convergence"]
        print(f"convergence (centre pixel) {c['resolution_per_mm'][0]:g} -> {c['resolution_per_mm'][1]:g} cells/mm: "
              f"{c['delta_db']:+.2f} dB")
        if len(c["pixels"]) > 1:
            print(compare.convergence_markdown(c["pixels"]))
        if abs(c["delta_db"]) > 0.5:
            print(f"warning: the centre pixel's full-wave gain moved {c['delta_db']:+.2f} dB between the two resolutions: "
                  "it is not converged; rerun finer (docs/fullwave.md: the default lens's centre pixel needs about "
                  "3 cells/mm; off-axis pixels converge sooner: check them with --convergence-pixels all)", file=sys.stderr)
    else:
        print("note: no convergence check was run (--convergence-resolution): the absolute full-wave gains at "
              f"{doc['resolution_per_mm']:g} cells/mm are of unknown accuracy", file=sys.stderr)
    print(f"wrote {args.out}/fullwave.json, fullwave.csv, fullwave.md, fullwave-cuts.png, fullwave-summary.png")
    return 0
