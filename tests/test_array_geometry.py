"""Antenna layouts as stored: Tx order, Tx offsets in x, tilted Rx, two or three Tx, the virtual
array and per-(Tx, Rx) calibration (localizer.array_geometry and its use in the pipeline)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from firmware_config.radar import C0, get_profile
from localizer.array_geometry import TagArrayState, array_geometry, combine_u, rx_u_variance_weight
from localizer.errors import LocalizerError
from localizer.evaluate import error_statistics
from localizer.pipeline import Localizer
from localizer.scenarios import bench_scenario, spherical_to_cartesian
from localizer.simulate import simulate_chirps


def _short_dragonfly():
    """The paper's radar with 1024-sample chirps (same layout and schedule, 4x faster to simulate)."""
    p = get_profile("dragonfly-24ghz")
    return p.with_changes(name="df-short", n_samples=1024, chirp_period_s=1024 / 1.2e6)


def _track(profile, seed=3, n_chirps=120, f_mod_hz=250e3, az=10.0, el=5.0, dist=3.0, snr=25.0,
           vcal=None, distort=None, **loc_kw):
    sc = bench_scenario(seed, distance_m=dist, azimuth_deg=az, elevation_deg=el, f_mod_hz=f_mod_hz, radar=profile,
                        snr_db=snr)
    chirps = list(simulate_chirps(sc, seed=seed, n_chirps=n_chirps))
    x = np.stack([c[0] for c in chirps]).astype(float)
    if profile.complex_sampling and x.ndim == 4:  # int16 I/Q codes
        x = x[..., 0] + 1j * x[..., 1]
    tx = np.array([c[2] for c in chirps])
    if distort is not None:
        x = x * distort[tx][:, :, None]
    t = np.array([c[1] for c in chirps])
    truth = np.stack([c[3] for c in chirps])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        loc = Localizer(profile, [{"id": "0", "f_mod_hz": f_mod_hz}], virtual_calibration=vcal, **loc_kw)
    fixes = loc.process_block(x, t, tx, truth) + loc.flush()
    return error_statistics(fixes), fixes


def test_roles_follow_height_not_index():
    lam = C0 / 24e9
    rx = [(0.5 * lam * i, 0, 0) for i in range(4)]
    g_up = array_geometry([(0, 0, 0), (0, 0, 2 * lam)], rx, lam)
    g_dn = array_geometry([(0, 0, 2 * lam), (0, 0, 0)], rx, lam)
    assert g_up.tx_role.tolist() == [0, 1] and g_dn.tx_role.tolist() == [1, 0]
    assert g_up.d_tx_m == pytest.approx(2 * lam) and g_dn.d_tx_m == pytest.approx(2 * lam)
    assert g_dn.ref_m[2] == pytest.approx(lam)  # mid height of the baseline
    # three Tx at two heights: elevation needs the heights to alternate at a uniform period
    tx3 = [(0, 0, 0), (lam, 0, lam / 2), (2 * lam, 0, 0)]
    assert array_geometry(tx3, rx, lam, (0, 1, 2, 1)).d_tx_m == pytest.approx(lam / 2)
    with pytest.warns(UserWarning, match="does not alternate"):
        g = array_geometry(tx3, rx, lam, (0, 1, 2))
    assert g.d_tx_m == 0 and not g.has_elevation
    g3 = array_geometry([(0, 0, 0), (0, 0, lam), (0, 0, 2 * lam)], rx, lam, (0, 1, 2), warn=False)
    assert "3 heights" in g3.elevation_reason
    with pytest.raises(LocalizerError, match="rx_positions_m"):
        array_geometry(tx3, [(0, 0, 0), (0, 0, 0)], lam)
    with pytest.raises(LocalizerError, match="60 deg of the x axis"):
        array_geometry(tx3, [(0, 0, 0.5 * lam * i) for i in range(4)], lam)


def test_tilted_rx_axis_and_u_from_axis():
    lam = 0.0125
    rx = [(0.5 * lam * i, 0.0, 0.1 * 0.5 * lam * i) for i in range(8)]
    g = array_geometry([(0, 0, 0), (0, 0, 2 * lam)], rx, lam)
    a = g.rx_axis
    assert a[0] == pytest.approx(1 / math.hypot(1, 0.1)) and a[2] == pytest.approx(0.1 / math.hypot(1, 0.1))
    # a direction (u, w): the axis measures a . d; u_from_axis undoes it
    u, w = 0.2, 0.1
    assert g.u_from_axis(a[0] * u + a[2] * w, w) == pytest.approx(u)


def test_tx_phase_moves_a_tx_to_the_reference_column_exactly():
    lam = C0 / 77e9
    g = array_geometry([(0, 0, 0), (lam, 0, lam / 2), (2 * lam, 0, 0)], [(0.5 * lam * i, 0, 0) for i in range(4)],
                       lam, (0, 1, 2, 1))
    p = np.array(spherical_to_cartesian(3.0, 20.0, 4.0))
    st = TagArrayState(u=float(p[0] / np.linalg.norm(p - g.rx_centroid_m)), w=float(p[2] / np.linalg.norm(p)))
    r = float(np.linalg.norm(p - g.rx_centroid_m))
    for k in range(3):
        exact = 2 * np.pi * (np.linalg.norm(p - g.tx_m[k]) - np.linalg.norm(p - g.tx_column_m(k))) / lam
        assert st.tx_phase(g, k, r) == pytest.approx(exact, abs=0.02)  # p^ from (r, u, w) vs the true p
    assert st.tx_phase(g, 0, r) == 0.0


