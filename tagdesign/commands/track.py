"""``tagdesign track FILE.h5 --out track.csv``: localize the tags of a capture in 3D (DragonFly).

Structure, so that other sources and methods slot in:

* a *source* turns the arguments into an open reader-like object (``profile``, ``plan``,
  ``calibration``, ``tx_calibration``, ``truth_tag_ids``, ``iter_chunks``, ``len``):
  :data:`SOURCES` (today ``capture``; a live ``--port`` source adds an entry);
* a *method* turns a source into an iterator of :class:`localizer.pipeline.Fix`:
  :data:`METHODS` (today ``dragonfly``; ``millimetro`` / ``hawkeye`` add entries);
* the fixes stream to the CSV; every run also writes ``<out>.stats.json`` and the trajectory plot
  (:func:`localizer.plots.plot_trajectory`, ``<out>.png``, against the truth where there is one). With
  ground truth the statistics are :func:`localizer.evaluate.error_statistics`' (``"ground_truth": true``,
  printed too); without, the file says so (``"ground_truth": false``, fixes per tag and time span, see
  :func:`untruthed_statistics`). Writing all three every time means a stale file of an earlier run
  (statistics against a truth this capture does not have) never sits beside a new CSV: it is refused
  without ``--force`` and replaced with it, like the CSV.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator

from localizer.errors import LocalizerError

if TYPE_CHECKING:  # localizer.pipeline (scipy, the tracker) is imported when a track runs, not for the parser
    from localizer.pipeline import Fix, PipelineConfig

from ._args import SNR_DB, add_force, check_new_file, number
from ._outputs import Outputs

ORDER = 70

_FREQ = re.compile(r"^\s*([0-9.eE+-]+)\s*(hz|khz|k|mhz|m)?\s*$", re.IGNORECASE)
_SCALE = {None: 1.0, "hz": 1.0, "k": 1e3, "khz": 1e3, "m": 1e6, "mhz": 1e6}


def parse_tag_args(items: list[str]) -> list[dict[str, Any]]:
    """``ID=FREQ`` strings (FREQ in Hz, or with a k/kHz/MHz suffix) -> plan tag entries.

    Raises
    ------
    LocalizerError
        Naming the malformed item.
    """
    out = []
    for it in items:
        if "=" not in it:
            raise LocalizerError(f"--tags {it!r}: expected ID=FREQ (e.g. tag1=250e3 or tag1=250kHz)")
        tid, f = it.split("=", 1)
        m = _FREQ.match(f)
        if not tid or not m:
            raise LocalizerError(f"--tags {it!r}: expected ID=FREQ with FREQ a number in Hz or with k/kHz/MHz")
        out.append({"id": tid, "f_mod_hz": float(m.group(1)) * _SCALE[(m.group(2) or "").lower() or None]})
    return out


def load_plan(path: Path) -> dict:
    """A frequency plan JSON file (``{"tags": [{"id", "f_mod_hz", ...}]}``)."""
    try:
        plan = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise LocalizerError(f"--plan {path}: no such file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise LocalizerError(f"--plan {path}: not a JSON frequency plan ({exc})") from None
    if not isinstance(plan, dict) or "tags" not in plan:
        raise LocalizerError(f"--plan {path}: no 'tags' list; expected {{\"tags\": [{{\"id\", \"f_mod_hz\"}}, ...]}}")
    return plan


# --- sources ------------------------------------------------------------------------------------
def open_capture(args: argparse.Namespace):
    """The capture file named on the command line (a context manager)."""
    from localizer.capture import CaptureReader

    if args.file is None:
        raise LocalizerError("track: give a capture file (FILE.h5)")
    return CaptureReader(args.file)


SOURCES: dict[str, Callable[[argparse.Namespace], Any]] = {"capture": open_capture}
"""Source name -> function(args) returning a reader (context manager)."""


def source_name(args: argparse.Namespace) -> str:
    """Which source the arguments select (a live ``--port`` source would be chosen here)."""
    return "capture"


# --- methods ------------------------------------------------------------------------------------
def track_dragonfly(reader: Any, tags: Any, config: PipelineConfig, progress: Callable) -> Iterator[Fix]:
    """DragonFly single-chirp localization (paper section 3)."""
    from localizer.pipeline import iter_track

    return iter_track(reader, config, progress, tags=tags)


def baseline_options(args: argparse.Namespace, name: str) -> tuple[Any, int | None]:
    """The baseline's config and frame length from the command line (``--hawkeye-mode``,
    ``--millimetro-v-max-mps``, ``--frame-chirps``); defaults are the published code's."""
    from dataclasses import replace

    from localizer.baselines import hawkeye, millimetro

    fc = getattr(args, "frame_chirps", None)
    if fc is not None and fc < 2:
        raise LocalizerError(f"--frame-chirps {fc}: allowed an integer >= 2 (chirps per frame)")
    if name == "millimetro":
        cfg = millimetro.MillimetroConfig()
        v = getattr(args, "millimetro_v_max_mps", None)
        if v is not None:
            if not (math.isfinite(v) and v >= 2 * cfg.v_step_mps):
                raise LocalizerError(f"--millimetro-v-max-mps {v:g}: allowed a velocity >= {2 * cfg.v_step_mps:g} m/s "
                                     "(the template grid is ±v_max in 0.05 m/s steps)")
            cfg = replace(cfg, v_max_mps=float(v))
        return cfg, fc
    cfg = hawkeye.HawkeyeConfig()
    mode = getattr(args, "hawkeye_mode", None)
    if mode is not None:
        cfg = replace(cfg, mode=mode)
    return cfg, fc


