"""LTC6906 selection, window, power: closed forms, the datasheet and the paper's figures."""

from __future__ import annotations

import warnings

import pytest
from eseries import E24, E96, E192, find_nearest

from firmware_config.errors import FirmwareConfigError
from firmware_config.ltc6906 import (Tolerances, candidate_settings, choose_setting, frequency_window,
                                     implied_load_capacitance_f, make_setting, parse_frequency, power_budget,
                                     resistor_values, supply_current_a)


def f_out(r, n):  # datasheet Table 1, written out independently
    return 1e6 / n * 100e3 / r


def quiet(fn, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return fn(*a, **k)


def test_250khz_gives_n1_and_an_e96_value_near_400k():
    s = quiet(choose_setting, 250e3, "E96")
    assert s.divider_n == 1 and s.div_pin == "GND"
    spacing = 10 ** (1 / 96) - 1
    assert abs(s.r_set_ohm / 400e3 - 1) <= spacing
    assert find_nearest(E96, s.r_set_ohm) == pytest.approx(s.r_set_ohm)  # a real E96 value
    assert s.achieved_hz == pytest.approx(f_out(s.r_set_ohm, 1))
    assert abs(s.achieved_hz / 250e3 - 1) < 0.01


@pytest.mark.parametrize("f", [10e3, 33e3, 68e3, 100e3, 123.4e3, 250e3, 333e3, 600e3, 999e3, 1e6])
@pytest.mark.parametrize("series,key", [("E24", E24), ("E96", E96), ("E192", E192)])
def test_choice_is_a_series_value_in_range_within_half_a_step(f, series, key):
    s = quiet(choose_setting, f, series)
    assert 100e3 <= s.r_set_ohm <= 1e6 and s.divider_n in (1, 3, 10)
    assert find_nearest(key, s.r_set_ohm) == pytest.approx(s.r_set_ohm)
    assert s.achieved_hz == pytest.approx(f_out(s.r_set_ohm, s.divider_n))
    vals = sorted(v for v in (find_nearest(key, x) for x in [100 * 1.001 ** i for i in range(2400)]))
    vals = sorted(set(vals))
    gap = max(b / a - 1 for a, b in zip(vals, vals[1:]) if a >= 100 and b <= 1000)
    assert abs(s.error) <= 0.5 * gap + 1e-9
    # prefer="error" is never worse than the default
    e = quiet(choose_setting, f, series, prefer="error")
    assert abs(e.error) <= abs(s.error) + 1e-12


def test_error_preference_can_choose_a_larger_divider_for_250k():
    e = quiet(choose_setting, 250e3, "E96", prefer="error")
    # 133 kΩ with N = 3 gives 250.6 kHz (+0.25 %), closer than 402 kΩ with N = 1 (-0.5 %)
    assert (e.divider_n, e.r_set_ohm) == (3, 133e3)


@pytest.mark.parametrize("f,word", [(5e6, "cannot"), (2e3, "below"), (1.0000001e6, "cannot"), (9.99e3, "below")])
def test_out_of_range_requests_raise_a_clear_error(f, word):
    with pytest.raises(FirmwareConfigError) as ei:
        choose_setting(f)
    msg = str(ei.value)
    assert word in msg and "10 kHz to 1 MHz" in msg


def test_window_contains_datasheet_bounds_and_sums_contributions():
    s = quiet(choose_setting, 250e3, "E96")
    lo, hi = s.window_hz
    f = s.achieved_hz
    # at least resistor 1 % + oscillator 0.65 % each way
    assert lo <= f / 1.01 * (1 - 0.0065) + 1e-6 and hi >= f / 0.99 * (1 + 0.0065) - 1e-6
    br = s.tolerance_breakdown
    assert br["resistor"] == pytest.approx(0.01) and br["oscillator"] == pytest.approx(0.0065)
    assert br["resistor_tcr"] == pytest.approx(100e-6 * 45)
    # at 25 °C only: initial 0.5 % and no TCR term
    (lo25, hi25), b25 = frequency_window(f, "E96", Tolerances(temp_min_c=25, temp_max_c=25), warn=False)
    assert b25["oscillator"] == pytest.approx(0.005) and b25["resistor_tcr"] == 0
    assert hi25 == pytest.approx(f / 0.99 * 1.005)


def test_temperature_outside_datasheet_range_warns():
    with pytest.warns(UserWarning, match="0-70 °C"):
        frequency_window(250e3, "E96", Tolerances(temp_min_c=-40, temp_max_c=85))


def test_paper_supply_is_flagged_not_silent():
    with pytest.warns(UserWarning, match="2.25 V datasheet minimum"):
        s = choose_setting(250e3, supply_v=1.8)
    assert s.notes and "1.8 V" in s.notes[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert choose_setting(250e3, supply_v=3.3).notes == ()
    with pytest.raises(FirmwareConfigError, match="5.5 V"):
        choose_setting(250e3, supply_v=6.0)


def test_supply_current_matches_datasheet_points_and_divider_costs_current():
    assert supply_current_a(100e3, 1) == pytest.approx(12e-6)
    assert supply_current_a(1e6, 1) == pytest.approx(60e-6)
    assert supply_current_a(100e3, 10) == pytest.approx(60e-6)  # master oscillator at 1 MHz
    assert supply_current_a(250e3, 1, 1.8, 10e-12) == pytest.approx(supply_current_a(250e3, 1) + 10e-12 * 1.8 * 250e3)


def test_power_and_battery_life_against_the_paper():
    s = make_setting(400e3, 1, "E96", supply_v=1.8, warn=False)  # exactly 250 kHz
    pb = power_budget(s, "CR2032")
    i_core = 12e-6 + (60e-6 - 12e-6) * (250e3 - 100e3) / 900e3
    assert pb.tag_power_w == pytest.approx(1.8 * i_core)
    assert pb.tag_power_w < 68e-6  # the paper's measurement includes more than the bare oscillator
    assert pb.battery_life_s == pytest.approx(225 * 3.6 / i_core)
    c = implied_load_capacitance_f()
    pb2 = power_budget(s, "CR2032", load_capacitance_f=c)
    assert pb2.tag_power_w == pytest.approx(68e-6)
    # a 1.5 V AA cannot feed a linear regulator to 1.8 V: noted, bounded with a lossless boost
    pa = power_budget(s, "AA")
    assert pa.notes and pa.battery_current_a == pytest.approx(pa.tag_power_w / 1.5)


def test_candidates_cover_the_part_and_are_all_single_resistor_settings():
    cands = candidate_settings("E96")
    vals = set(resistor_values("E96"))
    assert len(vals) == 97 and min(vals) == 100e3 and max(vals) == 1e6
    for f, n, r in cands:
        assert r in vals and f == pytest.approx(f_out(r, n)) and 10e3 - 1e-6 <= f <= 1e6 + 1e-6


@pytest.mark.parametrize("text", ["250k", "250kHz", "250 kHz", "250000", "0.25MHz", "2.5e5", "250e3"])
def test_parse_frequency_forms(text):
    assert parse_frequency(text) == pytest.approx(250e3)


@pytest.mark.parametrize("text", ["", "abc", "-5k", "0", "k", "nan"])
def test_parse_frequency_rejects(text):
    with pytest.raises(FirmwareConfigError, match="250k"):
        parse_frequency(text)
