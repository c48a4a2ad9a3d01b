"""Antenna-layout geometry of the DragonFly pipeline: which Tx give elevation, how the Rx measure
azimuth, and the virtual-array (TDM MIMO) azimuth with the Doppler-induced TDM phase removed.

The per-chirp radial phase theta_k = (phase_up - phase_lo) / 2 of a tag (:mod:`localizer.spectrum`)
is the round-trip propagation phase through the chirp's Tx j and the Rx centroid c:

    theta_k = 2 pi (|p - tx_j| + |p - c|) / lambda_c   (mod pi),

so Tx at different places put different phases on the same tag. The elevation tracker
(:mod:`localizer.elevation`) models theta_k = rho + role_k E with role 0 (the lower Tx) or 1 (the
upper Tx, d_TX above) and E = -2 pi d_TX sin(Phi) / lambda_c (paper eq. 7-10). Any layout is brought
to that model by :class:`ArrayGeometry`:

* **Tx order**: the role follows the Tx *height*, not its index, so a capture listing the upper
  Tx first tracks as one listing it second.
* **Tx offsets in x (and y)**: each Tx's theta is moved to the reference column (x_ref, y_ref) of
  the lowest Tx by the exact path difference |p^ - tx_j| - |p^ - tx_j'| (tx_j' = tx_j moved to the
  reference column) at the tag's current position estimate p^ (:meth:`TagArrayState.tx_phase`).
  What is left between the two heights is the purely vertical E of the model.
* **Two or three Tx**: Tx at the same height share a role. Elevation needs exactly two heights and
  a schedule whose chirps alternate between them at a uniform chirp period (the built-in TI
  profiles fire Tx0, Tx1 (elevated), Tx2, Tx1); otherwise elevation is not measured (NaN).
* **Rx positions**: the Rx must lie on one line in the x-z plane, not vertical; the spectrum's
  angle search runs on the coordinate along that line, which measures the direction cosine
  a . p / |p| along the line's unit vector a = (a_x, 0, a_z), so u = (u_axis - a_z w) / a_x once the
  elevation w is known (:meth:`ArrayGeometry.u_from_axis`).
* **Virtual array**: Tx at the same height but different x (Tx0 and Tx2 of an AWR1843BOOST /
  IWR6843ISK, Tx0 and Tx1 of an IWR1642BOOST) form TI's virtual array with the Rx. The phase
  between two such chirps, after the motion phase 4 pi v dt / lambda_c (the Doppler-induced TDM
  phase, from the radial filter's velocity) is removed, is -2 pi D u / lambda_c for their x
  separation D: an azimuth over the full virtual aperture (:meth:`TagArrayState.pair_u`), combined
  with the chirp's own Rx-array azimuth by inverse variance (:func:`combine_u`).

Pure functions and small per-tag state; no I/O.

References
----------
DragonFly paper, section 3 (eq. 3, 7-10). TI, "MIMO Radar", SWRA554 (TDM-MIMO virtual array and
the Doppler-induced phase of TDM chirps that must be compensated before angle estimation).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import LocalizerError

HEIGHT_TOL_M = 1e-6
"""Tx whose heights differ by less than this share an elevation role (m)."""


@dataclass(frozen=True)
class ArrayGeometry:
    """The layout facts the pipeline needs, from a profile's antenna positions.

    Attributes
    ----------
    wavelength_m : float
        lambda_c (m).
    tx_m : ndarray, shape (n_tx, 3)
        Tx phase centres (m), as stored.
    rx_centroid_m : ndarray, shape (3,)
        Rx centroid (azimuth phase reference).
    rx_axis : ndarray, shape (3,)
        Unit vector (a_x, 0, a_z) of the Rx line, a_x > 0.
    rx_coord_m : ndarray, shape (n_rx,)
        Rx coordinates along the axis, relative to the centroid (m): the angle search's "x".
    tx_role : ndarray of int, shape (n_tx,)
        0 for the lower height, 1 for the upper one (elevation roles of the tracker).
    d_tx_m : float
        Height of the upper Tx row above the lower one (m); 0 if elevation is not measured.
    ref_m : ndarray, shape (3,)
        Reference column (x_ref, y_ref) and mid height of the elevation baseline (m).
    elevation_reason : str
        Why elevation is not measured ('' if it is).
    """

    wavelength_m: float
    tx_m: np.ndarray
    rx_centroid_m: np.ndarray
    rx_axis: np.ndarray
    rx_coord_m: np.ndarray
    tx_role: np.ndarray
    d_tx_m: float
    ref_m: np.ndarray
    elevation_reason: str = ""

    @property
    def n_tx(self) -> int:
        """Number of Tx."""
        return len(self.tx_m)

    @property
    def has_elevation(self) -> bool:
        """True if the layout and schedule measure elevation."""
        return self.d_tx_m > 0

    def u_from_axis(self, u_axis: np.ndarray, w: np.ndarray) -> np.ndarray:
        """x direction cosine from the direction cosine along the Rx axis and sin(elevation) w."""
        a = self.rx_axis
        return (np.asarray(u_axis, float) - a[2] * np.asarray(w, float)) / a[0]

    def tx_column_m(self, tx: int) -> np.ndarray:
        """Tx ``tx`` moved to the reference column (x_ref, y_ref), keeping its height (m)."""
        t = self.tx_m[tx]
        return np.array([self.ref_m[0], self.ref_m[1], t[2]])

    def pair_separation_m(self, tx_a: int, tx_b: int) -> float:
        """x separation tx_a - tx_b of two Tx of the same role (m); 0 if roles differ."""
        if self.tx_role[tx_a] != self.tx_role[tx_b]:
            return 0.0
        return float(self.tx_m[tx_a][0] - self.tx_m[tx_b][0])

    @cached_property
    def pair_separations_m(self) -> tuple[tuple[float, ...], ...]:
        """:meth:`pair_separation_m` of every (tx_a, tx_b), as Python floats (m; for the per-chirp path)."""
        return tuple(tuple(self.pair_separation_m(a, b) for b in range(self.n_tx)) for a in range(self.n_tx))

    @cached_property
    def tx_moved(self) -> tuple[bool, ...]:
        """Per Tx: whether it sits off the reference column (:meth:`TagArrayState.tx_phase` is 0 where not)."""
        out = []
        for k in range(self.n_tx):
            t, tc = self.tx_m[k], self.tx_column_m(k)
            out.append(not (abs(t[0] - tc[0]) < 1e-12 and abs(t[1] - tc[1]) < 1e-12))
        return tuple(out)


def _alternates(schedule: tuple[int, ...], role: np.ndarray) -> bool:
    """True if the active slots are uniformly spaced and their roles alternate 0/1."""
    slots = [(i, t) for i, t in enumerate(schedule) if t >= 0]
    if len(slots) < 2 or len(slots) % 2:
        return False
    idx = np.array([i for i, _ in slots])
    gaps = np.diff(np.concatenate([idx, [idx[0] + len(schedule)]]))
    if np.any(gaps != gaps[0]):
        return False
    roles = [int(role[t]) if t < len(role) else -1 for _, t in slots]
    return all(roles[k] != roles[(k + 1) % len(roles)] for k in range(len(roles)))


def array_geometry(tx_positions_m: np.ndarray, rx_positions_m: np.ndarray, wavelength_m: float,
                   tx_schedule: tuple[int, ...] = (0, 1), name: str = "radar", warn: bool = True) -> ArrayGeometry:
    """The :class:`ArrayGeometry` of a layout and a TDM schedule.

    Parameters
    ----------
    tx_positions_m, rx_positions_m : array_like, shape (n_tx, 3), (n_rx, 3)
        Antenna phase centres (m), radar frame.
    wavelength_m : float
        lambda_c (m).
    tx_schedule : tuple of int
        The profile's Tx per chirp slot (-1 idle).
    name : str
        Profile name for messages.
    warn : bool
        Warn when elevation cannot be measured although the layout has Tx at two heights.

    Raises
    ------
    LocalizerError
        For Rx that do not span a line in the x-z plane, or a vertical Rx line.
    """
    tx = np.asarray(tx_positions_m, float).reshape(-1, 3)
    rx = np.asarray(rx_positions_m, float).reshape(-1, 3)
    c = rx.mean(axis=0)
    rel = rx - c
    # principal axis of the Rx in the x-z plane (y offsets are common path, not angle)
    xz = rel[:, [0, 2]]
    if rx.shape[0] < 2 or not np.any(np.abs(xz) > 1e-9):
        raise LocalizerError(f"profile {name!r}: rx_positions_m {rx.tolist()} do not span a line; allowed: >= 2 Rx "
                             "along a line in the x-z plane (azimuth)")
    _, s, vt = np.linalg.svd(xz, full_matrices=False)
    ax, az = vt[0]
    if ax < 0:
        ax, az = -ax, -az
    if abs(ax) < 0.5:
        raise LocalizerError(f"profile {name!r}: the Rx line points along (x, z) = ({ax:.3f}, {az:.3f}); allowed: "
                             "a line within 60 deg of the x axis (the Rx measure azimuth)")
    axis = np.array([ax, 0.0, az])
    coord = xz @ np.array([ax, az])
    off = float(np.max(np.abs(xz @ np.array([-az, ax]))))
    if off > wavelength_m / 50:
        warnings.warn(f"profile {name!r}: Rx deviate up to {off * 1e3:.3g} mm from one line; the azimuth is "
                      "estimated along their principal axis (deviations bias it)")
    heights = np.unique(np.round(tx[:, 2] / HEIGHT_TOL_M) * HEIGHT_TOL_M) if len(tx) else np.zeros(1)
    z_lo = float(tx[:, 2].min()) if len(tx) else 0.0
    role = (tx[:, 2] > z_lo + HEIGHT_TOL_M).astype(int)
    lower = int(np.nonzero(role == 0)[0][0])
    d_tx, reason = 0.0, ""
    if len(heights) == 2:
        d_tx = float(tx[:, 2].max() - tx[:, 2].min())
        if not _alternates(tuple(tx_schedule), role):
            reason = (f"its tx_schedule {tuple(tx_schedule)} does not alternate between the two Tx heights "
                      f"(roles {role.tolist()}) at a uniform chirp period")
            d_tx = 0.0
    elif len(heights) > 2:
        reason = f"its Tx sit at {len(heights)} heights {heights.tolist()}; allowed: two"
    else:
        reason = "all its Tx sit at one height"
    if reason and warn and len(heights) > 1:
        warnings.warn(f"profile {name!r}: elevation is not measured (reported as NaN): {reason}")
    ref = np.array([tx[lower, 0], tx[lower, 1], z_lo + 0.5 * d_tx])
    return ArrayGeometry(wavelength_m=float(wavelength_m), tx_m=tx, rx_centroid_m=c, rx_axis=axis, rx_coord_m=coord,
                         tx_role=role, d_tx_m=d_tx, ref_m=ref, elevation_reason=reason)


def profile_geometry(profile, wavelength_m: float, warn: bool = True) -> ArrayGeometry:
    """:func:`array_geometry` of a :class:`firmware_config.radar.RadarProfile`."""
    return array_geometry(profile.tx_array(), profile.rx_array(), wavelength_m, tuple(profile.tx_schedule),
                          profile.name, warn)


def rx_u_variance_weight(geom: ArrayGeometry) -> float:
    """Relative information of the chirp's Rx-array azimuth, 4 sum(s_n^2) (m^2).

    With per-channel phase variance 1 / (2 rho^2) per sideband, the two sidebands' direction
    cosine has variance (lambda / 2 pi)^2 / (4 rho^2 sum s_n^2); a Tx-pair phase difference
    (:meth:`TagArrayState.pair_u`) over separation D has (lambda / 2 pi D)^2 / (2 rho^2 n_rx)
    (theta averages both sidebands over n_rx channels, differenced over two chirps). Weights
    4 sum s^2 and 2 n_rx D^2 combine them by inverse variance.
    """
    return 4.0 * float(np.sum(geom.rx_coord_m ** 2))


def combine_u(u_rx: float, u_pair: float, geom: ArrayGeometry, separation_m: float) -> float:
    """Inverse-variance combination of the Rx-array and the Tx-pair direction cosines."""
    wr = rx_u_variance_weight(geom)
    wp = 2.0 * len(geom.rx_coord_m) * separation_m ** 2
    return (wr * u_rx + wp * u_pair) / (wr + wp)


def combine_u_sigma_factor(geom: ArrayGeometry, separation_m: float) -> float:
    """σ of :func:`combine_u`'s estimate relative to the Rx-array estimate's σ (dimensionless, ≤ 1).

    The weights are inverse variances up to one common factor (:func:`rx_u_variance_weight`), so
    σ_comb² = 1 / (1/σ_rx² + 1/σ_pair²) = σ_rx² w_r / (w_r + w_p), with w_p = 2 n_rx D². For the
    AWR1843BOOST's Tx0/Tx2 pair (D = 2λ, 4 Rx at λ/2: w_r = 5 λ², w_p = 32 λ²) this is sqrt(5/37) = 0.368.
    """
    wr = rx_u_variance_weight(geom)
    wp = 2.0 * len(geom.rx_coord_m) * separation_m ** 2
    return math.sqrt(wr / (wr + wp))


@dataclass
class TagArrayState:
    """Per-tag state of the layout corrections (smoothed direction, last chirp per Tx).

    Attributes
    ----------
    u : float or None
        Smoothed x direction cosine (None before the first chirp).
    w : float
        Last sin(elevation) (0 until measured).
    last : dict
        Tx -> (t_s, corrected theta) of the tag's last fix on that Tx.
    gain : float
        Smoothing weight of each new direction estimate.
    """

    u: float | None = None
    w: float = 0.0
    last: dict = field(default_factory=dict)
    gain: float = 0.2

    def observe_u(self, u: float, gain: float | None = None) -> None:
        """Blend a direction-cosine estimate into the smoothed one."""
        if not math.isfinite(u):
            return
        g = self.gain if gain is None else gain
        self.u = u if self.u is None else self.u + g * (u - self.u)

    def tx_phase(self, geom: ArrayGeometry, tx: int, range_m: float) -> float:
        """Phase moving chirp ``tx``'s theta to the reference column, 2 pi (|p^ - tx| - |p^ - tx'|) / lambda_c.

        Subtract it from theta. p^ is the tag at ``range_m`` in the smoothed direction (u, w).
        """
        if tx >= geom.n_tx or not geom.tx_moved[tx]:
            return 0.0
        t = geom.tx_m[tx]
        tc = geom.tx_column_m(tx)
        u = 0.0 if self.u is None else self.u
        w = self.w
        v = math.sqrt(max(1e-6, 1.0 - u * u - w * w))
        r = max(range_m, 0.05)
        p = geom.rx_centroid_m + r * np.array([u, v, w])
        return 2 * math.pi * (float(np.linalg.norm(p - t)) - float(np.linalg.norm(p - tc))) / geom.wavelength_m

    def pair_u(self, geom: ArrayGeometry, tx: int, t_s: float, theta: float, velocity_mps: float,
               max_dt_s: float, range_m: float) -> tuple[float, float] | None:
        """Virtual-array direction cosine from this chirp and the last one on a same-height Tx at another x.

        Parameters
        ----------
        geom : ArrayGeometry
        tx : int
            This chirp's Tx.
        t_s : float
            Its time (s).
        theta : float
            Its radial phase before :meth:`tx_phase` (Tx calibration removed) (rad, mod pi).
        velocity_mps : float
            Radial velocity between the two chirps (m/s): the Doppler-induced TDM phase
            4 pi v dt / lambda_c is removed.
        max_dt_s : float
            Oldest partner chirp used (s).
        range_m : float
            Range of the tag (m), for the exact path differences.

        Returns
        -------
        (u_pair, separation_m) or None
            None without a partner (or before a direction is known).
        """
        if self.u is None or not math.isfinite(velocity_mps):
            return None
        best = None
        seps = geom.pair_separations_m[tx]
        for k, (tk, thk) in self.last.items():
            d = seps[k]
            if k == tx or abs(d) < 1e-9 or not (0 < t_s - tk <= max_dt_s):
                continue
            if best is None or tk > best[0]:
                best = (k, tk, thk, d)
        if best is None:
            return None
        k, tk, thk, d = best
        motion = 4 * math.pi * velocity_mps * (t_s - tk) / geom.wavelength_m
        kw = 2 * math.pi / geom.wavelength_m
        # both chirps moved to the reference column at the smoothed direction: what is left after the
        # motion is -k d (u - u_s) to first order (mod pi)
        resid = (theta - self.tx_phase(geom, tx, range_m)) - (thk - self.tx_phase(geom, k, range_m)) - motion
        resid = (resid + math.pi / 2) % math.pi - math.pi / 2
        return self.u - resid / (kw * d), d
