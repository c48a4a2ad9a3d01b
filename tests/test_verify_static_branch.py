"""verify on a static bench tag: the velocity branch nearest zero speed (no eq. 10 hypothesis slip).

Measured on simulated 12 m bench captures (clean room, ~19 dB per-chirp SNR, 16 chirps, seeds
100-159): the tracker's start-up, left to pick the velocity branch from the ranges, put a correct
tag's elevation on the other hypothesis of eq. 10 (+-7.1 deg) in 5 of 60 captures at f_m = 20 kHz
and 7 of 60 at the design's 248.8 kHz (the same rate: a matter of SNR and chirp count, not of f_m);
verify now admits only |v| < lambda_c/(16 T_C) for a bench tag: 0 of 60 each.
"""

from __future__ import annotations

import math

import pytest

from firmware_config.ltc6906 import planned_setting
from firmware_config.radar import C0, get_profile
from localizer.simulate import simulate_to_capture
from tagdesign import link
from tagdesign import verify as V
from tagdesign.design import load_design
from tagdesign.models import build_models
from tagdesign.verify.rooms import cluttered_bench_scenario
from tagdesign.verify.run import bench_max_speed_mps


def test_bench_speed_limit_is_half_the_velocity_branch_step():
    p = get_profile("dragonfly-24ghz")
    # eq. 9 at the phase model's carrier f0 + B/2: lambda_c / (8 T_C) = 0.2275 m/s, half of it
    assert bench_max_speed_mps(p) == pytest.approx(0.5 * C0 / p.center_frequency_hz / (8 * p.tx_to_tx_s))
    assert bench_max_speed_mps(p) == pytest.approx(0.1137, abs=1e-4)


def test_static_tag_at_12m_keeps_its_elevation_hypothesis(tmp_path):
    d = load_design()
    m = build_models(d)
    fm = planned_setting(d.tag.f_mod_hz, d.oscillator).achieved_hz
    rcs = float(link.predicted_rcs_m2(d, link=link.design_link(d, m)))
    sc = cluttered_bench_scenario(None, d.radar, 12.0, fm, rcs, azimuth_deg=5.0, elevation_deg=0.0)
    # seed 115: before the bench speed limit the elevation came out +7.05 deg (the other hypothesis)
    cap = simulate_to_capture(sc, tmp_path / "c.h5", seed=115, n_chirps=16)
    v = V.verify_capture(d, cap, V.BenchGeometry(12.0, 5.0, 0.0), models=m)
    el = v.check("elevation").measured
    assert math.isfinite(el) and abs(el) < 1.0, el
    assert v.passed, [c.reason for c in v.checks if c.passed is False]
