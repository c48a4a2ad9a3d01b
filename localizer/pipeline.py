"""DragonFly single-radar 3D localization: chirps in, per-tag fixes out.

Per chirp (paper section 3): windowed FFT over fast time and beamforming over the Rx channels
(:mod:`localizer.spectrum`); for every tag of the frequency plan, its f_m + f_b and f_m - f_b peaks
inside its window, interpolated; range from half their difference; azimuth from the angle
spectrum at the peaks; radial phase from half the difference of their phases; elevation, radial
velocity and the Doppler correction of the range from :mod:`localizer.elevation`; 3D position
from the exact antenna geometry (:func:`localizer.tracker.solve_position`).

Radar frame: x right, y boresight, z up (m), origin at the profile's antenna coordinate origin;
azimuth = atan2(x, y) (positive towards +x), elevation = asin(z / |p|) (positive up).

Public contract (stable): :class:`TagChannel`, :class:`PipelineConfig`, :class:`Fix`,
:class:`Localizer` (``process_chirp``), :func:`track_capture`, :func:`iter_track`,
:func:`write_track_csv`, :data:`CSV_COLUMNS`.

References
----------
DragonFly paper, section 3 (eq. 3-11, Algorithm 1, section 3.3) and section 5 ("Sampling time").
"""

from __future__ import annotations

import csv
import math
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, NamedTuple

import numpy as np

from firmware_config.radar import C0, RadarProfile

from .array_geometry import TagArrayState, profile_geometry
from .elevation import ElevationConfig
from .errors import LocalizerError
from .tag_plan import TagChannel, parse_tags  # noqa: F401 (public names of this module)
from .spectrum import TagWindow, enbw_bins, measure_peaks, raw_spectra
from .tracker import Geometry, TagTracker, make_elevation_tracker


def _noop(done: int, total: int, what: str) -> None:
    return None


