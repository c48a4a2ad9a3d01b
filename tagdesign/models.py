"""The design → models stage: one function turns a validated design into the physical models.

::

    design file ──(tagdesign.design)──▶ Design ──(build_models)──▶ TagModels ──▶ build steps,
                                         SI specs                   lens, grid,     link budget,
                                                                    patch, beams,   verify, sweeps
                                                                    switch

:class:`TagModels` is a frozen value object holding the lens geometry and its ray trace (the
pixel beam map), the pixel grid, the patch, the λ/4 stub, the switch model and the tag's beam
model. Everything downstream receives it instead of rebuilding the models or searching another
step's data for them; it is built once per build (:attr:`tagdesign.build.BuildContext.models`).

:class:`TagParts` is the part that needs no ray trace (lens geometry, board distance, patch,
stub, switch): what a sweep or the switch-only paths need.

The derived pattern figures (:attr:`TagModels.pattern`, :attr:`TagModels.bare_pattern`) are
computed once, on first use, and are the only source of the tag's peak gain in the reports.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

from pixel_array.errors import ArrayError

from .design import MAX_FOV_CANDIDATES, MAX_PIXELS, Design, fov_candidate_count

if TYPE_CHECKING:  # pragma: no cover
    from lens.equations import LensGeometry
    from pixel_array.beams import PatternMetrics, TagBeamModel
    from pixel_array.grid import PixelGrid
    from pixel_array.patch import PatchDesign
    from pixel_array.sweep import SweepSpec
    from pixel_array.switch import Stub, SwitchModel

PATTERN_STEP_RAD = math.radians(0.25)
"""Angular step of the azimuth/elevation cuts every reported pattern figure is taken on (rad)."""


# --------------------------------------------------------------------------------------------
# The pieces, each from the design alone
# --------------------------------------------------------------------------------------------
def lens_geometry_for(design: Design) -> "LensGeometry":
    """The design's lens (:func:`lens.equations.lens_geometry`, SI), with the design wavelength for Strehl ratios."""
    from lens.equations import lens_geometry

    ls = design.lens
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the design loader already warned about this lens
        return lens_geometry(ls.material.eps_r, ls.focal_length_m, ls.aperture_m, ls.rim_m, radius_from=ls.radius_from,
                             edge_thickness_m=ls.edge_thickness_m, center_thickness_m=ls.center_thickness_m,
                             wavelength_m=design.tag.wavelength_m)


def board_distance_for(design: Design, geom: "LensGeometry") -> float:
    """Patch plane to the lens's back vertex (m): ``[array] distance_mm`` if given, else the back focal distance."""
    return design.array.distance_m if design.array.distance_m is not None else float(geom.back_focal_distance_m)


def max_pixel_radius_m(design: Design, pitch_m: float) -> float:
    """Largest pixel-centre distance from the axis that keeps a patch on the board (m)."""
    return 0.5 * min(design.board.width_m, design.board.height_m) - 0.5 * pitch_m


def patch_for(design: Design) -> "PatchDesign":
    """The pixel's square patch at the carrier on the design's substrate (:func:`pixel_array.patch.square_patch`)."""
    from pixel_array import patch

    b = design.board
    return patch.square_patch(design.tag.frequency_hz, b.substrate.eps_r, b.thickness_m, b.substrate.loss_tangent)


def stub_for(design: Design) -> "Stub":
    """The λ/4 stub behind the switch on the bottom dielectric (``[board] bottom_dielectric_mm``)."""
    from pixel_array import switch

    b = design.board
    return switch.quarter_wave_stub(design.tag.frequency_hz, b.substrate.eps_r, b.bottom_dielectric_m,
                                    b.substrate.loss_tangent)


def switch_model_for(design: Design, stub: "Stub | None" = None) -> "SwitchModel":
    """The switch's two states behind the stub: the design's Touchstone files, else CEL's built-in CE3520K3 data."""
    from pixel_array import switch

    return switch.load_switch(design.switch.s2p_on, design.switch.s2p_off, stub=stub or stub_for(design),
                              part=design.switch.part)


# --------------------------------------------------------------------------------------------
# The value objects
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TagParts:
    """The models of a design that need no ray trace (SI).

    Attributes
    ----------
    design : Design
        The validated design they come from.
    lens_geometry : lens.equations.LensGeometry
    board_distance_m : float
        Patch plane to the lens's back vertex (m).
    patch : pixel_array.patch.PatchDesign
    stub : pixel_array.switch.Stub
    switch_model : pixel_array.switch.SwitchModel
    """

    design: Design
    lens_geometry: Any
    board_distance_m: float
    patch: Any
    stub: Any
    switch_model: Any


