"""The radar equation, receiver noise, FFT-window figures and the one SNR convention of the project.

This is the only place the radar equation (paper eq. 14), the thermal noise ``k T0 F B``, the
window figures and the dB conversions are written. The link budget (:mod:`tagdesign.link`), the
capture simulator (:mod:`localizer.simulate`) and the bench verification (:mod:`tagdesign.verify`)
all call it, so their SNRs are the same number for the same radar, tag and distance.

The SNR convention
------------------
:data:`SNR_CONVENTION` — **per-chirp, per-Rx-channel, post-range-FFT peak-bin SNR of one
modulation sideband, rectangular window**: the power of the FFT bin holding one sideband tone
(``f_m + f_b`` or ``f_m − f_b``) divided by the mean noise power of one bin, one chirp of
``N`` samples at ``f_S`` (sampling time ``T = N/f_S``), one receive channel, no window::

    SNR = P_r T / (k T0 F)          I/Q (complex) sampling
    SNR = P_r T / (2 k T0 F)        real (I-only) sampling: the image band's noise folds in

``P_r`` is the received power of that one sideband at the Rx port (eq. 14 with the sideband's
modulated RCS), ``F`` the receiver noise figure, ``T0`` = 290 K. This is the matched-filter
``E/N0`` of a tone of duration ``T``. Explicit conversions to the other figures people quote:

* a window ``w`` loses its equivalent noise bandwidth ``10 log10(ENBW)`` on a bin-centred tone
  (:func:`snr_with_window_db`; 1.76 dB for Hann);
* combining ``n`` Rx channels coherently (the angle FFT) adds ``10 log10(n)`` (:func:`snr_combined_db`);
* :func:`received_power_from_snr_w` is the inverse (P_r behind a measured SNR).

References
----------
DragonFly paper, section 7.3, eq. 14 and Table 2.
Skolnik, *Radar Handbook*, 3rd ed., ch. 1 (radar equation, ``k T0 B F`` with T0 = 290 K).
Harris, "On the use of windows for harmonic analysis with the DFT", Proc. IEEE 66(1), 1978
(coherent gain, ENBW).
Richards, *Fundamentals of Radar Signal Processing*, 2nd ed., ch. 5 (window losses), ch. 4 (the
bistatic radar equation).
"""

from __future__ import annotations

import numpy as np

# exact by the definition of the SI (2019); written out rather than imported from scipy.constants, whose
# import (~0.3 s: it loads numpy.testing) every command would pay. tests/test_radar_equation.py checks both.
C0 = 299_792_458.0
"""Speed of light in vacuum (m/s), exact (SI), equal to :data:`scipy.constants.c`."""
K_BOLTZMANN = 1.380649e-23
"""Boltzmann constant (J/K), exact (SI), equal to :data:`scipy.constants.k`."""
T0_K = 290.0
"""Reference temperature of the noise-figure definition (K), IEEE Std 161: ``k T0`` = −173.98 dBm/Hz."""

SNR_CONVENTION = ("per-chirp, per-Rx-channel, post-range-FFT peak-bin SNR of one modulation sideband, "
                  "rectangular window: P_r T / (k T0 F) for I/Q sampling, half that for real sampling")
"""The one SNR convention of the project (see the module docstring)."""

WINDOWS = ("hann", "hamming", "blackman", "rectangular")
"""Range-FFT windows known here (names for :func:`scipy.signal.get_window`; 'rectangular' = boxcar)."""


# --------------------------------------------------------------------------------------------
# dB helpers (power quantities)
# --------------------------------------------------------------------------------------------
def lin_to_db(x: float | np.ndarray) -> float | np.ndarray:
    """Power ratio → dB, ``10 log10(x)``; 0 → −inf without a warning.

    Parameters
    ----------
    x : float or ndarray
        Linear power ratio (>= 0).

    Returns
    -------
    float or ndarray
        dB (float for a scalar input).
    """
    with np.errstate(divide="ignore"):
        out = 10.0 * np.log10(np.asarray(x, dtype=float))
    return float(out) if np.ndim(out) == 0 else out


def db_to_lin(x_db: float | np.ndarray) -> float | np.ndarray:
    """dB → power ratio, ``10^(x/10)``.

    Parameters
    ----------
    x_db : float or ndarray
        Power ratio (dB).

    Returns
    -------
    float or ndarray
        Linear power ratio (float for a scalar input).
    """
    out = 10.0 ** (np.asarray(x_db, dtype=float) / 10.0)
    return float(out) if np.ndim(out) == 0 else out


def dbm_to_w(p_dbm: float | np.ndarray) -> float | np.ndarray:
    """Power in dBm → W."""
    return db_to_lin(p_dbm) * 1e-3


def w_to_dbm(p_w: float | np.ndarray) -> float | np.ndarray:
    """Power in W → dBm; 0 W → −inf."""
    return lin_to_db(np.asarray(p_w, dtype=float) * 1e3)