def test_pair_u_recovers_direction_and_removes_doppler_phase():
    lam = C0 / 77e9
    g = array_geometry([(0, 0, 0), (2 * lam, 0, 0)], [(0.5 * lam * i, 0, 0) for i in range(4)], lam, (0, 1))
    u_true, v, dt = 0.17, 1.5, 120e-6
    # far-field radial phases of two chirps dt apart, the tag receding at v
    th0 = 0.3
    th1 = th0 - 2 * np.pi * (2 * lam) * u_true / lam + 4 * np.pi * v * dt / lam
    st = TagArrayState(u=u_true + 0.03)  # the smoothed direction only picks the branch
    st.last[0] = (0.0, th0)
    u_pair, d = st.pair_u(g, 1, dt, th1, v, 1e-3, 1e3)
    assert d == pytest.approx(2 * lam)
    assert u_pair == pytest.approx(u_true, abs=1e-4)
    # without the Doppler-induced TDM phase the estimate would be off by 4 pi v dt / (k D)
    u_bad, _ = st.pair_u(g, 1, dt, th1, 0.0, 1e-3, 1e3)
    assert abs(u_bad - u_true) == pytest.approx(4 * np.pi * v * dt / lam / (2 * np.pi * 2), rel=0.01)
    # inverse-variance weights: 4 sum s^2 for the Rx array, 2 n D^2 for the pair
    assert rx_u_variance_weight(g) == pytest.approx(4 * 1.25 * lam ** 2)
    assert combine_u(0.0, 1.0, g, 2 * lam) == pytest.approx(32 / (32 + 5))


def test_top_first_and_x_offset_tx_track_like_the_paper_layout():
    p = _short_dragonfly()
    lam = C0 / p.f0_hz
    tx = p.tx_positions_m
    base, _ = _track(p)
    top, _ = _track(p.with_changes(name="top", tx_positions_m=(tx[1], tx[0])))
    off, _ = _track(p.with_changes(name="off", tx_positions_m=(tx[0], (tx[1][0] + lam, 0.0, tx[1][2]))))
    e0 = base["3d_m"]["median"]
    assert e0 < 0.03
    for s in (top, off):  # before: 0 deg elevation and a warning, ~26 cm off at 3 m
        assert s["elevation_deg"]["median"] < 0.3
        assert s["3d_m"]["median"] < max(1.5 * e0, 0.02)


def test_ti_three_tx_board_gives_3d_and_virtual_azimuth(monkeypatch):
    p = get_profile("awr1843-77ghz")
    s, fixes = _track(p, n_chirps=400, f_mod_hz=1.0e6)
    assert s["elevation_deg"]["median"] < 0.5 and s["azimuth_deg"]["median"] < 0.5
    assert s["3d_m"]["median"] < 0.04
    assert {f.tx_index for f in fixes} == {0, 1, 2}


def test_azimuth_only_board_reports_nan_elevation_and_uses_the_virtual_array(monkeypatch):
    p = get_profile("xwr1642-77ghz")
    s, fixes = _track(p, n_chirps=300, f_mod_hz=1.0e6, el=0.0, snr=20.0)
    assert all(math.isnan(f.elevation_deg) and math.isnan(f.z_m) for f in fixes)
    assert s["range_m"]["n"] == len(fixes) and s["3d_m"]["n"] == 0
    az_virtual = s["azimuth_deg"]["median"]
    monkeypatch.setattr(TagArrayState, "pair_u", lambda *a, **k: None)
    monkeypatch.setattr(Localizer, "batch_kernels", False)  # the Python reference, whose pair_u is patched
    s_rx, _ = _track(p, n_chirps=300, f_mod_hz=1.0e6, el=0.0, snr=20.0)
    # 8 virtual channels over 3.5 lambda instead of 4 Rx over 1.5 lambda
    assert az_virtual < 0.7 * s_rx["azimuth_deg"]["median"]


def test_per_tx_rx_virtual_calibration_is_applied():
    p = get_profile("xwr1642-77ghz")
    rng = np.random.default_rng(5)
    g = np.exp(1j * rng.uniform(-0.6, 0.6, (p.n_tx, p.n_rx)))  # non-separable phase errors
    clean, _ = _track(p, n_chirps=200, f_mod_hz=1.0e6, el=0.0, az=15.0)
    bad, _ = _track(p, n_chirps=200, f_mod_hz=1.0e6, el=0.0, az=15.0, distort=g)
    fixed, _ = _track(p, n_chirps=200, f_mod_hz=1.0e6, el=0.0, az=15.0, distort=g, vcal=g)
    assert bad["azimuth_deg"]["median"] > 3 * clean["azimuth_deg"]["median"]
    assert fixed["azimuth_deg"]["median"] == pytest.approx(clean["azimuth_deg"]["median"], rel=0.3, abs=0.02)
