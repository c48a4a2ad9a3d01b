"""Write the workflow notebooks (``notebooks/*.ipynb``) from the cell sources below.

Run from the repository root: ``python notebooks/make_notebooks.py`` (all) or with notebook
stems as arguments. The notebooks are written WITHOUT outputs (``execution_count`` null,
``outputs`` []); ``tests/test_notebooks.py`` executes them. Edit the cells here, not in the
.ipynb files, so that the notebooks stay reproducible.
"""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import nbformat

HERE = Path(__file__).resolve().parent

# The first code cell of every notebook: inline plots, the headless 3D renderer, a figure helper.
SETUP = '''\
%matplotlib inline
import warnings
import tempfile
from pathlib import Path

import numpy as np
import matplotlib.pyplot as plt
from IPython.display import Image, Markdown, display

def show(fig):
    """Show a matplotlib figure inline and release it.

    (The toolkit's own plot writers save PNGs with matplotlib's Agg backend, which turns off the
    automatic inline display; displaying explicitly works either way.)
    """
    display(fig)
    plt.close(fig)

np.set_printoptions(precision=4, suppress=True)
'''


def md(text: str):
    return nbformat.v4.new_markdown_cell(textwrap.dedent(text).strip("\n"))


def code(text: str):
    return nbformat.v4.new_code_cell(textwrap.dedent(text).strip("\n"))


def setup_code(text: str):
    """The notebook's first code cell: SETUP followed by the notebook's own lines."""
    return nbformat.v4.new_code_cell(SETUP + "\n" + textwrap.dedent(text).strip("\n"))


# ---------------------------------------------------------------------------------------------
# 01 - design and export
# ---------------------------------------------------------------------------------------------
def nb01():
    return [
        md("""
        # 01 · Design a tag's lens and export it for machining

        A DragonFly tag is a dielectric lens over a grid of switched patch antennas ("pixels"): the
        lens maps each pixel to one beam, so the tag as a whole retro-reflects over a wide field of
        view (paper, section 4.1). This notebook takes the built-in design (the paper's 24 GHz tag),
        changes the lens focal length and the pixel pitch, checks the result with the ray trace,
        renders the lens in its holder and writes STEP/STL files a machinist can use.

        Everything the toolkit computes is SI inside (m, Hz, rad); the design file and the CAD
        are in millimetres, with the unit in each key's name.
        """),
        setup_code('''
        out = Path(tempfile.mkdtemp(prefix="tagdesign-nb01-"))  # everything this notebook writes
        print("output directory:", out)
        '''),
        md("""
        ## 1. The default design

        `tagdesign init my-tag.toml` writes the same commented file that `default_design_text()`
        returns. `load_design` validates every key and converts to SI.
        """),
        code('''
        from tagdesign.design import default_design_text, load_design
        from tagdesign.errors import DesignError
        from tagdesign.figures import derived_figures
        from tagdesign.report import table

        path = out / "my-tag.toml"
        path.write_text(default_design_text(), encoding="utf-8")
        base = load_design(path)
        print(f"{base.name}: {base.lens.material.name} lens, F = {base.lens.focal_length_m * 1e3:g} mm, "
              f"D = {base.lens.aperture_m * 1e3:g} mm; {base.array.pixel_count} pixels on a "
              f"{base.array.pitch_m * 1e3:g} mm grid, board {base.array.distance_m * 1e3:g} mm behind the lens")
        fig = derived_figures(base)
        display(Markdown(table(fig["lens"] + fig["array"])))
        '''),
        md("""
        ## 2. Change the focal length and the pitch

        We edit the design file the way you would in an editor: one key per line, comments kept.
        Three variants, relative to the default:

        * **default** — the paper's tag as the toolkit reads it (`docs/lens.md`): the lens's focal
          length F (what F means is set by `radius_from`), 29 pixels on a 7.35 mm grid, the board
          `distance_mm` behind the lens's back vertex;
        * **longer F** (+15 %) — weaker surfaces (a larger radius R): a thinner, lighter lens. The board
          stays where it was, so the pixels move relative to the focus;
        * **longer F, wider pitch** (+15 % each) — the pixels spread out, and so do their beams.
        """),
        code('''
        import re

        def set_key(text, key, value):
            """Replace the value of `key = ...` in a design file's text, keeping its comment."""
            new, n = re.subn(rf"(?m)^({re.escape(key)}\\s*=\\s*)([^#\\n]*?)(\\s*(#.*)?)$",
                             lambda m: f"{m.group(1)}{value}{m.group(3)}", text)
            assert n == 1, f"{key} found {n} times"
            return new

        def variant(name, **keys):
            text = set_key(default_design_text(), "name", f'"{name}"')
            for k, v in keys.items():
                text = set_key(text, k, v)
            p = out / f"{name}.toml"
            p.write_text(text, encoding="utf-8")
            return load_design(p)

        f_long = round(base.lens.focal_length_m * 1e3 * 1.15, 1)   # mm, as in the file
        p_wide = round(base.array.pitch_m * 1e3 * 1.15, 2)
        designs = {
            f"default: F {base.lens.focal_length_m * 1e3:g} mm, pitch {base.array.pitch_m * 1e3:g} mm": base,
            f"F {f_long:g} mm": variant("longer-f", focal_length_mm=f_long),
            f"F {f_long:g} mm, pitch {p_wide:g} mm": variant("longer-f-wider-pitch", focal_length_mm=f_long, pitch_mm=p_wide),
        }
        text = (out / "longer-f-wider-pitch.toml").read_text()
        print("\\n".join(l for l in text.splitlines() if l.startswith(("focal_length_mm", "pitch_mm", "distance_mm", "radius_from"))))
        '''),
        md("""
        A value outside its physical range stops with one message naming the file, the key, the value
        and what is allowed — nothing is silently clipped:
        """),
        code('''
        try:
            variant("bad", pitch_mm=-7.35)
        except DesignError as e:
            print("DesignError:", e)
        '''),
        md("""
        ## 3. The lens of each variant

        `geometry_for` applies the design's radius rule (thick lens, both surfaces of radius R);
        `pixel_points_for` lays out the pixels (the `pixel_count` grid points nearest the centre);
        `pixel_beam_map` traces every pixel through the lens and finds its far-field beam peak,
        its Strehl ratio and how much of it gets through (outer pixels lose some rays to total
        internal reflection).
        """),
        code('''
        import math
        from tagdesign.steps.lens import board_distance_for, geometry_for, pixel_points_for
        from lens.equations import field_of_view_rad
        from lens.materials import mass_kg
        from lens.raytrace import focal_surface, pixel_beam_map

        lenses = {}
        rows = []
        for label, d in designs.items():
            geom = geometry_for(d)
            dist = board_distance_for(d, geom)
            xy = pixel_points_for(d, geom, dist)
            beams = pixel_beam_map(geom, xy, dist)
            lenses[label] = (d, geom, dist, beams)
            span = 2 * np.max(np.hypot(xy[:, 0], xy[:, 1]))
            rows.append([label, geom.radius_m * 1e3, geom.center_thickness_m * 1e3, geom.back_focal_distance_m * 1e3,
                         span * 1e3, math.degrees(field_of_view_rad(geom.focal_length_design_m, span)),
                         math.degrees(field_of_view_rad(dist, span)),
                         math.degrees(2 * beams.off_axis_rad.max()), beams.efficiency.mean(), beams.efficiency.min(),
                         mass_kg(d.lens.material, geom.volume_m3) * 1e3])
        display(Markdown(table(rows, header=("variant", "R (mm)", "t_c (mm)", "BFD (mm)", "span h (mm)",
                                             "FOV eq. 12, F (deg)", "FOV eq. 12, board distance (deg)",
                                             "FOV traced (deg)", "eff. mean", "eff. min",
                                             "mass (g)"))))
        '''),
        md("""
        Eq. 12 is 2 atan(h/2F), shown with the design F and with the board distance in place of F
        (the paper's reading for a board inside the focus, see `docs/lens.md`); "FOV traced" is the angle between the
        ray-traced beam peaks of the two outermost pixels. The tag's coverage is that plus the width
        of the outer beams (notebook 02). The efficiency is each pixel's Strehl ratio times the
        fraction of its rays that get through the lens. The beam directions of every pixel, as seen
        from the front of the tag (a pixel at +x looks towards −x):
        """),
        code('''
        fig, ax = plt.subplots(figsize=(6.5, 5.5))
        for (label, (d, geom, dist, beams)), m in zip(lenses.items(), "os^"):
            sc = ax.scatter(np.degrees(beams.azimuth_rad), np.degrees(beams.elevation_rad), c=beams.efficiency,
                            vmin=0.6, vmax=1.0, marker=m, s=45, label=label, edgecolors="k", linewidths=0.3)
        fig.colorbar(sc, ax=ax, label="focusing efficiency (Strehl x transmitted fraction)")
        ax.set_xlabel("beam azimuth (deg)")
        ax.set_ylabel("beam elevation (deg)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
        ax.set_title("pixel beam directions, TAG frame")
        show(fig)
        '''),
        md("""
        ## 4. The ray trace of the chosen lens

        We carry the **longer F, wider pitch** variant forward (compare its row in the table above with
        the default's: thickness, mass, field and efficiency). The toolkit's ray-trace figure shows
        plane waves through both surfaces with the focal surface, the pixel → beam map, and the
        efficiency and defocus per pixel.
        """),
        code('''
        from lens import plots

        d, geom, dist, beams = list(lenses.values())[-1]
        fs = focal_surface(geom)
        png = plots.raytrace_plot(geom, dist, beams, fs, out / "raytrace.png",
                                  title=f"PTFE lens R = {geom.radius_m * 1e3:.4g} mm, D = {geom.aperture_m * 1e3:.4g} mm, "
                                        f"board {dist * 1e3:.4g} mm behind the back vertex")
        display(Image(filename=str(png)))
        print(f"on-axis best focus {fs.focus_distance_m[0] * 1e3:.2f} mm behind the back vertex, "
              f"largest pixel defocus {np.max(np.abs(beams.defocus_m)) * 1e3:.2f} mm, "
              f"smallest Strehl ratio {beams.strehl.min():.3f}")
        '''),
        md("""
        At 24 GHz the lens is only a few wavelengths across (D/λ in the first table), so geometric
        blur of millimetres matters much less than it would in optics: the Strehl ratio measures how
        close to a plane wave each pixel's exit wavefront is, and the transmitted fraction what total
        internal reflection at the lens's outer zone costs the outer pixels.

        ## 5. CAD: lens, holder (and clamp ring)

        The solids are in millimetres in the TAG frame (origin where the optical axis meets the
        patch plane, +z out of the tag). The holder is a spacer with the board's outline and its
        four M2.5 mounting holes; it fixes the lens's back vertex `distance_mm` above the patches. A
        lens with a flat rim (`rim_mm > 0`) is held by a clamp ring; without one it is bonded into
        the holder's pocket.
        """),
        code('''
        from lens import cad

        hp = cad.holder_params(geom, dist, d.board.width_m, d.board.height_m)
        parts = {"lens": cad.lens_from_geometry(geom, dist), "holder": cad.holder_solid(hp)}
        ring = cad.clamp_ring_solid(hp)
        if ring is not None:
            parts["clamp_ring"] = ring

        cad_dir = out / "cad"
        cad_dir.mkdir()
        stls = {}
        for name, solid in parts.items():
            cad.export_step(solid, cad_dir / f"{name}.step")
            stls[name] = cad.export_stl(solid, cad_dir / f"{name}.stl", tolerance_mm=0.02, angular_tolerance_rad=0.1)
        cad.export_step(cad.tag_assembly(geom, dist, d.board.width_m, d.board.height_m), cad_dir / "assembly.step")
        for f in sorted(cad_dir.iterdir()):
            print(f"{f.name:20s} {f.stat().st_size / 1024:8.1f} kB")
        holes = cad.mounting_hole_positions(d.board.width_m, d.board.height_m) * 1e3
        print("mounting holes (mm):", holes.round(2).tolist(), f"diameter {cad.MOUNTING_HOLE_DIAMETER_M * 1e3:g} mm")
        '''),
        md("""
        Before sending files out, check them: the STEP header must state millimetres, and each
        STL must be a closed mesh whose volume matches the lens formula.
        """),
        code('''
        import trimesh

        header = (cad_dir / "lens.step").read_text(errors="replace")
        print("STEP unit:", "millimetre" if "SI_UNIT(.MILLI.,.METRE.)" in header else "NOT MM - check the exporter")
        mesh = trimesh.load(cad_dir / "lens.stl")
        print(f"lens STL: watertight {mesh.is_watertight}, volume {mesh.volume:.1f} mm^3 "
              f"vs {geom.volume_m3 * 1e9:.1f} mm^3 from the lens geometry "
              f"({(mesh.volume / (geom.volume_m3 * 1e9) - 1) * 100:+.2f} % from tessellation)")
        for name in ("holder", "clamp_ring"):
            if name in stls:
                m = trimesh.load(stls[name])
                print(f"{name} STL: watertight {m.is_watertight}, bounding box {m.extents.round(2)} mm")
        '''),
        md("""
        ## 6. The 3D render

        An off-screen pyvista render (no display needed) of the parts on the board: outside view
        and a section through the axis.
        """),
        code('''
        png = plots.render_tag(stls, out / "render.png", board_size_mm=(d.board.width_m * 1e3, d.board.height_m * 1e3),
                               window_size=(1400, 700))
        display(Image(filename=str(png)))
        '''),
        md("""
        ## From the command line

        The same design file builds everything (lens, array, board, oscillator, reports) in one go:

        ```sh
        tagdesign check longer-f-wider-pitch.toml
        tagdesign build longer-f-wider-pitch.toml --out build/
        ```

        The lens step writes `build/lens/*.step`, `*.stl`, `raytrace.png` and `render.png`, and its
        figures go to `build/summary.json` under `"lens"`. See `docs/lens.md` for the conventions
        (which F, which span h, why the default board sits inside the focus) and the numbers of the
        default design.
        """),
    ]


