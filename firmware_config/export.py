"""Exports of a frequency plan: a bill-of-materials CSV for the tag builders and the JSON plan for the localizer.

The BOM has one row per tag: id, f_m, DIV strapping, R_SET (value and part description) and the
expected frequency window. Frequencies in the CSV are in kHz and resistances in Ω, with the unit
in each column name.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from .plan import FrequencyPlan

BOM_COLUMNS = ("tag_id", "f_mod_khz", "divider_n", "div_pin", "r_set_ohm", "r_set_value", "r_set_series",
               "r_set_part", "achieved_khz", "error_pct", "window_lo_khz", "window_hi_khz", "band_lo_khz",
               "band_hi_khz", "oscillator", "supply_v", "supply_current_ua")
"""Column names of the BOM CSV."""


def bom_rows(plan: FrequencyPlan) -> list[dict[str, object]]:
    """The BOM as a list of dicts keyed by :data:`BOM_COLUMNS` (engineer units, stated in the keys)."""
    from .ltc6906 import format_ohms

    rows = []
    for t in plan.tags:
        rows.append({
            "tag_id": t.id, "f_mod_khz": round(t.f_mod_hz / 1e3, 6), "divider_n": t.divider_n, "div_pin": t.div_pin,
            "r_set_ohm": round(t.r_set_ohm, 3), "r_set_value": format_ohms(t.r_set_ohm), "r_set_series": t.r_set_series,
            "r_set_part": t.r_set_part, "achieved_khz": round(t.achieved_hz / 1e3, 6), "error_pct": round(t.error * 100, 4),
            "window_lo_khz": round(t.window_hz[0] / 1e3, 4), "window_hi_khz": round(t.window_hz[1] / 1e3, 4),
            "band_lo_khz": round(t.band_hz[0] / 1e3, 4), "band_hi_khz": round(t.band_hz[1] / 1e3, 4),
            "oscillator": "LTC6906 (SOT-23-6)", "supply_v": plan.supply_v,
            "supply_current_ua": round(t.supply_current_a * 1e6, 3),
        })
    return rows


def bom_csv_text(plan: FrequencyPlan) -> str:
    """The BOM CSV as text (header row + one row per tag)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(BOM_COLUMNS), lineterminator="\n")
    w.writeheader()
    w.writerows(bom_rows(plan))
    return buf.getvalue()


def write_bom_csv(plan: FrequencyPlan, path: str | Path) -> Path:
    """Write the BOM CSV (UTF-8); returns the path."""
    p = Path(path)
    p.write_text(bom_csv_text(plan), encoding="utf-8")
    return p


def write_plan_json(plan: FrequencyPlan, path: str | Path) -> Path:
    """Write the JSON plan (format ``tagdesign-frequency-plan`` v1) the localizer loads; returns the path."""
    return plan.save(path)


def write_plan(plan: FrequencyPlan, out_dir: str | Path, stem: str = "frequency-plan") -> tuple[Path, Path]:
    """Write ``STEM.json`` and ``STEM-bom.csv`` into ``out_dir`` (created); returns both paths."""
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    return write_plan_json(plan, d / f"{stem}.json"), write_bom_csv(plan, d / f"{stem}-bom.csv")


def write_spectrum_plot(plan: FrequencyPlan, path: str | Path, title: str | None = None) -> Path:
    """Plot the plan's IF spectrum occupancy: clutter band, each tag's fundamental band and oscillator
    window, and its folded harmonic images (PNG or SVG by suffix); returns the path.

    Parameters
    ----------
    plan : FrequencyPlan
        A plan with its geometry.
    path : str or Path
        Output image file.
    title : str, optional
        Plot title.
    """
    import matplotlib.pyplot as plt  # the backend is the caller's (the CLI selects Agg)
    from matplotlib.patches import Rectangle

    g = plan.geometry
    p = Path(path)
    fig, ax = plt.subplots(figsize=(10, 3.2 + 0.12 * len(plan.tags)), dpi=120)
    top = g.if_bandwidth_hz / 1e3 if g is not None else max(t.band_hz[1] for t in plan.tags) / 1e3 * 1.1
    lo_axis = -top if (g is not None and g.complex_sampling) else 0.0
    if g is not None:
        c0, c1 = g.clutter_band_hz
        ax.add_patch(Rectangle((c0 / 1e3, -0.5), (c1 - c0) / 1e3, len(plan.tags) + 1, color="0.8", label="clutter band"))
    cmap = plt.get_cmap("tab10" if len(plan.tags) <= 10 else "tab20")
    for i, t in enumerate(plan.tags):
        col = cmap(i % cmap.N)
        y = i + 0.5
        ax.add_patch(Rectangle((t.band_hz[0] / 1e3, y - 0.35), (t.band_hz[1] - t.band_hz[0]) / 1e3, 0.7, color=col, alpha=0.85))
        ax.add_patch(Rectangle((t.window_hz[0] / 1e3, y - 0.45), (t.window_hz[1] - t.window_hz[0]) / 1e3, 0.9,
                               fill=False, edgecolor="k", lw=0.8))
        for k, a, b in t.harmonic_images_hz:
            ax.add_patch(Rectangle((a / 1e3, y - 0.2), (b - a) / 1e3, 0.4, facecolor="none", edgecolor=col, hatch="////", lw=0.8))
            ax.text((a + b) / 2e3, y + 0.22, f"{k}×", ha="center", va="bottom", fontsize=6, color=col)
        ax.text(t.band_hz[1] / 1e3 + top * 0.005, y, f"{t.id} {t.f_mod_hz / 1e3:.2f} kHz", va="center", fontsize=7)
    ax.axvline(top, color="k", lw=0.8, ls="--")
    ax.text(top, len(plan.tags) + 0.45, " f_S/2", fontsize=7, va="top")
    ax.set_xlim(lo_axis, top * 1.16)
    ax.set_ylim(-0.5, len(plan.tags) + 0.5)
    ax.set_yticks([])
    ax.set_xlabel("IF frequency (kHz)" + (" (real sampling: images folded about f_S/2)" if g is not None and not g.complex_sampling else ""))
    ax.set_title(title or f"Frequency plan on {plan.radar}: {len(plan.tags)} tag(s); solid = fundamental band, "
                 "box = oscillator window, hatched = harmonic images", fontsize=8)
    if g is not None:
        ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(p)
    plt.close(fig)
    return p