def _baseline(name: str) -> Callable[..., Iterable[Fix]]:
    """A Doppler-space baseline (localizer.baselines): multi-chirp frames -> the same Fix rows (NaN where it cannot)."""
    def track(reader: Any, tags: Any, config: PipelineConfig, progress: Callable,
              args: argparse.Namespace | None = None) -> Iterable[Fix]:
        from localizer import baselines

        cfg, fc = baseline_options(args or argparse.Namespace(), name)
        fixes = baselines.track_capture(reader, name, plan=tags, progress=progress, config=cfg, frame_chirps=fc)
        return baselines.as_track_fixes(fixes, reader, plan=tags)
    return track


METHODS: dict[str, Callable[..., Iterable[Fix]]] = {"dragonfly": track_dragonfly,
                                                   "millimetro": _baseline("millimetro"),
                                                   "hawkeye": _baseline("hawkeye")}
"""Method name -> function(reader, tags, config, progress) yielding fixes."""


# --- statistics (computed by localizer.evaluate) ----------------------------------------------
_ROWS = (("range_m", "range", 100, "cm"), ("azimuth_deg", "azimuth", 1, "deg"), ("elevation_deg", "elevation", 1, "deg"),
         ("x_m", "x", 100, "cm"), ("y_m", "y", 100, "cm"), ("z_m", "z", 100, "cm"), ("3d_m", "3D", 100, "cm"))


def untruthed_statistics(fixes: list[Fix], has_truth: bool = False) -> dict[str, Any]:
    """The ``.stats.json`` of a run without error statistics: the fix counts and time span.

    Parameters
    ----------
    fixes : list of Fix
    has_truth : bool
        The capture has a ground truth (but no fix could be compared with it, e.g. no tag was detected).

    Returns
    -------
    dict
        ``ground_truth`` (``has_truth``), ``n_fixes``, ``fixes_per_tag``, ``t_first_s``/``t_last_s`` (None without fixes)
        and ``error_statistics`` None.
    """
    per_tag: dict[str, int] = {}
    for f in fixes:
        per_tag[f.tag] = per_tag.get(f.tag, 0) + 1
    ts = [f.t_s for f in fixes]
    return {"ground_truth": bool(has_truth), "n_fixes": len(fixes), "fixes_per_tag": dict(sorted(per_tag.items())),
            "t_first_s": min(ts) if ts else None, "t_last_s": max(ts) if ts else None, "error_statistics": None,
            "note": ("no fix to compare with the ground truth" if has_truth else
                     "the capture has no ground truth") + ": no error statistics"}