# ---------------------------------------------------------------------------------------------
# 04 - oscillators and frequency plan
# ---------------------------------------------------------------------------------------------
def nb04():
    return [
        md("""
        # 04 · Set a tag's oscillator and plan a fleet

        Each DragonFly tag is identified by its modulation frequency f_m: an LTC6906 oscillator
        toggles the pixels' FET switches, so the radar sees the tag as two peaks at f_m ± f_B in
        the IF spectrum, away from the static clutter near DC (paper, sections 3 and 5). This
        notebook picks the LTC6906's resistor and divider for one tag, works out how far its
        frequency can wander, checks the radar's limits, plans collision-free frequencies for a
        fleet, and looks at a simulated IF spectrum with the tags' harmonics.
        """),
        setup_code('''
        out = Path(tempfile.mkdtemp(prefix="tagdesign-nb04-"))
        '''),
        md("""
        ## 1. One tag: R_SET and the divider

        f_OUT = (1 MHz / N) · (100 kΩ / R_SET) with N = 1, 3 or 10 set by the DIV pin. The default
        `prefer="power"` takes the smallest N whose error is within the resistor series' own
        quantization, because the master oscillator — and its current — runs at N · f_OUT.
        The paper runs the part from 1.8 V, below the datasheet's 2.25 V minimum: the toolkit says so
        (the warning below) and keeps the datasheet window, so measure real tags.
        """),
        code('''
        from tagdesign.design import load_design
        from firmware_config import ltc6906
        from tagdesign.report import table

        design = load_design()
        osc = design.oscillator
        tol = ltc6906.Tolerances(resistor_tolerance=osc.resistor_tolerance, resistor_tcr_per_c=osc.resistor_tcr_per_c,
                                 temp_min_c=osc.temp_min_c, temp_max_c=osc.temp_max_c,
                                 extra_tolerance=osc.extra_tolerance)
        s = ltc6906.choose_setting(design.tag.f_mod_hz, series=osc.resistor_series, supply_v=osc.supply_v, tolerances=tol)
        s_err = ltc6906.choose_setting(design.tag.f_mod_hz, series=osc.resistor_series, supply_v=osc.supply_v,
                                       tolerances=tol, prefer="error", warn=False)
        rows = []
        for label, x in (("prefer power (default)", s), ("prefer error", s_err)):
            rows.append([label, x.divider_n, x.div_pin, ltc6906.format_ohms(x.r_set_ohm), x.achieved_hz / 1e3,
                         x.error * 100, f"{x.window_hz[0] / 1e3:.2f}-{x.window_hz[1] / 1e3:.2f}",
                         x.supply_current_a * 1e6])
        display(Markdown(table(rows, header=("choice", "N", "DIV pin", "R_SET", "f_m (kHz)", "error (%)",
                                             "worst-case window (kHz)", "current (uA)"))))
        print("window contributions (%):", {k: round(v * 100, 3) for k, v in s.tolerance_breakdown.items()})
        '''),
        md("""
        Where the standard values fall: every E96 resistor between 100 kΩ and 1 MΩ gives one
        frequency per divider. The gaps between neighbouring values are the quantization the
        chooser works with.
        """),
        code('''
        fig, ax = plt.subplots(figsize=(8, 4))
        r = np.array(ltc6906.resistor_values("E96"))
        for n, col in zip((1, 3, 10), ("C0", "C1", "C2")):
            f = np.array([ltc6906.output_frequency_hz(v, n) for v in r])
            ax.loglog(r / 1e3, f / 1e3, ".", ms=3, color=col, label=f"N = {n} (DIV {ltc6906.DIVIDERS[n]})")
        ax.plot(s.r_set_ohm / 1e3, s.achieved_hz / 1e3, "k*", ms=14, label=f"chosen: {ltc6906.format_ohms(s.r_set_ohm)}, N = {s.divider_n}")
        ax.axhline(design.tag.f_mod_hz / 1e3, color="k", lw=0.6, ls="--")
        ax.set_xlabel("R_SET (kOhm, E96)")
        ax.set_ylabel("f_OUT (kHz)")
        ax.grid(which="both", alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("LTC6906 output frequency for every E96 resistor")
        show(fig)
        '''),
        md("""
        ## 2. Power and battery life

        The datasheet's typical current grows with the master frequency; the switch gates and traces
        the oscillator drives add C·V·f. The paper measures 68 µW for the whole tag at 250 kHz,
        which about 40 pF of switched load reproduces (`implied_load_capacitance_f`).
        """),
        code('''
        c_load = ltc6906.implied_load_capacitance_f()
        rows = []
        for label, c in (("bare oscillator", 0.0), (f"with {c_load * 1e12:.0f} pF switched load", c_load)):
            pb = ltc6906.power_budget(s, cell=osc.cell, load_capacitance_f=c)
            rows.append([label, pb.oscillator_current_a * 1e6, pb.tag_power_w * 1e6, pb.cell.name,
                         pb.battery_life_s / 86400])
        display(Markdown(table(rows, header=("case", "current (uA)", "tag power (uW)", "cell", "battery life (days)"))))

        freqs = np.linspace(20e3, 1e6, 200)
        power = [ltc6906.power_budget(ltc6906.choose_setting(f, supply_v=osc.supply_v, warn=False),
                                      load_capacitance_f=c_load).tag_power_w for f in freqs]
        fig, ax = plt.subplots(figsize=(7, 3.5))
        ax.plot(freqs / 1e3, np.array(power) * 1e6)
        ax.set_xlabel("f_m (kHz)")
        ax.set_ylabel("tag power at 1.8 V (uW)")
        ax.grid(alpha=0.3)
        ax.set_title(f"tag power vs modulation frequency ({c_load * 1e12:.0f} pF load, smallest-N setting)")
        show(fig)
        '''),
        md("""
        ## 3. What the radar allows

        The frequency plan has to fit what the radar can see: the beat f_B = 2RS/c at the farthest
        tag, the Doppler of the fastest one, and eq. 11's acceleration limit for the Tx-to-Tx
        time T_C of the time-divided MIMO schedule.
        """),
        code('''
        radar = design.radar
        rows = [("range resolution c/2B", radar.range_resolution_m, "m"),
                ("maximum range", radar.max_range_m, "m"),
                ("FFT bin 1/T", radar.frequency_resolution_hz, "Hz"),
                ("beat at 50 m", radar.beat_frequency_hz(50.0) / 1e3, "kHz"),
                ("Doppler at 10 m/s", radar.doppler_hz(10.0), "Hz"),
                ("Tx-to-Tx time T_C", radar.tx_to_tx_s * 1e3, "ms"),
                ("velocity ambiguity (eq. 9)", radar.velocity_ambiguity_mps, "m/s"),
                ("max acceleration (eq. 11)", radar.max_acceleration_mps2, "m/s^2")]
        display(Markdown(table(rows)))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            radar.check(max_range_m=50, max_speed_mps=10, max_accel_mps2=25)
        for w in caught:
            print("warning:", w.message)
        '''),
        md("""
        ## 4. A fleet of tags

        `plan_tags` places N tags so that no two fundamental bands overlap and no harmonic image
        (up to the 3rd here) lands on a fundamental or on the clutter band — for tags out to 50 m,
        10 m/s and 4 m/s², the paper's evaluated conditions. Every frequency is exactly one
        standard resistor's.
        """),
        code('''
        from firmware_config.plan import PlanRequirements, capacity_report, plan_tags
        from firmware_config.export import write_plan, write_spectrum_plot

        req = PlanRequirements(max_range_m=50.0, max_speed_mps=10.0, max_accel_mps2=4.0, max_harmonic=3)
        plan = plan_tags(radar, 4, req, series="E96", supply_v=osc.supply_v, warn=False)
        rows = [[t.id, t.f_mod_hz / 1e3, t.divider_n, t.div_pin, ltc6906.format_ohms(t.r_set_ohm),
                 f"{t.window_hz[0] / 1e3:.2f}-{t.window_hz[1] / 1e3:.2f}", f"{t.band_hz[0] / 1e3:.1f}-{t.band_hz[1] / 1e3:.1f}"]
                for t in plan.tags]
        display(Markdown(table(rows, header=("id", "f_m (kHz)", "N", "DIV", "R_SET", "window (kHz)", "band (kHz)"))))
        print(f"capacity under these requirements: {plan.capacity} tags; "
              f"sideband per tag +-{plan.geometry.sideband_hz / 1e3:.2f} kHz")
        json_path, csv_path = write_plan(plan, out)
        print("wrote", json_path.name, "and", csv_path.name, "(the BOM: one R_SET and DIV strap per tag)")
        print(csv_path.read_text().splitlines()[0])
        png = write_spectrum_plot(plan, out / "plan.png")
        display(Image(filename=str(png)))
        '''),
        md("""
        How capacity trades against the operating envelope — and what the paper's "approximately
        1500 tags" assumes (each tag one FFT bin wide: static, at a known range, a trimmed
        oscillator and no harmonics):
        """),
        code('''
        rows = []
        for rng, spd in ((50, 10), (20, 5), (5, 1)):
            for h in (1, 3):
                rep = capacity_report(radar, PlanRequirements(max_range_m=rng, max_speed_mps=spd, max_harmonic=h))
                rows.append([rng, spd, "none" if h == 1 else f"up to {h}", rep.capacity])
        display(Markdown(table(rows, header=("max range (m)", "max speed (m/s)", "harmonics kept clear", "tags (E96)"))))
        print(rep.assumption)
        '''),
        md("""
        ## 5. The IF spectrum, harmonics included

        A square-wave modulation has odd harmonics at 1/3, 1/5, … of the fundamental's amplitude,
        each again with its range sidebands: k·f_m ± f_B. We simulate one chirp of the radar looking
        at the four planned tags (static, at 3 to 12 m) through a 4th-order Butterworth anti-alias
        filter, so harmonics above f_S/2 fold back attenuated instead of vanishing.
        """),
        code('''
        from localizer.scenarios import Impairments, Scenario, Static, Tag, spherical_to_cartesian
        from localizer.simulate import adc_volts_per_lsb, simulate_chirps

        ranges_m = (3.0, 5.0, 8.0, 12.0)
        tags = tuple(Tag(t.id, t.f_mod_hz, Static(spherical_to_cartesian(r, 10.0 * i - 15.0, 0.0)), rcs_m2=0.01)
                     for i, (t, r) in enumerate(zip(plan.tags, ranges_m)))
        imp = Impairments(if_filter="butterworth", if_filter_order=4)
        scenario = Scenario("fleet", radar, tags, impairments=imp)
        samples, t0, tx, pos, vel = next(simulate_chirps(scenario, seed=1, n_chirps=1))
        v = samples[0].astype(float) * adc_volts_per_lsb(scenario)  # Rx 0, ADC codes -> volts
        fs = radar.sample_rate_hz
        win = np.hanning(v.size)
        f = np.fft.rfftfreq(v.size, 1 / fs)
        p_db = 20 * np.log10(np.abs(np.fft.rfft(v * win)) / win.sum() + 1e-12)
        floor_db = np.median(p_db)

        def folded(f_hz):
            """Where a real-sampled tone at f_hz appears in [0, f_S/2]."""
            return np.abs(f_hz - fs * np.round(f_hz / fs))

        fig, ax = plt.subplots(figsize=(10, 4.2))
        ax.plot(f / 1e3, p_db, lw=0.6, color="k")
        top = p_db.max()
        for i, (t, r) in enumerate(zip(plan.tags, ranges_m)):
            col = f"C{i}"
            fb = radar.beat_frequency_hz(r)
            ax.axvspan(t.band_hz[0] / 1e3, t.band_hz[1] / 1e3, color=col, alpha=0.15)
            ax.text((t.band_hz[0] + t.band_hz[1]) / 2e3, top + 9, f"{t.id}\\n{r:g} m", ha="center", fontsize=7, color=col)
            for k in (3, 5, 7):
                fk = folded(k * t.f_mod_hz + fb) / 1e3
                ax.plot(fk, top + 2, "v", color=col, ms=5)
                ax.text(fk, top + 3.5, f"{k}x", ha="center", fontsize=6, color=col)
        ax.set_xlim(0, radar.if_bandwidth_hz / 1e3)
        ax.set_ylim(floor_db - 25, top + 16)
        ax.set_xlabel("IF frequency (kHz)")
        ax.set_ylabel("Rx 0, one chirp, Hann (dBV)")
        ax.set_title("shaded: planned fundamental bands;  triangles: each tag's 3rd, 5th, 7th harmonic (folded)")
        ax.grid(alpha=0.3)
        show(fig)
        '''),
        md("""
        Each tag shows its two fundamental peaks f_m ± f_B inside its planned band; the other lines
        are harmonics, folded about f_S/2 = 600 kHz. The plan keeps the 3rd-harmonic images off
        every fundamental band (and off the clutter band near DC).

        The harmonics' levels follow from the square wave (1/k) and the anti-alias filter's
        response at the *unfolded* frequency k·f_m + f_B. We compute the filter independently with
        scipy and compare with the simulated spectrum:
        """),
        code('''
        from scipy import signal

        cutoff = imp.if_filter_cutoff_hz or 0.9 * fs / 2  # the simulator's default cutoff
        b, a = signal.butter(imp.if_filter_order, 2 * np.pi * cutoff, analog=True)

        def gain(f_hz):
            return np.abs(signal.freqs(b, a, [2 * np.pi * f_hz])[1][0])

        def level_db(f_hz):
            k = int(round(f_hz / (fs / v.size)))
            return p_db[k - 1:k + 2].max()

        rows = []
        for t, r in zip(plan.tags, ranges_m):
            fb = radar.beat_frequency_hz(r)
            f1 = t.f_mod_hz + fb
            l1 = level_db(f1)
            for k in (3, 5):
                fk = k * t.f_mod_hz + fb
                expected = 20 * np.log10(gain(fk) / gain(f1) / k)
                measured = level_db(folded(fk)) - l1
                if l1 + expected < floor_db + 6:
                    note = "below the noise floor"
                elif abs(measured - expected) < 2:
                    note = "agrees"
                else:
                    note = "another tag's line is stronger here"
                rows.append([t.id, r, k, folded(fk) / 1e3, expected, measured, note])
        display(Markdown(table(rows, header=("tag", "range (m)", "harmonic", "appears at (kHz)",
                                             "expected vs fundamental (dB)", "simulated (dB)", ""))))
        print(f"noise floor {floor_db:.1f} dBV per bin")
        '''),
        md("""
        The near tags' harmonics are the ones to watch. The plan above keeps only the 3rd harmonic
        clear; with the 1/R⁴ law a tag at 3 m is 40·log10(12/3) = 24 dB stronger than one at 12 m,
        so its higher harmonics can land on a far tag's fundamental band and even out-shine it.
        Which lines (up to the 11th harmonic) fall inside another tag's band within 20 dB of its
        fundamental, in this capture:
        """),
        code('''
        def intrusions(plan, ranges_m, p_db, k_max=11, within_db=20.0):
            """Harmonic lines of one tag inside another tag's fundamental band and less than `within_db`
            below that tag's upper fundamental: expected level (1/k and the filter) and the spectrum's."""
            out = []
            for t, r in zip(plan.tags, ranges_m):
                fb = radar.beat_frequency_hz(r)
                l1 = level_db(t.f_mod_hz + fb)
                for k in range(3, k_max + 1, 2):
                    for sgn in (+1, -1):
                        fk = k * t.f_mod_hz + sgn * fb
                        expected = l1 + 20 * np.log10(gain(fk) / gain(t.f_mod_hz + fb) / k)
                        for u, ru in zip(plan.tags, ranges_m):
                            ref = level_db(u.f_mod_hz + radar.beat_frequency_hz(ru))
                            if u is not t and u.band_hz[0] <= folded(fk) <= u.band_hz[1] and expected > ref - within_db:
                                out.append([f"{t.id} ({r:g} m)", f"{k}x {'+' if sgn > 0 else '-'}f_B", folded(fk) / 1e3,
                                            u.id, expected - ref, level_db(folded(fk)) - ref])
            return out

        header = ("from", "line", "at (kHz)", "inside band of", "expected vs its fundamental (dB)", "in the spectrum (dB)")
        rows = intrusions(plan, ranges_m, p_db)
        display(Markdown(table(rows, header=header)
                         if rows else "no harmonic line inside another tag's band"))
        '''),
        md("""
        A localizer looking for a far tag inside its band could lock onto a near tag's harmonic
        instead. The remedy is in the plan: for a fleet that stays within 12 m and moves slowly,
        plan for that envelope and keep harmonics up to the 9th clear. The bands get narrower
        (smaller f_B and Doppler), so four tags still fit:
        """),
        code('''
        req_near = PlanRequirements(max_range_m=12.0, max_speed_mps=2.0, max_accel_mps2=4.0, max_harmonic=9)
        plan_near = plan_tags(radar, 4, req_near, supply_v=osc.supply_v, warn=False)
        print("f_m (kHz):", [round(t.f_mod_hz / 1e3, 2) for t in plan_near.tags], f"- capacity {plan_near.capacity}")
        tags = tuple(Tag(t.id, t.f_mod_hz, Static(spherical_to_cartesian(r, 10.0 * i - 15.0, 0.0)), rcs_m2=0.01)
                     for i, (t, r) in enumerate(zip(plan_near.tags, ranges_m)))
        samples = next(simulate_chirps(Scenario("fleet-near", radar, tags, impairments=imp), seed=1, n_chirps=1))[0]
        v = samples[0].astype(float) * adc_volts_per_lsb(scenario)
        p_db = 20 * np.log10(np.abs(np.fft.rfft(v * win)) / win.sum() + 1e-12)
        rows = intrusions(plan_near, ranges_m, p_db)
        display(Markdown(table(rows, header=header)
                         if rows else "**no harmonic line up to the 11th within 20 dB of another tag's fundamental in its band**"))

        fig, ax = plt.subplots(figsize=(10, 3.6))
        ax.plot(f / 1e3, p_db, lw=0.6, color="k")
        for i, t in enumerate(plan_near.tags):
            ax.axvspan(t.band_hz[0] / 1e3, t.band_hz[1] / 1e3, color=f"C{i}", alpha=0.2)
            ax.text((t.band_hz[0] + t.band_hz[1]) / 2e3, p_db.max() + 4, t.id, ha="center", fontsize=7, color=f"C{i}")
        ax.set_xlim(0, radar.if_bandwidth_hz / 1e3)
        ax.set_ylim(floor_db - 25, p_db.max() + 10)
        ax.set_xlabel("IF frequency (kHz)")
        ax.set_ylabel("Rx 0 (dBV)")
        ax.set_title("plan for <= 12 m, <= 2 m/s with harmonics up to the 9th kept clear")
        ax.grid(alpha=0.3)
        show(fig)
        '''),
        md("""
        ## From the command line

        ```sh
        tagdesign oscillator 250k                  # one tag's R_SET, divider, window, power
        tagdesign plan --tags 4 --out plan/        # JSON plan + BOM CSV + spectrum plot
        ```

        The localizer reads `plan/frequency-plan.json` to know which peak belongs to which tag
        (notebook 05). Details and the capacity table: `docs/firmware-config.md`.
        """),
    ]


