"""Pixel -> beam mapping through the lens: :class:`BeamMap` and :func:`pixel_beam_map` (what pixel_array uses).

Split from :mod:`lens.raytrace` (which re-exports every name here): the ray-trace primitives, the
axial focus and aberration figures and the focal surface stay there; this module traces rays from
the pixels of a flat board through the lens and turns the exit wavefront into each pixel's
far-field beam (direction, Strehl ratio, defocus, spill-over, taper). Frames as in
:mod:`lens.raytrace`: the tracing is in the lens frame, :class:`BeamMap` in the TAG frame.

References
----------
.. [DragonFly] Harisha, Hester, Eid, "DragonFly", section 4.1-4.2 (pixels behind a PTFE lens;
   "if the lens is perfectly focused at the center, the edges will become slightly out of focus").
.. [BornWolf] M. Born, E. Wolf, *Principles of Optics*, 7th ed.: sections 3.2 (Malus-Dupin: rays are
   normal to wavefronts), 9.1 and 9.2 (wave aberration, Strehl ratio and Marechal's criterion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .equations import LensGeometry
from .errors import LensError
from .raytrace import RayTrace, _disc_grid, _unit, best_focus, fresnel_transmission, trace


# --------------------------------------------------------------------------------------------
# Pixel -> beam mapping (what pixel_array uses)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BeamMap:
    """Far-field beam of each pixel of a flat array behind the lens (TAG frame, see module docstring).

    Attributes
    ----------
    pixel_xy_m : ndarray (N, 2)
        Pixel centres in the board plane (m), board centre on the optical axis.
    board_distance_m : float
        Patch-plane distance behind the lens's back vertex (m).
    direction : ndarray (N, 3)
        Unit vector of the pixel's far-field beam peak in the TAG frame (+z out of the tag's
        front). A pixel at +x points towards -x (image inversion).
    azimuth_rad : ndarray (N,)
        ``atan2(dx, dz)``: beam angle in the x-z plane, positive towards +x (rad).
    elevation_rad : ndarray (N,)
        ``atan2(dy, dz)``: beam angle in the y-z plane, positive towards +y (rad).
    off_axis_rad : ndarray (N,)
        Angle between the beam and +z (rad).
    efficiency : ndarray (N,) in 0..1
        Power factor of focusing for that pixel: Strehl ratio times the fraction of the pixel's
        rays onto the clear aperture that get through the lens (1 = perfect focus, nothing
        vignetted). Defocus and aberrations both enter through the Strehl ratio.
    strehl : ndarray (N,)
        Peak far-field intensity of the exit aperture divided by that of the same aperture with
        a perfectly plane wavefront, ``|sum w exp(j phi)|^2 / (sum w)^2`` (Born & Wolf 9.1);
        about ``exp(-(2 pi sigma / lambda)^2)``.
    transmitted_fraction : ndarray (N,)
        Rays aimed uniformly over the back clear aperture that exit the front surface.
    rms_wavefront_error_m : ndarray (N,)
        RMS exit-wavefront error, piston and tilt removed (m).
    defocus_m : ndarray (N,)
        Axial defocus (m): board distance minus the distance behind the back vertex at which a
        plane wave arriving from the pixel's beam direction focuses best (see :func:`best_focus`);
        positive when the pixel sits farther from the lens than that focus.
    focus_offset_m : ndarray (N,)
        Lateral distance in the board plane between the pixel and that best focus (m).
    feed_angle_rad : ndarray (N,)
        Angle at the pixel between the board normal (+z) and the mean direction of its rays that
        pass the lens (rad): where in the patch pattern the lens is seen.
    aperture_solid_angle_sr : ndarray (N,)
        Solid angle (sr) of the part of the clear aperture the pixel's passing rays go through:
        integrate the patch's radiation intensity over it (about ``U(feed_angle) * Omega``) for the
        share of the pixel's power that the lens collects (spill-over is the rest).
    fresnel_transmission : ndarray (N,)
        Mean one-way power transmittance of the pixel's passing rays through the two uncoated
        surfaces (unpolarised Fresnel, see :func:`fresnel_transmission`); not included in
        ``efficiency``.
    wavelength_m : float
        Wavelength used for the Strehl ratio (m).
    feed_q : float or None
        Exponent of the feed's power pattern cos^q θ about the board normal, when the map was traced
        with a feed (then the fields below are set, else None).
    spillover : ndarray (N,)
        Fraction of the feed's radiated power on rays that pass the lens:
        Σ_pass cos^q θ_i dΩ_i · (q + 1)/(2π). The lens's rim lies one sag beyond the back vertex, so
        an on-axis pixel sees it at atan(a / (d + sag)), not atan(a / d).
    taper : ndarray (N,)
        Illumination (taper) efficiency of the exit aperture, vignetted cells counting as dark:
        (Σ_pass √p_i)² / (G Σ_pass p_i) with p_i = cos^q θ_i dΩ_i over the G equal-area aperture cells.
    feed_fresnel : ndarray (N,)
        Feed-power-weighted one-way Fresnel transmittance of the passing rays.
    phase_efficiency : ndarray (N,)
        The amplitude-weighted Strehl ratio: ``aperture_efficiency / (spillover · taper · feed_fresnel)``.
    aperture_efficiency : ndarray (N,)
        Everything between the feed and the far-field peak, relative to the uniform aperture
        (π D/λ)²: |Σ_pass a_i e^{jφ_i}|²_peak / (G · 2π/(q + 1)), a_i = √(p_i T_i)
        (spill-over × taper × Fresnel × phase error × vignetting). The projected aperture cos θ and
        the obliquity factor are the beam model's.
    """

    pixel_xy_m: np.ndarray
    board_distance_m: float
    direction: np.ndarray
    azimuth_rad: np.ndarray
    elevation_rad: np.ndarray
    off_axis_rad: np.ndarray
    efficiency: np.ndarray
    strehl: np.ndarray
    transmitted_fraction: np.ndarray
    rms_wavefront_error_m: np.ndarray
    defocus_m: np.ndarray
    focus_offset_m: np.ndarray
    feed_angle_rad: np.ndarray
    aperture_solid_angle_sr: np.ndarray
    fresnel_transmission: np.ndarray
    wavelength_m: float
    feed_q: float | None = None
    spillover: np.ndarray | None = None
    taper: np.ndarray | None = None
    feed_fresnel: np.ndarray | None = None
    phase_efficiency: np.ndarray | None = None
    aperture_efficiency: np.ndarray | None = None


def trace_from_pixels(geom: LensGeometry, xy_m: np.ndarray, board_distance_m: float,
                      n_rays: int = 300) -> tuple[RayTrace, np.ndarray]:
    """Trace rays from point sources at the pixel centres through the lens (lens frame).

    Rays are aimed at a uniform grid over the back clear aperture (the disc at the rim plane), so
    every ray carries the same share of a uniformly illuminated aperture.

    Parameters
    ----------
    geom : LensGeometry
    xy_m : ndarray, (N, 2)
        Pixel centres (m).
    board_distance_m : float
        Patch-plane distance behind the back vertex (m), > 0.
    n_rays : int
        Approximate rays per pixel.

    Returns
    -------
    trace : RayTrace
        For N*G rays, pixel-major (reshape to (N, G)).
    origins : ndarray, (N*G, 3)
        The pixel source points (m).
    """
    xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
    if xy.ndim != 2 or xy.shape[1] != 2 or not np.all(np.isfinite(xy)):
        raise LensError(f"pixel positions must be a finite (N, 2) array of metres, got shape {xy.shape}",
                        "xy_m", xy.shape, "(N, 2)")
    if not (math.isfinite(board_distance_m) and board_distance_m > 0):
        raise LensError(f"board distance {board_distance_m!r} m: must be > 0 (behind the back vertex)",
                        "board_distance_m", board_distance_m, "> 0")
    grid = _disc_grid(geom.semi_aperture_m, n_rays)
    N, G = xy.shape[0], grid.shape[0]
    src = np.zeros((N, G, 3))
    src[..., :2] = xy[:, None, :]
    src[..., 2] = -board_distance_m
    tgt = np.zeros((N, G, 3))
    tgt[..., :2] = grid[None]
    tgt[..., 2] = geom.rim_plane_back_m
    o = src.reshape(-1, 3)
    return trace(geom, o, (tgt - src).reshape(-1, 3)), o


def pixel_beam_map(geom: LensGeometry, xy_m: np.ndarray, board_distance_m: float,
                   wavelength_m: float | None = None, n_rays: int = 300, feed_q: float | None = None) -> BeamMap:
    """Map pixel positions on a flat board to far-field beam directions and focusing efficiency.

    Each pixel is a point source in the patch plane (TAG frame z = 0, the lens's back vertex at
    z = ``board_distance_m``). Rays to a uniform grid over the clear aperture are traced through
    both surfaces. Each exit ray is a local plane wave leaving the front surface at q_i with the
    phase of its optical path OPL_i (stationary phase), so the far field in direction u is
    ``E(u) = sum_i exp(j k (u.q_i - OPL_i))``. The beam direction is the peak of |E|^2 (found by a
    coarse-to-fine search from the least-squares plane through points of equal optical path on the
    exit wavefront), and the Strehl ratio is that peak over the in-phase value. Then the plane wave
    arriving from the beam direction is traced forward to its best focus, giving the defocus.

    Parameters
    ----------
    geom : LensGeometry
    xy_m : ndarray, (N, 2)
        Pixel centres in the board plane (m), the optical axis at (0, 0).
    board_distance_m : float
        Patch-plane distance behind the back vertex (m).
    wavelength_m : float, optional
        Free-space wavelength for the Strehl ratio (m); default ``geom.wavelength_m``.
    n_rays : int
        Approximate rays per pixel.
    feed_q : float, optional
        The feed's power pattern cos^q θ (about the board normal). With it, each ray also carries
        the feed's amplitude: the beam direction is the peak of the amplitude-weighted far field and
        the map holds each pixel's own spill-over, taper, Fresnel loss and aperture efficiency.

    Returns
    -------
    BeamMap

    Raises
    ------
    LensError
        Bad positions or distance, no wavelength, or a pixel none of whose rays pass the lens.

    References
    ----------
    DragonFly section 4.1 (one-to-one map between far-field directions and pixels); Born & Wolf
    section 9.1 (Strehl ratio).
    """
    lam = wavelength_m if wavelength_m is not None else geom.wavelength_m
    if lam is None or not lam > 0:
        raise LensError("pixel_beam_map needs the free-space wavelength (m) for the Strehl ratio: pass wavelength_m "
                        "or build the geometry with lens_geometry(..., wavelength_m=...)", "wavelength_m", lam, "> 0")
    xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
    tr, src = trace_from_pixels(geom, xy, board_distance_m, n_rays)
    N = xy.shape[0]
    G = tr.valid.size // N
    valid = tr.valid.reshape(N, G)
    nvalid = valid.sum(axis=1)
    if np.any(nvalid < 8):
        bad = int(np.argmax(nvalid < 8))
        raise LensError(f"pixel {bad} at ({xy[bad, 0] * 1e3:.4g}, {xy[bad, 1] * 1e3:.4g}) mm: almost none of its rays pass "
                        f"the {geom.aperture_m * 1e3:.4g} mm lens from {board_distance_m * 1e3:.4g} mm; move it nearer the axis",
                        "xy_m", xy[bad].tolist(), "pixels whose rays reach the lens")
    q = tr.exit_points.reshape(N, G, 3)
    d = tr.exit_directions.reshape(N, G, 3)
    opl = tr.opl_m.reshape(N, G)
    w = valid.astype(float)
    # first guess: least-squares plane through points of equal optical path on the exit wavefront
    L0 = np.nanmax(opl, axis=1, keepdims=True) + geom.center_thickness_m
    wpts = np.where(valid[..., None], q + (L0 - opl)[..., None] * d, 0.0)
    c = np.einsum("ng,ngi->ni", w, wpts) / nvalid[:, None]
    dev = np.where(valid[..., None], wpts - c[:, None, :], 0.0)
    _, vecs = np.linalg.eigh(np.einsum("ngi,ngj->nij", dev, dev))
    n0 = vecs[..., 0] * np.sign(vecs[..., 0][:, 2])[:, None]
    # the beam is the peak of the far field radiated by the exit aperture (stationary-phase rays)
    k = 2.0 * np.pi / lam
    qz, oz = np.where(valid[..., None], q, 0.0), np.where(valid, opl, 0.0)
    u, peak = _far_field_peak(qz, oz, w, n0, k)
    strehl = peak / nvalid.astype(float) ** 2
    resid = oz - np.einsum("ngi,ni->ng", qz, u)
    resid = np.where(valid, resid - np.sum(w * resid, axis=1, keepdims=True) / nvalid[:, None], 0.0)
    sigma = np.sqrt(np.sum(resid**2, axis=1) / nvalid)
    frac = nvalid / G
    # feed direction: mean of the rays leaving the pixel that make it through
    d0 = tr.directions[0].reshape(N, G, 3)
    feed = _unit(np.einsum("ng,ngi->ni", w, np.nan_to_num(d0)))
    feed_angle = np.arccos(np.clip(feed[:, 2], -1, 1))
    # solid angle of the passing rays: each aims at an equal share pi a^2 / G of the back aperture disc
    cos_g = np.nan_to_num(d0[..., 2])
    dist_to_disc = (geom.rim_plane_back_m + board_distance_m) / np.where(cos_g > 0, cos_g, 1.0)
    d_omega = (np.pi * geom.semi_aperture_m**2 / G) * cos_g / dist_to_disc**2
    omega = np.sum(np.where(valid, d_omega, 0.0), axis=1)
    t_ray = np.nan_to_num(fresnel_transmission(tr).reshape(N, G))
    fresnel = np.sum(np.where(valid, t_ray, 0.0), axis=1) / nvalid
    extra = {}
    if feed_q is not None:
        if not (math.isfinite(feed_q) and feed_q >= 0):
            raise LensError(f"feed_q = {feed_q!r}: the feed pattern cos^q needs q >= 0", "feed_q", feed_q, ">= 0")
        p_ray = np.where(valid, np.clip(cos_g, 0.0, None) ** feed_q * d_omega, 0.0)
        p_pass = np.sum(p_ray, axis=1)
        p_feed = 2.0 * np.pi / (feed_q + 1.0)
        amp = np.sqrt(p_ray * np.where(valid, t_ray, 0.0))
        u_w, peak_w = _far_field_peak(qz, oz, amp, u, k)
        u = u_w
        spill = p_pass / p_feed
        taper = np.sum(np.sqrt(p_ray), axis=1) ** 2 / (G * np.maximum(p_pass, 1e-300))
        ffres = np.sum(p_ray * np.where(valid, t_ray, 0.0), axis=1) / np.maximum(p_pass, 1e-300)
        eta = peak_w / (G * p_feed)
        extra = dict(feed_q=float(feed_q), spillover=spill, taper=taper, feed_fresnel=ffres,
                     phase_efficiency=eta / np.maximum(spill * taper * ffres, 1e-300), aperture_efficiency=eta)
    # defocus: where a plane wave arriving from this pixel's beam direction focuses best
    theta = np.arccos(np.clip(u[:, 2], -1, 1))
    phi = np.arctan2(u[:, 1], u[:, 0])
    fp, _, _, _ = best_focus(geom, theta, n_rays=min(n_rays, 300))
    # best_focus works in the x-z plane (phi = 0); rotate the focus to the beam's azimuth
    cphi, sphi = np.cos(phi), np.sin(phi)
    fxy = np.stack([fp[:, 0] * cphi - fp[:, 1] * sphi, fp[:, 0] * sphi + fp[:, 1] * cphi], axis=1)
    defocus = board_distance_m + fp[:, 2]
    offset = np.linalg.norm(xy - fxy, axis=1)
    dz = u[:, 2]
    return BeamMap(pixel_xy_m=xy, board_distance_m=float(board_distance_m), direction=u,
                   azimuth_rad=np.arctan2(u[:, 0], dz), elevation_rad=np.arctan2(u[:, 1], dz),
                   off_axis_rad=theta, efficiency=strehl * frac, strehl=strehl,
                   transmitted_fraction=frac, rms_wavefront_error_m=sigma, defocus_m=defocus,
                   focus_offset_m=offset, feed_angle_rad=feed_angle, aperture_solid_angle_sr=omega,
                   fresnel_transmission=fresnel, wavelength_m=float(lam), **extra)


def _far_field_peak(q: np.ndarray, opl: np.ndarray, w: np.ndarray, n0: np.ndarray,
                    k: float) -> tuple[np.ndarray, np.ndarray]:
    """Direction of peak far-field intensity ``|sum_i w_i exp(j k (u.q_i - OPL_i))|^2``, batched.

    q: (N, G, 3) exit points, opl: (N, G) optical paths from the source, w: (N, G) weights,
    n0: (N, 3) starting directions, k: wavenumber (rad/m). Coarse-to-fine grid search in the
    plane tangent to n0. Returns the unit directions (N, 3) and the peak intensities (N,).
    """
    e1 = np.cross(n0, [0.0, 1.0, 0.0])
    small = np.linalg.norm(e1, axis=1) < 1e-6
    e1[small] = np.cross(n0[small], [1.0, 0.0, 0.0])
    e1 = _unit(e1)
    e2 = np.cross(n0, e1)
    best = n0.copy()
    for half, steps in ((math.radians(24.0), 13), (math.radians(4.0), 9), (math.radians(0.6), 9), (math.radians(0.08), 9)):
        t = np.tan(np.linspace(-half, half, steps))
        A, B = np.meshgrid(t, t, indexing="ij")
        cand = best[:, None, :] + A.reshape(1, -1, 1) * e1[:, None, :] + B.reshape(1, -1, 1) * e2[:, None, :]
        cand = _unit(cand)  # (N, C, 3)
        # batched matmuls and real cos/sin instead of einsum and a complex exp (same sums, ~2x faster)
        phase = k * (np.matmul(cand, q.transpose(0, 2, 1)) - opl[:, None, :])
        wc = w[:, :, None]
        inten = np.matmul(np.cos(phase), wc)[..., 0] ** 2 + np.matmul(np.sin(phase), wc)[..., 0] ** 2
        idx = np.argmax(inten, axis=1)
        best = cand[np.arange(cand.shape[0]), idx]
        e1 = _unit(np.cross(best, e2))
        e2 = np.cross(best, e1)
        peak = inten[np.arange(cand.shape[0]), idx]
    return best, peak
