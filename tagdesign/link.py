"""The link budget: modulated RCS vs direction, the radar equation (eq. 14), SNR and range vs orientation.

Everything here is a pure function of SI values (W, m, Hz, s, rad; gains and loss factors are
linear power ratios unless the name ends in ``_db``/``_dbi``/``_dbm``/``_dbsm``).

The chain, from the tag to a detection:

1. **Modulated RCS** ``σ(θ, φ) = λ² G_tag(θ, φ)² / (4π) × L``: ``G_tag`` is the tag's one-way
   gain towards the radar (the pixel-array beam model, with or without the lens) and ``L`` the
   product of the named, sourced terms of a :class:`LossBudget` (lens dielectric loss, patch
   efficiency, cross-polarization conversion, switch modulation efficiency and the power in one
   f_m sideband of the square-wave modulation). Every term can be overridden from the design
   file's ``[link]`` section or replaced by a measurement (:meth:`LossBudget.replace`).
2. **Radar equation** (paper eq. 14) ``P_r = P_t G_t G_r λ² σ / ((4π)³ R⁴)`` and its inverse for
   the maximum range at a minimum detectable power, and for the RCS behind a measured power.
3. **Receiver**: thermal noise ``k T0 B F`` in the IF bandwidth, the coherent FFT gain of one
   chirp (N samples, window loss), the per-bin noise floor, and the SNR a square-law detector
   needs for a false-alarm and a detection probability → the minimum detectable power.
4. **SNR vs distance** and **maximum range vs tag rotation** in the azimuth and elevation planes
   (paper Fig. 15), and the coverage angle over which the range stays above half its peak.

The square-wave term, derived
-----------------------------
The oscillator drives the switch with a 0/1 square wave ``d(t)`` of duty ``D``, so the pixel's
reflection is ``Γ(t) = Γ_off + (Γ_on − Γ_off) d(t)``. The Fourier coefficient of ``d`` at
``+f_m`` is ``c₁ = sin(πD)/π · e^{-jπD}``, so one sideband carries the amplitude
``(Γ_on − Γ_off) sin(πD)/π`` and the power ``|Γ_on − Γ_off|² sin²(πD)/π²``. Writing the switch's
modulation efficiency as ``η_mod = |Γ_on − Γ_off|²/4`` (1 for an ideal +1/−1 switch, the
pixel-array convention), the power in **one** f_m sideband, relative to a perfect reflector, is
``η_mod × (2 sin(πD)/π)²``: for a 50 % duty cycle ``(2/π)² = 0.405 = −3.92 dB`` per sideband
(the other sideband carries as much again; odd harmonics carry the rest). The radar measures
each of the two peaks ``f_m ± f_b`` as one sideband, so this is the factor the link uses.

References
----------
DragonFly paper: section 4 (lens and pixels), 6.1 (RCS and range vs orientation, Fig. 15, the
reference-target normalisation), 6.2 (cross-polarization, Fig. 16), 7.3 (eq. 14, Table 2).
Skolnik, *Radar Handbook*, 3rd ed., ch. 1 (radar equation, ``k T0 B F`` with T0 = 290 K).
Richards, *Fundamentals of Radar Signal Processing*, 2nd ed., ch. 6 (detection in complex
Gaussian noise: ``P_FA = exp(−T/σ²)``, ``P_D = Q₁(√(2χ), √(2T/σ²))``), ch. 5 (window losses).
Harris, "On the use of windows for harmonic analysis with the DFT", Proc. IEEE 66(1), 1978 (ENBW).
Albersheim's equation (Tufts & Cann 1983) for the cross-check of the required SNR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import optimize, signal, stats

from .errors import DesignError

if TYPE_CHECKING:  # pragma: no cover
    from firmware_config.radar import RadarProfile

    from .design import Design

K_BOLTZMANN = 1.380649e-23
"""Boltzmann constant (J/K), exact SI value."""
T0_K = 290.0
"""Reference temperature of the noise-figure definition (K), IEEE standard."""

# Paper Table 2 ("Wireless Link Parameters"), verbatim; the paper's text says these give "about
# 85 m" through eq. 14, but they give 79.3 m (see :func:`table2_max_range_m`).
TABLE2 = {
    "tx_power_dbm": 10.0,
    "min_received_power_dbm": -135.0,
    "tx_gain_dbi": 10.0,
    "rx_gain_dbi": 12.0,
    "rcs_m2": 0.01,
    "wavelength_m": 0.0125,
}
"""The paper's Table 2 link parameters (dBm, dBi, m², m)."""
PAPER_MAX_RANGE_STATED_M = 85.0
"""The maximum range the paper's text attributes to Table 2 (m) (section 7.3)."""
PAPER_COVERAGE_LENS_DEG = 100.0
"""Paper section 6.1: angle over which the range stays above half its peak with the lens (deg)."""
PAPER_COVERAGE_BARE_DEG = 10.0
"""Paper section 6.1: the same without the lens (deg)."""


# --------------------------------------------------------------------------------------------
# Units
# --------------------------------------------------------------------------------------------
def db10(x: float | np.ndarray) -> float | np.ndarray:
    """Power ratio → dB, ``10 log10(x)``; 0 → −inf without a warning."""
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(x)


def from_db(x_db: float | np.ndarray) -> float | np.ndarray:
    """dB → power ratio, ``10^(x/10)``."""
    return 10.0 ** (np.asarray(x_db, dtype=float) / 10.0) if np.ndim(x_db) else 10.0 ** (x_db / 10.0)


def dbm_to_w(p_dbm: float | np.ndarray) -> float | np.ndarray:
    """Power in dBm → W."""
    return from_db(p_dbm) * 1e-3


def w_to_dbm(p_w: float | np.ndarray) -> float | np.ndarray:
    """Power in W → dBm."""
    return db10(np.asarray(p_w) * 1e3) if np.ndim(p_w) else db10(p_w * 1e3)


# --------------------------------------------------------------------------------------------
# The radar equation (eq. 14) and RCS
# --------------------------------------------------------------------------------------------
def received_power_w(pt_w: float, gt: float, gr: float, wavelength_m: float, rcs_m2: float | np.ndarray,
                     distance_m: float | np.ndarray) -> float | np.ndarray:
    """Power received from a target, the radar equation solved for ``P_r``.

    ``P_r = P_t G_t G_r λ² σ / ((4π)³ R⁴)``.

    Parameters
    ----------
    pt_w : float
        Transmit power at the antenna port (W).
    gt, gr : float
        Transmit and receive antenna gains (linear).
    wavelength_m : float
        Wavelength λ (m).
    rcs_m2 : float or ndarray
        Radar cross-section σ (m²); for a tag, the modulated RCS of one sideband.
    distance_m : float or ndarray
        One-way distance R (m), > 0.

    Returns
    -------
    float or ndarray
        Received power (W), broadcast over ``rcs_m2`` and ``distance_m``.

    References
    ----------
    DragonFly eq. 14.
    """
    return pt_w * gt * gr * wavelength_m**2 * np.asarray(rcs_m2) / ((4 * np.pi) ** 3 * np.asarray(distance_m, dtype=float) ** 4)


def max_range_m(pt_w: float, gt: float, gr: float, wavelength_m: float, rcs_m2: float | np.ndarray,
                p_min_w: float) -> float | np.ndarray:
    """Maximum range at which the received power equals ``p_min_w`` (paper eq. 14).

    ``R = (P_t G_t G_r λ² σ / ((4π)³ P_r,min))^(1/4)``.

    Parameters
    ----------
    pt_w : float
        Transmit power (W).
    gt, gr : float
        Antenna gains (linear).
    wavelength_m : float
        Wavelength (m).
    rcs_m2 : float or ndarray
        RCS (m²), >= 0.
    p_min_w : float
        Minimum detectable received power (W), > 0.

    Returns
    -------
    float or ndarray
        Maximum range (m).

    References
    ----------
    DragonFly eq. 14, Table 2.
    """
    return (pt_w * gt * gr * wavelength_m**2 * np.asarray(rcs_m2) / ((4 * np.pi) ** 3 * p_min_w)) ** 0.25


