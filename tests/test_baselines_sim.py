"""Millimetro and Hawkeye on the simulator's captures, each on its own radar profile.

Static tag: range within a few range bins (c/2B = 0.6 m) and azimuth within the angular
resolution of the array (Rayleigh, asin(2/N) for N elements at λ/2); Hawkeye gives range only.
Captures are written by ``localizer.simulate.simulate_to_capture`` and read back from disk.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from localizer.baselines import as_track_fixes, hawkeye as hk, track_capture
from localizer.baselines.profiles import hawkeye_profile, hawkeye_tag_fmod_hz, millimetro_profile
from localizer.capture import CaptureReader
from localizer.scenarios import ConstantVelocity, Impairments, Scenario, Static, Tag, make_scenario, spherical_to_cartesian
from localizer.simulate import simulate_to_capture

IF_GAIN_DB = 50.0  # co-polarized room clutter clips the ±1 V ADC at the default 60 dB


def _simulate(tmp_path, scenario, name, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return simulate_to_capture(scenario.with_changes(impairments=Impairments(if_gain_db=IF_GAIN_DB)),
                                   tmp_path / name, seed=3, **kw)


@pytest.mark.parametrize("r,az", [(4.0, 5.0), (9.0, -25.0)])
def test_millimetro_static_tag_on_tinyrad(tmp_path, r, az):
    prof = millimetro_profile()
    sc = make_scenario("baseline-static", 1, start_range_m=r)
    pos = spherical_to_cartesian(r, az, 0.0)
    sc = sc.with_changes(tags=(Tag(id="t", f_mod_hz=300.0, trajectory=Static(pos), dc_fraction=1.0, co_polarized=True),),
                         clutter=sc.clutter[:-1])  # drop the person standing by the tag
    p = _simulate(tmp_path, sc, "mm.h5", n_chirps=160)
    with CaptureReader(p) as rd:
        assert rd.profile.name == prof.name and rd.n_chirps == 160
        fixes = track_capture(rd, "millimetro")
    assert len(fixes) == 2
    rayleigh = math.degrees(math.asin(2.0 / prof.n_rx))
    for f in fixes:
        assert abs(f.range_m - r) <= 2 * prof.range_resolution_m
        assert abs(math.degrees(f.azimuth_rad) - az) <= rayleigh / 2
        assert math.isnan(f.elevation_rad)
        assert f.sampling_time_s == pytest.approx(80 * 256e-6)


def test_millimetro_walking_tag_fig19(tmp_path):
    """The paper's Fig. 19 setting: 300 Hz OOK tag walked at 0.6 m/s in an atrium.

    Range stays within two bins. The velocity is right only up to the template family's
    ambiguity: templates shifted by a multiple of f_m in Doppler (f_m λ/2 = 1.87 m/s) match one
    line of the tag's comb f_D ± (2h+1) f_m almost as well (baselines.md: "near-equal velocity
    maxima spaced f_m λ/2").
    """
    sc = make_scenario("baseline-walk", 2)
    p = _simulate(tmp_path, sc, "walk.h5", n_chirps=240)
    with CaptureReader(p) as rd:
        fixes = track_capture(rd, "millimetro")
        truth = rd.read(0, 240).truth_pos_m[:, 0]
    r_true = np.linalg.norm(truth, axis=1)
    lam = rd.profile.wavelength_m
    step = 300.0 * lam / 2
    half_bin_v = lam / 2 / (80 * 256e-6) / 2  # half a Doppler bin in velocity, 0.15 m/s
    assert len(fixes) == 3
    for i, f in enumerate(fixes):
        assert abs(f.range_m - r_true[80 * i + 40]) <= 2 * rd.profile.range_resolution_m
        k = (f.velocity_mps - 0.6) / step
        assert abs(k - round(k)) * step <= half_bin_v


def test_hawkeye_static_tag_on_its_long_chirps(tmp_path):
    prof = hawkeye_profile()
    fm = hawkeye_tag_fmod_hz(prof)[0]
    r = 6.0
    clutter = make_scenario("static", 2).clutter
    sc = Scenario("hk", prof, (Tag(id="h", f_mod_hz=fm, trajectory=Static(spherical_to_cartesian(r, 10.0, 0.0)),
                                   co_polarized=True),), clutter=clutter)
    p = _simulate(tmp_path, sc, "hk.h5", n_chirps=64)
    with CaptureReader(p) as rd:
        assert rd.profile.n_samples == 8192
        (fix,) = track_capture(rd, "hawkeye")
        (row,) = as_track_fixes([fix], rd)
    assert abs(fix.range_m - r) <= prof.range_resolution_m  # one range bin; in practice ~1 cm
    assert math.isnan(fix.azimuth_rad) and math.isnan(row.x_m) and math.isnan(row.elevation_deg)
    assert fix.sampling_time_s == pytest.approx(64 * 8.192e-3)
    assert row.truth_y_m == pytest.approx(spherical_to_cartesian(r, 10.0, 0.0)[1])


def test_hawkeye_static_mode_loses_a_walking_tag(tmp_path):
    """Static mode integrates the whole capture on one comb offset: at 0.6 m/s the sidebands split."""
    prof = hawkeye_profile()
    fm = hawkeye_tag_fmod_hz(prof)[0]
    start = spherical_to_cartesian(6.0, 10.0, 0.0)
    u = np.asarray(start) / 6.0
    sc = Scenario("hk", prof, (Tag(id="h", f_mod_hz=fm, trajectory=ConstantVelocity(start, tuple(0.6 * u)),
                                   co_polarized=True),), clutter=make_scenario("static", 2).clutter)
    p = _simulate(tmp_path, sc, "hkw.h5", n_chirps=64)
    with CaptureReader(p) as rd:
        (st,) = track_capture(rd, "hawkeye")
        mob = track_capture(rd, "hawkeye", config=hk.HawkeyeConfig(mode="mobile"))
    mid = 6.0 + 0.6 * st.t_s
    shift_bins = 2 * 0.6 / prof.wavelength_m * 64 * prof.chirp_period_s
    assert shift_bins > 1  # the sidebands leave the comb (baselines.md section 2)
    assert not abs(st.range_m - mid) < 0.5
    bias = 0.6 * prof.f0_hz * prof.chirp_duration_s / prof.bandwidth_hz  # range-Doppler coupling, ≈0.47 m
    assert abs(mob[0].range_m - (6.0 + 0.6 * mob[0].t_s) - bias) < 0.3


def test_track_command_methods(tmp_path, cli):
    """``tagdesign track FILE.h5 --method millimetro|hawkeye`` writes the pipeline's track CSV."""
    from localizer.pipeline import CSV_COLUMNS, read_track_csv

    sc = make_scenario("baseline-static", 1)
    mm = _simulate(tmp_path, sc, "mm.h5", n_chirps=160)
    rc, out, err = cli("track", mm, "--method", "millimetro", "--out", tmp_path / "mm.csv")
    assert rc == 0, err
    t = read_track_csv(tmp_path / "mm.csv")
    assert list(t) == CSV_COLUMNS and len(t["t_s"]) == 2
    assert np.all(np.abs(t["range_m"] - 4.0) < 1.2) and np.all(np.isnan(t["elevation_deg"]))
    assert (tmp_path / "mm.stats.json").exists()  # the capture has ground truth

    prof = hawkeye_profile()
    fm = hawkeye_tag_fmod_hz(prof)[0]
    hk_sc = Scenario("hk", prof, (Tag(id="h", f_mod_hz=fm, trajectory=Static(spherical_to_cartesian(6.0, 0.0, 0.0)),
                                      co_polarized=True),), clutter=make_scenario("static", 2).clutter)
    hkp = _simulate(tmp_path, hk_sc, "hk.h5", n_chirps=64)
    rc, out, err = cli("track", hkp, "--method", "hawkeye", "--out", tmp_path / "hk.csv")
    assert rc == 0, err
    t = read_track_csv(tmp_path / "hk.csv")
    assert len(t["t_s"]) == 1 and abs(t["range_m"][0] - 6.0) < 0.6 and np.isnan(t["azimuth_deg"][0])

    rc, out, err = cli("track", mm, "--method", "millimetro", "--tags", "x=150kHz", "--out", tmp_path / "bad.csv")
    assert rc == 0 and "slow-time band" in err  # usable but suspicious: warned
    rc, out, err = cli("track", hkp, "--method", "millimetro", "--out", tmp_path / "short.csv")
    assert rc == 2 and "frames of 80 chirps" in err and "Traceback" not in err  # 64 chirps: not one frame