class PendingMeasurement(NamedTuple):
    """One tag's measurement on one chirp, held until its elevation tracker releases the chirp (SI).

    Attributes
    ----------
    t_s : float
        Chirp start time (s).
    tx : int
        Tx of the chirp.
    u_axis : float
        Direction cosine along the Rx axis from the two peaks.
    snr_db : float
        Per-channel rectangular-window SNR, power mean of the two peaks (dB).
    f_mod_hz : float
        Measured (f_up + f_lo) / 2 (Hz).
    truth_m : tuple of 3 floats
        Ground truth (m) or NaNs.
    theta : float
        Radial phase, Tx calibration removed (rad).
    tag_index : int
        Index of the tag in the plan.
    sigma_range_m : float
        1-sigma range of the chirp (m).
    sigma_u : float
        1-sigma direction cosine.
    """

    t_s: float
    tx: int
    u_axis: float
    snr_db: float
    f_mod_hz: float
    truth_m: tuple
    theta: float
    tag_index: int
    sigma_range_m: float
    sigma_u: float


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of the localization pipeline (SI).

    Attributes
    ----------
    window : str
        Fast-time window of the peak search and SNR (``hann``, ``hamming``, ``blackman``, ``rect``):
        Hann's 1/f^3 sidelobes keep clutter and the other sideband out of a tag's peaks.
    refine_window : str
        Window of the interpolation stage (default ``rect``: the unwindowed fit attains the
        Cramér–Rao bound, where Hann costs a factor ~2 in range noise; costs one more FFT per
        chirp). Set equal to ``window`` to skip the extra FFT.
    min_snr_db : float
        Detection threshold on both peaks' per-chirp SNR, else the tag yields no fix on that
        chirp. SNRs here (and in ``Fix.snr_db``) follow the simulator's convention: post-FFT SNR
        of one sideband in one Rx channel with a rectangular window (a^2 N / (4 sigma^2) for a real
        tone of amplitude a). The search itself runs on the beamformed, windowed spectrum, whose
        SNR is higher by 10 log10(n_rx) - 10 log10(ENBW) (+7.3 dB for 8 Rx and Hann): the
        default 8 dB is 15.3 dB there, a false-alarm probability below 1e-3 per chirp for a
        ~200-bin x 16-beam window.
    n_beams : int
        Coarse direction-cosine grid for the peak search.
    interp_half_bins : int
        FFT bins each side of a peak used by the interpolator.
    guard_bins : int
        Minimum separation of the two peaks (bins).
    newton_iterations : int
        Interpolator iterations.
    max_range_m : float
        Largest range searched when windows are derived (m).
    fmod_tolerance : float
        Relative uncertainty of a tag's oscillator frequency (fraction of f_m) for the first chirps;
        narrowed to ``fmod_tracking_tol_hz`` once the tag is tracked.
    fmod_tracking_tol_hz : float
        Tolerance on (f_up + f_lo)/2 once the tag's frequency is estimated (Hz).
    azimuth_from : str
        ``both`` (mean of the two peaks' direction cosines, weighted by SNR) or ``upper`` (the
        paper: the angle spectrum at the f_m + f_b peak).
    doppler_correction : bool
        Remove the range-Doppler shift v f_c / S from each chirp's range.
    chirps_per_chunk : int
        Chirps read and transformed at once by :func:`track_capture`.
    elevation : ElevationConfig
        Elevation tracker settings.
    max_sideband_imbalance_db : float
        A chirp whose two sideband peaks differ in power by more than this (dB), or by more than
        5 sigma of their measured SNRs' own scatter if that is larger, yields no fix: a tag's f_m +- f_b
        pair has equal powers (the square wave's c_1 = conj(c_-1)), and under strong clutter (issue 16,
        docs/localizer.md) a coherent disturbance of comparable size on both peaks shows as a 9-12 dB
        imbalance while it turns the radial phase by ~pi/2 -- the elevation slips of the moving
        cluttered scenes. Clean captures stay below ~1-3 dB. inf disables the gate.
    """

    window: str = "hann"
    refine_window: str = "rect"
    min_snr_db: float = 8.0
    n_beams: int = 24
    interp_half_bins: int = 2
    guard_bins: int = 2
    newton_iterations: int = 2
    max_range_m: float = 60.0
    fmod_tolerance: float = 0.005
    fmod_tracking_tol_hz: float = 400.0
    azimuth_from: str = "both"
    doppler_correction: bool = True
    chirps_per_chunk: int = 128
    elevation: ElevationConfig = field(default_factory=ElevationConfig)
    max_sideband_imbalance_db: float = 6.0


@dataclass(slots=True)
class Fix:
    """One tag's 3D position on one chirp (SI and degrees, radar frame).

    Attributes
    ----------
    t_s : float
        Time of the chirp's first sample (s); the position refers to the middle of the chirp.
    tag : str
        Tag id.
    range_m, azimuth_deg, elevation_deg : float
        Range |p| (m), azimuth atan2(x, y) (deg), elevation asin(z / |p|) (deg).
    x_m, y_m, z_m : float
        Position (m).
    snr_db : float
        Post-FFT SNR of one sideband in one Rx channel, rectangular window (the simulator's
        convention), the power mean of the two peaks, against the measured noise plus the clutter
        leakage left in the fit's bins (dB).
    radial_velocity_mps : float
        Radial velocity (m/s, positive away from the radar).
    tx_index : int
        Tx of the chirp.
    chirp_index : int
        Index of the chirp in its capture or stream.
    exception : bool
        The elevation hypothesis test (paper section 3.3) chose the velocity phase on this chirp.
    f_mod_hz : float
        Measured modulation frequency (f_up + f_lo) / 2 (Hz).
    range_chirp_m : float
        This chirp's own range from the two peaks, Doppler-corrected (m); ``range_m`` is the
        radial filter's (see ``ElevationConfig.smooth_range``), measured between the Tx/Rx phase
        centres (their mean path length).
    truth_x_m, truth_y_m, truth_z_m : float
        Ground truth at the middle of the chirp when the capture has it (m), else NaN.
    sigma_range_m, sigma_azimuth_deg, sigma_elevation_deg : float
        The estimator's own 1-sigma uncertainty of this fix: range (of ``range_chirp_m``) and
        azimuth from the Fisher information of the two sideband fits at their measured SNRs (the
        fit attains the Cramér–Rao bound, :mod:`localizer.bounds`); elevation from the elevation
        filter's posterior variance (the start-up's chirps: the three-chirp bound
        :func:`localizer.bounds.crb_elevation_deg` at the measured SNR). NaN when unknown.
    """

    t_s: float
    tag: str
    range_m: float
    azimuth_deg: float
    elevation_deg: float
    x_m: float
    y_m: float
    z_m: float
    snr_db: float
    radial_velocity_mps: float = math.nan
    tx_index: int = 0
    chirp_index: int = 0
    exception: bool = False
    f_mod_hz: float = math.nan
    range_chirp_m: float = math.nan
    truth_x_m: float = math.nan
    truth_y_m: float = math.nan
    truth_z_m: float = math.nan
    sigma_range_m: float = math.nan
    sigma_azimuth_deg: float = math.nan
    sigma_elevation_deg: float = math.nan


CSV_COLUMNS = [f.name for f in fields(Fix)]
"""Columns of the track CSV, in order (units in the names; angles in degrees)."""


_KERNEL_MIN_CHIRPS = 8  # active chirps per block from which the compiled tracking (track_batch) runs


class Localizer:
    """Localize the tags of a frequency plan, chirp by chirp (state lives here).

    Parameters
    ----------
    profile : RadarProfile
        The radar (``firmware_config.radar``).
    tags : list of TagChannel or dict, or plan dict ``{"tags": [...]}``
        Tags to track; identities come from here.
    config : PipelineConfig
    calibration : ndarray of complex, shape (n_rx,), optional
        Per-Rx complex gain (capture ``calibration``), divided out of each channel.
    tx_calibration : ndarray of complex, shape (n_tx,), optional
        Per-Tx complex gain; its phase is removed from the radial phase.
    virtual_calibration : ndarray of complex, shape (n_tx, n_rx), optional
        Per-(Tx, Rx) gain on top of ``tx_calibration * calibration`` (the capture's
        ``/virtual_calibration``): each chirp's Rx channels are divided by ``calibration * v[tx]``.

    Notes
    -----
    Any layout the capture format states is used as stored (:mod:`localizer.array_geometry`):
    either Tx order, Tx offset in x, Rx along any line in the x-z plane, two or three Tx; azimuth
    over the virtual array where Tx at one height differ in x, elevation from the Tx heights.

    Raises
    ------
    LocalizerError
        For tags outside the IF band, invalid calibration shapes or configuration.
    """

    batch_kernels = True
    """Track blocks of >= 8 chirps with the compiled kernels (:mod:`localizer.track_batch`, the same fixes);
    False: the Python reference for every block (the live path, one chirp per call, always runs it)."""

    def __init__(self, profile: RadarProfile, tags: Any, config: PipelineConfig = PipelineConfig(),
                 calibration: np.ndarray | None = None, tx_calibration: np.ndarray | None = None,
                 virtual_calibration: np.ndarray | None = None):
        self.profile = profile
        self.config = config
        self.tags = parse_tags(tags)
        if config.azimuth_from not in ("both", "upper"):
            raise LocalizerError(f"PipelineConfig.azimuth_from = {config.azimuth_from!r}; allowed: both, upper")
        n = profile.n_samples
        self.n = n
        self.fs = profile.sample_rate_hz
        self.bin_hz = self.fs / n
        self.f_c = profile.f0_hz + 0.5 * profile.bandwidth_hz
        self.wavelength = C0 / self.f_c
        self.slope = profile.slope_hz_per_s
        self.range_per_hz = C0 / (2.0 * self.slope)
        self.doppler_s = self.f_c / self.slope if config.doppler_correction else 0.0
        self.cal = self._check_cal(calibration, profile.n_rx, "calibration")
        self.tx_cal_phase = np.zeros(max(1, profile.n_tx))
        if tx_calibration is not None:
            self.tx_cal_phase = np.angle(self._check_cal(tx_calibration, profile.n_tx, "tx_calibration"))
        self.vcal = None
        if virtual_calibration is not None:
            v = self._check_cal(virtual_calibration, profile.n_tx * profile.n_rx, "virtual_calibration")
            if np.any(np.abs(v - 1) > 1e-12):
                self.vcal = v.reshape(profile.n_tx, profile.n_rx)
        txa = profile.tx_array()
        # the layout as stored: Tx roles by height, Rx axis, reference column (localizer.array_geometry)
        self.array = profile_geometry(profile, self.wavelength)
        self.rx_x = self.array.rx_coord_m
        self._rx_axis_l = [float(v) for v in self.array.rx_axis]
        d_tx = self.array.d_tx_m
        self.d_tx = d_tx
        self.tx_role_l = [int(r) for r in self.array.tx_role]
        self.two_heights = len(set(self.tx_role_l)) > 1
        self.tx_cal_phase_l = [float(v) for v in self.tx_cal_phase]
        self.geom = Geometry(tx_m=txa, rx_centroid_m=self.array.rx_centroid_m, tx_mid_m=self.array.ref_m)
        self.pair_dt_s = 3.0 * profile.tx_to_tx_s
        self.windows_hz = self._derive_windows()
        self.trackers = [TagTracker(tag_id=t.id, f_mod_hz=t.f_mod_hz,
                                    elevation=make_elevation_tracker(self.wavelength, d_tx, profile.tx_to_tx_s,
                                                                     self.doppler_s, config.elevation, profile.n_rx))
                         for t in self.tags]
        self.tag_array = [TagArrayState() for _ in self.tags]
        self.n_chirps = 0
        self.n_imbalanced = 0  # chirps whose sideband pair failed the power-balance gate
        self._spec_out: np.ndarray | None = None  # the unwindowed spectra's array, kept for every block
        self.enbw = enbw_bins(config.window, n)
        # beamformed windowed-bin SNR minus the per-channel rectangular-window SNR (dB)
        self.snr_offset_db = 10 * math.log10(profile.n_rx) - 10 * math.log10(self.enbw)
        # Fisher information of one sideband fit per unit per-channel SNR (CRB, localizer.bounds)
        xc = self.rx_x - float(np.mean(self.rx_x))
        self.var_f_unit = 6.0 / (profile.n_rx * (n * n - 1.0)) * (self.fs / (2 * math.pi)) ** 2  # Hz^2 x SNR
        self.var_u_unit = (self.wavelength / (2 * math.pi)) ** 2 / (2.0 * float(np.sum(xc * xc)))  # x SNR

    # -- setup -----------------------------------------------------------------------------------
    @staticmethod
    def _check_cal(cal: Any, n: int, name: str) -> np.ndarray | None:
        if cal is None:
            return None
        c = np.asarray(cal, dtype=complex).reshape(-1)
        if c.size != n or not np.all(np.isfinite(c)) or np.any(c == 0):
            raise LocalizerError(f"{name} has {c.size} values ({c[:4]}...); allowed: {n} finite non-zero complex gains")
        return c

    def _derive_windows(self) -> list[tuple[float, float, float]]:
        """Per tag: search band (lo, hi) and f_m tolerance (Hz)."""
        nyq = 0.5 * self.fs
        fb_max = 2.0 * self.config.max_range_m * self.slope / C0
        out = []
        freqs = np.array([t.f_mod_hz for t in self.tags])
        for i, t in enumerate(self.tags):
            if not (0 < t.f_mod_hz < nyq):
                raise LocalizerError(f"tag {t.id!r}: f_mod_hz = {t.f_mod_hz:g}; allowed: 0 < f_mod < f_S/2 = {nyq:g} Hz "
                                     f"(profile {self.profile.name!r})")
            if isinstance(t.window_hz, tuple):
                osc_lo, osc_hi = t.window_hz
            else:
                tol = self.config.fmod_tolerance * t.f_mod_hz
                osc_lo, osc_hi = t.f_mod_hz - tol, t.f_mod_hz + tol
            tol_hz = max(t.f_mod_hz - osc_lo, osc_hi - t.f_mod_hz) + self.bin_hz
            if t.band_hz is not None:
                lo, hi = t.band_hz
            elif isinstance(t.window_hz, (int, float)):
                lo, hi = t.f_mod_hz - t.window_hz, t.f_mod_hz + t.window_hz
            else:
                lo, hi = osc_lo - fb_max - 4 * self.bin_hz, osc_hi + fb_max + 4 * self.bin_hz
                others = np.delete(freqs, i)
                if others.size:
                    below, above = others[others < t.f_mod_hz], others[others > t.f_mod_hz]
                    if below.size:
                        lo = max(lo, 0.5 * (t.f_mod_hz + below.max()))
                    if above.size:
                        hi = min(hi, 0.5 * (t.f_mod_hz + above.min()))
            if hi - lo < 8 * self.bin_hz:
                raise LocalizerError(f"tag {t.id!r}: search window {lo:g}..{hi:g} Hz is narrower than 8 FFT bins "
                                     f"({8 * self.bin_hz:g} Hz); space the tags further apart or give window_hz")
            if hi > nyq or lo <= 0:
                warnings.warn(f"tag {t.id!r}: window {lo:g}..{hi:g} Hz crosses 0 or f_S/2 = {nyq:g} Hz; clipped "
                              "(aliased peaks cannot be used)")
            out.append((lo, hi, tol_hz))
        return out

    def _tag_windows(self) -> list[TagWindow]:
        wins = []
        nb = self.n // 2 + 1
        for tr, (lo, hi, tol) in zip(self.trackers, self.windows_hz):
            if tr.n_detections >= 10:  # the tag's own frequency is known by now
                tol = min(tol, self.config.fmod_tracking_tol_hz)
            wins.append(TagWindow(lo_bin=max(1, int(math.floor(lo / self.bin_hz))),
                                  hi_bin=min(nb - 1, int(math.ceil(hi / self.bin_hz)) + 1),
                                  centre_bin=tr.f_mod_hz / self.bin_hz, tol_bins=tol / self.bin_hz))
        return wins

    # -- processing ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every tag's track (e.g. after a discontinuity in the stream)."""
        for tr in self.trackers:
            tr.elevation.reset()
            tr.pending.clear()
        self.tag_array = [TagArrayState() for _ in self.tags]

    def process_chirp(self, samples: np.ndarray, t_s: float, tx_index: int) -> list[Fix]:
        """Process one chirp.

        Parameters
        ----------
        samples : ndarray, shape (n_rx, n_samples)
            IF samples (V), real or complex, calibration not applied.
        t_s : float
            Time of the chirp's first sample (s).
        tx_index : int
            Tx that transmitted the chirp.

        Returns
        -------
        list of Fix
            Fixes of the tags detected (possibly also of earlier chirps, released once a tag's
            elevation tracker has initialised; see ``Fix.t_s``).
        """
        x = np.asarray(samples)
        if x.ndim != 2 or x.shape != (self.profile.n_rx, self.n):
            raise LocalizerError(f"chirp samples have shape {x.shape}; allowed: (n_rx, n_samples) = "
                                 f"({self.profile.n_rx}, {self.n}) for profile {self.profile.name!r}")
        return self.process_block(x[None], np.array([t_s], dtype=float), np.array([tx_index]))

    def process_block(self, samples: np.ndarray, t_s: np.ndarray, tx_index: np.ndarray,
                      truth_m: np.ndarray | None = None) -> list[Fix]:
        """Process consecutive chirps at once (vectorized spectra and peaks, sequential tracking).

        Parameters
        ----------
        samples : ndarray, shape (B, n_rx, n_samples)
            IF samples (V).
        t_s : ndarray, shape (B,)
            Chirp start times (s).
        tx_index : ndarray of int, shape (B,)
            Tx of each chirp; negative (idle) chirps are skipped.
        truth_m : ndarray, shape (B, n_tags, 3), optional
            Ground truth per chirp in this Localizer's tag order, copied into the fixes.

        Returns
        -------
        list of Fix
            Sorted by time, then plan order.
        """
        x = np.asarray(samples)
        if x.ndim != 3 or x.shape[1:] != (self.profile.n_rx, self.n):
            raise LocalizerError(f"chirp block has shape {x.shape}; allowed: (n_chirps, {self.profile.n_rx}, {self.n})")
        t_s = np.asarray(t_s, dtype=float).reshape(-1)
        tx_index = np.asarray(tx_index).reshape(-1).astype(int)
        base = self.n_chirps
        self.n_chirps += x.shape[0]
        active = tx_index >= 0
        if not active.any():
            return []
        xa = x if active.all() else x[active]  # no copy of a block without idle chirps
        wins = self._tag_windows()
        refine = None
        from_rect = self.config.refine_window == "rect" and self.config.window != "rect"
        if from_rect:
            # one unwindowed FFT; the search window's bins follow from it by a short convolution. Its result goes
            # into an array kept from block to block (a fresh one costs the zeroing of its pages)
            shape = xa.shape[:-1] + (self.n // 2 + 1,)
            buf = self._spec_out
            if buf is None or buf.shape[1:] != shape[1:] or buf.shape[0] < shape[0]:
                self._spec_out = buf = None  # the old one is released first: never two at once
                self._spec_out = buf = np.empty(shape, dtype=np.complex64)
            refine = raw_spectra(xa, "rect", out=buf[:shape[0]])  # a shorter block uses the array's head
            upper, lower = refine
        else:
            upper, lower = raw_spectra(xa, self.config.window)
            if self.config.refine_window != self.config.window:
                refine = raw_spectra(xa, self.config.refine_window)
        pk = self._measure(upper, lower, refine, wins, tx_index[active])
        idx_all = np.nonzero(active)[0]
        if (self.batch_kernels and len(idx_all) >= _KERNEL_MIN_CHIRPS
                and int(tx_index[idx_all].max()) < self.array.n_tx):  # Tx the layout lists (else: the reference)
            from .track_batch import track_block  # compiled tracking (numba), docs/localizer.md "Speed"
            return track_block(self, pk, t_s, tx_index, idx_all, base, truth_m)
        outs: list = []
        # every (chirp, tag) at once; the loop below only feeds the trackers
        det, u_l, snr_l, sr_l, su_l, bad_l, r_l, fm_l, th_l = self._pair_quantities(pk)
        t_l, tx_l = t_s.tolist(), tx_index.tolist()
        n_cal = len(self.tx_cal_phase_l)
        for bi, b in enumerate(idx_all.tolist()):
            t = t_l[b]
            tx = tx_l[b]
            t_mid = t + 0.5 * (self.n - 1) / self.fs
            tcal = self.tx_cal_phase_l[tx] if tx < n_cal else 0.0
            for ti, tr in enumerate(self.trackers):
                if not det[bi][ti]:
                    continue
                r_meas, u, snr = r_l[bi][ti], u_l[bi][ti], snr_l[bi][ti]
                bad_pair = bad_l[bi][ti]
                theta = th_l[bi][ti] - tcal
                fmod = fm_l[bi][ti]
                tr.observe_fmod(fmod)
                # layout: the tracker sees the Tx by height role, its phase moved to the reference column
                role = self.tx_role_l[tx] if tx < len(self.tx_role_l) else 0
                if role and not self.d_tx:
                    continue  # an upper Tx whose schedule gives no elevation: its phase cannot be used
                st = self.tag_array[ti]
                if tr.n_fixes == 0:
                    st.observe_u(self._u_from_axis(u, st.w))
                theta_t = theta - st.tx_phase(self.array, tx, r_meas)
                key = base + int(b)
                if bad_pair:
                    # a disturbed pair: its radial phase is off by ~pi/2 (PipelineConfig.max_sideband_imbalance_db);
                    # the tracker keeps the chirp's slot (time) but not its phase, and no fix is made for it;
                    # the slot can still complete the start-up or end a gap, releasing earlier chirps' outputs
                    self.n_imbalanced += 1
                    for o in tr.elevation.update(t_mid, role, math.nan, r_meas, snr, -1):
                        if o.index >= 0:
                            outs.append((tr, o))
                    continue
                truth = (tuple(truth_m[b, ti].tolist()) if truth_m is not None
                         else (math.nan, math.nan, math.nan))
                tr.pending[key] = PendingMeasurement(t, tx, u, snr, fmod, truth, theta, ti, sr_l[bi][ti], su_l[bi][ti])
                for o in tr.elevation.update(t_mid, role, theta_t, r_meas, snr, key):
                    outs.append((tr, o))
        return self._make_fixes(outs)

    def _pair_quantities(self, pk: Any) -> tuple[list, ...]:
        """Per (chirp, tag) of a block, as nested lists: detected, direction cosine, SNR (dB, per channel,
        rectangular window), sigma range (m), sigma u, imbalanced pair, range (m), (f_up + f_lo)/2 (Hz), radial phase.

        One chirp (the live path) in Python floats, a block in numpy: the same formulas and roundings.
        """
        off = self.snr_offset_db
        upper_only = self.config.azimuth_from == "upper"
        if pk.detected.shape[0] == 1:
            det = pk.detected.tolist()
            rows = [[] for _ in range(9)]
            cols = [a[0].tolist() for a in (pk.snr_up_db, pk.snr_lo_db, pk.u_up, pk.u_lo, pk.f_up_hz, pk.f_lo_hz,
                                             pk.phase_up, pk.phase_lo)]
            nr = 2.0 * self.profile.n_rx
            for ti, d in enumerate(det[0]):
                if not d:  # as the block's NaN cells give: NaN, and no imbalance
                    for j, r in enumerate(rows[1:]):
                        r.append(False if j == 4 else math.nan)
                    continue
                s_up, s_lo, uu, ul, fu, fl, pu, pl = (c[ti] for c in cols)
                su, sl = s_up - off, s_lo - off
                wu, wl = 10 ** (su / 10), 10 ** (sl / 10)
                dd = abs(su - sl)
                sig = 8.686 * math.sqrt(1.0 / (nr * 10 ** (su / 10)) + 1.0 / (nr * 10 ** (sl / 10)))
                vals = (uu if upper_only else (wu * uu + wl * ul) / (wu + wl), 10 * math.log10(0.5 * (wu + wl)),
                        0.5 * self.range_per_hz * math.sqrt(self.var_f_unit * (1.0 / wu + 1.0 / wl)),
                        math.sqrt(self.var_u_unit / (wu + wl)),
                        (dd > self.config.max_sideband_imbalance_db) and (dd > 5.0 * sig),
                        0.5 * (fu - fl) * self.range_per_hz, 0.5 * (fu + fl), 0.5 * (pu - pl))
                for r, v in zip(rows[1:], vals):
                    r.append(v)
            return (det,) + tuple([r] for r in rows[1:])
        return tuple(a.tolist() for a in self._pair_arrays(pk))

    def _pair_arrays(self, pk: Any) -> tuple[np.ndarray, ...]:
        """The block form of :meth:`_pair_quantities`: arrays of shape (B, n_tags), the same order."""
        off = self.snr_offset_db
        upper_only = self.config.azimuth_from == "upper"
        snr_up = pk.snr_up_db - off
        snr_lo = pk.snr_lo_db - off
        with np.errstate(invalid="ignore", over="ignore"):  # undetected cells are NaN
            wu, wl = 10 ** (snr_up / 10), 10 ** (snr_lo / 10)
            u_a = pk.u_up if upper_only else (wu * pk.u_up + wl * pk.u_lo) / (wu + wl)
            snr_a = 10 * np.log10(0.5 * (wu + wl))
            sig_r_a = 0.5 * self.range_per_hz * np.sqrt(self.var_f_unit * (1.0 / wu + 1.0 / wl))
            sig_u_a = np.sqrt(self.var_u_unit / (wu + wl))
            bad = self._imbalanced(snr_up, snr_lo)  # sideband power-balance gate
        r_a = 0.5 * (pk.f_up_hz - pk.f_lo_hz) * self.range_per_hz
        fm_a = 0.5 * (pk.f_up_hz + pk.f_lo_hz)
        th_a = 0.5 * (pk.phase_up - pk.phase_lo)
        return pk.detected, u_a, snr_a, sig_r_a, sig_u_a, bad, r_a, fm_a, th_a

    def _imbalanced(self, snr_up_db: Any, snr_lo_db: Any) -> Any:
        """Whether the two sideband powers differ beyond ``max_sideband_imbalance_db`` and 5 sigma (dB; arrays or floats).

        sigma of 10 log10(P_up / P_lo) for amplitudes estimated over n_rx channels at per-channel
        SNRs s: (20 / ln 10) sqrt(1 / (2 n_rx s_up) + 1 / (2 n_rx s_lo)). NaN (undetected) gives False.
        """
        su, sl = np.asarray(snr_up_db, dtype=float), np.asarray(snr_lo_db, dtype=float)
        nr = 2.0 * self.profile.n_rx
        with np.errstate(invalid="ignore", over="ignore"):
            d = np.abs(su - sl)
            sig = 8.686 * np.sqrt(1.0 / (nr * 10 ** (su / 10)) + 1.0 / (nr * 10 ** (sl / 10)))
            out = (d > self.config.max_sideband_imbalance_db) & (d > 5.0 * sig)
        return bool(out) if out.ndim == 0 else out

    def _measure(self, upper: np.ndarray, lower: np.ndarray, refine: Any, wins: list[TagWindow],
                 tx: np.ndarray) -> Any:
        from_rect = self.config.refine_window == "rect" and self.config.window != "rect"
        """Peak pairs of a block; with per-(Tx, Rx) calibration, one call per Tx with its own Rx gains."""
        def run(sel: Any, cal: np.ndarray | None) -> Any:
            rf = None if refine is None else (refine[0][sel], refine[1][sel] if refine[1] is not refine[0]
                                              else refine[0][sel])
            lo = lower[sel] if lower is not upper else None
            up = upper[sel]
            return measure_peaks(up, up if lo is None else lo, wins, self.rx_x, self.wavelength, self.fs, self.n,
                                 window=self.config.window, min_snr_db=self.config.min_snr_db + self.snr_offset_db,
                                 n_beams=self.config.n_beams, half_bins=self.config.interp_half_bins,
                                 guard_bins=self.config.guard_bins, iterations=self.config.newton_iterations,
                                 calibration=cal, centred=False, refine=rf, refine_window=self.config.refine_window,
                                 search_from_rect=from_rect,
                                 # each Rx channel's own beat frequency in the leakage test (docs/localizer.md)
                                 sweep_fraction=self.slope * self.n / self.fs / self.f_c)
        if self.vcal is None:
            return run(slice(None), self.cal)
        base = np.ones(self.profile.n_rx, dtype=complex) if self.cal is None else self.cal
        out = None
        for k in np.unique(tx).tolist():
            sel = np.nonzero(tx == k)[0]
            pk = run(sel, base * self.vcal[k] if 0 <= k < len(self.vcal) else base)
            if out is None:
                out = type(pk)(*(np.empty((len(tx),) + np.asarray(getattr(pk, f.name)).shape[1:],
                                          dtype=np.asarray(getattr(pk, f.name)).dtype) for f in fields(pk)))
            for f in fields(pk):
                getattr(out, f.name)[sel] = getattr(pk, f.name)
        return out

    def _virtual_azimuth(self, rows: list, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:func:`localizer.fixes.virtual_azimuth` (x direction cosine of each fix and its sigma factor)."""
        from .fixes import virtual_azimuth
        return virtual_azimuth(self, rows, w)

    def _u_from_axis(self, u_axis: float, w: float) -> float:
        """:meth:`ArrayGeometry.u_from_axis` for one fix, in Python floats (the same operations)."""
        a = self._rx_axis_l
        return (u_axis - a[2] * w) / a[0]

    def flush(self) -> list[Fix]:
        """Fixes still held back by the trackers' initialisation (call at the end of a capture or stream)."""
        return self._make_fixes([(tr, o) for tr in self.trackers for o in tr.elevation.flush()])

    def _make_fixes(self, outs: list) -> list[Fix]:
        """Fixes from elevation-tracker outputs (:func:`localizer.fixes.make_fixes`, the Python reference)."""
        from .fixes import make_fixes
        return make_fixes(self, outs)


def _reader_tags(reader: Any, tags: Any) -> Any:
    if tags is not None:
        return tags
    plan = getattr(reader, "plan", None)
    if not plan:
        raise LocalizerError(f"{getattr(reader, 'path', 'capture')}: the capture has no frequency plan; "
                             "give the tags (--plan PLAN.json or --tags ID=FREQ_HZ ...)")
    return plan


def iter_track(reader: Any, config: PipelineConfig = PipelineConfig(), progress: Callable[[int, int, str], None] = _noop,
               tags: Any = None, use_calibration: bool = True) -> Iterator[Fix]:
    """Track a capture chunk by chunk, yielding fixes as they come (memory flat in capture length).

    Parameters
    ----------
    reader : localizer.capture.CaptureReader
        An open capture (``profile``, ``plan``, ``calibration``, ``tx_calibration``,
        ``truth_tag_ids``, ``iter_chunks``).
    config : PipelineConfig
    progress : callable(done, total, what)
        Progress callback (chirps).
    tags : optional
        Tags to track (see :class:`Localizer`); default: the capture's plan.
    use_calibration : bool
        Apply the capture's per-channel calibration.

    Yields
    ------
    Fix
    """
    tag_list = parse_tags(_reader_tags(reader, tags))
    cal = getattr(reader, "calibration", None) if use_calibration else None
    tcal = getattr(reader, "tx_calibration", None) if use_calibration else None
    vcal = getattr(reader, "virtual_calibration", None) if use_calibration else None
    loc = Localizer(reader.profile, tag_list, config, calibration=cal, tx_calibration=tcal, virtual_calibration=vcal)
    truth_ids = getattr(reader, "truth_tag_ids", None)
    tmap = None
    if truth_ids:
        ids = [str(i) for i in truth_ids]
        tmap = [ids.index(t.id) if t.id in ids else -1 for t in tag_list]
    total = len(reader)
    done = 0
    for chunk in reader.iter_chunks(config.chirps_per_chunk):
        truth = None
        if tmap is not None and chunk.truth_pos_m is not None:
            tp = np.asarray(chunk.truth_pos_m, dtype=float)
            truth = np.full((tp.shape[0], len(tag_list), 3), np.nan)
            for i, j in enumerate(tmap):
                if j >= 0:
                    truth[:, i] = tp[:, j]
        yield from loc.process_block(chunk.samples, chunk.t_s, chunk.tx_index, truth)
        done += chunk.n_chirps
        progress(done, total, "chirps tracked")
    yield from loc.flush()


def track_capture(reader: Any, config: PipelineConfig = PipelineConfig(),
                  progress: Callable[[int, int, str], None] = _noop, tags: Any = None,
                  use_calibration: bool = True) -> list[Fix]:
    """Track a whole capture (see :func:`iter_track`); returns every fix in time order."""
    return list(iter_track(reader, config, progress, tags, use_calibration))


def write_track_csv(path: str | Path, fixes: Iterable[Fix]) -> int:
    """Write fixes as CSV with the columns :data:`CSV_COLUMNS` (header line first).

    Parameters
    ----------
    path : str or Path
        Output file.
    fixes : iterable of Fix
        Streamed: a generator such as :func:`iter_track` is written as it comes.

    Returns
    -------
    int
        Number of rows written.
    """
    p = Path(path)
    n = 0
    with p.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for f in fixes:
            row = []
            for k in CSV_COLUMNS:
                v = getattr(f, k)
                row.append(f"{v:.6g}" if isinstance(v, float) and k != "t_s" else (f"{v:.9f}" if k == "t_s" else v))
            w.writerow(row)
            n += 1
    return n


def read_track_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a track CSV written by :func:`write_track_csv` into column arrays (``tag`` as str)."""
    with Path(path).open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    out: dict[str, np.ndarray] = {}
    if not rows:
        return {k: np.array([]) for k in CSV_COLUMNS}
    for k in rows[0]:
        vals = [r[k] for r in rows]
        if k == "tag":
            out[k] = np.array(vals, dtype=object)
        elif k == "exception":
            out[k] = np.array([v == "True" for v in vals])
        else:
            out[k] = np.array([float(v) for v in vals])
    return out
