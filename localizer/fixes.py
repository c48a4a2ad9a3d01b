"""The fix stage of :class:`localizer.pipeline.Localizer` in Python: the reference, and the live path's.

From the elevation trackers' outputs and the measurements held for them: the x direction cosine
(the Rx-axis estimate corrected for elevation, combined with the virtual-array estimate where the
layout has one, :mod:`localizer.array_geometry`), the position (:func:`localizer.tracker.solve_positions`)
and the :class:`~localizer.pipeline.Fix` objects with their angles and sigmas. Blocks of chirps run
the same operations compiled (:func:`localizer.track_kernels.fix_columns`, via :mod:`localizer.track_batch`).

References
----------
DragonFly paper, section 3 (Figure 4: from the radial phases to the final estimate).
"""

from __future__ import annotations

import math

import numpy as np

from .array_geometry import combine_u, combine_u_sigma_factor
from .pipeline import Fix
from .tracker import solve_positions


def make_fixes(loc, outs: list) -> list[Fix]:
    """Fixes from elevation-tracker outputs: positions solved for all at once."""
    if not outs:
        return []
    rows = [(tr, o, tr.pending.pop(o.index)) for tr, o in outs]
    if len(rows) <= 16:  # a live chirp: the same operations in Python floats
        el_ok = loc.d_tx != 0.0
        known_l = [math.isfinite(o.sin_elevation) and el_ok for _, o, _ in rows]
        w_l = [min(max(o.sin_elevation if kn else 0.0, -0.999), 0.999) for kn, (_, o, _) in zip(known_l, rows)]
        u_fix, sig_f = virtual_azimuth(loc, rows, w_l)
        pos = solve_positions([o.range_m for _, o, _ in rows], u_fix.tolist(), w_l, [p.tx for _, _, p in rows],
                              loc.geom)
        return fixes_scalar(loc, rows, pos.tolist(), known_l, sig_f.tolist())
    sin_el = np.array([o.sin_elevation for _, o, _ in rows])
    known = np.isfinite(sin_el) & (loc.d_tx != 0.0)
    w = np.clip(np.where(known, sin_el, 0.0), -0.999, 0.999)
    u_fix, sig_f = virtual_azimuth(loc, rows, w)
    pos = solve_positions(np.array([o.range_m for _, o, _ in rows]), u_fix, w,
                          np.array([p.tx for _, _, p in rows]), loc.geom)
    r = np.linalg.norm(pos, axis=1)
    az = np.degrees(np.arctan2(pos[:, 0], pos[:, 1]))
    # elevation the layout does not measure is reported as NaN (the position assumes 0)
    el = np.where(known, np.degrees(np.arcsin(np.clip(pos[:, 2] / r, -1, 1))), np.nan)
    z = np.where(known, pos[:, 2], np.nan)
    cos_az = np.cos(np.radians(az))
    cos_el = np.cos(np.radians(np.where(known, el, 0.0)))
    sig_sin = np.array([o.sigma_sin_elevation for _, o, _ in rows])
    sig_el = np.degrees(sig_sin / np.maximum(cos_el, 1e-6))
    sig_az = np.degrees(np.array([p.sigma_u for _, _, p in rows]) * sig_f / np.maximum(cos_az * cos_el, 1e-6))
    fixes = []
    for i, (tr, o, p) in enumerate(rows):
        tr.n_fixes += 1
        truth = p.truth_m
        fixes.append(Fix(t_s=p.t_s, tag=tr.tag_id, range_m=float(r[i]), azimuth_deg=float(az[i]),
                         elevation_deg=float(el[i]), x_m=float(pos[i, 0]), y_m=float(pos[i, 1]), z_m=float(z[i]),
                         snr_db=p.snr_db, radial_velocity_mps=o.radial_velocity_mps, tx_index=p.tx,
                         chirp_index=o.index, exception=o.exception, f_mod_hz=p.f_mod_hz,
                         range_chirp_m=o.range_chirp_m, truth_x_m=truth[0], truth_y_m=truth[1], truth_z_m=truth[2],
                         sigma_range_m=p.sigma_range_m, sigma_azimuth_deg=float(sig_az[i]),
                         sigma_elevation_deg=float(sig_el[i]) if known[i] else math.nan))
    fixes.sort(key=lambda f: (f.t_s, f.chirp_index))
    return fixes



def virtual_azimuth(loc, rows: list, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x direction cosine of each fix: the Rx-axis estimate corrected for elevation, combined with the
    virtual-array (Tx-pair) estimate where the layout has one (:mod:`localizer.array_geometry`), and the
    factor its σ_u is of the Rx-array σ_u (:func:`combine_u_sigma_factor`; 1 without a pair)."""
    geo = loc.array
    u_out, sig_f = np.empty(len(rows)), np.ones(len(rows))  # sig_f: σ_u of the combination / σ_u of the Rx array
    for i, (tr, o, p) in enumerate(rows):
        t, tx, u_axis, theta, ti = p.t_s, p.tx, p.u_axis, p.theta, p.tag_index
        st = loc.tag_array[ti]
        u = loc._u_from_axis(u_axis, float(w[i]))
        pair = st.pair_u(geo, tx, t, theta, o.radial_velocity_mps, loc.pair_dt_s, o.range_m)
        if pair is not None:
            u = combine_u(u, pair[0], geo, pair[1])
            sig_f[i] = combine_u_sigma_factor(geo, pair[1])
        st.last[tx] = (t, theta)
        st.observe_u(u)
        st.w = float(w[i])
        u_out[i] = u
    return u_out, sig_f



def fixes_scalar(loc, rows: list, pos: list, known: list, sig_f: list) -> list[Fix]:
    """The tail of :meth:`_make_fixes` for a few fixes (the live path), in Python floats, operation for operation."""
    fixes = []
    deg, rad = 180.0 / math.pi, math.pi / 180.0  # numpy's degrees and radians
    for i, (tr, o, p) in enumerate(rows):
        tr.n_fixes += 1
        x, y, z0 = pos[i]
        r = math.sqrt(x * x + y * y + z0 * z0)
        az = math.atan2(x, y) * deg
        kn = known[i]
        el = math.asin(min(max(z0 / r, -1.0), 1.0)) * deg if kn else math.nan
        cos_az = math.cos(az * rad)
        cos_el = math.cos((el if kn else 0.0) * rad)
        sig_el = (o.sigma_sin_elevation / max(cos_el, 1e-6)) * deg
        sig_az = (p.sigma_u * sig_f[i] / max(cos_az * cos_el, 1e-6)) * deg
        truth = p.truth_m
        fixes.append(Fix(t_s=p.t_s, tag=tr.tag_id, range_m=r, azimuth_deg=az, elevation_deg=el, x_m=x, y_m=y,
                         z_m=z0 if kn else math.nan, snr_db=p.snr_db, radial_velocity_mps=o.radial_velocity_mps,
                         tx_index=p.tx, chirp_index=o.index, exception=o.exception, f_mod_hz=p.f_mod_hz,
                         range_chirp_m=o.range_chirp_m, truth_x_m=truth[0], truth_y_m=truth[1], truth_z_m=truth[2],
                         sigma_range_m=p.sigma_range_m, sigma_azimuth_deg=sig_az,
                         sigma_elevation_deg=sig_el if kn else math.nan))
    fixes.sort(key=lambda f: (f.t_s, f.chirp_index))
    return fixes