def table2_max_range_m() -> float:
    """Eq. 14 with the paper's Table 2 values verbatim (m): 79.3 m (the paper's text says "about 85 m").

    References
    ----------
    DragonFly section 7.3, eq. 14, Table 2.
    """
    t = TABLE2
    return float(max_range_m(dbm_to_w(t["tx_power_dbm"]), from_db(t["tx_gain_dbi"]), from_db(t["rx_gain_dbi"]),
                             t["wavelength_m"], t["rcs_m2"], dbm_to_w(t["min_received_power_dbm"])))


def rcs_from_received_power(pr_w: float | np.ndarray, distance_m: float | np.ndarray, pt_w: float, gt: float,
                            gr: float, wavelength_m: float) -> float | np.ndarray:
    """RCS behind a received power, eq. 14 inverted: ``σ = P_r (4π)³ R⁴ / (P_t G_t G_r λ²)`` (m²).

    Needs an absolutely calibrated receiver; with an uncalibrated one use
    :func:`rcs_from_measurement` and a reference target instead.

    Parameters
    ----------
    pr_w : float or ndarray
        Received power (W).
    distance_m : float or ndarray
        One-way distance (m).
    pt_w : float
        Transmit power (W).
    gt, gr : float
        Antenna gains (linear).
    wavelength_m : float
        Wavelength (m).

    Returns
    -------
    float or ndarray
        RCS (m²).
    """
    return np.asarray(pr_w) * (4 * np.pi) ** 3 * np.asarray(distance_m, dtype=float) ** 4 / (pt_w * gt * gr * wavelength_m**2)


def rcs_from_measurement(power: float | np.ndarray, distance_m: float | np.ndarray, ref_power: float,
                         ref_distance_m: float, ref_rcs_m2: float) -> float | np.ndarray:
    """RCS from a measured power, calibrated by a reference target of known RCS at a known distance.

    Through eq. 14 the unknown transmit power, antenna gains, λ and receiver gain cancel:
    ``σ = σ_ref (P / P_ref) (R / R_ref)⁴``. This is the paper's normalisation (section 6.1: a
    cross-polarized reference tag of known RCS; the target's power is the sum of the range-FFT
    bins it occupies).

    Parameters
    ----------
    power : float or ndarray
        Measured power of the target (linear, any unit, e.g. summed ``|FFT|²`` of its bins);
        for a tag, the power of one modulation sideband.
    distance_m : float or ndarray
        Distance of the target (m).
    ref_power : float
        Measured power of the reference target, same unit and processing as ``power``.
    ref_distance_m : float
        Distance of the reference target (m).
    ref_rcs_m2 : float
        Known RCS of the reference (m²).

    Returns
    -------
    float or ndarray
        RCS of the target (m²).

    Raises
    ------
    ValueError
        If a reference figure is not positive and finite.

    References
    ----------
    DragonFly eq. 14 and section 6.1.
    """
    for name, v in (("ref_power", ref_power), ("ref_distance_m", ref_distance_m), ("ref_rcs_m2", ref_rcs_m2)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"rcs_from_measurement: {name} = {v!r}; allowed: a positive finite number")
    return ref_rcs_m2 * (np.asarray(power) / ref_power) * (np.asarray(distance_m, dtype=float) / ref_distance_m) ** 4


def rcs_from_gain(gain: float | np.ndarray, wavelength_m: float) -> float | np.ndarray:
    """Monostatic RCS of a retro-reflecting aperture of one-way gain ``G``: ``σ = λ² G² / (4π)`` (m²).

    With ``G = 4πA/λ²`` (a flat plate of area A at normal incidence) this is ``4πA²/λ²``.

    Parameters
    ----------
    gain : float or ndarray
        One-way gain towards the radar (linear).
    wavelength_m : float
        Wavelength (m).

    Returns
    -------
    float or ndarray
        RCS (m²).
    """
    return wavelength_m**2 * np.asarray(gain, dtype=float) ** 2 / (4 * np.pi)


# --------------------------------------------------------------------------------------------
# Receiver: noise, FFT processing gain, detection
# --------------------------------------------------------------------------------------------
def noise_floor_dbm(bandwidth_hz: float | np.ndarray, noise_figure_db: float) -> float | np.ndarray:
    """Thermal noise referred to the receiver input, ``k T0 B F`` (dBm), T0 = 290 K.

    Equals ``−173.98 dBm/Hz + NF + 10 log10(B)``.

    Parameters
    ----------
    bandwidth_hz : float or ndarray
        Noise bandwidth B (Hz).
    noise_figure_db : float
        Receiver noise figure (dB).

    Returns
    -------
    float or ndarray
        Noise power (dBm).
    """
    return w_to_dbm(K_BOLTZMANN * T0_K * np.asarray(bandwidth_hz, dtype=float)) + noise_figure_db


WINDOWS = ("hann", "hamming", "blackman", "rectangular")
"""Range-FFT windows the link budget knows (names for :func:`scipy.signal.get_window`, 'rectangular' = boxcar)."""


def window_figures(n_samples: int, window: str = "hann") -> tuple[float, float]:
    """Coherent gain and equivalent noise bandwidth of an FFT window.

    Parameters
    ----------
    n_samples : int
        Window length N.
    window : str
        One of :data:`WINDOWS`.

    Returns
    -------
    coherent_gain : float
        ``Σw / N`` (amplitude; 0.5 for Hann).
    enbw_bins : float
        Equivalent noise bandwidth ``N Σw² / (Σw)²`` in bins (1.5 for Hann); its dB value is the
        window's SNR loss against a rectangular window.

    Raises
    ------
    ValueError
        For an unknown window name.

    References
    ----------
    Harris 1978, Table 1.
    """
    if window not in WINDOWS:
        raise ValueError(f"window {window!r} is not known; allowed: {', '.join(WINDOWS)}")
    w = signal.get_window("boxcar" if window == "rectangular" else window, int(n_samples), fftbins=True)
    s1, s2 = float(np.sum(w)), float(np.sum(w * w))
    return s1 / n_samples, n_samples * s2 / s1**2


def processing_gain_db(n_samples: int, window: str = "hann", complex_sampling: bool = True) -> float:
    """SNR gain of one chirp's range FFT: from the whole sampled IF band to one bin (dB).

    The IF noise bandwidth is ``f_S`` for I/Q sampling and ``f_S/2`` for real sampling, and one
    FFT bin after a window of ENBW ``β`` bins collects ``β f_S/N`` of it, so the gain is
    ``N/β`` (complex) or ``N/(2β)`` (real) — the coherent gain over N samples less the window
    loss ``10 log10 β``.

    Parameters
    ----------
    n_samples : int
        Samples per chirp N.
    window : str
        Window (:data:`WINDOWS`).
    complex_sampling : bool
        I/Q (True) or real (False) sampling.

    Returns
    -------
    float
        Processing gain (dB).
    """
    _, enbw = window_figures(n_samples, window)
    return float(db10(n_samples / enbw / (1.0 if complex_sampling else 2.0)))


def threshold_factor(pfa: float) -> float:
    """Square-law threshold over the mean noise power of one cell for a false-alarm probability.

    In complex Gaussian noise the power of an FFT bin is exponential, so ``P_FA = exp(−T/σ²)``
    and ``T/σ² = −ln P_FA``.

    Parameters
    ----------
    pfa : float
        False-alarm probability per cell, 0 < pfa < 1.

    Returns
    -------
    float
        Threshold factor ``T/σ²`` (linear).
    """
    return -math.log(pfa)


def detection_probability(snr: float | np.ndarray, pfa: float) -> float | np.ndarray:
    """Probability that a steady tone of per-bin SNR ``snr`` crosses the square-law threshold.

    ``P_D = Q₁(√(2χ), √(2T/σ²))``, evaluated as the survival function of a non-central χ² with
    2 degrees of freedom (Richards ch. 6; Swerling 0 target).

    Parameters
    ----------
    snr : float or ndarray
        Per-bin SNR χ (linear).
    pfa : float
        False-alarm probability per cell.

    Returns
    -------
    float or ndarray
        Detection probability.
    """
    return stats.ncx2.sf(2.0 * threshold_factor(pfa), 2, 2.0 * np.maximum(np.asarray(snr, dtype=float), 1e-300))


