"""The design → models stage: TagModels is built once, frozen, and is the one source of the pattern figures;
no library module imports a build step; tagdesign.report does not import tagdesign.build."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from pixel_array import beams
from tagdesign.design import load_design
from tagdesign.models import TagModels, build_models, build_parts, default_sweep_spec

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def design():
    return load_design()


@pytest.fixture(scope="module")
def models(design):
    return build_models(design)


def test_models_hold_every_piece_and_are_frozen(design, models):
    from lens.equations import LensGeometry
    from pixel_array.beams import TagBeamModel
    from pixel_array.switch import SwitchModel

    assert isinstance(models.lens_geometry, LensGeometry) and isinstance(models.beam_model, TagBeamModel)
    assert isinstance(models.switch_model, SwitchModel) and models.switch_model.stub is models.stub
    assert models.beam_map is models.grid.beam_map and models.n_pixels == 29
    assert models.board_distance_m == pytest.approx(design.array.distance_m)
    # the stub sits on the validated [board] bottom_dielectric_mm
    assert models.stub.height_m == pytest.approx(design.board.bottom_dielectric_m) == pytest.approx(0.254e-3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        models.beam_model = None  # type: ignore[misc]
    # the pattern figures are computed once and cached on the value object
    assert models.pattern is models.pattern


def test_with_grid_keeps_lens_patch_switch(models):
    half = models.with_grid(pitch_m=models.pitch_m / 2, pixel_count=113)
    assert half.n_pixels == 113 and half.pitch_m == pytest.approx(models.pitch_m / 2)
    assert half.lens_geometry is models.lens_geometry and half.switch_model is models.switch_model
    assert half.patch is models.patch


def test_parts_need_no_ray_trace_and_match(design, models):
    parts = build_parts(design)
    assert not isinstance(parts, TagModels)
    assert parts.lens_geometry.radius_m == pytest.approx(models.lens_geometry.radius_m)
    assert parts.board_distance_m == pytest.approx(models.board_distance_m)
    s1, s2 = default_sweep_spec(design), default_sweep_spec(design, models)
    assert s1 == s2


def test_one_peak_gain_link_gain_is_the_pattern_gain_without_patch_efficiency(design, models):
    """The two peak gains the report used to show (18.903 vs 19.056 dBi) were the same pattern with and
    without the patch efficiency, which the link carries as a budget term: now one figure."""
    from tagdesign import link as L

    dl = L.design_link(design, models)
    bm = models.beam_model
    # the link carries the patch efficiency and the centre pixel's oblique Fresnel loss as budget terms
    eta = bm.patch_efficiency * bm.pixel_fresnel[beams.central_pixel(bm)]
    a = np.radians(np.arange(-89.5, 89.5 + 1e-9, 0.25))
    g_link = max(float(np.max(dl.gain_lens(a, 0 * a))), float(np.max(dl.gain_lens(0 * a, a))))
    # the same beam model: the link's 0.25° cuts find the off-boresight maximum the pattern's coarser grid
    # (1°, cuts 0.5°) brackets to within a thousandth of a dB; the patch efficiency is the old 0.153 dB gap
    assert 10 * math.log10(g_link * eta) == pytest.approx(models.pattern.peak_gain_dbi, abs=1e-3)
    assert 10 * math.log10(g_link * eta) >= models.pattern.peak_gain_dbi - 1e-12
    # the patch efficiency is the total one: conductor/dielectric Q's and the surface wave [JA91]
    pt = models.patch
    assert bm.patch_efficiency == pytest.approx(pt.efficiency, rel=1e-12)
    g_rad = 1 / pt.q_rad
    assert pt.efficiency == pytest.approx(g_rad / (g_rad / pt.surface_wave_efficiency + 1 / pt.q_c + 1 / pt.q_d), rel=1e-12)
    assert dl.budget.get("lens_reflection").factor == pytest.approx(bm.pixel_fresnel[beams.central_pixel(bm)] ** 2)
    s = L.link_summary(dl)
    assert "peak_gain_dbi" not in s and "peak_gain_bare_dbi" not in s


def _imports(path: Path) -> set[str]:
    """Every module a file imports (top level and inside functions), relative imports resolved."""
    rel = path.relative_to(ROOT).with_suffix("")
    pkg = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return out


def _modules(package: str) -> dict[str, Path]:
    return {".".join(p.relative_to(ROOT).with_suffix("").parts): p for p in (ROOT / package).rglob("*.py")}


def test_no_library_module_imports_a_build_step():
    for pkg in ("tagdesign", "firmware_config", "localizer", "pixel_array", "lens"):
        for name, path in _modules(pkg).items():
            if name.startswith("tagdesign.steps") or name == "tagdesign.build":  # the pipeline discovers the steps
                continue
            bad = {m for m in _imports(path) if m.startswith("tagdesign.steps")}
            assert not bad, f"{name} imports build steps {sorted(bad)}"


def test_report_does_not_import_build_and_models_import_no_step():
    assert not {m for m in _imports(ROOT / "tagdesign/report.py") if m.startswith("tagdesign.build")}
    assert not {m for m in _imports(ROOT / "tagdesign/models.py") if m.startswith(("tagdesign.steps", "tagdesign.link",
                                                                                  "tagdesign.build"))}


def test_one_radar_equation_and_no_local_constants():
    """eq. 14, k and c have one owner: firmware_config.radar_equation (scipy.constants)."""
    for pkg in ("tagdesign", "firmware_config", "localizer"):
        for name, path in _modules(pkg).items():
            text = path.read_text(encoding="utf-8")
            if name == "firmware_config.radar_equation":
                continue
            assert "1.380649e-23" not in text, name
            if name.startswith(("tagdesign.link", "localizer.simulate", "firmware_config")):
                assert "299_792_458" not in text and "299792458" not in text, name
                assert "(4 * np.pi) ** 3" not in text and "(4 * math.pi) ** 3" not in text, name


def test_the_design_s_beam_pull_reaches_the_beam_model_and_the_sweep(design, models):
    from pixel_array.sweep import radial_map

    raw = dataclasses.replace(design, lens=dataclasses.replace(design.lens, beam_pull_per_rad2=0.0))
    m0 = build_models(raw).beam_model
    a = beams.FULLWAVE_BEAM_PULL_PER_RAD2
    assert models.beam_model.info["beam_pull_per_rad2"] == a and m0.info["beam_pull_per_rad2"] == 0.0
    th0 = np.arccos(m0.directions[:, 2])
    th = np.arccos(models.beam_model.directions[:, 2])
    assert np.allclose(th, th0 - a * th0**3, atol=1e-9)
    # the sweep's radial map applies the same pull to the same ray trace
    spec = default_sweep_spec(design)
    assert spec.beam_pull_per_rad2 == a
    kw = dict(rim_m=design.lens.rim_m, lens_kwargs=spec.lens_kwargs, feed_q=spec.feed_q, n=6)
    args = (spec.eps_r, design.lens.focal_length_m, design.lens.aperture_m, models.board_distance_m,
            spec.wavelength_m, 20e-3)
    r0, r1 = radial_map(*args, **kw), radial_map(*args, **kw, beam_pull_per_rad2=a)
    assert np.allclose(r1.off_axis_rad, r0.off_axis_rad - a * r0.off_axis_rad**3)
