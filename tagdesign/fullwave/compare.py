"""Analytic beam model vs the Meep full-wave reference, per distinct pixel: table, JSON and plots.

What is compared (both lossless, both relative to the power the feed radiates):

* analytic: each pixel's peak gain of :class:`pixel_array.beams.TagBeamModel` divided by the patch
  radiation efficiency (the FDTD feed has no ohmic or surface-wave loss), and its beam direction;
* full-wave: the peak directivity of lens + holder + board with the feed at that pixel
  (:mod:`tagdesign.fullwave.meep_lens`), and the direction of that peak.

The tag's boresight modulated RCS scales with Σ_n G_n(boresight)² (paper section 4.2), so the ratio
of that sum, full-wave over analytic, is the correction to the boresight RCS; every pixel of an
orbit has the same gain towards boresight.
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import run as R

MARKER = "fullwave.json"


def _db(x) -> float:
    return 10 * math.log10(max(float(x), 1e-30))


def _angle_deg(u, v) -> float:
    return math.degrees(math.acos(float(np.clip(np.dot(u, v) / (np.linalg.norm(u) * np.linalg.norm(v)), -1, 1))))


def beam_centre(az_deg: np.ndarray, el_deg: np.ndarray, gain: np.ndarray, level_db: float = -3.0) -> np.ndarray:
    """Gain-weighted centroid direction of the main beam's region above ``level_db`` of its peak.

    The peak of an aberrated off-axis beam (a flat top, two humps) can jump by degrees with a small
    change; the centroid of its −3 dB region cannot, and is what "where the beam points" means
    for coverage. Only the region connected to the peak counts (side lobes are left out).

    Parameters
    ----------
    az_deg, el_deg : ndarray (A,), (E,)
        Grid axes (deg, tag frame; see :func:`pixel_array.beams.direction_from_azel`).
    gain : ndarray (E, A)
        Linear gain or directivity on the grid, ``gain[i_el, i_az]``.
    level_db : float
        Region threshold relative to the peak (dB).

    Returns
    -------
    ndarray (3,)
        Unit vector of the centroid.
    """
    from scipy import ndimage

    from pixel_array import beams

    g = np.asarray(gain, float)
    pk = np.unravel_index(int(np.argmax(g)), g.shape)
    lab, _ = ndimage.label(g >= g[pk] * 10 ** (level_db / 10))
    m = lab == lab[pk]
    u = beams.direction_from_azel(np.radians(az_deg)[None, :], np.radians(el_deg)[:, None])
    # each grid cell's solid angle is ∝ cos(el) on an az/el grid
    w = (g * np.cos(np.radians(el_deg))[:, None])[m]
    c = np.sum(u[m] * w[:, None], axis=0)
    return c / np.linalg.norm(c)


def analytic_rows(model, distinct: list[dict]) -> list[dict[str, Any]]:
    """Analytic peak gain (dBi, patch efficiency removed), beam direction and boresight gain per orbit."""
    from pixel_array import beams

    rows = []
    eta = float(model.patch_efficiency)
    g_bore = beams.pixel_gains_u(model, np.array([0.0, 0.0, 1.0]))
    for o in distinct:
        k = int(o["members"][0])
        # the representative's index: the member at (x, y) itself
        for m in o["members"]:
            if abs(model.pixel_xy_m[m, 0] - o["x_m"]) < 1e-9 and abs(model.pixel_xy_m[m, 1] - o["y_m"]) < 1e-9:
                k = int(m)
        u = model.directions[k]
        az, el = beams.azel_from_direction(u)
        rows.append({"pixel": model.pixel_ids[k], "members": [model.pixel_ids[m] for m in o["members"]],
                     "x_mm": o["x_m"] * 1e3, "y_mm": o["y_m"] * 1e3, "multiplicity": len(o["members"]),
                     "analytic_peak_gain_dbi": _db(model.peak_pixel_gains[k] / eta),
                     "analytic_az_deg": math.degrees(float(az)), "analytic_el_deg": math.degrees(float(el)),
                     "analytic_off_axis_deg": math.degrees(math.acos(float(np.clip(u[2], -1, 1)))),
                     "analytic_boresight_gain_dbi": _db(g_bore[k] / eta), "index": k})
    return rows


def compare(model, fw: dict[str, dict], rows: list[dict]) -> dict[str, Any]:
    """Merge analytic rows with full-wave summaries ``fw[name]`` (name ``px<i>`` per row)."""
    from pixel_array import beams

    out_rows = []
    s_an = s_fw = 0.0
    for i, r in enumerate(rows):
        f = fw.get(f"px{i}")
        if f is None:
            continue
        u_a = model.directions[r["index"]]
        u_f = beams.direction_from_azel(math.radians(f["peak_az_deg"]), math.radians(f["peak_el_deg"]))
        extra = {}
        if f.get("npz") and Path(f["npz"]).is_file():
            z = R.load_pattern(f["npz"])
            ga = z["grid_deg"]
            ug = beams.direction_from_azel(np.radians(ga)[None, :], np.radians(ga)[:, None])
            g_an = beams.pixel_gains_u(model, ug)[..., r["index"]]
            c_fw, c_an = beam_centre(ga, ga, z["directivity_grid"]), beam_centre(ga, ga, g_an)
            extra = {"analytic_centre_az_deg": math.degrees(float(beams.azel_from_direction(c_an)[0])),
                     "analytic_centre_el_deg": math.degrees(float(beams.azel_from_direction(c_an)[1])),
                     "fullwave_centre_az_deg": math.degrees(float(beams.azel_from_direction(c_fw)[0])),
                     "fullwave_centre_el_deg": math.degrees(float(beams.azel_from_direction(c_fw)[1])),
                     "beam_centre_error_deg": _angle_deg(c_an, c_fw)}
        rr = dict(r, **extra, fullwave_peak_gain_dbi=f["peak_directivity_dbi"], fullwave_az_deg=f["peak_az_deg"],
                  fullwave_el_deg=f["peak_el_deg"], fullwave_off_axis_deg=f["peak_off_axis_deg"],
                  fullwave_boresight_gain_dbi=f["boresight_directivity_dbi"],
                  delta_peak_gain_db=r["analytic_peak_gain_dbi"] - f["peak_directivity_dbi"],
                  beam_direction_error_deg=_angle_deg(u_a, u_f),
                  delta_off_axis_deg=r["analytic_off_axis_deg"] - f["peak_off_axis_deg"])
        rr.pop("index", None)
        out_rows.append(rr)
        f0 = fw.get("px0")
        if f0 is not None:
            # relative to the centre pixel at the same resolution: the feed's discretisation error is common
            # to all pixels and cancels, so this converges much faster than the absolute figure
            rr["analytic_rel_centre_db"] = r["analytic_peak_gain_dbi"] - rows[0]["analytic_peak_gain_dbi"]
            rr["fullwave_rel_centre_db"] = f["peak_directivity_dbi"] - f0["peak_directivity_dbi"]
            rr["delta_rel_centre_db"] = rr["analytic_rel_centre_db"] - rr["fullwave_rel_centre_db"]
        s_an += r["multiplicity"] * 10 ** (2 * r["analytic_boresight_gain_dbi"] / 10)
        s_fw += r["multiplicity"] * 10 ** (2 * f["boresight_directivity_dbi"] / 10)
    res: dict[str, Any] = {"rows": out_rows}
    if out_rows and sum(r["multiplicity"] for r in out_rows) == model.n_pixels:
        res["boresight_rcs_fullwave_minus_analytic_db"] = _db(s_fw) - _db(s_an)
    if out_rows:
        res["max_abs_delta_peak_gain_db"] = max(abs(r["delta_peak_gain_db"]) for r in out_rows)
        res["max_beam_direction_error_deg"] = max(r["beam_direction_error_deg"] for r in out_rows)
        if all("beam_centre_error_deg" in r for r in out_rows):
            res["max_beam_centre_error_deg"] = max(r["beam_centre_error_deg"] for r in out_rows)
        pull = fit_beam_pull(model, out_rows) if len(out_rows) > 1 else None
        if pull is not None:
            res["beam_pull"] = pull
        if all("delta_rel_centre_db" in r for r in out_rows):
            res["max_abs_delta_rel_centre_db"] = max(abs(r["delta_rel_centre_db"]) for r in out_rows)
    return res


def fit_beam_pull(model, rows: list[dict]) -> dict[str, Any] | None:
    """Least-squares beam pull a (rad⁻²) that maps the model's off-axis angles onto the full-wave beam centres.

    δθ_n = θ_model,n − θ_fullwave,n is fitted as a_res θ_model,n³ over the compared pixels, weighted
    by orbit size; the model already carries ``a0`` (``model.info["beam_pull_per_rad2"]``), so the
    suggested value for ``[lens] beam_pull_per_rad2`` is a0 + a_res (first order in a θ²).

    Parameters
    ----------
    model : pixel_array.beams.TagBeamModel
    rows : list of dict
        :func:`compare` rows with the −3 dB beam centres.

    Returns
    -------
    dict or None
        ``model_pull_per_rad2`` (a0), ``fitted_pull_per_rad2``, ``residual_deg`` per pixel after the
        fit and ``max_abs_residual_deg``; None without off-axis pixels or beam centres.
    """
    from pixel_array import beams

    th_m, th_f, w, names = [], [], [], []
    for r in rows:
        if "fullwave_centre_az_deg" not in r:
            return None
        um = beams.direction_from_azel(math.radians(r["analytic_centre_az_deg"]), math.radians(r["analytic_centre_el_deg"]))
        uf = beams.direction_from_azel(math.radians(r["fullwave_centre_az_deg"]), math.radians(r["fullwave_centre_el_deg"]))
        th_m.append(math.acos(float(np.clip(um[2], -1, 1))))
        th_f.append(math.acos(float(np.clip(uf[2], -1, 1))))
        w.append(r["multiplicity"])
        names.append(r["pixel"])
    tm, tf, ww = np.array(th_m), np.array(th_f), np.array(w, float)
    den = float(np.sum(ww * tm**6))
    if den <= 0:
        return None
    a_res = float(np.sum(ww * tm**3 * (tm - tf)) / den)
    a0 = float(model.info.get("beam_pull_per_rad2", 0.0))
    res = np.degrees(tm - a_res * tm**3 - tf)
    return {"model_pull_per_rad2": a0, "fitted_pull_per_rad2": max(0.0, a0 + a_res),
            "residual_deg": dict(zip(names, map(float, res))), "max_abs_residual_deg": float(np.max(np.abs(res)))}


def convergence_rows(model, fw: dict[str, dict], rows: list[dict], lo: float, hi: float) -> list[dict[str, Any]]:
    """Per pixel: the change of peak gain, gain relative to the centre and beam direction between resolutions.

    ``fw["px<i>"]`` are the runs at ``lo`` cells/mm, ``fw["px<i>_conv"]`` at ``hi``; a pixel without
    both is left out.

    Returns
    -------
    list of dict
        ``pixel``, ``resolution_per_mm`` [lo, hi], ``peak_gain_dbi`` [lo, hi], ``change_db``,
        ``rel_centre_db`` [lo, hi] (full-wave gain minus the centre pixel's at the same resolution),
        ``rel_change_db``, ``beam_shift_deg`` (angle between the two runs' beam directions).
    """
    from pixel_array import beams

    out = []
    c_lo, c_hi = fw.get("px0"), fw.get("px0_conv")
    for i, r in enumerate(rows):
        a, b = fw.get(f"px{i}"), fw.get(f"px{i}_conv")
        if a is None or b is None:
            continue
        ua = beams.direction_from_azel(math.radians(a["peak_az_deg"]), math.radians(a["peak_el_deg"]))
        ub = beams.direction_from_azel(math.radians(b["peak_az_deg"]), math.radians(b["peak_el_deg"]))
        row = {"pixel": r["pixel"], "resolution_per_mm": [lo, hi],
               "peak_gain_dbi": [a["peak_directivity_dbi"], b["peak_directivity_dbi"]],
               "change_db": b["peak_directivity_dbi"] - a["peak_directivity_dbi"],
               "off_axis_deg": [a["peak_off_axis_deg"], b["peak_off_axis_deg"]],
               "beam_shift_deg": _angle_deg(ua, ub)}
        if c_lo is not None and c_hi is not None:
            rl = [a["peak_directivity_dbi"] - c_lo["peak_directivity_dbi"],
                  b["peak_directivity_dbi"] - c_hi["peak_directivity_dbi"]]
            row.update(rel_centre_db=rl, rel_change_db=rl[1] - rl[0])
        out.append(row)
    return out


def convergence_markdown(conv: list[dict]) -> str:
    """The per-pixel convergence check as a Markdown table."""
    if not conv:
        return ""
    lo, hi = conv[0]["resolution_per_mm"]
    lines = [f"| pixel | peak (dBi) at {lo:g} / {hi:g} cells/mm | change (dB) | relative to centre (dB) | "
             "change of relative (dB) | beam off axis (deg) | beam shift (deg) |", "|" + "---|" * 7]
    for c in conv:
        rel = (f"{c['rel_centre_db'][0]:+.2f} / {c['rel_centre_db'][1]:+.2f} | {c['rel_change_db']:+.2f}"
               if "rel_centre_db" in c else "— | —")
        lines.append(f"| {c['pixel']} | {c['peak_gain_dbi'][0]:.2f} / {c['peak_gain_dbi'][1]:.2f} | "
                     f"{c['change_db']:+.2f} | {rel} | {c['off_axis_deg'][0]:.1f} / {c['off_axis_deg'][1]:.1f} | "
                     f"{c['beam_shift_deg']:.2f} |")
    return "\n".join(lines)


COLUMNS = ("pixel", "x_mm", "y_mm", "multiplicity", "analytic_peak_gain_dbi", "fullwave_peak_gain_dbi",
           "delta_peak_gain_db", "analytic_az_deg", "analytic_el_deg", "fullwave_az_deg", "fullwave_el_deg",
           "beam_direction_error_deg", "analytic_boresight_gain_dbi", "fullwave_boresight_gain_dbi",
           "analytic_rel_centre_db", "fullwave_rel_centre_db", "delta_rel_centre_db", "analytic_centre_az_deg",
           "analytic_centre_el_deg", "fullwave_centre_az_deg", "fullwave_centre_el_deg", "beam_centre_error_deg")


def write_table(rows: list[dict], path: Path) -> Path:
    """The comparison as CSV (engineer units in the column names)."""
    with path.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for r in rows:
            w.writerow(["" if c not in r else r[c] if isinstance(r[c], str) else f"{r[c]:.4g}" for c in COLUMNS])
    return path


def markdown_table(rows: list[dict]) -> str:
    """The comparison as a Markdown table."""
    head = ("| pixel (orbit size) | x, y (mm) | analytic peak (dBi) | full-wave peak (dBi) | Δ (dB) | "
            "Δ relative to centre (dB) | analytic az/el (deg) | full-wave az/el (deg) | peak direction error (deg) | "
            "−3 dB beam centre error (deg) |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        rel = f"{r['delta_rel_centre_db']:+.2f}" if "delta_rel_centre_db" in r else "—"
        lines.append(f"| {r['pixel']} ({r['multiplicity']}) | {r['x_mm']:.4g}, {r['y_mm']:.4g} | "
                     f"{r['analytic_peak_gain_dbi']:.2f} | {r['fullwave_peak_gain_dbi']:.2f} | "
                     f"{r['delta_peak_gain_db']:+.2f} | {rel} | "
                     f"{r['analytic_az_deg']:.1f} / {r['analytic_el_deg']:.1f} | "
                     f"{r['fullwave_az_deg']:.1f} / {r['fullwave_el_deg']:.1f} | {r['beam_direction_error_deg']:.2f} | "
                     + (f"{r['beam_centre_error_deg']:.2f} |" if "beam_centre_error_deg" in r else "— |"))
    return "\n".join(lines)


def plot(model, rows: list[dict], fw: dict[str, dict], out_dir: Path) -> list[Path]:
    """Per pixel: the full-wave and analytic azimuth cut through the full-wave beam; and a summary."""
    import matplotlib.pyplot as plt

    from pixel_array import beams

    paths = []
    n = len(rows)
    if not n:
        return paths
    cols = min(n, 4)
    nr = int(math.ceil(n / cols))
    fig, axs = plt.subplots(nr, cols, figsize=(3.6 * cols, 3.0 * nr), squeeze=False)
    eta = float(model.patch_efficiency)
    for ax, (i, r) in zip(axs.flat, enumerate(rows)):
        z = R.load_pattern(fw[f"px{i}"]["npz"])
        a = z["cut_deg"]
        el = float(z["cut_az_el_deg"])
        u = beams.direction_from_azel(np.radians(a), math.radians(el))
        g = beams.pixel_gains_u(model, u)[:, _index(model, r)] / eta
        ax.plot(a, 10 * np.log10(np.maximum(z["cut_az"], 1e-6)), label="full-wave (Meep)")
        ax.plot(a, 10 * np.log10(np.maximum(g, 1e-6)), "--", label="analytic")
        ax.set_ylim(max(-10.0, min(ax.get_ylim()[0], 0.0)), None)
        ax.set_title(f"{r['pixel']} at ({r['x_mm']:.3g}, {r['y_mm']:.3g}) mm, el = {el:.1f}°", fontsize=9)
        ax.set_xlabel("azimuth (deg)")
        ax.set_ylabel("gain (dBi)")
        ax.grid(alpha=0.3)
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    axs.flat[0].legend(fontsize=7)
    fig.tight_layout()
    paths.append(out_dir / "fullwave-cuts.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.6))
    rad = [math.hypot(r["x_mm"], r["y_mm"]) for r in rows]
    a1.plot(rad, [r["analytic_peak_gain_dbi"] for r in rows], "o--", label="analytic")
    a1.plot(rad, [r["fullwave_peak_gain_dbi"] for r in rows], "s-", label="full-wave")
    a1.set_xlabel("pixel distance from axis (mm)")
    a1.set_ylabel("peak gain (dBi, lossless)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(rad, [r["analytic_off_axis_deg"] for r in rows], "o--", label="analytic")
    a2.plot(rad, [r["fullwave_off_axis_deg"] for r in rows], "s-", label="full-wave")
    a2.set_xlabel("pixel distance from axis (mm)")
    a2.set_ylabel("beam off-axis angle (deg)")
    a2.grid(alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "fullwave-summary.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)
    return paths


def _index(model, r: dict) -> int:
    return int(model.pixel_ids.index(r["pixel"]))


def reference(design, out_dir: str | Path, *, resolution_per_mm: float = 1.5,
              convergence_resolution_per_mm: float | None = None, scheduler: str | None = None,
              n_workers: int | None = None, python: str | None = None, holder: bool = True,
              feed_alone: bool = True, pixels: str = "all", convergence_pixels: str = "centre", progress=print,
              command_line: list[str] | None = None) -> dict[str, Any]:
    """Run the full-wave reference of a design and write the comparison into ``out_dir``.

    Parameters
    ----------
    design : tagdesign.design.Design
    out_dir : path
        New directory (or an earlier fullwave output): ``fullwave.json``, ``fullwave.csv``,
        ``fullwave.md``, ``fullwave-cuts.png``, ``fullwave-summary.png`` and ``runs/``.
    resolution_per_mm : float
        FDTD cells per mm.
    convergence_resolution_per_mm : float, optional
        Also run the centre pixel at this resolution and report the change (the convergence check).
    scheduler, n_workers, python
        See :func:`tagdesign.fullwave.run.run_cases`.
    holder : bool
        Model the printed holder (PLA-like ε = 2.7, tan δ = 0.01).
    feed_alone : bool
        Also run the feed on its board without the lens (its directivity vs the patch model's).
    pixels : {"all", "centre"}
        Every distinct pixel position, or only the centre one.
    convergence_pixels : {"centre", "all"}
        Which pixels the convergence check reruns at ``convergence_resolution_per_mm``; with "all" the
        report has each pixel's change of absolute and of centre-relative gain and of beam direction.
        Runs already in ``out_dir/runs`` with identical input are reused, so a finer check can be added
        to an earlier output without rerunning it.

    Returns
    -------
    dict
        The content of ``fullwave.json``.
    """
    from ..models import build_models

    version = R.meep_version(python)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from pixel_array import beams  # noqa: F401  (the analytic rows use it)

    models = build_models(design)
    geom, dist, pt = models.lens_geometry, models.board_distance_m, models.patch
    # the design's analytic model: every pixel's own spill-over, taper and Fresnel loss from the ray trace
    model = models.beam_model
    b = design.board
    board = {"width_m": b.width_m, "height_m": b.height_m, "thickness_m": b.thickness_m, "eps_r": b.substrate.eps_r}
    hold = R.holder_config(geom, dist, b.width_m, b.height_m) if holder else None
    distinct = R.distinct_positions(model.pixel_xy_m)
    if pixels == "centre":
        distinct = distinct[:1]
    rows = analytic_rows(model, distinct)
    f = design.tag.frequency_hz
    cases = {f"px{i}": R.case_config(geom, dist, (o["x_m"], o["y_m"]), f, pt, board, holder=hold,
                                     resolution_per_mm=resolution_per_mm) for i, o in enumerate(distinct)}
    if feed_alone:
        cases["feed"] = R.case_config(geom, dist, (0.0, 0.0), f, pt, board, holder=None, lens_present=False,
                                      resolution_per_mm=resolution_per_mm)
    if convergence_resolution_per_mm:
        for i, o in enumerate(distinct if convergence_pixels == "all" else distinct[:1]):
            cases[f"px{i}_conv"] = R.case_config(geom, dist, (o["x_m"], o["y_m"]), f, pt, board, holder=hold,
                                                 resolution_per_mm=convergence_resolution_per_mm)
    fw = R.run_cases(cases, out / "runs", scheduler=scheduler, n_workers=n_workers, python=python,
                     progress=progress)
    res = compare(model, fw, rows)
    doc: dict[str, Any] = {
        "command_line": command_line if command_line is not None else sys.argv,
        "meep_version": version, "design": design.name, "resolution_per_mm": resolution_per_mm,
        "frequency_hz": f, "holder": hold, "board_distance_mm": dist * 1e3,
        "compared": "analytic peak pixel gain / patch radiation efficiency vs full-wave peak directivity "
                    "(both lossless, relative to the feed's radiated power)",
        **res}
    if "feed" in fw:
        doc["feed_alone"] = {"fullwave_directivity_dbi": fw["feed"]["peak_directivity_dbi"],
                             "patch_model_directivity_dbi": _db(pt.directivity)}
    if "px0_conv" in fw:
        c = fw["px0_conv"]
        doc["convergence"] = {"resolution_per_mm": [resolution_per_mm, convergence_resolution_per_mm],
                              "peak_directivity_dbi": [fw["px0"]["peak_directivity_dbi"], c["peak_directivity_dbi"]],
                              "peak_off_axis_deg": [fw["px0"]["peak_off_axis_deg"], c["peak_off_axis_deg"]],
                              "delta_db": c["peak_directivity_dbi"] - fw["px0"]["peak_directivity_dbi"],
                              "pixels": convergence_rows(model, fw, rows, resolution_per_mm,
                                                         convergence_resolution_per_mm)}
    doc["runs"] = {k: {kk: v[kk] for kk in ("peak_directivity_dbi", "peak_az_deg", "peak_el_deg",
                                             "boresight_directivity_dbi", "time_total_s", "cells",
                                             "resolution_per_mm")} for k, v in fw.items()}
    (out / MARKER).write_text(json.dumps(doc, indent=1), encoding="utf-8")
    write_table(res["rows"], out / "fullwave.csv")
    md = markdown_table(res["rows"]) + "\n"
    if "convergence" in doc and doc["convergence"]["pixels"]:
        md += "\nConvergence check:\n\n" + convergence_markdown(doc["convergence"]["pixels"]) + "\n"
    (out / "fullwave.md").write_text(md, encoding="utf-8")
    plot(model, res["rows"], fw, out)
    return doc
