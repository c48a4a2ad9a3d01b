# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 02 · Field of view against pixel count and pitch
#
# Every pixel is one FET switch, two vias and a patch: cost, power and board area. The lens
# turns each pixel into a beam; the tag's pattern is the squared sum of those beams (paper,
# section 4.2), so the questions are how wide the pixels' beams reach (coverage), how deep the
# pattern dips between neighbouring beams (overlap level, minimum gain) and how many pixels
# that takes. This notebook sweeps pixel count and pitch for the default lens and a smaller one,
# picks a design by a stated rule and compares it with the paper's choice of 29 pixels on a
# 7.35 mm grid.

# %%
# %matplotlib inline
import warnings

import numpy as np
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

np.set_printoptions(precision=4, suppress=True)

import math
from dataclasses import replace

# Angular sampling. These keep the notebook quick; for the resolution of `tagdesign build` set
# SWEEP_STEP_DEG = 0.5 and PATTERN_STEP_DEG = 1.0 (the full 2D figures then take about four
# times as long).
SWEEP_STEP_DEG = 1.0    # azimuth step of the sweep (deg)
PATTERN_STEP_DEG = 2.0  # grid step of the full 2D patterns (deg); their cuts use half of it

# %% [markdown]
# ## 1. The sweep
#
# `default_sweep_spec` is the sweep `tagdesign build` runs around a design (its lens, its board
# distance as a fraction of F, its patch); we narrow it to the design's focal length at two
# apertures (the design's and 60 % of it), four pitches and every ring-complete pixel count up
# to 69, sampled every `SWEEP_STEP_DEG` in azimuth. Each lens is ray-traced once along a radius; every
# design point is then evaluated analytically.

# %%
from tagdesign.design import load_design
from tagdesign.report import table
from tagdesign.models import default_sweep_spec
from pixel_array.grid import ring_counts
from pixel_array.sweep import run_sweep

design = load_design()
d_design = design.lens.aperture_m * 1e3
apertures_mm = (round(0.6 * d_design), d_design)
spec = default_sweep_spec(design)
spec = replace(spec, pitches_m=(3.675e-3, 5.5e-3, 7.35e-3, 9.2e-3), pixel_counts=tuple(ring_counts(69)),
               focal_lengths_m=(design.lens.focal_length_m,), apertures_m=tuple(a * 1e-3 for a in apertures_mm),
               az_step_rad=math.radians(SWEEP_STEP_DEG))
result = run_sweep(spec)
c = result.columns
valid = c["valid"].astype(bool)
pitches = sorted(set(c["pitch_mm"]))
print(f"F = {design.lens.focal_length_m * 1e3:g} mm, apertures {apertures_mm} mm, board at "
      f"{spec.board_distance_ratio:.3f} F; {result.n_points} design points ({int(valid.sum())} buildable), "
      f"{result.timings_s['lens_tables']:.2f} s of ray tracing + {result.timings_s['evaluate']:.2f} s of evaluation; "
      f"coverage = contiguous width within {spec.drop_db:g} dB of the peak")

# %% [markdown]
# Coverage, overlap and minimum gain against pixel count, one line per pitch. The overlap level is
# where the central pixel's beam meets its neighbour's, relative to the beam peak (0 dB: the
# beams are wider than their spacing); the minimum gain is the lowest point of the tag pattern
# across the field the beams span.

# %%
panels = (("field_of_view_deg", f"coverage within {spec.drop_db:g} dB (deg)"),
          ("overlap_level_db", "overlap level (dB)"),
          ("min_gain_in_field_dbi", "minimum gain in the field (dBi)"),
          ("peak_gain_dbi", "peak gain (dBi)"))
