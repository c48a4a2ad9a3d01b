"""The compiled tracking of :mod:`localizer.track_kernels` equals the Python reference (issue 16 item 6).

The stream is what the pipeline fed the elevation tracker on the drone flight with the lens tag's
floor bounce (``tests/data/drone_lens_tracker_inputs.npz``: its running-bias alarm is cleared by
the branch re-check), with three radial phases knocked 1.3 rad off (the exception hypotheses of
section 3.3), three rejected chirps, a 0.8 m range step (a restart) and a 0.2 s gap (a restart
after a flush). Every output and the trackers' final state must be the reference's bit for bit
(both are IEEE double arithmetic in the same order; see the module docstring of track_kernels).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from firmware_config.radar import get_profile
from localizer import track_kernels as K
from localizer.elevation import ElevationTracker
from localizer.pipeline import Localizer
from localizer.scenarios import bench_scenario
from localizer.simulate import simulate_chirps
from localizer.track_batch import update_stream

from make_pipeline_fixture import fixes_arrays
from test_elevation import D_TX, KAPPA, LAM, TC

DATA = Path(__file__).resolve().parent / "data" / "drone_lens_tracker_inputs.npz"
FIELDS = ("t_s", "sin_elevation", "radial_velocity_mps", "range_m", "exception", "index", "range_chirp_m",
          "sigma_sin_elevation")


def _stream():
    d = np.load(DATA)
    t, th, r, snr = (d[k].astype(float) for k in ("t_s", "theta", "range_meas_m", "snr_db"))
    tx = d["tx_index"].astype(int)
    th[300:303] += 1.3  # phase slips: the hypothesis test picks the branch
    th[[150, 420, 421]] = np.nan  # rejected chirps (the caller's gate)
    r[700:] += 0.8  # a range step: the track restarts
    keep = np.ones(t.size, bool)
    keep[900:930] = False  # a 0.2 s gap: flush and restart
    idx = np.arange(t.size)
    idx[[150, 420, 421]] = -1
    return t[keep], tx[keep], th[keep], r[keep], snr[keep], idx[keep]


def _tracker() -> ElevationTracker:
    return ElevationTracker(wavelength_m=LAM, d_tx_m=D_TX, tx_to_tx_s=TC, doppler_s=KAPPA)


def _as_tuple(o) -> tuple:
    return tuple(getattr(o, f) for f in FIELDS)


def _same(a, b) -> bool:
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def test_compiled_steps_equal_the_python_tracker_through_exceptions_alarms_and_restarts():
    t, tx, th, r, snr, idx = _stream()
    ref = _tracker()
    want = []
    for i in range(t.size):
        want += [_as_tuple(o) for o in ref.update(float(t[i]), int(tx[i]), float(th[i]), float(r[i]), float(snr[i]),
                                                  int(idx[i]))]
    # the stream exercises every rare event the kernel hands back to Python
    assert ref.n_exceptions >= 5 and ref.n_restarts >= 2 and ref.n_bias_alarms_cleared >= 1
    trk = _tracker()
    out, valid, py = update_stream(trk, t, tx, th, r, snr, idx)
    py_at = dict(py)
    got = []
    for k in range(t.size):
        if valid[k]:
            se, v, rng, exc, rch, sse = out[k].tolist()
            got.append((float(t[k]), se, v, rng, bool(exc), int(idx[k]), rch, sse))
        got += [_as_tuple(o) for o in py_at.get(k, [])]
    assert valid.sum() > 0.6 * len(want)  # most chirps ran compiled
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert all(_same(a, b) for a, b in zip(g, w)), (g, w)
    assert (trk.n_exceptions, trk.n_restarts, trk.n_bias_alarms_cleared) == (ref.n_exceptions, ref.n_restarts,
                                                                             ref.n_bias_alarms_cleared)
    s_ref, s_got, h_ref, h_got = np.empty(K.N_STATE), np.empty(K.N_STATE), np.zeros(K.N_HIST), np.zeros(K.N_HIST)
    K.pack_tracker(ref, s_ref, h_ref)
    K.pack_tracker(trk, s_got, h_got)
    assert np.array_equal(s_ref, s_got) and np.array_equal(h_ref, h_got)
    assert list(ref.recent) == list(trk.recent)


def test_pack_and_unpack_round_trip_the_tracker_state():
    t, tx, th, r, snr, idx = _stream()
    trk = _tracker()
    for i in range(200):
        trk.update(float(t[i]), int(tx[i]), float(th[i]), float(r[i]), float(snr[i]), int(idx[i]))
    s, h = np.empty(K.N_STATE), np.zeros(K.N_HIST)
    K.pack_tracker(trk, s, h)
    before = (trk.radial.x, trk.radial.P, trk.elev.x, trk.elev.P, dict(trk.last), trk.prev, trk.prev_beta_rate,
              list(trk.beta_hist), trk.noise_beta, trk.innov_n, trk.last_t)
    K.unpack_tracker(trk, s, h)
    after = (trk.radial.x, trk.radial.P, trk.elev.x, trk.elev.P, dict(trk.last), trk.prev, trk.prev_beta_rate,
             list(trk.beta_hist), trk.noise_beta, trk.innov_n, trk.last_t)
    assert before == after


@pytest.mark.parametrize("name", ["awr1843-77ghz", "xwr1642-77ghz"])
def test_batched_kernels_give_the_reference_fixes_on_boards_with_a_virtual_array(name, monkeypatch):
    # Tx at one height but different x (and, on the AWR1843, one above): the Tx-phase move to the
    # reference column and the pair azimuth run in the kernels; the four-tag fixture has neither
    prof = get_profile(name)
    sc = bench_scenario(3, distance_m=3.0, azimuth_deg=10.0, elevation_deg=5.0, f_mod_hz=1.0e6, radar=prof,
                        snr_db=25.0)
    chirps = list(simulate_chirps(sc, seed=3, n_chirps=240))
    x = np.stack([c[0] for c in chirps]).astype(float)
    if prof.complex_sampling and x.ndim == 4:  # int16 I/Q codes
        x = x[..., 0] + 1j * x[..., 1]
    t, tx = np.array([c[1] for c in chirps]), np.array([c[2] for c in chirps])
    truth = np.stack([c[3] for c in chirps])

    def run(flag: bool, sizes: tuple) -> dict:
        monkeypatch.setattr(Localizer, "batch_kernels", flag)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loc = Localizer(prof, [{"id": "0", "f_mod_hz": 1.0e6}])
        fixes, a, i = [], 0, 0
        while a < t.size:  # blocks of these sizes in turn (a live session: one at a time, then a backlog)
            m = sizes[i % len(sizes)]
            fixes += loc.process_block(x[a:a + m], t[a:a + m], tx[a:a + m], truth[a:a + m])
            a, i = a + m, i + 1
        return fixes_arrays(fixes + loc.flush())

    # kernels only; kernels and the Python path interleaved (the windows follow the block boundaries, so
    # each is compared with the Python reference on the same blocks)
    for sizes in ((64,), (1, 1, 9, 1, 30, 2, 17)):
        ref, got = run(False, sizes), run(True, sizes)
        assert ref["x_m"].size > 100 and len(set(ref["tx_index"].tolist())) > 1
        for k in ref:
            assert np.array_equal(got[k], ref[k], equal_nan=ref[k].dtype.kind == "f"), (sizes, k)


@pytest.mark.parametrize("opts", [dict(robust_gaps=True), dict(robust_gaps=False, beta0=1.2), dict(extrapolate=True),
                                  dict(acceleration_model=False, robust_gaps=True), dict(beta_unwrapped=True)])
def test_compiled_algorithm1_loop_equals_the_reference(opts):
    from localizer.algorithm1 import algorithm1
    rng = np.random.default_rng(7)
    n = 400
    t = np.arange(n) * TC
    r = 7.0 + 0.6 * t + 1.5 * t * t + 0.02 * np.sin(40 * t)  # accelerating: the pi/2 rule is stressed
    tx = np.arange(n) % 2
    th = np.mod(4 * math.pi * r / LAM + tx * 0.4 + rng.normal(0, 0.08, n), math.pi)
    th[rng.choice(n, 40, replace=False)] = np.nan  # rejected chirps, some in runs
    th[200:203] = np.nan
    kw = dict(opts)
    if kw.pop("beta_unwrapped", False):
        kw["beta_unwrapped"] = algorithm1(th, tx, LAM, D_TX, TC, robust_gaps=True).beta + math.pi
    a = algorithm1(th, tx, LAM, D_TX, TC, **kw)
    b = algorithm1(th, tx, LAM, D_TX, TC, compiled=True, **kw)
    assert np.isfinite(a.delta).sum() > 250
    for f in ("beta", "alpha", "delta", "sin_elevation", "velocity_mps"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