def required_snr_db(pfa: float = 1e-6, pd: float = 0.9) -> float:
    """Per-bin SNR a square-law detector needs for ``pd`` at ``pfa`` (dB), single chirp, steady tag.

    Parameters
    ----------
    pfa : float
        False-alarm probability per cell (default 1e-6).
    pd : float
        Detection probability (default 0.9, the paper's Table 1 "90 % detection").

    Returns
    -------
    float
        Required SNR (dB); about 13.2 dB for the defaults (Albersheim: 13.1 dB).

    Raises
    ------
    ValueError
        Unless 0 < pfa < pd < 1.
    """
    if not (0.0 < pfa < pd < 1.0):
        raise ValueError(f"need 0 < false-alarm probability < detection probability < 1; got pfa={pfa!r}, pd={pd!r}")
    f = lambda s_db: float(detection_probability(from_db(s_db), pfa)) - pd  # noqa: E731
    return float(optimize.brentq(f, -30.0, 60.0, xtol=1e-6))


@dataclass(frozen=True)
class ReceiverFigures:
    """The receiver side of the link for one radar profile (one Rx channel, one chirp).

    Attributes
    ----------
    noise_figure_db : float
        Receiver noise figure (dB).
    if_bandwidth_hz : float
        Noise bandwidth of the sampled IF: f_S (I/Q) or f_S/2 (real) (Hz).
    noise_if_dbm : float
        ``k T0 B F`` over that bandwidth (dBm).
    chirp_duration_s : float
        Sampled chirp time N/f_S (s).
    window : str
        Range-FFT window.
    coherent_gain : float
        Window amplitude coherent gain Σw/N.
    enbw_bins : float
        Window equivalent noise bandwidth (bins).
    processing_gain_db : float
        :func:`processing_gain_db` (dB).
    noise_per_bin_dbm : float
        Noise in one FFT bin referred to the input, ``noise_if − processing gain`` (dBm).
    real_sampling_loss_db : float
        SNR loss of an I-only (real) receiver against I/Q: the image band's noise folds onto the
        signal, 3.01 dB (0 for I/Q) (dB, >= 0).
    false_alarm_probability, detection_probability : float
        Detection settings.
    required_snr_db : float
        Per-bin SNR the detector needs (dB).
    min_detectable_dbm : float
        ``noise_per_bin + real-sampling loss + required SNR`` (dBm): the receiver's P_r,min.
    """

    noise_figure_db: float
    if_bandwidth_hz: float
    noise_if_dbm: float
    chirp_duration_s: float
    window: str
    coherent_gain: float
    enbw_bins: float
    processing_gain_db: float
    noise_per_bin_dbm: float
    real_sampling_loss_db: float
    false_alarm_probability: float
    detection_probability: float
    required_snr_db: float
    min_detectable_dbm: float


def receiver_figures(profile: "RadarProfile", window: str = "hann", pfa: float = 1e-6, pd: float = 0.9,
                     detection_snr_db: float | None = None) -> ReceiverFigures:
    """Noise floor, processing gain and minimum detectable power of one chirp on one Rx channel.

    Parameters
    ----------
    profile : RadarProfile
        Radar (noise figure, ADC rate, samples per chirp, I/Q or real sampling).
    window : str
        Range-FFT window (:data:`WINDOWS`).
    pfa, pd : float
        False-alarm probability per range cell and detection probability.
    detection_snr_db : float, optional
        Use this required SNR (dB) instead of the one computed from ``pfa`` and ``pd``.

    Returns
    -------
    ReceiverFigures
    """
    n, fs = profile.n_samples, profile.sample_rate_hz
    b_if = fs if profile.complex_sampling else 0.5 * fs
    n_if = float(noise_floor_dbm(b_if, profile.noise_figure_db))
    cg, enbw = window_figures(n, window)
    g = processing_gain_db(n, window, profile.complex_sampling)
    real_loss = 0.0 if profile.complex_sampling else float(db10(2.0))
    req = required_snr_db(pfa, pd) if detection_snr_db is None else float(detection_snr_db)
    per_bin = n_if - g
    return ReceiverFigures(
        noise_figure_db=profile.noise_figure_db, if_bandwidth_hz=b_if, noise_if_dbm=n_if, chirp_duration_s=n / fs,
        window=window, coherent_gain=cg, enbw_bins=enbw, processing_gain_db=g, noise_per_bin_dbm=per_bin,
        real_sampling_loss_db=real_loss, false_alarm_probability=pfa, detection_probability=pd, required_snr_db=req,
        min_detectable_dbm=per_bin + real_loss + req)


def snr_from_power_db(pr_dbm: float | np.ndarray, rx: ReceiverFigures) -> float | np.ndarray:
    """Per-bin SNR of one chirp on one Rx channel for a received sideband power (dB).

    Parameters
    ----------
    pr_dbm : float or ndarray
        Received power of one modulation sideband at the Rx port (dBm).
    rx : ReceiverFigures
        Receiver figures.

    Returns
    -------
    float or ndarray
        SNR after the range FFT (dB).
    """
    return np.asarray(pr_dbm) - rx.noise_per_bin_dbm - rx.real_sampling_loss_db if np.ndim(pr_dbm) else \
        pr_dbm - rx.noise_per_bin_dbm - rx.real_sampling_loss_db


# --------------------------------------------------------------------------------------------
# The loss budget
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BudgetTerm:
    """One named, sourced factor of the modulated-RCS loss budget.

    Attributes
    ----------
    key : str
        Identifier (``lens_loss``, ``patch_efficiency``, ``cross_pol_conversion``,
        ``modulation_efficiency``, ``square_wave_fundamental`` or a new one); the design-file
        override is ``[link] <key>_db``.
    name : str
        What it is, for the report.
    factor : float
        Linear power factor (> 0; a loss is < 1), round trip where the term is crossed twice.
    source : str
        Where the value comes from (model and its inputs, the design file, or a measurement file).
    measured : bool
        True if the value comes from a measurement.
    """

    key: str
    name: str
    factor: float
    source: str
    measured: bool = False

    def __post_init__(self) -> None:
        if not (np.isfinite(self.factor) and self.factor > 0):
            raise ValueError(f"budget term {self.key!r}: factor = {self.factor!r}; allowed: a positive finite power ratio")

    @property
    def db(self) -> float:
        """The factor in dB."""
        return float(db10(self.factor))

    @classmethod
    def from_db(cls, key: str, name: str, value_db: float, source: str, measured: bool = False) -> "BudgetTerm":
        """A term given in dB."""
        return cls(key, name, float(from_db(value_db)), source, measured)


@dataclass(frozen=True)
class LossBudget:
    """An ordered set of :class:`BudgetTerm` whose product multiplies ``λ²G²/4π`` into the modulated RCS."""

    terms: tuple[BudgetTerm, ...] = ()

    @property
    def total(self) -> float:
        """Product of the factors (linear)."""
        return float(np.prod([t.factor for t in self.terms])) if self.terms else 1.0

    @property
    def total_db(self) -> float:
        """Sum of the terms in dB."""
        return float(db10(self.total))

    def keys(self) -> list[str]:
        """Term keys in order."""
        return [t.key for t in self.terms]

    def get(self, key: str) -> BudgetTerm:
        """The term ``key``; KeyError names the known keys."""
        for t in self.terms:
            if t.key == key:
                return t
        raise KeyError(f"no budget term {key!r}; terms: {', '.join(self.keys())}")

    def replace(self, key: str, *, factor: float | None = None, value_db: float | None = None, source: str,
                measured: bool = True, name: str | None = None) -> "LossBudget":
        """A copy with term ``key`` replaced (or appended if new), e.g. by a measured value.

        Parameters
        ----------
        key : str
            Term to replace.
        factor : float, optional
            New linear factor; or give ``value_db``.
        value_db : float, optional
            New value (dB).
        source : str
            Where the new value comes from (e.g. the Touchstone file names); required.
        measured : bool
            Mark the term as measured (default True).
        name : str, optional
            New description (default: keep the old one).

        Returns
        -------
        LossBudget
        """
        if (factor is None) == (value_db is None):
            raise ValueError("LossBudget.replace: give exactly one of factor, value_db")
        if not source:
            raise ValueError("LossBudget.replace: a source string is required (what measured or set this value)")
        f = float(factor) if factor is not None else float(from_db(value_db))
        terms = list(self.terms)
        for i, t in enumerate(terms):
            if t.key == key:
                terms[i] = BudgetTerm(key, name or t.name, f, source, measured)
                return LossBudget(tuple(terms))
        return LossBudget(tuple(terms) + (BudgetTerm(key, name or key, f, source, measured),))

    def with_term(self, term: BudgetTerm) -> "LossBudget":
        """A copy with ``term`` replacing the term of the same key (or appended)."""
        return self.replace(term.key, factor=term.factor, source=term.source, measured=term.measured, name=term.name)

    def without(self, *keys: str) -> "LossBudget":
        """A copy without the terms ``keys`` (e.g. the lens terms for the bare array)."""
        return LossBudget(tuple(t for t in self.terms if t.key not in keys))

    def rows(self) -> list[tuple[str, str, float, float, str]]:
        """(key, name, factor, dB, source) per term, then the total."""
        out = [(t.key, t.name + (" (measured)" if t.measured else ""), t.factor, t.db, t.source) for t in self.terms]
        out.append(("total", "product of the terms", self.total, self.total_db, "computed"))
        return out


