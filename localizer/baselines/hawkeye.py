"""Hawkeye (Bae et al., MobiSys 2023) as a localizer back-end.

Fast-time modulated tag (180° flips by a square wave at f_mod ≈ 150 kHz); the M chirps of a capture
are concatenated and transformed by one long FFT (HD-FMCW, from OmniScatter): static clutter repeats
every chirp and lands on a comb every M bins, which is nulled; the tag's lines sit on a comb offset
by r_t = M frac(f_mod T_rep). The strongest comb in the tag band is taken, its ≈K values are
inverse transformed into one clutter-free chirp, zero-padded, and the two sidebands f_mod ± f_b give
the range from their spacing. One Rx channel, no angle. Follows the public MATLAB code as described
in ``shared/reference/baselines.md`` section 2.

Deliberate choices about the quirks listed there (:class:`HawkeyeConfig` fields):

* f_s, B and the 150 kHz centre were hard-coded: **fixed**, they come from the radar profile and
  from ``f_center_hz`` (default 150 kHz).
* The swapped min/max f_mod variables: **fixed**; the search band is
  [f_center - 9 kHz - F_R, f_center + 9 kHz + F_R], which is what the code ends up searching.
* Tag offset 0.173 m (their tag's internal delay): **not applied** by default
  (``tag_offset_m=0.0``) since simulated tags have none; set 0.173 to reproduce.
* "T_rep an integer multiple of 1/f_mod works best" (puts the tag on the nulled clutter comb):
  **not followed**; scenarios pick f_mod with a stable non-zero comb offset
  (:func:`comb_friendly_fmod_hz`).
* Sinc fit with Δφ = 16πR/λ (twice the expected phase): the optional fit is **not implemented**;
  range is the zero-padded peak spacing (the code's default path above 3 m).
* Line-width growth "until the next bin is below half the peak and half the noise": read as
  below (peak + noise)/2 (read as below both, a strong line's skirt widens it to M/2 and zeroes
  the other tags' combs).
* Static and mobile modes, ±70 Hz mobile comb window, 40-chirp mobile interval, clutter guard
  g = 8 * 8192/(K+1), noise level near Nyquist, no range-Doppler compensation: **reproduced**.

References
----------
DragonFly paper section 2 (fast vs slow time), 3.1 (intra-chirp modulation), 7.2 and Fig. 19b
(Hawkeye's spectrum under motion), Table 1 (16.7 s = 8192 x 2048 samples at 1 MSPS). Bae et al.,
MobiSys 2023, doi:10.1145/3581791.3596869; code smilelabkaist/Hawkeye.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.fft
from scipy.signal import argrelmax, zoom_fft

from firmware_config.radar import RadarProfile

from ..errors import LocalizerError
from ._common import C0, BaselineFix

METHOD = "hawkeye"


@dataclass(frozen=True)
class HawkeyeConfig:
    """Hawkeye processing settings (SI; defaults are the published code's unless noted).

    Parameters
    ----------
    rx_index : int
        The one Rx channel used (0; the code's default 1 is 1-based).
    mode : str
        ``static`` (one fix per capture) or ``mobile`` (a fix every ``mobile_interval`` chirps).
    f_center_hz : float
        Centre of the tag band (150 kHz).
    max_range_m : float
        Maximum range R_max (100 m); F_R = 0.3 kHz/m * R_max * 8192/(K+1).
    pad_factor : int
        Zero-padding of the one-chirp spectrum (1024); evaluated by a zoom FFT over the tag band only.
    mobile_interval : int
        Chirps between mobile-mode fixes (40).
    mobile_window_hz : float
        Half-width kept around each tag comb line in mobile mode, on the long-FFT axis (70 Hz).
    dc_search_hz : float
        Window around 0 Hz where the clutter (DC) line is looked for (100 Hz).
    guard_bins_8192 : float
        Clutter guard half-width for K = 8192 (8 bins), scaled by 8192/(K+1).
    tag_offset_m : float
        Constant subtracted from every range (m); the code's 0.173 m is its tag's delay.
    """

    rx_index: int = 0
    mode: str = "static"
    f_center_hz: float = 150e3
    max_range_m: float = 100.0
    pad_factor: int = 1024
    mobile_interval: int = 40
    mobile_window_hz: float = 70.0
    dc_search_hz: float = 100.0
    guard_bins_8192: float = 8.0
    tag_offset_m: float = 0.0

    def with_changes(self, **kw) -> "HawkeyeConfig":
        """A copy with some fields replaced."""
        return replace(self, **kw)


def comb_friendly_fmod_hz(f_center_hz: float, t_rep_s: float, fraction: float = 0.5) -> float:
    """Tag modulation frequency near ``f_center_hz`` whose comb offset is ``fraction`` of M (Hz).

    The tag's lines sit at comb offset r_t = M frac(f_mod T_rep) (baselines.md section 2, step 1);
    fraction 0 would put them on the clutter comb that Hawkeye nulls.

    Parameters
    ----------
    f_center_hz : float
        Wanted modulation frequency (Hz).
    t_rep_s : float
        Chirp repetition period (s).
    fraction : float
        Wanted frac(f_mod T_rep), in (0, 1).

    Returns
    -------
    float
        f_mod = (floor(f_center T_rep) + fraction) / T_rep (Hz).
    """
    return (math.floor(f_center_hz * t_rep_s) + fraction) / t_rep_s


def comb_offset_bins(f_mod_hz: float, t_rep_s: float, n_chirps: int) -> float:
    """Comb offset r_t = M frac(f_mod T_rep) of a static tag's lines (long-FFT bins)."""
    return n_chirps * ((f_mod_hz * t_rep_s) % 1.0)


@dataclass(frozen=True)
class Comb:
    """One picked tag comb: offset, peak bin, half-width, peak and noise magnitudes."""

    offset: int
    peak_bin: int
    half_width: int
    peak: float
    noise: float

    @property
    def snr_db(self) -> float:
        """20 log10(peak / noise level) (dB)."""
        return 20.0 * math.log10(self.peak / self.noise) if self.noise > 0 and self.peak > 0 else math.nan


def _frame_signal(frame: np.ndarray, profile: RadarProfile, config: HawkeyeConfig) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.ndim != 3:
        raise LocalizerError(f"frame shape {frame.shape}: expected (n_chirps, n_rx, n_samples)")
    if not 0 <= config.rx_index < frame.shape[1]:
        raise LocalizerError(f"hawkeye rx_index {config.rx_index}: allowed 0..{frame.shape[1] - 1}")
    return frame[:, config.rx_index, :]


def hd_fmcw(frame: np.ndarray, profile: RadarProfile, config: HawkeyeConfig = HawkeyeConfig()
            ) -> tuple[np.ndarray, int]:
    """Steps 1-2: long FFT of the concatenated chirps with the clutter comb nulled.

    Parameters
    ----------
    frame : ndarray, shape (M, n_rx, K)
        IF samples (real or complex); idle time between chirps is discarded.
    profile : RadarProfile
    config : HawkeyeConfig

    Returns
    -------
    spectrum : ndarray, complex, shape (K M,)
        Uncentred long-FFT / L with the clutter comb zeroed; bin i is at i f_s/L (wrapping).
    guard : int
        Clutter guard half-width g (bins).
    """
    x = _frame_signal(frame, profile, config)
    m, k = x.shape
    L = m * k
    X = scipy.fft.fft(x.reshape(-1)) / L
    df = profile.sample_rate_hz / L
    nd = max(1, int(round(config.dc_search_hz / df)))
    cand = np.r_[np.arange(0, nd + 1), np.arange(L - nd, L)]
    dc = int(cand[np.argmax(np.abs(X[cand]))])
    g = int(round(config.guard_bins_8192 * 8192 / (k + 1)))
    idx = (np.arange(L) - dc) % m
    X = X.copy()
    X[(idx <= g) | (idx >= m - g)] = 0.0
    return X, g


def _band_bins(profile: RadarProfile, L: int, lo_hz: float, hi_hz: float) -> np.ndarray:
    df = profile.sample_rate_hz / L
    return np.arange(max(1, int(math.ceil(lo_hz / df))), min(L // 2, int(math.floor(hi_hz / df))) + 1)


def f_range_hz(profile: RadarProfile, config: HawkeyeConfig) -> float:
    """F_R = 0.3 kHz per metre * R_max * 8192/(K+1) (Hz): half-width of the tag band beyond ±9 kHz."""
    return 0.3e3 * config.max_range_m * 8192 / (profile.n_samples + 1)


def pick_combs(X: np.ndarray, n_chirps: int, guard: int, n_tags: int, profile: RadarProfile,
               config: HawkeyeConfig = HawkeyeConfig()) -> list[Comb]:
    """Steps 3-4: noise level, then the strongest comb in the tag band, ``n_tags`` times.

    Each pick's lines (±half-width around every M-th bin) are zeroed before the next pick.

    Parameters
    ----------
    X : ndarray, complex, shape (L,)
        Clutter-nulled long spectrum from :func:`hd_fmcw`.
    n_chirps : int
        M.
    guard : int
        Starting line half-width g (bins).
    n_tags : int
        Number of combs to pick; each pick's lines are zeroed before the next.
    profile : RadarProfile
    config : HawkeyeConfig

    Returns
    -------
    list of Comb
    """
    L = len(X)
    m = n_chirps
    fs = profile.sample_rate_hz
    A = np.abs(X).copy()
    nb = _band_bins(profile, L, 0.49995 * fs, 0.49999 * fs)
    noise = float(A[nb].max()) if len(nb) else float(np.median(A))
    fr = f_range_hz(profile, config)
    band = _band_bins(profile, L, config.f_center_hz - 9e3 - fr, config.f_center_hz + 9e3 + fr)
    out = []
    for _ in range(n_tags):
        if not np.any(A[band] > 0):
            break
        p = int(band[np.argmax(A[band])])
        peak = float(A[p])
        h = guard
        # grow the line's half-width from g until the next bin falls below half the peak plus half the
        # noise level (our reading of "below half the peak and half the noise": a -6 dB width above
        # the floor; the other reading, below both, lets a strong line's skirt swallow the spectrum)
        while h < m // 2 - 1:
            nxt = max(A[(p + h + 1) % L], A[(p - h - 1) % L])
            if nxt < 0.5 * (peak + noise):
                break
            h += 1
        out.append(Comb(p % m, p, h, peak, noise))
        idx = (np.arange(L) - p) % m
        A[(idx <= h) | (idx >= m - h)] = 0.0
    return out


def _one_chirp_spectrum(y: np.ndarray, profile: RadarProfile, config: HawkeyeConfig
                        ) -> tuple[np.ndarray, np.ndarray]:
    """|Z| of one chirp zero-padded ×pad_factor, on the tag band only (zoom FFT); (freqs_hz, |Z|)."""
    k = len(y)
    fs = profile.sample_rate_hz
    fr = f_range_hz(profile, config)
    lo, hi = config.f_center_hz - fr - 10e3, config.f_center_hz + fr + 10e3
    lo, hi = max(lo, 0.0), min(hi, 0.5 * fs)
    dfz = fs / (config.pad_factor * k)
    n = int(round((hi - lo) / dfz)) + 1
    z = zoom_fft(y, [lo, lo + (n - 1) * dfz], m=n, fs=fs, endpoint=True)
    return lo + np.arange(n) * dfz, np.abs(z)


def sideband_range_m(y: np.ndarray, profile: RadarProfile, config: HawkeyeConfig = HawkeyeConfig(),
                     n_lines: int | None = None) -> tuple[float, float, float]:
    """Steps 5-6: range from the spacing of the two largest sideband peaks of one chirp (m).

    Parameters
    ----------
    y : ndarray, shape (K,)
        One clutter-free chirp of the tag (complex).
    profile : RadarProfile
    config : HawkeyeConfig
    n_lines : int, optional
        K' (number of comb lines); default K.

    Returns
    -------
    range_m : float
        R = (Δf/2) c (K'-1) / (2 f_s B) - tag_offset (m); -tag_offset if the peaks merge.
    f_lo_hz, f_hi_hz : float
        The two peak frequencies (Hz).
    """
    k = len(y)
    kp = k if n_lines is None else n_lines
    f, a = _one_chirp_spectrum(y, profile, config)
    pk = argrelmax(a)[0]
    if len(pk) < 2:
        return math.nan, math.nan, math.nan
    top = pk[np.argsort(a[pk])[-2:]]
    f1, f2 = sorted(f[top])
    fs, B = profile.sample_rate_hz, profile.bandwidth_hz
    if f2 - f1 < 1.5 * fs / k:
        return -config.tag_offset_m, float(f1), float(f2)
    r = 0.5 * (f2 - f1) * C0 * (kp - 1) / (2.0 * fs * B) - config.tag_offset_m
    return float(r), float(f1), float(f2)


def _assign(combs: list[Comb], f_mods: list[float], t_rep: float, m: int) -> list[int]:
    """Attribute each comb to the tag whose predicted comb offset is nearest (greedy, strongest first)."""
    pred = [comb_offset_bins(f, t_rep, m) for f in f_mods]
    free = list(range(len(f_mods)))
    out = []
    for c in combs:
        d = [min(abs(c.offset - pred[i]) % m, m - abs(c.offset - pred[i]) % m) for i in free]
        out.append(free.pop(int(np.argmin(d))))
    return out


def localize_frame(frame: np.ndarray, profile: RadarProfile, f_mod_hz: float | Sequence[float], *,
                   config: HawkeyeConfig = HawkeyeConfig(), t0_s: float = 0.0,
                   tags: Sequence[str] | None = None) -> list[BaselineFix]:
    """Hawkeye on one capture of M chirps: range of each tag (no angles).

    Parameters
    ----------
    frame : ndarray, shape (M, n_rx, K)
        IF samples; one Rx (``config.rx_index``) is used.
    profile : RadarProfile
        Radar profile; chirps are assumed every ``profile.chirp_period_s``.
    f_mod_hz : float or sequence of float
        Each tag's modulation frequency (Hz); used only to say which picked comb is which tag.
    config : HawkeyeConfig
    t0_s : float
        Start time of the first chirp (s).
    tags : sequence of str, optional
        Labels; default ``f"{f_mod/1e3:g}kHz"``.

    Returns
    -------
    list of BaselineFix
        Static mode: one fix per tag at the capture's centre time. Mobile mode: one per tag every
        ``mobile_interval`` chirps at that chirp's centre. Azimuth and elevation are NaN.
    """
    fms = [float(f_mod_hz)] if np.isscalar(f_mod_hz) else [float(f) for f in f_mod_hz]
    labels = list(tags) if tags is not None else [f"{f / 1e3:g}kHz" for f in fms]
    if config.mode not in ("static", "mobile"):
        raise LocalizerError(f"hawkeye mode {config.mode!r}: allowed static, mobile")
    x = _frame_signal(frame, profile, config)
    m, k = x.shape
    if m < 2:
        raise LocalizerError(f"frame of {m} chirps: Hawkeye needs several chirps (the published code uses 2048)")
    t_rep = profile.chirp_period_s
    X, g = hd_fmcw(frame, profile, config)
    if m <= 2 * g + 2:
        raise LocalizerError(
            f"frame of {m} chirps of {k} samples: Hawkeye nulls ±{g} bins around every M-th bin of its long FFT "
            f"(guard 8 x 8192/(K+1)), which leaves nothing for M <= {2 * g + 2}; give more chirps per frame "
            "(the published code uses 2048 chirps of 8192 samples)")
    combs = pick_combs(X, m, g, len(fms), profile, config)
    owner = _assign(combs, fms, t_rep, m)
    L = m * k
    span = m * t_rep
    out = []
    for c, who in zip(combs, owner):
        if config.mode == "static":
            y = scipy.fft.ifft(X[c.offset::m])  # the K comb values -> one chirp, averaged over M
            r, _, _ = sideband_range_m(y, profile, config, n_lines=len(y))
            out.append(BaselineFix(t0_s + 0.5 * span, labels[who], r, math.nan, math.nan, c.snr_db, math.nan,
                                   METHOD, sampling_time_s=span, extra={"comb_offset": c.offset}))
        else:
            w = int(round(config.mobile_window_hz / (profile.sample_rate_hz / L)))
            idx = (np.arange(L) - c.peak_bin) % m
            keep = (idx <= w) | (idx >= m - w)
            band = np.zeros(L, bool)
            band[:L // 2] = True  # positive frequencies: the tag's band
            Y = np.where(keep & band, X, 0.0)
            yt = scipy.fft.ifft(Y).reshape(m, k)
            for n in range(0, m, config.mobile_interval):
                r, _, _ = sideband_range_m(yt[n], profile, config)
                out.append(BaselineFix(t0_s + n * t_rep + 0.5 * k / profile.sample_rate_hz, labels[who], r,
                                       math.nan, math.nan, c.snr_db, math.nan, METHOD, sampling_time_s=span,
                                       chirp_index=n, extra={"comb_offset": c.offset}))
    return out
