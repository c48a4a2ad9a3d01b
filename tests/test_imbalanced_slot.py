"""A disturbed sideband pair (PipelineConfig.max_sideband_imbalance_db) makes no fix of its own, but the slot it
keeps in the elevation tracker can complete the start-up; the fixes that start-up releases must not be lost.

Before the fix, the pipeline dropped what the tracker returned for such a slot: when it was the chirp that
completed a tag's ``init_chirps`` start-up, the ~80 start-up fixes vanished and their pending entries stayed.
"""

from __future__ import annotations

import numpy as np
import pytest

from localizer.capture import CaptureReader
from localizer.pipeline import Localizer
from localizer.scenarios import make_scenario
from localizer.simulate import simulate_to_capture


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    path = tmp_path_factory.mktemp("imb") / "four.h5"
    simulate_to_capture(make_scenario("four-tags", seed=5, duration_s=0.75), path, seed=5, duration_s=0.75)
    with CaptureReader(path) as r:
        return r.profile, r.plan, r.calibration, r.tx_calibration, r.read(0, len(r))


def _track(capture, block: int, disturb: int | None = None):
    """Fixes of the capture in blocks of ``block`` chirps; chirp ``disturb``'s tag-0 pair made 20 dB imbalanced."""
    prof, plan, cal, tcal, ch = capture
    loc = Localizer(prof, plan, calibration=cal, tx_calibration=tcal)
    measure = loc._measure
    ctx = {}

    def disturbed_measure(upper, lower, refine, wins, tx):
        pk = measure(upper, lower, refine, wins, tx)
        rows = np.nonzero(ctx["active"] + ctx["base"] == disturb)[0]
        if rows.size and pk.detected[rows[0], 0]:
            pk.snr_lo_db[rows[0], 0] -= 20.0
            ctx["hit"] = True
        return pk

    loc._measure = disturbed_measure
    fixes = []
    for a in range(0, ch.n_chirps, block):
        tx = ch.tx_index[a:a + block]
        ctx["base"], ctx["active"] = loc.n_chirps, np.nonzero(tx >= 0)[0]
        fixes += loc.process_block(ch.samples[a:a + block], ch.t_s[a:a + block], tx)
    fixes += loc.flush()
    return loc, [f for f in fixes if f.tag == loc.trackers[0].tag_id], ctx.get("hit", False)


@pytest.mark.parametrize("block", [128, 1], ids=["batched", "live"])
def test_a_disturbed_pair_that_completes_the_start_up_keeps_its_fixes(capture, block):
    loc0, clean, _ = _track(capture, block)
    init = loc0.trackers[0].elevation.config.init_chirps
    idx = sorted(f.chirp_index for f in clean)
    assert len(idx) > init + 10
    c_star = idx[init - 1]  # the chirp that completes tag 0's start-up
    loc, got, hit = _track(capture, block, disturb=c_star)
    assert hit and loc.n_imbalanced >= 1
    assert sorted(f.chirp_index for f in got) == [i for i in idx if i != c_star]
    assert not any(tr.pending for tr in loc.trackers)