def square_wave_sideband_fraction(duty: float = 0.5) -> float:
    """Power in one f_m sideband of a 0/1 square-wave-switched reflection, relative to η_mod.

    ``(2 sin(πD)/π)²``, ``(2/π)² = 0.405`` (−3.92 dB) for a 50 % duty cycle; with
    ``η_mod = |Γ_on − Γ_off|²/4`` the sideband power is ``η_mod × (2 sin(πD)/π)²`` (see the module
    docstring for the derivation).

    Parameters
    ----------
    duty : float
        Fraction of the period the switch is on, 0 < D < 1.

    Returns
    -------
    float
        Linear power fraction.
    """
    if not (0.0 < duty < 1.0):
        raise ValueError(f"duty cycle {duty!r}; allowed: 0 < duty < 1")
    return (2.0 * math.sin(math.pi * duty) / math.pi) ** 2


def cross_pol_conversion_factor(xpd_db: float) -> float:
    """Round-trip fraction of power a cross-polarizing pixel keeps in the wanted polarizations.

    A patch with cross-polar discrimination XPD receives the incident (H) wave on its H port with
    ``1/(1 + 10^(−XPD/10))`` of the power and re-radiates the switched signal from its V port with
    the same fraction in V; the rest goes to the co-polarized channel the cross-polarized radar
    rejects.

    Parameters
    ----------
    xpd_db : float
        Cross-polar discrimination of the pixel's patch (dB, > 0).

    Returns
    -------
    float
        Linear power factor (≤ 1).
    """
    return (1.0 / (1.0 + from_db(-xpd_db))) ** 2


def modulated_rcs_m2(gain: float | np.ndarray, wavelength_m: float, budget: LossBudget) -> float | np.ndarray:
    """Modulated RCS of one sideband: ``σ = λ² G² / (4π) × L`` (m²).

    Parameters
    ----------
    gain : float or ndarray
        Tag one-way gain towards the radar (linear), any shape.
    wavelength_m : float
        Wavelength (m).
    budget : LossBudget
        Loss budget; its :attr:`LossBudget.total` is ``L``.

    Returns
    -------
    float or ndarray
        RCS (m²), same shape as ``gain``.
    """
    return rcs_from_gain(gain, wavelength_m) * budget.total


def coverage_angle_rad(angles_rad: Sequence[float] | np.ndarray, values: Sequence[float] | np.ndarray,
                       fraction: float = 0.5) -> float:
    """Width of the contiguous angular span around the peak where ``values ≥ fraction × peak`` (rad).

    Edges are interpolated linearly between samples; a span that reaches the end of the sampled
    angles stops there (the result is then a lower bound).

    Parameters
    ----------
    angles_rad : array, shape (n,)
        Ascending angles (rad).
    values : array, shape (n,)
        Values at those angles (e.g. maximum range, m), >= 0.
    fraction : float
        Level relative to the peak (0.5: half the peak range, paper section 6.1).

    Returns
    -------
    float
        Coverage angle (rad).
    """
    a = np.asarray(angles_rad, dtype=float)
    v = np.asarray(values, dtype=float)
    if a.shape != v.shape or a.ndim != 1 or a.size < 2:
        raise ValueError("coverage_angle_rad: angles and values must be 1-D arrays of the same length >= 2")
    k = int(np.nanargmax(v))
    level = fraction * v[k]
    above = v >= level
    i = k
    while i > 0 and above[i - 1]:
        i -= 1
    j = k
    while j < a.size - 1 and above[j + 1]:
        j += 1
    lo = a[i] if i == 0 else a[i - 1] + (level - v[i - 1]) / (v[i] - v[i - 1]) * (a[i] - a[i - 1])
    hi = a[j] if j == a.size - 1 else a[j] + (v[j] - level) / (v[j] - v[j + 1]) * (a[j + 1] - a[j])
    return float(hi - lo)


# --------------------------------------------------------------------------------------------
# A design's link: settings from [link], the budget terms, RCS, SNR, range vs orientation
# --------------------------------------------------------------------------------------------
TERM_KEYS = ("lens_loss", "lens_reflection", "patch_efficiency", "cross_pol_conversion", "modulation_efficiency", "square_wave_fundamental")
"""The standard budget terms, in the order the signal meets them; ``[link] <key>_db`` overrides each."""


@dataclass(frozen=True)
class LinkSettings:
    """The design file's ``[link]`` section (validated by :mod:`tagdesign.design`), SI / linear.

    Attributes
    ----------
    overrides_db : dict
        ``{term key: value (dB)}`` for the terms the file sets.
    duty_cycle : float
        Switch drive duty cycle (0..1).
    patch_xpd_db : float
        Cross-polar discrimination of the pixel patch (dB).
    window : str
        Range-FFT window.
    false_alarm_probability, detection_probability : float
        Detector settings (per range cell; for the maximum range).
    detection_snr_db : float or None
        Required per-bin SNR override (dB).
    min_power_from : str
        ``auto`` (the radar's stated P_r,min if it has one, else the receiver model), ``profile``
        or ``receiver``.
    source : str
        The design file, for the terms' source strings.
    """

    overrides_db: Mapping[str, float] = field(default_factory=dict)
    duty_cycle: float = 0.5
    patch_xpd_db: float = 20.0
    window: str = "hann"
    false_alarm_probability: float = 1e-6
    detection_probability: float = 0.9
    detection_snr_db: float | None = None
    min_power_from: str = "auto"
    source: str = "<design>"


def link_settings(design: "Design") -> LinkSettings:
    """The ``[link]`` settings of a design (defaults where the file is silent).

    Raises
    ------
    DesignError
        If the false-alarm probability is not below the detection probability.
    """
    d = dict(design.raw.get("link", {}) or {})
    src = design.source_label
    s = LinkSettings(
        overrides_db={k: float(d[f"{k}_db"]) for k in TERM_KEYS if f"{k}_db" in d},
        duty_cycle=float(d.get("duty_cycle", 0.5)), patch_xpd_db=float(d.get("patch_xpd_db", 20.0)),
        window=str(d.get("window", "hann")), false_alarm_probability=float(d.get("false_alarm_probability", 1e-6)),
        detection_probability=float(d.get("detection_probability", 0.9)),
        detection_snr_db=float(d["detection_snr_db"]) if "detection_snr_db" in d else None,
        min_power_from=str(d.get("min_power_from", "auto")), source=src)
    if not s.false_alarm_probability < s.detection_probability:
        raise DesignError(src, "[link] false_alarm_probability", s.false_alarm_probability,
                          f"below [link] detection_probability = {s.detection_probability:g}")
    if s.min_power_from == "profile" and design.radar.min_received_power_dbm is None:
        raise DesignError(src, "[link] min_power_from", "profile",
                          f"'receiver' or 'auto': radar profile {design.radar.name!r} states no min_received_power_dbm "
                          "(set [radar] min_received_power_dbm)", problem="the radar states no minimum power")
    return s


def min_detectable_dbm(design: "Design", settings: LinkSettings | None = None) -> tuple[float, str]:
    """The minimum detectable power the range uses, and where it comes from.

    Returns
    -------
    (p_min_dbm, source) : (float, str)
    """
    s = settings or link_settings(design)
    r = design.radar
    if s.min_power_from == "profile" or (s.min_power_from == "auto" and r.min_received_power_dbm is not None):
        return float(r.min_received_power_dbm), f"radar profile {r.name!r} (stated)"
    rx = receiver_figures(r, s.window, s.false_alarm_probability, s.detection_probability, s.detection_snr_db)
    return rx.min_detectable_dbm, (f"receiver model: NF {r.noise_figure_db:g} dB, {s.window} window, "
                                   f"P_FA {s.false_alarm_probability:g}, P_D {s.detection_probability:g}")


