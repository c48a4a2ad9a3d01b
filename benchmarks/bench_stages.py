"""Per-stage CPU time of the batched pipeline, per chirp (issue 16 item 6; docs/localizer.md, Speed).

Runs ``Localizer.process_block`` on the 4-tag speed capture of ``bench_pipeline.py`` (simulated into
the work directory if it is not there), 128 chirps at a time from a fresh start, with timers around
each compiled stage, once with the leakage model and once without (``leakage_span=0``)::

    python benchmarks/bench_stages.py [--workdir DIR] [--chirps 512]

The timers add a little overhead; the whole-pipeline figure to quote is ``bench_pipeline.py --only speed``'s.
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import localizer.fit_kernels as FK  # noqa: E402
import localizer.peak_kernels as PK  # noqa: E402
import localizer.pipeline as P  # noqa: E402
import localizer.search_kernels as SK  # noqa: E402
import localizer.spectrum as S  # noqa: E402
from localizer.capture import CaptureReader  # noqa: E402
from localizer.scenarios import make_scenario  # noqa: E402
from localizer.simulate import simulate_to_capture  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "tagdesign-bench-pipeline")
    ap.add_argument("--chirps", type=int, default=512, help="chirps of the capture to process (default 512)")
    a = ap.parse_args(argv)
    a.workdir.mkdir(parents=True, exist_ok=True)
    path = a.workdir / "four.h5"  # the same capture as bench_pipeline.py's speed section
    if not path.exists():
        simulate_to_capture(make_scenario("four-tags", seed=1, duration_s=5.0), path, seed=1, duration_s=5.0)
    with CaptureReader(path) as r:
        ch = r.read(0, min(len(r), a.chirps))
        prof, plan, cal, tcal = r.profile, r.plan, r.calibration, r.tx_calibration
    x, t, tx = ch.samples, ch.t_s, ch.tx_index
    n = x.shape[0]
    acc: dict[str, float] = {}

    def timed(mod, name):
        f = getattr(mod, name)

        def g(*args, **kw):
            c0 = time.process_time()
            out = f(*args, **kw)
            acc[name] = acc.get(name, 0.0) + time.process_time() - c0
            return out
        setattr(mod, name, g)
        return f

    # entry points only (module attributes the pipeline looks up at call time; compiled callers are untouched)
    orig = {(m, nm): timed(m, nm) for m, nm in ((P, "raw_spectra"), (SK, "search_windows"), (PK, "detect_peaks"),
                                               (FK, "fit_and_store"))}
    measure = S.measure_peaks
    print(f"per chirp, CPU time, {n} chirps of {path.name}, 4 tags, 128 chirps per block")
    for label, span in (("with the leakage model", None), ("leakage model off", 0)):
        P.measure_peaks = measure if span is None else functools.partial(measure, leakage_span=span)
        timed(P, "measure_peaks")
        for rep in range(2):  # the first run compiles and warms up
            acc.clear()
            loc = P.Localizer(prof, plan, P.PipelineConfig(), calibration=cal, tx_calibration=tcal)
            c0 = time.process_time()
            for b in range(0, n, 128):
                loc.process_block(x[b:b + 128], t[b:b + 128], tx[b:b + 128])
            loc.flush()
            total = time.process_time() - c0
        P.measure_peaks = measure
        rest = total - acc["measure_peaks"] - acc["raw_spectra"]
        print(f"  {label}: total {1e3 * total / n:.4f} ms; FFT {1e3 * acc['raw_spectra'] / n:.4f}, search "
              f"{1e3 * acc['search_windows'] / n:.4f}, detection and bins {1e3 * acc['detect_peaks'] / n:.4f}, fit "
              f"{1e3 * acc['fit_and_store'] / n:.4f}, tracking and the rest {1e3 * rest / n:.4f}")
    for (m, nm), f in orig.items():
        setattr(m, nm, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