@dataclass(frozen=True, eq=False)
class TagModels(TagParts):
    """Every physical model of one design: :class:`TagParts` plus the pixel grid and the beam model.

    Attributes
    ----------
    grid : pixel_array.grid.PixelGrid
        Pixel positions with their ray-traced beams (``grid.beam_map``).
    beam_model : pixel_array.beams.TagBeamModel
        The tag's gain model (squared sum of the pixel beams, paper section 4.2).
    """

    grid: Any = None
    beam_model: Any = None

    @property
    def beam_map(self) -> Any:
        """The lens ray trace of the grid's pixels (:class:`lens.raytrace.BeamMap`)."""
        return self.grid.beam_map

    @property
    def pitch_m(self) -> float:
        """Grid pitch (m)."""
        return float(self.grid.pitch_m)

    @property
    def n_pixels(self) -> int:
        """Number of pixels (switches)."""
        return int(self.grid.n_pixels)

    @property
    def tag_beam_model(self) -> Any:
        """Deprecated name of :attr:`beam_model` (code written against ``steps.array.ArrayBuild``)."""
        return self.beam_model

    @cached_property
    def pattern(self) -> "PatternMetrics":
        """The tag's pattern figures (:func:`pixel_array.beams.pattern_metrics`, 6 dB drop): peak gain, coverage, overlap."""
        from pixel_array import beams

        return beams.pattern_metrics(self.beam_model, self.pitch_m)

    @cached_property
    def bare_pattern(self) -> dict[str, float]:
        """The same pixels without the lens, on the :data:`PATTERN_STEP_RAD` cuts.

        Keys: ``peak_gain_dbi`` (max over both cuts), ``coverage_az_deg``, ``coverage_el_deg``
        (contiguous span within the pattern's drop of that peak).
        """
        from pixel_array import beams

        a, az, el = beams.cuts(self.beam_model, PATTERN_STEP_RAD, bare=True)
        pk = float(beams.to_db(max(az.max(), el.max())))
        thr = pk - self.pattern.drop_db
        lo, hi = beams.contiguous_width(a, beams.to_db(az), thr)
        elo, ehi = beams.contiguous_width(a, beams.to_db(el), thr)
        return {"peak_gain_dbi": pk, "coverage_az_deg": math.degrees(hi - lo), "coverage_el_deg": math.degrees(ehi - elo)}

    def with_grid(self, pitch_m: float | None = None, pixel_count: int | None = None) -> "TagModels":
        """The same lens, patch and switch with another grid (e.g. the paper's half-pitch check)."""
        g = _grid(self.design, self.lens_geometry, self.board_distance_m, pitch_m, pixel_count, self.patch.feed_q)
        return replace(self, grid=g, beam_model=_beam_model(self.design, self.lens_geometry, self.board_distance_m,
                                                            self.patch, g))


def build_parts(design: Design) -> TagParts:
    """The models of ``design`` that need no ray trace (:class:`TagParts`)."""
    geom = lens_geometry_for(design)
    stub = stub_for(design)
    return TagParts(design=design, lens_geometry=geom, board_distance_m=board_distance_for(design, geom),
                    patch=patch_for(design), stub=stub, switch_model=switch_model_for(design, stub))


def _grid(design: Design, geom: Any, dist: float, pitch_m: float | None, pixel_count: int | None,
          feed_q: float | None) -> "PixelGrid":
    """The pixel grid with its ray trace; with the patch's ``feed_q`` every pixel gets its own spill-over,
    taper and oblique Fresnel loss from the trace (:func:`lens.raytrace.pixel_beam_map`)."""
    from pixel_array import grid

    a = design.array
    p = pitch_m or a.pitch_m
    if pixel_count is not None or a.pixel_count is not None:
        return grid.grid_for_count(p, pixel_count or a.pixel_count, geom, dist, feed_q=feed_q)
    n_cand = fov_candidate_count(replace(a, pitch_m=p), design.board)
    if n_cand > MAX_FOV_CANDIDATES:   # the design validation bounds the design's own pitch; this an override
        raise ArrayError(f"array: a field-of-view grid at pitch {p * 1e3:g} mm would ray-trace {n_cand} candidate "
                         f"pixels; allowed: at most {MAX_FOV_CANDIDATES} (a larger pitch)")
    g = grid.grid_for_fov(p, a.field_of_view_rad, geom, dist, max_radius_m=max_pixel_radius_m(design, p),
                          feed_q=feed_q)
    if pitch_m is None and g.n_pixels > MAX_PIXELS:
        raise ArrayError(f"array: [array] field_of_view_deg = {math.degrees(a.field_of_view_rad):g} at pitch_mm = "
                         f"{p * 1e3:g} selects {g.n_pixels} pixels; allowed: at most {MAX_PIXELS} "
                         "(a smaller field_of_view_deg, a larger pitch_mm, or pixel_count)")
    return g


