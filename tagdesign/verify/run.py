"""A whole bench verification: one capture in, every check and the figures behind them out."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from firmware_config.ltc6906 import OscillatorSetting, planned_setting, tolerances_of
from firmware_config.radar import RadarProfile
from firmware_config.radar_equation import lin_to_db
from localizer.bench_spectrum import (AveragedSpectrum, PairEvidence, PeakPair, StaticClutterRemoved, TagSearch,
                                      bench_spectra, clutter_removable, find_tag)
from localizer.bench_spectrum import MIN_CHIRPS_PER_TX
from pixel_array.sparams import S11Analysis

from .checks import (CheckResult, _finite, check_detection, check_geometry, check_modulation_frequency, check_rcs,
                     check_s11, check_switch, info, window_check)
from .prediction import MeasuredSwitch, design_prediction
from .rcs import Reference, measured_rcs_m2
from ..design import VerifySpec
from .settings import BenchGeometry, verify_settings

if TYPE_CHECKING:
    from ..models import TagModels

ProgressFn = Callable[[int, int, str], None]



def _noop(done: int, total: int, what: str) -> None:
    return None


def bench_max_speed_mps(profile: RadarProfile) -> float:
    """Fastest radial speed a bench tag may have for the tracker: half its velocity-branch step (m/s).

    The tracker's radial phase is known modulo pi, so a chirp pair measures the velocity modulo
    lambda_c / (8 T_C) (0.2275 m/s for ``dragonfly-24ghz``), and an odd step puts the elevation on the
    other hypothesis of eq. 10, ~7 deg off. A moving tag needs its ranges to pick the branch; over
    the few chirps of a bench capture at ~20 dB they pick a wrong one for a static tag in ~1 of 10
    16-chirp captures (docs/verification.md). A bench tag is static: only the branch nearest zero
    speed is admitted (half the step either side).

    Parameters
    ----------
    profile : RadarProfile

    Returns
    -------
    float
        lambda_c / (16 T_C), lambda_c at the chirp's centre frequency (m/s).

    References
    ----------
    DragonFly paper, eq. 9 and 10 (the velocity ambiguity and the two hypotheses).
    """
    from firmware_config.radar import C0

    return 0.5 * (C0 / profile.center_frequency_hz) / (8.0 * profile.tx_to_tx_s)


@dataclass(frozen=True)
class TurntablePoint:
    """One turntable capture: plane, rotation (deg), file, and what was measured there."""

    plane: str
    angle_deg: float
    path: Path
    rcs_m2: float
    max_range_m: float
    snr_db: float
    f_mod_hz: float


@dataclass
class Verification:
    """Everything a verification run measured: the checks, the figures behind them, the plots' data.

    Attributes
    ----------
    design_name : str
    checks : list of CheckResult
    summary : dict
        Key figures, units in the names.
    spectrum : AveragedSpectrum or None
    pair : PeakPair or None
    fixes : list
        Pipeline fixes (localizer.pipeline.Fix).
    planned : OscillatorSetting or None
    budget_rows : list
        The loss budget used for the prediction (key, name, factor, dB, source).
    turntable : list of TurntablePoint
    turntable_model : dict
        plane -> (angles_deg, rcs_lens_m2, rcs_bare_m2, range_lens_m)
    s11 : S11Analysis or None
    switch : MeasuredSwitch or None
    notes : list of str
    bench : BenchGeometry or None
    capture_path : Path or None
    prediction : DesignLink or None
        The link the predictions came from (measured terms in place), for the report's plots.
    search : TagSearch or None
        The tag search: the pair found and the evidence on every candidate pair
        (:func:`localizer.bench_spectrum.find_tag`).
    """

    design_name: str
    checks: list[CheckResult] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    spectrum: AveragedSpectrum | None = None
    pair: PeakPair | None = None
    fixes: list = field(default_factory=list)
    planned: OscillatorSetting | None = None
    budget_rows: list = field(default_factory=list)
    turntable: list[TurntablePoint] = field(default_factory=list)
    turntable_model: dict[str, Any] = field(default_factory=dict)
    s11: S11Analysis | None = None
    switch: MeasuredSwitch | None = None
    notes: list[str] = field(default_factory=list)
    bench: BenchGeometry | None = None
    capture_path: Path | None = None
    prediction: Any = field(default=None, repr=False)
    search: TagSearch | None = field(default=None, repr=False)

    @property
    def passed(self) -> bool:
        """True if no check failed (informational figures do not count)."""
        return not any(c.passed is False for c in self.checks)

    def check(self, key: str) -> CheckResult:
        """The check ``key``; KeyError names the keys present."""
        for c in self.checks:
            if c.key == key:
                return c
        raise KeyError(f"no check {key!r}; checks: {', '.join(c.key for c in self.checks)}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary (``summary.json`` of the report)."""
        return _finite({"design": self.design_name, "passed": self.passed,
                        "checks": [c.to_dict() for c in self.checks], "summary": self.summary, "notes": self.notes})


