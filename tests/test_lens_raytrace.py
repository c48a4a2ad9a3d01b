"""Ray trace: Snell's law at every interface, paraxial focus vs the thick-lens formula, aberrations, pixel beams."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lens.equations import lens_geometry
from lens.errors import LensError, LensWarning
from lens import raytrace as rt

LAM = 299_792_458.0 / 24.125e9


def _paper_lens(**kw):
    args = dict(radius_from="back_focal_distance", edge_thickness_m=1e-3, wavelength_m=LAM)
    args.update(kw)
    return lens_geometry(2.1, 20e-3, args.pop("aperture_m", 20e-3), args.pop("rim_m", 3e-3), **args)


@pytest.mark.parametrize("eps_r,F,D,rule", [
    (2.1, 20e-3, 20e-3, "back_focal_distance"),
    (2.1, 20e-3, 30e-3, "eq13"),
    (2.53, 50e-3, 40e-3, "eq13"),
    (2.8, 15e-3, 12e-3, "effective_focal_length"),
])
def test_paraxial_trace_matches_thick_lens_formula(eps_r, F, D, rule):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LensWarning)
        g = lens_geometry(eps_r, F, D, radius_from=rule, edge_thickness_m=0.5e-3)
    traced = rt.paraxial_focus_distance_m(g)
    assert traced == pytest.approx(g.back_focal_distance_m, rel=5e-3)  # the 0.5 %
    assert traced == pytest.approx(g.back_focal_distance_m, rel=1e-7)  # what it actually achieves


def _random_rays(g, rng, m, from_board):
    a = g.semi_aperture_m
    r = a * np.sqrt(rng.uniform(0, 1, m))
    phi = rng.uniform(0, 2 * np.pi, m)
    tgt = np.stack([r * np.cos(phi), r * np.sin(phi), np.full(m, g.center_thickness_m / 2)], axis=1)
    if from_board:
        src = np.column_stack([rng.uniform(-25e-3, 25e-3, (m, 2)), np.full(m, -20e-3)])
    else:
        src = tgt + np.array([0, 0, 30e-3]) + np.column_stack([rng.uniform(-20e-3, 20e-3, (m, 2)), np.zeros(m)])
    return src, tgt - src


@pytest.mark.parametrize("from_board", [False, True])
def test_snell_law_holds_at_every_interface(from_board):
    rng = np.random.default_rng(7)
    g = _paper_lens()
    src, d = _random_rays(g, rng, 4000, from_board)
    tr = rt.trace(g, src, d)
    assert tr.valid.sum() > 1000
    # vector form: n1 (d_in x m) = n2 (d_out x m), also gives coplanarity
    assert np.max(rt.snell_residual(tr)) < 1e-12
    # scalar form with angles, independently, at both surfaces
    for k in range(2):
        m = tr.normals[k][tr.valid]
        din, dout = tr.directions[k][tr.valid], tr.directions[k + 1][tr.valid]
        sin_i = np.linalg.norm(np.cross(din, m), axis=1)
        sin_r = np.linalg.norm(np.cross(dout, m), axis=1)
        assert np.allclose(tr.indices[k] * sin_i, tr.indices[k + 1] * sin_r, atol=1e-12)
        # the refracted ray stays on the same side of the interface
        assert np.all(np.sign(np.sum(din * m, 1)) == np.sign(np.sum(dout * m, 1)))
        # hit points lie on their spheres, inside the clear aperture
        c = np.array([0, 0, g.back_sphere_center_z_m if (k == 0) == from_board else g.front_sphere_center_z_m])
        p = tr.points[k][tr.valid]
        assert np.allclose(np.linalg.norm(p - c, axis=1), g.radius_m, atol=1e-12)
        assert np.all(np.hypot(p[:, 0], p[:, 1]) <= g.semi_aperture_m * (1 + 1e-9))
    assert np.allclose(np.linalg.norm(tr.exit_directions[tr.valid], axis=1), 1.0)


def test_spherical_aberration_positive_and_quadratic():
    g = _paper_lens()
    sa = rt.spherical_aberration(g, n_heights=41)
    assert sa.marginal_focus_m < sa.paraxial_focus_m  # outer zones focus nearer the lens (undercorrected)
    assert np.all(np.diff(sa.focus_distance_m) < 0)
    # primary spherical aberration: LSA ~ h^2 for small heights
    h = g.semi_aperture_m * np.array([0.02, 0.04])
    lsa = rt.paraxial_focus_distance_m(g) - rt.axial_focus_distance_m(g, h)
    assert lsa[1] / lsa[0] == pytest.approx(4.0, rel=0.01)


def test_tir_limits_wide_fast_lens():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LensWarning)
        g = lens_geometry(2.1, 20e-3, 30e-3, radius_from="eq13", edge_thickness_m=1e-3)
    with pytest.warns(LensWarning, match="totally internally reflected"):
        d_ok = rt.check_clear_aperture(g)
    assert d_ok < 0.85 * g.aperture_m
    # just inside the TIR-free height the back-surface incidence approaches the critical angle
    h = np.array([d_ok / 2 * 0.999])
    tr = rt._axial_bundle(g, h)
    assert tr.valid[0]
    cos_i = abs(np.dot(tr.directions[1][0], tr.normals[1][0]))
    assert math.degrees(math.acos(cos_i)) == pytest.approx(math.degrees(math.asin(1 / g.refractive_index)), abs=0.3)
    assert rt.tir_free_semi_aperture_m(_paper_lens()) == pytest.approx(10e-3)


def test_focal_surface_curves_towards_lens():
    fs = rt.focal_surface(_paper_lens(), n_angles=9, n_rays=200)
    assert fs.rho_m[0] == pytest.approx(0.0, abs=1e-9)
    assert np.all(np.diff(fs.focus_distance_m) < 0)  # off-axis images form nearer the lens (paper section 4.2)
    assert np.all(np.diff(fs.rho_m) > 0)


def test_pixel_beam_map_signs_and_symmetry():
    g = _paper_lens()
    xy = np.array([[0, 0], [7.35e-3, 0], [-7.35e-3, 0], [0, 7.35e-3], [14.7e-3, 7.35e-3]])
    bm = rt.pixel_beam_map(g, xy, 20e-3)
    assert np.allclose(np.linalg.norm(bm.direction, axis=1), 1.0)
    assert np.allclose(bm.direction[0], [0, 0, 1], atol=1e-6)
    assert bm.azimuth_rad[1] < 0 < bm.azimuth_rad[2]  # a pixel at +x looks towards -x
    assert bm.azimuth_rad[1] == pytest.approx(-bm.azimuth_rad[2], rel=1e-6)
    assert bm.elevation_rad[3] < 0 and bm.azimuth_rad[3] == pytest.approx(0, abs=1e-9)
    assert abs(bm.elevation_rad[1]) < 1e-9
    assert bm.direction[4, 0] < 0 and bm.direction[4, 1] < 0
    assert np.allclose(bm.azimuth_rad, np.arctan2(bm.direction[:, 0], bm.direction[:, 2]))
    assert np.allclose(bm.off_axis_rad, np.arccos(bm.direction[:, 2]))
    assert np.all((bm.efficiency > 0) & (bm.efficiency <= 1))
    assert np.all(bm.efficiency <= bm.strehl + 1e-12)


def test_small_offset_pixel_follows_focal_length():
    # a slow, small lens (negligible aberrations): a point in the back focal plane gives a plane wave at x / EFL
    g = lens_geometry(2.1, 40e-3, 6e-3, radius_from="back_focal_distance", edge_thickness_m=0.5e-3, wavelength_m=1e-3)
    x = 0.4e-3
    bm = rt.pixel_beam_map(g, np.array([[x, 0.0]]), g.back_focal_distance_m)
    assert math.tan(-bm.azimuth_rad[0]) == pytest.approx(x / g.focal_length_thick_m, rel=5e-3)
    assert bm.strehl[0] > 0.99
    # with primary spherical aberration the least-RMS-wavefront focus lies midway between the paraxial
    # and the marginal focus, so a board at the paraxial focus is defocused by half the marginal LSA
    sa = rt.spherical_aberration(g)
    assert bm.defocus_m[0] == pytest.approx(0.5 * (sa.paraxial_focus_m - sa.marginal_focus_m), rel=0.05)


def test_reciprocity_pixel_at_best_focus():
    # the pixel placed where a plane wave from 25 deg focuses radiates back towards 25 deg
    g = _paper_lens()
    th = math.radians(25.0)
    pts, _, _, _ = rt.best_focus(g, np.array([th]))
    p = pts[0]
    bm = rt.pixel_beam_map(g, np.array([[p[0], p[1]]]), -p[2])
    # forward (uniform plane wave) and reverse (point source) sample the aberrated aperture differently:
    # agree to ~1 deg, against a ~37 deg beamwidth
    assert math.degrees(bm.off_axis_rad[0]) == pytest.approx(25.0, abs=1.0)
    assert bm.azimuth_rad[0] > 0  # focus at -x, beam towards +x
    assert abs(bm.defocus_m[0]) < 0.2e-3 and bm.focus_offset_m[0] < 0.3e-3


def test_defocus_tracks_board_distance():
    g = _paper_lens()
    xy = np.array([[0.0, 0.0], [7.35e-3, 0.0]])
    a, b = rt.pixel_beam_map(g, xy, 18e-3), rt.pixel_beam_map(g, xy, 21e-3)
    assert b.defocus_m[0] - a.defocus_m[0] == pytest.approx(3e-3, rel=1e-6)
    fs = rt.focal_surface(g, n_angles=3, n_rays=300)  # same ray sampling as pixel_beam_map
    assert a.defocus_m[0] == pytest.approx(18e-3 - fs.focus_distance_m[0], abs=1e-6)


def test_beam_map_bad_input():
    g = _paper_lens()
    with pytest.raises(LensError, match=r"\(N, 2\)"):
        rt.pixel_beam_map(g, np.zeros((3, 3)), 20e-3)
    with pytest.raises(LensError, match="board distance"):
        rt.pixel_beam_map(g, np.zeros((1, 2)), -1.0)
    g2 = lens_geometry(2.1, 20e-3, 20e-3, radius_from="back_focal_distance")
    with pytest.raises(LensError, match="wavelength"):
        rt.pixel_beam_map(g2, np.zeros((1, 2)), 20e-3)
    with pytest.raises(LensError, match="almost none"):
        rt.pixel_beam_map(g, np.array([[0.5, 0.0]]), 20e-3)


def test_aperture_solid_angle_closed_form():
    # slow lens, on-axis pixel: Omega = solid angle of the disc at the rim plane, less the thin outer ring of rays
    # that diverge onto the edge (equal-area rays, nearly equal solid angle each at this distance)
    g = lens_geometry(2.1, 60e-3, 16e-3, radius_from="back_focal_distance", edge_thickness_m=1e-3, wavelength_m=LAM)
    d = 40e-3
    bm = rt.pixel_beam_map(g, np.zeros((1, 2)), d, n_rays=2000)
    L = d + g.rim_plane_back_m
    disc = 2 * np.pi * (1 - L / np.hypot(L, g.semi_aperture_m))
    assert bm.transmitted_fraction[0] > 0.97
    assert bm.aperture_solid_angle_sr[0] == pytest.approx(disc * bm.transmitted_fraction[0], rel=0.01)
    # farther off axis the lens subtends less
    bm2 = rt.pixel_beam_map(g, np.array([[0.0, 0.0], [10e-3, 0.0]]), d)
    assert bm2.aperture_solid_angle_sr[1] < bm2.aperture_solid_angle_sr[0]


from hypothesis import given, settings, strategies as st  # noqa: E402


@settings(max_examples=25, deadline=None)
@given(eps_r=st.floats(1.5, 6.0), f_mm=st.floats(5.0, 200.0), d_frac=st.floats(0.05, 0.9),
       edge_mm=st.floats(0.0, 3.0))
def test_paraxial_focus_property(eps_r, f_mm, d_frac, edge_mm):
    # any buildable eq. 13 lens: the traced paraxial focus is the thick-lens back focal distance
    R = 2 * f_mm * 1e-3 * (eps_r**0.5 - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LensWarning)
        g = lens_geometry(eps_r, f_mm * 1e-3, 2 * R * d_frac, radius_from="eq13", edge_thickness_m=edge_mm * 1e-3)
    assert rt.paraxial_focus_distance_m(g) == pytest.approx(g.back_focal_distance_m, rel=1e-6)


def test_fresnel_transmission_normal_incidence_and_falloff():
    from lens.materials import surface_reflection_loss_db

    g = _paper_lens()
    tr = rt._axial_bundle(g, np.array([1e-6, 0.5 * g.semi_aperture_m, 0.95 * g.semi_aperture_m]))
    t = rt.fresnel_transmission(tr)
    assert -10 * np.log10(t[0]) == pytest.approx(surface_reflection_loss_db(2.1), rel=1e-9)
    assert t[0] > t[1] > t[2]  # steeper incidence towards the edge reflects more
    bm = rt.pixel_beam_map(g, np.array([[0.0, 0.0], [22.05e-3, 0.0]]), 20e-3)
    assert 0 < bm.fresnel_transmission[1] < bm.fresnel_transmission[0] < 1
