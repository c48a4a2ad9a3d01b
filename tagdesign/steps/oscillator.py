"""Build step 50: the tag's LTC6906 settings, a one-tag frequency plan (JSON + BOM), radar profile checks."""

from __future__ import annotations

import warnings

from firmware_config.ltc6906 import (PAPER_TAG_POWER_W, Cell, choose_setting, format_ohms, get_cell,
                                     implied_load_capacitance_f, power_budget, tolerances_of)
from firmware_config.plan import PlanRequirements, capacity_report, plan_for_frequencies

from ..build import BuildContext, BuildStep, StepResult
from ..report import table


def run(ctx: BuildContext) -> StepResult:
    d = ctx.design
    o = d.oscillator
    radar = d.radar
    ctx.progress(0, 4, "oscillator")
    tol = tolerances_of(o)
    s = choose_setting(d.tag.f_mod_hz, o.resistor_series, o.supply_v, tol, warn=False)
    for n in s.notes:  # e.g. the paper's 1.8 V supply, below the datasheet's 2.25 V
        warnings.warn(f"[oscillator] supply_v: {n}", UserWarning, stacklevel=2)
    base = get_cell(o.cell)
    cell = base if o.cell_capacity_c is None else Cell(base.name, base.voltage_v, o.cell_capacity_c,
                                                       base.description + " (capacity from the design file)")
    pb = power_budget(s, cell, o.load_capacitance_f, o.regulator_quiescent_a)
    ctx.progress(1, 4, "oscillator")

    req = PlanRequirements()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        plan = plan_for_frequencies(radar, {"tag-01": d.tag.f_mod_hz}, req, o.resistor_series, o.supply_v, tol)
    for w in caught:
        if "2.25 V datasheet minimum" not in str(w.message):  # already warned once above
            warnings.warn(str(w.message), w.category, stacklevel=2)
    chk = radar.check(req.max_range_m, req.max_speed_mps, req.max_accel_mps2, warn=False)
    cap = capacity_report(radar, req, o.resistor_series, o.supply_v, tol)
    ctx.progress(2, 4, "oscillator")

    from firmware_config.export import write_bom_csv, write_plan_json, write_spectrum_plot

    j = write_plan_json(plan, ctx.path("oscillator/frequency-plan.json"))
    b = write_bom_csv(plan, ctx.path("oscillator/frequency-plan-bom.csv"))
    png = write_spectrum_plot(plan, ctx.path("oscillator/spectrum-occupancy.png"),
                              title=f"{d.name}: tag-01 at {d.tag.f_mod_hz / 1e3:g} kHz on {radar.name} "
                              f"(range ≤ {req.max_range_m:g} m, speed ≤ {req.max_speed_mps:g} m/s)")
    ctx.progress(3, 4, "oscillator")
    arts = [str(p.relative_to(ctx.out_dir)) for p in (j, b, png)]

    t = plan.tags[0]
    br = s.tolerance_breakdown
    f = chk.figures
    summary = {
        "part": o.part, "f_mod_target_khz": s.target_hz / 1e3, "divider_n": s.divider_n, "div_pin": s.div_pin,
        "r_set_ohm": s.r_set_ohm, "r_set_series": s.series, "r_set_part": s.part_description,
        "f_mod_achieved_khz": s.achieved_hz / 1e3, "f_mod_error_pct": s.error * 100,
        "window_lo_khz": s.window_hz[0] / 1e3, "window_hi_khz": s.window_hz[1] / 1e3,
        "window_halfwidth_pct": br["total"] * 100, "resistor_tolerance_pct": br["resistor"] * 100,
        "resistor_tcr_contribution_pct": br["resistor_tcr"] * 100, "oscillator_accuracy_pct": br["oscillator"] * 100,
        "supply_v": s.supply_v, "supply_in_datasheet_range": not s.notes,
        "oscillator_current_ua": pb.oscillator_current_a * 1e6, "tag_power_uw": pb.tag_power_w * 1e6,
        "paper_tag_power_uw": PAPER_TAG_POWER_W * 1e6,
        "battery_current_ua": pb.battery_current_a * 1e6, "battery_life_days": pb.battery_life_s / 86400.0,
        "cell": cell.name, "cell_capacity_mah": cell.capacity_mah,
        "band_lo_khz": t.band_hz[0] / 1e3, "band_hi_khz": t.band_hz[1] / 1e3,
        "clutter_band_hi_khz": plan.geometry.clutter_band_hz[1] / 1e3,
        "plan_conflicts": plan.conflicts(),
        "beat_at_max_range_khz": f["beat_at_max_range_hz"] / 1e3, "doppler_at_max_speed_hz": f["doppler_at_max_speed_hz"],
        "requirement_max_range_m": req.max_range_m,
        "requirement_max_speed_mps": req.max_speed_mps, "requirement_max_accel_mps2": req.max_accel_mps2,
        "radar_violations": list(chk.violations),
        "capacity_tags": cap.capacity, "capacity_no_harmonics_tags": cap.capacity_no_harmonics,
        "paper_capacity_tags": cap.paper_tags, "paper_spacing_bins": cap.paper_spacing_bins,
        "notes": list(s.notes) + list(pb.notes) + [n for n in plan.notes if n not in s.notes],
    }

    rows = [
        ("target f_m", s.target_hz / 1e3, "kHz"),
        ("divider N / DIV pin", f"{s.divider_n} / {s.div_pin}", ""),
        ("R_SET", f"{format_ohms(s.r_set_ohm)} ({s.series})", ""),
        ("achieved f_m", s.achieved_hz / 1e3, "kHz"),
        ("error", s.error * 100, "%"),
        ("worst-case window", f"{s.window_hz[0] / 1e3:.5g} - {s.window_hz[1] / 1e3:.5g}", "kHz"),
        ("window half-width: resistor + TCR + oscillator + extra",
         f"{br['resistor'] * 100:.3g} + {br['resistor_tcr'] * 100:.3g} + {br['oscillator'] * 100:.3g} + "
         f"{br['extra'] * 100:.3g} = {br['total'] * 100:.3g}", "%"),
        ("supply", s.supply_v, "V"),
        ("oscillator current (typical, datasheet line)", pb.oscillator_current_a * 1e6, "µA"),
        ("tag power at the rail (model)", pb.tag_power_w * 1e6, "µW"),
        ("tag power measured in the paper (250 kHz, 1.8 V)", PAPER_TAG_POWER_W * 1e6, "µW"),
        (f"battery life on {cell.name} ({cell.capacity_mah:g} mAh)", pb.battery_life_s / 86400.0, "days"),
    ]
    radar_rows = [
        (f"beat at {req.max_range_m:g} m", f["beat_at_max_range_hz"] / 1e3, "kHz"),
        (f"Doppler at {req.max_speed_mps:g} m/s", f["doppler_at_max_speed_hz"], "Hz"),
        (f"range-Doppler bias at {req.max_speed_mps:g} m/s (v f0/S)", f["range_doppler_bias_m"], "m"),
    ]
    md = [
        f"LTC6906 settings for the tag's f_m = {d.tag.f_mod_hz / 1e3:g} kHz "
        f"(f_OUT = 1 MHz/N · 100 kΩ/R_SET; window = linear sum of resistor tolerance, its TCR over "
        f"{o.temp_min_c:g}-{o.temp_max_c:g} °C, the oscillator's 0.5 %/0.65 % accuracy and any extra margin).\n",
        table(rows),
    ]
    if s.notes:
        md.append("\n".join(f"> **Note:** {n}" for n in s.notes) + "\n")
    c_impl = implied_load_capacitance_f()
    md.append(f"The model's LTC6906 draws "
              f"{pb.oscillator_current_a * 1e6:.3g} µA at {s.achieved_hz / 1e3:.4g} kHz; the paper's "
              f"measured 68 µW at 1.8 V (37.8 µA) is matched by {c_impl * 1e12:.3g} pF of switched load "
              "(switch gates, traces, regulator) - set `[oscillator] load_capacitance_pf` to include it.\n")
    md.append(f"**Radar checks** (requirements: range ≤ {req.max_range_m:g} m, speed ≤ {req.max_speed_mps:g} m/s, "
              f"acceleration ≤ {req.max_accel_mps2:g} m/s², the paper's evaluated conditions; the radar's own "
              f"figures — range resolution, R_MAX, T_C, eq. 9 and eq. 11 — are in the Design section)\n")
    md.append(table(radar_rows))
    md.append(("Violations: " + "; ".join(chk.violations)) if chk.violations else "No requirement is violated.")
    md.append(f"\n**One-tag plan**: fundamental band {t.band_hz[0] / 1e3:.4g}-{t.band_hz[1] / 1e3:.4g} kHz "
              f"(window ± beat at {req.max_range_m:g} m ± Doppler ± main lobe); clutter band below "
              f"{plan.geometry.clutter_band_hz[1] / 1e3:.4g} kHz; "
              + ("no conflicts." if not plan.conflicts() else "conflicts: " + "; ".join(plan.conflicts())))
    md.append(f"\n**Fleet capacity** on {radar.name} (`tagdesign plan --tags N` makes the fleet plan): {cap.assumption}\n")
    md.append(f"![spectrum occupancy]({arts[2]})\n")
    ctx.progress(4, 4, "oscillator")
    return StepResult(summary=summary, report_md="\n".join(md), artifacts=arts, data={"setting": s, "plan": plan,
                      "power": pb, "radar_check": chk, "capacity": cap}, title="Oscillator and frequency plan")


STEP = BuildStep(name="oscillator", order=50, run=run, description="LTC6906 R_SET/DIV, one-tag plan, BOM, radar checks",
                 heavy_imports=("matplotlib.pyplot",))
