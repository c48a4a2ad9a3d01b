"""``tagdesign link [FILE] [--distance-m D] [--azimuth-deg A --elevation-deg E] [--roll-deg R]``: print the link budget."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ._args import number

ORDER = 40
ANGLE_DEG = number(gt=-90.0, lt=90.0, unit="deg")
"""A direction off the tag's boresight in one plane."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("link", help="print the link budget: modulated RCS, eq. 14 range, SNR, coverage",
                       description="Print the link budget of a design and its radar: the loss budget of the "
                       "modulated RCS (every term with its source), the receiver noise floor, FFT processing gain "
                       "and detection threshold, eq. 14 maximum range (also with the paper's Table 2 values), "
                       "and the coverage angles with and without the lens; with --distance-m, the received power, "
                       "SNR and detection probability at that distance and orientation. Exit 2 on bad input.")
    p.add_argument("file", type=Path, nargs="?", help="design file (.toml); default: built-in DragonFly design")
    p.add_argument("--distance-m", type=number(gt=0.0, le=1.0e5, unit="m"), help="distance from the radar to the tag (m)")
    p.add_argument("--azimuth-deg", type=ANGLE_DEG, default=0.0, help="radar direction in the tag's azimuth plane (deg)")
    p.add_argument("--elevation-deg", type=ANGLE_DEG, default=0.0, help="radar direction in the tag's elevation plane (deg)")
    p.add_argument("--roll-deg", type=number(ge=-180.0, le=180.0, unit="deg"), default=0.0,
                   help="tag roll about the line of sight (deg): a cross-polarized radar sees cos² 2ψ, a null at 45")
    p.set_defaults(func=run)


def _snap(x: float) -> float:
    """A factor with the rounding noise of cos(π/2) removed (a null prints as 0)."""
    return 0.0 if abs(x) < 1e-12 else x


def _row(label: str, value, unit: str = "", note: str = "") -> str:
    v = f"{value:.4g}" if isinstance(value, float) else str(value)
    return f"  {label:<46s} {v:>11s} {unit:<6s} {note}".rstrip()