def identity_statistics(fixes: list[Fix], truth: Any) -> dict[str, Any] | None:
    """Detection and identity of the fixes against every tag's truth (:func:`localizer.evaluate.score_fixes`).

    A fix is a detection if a tag lies within the gate (range, and azimuth where the method gives
    one) and keeps its identity if the nearest tag is the one it is labelled with. A perfect method
    gives one fix per tag at each instant any fix was given (``expected_fixes``). None with fewer
    than two tags in the truth (identity is then trivial).
    """
    from localizer.evaluate import score_fixes

    if truth is None or len(truth.tag_ids) < 2 or not fixes:
        return None
    tracked = {f.tag for f in fixes} & set(truth.tag_ids)
    expected = len({round(f.t_s, 9) for f in fixes}) * len(tracked)
    sc = score_fixes(fixes, truth, expected)
    return {k: sc[k] for k in ("n_fixes", "expected_fixes", "detection_rate", "identity_rate")}


def print_statistics(st: dict[str, Any]) -> None:
    """Print the error table of :func:`localizer.evaluate.error_statistics` (a dash where a method gives no value)."""
    print(f"\nerror statistics ({st['n_fixes']} fixes with ground truth; |error|, over the fixes that give the value):")
    print(f"  {'':<14s} {'median':>10s} {'p90':>10s} {'fixes':>7s}")
    for k, lab, sc, unit in _ROWS:
        e = st[k]
        cells = [f"{e[q] * sc:10.3f}" if math.isfinite(e[q]) else f"{'—':>10s}" for q in ("median", "p90")]
        print(f"  {lab:<10s}{unit:>4s} {cells[0]} {cells[1]} {e['n']:7d}")
    print(f"  elevation exceptions handled: {st['exceptions']}")


# --- command ------------------------------------------------------------------------------------
class _HelpFormatter(argparse.HelpFormatter):
    """``%(pipeline_min_snr_db)`` in a help text: the pipeline's default, looked up only when help is shown
    (the parser of every command is built at start-up; localizer.pipeline is imported when a track runs)."""

    def _expand_help(self, action: argparse.Action) -> str:
        if "%(pipeline_min_snr_db)" not in (action.help or ""):
            return super()._expand_help(action)
        from localizer.pipeline import PipelineConfig

        params = {**vars(action), "prog": self._prog, "pipeline_min_snr_db": PipelineConfig.min_snr_db}
        return action.help % params


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", formatter_class=_HelpFormatter, help="localize the tags of a radar capture in 3D (CSV, error statistics, plot)",
                       description="Track every tag of a capture chirp by chirp with the DragonFly pipeline "
                       "(paper section 3) and write one row per tag and chirp, OUT.stats.json and the trajectory plot "
                       "OUT.png. With ground truth in the capture, the error statistics are printed and saved; "
                       "without, the stats file says so. Exit 2 on bad input.")
    p.add_argument("file", type=Path, nargs="?", help="capture file (.h5, tagdesign-capture format)")
    p.add_argument("--out", type=Path, help="output CSV (t_s, tag, range_m, azimuth_deg, ...); required for a capture file")
    p.add_argument("--plan", type=Path, help="frequency plan JSON (default: the capture's own plan)")
    p.add_argument("--tags", nargs="+", metavar="ID=FREQ", help="tags to track, e.g. a=250kHz b=325e3 (overrides the plan)")
    p.add_argument("--method", choices=sorted(METHODS), default="dragonfly", help="localization method")
    p.add_argument("--min-snr-db", type=SNR_DB, default=None,
                   help="detection threshold, per-channel per-chirp SNR (dB; default %(pipeline_min_snr_db).0f)")
    p.add_argument("--plot", type=Path, default=None, help="trajectory PNG (default: OUT with .png)")
    b = p.add_argument_group("baselines (--method millimetro|hawkeye; docs/baselines.md)")
    b.add_argument("--frame-chirps", type=number(ge=1, le=1_000_000, integer=True, unit="chirps"), default=None,
                   metavar="N",
                   help="chirps per frame (Millimetro default 80 as in the paper's Fig. 19; Hawkeye: the whole capture)")
    b.add_argument("--hawkeye-mode", choices=("static", "mobile"), default=None,
                   help="Hawkeye: one fix per frame from the whole 2D spectrum (static, default) or a fix every "
                        "40 chirps from the comb lines (mobile, the published code's mobile branch)")
    b.add_argument("--millimetro-v-max-mps", type=number(gt=0.0, le=300.0, unit="m/s"), default=None, metavar="V",
                   help="Millimetro: template velocity grid ±V m/s (default 7.2, the published code; 1 = its "
                        "static-scene variant)")
    from ..live import add_live_arguments

    add_live_arguments(p)
    from ..live_dca1000 import add_track_arguments

    add_track_arguments(p)
    add_force(p, "the --out CSV, its .stats.json and plot, or the --record capture")
    p.set_defaults(func=run)


