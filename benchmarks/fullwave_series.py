"""Resolution series of the Meep full-wave reference per pixel: the campaign behind docs/fullwave.md.

Run from the repository root (Meep for the system Python: apt-get install -y python3-meep python3-matplotlib):

    python benchmarks/fullwave_series.py --out DIR --resolutions 1.5 2.0 2.5 --pixels 0 1 3 6 [--workers 2]

Every (pixel, resolution) is one Meep run of the design's lens + board (no holder) with the feed at
that distinct pixel position (:func:`tagdesign.fullwave.run.distinct_positions`, index 0 = centre).
Runs already in ``DIR/runs`` with identical input are reused (e.g. those of an earlier
``tagdesign fullwave --out DIR``), so the series can be extended one resolution at a time. Prints,
per pixel and resolution, the full-wave peak directivity, analytic minus full-wave, the change from
the previous resolution, and the -3 dB beam-centre error; with three or more resolutions, a
geometric (Richardson) extrapolation of the last three peak figures where they converge
monotonically. Writes ``DIR/series.json`` (``--name``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))


def extrapolate(values: list[float]) -> float | None:
    """Geometric-series limit of the last three values (Aitken's Δ²), None unless they converge monotonically.

    For f1, f2, f3 with steps d1 = f2 − f1, d2 = f3 − f2 of one sign and |d2| < |d1|, the limit of a
    series whose steps shrink by the ratio d2/d1 each time is f3 + d2² / (d1 − d2).
    """
    if len(values) < 3:
        return None
    f1, f2, f3 = values[-3:]
    d1, d2 = f2 - f1, f3 - f2
    if d1 == 0 or d1 * d2 <= 0 or abs(d2) >= abs(d1):
        return None
    return f3 + d2 * d2 / (d1 - d2)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="output directory (its runs/ are reused)")
    ap.add_argument("--design", type=Path, default=None, help="design file (default: the built-in DragonFly design)")
    ap.add_argument("--resolutions", type=float, nargs="+", default=[1.5, 2.0], help="cells per mm")
    ap.add_argument("--pixels", type=int, nargs="+", default=None, help="distinct-pixel indices (default all)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--name", default="series", help="the JSON's name in DIR (default series -> series.json)")
    a = ap.parse_args(argv)

    from tagdesign.design import load_design
    from tagdesign.fullwave import compare as C
    from tagdesign.fullwave import run as R
    from tagdesign.models import build_models

    d = load_design(a.design)
    models = build_models(d)
    model, geom, dist, pt = models.beam_model, models.lens_geometry, models.board_distance_m, models.patch
    b = d.board
    board = {"width_m": b.width_m, "height_m": b.height_m, "thickness_m": b.thickness_m, "eps_r": b.substrate.eps_r}
    distinct = R.distinct_positions(model.pixel_xy_m)
    rows = C.analytic_rows(model, distinct)
    pix = a.pixels if a.pixels is not None else list(range(len(distinct)))
    res_list = sorted(a.resolutions)
    cases = {f"px{i}_r{r:g}": R.case_config(geom, dist, (distinct[i]["x_m"], distinct[i]["y_m"]), d.tag.frequency_hz,
                                            pt, board, holder=None, resolution_per_mm=r)
             for r in res_list for i in pix if 0 <= i < len(distinct)}
    fw = R.run_cases(cases, a.out / "runs", n_workers=a.workers,
                     progress=lambda s: print(s, file=sys.stderr, flush=True))
    out: dict = {"design": d.name, "resolutions_per_mm": res_list, "pixels": []}
    print(f"{d.name}: analytic (lossless) vs Meep per pixel and resolution (no holder)")
    print("| pixel | x, y (mm) | cells/mm | full-wave peak (dBi) | change (dB) | analytic − full-wave (dB) | "
          "beam-centre error (deg) |")
    print("|---|---|---|---|---|---|---|")
    for i in pix:
        r0 = rows[i]
        series = []
        for r in res_list:
            f = fw[f"px{i}_r{r:g}"]
            cmp = C.compare(model, {"px0": f}, [r0])["rows"][0]
            series.append({"resolution_per_mm": r, "peak_dbi": f["peak_directivity_dbi"],
                           "delta_db": cmp["delta_peak_gain_db"], "peak_direction_error_deg": cmp["beam_direction_error_deg"],
                           "beam_centre_error_deg": cmp.get("beam_centre_error_deg", math.nan),
                           "fullwave_centre_az_el_deg": [cmp.get("fullwave_centre_az_deg"), cmp.get("fullwave_centre_el_deg")],
                           "time_total_s": f.get("time_total_s")})
        lim = extrapolate([s["peak_dbi"] for s in series])
        prev = None
        for s in series:
            ch = "—" if prev is None else f"{s['peak_dbi'] - prev:+.2f}"
            prev = s["peak_dbi"]
            print(f"| {r0['pixel']} | {r0['x_mm']:.4g}, {r0['y_mm']:.4g} | {s['resolution_per_mm']:g} | {s['peak_dbi']:.2f} | "
                  f"{ch} | {s['delta_db']:+.2f} | {s['beam_centre_error_deg']:.2f} |")
        if lim is not None:
            print(f"| {r0['pixel']} | | limit | {lim:.2f} | | {r0['analytic_peak_gain_dbi'] - lim:+.2f} | |")
        last = C.compare(model, {"px0": fw[f"px{i}_r{res_list[-1]:g}"]}, [r0])["rows"][0]
        out["pixels"].append({"pixel": r0["pixel"], "x_mm": r0["x_mm"], "y_mm": r0["y_mm"],
                              "analytic_peak_dbi": r0["analytic_peak_gain_dbi"],
                              "analytic_centre_az_el_deg": [last.get("analytic_centre_az_deg"),
                                                            last.get("analytic_centre_el_deg")],
                              "series": series, "extrapolated_peak_dbi": lim})
    (a.out / f"{a.name}.json").write_text(json.dumps(out, indent=1), encoding="utf-8")
    print(f"wrote {a.out / (a.name + '.json')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