def design_receiver(design: "Design", settings: LinkSettings | None = None) -> ReceiverFigures:
    """:func:`receiver_figures` of the design's radar with its ``[link]`` detector settings."""
    s = settings or link_settings(design)
    return receiver_figures(design.radar, s.window, s.false_alarm_probability, s.detection_probability,
                            s.detection_snr_db)


def radar_terms(design: "Design") -> tuple[float, float, float, float]:
    """(P_t (W), G_t, G_r (linear), λ (m)) of a design's radar at the tag's carrier."""
    r = design.radar
    return float(dbm_to_w(r.tx_power_dbm)), float(from_db(r.tx_gain_dbi)), float(from_db(r.rx_gain_dbi)), \
        design.tag.wavelength_m


def square_wave_term(design: "Design", settings: LinkSettings | None = None) -> BudgetTerm:
    """The square-wave fundamental term: power in one f_m sideband (see module docstring)."""
    s = settings or link_settings(design)
    return BudgetTerm("square_wave_fundamental", "square wave: power in one f_m sideband, (2 sin(πD)/π)²",
                      square_wave_sideband_fraction(s.duty_cycle),
                      f"derived: 0/1 drive of duty D = {s.duty_cycle:g}, relative to η_mod = |ΔΓ|²/4 (tagdesign.link)")


def cross_pol_term(design: "Design", settings: LinkSettings | None = None) -> BudgetTerm:
    """Round-trip polarization purity of the pixel (:func:`cross_pol_conversion_factor`)."""
    s = settings or link_settings(design)
    kind = "cross-polarization conversion" if design.radar.cross_polarized else "co-polarization purity"
    return BudgetTerm("cross_pol_conversion", f"{kind} (patch XPD {s.patch_xpd_db:g} dB, in and out)",
                      cross_pol_conversion_factor(s.patch_xpd_db),
                      f"[link] patch_xpd_db = {s.patch_xpd_db:g} dB: typical probe-fed square patch, assumed; "
                      "replace by a measured pattern")


def apply_overrides(budget: LossBudget, settings: LinkSettings) -> LossBudget:
    """The budget with the design file's ``[link] <term>_db`` overrides applied (source: the file)."""
    for k, v in settings.overrides_db.items():
        budget = budget.replace(k, value_db=v, source=f"{settings.source}: [link] {k}_db = {v:g}", measured=False)
    return budget


GainFn = Any
"""A callable ``gain(az_rad, el_rad) -> linear one-way gain`` (arrays broadcast), e.g. a bound beam model."""


@dataclass(frozen=True)
class OrientationCut:
    """RCS and maximum range vs tag rotation in one plane, with and without the lens (paper Fig. 15).

    Angles are the radar's direction in the tag's frame (az positive towards the tag's +x,
    el positive up); rotating the tag by +θ puts the radar at −θ, which for these symmetric
    patterns is the same curve mirrored.

    Attributes
    ----------
    plane : str
        ``azimuth`` (el = 0) or ``elevation`` (az = 0).
    angles_rad : ndarray, shape (n,)
        Angles (rad).
    rcs_lens_m2, rcs_bare_m2 : ndarray, shape (n,)
        Modulated RCS of one sideband with the lens and of the bare array (m²).
    range_lens_m, range_bare_m : ndarray, shape (n,)
        Maximum range by eq. 14 at ``p_min_dbm`` (m).
    coverage_lens_rad, coverage_bare_rad : float
        Span around the peak where the range stays above half its peak (rad).
    p_min_dbm : float
        Minimum detectable power used (dBm).
    """

    @property
    def lens_span_at_edge(self) -> bool:
        """True if the lens coverage reaches the sampled angles' end (then it is a lower bound)."""
        r = self.range_lens_m
        return bool(r[0] >= 0.5 * r.max() or r[-1] >= 0.5 * r.max())

    plane: str
    angles_rad: np.ndarray
    rcs_lens_m2: np.ndarray
    rcs_bare_m2: np.ndarray
    range_lens_m: np.ndarray
    range_bare_m: np.ndarray
    coverage_lens_rad: float
    coverage_bare_rad: float
    p_min_dbm: float


def orientation_cut(design: "Design", plane: str, gain_lens: GainFn, gain_bare: GainFn, budget_lens: LossBudget,
                    budget_bare: LossBudget, angles_rad: np.ndarray | None = None,
                    p_min_dbm: float | None = None, fraction: float = 0.5) -> OrientationCut:
    """RCS and eq. 14 range vs rotation in one plane, lens and no lens.

    Parameters
    ----------
    design : Design
        The design (radar figures, wavelength, ``[link]`` settings).
    plane : str
        ``azimuth`` or ``elevation``.
    gain_lens, gain_bare : callable
        ``gain(az_rad, el_rad)`` one-way linear gain of the lens tag and of the bare array.
    budget_lens, budget_bare : LossBudget
        Loss budgets (the bare array's has no lens term).
    angles_rad : ndarray, optional
        Angles (rad); default −89.5°..89.5° in 0.25° steps (the paper measured −70°..70°).
    p_min_dbm : float, optional
        Minimum detectable power (dBm); default :func:`min_detectable_dbm`.
    fraction : float
        Range level for the coverage angle (0.5).

    Returns
    -------
    OrientationCut
    """
    if plane not in ("azimuth", "elevation"):
        raise ValueError(f"plane {plane!r}; allowed: azimuth, elevation")
    a = np.radians(np.arange(-89.5, 89.5 + 1e-9, 0.25)) if angles_rad is None else np.asarray(angles_rad, float)
    az, el = (a, np.zeros_like(a)) if plane == "azimuth" else (np.zeros_like(a), a)
    if p_min_dbm is None:
        p_min_dbm = min_detectable_dbm(design)[0]
    pt, gt, gr, lam = radar_terms(design)
    s_l = modulated_rcs_m2(np.asarray(gain_lens(az, el), float), lam, budget_lens)
    s_b = modulated_rcs_m2(np.asarray(gain_bare(az, el), float), lam, budget_bare)
    pmin = float(dbm_to_w(p_min_dbm))
    r_l = max_range_m(pt, gt, gr, lam, s_l, pmin)
    r_b = max_range_m(pt, gt, gr, lam, s_b, pmin)
    return OrientationCut(plane, a, s_l, s_b, r_l, r_b, coverage_angle_rad(a, r_l, fraction),
                          coverage_angle_rad(a, r_b, fraction), float(p_min_dbm))


def snr_vs_distance_db(design: "Design", rcs_m2: float, distance_m: np.ndarray | float,
                       rx: ReceiverFigures | None = None, n_channels: int = 1) -> np.ndarray | float:
    """Per-chirp post-FFT SNR vs distance for a given modulated RCS (dB).

    Parameters
    ----------
    design : Design
        Radar figures and wavelength.
    rcs_m2 : float
        Modulated RCS of one sideband (m²).
    distance_m : float or ndarray
        Distance (m).
    rx : ReceiverFigures, optional
        Receiver (default :func:`design_receiver`).
    n_channels : int
        Rx channels combined coherently (1: one channel, the range FFT only; the angle FFT over
        all n_rx adds 10 log10(n_rx)).

    Returns
    -------
    float or ndarray
        SNR of one sideband peak (dB).
    """
    rx = rx or design_receiver(design)
    pt, gt, gr, lam = radar_terms(design)
    pr_dbm = w_to_dbm(received_power_w(pt, gt, gr, lam, rcs_m2, distance_m))
    out = snr_from_power_db(pr_dbm, rx) + db10(float(n_channels))
    return float(out) if np.ndim(out) == 0 else out


