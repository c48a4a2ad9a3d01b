"""``tagdesign simulate --scenario NAME --out FILE.h5``: simulate a radar capture from first principles."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import importlib.util
import sys
import time
import warnings
from pathlib import Path

from ..errors import DesignError
from ..progress import stderr_progress

ORDER = 60


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a radar capture (HDF5) of a scenario",
                       description="Synthesize the raw IF samples a MIMO FMCW radar records for a scenario (tags, "
                       "clutter, multipath, receiver noise, ADC) and write them, with the radar profile, the "
                       "frequency plan and the ground truth, to a capture file (docs/capture-format.md).")
    p.add_argument("--scenario", metavar="NAME", help="scenario name (see --list)")
    p.add_argument("--out", type=Path, metavar="FILE.h5", help="capture file to write")
    p.add_argument("--duration-s", type=float, default=None, help="capture duration (s); default: the scenario's")
    p.add_argument("--seed", type=int, default=0, help="random seed of the scenario and the simulation (default 0)")
    p.add_argument("--snr-db", type=float, default=None,
                   help="per-chirp SNR of every tag (dB; post-FFT, one Rx, upper fundamental peak) instead of the "
                        "link budget")
    p.add_argument("--radar", metavar="NAME", default=None, help="radar profile (dragonfly-24ghz, tinyrad-24ghz)")
    p.add_argument("--set", dest="options", action="append", default=[], metavar="KEY=VALUE",
                   help="scenario option, e.g. --set distance_m=3 --set azimuth_deg=20 (Python literals)")
    p.add_argument("--design", type=Path, default=None,
                   help="design file: simulate its radar (unless --radar) and set every tag's RCS to the design's "
                        "predicted modulated RCS towards boresight (from tagdesign.link when available)")
    p.add_argument("--plot", action="store_true",
                   help="also write FILE.png: the first chirp's spectrum with the plan's tag tones, and the truth")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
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


def _design_rcs_m2(design) -> float | None:
    """The design's predicted one-sideband modulated RCS towards boresight (m^2), None without tagdesign.link."""
    if importlib.util.find_spec("tagdesign.link") is None:
        return None
    from ..link import predicted_rcs_m2

    return float(predicted_rcs_m2(design))


def quicklook_png(capture: Path, out_png: Path) -> Path:
    """A quick-look figure of a capture: chirp 0's spectrum (Rx 0, dBV) with each plan tag's
    f_mod ± f_b marked from the truth, and the ground-truth trajectory (x, y, z vs time)."""
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI selects Agg)
    import numpy as np

    from localizer.capture import CaptureReader

    with CaptureReader(capture) as r:
        p = r.profile
        c0 = r.read(0, 1)
        x = c0.samples[0, 0]
        w = np.hanning(x.shape[-1])
        X = np.fft.fft(x * w) / w.sum()
        f = np.fft.fftfreq(x.shape[-1], 1 / p.sample_rate_hz)
        keep = f >= 0 if not p.complex_sampling else slice(None)
        amp = 20 * np.log10(np.abs(X[keep]) * (1 if p.complex_sampling else 2) + 1e-12)
        fig, ax = plt.subplots(2, 1, figsize=(9, 7), constrained_layout=True)
        ax[0].plot(f[keep] / 1e3, amp, lw=0.6)
        ids = r.truth_tag_ids or []
        pos0 = c0.truth_pos_m[0] if c0.truth_pos_m is not None else None
        for tag in (r.plan or {}).get("tags", []):
            fm = float(tag["f_mod_hz"])
            if pos0 is not None and tag.get("id") in ids:
                fb = float(p.beat_frequency_hz(np.linalg.norm(pos0[ids.index(tag.get("id"))])))
                for fx in (fm - fb, fm + fb):
                    ax[0].axvline(fx / 1e3, color="C3", lw=0.8, alpha=0.6)
            ax[0].annotate(str(tag.get("id")), (fm / 1e3, amp.max()), color="C3", ha="center", va="bottom")
        ax[0].set_xlabel("IF frequency (kHz)")
        ax[0].set_ylabel("amplitude (dBV, Hann)")
        ax[0].set_title(f"{capture.name}: chirp 0, Rx 0 (tx {int(c0.tx_index[0])}); red: f_mod ± f_b of each tag")
        if r.truth_tag_ids is not None:
            t, pos = [], []
            step = max(1, r.n_chirps // 2000)
            for ch in r.iter_chunks(512):
                t.append(ch.t_s[::step])
                pos.append(ch.truth_pos_m[::step])
            t, pos = np.concatenate(t), np.concatenate(pos)
            for j, tid in enumerate(r.truth_tag_ids):
                for a, lab in enumerate("xyz"):
                    ax[1].plot(t, pos[:, j, a], color=f"C{a}", lw=1, alpha=0.9 if j == 0 else 0.5,
                               label=f"{lab}" if j == 0 else None)
            ax[1].set_xlabel("time (s)")
            ax[1].set_ylabel("truth position (m)")
            ax[1].legend(title="radar frame", ncol=3)
        else:
            ax[1].axis("off")
        fig.savefig(out_png, dpi=110)
        plt.close(fig)
    return out_png


def run(args: argparse.Namespace) -> int:
    from localizer.scenarios import SCENARIO_HELP, SCENARIOS, make_scenario
    from localizer.simulate import count_chirps, expected_snr_db, simulate_to_capture

    if args.list:
        w = max(map(len, SCENARIOS))
        for name in SCENARIOS:
            print(f"{name:<{w}}  {SCENARIO_HELP.get(name, '')}")
        return 0
    if not args.scenario or not args.out:
        raise DesignError("command line", "--scenario/--out", None, "--scenario NAME --out FILE.h5 (or --list)",
                          problem="missing option")
    opts = _parse_options(args.options)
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
        rcs = _design_rcs_m2(design)
        if rcs is None:
            warnings.warn(f"{design.source_label}: no link budget (tagdesign.link) in this build, so the tags keep "
                          f"the scenario's RCS ({sc.tags[0].rcs_m2:g} m^2); the design only sets the radar")
        else:
            sc = sc.with_changes(tags=tuple(dataclasses.replace(t, rcs_m2=rcs) for t in sc.tags))
            print(f"tag RCS from {design.source_label}: {rcs:.4g} m^2 per sideband (boresight)", file=sys.stderr)
    p = sc.profile
    n = count_chirps(p, sc.duration_s)
    print(f"scenario {sc.name!r}: {sc.description}; radar {p.name}; {len(sc.tags)} tag(s); "
          f"{sc.duration_s:g} s = {n} sampled chirps of {p.n_rx} x {p.n_samples}", file=sys.stderr)
    t0 = time.perf_counter()
    prog = (lambda *a: None) if args.quiet else stderr_progress()
    simulate_to_capture(sc, args.out, seed=args.seed, progress=prog)
    dt = time.perf_counter() - t0
    for i, t in enumerate(sc.tags):
        print(f"  tag {t.id!r}: f_mod {t.f_mod_hz / 1e3:.3f} kHz, per-chirp SNR at start {expected_snr_db(sc, i):.1f} dB")
    size_mb = args.out.stat().st_size / 1e6
    print(f"wrote {args.out} ({n} chirps, {size_mb:.1f} MB) in {dt:.1f} s ({n / max(dt, 1e-9):.0f} chirps/s)")
    if args.plot:
        png = quicklook_png(args.out, args.out.with_suffix(".png"))
        print(f"wrote {png}")
    return 0