def beam_pull(design: Design) -> float:
    """The design's full-wave beam-direction correction a (rad⁻²): ``[lens] beam_pull_per_rad2`` or the measured default."""
    from pixel_array import beams

    a = design.lens.beam_pull_per_rad2
    return float(beams.FULLWAVE_BEAM_PULL_PER_RAD2 if a is None else a)


def _beam_model(design: Design, geom: Any, dist: float, pt: Any, g: Any) -> "TagBeamModel":
    from pixel_array import beams

    b = design.board
    model = beams.tag_beam_model(geom, g.beam_map, g.xy_m, design.tag.wavelength_m, dist, feed_q=pt.feed_q,
                                 patch_efficiency=pt.efficiency, element_directivity=pt.directivity,
                                 pixel_ids=g.ids, beam_pull_per_rad2=beam_pull(design))
    model.info.update(patch_efficiency_source=(
        f"pixel_array.patch: Balanis cavity-model Q factors of the {pt.width_m * 1e3:.3f} mm square patch on "
        f"{b.substrate.name} (h = {b.thickness_m * 1e3:g} mm, tan δ = {b.substrate.loss_tangent:g}; conductor and "
        f"dielectric {pt.radiation_efficiency:.3f}) with the Jackson–Alexopoulos surface-wave efficiency "
        f"{pt.surface_wave_efficiency:.3f} (k0 h = {2 * math.pi * b.thickness_m / design.tag.wavelength_m:.3f})"),
        pitch_m=g.pitch_m, board_distance_m=dist)
    return model


def build_models(design: Design, *, pitch_m: float | None = None, pixel_count: int | None = None) -> TagModels:
    """Build every model of a design: lens, ray-traced pixel grid, patch, stub, switch, beam model.

    Parameters
    ----------
    design : Design
        Validated design.
    pitch_m, pixel_count : optional
        Override the design's pitch (m) / pixel count (for comparisons).

    Returns
    -------
    TagModels

    Raises
    ------
    pixel_array.errors.ArrayError, lens.errors.LensError
        If the grid or the lens cannot be built for this design.
    """
    parts = build_parts(design)
    g = _grid(design, parts.lens_geometry, parts.board_distance_m, pitch_m, pixel_count, parts.patch.feed_q)
    model = _beam_model(design, parts.lens_geometry, parts.board_distance_m, parts.patch, g)
    return TagModels(**{f: getattr(parts, f) for f in TagParts.__dataclass_fields__}, grid=g, beam_model=model)


# --------------------------------------------------------------------------------------------
# The sweep around a design
# --------------------------------------------------------------------------------------------
def default_sweep_spec(design: Design, parts: TagParts | None = None) -> "SweepSpec":
    """The build's sweep around the design: pitches, ring-complete pixel counts, F and D around the design's.

    Parameters
    ----------
    design : Design
    parts : TagParts or TagModels, optional
        The design's models (default: :func:`build_parts`, no ray trace). With a :class:`TagModels`
        the pixel counts reach at least its grid's count.

    Returns
    -------
    pixel_array.sweep.SweepSpec
    """
    from pixel_array.grid import ring_counts
    from pixel_array.sweep import SweepSpec

    parts = parts or build_parts(design)
    L = design.lens
    p0 = design.array.pitch_m
    grid = getattr(parts, "grid", None)
    n0 = grid.n_pixels if grid is not None else (design.array.pixel_count or 49)
    pitches = tuple(sorted({p0 / 2, p0 * 0.75, p0, p0 * 1.25}))
    counts = tuple(c for c in ring_counts(max(49, n0)) if c >= 1)
    fs = tuple(L.focal_length_m * k for k in (0.75, 1.0, 1.25, 1.5))
    ds = tuple(L.aperture_m * k for k in (0.75, 1.0, 1.25))
    return SweepSpec(pitches_m=pitches, pixel_counts=counts, focal_lengths_m=fs, apertures_m=ds,
                     wavelength_m=design.tag.wavelength_m, eps_r=L.material.eps_r, rim_m=L.rim_m,
                     board_distance_ratio=parts.board_distance_m / L.focal_length_m, feed_q=parts.patch.feed_q,
                     patch_efficiency=parts.patch.efficiency, beam_pull_per_rad2=beam_pull(design),
                     lens_kwargs={"radius_from": L.radius_from, "edge_thickness_m": L.edge_thickness_m})