def _config(args: argparse.Namespace) -> PipelineConfig:
    from dataclasses import replace

    from localizer.pipeline import PipelineConfig

    cfg = PipelineConfig()
    if args.min_snr_db is not None:
        cfg = replace(cfg, min_snr_db=float(args.min_snr_db))
    return cfg


def run(args: argparse.Namespace) -> int:
    tags = None
    if args.tags:
        tags = {"tags": parse_tag_args(args.tags)}
    elif args.plan is not None:
        tags = load_plan(args.plan)
    cfg = _config(args)
    if getattr(args, "record", None) is not None:  # the one overwrite rule: refuse an existing file unless --force
        check_new_file(args.record, "--record", force=getattr(args, "force", False))
    if getattr(args, "dca1000", False):
        from ..live_dca1000 import run_track

        return run_track(args, tags, cfg)
    if getattr(args, "port", None):
        from ..live import run_live

        return run_live(args, tags, cfg)
    if args.out is None:
        raise LocalizerError("track: --out FILE.csv is required when tracking a capture file")
    out = Path(args.out)
    force = getattr(args, "force", False)
    check_new_file(out, "--out", force)           # before the capture is even opened
    src = SOURCES[source_name(args)]
    method = METHODS[args.method]
    from localizer.pipeline import write_track_csv

    fixes: list[Fix] = []

    def progress(done: int, total: int, what: str) -> None:
        if total and (done == total or done % 2048 < cfg.chirps_per_chunk):
            print(f"  {done}/{total} {what}", flush=True)

    # the CSV, its statistics and its plot are written all together or not at all; every run writes all three, so
    # no file of an earlier run (e.g. statistics against a ground truth this capture does not have) stays beside them
    with Outputs(force=force) as outs, src(args) as reader:
        print(f"{args.file}: {len(reader)} chirps, radar {reader.profile.name!r}; method {args.method}")
        from localizer.evaluate import read_truth

        truth = read_truth(reader)
        csv_tmp = outs.file(out, "--out")
        stats_tmp = outs.file(out.with_suffix(".stats.json"), "--out (its .stats.json)")
        png_tmp = outs.file(args.plot or out.with_suffix(".png"), "--plot" if args.plot else "--out (its .png)")

        def keep(it: Iterable[Fix]) -> Iterator[Fix]:
            for f in it:
                fixes.append(f)
                yield f

        gen = (method(reader, tags, cfg, progress, args) if args.method != "dragonfly"
               else method(reader, tags, cfg, progress))
        n = write_track_csv(csv_tmp, keep(gen))
        ident = identity_statistics(fixes, truth)
        from localizer.evaluate import error_statistics
        from localizer.plots import plot_trajectory

        st = error_statistics(fixes)
        if st is not None:
            st = {"ground_truth": True, **st}
            if ident is not None:
                st["identity"] = ident
            stats_tmp.write_text(json.dumps(st, indent=2))
        else:
            stats_tmp.write_text(json.dumps(untruthed_statistics(fixes, truth is not None), indent=2))
        with warnings.catch_warnings():  # no fix: an empty plot, without matplotlib's empty-legend warning
            warnings.simplefilter("ignore", UserWarning)
            plot_trajectory(fixes, png_tmp, method=args.method)
    per_tag: dict[str, int] = {}
    for f in fixes:
        per_tag[f.tag] = per_tag.get(f.tag, 0) + 1
    print(f"wrote {out}: {n} fixes ({', '.join(f'{k}: {v}' for k, v in sorted(per_tag.items())) or 'no tag detected'})")
    if st is not None:
        print_statistics(st)
        if ident is not None:
            print(f"  identity ({len({f.tag for f in fixes})} tags): detection {ident['detection_rate']:.3f}, "
                  f"right identity {ident['identity_rate']:.3f} of the detections "
                  f"({ident['n_fixes']} fixes, {ident['expected_fixes']} expected)")
    else:
        print("no fix to compare with the ground truth: no error statistics" if truth is not None else
              "no ground truth in the capture: no error statistics")
    print(f"wrote {outs.final(stats_tmp)} and {outs.final(png_tmp)}")
    return 0
