"""Lens equations: DragonFly eqs. 12-13, spherical sags, and the symmetric thick biconvex lens.

Conventions (SI units, metres and radians):

* **Eq. 12** (field of view) is ``AOF = 2 atan(h / (2F))`` with ``h`` the **full span** of the
  pixel array, outermost pixel centre to outermost pixel centre through the centre, and ``F``
  the distance from the lens to the array. The paper's text calls ``h`` "the distance between
  the center pixel and the outermost pixel", but only the full-span reading reproduces its
  design: the 29 pixels on a 7.35 mm grid are the grid points within 3 pitches of the centre
  (1 + 4 + 4 + 4 + 8 + 4 + 4 = 29), so ``h = 6 x 7.35 = 44.1 mm`` and
  ``2 atan(44.1 / 40) = 95.6 deg`` (the paper measures ~100 deg). The centre-to-outermost
  reading (h = 22.05 mm) gives only 57.7 deg. ``2 atan(h/2F)`` is also simply the geometric
  angle between the chief rays of the two outermost pixels of a thin lens.
* **Eq. 13** is the thin-lens lensmaker's equation of a symmetric biconvex lens,
  ``R = 2F(sqrt(eps_r) - 1)``: 17.97 mm for F = 20 mm in PTFE (eps_r = 2.1). A sphere of radius
  R cannot make a lens wider than 2R (35.9 mm here), so the 74.6 x 60 mm in the paper is the
  board/tag outline, not the lens.
* **Thick lens.** A real lens of aperture D has sags ``s = R - sqrt(R^2 - (D/2)^2)`` and centre
  thickness ``t = 2s + t_edge``; its effective focal length (EFL) is longer than eq. 13's and its
  back focal point lies closer to the lens. Three rules choose R (``radius_from``):

  - ``"eq13"``: R from eq. 13 with F (the paper's recipe; the thick-lens EFL and back focal
    distance are then computed and a :class:`~lens.errors.LensWarning` says how far they are off);
  - ``"back_focal_distance"`` (the default design file's rule): R solved so that the paraxial
    focus lies exactly F behind the **back vertex** -- "behind the lens, at a 20 mm distance"
    (paper section 5) read as the physical gap a holder fixes;
  - ``"effective_focal_length"``: R solved so that the thick-lens EFL equals F.

Positions along the axis: the rear principal plane H' lies ``rear_principal_plane_m`` in front
of the back vertex (inside the lens for a biconvex lens); the back focal distance is measured
from the back vertex; for a lens in air the nodal points coincide with the principal points.

References
----------
.. [DragonFly] Harisha, Hester, Eid, "DragonFly", section 4.1, eqs. (12) and (13); section 5.
.. [Hecht] E. Hecht, *Optics*, 5th ed., section 6.2 (thick lenses, principal planes).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from .errors import LensError, LensWarning

RADIUS_RULES = ("eq13", "back_focal_distance", "effective_focal_length")
"""Allowed values of ``radius_from`` (see the module docstring)."""

THIN_THICK_WARN_FRACTION = 0.05
"""Default relative thin/thick focal-length difference above which :func:`lens_geometry` warns."""


# --------------------------------------------------------------------------------------------
# Eqs. 12 and 13
# --------------------------------------------------------------------------------------------
def field_of_view_rad(focal_length_m: float, array_span_m: float) -> float:
    """Eq. 12: full angle of field ``AOF = 2 atan(h / (2F))``.

    Parameters
    ----------
    focal_length_m : float
        Distance F from the lens (its rear principal plane for a thick lens) to the array (m).
    array_span_m : float
        Full span h of the pixel array, outermost to outermost pixel centre (m). For the paper's
        29 pixels on a 7.35 mm grid h = 44.1 mm (see the module docstring).

    Returns
    -------
    float
        Full field of view (rad). 95.6 deg for F = 20 mm, h = 44.1 mm.

    References
    ----------
    DragonFly eq. (12).
    """
    if not focal_length_m > 0:
        raise LensError(f"focal length {focal_length_m!r} m: must be > 0", "focal_length_m", focal_length_m, "> 0")
    if not array_span_m >= 0:
        raise LensError(f"array span {array_span_m!r} m: must be >= 0", "array_span_m", array_span_m, ">= 0")
    return 2.0 * math.atan(array_span_m / (2.0 * focal_length_m))


def array_span_for_fov_m(focal_length_m: float, fov_rad: float) -> float:
    """Inverse of eq. 12: the full array span h (m) that gives a full field of view ``fov_rad`` (rad)."""
    if not 0 < fov_rad < math.pi:
        raise LensError(f"field of view {math.degrees(fov_rad):g} deg: must be between 0 and 180 deg",
                        "fov_rad", fov_rad, "0 < fov < pi")
    return 2.0 * focal_length_m * math.tan(fov_rad / 2.0)


def radius_eq13_m(focal_length_m: float, eps_r: float) -> float:
    """Eq. 13: surface radius ``R = 2F(sqrt(eps_r) - 1)`` of a thin symmetric biconvex lens.

    Parameters
    ----------
    focal_length_m : float
        Thin-lens focal length F (m).
    eps_r : float
        Relative permittivity of the lens material (> 1); n = sqrt(eps_r).

    Returns
    -------
    float
        Radius of curvature of each surface (m): 17.97 mm for F = 20 mm, eps_r = 2.1.

    References
    ----------
    DragonFly eq. (13).
    """
    _check_eps(eps_r)
    if not focal_length_m > 0:
        raise LensError(f"focal length {focal_length_m!r} m: must be > 0", "focal_length_m", focal_length_m, "> 0")
    return 2.0 * focal_length_m * (math.sqrt(eps_r) - 1.0)


def thin_focal_length_m(radius_m: float, eps_r: float) -> float:
    """Inverse of eq. 13: thin-lens focal length ``F = R / (2(n - 1))`` (m) of a symmetric biconvex lens."""
    _check_eps(eps_r)
    return radius_m / (2.0 * (math.sqrt(eps_r) - 1.0))


def sag_m(radius_m: float, semi_aperture_m: float) -> float:
    """Sag of a spherical cap ``s = R - sqrt(R^2 - a^2)`` (m) at semi-aperture ``a`` (m); needs a < R."""
    if not 0 <= semi_aperture_m < radius_m:
        raise LensError(f"semi-aperture {semi_aperture_m * 1e3:g} mm is not below the radius {radius_m * 1e3:g} mm",
                        "aperture_m", 2 * semi_aperture_m, f"< 2R = {2 * radius_m * 1e3:.4g} mm")
    return radius_m - math.sqrt(radius_m**2 - semi_aperture_m**2)


def cap_volume_m3(radius_m: float, sag: float) -> float:
    """Volume of a spherical cap of sphere radius R and height s: ``pi s^2 (3R - s) / 3`` (m^3)."""
    return math.pi * sag**2 * (3.0 * radius_m - sag) / 3.0


@dataclass(frozen=True)
class ThickLens:
    """Paraxial thick-lens figures of a symmetric biconvex lens (SI, see :func:`thick_lens`)."""

    effective_focal_length_m: float
    rear_principal_plane_m: float
    back_focal_distance_m: float


def thick_lens(radius_m: float, center_thickness_m: float, n: float) -> ThickLens:
    """Lensmaker's equation with thickness for a symmetric biconvex lens in air.

    ``1/f = (n-1) [2/R - (n-1) t / (n R^2)]``; the rear principal plane lies
    ``f (n-1) t / (n R)`` in front of the back vertex and the back focal distance is
    ``BFD = f - f (n-1) t / (n R)``.

    Parameters
    ----------
    radius_m : float
        Radius of both surfaces (m), > 0 (R1 = +R, R2 = -R).
    center_thickness_m : float
        Vertex-to-vertex thickness t (m).
    n : float
        Refractive index (> 1).

    Returns
    -------
    ThickLens
        EFL (m), rear principal plane position from the back vertex (m, positive into the lens)
        and back focal distance from the back vertex (m).

    References
    ----------
    Hecht, Optics, eqs. 6.2-6.3; reduces to eq. (13) of DragonFly for t -> 0.
    """
    power = (n - 1.0) * (2.0 / radius_m - (n - 1.0) * center_thickness_m / (n * radius_m**2))
    if not power > 0:
        raise LensError(f"a {center_thickness_m * 1e3:.4g} mm thick lens with R = {radius_m * 1e3:.4g} mm has no "
                        "positive focal length", "center_thickness_m", center_thickness_m,
                        f"< {2 * n * radius_m / (n - 1) * 1e3:.4g} mm")
    f = 1.0 / power
    hp = f * (n - 1.0) * center_thickness_m / (n * radius_m)
    return ThickLens(f, hp, f - hp)


# --------------------------------------------------------------------------------------------
# The lens geometry
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LensGeometry:
    """A symmetric biconvex spherical lens with an optional flat rim, SI units.

    Lens frame used by :mod:`lens.raytrace` and :mod:`lens.cad`: optical axis +z towards the
    scene; the back vertex (the surface point nearest the board) at z = 0, the front vertex at
    z = ``center_thickness_m``. The flat rim (clamping flange) extends radially from the clear
    aperture out to ``outer_diameter_m`` with the edge thickness, centred on the lens mid-plane.

    Attributes
    ----------
    eps_r, refractive_index : float
        Relative permittivity and n = sqrt(eps_r).
    radius_m : float
        Radius of curvature of both surfaces (m).
    aperture_m : float
        Clear aperture diameter D (m).
    rim_m : float
        Radial width of the flat rim outside D (m); 0 for none.
    sag_m : float
        Sag of each surface over the aperture (m).
    center_thickness_m, edge_thickness_m : float
        Vertex-to-vertex thickness and the thickness at the aperture edge (m).
    focal_length_design_m : float
        The focal length F the lens was designed from (m); its meaning depends on ``radius_from``.
    radius_from : str
        Rule that chose R: ``"eq13"``, ``"back_focal_distance"`` or ``"effective_focal_length"``.
    radius_eq13_m : float
        Eq. 13's radius for ``focal_length_design_m`` (m), for comparison.
    focal_length_thin_m : float
        Thin-lens focal length of this R, ``R / (2(n-1))`` (m).
    focal_length_thick_m : float
        Thick-lens effective focal length (m).
    rear_principal_plane_m, front_principal_plane_m : float
        Distance of H' in front of the back vertex and of H behind the front vertex (m, positive
        into the lens; equal for the symmetric lens).
    back_focal_distance_m : float
        Paraxial focus distance behind the back vertex (m); the board distance for best on-axis
        paraxial focus.
    thin_thick_difference : float
        ``focal_length_thick / focal_length_thin - 1`` (dimensionless).
    volume_m3 : float
        Solid volume including the rim (m^3).
    wavelength_m : float or None
        Design free-space wavelength (m) used for wave-optics figures (Strehl ratios), if given.
    """

    eps_r: float
    refractive_index: float
    radius_m: float
    aperture_m: float
    rim_m: float
    sag_m: float
    center_thickness_m: float
    edge_thickness_m: float
    focal_length_design_m: float
    radius_from: str
    radius_eq13_m: float
    focal_length_thin_m: float
    focal_length_thick_m: float
    rear_principal_plane_m: float
    front_principal_plane_m: float
    back_focal_distance_m: float
    thin_thick_difference: float
    volume_m3: float
    wavelength_m: float | None = None

    @property
    def semi_aperture_m(self) -> float:
        """Half the clear aperture, a = D/2 (m)."""
        return self.aperture_m / 2.0

    @property
    def outer_diameter_m(self) -> float:
        """Overall diameter including the rim, D + 2 rim (m)."""
        return self.aperture_m + 2.0 * self.rim_m

    @property
    def rim_plane_back_m(self) -> float:
        """z of the rim's back face (the plane of the back surface's edge) in the lens frame (m)."""
        return self.sag_m

    @property
    def rim_plane_front_m(self) -> float:
        """z of the rim's front face in the lens frame (m)."""
        return self.sag_m + self.edge_thickness_m

    @property
    def back_sphere_center_z_m(self) -> float:
        """z of the back surface's centre of curvature in the lens frame (m)."""
        return self.radius_m

    @property
    def front_sphere_center_z_m(self) -> float:
        """z of the front surface's centre of curvature in the lens frame (m)."""
        return self.center_thickness_m - self.radius_m

    @property
    def edge_slope_rad(self) -> float:
        """Angle between the surface normal at the aperture edge and the axis, asin(a/R) (rad)."""
        return math.asin(self.semi_aperture_m / self.radius_m)