# ---------------------------------------------------------------------------------------------
# 02 - field of view vs pixel count
# ---------------------------------------------------------------------------------------------
def nb02():
    return [
        md("""
        # 02 · Field of view against pixel count and pitch

        Every pixel is one FET switch, two vias and a patch: cost, power and board area. The lens
        turns each pixel into a beam; the tag's pattern is the squared sum of those beams (paper,
        section 4.2), so the questions are how wide the pixels' beams reach (coverage), how deep the
        pattern dips between neighbouring beams (overlap level, minimum gain) and how many pixels
        that takes. This notebook sweeps pixel count and pitch for the default lens and a smaller one,
        picks a design by a stated rule and compares it with the paper's choice of 29 pixels on a
        7.35 mm grid.
        """),
        setup_code("""
        import math
        from dataclasses import replace
        """),
        md("""
        ## 1. The sweep

        `default_sweep_spec` is the sweep `tagdesign build` runs around a design (its lens, its board
        distance as a fraction of F, its patch); we narrow it to the design's focal length at two
        apertures (the design's and 60 % of it), four pitches and every ring-complete pixel count up
        to 69, sampled every degree in azimuth. Each lens is ray-traced once along a radius; every
        design point is then evaluated analytically.
        """),
        code("""
        from tagdesign.design import load_design
        from tagdesign.report import table
        from tagdesign.steps.array import build_array_light, default_sweep_spec
        from pixel_array.grid import ring_counts
        from pixel_array.sweep import run_sweep

        design = load_design()
        d_design = design.lens.aperture_m * 1e3
        apertures_mm = (round(0.6 * d_design), d_design)
        spec = default_sweep_spec(design, build_array_light(design))
        spec = replace(spec, pitches_m=(3.675e-3, 5.5e-3, 7.35e-3, 9.2e-3), pixel_counts=tuple(ring_counts(69)),
                       focal_lengths_m=(design.lens.focal_length_m,), apertures_m=tuple(a * 1e-3 for a in apertures_mm),
                       az_step_rad=math.radians(1.0))
        result = run_sweep(spec)
        c = result.columns
        valid = c["valid"].astype(bool)
        pitches = sorted(set(c["pitch_mm"]))
        print(f"F = {design.lens.focal_length_m * 1e3:g} mm, apertures {apertures_mm} mm, board at "
              f"{spec.board_distance_ratio:.3f} F; {result.n_points} design points ({int(valid.sum())} buildable), "
              f"{result.timings_s['lens_tables']:.2f} s of ray tracing + {result.timings_s['evaluate']:.2f} s of evaluation; "
              f"coverage = contiguous width within {spec.drop_db:g} dB of the peak")
        """),
        md("""
        Coverage, overlap and minimum gain against pixel count, one line per pitch. The overlap level is
        where the central pixel's beam meets its neighbour's, relative to the beam peak (0 dB: the
        beams are wider than their spacing); the minimum gain is the lowest point of the tag pattern
        across the field the beams span.
        """),
        code("""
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
            show(fig)
        """),
        md("""
        A wider lens makes narrower, higher beams; the closer the pixels, the closer their beams and the
        higher the level where neighbours cross. The overlap level of the central pixel and its
        neighbour, per pitch and aperture (the paper: halving the pitch from 7.35 to 3.675 mm improves
        the overlap by about 3 dB):
        """),
        code("""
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
        """),
        md("""
        Coverage is mostly a matter of how far out the pixels go: plotted against the array radius
        (centre to outermost pixel) instead of the pixel count, compare how close the pitches come.
        """),
        code("""
        fig, ax = plt.subplots(figsize=(7, 4))
        for p_mm, col in zip(pitches, ("C0", "C1", "C2", "C3")):
            sel = np.isclose(c["pitch_mm"], p_mm) & np.isclose(c["aperture_mm"], d_design) & valid
            ax.plot(c["extent_mm"][sel], c["field_of_view_deg"][sel], "o-", ms=3, color=col, label=f"pitch {p_mm:.4g} mm")
        ax.set_xlabel("array radius, centre to outermost pixel (mm)")
        ax.set_ylabel(f"coverage within {spec.drop_db:g} dB (deg)")
        ax.set_title(f"D = {d_design:g} mm")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        show(fig)
        """),
        md("""
        ## 2. Pick a design

        A rule an engineer might use, on the design's lens: reach at least 100° of coverage (the
        paper's figure) with the pattern never more than 3 dB below its peak inside the field, with the
        fewest switches; among equal counts, the higher minimum gain.
        """),
        code("""
        target_fov_deg, max_ripple_db = 100.0, 3.0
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
        """),
        md("""
        ## 3. In full 2D: the pick, the paper's 29 pixels, and half the pitch

        The sweep evaluates the azimuth cut only. We build the full beam model (every pixel's
        ray-traced beam, the patch's illumination of the lens, spill-over) for the pick, the paper's
        choice and the paper's what-if — half the pitch over the same radius (113 pixels) — and compute
        the 2D figures: coverage in both cuts, the solid angle within 6 dB, the worst overlap between
        any two neighbours.
        """),
        code("""
        import tomllib
        from tagdesign.design import default_design_text, parse_design
        from tagdesign.steps.array import build_array
        from pixel_array import beams

        def with_array(pitch_mm, pixel_count):
            data = tomllib.loads(default_design_text())
            data["array"].update(pitch_mm=pitch_mm, pixel_count=pixel_count)
            return parse_design(data)

        candidates = {"paper: 29 px at 7.35 mm": with_array(7.35, 29),
                      "half pitch: 113 px at 3.675 mm": with_array(3.675, 113)}
        if best != paper:
            candidates = {f"pick: {pick_count} px at {pick_pitch_mm:.4g} mm": with_array(pick_pitch_mm, pick_count), **candidates}
        models, rows = {}, []
        for label, d in candidates.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # e.g. an incomplete outer ring
                ab = build_array(d)
            m = beams.pattern_metrics(ab.tag_beam_model, d.array.pitch_m, drop_db=6.0)
            models[label] = ab.tag_beam_model
            rows.append([label, m.peak_gain_dbi, math.degrees(m.coverage_az_rad), math.degrees(m.coverage_el_rad),
                         m.coverage_solid_angle_sr, m.overlap_db, m.overlap_worst_db, m.min_gain_in_field_dbi,
                         ab.grid.n_pixels])
        display(Markdown(table(rows, header=("design", "peak (dBi)", "coverage az (deg)", "coverage el (deg)",
                                             "solid angle (sr)", "overlap (dB)", "worst overlap (dB)",
                                             "min gain (dBi)", "switches"))))
        """),
        code("""
        fig, axs = plt.subplots(1, 1 + len(models), figsize=(5 * (1 + len(models)), 4.2))
        for label, model in models.items():
            a, az_cut, el_cut = beams.cuts(model, step_rad=math.radians(0.5))
            axs[0].plot(np.degrees(a), beams.to_db(az_cut), label=label)
        axs[0].set_xlabel("azimuth (deg), el = 0")
        axs[0].set_ylabel("tag gain (dBi)")
        axs[0].grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        for ax, (label, model) in zip(axs[1:], models.items()):
            az, el, g = beams.grid_2d(model, step_rad=math.radians(2.0))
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
        show(fig)
        """),
        md("""
        ## What to take away

        * Coverage follows the array radius and the lens's pixel-to-beam mapping; the pitch then sets
          how many switches fill that radius and how deeply the pattern dips between beams.
        * The paper's 29 pixels on 7.35 mm fill a disc of three pitches' radius (22.05 mm); compare its
          rows with the pick and with the half-pitch array above (four times the switches).
        * Rerun the sweep with other `apertures_m` and `focal_lengths_m`; lenses that cannot be built
          (total internal reflection, a negative edge thickness, an impossible focal length) come back
          with `valid = False`.
        * The same sweep from the command line:
          `tagdesign sweep --out sweep/ --pitch-mm 3.675,5.5,7.35,9.2 --pixel-counts 1:69:15`
          (writes `sweep.csv` and plots).
        """),
    ]


