"""Per-pixel beams through the lens, the tag's total gain pattern, and its coverage figures.

Paper section 4.2: each pixel, seen through the lens, makes one narrow beam; the tag's total gain is the
squared sum of the pixel beams, and neighbouring beams overlap so that some pixel answers from every
direction in the field of view.

The beam of pixel n (linear power gain, one way) is

    G_n(u) = η_patch · η_ap · η_n · (π D / λ)² · cos θ_n · |F(k a |u_t − u_n,t|)|² · O(u)

with D = 2a the lens aperture, η_patch the patch radiation efficiency, η_ap the aperture efficiency
(illumination taper × spillover), η_n the defocus/aberration efficiency of pixel n from the lens ray
trace, cos θ_n = u_n,z the projected aperture of the lens seen along the beam (the beam's peak stays
on the ray-traced direction), u_t = (u_x, u_y) the transverse direction cosines and u_n the
pixel's beam direction, O(u) = [(1 + u_z) / (1 + cos θ_n)]² the Huygens obliquity factor of the
exit aperture normalised to 1 on the beam (Balanis section 12.5; off for ``obliquity=False``). F is the
normalised far-field pattern of a circular aperture with a
parabolic-on-pedestal illumination (edge amplitude C; C = 1 is the uniform aperture, F = 2 J1(x)/x,
the Airy pattern). The tag's total is the squared sum

    G_tag(u)² = Σ_n G_n(u)²,    so that    σ(u) = λ² G_tag(u)² / (4π)

is the tag's backscatter cross section (each pixel's RCS is λ² G_n² / 4π). ``tag_gain`` returns
G_tag (linear, one-way equivalent gain).

The bare array (the same patches without the lens) is summed coherently with the two-way phase of
each patch position: G_bare(u) = |Σ_n G_e(u) exp(2j k r_n · u)| with G_e the single patch's gain, held
to its unit cell's 4π pitch² cos θ / λ² (an embedded element collects at most its cell), so that
σ = λ² G_bare² / 4π again; its nulls are the ones the paper measured without the lens (fig. 15).

Angle convention (TAG frame)
----------------------------
x and y lie in the board plane (x along the board width, y along its height), +z points out of the
lens front (the tag's boresight). Azimuth ``az`` turns from +z towards +x, elevation ``el`` from the
xz-plane towards +y:

    u = (cos el · sin az,  sin el,  cos el · cos az).

Directions with u_z <= 0 (behind the tag) have zero gain.

References
----------
.. [DragonFly] Harisha, Hester, Eid, DragonFly, section 4.2 (squared sum of the pixel beams,
   overlap level vs element spacing) and section 6.1 (fig. 15, with and without the lens).
.. [Balanis] C. A. Balanis, *Antenna Theory*, 4th ed., section 12.7 (circular apertures: uniform
   HPBW 1.029 λ/D, first null 1.22 λ/D) and section 15.4 (aperture, taper and spillover efficiency).
.. [Stutzman] W. L. Stutzman, G. A. Thiele, *Antenna Theory and Design*, 3rd ed., section 7.6
   (parabolic-on-pedestal circular aperture: pattern and taper efficiency).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .aperture import (_lambda1, _lambda2, aperture_pattern, taper_efficiency, feed_edge_angle, feed_edge_illumination, edge_illumination_for_taper, spillover_efficiency, airy_half_power_x)  # noqa: F401  (re-exported)
from .errors import ArrayError
from .fullwave_corrections import FULLWAVE_BEAM_PULL_PER_RAD2, pull_to_axis  # noqa: F401  (re-exported)


# --------------------------------------------------------------------------------------------
# Angles
# --------------------------------------------------------------------------------------------
def direction_from_azel(az_rad, el_rad) -> np.ndarray:
    """Unit direction in the tag frame from azimuth and elevation (see the module's convention).

    Parameters
    ----------
    az_rad, el_rad : array_like
        Azimuth and elevation (rad), broadcastable.

    Returns
    -------
    ndarray, shape (..., 3)
        (u_x, u_y, u_z).
    """
    az, el = np.broadcast_arrays(np.asarray(az_rad, float), np.asarray(el_rad, float))
    ce = np.cos(el)
    return np.stack([ce * np.sin(az), np.sin(el), ce * np.cos(az)], axis=-1)


def azel_from_direction(u) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth and elevation (rad) of tag-frame unit vectors ``u`` (..., 3)."""
    u = np.asarray(u, float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return np.arctan2(u[..., 0], u[..., 2]), np.arcsin(np.clip(u[..., 1], -1.0, 1.0))


# --------------------------------------------------------------------------------------------
# The tag's beam model
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TagBeamModel:
    """Everything the tag's gain pattern needs, in SI units, TAG frame (see the module docstring).

    Build it with :meth:`from_parameters` (plain numbers) or :func:`tag_beam_model` (from the lens
    package's geometry and beam map).

    Attributes
    ----------
    wavelength_m : float
        Free-space wavelength (m).
    aperture_m : float
        Lens aperture diameter D (m).
    directions : ndarray (N, 3)
        Unit beam direction of each pixel (tag frame).
    pixel_efficiency : ndarray (N,)
        Defocus/aberration efficiency of each pixel from the lens ray trace (0..1).
    pixel_xy_m : ndarray (N, 2)
        Pixel centres in the board plane (m), lens axis at the origin.
    pixel_ids : tuple of str
        Pixel names.
    edge_illumination : float
        Aperture edge amplitude C (1 = uniform).
    taper_efficiency : float
        Illumination taper efficiency (0..1).
    spillover_efficiency : float
        Fraction of the patch's power that hits the lens (0..1).
    patch_efficiency : float
        Patch radiation efficiency (0..1).
    element_directivity : float
        Directivity of one patch alone (linear), used by the bare array.
    element_q : float
        Exponent of the patch's cos^q power pattern (bare array).
    projected_aperture : bool
        Multiply each beam by cos θ_n (projected aperture off axis).
    obliquity : bool
        Apply the Huygens obliquity factor [(1 + u_z)/(1 + cos θ_n)]² (1 on each beam's axis).
    pixel_spillover, pixel_taper, pixel_fresnel : ndarray (N,) or None
        Each pixel's own spill-over, taper and one-way Fresnel transmittance from the lens ray
        trace (``lens.raytrace.pixel_beam_map(..., feed_q=q)``); then ``pixel_efficiency`` is the
        amplitude-weighted Strehl ratio and the scalar taper/spill-over describe the centre pixel.
        None: every pixel uses the scalar (on-axis, thin-lens) figures.
    power_bound : bool
        Power conservation (see :func:`pixel_gains_u`): towards any direction the pixels together
        cannot receive more than the aperture intercepts, Σ_n G_n(u) <= (π D/λ)² η_patch T̄ u_z.
    """

    wavelength_m: float
    aperture_m: float
    directions: np.ndarray
    pixel_efficiency: np.ndarray
    pixel_xy_m: np.ndarray
    pixel_ids: tuple[str, ...]
    edge_illumination: float = 1.0
    taper_efficiency: float = 1.0
    spillover_efficiency: float = 1.0
    patch_efficiency: float = 1.0
    element_directivity: float = 4.0
    element_q: float = 1.0
    projected_aperture: bool = True
    obliquity: bool = True
    pixel_spillover: np.ndarray | None = None
    pixel_taper: np.ndarray | None = None
    pixel_fresnel: np.ndarray | None = None
    power_bound: bool = True
    info: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def n_pixels(self) -> int:
        """Number of pixels N."""
        return int(self.directions.shape[0])

    @property
    def aperture_efficiency(self) -> float:
        """Aperture efficiency η_ap = taper × spillover (0..1) of the centre pixel (scalar)."""
        return self.taper_efficiency * self.spillover_efficiency

    @property
    def pixel_aperture_efficiency(self) -> np.ndarray:
        """Each pixel's spill-over × taper × Fresnel (N,), or the scalar η_ap for every pixel."""
        if self.pixel_spillover is None:
            return np.full(self.n_pixels, self.aperture_efficiency)
        return self.pixel_spillover * self.pixel_taper * self.pixel_fresnel

    @property
    def pixel_edge_illumination(self) -> np.ndarray:
        """Edge amplitude C of each pixel's aperture illumination (N,): the C whose taper efficiency equals
        the pixel's (:func:`edge_illumination_for_taper`), or the scalar C for every pixel."""
        if self.pixel_taper is None:
            return np.full(self.n_pixels, self.edge_illumination)
        return np.array([edge_illumination_for_taper(t) for t in self.pixel_taper])

    @property
    def power_bound_gain(self) -> float:
        """The aperture's receive bound at boresight (linear): (π D/λ)² η_patch T̄ (T̄ the mean Fresnel)."""
        t = float(np.mean(self.pixel_fresnel)) if self.pixel_fresnel is not None else 1.0
        return self.ideal_gain * self.patch_efficiency * t

    @property
    def ideal_gain(self) -> float:
        """Gain of the uniformly illuminated lossless aperture (π D/λ)² (linear)."""
        return (math.pi * self.aperture_m / self.wavelength_m) ** 2

    @property
    def peak_pixel_gains(self) -> np.ndarray:
        """Peak gain of each pixel's beam (linear), at its own direction."""
        uz = self.directions[:, 2] if self.projected_aperture else 1.0
        return self.ideal_gain * self.pixel_aperture_efficiency * self.patch_efficiency * self.pixel_efficiency * uz

    @property
    def element_gain_peak(self) -> float:
        """Broadside gain of one patch alone (linear): directivity × radiation efficiency."""
        return self.element_directivity * self.patch_efficiency

    @classmethod
    def from_parameters(cls, wavelength_m: float, aperture_m: float, pixel_xy_m, directions,
                        pixel_efficiency=None, *, board_distance_m: float | None = None,
                        taper: str = "feed", feed_q: float = 1.0, patch_efficiency: float = 1.0,
                        element_directivity: float | None = None, pixel_ids=None,
                        projected_aperture: bool = True, obliquity: bool = True,
                        info: dict | None = None, sag_m: float = 0.0, pixel_spillover=None,
                        pixel_taper=None, pixel_fresnel=None, power_bound: bool = True) -> "TagBeamModel":
        """Build a model from plain numbers.

        Parameters
        ----------
        wavelength_m : float
            Free-space wavelength (m).
        aperture_m : float
            Lens diameter D (m).
        pixel_xy_m : array_like (N, 2)
            Pixel centres (m).
        directions : array_like (N, 3)
            Beam direction of each pixel (tag frame, normalised here).
        pixel_efficiency : array_like (N,), optional
            Lens ray-trace efficiency per pixel (default 1).
        board_distance_m : float, optional
            Patch plane distance behind the lens (m); needed for ``taper="feed"``.
        taper : {"feed", "uniform"}
            "feed": the patch's cos^q pattern sets the edge illumination and the spillover;
            "uniform": a uniformly illuminated aperture with no spillover.
        feed_q : float
            Exponent of the patch's power pattern cos^q θ (q = D_patch/2 − 1).
        patch_efficiency : float
            Patch radiation efficiency (0..1).
        element_directivity : float, optional
            Patch directivity (linear) for the bare array; default 2(q + 1).
        pixel_ids : sequence of str, optional
            Pixel names (default "P0", "P1", ...).
        projected_aperture : bool
            Multiply each beam by its projected aperture cos θ_n.
        obliquity : bool
            Apply the Huygens obliquity factor, normalised to 1 on each beam's axis.
        info : dict, optional
            Free-form provenance carried along.
        sag_m : float
            Sag of the lens's back surface (m): the rim is ``board_distance_m + sag_m`` from the board.
        pixel_spillover, pixel_taper, pixel_fresnel : array_like (N,), optional
            Per-pixel figures from the ray trace (all three or none); see the class docstring.
        power_bound : bool
            Apply the aperture's power bound (:func:`pixel_gains_u`).

        Returns
        -------
        TagBeamModel
        """
        xy = np.asarray(pixel_xy_m, float).reshape(-1, 2)
        u = np.asarray(directions, float).reshape(-1, 3)
        if len(xy) != len(u):
            raise ArrayError(f"beams: {len(xy)} pixel positions but {len(u)} directions; allowed: one each")
        if len(u) == 0:
            raise ArrayError("beams: no pixels; allowed: at least one")
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        eff = np.ones(len(u)) if pixel_efficiency is None else np.asarray(pixel_efficiency, float).reshape(-1)
        if eff.shape != (len(u),) or np.any(eff < 0) or np.any(eff > 1 + 1e-9):
            raise ArrayError(f"beams: pixel_efficiency must hold {len(u)} values in 0..1; got {eff}")
        if not (wavelength_m > 0 and aperture_m > 0):
            raise ArrayError(f"beams: wavelength_m = {wavelength_m}, aperture_m = {aperture_m}; allowed: > 0")
        if not 0 < patch_efficiency <= 1:
            raise ArrayError(f"beams: patch_efficiency = {patch_efficiency}; allowed: 0 < η <= 1")
        if taper == "uniform":
            c, et, es = 1.0, 1.0, 1.0
        elif taper == "feed":
            if board_distance_m is None or board_distance_m <= 0:
                raise ArrayError(f"beams: board_distance_m = {board_distance_m}; allowed: > 0 (m) for taper='feed'")
            th = feed_edge_angle(aperture_m, board_distance_m, sag_m)
            c = feed_edge_illumination(feed_q, th)
            et, es = taper_efficiency(c), spillover_efficiency(feed_q, th)
        else:
            raise ArrayError(f"beams: taper = {taper!r}; allowed: 'feed' or 'uniform'")
        ids = tuple(pixel_ids) if pixel_ids is not None else tuple(f"P{i}" for i in range(len(u)))
        per = {}
        if pixel_spillover is not None:
            for name, v in (("pixel_spillover", pixel_spillover), ("pixel_taper", pixel_taper),
                            ("pixel_fresnel", pixel_fresnel)):
                a = np.asarray(v, float).reshape(-1) if v is not None else None
                if a is None or a.shape != (len(u),) or np.any(a < 0) or np.any(a > 1 + 1e-9):
                    raise ArrayError(f"beams: {name} must hold {len(u)} values in 0..1; got {v}")
                per[name] = np.clip(a, 0.0, 1.0)
            i0 = int(np.argmin(np.hypot(xy[:, 0], xy[:, 1])))
            et, es = float(per["pixel_taper"][i0]), float(per["pixel_spillover"][i0])
            c = edge_illumination_for_taper(et)
        return cls(wavelength_m=float(wavelength_m), aperture_m=float(aperture_m), directions=u,
                   pixel_efficiency=np.clip(eff, 0.0, 1.0), pixel_xy_m=xy, pixel_ids=ids, edge_illumination=c,
                   taper_efficiency=et, spillover_efficiency=es, patch_efficiency=float(patch_efficiency),
                   element_directivity=float(element_directivity if element_directivity is not None else 2 * (feed_q + 1)),
                   element_q=float(feed_q), projected_aperture=projected_aperture, obliquity=bool(obliquity),
                   power_bound=bool(power_bound), **per,
                   info=dict(info or {}, taper=taper, board_distance_m=board_distance_m, sag_m=sag_m))

    def with_aperture(self, aperture_m: float) -> "TagBeamModel":
        """The same pixels and beam directions behind an aperture of another diameter (a what-if).

        Taper and spillover are recomputed for the new aperture (same patch, same board distance);
        the beam directions and focusing efficiencies are kept as they are.
        """
        return TagBeamModel.from_parameters(
            self.wavelength_m, aperture_m, self.pixel_xy_m, self.directions, self.pixel_efficiency,
            board_distance_m=self.info.get("board_distance_m"), taper=self.info.get("taper", "feed"),
            feed_q=self.element_q, patch_efficiency=self.patch_efficiency, element_directivity=self.element_directivity,
            pixel_ids=self.pixel_ids, projected_aperture=self.projected_aperture, obliquity=self.obliquity,
            sag_m=self.info.get("sag_m", 0.0), power_bound=self.power_bound,
            info={**self.info, "what_if_aperture_m": aperture_m})

    def subset(self, keep) -> "TagBeamModel":
        """The model with only the pixels selected by ``keep`` (index array or boolean mask)."""
        k = np.asarray(keep)
        ids = tuple(np.asarray(self.pixel_ids, dtype=object)[k])
        from dataclasses import replace

        per = {n: getattr(self, n)[k] for n in ("pixel_spillover", "pixel_taper", "pixel_fresnel")
               if getattr(self, n) is not None}
        return replace(self, directions=self.directions[k], pixel_efficiency=self.pixel_efficiency[k],
                       pixel_xy_m=self.pixel_xy_m[k], pixel_ids=ids, **per)


def tag_beam_model(geom, beam_map, pixel_xy_m, wavelength_m: float, board_distance_m: float, *,
                   taper: str = "feed", feed_q: float = 1.0, patch_efficiency: float = 1.0,
                   element_directivity: float | None = None, pixel_ids=None,
                   power_bound: bool = True, beam_pull_per_rad2: float = 0.0) -> TagBeamModel:
    """Build a :class:`TagBeamModel` from the lens package's geometry and per-pixel beam map.

    Parameters
    ----------
    geom : lens.equations.LensGeometry
        Lens geometry (its ``aperture_m`` is the aperture diameter D, m).
    beam_map : lens.raytrace.BeamMap
        Per-pixel ``direction`` (N, 3) in the tag frame and ``efficiency`` (N,) from the ray trace;
        a map traced with ``feed_q`` also gives each pixel's spill-over, taper and Fresnel loss
        (then used instead of the on-axis thin-lens figures).
    pixel_xy_m : array_like (N, 2)
        The pixel centres the beam map was traced for (m).
    wavelength_m : float
        Free-space wavelength (m).
    board_distance_m : float
        Patch plane distance behind the lens (m).
    taper, feed_q, patch_efficiency, element_directivity, pixel_ids
        As in :meth:`TagBeamModel.from_parameters`.
    beam_pull_per_rad2 : float
        Measured correction of the ray-traced beam directions, :func:`pull_to_axis` (rad⁻²); the
        design's ``[lens] beam_pull_per_rad2`` (default :data:`FULLWAVE_BEAM_PULL_PER_RAD2`).

    Returns
    -------
    TagBeamModel
    """
    per = {}
    eff = np.asarray(beam_map.efficiency)
    if getattr(beam_map, "aperture_efficiency", None) is not None and taper == "feed":
        per = dict(pixel_spillover=beam_map.spillover, pixel_taper=beam_map.taper, pixel_fresnel=beam_map.feed_fresnel)
        eff = np.clip(np.asarray(beam_map.phase_efficiency), 0.0, 1.0)
    return TagBeamModel.from_parameters(
        wavelength_m, float(geom.aperture_m), pixel_xy_m, pull_to_axis(beam_map.direction, beam_pull_per_rad2),
        eff, board_distance_m=board_distance_m, taper=taper, feed_q=feed_q,
        patch_efficiency=patch_efficiency, element_directivity=element_directivity, pixel_ids=pixel_ids,
        sag_m=float(geom.sag_m), power_bound=power_bound, **per,
        info={"lens": type(geom).__name__, "beam_pull_per_rad2": float(beam_pull_per_rad2)})


# --------------------------------------------------------------------------------------------
# Gains
# --------------------------------------------------------------------------------------------
def pixel_gains_u(model: TagBeamModel, u: np.ndarray) -> np.ndarray:
    """Every pixel's beam gain (linear) towards unit directions ``u`` (..., 3) -> (..., N).

    With ``model.power_bound`` the isolated-pixel gains are scaled, direction by direction, so that
    together they never receive more than the aperture intercepts:

        G_n(u) <- G_n(u) · min(1, B(u) / Σ_m G_m(u)),    B(u) = (π D/λ)² η_patch T̄ u_z.

    Derivation: a plane wave of power density S from u delivers S λ² G_n(u) / 4π to the matched
    port n (reciprocity); the ports of a lossless array share what the aperture intercepts,
    S A u_z T̄ η_patch at most (A = π D²/4 the clear aperture, T̄ the Fresnel transmittance), so
    Σ_n G_n(u) <= 4π A u_z T̄ η_patch / λ² = B(u). Isolated-pixel beams ignore mutual coupling and
    break this bound when they overlap strongly (pitch well below the focal spot λ F/D); scaling every
    pixel by the same factor keeps each beam's shape and lowers the overlap region to the bound,
    which is what embedded-element patterns of a dense focal-plane array do (Σ of embedded gains =
    the aperture's gain; the paper's HFSS keeps the maximum gain unchanged when the pitch halves).
    """
    u = np.asarray(u, float)
    k_a = math.pi * model.aperture_m / model.wavelength_m
    du = u[..., None, :2] - model.directions[:, :2]  # (..., N, 2)
    x = k_a * np.sqrt(np.sum(du**2, axis=-1))
    if model.pixel_taper is None:
        p = aperture_pattern(x, model.edge_illumination) ** 2
    else:
        c = model.pixel_edge_illumination
        p = ((c * _lambda1(x) / 2 + (1 - c) * _lambda2(x) / 4) / (c / 2 + (1 - c) / 4)) ** 2
    uz = u[..., 2:3]
    front = (uz > 0).astype(float)  # nothing radiates behind the board
    g0 = model.peak_pixel_gains
    if model.obliquity:
        front = front * ((1 + np.clip(uz, 0.0, None)) / (1 + model.directions[:, 2])) ** 2
    g = g0 * p * front
    if model.power_bound:
        bound = model.power_bound_gain * np.clip(uz, 0.0, None)
        tot = np.sum(g, axis=-1, keepdims=True)
        g = g * np.minimum(1.0, bound / np.maximum(tot, 1e-300))
    return g


def pixel_gains(model: TagBeamModel, az_rad, el_rad) -> np.ndarray:
    """Every pixel's beam gain (linear, one way) towards (az, el) in the tag frame.

    Parameters
    ----------
    model : TagBeamModel
    az_rad, el_rad : array_like
        Azimuth and elevation (rad, tag frame), broadcastable to a common shape S.

    Returns
    -------
    ndarray, shape S + (N,)
    """
    return pixel_gains_u(model, direction_from_azel(az_rad, el_rad))


def tag_gain(model: TagBeamModel, az_rad, el_rad) -> np.ndarray:
    """The whole tag's gain (linear, one way): G_tag = sqrt(Σ_n G_n²), the squared sum of pixel beams.

    The tag's RCS is σ = λ² G_tag² / (4π) (paper section 4.2).

    Parameters
    ----------
    model : TagBeamModel
    az_rad, el_rad : array_like
        Azimuth and elevation (rad) in the TAG frame (module docstring), any broadcastable shapes.

    Returns
    -------
    ndarray
        Linear gain, the broadcast shape of ``az_rad`` and ``el_rad``.
    """
    g = pixel_gains(model, az_rad, el_rad)
    return np.sqrt(np.sum(g**2, axis=-1))


def element_gain_u(model: TagBeamModel, u: np.ndarray) -> np.ndarray:
    """One patch alone (no lens): G_e(θ) = η_patch · D_e · cos^q θ for u_z > 0 (linear)."""
    uz = np.clip(np.asarray(u, float)[..., 2], 0.0, None)
    return model.element_gain_peak * uz**model.element_q


def bare_array_gain(model: TagBeamModel, az_rad, el_rad) -> np.ndarray:
    """The same pixels without the lens: monostatic equivalent gain |Σ_n G_e(u) e^{2jk r_n·u}| (linear).

    Each patch receives and re-radiates with its own gain G_e and the two-way phase of its position;
    the coherent sum is what a monostatic reader sees (σ = λ² G_bare² / 4π), with the array-factor
    nulls the paper measured without the lens (section 6.1).

    Parameters
    ----------
    model : TagBeamModel
    az_rad, el_rad : array_like
        Azimuth and elevation (rad, tag frame), broadcastable.

    Returns
    -------
    ndarray
        Linear one-way equivalent gain, broadcast shape.
    """
    u = direction_from_azel(az_rad, el_rad)
    k = 2 * math.pi / model.wavelength_m
    phase = 2 * k * (u[..., None, 0] * model.pixel_xy_m[:, 0] + u[..., None, 1] * model.pixel_xy_m[:, 1])
    af = np.abs(np.sum(np.exp(1j * phase), axis=-1))
    return embedded_element_gain_u(model, u) * af


def embedded_element_gain_u(model: TagBeamModel, u: np.ndarray) -> np.ndarray:
    """A patch's gain inside the bare array: the isolated G_e(u), at most the unit cell's 4π A_cell u_z / λ².

    An element of a large periodic array cannot collect more than the area of its own unit cell
    (A_cell = pitch², projected by cos θ = u_z); without this bound a dense array of isolated
    patterns would collect more than its aperture (N G_e > 4π N A_cell / λ²). At the default pitch
    (0.59 λ) the bound (6.4 dBi) sits just above the patch's 6.3 dBi and does not act; at half the
    pitch it does (Hansen, *Phased Array Antennas*, 2nd ed., section 7.3: element gain
    4π A cos θ / λ² of a matched element in an infinite array).

    Parameters
    ----------
    model : TagBeamModel
    u : ndarray (..., 3)
        Unit directions (tag frame).

    Returns
    -------
    ndarray (...)
        Linear gain.
    """
    g = element_gain_u(model, u)
    xy = np.asarray(model.pixel_xy_m, float)
    if len(xy) < 2:
        return g
    d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
    pitch = float(np.min(d[d > 1e-12]))
    uz = np.clip(np.asarray(u, float)[..., 2], 0.0, None)
    return np.minimum(g, 4 * math.pi * pitch**2 * uz / model.wavelength_m**2)


# --------------------------------------------------------------------------------------------
# Derived figures
# --------------------------------------------------------------------------------------------
def to_db(g) -> np.ndarray:
    """10 log10 of a linear power quantity (−inf -> −300 dB)."""
    return 10 * np.log10(np.maximum(np.asarray(g, float), 1e-30))


def contiguous_width(angles_rad: np.ndarray, gain_db: np.ndarray, threshold_db: float,
                     centre_rad: float = 0.0) -> tuple[float, float]:
    """The contiguous interval around ``centre_rad`` where ``gain_db`` >= ``threshold_db``.

    Edges are interpolated linearly between samples.

    Parameters
    ----------
    angles_rad : ndarray (M,)
        Increasing angles (rad).
    gain_db : ndarray (M,)
        Gain (dB).
    threshold_db : float
        Level (dB).
    centre_rad : float
        Where the interval must include (rad).

    Returns
    -------
    (lo, hi) : float
        Interval edges (rad); (nan, nan) if the centre itself is below the threshold.
    """
    a, g = np.asarray(angles_rad), np.asarray(gain_db)
    i0 = int(np.argmin(np.abs(a - centre_rad)))
    if g[i0] < threshold_db:
        return float("nan"), float("nan")
    hi_i = i0
    while hi_i + 1 < len(a) and g[hi_i + 1] >= threshold_db:
        hi_i += 1
    lo_i = i0
    while lo_i - 1 >= 0 and g[lo_i - 1] >= threshold_db:
        lo_i -= 1

    def edge(i_in: int, i_out: int) -> float:
        if i_out < 0 or i_out >= len(a):
            return float(a[i_in])
        t = (g[i_in] - threshold_db) / (g[i_in] - g[i_out])
        return float(a[i_in] + t * (a[i_out] - a[i_in]))

    return edge(lo_i, lo_i - 1), edge(hi_i, hi_i + 1)


def half_power_beamwidth(angles_rad: np.ndarray, gain_lin: np.ndarray) -> float:
    """Full width (rad) at half of the peak around the peak of a sampled power pattern."""
    g = to_db(gain_lin)
    k = int(np.argmax(g))
    lo, hi = contiguous_width(angles_rad, g, g[k] - 10 * math.log10(2), centre_rad=float(angles_rad[k]))
    return hi - lo


def neighbour_pairs(xy_m: np.ndarray, pitch_m: float, tol: float = 0.05) -> np.ndarray:
    """Index pairs (i, j), i < j, of pixels one pitch apart (grid neighbours), shape (P, 2)."""
    d = np.linalg.norm(xy_m[:, None, :] - xy_m[None, :, :], axis=-1)
    i, j = np.nonzero(np.triu(np.abs(d - pitch_m) < tol * pitch_m, 1))
    return np.stack([i, j], axis=1)


def _slerp(u0: np.ndarray, u1: np.ndarray, n: int) -> np.ndarray:
    om = math.acos(float(np.clip(np.dot(u0, u1), -1.0, 1.0)))
    t = np.linspace(0.0, 1.0, n)[:, None]
    if om < 1e-9:
        return np.repeat(u0[None, :], n, axis=0)
    return (np.sin((1 - t) * om) * u0 + np.sin(t * om) * u1) / math.sin(om)


def crossover(model: TagBeamModel, i: int, j: int, n: int = 401, with_dip: bool = True) -> dict[str, float]:
    """Overlap of the beams of pixels i and j along the great circle between their directions.

    Parameters
    ----------
    model : TagBeamModel
    i, j : int
        Pixel indices.
    n : int
        Samples along the arc.
    with_dip : bool
        Also compute ``dip_db`` (needs every pixel; nan otherwise).

    Returns
    -------
    dict
        ``crossover_db``: each beam's level where the two are equal, relative to the higher of
        the two peaks (dB, negative) — the paper's overlap level; ``dip_db``: the lowest total
        (squared-sum) gain along the arc relative to the total's own highest value on the arc (dB;
        the squared sum rises where beams overlap, so the dip against a single beam's peak,
        ``dip_vs_beam_peak_db``, flatters dense grids);
        ``separation_rad``: angle between the two beams (rad).
    """
    u = _slerp(model.directions[i], model.directions[j], n)
    gall = pixel_gains_u(model if (with_dip or model.power_bound) else model.subset([i, j]), u)
    gi, gj = (gall[:, i], gall[:, j]) if gall.shape[-1] == model.n_pixels else (gall[:, 0], gall[:, 1])
    peak = max(float(gi.max()), float(gj.max()))
    k = int(np.argmin(np.abs(to_db(gi) - to_db(gj))))
    dip = dip_beam = float("nan")
    if with_dip:
        tot = np.sqrt(np.sum(gall**2, axis=-1))
        dip = float(to_db(tot.min()) - to_db(tot.max()))
        dip_beam = float(to_db(tot.min()) - to_db(peak))
    return {"crossover_db": float(to_db(gi[k]) - to_db(peak)), "dip_db": dip, "dip_vs_beam_peak_db": dip_beam,
            "separation_rad": float(math.acos(float(np.clip(np.dot(model.directions[i], model.directions[j]), -1, 1))))}


@dataclass(frozen=True)
class PatternMetrics:
    """Figures of a tag gain pattern (gains in dBi, angles in rad, solid angle in sr).

    Attributes
    ----------
    peak_gain_dbi : float
        Highest tag gain over the sampled directions.
    overlap_db : float
        Crossover level of the central pixel and its neighbour along azimuth (paper's overlap level,
        negative dB relative to the beam peak).
    overlap_worst_db : float
        Lowest crossover level over all neighbouring pairs.
    dip_db : float
        Lowest total gain between the central pixel and its azimuth neighbour, relative to the
        pattern's own peak (``peak_gain_dbi``), not to a single beam's.
    field_half_angle_rad : float
        Half angle of the field the pixel beams span (largest beam off-axis angle).
    min_gain_in_field_dbi : float
        Lowest tag gain over the 2D field the beams span (:func:`field_mask`).
    ripple_db : float
        Peak minus minimum tag gain over that field.
    coverage_az_rad, coverage_el_rad : float
        Full contiguous width around boresight where the gain stays within ``drop_db`` of the peak,
        azimuth (el = 0) and elevation (az = 0) cuts.
    coverage_solid_angle_sr : float
        Solid angle where the gain is within ``drop_db`` of the peak.
    coverage_cone_rad : float
        Full apex angle of the cone of that solid angle.
    drop_db : float
        The drop the coverage figures use.
    """

    peak_gain_dbi: float
    overlap_db: float
    overlap_worst_db: float
    dip_db: float
    field_half_angle_rad: float
    min_gain_in_field_dbi: float
    ripple_db: float
    coverage_az_rad: float
    coverage_el_rad: float
    coverage_solid_angle_sr: float
    coverage_cone_rad: float
    drop_db: float

    def to_summary(self, prefix: str = "") -> dict[str, float]:
        """Summary keys with units (dB, dBi, deg, sr)."""
        d = math.degrees
        return {
            f"{prefix}peak_gain_dbi": self.peak_gain_dbi,
            f"{prefix}overlap_level_db": self.overlap_db,
            f"{prefix}overlap_level_worst_db": self.overlap_worst_db,
            f"{prefix}dip_between_beams_db": self.dip_db,
            f"{prefix}field_half_angle_deg": d(self.field_half_angle_rad),
            f"{prefix}min_gain_in_field_dbi": self.min_gain_in_field_dbi,
            f"{prefix}ripple_in_field_db": self.ripple_db,
            f"{prefix}coverage_az_deg": d(self.coverage_az_rad),
            f"{prefix}coverage_el_deg": d(self.coverage_el_rad),
            f"{prefix}coverage_solid_angle_sr": self.coverage_solid_angle_sr,
            f"{prefix}coverage_cone_deg": d(self.coverage_cone_rad),
            f"{prefix}coverage_drop_db": self.drop_db,
        }


def cuts(model: TagBeamModel, step_rad: float = math.radians(0.25), bare: bool = False):
    """Azimuth (el = 0) and elevation (az = 0) cuts over ±90°.

    Returns
    -------
    (angles_rad, az_cut, el_cut) : ndarrays (M,)
        Linear gains of the tag (or of the bare array when ``bare``).
    """
    a = np.arange(-math.pi / 2, math.pi / 2 + step_rad / 2, step_rad)
    fn = bare_array_gain if bare else tag_gain
    return a, fn(model, a, 0.0), fn(model, 0.0, a)


def grid_2d(model: TagBeamModel, step_rad: float = math.radians(0.5), bare: bool = False):
    """The gain over an az/el grid of ±90° x ±90°.

    Returns
    -------
    (az_rad (M,), el_rad (M,), gain (M, M))
        gain[i_el, i_az] linear.
    """
    a = np.arange(-math.pi / 2, math.pi / 2 + step_rad / 2, step_rad)
    fn = bare_array_gain if bare else tag_gain
    return a, a, fn(model, a[None, :], a[:, None])


def central_pixel(model: TagBeamModel) -> int:
    """Index of the pixel whose beam is closest to boresight."""
    return int(np.argmax(model.directions[:, 2]))


def azimuth_neighbour(model: TagBeamModel, i: int, pitch_m: float) -> int | None:
    """The grid neighbour of pixel i along x (same y, one pitch away), or None."""
    xy = model.pixel_xy_m
    cand = np.nonzero((np.abs(xy[:, 1] - xy[i, 1]) < 0.05 * pitch_m)
                      & (np.abs(np.abs(xy[:, 0] - xy[i, 0]) - pitch_m) < 0.05 * pitch_m))[0]
    return int(cand[0]) if len(cand) else None


def field_mask(model: TagBeamModel, u: np.ndarray) -> np.ndarray:
    """True for directions ``u`` (..., 3) inside the field the pixel beams span.

    The field is the convex hull of the beams' transverse direction cosines (u_x, u_y); a single
    pixel (or pixels on one line) spans only its own direction(s).
    """
    u = np.asarray(u, float)
    pts = model.directions[:, :2]
    q = u[..., :2].reshape(-1, 2)
    front = u[..., 2].reshape(-1) > 0
    try:
        from scipy.spatial import Delaunay

        inside = Delaunay(pts).find_simplex(q) >= 0
    except Exception:  # noqa: BLE001 - degenerate hull (1 pixel or a line): the beam directions only
        d = np.min(np.linalg.norm(q[:, None, :] - pts[None, :, :], axis=-1), axis=1)
        inside = d <= 1e-9
    return (inside & front).reshape(u.shape[:-1])


def pattern_metrics(model: TagBeamModel, pitch_m: float, drop_db: float = 6.0,
                    step_rad: float = math.radians(1.0)) -> PatternMetrics:
    """Peak gain, overlap, ripple, minimum gain in the field and coverage of the tag pattern.

    Parameters
    ----------
    model : TagBeamModel
    pitch_m : float
        Grid pitch (m), to find neighbouring pixels.
    drop_db : float
        Coverage threshold below the peak (dB). 6 dB of one-way gain is 12 dB of RCS, i.e. half
        the maximum reading range (range ∝ σ^{1/4}), the paper's fig. 15 criterion.
    step_rad : float
        Angular sampling (rad) of the 2D grid; the cuts use half of it.

    Returns
    -------
    PatternMetrics
    """
    az, el, g2 = grid_2d(model, step_rad)
    gdb = to_db(g2)
    a, g_az, g_el = cuts(model, step_rad / 2)
    peak = max(float(gdb.max()), float(to_db(g_az).max()), float(to_db(g_el).max()))
    c = central_pixel(model)
    nb = azimuth_neighbour(model, c, pitch_m)
    if nb is not None:
        co = crossover(model, c, nb)
        overlap = co["crossover_db"]
        u_arc = _slerp(model.directions[c], model.directions[nb], 401)
        dip = float(to_db(np.sqrt(np.sum(pixel_gains_u(model, u_arc) ** 2, axis=-1)).min())) - peak
    else:
        overlap = dip = float("nan")
    pairs = neighbour_pairs(model.pixel_xy_m, pitch_m)
    worst = min((crossover(model, int(i), int(j), 201, with_dip=False)["crossover_db"] for i, j in pairs),
                default=float("nan"))
    th_field = float(np.max(np.arccos(np.clip(model.directions[:, 2], -1, 1))))
    u = direction_from_azel(az[None, :], el[:, None])
    in_field = field_mask(model, u)
    gmin = float(gdb[in_field].min()) if np.any(in_field) else float(gdb.max())
    thr = peak - drop_db
    lo, hi = contiguous_width(a, to_db(g_az), thr)
    lo_e, hi_e = contiguous_width(a, to_db(g_el), thr)
    w = np.cos(el)[:, None] * step_rad**2 * np.ones_like(g2)
    omega = float(np.sum(w[gdb >= thr]))
    cone = 2 * math.acos(max(-1.0, 1 - omega / (2 * math.pi)))
    return PatternMetrics(peak_gain_dbi=peak, overlap_db=overlap, overlap_worst_db=float(worst), dip_db=dip,
                          field_half_angle_rad=th_field, min_gain_in_field_dbi=gmin, ripple_db=peak - gmin,
                          coverage_az_rad=hi - lo, coverage_el_rad=hi_e - lo_e, coverage_solid_angle_sr=omega,
                          coverage_cone_rad=cone, drop_db=drop_db)
