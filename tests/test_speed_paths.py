"""The fast paths of issue 16 item 6 compute what the general ones do (bit for bit)."""

from __future__ import annotations

import numpy as np

from firmware_config.radar import get_profile
from localizer import tracker
from localizer.spectrum import centring


def test_scalar_position_solver_equals_the_vectorized_one(monkeypatch):
    prof = get_profile("dragonfly-24ghz")
    geom = tracker.Geometry(tx_m=prof.tx_array(), rx_centroid_m=prof.rx_array().mean(axis=0),
                            tx_mid_m=prof.tx_array()[:2].mean(axis=0))
    rng = np.random.default_rng(7)
    n = 300
    r = rng.uniform(0.3, 60.0, n)
    u = rng.uniform(-0.95, 0.95, n)
    w = rng.uniform(-0.5, 0.5, n) * np.sqrt(1 - u * u)
    tx = rng.integers(0, prof.n_tx, n)
    monkeypatch.setattr(tracker, "_SCALAR_MAX", 10 ** 6)
    fast = tracker.solve_positions(r, u, w, tx, geom)
    monkeypatch.setattr(tracker, "_SCALAR_MAX", -1)
    ref = tracker.solve_positions(r, u, w, tx, geom)
    assert np.array_equal(fast, ref)
    # a live chirp's fixes come as Python lists
    monkeypatch.setattr(tracker, "_SCALAR_MAX", 16)
    lists = tracker.solve_positions(r[:9].tolist(), u[:9].tolist(), w[:9].tolist(), tx[:9].tolist(), geom)
    assert np.array_equal(lists, ref[:9])
    # and both agree with the per-fix reference solver
    one = np.array([tracker.solve_position(float(r[i]), float(u[i]), float(w[i]), int(tx[i]), geom) for i in range(5)])
    assert np.allclose(one, ref[:5], atol=1e-9)


def test_cached_centring_is_the_closed_form_and_read_only():
    n = 4096
    c = centring(n)
    k = np.arange(n // 2 + 1)
    assert np.array_equal(c, np.exp(1j * np.pi * k * (n - 1) / n))
    assert centring(n) is c and not c.flags.writeable


def test_one_chirps_pair_quantities_in_floats_equal_the_blocks_numpy():
    from localizer.pipeline import Localizer
    from localizer.spectrum import PeakPairs

    prof = get_profile("dragonfly-24ghz")
    loc = Localizer(prof, [{"id": "a", "f_mod_hz": 150e3}, {"id": "b", "f_mod_hz": 300e3},
                           {"id": "c", "f_mod_hz": 450e3}])
    rng = np.random.default_rng(3)
    shape = (1, 3)
    pk = PeakPairs(np.array([[True, False, True]]), *(rng.uniform(1e5, 2e5, shape) for _ in range(2)),
                   *(rng.uniform(-0.5, 0.5, shape) for _ in range(2)), *(rng.uniform(-3, 3, shape) for _ in range(2)),
                   np.array([[31.0, 0.0, 45.0]]), np.array([[30.2, 0.0, 33.0]]))  # the third pair is imbalanced
    for name in ("f_up_hz", "f_lo_hz", "u_up", "u_lo", "phase_up", "phase_lo", "snr_up_db", "snr_lo_db"):
        getattr(pk, name)[0, 1] = np.nan
    one = loc._pair_quantities(pk)
    two = loc._pair_quantities(PeakPairs(*(np.concatenate([getattr(pk, f)] * 2) if getattr(pk, f) is not None else None
                                           for f in ("detected", "f_up_hz", "f_lo_hz", "u_up", "u_lo", "phase_up",
                                                     "phase_lo", "snr_up_db", "snr_lo_db"))))
    assert one[5][0] == [False, False, True]  # the balance gate, both ways
    for a, b in zip(one, two):
        for t in (0, 2):
            assert a[0][t] == b[0][t]  # bit for bit