# ---------------------------------------------------------------------------------------------
# 03 - link budget
# ---------------------------------------------------------------------------------------------
def nb03():
    return [
        md("""
        # 03 · Link budget: RCS, range and orientation

        How far away will the radar see this tag, and from which directions? The tag's modulated
        radar cross-section σ = λ² G_tag² / (4π) × (the losses between the incoming wave and the
        re-radiated f_m sideband) goes into the radar equation (paper eq. 14). This notebook looks
        at the budget of the default design, its RCS over direction, its range as the tag rotates
        (the paper's Fig. 15), with and without the lens, and what the lens material costs.
        """),
        setup_code("""
        import math
        import tomllib
        """),
        md("""
        ## 1. The budget

        `design_link` builds the tag's beam model (the pixel array through the lens, as the build
        does) and the loss terms, each with its source, so you can see what is modelled, assumed or
        measured. Every term can be overridden in the design file (`[link] modulation_efficiency_db
        = -8.1`) or replaced by a measurement in code (`dl.with_term(...)`, notebook 06).
        """),
        code("""
        from tagdesign.design import load_design
        from tagdesign import link
        from tagdesign.report import table

        design = load_design()
        dl = link.design_link(design)
        display(Markdown(table([(k, name.replace("|", "\\|"), f, db) for k, name, f, db, src in dl.budget.rows()],
                               header=("key", "term", "factor", "dB"))))
        for k, name, f, db, src in dl.budget.rows()[:-1]:
            print(f"{k:24s} {src[:140]}")
        """),
        md("""
        The switch dominates: the CE3520K3 behind its λ/4 stub converts only about a tenth of the
        power into the modulated, cross-polarized return, and a square-wave drive puts (2/π)² of what
        is modulated into each f_m sideband.

        ## 2. The radar equation and the receiver

        P_r = P_t G_t G_r λ² σ / ((4π)³ R⁴). The paper's Table 2 numbers give a range we can check by
        hand; the design's own numbers follow from the budget above.
        """),
        code("""
        pt, gt, gr, lam = link.radar_terms(design)
        print(f"Table 2 (10 dBm, 10/12 dBi, 0.01 m^2, -135 dBm): eq. 14 gives {link.table2_max_range_m():.1f} m "
              "(the paper's text says about 85 m)")
        hand = (pt * gt * gr * lam**2 * 0.01 / ((4 * math.pi) ** 3 * link.dbm_to_w(-135.0))) ** 0.25
        print(f"  by hand with this design's radar terms (lambda {lam * 1e3:.2f} mm at the band centre): {hand:.1f} m")
        rx = dl.rx
        rows = [("peak modulated RCS (one sideband)", 10 * math.log10(dl.rcs_m2(0.0, 0.0)), "dBsm"),
                ("peak tag gain", 10 * math.log10(dl.gain_lens(np.array(0.0), np.array(0.0))), "dBi"),
                ("noise per FFT bin (one chirp, one Rx)", rx.noise_per_bin_dbm, "dBm"),
                ("FFT processing gain", rx.processing_gain_db, "dB"),
                ("SNR needed for Pd 0.9 at Pfa 1e-6", rx.required_snr_db, "dB"),
                ("P_r,min used for ranges: " + dl.p_min_source, dl.p_min_dbm, "dBm"),
                ("P_r,min of the receiver model (reliable single-chirp detection)", rx.min_detectable_dbm, "dBm"),
                ("max range on boresight, stated P_r,min", dl.max_range_m(0.0, 0.0), "m"),
                ("max range on boresight, receiver model", dl.max_range_m(0.0, 0.0, p_min_dbm=rx.min_detectable_dbm), "m")]
        display(Markdown(table(rows)))
        peak_dbsm = 10 * math.log10(dl.rcs_m2(0.0, 0.0))
        print(f"peak RCS {peak_dbsm:.1f} dBsm vs Table 2's 0.01 m^2 (-20 dBsm): {peak_dbsm + 20:+.1f} dB")
        """),
        md("""
        Table 2's 0.01 m² is the paper's assumed tag; the line above compares the design's own
        prediction with it. For a lens tag σ grows roughly as D⁴ (the gain G ∝ D² enters squared), so
        the lens aperture is the first knob when the range falls short.

        SNR against distance, per chirp on one Rx channel and after coherently combining all 8:
        """),
        code("""
        r = np.linspace(1.0, 1.5 * dl.max_range_m(0.0, 0.0), 200)
        fig, ax = plt.subplots(figsize=(7.5, 4))
        for az_deg, ls in ((0, "-"), (45, "--")):
            for n, col in ((1, "C0"), (design.radar.n_rx, "C1")):
                ax.plot(r, dl.snr_db(r, math.radians(az_deg), 0.0, n_channels=n), ls, color=col,
                        label=f"{n} Rx, tag turned {az_deg} deg")
        ax.axhline(rx.required_snr_db, color="k", lw=0.8, ls=":")
        ax.text(r[-1], rx.required_snr_db + 0.5, "Pd 0.9 / Pfa 1e-6", ha="right", fontsize=8)
        ax.set_xlabel("distance (m)")
        ax.set_ylabel("SNR after the range FFT (dB)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        show(fig)
        """),
        md("""
        ## 3. RCS against direction

        The modulated RCS over the whole front hemisphere, in the tag's frame (the direction the radar
        is in, seen from the tag): with the lens it stays within a few dB over a wide cone; the bare
        array of the same patches is a narrow lobe with deep nulls and grating lobes. Compare the peaks
        in the titles and the areas inside the white contours.
        """),
        code("""
        a = np.radians(np.arange(-89.0, 89.1, 1.0))
        AZ, EL = np.meshgrid(a, a)
        fig, axs = plt.subplots(1, 2, figsize=(13, 5))
        for ax, lens, title in ((axs[0], True, "with the lens"), (axs[1], False, "bare array (no lens)")):
            s_db = 10 * np.log10(np.maximum(dl.rcs_m2(AZ, EL, lens=lens), 1e-30))
            im = ax.pcolormesh(np.degrees(a), np.degrees(a), s_db, vmin=s_db.max() - 30, vmax=s_db.max(), shading="auto")
            ax.contour(np.degrees(a), np.degrees(a), s_db, levels=[s_db.max() - 12], colors="w", linewidths=1)
            ax.set_aspect("equal")
            ax.set_xlabel("azimuth (deg)")
            ax.set_ylabel("elevation (deg)")
            ax.set_title(f"{title}: peak {s_db.max():.1f} dBsm (white: -12 dB = half range)", fontsize=9)
            fig.colorbar(im, ax=ax, label="modulated RCS, one sideband (dBsm)")
        fig.tight_layout()
        show(fig)
        """),
        md("""
        ## 4. Range against orientation (paper Fig. 15)

        Rotate the tag in azimuth or elevation: the eq. 14 range at each angle, and the coverage —
        the span where the range stays above half its peak (σ within 12 dB). The paper measured about
        100° with the lens and about 10° without.
        """),
        code("""
        cuts = {plane: dl.cut(plane) for plane in ("azimuth", "elevation")}
        fig, axs = plt.subplots(1, 2, figsize=(13, 4), sharey=True)
        for ax, (plane, cut) in zip(axs, cuts.items()):
            ax.plot(np.degrees(cut.angles_rad), cut.range_lens_m, label=f"lens: {math.degrees(cut.coverage_lens_rad):.0f} deg"
                    + (" (lower bound)" if cut.lens_span_at_edge else ""))
            ax.plot(np.degrees(cut.angles_rad), cut.range_bare_m, label=f"bare array: {math.degrees(cut.coverage_bare_rad):.0f} deg")
            ax.set_xlabel(f"tag rotation, {plane} (deg)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8, title="coverage (range > half its peak)", loc="lower center")
        axs[0].set_ylabel(f"max range at P_r,min = {dl.p_min_dbm:g} dBm (m)")
        show(fig)
        """),
        md("""
        ## 5. The lens material

        Same focal length and aperture, five materials. A higher permittivity means a flatter lens for
        the same focus but larger surface reflections; printed plastics add dielectric loss. The lens
        geometry is re-derived for each material with the design's radius rule (`radius_from`: the
        same F means the same effective focal length here), the board staying where it is.
        """),
        code("""
        from tagdesign.design import default_design_text, parse_design

        rows, cut_by_mat = [], {}
        for mat in ("PTFE", "HDPE", "Rexolite", "ABS", "PLA"):
            data = tomllib.loads(default_design_text())
            data["lens"]["material"] = mat
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                d = parse_design(data)
                l = link.design_link(d)
            cut = l.cut("azimuth")
            cut_by_mat[mat] = cut
            rows.append([mat, d.lens.material.eps_r, d.lens.material.loss_tangent, l.budget.get("lens_loss").db,
                         l.budget.get("lens_reflection").db, 10 * math.log10(l.rcs_m2(0.0, 0.0)), l.max_range_m(0.0, 0.0),
                         math.degrees(cut.coverage_lens_rad)])
        display(Markdown(table(rows, header=("material", "eps_r", "tan d", "lens loss (dB, round trip)",
                                             "reflections (dB, round trip)", "peak RCS (dBsm)", "max range (m)",
                                             "coverage az (deg)"))))
        fig, ax = plt.subplots(figsize=(7.5, 4))
        for mat, cut in cut_by_mat.items():
            ax.plot(np.degrees(cut.angles_rad), 10 * np.log10(cut.rcs_lens_m2), label=mat)
        ax.set_xlabel("tag rotation, azimuth (deg)")
        ax.set_ylabel("modulated RCS (dBsm)")
        ax.set_ylim(10 * np.log10(cut_by_mat["PTFE"].rcs_lens_m2.max()) - 20, None)
        ax.set_title("azimuth cut with the lens, per material")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        show(fig)
        """),
        md("""
        Range goes as σ^¼: a decibel of RCS costs 1 − 10^(−1/40) ≈ 6 % of range. A 3D-printed lens
        costs some range (compare the PLA and PTFE rows) but makes a quick, cheap prototype; machined
        PTFE remains the low-loss, low-reflection choice.

        ## From the command line

        ```sh
        tagdesign link my-tag.toml --distance-m 10 --azimuth-deg 30
        tagdesign build my-tag.toml --out build/     # "Link budget" section, plots, summary.json["link"]
        ```

        The terms, the receiver model and the detection criterion are described in `docs/link-budget.md`.
        """),
    ]


