"""The running velocity-branch check of the elevation tracker (issue 16 item 3) under multipath.

The tracker restarts a track whose range innovations keep a bias (EWMA of 0.1 beyond 4 sigma of
white innovations, at least 5 cm): a wrong velocity branch drifts the ranges by lambda_c/(8 T_C)
= 0.23 m/s. A floor bounce's range wobble is correlated over tens of chirps, not white: on the
drone flight of ``benchmarks/bench_pipeline.py`` [2] (lens-tag floor bounce) it raised that EWMA
to 6-9 cm at 6.0-6.3 s on the right branch, the track restarted and the new start-up, on the same
wobble, took the other hypothesis of eq. 10 (elevation 6.7 deg off for 0.7 s, then a second
restart). The alarm now re-checks the branch on the track's last ~2.2 s of ranges and restarts
only if j +- 1 fits them better. Each test runs in well under a second.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from localizer.elevation import ElevationTracker

from test_elevation import D_TX, KAPPA, LAM, TC, phases

DATA = Path(__file__).resolve().parent / "data" / "drone_lens_tracker_inputs.npz"


def _tracker() -> ElevationTracker:
    return ElevationTracker(wavelength_m=LAM, d_tx_m=D_TX, tx_to_tx_s=TC, doppler_s=KAPPA)


def _replay(trk, t, tx, theta, r, snr):
    outs = []
    for i in range(len(t)):
        outs += trk.update(float(t[i]), int(tx[i]), float(theta[i]), float(r[i]), float(snr[i]), i)
    return outs + trk.flush()


def test_floor_bounce_wobble_on_the_right_branch_does_not_restart_the_drone():
    # what the pipeline fed the tracker on that capture (tests/make_tracker_inputs_fixture.py)
    d = np.load(DATA)
    trk = _tracker()
    outs = _replay(trk, d["t_s"], d["tx_index"], d["theta"], d["range_meas_m"], d["snr_db"])
    idx = np.array([o.index for o in outs])
    s = np.array([o.sin_elevation for o in outs])
    err = np.degrees(np.abs(np.arcsin(s) - np.arcsin(d["true_sin_elevation"][idx])))
    assert np.nanmax(err[idx >= 80]) < 3.0  # no elevation slip (a slip costs 7.2 deg); main ea0612d: 7.1 deg
    assert trk.n_restarts == 0  # main ea0612d: 2 restarts
    assert trk.n_bias_alarms_cleared >= 1  # the EWMA alarm did fire on the wobble; the re-check kept the track


def test_a_wrong_running_branch_is_still_restarted(monkeypatch):
    # a clean drone-like flight whose first start-up is forced one velocity branch off (v + dv: the
    # other hypothesis of eq. 10); the ranges refute it and the track must restart onto the right one
    rng = np.random.default_rng(31)
    n = 440
    t = np.arange(n) * TC
    r = 7.0 + 0.8 / (2 * math.pi * 0.25) * np.sin(2 * math.pi * 0.25 * t)
    v = 0.8 * np.cos(2 * math.pi * 0.25 * t)
    sin_el = np.full(n, math.sin(math.radians(2.0)))
    th, tx = phases(r, sin_el, rng, 0.01)
    r_meas = r + KAPPA * v + rng.normal(0.0, 0.005, n)
    branch = ElevationTracker._branch
    calls = []

    def first_one_off(self, *args):
        j, m = branch(self, *args)
        calls.append(j)
        return (j + 1 if len(calls) == 1 else j), m

    monkeypatch.setattr(ElevationTracker, "_branch", first_one_off)
    monkeypatch.setattr(ElevationTracker, "compiled_startup", False)  # _branch is the Python reference's
    trk = _tracker()
    outs = _replay(trk, t, tx, th, r_meas, np.full(n, 30.0))
    idx = np.array([o.index for o in outs])
    err = np.degrees(np.abs(np.arcsin(np.array([o.sin_elevation for o in outs])) - math.radians(2.0)))
    assert np.nanmedian(err[idx < 80]) > 5.0  # the forced start-up was on the other hypothesis
    assert trk.n_restarts >= 1 and len(calls) >= 2
    assert np.nanmax(err[idx * TC > 1.5]) < 1.0  # back on the right branch within 1 s