# --------------------------------------------------------------------------------------------
# The radar equation (eq. 14)
# --------------------------------------------------------------------------------------------
def received_power_w(pt_w: float, gt: float, gr: float, wavelength_m: float, rcs_m2: float | np.ndarray,
                     d_tx_m: float | np.ndarray, d_rx_m: float | np.ndarray | None = None) -> float | np.ndarray:
    """Power received from a target, the (bistatic) radar equation solved for ``P_r`` (W).

    ``P_r = P_t G_t G_r λ² σ / ((4π)³ d_tx² d_rx²)``; monostatic (``d_rx = d_tx = R``) it is
    the paper's eq. 14, ``P_t G_t G_r λ² σ / ((4π)³ R⁴)``.

    Parameters
    ----------
    pt_w : float
        Transmit power at the antenna port (W).
    gt, gr : float
        Transmit and receive antenna gains (linear).
    wavelength_m : float
        Carrier wavelength λ (m).
    rcs_m2 : float or ndarray
        Radar cross-section σ (m²); for a tag, the modulated RCS of one sideband.
    d_tx_m : float or ndarray
        Distance transmitter → target (m), > 0.
    d_rx_m : float or ndarray, optional
        Distance target → receiver (m); default ``d_tx_m`` (monostatic).

    Returns
    -------
    float or ndarray
        Received power (W), broadcast over the array inputs.

    References
    ----------
    DragonFly eq. 14; Richards ch. 4 (bistatic form).
    """
    d_tx = np.asarray(d_tx_m, dtype=float)
    d_rx = d_tx if d_rx_m is None else np.asarray(d_rx_m, dtype=float)
    out = pt_w * gt * gr * wavelength_m**2 * np.asarray(rcs_m2, dtype=float) / ((4 * np.pi) ** 3 * d_tx**2 * d_rx**2)
    return float(out) if np.ndim(out) == 0 else out