# ---------------------------------------------------------------------------------------------
# 05 - localize a flight
# ---------------------------------------------------------------------------------------------
def nb05():
    return [
        md("""
        # 05 · Localize a drone flight

        DragonFly localizes a tag in 3D from **one chirp** of one MIMO FMCW radar (paper section 3):
        the tag's square-wave modulation moves it to f_m ± f_B, away from the clutter; the spacing
        of the two peaks gives the range, the phase across the 8 Rx the azimuth, and the phase
        step between the two time-divided Tx (Algorithm 1) the elevation. This notebook simulates a
        drone-like flight as raw IF samples in a capture file, tracks it, compares the track with the
        ground truth, and puts the two Doppler-space baselines (Millimetro, Hawkeye) on the same flight.
        """),
        setup_code("""
        import math
        out = Path(tempfile.mkdtemp(prefix="tagdesign-nb05-"))
        """),
        md("""
        ## 1. Simulate the flight

        The `drone` scenario: a random 3D flight about 7 m in front of the radar (speeds to 3 m/s,
        accelerations to 5 m/s²), a room of clutter, the drone's body beside the tag, a floor 1.5 m
        below the radar, and residual channel-calibration errors of 3° rms. A lens tag is
        retro-directive, so the floor paths that go out one way and come back the other are weak:
        the scenario puts them at `floor_cross_path_gain = 0.3` of the direct path (1.0 would be an
        isotropic scatterer; try it).
        Four seconds keep this notebook quick; `tagdesign simulate --scenario drone` makes the 34 s
        flight.
        """),
        code("""
        from localizer.scenarios import make_scenario
        from localizer.simulate import expected_snr_db, simulate_to_capture
        from localizer.capture import CaptureReader

        scenario = make_scenario("drone", seed=1, duration_s=4.0, floor_cross_path_gain=0.3)
        print(scenario.description)
        print(f"radar {scenario.profile.name}: {scenario.profile.n_rx} Rx, Tx schedule {scenario.profile.tx_schedule}, "
              f"one sampled chirp every {scenario.profile.tx_to_tx_s * 1e3:.2f} ms")
        print(f"expected per-chirp SNR at the start: {expected_snr_db(scenario):.1f} dB")
        capture = simulate_to_capture(scenario, out / "drone.h5", seed=1)
        with CaptureReader(capture) as r:
            print(f"{capture.name}: {r.n_chirps} chirps of {r.profile.n_rx} x {r.profile.n_samples} samples, "
                  f"{capture.stat().st_size / 1e6:.1f} MB, plan {r.plan['tags']}")
        """),
        md("""
        ## 2. Track it

        `track_capture` reads the capture chunk by chunk and returns one `Fix` per chirp: range,
        azimuth, elevation, position, SNR and radial velocity, with the ground truth when the capture
        has it. `write_track_csv` writes the same CSV as `tagdesign track`.
        """),
        code("""
        from localizer.pipeline import read_track_csv, track_capture, write_track_csv

        with CaptureReader(capture) as r:
            fixes = track_capture(r)
        n = write_track_csv(out / "track.csv", fixes)
        trk = read_track_csv(out / "track.csv")
        print(f"{n} fixes written; columns: {', '.join(trk)}")

        t = trk["t_s"]
        pos = np.column_stack([trk["x_m"], trk["y_m"], trk["z_m"]])
        truth = np.column_stack([trk["truth_x_m"], trk["truth_y_m"], trk["truth_z_m"]])
        t_range = np.linalg.norm(truth, axis=1)
        t_az = np.degrees(np.arctan2(truth[:, 0], truth[:, 1]))
        t_el = np.degrees(np.arcsin(truth[:, 2] / t_range))
        err = {"range (cm)": (trk["range_m"] - t_range) * 100, "azimuth (deg)": trk["azimuth_deg"] - t_az,
               "elevation (deg)": trk["elevation_deg"] - t_el, "3D (cm)": np.linalg.norm(pos - truth, axis=1) * 100}
        from tagdesign.report import table
        display(Markdown(table([[k, np.nanmedian(np.abs(v)), np.nanpercentile(np.abs(v), 90)] for k, v in err.items()],
                               header=("error", "median |error|", "90th percentile"))))
        """),
        code("""
        fig, axs = plt.subplots(1, 3, figsize=(15, 4))
        for ax, k, lab in zip(axs, (0, 1, 2), ("x (m)", "y (m)", "z (m)")):
            ax.plot(t, truth[:, k], color="k", lw=2, alpha=0.4, label="truth")
            ax.plot(t, pos[:, k], ".", ms=2, color="C0", label="DragonFly, one fix per chirp")
            ax.set_xlabel("time (s)")
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        fig.suptitle("the tracked flight against the simulator's ground truth")
        fig.tight_layout()
        show(fig)

        fig, axs = plt.subplots(1, 2, figsize=(13, 3.8))
        axs[0].plot(t, err["range (cm)"], lw=0.7, label="range (cm)")
        axs[0].plot(t, (pos[:, 0] - truth[:, 0]) * 100, lw=0.7, label="x (cm)")
        axs[0].plot(t, (pos[:, 2] - truth[:, 2]) * 100, lw=0.7, label="z (cm)")
        axs[0].set_xlabel("time (s)")
        axs[0].set_ylabel("error (cm)")
        axs[0].grid(alpha=0.3)
        axs[0].legend(fontsize=8)
        e3 = np.sort(err["3D (cm)"][np.isfinite(err["3D (cm)"])])
        axs[1].plot(e3, np.arange(1, e3.size + 1) / e3.size)
        axs[1].set_xlabel("3D error (cm)")
        axs[1].set_ylabel("fraction of fixes")
        axs[1].set_title(f"CDF: median {np.median(e3):.1f} cm, 90 % {np.percentile(e3, 90):.1f} cm")
        axs[1].grid(alpha=0.3)
        show(fig)
        """),
        md("""
        Range comes from the two sideband frequencies, azimuth and elevation from phases — across the
        Rx array and between the two Tx — which the residual calibration error and the floor bounce
        disturb; at 7 m a tenth of a degree is already 1.2 cm of cross-range. The elevation is tracked through the ±7.2° ambiguity of the Tx pair (2λ apart) by
        Algorithm 1 and the Kalman filters; `exception` marks the chirps where the section 3.3
        hypothesis test overruled the simple unwrapping rule:
        """),
        code("""
        print(f"radial speed up to {np.nanmax(np.abs(trk['radial_velocity_mps'])):.2f} m/s; "
              f"{int(np.nansum(trk['exception']))} chirps with the exception handling engaged; "
              f"median SNR {np.nanmedian(trk['snr_db']):.1f} dB")
        """),
        md("""
        ## 3. The baselines

        Millimetro and Hawkeye are Doppler-space methods: they gather many chirps per fix and find
        the tag by how it modulates *across* chirps. They are written for their own radars and tags —
        a slow-time on-off tag at 300 Hz on a TinyRad (Millimetro), a fast-time 150 kHz tag on long
        8192-sample chirps (Hawkeye). Run on the DragonFly capture itself, they say why they cannot
        use it:
        """),
        code("""
        from localizer import baselines
        from localizer.errors import LocalizerError

        with CaptureReader(capture) as r:
            for method in baselines.METHODS:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    try:
                        fx = baselines.track_capture(r, method)
                        res = f"{len(fx)} fix(es), range {', '.join(f'{f.range_m:.2f}' for f in fx[:3])} m (truth ~{t_range[0]:.2f} m)"
                    except LocalizerError as e:
                        res = f"error: {e}"
                print(f"{method}: {res}")
                for w in caught:
                    print(f"  warning: {w.message}")
        """),
        md("""
        For a fair comparison each method gets the **same flight and the same room** on its own radar
        with its own tag (same 0.01 m² modulated RCS), as `benchmarks/compare_baselines.py` does. The
        co-polarized radars run at 50 dB IF gain so the clutter does not clip their ADCs. Millimetro
        gives a fix per 80-chirp frame (20.5 ms); Hawkeye in its mobile mode one per 40 long chirps. To
        keep the notebook quick they see the first 2 s (Millimetro) and 1 s (Hawkeye) of the flight.
        """),
        code("""
        from localizer.baselines import profiles
        from localizer.scenarios import Impairments, Scenario, Tag

        flight = scenario.tags[0].trajectory
        setups = {
            "millimetro": (profiles.millimetro_profile(), profiles.MILLIMETRO_TAG_FMOD_HZ[0], 1.0, 2.0, None),
            "hawkeye": (profiles.hawkeye_profile(), profiles.hawkeye_tag_fmod_hz()[0], 0.0, 1.0,
                        baselines.hawkeye.HawkeyeConfig(mode="mobile")),
        }
        tracks = {"dragonfly": (t, trk["range_m"], t_range)}
        rows = []
        for method, (prof, f_mod, dc, dur, cfg) in setups.items():
            sc = Scenario(f"drone-{method}", prof, (Tag("tag-01", f_mod, flight, dc_fraction=dc, co_polarized=True),),
                          clutter=scenario.clutter, impairments=Impairments(if_gain_db=50.0), duration_s=dur)
            path = simulate_to_capture(sc, out / f"{method}.h5", seed=1)
            with CaptureReader(path) as r:
                bf = baselines.as_track_fixes(baselines.track_capture(r, method, config=cfg), r)
            tb = np.array([f.t_s for f in bf])
            rb = np.array([f.range_m for f in bf])
            truth_b = np.array([(f.truth_x_m, f.truth_y_m, f.truth_z_m) for f in bf]).reshape(-1, 3)
            rt = np.linalg.norm(truth_b, axis=1)
            tracks[method] = (tb, rb, rt)
            chirps_per_fix = cfg.mobile_interval if cfg is not None else baselines.DEFAULT_FRAME_CHIRPS[method]
            rows.append([method, f"{prof.name}, f_m {f_mod:g} Hz", chirps_per_fix * prof.chirp_period_s * 1e3, len(bf),
                         np.mean(np.abs(rb - rt) < 1.0) if len(bf) else 0.0,
                         np.nanmedian(np.abs(rb - rt)) * 100 if len(bf) else float("nan")])
        e = np.abs(trk["range_m"] - t_range)
        rows.insert(0, ["dragonfly", f"{scenario.profile.name}, f_m {scenario.tags[0].f_mod_hz:g} Hz",
                        scenario.profile.chirp_duration_s * 1e3, len(t), np.mean(e < 1.0), np.nanmedian(e) * 100])
        display(Markdown(table(rows, header=("method", "radar, tag", "radar time per fix (ms)", "fixes", "fixes within 1 m",
                                             "median range error (cm)"))))
        """),
        code("""
        fig, ax = plt.subplots(figsize=(10, 4))
        ax.plot(t, t_range, color="k", lw=2, alpha=0.35, label="truth")
        for (method, (tb, rb, rt)), style in zip(tracks.items(), (".", "o", "s")):
            ax.plot(tb, rb, style, ms=2 if method == "dragonfly" else 4, label=method)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("range (m)")
        ax.set_ylim(np.nanmin(t_range) - 1.5, np.nanmax(t_range) + 1.5)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("the same flight seen by each method on its own radar")
        show(fig)
        """),
        md("""
        DragonFly gives a 3D fix every 6.8 ms from a single 3.4 ms chirp. The baselines aggregate many
        chirps, so a moving tag smears across their frames (Millimetro: 2D only, its range error grows
        with speed) or biases and then leaves the comb they integrate on (Hawkeye: range only, one Rx,
        about 0.8 m of range-Doppler bias per m/s in mobile mode), as the paper argues in sections 3.1
        and 7.2. `docs/benchmarks.md` has the full comparison against speed and
        acceleration.

        ## From the command line

        ```sh
        tagdesign simulate --scenario drone --out drone.h5
        tagdesign track drone.h5 --out track.csv              # + track.stats.json, track.png
        tagdesign track drone.h5 --method millimetro --out mm.csv
        ```
        """),
    ]