def _check_eps(eps_r: float) -> None:
    if not (isinstance(eps_r, (int, float)) and math.isfinite(eps_r) and eps_r > 1.0):
        raise LensError(f"lens eps_r = {eps_r!r}: a lens needs eps_r > 1 (n = sqrt(eps_r) > 1) to focus",
                        "eps_r", eps_r, "> 1")


def _build(eps_r: float, radius: float, aperture: float, rim: float, edge_t: float | None, center_t: float | None,
           f_design: float, rule: str, wavelength: float | None) -> LensGeometry:
    n = math.sqrt(eps_r)
    a = aperture / 2.0
    if not a < radius:
        raise LensError(
            f"lens aperture D = {aperture * 1e3:.4g} mm is impossible with surface radius R = {radius * 1e3:.4g} mm "
            f"(a sphere is only 2R = {2 * radius * 1e3:.4g} mm wide); use an aperture below "
            f"{2 * radius * 1e3:.4g} mm or a longer focal length",
            "aperture_m", aperture, f"< 2R = {2 * radius * 1e3:.4g} mm")
    s = sag_m(radius, a)
    if center_t is not None:
        edge_t = center_t - 2.0 * s
        if edge_t < 0:
            raise LensError(
                f"lens centre thickness {center_t * 1e3:.4g} mm gives a negative edge thickness "
                f"({edge_t * 1e3:.4g} mm): the two {s * 1e3:.4g} mm sags need at least {2 * s * 1e3:.4g} mm",
                "center_thickness_m", center_t, f">= 2 x sag = {2 * s * 1e3:.4g} mm")
    assert edge_t is not None
    t = 2.0 * s + edge_t
    tl = thick_lens(radius, t, n)
    f_thin = thin_focal_length_m(radius, eps_r)
    outer = a + rim
    vol = 2.0 * cap_volume_m3(radius, s) + math.pi * outer**2 * edge_t
    return LensGeometry(
        eps_r=float(eps_r), refractive_index=n, radius_m=radius, aperture_m=aperture, rim_m=rim, sag_m=s,
        center_thickness_m=t, edge_thickness_m=edge_t, focal_length_design_m=f_design, radius_from=rule,
        radius_eq13_m=2.0 * f_design * (n - 1.0), focal_length_thin_m=f_thin,
        focal_length_thick_m=tl.effective_focal_length_m, rear_principal_plane_m=tl.rear_principal_plane_m,
        front_principal_plane_m=tl.rear_principal_plane_m, back_focal_distance_m=tl.back_focal_distance_m,
        thin_thick_difference=tl.effective_focal_length_m / f_thin - 1.0, volume_m3=vol, wavelength_m=wavelength)


