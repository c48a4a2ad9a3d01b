"""Lens equations: eqs. 12-13 against the paper's numbers, thick lens against matrix optics, impossible designs."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from lens.equations import (RADIUS_RULES, array_span_for_fov_m, cap_volume_m3, centered_grid_points_m,
                            centered_grid_span_m, field_of_view_rad, lens_geometry, radius_eq13_m, sag_m, thick_lens,
                            thin_focal_length_m)
from lens.errors import LensError, LensWarning


def test_eq13_paper_radius():
    # DragonFly eq. 13, F = 20 mm, PTFE eps_r = 2.1 -> 17.97 mm
    assert radius_eq13_m(20e-3, 2.1) * 1e3 == pytest.approx(17.97, abs=0.005)
    assert thin_focal_length_m(radius_eq13_m(20e-3, 2.1), 2.1) == pytest.approx(20e-3, rel=1e-12)


def test_eq12_full_span_reading_reproduces_paper():
    # 29 pixels on a 7.35 mm grid are the grid points within 3 pitches: span 6 pitches = 44.1 mm
    pts = centered_grid_points_m(7.35e-3, pixel_count=29)
    r = np.hypot(pts[:, 0], pts[:, 1]) / 7.35e-3
    assert len(pts) == 29 and r.max() == pytest.approx(3.0)
    assert np.all(r <= 3 + 1e-9) and np.sum(np.hypot(*np.mgrid[-3:4, -3:4]) <= 3 + 1e-9) == 29
    assert np.allclose(pts.sum(axis=0), 0.0, atol=1e-12)
    assert centered_grid_span_m(7.35e-3, 29) == pytest.approx(44.1e-3)
    assert math.degrees(field_of_view_rad(20e-3, 44.1e-3)) == pytest.approx(95.58, abs=0.01)
    # the paper's wording (centre to outermost) gives far less than its ~100 deg
    assert math.degrees(field_of_view_rad(20e-3, 22.05e-3)) == pytest.approx(57.7, abs=0.05)
    assert array_span_for_fov_m(20e-3, field_of_view_rad(20e-3, 44.1e-3)) == pytest.approx(44.1e-3)


def test_span_points_match_pixel_count():
    pts = centered_grid_points_m(7.35e-3, span_m=44.1e-3)
    assert len(pts) == 29


def test_sag_and_cap_volume_closed_forms():
    R, a = 19e-3, 10e-3
    s = sag_m(R, a)
    assert (R - s) ** 2 + a**2 == pytest.approx(R**2, rel=1e-12)
    # cap volume by numerical integration of pi r(z)^2 over the cap height
    z = np.linspace(0, s, 20001)
    vol = np.trapezoid(np.pi * (R**2 - (R - z) ** 2), z)
    assert cap_volume_m3(R, s) == pytest.approx(vol, rel=1e-7)


def _abcd(R, t, n):
    """Independent paraxial system matrix (refraction, translation, refraction) for a biconvex lens."""
    ref1 = np.array([[1, 0], [-(n - 1) / R, 1]])  # air -> n at R1 = +R, reduced angles
    tr = np.array([[1, t / n], [0, 1]])
    ref2 = np.array([[1, 0], [-(1 - n) / (-R), 1]])  # n -> air at R2 = -R
    return ref2 @ tr @ ref1


@pytest.mark.parametrize("R,t,n", [(17.97e-3, 16e-3, 2.1**0.5), (50e-3, 5e-3, 1.6), (19e-3, 6.7e-3, 2.35**0.5)])
def test_thick_lens_matches_matrix_optics(R, t, n):
    (A, B), (C, D) = _abcd(R, t, n)
    tl = thick_lens(R, t, n)
    assert tl.effective_focal_length_m == pytest.approx(-1 / C, rel=1e-12)
    assert tl.back_focal_distance_m == pytest.approx(-A / C, rel=1e-12)
    assert tl.rear_principal_plane_m == pytest.approx(tl.effective_focal_length_m - tl.back_focal_distance_m)


def test_thick_lens_tends_to_thin():
    tl = thick_lens(radius_eq13_m(20e-3, 2.1), 1e-9, 2.1**0.5)
    assert tl.effective_focal_length_m == pytest.approx(20e-3, rel=1e-6)


def test_geometry_fields_consistent():
    g = lens_geometry(2.1, 20e-3, 20e-3, 3e-3, radius_from="back_focal_distance", edge_thickness_m=1e-3)
    assert g.back_focal_distance_m == pytest.approx(20e-3, rel=1e-10)
    assert g.center_thickness_m == pytest.approx(2 * g.sag_m + 1e-3)
    assert g.edge_thickness_m == pytest.approx(1e-3)
    assert g.outer_diameter_m == pytest.approx(26e-3)
    assert g.radius_eq13_m == pytest.approx(radius_eq13_m(20e-3, 2.1))
    assert g.radius_m > g.radius_eq13_m  # a thick lens needs flatter surfaces to reach the same back focus
    vol = 2 * cap_volume_m3(g.radius_m, g.sag_m) + math.pi * (13e-3) ** 2 * 1e-3
    assert g.volume_m3 == pytest.approx(vol, rel=1e-12)
    assert g.focal_length_thick_m == pytest.approx(g.back_focal_distance_m + g.rear_principal_plane_m)


def test_effective_focal_length_rule():
    g = lens_geometry(2.1, 20e-3, 12e-3, radius_from="effective_focal_length", edge_thickness_m=0.5e-3)
    assert g.focal_length_thick_m == pytest.approx(20e-3, rel=1e-10)


def test_center_thickness_instead_of_edge():
    g0 = lens_geometry(2.1, 20e-3, 16e-3, radius_from="eq13", edge_thickness_m=1e-3)
    g1 = lens_geometry(2.1, 20e-3, 16e-3, radius_from="eq13", center_thickness_m=g0.center_thickness_m)
    assert g1.edge_thickness_m == pytest.approx(1e-3)


def test_thin_thick_warning_says_by_how_much():
    with pytest.warns(LensWarning, match=r"\+16\.2 %"):
        lens_geometry(2.1, 20e-3, 30e-3, radius_from="eq13")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lens_geometry(2.1, 20e-3, 10e-3, radius_from="eq13")  # thin enough: < 5 %
        lens_geometry(2.1, 20e-3, 30e-3, radius_from="back_focal_distance")  # thick rule: nothing to warn about


@pytest.mark.parametrize("kwargs,param", [
    (dict(eps_r=2.1, focal_length_m=20e-3, aperture_m=36e-3), "aperture_m"),  # D >= 2R = 35.93 mm
    (dict(eps_r=2.1, focal_length_m=20e-3, aperture_m=20e-3, center_thickness_m=3e-3), "center_thickness_m"),
    (dict(eps_r=1.0, focal_length_m=20e-3, aperture_m=20e-3), "eps_r"),
    (dict(eps_r=2.1, focal_length_m=20e-3, aperture_m=30e-3, radius_from="effective_focal_length"), "focal_length_m"),
    (dict(eps_r=2.1, focal_length_m=-1.0, aperture_m=30e-3), "focal_length_m"),
    (dict(eps_r=2.1, focal_length_m=20e-3, aperture_m=20e-3, rim_m=-1e-3), "rim_m"),
    (dict(eps_r=2.1, focal_length_m=20e-3, aperture_m=20e-3, radius_from="magic"), "radius_from"),
])
def test_impossible_designs_raise_clear_error(kwargs, param):
    with pytest.raises(LensError) as ei:
        lens_geometry(**kwargs)
    assert ei.value.parameter == param
    assert ei.value.allowed


def test_impossible_aperture_message_names_limit():
    with pytest.raises(LensError, match=r"2R = 35\.93 mm"):
        lens_geometry(2.1, 20e-3, 40e-3)


def test_rules_listed():
    assert set(RADIUS_RULES) == {"eq13", "back_focal_distance", "effective_focal_length"}