def _rejected(search: TagSearch) -> list[tuple[PeakPair, PairEvidence]]:
    """Candidates stronger than the tag's pair (all of them if none is the tag) judged not a tag."""
    out = []
    for pp, ev in search.candidates:
        if search.evidence is not None and ev is search.evidence:
            break
        if not ev.is_tag:
            out.append((pp, ev))
    return out


def _check_profile(design: Any, profile: RadarProfile, where: str, notes: list[str]) -> None:
    dp = design.radar
    diffs = [k for k in ("f0_hz", "bandwidth_hz", "sample_rate_hz", "n_samples", "complex_sampling")
             if getattr(dp, k) != getattr(profile, k)]
    if diffs:
        msg = (f"{where}: the capture's radar profile {profile.name!r} differs from the design's {dp.name!r} in "
               f"{', '.join(diffs)}; the capture's profile is used for the signal processing and the design's for the "
               "link prediction")
        warnings.warn(msg, UserWarning, stacklevel=3)
        notes.append(msg)


def add_sparameter_checks(v: Verification, design: Any, settings: VerifySpec, s11: S11Analysis | None = None,
                          switch: MeasuredSwitch | None = None) -> None:
    """Append the measured patch S11 and switch checks to ``v`` (and keep the measurements for the plots).

    Parameters
    ----------
    v : Verification
        Updated in place.
    design : Design
        Its radar's sweep is what the patch's −10 dB band must cover.
    settings : VerifySpec
    s11 : S11Analysis, optional
    switch : MeasuredSwitch, optional
    """
    if s11 is not None:
        r0 = design.radar
        v.checks.append(check_s11(s11, settings.s11_max_db, (r0.f0_hz, r0.f0_hz + r0.bandwidth_hz)))
        v.s11 = s11
    if switch is not None:
        v.checks.append(check_switch(switch, settings.switch_tolerance_db))
        v.switch = switch