def max_range_m(pt_w: float, gt: float, gr: float, wavelength_m: float, rcs_m2: float | np.ndarray,
                p_min_w: float) -> float | np.ndarray:
    """Monostatic range at which the received power equals ``p_min_w`` (m) (eq. 14 inverted).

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
    out = (pt_w * gt * gr * wavelength_m**2 * np.asarray(rcs_m2, dtype=float) / ((4 * np.pi) ** 3 * p_min_w)) ** 0.25
    return float(out) if np.ndim(out) == 0 else out


def rcs_from_received_power(pr_w: float | np.ndarray, distance_m: float | np.ndarray, pt_w: float, gt: float,
                            gr: float, wavelength_m: float) -> float | np.ndarray:
    """RCS behind a received power, eq. 14 inverted: ``σ = P_r (4π)³ R⁴ / (P_t G_t G_r λ²)`` (m²).

    Parameters
    ----------
    pr_w : float or ndarray
        Received power (W).
    distance_m : float or ndarray
        One-way (monostatic) distance (m).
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

    References
    ----------
    DragonFly eq. 14.
    """
    out = np.asarray(pr_w, dtype=float) * (4 * np.pi) ** 3 * np.asarray(distance_m, dtype=float) ** 4 / (
        pt_w * gt * gr * wavelength_m**2)
    return float(out) if np.ndim(out) == 0 else out


# --------------------------------------------------------------------------------------------
# Noise and windows
# --------------------------------------------------------------------------------------------
def thermal_noise_power_w(bandwidth_hz: float | np.ndarray, noise_figure_db: float,
                          temperature_k: float = T0_K) -> float | np.ndarray:
    """Thermal noise referred to the receiver input, ``k T F B`` (W), T = T0 = 290 K by default.

    Parameters
    ----------
    bandwidth_hz : float or ndarray
        Noise bandwidth B (Hz).
    noise_figure_db : float
        Receiver noise figure F (dB).
    temperature_k : float
        Noise reference temperature (K); the noise-figure definition uses :data:`T0_K`.

    Returns
    -------
    float or ndarray
        Noise power (W).

    References
    ----------
    Skolnik ch. 1.
    """
    out = K_BOLTZMANN * temperature_k * db_to_lin(noise_figure_db) * np.asarray(bandwidth_hz, dtype=float)
    return float(out) if np.ndim(out) == 0 else out


def thermal_noise_dbm(bandwidth_hz: float | np.ndarray, noise_figure_db: float,
                      temperature_k: float = T0_K) -> float | np.ndarray:
    """:func:`thermal_noise_power_w` in dBm: ``−173.98 dBm/Hz + NF + 10 log10(B)`` at T0."""
    return w_to_dbm(thermal_noise_power_w(bandwidth_hz, noise_figure_db, temperature_k))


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
        window's peak-bin SNR loss against a rectangular window.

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
    from scipy import signal  # imported on use: `tagdesign --help` stays fast

    w = signal.get_window("boxcar" if window == "rectangular" else window, int(n_samples), fftbins=True)
    s1, s2 = float(np.sum(w)), float(np.sum(w * w))
    return s1 / n_samples, n_samples * s2 / s1**2


# --------------------------------------------------------------------------------------------
# The SNR convention and its conversions
# --------------------------------------------------------------------------------------------
def sideband_snr(pr_w: float | np.ndarray, chirp_duration_s: float, noise_figure_db: float, complex_sampling: bool,
                 temperature_k: float = T0_K) -> float | np.ndarray:
    """SNR of one sideband in the :data:`SNR_CONVENTION` (linear).

    ``P_r T / (k T F)`` for I/Q sampling, half that for real sampling.

    Parameters
    ----------
    pr_w : float or ndarray
        Received power of one modulation sideband at the Rx port (W).
    chirp_duration_s : float
        Sampling time of one chirp T = N / f_S (s).
    noise_figure_db : float
        Receiver noise figure (dB).
    complex_sampling : bool
        I/Q (True) or real (False) sampling.
    temperature_k : float
        Noise reference temperature (K), default :data:`T0_K`.

    Returns
    -------
    float or ndarray
        SNR (linear).

    References
    ----------
    DragonFly eq. 14 (P_r); Richards ch. 5 (FFT integration gain).
    """
    n0 = K_BOLTZMANN * temperature_k * db_to_lin(noise_figure_db)
    out = np.asarray(pr_w, dtype=float) * chirp_duration_s / n0 / (1.0 if complex_sampling else 2.0)
    return float(out) if np.ndim(out) == 0 else out


def sideband_snr_db(pr_w: float | np.ndarray, chirp_duration_s: float, noise_figure_db: float,
                    complex_sampling: bool, temperature_k: float = T0_K) -> float | np.ndarray:
    """:func:`sideband_snr` in dB (the :data:`SNR_CONVENTION`)."""
    return lin_to_db(sideband_snr(pr_w, chirp_duration_s, noise_figure_db, complex_sampling, temperature_k))


def received_power_from_snr_w(snr_db: float | np.ndarray, chirp_duration_s: float, noise_figure_db: float,
                              complex_sampling: bool, temperature_k: float = T0_K) -> float | np.ndarray:
    """Received sideband power behind an SNR in the :data:`SNR_CONVENTION` (W); inverse of :func:`sideband_snr_db`.

    ``P_r = SNR k T F / T_chirp`` (I/Q), twice that for real sampling.

    Parameters
    ----------
    snr_db : float or ndarray
        SNR in the convention (rectangular window, one channel, one chirp) (dB).
    chirp_duration_s : float
        Sampling time T = N / f_S (s).
    noise_figure_db : float
        Receiver noise figure (dB).
    complex_sampling : bool
        I/Q (True) or real (False) sampling.
    temperature_k : float
        Noise reference temperature (K).

    Returns
    -------
    float or ndarray
        P_r (W).
    """
    n0 = K_BOLTZMANN * temperature_k * db_to_lin(noise_figure_db)
    out = db_to_lin(snr_db) * n0 / chirp_duration_s * (1.0 if complex_sampling else 2.0)
    return float(out) if np.ndim(out) == 0 else out


def window_loss_db(n_samples: int, window: str) -> float:
    """Peak-bin SNR loss of a window against the rectangular one, ``10 log10(ENBW)`` (dB, >= 0).

    Exact for a tone centred on a bin (scalloping loss comes on top otherwise).
    """
    return float(lin_to_db(window_figures(n_samples, window)[1]))


def snr_with_window_db(snr_db: float | np.ndarray, n_samples: int, window: str) -> float | np.ndarray:
    """Convert an SNR in the :data:`SNR_CONVENTION` to the peak-bin SNR after a window (dB).

    Subtracts ``10 log10(ENBW)`` (:func:`window_loss_db`): 1.76 dB for Hann, 0 for rectangular.

    Parameters
    ----------
    snr_db : float or ndarray
        SNR, rectangular window (dB).
    n_samples : int
        FFT length N.
    window : str
        One of :data:`WINDOWS`.

    Returns
    -------
    float or ndarray
        SNR after the window (dB).
    """
    return snr_db - window_loss_db(n_samples, window)


def snr_without_window_db(snr_windowed_db: float | np.ndarray, n_samples: int, window: str) -> float | np.ndarray:
    """Inverse of :func:`snr_with_window_db`: a windowed peak-bin SNR back to the convention (dB)."""
    return snr_windowed_db + window_loss_db(n_samples, window)


def snr_combined_db(snr_db: float | np.ndarray, n_channels: int) -> float | np.ndarray:
    """SNR after coherently combining ``n_channels`` equal channels (dB): adds ``10 log10(n)``."""
    if int(n_channels) < 1:
        raise ValueError(f"n_channels = {n_channels!r}; allowed: an integer >= 1")
    return snr_db + lin_to_db(float(n_channels))