# ---------------------------------------------------------------------------------------------
# 06 - bench-test a tag
# ---------------------------------------------------------------------------------------------
def nb06():
    return [
        md("""
        # 06 · Bench-test a fabricated tag

        A tag came back from the board house and the machinist: does it do what the design promised?
        `tagdesign.verify` compares a bench capture of the tag with its design and gives one pass/fail
        check per promise — modulation frequency (is the right R_SET fitted?), range and angles, how
        steadily it is detected, SNR, modulated RCS and the range that implies — each with a reason.

        There is no radar in this notebook, so the "fabricated" tags are simulated from first
        principles (`localizer.simulate`): a good one, a reference target for calibrating the RCS, and
        a tag with two assembly faults. On the bench, the captures come from the radar instead
        (`tagdesign verify --port ...` records one live).
        """),
        setup_code("""
        import math
        out = Path(tempfile.mkdtemp(prefix="tagdesign-nb06-"))
        """),
        md("""
        ## 1. What the design promises

        The oscillator part fitted for the design's f_m, its worst-case frequency window, and the link
        budget's modulated RCS towards a radar the tag faces.
        """),
        code("""
        from tagdesign.design import load_design
        from tagdesign import link
        from tagdesign import verify as V
        from firmware_config.ltc6906 import format_ohms, output_frequency_hz

        design = load_design()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the 1.8 V supply warning: see notebook 04
            planned = V.planned_setting(design)
            window = V.frequency_window_hz(planned, V.verify_settings(design))
        rcs_design = float(link.predicted_rcs_m2(design))
        print(f"planned: R_SET {format_ohms(planned.r_set_ohm)}, N = {planned.divider_n} (DIV {planned.div_pin}) "
              f"-> f_m {planned.achieved_hz / 1e3:.3f} kHz, accepted {window[0] / 1e3:.2f}-{window[1] / 1e3:.2f} kHz")
        print(f"predicted modulated RCS (one sideband, boresight): {10 * math.log10(rcs_design):.1f} dBsm")
        """),
        md("""
        ## 2. The bench captures

        The tag 5 m in front of the radar, 10° to the right and 5° up, facing the radar; 30 chirps.
        The good tag's oscillator runs 0.3 % fast (well inside its window). The faulty one has
        453 kΩ fitted instead of 402 kΩ, and a switch that modulates 6 dB less than designed (a
        cold solder joint, a wrong bias). A reference target of known RCS (−30 dBsm, e.g. a
        calibrated reference tag) is recorded 2 m away, straight ahead, without touching the radar.
        """),
        code("""
        from localizer.scenarios import make_scenario
        from localizer.simulate import simulate_to_capture

        bench = dict(distance_m=5.0, azimuth_deg=10.0, elevation_deg=5.0)

        def bench_capture(name, f_mod_hz, rcs_m2, seed, **geometry):
            sc = make_scenario("bench", seed=seed, f_mod_hz=f_mod_hz, rcs_m2=rcs_m2, **(geometry or bench))
            return simulate_to_capture(sc, out / f"{name}.h5", seed=seed, n_chirps=30)

        good = bench_capture("good", planned.achieved_hz * 1.003, rcs_design, seed=1)
        f_wrong = output_frequency_hz(453e3, planned.divider_n)
        faulty = bench_capture("faulty", f_wrong, rcs_design / 10 ** 0.6, seed=2)
        reference = bench_capture("reference", 300e3, 10 ** -3.0, seed=3, distance_m=2.0, azimuth_deg=0.0, elevation_deg=0.0)
        print("captures:", ", ".join(p.name for p in (good, faulty, reference)))
        """),
        md("""
        ## 3. Verify the good tag

        `measure_reference` measures the reference's sideband power; with it the tag's RCS follows from
        the ratio of the two powers and distances (σ = σ_ref · P/P_ref · (R/R_ref)⁴), so the radar's
        transmit power and gains cancel. `verify_capture` runs every check.
        """),
        code("""
        from tagdesign.report import table

        ref = V.measure_reference(reference, rcs_dbsm=-30.0, distance_m=2.0)
        geometry = V.BenchGeometry(**bench)

        def checks_table(v):
            rows = [[c.status, c.name, c.measured, c.expected, f"{c.low:.4g} .. {c.high:.4g}" if c.passed is not None else "",
                     c.unit] for c in v.checks]
            return Markdown(table(rows, header=("", "check", "measured", "expected", "accepted", "unit")))

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v_good = V.verify_capture(design, good, geometry, reference=ref)
        print("verdict:", "PASS" if v_good.passed else "FAIL")
        assert v_good.passed, "the good tag should pass: this notebook's text no longer matches the toolkit"
        display(checks_table(v_good))
        for c in v_good.checks:
            print(f"[{c.status}] {c.name}: {c.reason}")
        """),
        md("""
        The report writer adds the plots a bench engineer looks at: the chirp-averaged spectrum with
        the planned f_m window, the per-chirp track, and the RCS against the model.
        """),
        code("""
        from tagdesign import verify_report

        report = verify_report.write_report(v_good, design, out / "good-report")
        for png in sorted(report.parent.glob("*.png")):
            print(png.name)
            display(Image(filename=str(png)))
        """),
        md("""
        ## 4. The faulty tag

        Same bench, same reference. The checks fail, and the reasons say what to look for on the board:
        """),
        code("""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v_bad = V.verify_capture(design, faulty, geometry, reference=ref)
        print("verdict:", "PASS" if v_bad.passed else "FAIL")
        assert not v_bad.check("modulation_frequency").passed and not v_bad.check("rcs").passed
        display(checks_table(v_bad))
        for c in v_bad.checks:
            if c.passed is False:
                print(f"[{c.status}] {c.name}: {c.reason}\\n")
        """),
        md("""
        Which standard resistors (and DIV strappings) explain the measured frequency — a one-part fault
        first:
        """),
        code("""
        f_meas = v_bad.check("modulation_frequency").measured * 1e3
        hyps = V.resistor_hypotheses(f_meas, planned, V.design_tolerances(design))
        for h in hyps[:5]:
            print(h.describe(planned))
        """),
        md("""
        The spectra side by side: the good tag's pair sits in the planned window; the faulty tag's pair
        is lower in frequency (larger R_SET) and weaker (the switch).
        """),
        code("""
        fig, ax = plt.subplots(figsize=(10, 4))
        for v, label in ((v_good, "good tag"), (v_bad, "faulty tag")):
            s = v.spectrum
            ax.plot(s.freqs_hz / 1e3, 10 * np.log10(s.upper / np.median(s.upper)), lw=0.7, label=label)
        ax.axvspan(window[0] / 1e3, window[1] / 1e3, color="orange", alpha=0.25, label="planned f_m window")
        ax.set_xlim(150, 320)
        ax.set_xlabel("IF frequency (kHz)")
        ax.set_ylabel("chirp-averaged power over the median (dB)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        show(fig)
        """),
        md("""
        ## From the command line

        ```sh
        tagdesign verify my-tag.toml --capture bench.h5 --distance-m 5 --azimuth-deg 10 --elevation-deg 5 \\
            --reference ref.h5 --reference-rcs-dbsm -30 --reference-distance-m 2 --out verify-report/
        echo $?        # 0: every check passed, 1: a check failed, 2: bad input
        ```

        Add `--s11 patch.s1p` and `--switch-on on.s2p --switch-off off.s2p` to bring VNA measurements
        into the prediction, and `--turntable DIR` for the coverage check. The bench procedure and what
        each check means: `docs/verification.md`.
        """),
    ]


