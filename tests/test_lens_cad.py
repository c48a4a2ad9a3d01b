"""CAD: lens and holder solids against the analytic geometry; STL watertight; STEP round trip in millimetres.

The STL checks use a coarser tessellation than the build (0.02 mm chordal, 0.1 rad angular instead of
0.01 mm / 0.05 rad) to stay fast; 0.02 mm already keeps the volume within 0.5 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

cq = pytest.importorskip("cadquery")
trimesh = pytest.importorskip("trimesh")

from lens import cad  # noqa: E402
from lens.equations import cap_volume_m3, lens_geometry  # noqa: E402
from lens.errors import LensError  # noqa: E402

TEST_STL_TOL_MM, TEST_STL_ANG_RAD = 0.02, 0.1
BOARD_W, BOARD_H, DIST = 74.6e-3, 60e-3, 20e-3


@pytest.fixture(scope="module")
def geom():
    return lens_geometry(2.1, 20e-3, 20e-3, 3e-3, radius_from="back_focal_distance", edge_thickness_m=1e-3)


@pytest.fixture(scope="module")
def lens(geom):
    return cad.lens_from_geometry(geom, DIST)


def _analytic_mm3(g):
    return (2 * cap_volume_m3(g.radius_m, g.sag_m) + math.pi * (g.semi_aperture_m + g.rim_m) ** 2 * g.edge_thickness_m) * 1e9


def test_cap_volume_matches_cad(geom, lens):
    assert cad.solid_volume_mm3(lens) == pytest.approx(_analytic_mm3(geom), rel=1e-3)
    g0 = lens_geometry(2.53, 30e-3, 24e-3, 0.0, radius_from="eq13", edge_thickness_m=0.0)
    assert cad.solid_volume_mm3(cad.lens_from_geometry(g0, 0.0)) == pytest.approx(_analytic_mm3(g0), rel=1e-3)


def test_lens_placed_in_tag_frame(geom, lens):
    bb = lens.val().BoundingBox()
    assert bb.zmin == pytest.approx(DIST * 1e3, abs=1e-6)
    assert bb.zmax == pytest.approx((DIST + geom.center_thickness_m) * 1e3, abs=1e-6)
    assert bb.xlen == pytest.approx(geom.outer_diameter_m * 1e3, abs=1e-4)


def test_stl_watertight_and_volume(geom, lens, tmp_path):
    p = cad.export_stl(lens, tmp_path / "lens.stl", TEST_STL_TOL_MM, TEST_STL_ANG_RAD)
    raw = p.read_bytes()
    assert not raw.startswith(b"solid")  # binary STL
    n_tri = int.from_bytes(raw[80:84], "little")
    assert len(raw) == 84 + 50 * n_tri
    mesh = trimesh.load(p)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(_analytic_mm3(geom), rel=5e-3)


def test_step_round_trip_in_mm(lens, tmp_path):
    p = cad.export_step(lens, tmp_path / "lens.step")
    text = p.read_text(errors="ignore")
    assert "SI_UNIT(.MILLI.,.METRE.)" in text
    back = cq.importers.importStep(str(p))
    assert back.val().Volume() == pytest.approx(cad.solid_volume_mm3(lens), rel=1e-6)


def test_mounting_holes():
    h = cad.mounting_hole_positions(BOARD_W, BOARD_H)
    assert h.shape == (4, 2)
    assert np.allclose(np.abs(h), [BOARD_W / 2 - cad.MOUNTING_HOLE_INSET_M, BOARD_H / 2 - cad.MOUNTING_HOLE_INSET_M])
    assert np.allclose(h.sum(axis=0), 0)
    with pytest.raises(LensError, match="too small"):
        cad.mounting_hole_positions(10e-3, 10e-3)


@pytest.fixture(scope="module")
def holder(geom):
    p = cad.holder_params(geom, DIST, BOARD_W, BOARD_H)
    return p, cad.holder_solid(p), cad.clamp_ring_solid(p)


def test_holder_fixes_board_distance_and_matches_board(geom, holder):
    p, h, ring = holder
    bb = h.val().BoundingBox()
    assert bb.xlen == pytest.approx(BOARD_W * 1e3) and bb.ylen == pytest.approx(BOARD_H * 1e3)
    assert bb.zmin == pytest.approx(0.0)
    # the rim's back face rests on the seat: back vertex = seat - sag = board distance
    assert p.seat_z_mm - geom.sag_m * 1e3 == pytest.approx(DIST * 1e3)
    solid = h.val()
    for x, y in cad.mounting_hole_positions(BOARD_W, BOARD_H) * 1e3:
        assert not solid.isInside(cq.Vector(x, y, 1.0))  # hole
        r = (cad.MOUNTING_HOLE_DIAMETER_M / 2 + cad.MOUNTING_BOSS_DIAMETER_M / 2) / 2 * 1e3
        assert solid.isInside(cq.Vector(x + r, y, 1.0))  # boss around it
    assert not solid.isInside(cq.Vector(0, 0, p.seat_z_mm - 1.0))  # bore on the axis
    assert solid.isInside(cq.Vector(p.pocket_mm / 2 + 1.0, 0, p.seat_z_mm - 1.0))  # plate under the seat


def test_parts_do_not_collide(lens, holder):
    p, h, ring = holder
    assert h.intersect(lens).val().Volume() < 1e-6
    assert ring.intersect(lens).val().Volume() < 1e-6
    assert ring.intersect(h).val().Volume() < 1e-6
    # and the rim really touches the seat (no gap): a slightly lowered lens would collide
    assert h.intersect(lens.translate((0, 0, -0.05))).val().Volume() > 0


def test_assembly_exports(geom, tmp_path):
    asm = cad.tag_assembly(geom, DIST, BOARD_W, BOARD_H)
    p = cad.export_step(asm, tmp_path / "tag.step")
    back = cq.importers.importStep(str(p))
    assert len(back.solids().vals()) == 3


def test_lens_that_does_not_fit_the_holder(geom):
    g = lens_geometry(2.1, 100e-3, 70e-3, 5e-3, radius_from="eq13", edge_thickness_m=1e-3)
    with pytest.raises(LensError, match="does not fit"):
        cad.holder_params(g, 0.1, BOARD_W, BOARD_H)


def test_stl_tolerance_must_be_positive(lens, tmp_path):
    with pytest.raises(LensError, match="tolerances"):
        cad.export_stl(lens, tmp_path / "x.stl", 0.0, 0.1)
