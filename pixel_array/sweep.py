"""Vectorized sweep of the tag's coverage against pitch, pixel count (or array extent), focal length and aperture.

The trade-off of paper section 4.2: overlap level and coverage against the number of pixels (cost,
switches). Every design point uses the same physics as :mod:`pixel_array.beams` (circular-aperture
beams steered to each pixel's direction, squared sum), evaluated for all points at once in the
azimuth plane (el = 0; the square grid behind a round lens is symmetric, so the elevation cut is the
same):

* the pixel-to-beam map comes from the lens ray trace (``lens.raytrace.pixel_beam_map``), traced
  once per (focal length, aperture) along a radius and interpolated (the lens is rotationally
  symmetric), so a sweep costs one short ray trace per lens plus array arithmetic;
* per point: peak gain, the crossover (overlap) level of the central pixel and its azimuth
  neighbour (found by bisection), the minimum gain and ripple across the field in the cut, and the
  coverage angle where the gain stays within ``drop_db`` of its peak;
* the same losses as the beam model: with ``feed_q`` the radial trace gives every pixel radius its
  own spill-over × taper × oblique Fresnel × phase efficiency (``BeamMap.aperture_efficiency``), and
  the aperture's power bound Σ_n G_n(u) <= (π D/λ)² η_patch T̄ u_z caps the sum per angle
  (:func:`pixel_array.beams.pixel_gains_u`); the beam shape uses the centre pixel's taper;
* a point is valid only when the array fits under the lens: every pixel centre within the clear
  aperture's radius D/2 and every pixel's rays passing the lens;
* the cut spans −90..90°: a coverage that reaches either end is marked ``coverage_at_cut_limit``
  (the true coverage is then at least that wide).

References
----------
.. [DragonFly] Harisha, Hester, Eid, DragonFly, section 4.1 (eq. 12) and 4.2 (overlap vs spacing).
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np
from scipy import special

from .beams import edge_illumination_for_taper
from .errors import ArrayError
from .grid import lattice_rings

ProgressFn = Callable[[int, int, str], None]


def _no_progress(done: int, total: int, what: str) -> None:
    """Default progress callback: nothing."""


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep (SI units). The sweep is the full grid of the four axes.

    Attributes
    ----------
    pitches_m : sequence of float
        Grid pitches (m).
    pixel_counts : sequence of int, optional
        Pixel counts (the innermost lattice rings); give this or ``extents_m``.
    extents_m : sequence of float, optional
        Array radii h (m): every lattice point within h of the axis.
    focal_lengths_m : sequence of float
        Lens design focal lengths F (m) (``lens.equations.lens_geometry``'s ``focal_length_m``).
    apertures_m : sequence of float
        Lens aperture diameters D (m).
    wavelength_m : float
        Free-space wavelength (m).
    eps_r : float
        Lens permittivity.
    rim_m : float
        Lens rim (m).
    radius_from : str
        Lens radius rule passed to ``lens_geometry`` (if it accepts one).
    board_distance_ratio : float
        Board distance = ratio × focal length.
    feed_q : float
        Patch power pattern exponent (cos^q).
    patch_efficiency : float
        Patch total efficiency (conductor, dielectric and surface-wave loss).
    drop_db : float
        Coverage threshold below the peak (dB).
    az_step_rad : float
        Angular sampling of the azimuth cut (rad).
    obliquity : bool
        Huygens obliquity factor on each beam (as :class:`pixel_array.beams.TagBeamModel`).
    lens_kwargs : dict
        Extra keyword arguments for ``lens_geometry``.
    power_bound : bool
        Cap the pixels' summed gain at the aperture's power bound (as the beam model).
    beam_pull_per_rad2 : float
        Measured pull of the beams towards the axis (rad⁻²), as :func:`pixel_array.beams.pull_to_axis`.
    """

    pitches_m: tuple[float, ...]
    focal_lengths_m: tuple[float, ...]
    apertures_m: tuple[float, ...]
    wavelength_m: float
    eps_r: float
    pixel_counts: tuple[int, ...] | None = None
    extents_m: tuple[float, ...] | None = None
    rim_m: float = 0.0
    board_distance_ratio: float = 1.0
    feed_q: float = 1.0
    patch_efficiency: float = 1.0
    drop_db: float = 6.0
    az_step_rad: float = math.radians(0.5)
    obliquity: bool = True
    lens_kwargs: dict = field(default_factory=dict)
    power_bound: bool = True
    beam_pull_per_rad2: float = 0.0

    @property
    def n_points(self) -> int:
        """Number of design points."""
        nn = len(self.pixel_counts or self.extents_m or ())
        return len(self.pitches_m) * nn * len(self.focal_lengths_m) * len(self.apertures_m)


