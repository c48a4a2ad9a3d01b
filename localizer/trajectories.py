"""Tag trajectories and attitude for the simulator's scenarios (SI units, radar frame).

Small frozen dataclasses with ``state(t_s) -> (pos_m (n, 3), vel_mps (n, 3))``, evaluated in closed
form (no integration), in the radar frame: x right, y boresight, z up. Split from
:mod:`localizer.scenarios`, which re-exports every name here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


Vec3 = tuple[float, float, float]


class Trajectory(Protocol):
    """Anything with ``state(t_s) -> (pos_m (n, 3), vel_mps (n, 3))``."""

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - protocol
        ...


def _t(t_s: Any) -> np.ndarray:
    return np.atleast_1d(np.asarray(t_s, dtype=np.float64))


def spherical_to_cartesian(range_m: float, azimuth_deg: float, elevation_deg: float) -> Vec3:
    """Radar-frame position of a point at a range, azimuth and elevation.

    Parameters
    ----------
    range_m : float
        Distance from the origin (m).
    azimuth_deg : float
        Azimuth, positive towards +x (deg).
    elevation_deg : float
        Elevation, positive up (deg).

    Returns
    -------
    (x, y, z) : tuple of float
        Position (m): x = R cos(el) sin(az), y = R cos(el) cos(az), z = R sin(el).
    """
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    return (range_m * math.cos(el) * math.sin(az), range_m * math.cos(el) * math.cos(az), range_m * math.sin(el))


@dataclass(frozen=True)
class Static:
    """A point at rest at ``position_m`` (m)."""

    position_m: Vec3

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = _t(t_s)
        p = np.broadcast_to(np.asarray(self.position_m, float), (t.size, 3)).copy()
        return p, np.zeros_like(p)


@dataclass(frozen=True)
class ConstantVelocity:
    """p(t) = start_m + velocity_mps (t - t0_s)  (m, m/s, s)."""

    start_m: Vec3
    velocity_mps: Vec3
    t0_s: float = 0.0

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = _t(t_s)[:, None] - self.t0_s
        v = np.asarray(self.velocity_mps, float)
        return np.asarray(self.start_m, float) + v * t, np.broadcast_to(v, (t.shape[0], 3)).copy()


@dataclass(frozen=True)
class ConstantAcceleration:
    """p(t) = start + v0 (t - t0) + a (t - t0)^2 / 2  (m, m/s, m/s^2) — the paper's ramp (section 7.2)."""

    start_m: Vec3
    velocity_mps: Vec3
    acceleration_mps2: Vec3
    t0_s: float = 0.0

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = _t(t_s)[:, None] - self.t0_s
        v0, a = np.asarray(self.velocity_mps, float), np.asarray(self.acceleration_mps2, float)
        return np.asarray(self.start_m, float) + v0 * t + 0.5 * a * t * t, v0 + a * t


@dataclass(frozen=True)
class SumOfSines:
    """A smooth bounded 3D path: p(t) = centre + sum_k A_k sin(2 pi f_k t + phi_k) per axis.

    Parameters
    ----------
    center_m : (x, y, z)
        Mean position (m).
    amplitudes_m, freqs_hz, phases_rad : tuple of 3 tuples
        Per axis (x, y, z), the components' amplitudes (m), frequencies (Hz) and phases (rad).
    """

    center_m: Vec3
    amplitudes_m: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    freqs_hz: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    phases_rad: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = _t(t_s)
        p = np.empty((t.size, 3))
        v = np.empty((t.size, 3))
        for ax in range(3):
            a = np.asarray(self.amplitudes_m[ax], float)
            w = 2 * np.pi * np.asarray(self.freqs_hz[ax], float)
            ph = np.asarray(self.phases_rad[ax], float)
            arg = np.outer(t, w) + ph
            p[:, ax] = self.center_m[ax] + np.einsum("tk,k->t", np.sin(arg), a)   # einsum: no BLAS threads
            v[:, ax] = np.einsum("tk,k->t", np.cos(arg), a * w)
        return p, v

    def acceleration(self, t_s: np.ndarray) -> np.ndarray:
        """Acceleration (m/s^2), shape (n, 3)."""
        t = _t(t_s)
        acc = np.empty((t.size, 3))
        for ax in range(3):
            a = np.asarray(self.amplitudes_m[ax], float)
            w = 2 * np.pi * np.asarray(self.freqs_hz[ax], float)
            acc[:, ax] = -np.einsum("tk,k->t", np.sin(np.outer(t, w) + np.asarray(self.phases_rad[ax], float)), a * w * w)
        return acc


@dataclass(frozen=True)
class Vibrating:
    """A base trajectory plus a sinusoidal vibration ``amplitude_m`` (per axis, m) at ``freq_hz``."""

    base: Any
    amplitude_m: Vec3
    freq_hz: float
    phase_rad: float = 0.0

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = _t(t_s)
        p, v = self.base.state(t)
        w = 2 * np.pi * self.freq_hz
        a = np.asarray(self.amplitude_m, float)
        arg = (w * t + self.phase_rad)[:, None]
        return p + a * np.sin(arg), v + a * w * np.cos(arg)


@dataclass(frozen=True)
class TiltAttitude:
    """A multirotor's attitude from its flight: it tilts to accelerate (hover thrust along −g).

    The drone faces the radar (tag on its front, line of sight ≈ the y axis): a lateral acceleration
    a_x rolls it about the line of sight, ψ = atan(a_x / (g + a_z)); a forward acceleration a_y pitches
    its nose and the tag's boresight, θ = atan(a_y / (g + a_z)); ``roll_bias_rad`` adds a fixed roll
    (a tag mounted askew). ``base`` must give ``acceleration(t)`` (m/s²), as :class:`SumOfSines` (:func:`random_flight`).
    """

    base: Any
    roll_bias_rad: float = 0.0
    g_mps2: float = 9.80665

    def __call__(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        acc = np.atleast_2d(self.base.acceleration(_t(t_s)))
        up = self.g_mps2 + acc[:, 2]
        return np.arctan2(acc[:, 0], up) + self.roll_bias_rad, np.arctan2(acc[:, 1], up)


@dataclass(frozen=True)
class Offset:
    """A base trajectory shifted by a fixed ``offset_m`` (m), e.g. a drone's body next to its tag."""

    base: Any
    offset_m: Vec3

    def state(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, v = self.base.state(t_s)
        return p + np.asarray(self.offset_m, float), v