def lens_geometry(eps_r: float, focal_length_m: float, aperture_m: float, rim_m: float = 0.0, *,
                  radius_from: str = "eq13", edge_thickness_m: float = 0.0,
                  center_thickness_m: float | None = None, wavelength_m: float | None = None,
                  warn_fraction: float = THIN_THICK_WARN_FRACTION) -> LensGeometry:
    """Design a symmetric biconvex lens: radius, sags, thicknesses and thick-lens focus.

    Parameters
    ----------
    eps_r : float
        Relative permittivity of the lens material (> 1).
    focal_length_m : float
        Design focal length F (m). With ``radius_from="eq13"`` the thin-lens F of eq. 13; with
        ``"back_focal_distance"`` the distance from the back vertex to the focus (the board
        distance); with ``"effective_focal_length"`` the thick-lens EFL.
    aperture_m : float
        Clear aperture diameter D (m).
    rim_m : float
        Radial width of a flat clamping rim outside D (m), >= 0.
    radius_from : str
        ``"eq13"`` (default, the paper's recipe), ``"back_focal_distance"`` or
        ``"effective_focal_length"``.
    edge_thickness_m : float
        Thickness at the aperture edge (m), >= 0 (a knife edge at 0 cannot be machined: give ~1-2 mm).
        The rim has this thickness.
    center_thickness_m : float, optional
        Give the centre thickness instead of the edge thickness (m); raises if it leaves a
        negative edge thickness.
    wavelength_m : float, optional
        Free-space design wavelength (m), stored for Strehl ratios in :mod:`lens.raytrace`.
    warn_fraction : float
        With ``radius_from="eq13"``, warn when the thick-lens EFL differs from the thin-lens F by
        more than this fraction (default 5 %).

    Returns
    -------
    LensGeometry

    Raises
    ------
    LensError
        For an impossible lens: eps_r <= 1, D >= 2R, negative edge thickness, a focal length no
        lens of this aperture reaches, or a non-positive F, D or negative rim. The message names the
        parameter, its value and what is allowed; ``err.parameter`` holds the parameter name.

    Warns
    -----
    LensWarning
        If the thin- and thick-lens focal lengths differ by more than ``warn_fraction`` (eq13 rule).

    References
    ----------
    DragonFly eqs. (12)-(13); Hecht, Optics, section 6.2.

    Examples
    --------
    >>> g = lens_geometry(2.1, 20e-3, 30e-3, radius_from="back_focal_distance", edge_thickness_m=1e-3)
    >>> round(g.back_focal_distance_m * 1e3, 6)
    20.0
    """
    _check_eps(eps_r)
    for name, v in (("focal_length_m", focal_length_m), ("aperture_m", aperture_m)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise LensError(f"lens {name} = {v!r}: must be a positive finite number of metres", name, v, "> 0")
    for name, v in (("rim_m", rim_m), ("edge_thickness_m", edge_thickness_m)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise LensError(f"lens {name} = {v!r}: must be >= 0 m", name, v, ">= 0")
    if radius_from not in RADIUS_RULES:
        raise LensError(f"radius_from = {radius_from!r}: allowed: {', '.join(RADIUS_RULES)}",
                        "radius_from", radius_from, ", ".join(RADIUS_RULES))
    n = math.sqrt(eps_r)
    a = aperture_m / 2.0
    if radius_from == "eq13":
        radius = radius_eq13_m(focal_length_m, eps_r)
        geom = _build(eps_r, radius, aperture_m, rim_m, edge_thickness_m, center_thickness_m, focal_length_m,
                      radius_from, wavelength_m)
        if abs(geom.thin_thick_difference) > warn_fraction:
            warnings.warn(
                f"lens: the thin-lens focal length of eq. 13 ({geom.focal_length_thin_m * 1e3:.4g} mm) is off from the "
                f"thick-lens one ({geom.focal_length_thick_m * 1e3:.4g} mm, {geom.thin_thick_difference * 100:+.1f} %) for a "
                f"{geom.center_thickness_m * 1e3:.3g} mm thick lens; its focus lies "
                f"{geom.back_focal_distance_m * 1e3:.4g} mm behind the back vertex, not {focal_length_m * 1e3:.4g} mm. "
                "Use radius_from = \"back_focal_distance\" (or \"effective_focal_length\") to solve R for the thick "
                "lens, or reduce the aperture.", LensWarning, stacklevel=2)
        return geom

    target = (lambda g: g.back_focal_distance_m) if radius_from == "back_focal_distance" else \
        (lambda g: g.focal_length_thick_m)
    label = "back focal distance" if radius_from == "back_focal_distance" else "effective focal length"
    article = "a" if radius_from == "back_focal_distance" else "an"
    # Smallest R that still spans the aperture (with a thickness that fits a given centre thickness).
    r_lo = a * (1.0 + 1e-9)
    if center_thickness_m is not None:
        # edge >= 0 needs 2 s(R) <= t_c; s decreases with R
        if center_thickness_m < 2 * a:
            r_lo = max(r_lo, (a**2 + (center_thickness_m / 2) ** 2) / center_thickness_m * (1 + 1e-12))

    def resid(r: float) -> float:
        try:
            return target(_build(eps_r, r, aperture_m, rim_m, edge_thickness_m, center_thickness_m,
                                 focal_length_m, radius_from, wavelength_m)) - focal_length_m
        except LensError:
            return -focal_length_m  # no positive focus: treat as far too short

    lo_val = resid(r_lo)
    if lo_val > 0:
        g_lo = _build(eps_r, r_lo, aperture_m, rim_m, edge_thickness_m, center_thickness_m, focal_length_m,
                      radius_from, wavelength_m)
        if r_lo > a * (1.0 + 1e-6):  # the given centre thickness is what limits the curvature
            raise LensError(
                f"no biconvex lens of aperture {aperture_m * 1e3:.4g} mm and centre thickness "
                f"{center_thickness_m * 1e3:.4g} mm (n = {n:.4g}) has {article} {label} of {focal_length_m * 1e3:.4g} mm: "
                f"the most curved surfaces that fit (R = {r_lo * 1e3:.4g} mm, zero edge thickness) give "
                f"{target(g_lo) * 1e3:.4g} mm. Increase the centre thickness or the focal length",
                "center_thickness_m", center_thickness_m, f"enough for a {label} of {focal_length_m * 1e3:.4g} mm")
        raise LensError(
            f"no biconvex lens of aperture {aperture_m * 1e3:.4g} mm (n = {n:.4g}) has {article} {label} of "
            f"{focal_length_m * 1e3:.4g} mm: even hemispherical surfaces give {target(g_lo) * 1e3:.4g} mm. "
            f"Increase the focal length above {target(g_lo) * 1e3:.4g} mm or reduce the aperture",
            "focal_length_m", focal_length_m, f"> {target(g_lo) * 1e3:.4g} mm for this aperture")
    r_hi = max(2.0 * a, radius_eq13_m(focal_length_m, eps_r))
    while resid(r_hi) < 0:
        r_hi *= 2.0
        if r_hi > 1e6 * a:  # pragma: no cover - unreachable for finite inputs
            raise LensError(f"cannot reach a {label} of {focal_length_m!r} m", "focal_length_m", focal_length_m, "finite")
    from scipy.optimize import brentq  # on use: every CLI process imports this module, few solve a lens

    radius = brentq(resid, r_lo, r_hi, xtol=1e-15, rtol=1e-13, maxiter=200)
    return _build(eps_r, radius, aperture_m, rim_m, edge_thickness_m, center_thickness_m, focal_length_m,
                  radius_from, wavelength_m)


def centered_grid_span_m(pitch_m: float, pixel_count: int) -> float:
    """Full span h (m) of the ``pixel_count`` square-grid points nearest a centre grid point.

    The pixels of a square grid with pitch ``pitch_m`` (m) that fill a centred disc; h is twice the
    distance of the farthest chosen pixel from the centre (the diameter of the pixel disc through
    pixel centres). 29 pixels on 7.35 mm: the points within 3 pitches, h = 44.1 mm.

    Parameters
    ----------
    pitch_m : float
        Grid pitch (m).
    pixel_count : int
        Number of pixels (>= 1).

    Returns
    -------
    float
        Span h for eq. 12 (m).
    """
    if pixel_count < 1:
        raise LensError(f"pixel_count = {pixel_count}: must be >= 1", "pixel_count", pixel_count, ">= 1")
    k = 1
    while (2 * k + 1) ** 2 * 0.75 < pixel_count:
        k += 1
    r2 = sorted(i * i + j * j for i in range(-k - 1, k + 2) for j in range(-k - 1, k + 2))
    return 2.0 * pitch_m * math.sqrt(r2[pixel_count - 1])


def centered_grid_points_m(pitch_m: float, pixel_count: int | None = None, span_m: float | None = None):
    """Square-grid points nearest a centre grid point: the pixel layout eq. 12's span refers to.

    Parameters
    ----------
    pitch_m : float
        Grid pitch (m).
    pixel_count : int, optional
        Take this many points, nearest first (ties by angle, so the disc stays symmetric when the
        count fills a shell).
    span_m : float, optional
        Instead, take every point within ``span_m / 2`` of the centre.

    Returns
    -------
    ndarray, shape (N, 2)
        Point positions (m), the centre point at (0, 0). For 29 points on 7.35 mm: the 29 grid
        points within 3 pitches (22.05 mm) of the centre.
    """
    import numpy as np

    if (pixel_count is None) == (span_m is None):
        raise LensError("give exactly one of pixel_count and span_m", "pixel_count", pixel_count, "one of the two")
    if pixel_count is not None:
        if pixel_count < 1:
            raise LensError(f"pixel_count = {pixel_count}: must be >= 1", "pixel_count", pixel_count, ">= 1")
        k = 1
        while (2 * k + 1) ** 2 * 0.75 < pixel_count:
            k += 1
        k += 1
    else:
        k = int(math.floor(span_m / 2 / pitch_m + 1e-9))
    i, j = np.meshgrid(np.arange(-k, k + 1), np.arange(-k, k + 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    r2 = i * i + j * j
    ang = np.mod(np.arctan2(j, i), 2 * np.pi)
    order = np.lexsort((ang, r2))
    pts = np.stack([i[order], j[order]], axis=1).astype(float) * pitch_m
    if pixel_count is not None:
        return pts[:pixel_count]
    return pts[r2[order] * pitch_m**2 <= (span_m / 2) ** 2 * (1 + 1e-9)]
