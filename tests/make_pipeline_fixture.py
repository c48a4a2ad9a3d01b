"""Write tests/data/pipeline_fixes_four_tags.npz: the fixes of short seeded 4-tag captures (reference output).

Run from the worktree root: ``python tests/make_pipeline_fixture.py``. It was run once on main at
the commit recorded in the file (before the issue-16 item-6 speed work), so that
``tests/test_pipeline_equality.py`` can check that a faster pipeline gives the same fixes. Rerun only
on purpose (a deliberate change of the estimates), from a tree without the change under test
(``git archive COMMIT | tar -x -C DIR``, this script copied in, ``FIXTURE_SOURCE_COMMIT=COMMIT``), and
say so in the commit. Regenerated from main 58506f4 (the joint tone-and-leakage fit of f23808b,
before any of the speed work), then from branch h41-leak 3a58f0a (a deliberate change of the fit:
the other tags' tones subtracted before the leakage test, the test with per-channel tone amplitudes;
the accuracy benchmarks unchanged; the fixes moved by <= 0.43 mm, 0.005 deg azimuth, 0.007 deg
elevation and 0.51 dB of SNR on the clean capture, <= 0.04 mm and 0.0012 deg with clutter), then
from main's integration of h44-fit (a deliberate change of the leakage test: each Rx channel's tone at
its own beat frequency; the accuracy benchmarks unchanged; the clean fixes moved by <= 0.30 mm, 0.007
deg azimuth, 0.005 deg elevation and 0.50 dB of SNR, the cluttered ones by <= 1e-12).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from localizer.capture import CaptureReader  # noqa: E402
from localizer.pipeline import CSV_COLUMNS, Localizer, track_capture  # noqa: E402
from localizer.scenarios import make_scenario  # noqa: E402
from localizer.simulate import simulate_to_capture  # noqa: E402

# (key, scenario name, seed, duration): a clean room and one with strong clutter (leakage-model path)
CASES = (("four", "four-tags", 3, 1.0), ("clutter", "clutter-four-tags", 3, 0.8))
OUT = ROOT / "tests" / "data" / "pipeline_fixes_four_tags.npz"


def capture_path(workdir: Path, name: str, seed: int, duration_s: float) -> Path:
    path = workdir / f"{name}_{seed}_{duration_s:g}.h5"
    if not path.exists():
        simulate_to_capture(make_scenario(name, seed=seed, duration_s=duration_s), path, seed=seed,
                            duration_s=duration_s)
    return path


def fixes_arrays(fixes) -> dict[str, np.ndarray]:
    out = {}
    for k in CSV_COLUMNS:
        vals = [getattr(f, k) for f in fixes]
        out[k] = np.array(vals, dtype=str if k == "tag" else (bool if k == "exception" else float))
    return out


def one_at_a_time(path: Path) -> list:
    with CaptureReader(path) as r:
        ch = r.read(0, len(r))
        loc = Localizer(r.profile, r.plan, calibration=r.calibration, tx_calibration=r.tx_calibration,
                        virtual_calibration=r.virtual_calibration)
    fixes = []
    for i in range(ch.n_chirps):
        fixes += loc.process_chirp(ch.samples[i], ch.t_s[i], ch.tx_index[i])
    return fixes + loc.flush()


def main() -> int:
    workdir = Path(tempfile.gettempdir()) / "tagdesign-pipeline-fixture"
    workdir.mkdir(exist_ok=True)
    data: dict[str, np.ndarray] = {}
    for key, name, seed, dur in CASES:
        path = capture_path(workdir, name, seed, dur)
        with CaptureReader(path) as r:
            batched = track_capture(r)
        for mode, fixes in (("batched", batched), ("single", one_at_a_time(path))):
            for k, v in fixes_arrays(fixes).items():
                data[f"{key}/{mode}/{k}"] = v
    commit = (os.environ.get("FIXTURE_SOURCE_COMMIT")  # when run from an exported tree (git archive)
              or subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip())
    data["meta/commit"] = np.array(commit)
    data["meta/cases"] = np.array([f"{k}:{n}:{s}:{d:g}" for k, n, s, d in CASES])
    np.savez_compressed(OUT, **data)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes) from commit {commit}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