@dataclass(frozen=True)
class DesignLink:
    """Everything the link needs for one design: gain patterns, budgets, receiver, P_r,min.

    Build it with :func:`design_link`; its methods are the per-direction figures.

    Attributes
    ----------
    design : Design
    settings : LinkSettings
    gain_lens, gain_bare : callable
        ``gain(az_rad, el_rad)`` one-way linear gain with the lens and of the bare array.
    budget : LossBudget
        Loss budget with the lens.
    budget_bare : LossBudget
        The same without the lens term.
    rx : ReceiverFigures
    p_min_dbm : float
        Minimum detectable power used for the ranges (dBm).
    p_min_source : str
        Where it comes from.
    notes : tuple of str
        Caveats gathered while building the terms (shown in the report).
    beam_model : TagBeamModel or None
        The pixel-array beam model the gains come from.
    lens_geometry : LensGeometry or None
        The lens the lens terms come from.
    """

    design: "Design"
    settings: LinkSettings
    gain_lens: GainFn
    gain_bare: GainFn
    budget: LossBudget
    budget_bare: LossBudget
    rx: ReceiverFigures
    p_min_dbm: float
    p_min_source: str
    notes: tuple[str, ...] = ()
    beam_model: Any = None
    lens_geometry: Any = None

    def rcs_m2(self, az_rad: float | np.ndarray = 0.0, el_rad: float | np.ndarray = 0.0,
               lens: bool = True) -> float | np.ndarray:
        """Modulated RCS of one sideband towards (az, el) (m²)."""
        g = (self.gain_lens if lens else self.gain_bare)(np.asarray(az_rad, float), np.asarray(el_rad, float))
        out = modulated_rcs_m2(g, self.design.tag.wavelength_m, self.budget if lens else self.budget_bare)
        return float(out) if np.ndim(out) == 0 else out

    def received_power_dbm(self, distance_m: float | np.ndarray, az_rad: float = 0.0, el_rad: float = 0.0,
                           lens: bool = True) -> float | np.ndarray:
        """Received power of one sideband at the Rx port (dBm)."""
        pt, gt, gr, lam = radar_terms(self.design)
        out = w_to_dbm(received_power_w(pt, gt, gr, lam, self.rcs_m2(az_rad, el_rad, lens), distance_m))
        return float(out) if np.ndim(out) == 0 else out

    def snr_db(self, distance_m: float | np.ndarray, az_rad: float = 0.0, el_rad: float = 0.0, lens: bool = True,
               n_channels: int = 1) -> float | np.ndarray:
        """Per-chirp post-FFT SNR of one sideband peak on ``n_channels`` coherently combined Rx (dB)."""
        return snr_vs_distance_db(self.design, self.rcs_m2(az_rad, el_rad, lens), distance_m, self.rx, n_channels)

    def max_range_m(self, az_rad: float | np.ndarray = 0.0, el_rad: float | np.ndarray = 0.0,
                    lens: bool = True, p_min_dbm: float | None = None) -> float | np.ndarray:
        """Eq. 14 maximum range towards (az, el) at ``p_min_dbm`` (default :attr:`p_min_dbm`) (m)."""
        pt, gt, gr, lam = radar_terms(self.design)
        out = max_range_m(pt, gt, gr, lam, self.rcs_m2(az_rad, el_rad, lens),
                          float(dbm_to_w(self.p_min_dbm if p_min_dbm is None else p_min_dbm)))
        return float(out) if np.ndim(out) == 0 else out

    def cut(self, plane: str, angles_rad: np.ndarray | None = None) -> OrientationCut:
        """:func:`orientation_cut` in ``plane`` (``azimuth``/``elevation``)."""
        return orientation_cut(self.design, plane, self.gain_lens, self.gain_bare, self.budget, self.budget_bare,
                               angles_rad, self.p_min_dbm)

    def with_budget(self, budget: LossBudget) -> "DesignLink":
        """A copy using ``budget`` (its bare-array budget is ``budget`` without the lens term)."""
        return replace(self, budget=budget, budget_bare=budget.without(*LENS_KEYS))

    def with_term(self, term: BudgetTerm) -> "DesignLink":
        """A copy with one budget term replaced (e.g. a measured one) in both budgets (not the
        lens term in the bare one)."""
        bare = self.budget_bare if term.key in LENS_KEYS else self.budget_bare.with_term(term)
        return replace(self, budget=self.budget.with_term(term), budget_bare=bare)


def link_summary(dl: DesignLink, cuts: Mapping[str, OrientationCut] | None = None) -> dict[str, Any]:
    """Key figures of a design's link (units in the key names), as in ``summary.json``.

    Parameters
    ----------
    dl : DesignLink
    cuts : dict, optional
        ``{"azimuth": cut, "elevation": cut}``; computed if not given.

    Returns
    -------
    dict
        ``peak_rcs_m2``, ``peak_rcs_dbsm`` (with lens, max over both planes), ``peak_gain_dbi``,
        ``peak_rcs_bare_dbsm``, ``max_range_m`` (at the peak, at :attr:`DesignLink.p_min_dbm`),
        ``max_range_receiver_m`` (at the receiver model's P_r,min), ``max_range_table2_m`` (eq. 14
        with Table 2), ``coverage_angle_deg`` (the narrower of the two planes, with lens),
        ``coverage_angle_{azimuth,elevation}[_bare]_deg``, receiver figures and the budget in dB.
    """
    cuts = dict(cuts) if cuts is not None else {p: dl.cut(p) for p in ("azimuth", "elevation")}
    d = dl.design
    lam = d.tag.wavelength_m
    peak = max(float(np.max(c.rcs_lens_m2)) for c in cuts.values())
    peak_bare = max(float(np.max(c.rcs_bare_m2)) for c in cuts.values())
    pt, gt, gr, _ = radar_terms(d)
    g_peak = math.sqrt(peak / dl.budget.total * 4 * math.pi) / lam
    r_peak = float(max_range_m(pt, gt, gr, lam, peak, float(dbm_to_w(dl.p_min_dbm))))
    r_rx = float(max_range_m(pt, gt, gr, lam, peak, float(dbm_to_w(dl.rx.min_detectable_dbm))))
    deg = math.degrees
    out: dict[str, Any] = {
        "peak_rcs_m2": peak,
        "peak_rcs_dbsm": float(db10(peak)),
        "peak_gain_dbi": float(db10(g_peak)),
        "peak_rcs_bare_dbsm": float(db10(peak_bare)),
        "paper_rcs_dbsm": float(db10(TABLE2["rcs_m2"])),
        "max_range_m": r_peak,
        "max_range_receiver_m": r_rx,
        "max_range_table2_m": table2_max_range_m(),
        "p_min_dbm": dl.p_min_dbm,
        "p_min_source": dl.p_min_source,
        "coverage_angle_deg": min(deg(c.coverage_lens_rad) for c in cuts.values()),
        "coverage_angle_bare_deg": min(deg(c.coverage_bare_rad) for c in cuts.values()),
        "coverage_angle_is_lower_bound": any(c.lens_span_at_edge for c in cuts.values()),
        "noise_per_bin_dbm": dl.rx.noise_per_bin_dbm,
        "processing_gain_db": dl.rx.processing_gain_db,
        "required_snr_db": dl.rx.required_snr_db,
        "min_detectable_receiver_dbm": dl.rx.min_detectable_dbm,
        "snr_at_10m_db": float(dl.snr_db(10.0)),
        "loss_budget_db": {t.key: t.db for t in dl.budget.terms} | {"total": dl.budget.total_db},
    }
    for p, c in cuts.items():
        out[f"coverage_angle_{p}_deg"] = deg(c.coverage_lens_rad)
        out[f"coverage_angle_{p}_bare_deg"] = deg(c.coverage_bare_rad)
    return out


# --------------------------------------------------------------------------------------------
# Binding to the pixel-array beam model, the switch model and the lens
# --------------------------------------------------------------------------------------------
class BeamModelUnavailable(RuntimeError):
    """The tag's beam model could not be built (the lens or pixel-array packages lack a piece)."""


_PREFERRED = ("tag_beam_model", "model", "beam_model", "tag_model", "switch", "switch_model", "geometry", "geom", "lens_geometry", "lens")


def _find_instance(obj: Any, cls: type, depth: int = 3) -> Any:
    """The instance of ``cls`` in ``obj`` or its attributes / mapping values (a step's data).

    Attributes or keys with the usual names (``model``, ``beam_model``, ``switch``, ``geometry``...)
    are looked at first, so a step that also carries comparison models hands over its main one.
    """
    if obj is None or depth < 0:
        return None
    if isinstance(obj, cls):
        return obj
    for name in _PREFERRED:
        v = obj.get(name) if isinstance(obj, Mapping) else getattr(obj, name, None)
        if isinstance(v, cls):
            return v
    vals: Iterable[Any]
    if isinstance(obj, Mapping):
        vals = obj.values()
    elif hasattr(obj, "__dataclass_fields__"):
        vals = (getattr(obj, f) for f in obj.__dataclass_fields__)
    elif isinstance(obj, (list, tuple)):
        vals = obj
    else:
        vals = (v for k, v in vars(obj).items() if not k.startswith("_")) if hasattr(obj, "__dict__") else ()
    for v in vals:
        r = _find_instance(v, cls, depth - 1)
        if r is not None:
            return r
    return None


