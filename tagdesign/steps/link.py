"""Build step "link" (order 40): the loss budget, SNR vs distance and range vs tag orientation (paper Fig. 15)."""

from __future__ import annotations

import math

import numpy as np

from .. import link as L
from lens.plots import PNG_DPI

from ..build import BuildContext, BuildStep, StepResult
from ..report import fmt, table


def _plots(ctx: BuildContext, dl: L.DesignLink, cuts: dict[str, L.OrientationCut]) -> list[str]:
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI selects Agg)

    arts = []
    for plane, c in cuts.items():
        deg = np.degrees(c.angles_rad)
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.4), sharex=True)
        ax1.plot(deg, L.lin_to_db(c.rcs_lens_m2), label="with lens")
        ax1.plot(deg, L.lin_to_db(c.rcs_bare_m2), label="bare array (no lens)")
        ax1.axhline(L.lin_to_db(L.TABLE2["rcs_m2"]), color="0.5", ls=":", lw=1, label="paper Table 2: 0.01 m²")
        ax1.set_ylabel("modulated RCS, one sideband (dBsm)")
        ax1.grid(alpha=0.3)
        ax1.legend(fontsize=8, loc="upper right", framealpha=0.9)
        ax2.plot(deg, c.range_lens_m, label=f"with lens: {math.degrees(c.coverage_lens_rad):.0f}° above half")
        ax2.plot(deg, c.range_bare_m, label=f"bare array: {math.degrees(c.coverage_bare_rad):.0f}° above half")
        for r, col in ((c.range_lens_m, "C0"), (c.range_bare_m, "C1")):
            ax2.axhline(0.5 * float(np.max(r)), color=col, ls="--", lw=0.8)
        ax2.set_xlabel(f"tag rotation in the {plane} plane (deg)")
        ax2.set_ylabel("maximum range, eq. 14 (m)")
        ax2.set_title(f"P_r,min = {c.p_min_dbm:.1f} dBm ({dl.p_min_source})", fontsize=8)
        ax2.grid(alpha=0.3)
        ax2.legend(fontsize=8)
        fig.suptitle(f"{dl.design.name}: RCS and maximum range vs {plane} (paper Fig. 15 form)")
        fig.tight_layout()
        rel = f"link/range_vs_{plane}.png"
        fig.savefig(ctx.path(rel), dpi=PNG_DPI)
        plt.close(fig)
        arts.append(rel)

    r_max = max(float(np.max(cuts["azimuth"].range_lens_m)), L.table2_max_range_m())
    dist = np.geomspace(0.5, 2.0 * r_max, 300)
    fig, ax = plt.subplots(figsize=(7.0, 4.4))
    for az_deg, ls in ((0.0, "-"), (30.0, "--"), (50.0, ":")):
        ax.semilogx(dist, dl.snr_db(dist, math.radians(az_deg), 0.0), ls=ls, color="C0",
                    label=f"with lens, azimuth {az_deg:g}°")
    ax.semilogx(dist, dl.snr_db(dist, 0.0, 0.0, lens=False), color="C1", label="bare array, boresight")
    ax.axhline(dl.rx.detection_threshold_snr_db, color="k", lw=1,
               label=f"detection threshold {dl.rx.detection_threshold_snr_db:.1f} dB (P_FA {dl.rx.false_alarm_probability:g}, "
               f"P_D {dl.rx.detection_probability:g}, {dl.rx.window} window)")
    ax.axhline(0.0, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("distance (m)")
    ax.set_ylabel("SNR per chirp, one Rx, rectangular window (dB)")
    ax.set_title(f"{dl.design.name}: SNR vs distance (one sideband; SNR convention of docs/link-budget.md)", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    rel = "link/snr_vs_distance.png"
    fig.savefig(ctx.path(rel), dpi=PNG_DPI)
    plt.close(fig)
    arts.append(rel)
    return arts


def _cell(text: str) -> str:
    """A Markdown table cell: pipes in formulas (|ΔΓ|²) escaped."""
    return str(text).replace("|", "\\|")


def _comparison(s: dict, ap: dict) -> str:
    rcs_diff = s["peak_rcs_dbsm"] - s["paper_rcs_dbsm"]
    cov = s["coverage_angle_deg"]
    cov_bare = s["coverage_angle_bare_deg"]
    return (
        f"**Against the paper.** The model's peak modulated RCS is {s['peak_rcs_dbsm']:.1f} dBsm "
        f"({s['peak_rcs_m2']:.3g} m²), {abs(rcs_diff):.1f} dB {'above' if rcs_diff > 0 else 'below'} the paper's "
        f"0.01 m² (−20 dBsm, Table 2, measured against a reference tag). The coverage over which the range stays "
        f"above half its peak is {'at least ' if s['coverage_angle_is_lower_bound'] else ''}"
        f"{s['coverage_angle_azimuth_deg']:.0f}° in azimuth and "
        f"{s['coverage_angle_elevation_deg']:.0f}° in elevation with the lens (paper: ~{L.PAPER_COVERAGE_LENS_DEG:g}°), "
        f"and {s['coverage_angle_azimuth_bare_deg']:.0f}° / {s['coverage_angle_elevation_bare_deg']:.0f}° for the "
        f"bare array (paper: ~{L.PAPER_COVERAGE_BARE_DEG:g}°): the lens widens it {cov / max(cov_bare, 1e-9):.1f}×. "
        + _bare_note(s, ap) +
        f"Eq. 14 with Table 2's own values gives {s['max_range_table2_m']:.1f} m, not the \"about "
        f"{L.PAPER_MAX_RANGE_STATED_M:g} m\" the paper writes; the paper measured 55 m."
    )


def _bare_note(s: dict, ap: dict) -> str:
    gap = s["peak_rcs_bare_dbsm"] - s["peak_rcs_dbsm"]
    if gap <= 0:
        return (f"At its peak the lens tag's RCS is {-gap:.1f} dB above the bare array's (the paper reports about "
                "10 dB on average across 100°). ")
    need = ap["lens_aperture_mm"] * 10 ** ((s["paper_rcs_dbsm"] - s["peak_rcs_dbsm"]) / 40)
    return (f"Note that at boresight the bare array's RCS is {gap:.1f} dB *above* the lens tag's: the lens aperture "
            f"(D = {ap['lens_aperture_mm']:.3g} mm, ideal gain (πD/λ)² = {ap['lens_ideal_gain_dbi']:.1f} dBi) collects "
            f"less than the {ap['n_pixels']} patches summed coherently without it (peak gain "
            f"{ap['peak_gain_bare_dbi']:.1f} dBi, Pixel array section) but only within a few degrees of boresight; the paper measures the two "
            "alike near 0° and the lens tag about 10 dB higher on average across 100°. "
            f"Since σ ∝ G² ∝ D⁴, reaching the paper's 0.01 m² at the same efficiencies would take D ≈ {need:.0f} mm. ")


def _receiver_md(d, rx: L.ReceiverFigures, p_min_dbm: float, p_min_source: str) -> str:
    r = d.radar
    return "\n".join([
        f"**Receiver** (radar `{r.name}`, one chirp of {r.n_samples} {'I/Q' if r.complex_sampling else 'real'} "
        f"samples at {r.sample_rate_hz / 1e6:g} Msps, one Rx channel):\n",
        table([
            ("noise figure", rx.noise_figure_db, "dB"),
            ("IF noise bandwidth", rx.if_bandwidth_hz / 1e3, "kHz"),
            ("noise floor kT0·B·F", rx.noise_if_dbm, "dBm"),
            (f"FFT processing gain ({rx.window}, ENBW {rx.enbw_bins:.3g} bins)", rx.processing_gain_db, "dB"),
            ("noise per FFT bin", rx.noise_per_bin_dbm, "dBm"),
            ("real (I-only) sampling loss", rx.real_sampling_loss_db, "dB"),
            (f"required SNR in the {rx.window}-windowed bin (P_FA {rx.false_alarm_probability:g} per cell, "
             f"P_D {rx.detection_probability:g})", rx.required_snr_db, "dB"),
            (f"{rx.window} window loss 10 log10(ENBW)", rx.window_loss_db, "dB"),
            ("detection threshold in the SNR convention (required + window loss)", rx.detection_threshold_snr_db, "dB"),
            ("minimum detectable power, receiver model", rx.min_detectable_dbm, "dBm"),
            ("minimum received power stated by the radar",
             r.min_received_power_dbm if r.min_received_power_dbm is not None else "none", "dBm"),
            (f"P_r,min used for the ranges ({p_min_source})", p_min_dbm, "dBm"),
        ]),
    ] + _stated_note(d, rx))


def _stated_note(d, rx: L.ReceiverFigures) -> list[str]:
    sp = L.stated_power_snr_db(d, rx)
    if sp is None:
        return []
    return [f"The radar's stated minimum received power ({d.radar.min_received_power_dbm:g} dBm, Table 2) is an "
            f"SNR of {sp[0]:.1f} dB for this receiver (one chirp, one channel; {sp[1]:.1f} dB in the {rx.window}-windowed "
            f"bin): a single-chirp detection probability of "
            f"only {sp[2]:.2g} at P_FA {rx.false_alarm_probability:g} ({sp[0] + 10 * math.log10(d.radar.n_rx):.1f} dB "
            f"after the angle FFT over {d.radar.n_rx} Rx), so ranges computed with it are optimistic unless the noise "
            f"figure is well below the profile's {rx.noise_figure_db:g} dB; the receiver model's {rx.min_detectable_dbm:.1f} dBm gives P_D {rx.detection_probability:g}.\n"]


def _aperture_figures(ctx: BuildContext) -> dict:
    """The lens and bare-array figures the comparison note quotes, from the build's models (reported elsewhere)."""
    m = ctx.models
    lam = ctx.design.tag.wavelength_m
    aperture = float(m.lens_geometry.aperture_m)
    return {"lens_aperture_mm": aperture * 1e3, "lens_ideal_gain_dbi": float(L.lin_to_db((math.pi * aperture / lam) ** 2)),
            "peak_gain_bare_dbi": m.bare_pattern["peak_gain_dbi"], "n_pixels": m.n_pixels}


def run(ctx: BuildContext) -> StepResult:
    d = ctx.design
    dl = L.design_link(d, ctx.models)
    cuts = {p: dl.cut(p) for p in ("azimuth", "elevation")}
    ctx.progress(1, 3, "link budget")
    s = L.link_summary(dl, cuts)
    ap = _aperture_figures(ctx)
    arts = _plots(ctx, dl, cuts)
    ctx.progress(3, 3, "link budget")

    budget_rows = [[k, _cell(n), fmt(f), f"{db:+.2f}", _cell(src)] for k, n, f, db, src in dl.budget.rows()]
    md = [
        "Modulated RCS of one f_m sideband, σ(θ, φ) = λ² G_tag(θ, φ)² / 4π × Π terms, with the tag gain from "
        "the pixel-array beam model (without its patch efficiency, which is a budget term); the radar equation (eq. 14) gives the range. Derivations and units: "
        "`docs/link-budget.md`.\n",
        "**Loss budget** (round trip where the wave crosses a part twice):\n",
        table(budget_rows, header=("term", "what", "factor", "dB", "source")),
    ]
    if dl.notes:
        md.append("\n".join(f"- {n}" for n in dl.notes) + "\n")
    md += [
        _receiver_md(d, dl.rx, dl.p_min_dbm, dl.p_min_source),
        "**Key figures:**\n",
        table([
            ("peak modulated RCS (lens)", s["peak_rcs_dbsm"], "dBsm"),
            ("peak modulated RCS (bare array)", s["peak_rcs_bare_dbsm"], "dBsm"),
            ("maximum range at the peak (eq. 14, P_r,min used)", s["max_range_m"], "m"),
            ("maximum range at the peak (receiver-model P_r,min)", s["max_range_receiver_m"], "m"),
            ("eq. 14 with Table 2 values", s["max_range_table2_m"], "m"),
            ("coverage, azimuth: lens / bare", f"{s['coverage_angle_azimuth_deg']:.1f} / "
             f"{s['coverage_angle_azimuth_bare_deg']:.1f}", "deg"),
            ("coverage, elevation: lens / bare", f"{s['coverage_angle_elevation_deg']:.1f} / "
             f"{s['coverage_angle_elevation_bare_deg']:.1f}", "deg"),
            ("SNR at 10 m, boresight (one Rx, one chirp, rectangular window: the SNR convention)",
             s["snr_at_10m_db"], "dB"),
        ]),
        f"SNR convention: {L.SNR_CONVENTION}; the detector's {dl.rx.window} window costs "
        f"{dl.rx.window_loss_db:.2f} dB of it. The tag's gain pattern is in the Pixel array section.\n",
        _comparison(s, ap) + "\n",
        "![RCS and range vs azimuth](link/range_vs_azimuth.png)\n",
        "![RCS and range vs elevation](link/range_vs_elevation.png)\n",
        "![SNR vs distance](link/snr_vs_distance.png)\n",
    ]
    summary = dict(s)
    summary["comparison_with_paper"] = _comparison(s, ap)
    return StepResult(summary=summary, report_md="\n".join(md), artifacts=arts, data=dl, title="Link budget")


STEP = BuildStep(name="link", order=40, run=run, description="loss budget, SNR vs distance, range vs orientation",
                 heavy_imports=("matplotlib.pyplot",))
