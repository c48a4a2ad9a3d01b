"""Measured full-wave corrections of the ray-traced beam model (Meep, docs/fullwave.md).

Pure functions of unit vectors (tag frame) and angles (rad); :mod:`pixel_array.beams` applies them
and re-exports the names.
"""

from __future__ import annotations

import numpy as np


FULLWAVE_BEAM_PULL_PER_RAD2 = 0.22
"""Measured pull of the beams towards the axis, a in δθ = a θ³ (rad⁻²): Meep on the default lens.

Least squares over the 7 distinct pixels (weighted by orbit size) of the ray-traced off-axis angle
minus the full-wave −3 dB beam centre's: 0.217 / 0.228 at 1.5 / 2.0 cells/mm, 0.213 with each
pixel's finest run (2.5 cells/mm for the centre, the two inner orbits and the edge pixel, whose
centres moved < 0.3° from 2.0). Without it the full-wave beams sit 0.7° / 1.8° / 3.9° / 2.7° nearer
the axis than the ray trace at 25° / 28° / 36° (corner pixel) / 38° (edge pixel); with it every
pixel's beam centre is within 1.0° (docs/fullwave.md, ``benchmarks/fullwave_series.py``). The feed
sits 1.6 λ behind the lens, in its near field, where the ray picture is marginal.
"""


def pulled_off_axis_angle(theta_rad, pull_per_rad2: float):
    """θ − a θ³, never below 0: the off-axis angle (rad) after the measured pull (a in rad⁻²)."""
    th = np.asarray(theta_rad, float)
    return np.clip(th - pull_per_rad2 * th**3, 0.0, None)


def pull_to_axis(u: np.ndarray, pull_per_rad2: float) -> np.ndarray:
    """Beam directions moved towards +z by a θ³ (θ each one's off-axis angle, rad), azimuth kept.

    Parameters
    ----------
    u : ndarray (..., 3)
        Unit beam directions (tag frame).
    pull_per_rad2 : float
        a (rad⁻²); 0 leaves the directions unchanged.

    Returns
    -------
    ndarray (..., 3)
        Unit directions with off-axis angle θ − a θ³ (never below 0).
    """
    u = np.asarray(u, float)
    if pull_per_rad2 == 0:
        return u
    th = np.arccos(np.clip(u[..., 2], -1.0, 1.0))
    th2 = pulled_off_axis_angle(th, pull_per_rad2)
    rho = np.hypot(u[..., 0], u[..., 1])
    scale = np.where(rho > 1e-15, np.sin(th2) / np.where(rho > 1e-15, rho, 1.0), 0.0)
    return np.stack([u[..., 0] * scale, u[..., 1] * scale, np.cos(th2)], axis=-1)