def array_build_for_design(design: "Design", array_data: Any = None, lens_data: Any = None) -> Any:
    """The pixel-array step's build of the design: its data when given, else built the same way.

    Returns
    -------
    object
        Holding the :class:`pixel_array.beams.TagBeamModel`, the switch model and the lens geometry
        (``tagdesign.steps.array.ArrayBuild``).

    Raises
    ------
    BeamModelUnavailable
        If the lens/pixel-array pieces needed are missing.
    """
    from pixel_array.beams import TagBeamModel

    if _find_instance(array_data, TagBeamModel) is not None:
        return array_data
    try:
        from .steps.array import build_array
    except ImportError as exc:
        raise BeamModelUnavailable(f"the pixel-array beam model for this design is not available ({exc})") from None
    return build_array(design, lens_data)


def beam_model_for_design(design: "Design", array_data: Any = None, lens_data: Any = None) -> Any:
    """The design's :class:`pixel_array.beams.TagBeamModel` (from the array step's data, or built)."""
    from pixel_array.beams import TagBeamModel

    return _find_instance(array_build_for_design(design, array_data, lens_data), TagBeamModel)


def switch_model_for_design(design: "Design", array_data: Any = None) -> Any:
    """The design's :class:`pixel_array.switch.SwitchModel` behind its λ/4 stub (from the array step).

    Built from the design's Touchstone files ([switch] s2p_on/s2p_off, else CEL's measured
    CE3520K3 data) on the bottom dielectric (paper section 4.2), as the array step builds it.
    """
    from pixel_array import switch as sw

    m = _find_instance(array_data, sw.SwitchModel)
    if m is not None:
        return m
    from .steps.array import build_array_light  # no ray trace needed for the switch

    return build_array_light(design).switch_model


def switch_term(design: "Design", switch_model: Any, source: str | None = None, measured: bool = False) -> BudgetTerm:
    """The switch modulation-efficiency term from a :class:`pixel_array.switch.SwitchModel`.

    A cross-polarized radar sees the port-to-port transfer keyed by the switch,
    ``|T_on − T_off|²/4`` (:func:`pixel_array.switch.crosspol_modulation_efficiency`); a
    co-polarized one the port reflection ``S11 = T − 1`` of the same junction, ``|S11_on − S11_off|²/4``.

    Parameters
    ----------
    design : Design
        Carrier frequency and radar polarization.
    switch_model : SwitchModel
        The switch's two states.
    source : str, optional
        Source string (default: the model's Touchstone files).
    measured : bool
        Mark the term as measured.

    Returns
    -------
    BudgetTerm
    """
    from pixel_array import switch as sw

    f = design.tag.frequency_hz
    if design.radar.cross_polarized:
        eta = sw.crosspol_modulation_efficiency(switch_model, f)
        name = "switch modulation efficiency |T_on − T_off|²/4 (cross-polarized)"
    else:
        s_on = sw.crosspol_transfer(switch_model.gamma_on(f)) - 1.0
        s_off = sw.crosspol_transfer(switch_model.gamma_off(f)) - 1.0
        eta = float(np.abs(s_on - s_off) ** 2 / 4)
        name = "switch modulation efficiency |S11_on − S11_off|²/4 (co-polarized)"
    if source is None:
        files = f"{Path(str(switch_model.on_path)).name} / {Path(str(switch_model.off_path)).name}"
        stub = getattr(switch_model, "stub", None)
        source = (f"pixel_array.switch: {switch_model.part} {'built-in CEL' if getattr(switch_model, 'builtin', False) else 'measured'} "
                  f"S-parameters ({files}) at {f / 1e9:g} GHz"
                  + (f", λ/4 stub {stub.length_m * 1e3:.2f} mm" if stub is not None else ""))
    return BudgetTerm("modulation_efficiency", name, max(float(eta), 1e-30), source, measured)


def switch_term_from_touchstone(design: "Design", s2p_on: str | Path, s2p_off: str | Path) -> BudgetTerm:
    """The modulation-efficiency term from measured switch Touchstone files (bench verification).

    The measured two-port states go behind the same λ/4 stub as the model's.

    Raises
    ------
    pixel_array.errors.ArrayError
        If a file is missing or not a 50 Ω two-port.
    """
    from pixel_array import switch as sw

    stub = getattr(switch_model_for_design(design), "stub", None)
    m = sw.load_switch(s2p_on, s2p_off, stub=stub, part=design.switch.part)
    return switch_term(design, m, source=f"measured: {s2p_on} (ON), {s2p_off} (OFF)", measured=True)


def patch_term(beam_model: Any) -> BudgetTerm:
    """Round-trip patch radiation efficiency η² of the beam model's patches."""
    eta = float(beam_model.patch_efficiency)
    src = beam_model.info.get("patch_efficiency_source") if isinstance(beam_model.info, Mapping) else None
    return BudgetTerm("patch_efficiency", f"patch radiation efficiency, receive and re-radiate (η = {eta:.3g})",
                      eta**2, src or "pixel_array.beams.TagBeamModel.patch_efficiency")


def dielectric_attenuation_np_per_m(eps_r: float, loss_tangent: float, wavelength_m: float) -> float:
    """Power attenuation constant of a low-loss dielectric, ``α = k0 √εr tan δ`` (1/m, nepers of power).

    A plane wave through thickness t keeps ``exp(−α t)`` of its power (``4.343 α t`` dB lost).
    """
    return 2 * math.pi / wavelength_m * math.sqrt(eps_r) * loss_tangent


def lens_transmission(eps_r: float, loss_tangent: float, wavelength_m: float, aperture_m: float,
                      center_thickness_m: float, radius_m: float, edge_illumination: float = 1.0,
                      n_rings: int = 400) -> float:
    """One-way gain factor of the lens's dielectric loss, weighted over the illuminated aperture.

    The field through radius r is attenuated by ``exp(−α t(r)/2)`` with ``t(r) = t_c − 2 (R −
    √(R² − r²))`` the biconvex thickness. The aperture's gain scales with the square of its
    illumination-weighted mean field, so the factor is ``(∫ w e^{−α t/2} r dr / ∫ w r dr)²`` with
    ``w(r) = C + (1 − C)(1 − (r/a)²)`` the parabolic-on-pedestal illumination (edge amplitude C)
    of the beam model.

    Parameters
    ----------
    eps_r, loss_tangent : float
        Lens material.
    wavelength_m : float
        Free-space wavelength (m).
    aperture_m : float
        Clear aperture D (m).
    center_thickness_m : float
        Vertex-to-vertex thickness t_c (m).
    radius_m : float
        Radius of curvature of both surfaces R (m), R >= D/2.
    edge_illumination : float
        Aperture edge amplitude C (1 = uniform).
    n_rings : int
        Radial integration points.

    Returns
    -------
    float
        One-way power factor (<= 1); the round trip is its square.
    """
    a = aperture_m / 2
    r = (np.arange(n_rings) + 0.5) / n_rings * a
    t = np.clip(center_thickness_m - 2 * (radius_m - np.sqrt(np.maximum(radius_m**2 - r**2, 0.0))), 0.0, None)
    w = edge_illumination + (1 - edge_illumination) * (1 - (r / a) ** 2)
    amp = np.exp(-0.5 * dielectric_attenuation_np_per_m(eps_r, loss_tangent, wavelength_m) * t)
    return float((np.sum(w * amp * r) / np.sum(w * r)) ** 2)


def lens_reflection_factor(eps_r: float) -> float:
    """Round-trip power kept past the lens's two surfaces at normal incidence, ``(1 − |Γ|²)⁴``.

    ``Γ = (n − 1)/(n + 1)`` per surface (Fresnel); four crossings in and out. Multiple
    reflections inside the lens add with a phase that varies over the aperture; this is their mean.
    """
    n = math.sqrt(eps_r)
    return (1 - ((n - 1) / (n + 1)) ** 2) ** 4


