"""The receiver side of the link: noise per range-FFT bin, detection, P_r,min and the SNR of a design.

SNRs here are in the project's one convention, :data:`firmware_config.radar_equation.SNR_CONVENTION`
(per chirp, one Rx channel, one sideband's peak bin, **rectangular window**): the number the
capture simulator's :func:`localizer.simulate.expected_snr_db` and the bench verification use.
The detector works after the ``[link] window``; its threshold is converted explicitly:
``SNR after the window = SNR − 10 log10(ENBW)`` (:func:`firmware_config.radar_equation.snr_with_window_db`).

References
----------
Skolnik, *Radar Handbook*, 3rd ed., ch. 1 (``k T0 B F``, T0 = 290 K).
Richards, *Fundamentals of Radar Signal Processing*, 2nd ed., ch. 6 (detection in complex
Gaussian noise: ``P_FA = exp(−T/σ²)``, ``P_D = Q₁(√(2χ), √(2T/σ²))``), ch. 5 (window losses).
Harris 1978 (ENBW); Albersheim's equation (Tufts & Cann 1983) for the cross-check of the required SNR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from firmware_config import radar_equation as req

if TYPE_CHECKING:  # pragma: no cover
    from firmware_config.radar import RadarProfile

    from ..design import Design


def processing_gain_db(n_samples: int, window: str = "hann", complex_sampling: bool = True) -> float:
    """SNR gain of one chirp's range FFT after a window: from the whole sampled IF band to one bin (dB).

    The IF noise bandwidth is ``f_S`` for I/Q sampling and ``f_S/2`` for real sampling, and one
    FFT bin after a window of ENBW ``β`` bins collects ``β f_S/N`` of it, so the gain is
    ``N/β`` (complex) or ``N/(2β)`` (real).

    Parameters
    ----------
    n_samples : int
        Samples per chirp N.
    window : str
        Window (:data:`firmware_config.radar_equation.WINDOWS`).
    complex_sampling : bool
        I/Q (True) or real (False) sampling.

    Returns
    -------
    float
        Processing gain (dB).
    """
    _, enbw = req.window_figures(n_samples, window)
    return float(req.lin_to_db(n_samples / enbw / (1.0 if complex_sampling else 2.0)))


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
        Per-bin SNR χ in the bin the detector sees (after its window) (linear).
    pfa : float
        False-alarm probability per cell.

    Returns
    -------
    float or ndarray
        Detection probability.
    """
    from scipy import stats  # ~0.4 s of import: only when a detection probability is computed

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
        Required SNR in the detector's bin (dB); about 13.2 dB for the defaults (Albersheim: 13.1 dB).

    Raises
    ------
    ValueError
        Unless 0 < pfa < pd < 1.
    """
    if not (0.0 < pfa < pd < 1.0):
        raise ValueError(f"need 0 < false-alarm probability < detection probability < 1; got pfa={pfa!r}, pd={pd!r}")
    from scipy import optimize

    f = lambda s_db: float(detection_probability(req.db_to_lin(s_db), pfa)) - pd  # noqa: E731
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
    complex_sampling : bool
        I/Q (True) or real (False) sampling.
    window : str
        The detector's range-FFT window.
    coherent_gain : float
        Window amplitude coherent gain Σw/N.
    enbw_bins : float
        Window equivalent noise bandwidth (bins).
    window_loss_db : float
        ``10 log10(ENBW)``: the window's peak-bin SNR loss against the rectangular convention (dB).
    processing_gain_db : float
        :func:`processing_gain_db` (dB).
    noise_per_bin_dbm : float
        Noise in one windowed FFT bin referred to the input, ``noise_if − processing gain`` (dBm).
    real_sampling_loss_db : float
        SNR loss of an I-only (real) receiver against I/Q: the image band's noise folds onto the
        signal, 3.01 dB (0 for I/Q) (dB, >= 0).
    false_alarm_probability, detection_probability : float
        Detection settings.
    required_snr_db : float
        Per-bin SNR the detector needs after its window (dB).
    detection_threshold_snr_db : float
        The same threshold in the SNR convention (rectangular window): ``required + window loss`` (dB).
    min_detectable_dbm : float
        The sideband power at that threshold (dBm): the receiver's P_r,min.
    """

    noise_figure_db: float
    if_bandwidth_hz: float
    noise_if_dbm: float
    chirp_duration_s: float
    complex_sampling: bool
    window: str
    coherent_gain: float
    enbw_bins: float
    window_loss_db: float
    processing_gain_db: float
    noise_per_bin_dbm: float
    real_sampling_loss_db: float
    false_alarm_probability: float
    detection_probability: float
    required_snr_db: float
    detection_threshold_snr_db: float
    min_detectable_dbm: float

    def snr_db(self, pr_w: float | np.ndarray) -> float | np.ndarray:
        """SNR of a received sideband power in the convention (rectangular window) (dB).

        Parameters
        ----------
        pr_w : float or ndarray
            Received power of one modulation sideband at the Rx port (W).
        """
        return req.sideband_snr_db(pr_w, self.chirp_duration_s, self.noise_figure_db, self.complex_sampling)

    def windowed_snr_db(self, snr_db: float | np.ndarray) -> float | np.ndarray:
        """An SNR in the convention converted to the detector's windowed bin (dB)."""
        return snr_db - self.window_loss_db


