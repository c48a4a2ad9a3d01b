"""Per-tag state: elevation/velocity tracking, the tag's measured modulation frequency, 3D position.

References
----------
DragonFly paper, section 3 (Figure 4: from the radial phases to the final estimate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .elevation import ElevationConfig, ElevationTracker


@dataclass(frozen=True)
class Geometry:
    """Antenna geometry the position solver needs (m, radar frame).

    Attributes
    ----------
    tx_m : ndarray, shape (n_tx, 3)
        Tx phase centres.
    rx_centroid_m : ndarray, shape (3,)
        Centroid of the Rx array (the azimuth phase reference).
    tx_mid_m : ndarray, shape (3,)
        Midpoint of Tx0 and Tx1 (the elevation reference).
    """

    tx_m: np.ndarray
    rx_centroid_m: np.ndarray
    tx_mid_m: np.ndarray

    @cached_property
    def float_lists(self) -> tuple[list, list, list]:
        """rx_centroid_m, tx_mid_m and tx_m as Python floats (the per-chirp solver's constants)."""
        return ([float(v) for v in self.rx_centroid_m], [float(v) for v in self.tx_mid_m],
                np.asarray(self.tx_m, float).tolist())


def solve_position(range_m: float, u: float, w: float, tx_index: int, geom: Geometry, iterations: int = 4
                   ) -> tuple[float, float, float]:
    """Radar-frame position from the chirp's range, azimuth and elevation direction cosines.

    Solves (|p - tx_k| + |p - c_rx|) / 2 = range, (p_x - c_x) / |p - c_rx| = u and
    (p_z - m_z) / |p - m_tx| = w for p with y > 0 (exact antenna geometry, no far-field origin
    assumption; a few fixed-point iterations).

    Parameters
    ----------
    range_m : float
        Mean of the Tx and Rx-centroid path lengths (m).
    u : float
        x direction cosine seen from the Rx centroid.
    w : float
        z direction cosine (sin elevation) seen from the Tx midpoint.
    tx_index : int
        Tx of the chirp.
    geom : Geometry

    Returns
    -------
    (x, y, z) : floats (m)
    """
    c = geom.rx_centroid_m
    m = geom.tx_mid_m
    tx = geom.tx_m[tx_index if tx_index < len(geom.tx_m) else 0]
    yy = max(1e-6, 1.0 - u * u - w * w)
    px, py, pz = u * range_m + c[0], math.sqrt(yy) * range_m, w * range_m + m[2]
    for _ in range(iterations):
        rc = math.sqrt((px - c[0]) ** 2 + (py - c[1]) ** 2 + (pz - c[2]) ** 2)
        rm = math.sqrt((px - m[0]) ** 2 + (py - m[1]) ** 2 + (pz - m[2]) ** 2)
        px = c[0] + u * rc
        pz = m[2] + w * rm
        rt = math.sqrt((px - tx[0]) ** 2 + (py - tx[1]) ** 2 + (pz - tx[2]) ** 2)
        rc = math.sqrt((px - c[0]) ** 2 + (py - c[1]) ** 2 + (pz - c[2]) ** 2)
        d = 0.5 * (rt + rc)
        dd = 0.5 * ((py - tx[1]) / rt + (py - c[1]) / rc)
        py = max(1e-6, py + (range_m - d) / max(dd, 1e-3))
    return px, py, pz


def solve_positions(range_m: np.ndarray, u: np.ndarray, w: np.ndarray, tx_index: np.ndarray, geom: Geometry,
                    iterations: int = 4) -> np.ndarray:
    """Vectorized :func:`solve_position` for many fixes; returns positions (n, 3) in metres.

    A few fixes (one chirp of a live stream) are solved with Python floats, the same arithmetic in
    the same order (IEEE square roots and products: identical results), which avoids numpy's
    per-call overhead.
    """
    if isinstance(range_m, list) and len(range_m) <= _SCALAR_MAX:  # a live chirp's fixes, as Python lists
        fin = math.isfinite
        if all(fin(a) for a in range_m) and all(fin(a) for a in u) and all(fin(a) for a in w):
            hi = len(geom.tx_m) - 1
            return _solve_positions_scalar([float(a) for a in range_m], [float(a) for a in u], [float(a) for a in w],
                                           [min(max(int(k), 0), hi) for k in tx_index], geom, iterations)
    r = np.asarray(range_m, float)
    u = np.asarray(u, float)
    w = np.asarray(w, float)
    txi = np.clip(np.asarray(tx_index, int), 0, len(geom.tx_m) - 1)
    if r.ndim == 1 and r.size <= _SCALAR_MAX and np.isfinite(r).all() and np.isfinite(u).all() and np.isfinite(w).all():
        return _solve_positions_scalar(r.tolist(), u.tolist(), w.tolist(), txi.tolist(), geom, iterations)
    tx = geom.tx_m[txi]
    c, m = geom.rx_centroid_m, geom.tx_mid_m
    px = u * r + c[0]
    py = np.sqrt(np.maximum(1e-12, 1.0 - u * u - w * w)) * r
    pz = w * r + m[2]
    for _ in range(iterations):
        rc = np.sqrt((px - c[0]) ** 2 + (py - c[1]) ** 2 + (pz - c[2]) ** 2)
        rm = np.sqrt((px - m[0]) ** 2 + (py - m[1]) ** 2 + (pz - m[2]) ** 2)
        px = c[0] + u * rc
        pz = m[2] + w * rm
        rt = np.sqrt((px - tx[:, 0]) ** 2 + (py - tx[:, 1]) ** 2 + (pz - tx[:, 2]) ** 2)
        rc = np.sqrt((px - c[0]) ** 2 + (py - c[1]) ** 2 + (pz - c[2]) ** 2)
        d = 0.5 * (rt + rc)
        dd = 0.5 * ((py - tx[:, 1]) / rt + (py - c[1]) / rc)
        py = np.maximum(1e-6, py + (r - d) / np.maximum(dd, 1e-3))
    return np.stack([px, py, pz], axis=-1)


_SCALAR_MAX = 16  # fixes per call below which the float loop beats numpy


def _solve_positions_scalar(r_l: list, u_l: list, w_l: list, tx_l: list, geom: Geometry, iterations: int) -> np.ndarray:
    """:func:`solve_positions` for finite inputs in Python floats, operation for operation."""
    (c0, c1, c2), (m0, m1, m2), txs = geom.float_lists
    out = []
    sqrt = math.sqrt
    for i, (r, u, w, k) in enumerate(zip(r_l, u_l, w_l, tx_l)):
        t0, t1, t2 = txs[k]
        px = u * r + c0
        q = 1.0 - u * u - w * w
        py = sqrt(q if q > 1e-12 else 1e-12) * r
        pz = w * r + m2
        for _ in range(iterations):
            # numpy's x ** 2 is x * x (libm's pow(x, 2) may differ in the last bit)
            a, b, e = px - c0, py - c1, pz - c2
            rc = sqrt(a * a + b * b + e * e)
            a, b, e = px - m0, py - m1, pz - m2
            rm = sqrt(a * a + b * b + e * e)
            px = c0 + u * rc
            pz = m2 + w * rm
            a, b, e = px - t0, py - t1, pz - t2
            rt = sqrt(a * a + b * b + e * e)
            a, b, e = px - c0, py - c1, pz - c2
            rc = sqrt(a * a + b * b + e * e)
            d = 0.5 * (rt + rc)
            dd = 0.5 * ((py - t1) / rt + (py - c1) / rc)
            py = py + (r - d) / (dd if dd > 1e-3 else 1e-3)
            py = py if py > 1e-6 else 1e-6
        out.append((px, py, pz))
    return np.array(out, dtype=float).reshape(-1, 3)


@dataclass
class TagTracker:
    """State of one tag across chirps.

    Attributes
    ----------
    tag_id : str
        Tag identity (from the frequency plan).
    f_mod_hz : float
        Current estimate of the tag's modulation frequency (Hz); starts at the plan's value.
    elevation : ElevationTracker
        Elevation, radial velocity and Doppler correction.
    n_fixes : int
        Fixes produced so far.
    """

    tag_id: str
    f_mod_hz: float
    elevation: ElevationTracker
    n_fixes: int = 0
    n_detections: int = 0
    pending: dict = field(default_factory=dict)

    def observe_fmod(self, f_mod_meas_hz: float, weight: float = 0.05) -> None:
        """Blend a measured (f_up + f_lo) / 2 into the modulation-frequency estimate (Hz)."""
        self.n_detections += 1
        wgt = max(weight, 1.0 / self.n_detections)
        self.f_mod_hz += wgt * (f_mod_meas_hz - self.f_mod_hz)


def make_elevation_tracker(wavelength_m: float, d_tx_m: float, tx_to_tx_s: float, doppler_s: float,
                           config: ElevationConfig, n_rx: int = 8) -> ElevationTracker:
    """An :class:`ElevationTracker` for one tag (see its parameters)."""
    return ElevationTracker(wavelength_m=wavelength_m, d_tx_m=d_tx_m, tx_to_tx_s=tx_to_tx_s, doppler_s=doppler_s,
                            config=config, n_rx=n_rx)
