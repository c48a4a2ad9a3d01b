"""The full-wave driver's pure parts (symmetry orbits, missing solver, CLI input checks) and the ray-trace spill-over."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pixel_array import beams
from pixel_array.grid import grid_by_count
from tagdesign.cli import main
from tagdesign.fullwave import run as R


def test_distinct_positions_of_the_29_pixel_grid():
    g = grid_by_count(7.35e-3, 29)
    orbits = R.distinct_positions(g.xy_m)
    # (0,0), (1,0), (1,1), (2,0), (2,1), (2,2), (3,0): 1 + 4 + 4 + 4 + 8 + 4 + 4 = 29
    assert [len(o["members"]) for o in orbits] == [1, 4, 4, 4, 8, 4, 4]
    assert sum(len(o["members"]) for o in orbits) == 29
    assert all(o["x_m"] >= o["y_m"] >= 0 for o in orbits)


def test_missing_solver_names_the_install_command(tmp_path):
    with pytest.raises(R.FullwaveError, match="apt-get install -y python3-meep"):
        R.meep_version(str(tmp_path / "no-such-python"))


def test_fullwave_refuses_a_foreign_output_directory(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine", encoding="utf-8")
    assert main(["fullwave", "--out", str(tmp_path), "--pixels", "centre"]) == 2
    assert "--out" in capsys.readouterr().err
    assert (tmp_path / "notes.txt").read_text(encoding="utf-8") == "mine"


def test_rim_half_angle_includes_the_sag():
    # default lens: D = 49 mm, board 20 mm behind the back vertex, sag 7.24 mm -> 42.0 deg, not 50.8 deg
    assert math.degrees(beams.feed_edge_angle(49e-3, 20e-3, 7.2398e-3)) == pytest.approx(41.97, abs=0.02)
    assert math.degrees(beams.feed_edge_angle(49e-3, 20e-3)) == pytest.approx(50.78, abs=0.02)


def test_ray_traced_spillover_matches_the_closed_form_on_axis():
    from lens.equations import lens_geometry
    from lens.raytrace import pixel_beam_map

    lam = 299_792_458.0 / 24.125e9
    geom = lens_geometry(2.1, 53e-3, 49e-3, radius_from="effective_focal_length", edge_thickness_m=1e-3,
                         wavelength_m=lam)
    q = 1.14
    bm = pixel_beam_map(geom, np.array([[0.0, 0.0], [22.05e-3, 0.0]]), 20e-3, feed_q=q, n_rays=600)
    th = beams.feed_edge_angle(geom.aperture_m, 20e-3, geom.sag_m)
    closed = beams.spillover_efficiency(q, th)  # 1 - cos^{q+1}(42 deg) = 0.48
    # the trace loses the rim rays that totally reflect or miss: a little below the closed form
    assert bm.spillover[0] == pytest.approx(closed, rel=0.06)
    assert bm.spillover[0] < closed
    # the edge pixel sees the lens under a smaller solid angle
    assert bm.spillover[1] < 0.75 * bm.spillover[0]
    assert 0.75 < bm.taper[0] <= 1.0
    n = geom.refractive_index
    assert bm.feed_fresnel[0] < (1 - ((n - 1) / (n + 1)) ** 2) ** 2  # oblique rays lose more than normal incidence
    prod = bm.spillover * bm.taper * bm.feed_fresnel * bm.phase_efficiency
    assert np.allclose(prod, bm.aperture_efficiency)


def test_power_bound_caps_dense_grids():
    lam = 299_792_458.0 / 24.125e9
    g = grid_by_count(1.0e-3, 49)  # far denser than the focal spot
    v = np.column_stack([-g.xy_m[:, 0], -g.xy_m[:, 1], np.full(len(g.xy_m), 20e-3)])
    free = beams.TagBeamModel.from_parameters(lam, 49e-3, g.xy_m, v, board_distance_m=20e-3, feed_q=1.14,
                                              power_bound=False)
    bound = beams.TagBeamModel.from_parameters(lam, 49e-3, g.xy_m, v, board_distance_m=20e-3, feed_q=1.14)
    u = np.array([0.0, 0.0, 1.0])
    assert beams.pixel_gains_u(free, u).sum() > 2 * free.power_bound_gain
    assert beams.pixel_gains_u(bound, u).sum() == pytest.approx(bound.power_bound_gain, rel=1e-9)


# --------------------------------------------------------------------------------------------
# Against the solver itself (skipped, with the reason, only when Meep is not installed here)
# --------------------------------------------------------------------------------------------
F_HZ = 24.125e9


def _meep_or_skip() -> str:
    try:
        return R.meep_version()
    except R.FullwaveError as exc:
        pytest.skip(f"full-wave solver not installed locally: {exc}")


def test_solver_chain_reproduces_the_hertzian_dipole(tmp_path):
    """Closed form: a point dipole along x radiates D(u) = 1.5 (1 − u_x²), 1.76 dBi broadside. The run goes
    through the same flux box and near-to-far code as the lens runs (this catches a 3 dB normalization slip)."""
    _meep_or_skip()
    out = R.run_case(R.dipole_config(F_HZ), str(tmp_path), "dipole")
    assert out["boresight_directivity_dbi"] == pytest.approx(10 * math.log10(1.5), abs=0.4)
    chk = np.array(out["near2far_check"])  # rows: (0, 0), (20, 10), (-35, 25) deg az/el; columns: Meep's, ours
    u = np.array([[0.0, 0.0], [20.0, 10.0], [-35.0, 25.0]])
    ux = np.cos(np.radians(u[:, 1])) * np.sin(np.radians(u[:, 0]))
    assert chk[1:, 1] / chk[0, 1] == pytest.approx(1 - ux[1:] ** 2, rel=0.08)
    assert np.all(np.abs(10 * np.log10(chk[:, 0] / chk[:, 1])) < 0.5)  # Meep's own near-to-far agrees


SMALL_LENS_OFFSET_DB = 2.4
"""Full-wave minus analytic peak gain of the 24 mm test lens, measured converged (Meep 1.25: 10.44 / 10.40 dBi at
1.0 / 1.5 cells/mm vs the model's 8.01 dBi; docs/fullwave.md): on a 2λ lens the spill-over the physical-optics
model counts as lost partly reaches the beam."""


def test_small_lens_analytic_vs_fullwave(tmp_path):
    """A 24 mm PTFE lens (F = 24 mm) with the patch feed at its back focal distance, 1 cell/mm (about 20 s on 2
    cores): the analytic peak gain plus the documented small-lens offset within 1 dB of Meep, the beam on
    boresight, and the lens adding directivity over the feed alone (6.3 dBi)."""
    _meep_or_skip()
    from lens.equations import lens_geometry
    from lens.raytrace import pixel_beam_map
    from pixel_array import patch

    lam = 299_792_458.0 / F_HZ
    geom = lens_geometry(2.1, 24e-3, 24e-3, radius_from="effective_focal_length", edge_thickness_m=1e-3, wavelength_m=lam)
    dist = float(geom.back_focal_distance_m)
    pt = patch.square_patch(F_HZ)
    xy = np.zeros((1, 2))
    bm = pixel_beam_map(geom, xy, dist, feed_q=pt.feed_q)
    m = beams.tag_beam_model(geom, bm, xy, lam, dist, feed_q=pt.feed_q, patch_efficiency=pt.efficiency,
                             element_directivity=pt.directivity)
    analytic_dbi = 10 * math.log10(m.peak_pixel_gains[0] / m.patch_efficiency)  # lossless, as the FDTD feed
    board = {"width_m": 30e-3, "height_m": 30e-3, "thickness_m": 1.2e-3, "eps_r": 3.66}
    cfg = R.case_config(geom, dist, (0.0, 0.0), F_HZ, pt, board, resolution_per_mm=1.0,
                        far_field={"grid_step_deg": 3.0, "grid_max_deg": 45.0, "cut_step_deg": 1.0})
    out = R.run_case(cfg, str(tmp_path), "small")
    assert out["peak_directivity_dbi"] == pytest.approx(analytic_dbi + SMALL_LENS_OFFSET_DB, abs=1.0)
    assert out["peak_off_axis_deg"] < 2.0
    assert out["peak_directivity_dbi"] > 10 * math.log10(pt.directivity) + 2.0


def test_a_run_with_identical_input_is_reused_and_a_changed_one_is_not(tmp_path):
    cfg = {"resolution_per_mm": 1.5, "feed": {"x_mm": 7.35, "y_mm": 0.0}}
    (tmp_path / "px1.in.json").write_text(__import__("json").dumps(cfg), encoding="utf-8")
    (tmp_path / "px1.json").write_text('{"peak_directivity_dbi": 15.0}', encoding="utf-8")
    np.savez(tmp_path / "px1.npz", cut_deg=np.zeros(3))
    got = R.cached_result(tmp_path, "px1", dict(cfg))
    assert got is not None and got["peak_directivity_dbi"] == 15.0 and got["cached"] == "px1"
    assert R.cached_result(tmp_path, "px1", dict(cfg, resolution_per_mm=2.0)) is None
    # the same input under another case name (a resolution series) finds it too
    alias = R.cached_result(tmp_path, "px1_r1.5", dict(cfg))
    assert alias is not None and alias["name"] == "px1_r1.5" and alias["npz"].endswith("px1.npz")
    # every case already done: run_cases starts no cluster and returns the stored summaries
    lines = []
    out = R.run_cases({"px1": cfg}, tmp_path, progress=lines.append)
    assert out["px1"]["peak_directivity_dbi"] == 15.0 and "reusing 1" in lines[0]
    (tmp_path / "px1.json").write_text("{not json", encoding="utf-8")
    assert R.cached_result(tmp_path, "px1", cfg) is None


def test_per_pixel_convergence_rows_cancel_the_common_offset():
    from tagdesign.fullwave import compare as C

    rows = [{"pixel": "p0"}, {"pixel": "p1"}]

    def run(d, az):
        return {"peak_directivity_dbi": d, "peak_az_deg": az, "peak_el_deg": 0.0, "peak_off_axis_deg": abs(az)}

    # both pixels 1.3 dB low at the coarse resolution; the edge pixel 1.0 dB under the centre at both
    fw = {"px0": run(13.7, 0.0), "px0_conv": run(15.0, 0.0), "px1": run(12.7, 10.0), "px1_conv": run(14.0, 11.0)}
    conv = C.convergence_rows(None, fw, rows, 1.5, 2.0)
    assert [c["change_db"] for c in conv] == pytest.approx([1.3, 1.3])
    assert conv[1]["rel_centre_db"] == pytest.approx([-1.0, -1.0]) and conv[1]["rel_change_db"] == pytest.approx(0.0)
    assert conv[1]["beam_shift_deg"] == pytest.approx(1.0, abs=1e-9)
    assert "| p1 | 12.70 / 14.00 | +1.30 | -1.00 / -1.00 | +0.00 |" in C.convergence_markdown(conv)


def test_eta_charges_unstarted_runs_by_their_cost(tmp_path):
    import json
    import time

    # px0: centre at 1.5 cells/mm (both mirrors), half simulated in 10 s; px1: off-axis, no mirror
    c0 = {"resolution_per_mm": 1.5, "feed": {"x_mm": 0.0, "y_mm": 0.0}}
    c1 = {"resolution_per_mm": 1.5, "feed": {"x_mm": 7.35, "y_mm": 7.35}}
    assert R.cost_weight(c1) == pytest.approx(4 * R.cost_weight(c0))
    assert R.cost_weight(dict(c0, resolution_per_mm=3.0)) == pytest.approx(16 * R.cost_weight(c0))
    (tmp_path / "px0.progress.json").write_text(json.dumps({"stage": "run", "t": 50, "t_end": 100, "elapsed_s": 10}))
    w = {"px0": R.cost_weight(c0), "px1": R.cost_weight(c1)}
    line = R._eta_line(tmp_path, ["px0", "px1"], set(), time.time(), 1, w)
    # 10 s left on px0 + px1 at 4 x the 20 s per unit weight = 90 s
    assert "ETA 1.5 min" in line and "10 % simulated" in line


def test_beam_centre_of_a_gaussian_beam_and_of_a_two_humped_one():
    from tagdesign.fullwave import compare as C

    ga = np.arange(-70.0, 70.1, 2.0)
    az, el = np.meshgrid(ga, ga)  # [i_el, i_az]
    g = np.exp(-((az + 20) ** 2 + (el - 10) ** 2) / (2 * 6.0**2))
    c = C.beam_centre(ga, ga, g)
    a, e = (math.degrees(float(x)) for x in beams.azel_from_direction(c))
    assert a == pytest.approx(-20.0, abs=0.3) and e == pytest.approx(10.0, abs=0.3)
    # two equal humps 8 deg apart, joined above -3 dB: the peak picks one, the centre sits between them
    g2 = np.exp(-((az + 24) ** 2 + el**2) / (2 * 5.0**2)) + 0.98 * np.exp(-((az + 16) ** 2 + el**2) / (2 * 5.0**2))
    a2 = math.degrees(float(beams.azel_from_direction(C.beam_centre(ga, ga, g2))[0]))
    assert a2 == pytest.approx(-20.0, abs=0.5)
    # a side lobe above -3 dB but not connected to the main beam does not pull the centre
    g3 = g + 0.6 * np.exp(-((az - 40) ** 2 + el**2) / (2 * 3.0**2))
    a3 = math.degrees(float(beams.azel_from_direction(C.beam_centre(ga, ga, g3))[0]))
    assert a3 == pytest.approx(-20.0, abs=0.3)


def test_beam_pull_fit_recovers_a_known_pull():
    from tagdesign.fullwave import compare as C

    class M:
        info = {"beam_pull_per_rad2": 0.1}

    a_true = 0.3  # the "full-wave" beams: theta - 0.2 theta^3 further in than the model's
    rows = []
    for name, az, mult in (("p0", 0.0, 1), ("p1", -12.0, 4), ("p2", -25.0, 4), ("p3", -38.0, 4)):
        th = math.radians(abs(az))
        tf = th - (a_true - 0.1) * th**3
        rows.append({"pixel": name, "multiplicity": mult, "analytic_centre_az_deg": az, "analytic_centre_el_deg": 0.0,
                     "fullwave_centre_az_deg": -math.degrees(tf), "fullwave_centre_el_deg": 0.0})
    fit = C.fit_beam_pull(M, rows)
    assert fit["fitted_pull_per_rad2"] == pytest.approx(a_true, rel=1e-9)
    assert fit["max_abs_residual_deg"] < 1e-9
