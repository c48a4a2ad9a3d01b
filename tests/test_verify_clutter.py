"""``verify`` in a cluttered room: static reflectors 35–40 dB above the tag cannot pass for it.

Reduced, seeded version of the campaign in benchmarks/bench_verify.py (``--campaign``): a few of
the six room layouts of :mod:`tagdesign.verify.rooms` (co-polarized static reflectors at 2–25 m,
an impostor pair of equal static tones whose half-separation is the bench distance's beat
frequency, in layout 4 at mirror azimuths), 16 chirps each.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from firmware_config.ltc6906 import output_frequency_hz, planned_setting
from localizer.bench_spectrum import AveragedSpectrum, find_tag_pair, judge_pair
from localizer.simulate import expected_snr_db, simulate_to_capture
from tagdesign import link
from tagdesign import verify as V
from tagdesign.design import default_design_path, load_design, parse_design
from tagdesign.models import build_models
from tagdesign.verify.rooms import cluttered_bench_scenario, room_layout

N = 16


@pytest.fixture(scope="module")
def design():
    return load_design()


@pytest.fixture(scope="module")
def models(design):
    return build_models(design)


@pytest.fixture(scope="module")
def fm(design):
    return planned_setting(design.tag.f_mod_hz, design.oscillator).achieved_hz


@pytest.fixture(scope="module")
def rcs(design, models):
    return float(link.predicted_rcs_m2(design, link=link.design_link(design, models)))


def _verify(tmp_path, design, models, layout, dist, f, rcs, seed=1, tag_scale=1.0, **kw):
    sc = cluttered_bench_scenario(layout, design.radar, dist, f, rcs, azimuth_deg=5.0, elevation_deg=3.0, **kw)
    if tag_scale != 1.0:   # the same room, the tag weaker (or off)
        sc = sc.with_changes(tags=(replace(sc.tags[0], rcs_m2=sc.tags[0].rcs_m2 * tag_scale),))
    cap = simulate_to_capture(sc, tmp_path / f"room{layout}.h5", seed=seed, n_chirps=N)
    return sc, V.verify_capture(design, cap, V.BenchGeometry(dist, 5.0, 3.0), models=models)


def test_room_levels_follow_the_radar_equation(design, rcs):
    # every strong reflector's tone stands 35-40 dB above the tag's sideband, post-FFT per channel
    from localizer.scenarios import Scenario, Static, Tag
    pos = (0.26, 2.98, 0.16)
    refl = room_layout(4, design.radar, pos, rcs)
    sc_tag = Scenario("t", design.radar, (Tag(0, 250e3, Static(pos), rcs_m2=rcs),))
    snr_tag = expected_snr_db(sc_tag)
    levels = []
    for r in refl:
        # the same reflector as a tag of the RCS it shows through the cross-polarized radar
        xpol = 10 ** (-design.radar.cross_pol_rejection_db / 10)
        sc = Scenario("r", design.radar, (Tag(0, 250e3, r.trajectory, rcs_m2=r.rcs_m2 * xpol),))
        levels.append(expected_snr_db(sc) - snr_tag)
    levels = np.sort(levels)[::-1]
    assert levels[0] == pytest.approx(40.0, abs=0.01)
    assert np.all(levels[:3] >= 35.0 - 1e-6) and np.all(levels[:3] <= 40.0 + 1e-6)
    ranges = [float(np.linalg.norm(r.trajectory.position_m)) for r in refl]
    assert min(ranges) >= 2.0 and max(ranges) <= 25.0


def test_judge_pair_closed_forms():
    # synthetic bins: a tag (common e^{i phi_m(c)}, mirrored channel phases), two static tones,
    # two static tones at mirror azimuths (mirrored channel phases, like a tag, but no modulation)
    rng = np.random.default_rng(3)
    c, r = 24, 8
    tx = np.tile([0, 1], c // 2)
    phi_m = 2 * np.pi * 0.37 * np.arange(c)
    psi = np.pi * 0.3 * np.arange(r)
    el = np.where(tx == 1, 0.7, 0.0)[:, None]
    noise = lambda: 0.03 * (rng.standard_normal((c, r)) + 1j * rng.standard_normal((c, r)))   # noqa: E731
    nb = 2 * 0.03 ** 2
    u = np.exp(1j * (phi_m[:, None] + psi + el)) + noise()
    lo = np.exp(1j * (phi_m[:, None] - psi - el)) + noise()
    ev = judge_pair(u, lo, tx, nb)
    assert ev.verdict == "tag" and ev.co_phase > 0.95 and ev.conjugate > 0.95 and ev.modulated_up_db > 20
    su = np.broadcast_to(np.exp(1j * (psi + el)), (c, r)) + noise()
    sl = np.broadcast_to(3 * np.exp(1j * (0.4 * psi + 2 * el)), (c, r)) + noise()
    assert judge_pair(su, sl, tx, nb).verdict == "static"
    # mirror azimuths, equal power, different elevations: conjugate across Rx, yet not Tx-consistent
    mu = np.broadcast_to(np.exp(1j * (psi + el)), (c, r)) + noise()
    ml = np.broadcast_to(np.exp(1j * (-psi + 2 * el)), (c, r)) + noise()
    ev = judge_pair(mu, ml, tx, nb)
    assert ev.conjugate > 0.95 and ev.verdict == "static"
    # a tag whose f_m is a multiple of the chirp rate: static over chirps, but mirrored and Tx-consistent
    lu = np.broadcast_to(np.exp(1j * (0.2 + psi + el)), (c, r)) + noise()
    ll = np.broadcast_to(np.exp(1j * (0.2 - psi - el)), (c, r)) + noise()
    assert judge_pair(lu, ll, tx, nb).verdict == "tag-locked"


def test_range_window_is_not_widened_by_bin_rounding(design):
    # two peaks whose half-separation is 1.83 m: outside 3 m ± 0.75 m, whatever the bins
    p = design.radar
    nb = p.n_samples // 2 + 1
    bw = p.sample_rate_hz / p.n_samples
    spec_u = np.ones(nb)
    k0 = int(round(11.09e3 / bw))
    o = p.beat_frequency_hz(1.83) / bw
    for k in (k0 + o, k0 - o):
        kk = np.arange(nb)
        spec_u += 1e5 * np.exp(-0.5 * ((kk - k) / 0.7) ** 2)
    spec = AveragedSpectrum(np.arange(nb) * bw, spec_u, spec_u, 100, 100, 1.0, p.n_samples, False)
    assert find_tag_pair(spec, p, 3.0, 0.75) is None
    pp = find_tag_pair(spec, p, 2.0, 0.5)
    assert pp is not None and abs(pp.range_m - 1.83) < 0.05


@pytest.mark.parametrize("layout", [0, 4])
def test_impostor_pair_is_not_the_tag_at_3m(tmp_path, design, models, fm, rcs, layout):
    sc, v = _verify(tmp_path, design, models, layout, 3.0, fm, rcs, seed=layout + 1)
    assert v.passed, [c.reason for c in v.checks if c.passed is False]
    c = v.check("modulation_frequency")
    assert c.details["tag_evidence"]["verdict"] == "tag"
    # the impostor (two static tones ~10-12 kHz, stronger than the tag) was examined and rejected
    rej = c.details["rejected_pairs"]
    assert rej and all(r["verdict"] != "tag" for r in rej) and rej[0]["f_mod_khz"] < 20.0
    assert rej[0]["score_db"] > c.details["tag_evidence"]["score_db"]
    # the IF gain is turned down for ADC headroom: 12-bit quantization then adds ~0.8 dB of noise
    assert v.check("snr").measured == pytest.approx(v.check("snr").expected - 0.5, abs=0.7)
    assert v.summary["snr_measured_db"] == v.check("snr").measured and "snr_median_db" not in v.summary


@pytest.mark.parametrize("r_ohm, n", [(453e3, 1), (402e3, 3)])
def test_wrong_part_still_named_in_clutter(tmp_path, design, models, rcs, r_ohm, n):
    _, v = _verify(tmp_path, design, models, 4, 3.0, output_frequency_hz(r_ohm, n), rcs, seed=7)
    c = v.check("modulation_frequency")
    assert c.passed is False
    assert c.details["likely_r_set_ohm"] == pytest.approx(r_ohm) and c.details["likely_divider_n"] == n
    assert c.reason.startswith(f"{c.measured:.4g} kHz") and "if this pair is the tag" not in c.reason
    assert [k.key for k in v.checks if k.passed is False] == ["modulation_frequency"]


def test_static_room_without_tag_names_no_resistor(tmp_path, design, models, fm, rcs):
    # the tag is off (1e-9 of its RCS): only the room's static pairs are left
    _, v = _verify(tmp_path, design, models, 4, 3.0, fm, rcs, seed=9, tag_scale=1e-9)
    c = v.check("modulation_frequency")
    assert c.passed is False and not math.isfinite(c.measured)
    assert "hypotheses" not in c.details and "behaves like a tag" in c.reason and "static" in c.reason


def test_low_fm_tag_near_the_clutter_at_12m(tmp_path, models):
    # a 20 kHz tag at 24 dB (the 12 m case; the bench distance is where the design's link
    # budget gives 24 dB): the room's tones (1-12 kHz) lie tens of bins away; their
    # rectangular-window leakage and Hann skirts must not reach the fit or the SNR
    data = tomllib.loads(default_design_path().read_text(encoding="utf-8"))
    data["tag"]["f_mod_khz"] = 20.0
    d = parse_design(data)
    f = planned_setting(d.tag.f_mod_hz, d.oscillator).achieved_hz
    m = build_models(d)
    dl = link.design_link(d, m)
    r = float(link.predicted_rcs_m2(d, link=dl))
    dist = 12.0 * 10 ** ((float(dl.snr_db(12.0)) - 24.0) / 40.0)  # eq. 14: SNR falls as R^-4
    _, v = _verify(tmp_path, d, m, 3, dist, f, r, seed=4)
    assert v.passed, [c.reason for c in v.checks if c.passed is False]
    assert abs(v.check("elevation").measured - 3.0) < 0.3 and abs(v.check("azimuth").measured - 5.0) < 0.3
    assert v.check("snr").measured == pytest.approx(v.check("snr").expected, abs=0.7)


def test_headroom_gain_bounds_the_adc_peak_with_a_harsh_front_end(design, fm, rcs):
    """The headroom IF gain counts the Tx-to-Rx coupling: with the harsh front end (-60 dB re Pt, near DC, full
    amplitude at a switched chirp's start) the gain set from the reflectors alone drove the first samples past
    the 80 % fill the bound promises; the bound with the coupling holds it."""
    from localizer.frontend import HARSH
    from localizer.simulate import simulate_chirps
    from tagdesign.verify.rooms import headroom_if_gain_db

    full = 2 ** (design.radar.adc_bits - 1)
    sc = cluttered_bench_scenario(0, design.radar, 12.0, fm, rcs, azimuth_deg=5.0, elevation_deg=3.0)
    harsh = sc.with_changes(impairments=replace(sc.impairments, frontend=HARSH))
    g = headroom_if_gain_db(design.radar, harsh)
    assert g < sc.impairments.if_gain_db - 1.0  # the coupling dominates this room's peak amplitude
    assert headroom_if_gain_db(design.radar, sc) == pytest.approx(sc.impairments.if_gain_db)
    peak = {}
    for gain in (sc.impairments.if_gain_db, g):
        s = harsh.with_changes(impairments=replace(harsh.impairments, if_gain_db=gain))
        x = next(iter(simulate_chirps(s, seed=3, n_chirps=1)))[0]
        peak[gain] = int(np.abs(x.astype(np.int32)).max()) / full
    assert peak[sc.impairments.if_gain_db] > 0.8 and peak[g] <= 0.8, peak