def run(args: argparse.Namespace) -> int:
    from .. import link as L  # imported on use: `tagdesign --help` stays fast
    from ..design import load_design

    d = load_design(args.file)
    rx = L.design_receiver(d)
    p_min, p_src = L.min_detectable_dbm(d)
    r = d.radar
    print(f"{d.source_label}: link budget of {d.name!r} with radar {r.name!r}")

    print("\n[radar]")
    print(_row("transmit power P_t", r.tx_power_dbm, "dBm"))
    print(_row("Tx / Rx antenna gain", f"{r.tx_gain_dbi:g} / {r.rx_gain_dbi:g}", "dBi"))
    print(_row("wavelength at the tag carrier", d.tag.wavelength_m * 1e3, "mm"))
    print(_row("polarization", "cross" if r.cross_polarized else "co"))

    print("\n[receiver] one chirp, one Rx channel")
    print(_row("noise figure", rx.noise_figure_db, "dB"))
    print(_row(f"IF noise bandwidth ({'f_S, I/Q' if r.complex_sampling else 'f_S/2, real'})", rx.if_bandwidth_hz / 1e3, "kHz"))
    print(_row("noise floor kT0·B·F", rx.noise_if_dbm, "dBm"))
    print(_row(f"FFT processing gain (N = {r.n_samples}, {rx.window})", rx.processing_gain_db, "dB",
               f"window ENBW {rx.enbw_bins:.3g} bins"))
    print(_row("noise per FFT bin", rx.noise_per_bin_dbm, "dBm"))
    if rx.real_sampling_loss_db:
        print(_row("real (I-only) sampling loss vs I/Q", rx.real_sampling_loss_db, "dB"))
    print(_row(f"required SNR in the {rx.window}-windowed bin (P_FA {rx.false_alarm_probability:g}, "
               f"P_D {rx.detection_probability:g})", rx.required_snr_db, "dB"))
    print(_row("detection threshold, SNR convention", rx.detection_threshold_snr_db, "dB",
               f"required + {rx.window} window loss {rx.window_loss_db:.2f} dB"))
    print(_row("minimum detectable power, receiver model", rx.min_detectable_dbm, "dBm"))
    if r.min_received_power_dbm is not None:
        print(_row("minimum received power stated by the radar", float(r.min_received_power_dbm), "dBm"))
    print(_row("P_r,min used for the ranges", p_min, "dBm", p_src))
    sp = L.stated_power_snr_db(d, rx)
    if sp is not None:
        print(_row("SNR at the stated minimum power", sp[0], "dB",
                   f"{sp[1]:.3g} dB windowed, single-chirp P_D {sp[2]:.2g}: ranges with it are optimistic"))

    print("\n[table 2] eq. 14 with the paper's values (P_t 10 dBm, G_t 10 dBi, G_r 12 dBi, λ 12.5 mm, "
          "σ 0.01 m², P_r -135 dBm)")
    print(_row("maximum range", L.table2_max_range_m(), "m",
               f"(the paper's text says about {L.PAPER_MAX_RANGE_STATED_M:g} m)"))

    from ..models import build_models

    models = build_models(d)
    dl = L.design_link(d, models, roll_rad=math.radians(args.roll_deg))
    print("\n[loss budget] modulated RCS σ = λ² G² / 4π × Π terms (one sideband)")
    for key, name, factor, db, source in dl.budget.rows():
        print(f"  {key:<24s} {db:8.2f} dB  {name}" + (f"\n  {'':<24s} {'':>8s}     source: {source}" if key != "total" else ""))
    for n in dl.notes:
        print(f"  note: {n}")

    s = L.link_summary(dl)
    print("\n[tag]")
    print(_row("peak gain with lens", models.pattern.peak_gain_dbi, "dBi"))
    if args.roll_deg:
        print(_row("tag roll about the line of sight", args.roll_deg, "deg",
                   f"RCS × {_snap(L.roll_factor(math.radians(args.roll_deg), r.cross_polarized)):.3g} "
                   f"({'cos² 2ψ, cross-polarized radar' if r.cross_polarized else 'co-polarized radar: no effect'})"))
    print(_row("peak modulated RCS with lens", s["peak_rcs_dbsm"], "dBsm", f"= {s['peak_rcs_m2']:.3g} m² (paper: 0.01 m²)"))
    print(_row("peak modulated RCS, bare array", s["peak_rcs_bare_dbsm"], "dBsm"))
    print(_row("maximum range at the peak (eq. 14)", s["max_range_m"], "m"))
    print(_row("maximum range at the peak, receiver-model P_r,min", s["max_range_receiver_m"], "m"))
    print(_row("coverage (range > half peak), azimuth: lens / bare",
               f"{s['coverage_angle_azimuth_deg']:.0f} / {s['coverage_angle_azimuth_bare_deg']:.0f}", "deg",
               f"(paper: ~{L.PAPER_COVERAGE_LENS_DEG:g} / ~{L.PAPER_COVERAGE_BARE_DEG:g})"))
    print(_row("coverage (range > half peak), elevation: lens / bare",
               f"{s['coverage_angle_elevation_deg']:.0f} / {s['coverage_angle_elevation_bare_deg']:.0f}", "deg"))

    az, el = math.radians(args.azimuth_deg), math.radians(args.elevation_deg)
    if args.distance_m is not None or args.azimuth_deg or args.elevation_deg:
        dist = args.distance_m
        print(f"\n[at azimuth {args.azimuth_deg:g} deg, elevation {args.elevation_deg:g} deg"
              + (f", {dist:g} m]" if dist is not None else "]"))
        rcs = dl.rcs_m2(az, el)
        from pixel_array import beams

        g = float(L.lin_to_db(beams.tag_gain(models.beam_model, az, el)))
        print(_row("tag gain towards the radar", g, "dBi"))
        print(_row("modulated RCS", float(L.lin_to_db(rcs)), "dBsm", f"= {rcs:.3g} m²"))
        print(_row("maximum range (eq. 14)", dl.max_range_m(az, el), "m"))
        if dist is not None:
            snr = dl.snr_db(dist, az, el)
            print(_row("received power, one sideband", dl.received_power_dbm(dist, az, el), "dBm"))
            print(_row("SNR, one Rx channel (SNR convention)", snr, "dB", "per chirp, rectangular window"))
            print(_row(f"SNR after the angle FFT over {r.n_rx} Rx", dl.snr_db(dist, az, el, n_channels=r.n_rx), "dB"))
            print(_row("detection probability per chirp, one channel",
                       float(L.detection_probability(L.db_to_lin(rx.windowed_snr_db(snr)), rx.false_alarm_probability)), "",
                       f"(P_FA {rx.false_alarm_probability:g})"))
    return 0
