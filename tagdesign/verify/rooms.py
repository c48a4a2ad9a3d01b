"""Cluttered bench rooms for exercising ``verify``: seeded layouts of strong co-polarized static reflectors.

A bench in a lab has metal cabinets, walls and racks facing the radar. Through a cross-polarized
radar they are attenuated by its ``cross_pol_rejection_db`` but, being huge and often near,
they still stand far above a tag after the range FFT. :func:`room_layout` places, per seeded
layout, a few such reflectors between 2 and 25 m whose post-FFT peak per Rx channel (the
sideband SNR convention, :data:`firmware_config.radar_equation.SNR_CONVENTION`) sits a chosen
35–40 dB above the tag's, plus a few weaker ones; in some layouts two of the strong ones form
an *impostor pair*: two static tones whose half-separation is the beat frequency of the bench
distance and whose midpoint lies in the tag search band (≥ 10 kHz), of equal strength, some at
mirror azimuths (so their channel phases are conjugate like a tag's). Nothing but the slow-time
behaviour of a modulated reflector tells such a pair from a tag.

Levels are set from the simulator's own radar equation (:func:`localizer.simulate.received_power_w`,
bistatic paths to Tx0/Rx0): the reflector's RCS is chosen so that its tone power is the stated
number of dB above the tag's fundamental sideband.

References
----------
DragonFly paper, section 5 (cross-polarized radar), Fig. 16 (clutter rejection).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from firmware_config.radar import RadarProfile
from firmware_config.radar_equation import C0, db_to_lin
from localizer.scenarios import Impairments, Reflector, Scenario, Static, Tag, spherical_to_cartesian
from localizer.simulate import noise_sigma_v, received_power_w

N_LAYOUTS = 6
"""Number of distinct seeded room layouts."""

F_SEARCH_MIN_HZ = 10e3
"""Lowest f_m verify searches (the LTC6906's minimum): an impostor pair's midpoint lies above it."""


def _bistatic(profile: RadarProfile, pos: np.ndarray) -> tuple[float, float]:
    tx0, rx0 = profile.tx_array()[0], profile.rx_array()[0]
    return float(np.linalg.norm(pos - tx0)), float(np.linalg.norm(pos - rx0))


def _rcs_for_level(profile: RadarProfile, pos_refl: np.ndarray, pos_tag: np.ndarray, tag_rcs_m2: float,
                   level_db: float) -> float:
    """RCS (m²) putting a co-polarized static reflector ``level_db`` above the tag's sideband tone."""
    p_tag = received_power_w(profile, tag_rcs_m2, *_bistatic(profile, pos_tag))
    p_unit = received_power_w(profile, 1.0, *_bistatic(profile, pos_refl))
    xpol = db_to_lin(-profile.cross_pol_rejection_db) if profile.cross_polarized else 1.0
    return float(p_tag * db_to_lin(level_db) / (p_unit * xpol))


def room_layout(layout: int, profile: RadarProfile, tag_position_m: tuple[float, float, float], tag_rcs_m2: float,
                levels_db: tuple[float, float] = (35.0, 40.0), range_m: tuple[float, float] = (2.0, 25.0),
                n_strong: int = 3, n_weak: int = 3) -> tuple[Reflector, ...]:
    """The static reflectors of one seeded room layout around a bench tag.

    Parameters
    ----------
    layout : int
        Layout number (0 … :data:`N_LAYOUTS` − 1, or any int: seeds the placement).
    profile : RadarProfile
        The radar (slope for the impostor pair, cross-polarization rejection for the levels).
    tag_position_m : (x, y, z)
        The tag (m); the levels are relative to its fundamental sideband.
    tag_rcs_m2 : float
        Its modulated RCS of one sideband (m²).
    levels_db : (lo, hi)
        Post-FFT level of the strong reflectors above the tag (dB, per Rx channel); the strongest
        is at ``hi``.
    range_m : (lo, hi)
        Where the reflectors stand (m).
    n_strong, n_weak : int
        Strong reflectors (at ``levels_db``) and weaker ones (15–30 dB above the tag).

    Returns
    -------
    tuple of Reflector
        Co-polarized, static. Even layouts hold an impostor pair when the bench distance allows one
        inside ``range_m`` (layout 4's at mirror azimuths).
    """
    rng = np.random.default_rng(10_000 + int(layout))
    pos_tag = np.asarray(tag_position_m, float)
    d = float(np.linalg.norm(pos_tag))
    out: list[Reflector] = []

    def add(r: float, az: float, el: float, level: float) -> None:
        pos = np.asarray(spherical_to_cartesian(r, az, el))
        out.append(Reflector(Static(tuple(map(float, pos))), _rcs_for_level(profile, pos, pos_tag, tag_rcs_m2, level)))

    lo, hi = levels_db
    strong = [hi] + list(rng.uniform(lo, hi, max(0, n_strong - 1)))
    if layout % 2 == 0:
        # impostor pair: (R2 − R1)/2 within ±8 % of the bench distance, midpoint beat ≥ 10 kHz
        r_mid_min = F_SEARCH_MIN_HZ * C0 / (2 * profile.slope_hz_per_s)
        half = d * (1 + rng.uniform(-0.08, 0.08))
        r2_lo = max(range_m[1] - 1.5, r_mid_min + half)
        r2 = float(rng.uniform(r2_lo, range_m[1])) if r2_lo < range_m[1] else math.nan
        r1 = r2 - 2 * half
        if r1 >= range_m[0] and 0.5 * (r1 + r2) >= r_mid_min:   # False (NaN) where no pair fits
            az = rng.uniform(15, 50)
            el = rng.uniform(-8, 8)
            mirror = layout % 6 == 4
            lev = float(rng.uniform(lo + 1, hi))
            add(r1, az, el, lev)
            add(r2, -az if mirror else rng.uniform(-50, 0), el if mirror else rng.uniform(-8, 8), lev)
            strong = strong[:max(0, n_strong - 2)]
    for level in strong:
        add(rng.uniform(*range_m), rng.uniform(-60, 60), rng.uniform(-15, 15), float(level))
    for _ in range(n_weak):
        add(rng.uniform(*range_m), rng.uniform(-60, 60), rng.uniform(-15, 15), float(rng.uniform(15, 30)))
    return tuple(out)


def headroom_if_gain_db(profile: RadarProfile, scenario: Scenario, fill: float = 0.8,
                        max_gain_db: float = 60.0) -> float:
    """IF gain (dB) at which the largest possible ADC sample fills ``fill`` of the full scale.

    A bench operator turns the IF gain down until a strong room no longer clips the ADC; this is
    that setting (capped at ``max_gain_db``). The bound adds the peak amplitudes of every reflector,
    tag (both sidebands), the front end's Tx-to-Rx coupling (``impairments.frontend.tx_leak_db``:
    near DC, so the IF high-pass removes it in steady state, but a switched Tx starts the filter
    from rest and the first samples carry its full amplitude) and 4 sigma of noise.

    Parameters
    ----------
    profile : RadarProfile
    scenario : Scenario
        Its clutter, tags and impairments (load, full scale, front end).
    fill : float
        Fraction of the ADC full scale the bound may reach.
    max_gain_db : float
        Cap (dB).

    Returns
    -------
    float
        IF gain (dB).
    """
    imp0 = replace(scenario.impairments, if_gain_db=0.0)
    # peak amplitude per unit sqrt(received power): a real channel carries sqrt(2 P R), each of I and Q sqrt(P R)
    k = math.sqrt((1.0 if profile.complex_sampling else 2.0) * imp0.load_ohm)
    amp = 0.0
    for c in scenario.clutter:
        pos = np.asarray(c.trajectory.position_m, float)
        pr = received_power_w(profile, c.rcs_m2, *_bistatic(profile, pos))
        if c.co_polarized and profile.cross_polarized:
            pr *= db_to_lin(-profile.cross_pol_rejection_db)
        amp += k * math.sqrt(pr)
    for t in scenario.tags:
        pos = np.asarray(t.trajectory.position_m, float)
        amp += 2 * k * math.sqrt(received_power_w(profile, t.rcs_m2, *_bistatic(profile, pos)))
    leak_db = imp0.frontend.tx_leak_db
    if math.isfinite(leak_db):
        amp += k * math.sqrt(db_to_lin(profile.tx_power_dbm - 30.0 + leak_db))
    amp += 4 * noise_sigma_v(profile, imp0)
    if amp <= 0:
        return max_gain_db
    g = 20 * math.log10(fill * imp0.adc_full_scale_v / amp)
    return float(min(max_gain_db, g))


def cluttered_bench_scenario(layout: int | None, profile: RadarProfile, distance_m: float, f_mod_hz: float,
                             rcs_m2: float, azimuth_deg: float = 0.0, elevation_deg: float = 0.0,
                             osc_offset_hz: float = 0.0, **layout_options) -> Scenario:
    """A bench tag in room ``layout`` (None: an empty room), with the IF gain set for ADC headroom.

    Parameters
    ----------
    layout : int or None
    profile : RadarProfile
    distance_m, azimuth_deg, elevation_deg : float
        Tag position (m, deg).
    f_mod_hz, rcs_m2, osc_offset_hz : float
        The tag (Hz, m², Hz).
    **layout_options
        Passed to :func:`room_layout`.

    Returns
    -------
    Scenario
    """
    pos = spherical_to_cartesian(distance_m, azimuth_deg, elevation_deg)
    tag = Tag(id=0, f_mod_hz=float(f_mod_hz), trajectory=Static(pos), rcs_m2=float(rcs_m2),
              osc_offset_hz=float(osc_offset_hz))
    clutter = () if layout is None else room_layout(layout, profile, pos, rcs_m2, **layout_options)
    sc = Scenario("bench-room" if clutter else "bench", profile, (tag,), clutter=clutter, duration_s=0.2,
                  description=f"bench tag at {distance_m} m, az {azimuth_deg}°, el {elevation_deg}°"
                              + (f", room layout {layout}" if clutter else ""))
    if clutter:
        sc = sc.with_changes(impairments=Impairments(if_gain_db=headroom_if_gain_db(profile, sc)))
    return sc
