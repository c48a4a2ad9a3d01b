"""``tagdesign import RECORDING --out cap.h5``: vendor radar recordings -> a capture file.

* TI DCA1000: ``tagdesign import adc_data.bin --config X.mmwave.json|X.setup.json|X.cfg
  [--dca-config cf.json] [--board iwr6843isk] --out cap.h5``
* ADI TinyRad (Millimetro's ``.mat``): ``tagdesign import rec.mat --out cap.h5``
* arrays from other tools: ``tagdesign import --numpy frame.npy --radar PROFILE [--virtual]
  [--unsigned16] --out cap.h5``

See docs/radars.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from localizer.errors import LocalizerError

from ._args import add_force, check_new_file, number
from ._outputs import Outputs

ORDER = 62


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("import", help="convert a TI DCA1000, ADI TinyRad or numpy recording into a capture",
                       description="Convert a vendor radar recording, with the configuration that describes it, into a "
                       "tagdesign capture (docs/capture-format.md) with the radar profile, antenna layout and "
                       "calibration it implies. A recording that disagrees with its configuration (sample counts, "
                       "lanes, byte counts) is refused with the field named. See docs/radars.md.")
    p.add_argument("files", nargs="*", type=Path, metavar="RECORDING",
                   help="adc_data.bin (several: one stream in order), a TinyRad .mat, or with --numpy a .npy/.npz")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.h5", help="capture to write (an existing file only with --force)")
    p.add_argument("--format", choices=("auto", "dca1000", "tinyrad", "numpy"), default="auto",
                   help="recording type (default: from the file name: .bin, .mat, .npy/.npz)")
    p.add_argument("--numpy", action="store_const", const="numpy", dest="format", help="same as --format numpy")
    p.add_argument("--config", type=Path, default=None,
                   help="TI configuration: mmWave Studio *.mmwave.json or *.setup.json, or mmWave SDK .cfg")
    p.add_argument("--dca-config", type=Path, default=None, help="DCA1000 CLI cf.json, checked against --config")
    p.add_argument("--board", default=None, help="antenna layout: iwr1642boost, awr1843boost, iwr6843isk "
                   "(default: the device a setup.json names)")
    p.add_argument("--radar", default=None, help="--numpy: radar profile of the samples (a built-in name, or a "
                   "TI configuration via --config with --board)")
    p.add_argument("--key", default=None, help="--numpy: array name inside a .npz")
    p.add_argument("--virtual", action="store_true",
                   help="--numpy: the array is (loops, n_tx*n_rx, samples) TDM virtual channels (Tx-major)")
    p.add_argument("--unsigned16", action="store_true",
                   help="--numpy: real and imaginary parts hold unsigned 16-bit codes of signed words (early "
                        "DCA1000 readers)")
    p.add_argument("--frame-period-ms", type=number(gt=0.0, le=1e6, unit="ms"), default=None,
                   help="--numpy: start-to-start time of frames (default: chirps back to back)")
    p.add_argument("--plan", type=Path, default=None, help="frequency plan JSON to store with the capture")
    p.add_argument("--truth", type=Path, default=None, metavar="TRUTH.csv",
                   help="--format tinyrad: ground truth to store (CSV tag,x_m,y_m,z_m[,t_s]: one row per static "
                        "tag, or a trajectory), so that `track` reports errors and identity")
    add_force(p, "the --out capture")
    p.set_defaults(func=run)


def _kind(args: argparse.Namespace) -> str:
    if args.format != "auto":
        return args.format
    if not args.files:
        raise LocalizerError("import: give the recording (adc_data.bin, a TinyRad .mat or a .npy)")
    suf = {f.suffix.lower() for f in args.files}
    if suf <= {".bin"}:
        return "dca1000"
    if suf == {".mat"}:
        return "tinyrad"
    if suf <= {".npy", ".npz"}:
        return "numpy"
    raise LocalizerError(f"import: cannot tell the recording type of {[str(f) for f in args.files]}; "
                         "give --format dca1000|tinyrad|numpy")


def _numpy(args: argparse.Namespace, plan, out: Path) -> Path:
    import numpy as np

    from firmware_config.radar import get_profile
    from localizer.importers import (load_numpy, profile_from_config, read_ti_config, unsigned16_to_signed,
                                     virtual_to_chirps, write_capture)
    from localizer.importers.arrays import chirp_times

    if len(args.files) != 1:
        raise LocalizerError("import --numpy: give exactly one .npy/.npz file")
    x = load_numpy(args.files[0], args.key)
    cfg = None
    if args.config is not None:
        from firmware_config.ti_profiles import get_board

        cfg = read_ti_config(args.config, args.dca_config)
        if not args.board:
            raise LocalizerError("import --numpy --config: give --board (the antenna layout)")
        prof = profile_from_config(cfg, get_board(args.board))
    elif args.radar:
        prof = get_profile(args.radar)
    else:
        raise LocalizerError("import --numpy: give the radar: --radar PROFILE, or --config FILE with --board")
    if args.unsigned16:
        if np.iscomplexobj(x):
            x = unsigned16_to_signed(x.real).astype(np.int64) + 1j * unsigned16_to_signed(x.imag)
        else:
            x = unsigned16_to_signed(x)
    codes = bool(np.issubdtype(np.asarray(x).dtype, np.integer)) or args.unsigned16
    tx = None
    if args.virtual:
        n_act = len([t for t in prof.tx_schedule if t >= 0])
        x, tx = virtual_to_chirps(x, n_act, [t for t in prof.tx_schedule if t >= 0])
    t_s = None
    if cfg is not None:
        slots = [cfg.idle_s + v + cfg.ramp_end_s for v in cfg.chirp_idle_var_s] * cfg.n_loops
        first = [cfg.idle_s + v + cfg.adc_start_s for v in cfg.chirp_idle_var_s] * cfg.n_loops
        if x.shape[0] % cfg.chirps_per_frame:
            raise LocalizerError(f"{args.files[0]}: {x.shape[0]} chirps are not whole frames of {cfg.chirps_per_frame} "
                                 f"(numLoops {cfg.n_loops} x {len(cfg.chirp_tx)} chirps) from {cfg.source}")
        t_s = chirp_times(x.shape[0], cfg.chirps_per_frame, slots, cfg.frame_period_s or None, first)
    elif args.frame_period_ms is not None:
        n_act = len([t for t in prof.tx_schedule if t >= 0])
        per_frame = x.shape[0]
        t_s = chirp_times(x.shape[0], per_frame, prof.chirp_period_s * len(prof.tx_schedule) / n_act,
                          args.frame_period_ms * 1e-3)
    meta = {"source": f"numpy array {args.files[0].name}", "virtual": bool(args.virtual),
            "unsigned16": bool(args.unsigned16)}
    return write_capture(out, x, prof, tx_index=tx, t_s=t_s, plan=plan, meta=meta,
                         adc_codes=codes or None,
                         volts_per_lsb=(1.0 / 2 ** (prof.adc_bits - 1)) if codes else None)


def run(args: argparse.Namespace) -> int:
    check_new_file(args.out, "--out", getattr(args, "force", False))   # before any recording is read
    plan = None
    if args.plan is not None:
        try:
            plan = json.loads(args.plan.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise LocalizerError(f"--plan {args.plan}: not a readable JSON frequency plan ({exc})") from None
    kind = _kind(args)
    # converted under a scratch name and renamed to --out only when complete and readable
    with Outputs(force=getattr(args, "force", False)) as outs:
        tmp = outs.file(args.out, "--out")
        _convert(args, kind, plan, tmp)
        line = _describe(tmp, args.out)
    print(line)
    return 0


def _convert(args: argparse.Namespace, kind: str, plan, tmp: Path) -> Path:
    if kind == "dca1000":
        from localizer.importers import import_dca1000

        if args.config is None:
            raise LocalizerError("import adc_data.bin: give --config (the *.mmwave.json, *.setup.json or SDK .cfg "
                                 "that recorded it)")
        return import_dca1000(args.files, args.config, tmp, board=args.board, dca_json=args.dca_config, plan=plan)
    if kind == "tinyrad":
        from localizer.importers import import_tinyrad

        if len(args.files) != 1:
            raise LocalizerError("import: give exactly one TinyRad .mat file")
        from localizer.importers.arrays import truth_from_csv

        return import_tinyrad(args.files[0], tmp, plan=plan,
                              truth=truth_from_csv(args.truth) if args.truth is not None else None)
    return _numpy(args, plan, tmp)


def _describe(out: Path, final: Path) -> str:
    """What the capture written to ``out`` (to become ``final``) holds (reading it back checks it)."""
    from localizer.capture import CaptureReader

    with CaptureReader(out) as r:
        p = r.profile
        return (f"wrote {final}: {r.n_chirps} chirps of {p.n_rx} Rx x {p.n_samples} "
                f"{'complex' if p.complex_sampling else 'real'} samples, profile {p.name} "
                f"(f0 {p.f0_hz / 1e9:.6g} GHz, B {p.bandwidth_hz / 1e6:.6g} MHz, {p.n_tx} Tx, schedule "
                f"{list(p.tx_schedule)}), format_version {r.format_version}")