def verify_capture(design: Any, capture: str | Path, bench: BenchGeometry, settings: VerifySpec | None = None,
                   reference: Reference | None = None, s11: S11Analysis | None = None,
                   switch: MeasuredSwitch | None = None, progress: ProgressFn = _noop,
                   models: TagModels | None = None) -> Verification:
    """Verify a tag from one bench capture.

    Parameters
    ----------
    design : Design
        The tag's design.
    capture : str or Path
        Bench capture (``.h5``, docs/capture-format.md).
    bench : BenchGeometry
        Distance (and angles) measured on the bench.
    settings : VerifySpec, optional
        Default :func:`verify_settings` of the design.
    reference : Reference, optional
        Reference target capture for the RCS calibration (:func:`tagdesign.verify.measure_reference`).
    s11 : S11Analysis, optional
        Measured patch S11 (:func:`pixel_array.sparams.analyze_s11`), replaces the model's
        mismatch-free patch term.
    switch : MeasuredSwitch, optional
        Measured switch states (:func:`tagdesign.verify.measure_switch`), replace the model's
        modulation efficiency.
    progress : callable
        ``progress(done, total, what)``.
    models : TagModels, optional
        The design's models (:func:`tagdesign.models.build_models`); built if not given.

    Returns
    -------
    Verification
    """
    from localizer.capture import CaptureReader
    from localizer.elevation import ElevationConfig
    from localizer.pipeline import PipelineConfig, track_capture

    from .. import link

    st = settings or verify_settings(design)
    v = Verification(design.name, bench=bench, capture_path=Path(capture))
    progress(0, 4, "verify: spectrum")
    planned = planned_setting(design.tag.f_mod_hz, design.oscillator)
    v.planned = planned
    tol = tolerances_of(design.oscillator)
    with CaptureReader(capture) as r:
        prof = r.profile
        _check_profile(design, prof, str(capture), v.notes)
        n_active = int(sum(int((ch.tx_index >= 0).sum()) for ch in r.iter_chunks(1024)))
        bs = bench_spectra(r)
        spec = bs.raw
        v.spectrum = spec
        win = max(0.5, 0.25 * bench.distance_m)
        search = find_tag(r, bench.distance_m, win, threshold_db=st.pair_threshold_db, spectra=bs)
        v.search = search
        pair = search.pair
        v.pair = pair
        progress(1, 4, "verify: pipeline")
        fixes = []
        if pair is not None:
            tags = [{"id": "tag", "f_mod_hz": pair.f_mod_hz}]
            cfg = PipelineConfig(max_range_m=bench.distance_m + win + 1.0,
                                 elevation=ElevationConfig(max_speed_mps=bench_max_speed_mps(prof)))
            # the static clutter (per-Tx mean over chirps, the tag's own tones kept) leaves the chirps
            # before the pipeline's unwindowed fit sees its leakage; too few chirps per Tx: as recorded
            src = StaticClutterRemoved(r, bs, pair) if clutter_removable(bs) else r
            if src is r:
                v.notes.append(f"fewer than {MIN_CHIRPS_PER_TX} chirps per Tx: the static clutter was not removed "
                               "before the pipeline")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # window clipping near 0 / Nyquist is reported by the checks
                fixes = track_capture(src, cfg, tags=tags)
        v.fixes = fixes
    progress(2, 4, "verify: checks")

    fm = np.array([f.f_mod_hz for f in fixes])
    f_meas = float(np.median(fm)) if fm.size else (pair.f_mod_hz if pair is not None else math.nan)
    v.checks.append(check_modulation_frequency(f_meas, planned, st, tol, float(np.std(fm)) if fm.size else math.nan,
                                               evidence=search.evidence, rejected=_rejected(search)))

    rng = np.array([f.range_m for f in fixes])
    az = np.array([f.azimuth_deg for f in fixes])
    el = np.array([f.elevation_deg for f in fixes])
    snr = np.array([f.snr_db for f in fixes])
    v.checks.append(check_geometry("range", rng, bench.distance_m, st.range_tolerance_m, "m", "range"))
    v.checks.append(check_geometry("azimuth", az, bench.azimuth_deg, math.degrees(st.azimuth_tolerance_rad), "deg",
                                   "azimuth"))
    if prof.n_tx >= 2:
        v.checks.append(check_geometry("elevation", el, bench.elevation_deg, math.degrees(st.elevation_tolerance_rad),
                                       "deg", "elevation"))
    n_det = len({f.chirp_index for f in fixes})
    v.checks.append(check_detection(n_det, n_active, st.min_detection_fraction))

    dl = design_prediction(design, s11, switch, models)
    v.prediction = dl
    v.budget_rows = dl.budget.rows()
    t_az, t_el = math.radians(bench.tag_azimuth_deg), math.radians(bench.tag_elevation_deg)
    pred_rcs = float(dl.rcs_m2(t_az, t_el))
    # link, simulator and the pair share one SNR convention (firmware_config.radar_equation.SNR_CONVENTION)
    pred_snr = float(dl.snr_db(bench.distance_m, t_az, t_el))
    # The integrated sideband power over a noise floor taken away from the peaks: the pipeline's
    # per-fix SNR (peak bin over nearby bins) reads low at high SNR, where window leakage of the tone
    # itself lifts its local noise estimate (-4 dB at 50 dB). Per-fix values only give the spread.
    meas_snr = pair.snr_db if pair is not None else (float(np.median(snr)) if snr.size else math.nan)
    v.checks.append(window_check("snr", "per-chirp SNR (one sideband, one Rx)", meas_snr, pred_snr,
                                 pred_snr - st.snr_tolerance_db, math.inf, "dB", st.snr_tolerance_db,
                                 f"the link budget's {pred_snr:.3g} dB at {bench.distance_m:g} m − "
                                 f"{st.snr_tolerance_db:g} dB", spread=float(np.std(snr)) if snr.size else math.nan,
                                 details={"measured_from": "chirp-averaged pair" if pair is not None else
                                          "per-fix median" if snr.size else "not measured",
                                          "per_fix_median_snr_db": float(np.median(snr)) if snr.size else math.nan,
                                          "predicted_snr_db": pred_snr},
                                 fail_hint="weaker than the link budget: see the RCS check"))
    if pair is not None:
        rcs, how = measured_rcs_m2(pair, bench.distance_m, design, prof, reference)
        if reference is not None:
            dn = lin_to_db(pair.noise_v2 / reference.pair.noise_v2)
            if abs(dn) > 1.0:
                msg = (f"the noise floor of {Path(capture).name} is {dn:+.1f} dB from the reference's: was the "
                       "receiver gain changed between the captures? The calibration assumes the same gain")
                warnings.warn(msg, UserWarning, stacklevel=2)
                v.notes.append(msg)
    else:
        rcs, how = math.nan, "not measured"
    v.checks.append(check_rcs(rcs, pred_rcs, st.rcs_tolerance_db, how,
                              details={"predicted_rcs_m2": pred_rcs, "measured_rcs_m2": rcs,
                                       "tag_azimuth_deg": bench.tag_azimuth_deg,
                                       "tag_elevation_deg": bench.tag_elevation_deg}))
    pred_range = float(dl.max_range_m(t_az, t_el))
    meas_range = float(link.max_range_for_rcs_m(design, rcs, dl.p_min_dbm)) if rcs > 0 else math.nan
    if st.required_range_m is not None:
        v.checks.append(window_check("max_range", "implied maximum range (eq. 14)", meas_range, st.required_range_m,
                                     st.required_range_m, math.inf, "m", 0.0,
                                     f"the required {st.required_range_m:g} m ([verify] required_range_m)",
                                     details={"predicted_max_range_m": pred_range, "p_min_dbm": dl.p_min_dbm}))
    else:
        v.checks.append(info("max_range", "implied maximum range (eq. 14)", meas_range, pred_range, "m",
                             f"{meas_range:.4g} m from the measured RCS vs {pred_range:.4g} m predicted, at "
                             f"P_r,min = {dl.p_min_dbm:g} dBm ({dl.p_min_source}); set [verify] required_range_m to "
                             "check it", details={"p_min_dbm": dl.p_min_dbm}))
    add_sparameter_checks(v, design, st, s11, switch)
    progress(3, 4, "verify: summary")
    v.summary = _summary(v, pair, rcs, pred_rcs, meas_range, pred_range, f_meas, planned, reference, n_active)
    progress(4, 4, "verify")
    return v