NOTEBOOKS = {
    "01-design-and-export": nb01,
    "02-fov-vs-pixel-count": nb02,
    "03-link-budget": nb03,
    "04-oscillators-and-frequency-plan": nb04,
    "05-localize-a-flight": nb05,
    "06-bench-test-a-tag": nb06,
}


def notebook(stem: str):
    """The notebook ``stem`` as an nbformat object (no outputs, deterministic cell ids)."""
    nb = nbformat.v4.new_notebook()
    nb.cells = NOTEBOOKS[stem]()
    for i, cell in enumerate(nb.cells):
        cell.id = f"c{i:02d}"  # stable ids: regenerating gives the same file
    nb.metadata = {"kernelspec": {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"},
                   "language_info": {"name": "python"}}
    nbformat.validate(nb)
    return nb


def build(stem: str) -> Path:
    """Write ``notebooks/<stem>.ipynb``; returns its path."""
    path = HERE / f"{stem}.ipynb"
    nbformat.write(notebook(stem), path)
    return path


def main(argv: list[str]) -> int:
    stems = argv or list(NOTEBOOKS)
    for s in stems:
        if s not in NOTEBOOKS:
            print(f"error: unknown notebook {s!r}; allowed: {', '.join(NOTEBOOKS)}", file=sys.stderr)
            return 2
        print("wrote", build(s).relative_to(HERE.parent))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
