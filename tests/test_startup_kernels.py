"""The compiled start-up of the elevation tracker (localizer.startup_kernels) against its Python reference.

``ElevationTracker._initialise`` runs :func:`localizer.startup_kernels.startup_core`; the Python and
numpy method ``_initialise_reference`` is the reference. Both start from copies of the same buffered
chirps; their outputs and the trackers' states afterwards must agree: equal branch decisions, equal
outputs (the per-chirp values are the same operations on IEEE doubles), filter starts to 1e-12
(closed-form line fits in place of ``np.polyfit``). Synthetic start-ups: constant velocity, an
acceleration beyond eq. 11 (another acceleration branch), rejected chirps and disturbed slots, a
start-up no branch explains (the restart), a single Tx, evenly spaced times (np.gradient's scalar
spacing), a buffer longer than numpy's 128-element summation block, and too few chirps (the kernel
leaves those to the reference).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from localizer.elevation import ElevationConfig, ElevationTracker

from test_elevation import A_MAX, D_TX, KAPPA, LAM, TC, phases


def _tracker(d_tx=D_TX, tc=TC, **cfg) -> ElevationTracker:
    return ElevationTracker(wavelength_m=LAM, d_tx_m=d_tx, tx_to_tx_s=tc, doppler_s=KAPPA,
                            config=ElevationConfig(**cfg))


def _fill(trk, t, tx, th, r, snr, index=None):
    index = np.arange(t.size) if index is None else index
    trk.buffer = [(float(a), int(b), float(c), float(d), float(e), int(f)) for a, b, c, d, e, f
                  in zip(t, tx, th, r, snr, index)]
    trk.last_t = float(t[-1])
    return trk


def _close(a, b, rel=1e-12):
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return abs(a - b) <= rel * max(1.0, abs(a))


def _compare(trk):
    """Run both paths on copies of ``trk``; assert they agree; return the reference's tracker and outputs."""
    ref, com = copy.deepcopy(trk), copy.deepcopy(trk)
    ref.compiled_startup = False
    o_ref = ref._initialise()
    o_com = com._initialise()
    assert len(o_ref) == len(o_com)
    for a, b in zip(o_ref, o_com):
        assert (a.index, a.exception) == (b.index, b.exception)
        for name in ("t_s", "sin_elevation", "radial_velocity_mps", "range_m", "range_chirp_m", "sigma_sin_elevation"):
            assert _close(getattr(a, name), getattr(b, name)), (name, a.index, getattr(a, name), getattr(b, name))
    assert (ref.n_restarts, ref.n_branch_rejects) == (com.n_restarts, com.n_branch_rejects)
    assert ref.buffer == com.buffer
    assert ref.initialized == com.initialized
    if ref.initialized:
        for fa, fb in ((ref.radial, com.radial), (ref.elev, com.elev)):
            assert all(_close(x, y) for x, y in zip(fa.x, fb.x)), (fa.x, fb.x)
            assert np.allclose(np.array(fa.P), np.array(fb.P), rtol=1e-12, atol=0.0)
            assert fa.t_s == fb.t_s
        assert list(ref.recent) == list(com.recent)
        assert ref.last == com.last and ref.prev == com.prev
        assert _close(ref.prev_beta_rate, com.prev_beta_rate)
    return ref, o_ref


def _motion(n, v0, acc=0.0, sin_deg=3.0, seed=0, sigma_r=0.004, t=None):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * TC if t is None else t
    r = 7.0 + v0 * t + 0.5 * acc * t * t
    v = v0 + acc * t
    th, tx = phases(r, np.full(n, math.sin(math.radians(sin_deg))), rng, 0.02)
    return t, tx, th, r + KAPPA * v + rng.normal(0.0, sigma_r, n), rng.uniform(22.0, 28.0, n)


def test_constant_velocity_start_up_equals_the_reference():
    ref, outs = _compare(_fill(_tracker(), *_motion(80, 1.3)))
    assert ref.initialized and len(outs) == 80
    assert abs(ref.radial.x[1] - 1.3) < 0.05  # on the right velocity branch (0.23 m/s apart)


