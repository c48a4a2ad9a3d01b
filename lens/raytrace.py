"""Vectorized 3D ray trace through the two spherical surfaces of a biconvex lens (Snell's law, n = sqrt(eps_r)).

Frames (SI, metres):

* **Lens frame** (used by the tracing functions): optical axis +z towards the scene, back vertex
  (surface nearest the board) at the origin, front vertex at z = t (centre thickness). The board
  lies in the plane z = -d for a board distance d measured from the back vertex.
* **TAG frame** (used by :class:`BeamMap`): the same axes, origin where the optical axis meets
  the patch plane (the board's top copper, where the centre pixel sits). +z points out of the
  front of the tag towards the scene; x and y lie in the board plane (x along the board width,
  y along its height). TAG = lens frame shifted by +d along z.

Rays coming from the scene travel towards -z, cross the front then the back surface and focus
behind the lens. By reciprocity a pixel at +x radiates, through the lens, a beam towards -x: the
lens inverts the image, so a pixel at (x, y) points roughly along (-x, -y, f) / |...|.

All functions are pure and vectorized over rays; no state is kept. The pixel -> beam mapping
(:class:`BeamMap`, :func:`pixel_beam_map`, :func:`trace_from_pixels`) lives in
:mod:`lens.beam_map` and is re-exported here.

References
----------
.. [DragonFly] Harisha, Hester, Eid, "DragonFly", section 4.1-4.2 (pixels behind a PTFE lens;
   "if the lens is perfectly focused at the center, the edges will become slightly out of focus").
.. [BornWolf] M. Born, E. Wolf, *Principles of Optics*, 7th ed.: sections 3.2 (Malus-Dupin: rays are
   normal to wavefronts), 9.1 and 9.2 (wave aberration, Strehl ratio and Marechal's criterion).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .equations import LensGeometry
from .errors import LensError, LensWarning


# --------------------------------------------------------------------------------------------
# Tracing primitives
# --------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def intersect_sphere(origins: np.ndarray, directions: np.ndarray, center: np.ndarray, radius: float,
                     far: bool) -> tuple[np.ndarray, np.ndarray]:
    """Ray-sphere intersection.

    Parameters
    ----------
    origins, directions : ndarray, shape (M, 3)
        Ray starts (m) and unit directions.
    center : ndarray, shape (3,)
        Sphere centre (m).
    radius : float
        Sphere radius (m).
    far : bool
        False: the first crossing ahead of the ray (entering a sphere from outside); True: the
        second (leaving it from inside).

    Returns
    -------
    s : ndarray, shape (M,)
        Path length to the hit (m); NaN where the ray misses or the hit lies behind it.
    points : ndarray, shape (M, 3)
        Hit points (m); NaN rows where missed.
    """
    oc = origins - center
    b = np.einsum("ij,ij->i", oc, directions)
    c = np.einsum("ij,ij->i", oc, oc) - radius**2
    disc = b * b - c
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
    s = -b + root if far else -b - root
    s = np.where((disc >= 0) & (s > 0), s, np.nan)
    return s, origins + s[:, None] * directions


def refract(directions: np.ndarray, normals: np.ndarray, n1: float, n2: float) -> tuple[np.ndarray, np.ndarray]:
    """Vector form of Snell's law.

    Parameters
    ----------
    directions : ndarray, shape (M, 3)
        Incident unit directions.
    normals : ndarray, shape (M, 3)
        Unit surface normals (either orientation).
    n1, n2 : float
        Refractive indices before and after the interface.

    Returns
    -------
    out : ndarray, shape (M, 3)
        Refracted unit directions (NaN where totally internally reflected).
    ok : ndarray of bool, shape (M,)
        False where the ray is totally internally reflected.

    Notes
    -----
    With m the normal facing the incident ray and cos i = -m.d:
    ``t = eta d + (eta cos i - sqrt(1 - eta^2 (1 - cos^2 i))) m``, eta = n1/n2, which satisfies
    n1 sin i = n2 sin r with d, m and t coplanar.
    """
    facing = np.where((np.einsum("ij,ij->i", directions, normals) > 0)[:, None], -normals, normals)
    cosi = -np.einsum("ij,ij->i", facing, directions)
    eta = n1 / n2
    k = 1.0 - eta**2 * (1.0 - cosi**2)
    ok = k >= 0
    with np.errstate(invalid="ignore"):
        out = eta * directions + (eta * cosi - np.sqrt(k))[:, None] * facing
    out[~ok] = np.nan
    return out, ok


@dataclass(frozen=True)
class RayTrace:
    """Result of :func:`trace` for M rays, in the lens frame (m).

    Attributes
    ----------
    valid : ndarray of bool, (M,)
        True for rays that crossed both surfaces inside the clear aperture without total
        internal reflection.
    points : ndarray, (2, M, 3)
        Hit points on the first and second surface (m).
    normals : ndarray, (2, M, 3)
        Outward unit normals of the lens at those points.
    directions : ndarray, (3, M, 3)
        Unit directions before, inside and after the lens.
    indices : tuple of float
        Refractive index before, inside and after (1, n, 1).
    opl_m : ndarray, (M,)
        Optical path length from the ray origin to the exit point (m).
    """

    valid: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    directions: np.ndarray
    indices: tuple[float, float, float]
    opl_m: np.ndarray

    @property
    def exit_points(self) -> np.ndarray:
        """Exit points on the second surface, (M, 3) (m)."""
        return self.points[1]

    @property
    def exit_directions(self) -> np.ndarray:
        """Unit directions after the lens, (M, 3)."""
        return self.directions[2]


def trace(geom: LensGeometry, origins: np.ndarray, directions: np.ndarray) -> RayTrace:
    """Trace rays through both spherical surfaces of the lens.

    Rays with d_z < 0 (from the scene) cross the front surface first; rays with d_z > 0 (from the
    board) the back surface first. A ray that meets a spherical surface outside the clear aperture
    (|r| > D/2, i.e. on the edge or the flat rim) or is totally internally reflected is marked
    invalid.

    Parameters
    ----------
    geom : LensGeometry
        The lens.
    origins : ndarray, shape (M, 3)
        Ray starts in the lens frame (m), outside the lens.
    directions : ndarray, shape (M, 3)
        Ray directions (normalised here); all must point the same way along z.

    Returns
    -------
    RayTrace
    """
    o = np.atleast_2d(np.asarray(origins, dtype=float))
    d = _unit(np.atleast_2d(np.asarray(directions, dtype=float)))
    if o.shape != d.shape or o.shape[-1] != 3:
        raise LensError(f"origins {o.shape} and directions {d.shape} must both be (M, 3)", "origins", o.shape, "(M, 3)")
    if not (np.all(d[:, 2] > 0) or np.all(d[:, 2] < 0)):
        raise LensError("all rays must travel the same way along the axis (all d_z > 0 or all d_z < 0)",
                        "directions", None, "a common sign of d_z")
    n = geom.refractive_index
    a = geom.semi_aperture_m
    cb = np.array([0.0, 0.0, geom.back_sphere_center_z_m])
    cf = np.array([0.0, 0.0, geom.front_sphere_center_z_m])
    from_board = d[0, 2] > 0
    first, second = ((cb, cf) if from_board else (cf, cb))
    r_ap = a * (1.0 + 1e-12)
    s1, p1 = intersect_sphere(o, d, first, geom.radius_m, far=False)
    n1 = (p1 - first) / geom.radius_m
    inside, ok1 = refract(d, n1, 1.0, n)
    valid = np.isfinite(s1) & ok1 & (np.hypot(p1[:, 0], p1[:, 1]) <= r_ap)
    # the first hit must be on the lens-side cap of that sphere (not its far side)
    valid &= (p1[:, 2] <= geom.rim_plane_back_m + 1e-12) if from_board else (p1[:, 2] >= geom.rim_plane_front_m - 1e-12)
    s2, p2 = intersect_sphere(p1, inside, second, geom.radius_m, far=True)
    n2 = (p2 - second) / geom.radius_m
    with np.errstate(invalid="ignore"):
        out, ok2 = refract(inside, n2, n, 1.0)
        valid &= np.isfinite(s2) & ok2 & (np.hypot(p2[:, 0], p2[:, 1]) <= r_ap)
    nanrow = np.where(valid[:, None], 0.0, np.nan)
    p2, n2, out, inside, p1, n1 = (x + nanrow for x in (p2, n2, out, inside, p1, n1))
    opl = np.where(valid, s1 + n * s2, np.nan)
    return RayTrace(valid=valid, points=np.stack([p1, p2]), normals=np.stack([n1, n2]),
                    directions=np.stack([d, inside, out]), indices=(1.0, n, 1.0), opl_m=opl)


def snell_residual(tr: RayTrace) -> np.ndarray:
    """Largest violation of Snell's law per valid ray, over both interfaces.

    For each interface computes ``|n1 (d_in x m) - n2 (d_out x m)|`` (m the unit normal), which is
    zero iff n1 sin i = n2 sin r and d_in, m and d_out are coplanar.

    Returns
    -------
    ndarray, shape (M_valid,)
        Residual (dimensionless) per valid ray.
    """
    res = []
    for k in range(2):
        din, dout, m = tr.directions[k][tr.valid], tr.directions[k + 1][tr.valid], tr.normals[k][tr.valid]
        res.append(np.linalg.norm(tr.indices[k] * np.cross(din, m) - tr.indices[k + 1] * np.cross(dout, m), axis=1))
    return np.max(res, axis=0)


def fresnel_transmission(tr: RayTrace) -> np.ndarray:
    """Power transmittance of each ray through both surfaces, unpolarised (mean of s and p), no coating.

    ``T = 1 - (|r_s|^2 + |r_p|^2) / 2`` at each interface with the Fresnel amplitude coefficients;
    internal multiple reflections are ignored.

    Returns
    -------
    ndarray, shape (M,)
        Product over the two surfaces (NaN for invalid rays); ``(1 - ((n-1)/(n+1))^2)^2`` on axis.

    References
    ----------
    Born & Wolf, section 1.5.2 (Fresnel formulae).
    """
    t = np.ones(tr.valid.shape)
    for k in range(2):
        m = tr.normals[k]
        n1, n2 = tr.indices[k], tr.indices[k + 1]
        ci = np.abs(np.einsum("ij,ij->i", tr.directions[k], m))
        ct = np.abs(np.einsum("ij,ij->i", tr.directions[k + 1], m))
        rs = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct)
        rp = (n2 * ci - n1 * ct) / (n2 * ci + n1 * ct)
        t = t * (1.0 - 0.5 * (rs**2 + rp**2))
    return np.where(tr.valid, t, np.nan)


# --------------------------------------------------------------------------------------------
# On-axis focus: paraxial, marginal, spherical aberration
# --------------------------------------------------------------------------------------------
def _axial_bundle(geom: LensGeometry, heights_m: np.ndarray) -> RayTrace:
    h = np.asarray(heights_m, dtype=float)
    z0 = geom.center_thickness_m + 1e-3
    o = np.stack([h, np.zeros_like(h), np.full_like(h, z0)], axis=1)
    return trace(geom, o, np.tile([0.0, 0.0, -1.0], (h.size, 1)))


def axial_focus_distance_m(geom: LensGeometry, heights_m: np.ndarray) -> np.ndarray:
    """Where rays of an on-axis plane wave, entering at heights h, cross the axis.

    Parameters
    ----------
    geom : LensGeometry
    heights_m : ndarray, shape (K,)
        Entry heights in the meridional plane (m), 0 < h < D/2.

    Returns
    -------
    ndarray, shape (K,)
        Distance of each axis crossing behind the back vertex (m); NaN for vignetted rays.
    """
    tr = _axial_bundle(geom, heights_m)
    p, d = tr.exit_points, tr.exit_directions
    with np.errstate(invalid="ignore", divide="ignore"):
        z = p[:, 2] - p[:, 0] * d[:, 2] / d[:, 0]
    return -z


def paraxial_focus_distance_m(geom: LensGeometry) -> float:
    """Paraxial back focal distance from the ray trace (m behind the back vertex).

    Traces rays at heights 1e-4 to 4e-4 of the semi-aperture and extrapolates the axis crossing
    to h = 0 with a fit in h^2 (spherical aberration is even in h). Compare with
    ``geom.back_focal_distance_m`` from the thick-lens formula.
    """
    h = geom.semi_aperture_m * np.array([1e-4, 2e-4, 3e-4, 4e-4])
    z = axial_focus_distance_m(geom, h)
    return float(np.polyfit(h**2, z, 1)[1])


def marginal_focus_distance_m(geom: LensGeometry, fraction: float = 0.999) -> float:
    """Axis crossing of the marginal ray entering at ``fraction`` of the semi-aperture (m behind the back vertex)."""
    return float(axial_focus_distance_m(geom, np.array([fraction * geom.semi_aperture_m]))[0])


@dataclass(frozen=True)
class SphericalAberration:
    """Longitudinal and transverse spherical aberration of an on-axis plane wave.

    Attributes
    ----------
    heights_m : ndarray (K,)
        Entry heights (m).
    focus_distance_m : ndarray (K,)
        Axis crossing behind the back vertex per height (m).
    longitudinal_m : ndarray (K,)
        Paraxial focus distance minus the crossing (m; positive: the zone focuses nearer the lens).
    transverse_m : ndarray (K,)
        Ray height in the paraxial focal plane (m).
    paraxial_focus_m, marginal_focus_m : float
        Paraxial and marginal focus distances behind the back vertex (m); the marginal ray is the
        outermost one that passes (total internal reflection can stop the outer zone).
    marginal_height_m : float
        Entry height of that marginal ray (m).
    """

    heights_m: np.ndarray
    focus_distance_m: np.ndarray
    longitudinal_m: np.ndarray
    transverse_m: np.ndarray
    paraxial_focus_m: float
    marginal_focus_m: float
    marginal_height_m: float


def spherical_aberration(geom: LensGeometry, n_heights: int = 41) -> SphericalAberration:
    """Spherical aberration of the lens for an on-axis plane wave, across the aperture.

    Parameters
    ----------
    geom : LensGeometry
    n_heights : int
        Number of entry heights from 2.5 % to 99.9 % of the semi-aperture (NaN where a ray does not pass).

    Returns
    -------
    SphericalAberration
    """
    a = geom.semi_aperture_m
    h = np.linspace(0.025, 0.999, n_heights) * a
    tr = _axial_bundle(geom, h)
    p, d = tr.exit_points, tr.exit_directions
    with np.errstate(invalid="ignore", divide="ignore"):
        zc = -(p[:, 2] - p[:, 0] * d[:, 2] / d[:, 0])
    fp = paraxial_focus_distance_m(geom)
    with np.errstate(invalid="ignore"):
        x_at = p[:, 0] + d[:, 0] * (-fp - p[:, 2]) / d[:, 2]
    ok = np.flatnonzero(np.isfinite(zc))
    last = ok[-1] if ok.size else 0
    return SphericalAberration(h, zc, fp - zc, x_at, fp, float(zc[last]), float(h[last]))


def internal_path_m(geom: LensGeometry, heights_m: np.ndarray) -> np.ndarray:
    """Geometric path inside the lens of on-axis plane-wave rays entering at heights h (m).

    Parameters
    ----------
    geom : LensGeometry
    heights_m : ndarray, shape (K,)
        Entry heights (m).

    Returns
    -------
    ndarray, shape (K,)
        Path length between the two surfaces (m); NaN for rays that do not get through. The
        on-axis value is the centre thickness; near the edge it approaches the edge thickness.
    """
    tr = _axial_bundle(geom, heights_m)
    return np.linalg.norm(tr.points[1] - tr.points[0], axis=1)


def tir_free_semi_aperture_m(geom: LensGeometry, n_heights: int = 2001) -> float:
    """Largest entry height (m) of an on-axis plane wave whose ray passes both surfaces.

    A fast biconvex lens totally internally reflects the outer zone of an on-axis beam at its back
    surface (incidence above asin(1/n), 43.6 deg for PTFE); this returns where that starts (or the
    semi-aperture if every ray passes).
    """
    h = np.linspace(0.0, 1.0, n_heights)[1:] * geom.semi_aperture_m * (1 - 1e-9)
    ok = _axial_bundle(geom, h).valid
    if ok.all():
        return geom.semi_aperture_m
    first_bad = int(np.argmin(ok))
    return float(h[first_bad - 1]) if first_bad > 0 else 0.0


def check_clear_aperture(geom: LensGeometry, min_fraction: float = 0.99) -> float:
    """Warn if total internal reflection cuts the on-axis clear aperture below ``min_fraction`` of D.

    Returns
    -------
    float
        The TIR-free aperture diameter (m).

    Warns
    -----
    LensWarning
        Naming the usable diameter, the lost share of the aperture area and the fix.
    """
    a_ok = tir_free_semi_aperture_m(geom)
    if a_ok < min_fraction * geom.semi_aperture_m:
        lost = 1.0 - (a_ok / geom.semi_aperture_m) ** 2
        warnings.warn(
            f"lens: only the central {2 * a_ok * 1e3:.3g} mm of the {geom.aperture_m * 1e3:.4g} mm aperture passes an "
            f"on-axis beam; the outer zone ({lost * 100:.0f} % of the area) is totally internally reflected at the back "
            f"surface (incidence above {math.degrees(math.asin(1 / geom.refractive_index)):.1f} deg). Reduce the "
            f"aperture to about {2 * a_ok * 1e3:.3g} mm or lengthen the focal length.", LensWarning, stacklevel=2)
    return 2.0 * a_ok


# --------------------------------------------------------------------------------------------
# Oblique incidence: best focus and the focal surface
# --------------------------------------------------------------------------------------------
def _disc_grid(radius: float, n_rays: int) -> np.ndarray:
    """Square grid of points inside a disc (uniform per area), about ``n_rays`` of them, (K, 2)."""
    k = max(2, int(math.ceil(math.sqrt(n_rays / math.pi))))
    u = (np.arange(-k, k + 1) + 0.5 * (1 - (2 * k + 1) % 2)) / k
    gx, gy = np.meshgrid(u, u)
    m = gx**2 + gy**2 <= 1.0
    return radius * np.stack([gx[m], gy[m]], axis=1)


def beam_incidence(theta_rad: np.ndarray, phi_rad: np.ndarray | float = 0.0) -> np.ndarray:
    """Unit vector from the tag to a far-field direction at off-axis angle theta, azimuth phi about z, (K, 3)."""
    th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    ph = np.broadcast_to(np.asarray(phi_rad, dtype=float), th.shape)
    return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=1)


def _least_squares_focus(p: np.ndarray, d: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Point minimising the weighted sum of squared distances to rays, batched.

    p, d: (B, K, 3) ray points and unit directions; w: (B, K) weights (0 for invalid rays).
    Returns the points (B, 3) and the RMS ray distance to them (B,).
    """
    eye = np.eye(3)
    proj = eye[None, None] - d[..., :, None] * d[..., None, :]  # (B, K, 3, 3)
    A = np.einsum("bk,bkij->bij", w, proj)
    rhs = np.einsum("bk,bkij,bkj->bi", w, proj, p)
    x = np.linalg.solve(A, rhs[..., None])[..., 0]
    r = np.einsum("bkij,bkj->bki", proj, x[:, None, :] - p)
    rms = np.sqrt(np.einsum("bk,bk->b", w, np.einsum("bki,bki->bk", r, r)) / np.sum(w, axis=1))
    return x, rms