def lens_geometry_for_design(design: "Design", lens_data: Any = None) -> Any:
    """The design's :class:`lens.equations.LensGeometry` (from the lens step's data, or built as the
    array step builds it)."""
    from .steps.array import lens_geometry_for

    return lens_geometry_for(design, lens_data)


def lens_terms(design: "Design", geom: Any, edge_illumination: float = 1.0) -> list[BudgetTerm]:
    """The lens's two terms: dielectric loss (aperture-weighted, round trip) and surface reflections."""
    mat = design.lens.material
    lam = design.tag.wavelength_m
    one_way = lens_transmission(mat.eps_r, mat.loss_tangent, lam, float(geom.aperture_m),
                                float(geom.center_thickness_m), float(geom.radius_m), edge_illumination)
    alpha_db_mm = 10 * math.log10(math.e) * dielectric_attenuation_np_per_m(mat.eps_r, mat.loss_tangent, lam) * 1e-3
    return [
        BudgetTerm("lens_loss", f"lens dielectric loss, in and out ({mat.name}, aperture-weighted)", one_way**2,
                   f"α = k0 √εr tan δ = {alpha_db_mm:.4f} dB/mm (εr {mat.eps_r:g}, tan δ {mat.loss_tangent:g}: "
                   f"{mat.source}) through the lens of {float(geom.center_thickness_m) * 1e3:.2f} mm centre thickness, "
                   f"weighted by the beam model's illumination (edge {edge_illumination:.2f})"),
        BudgetTerm("lens_reflection", "lens surface reflections, 2 surfaces in and out (normal incidence)",
                   lens_reflection_factor(mat.eps_r), f"Fresnel |Γ|² = ((n−1)/(n+1))², n = √{mat.eps_r:g}"),
    ]


LENS_KEYS = ("lens_loss", "lens_reflection")
"""Budget terms that belong to the lens (dropped for the bare array)."""


_CACHE: dict[Any, DesignLink] = {}


def design_link(design: "Design", array_data: Any = None, lens_data: Any = None,
                replacements: Sequence[BudgetTerm] = ()) -> DesignLink:
    """Build the link of a design: beam model, loss budget (with ``[link]`` overrides), receiver.

    Parameters
    ----------
    design : Design
        Validated design.
    array_data, lens_data : Any, optional
        The ``array`` and ``lens`` build steps' data (their models are reused rather than rebuilt).
    replacements : sequence of BudgetTerm
        Terms replacing the model's (e.g. measured), applied after the design file's overrides.

    Returns
    -------
    DesignLink

    Raises
    ------
    BeamModelUnavailable
        If the lens or pixel-array model cannot be built.
    DesignError
        On inconsistent ``[link]`` settings.
    """
    # cache only self-built links: the design's SI fields plus every raw key (some live only in raw)
    key = None
    if array_data is None and lens_data is None:
        try:
            key = (design, repr(sorted((k, sorted(v.items())) for k, v in design.raw.items())), tuple(replacements))
            hash(key)
        except TypeError:
            key = None
    if key is not None and key in _CACHE:
        return _CACHE[key]
    from pixel_array import beams

    from lens.equations import LensGeometry
    from pixel_array.switch import SwitchModel

    s = link_settings(design)
    ab = array_build_for_design(design, array_data, lens_data)
    model = _find_instance(ab, beams.TagBeamModel)
    eta_p = float(model.patch_efficiency)
    geom = _find_instance(lens_data, LensGeometry) or _find_instance(ab, LensGeometry) or \
        lens_geometry_for_design(design, lens_data)
    switch = _find_instance(ab, SwitchModel) or switch_model_for_design(design)
    terms = [*lens_terms(design, geom, float(model.edge_illumination)), patch_term(model), cross_pol_term(design, s),
             switch_term(design, switch), square_wave_term(design, s)]
    budget = apply_overrides(LossBudget(tuple(terms)), s)
    for t in replacements:
        budget = budget.with_term(t)
    notes = []
    if not design.radar.cross_polarized:
        notes.append(f"radar {design.radar.name!r} is co-polarized: the tag's co-polarized port reflection is "
                     "modulated, and static clutter is not suppressed (paper section 6.2)")
    p_min, p_src = min_detectable_dbm(design, s)
    # the patch efficiency is a budget term, so take it out of the model's gain (no double count)
    gl = lambda az, el: beams.tag_gain(model, az, el) / eta_p  # noqa: E731
    gb = lambda az, el: beams.bare_array_gain(model, az, el) / eta_p  # noqa: E731
    dl = DesignLink(design=design, settings=s, gain_lens=gl, gain_bare=gb, budget=budget,
                    budget_bare=budget.without(*LENS_KEYS), rx=design_receiver(design, s), p_min_dbm=p_min,
                    p_min_source=p_src, notes=tuple(notes), beam_model=model, lens_geometry=geom)
    if key is not None:
        if len(_CACHE) >= 8:
            _CACHE.pop(next(iter(_CACHE)))
        _CACHE[key] = dl
    return dl


# --------------------------------------------------------------------------------------------
# The contract for the capture simulator and bench verification
# --------------------------------------------------------------------------------------------
def predicted_rcs_m2(design: "Design", az_rad: float | np.ndarray = 0.0, el_rad: float | np.ndarray = 0.0, *,
                     lens: bool = True, link: DesignLink | None = None) -> float | np.ndarray:
    """The modulated RCS of one f_m sideband the design predicts towards (az, el) (m²).

    Parameters
    ----------
    design : Design
    az_rad, el_rad : float or ndarray
        Radar direction in the tag frame (rad; az from the tag's +z towards +x, el towards +y).
    lens : bool
        With the lens (True) or the bare array.
    link : DesignLink, optional
        A prebuilt link (e.g. with measured terms); default :func:`design_link`.

    Returns
    -------
    float or ndarray
        RCS (m²).
    """
    return (link or design_link(design)).rcs_m2(az_rad, el_rad, lens)


def snr_db(design: "Design", distance_m: float | np.ndarray, az_rad: float = 0.0, el_rad: float = 0.0, *,
           lens: bool = True, n_channels: int = 1, link: DesignLink | None = None) -> float | np.ndarray:
    """Per-chirp post-FFT SNR of one sideband peak on one Rx channel (dB).

    SNR = P_r(one sideband) − noise per range-FFT bin (k T0 F ENBW / T) − real-sampling loss,
    for the design's radar and ``[link]`` window.

    Parameters
    ----------
    design : Design
    distance_m : float or ndarray
        Radar-to-tag distance (m).
    az_rad, el_rad : float
        Radar direction in the tag frame (rad).
    lens : bool
        With the lens or the bare array.
    n_channels : int
        Rx channels combined coherently (1 = after the range FFT only).
    link : DesignLink, optional
        Prebuilt link.

    Returns
    -------
    float or ndarray
        SNR (dB).
    """
    return (link or design_link(design)).snr_db(distance_m, az_rad, el_rad, lens, n_channels)


def max_range_for_rcs_m(design: "Design", rcs_m2: float | np.ndarray, p_min_dbm: float | None = None) -> float | np.ndarray:
    """Eq. 14 maximum range of a tag of (e.g. measured) modulated RCS with the design's radar (m).

    Parameters
    ----------
    design : Design
    rcs_m2 : float or ndarray
        Modulated RCS of one sideband (m²).
    p_min_dbm : float, optional
        Minimum detectable power (dBm); default :func:`min_detectable_dbm`.
    """
    pt, gt, gr, lam = radar_terms(design)
    p = min_detectable_dbm(design)[0] if p_min_dbm is None else p_min_dbm
    out = max_range_m(pt, gt, gr, lam, rcs_m2, float(dbm_to_w(p)))
    return float(out) if np.ndim(out) == 0 else out


def stated_power_snr_db(design: "Design", rx: ReceiverFigures | None = None) -> tuple[float, float] | None:
    """The per-bin SNR and per-chirp detection probability at the radar's stated P_r,min.

    Returns
    -------
    (snr_db, pd) or None
        None if the profile states no minimum received power.
    """
    p = design.radar.min_received_power_dbm
    if p is None:
        return None
    rx = rx or design_receiver(design)
    snr = float(snr_from_power_db(float(p), rx))
    return snr, float(detection_probability(from_db(snr), rx.false_alarm_probability))