COLUMNS = ("pitch_mm", "pixel_count", "extent_mm", "focal_length_mm", "aperture_mm", "board_distance_mm",
           "peak_gain_dbi", "overlap_level_db", "min_gain_in_field_dbi", "ripple_db", "field_of_view_deg",
           "field_span_deg", "coverage_drop_db", "switch_count", "coverage_at_cut_limit", "valid")


@dataclass
class SweepResult:
    """Sweep output: one row per design point (columns in :data:`COLUMNS`, engineer units).

    Attributes
    ----------
    columns : dict of str -> ndarray
        Column arrays; ``valid`` is False where the array does not fit the lens (no ray passes).
    spec : SweepSpec
    timings_s : dict
        ``lens_tables`` and ``evaluate`` wall times (s), ``evaluate_cpu`` the analytic core's CPU time (s).
    """

    columns: dict[str, np.ndarray]
    spec: SweepSpec
    timings_s: dict[str, float]

    @property
    def n_points(self) -> int:
        """Number of rows."""
        return len(self.columns["pitch_mm"])

    def points_per_second(self) -> float:
        """Design points evaluated per second by the analytic core (lens tables excluded)."""
        return self.n_points / max(self.timings_s.get("evaluate", 0.0), 1e-12)


# --------------------------------------------------------------------------------------------
# Lens tables
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RadialMap:
    """Beam off-axis angle and efficiency vs pixel radius for one lens (from the ray trace).

    With ``feed_q``: ``efficiency`` is the pixel's whole aperture efficiency (spill-over × taper ×
    oblique Fresnel × phase), ``taper`` and ``fresnel`` its parts; without: the Strehl-like ray
    efficiency only (then ``taper``/``fresnel`` are None).
    """

    radius_m: np.ndarray
    off_axis_rad: np.ndarray
    efficiency: np.ndarray
    max_radius_m: float
    taper: np.ndarray | None = None
    fresnel: np.ndarray | None = None


