"""Write tests/data/drone_lens_tracker_inputs.npz: what the pipeline feeds the elevation tracker.

The drone flight of ``benchmarks/bench_pipeline.py`` section [2] with the lens tag's floor bounce
(``make_scenario("drone", seed=1, duration_s=10.0)``, captured with ``simulate_to_capture(...,
seed=1)``), tracked by ``localizer.pipeline``: for each chirp the arguments of
``ElevationTracker.update`` (t_s, tx_index, theta, range_meas_m, snr_db) and the true sin(elevation)
seen from the Tx midpoint. Only the first ``N_KEEP`` chirps are kept (the part that restarted the
track on main ea0612d: a running-bias alarm at 6.15 s on the right branch, then a start-up on the
other hypothesis of eq. 10). ``tests/test_running_branch.py`` replays them.

Run from the worktree root: ``python tests/make_tracker_inputs_fixture.py`` (about a minute).
The inputs depend on the simulator and the spectrum stage, not on the tracker under test.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import localizer.elevation as elevation  # noqa: E402
from localizer.capture import CaptureReader  # noqa: E402
from localizer.pipeline import track_capture  # noqa: E402
from localizer.scenarios import make_scenario  # noqa: E402
from localizer.simulate import simulate_to_capture  # noqa: E402

OUT = ROOT / "tests" / "data" / "drone_lens_tracker_inputs.npz"
N_KEEP = 1100  # 7.5 s


def main() -> int:
    rows: list[tuple] = []
    update = elevation.ElevationTracker.update

    def recording(self, t_s, tx_index, theta, range_meas_m, snr_db=20.0, index=0):
        rows.append((t_s, tx_index, theta, range_meas_m, snr_db, index))
        return update(self, t_s, tx_index, theta, range_meas_m, snr_db, index)

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "drone.h5"
        simulate_to_capture(make_scenario("drone", seed=1, duration_s=10.0), path, seed=1, duration_s=10.0)
        elevation.ElevationTracker.update = recording
        try:
            with CaptureReader(path) as r:
                track_capture(r)
                prof = r.profile
                truth = np.vstack([np.asarray(ch.truth_pos_m, float)[:, 0] for ch in r.iter_chunks(256)])
        finally:
            elevation.ElevationTracker.update = update
    a = np.array(rows[:N_KEEP], float)
    chirp = a[:, 5].astype(int)   # the pipeline's key: the chirp's index in the capture (one tag)
    p = truth[chirp] - prof.tx_array().mean(axis=0)   # the capture's truth is at the chirp's middle
    sin_el = p[:, 2] / np.linalg.norm(p, axis=1)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    np.savez_compressed(OUT, t_s=a[:, 0], tx_index=a[:, 1].astype(np.int8), theta=a[:, 2], range_meas_m=a[:, 3],
                        snr_db=a[:, 4], true_sin_elevation=sin_el, source_commit=np.array(commit))
    print(f"wrote {OUT} ({len(a)} chirps, from {commit})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
