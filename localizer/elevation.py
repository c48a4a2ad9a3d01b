"""The elevation tracker: Algorithm 1 per chirp, Doppler disambiguation and exception handling, per tag.

:class:`ElevationTracker` turns one tag's stream of radial phases and ranges into elevation,
radial velocity and a Doppler-corrected range. It starts with :func:`localizer.algorithm1.algorithm1`
on the first ``init_chirps`` chirps, settles the velocity branch (and so the hypothesis of
eq. 10) from their ranges (:func:`localizer.algorithm1.resolve_branches`,
:func:`~localizer.algorithm1.resolve_velocity_ambiguity`), then follows chirp by chirp.

Exception handling (paper section 3.3): a Kalman filter with an acceleration state-transition
model tracks the radial motion (state [R, v, a], measured through the range and beta) and a
constant-velocity Kalman filter tracks E (state [E, dE/dt]) (:mod:`localizer.kalman`). When the beta
candidate nearest the prediction implies an acceleration above the threshold, both hypotheses
beta and beta +- pi are scored by the likelihood of their radial velocity (first filter) and of
the elevation they imply (second filter); the product picks the phase.

Notation (theta, beta, alpha, delta, E, lambda_c) as in :mod:`localizer.algorithm1`.

References
----------
DragonFly paper, section 3.2 (Algorithm 1) and section 3.3.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .algorithm1 import PI, algorithm1, nearest_branch, resolve_branches, resolve_velocity_ambiguity, wrap_pi
from .kalman import ElevationKalman, RadialKalman


@dataclass(frozen=True)
class ElevationConfig:
    """Settings of the elevation tracker (SI).

    Attributes
    ----------
    init_chirps : int
        Chirps collected before the velocity ambiguity (and so the hypothesis of eq. 10) is resolved
        (80: 0.55 s, long enough to average the range wobble of unresolved multipath).
    elevation_prior_deg : float
        Initial elevation is taken on the branch nearest this (deg): the tag must start within
        +-asin(lambda / (4 d_TX)) of it (+-7.2 deg for the paper's radar).
    range_sigma_m : float
        Range measurement noise at 20 dB per-channel SNR (m), scaled by 1/amplitude SNR; larger
        than the Cramer-Rao 4 mm (8 Rx, paper profile) to allow for multipath.
    phase_sigma_rad : float
        Radial-phase noise at 20 dB per-channel SNR (rad), scaled likewise (Cramer-Rao: 0.018 rad).
    range_floor_m, phase_floor_rad : float
        Lower limits of those noises (m, rad) at high SNR.
    jerk_psd : float
        Radial filter process noise (m^2/s^5).
    elevation_accel_psd : float
        Elevation filter process noise (rad^2/s^3).
    accel_threshold_mps2 : float or None
        Acceleration above which the beta choice goes to the hypothesis test (m/s^2); default half
        of :attr:`ElevationTracker.branch_rule_max_acceleration_mps2` (8.3 m/s^2 for the paper's radar).
    max_gap_s : float
        A tag missing longer than this restarts the tracker.
    acceleration_model : bool
        Motion phase from the radial filter (constant acceleration) instead of beta/2.
    noise_adapt : float
        Forgetting factor of the adaptive measurement noise (innovation EWMA; ~1/noise_adapt chirps):
        multipath that the SNR does not show (an unresolved floor bounce) makes the filters smooth more.
    smooth_range : bool
        Report the radial filter's range (Doppler-free, smoothed with the phase-derived velocity)
        instead of each chirp's Doppler-corrected range.
    max_sin_elevation : float
        A track whose |sin(elevation)| exceeds this restarts (0.87: 60 deg).
    max_tangential_speed_mps : float
        Bound on the elevation filter's rate, as a speed across the line of sight (m/s).
    noisy_beta_gate_rad : float
        When the radial phase is noisier than pi/8 (median), beta innovations beyond this are not
        used (rad).
    max_range_innovation_m : float
        A track whose measured range departs this far from the radial filter's prediction restarts
        (a wrong velocity branch drifts by 0.23 m/s; multipath moves a chirp's range by ~0.15 m).
    consistency_sigmas, consistency_floor_m : float
        Start-up and running consistency of the velocity branch with the ranges: the start-up's
        Doppler-corrected ranges must follow the integrated velocity, and the running mean of the
        range innovations must stay near zero, within this many sigma of the chirp ranges'
        own scatter (and at least the floor, m); else the branch is re-decided or the track restarts.
    max_speed_mps : float
        A start-up whose velocity branch implies a faster tag is re-decided (m/s).
    robust_gap_unwrap : bool
        Start-up: a beta after a rejected chirp is unwrapped against a robust reference
        (:func:`localizer.algorithm1.algorithm1` ``robust_gaps``); False: the paper's plain pi/2 rule.
    """

    init_chirps: int = 80
    elevation_prior_deg: float = 0.0
    range_sigma_m: float = 0.01
    phase_sigma_rad: float = 0.03
    range_floor_m: float = 0.003
    phase_floor_rad: float = 0.01
    jerk_psd: float = 400.0
    elevation_accel_psd: float = 400.0
    accel_threshold_mps2: float | None = None
    max_gap_s: float = 0.1
    acceleration_model: bool = True
    noise_adapt: float = 0.05
    smooth_range: bool = True
    max_sin_elevation: float = 0.87
    max_range_innovation_m: float = 0.4
    max_tangential_speed_mps: float = 15.0
    noisy_beta_gate_rad: float = 1.0
    consistency_sigmas: float = 4.0
    consistency_floor_m: float = 0.05
    max_speed_mps: float = 30.0
    robust_gap_unwrap: bool = True


@dataclass(slots=True)
class ElevationOutput:
    """One chirp's result from :class:`ElevationTracker`.

    Attributes
    ----------
    t_s : float
        Chirp time (s).
    sin_elevation : float
        sin(Phi) from the Tx pair (NaN if unknown).
    radial_velocity_mps : float
        Radial velocity (m/s).
    range_m : float
        Range (m): the radial filter's, or this chirp's Doppler-corrected r - kappa v.
    range_chirp_m : float
        This chirp's Doppler-corrected range r - kappa v (m).
    exception : bool
        True if the hypothesis test of section 3.3 chose beta on this chirp.
    index : int
        Caller's index of the chirp (to match the measurement).
    sigma_sin_elevation : float
        The tracker's own 1-sigma uncertainty of sin(Phi): the elevation filter's posterior
        variance (after the start-up: the three-chirp Cramer-Rao bound at the measured SNR,
        :func:`localizer.bounds.crb_elevation`).
    """

    t_s: float
    sin_elevation: float
    radial_velocity_mps: float
    range_m: float
    exception: bool
    index: int
    range_chirp_m: float = math.nan
    sigma_sin_elevation: float = math.nan


@dataclass
class ElevationTracker:
    """Streaming elevation, radial velocity and Doppler-corrected range for one tag.

    Parameters
    ----------
    wavelength_m : float
        lambda_c = c / (f0 + B/2) (m).
    d_tx_m : float
        Height of Tx1 above Tx0 (m); 0 disables elevation (single Tx or horizontal Tx pair).
    tx_to_tx_s : float
        T_C (s).
    doppler_s : float
        Range-Doppler coupling kappa = f_c / S (s): a chirp measures R + kappa v.
    config : ElevationConfig

    Notes
    -----
    :meth:`update` returns a list: empty while the first ``init_chirps`` chirps are collected, then
    the results for all of them at once, then one per chirp.

    The velocity-branch period and the acceleration limit of the pi/2 rule are properties of the
    tracker's phase model, theta = 4 pi R / lambda_c with lambda_c at the chirp centre (the peak
    phases are referenced to the middle of the chirp, :mod:`localizer.spectrum`), so they use
    lambda_c, not the paper's carrier f0: :attr:`velocity_branch_mps` = lambda_c / (8 T_C)
    (0.2275 m/s for ``dragonfly-24ghz``) and :attr:`branch_rule_max_acceleration_mps2` =
    lambda_c / (16 T_C^2) (16.67 m/s^2). They are the phase-model counterparts of the radar
    figures eq. 9 and eq. 11, which :mod:`firmware_config.radar` defines at f0 (0.2287 m/s,
    16.75 m/s^2; :func:`~firmware_config.radar.velocity_ambiguity_mps`,
    :func:`~firmware_config.radar.max_acceleration_mps2`) for planning a profile; using f0 here
    would put the branches 0.5 % (B / 2 f0) away from where the measured phases put them.
    """

    wavelength_m: float
    d_tx_m: float
    tx_to_tx_s: float
    doppler_s: float
    config: ElevationConfig = field(default_factory=ElevationConfig)
    n_rx: int = 8

    compiled_startup = True
    """The start-up runs compiled (:func:`localizer.startup_kernels.startup_core`: the same results,
    ~10x faster); False: its Python reference (:meth:`_initialise_reference`, with the Python loop of
    :func:`~localizer.algorithm1.algorithm1`)."""

    def __post_init__(self) -> None:
        self.reset()
        self.accel_threshold = (self.config.accel_threshold_mps2 if self.config.accel_threshold_mps2 is not None
                                else 0.5 * self.branch_rule_max_acceleration_mps2)
        self.dv = self.velocity_branch_mps
        self.k_phase = 4 * PI / self.wavelength_m  # rad of round-trip phase per metre of range
        self.n_exceptions = 0
        self.n_restarts = 0
        self.n_branch_rejects = 0
        self.n_bias_alarms_cleared = 0  # running-bias alarms the branch re-check showed to be multipath
        self.noise_adapt = self.config.noise_adapt

    @property
    def velocity_branch_mps(self) -> float:
        """Velocity between two branches of beta, lambda_c / (8 T_C) (m/s).

        beta = 4 pi (R_k - R_{k-2}) / lambda_c over 2 T_C is known modulo pi, so the velocity
        v = lambda_c beta / (8 pi T_C) is known modulo lambda_c / (8 T_C) (see the class notes on
        the carrier).
        """
        return self.wavelength_m / (8.0 * self.tx_to_tx_s)

    @property
    def branch_rule_max_acceleration_mps2(self) -> float:
        """Largest acceleration the pi/2 rule for beta follows, lambda_c / (16 T_C^2) (m/s^2).

        Consecutive betas (T_C apart, each over 2 T_C) differ by 8 pi a T_C^2 / lambda_c at constant
        acceleration a; the rule picks the right branch while that is below pi/2 (see the class
        notes on the carrier).
        """
        return self.wavelength_m / (16.0 * self.tx_to_tx_s ** 2)

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the track (after a gap)."""
        self.buffer: list[tuple] = []
        self.radial: RadialKalman | None = None
        self.elev: ElevationKalman | None = None
        self.last: dict[int, tuple[float, float]] = {}  # tx -> (t, theta) of the last chirp on that Tx
        self.prev: tuple[int, float, float] | None = None  # (tx, t, theta) of the previous chirp
        self.prev_beta_rate: float | None = None  # last unwrapped motion-only beta per second (rad/s)
        self.beta_hist: list[float] = []
        self.beta_noise_median = 0.0
        self.noise_beta = 0.0  # adaptive measurement-noise variances (rad^2, m^2, rad^2): multipath
        self.noise_range = 0.0
        self.noise_delta = 0.0
        self.innov_mean = 0.0  # running mean of the range innovations (m)
        self.innov_n = 0
        # (t, measured range, velocity) of the track's last 4 x init_chirps chirps (~2.2 s), from the
        # start-up's on: the running branch re-check
        self.recent: deque = deque(maxlen=4 * max(8, self.config.init_chirps))
        self.last_t: float | None = None

    @property
    def initialized(self) -> bool:
        """True once the velocity branch is resolved."""
        return self.radial is not None

    def _sigmas(self, snr_db: float) -> tuple[float, float]:
        scale = 10 ** (-(snr_db - 20.0) / 20.0)
        # floors: model errors (tau^2, Doppler within the chirp, multipath) outlast any SNR, and keep
        # the filters' covariances well conditioned
        rs = self.config.range_sigma_m * scale
        ps = self.config.phase_sigma_rad * scale
        return (rs if rs > self.config.range_floor_m else self.config.range_floor_m,
                ps if ps > self.config.phase_floor_rad else self.config.phase_floor_rad)

    # -- initialisation ------------------------------------------------------------------------
    def _initialise(self) -> list[ElevationOutput]:
        """Settle the velocity branch from the buffered chirps and start the filters (or restart)."""
        if self.compiled_startup:
            out = self._initialise_compiled()
            if out is not None:
                return out
        return self._initialise_reference()

    def _reject_start(self) -> list[ElevationOutput]:
        """No branch makes the Doppler-corrected ranges consistent: release the older half, start again later."""
        self.n_restarts += 1
        self.n_branch_rejects += 1
        half = len(self.buffer) // 2
        out = [ElevationOutput(b[0], math.nan, math.nan, b[3], False, b[5], math.nan)
               for b in self.buffer[:half] if b[5] >= 0]
        self.buffer = self.buffer[half:]
        return out

    def _initialise_compiled(self) -> list[ElevationOutput] | None:
        """:meth:`_initialise_reference` on :func:`localizer.startup_kernels.startup_core`; None: the kernel
        leaves this buffer (fewer than 8 usable chirps, non-finite values) to the reference."""
        from . import startup_kernels as S
        buf = self.buffer
        a = np.array(buf, dtype=float)
        t, th, r, snr = (np.ascontiguousarray(a[:, i]) for i in (0, 2, 3, 4))
        tx, idx = a[:, 1].astype(np.int64), a[:, 5].astype(np.int64)
        n = t.size
        ok, vi, rng, se, sig = np.empty(n, np.bool_), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
        res = np.empty(S.N_RESULTS)
        S.startup_core(t, tx, th, r, snr, idx, S.startup_params(self), ok, vi, rng, se, sig, res)
        status = res[S.R_STATUS]
        if status < 0:
            return None
        if status == 0:
            return self._reject_start()
        r_last, v_now, acc, e_last, e_rate = (float(res[i]) for i in (S.R_RLAST, S.R_VNOW, S.R_ACC, S.R_ELAST,
                                                                      S.R_ERATE))
        self.recent.extend(zip(t[ok].tolist(), r[ok].tolist(), vi[ok].tolist()))
        self._start_filters(buf, float(t[-1]), float(res[S.R_SNR]), r_last, v_now, acc, e_last, e_rate)
        out = [ElevationOutput(b[0], s_, v_, r_, False, b[5], r_, g_)
               for b, s_, v_, r_, g_ in zip(buf, se.tolist(), vi.tolist(), rng.tolist(), sig.tolist()) if b[5] >= 0]
        self.buffer = []
        return out

    def _initialise_reference(self) -> list[ElevationOutput]:
        """The start-up in Python and numpy (the reference of :meth:`_initialise_compiled`)."""
        buf = self.buffer
        t = np.array([b[0] for b in buf])
        tx = np.array([b[1] for b in buf])
        th = np.array([b[2] for b in buf])
        r = np.array([b[3] for b in buf])
        res = algorithm1(th, tx, self.wavelength_m, max(self.d_tx_m, 1e-9), self.tx_to_tx_s,
                         acceleration_model=self.config.acceleration_model, robust_gaps=self.config.robust_gap_unwrap,
                         compiled=self.compiled_startup)
        v_rel = res.velocity_mps
        ok = ~np.isnan(v_rel)
        tk = t[ok]
        # chirp steps since the first chirp (rejected chirps, NaN theta, keep their slots)
        steps = np.rint((t - t[0]) / self.tx_to_tx_s).astype(int) - int(np.argmax(ok))
        _, m, _ = resolve_branches(tk, r[ok], v_rel[ok], self.doppler_s, self.dv, self.tx_to_tx_s)
        if abs(m) > 3:  # not a constant acceleration beyond eq. 11
            m = 0
        j, m = self._branch(tk, r[ok], v_rel[ok], steps[ok], m)
        if j is None:  # no branch makes the Doppler-corrected ranges consistent: start again later
            self.n_restarts += 1
            self.n_branch_rejects += 1
            keep = self.buffer[len(self.buffer) // 2:]
            out = [ElevationOutput(t_s=b[0], sin_elevation=math.nan, radial_velocity_mps=math.nan, range_m=b[3],
                                   exception=False, index=b[5], range_chirp_m=math.nan)
                   for b in self.buffer[:len(self.buffer) // 2] if b[5] >= 0]
            self.buffer = keep
            return out
        # v = v_rel + j dv (+ m dv per chirp): an odd j flips beta by pi, the other hypothesis of eq. 10
        beta_fixed = np.where(ok, res.beta + PI * (j + m * steps), np.nan)
        prior = -2 * PI * self.d_tx_m * math.sin(math.radians(self.config.elevation_prior_deg)) / self.wavelength_m
        res = algorithm1(th, tx, self.wavelength_m, max(self.d_tx_m, 1e-9), self.tx_to_tx_s, beta_unwrapped=beta_fixed,
                         delta_prior=prior, acceleration_model=self.config.acceleration_model,
                         compiled=self.compiled_startup)
        v = res.velocity_mps
        # beta_k is the mean velocity over [t_{k-2}, t_k], i.e. the velocity at t_{k-1}
        tc = t[ok] - self.tx_to_tx_s
        vi = np.interp(t, tc, v[ok])
        # the filter starts from the newest motion: a line through the last ~0.15 s of velocities
        last = slice(max(0, int(ok.sum()) - 22), None)
        line = np.polyfit((tc - t[-1])[last], v[ok][last], 1)
        acc, v_now = float(line[0]), float(line[1])
        # beyond the last beta (the newest chirp): extrapolate with the fitted acceleration
        after = t > tc[-1]
        vi[after] = v[ok][-1] + acc * (t[after] - tc[-1])
        rng = r - self.doppler_s * vi
        self.recent.extend(zip(t[ok].tolist(), r[ok].tolist(), vi[ok].tolist()))
        # range at the last chirp from a fit of the corrected ranges against the integrated velocity
        integ = np.concatenate([[0.0], np.cumsum(0.5 * (vi[1:] + vi[:-1]) * np.diff(t))])
        r_last = float(np.mean(rng - integ) + integ[-1])
        d_ok = ~np.isnan(res.delta)
        e_last = float(res.delta[d_ok][-1]) if d_ok.any() else prior
        e_rate = (float(np.polyfit(t[d_ok][-22:], res.delta[d_ok][-22:], 1)[0]) if d_ok.sum() > 3 else 0.0)
        self._start_filters(buf, float(t[-1]), float(np.median([b[4] for b in buf])), r_last, v_now, acc, e_last,
                            e_rate)
        sin_all = np.asarray(res.sin_elevation, float).copy()
        fin = np.isfinite(sin_all)
        if self.d_tx_m > 0 and fin.any() and not fin.all():
            # chirps without a delta of their own (a rejected neighbour): the elevation around them
            sin_all[~fin] = np.interp(t[~fin], t[fin], sin_all[fin])
        out = []
        sin_l, vi_l, rng_l = sin_all.tolist(), vi.tolist(), rng.tolist()
        has_el = self.d_tx_m > 0
        for i, b in enumerate(buf):
            if b[5] < 0:
                continue  # a rejected chirp: no output
            se = sin_l[i] if has_el and not math.isnan(sin_l[i]) else math.nan
            out.append(ElevationOutput(t_s=b[0], sin_elevation=se, radial_velocity_mps=vi_l[i],
                                       range_m=rng_l[i], exception=False, index=b[5],
                                       range_chirp_m=rng_l[i], sigma_sin_elevation=self._sigma_sin_crb(b[4])))
        # the first two chirps have no delta: reuse the first available value
        first = next((o.sin_elevation for o in out if not math.isnan(o.sin_elevation)), math.nan)
        for o in out:
            if math.isnan(o.sin_elevation):
                o.sin_elevation = first
            else:
                break
        self.buffer = []
        return out

    def _range_scatter(self, r: np.ndarray) -> float:
        """Robust per-chirp scatter of measured ranges (m), from second differences (motion-free)."""
        if r.size < 8:
            return self.config.range_floor_m
        d2 = r[2:] - 2 * r[1:-1] + r[:-2]
        return max(float(np.median(np.abs(d2 - np.median(d2)))) * 1.4826 / math.sqrt(6.0), self.config.range_floor_m)

    def _fit_residual(self, tk: np.ndarray, r: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray]:
        """RMS and residuals of the Doppler-corrected ranges r - kappa v about R0 + integral of v (m)."""
        integ = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(tk))])
        y = r - self.doppler_s * v - integ
        res = y - np.mean(y)
        return float(np.sqrt(np.mean(res * res))), res

    def _branch(self, tk: np.ndarray, r: np.ndarray, v_rel: np.ndarray, steps: np.ndarray, m0: int
                ) -> tuple[int | None, int]:
        """Velocity branch j and acceleration branch m whose Doppler-corrected ranges are consistent.

        The least-squares choice (:func:`resolve_velocity_ambiguity` after
        :func:`resolve_branches`) is kept if its ranges follow the integrated velocity within
        ``consistency_sigmas`` of the ranges' own scatter and its speed is physical; otherwise the
        neighbouring branches are tried and the most consistent one is taken; (None, m) if none is.
        """
        sig = self._range_scatter(r)
        tol = max(self.config.consistency_sigmas * sig, self.config.consistency_floor_m)

        def velocity_at(mm: int) -> np.ndarray:  # the velocity of acceleration branch mm at the chirps (j = 0)
            v_m = v_rel + mm * self.dv * steps
            return v_m + np.gradient(v_m, tk) * self.tx_to_tx_s if v_m.size > 2 else v_m

        v_at = {m0: velocity_at(m0)}
        j0, _, _ = resolve_velocity_ambiguity(tk, r, v_at[m0], self.doppler_s, self.dv)
        best = None
        for mm in (m0, m0 - 1, m0 + 1):
            for jj in (j0, j0 - 1, j0 + 1, j0 - 2, j0 + 2) if mm == m0 else (j0,):
                if mm != m0:
                    v_at[mm] = velocity_at(mm)
                    jj, _, _ = resolve_velocity_ambiguity(tk, r, v_at[mm], self.doppler_s, self.dv)
                v = v_at[mm] + jj * self.dv
                rms, res = self._fit_residual(tk, r, v)
                if np.max(np.abs(v)) > self.config.max_speed_mps:
                    continue
                if best is None or rms < best[0]:
                    best = (rms, jj, mm, float(np.max(np.abs(res))))
            if best is not None and best[1:3] == (j0, m0) and best[0] <= tol:
                break  # the least-squares branch is consistent: keep it
        if best is None or best[0] > tol:
            return None, m0
        return best[1], best[2]

    def _start_filters(self, buf: list, t_end_s: float, snr_db: float, r_last: float, v_now: float, acc: float,
                       e_last: float, e_rate: float) -> None:
        """The two Kalman filters and the per-Tx phase memory at the end of a start-up (both start-up paths).

        Parameters
        ----------
        buf : list of tuple
            The start-up's buffered chirps (t_s, tx, theta, range_m, snr_db, index).
        t_end_s : float
            Time of the last buffered chirp (s).
        snr_db : float
            Median SNR of the buffer (dB): the filters' measurement sigmas.
        r_last, v_now, acc : float
            Range (m), radial velocity (m/s) and acceleration (m/s^2) at ``t_end_s``.
        e_last, e_rate : float
            Elevation phase delta (rad) and its rate (rad/s) at ``t_end_s``.
        """
        rs, ps = self._sigmas(snr_db)
        p0 = (rs / math.sqrt(len(buf))) ** 2 + 1e-6
        self.radial = RadialKalman(x=[r_last, v_now, acc], P=[[p0, 0.0, 0.0], [0.0, 0.02 ** 2, 0.0], [0.0, 0.0, 4.0]],
                                   t_s=t_end_s, jerk_psd=self.config.jerk_psd)
        self.elev = ElevationKalman(x=[e_last, e_rate], P=[[ps ** 2 * 2, 0.0], [0.0, 4.0]],
                                    t_s=t_end_s, accel_psd=self.config.elevation_accel_psd)
        self.prev_beta_rate = self.k_phase * v_now
        self.last = {}
        good = [b for b in buf if not math.isnan(b[2])]
        for b in good:
            self.last[b[1]] = (b[0], b[2])
        self.prev = (good[-1][1], good[-1][0], good[-1][2])

    def _running_branch_is_best(self) -> bool:
        """True if the running velocity branch fits the recent ranges at least as well as j +- 1.

        Over the track's last 4 x ``init_chirps`` chirps (the start-up's included), the Doppler-corrected ranges r - kappa (v + j dv) are
        compared with R0 + the integral of v + j dv (:meth:`_fit_residual`) for j = -1, 0, +1: a
        wrong branch leaves a ramp of dv per second that the right neighbour removes, while
        zero-mean multipath raises all three alike.
        """
        if len(self.recent) < 8:
            return False
        a = np.array(self.recent)
        tk, r, v = a[:, 0], a[:, 1], a[:, 2]
        rms = [self._fit_residual(tk, r, v + j * self.dv)[0] for j in (0, -1, 1)]
        return rms[0] <= min(rms[1], rms[2])

    def flush(self) -> list[ElevationOutput]:
        """Release the chirps still buffered for initialisation (end of a capture or stream)."""
        if not self.buffer:
            return []
        head: list[ElevationOutput] = []
        if len(self.buffer) >= 6:
            head = self._initialise()
            if not self.buffer:
                return head
        out = head + [ElevationOutput(t_s=b[0], sin_elevation=math.nan, radial_velocity_mps=math.nan, range_m=b[3],
                               exception=False, index=b[5], range_chirp_m=b[3]) for b in self.buffer if b[5] >= 0]
        self.buffer = []
        return out

    # -- per chirp -----------------------------------------------------------------------------
    def update(self, t_s: float, tx_index: int, theta: float, range_meas_m: float, snr_db: float = 20.0,
               index: int = 0) -> list[ElevationOutput]:
        """Feed one chirp's measurement.

        Parameters
        ----------
        t_s : float
            Chirp time (s).
        tx_index : int
            Tx of the chirp (0 or 1).
        theta : float
            Radial phase (phase_up - phase_lo) / 2, Tx calibration removed (rad, mod pi).
        range_meas_m : float
            Range from half the peak difference, Doppler-shifted (m).
        snr_db : float
            Post-FFT SNR of the weaker peak (dB), to weight the measurement.
        index : int
            Caller's index, returned with the output.

        Returns
        -------
        list of ElevationOutput
        """
        pending: list[ElevationOutput] = []
        if self.last_t is not None and not (0.0 <= t_s - self.last_t <= self.config.max_gap_s):
            # a gap (or time running backwards: a new stream) ends the track
            pending = self.flush()
            self.reset()
        self.last_t = t_s
        if not self.initialized:
            self.buffer.append((t_s, int(tx_index), theta, range_meas_m, snr_db, index))
            if len(self.buffer) >= max(6, self.config.init_chirps):
                return pending + self._initialise()
            return pending
        if math.isnan(theta):
            return pending  # a rejected chirp (the caller's gate): nothing to update, no output
        o = self._step(t_s, int(tx_index), theta, range_meas_m, snr_db, index)
        return pending if o is None else pending + [o]

    def _step(self, t: float, tx: int, theta: float, r_meas: float, snr_db: float, index: int) -> ElevationOutput | None:
        kf, ef = self.radial, self.elev
        rs, ps = self._sigmas(snr_db)
        kf.predict(t)
        ef.predict(t)
        exception = False
        same = self.last.get(tx)
        if same is not None:
            dt = t - same[0]
            h = [0.0, self.k_phase * dt, -0.5 * self.k_phase * dt * dt]
            # Tx1's beta also holds the elevation change E(t) - E(t - dt) (a few mrad for a drone); like
            # Algorithm 1 it is not corrected: feeding the elevation filter's rate back into the radial
            # filter closes a loop between the two filters.
            e_term = 0.0
            pred_kf = h[1] * kf.x[1] + h[2] * kf.x[2] + e_term
            raw = wrap_pi(theta - same[1])
            r_beta = 2 * ps * ps
            if self.noise_beta > r_beta:
                r_beta = self.noise_beta
            b_kf = nearest_branch(raw, pred_kf)
            cands = [b_kf]
            # phase noise beyond ~pi/8 (unresolved multipath; judged on the median |innovation|, which
            # an acceleration spike does not move): one chirp cannot tell the branches apart
            noisy = self.beta_noise_median > PI / 8
            if self.prev_beta_rate is not None and not noisy:
                # the paper's rule: the candidate within pi/2 of its predecessor
                b_paper = nearest_branch(raw, self.prev_beta_rate * dt + e_term)
                if b_paper != b_kf:
                    cands.append(b_paper)
            # acceleration implied by the innovation: dv = (b - pred) / (k dt) accrued over ~T_C
            a_implied = abs(b_kf - pred_kf) / (self.k_phase * dt * self.tx_to_tx_s)
            if len(cands) == 1 and a_implied > self.accel_threshold and not noisy:
                cands.append(b_kf + (PI if b_kf < pred_kf else -PI))
            b = b_kf
            if len(cands) > 1 and self.d_tx_m > 0 and self.prev is not None:
                # section 3.3: score each hypothesis by its radial velocity (radial filter, widened
                # by the acceleration it would take) and by the elevation it implies (elevation filter)
                exception = True
                self.n_exceptions += 1
                _, s_b = kf.innovation(h, b_kf, r_beta)
                s_b += (self.k_phase * dt * self.tx_to_tx_s * self.accel_threshold) ** 2
                best_l = -1.0
                for c in cands:
                    l_r = math.exp(-0.5 * (c - pred_kf) ** 2 / s_b)
                    d_cand = self._delta(tx, t, theta, kf, c - e_term)
                    l_e = (ef.likelihood(nearest_branch(d_cand, ef.x[0]), max(3 * ps * ps, self.noise_delta))
                           if d_cand is not None else 1.0)
                    if l_r * l_e > best_l:
                        b, best_l = c, l_r * l_e
                if b != b_kf:  # the radial filter was wrong: let it follow the chosen branch
                    dv = (b - pred_kf) / (self.k_phase * dt)
                    kf.P[1][1] += dv * dv
                    kf.P[2][2] += (dv / self.tx_to_tx_s) ** 2
            y, s_pred = kf.innovation(h, b - e_term, 0.0)
            self.noise_beta = self._adapt(self.noise_beta, y, s_pred, (PI / 2) ** 2)
            hist = self.beta_hist
            hist.append(abs(y))
            if len(hist) > 21:
                del hist[0]
            self.beta_noise_median = sorted(hist)[len(hist) // 2] * 1.4826
            # in that noise, a beta near the ambiguity (|innovation| > gate) is as likely on the wrong
            # branch as on the right one: the filter coasts instead of half-following it
            if not (noisy and abs(y) > self.config.noisy_beta_gate_rad):
                kf.update(h, b - e_term, r_beta)
            self.prev_beta_rate = (b - e_term) / dt
        hr = [1.0, self.doppler_s, 0.0]
        y, s_pred = kf.innovation(hr, r_meas, 0.0)
        diverged = abs(y) > self.config.max_range_innovation_m
        # a wrong velocity branch shows as a persistent bias of the range innovations
        self.innov_mean += 0.1 * (y - self.innov_mean)
        self.innov_n += 1
        sig_mean = 0.23 * math.sqrt(s_pred + self.noise_range + rs * rs)  # EWMA(0.1) of white innovations
        bias_alarm = self.innov_n > 20 and abs(self.innov_mean) > max(self.config.consistency_sigmas * sig_mean,
                                                                       self.config.consistency_floor_m)
        self.noise_range = self._adapt(self.noise_range, y, s_pred, 0.09)
        kf.update(hr, r_meas, rs * rs if rs * rs > self.noise_range else self.noise_range)
        self.recent.append((t, r_meas, kf.x[1]))
        if bias_alarm:
            # the EWMA assumes white innovations; a floor bounce's range wobble is correlated over tens
            # of chirps and can raise it on the right branch: restart only if a neighbouring velocity
            # branch explains the recent ranges better (the start-up's test, on the running track)
            if self._running_branch_is_best():
                self.n_bias_alarms_cleared += 1
                self.innov_mean, self.innov_n = 0.0, 0
            else:
                diverged = True
        se = math.nan
        if self.d_tx_m > 0:
            d = self._delta(tx, t, theta, kf, None)
            if d is not None:
                d = nearest_branch(d, ef.x[0])
                self.noise_delta = self._adapt(self.noise_delta, d - ef.x[0], ef.P[0][0], (PI / 2) ** 2)
                rd = 3 * ps * ps
                ef.update(d, rd if rd > self.noise_delta else self.noise_delta)
                # the elevation cannot turn faster than the tag's tangential speed allows
                e_max = 2 * PI * self.d_tx_m / self.wavelength_m * self.config.max_tangential_speed_mps / max(kf.x[0], 0.5)
                if abs(ef.x[1]) > e_max:
                    ef.x[1] = e_max if ef.x[1] > 0 else -e_max
            se = -ef.x[0] * self.wavelength_m / (2 * PI * self.d_tx_m)
        self.last[tx] = (t, theta)
        self.prev = (tx, t, theta)
        v = kf.x[1]
        r_chirp = r_meas - self.doppler_s * v
        if abs(se) > self.config.max_sin_elevation or diverged:
            # the elevation track left the physical range, or the ranges no longer follow the
            # velocity (a run of branch slips): start again from this chirp
            self.n_restarts += 1
            self.reset()
            self.last_t = t
            self.buffer.append((t, tx, theta, r_meas, snr_db, index))  # reported after the new start
            return None
        sse = (math.sqrt(ef.P[0][0]) * self.wavelength_m / (2 * PI * self.d_tx_m)) if self.d_tx_m > 0 else math.nan
        return ElevationOutput(t_s=t, sin_elevation=se, radial_velocity_mps=v,
                               range_m=kf.x[0] if self.config.smooth_range else r_chirp,
                               exception=exception, index=index, range_chirp_m=r_chirp, sigma_sin_elevation=sse)

    def _sigma_sin_crb(self, snr_db: float, n_rx: int = 8) -> float:
        """sin(Phi) bound of one chirp's delta (three chirps, constant velocity) at ``snr_db`` (see bounds)."""
        if self.d_tx_m <= 0:
            return math.nan
        var_theta = 1.0 / (4.0 * 10 ** (snr_db / 10) * self.n_rx)
        return math.sqrt(1.5 * var_theta) * self.wavelength_m / (2 * PI * self.d_tx_m)

    def _adapt(self, current: float, innov: float, predicted_var: float, cap: float) -> float:
        """EWMA estimate of a measurement-noise variance from innovations (innov^2 - predicted)."""
        a = self.noise_adapt
        e = innov * innov
        e = (e if e < cap else cap) - predicted_var
        return (1 - a) * current + (a * e if e > 0.0 else 0.0)

    def _delta(self, tx: int, t: float, theta: float, kf: RadialKalman, beta: float | None) -> float | None:
        """delta (mod pi) from this chirp and the previous one on the other Tx."""
        if self.prev is None or self.prev[0] == tx:
            return None
        dt = t - self.prev[1]
        if beta is None:
            motion = self.k_phase * (kf.x[1] * dt - 0.5 * kf.x[2] * dt * dt)
        else:
            # motion between the two chirps implied by a candidate beta over the same-Tx interval
            same = self.last.get(tx)
            dts = t - same[0] if same is not None else 2 * dt
            motion = beta * dt / dts + self.k_phase * 0.5 * kf.x[2] * dt * (dts - dt)
        a = wrap_pi(theta - self.prev[2])
        s = 1.0 if tx == 1 else -1.0
        return wrap_pi(s * (a - motion))
