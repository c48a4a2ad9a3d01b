"""The localization pipeline: contract, detection threshold, identities, end to end on physical captures."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_config.radar import get_profile
from localizer.errors import LocalizerError
from localizer.pipeline import (CSV_COLUMNS, Fix, Localizer, PipelineConfig, TagChannel, parse_tags, read_track_csv,
                                track_capture, write_track_csv)
from synth import chirp_sequence, sph_to_xyz

PR = get_profile("dragonfly-24ghz")
NOISE = 0.05  # V; tone amplitude 1 V per sideband -> a^2 N / (4 sigma^2) = 56 dB per-chirp SNR


def _err(fixes):
    p = np.array([[f.x_m, f.y_m, f.z_m] for f in fixes])
    q = np.array([[f.truth_x_m, f.truth_y_m, f.truth_z_m] for f in fixes])
    return np.linalg.norm(p - q, axis=1)


def test_moving_tag_3d_from_synthetic_chirps():
    p0, vel = sph_to_xyz(7.0, 10.0, 3.0), np.array([0.5, -1.0, 0.2])
    x, t, tx, truth = chirp_sequence(PR, lambda tt: p0 + vel * tt, [250e3], 120, noise_std=NOISE)
    loc = Localizer(PR, [TagChannel("a", 250e3)])
    fixes = loc.process_block(x, t, tx, truth) + loc.flush()
    assert len(fixes) == 120 and all(f.tag == "a" for f in fixes)
    assert np.median(_err(fixes)) < 0.01
    # radial velocity about -0.89 m/s (~4 velocity ambiguities of eq. 9) resolved on every chirp
    q = truth[:, 0]
    vr = q @ vel / np.linalg.norm(q, axis=1)
    assert np.max(np.abs(np.array([f.radial_velocity_mps for f in fixes]) - vr)) < 0.02
    # radar frame: azimuth towards +x, elevation up
    assert fixes[0].azimuth_deg == pytest.approx(10.0, abs=0.3) and fixes[0].elevation_deg == pytest.approx(3.0, abs=0.5)


def test_streaming_equals_block_processing():
    p0 = sph_to_xyz(6.0, -20.0, -2.0)
    x, t, tx, _ = chirp_sequence(PR, lambda tt: p0 + np.array([0.2, 0.3, 0.0]) * tt, [300e3], 50, noise_std=NOISE)
    a = Localizer(PR, {"tags": [{"id": "t", "f_mod_hz": 300e3}]})
    b = Localizer(PR, {"tags": [{"id": "t", "f_mod_hz": 300e3}]})
    fa = a.process_block(x, t, tx) + a.flush()
    fb = [f for i in range(len(t)) for f in b.process_chirp(x[i], t[i], tx[i])] + b.flush()
    assert len(fa) == len(fb) == 50
    assert np.allclose([f.x_m for f in fa], [f.x_m for f in fb], atol=1e-9)


def test_absent_tag_yields_no_fix_and_weak_tag_is_thresholded():
    p0 = sph_to_xyz(5.0, 0.0, 0.0)
    x, t, tx, _ = chirp_sequence(PR, lambda tt: p0, [250e3], 40, noise_std=NOISE, seed=3)
    loc = Localizer(PR, [TagChannel("present", 250e3), TagChannel("absent", 400e3)])
    fixes = loc.process_block(x, t, tx) + loc.flush()
    assert {f.tag for f in fixes} == {"present"} and len(fixes) == 40
    # the same tag 60 dB weaker (-4 dB, below the 8 dB threshold) gives nothing rather than a wrong fix
    x2, t2, tx2, _ = chirp_sequence(PR, lambda tt: p0, [250e3], 40, noise_std=NOISE, amplitude=0.001, seed=4)
    loc2 = Localizer(PR, [TagChannel("present", 250e3)])
    assert loc2.process_block(x2, t2, tx2) + loc2.flush() == []


def test_two_tags_crossing_in_range_keep_their_identities():
    """Tag a goes out 5 -> 7.5 m while b comes in 7.5 -> 5 m: frequencies, not ranges, carry identity."""
    def traj(tt):
        return np.array([sph_to_xyz(5.0 + 2.5 * tt / 0.8, 12.0, 2.0), sph_to_xyz(7.5 - 2.5 * tt / 0.8, -8.0, -1.0)])

    x, t, tx, truth = chirp_sequence(PR, traj, [250e3, 325e3], 118, noise_std=NOISE)
    loc = Localizer(PR, [TagChannel("a", 250e3), TagChannel("b", 325e3)])
    fixes = loc.process_block(x, t, tx, truth) + loc.flush()
    assert sum(f.tag == "a" for f in fixes) == sum(f.tag == "b" for f in fixes) == 118
    idx = {"a": 0, "b": 1}
    for f in fixes:
        p = np.array([f.x_m, f.y_m, f.z_m])
        own = truth[f.chirp_index, idx[f.tag]]
        other = truth[f.chirp_index, 1 - idx[f.tag]]
        assert np.linalg.norm(p - own) < 0.1 < np.linalg.norm(p - other)


def test_contract_errors():
    loc = Localizer(PR, [TagChannel("a", 250e3)])
    with pytest.raises(LocalizerError, match="shape"):
        loc.process_chirp(np.zeros((4, 10)), 0.0, 0)
    with pytest.raises(LocalizerError, match="f_mod"):
        Localizer(PR, [TagChannel("a", 700e3)])
    with pytest.raises(LocalizerError, match="unique"):
        parse_tags([{"id": "a", "f_mod_hz": 1e5}, {"id": "a", "f_mod_hz": 2e5}])
    with pytest.raises(LocalizerError, match="tags"):
        parse_tags({"format": "x"})
    with pytest.raises(LocalizerError, match="calibration"):
        Localizer(PR, [TagChannel("a", 250e3)], calibration=np.ones(3))
    # the firmware_config plan format: window_hz is the oscillator's [lo, hi], band_hz the IF band
    tags = parse_tags({"tags": [{"id": "t1", "f_mod_hz": 250e3, "window_hz": [249e3, 251e3],
                                 "band_hz": [220e3, 280e3]}]})
    assert tags[0].window_hz == (249e3, 251e3) and tags[0].band_hz == (220e3, 280e3)


def test_csv_round_trip(tmp_path):
    f = Fix(t_s=0.1, tag="a", range_m=7.0, azimuth_deg=1.5, elevation_deg=-2.0, x_m=0.18, y_m=6.99, z_m=-0.24,
            snr_db=30.0, radial_velocity_mps=0.5, tx_index=1, chirp_index=3)
    path = tmp_path / "t.csv"
    assert write_track_csv(path, iter([f, f])) == 2
    cols = read_track_csv(path)
    for c in ("t_s", "tag", "range_m", "azimuth_deg", "elevation_deg", "x_m", "y_m", "z_m", "snr_db"):
        assert c in CSV_COLUMNS and c in cols
    assert cols["range_m"][0] == pytest.approx(7.0) and cols["tag"][1] == "a" and math.isnan(cols["truth_x_m"][0])


def test_end_to_end_on_a_physical_capture(tmp_path):
    """The simulator's exact-geometry, tau^2, harmonics, real-sampling, quantized capture."""
    from localizer.capture import CaptureReader
    from localizer.scenarios import make_scenario
    from localizer.simulate import simulate_to_capture

    sc = make_scenario("static", seed=2, duration_s=0.12)
    path = simulate_to_capture(sc, tmp_path / "s.h5", seed=2)
    with CaptureReader(path) as r:
        fixes = track_capture(r, PipelineConfig(chirps_per_chunk=7))
        n = len(r)
    assert len(fixes) == n
    e = _err(fixes)
    assert np.median(e) < 0.01
    az = np.degrees(np.arctan2(fixes[0].truth_x_m, fixes[0].truth_y_m))
    assert np.median([f.azimuth_deg for f in fixes]) == pytest.approx(az, abs=0.1)