def test_acceleration_beyond_eq11_equals_the_reference():
    # 1.4 x the pi/2 rule's limit: Algorithm 1 slips a branch every chirp, the start-up settles m != 0
    ref, _ = _compare(_fill(_tracker(), *_motion(80, 0.5, acc=1.4 * A_MAX, seed=1)))
    assert ref.initialized and abs(ref.radial.x[2] - 1.4 * A_MAX) < 3.0


def test_rejected_chirps_and_disturbed_slots_equal_the_reference():
    t, tx, th, r, snr = _motion(80, -0.9, seed=2)
    th[[5, 17, 18, 40, 63]] = np.nan  # rejected chirps (the power-balance gate)
    index = np.arange(80)
    index[[17, 18]] = -1  # disturbed slots: no output of their own
    ref, outs = _compare(_fill(_tracker(), t, tx, th, r, snr, index))
    assert ref.initialized and len(outs) == 78


def test_a_start_up_no_branch_explains_restarts_like_the_reference():
    t, tx, th, r, snr = _motion(80, 0.4, seed=3)
    r[40:] += 1.5  # the ranges jump: no velocity branch makes them follow the integrated velocity
    ref, outs = _compare(_fill(_tracker(), t, tx, th, r, snr))
    assert not ref.initialized and ref.n_branch_rejects == 1 and len(outs) == 40 and len(ref.buffer) == 40


def test_single_tx_equals_the_reference():
    t, _, th, r, snr = _motion(80, 0.7, seed=4)
    ref, outs = _compare(_fill(_tracker(d_tx=0.0), t, np.zeros(80, int), th, r, snr))
    assert ref.initialized and all(math.isnan(o.sin_elevation) and math.isnan(o.sigma_sin_elevation) for o in outs)


def test_evenly_spaced_times_and_a_long_buffer_equal_the_reference():
    # times exactly T_C apart (np.gradient's scalar-spacing branch) and 200 chirps (pairwise sums beyond 128)
    tc = 2.0 ** -7
    t = np.arange(200) * tc
    _, tx, th, r, snr = _motion(200, 0.3, seed=5, t=t)
    ref, outs = _compare(_fill(_tracker(tc=tc, init_chirps=200), t, tx, th, r, snr))
    assert ref.initialized and len(outs) == 200


def test_too_few_usable_chirps_are_left_to_the_reference():
    t, tx, th, r, snr = _motion(9, 0.2, seed=6)
    th[[2, 4, 6]] = np.nan
    trk = _fill(_tracker(), t, tx, th, r, snr)
    assert copy.deepcopy(trk)._initialise_compiled() is None
    _compare(trk)


@pytest.mark.parametrize("seed", [7, 8])
def test_noisy_moving_start_ups_equal_the_reference(seed):
    rng = np.random.default_rng(seed)
    t, tx, th, r, snr = _motion(80, rng.uniform(-3, 3), acc=rng.uniform(-8, 8), sin_deg=rng.uniform(-6, 6),
                                seed=seed, sigma_r=0.02)
    _compare(_fill(_tracker(), t + 1.7, tx, th, r, snr))


def test_the_kernels_running_median_of_the_beta_noise_equals_sorting_each_chirp():
    # run_elevation keeps the beta-noise history sorted incrementally (track_kernels._hist_push): its median
    # must be sorted(history)[n // 2] on every chirp, with ties, and again once a NaN has left the window
    from numba import njit

    from localizer.track_kernels import N_HIST, _hist_push, _hist_sort

    @njit(cache=False)
    def run(values, out):
        hist = np.empty(N_HIST)
        srt = np.empty(N_HIST + 1)
        _hist_sort(hist, srt, 0)
        n = 0
        for i in range(values.size):
            n, out[i] = _hist_push(hist, srt, n, values[i])

    rng = np.random.default_rng(9)
    vals = np.round(np.abs(rng.normal(0.0, 0.3, 400)), 2)  # many ties
    vals[250] = np.nan
    got = np.empty(vals.size)
    run(vals, got)
    for i in range(vals.size):
        window = vals[max(0, i + 1 - N_HIST):i + 1]
        if np.isnan(window).any():
            continue
        assert got[i] == sorted(window.tolist())[window.size // 2], i
