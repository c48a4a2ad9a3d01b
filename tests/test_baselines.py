"""Millimetro and Hawkeye back-ends on a test-only FMCW signal built from the dechirp equation.

Checks against closed forms (template shift 2v/λ per m/s, comb offset M frac(f_mod T_rep),
range-Doppler bias v f0 T_c / B) and the published pipelines' known behaviour under motion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_config.radar import C0, get_profile
from fmcw_testsignal import polar, synth
from localizer.baselines import FIX_COLUMNS, hawkeye as hk, millimetro as mm, to_cartesian, track_capture
from localizer.capture import CaptureReader, CaptureWriter
from localizer.errors import LocalizerError

MM_PROFILE = get_profile("tinyrad-24ghz")  # the paper's Fig. 19 TinyRad: 1 Tx, 4 Rx, 256 µs chirps
MM_2TX = MM_PROFILE.with_changes(name="tinyrad-24ghz-2tx", tx_schedule=(0, 1))
HK_PROFILE = get_profile("tinyrad-24ghz").with_changes(name="hawkeye-24ghz", n_samples=8192, chirp_period_s=8.192e-3)
CLUTTER = [(polar(3.0, -30), 30.0), (polar(7.0, 20), 50.0), (polar(12.0, 5), 20.0), (polar(20.0, -50), 40.0)]
HK_FMOD = hk.comb_friendly_fmod_hz(150e3, HK_PROFILE.chirp_period_s, 0.5)


def _rayleigh_rad(n_elements: int) -> float:
    """Rayleigh angular resolution of a uniform λ/2 line at broadside, asin(2/N) (rad)."""
    return math.asin(2.0 / n_elements)


def _mm_tag(r, az, v=0.0, f=300.0, amp=1.0):
    return dict(p0=polar(r, az), v=v * polar(1.0, az), amp=amp, f_mod_hz=f, kind="ook")


@pytest.mark.parametrize("r,az", [(5.0, -20.0), (12.0, 10.0), (25.0, 35.0)])
def test_millimetro_static_tag(r, az):
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(r, az)], CLUTTER, noise=0.05, seed=1)
    (fix,) = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi)
    assert abs(fix.range_m - r) <= MM_PROFILE.range_resolution_m  # within one range cell (0.6 m)
    assert abs(math.degrees(fix.azimuth_rad) - az) <= math.degrees(_rayleigh_rad(4)) / 2
    v_res = MM_PROFILE.wavelength_m / (2 * 80 * MM_PROFILE.chirp_period_s)  # Doppler resolution, 0.31 m/s
    assert abs(fix.velocity_mps) <= v_res / 2
    assert math.isnan(fix.elevation_rad) and fix.snr_db > 10


def test_millimetro_two_tags_by_fmod():
    """Static tags apart in f_m are told apart with the published static grid (±1 m/s) ...

    ... and confused with the shipped mobility grid (±7.2 m/s): the 300 Hz family shifted by
    2.15 m/s (+344 Hz) lands on the stronger 650 Hz tag's line -- a Doppler shift of 2v/λ is
    indistinguishable from another tag's frequency (paper section 7.2).
    """
    tags = [_mm_tag(5.0, 10.0, f=300.0), _mm_tag(3.5, -25.0, f=650.0, amp=2.0)]
    fr, txi = synth(MM_PROFILE, 80, tags, CLUTTER, noise=0.05, seed=2)
    static = mm.MillimetroConfig(v_max_mps=1.0)
    fa, fb = mm.localize_frame(fr, MM_PROFILE, [300.0, 650.0], tx_index=txi, tags=["a", "b"], config=static)
    assert (fa.tag, fb.tag) == ("a", "b")
    assert abs(fa.range_m - 5.0) < 0.6 and abs(fb.range_m - 3.5) < 0.6
    assert abs(math.degrees(fa.azimuth_rad) - 10) < 15 and abs(math.degrees(fb.azimuth_rad) + 25) < 15
    fa, _ = mm.localize_frame(fr, MM_PROFILE, [300.0, 650.0], tx_index=txi, tags=["a", "b"])
    assert abs(fa.range_m - 3.5) < 0.6 and abs(fa.velocity_mps * 2 / MM_PROFILE.wavelength_m - 350) < 50


def test_millimetro_two_tx_virtual_array():
    """With Tx0/Tx1 time-divided the frame has 2 x 4 = 8 uniform virtual channels at λ/2."""
    fr, txi = synth(MM_2TX, 80, [_mm_tag(9.0, -20.0)], CLUTTER, noise=0.05, seed=12)
    cube, t_rep, x = mm.arrange_frame(fr, MM_2TX, txi)
    assert cube.shape == (40, 8, 256) and t_rep == pytest.approx(512e-6)
    assert np.diff(x) == pytest.approx(np.full(7, 0.5 * MM_2TX.wavelength_m))
    (fix,) = mm.localize_frame(fr, MM_2TX, 300.0, tx_index=txi)
    assert abs(fix.range_m - 9.0) <= MM_2TX.range_resolution_m
    assert abs(math.degrees(fix.azimuth_rad) + 20) <= math.degrees(_rayleigh_rad(8)) / 2


def test_template_shift_is_2v_over_lambda():
    """A template for velocity v is the static one moved by 2v/λ (≈160 Hz per m/s at 24 GHz)."""
    lam = MM_PROFILE.wavelength_m
    assert 2.0 / lam == pytest.approx(160.1, abs=0.1)
    cfg = mm.MillimetroConfig()
    t_rep = MM_PROFILE.cycle_s
    tpl = mm.templates(300.0, 80, t_rep, lam, cfg)
    vel = cfg.velocities_mps
    j0 = int(np.argmax(tpl[np.argmin(np.abs(vel))][:128]))
    assert abs(j0 - 300.0 * 256 * t_rep) <= 1.0
    for v in (0.6, 1.0, 2.0):
        jv = int(np.argmax(tpl[np.argmin(np.abs(vel - v))][:128]))
        f_shift = (jv - j0) / (256 * t_rep)
        assert abs(f_shift - 2 * v / lam) <= 1.0 / (256 * t_rep)  # one Doppler bin (15 Hz)


def test_clutter_weight_kills_clutter_columns():
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(10.0, 0.0)], CLUTTER, noise=0.05, seed=3)
    rd = mm.range_doppler(fr, MM_PROFILE, tx_index=txi)
    assert rd.weight[0] < 0.01  # static clutter: the zero-Doppler column
    j_tag = round(300.0 * 256 * rd.t_rep_s)
    assert rd.weight[j_tag] > 0.9
    assert rd.doppler_hz[1] == pytest.approx(1.0 / (256 * MM_PROFILE.cycle_s))


def test_millimetro_index_quirk_reproduced():
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(12.0, 0.0)], CLUTTER, noise=0.05, seed=4)
    fixed = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi)[0]
    quirk = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi,
                              config=mm.MillimetroConfig(reproduce_index_quirk=True))[0]
    rd = mm.range_doppler(fr, MM_PROFILE, tx_index=txi)
    q0 = int(np.argmin(np.abs(rd.range_m - 0.3)))
    dr = rd.range_m[1] - rd.range_m[0]
    assert fixed.range_m - quirk.range_m == pytest.approx(q0 * dr)


def test_millimetro_velocity_and_its_limits():
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(10.0, 0.0, v=0.6)], CLUTTER, noise=0.05, seed=5)
    fix = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi)[0]
    assert abs(fix.velocity_mps - 0.6) <= 0.15
    # 10 m/s lies outside the ±7.2 m/s template grid (and past the slow-time Nyquist of 1/(2 T_rep))
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(10.0, 0.0, v=10.0)], CLUTTER, noise=0.05, seed=5)
    fix = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi)[0]
    assert abs(fix.velocity_mps - 10.0) > 2.0


def test_millimetro_bad_frame():
    with pytest.raises(LocalizerError, match="expected"):
        mm.localize_frame(np.zeros((80, 3, 256)), MM_PROFILE, 300.0)
    with pytest.raises(LocalizerError, match="schedule"):
        mm.localize_frame(np.zeros((80, 4, 256)), MM_2TX, 300.0, tx_index=[0] * 80)


def _hk_tag(r, v=0.0, f=HK_FMOD, amp=1.0):
    return dict(p0=polar(r, 10.0), v=v * polar(1.0, 10.0), amp=amp, f_mod_hz=f, kind="bpsk")


@pytest.fixture(scope="module")
def hk_static():
    return synth(HK_PROFILE, 64, [_hk_tag(8.0)], CLUTTER, noise=0.5, seed=6)[0]


def test_hawkeye_static_tag(hk_static):
    (fix,) = hk.localize_frame(hk_static, HK_PROFILE, HK_FMOD)
    assert abs(fix.range_m - 8.0) <= 0.1 * HK_PROFILE.range_resolution_m
    assert math.isnan(fix.azimuth_rad) and math.isnan(fix.elevation_rad) and fix.snr_db > 20
    assert fix.sampling_time_s == pytest.approx(64 * 8.192e-3)
    assert fix.extra["comb_offset"] == round(hk.comb_offset_bins(HK_FMOD, HK_PROFILE.chirp_period_s, 64))


def test_hawkeye_clutter_on_comb_is_nulled(hk_static):
    X, g = hk.hd_fmcw(hk_static, HK_PROFILE)
    assert g == 8
    raw = np.abs(np.fft.fft(hk_static[:, 0, :].reshape(-1)))
    on_comb = np.arange(0, len(X), 64)
    assert raw[on_comb].max() > 100 * raw[on_comb[1:]].min()  # clutter is there before ...
    assert np.all(X[on_comb] == 0)  # ... and nulled after


def test_hawkeye_two_tags_by_comb_offset():
    f1 = hk.comb_friendly_fmod_hz(150e3, HK_PROFILE.chirp_period_s, 0.3)
    f2 = hk.comb_friendly_fmod_hz(150e3, HK_PROFILE.chirp_period_s, 0.7)
    fr = synth(HK_PROFILE, 64, [_hk_tag(6.0, f=f1), _hk_tag(14.0, f=f2, amp=0.7)], CLUTTER, noise=0.5, seed=7)[0]
    fixes = {f.tag: f for f in hk.localize_frame(fr, HK_PROFILE, [f1, f2], tags=["a", "b"])}
    assert abs(fixes["a"].range_m - 6.0) < 0.1 and abs(fixes["b"].range_m - 14.0) < 0.1


def test_hawkeye_motion():
    """Static mode loses a tag at walking speed; mobile mode keeps it with a bias v f0 T_c / B."""
    v = 1.0
    fr = synth(HK_PROFILE, 64, [_hk_tag(8.0, v=v)], CLUTTER, noise=0.5, seed=8)[0]
    (st,) = hk.localize_frame(fr, HK_PROFILE, HK_FMOD)
    mid = 8.0 + v * 32 * HK_PROFILE.chirp_period_s
    assert not abs(st.range_m - mid) < 0.3
    mob = hk.localize_frame(fr, HK_PROFILE, HK_FMOD, config=hk.HawkeyeConfig(mode="mobile"))
    assert len(mob) == 2
    bias = v * HK_PROFILE.f0_hz * HK_PROFILE.chirp_duration_s / HK_PROFILE.bandwidth_hz
    assert bias == pytest.approx(0.79, abs=0.01)
    for f in mob:
        truth = 8.0 + v * (f.t_s - 0.5 * HK_PROFILE.chirp_duration_s)
        assert abs(f.range_m - truth - bias) < 0.15


def test_cartesian_and_rows():
    assert to_cartesian(10.0, math.radians(30), math.nan)[:2] == pytest.approx([5.0, 10 * math.cos(math.radians(30))])
    assert math.isnan(to_cartesian(10.0, math.radians(30), math.nan)[2])
    assert np.all(np.isnan(to_cartesian(10.0, math.nan, math.nan)))
    assert to_cartesian(2.0, 0.0, math.radians(30)) == pytest.approx([0.0, math.sqrt(3), 1.0])
    fr, txi = synth(MM_PROFILE, 80, [_mm_tag(8.0, 5.0)], CLUTTER, noise=0.05, seed=9)
    (fix,) = mm.localize_frame(fr, MM_PROFILE, 300.0, tx_index=txi)
    row = fix.row()
    assert list(row) == list(FIX_COLUMNS) and math.isnan(row["elevation_deg"]) and math.isnan(row["z_m"])
    assert row["x_m"] == pytest.approx(fix.range_m * math.sin(fix.azimuth_rad))


def _write_capture(path, profile, frame, txi, f_mods, t0=0.0):
    plan = {"format": "tagdesign-frequency-plan", "version": 1,
            "tags": [{"id": f"tag{i}", "f_mod_hz": f} for i, f in enumerate(f_mods)]}
    t = t0 + np.arange(len(frame)) * profile.chirp_period_s
    with CaptureWriter(path, profile, plan=plan, sample_format="float32") as w:
        w.append(frame.astype(np.float32), t, txi)
    return path


def test_track_capture_reads_files(tmp_path):
    frames = [synth(MM_PROFILE, 80, [_mm_tag(9.0, -10.0)], CLUTTER, noise=0.05, seed=10 + i,
                    t0=i * 80 * MM_PROFILE.chirp_period_s) for i in range(2)]
    fr = np.concatenate([f[0] for f in frames])
    txi = np.concatenate([f[1] for f in frames])
    p = _write_capture(tmp_path / "mm.h5", MM_PROFILE, fr, txi, [300.0])
    with CaptureReader(p) as r:
        fixes = track_capture(r, "millimetro")
    assert [f.tag for f in fixes] == ["tag0", "tag0"]
    assert fixes[1].t_s - fixes[0].t_s == pytest.approx(80 * MM_PROFILE.chirp_period_s)
    assert all(abs(f.range_m - 9.0) < 0.6 and abs(math.degrees(f.azimuth_rad) + 10) < 7 for f in fixes)
    with CaptureReader(p) as r:
        with pytest.warns(UserWarning, match="slow-time band"):
            track_capture(r, "millimetro", f_mod_hz=[150e3])
        with pytest.raises(LocalizerError, match="allowed"):
            track_capture(r, "music")
        with pytest.raises(LocalizerError, match="frames of"):
            track_capture(r, "millimetro", frame_chirps=1000)


def test_same_track_csv_as_the_pipeline(tmp_path):
    from localizer.pipeline import CSV_COLUMNS, read_track_csv, write_track_csv
    from localizer.baselines import as_track_fixes

    fr, txi = synth(MM_PROFILE, 160, [_mm_tag(9.0, -10.0)], CLUTTER, noise=0.05, seed=13)
    p = _write_capture(tmp_path / "mm.h5", MM_PROFILE, fr, txi, [300.0])
    with CaptureReader(p) as r:
        rows = as_track_fixes(track_capture(r, "millimetro"), r)
    assert len(rows) == 2 and rows[1].chirp_index == 80
    n = write_track_csv(tmp_path / "t.csv", rows)
    back = read_track_csv(tmp_path / "t.csv")
    assert n == 2 and list(back) == CSV_COLUMNS
    assert np.all(np.isnan(back["elevation_deg"])) and np.all(np.isnan(back["z_m"]))
    assert back["range_m"] == pytest.approx([9.0, 9.0], abs=0.6)
    assert back["f_mod_hz"] == pytest.approx([300.0, 300.0])


def test_hawkeye_rejects_too_few_chirps_and_warns_off_band(tmp_path):
    fr = synth(HK_PROFILE, 16, [_hk_tag(8.0)], CLUTTER, noise=0.5, seed=14)[0]
    with pytest.raises(LocalizerError, match="more chirps"):
        hk.localize_frame(fr, HK_PROFILE, HK_FMOD)
    fr = synth(HK_PROFILE, 40, [_hk_tag(8.0)], (), noise=0.5, seed=15)[0]
    p = _write_capture(tmp_path / "hk.h5", HK_PROFILE, fr, np.zeros(40, int), [250e3])
    with CaptureReader(p) as r, pytest.warns(UserWarning, match="search band"):
        track_capture(r, "hawkeye")


def test_millimetro_last_velocity_quirk_reproduced():
    """With reproduce_last_velocity every frame's AoA is scored with the last frame's velocity template."""
    frames = [synth(MM_PROFILE, 80, [_mm_tag(7.0, 20.0, v=v)], CLUTTER, noise=0.05, seed=16 + i)
              for i, v in enumerate((0.0, 1.0))]
    cfg = mm.MillimetroConfig(reproduce_last_velocity=True)
    chunks = [fr for fr, _ in frames]
    fixed = mm.localize_frames(chunks, MM_PROFILE, 300.0)
    quirk = mm.localize_frames(chunks, MM_PROFILE, 300.0, config=cfg)
    assert [f.range_m for f in quirk] == [f.range_m for f in fixed]
    assert quirk[1].azimuth_rad == fixed[1].azimuth_rad
    rd0 = mm.range_doppler(chunks[0], MM_PROFILE)
    d0, d1 = (mm.detect(mm.range_doppler(c, MM_PROFILE), 300.0, MM_PROFILE) for c in chunks)
    assert d0.v_index != d1.v_index
    assert quirk[0].azimuth_rad == mm.azimuth(rd0, d0.q_index, d1.v_index, 300.0, MM_PROFILE)