for d_mm in apertures_mm:
    fig, axs = plt.subplots(1, 4, figsize=(15, 3.4))
    for ax, (key, label) in zip(axs, panels):
        for p_mm, col in zip(pitches, ("C0", "C1", "C2", "C3")):
            sel = np.isclose(c["pitch_mm"], p_mm) & np.isclose(c["aperture_mm"], d_mm) & valid
            ax.plot(c["pixel_count"][sel], c[key][sel], "o-", ms=3, color=col, label=f"{p_mm:.4g} mm")
        ax.axvline(29, color="k", lw=0.6, ls=":")
        ax.set_xlabel("pixel count (= switches)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axs[0].legend(title="pitch", fontsize=7)
    fig.suptitle(f"F = {design.lens.focal_length_m * 1e3:g} mm {design.lens.material.name} lens, D = {d_mm:g} mm "
                 "(dotted: the paper's 29 pixels)")
    fig.tight_layout()
    plt.show()

# %% [markdown]
# A wider lens makes narrower, higher beams; the closer the pixels, the closer their beams and the
# higher the level where neighbours cross. The overlap level of the central pixel and its
# neighbour, per pitch and aperture (the paper: halving the pitch from 7.35 to 3.675 mm improves
# the overlap by about 3 dB):

# %%
rows = []
for p_mm in pitches:
    row = [p_mm]
    for d_mm in apertures_mm:
        sel = np.isclose(c["pitch_mm"], p_mm) & np.isclose(c["aperture_mm"], d_mm) & (c["pixel_count"] > 1) & valid
        row.append(np.nanmedian(c["overlap_level_db"][sel]))
    rows.append(row)
display(Markdown(table(rows, header=("pitch (mm)",) + tuple(f"overlap, D = {d:g} mm (dB)" for d in apertures_mm))))
half = {d: rows[pitches.index(3.675)][k + 1] - rows[pitches.index(7.35)][k + 1] for k, d in enumerate(apertures_mm)}
print("halving the pitch 7.35 -> 3.675 mm improves the overlap by",
      ", ".join(f"{v:+.2f} dB (D = {d:g} mm)" for d, v in half.items()))
assert all(v > 0 for v in half.values()), "closer pixels should cross higher: the text no longer matches the toolkit"

# %% [markdown]
# Coverage is mostly a matter of how far out the pixels go: plotted against the array radius
# (centre to outermost pixel) instead of the pixel count, compare how close the pitches come.

# %%
fig, ax = plt.subplots(figsize=(7, 4))
for p_mm, col in zip(pitches, ("C0", "C1", "C2", "C3")):
    sel = np.isclose(c["pitch_mm"], p_mm) & np.isclose(c["aperture_mm"], d_design) & valid
    ax.plot(c["extent_mm"][sel], c["field_of_view_deg"][sel], "o-", ms=3, color=col, label=f"pitch {p_mm:.4g} mm")
ax.set_xlabel("array radius, centre to outermost pixel (mm)")
ax.set_ylabel(f"coverage within {spec.drop_db:g} dB (deg)")
ax.set_title(f"D = {d_design:g} mm")
ax.grid(alpha=0.3)
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## 2. Pick a design
#
# A rule an engineer might use, on the design's lens: reach at least 85° of coverage (the paper
# claims ~100°; with each pixel's own spill-over from the ray trace, docs/lens.md, and the beam
# directions corrected to the full-wave solver's, docs/fullwave.md, the paper's own tag comes out
# about ten degrees short of that) with the pattern never more than 3 dB below its peak
# inside the field, with the fewest switches; among equal counts, the higher minimum gain.

# %%
target_fov_deg, max_ripple_db = 85.0, 3.0
ok = (valid & np.isclose(c["aperture_mm"], d_design)
      & (c["field_of_view_deg"] >= target_fov_deg) & (c["ripple_db"] <= max_ripple_db))
idx = np.flatnonzero(ok)
best = idx[np.lexsort((-c["min_gain_in_field_dbi"][idx], c["pixel_count"][idx]))[0]]
paper = np.flatnonzero(np.isclose(c["pitch_mm"], 7.35) & (c["pixel_count"] == 29) & np.isclose(c["aperture_mm"], d_design))[0]
cols = ("pitch_mm", "pixel_count", "extent_mm", "field_of_view_deg", "overlap_level_db",
        "min_gain_in_field_dbi", "ripple_db", "peak_gain_dbi")
display(Markdown(table([["pick"] + [c[k][best] for k in cols], ["paper"] + [c[k][paper] for k in cols]],
                       header=("", "pitch (mm)", "pixels", "radius (mm)", "coverage (deg)", "overlap (dB)",
                               "min gain (dBi)", "ripple (dB)", "peak (dBi)"))))
pick_pitch_mm, pick_count = float(c["pitch_mm"][best]), int(c["pixel_count"][best])
print(f"{int(ok.sum())} of {int((valid & np.isclose(c['aperture_mm'], d_design)).sum())} design points meet the rule; "
      f"the pick: {pick_count} pixels on {pick_pitch_mm:g} mm"
      + (" - the paper's choice" if best == paper else ""))

# %% [markdown]
# ## 3. In full 2D: the pick, the paper's 29 pixels, and half the pitch
#
# The sweep evaluates the azimuth cut only. We build the full beam model (every pixel's
# ray-traced beam, the patch's illumination of the lens, spill-over) for the pick, the paper's
# choice and the paper's what-if — half the pitch over the same radius (four times the pixels) —
# and compute the 2D figures: coverage in both cuts, the solid angle within 6 dB, the worst overlap between
# any two neighbours.

# %%
import tomllib
from tagdesign.design import default_design_text, parse_design
from tagdesign.models import build_models
from pixel_array import beams

def with_array(pitch_mm, pixel_count):
    data = tomllib.loads(default_design_text())
    data["array"].update(pitch_mm=pitch_mm, pixel_count=pixel_count)
    return parse_design(data)

# the grid points of half the pitch inside the paper array's radius (the sweep's extent_mm)
k = np.arange(-100, 101)
n_half = int(np.count_nonzero(np.hypot(*np.meshgrid(k, k)) * 3.675 <= c["extent_mm"][paper] + 1e-6))
candidates = {"paper: 29 px at 7.35 mm": with_array(7.35, 29),
              f"half pitch: {n_half} px at 3.675 mm": with_array(3.675, n_half)}
if best != paper:
    candidates = {f"pick: {pick_count} px at {pick_pitch_mm:.4g} mm": with_array(pick_pitch_mm, pick_count), **candidates}
models, rows = {}, []
for label, d in candidates.items():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # e.g. an incomplete outer ring
        ab = build_models(d)
    m = beams.pattern_metrics(ab.beam_model, d.array.pitch_m, drop_db=6.0, step_rad=math.radians(PATTERN_STEP_DEG))
    models[label] = ab.beam_model
    rows.append([label, m.peak_gain_dbi, math.degrees(m.coverage_az_rad), math.degrees(m.coverage_el_rad),
                 m.coverage_solid_angle_sr, m.overlap_db, m.overlap_worst_db, m.min_gain_in_field_dbi,
                 ab.grid.n_pixels])
display(Markdown(table(rows, header=("design", "peak (dBi)", "coverage az (deg)", "coverage el (deg)",
                                     "solid angle (sr)", "overlap (dB)", "worst overlap (dB)",
                                     "min gain (dBi)", "switches"))))

# %%
fig, axs = plt.subplots(1, 1 + len(models), figsize=(5 * (1 + len(models)), 4.2))
for label, model in models.items():
    a, az_cut, el_cut = beams.cuts(model, step_rad=math.radians(PATTERN_STEP_DEG / 2))
    axs[0].plot(np.degrees(a), beams.to_db(az_cut), label=label)
axs[0].set_xlabel("azimuth (deg), el = 0")
axs[0].set_ylabel("tag gain (dBi)")
axs[0].grid(alpha=0.3)
axs[0].legend(fontsize=8)
for ax, (label, model) in zip(axs[1:], models.items()):
    az, el, g = beams.grid_2d(model, step_rad=math.radians(PATTERN_STEP_DEG))
    g_db = beams.to_db(g)
    im = ax.pcolormesh(np.degrees(az), np.degrees(el), g_db, vmin=np.nanmax(g_db) - 20, vmax=np.nanmax(g_db),
                       shading="auto")
    ax.contour(np.degrees(az), np.degrees(el), g_db, levels=[np.nanmax(g_db) - 6], colors="w", linewidths=1)
    ax.set_aspect("equal")
    ax.set_title(label + " (white: -6 dB)", fontsize=9)
    ax.set_xlabel("azimuth (deg)")
    ax.set_ylabel("elevation (deg)")
    fig.colorbar(im, ax=ax, label="dBi")
fig.tight_layout()
plt.show()

# %% [markdown]
# ## What to take away
#
# * Coverage follows the array radius and the lens's pixel-to-beam mapping; the pitch then sets
#   how many switches fill that radius and how deeply the pattern dips between beams.
# * The paper's 29 pixels on 7.35 mm fill a disc of three pitches' radius (its radius column in
#   the pick table); compare its rows with the pick and with the half-pitch array above (four
#   times the switches).
# * Rerun the sweep with other `apertures_m` and `focal_lengths_m`; lenses that cannot be built
#   (total internal reflection, a negative edge thickness, an impossible focal length) come back
#   with `valid = False`.
# * The same sweep from the command line:
#   `tagdesign sweep --out sweep/ --pitch-mm 3.675,5.5,7.35,9.2 --pixel-counts 1:69:15`
#   (writes `sweep.csv` and plots).
