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
        Three variants:

        * **default** — F = 20 mm, pitch 7.35 mm (the paper's);
        * **F = 24 mm** — a longer focal length with the same pixels: each pixel's beam swings less
          per millimetre of offset, so the field of view shrinks (eq. 12, AOF = 2 atan(h/2F));
        * **F = 24 mm, pitch 8.8 mm** — the pitch scaled with F (7.35 × 24/20) restores the field of
          view.

        With `radius_from = "back_focal_distance"` the lens is designed so that its paraxial focus
        lies F behind its back vertex, so the board goes to `distance_mm = F`.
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

        designs = {
            "default": base,
            "F = 24 mm": variant("f24", focal_length_mm=24.0, distance_mm=24.0),
            "F = 24 mm, pitch 8.8 mm": variant("f24-p8p8", focal_length_mm=24.0, distance_mm=24.0, pitch_mm=8.8),
        }
        print((out / "f24-p8p8.toml").read_text().split("[array]")[1].split("[board]")[0])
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
                         math.degrees(2 * beams.off_axis_rad.max()), beams.efficiency.mean(), beams.efficiency.min(),
                         mass_kg(d.lens.material, geom.volume_m3) * 1e3])
        display(Markdown(table(rows, header=("variant", "R (mm)", "t_c (mm)", "BFD (mm)", "span h (mm)",
                                             "FOV eq. 12 (deg)", "FOV traced (deg)", "eff. mean", "eff. min",
                                             "mass (g)"))))
        '''),
        md("""
        "FOV traced" is the angle between the ray-traced beam peaks of the two outermost pixels; the
        tag's coverage is that plus the width of the outer beams (notebook 02). The beam directions
        of every pixel, as seen from the front of the tag (a pixel at +x looks towards −x):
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

        We keep **F = 24 mm, pitch 8.8 mm**: in the table above it covers about the same field as the
        paper's tag with a thinner, lighter lens and a better worst pixel. The toolkit's ray-trace figure shows plane
        waves through both surfaces with the focal surface, the pixel → beam map, and the
        efficiency and defocus per pixel.
        """),
        code('''
        from lens import plots

        d, geom, dist, beams = lenses["F = 24 mm, pitch 8.8 mm"]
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
        At 24 GHz the lens is only about 1.6 wavelengths across, so millimetres of geometric blur
        still leave a nearly plane exit wavefront (Strehl ratio close to 1): what costs the outer
        pixels is vignetting, not defocus.

        ## 5. CAD: lens, holder and clamp ring

        The solids are in millimetres in the TAG frame (origin where the optical axis meets the
        patch plane, +z out of the tag). The holder is a spacer with the board's outline and its
        four M2.5 mounting holes; it fixes the lens's back vertex `distance_mm` above the patches.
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
        tagdesign check f24-p8p8.toml
        tagdesign build f24-p8p8.toml --out build/
        ```

        The lens step writes `build/lens/*.step`, `*.stl`, `raytrace.png` and `render.png`, and its
        figures go to `build/summary.json` under `"lens"`. See `docs/lens.md` for the conventions
        (which F, which span h) and the numbers of the default design.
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


NOTEBOOKS = {
    "01-design-and-export": nb01,
    "04-oscillators-and-frequency-plan": nb04,
}


def build(stem: str) -> Path:
    nb = nbformat.v4.new_notebook()
    nb.cells = NOTEBOOKS[stem]()
    nb.metadata = {"kernelspec": {"name": "python3", "display_name": "Python 3 (ipykernel)", "language": "python"},
                   "language_info": {"name": "python"}}
    nbformat.validate(nb)
    path = HERE / f"{stem}.ipynb"
    nbformat.write(nb, path)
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