def _min_opd_focus(q: np.ndarray, opl: np.ndarray, w: np.ndarray, x0: np.ndarray,
                   iterations: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Point P minimising the weighted variance of ``OPL_i + |P - q_i|`` (RMS wave aberration), batched.

    q: (B, K, 3) exit points, opl: (B, K) optical paths from a common incoming wavefront to them,
    w: (B, K) weights, x0: (B, 3) start (the geometric focus). Gauss-Newton on the centred
    residuals. Returns P (B, 3) and the RMS optical path difference about it (B,), both in m.
    """
    x = x0.copy()
    sw = np.sum(w, axis=1, keepdims=True)
    for _ in range(iterations):
        v = x[:, None, :] - q
        dist = np.linalg.norm(v, axis=-1)
        e = v / dist[..., None]
        r = opl + dist
        r = r - np.sum(w * r, axis=1, keepdims=True) / sw
        J = e - np.einsum("bk,bki->bi", w, e)[:, None, :] / sw[..., None]
        JTJ = np.einsum("bk,bki,bkj->bij", w, J, J)
        JTr = np.einsum("bk,bki,bk->bi", w, J, r)
        x = x - np.linalg.solve(JTJ + 1e-30 * np.eye(3), JTr[..., None])[..., 0]
    v = x[:, None, :] - q
    r = opl + np.linalg.norm(v, axis=-1)
    r = r - np.sum(w * r, axis=1, keepdims=True) / sw
    return x, np.sqrt(np.sum(w * r * r, axis=1) / sw[:, 0])


@dataclass(frozen=True)
class FocalSurface:
    """Best-focus points of plane waves incident at off-axis angles, in the lens frame (m).

    Attributes
    ----------
    theta_rad : ndarray (K,)
        Off-axis angle of the incoming beam (rad), in the x-z plane from +x.
    rho_m : ndarray (K,)
        Radial distance of the best-focus point from the axis (m; it lies on the -x side).
    focus_distance_m : ndarray (K,)
        Distance of the best-focus point behind the back vertex along -z (m).
    rms_spot_m : ndarray (K,)
        RMS distance of the rays from the geometric focus (geometric blur radius, m).
    rms_opd_m : ndarray (K,)
        RMS optical path difference about the best focus (m); Strehl ~ exp(-(2 pi OPD/lambda)^2).
    transmitted_fraction : ndarray (K,)
        Fraction of the rays aimed at the aperture that pass both surfaces.
    """

    theta_rad: np.ndarray
    rho_m: np.ndarray
    focus_distance_m: np.ndarray
    rms_spot_m: np.ndarray
    rms_opd_m: np.ndarray
    transmitted_fraction: np.ndarray

    def focus_distance_at(self, rho_m: np.ndarray) -> np.ndarray:
        """Focal-surface distance behind the back vertex (m) above radial positions ``rho_m`` (m).

        Interpolated in rho; linearly extrapolated beyond the traced field (flagged by
        :func:`pixel_beam_map` with a warning).
        """
        rho = np.asarray(rho_m, dtype=float)
        r, z = self.rho_m, self.focus_distance_m
        out = np.interp(rho, r, z)
        hi = rho > r[-1]
        if np.any(hi):
            slope = (z[-1] - z[-2]) / (r[-1] - r[-2])
            out = np.where(hi, z[-1] + slope * (rho - r[-1]), out)
        return out


def best_focus(geom: LensGeometry, theta_rad: np.ndarray,
               n_rays: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Best-focus point of plane waves from off-axis angles ``theta_rad`` (in the x-z plane).

    A plane wave arriving from the far-field direction (sin th, 0, cos th) is sampled by about
    ``n_rays`` parallel rays filling the clear aperture. The best focus is the point about which
    the converging wavefront has the least RMS optical path difference (the wave-optics best
    focus, which maximises the Strehl ratio); it is found by Gauss-Newton from the geometric
    focus, the point minimising the squared distances to the exit rays. At mmWave the wave
    criterion is the relevant one: the geometric blur of a fast lens is large, its OPD small.

    Parameters
    ----------
    geom : LensGeometry
    theta_rad : array_like, shape (K,)
        Off-axis incidence angles (rad), 0 <= th < 90 deg.
    n_rays : int
        Rays per bundle.

    Returns
    -------
    points : ndarray, (K, 3)
        Best-focus points in the lens frame (m); NaN if fewer than 8 rays pass.
    rms_spot_m : ndarray, (K,)
        RMS ray distance from the geometric focus (geometric blur radius, m).
    rms_opd_m : ndarray, (K,)
        RMS optical path difference of the wavefront about the best-focus point (m).
    transmitted_fraction : ndarray, (K,)
        Passing rays / rays aimed at the aperture.
    """
    th = np.atleast_1d(np.asarray(theta_rad, dtype=float))
    a = geom.semi_aperture_m
    grid = _disc_grid(a, n_rays)
    z_mid = geom.center_thickness_m / 2.0
    z0 = geom.center_thickness_m + 1e-3
    u = beam_incidence(th)  # towards the scene
    # aim each bundle at the lens mid-plane: start points on z = z0, shifted along the beam
    shift = (z0 - z_mid) * np.tan(th)
    K, G = th.size, grid.shape[0]
    o = np.zeros((K, G, 3))
    o[..., 0] = grid[None, :, 0] + shift[:, None]
    o[..., 1] = grid[None, :, 1]
    o[..., 2] = z0
    d = np.broadcast_to(-u[:, None, :], (K, G, 3))
    tr = trace(geom, o.reshape(-1, 3), d.reshape(-1, 3).copy())
    valid = tr.valid.reshape(K, G)
    p = np.nan_to_num(tr.exit_points.reshape(K, G, 3))
    dd = np.nan_to_num(tr.exit_directions.reshape(K, G, 3), nan=0.0)
    dd[~valid] = [0.0, 0.0, 1.0]
    w = valid.astype(float)
    enough = valid.sum(axis=1) >= 8
    # optical path from a common incoming wavefront (plane normal to u), not from the start plane
    opl = np.nan_to_num(tr.opl_m.reshape(K, G)) - np.einsum("ki,kgi->kg", u, o)
    x = np.full((K, 3), np.nan)
    rms = np.full(K, np.nan)
    opd = np.full(K, np.nan)
    if np.any(enough):
        e = enough
        xg, rms[e] = _least_squares_focus(p[e], dd[e], w[e])
        x[e], opd[e] = _min_opd_focus(p[e], opl[e], w[e], xg)
    return x, rms, opd, valid.mean(axis=1)


def focal_surface(geom: LensGeometry, max_theta_rad: float | None = None, n_angles: int = 31,
                  n_rays: int = 400) -> FocalSurface:
    """The focal surface: best-focus points for incidence angles across the field.

    Parameters
    ----------
    geom : LensGeometry
    max_theta_rad : float, optional
        Largest incidence angle (rad); default 80 deg. Angles where fewer than 8 rays pass are
        dropped.
    n_angles : int
        Number of angles from 0 to ``max_theta_rad``.
    n_rays : int
        Rays per bundle.

    Returns
    -------
    FocalSurface
    """
    tmax = math.radians(80.0) if max_theta_rad is None else float(max_theta_rad)
    th = np.linspace(0.0, tmax, n_angles)
    x, rms, opd, frac = best_focus(geom, th, n_rays)
    ok = np.isfinite(x[:, 0])
    rho = -x[ok, 0]
    # keep the monotonic part of rho(theta) (beyond it the field folds back or vignettes)
    keep = np.concatenate([[True], np.diff(rho) > 0])
    last = np.argmin(keep) if not keep.all() else keep.size
    sl = slice(0, max(last, 2))
    return FocalSurface(th[ok][sl], rho[sl], -x[ok, 2][sl], rms[ok][sl], opd[ok][sl], frac[ok][sl])


# --------------------------------------------------------------------------------------------
# Pixel -> beam mapping lives in lens/beam_map.py (it imports this module); re-exported here
# --------------------------------------------------------------------------------------------
from .beam_map import BeamMap, _far_field_peak, pixel_beam_map, trace_from_pixels  # noqa: E402,F401