def radial_map(eps_r: float, focal_length_m: float, aperture_m: float, board_distance_m: float,
               wavelength_m: float, r_max_m: float, *, rim_m: float = 0.0, n: int = 24,
               lens_kwargs: dict | None = None, feed_q: float | None = None,
               beam_pull_per_rad2: float = 0.0) -> RadialMap:
    """Trace the lens once along a radius: θ(r) and efficiency η(r) for pixels at 0..r_max.

    Pixels whose rays no longer pass the lens end the table (``max_radius_m``).

    beam_pull_per_rad2 : float
        Measured pull of the beams towards the axis (rad⁻²): θ → θ − a θ³ (:func:`pixel_array.beams.pull_to_axis`).

    Returns
    -------
    RadialMap
    """
    from lens.equations import lens_geometry
    from lens.errors import LensError
    from lens.raytrace import pixel_beam_map

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a sweep visits many lenses; their design warnings are not the user's file
        geom = lens_geometry(eps_r, focal_length_m, aperture_m, rim_m, wavelength_m=wavelength_m, **(lens_kwargs or {}))
    r = np.linspace(0.0, r_max_m, n)
    while True:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                bm = pixel_beam_map(geom, np.column_stack([r, np.zeros_like(r)]), board_distance_m,
                                    wavelength_m=wavelength_m, n_rays=120, feed_q=feed_q)
            break
        except LensError:
            if len(r) <= 2:
                raise
            r = r[:-max(1, len(r) // 6)]
    from .fullwave_corrections import pulled_off_axis_angle

    th = pulled_off_axis_angle(bm.off_axis_rad, beam_pull_per_rad2)
    if feed_q is not None:
        return RadialMap(radius_m=r, off_axis_rad=th,
                         efficiency=np.clip(np.asarray(bm.aperture_efficiency, float), 0.0, 1.0),
                         max_radius_m=min(float(r[-1]), 0.5 * aperture_m),
                         taper=np.clip(np.asarray(bm.taper, float), 0.0, 1.0),
                         fresnel=np.clip(np.asarray(bm.feed_fresnel, float), 0.0, 1.0))
    return RadialMap(radius_m=r, off_axis_rad=th,
                     efficiency=np.clip(np.asarray(bm.efficiency, float), 0.0, 1.0),
                     max_radius_m=min(float(r[-1]), 0.5 * aperture_m))


# --------------------------------------------------------------------------------------------
# The vectorized core
# --------------------------------------------------------------------------------------------
def _pattern(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Parabolic-on-pedestal amplitude pattern (see beams.aperture_pattern), exact Bessel functions."""
    xs = np.where(x < 1e-3, 1e-3, x)
    j1 = special.j1(xs)
    l1 = 2 * j1 / xs
    l2 = 8 * (2 * j1 / xs - special.j0(xs)) / xs**2
    return (c * l1 / 2 + (1 - c) * l2 / 4) / (c / 2 + (1 - c) / 4)


_TABLE_DX = 2e-3
_TABLES: dict[str, np.ndarray] = {}


def _tables(x_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Λ1 = 2 J1(x)/x and Λ2 = 8 J2(x)/x² sampled every 0.002 from 0 to at least ``x_max``."""
    if "l1" not in _TABLES or len(_TABLES["l1"]) * _TABLE_DX < x_max + 1:
        from .beams import _lambda1, _lambda2

        x = np.arange(0.0, max(x_max + 2, 64.0), _TABLE_DX)
        _TABLES["l1"], _TABLES["l2"] = _lambda1(x), _lambda2(x)
    return _TABLES["l1"], _TABLES["l2"]


_COMBINED: dict[tuple[float, int], tuple[np.ndarray, np.ndarray]] = {}
_CONCAT: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _pattern_lookup(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`_pattern` for x (P, N, M) with one edge illumination per row c (P,), by linear interpolation
    in a table of the combined pattern for each distinct c (value and slope: two gathers per point)."""
    t1, t2 = _tables(float(np.max(x)))
    n = len(t1)
    cu, inv = np.unique(np.asarray(c, float), return_inverse=True)
    ckey = (tuple(float(v) for v in cu), n)
    if ckey not in _CONCAT:
        vals, slopes = [], []
        for cv in cu:
            key = (float(cv), n)
            if key not in _COMBINED:
                f = (cv * t1 / 2 + (1 - cv) * t2 / 4) / (cv / 2 + (1 - cv) / 4)
                _COMBINED[key] = (f, np.append(np.diff(f), 0.0))
            v, sl = _COMBINED[key]
            vals.append(v)
            slopes.append(sl)
        if len(_CONCAT) > 64:
            _CONCAT.clear()
        # float32 tables and int32 indices: the lookup is memory-bound; 1e-7 relative is plenty for dB figures
        _CONCAT[ckey] = (np.concatenate(vals).astype(np.float32), np.concatenate(slopes).astype(np.float32))
    tv, ts = _CONCAT[ckey]
    u = (x * (1 / _TABLE_DX)).astype(np.float32)
    i = u.astype(np.int32)
    u -= i
    i += (inv * n).astype(np.int32)[:, None, None]
    out = np.take(tv, i)
    out += u * np.take(ts, i)
    return out


def _pattern_fast(x: np.ndarray, c: np.ndarray) -> np.ndarray:
    """:func:`_pattern` by linear interpolation in tables of Λ1, Λ2 (error < 1e-6 of the peak)."""
    t1, t2 = _tables(float(np.max(x)))
    u = x * (1 / _TABLE_DX)
    i = u.astype(np.int64)
    f = u - i
    l1 = t1[i] + f * (t1[i + 1] - t1[i])
    l2 = t2[i] + f * (t2[i + 1] - t2[i])
    return (c * l1 / 2 + (1 - c) * l2 / 4) / (c / 2 + (1 - c) / 4)


def cut_angles(az_step_rad: float) -> np.ndarray:
    """The azimuth cut's samples (rad): symmetric about 0, from −90° to 90° when the step divides 90°."""
    n = int(math.floor(math.pi / 2 / az_step_rad + 1e-9))
    return az_step_rad * np.arange(-n, n + 1)


def evaluate_points(k_a: np.ndarray, c: np.ndarray, g0: np.ndarray, ux: np.ndarray, uy: np.ndarray,
                    eff: np.ndarray, mask: np.ndarray, nb: np.ndarray, row_max: np.ndarray,
                    az_step_rad: float, drop_db: float, obliquity: bool = True, bound: np.ndarray | None = None,
                    weights: np.ndarray | None = None, mirror_weights: np.ndarray | None = None,
                    with_overlap: bool = True) -> dict[str, np.ndarray]:
    """Metrics of P design points at once, azimuth cut.

    Parameters
    ----------
    k_a : (P,)
        π D / λ of each point.
    c : (P,)
        Edge illumination.
    g0 : (P,)
        On-axis peak gain of a perfect pixel (linear): (πD/λ)² η_patch (times η_ap when ``eff`` is
        only the ray efficiency).
    ux, uy : (P, N)
        Beam direction cosines of each pixel (padded).
    eff : (P, N)
        Efficiency of each pixel (padded with 0): its aperture efficiency from the ray trace.
    mask : (P, N) bool
        Real pixels.
    nb : (P,) int
        Index of the central pixel's azimuth neighbour (-1 for none); the central pixel is index 0.
    row_max : (P,)
        Largest |azimuth| (rad) of the beams of the central row: the field in the cut.
    az_step_rad : float
        Cut sampling (rad), :func:`cut_angles`.
    drop_db : float
        Coverage threshold (dB).
    obliquity : bool
        Huygens obliquity factor [(1 + u_z)/(1 + cos θ_n)]² on each beam.
    bound : (P,), optional
        The aperture's power bound at boresight (linear), (π D/λ)² η_patch T̄: the pixels' gains
        are scaled per angle so that Σ_n G_n(a) <= bound · cos a (as :func:`pixel_array.beams.pixel_gains_u`).
    weights, mirror_weights : (P, N), optional
        Symmetry folding: pixel n stands for ``weights`` identical beams and ``mirror_weights`` beams
        mirrored in x (u_x → −u_x; their cut is this beam's at −a). Default: 1 and 0 (every pixel given).
    with_overlap : bool
        False: leave ``overlap_level_db`` out and return the cap's per-angle ``_scale`` (P, M) instead,
        for one :func:`overlap_level_db` call over many batches.

    Returns
    -------
    dict of (P,) arrays
        ``peak_gain_dbi``, ``overlap_level_db``, ``min_gain_in_field_dbi``, ``ripple_db``,
        ``field_of_view_deg``, ``coverage_at_cut_limit`` (1.0 where the coverage reaches ±90°).
    """
    a = cut_angles(az_step_rad)
    sa, ca = np.sin(a), np.cos(a)
    P = len(k_a)
    f32 = np.float32
    w = np.where(mask, eff, 0.0)
    ws = (mask.astype(f32) if weights is None else np.where(mask, weights, 0.0).astype(f32))
    wm = None if mirror_weights is None else np.where(mask, mirror_weights, 0.0).astype(f32)
    uzn = np.sqrt(np.clip(1 - ux**2 - uy**2, 0.0, 1.0))  # projected aperture cos θ_n of each beam
    # per-beam weights; the obliquity factor [(1 + u_z)/(1 + cos θ_n)]² separates into a per-beam and a
    # per-angle part, so the per-angle part comes out of the sums
    wb = g0[:, None] * w * uzn / ((1 + uzn) ** 2 if obliquity else 1.0)
    wa = np.where(ca > 0, (1 + np.clip(ca, 0, None)) ** 2 if obliquity else 1.0, 0.0)
    # (P, N, M): the only full-size work is the pattern lookup and the sums
    x = (sa.astype(f32)[None, None, :] - ux.astype(f32)[:, :, None]) ** 2
    x += (uy.astype(f32) ** 2)[:, :, None]
    np.sqrt(x, out=x)
    x *= k_a.astype(f32)[:, None, None]
    pat = _pattern_lookup(x, c)
    pat *= pat  # power pattern
    pat *= wb.astype(f32)[:, :, None]

    def fold(arr: np.ndarray) -> np.ndarray:  # Σ_n w_n arr_n(a) + Σ_n w'_n arr_n(−a), (P, M)
        out = np.einsum("pnm,pn->pm", arr, ws)
        if wm is not None:
            out += np.einsum("pnm,pn->pm", arr, wm)[:, ::-1]
        return out.astype(float)

    lin = fold(pat) if bound is not None else None
    pat *= pat
    tot = np.sqrt(fold(pat)) * wa[None, :]  # (P, M)
    scale = np.ones_like(tot)
    if bound is not None:
        scale = np.minimum(1.0, bound[:, None] * np.clip(ca, 0.0, None)[None, :] / np.maximum(lin * wa[None, :], 1e-300))
        tot *= scale
    tdb = 10 * np.log10(np.maximum(tot, 1e-30))
    peak = tdb.max(axis=1)
    # field in the cut: |a| <= row_max
    infield = np.abs(a)[None, :] <= row_max[:, None] + 1e-9
    gmin = np.where(infield, tdb, np.inf).min(axis=1)
    # coverage: contiguous run around a = 0 above peak - drop, edges interpolated
    thr = (peak - drop_db)[:, None]
    above = tdb >= thr
    i0 = len(a) // 2
    right = np.cumprod(above[:, i0:], axis=1).sum(axis=1)
    left = np.cumprod(above[:, i0::-1], axis=1).sum(axis=1)
    ar = np.arange(P)
    at_limit = (right >= len(a) - i0) | (left >= i0 + 1)

    def edge(n_in: np.ndarray, sign: int) -> np.ndarray:
        i_in = np.clip(i0 + sign * (n_in - 1), 0, len(a) - 1)
        i_out = np.clip(i_in + sign, 0, len(a) - 1)
        g_in, g_out = tdb[ar, i_in], tdb[ar, i_out]
        t = np.where(i_in != i_out, (g_in - thr[:, 0]) / np.maximum(g_in - g_out, 1e-12), 0.0)
        return a[i_in] + sign * np.clip(t, 0, 1) * az_step_rad

    fov = np.where(above[:, i0], edge(right, +1) - edge(left, -1), 0.0)
    out = {"peak_gain_dbi": peak, "min_gain_in_field_dbi": gmin, "ripple_db": peak - gmin,
           "field_of_view_deg": np.degrees(fov), "coverage_at_cut_limit": (at_limit & above[:, i0]).astype(float)}
    if not with_overlap:
        out["_scale"] = scale
        return out
    out["overlap_level_db"] = overlap_level_db(k_a, c, g0, ux[:, 0], uy[:, 0], w[:, 0], ux[ar, np.where(nb >= 0, nb, 0)],
                                               uy[ar, np.where(nb >= 0, nb, 0)], w[ar, np.where(nb >= 0, nb, 0)],
                                               nb >= 0, scale, az_step_rad, obliquity)
    return out


def overlap_level_db(k_a, c, g0, ux0, uy0, eff0, uxn, uyn, effn, has, scale, az_step_rad: float,
                     obliquity: bool = True) -> np.ndarray:
    """Crossover level of the central beam and its azimuth neighbour (dB below the higher beam peak), (P,).

    Bisection in sin(az) for the angle where the two beams are equal; ``scale`` (P, M) is the power
    bound's common factor on the :func:`cut_angles` samples (1 = no cap)."""
    a0 = cut_angles(az_step_rad)[0]
    ar = np.arange(len(k_a))

    def beam(s: np.ndarray, uxx, uyy, ee) -> np.ndarray:
        xx = k_a * np.sqrt((s - uxx) ** 2 + uyy**2)
        uzz = np.sqrt(np.clip(1 - uxx**2 - uyy**2, 0.0, 1.0))
        o = ((1 + np.sqrt(np.clip(1 - s**2, 0, 1))) / (1 + uzz)) ** 2 if obliquity else 1.0
        return g0 * ee * _pattern_fast(xx, c) ** 2 * uzz * o

    def cap(s: np.ndarray) -> np.ndarray:  # the power bound's common scale at sin(az) = s
        k = np.clip(np.rint((np.arcsin(np.clip(s, -1, 1)) - a0) / az_step_rad).astype(int), 0, scale.shape[1] - 1)
        return scale[ar, k]

    lo, hi = ux0.copy(), uxn.copy()  # in sin(az) along the cut
    for _ in range(30):
        mid = (lo + hi) / 2
        d = beam(mid, ux0, uy0, eff0) - beam(mid, uxn, uyn, effn)
        # the central beam dominates on its own side
        lo = np.where(d > 0, mid, lo)
        hi = np.where(d > 0, hi, mid)
    s_x = (lo + hi) / 2
    peak0 = np.maximum(g0 * eff0 * np.sqrt(np.clip(1 - ux0**2 - uy0**2, 0, 1)) * cap(ux0),
                       g0 * effn * np.sqrt(np.clip(1 - uxn**2 - uyn**2, 0, 1)) * cap(uxn))
    return np.where(has, 10 * np.log10(np.maximum(beam(s_x, ux0, uy0, eff0) * cap(s_x), 1e-30)
                                       / np.maximum(peak0, 1e-30)), np.nan)


def _pixel_sets(spec: SweepSpec) -> list[tuple]:
    """(pitch, count, extent, r (N,), phi (N,), ij (N, 2)) for every (pitch, count-or-extent) pair, centre first."""
    out = []
    for p in spec.pitches_m:
        if spec.pixel_counts is not None:
            for n in spec.pixel_counts:
                m = int(math.isqrt(int(n))) + 2
                ij, _ = lattice_rings(m)
                ij = ij[: int(n)]
                xy = ij * p
                r = np.hypot(xy[:, 0], xy[:, 1])
                out.append((p, int(n), float(r.max()), r, np.arctan2(xy[:, 1], xy[:, 0]), ij))
        else:
            for h in spec.extents_m:
                m = int(h / p) + 1
                ij, r2 = lattice_rings(m)
                ij = ij[r2 * p * p <= h * h * (1 + 1e-9)]
                xy = ij * p
                r = np.hypot(xy[:, 0], xy[:, 1])
                out.append((p, len(ij), float(h), r, np.arctan2(xy[:, 1], xy[:, 0]), ij))
    return out


def _representatives(ij: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int | None]:
    """Fold a pixel set for the azimuth cut (el = 0): pixels (i, j) and (i, −j) have the same cut, and
    (−i, j) has the mirrored cut (a → −a). Returns the representative pixel indices (centre first),
    their own and mirrored multiplicities, and the representative index of the (1, 0) neighbour."""
    cnt: dict[tuple[int, int], list[int]] = {}
    for n, (i, j) in enumerate(np.asarray(ij, int)):
        cnt.setdefault((int(i), abs(int(j))), []).append(n)
    rep, ws, wm, used = [], [], [], set()
    for key in sorted(cnt, key=lambda k: (k[0] ** 2 + k[1] ** 2, -k[0], k[1])):
        if key in used:
            continue
        i, aj = key
        partner = (-i, aj)
        m = len(cnt[key])
        if i > 0 and partner in cnt and len(cnt[partner]) == m:
            rep.append(cnt[key][0]), ws.append(m), wm.append(m)
            used.add(partner)
        else:
            rep.append(cnt[key][0]), ws.append(m), wm.append(0)
        used.add(key)
    nb = next((k for k, n in enumerate(rep) if tuple(np.asarray(ij)[n]) == (1, 0)), None)
    return np.array(rep, int), np.array(ws, float), np.array(wm, float), nb


def run_sweep(spec: SweepSpec, progress: ProgressFn = _no_progress, chunk: int = 256) -> SweepResult:
    """Evaluate every design point of ``spec``.

    Parameters
    ----------
    spec : SweepSpec
    progress : callable
        ``progress(done, total, what)``.
    chunk : int
        Unused (kept for callers): a batch is one pixel set across every lens.

    Returns
    -------
    SweepResult

    Raises
    ------
    ArrayError
        If the spec has no points or neither pixel counts nor extents.
    """
    if (spec.pixel_counts is None) == (spec.extents_m is None):
        raise ArrayError("sweep: give exactly one of pixel_counts or extents_m")
    if spec.n_points == 0:
        raise ArrayError("sweep: an axis is empty; allowed: at least one value per axis")
    for name in ("pitches_m", "focal_lengths_m", "apertures_m"):
        vals = getattr(spec, name)
        if any(not (v > 0 and math.isfinite(v)) for v in vals):
            raise ArrayError(f"sweep: {name} = {list(vals)}; allowed: values > 0")
    sets = _pixel_sets(spec)
    r_max = max(s[3].max() for s in sets) + 1e-6
    t0 = time.perf_counter()
    lenses = [(f, d) for f in spec.focal_lengths_m for d in spec.apertures_m]
    maps: dict[tuple[float, float], RadialMap | None] = {}
    for k, (f, d) in enumerate(lenses):
        progress(k, len(lenses), "sweep: lens ray traces")
        try:
            maps[(f, d)] = radial_map(spec.eps_r, f, d, spec.board_distance_ratio * f, spec.wavelength_m, r_max,
                                      rim_m=spec.rim_m, lens_kwargs=spec.lens_kwargs, feed_q=spec.feed_q,
                                      beam_pull_per_rad2=spec.beam_pull_per_rad2)
        except ValueError:
            maps[(f, d)] = None  # this lens cannot be built (LensError): its points are marked invalid
    progress(len(lenses), len(lenses), "sweep: lens ray traces")
    t_tables = time.perf_counter() - t0

    rows = [(f, d, s_) for s_ in sets for (f, d) in lenses]  # grouped by pixel set: batches need no padding
    P = len(rows)
    cols = {k: np.zeros(P) for k in COLUMNS}
    cols["valid"] = np.zeros(P, bool)
    t1 = time.perf_counter()
    t1c = time.process_time()
    lam = spec.wavelength_m
    # every lens's table at the union of the sets' pixel radii (one interpolation per lens and quantity)
    all_r = np.unique(np.concatenate([s_[3] for s_ in sets]))
    nl = len(lenses)
    TH, EF, FR = np.zeros((nl, len(all_r))), np.zeros((nl, len(all_r))), np.ones((nl, len(all_r)))
    CE, RMAX = np.ones(nl), np.full(nl, -np.inf)
    for li, key in enumerate(lenses):
        rm = maps[key]
        if rm is None:
            continue
        TH[li] = np.interp(all_r, rm.radius_m, rm.off_axis_rad)
        EF[li] = np.interp(all_r, rm.radius_m, rm.efficiency)
        FR[li] = np.interp(all_r, rm.radius_m, rm.fresnel)
        CE[li] = edge_illumination_for_taper(float(rm.taper[0]))
        RMAX[li] = rm.max_radius_m
    f_arr = np.array([f for f, _ in lenses])
    d_arr = np.array([d for _, d in lenses])
    ov: list[tuple] = []  # the overlap inputs of every batch: one bisection over all points at the end
    groups: dict[bytes, list[int]] = {}  # pixel sets with the same lattice layout share one batch
    for k, s_ in enumerate(sets):
        groups.setdefault(np.ascontiguousarray(s_[5]).tobytes() + bytes(str(s_[5].shape), "ascii"), []).append(k)
    done = 0
    for ks in groups.values():
        ij = sets[ks[0]][5]
        rep, ws, wm, nb_i = _representatives(ij)
        R = len(rep)
        row = ij[:, 1] == 0
        phi = sets[ks[0]][4]
        idx = np.concatenate([np.arange(k * nl, (k + 1) * nl) for k in ks])  # the batch's rows
        ir = np.stack([np.searchsorted(all_r, sets[k][3]) for k in ks])  # (S, N)
        r_max = np.array([sets[k][3].max() for k in ks])
        for k in ks:
            p_, n, h = sets[k][0], sets[k][1], sets[k][2]
            sl = slice(k * nl, (k + 1) * nl)
            cols["pitch_mm"][sl], cols["pixel_count"][sl], cols["extent_mm"][sl] = p_ * 1e3, n, h * 1e3
            cols["switch_count"][sl] = n
        cols["focal_length_mm"][idx] = np.tile(f_arr, len(ks)) * 1e3
        cols["aperture_mm"][idx] = np.tile(d_arr, len(ks)) * 1e3
        cols["board_distance_mm"][idx] = spec.board_distance_ratio * np.tile(f_arr, len(ks)) * 1e3
        # (S, L, ...) -> (S·L, ...): the set's radii in every lens's table
        th = np.concatenate([TH[:, ir[q, rep]] for q in range(len(ks))])
        eff = np.concatenate([EF[:, ir[q, rep]] for q in range(len(ks))])
        tbar = np.concatenate([FR[:, ir[q]].mean(axis=1) for q in range(len(ks))])
        row_max = np.concatenate([TH[:, ir[q, row]].max(axis=1) for q in range(len(ks))])
        valid = np.concatenate([RMAX + 1e-9 >= r_max[q] for q in range(len(ks))])
        c = np.tile(CE, len(ks))
        B = len(idx)
        st = np.sin(th)
        ux = -st * np.cos(phi[rep])[None, :]  # image inversion: a pixel at +x looks towards -x
        uy = -st * np.sin(phi[rep])[None, :]
        k_a = np.pi * np.tile(d_arr, len(ks)) / lam
        g0 = k_a**2 * spec.patch_efficiency
        mask = np.broadcast_to(valid[:, None], (B, R))
        res = evaluate_points(k_a, c, g0, ux, uy, eff, mask, np.full(B, nb_i if nb_i is not None else -1),
                              row_max, spec.az_step_rad, spec.drop_db, spec.obliquity,
                              bound=g0 * tbar if spec.power_bound else None,
                              weights=np.broadcast_to(ws[None, :], (B, R)), mirror_weights=np.broadcast_to(wm[None, :], (B, R)),
                              with_overlap=False)
        j = nb_i if nb_i is not None else 0
        ov.append((idx, k_a, c, g0, ux[:, 0], uy[:, 0], eff[:, 0], ux[:, j], uy[:, j], eff[:, j],
                   valid & (nb_i is not None), res.pop("_scale")))
        for key, v in res.items():
            cols[key][idx] = np.where(valid, v, 0.0 if key == "coverage_at_cut_limit" else np.nan)
        cols["field_span_deg"][idx] = np.where(valid, 2 * np.degrees(row_max), np.nan)
        cols["valid"][idx] = valid
        done += B
        progress(done, P, "sweep: design points")
    if ov:
        parts = [np.concatenate([o[q] for o in ov]) for q in range(12)]
        olv = overlap_level_db(*parts[1:], spec.az_step_rad, spec.obliquity)
        cols["overlap_level_db"][parts[0]] = np.where(cols["valid"][parts[0]], olv, np.nan)
    cols["coverage_drop_db"][:] = spec.drop_db
    t_eval = time.perf_counter() - t1
    return SweepResult(columns=cols, spec=spec, timings_s={"lens_tables": t_tables, "evaluate": t_eval,
                                                           "evaluate_cpu": time.process_time() - t1c})


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------
def write_csv(result: SweepResult, path: str | Path) -> Path:
    """Write the sweep as CSV (one row per design point, engineer units in the column names)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with p.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for i in range(result.n_points):
            row = []
            for k in COLUMNS:
                v = result.columns[k][i]
                if k in ("pixel_count", "switch_count"):
                    row.append(int(v))
                elif k in ("valid", "coverage_at_cut_limit"):
                    row.append(bool(v))
                else:
                    row.append("" if not np.isfinite(v) else f"{v:.6g}")
            w.writerow(row)
    return p


def plot_sweep(result: SweepResult, out_dir: str | Path, focal_length_m: float | None = None,
               aperture_m: float | None = None, prefix: str = "sweep", pitch_m: float | None = None,
               pixel_count: int | None = None) -> list[Path]:
    """Plots of the sweep: FOV, overlap, minimum gain and switch count vs pixel count, per pitch.

    The line plots use one lens (the swept values nearest ``focal_length_m``, ``aperture_m``;
    default the first of each axis);
    a second figure maps the field of view over focal length and aperture when those axes have more
    than one value, for the swept pitch and pixel count nearest ``pitch_m`` and ``pixel_count``
    (default: the first pitch, the largest count).

    Returns
    -------
    list of Path
        PNG files written.
    """
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI selects Agg)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    c = result.columns
    fs_all, ds_all = np.asarray(result.spec.focal_lengths_m), np.asarray(result.spec.apertures_m)
    f_mm = fs_all[np.argmin(np.abs(fs_all - (focal_length_m or fs_all[0])))] * 1e3  # nearest swept lens
    d_mm = ds_all[np.argmin(np.abs(ds_all - (aperture_m or ds_all[0])))] * 1e3
    sel_lens = np.isclose(c["focal_length_mm"], f_mm) & np.isclose(c["aperture_mm"], d_mm)
    fig, axs = plt.subplots(2, 2, figsize=(10, 7.5))
    panels = (("field_of_view_deg", f"coverage within {result.spec.drop_db:g} dB of peak (deg)"),
              ("overlap_level_db", "overlap (crossover) level (dB)"),
              ("min_gain_in_field_dbi", "minimum gain in the field (dBi)"),
              ("extent_mm", "array radius h (mm)"))
    for ax, (key, label) in zip(axs.flat, panels):
        for p in result.spec.pitches_m:
            s = sel_lens & np.isclose(c["pitch_mm"], p * 1e3)
            order = np.argsort(c["pixel_count"][s])
            ax.plot(c["pixel_count"][s][order], c[key][s][order], "o-", ms=3, label=f"pitch {p * 1e3:g} mm")
        ax.set_xlabel("pixel (switch) count")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"tag sweep, lens F = {f_mm:g} mm, D = {d_mm:g} mm (azimuth plane)")
    fig.tight_layout()
    paths = [out / f"{prefix}-vs-pixel-count.png"]
    fig.savefig(paths[0], dpi=120)
    plt.close(fig)
    fs, ds = result.spec.focal_lengths_m, result.spec.apertures_m
    if len(fs) > 1 and len(ds) > 1:
        ps = np.asarray(result.spec.pitches_m)
        p0 = ps[np.argmin(np.abs(ps - (pitch_m or ps[0])))] * 1e3
        counts = np.unique(c["pixel_count"][np.isclose(c["pitch_mm"], p0)])
        n0 = counts[np.argmin(np.abs(counts - pixel_count))] if pixel_count else counts.max()
        s = np.isclose(c["pitch_mm"], p0) & (c["pixel_count"] == n0)
        grid = np.full((len(fs), len(ds)), np.nan)
        for i, f in enumerate(fs):
            for j, d in enumerate(ds):
                k = s & np.isclose(c["focal_length_mm"], f * 1e3) & np.isclose(c["aperture_mm"], d * 1e3)
                if np.any(k):
                    grid[i, j] = c["field_of_view_deg"][k][0]

        def edges(v: np.ndarray) -> np.ndarray:
            v = np.asarray(v, float) * 1e3
            mid = (v[1:] + v[:-1]) / 2
            return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])

        fig, ax = plt.subplots(figsize=(6.5, 4.8))
        im = ax.pcolormesh(edges(ds), edges(fs), np.ma.masked_invalid(grid), cmap="viridis", shading="flat")
        ax.set_xlabel("aperture D (mm)")
        ax.set_ylabel("focal length F (mm)")
        ax.set_title(f"coverage within {result.spec.drop_db:g} dB, pitch {p0:g} mm, {int(n0)} pixels\n"
                     "(blank: the lens cannot be built or the array misses it)", fontsize=10)
        fig.colorbar(im, ax=ax, label="coverage (deg)")
        fig.tight_layout()
        paths.append(out / f"{prefix}-fov-map.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return paths
