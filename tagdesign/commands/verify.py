"""``tagdesign verify DESIGN --capture FILE.h5 --distance-m D``: does the fabricated tag work as designed?

Exit status: 0 every check passed, 1 a check failed, 2 bad input (one ``error:`` line).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..errors import DesignError
from ._args import POSITIVE_S, add_force, number
from ._outputs import Outputs, check_new_directory

ORDER = 80

DISTANCE_M = number(gt=0.0, le=1.0e5, unit="m")
ANGLE_DEG = number(gt=-90.0, lt=90.0, unit="deg")
REPORT_FILES = ("report.md", "summary.json")
"""What every verify run writes into --out DIR (the plots and a --port recording besides)."""
BENCH_CAPTURE = "bench-capture.h5"

_TOLERANCES = (
    # option (engineer units), argparse type, help, [verify] spec field (SI), conversion to SI (as tagdesign.design's)
    ("f_mod_tolerance_pct", number(gt=0.0, le=100.0, unit="%"),
     "frequency window half-width around the planned nominal (%%); default: LTC6906 worst case",
     "f_mod_tolerance", lambda pct: pct * 1e-2),
    ("range_tolerance_m", number(gt=0.0, le=1.0e5, unit="m"), "allowed |median range - distance| (m)",
     "range_tolerance_m", float),
    ("azimuth_tolerance_deg", number(gt=0.0, le=180.0, unit="deg"), "allowed |median azimuth - bench| (deg)",
     "azimuth_tolerance_rad", math.radians),
    ("elevation_tolerance_deg", number(gt=0.0, le=180.0, unit="deg"), "allowed |median elevation - bench| (deg)",
     "elevation_tolerance_rad", math.radians),
    ("snr_tolerance_db", number(gt=0.0, le=200.0, unit="dB"), "SNR may fall this far below the prediction (dB)",
     "snr_tolerance_db", float),
    ("rcs_tolerance_db", number(gt=0.0, le=200.0, unit="dB"), "allowed |measured - predicted RCS| (dB)",
     "rcs_tolerance_db", float),
    ("min_detection_fraction", number(gt=0.0, le=1.0), "fraction of chirps the tag must be found on (0-1)",
     "min_detection_fraction", float),
    ("required_range_m", number(gt=0.0, le=1.0e5, unit="m"), "check the implied eq. 14 maximum range against this (m)",
     "required_range_m", float),
    ("coverage_tolerance_deg", number(gt=0.0, le=360.0, unit="deg"),
     "turntable: allowed |measured - predicted coverage| (deg)", "coverage_tolerance_rad", math.radians),
    ("s11_max_db", number(ge=-60.0, le=0.0, unit="dB"), "patch |S11| at the carrier must be below (dB)",
     "s11_max_db", float),
    ("switch_tolerance_db", number(gt=0.0, le=200.0, unit="dB"),
     "switch modulation efficiency may fall this far below the model (dB)", "switch_tolerance_db", float),
)


def _tolerance_overrides(args: argparse.Namespace) -> dict[str, float]:
    """The tolerance options given on the command line, as SI ``[verify]`` spec fields."""
    out = {}
    for name, _, _, field, to_si in _TOLERANCES:
        v = getattr(args, name)
        if v is not None:
            out[field] = to_si(v)
    return out


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("verify", help="verify a fabricated tag against its design from bench captures",
                       description="Check a fabricated tag against its design from a bench capture: modulation "
                       "frequency vs the planned LTC6906 resistor (naming the resistor/strapping a wrong value "
                       "corresponds to), range/azimuth/elevation vs the bench geometry, SNR, the modulated RCS "
                       "through the radar equation (calibrated by a reference target) vs the prediction, the "
                       "implied maximum range, detection stability; turntable patterns; measured S11 and switch "
                       "states. Writes a Markdown report with plots into --out. Exit 0 all checks pass, 1 a check "
                       "failed, 2 bad input. Tolerances come from the design's [verify] section or the options.")
    p.add_argument("design", type=Path, metavar="DESIGN", help="the tag's design file (.toml)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--capture", type=Path, metavar="FILE.h5", help="bench capture (docs/capture-format.md)")
    src.add_argument("--port", metavar="PORT", help="record the bench capture live from this serial port / URL")
    p.add_argument("--port-chirps", type=number(ge=1, le=10_000_000, integer=True), default=64, metavar="N", help="with --port: chirps to record (default 64)")
    p.add_argument("--port-timeout-s", type=POSITIVE_S, default=10.0, metavar="S",
                   help="with --port: give up when no byte arrives for S seconds (default 10)")
    p.add_argument("--distance-m", type=DISTANCE_M, required=True, metavar="D",
                   help="radar-to-tag distance measured on the bench (m)")
    p.add_argument("--azimuth-deg", type=ANGLE_DEG, metavar="A", help="tag azimuth seen from the radar (deg, + towards +x)")
    p.add_argument("--elevation-deg", type=ANGLE_DEG, metavar="E", help="tag elevation seen from the radar (deg, + up)")
    p.add_argument("--tag-azimuth-deg", type=ANGLE_DEG, default=0.0, metavar="A",
                   help="radar direction in the tag's frame, azimuth (deg); 0 when the tag faces the radar")
    p.add_argument("--tag-elevation-deg", type=ANGLE_DEG, default=0.0, metavar="E",
                   help="radar direction in the tag's frame, elevation (deg)")
    g = p.add_argument_group("RCS calibration (paper section 6.1: a reference target of known RCS)")
    g.add_argument("--reference", type=Path, metavar="FILE.h5", help="capture of the reference target")
    g.add_argument("--reference-rcs-dbsm", type=number(ge=-100.0, le=60.0, unit="dBsm"), metavar="X", help="its modulated RCS, one sideband (dBsm)")
    g.add_argument("--reference-distance-m", type=DISTANCE_M, metavar="R", help="its distance (m)")
    g = p.add_argument_group("measured S-parameters (Touchstone, replace the model's terms)")
    g.add_argument("--s11", type=Path, metavar="FILE", help="patch S11 (.s1p or .s2p, port 1)")
    g.add_argument("--switch-on", type=Path, metavar="FILE", help="switch ON state (.s2p, gate port 1, drain port 2)")
    g.add_argument("--switch-off", type=Path, metavar="FILE", help="switch OFF state (.s2p)")
    p.add_argument("--turntable", type=Path, metavar="DIR",
                   help="turntable set: DIR/angles.csv (plane, angle_deg, file) and the captures")
    p.add_argument("--out", type=Path, default=Path("verify-report"), metavar="DIR",
                   help="report directory (default ./verify-report; created; its report files are replaced only "
                        "with --force, other files stay)")
    g = p.add_argument_group("tolerances (override the design's [verify] section)")
    for name, typ, hlp, _, _ in _TOLERANCES:
        g.add_argument("--" + name.replace("_", "-"), type=typ, default=None, help=hlp)
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_force(p, "the report files in --out DIR")
    p.set_defaults(func=run)


def _check_args(args: argparse.Namespace) -> None:
    """The checks that involve several options (each number's range is its argparse type's)."""
    if args.capture is None and args.port is None and args.turntable is None:
        raise DesignError("command line", "--capture / --port / --turntable", None,
                          "--capture FILE.h5, --port PORT or --turntable DIR", problem="missing option")
    ref = (args.reference, args.reference_rcs_dbsm, args.reference_distance_m)
    if any(x is not None for x in ref) and not all(x is not None for x in ref):
        raise DesignError("command line", "--reference / --reference-rcs-dbsm / --reference-distance-m",
                          "only some given", "all three together (the reference capture, its RCS and its distance)")
    if (args.switch_on is None) != (args.switch_off is None):
        raise DesignError("command line", "--switch-on / --switch-off", "only one given", "both states, or neither")
    for f in ("capture", "reference"):
        pth = getattr(args, f)
        if pth is not None and not pth.is_file():
            raise DesignError(str(pth), f"--{f}", str(pth), "an existing capture file (.h5)", problem="file not found")
    check_new_directory(args.out, "--out", getattr(args, "force", False),
                        REPORT_FILES + ((BENCH_CAPTURE,) if args.port is not None else ()))


def record_from_port(port: str, profile, path: Path, n_chirps: int, idle_timeout_s: float) -> Path:
    """Record ``n_chirps`` chirps from a radar streaming on ``port`` into a new capture ``path`` (which must not exist).

    Uses the serial reader of :mod:`localizer.live` (docs/serial-protocol.md).

    Raises
    ------
    DesignError
        If no chirp arrived.
    """
    from localizer.live import LiveSession
    from localizer.serial_port import SerialChirpReader

    reader = SerialChirpReader.for_profile(port, profile, idle_timeout_s=idle_timeout_s)
    vpl = 1.0 / 2 ** (profile.adc_bits - 1)
    session = LiveSession(reader, profile, vpl, record=path, meta={"recorded_by": "tagdesign verify"})
    summary = session.run(max_chirps=n_chirps)
    if summary.recorded == 0:
        raise DesignError("command line", "--port", port, "a radar streaming chirps on that port",
                          problem=f"no chirp recorded ({summary.end_reason})")
    return path


def run(args: argparse.Namespace) -> int:
    _check_args(args)
    from pixel_array.sparams import analyze_s11

    from .. import link
    from .. import verify as V
    from ..design import load_design
    from ..models import build_models
    from ..progress import stderr_progress

    design = load_design(args.design)
    st = V.verify_settings(design, **_tolerance_overrides(args))
    prog = (lambda *a: None) if args.quiet else stderr_progress()
    bench = V.BenchGeometry(args.distance_m, args.azimuth_deg, args.elevation_deg, args.tag_azimuth_deg,
                            args.tag_elevation_deg)
    ref = None
    if args.reference is not None:
        ref = V.measure_reference(args.reference, args.reference_rcs_dbsm, args.reference_distance_m,
                                  threshold_db=st.pair_threshold_db)
    s11 = analyze_s11(args.s11, design.tag.frequency_hz) if args.s11 is not None else None
    models = build_models(design)   # once: the link of every check and plot comes from these
    sw = None
    if args.switch_on is not None:
        sw = V.measure_switch(design, args.switch_on, args.switch_off, link.design_link(design, models))
    capture = args.capture
    # the report (and a --port recording) go to a scratch directory, moved into --out only when complete
    with Outputs(force=getattr(args, "force", False)) as outs:
        out = outs.directory(args.out, "--out", REPORT_FILES)
        if args.port is not None:
            capture = record_from_port(args.port, design.radar, out / BENCH_CAPTURE, args.port_chirps,
                                       args.port_timeout_s)
            print(f"recorded {outs.final(capture)}", file=sys.stderr)
        v = None
        if capture is not None:
            v = V.verify_capture(design, capture, bench, st, ref, s11, sw, progress=prog, models=models)
            if args.port is not None:
                v.capture_path = outs.final(capture)   # where the recording will be, not its scratch name
        if args.turntable is not None:
            fm = v.pair.f_mod_hz if v is not None and v.pair is not None else None
            v = V.verify_turntable(design, args.turntable, args.distance_m, st, ref, s11, sw, f_mod_hz=fm,
                                   progress=prog, verification=v, models=models)
            if capture is None:
                # S-parameter checks belong to the run even without a bench capture
                V.add_sparameter_checks(v, design, st, s11, sw)
        rp = outs.final(V.write_report(v, design, out))
    w = max(len(c.name) for c in v.checks)
    print(f"{design.source_label}: bench verification of {design.name!r}")
    for c in v.checks:
        print(f"  {c.status:<4s}  {c.name:<{w}s}  {c.reason}")
    print(f"{'PASS' if v.passed else 'FAIL'}: {sum(c.passed is False for c in v.checks)} of "
          f"{sum(c.passed is not None for c in v.checks)} checks failed; report {rp}")
    return 0 if v.passed else 1