def receiver_figures(profile: "RadarProfile", window: str = "hann", pfa: float = 1e-6, pd: float = 0.9,
                     detection_snr_db: float | None = None) -> ReceiverFigures:
    """Noise floor, processing gain and minimum detectable power of one chirp on one Rx channel.

    Parameters
    ----------
    profile : RadarProfile
        Radar (noise figure, ADC rate, samples per chirp, I/Q or real sampling).
    window : str
        The detector's range-FFT window (:data:`firmware_config.radar_equation.WINDOWS`).
    pfa, pd : float
        False-alarm probability per range cell and detection probability.
    detection_snr_db : float, optional
        Use this required SNR after the window (dB) instead of the one computed from ``pfa`` and ``pd``.

    Returns
    -------
    ReceiverFigures
    """
    n, fs = profile.n_samples, profile.sample_rate_hz
    t = n / fs
    b_if = fs if profile.complex_sampling else 0.5 * fs
    cg, enbw = req.window_figures(n, window)
    w_loss = float(req.lin_to_db(enbw))
    need = required_snr_db(pfa, pd) if detection_snr_db is None else float(detection_snr_db)
    thr = need + w_loss
    p_min = req.received_power_from_snr_w(thr, t, profile.noise_figure_db, profile.complex_sampling)
    return ReceiverFigures(
        noise_figure_db=profile.noise_figure_db, if_bandwidth_hz=b_if,
        noise_if_dbm=float(req.thermal_noise_dbm(b_if, profile.noise_figure_db)), chirp_duration_s=t,
        complex_sampling=profile.complex_sampling, window=window, coherent_gain=cg, enbw_bins=enbw,
        window_loss_db=w_loss, processing_gain_db=processing_gain_db(n, window, profile.complex_sampling),
        noise_per_bin_dbm=float(req.thermal_noise_dbm(enbw / t, profile.noise_figure_db)),
        real_sampling_loss_db=0.0 if profile.complex_sampling else float(req.lin_to_db(2.0)),
        false_alarm_probability=pfa, detection_probability=pd, required_snr_db=need, detection_threshold_snr_db=thr,
        min_detectable_dbm=float(req.w_to_dbm(p_min)))


def snr_from_power_db(pr_dbm: float | np.ndarray, rx: ReceiverFigures) -> float | np.ndarray:
    """SNR of one sideband of received power ``pr_dbm`` in the convention (rectangular window) (dB).

    Parameters
    ----------
    pr_dbm : float or ndarray
        Received power of one modulation sideband at the Rx port (dBm).
    rx : ReceiverFigures
        Receiver figures.

    Returns
    -------
    float or ndarray
        SNR (dB), :data:`firmware_config.radar_equation.SNR_CONVENTION`.
    """
    return rx.snr_db(req.dbm_to_w(pr_dbm))


# --------------------------------------------------------------------------------------------
# The receiver of a design
# --------------------------------------------------------------------------------------------
def design_receiver(design: "Design") -> ReceiverFigures:
    """:func:`receiver_figures` of the design's radar with its ``[link]`` detector settings."""
    s = design.link
    return receiver_figures(design.radar, s.window, s.false_alarm_probability, s.detection_probability,
                            s.detection_snr_db)


def min_detectable_dbm(design: "Design") -> tuple[float, str]:
    """The minimum detectable power the range uses, and where it comes from.

    Returns
    -------
    (p_min_dbm, source) : (float, str)
    """
    s = design.link
    r = design.radar
    if s.min_power_from == "profile" or (s.min_power_from == "auto" and r.min_received_power_dbm is not None):
        return float(r.min_received_power_dbm), f"radar profile {r.name!r} (stated)"
    return design_receiver(design).min_detectable_dbm, (
        f"receiver model: NF {r.noise_figure_db:g} dB, {s.window} window, "
        f"P_FA {s.false_alarm_probability:g}, P_D {s.detection_probability:g}")


def radar_terms(design: "Design") -> tuple[float, float, float, float]:
    """(P_t (W), G_t, G_r (linear), λ (m)) of a design's radar at the tag's carrier (the centre of the sweep)."""
    r = design.radar
    return float(req.dbm_to_w(r.tx_power_dbm)), float(req.db_to_lin(r.tx_gain_dbi)), \
        float(req.db_to_lin(r.rx_gain_dbi)), design.tag.wavelength_m


def snr_vs_distance_db(design: "Design", rcs_m2: float, distance_m: np.ndarray | float,
                       rx: ReceiverFigures | None = None, n_channels: int = 1) -> np.ndarray | float:
    """SNR vs distance for a given modulated RCS, in the convention (dB).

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
        SNR of one sideband peak (dB), :data:`firmware_config.radar_equation.SNR_CONVENTION`
        (times ``n_channels``).
    """
    rx = rx or design_receiver(design)
    pt, gt, gr, lam = radar_terms(design)
    out = req.snr_combined_db(rx.snr_db(req.received_power_w(pt, gt, gr, lam, rcs_m2, distance_m)), n_channels)
    return float(out) if np.ndim(out) == 0 else out


def stated_power_snr_db(design: "Design", rx: ReceiverFigures | None = None) -> tuple[float, float, float] | None:
    """The SNR and per-chirp detection probability at the radar's stated P_r,min.

    Returns
    -------
    (snr_db, windowed_snr_db, pd) or None
        SNR in the convention, the same after the detector's window (dB), and the detection
        probability; None if the profile states no minimum received power.
    """
    p = design.radar.min_received_power_dbm
    if p is None:
        return None
    rx = rx or design_receiver(design)
    snr = float(snr_from_power_db(float(p), rx))
    w = float(rx.windowed_snr_db(snr))
    return snr, w, float(detection_probability(req.db_to_lin(w), rx.false_alarm_probability))
