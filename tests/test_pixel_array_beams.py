"""pixel_array.grid and pixel_array.beams: the 29-pixel grid, Airy beams, squared sums, efficiencies."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import integrate, special

from pixel_array import beams
from pixel_array.beams import (TagBeamModel, airy_half_power_x, aperture_pattern, bare_array_gain, crossover,
                               direction_from_azel, azel_from_direction, half_power_beamwidth, pattern_metrics,
                               pixel_gains, tag_gain, taper_efficiency)
from pixel_array.errors import ArrayError
from pixel_array.grid import grid_by_count, lattice_rings, ring_counts

LAM = 299_792_458.0 / 24.125e9


def _chief_ray(xy, f):
    """Independent stand-in for the lens mapping: thin-lens chief ray through the lens centre."""
    v = np.column_stack([-xy[:, 0], -xy[:, 1], np.full(len(xy), f)])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


# ---------------------------------------------------------------------------------------- grid
def test_paper_grid_has_29_pixels_at_7_35_mm():
    g = grid_by_count(7.35e-3, 29)
    assert g.n_pixels == 29 and len(set(g.ids)) == 29
    # 29 = every lattice point within three pitches of the axis, symmetric about both axes
    assert g.radius_m == pytest.approx(3 * 7.35e-3)
    r2 = np.sum(g.ij**2, axis=1)
    assert r2.max() == 9 and np.sum(r2 <= 9) == 29
    pts = {tuple(p) for p in g.ij}
    assert all((-i, j) in pts and (i, -j) in pts and (j, i) in pts for i, j in pts)
    d = np.linalg.norm(g.xy_m[:, None] - g.xy_m[None], axis=-1)
    assert np.min(d[d > 0]) == pytest.approx(7.35e-3)
    assert g.ids[0] == "P01" and tuple(g.ij[0]) == (0, 0)


def test_ring_counts_and_split_ring_warning():
    assert ring_counts(40) == [1, 5, 9, 13, 21, 25, 29, 37]
    with pytest.warns(UserWarning, match="29 or 37"):
        grid_by_count(7.35e-3, 30)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        grid_by_count(7.35e-3, 37)
    with pytest.raises(ArrayError, match="pitch"):
        grid_by_count(0.0, 29)
    ij, r2 = lattice_rings(2)
    assert np.all(np.diff(r2) >= 0)


# ---------------------------------------------------------------------------------------- aperture maths
def test_uniform_aperture_is_airy_hpbw_and_first_null():
    x = np.linspace(0, 10, 2001)
    assert np.allclose(aperture_pattern(x[1:]), 2 * special.j1(x[1:]) / x[1:])
    xh = airy_half_power_x()
    assert xh == pytest.approx(1.6163, abs=1e-4)
    for d in (0.06, 0.5):  # the paper's lens, and a large aperture where the small-angle form is exact
        m = TagBeamModel.from_parameters(LAM, d, [[0, 0]], [[0, 0, 1]], taper="uniform", projected_aperture=False,
                                           obliquity=False)
        a = np.linspace(-0.4, 0.4, 160001) * (0.06 / d)
        g = tag_gain(m, a, 0.0)
        hpbw = half_power_beamwidth(a, g)
        assert hpbw == pytest.approx(2 * math.asin(xh * LAM / (math.pi * d)), rel=1e-4)
        assert hpbw == pytest.approx(1.029 * LAM / d, rel=0.004)
        # first null at sin(theta) = 1.2197 lambda/D
        pos = a > 0
        k = np.argmin(g[pos][: np.searchsorted(a[pos], 1.6 * LAM / d)])
        assert math.sin(a[pos][k]) == pytest.approx(special.jn_zeros(1, 1)[0] / math.pi * LAM / d, rel=1e-3)
        # peak: the ideal aperture gain (pi D / lambda)^2
        assert g.max() == pytest.approx((math.pi * d / LAM) ** 2, rel=1e-9)


def test_tapered_pattern_and_efficiency_against_quadrature():
    for c in (0.0, 0.3, 0.7):
        e = lambda r: c + (1 - c) * (1 - r**2)  # noqa: E731
        num = integrate.quad(lambda r: e(r) * r, 0, 1)[0] ** 2
        den = 0.5 * integrate.quad(lambda r: e(r) ** 2 * r, 0, 1)[0]
        assert taper_efficiency(c) == pytest.approx(num / den, rel=1e-9)
        norm = integrate.quad(lambda r: e(r) * r, 0, 1)[0]
        for x in (0.5, 2.0, 4.5):
            ref = integrate.quad(lambda r: e(r) * special.j0(x * r) * r, 0, 1)[0] / norm
            assert aperture_pattern(x, c) == pytest.approx(ref, abs=1e-9)
    assert taper_efficiency(1.0) == 1.0 and taper_efficiency(0.0) == pytest.approx(0.75)


def test_angles_round_trip():
    rng = np.random.default_rng(4)
    az, el = rng.uniform(-1.5, 1.5, 50), rng.uniform(-1.5, 1.5, 50)
    a2, e2 = azel_from_direction(direction_from_azel(az, el))
    assert np.allclose(a2, az) and np.allclose(e2, el)
    assert np.allclose(direction_from_azel(0.3, 0.0), [math.sin(0.3), 0, math.cos(0.3)])


# ---------------------------------------------------------------------------------------- tag model
def _model(pitch=7.35e-3, n=29, f=20e-3, **kw):
    g = grid_by_count(pitch, n)
    return TagBeamModel.from_parameters(LAM, 60e-3, g.xy_m, _chief_ray(g.xy_m, f), board_distance_m=f,
                                        feed_q=1.14, patch_efficiency=0.96, pixel_ids=g.ids, **kw)


def test_squared_sum_of_one_pixel_equals_its_beam():
    u = direction_from_azel(0.35, -0.2)
    m = TagBeamModel.from_parameters(LAM, 60e-3, [[1e-3, 2e-3]], [u], [0.8], board_distance_m=20e-3, feed_q=1.1)
    az, el = np.meshgrid(np.linspace(-1.2, 1.2, 61), np.linspace(-1.2, 1.2, 41))
    assert np.allclose(tag_gain(m, az, el), pixel_gains(m, az, el)[..., 0], rtol=1e-12, atol=0)
    # its peak is at its own direction, reduced by efficiencies and the projected aperture
    peak = float(tag_gain(m, 0.35, -0.2))
    assert peak == pytest.approx((math.pi * 60e-3 / LAM) ** 2 * m.aperture_efficiency * 0.8 * u[2], rel=1e-9)


def test_tag_gain_is_root_sum_square_and_broadcasts():
    m = _model()
    az = np.linspace(-1, 1, 7)[:, None]
    el = np.linspace(-0.5, 0.5, 5)[None, :]
    g = tag_gain(m, az, el)
    assert g.shape == (7, 5)
    gp = pixel_gains(m, az, el)
    assert np.allclose(g**2, np.sum(gp**2, axis=-1))
    assert np.all(tag_gain(m, 0.0, np.array([math.pi * 0.75])) == 0)  # behind the tag
    assert tag_gain(m, 0.1, 0.2).shape == ()


def test_bare_array_broadside_and_symmetry():
    m = _model()
    assert float(bare_array_gain(m, 0.0, 0.0)) == pytest.approx(29 * m.element_gain_peak, rel=1e-9)
    a = np.linspace(-1.2, 1.2, 241)
    assert np.allclose(bare_array_gain(m, a, 0.0), bare_array_gain(m, -a, 0.0))
    assert np.allclose(bare_array_gain(m, a, 0.0), bare_array_gain(m, 0.0, a))


def test_bare_array_cannot_collect_more_than_its_cells():
    # default pitch: the unit-cell bound 4 pi p^2 / lambda^2 is above the patch's gain and does not act
    m = _model()
    cell = 4 * math.pi * 7.35e-3**2 / LAM**2
    assert m.element_gain_peak < cell
    # half the pitch: each embedded element is held to its (quarter-size) cell, so the broadside sum
    # is the aperture bound N 4 pi A_cell / lambda^2, not N G_e
    h = _model(pitch=7.35e-3 / 2)
    g0 = float(bare_array_gain(h, 0.0, 0.0))
    assert g0 == pytest.approx(29 * cell / 4, rel=1e-9) and g0 < 29 * h.element_gain_peak
    # off broadside the cell's projected area cos(theta) limits it too
    th = 0.6
    u = direction_from_azel(th, 0.0)
    assert float(beams.embedded_element_gain_u(h, u)) <= cell / 4 * math.cos(th) + 1e-12


def test_metrics_of_the_paper_tag_and_the_halved_pitch():
    m1 = _model()
    p1 = pattern_metrics(m1, 7.35e-3, step_rad=math.radians(2))
    # peak ~ (pi D / lambda)^2 * efficiencies: 20-23 dBi; neighbours cross below -3 dB
    assert 20 < p1.peak_gain_dbi < 23
    assert p1.overlap_db < -3 and p1.dip_db <= 0
    assert p1.coverage_az_rad > math.radians(60)
    m2 = _model(3.675e-3, 113)
    co = crossover(m2, 0, int(np.argmin(np.linalg.norm(m2.pixel_xy_m - [3.675e-3, 0], axis=1))))
    # halving the pitch raises the crossover level (paper: about 3 dB)
    assert co["crossover_db"] > p1.overlap_db + 2
    assert co["separation_rad"] < math.radians(12)


def test_pull_to_axis_moves_each_beam_by_a_theta_cubed_and_keeps_its_azimuth():
    u = direction_from_azel(np.radians([0.0, 12.0, -38.0, 20.0]), np.radians([0.0, 0.0, 0.0, -25.0]))
    a = 0.22
    v = beams.pull_to_axis(u, a)
    th, th2 = np.arccos(u[:, 2]), np.arccos(v[:, 2])
    assert np.allclose(th2, th - a * th**3, atol=1e-12)
    assert np.allclose(np.linalg.norm(v, axis=1), 1.0)
    # the same azimuth about the axis (the beam moves straight towards boresight)
    assert np.allclose(np.arctan2(v[1:, 1], v[1:, 0]), np.arctan2(u[1:, 1], u[1:, 0]))
    assert np.array_equal(beams.pull_to_axis(u, 0.0), u)
    # the edge beam of the default lens (38 deg = 0.663 rad) moves 0.22 * 0.663^3 rad = 3.68 deg
    assert math.degrees(th[2] - th2[2]) == pytest.approx(3.677, abs=0.01)