def _summary(v: Verification, pair: PeakPair | None, rcs: float, pred_rcs: float, r_meas: float, r_pred: float,
             f_meas: float, planned: OscillatorSetting, reference: Reference | None, n_active: int) -> dict[str, Any]:
    s: dict[str, Any] = {
        "passed": v.passed,
        "f_mod_measured_khz": f_meas / 1e3, "f_mod_planned_khz": planned.achieved_hz / 1e3,
        "f_mod_target_khz": planned.target_hz / 1e3, "r_set_planned_ohm": planned.r_set_ohm,
        "divider_n_planned": planned.divider_n,
        "rcs_measured_dbsm": lin_to_db(rcs) if rcs > 0 else math.nan, "rcs_predicted_dbsm": lin_to_db(pred_rcs),
        "max_range_implied_m": r_meas, "max_range_predicted_m": r_pred,
        "chirps": n_active, "fixes": len(v.fixes),
        "rcs_calibrated": reference is not None,
        "tag_verdict": v.search.evidence.verdict if v.search is not None and v.search.evidence is not None else None,
    }
    for c in v.checks:
        if c.key in ("range", "azimuth", "elevation"):
            u = c.unit
            s[f"{c.key}_median_{u}"] = c.measured
            s[f"{c.key}_std_{u}"] = c.spread
        if c.key == "snr":
            # one name per meaning: the check's figure (SNR_CONVENTION, from the chirp-averaged pair),
            # the prediction, and the pipeline's per-fix figure (its own local-noise estimate)
            s["snr_measured_db"] = c.measured
            s["snr_predicted_db"] = c.expected
            s["snr_per_fix_median_db"] = c.details.get("per_fix_median_snr_db", math.nan)
        if c.key == "detection":
            s["detection_pct"] = c.measured
        if c.key == "modulation_frequency" and "likely_r_set_ohm" in c.details:
            s["r_set_likely_ohm"] = c.details["likely_r_set_ohm"]
            s["divider_n_likely"] = c.details["likely_divider_n"]
    if pair is not None:
        s["pair_range_m"] = pair.range_m
        s["sideband_power_dbv2"] = lin_to_db(pair.sideband_power_v2)
    if reference is not None:
        s["reference_file"] = str(reference.path)
        s["reference_rcs_dbsm"] = lin_to_db(reference.rcs_m2)
        s["reference_distance_m"] = reference.distance_m
        s["reference_sideband_power_dbv2"] = lin_to_db(reference.pair.sideband_power_v2)
    return s
