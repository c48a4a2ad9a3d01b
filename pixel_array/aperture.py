"""Circular-aperture maths of the lens tag: parabolic-on-pedestal pattern, taper, spill-over, feed edge.

Pure functions of dimensionless arguments or SI lengths (m) and angles (rad); the beam model in
:mod:`pixel_array.beams` builds on them (and re-exports them).

References
----------
.. [Balanis] C. A. Balanis, *Antenna Theory*, 4th ed., section 12.7 (circular apertures: uniform
   HPBW 1.029 λ/D, first null 1.22 λ/D) and section 15.4 (aperture, taper and spillover efficiency).
.. [Stutzman] W. L. Stutzman, G. A. Thiele, *Antenna Theory and Design*, 3rd ed., section 7.6
   (parabolic-on-pedestal circular aperture: pattern and taper efficiency).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special

from .errors import ArrayError


def _lambda1(x: np.ndarray) -> np.ndarray:
    """Λ1(x) = 2 J1(x)/x, Λ1(0) = 1."""
    x = np.abs(np.asarray(x, float))
    small = x < 1e-6
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x**2 / 8, 2 * special.j1(xs) / xs)


def _lambda2(x: np.ndarray) -> np.ndarray:
    """Λ2(x) = 8 J2(x)/x², Λ2(0) = 1.

    J2 from the recurrence J2(x) = 2 J1(x)/x − J0(x) (Abramowitz & Stegun 9.1.27; the order-0/1
    Bessel routines are ~20x faster than ``scipy.special.jv(2, x)``); below x = 0.1, where the
    recurrence cancels, the power series 1 − x²/12 + x⁴/384 − x⁶/23040 (A&S 9.1.10; next term
    < 5e-15 there).
    """
    x = np.abs(np.asarray(x, float))
    small = x < 0.1
    xs = np.where(small, 1.0, x)
    x2 = x * x
    series = 1.0 - x2 / 12 + x2 * x2 / 384 - x2 * x2 * x2 / 23040
    return np.where(small, series, 8 * (2 * special.j1(xs) / xs - special.j0(xs)) / (xs * xs))


def aperture_pattern(x, edge_illumination: float = 1.0) -> np.ndarray:
    """Normalised far-field amplitude of a circular aperture with parabolic-on-pedestal illumination.

    Illumination E(ρ) = C + (1 − C)(1 − ρ²) over ρ = r/a ∈ [0, 1]; pattern
    F(x) = [C Λ1(x)/2 + (1 − C) Λ2(x)/4] / [C/2 + (1 − C)/4], F(0) = 1 (Stutzman section 7.6).

    Parameters
    ----------
    x : array_like
        k a sin ψ: aperture radius a (m) times wavenumber k (rad/m) times the sine of the angle ψ
        from the beam peak (or the transverse direction-cosine distance).
    edge_illumination : float
        Edge amplitude C relative to the centre, 0..1; 1 is the uniform aperture (Airy pattern).

    Returns
    -------
    ndarray
        Amplitude pattern (real, may be negative in sidelobes); the power pattern is its square.
    """
    c = float(edge_illumination)
    if not 0.0 <= c <= 1.0:
        raise ArrayError(f"edge_illumination = {c}; allowed: 0..1 (amplitude at the aperture edge)")
    if c == 1.0:
        return _lambda1(x)
    return (c * _lambda1(x) / 2 + (1 - c) * _lambda2(x) / 4) / (c / 2 + (1 - c) / 4)


def taper_efficiency(edge_illumination: float) -> float:
    """Taper (illumination) efficiency of the parabolic-on-pedestal aperture with edge amplitude C.

    η_t = |∫E dA|² / (A ∫|E|² dA) = (C/2 + (1−C)/4)² / (½ [C²/2 + C(1−C)/2 + (1−C)²/6]);
    1 for C = 1, 0.75 for C = 0.

    Parameters
    ----------
    edge_illumination : float
        Edge amplitude C, 0..1.

    Returns
    -------
    float
    """
    c = float(edge_illumination)
    num = (c / 2 + (1 - c) / 4) ** 2
    den = 0.5 * (c**2 / 2 + c * (1 - c) / 2 + (1 - c) ** 2 / 6)
    return num / den


def feed_edge_angle(aperture_m: float, distance_m: float, sag_m: float = 0.0) -> float:
    """Half angle (rad) the lens's clear-aperture rim subtends at a pixel on axis.

    The rim of a convex back surface lies one sag beyond the back vertex: with the board
    ``distance_m`` from the back vertex the rim is ``distance_m + sag_m`` away, so the half angle is
    atan(D/2 ÷ (d + sag)) — 42.0° for the default lens (24.5 mm over 20 + 7.24 mm), not the 50.8° of
    atan(D/2 ÷ d).
    """
    return math.atan2(aperture_m / 2, distance_m + sag_m)


def feed_edge_illumination(feed_q: float, edge_angle_rad: float) -> float:
    """Edge amplitude C a cos^q feed gives a thin lens: √(cos^q θe) · cos^{3/2} θe.

    The feed's power pattern cos^q θ spreads over the lens plane as ρ = F tan θ; the power per unit
    aperture area then falls as cos^q θ · cos³ θ (space attenuation), whose square root is the
    amplitude.

    Parameters
    ----------
    feed_q : float
        Exponent of the feed power pattern cos^q θ (q = D_feed/2 − 1).
    edge_angle_rad : float
        Half angle subtended by the lens at the feed (rad).

    Returns
    -------
    float
        C, 0..1.
    """
    ce = math.cos(edge_angle_rad)
    return float(ce ** (feed_q / 2 + 1.5))


def edge_illumination_for_taper(taper: float) -> float:
    """The edge amplitude C whose parabolic-on-pedestal taper efficiency is ``taper`` (0.75 -> 0, 1 -> 1).

    Values below 0.75 (an illumination more tapered than any pedestal, e.g. with vignetting) give 0.
    """
    t = float(taper)
    if t <= 0.75:
        return 0.0
    if t >= 1.0:
        return 1.0
    from scipy.optimize import brentq

    return float(brentq(lambda c: taper_efficiency(c) - t, 0.0, 1.0, xtol=1e-10))


def spillover_efficiency(feed_q: float, edge_angle_rad: float) -> float:
    """Fraction of a cos^q feed's radiated power that hits the lens: 1 − cos^{q+1} θe."""
    return float(1.0 - math.cos(edge_angle_rad) ** (feed_q + 1))


def airy_half_power_x() -> float:
    """The x = k a sin ψ where the Airy power pattern falls to 1/2 (≈ 1.6163)."""
    from scipy.optimize import brentq

    return float(brentq(lambda x: _lambda1(x) ** 2 - 0.5, 1.0, 2.5, xtol=1e-12))
