"""Print how many tags fit on the paper's radar under different assumptions (the table in docs/firmware-config.md).

Run from the repository root:  PYTHONPATH=. python benchmarks/plan_capacity.py
"""

from __future__ import annotations

import time
import warnings

from firmware_config.ltc6906 import Tolerances
from firmware_config.plan import PlanRequirements, capacity_report, plan_capacity
from firmware_config.radar import get_profile


def main() -> None:
    warnings.simplefilter("ignore")
    prof = get_profile("dragonfly-24ghz")
    t0 = time.perf_counter()
    print("| max range (m) | max speed (m/s) | harmonics kept | resistors | oscillator window | tags |")
    print("|---|---|---|---|---|---|")
    for r, v in ((50, 10), (20, 5), (10, 2), (5, 1)):
        for mh in (1, 3, 5, 9):
            for series in ("E96", "E192"):
                n = plan_capacity(prof, PlanRequirements(max_range_m=r, max_speed_mps=v, max_harmonic=mh), series)
                print(f"| {r} | {v} | {'none' if mh == 1 else f'up to {mh}'} | {series} | datasheet, 0-70 °C | {n} |")
    # what a trimmed oscillator (no tolerance window) and a single static line would give
    trimmed = Tolerances(resistor_tolerance=1e-9, resistor_tcr_per_c=0.0, temp_min_c=25, temp_max_c=25)
    for r, v in ((50, 10), (1, 0)):
        n = plan_capacity(prof, PlanRequirements(max_range_m=r, max_speed_mps=v, max_harmonic=1), "E192",
                          tolerances=trimmed)
        print(f"| {r} | {v} | none | E192 | 1 % resistor -> 0, 25 °C (0.5 % only) | {n} |")
    rep = capacity_report(prof)
    print()
    print(rep.assumption)
    print(f"\n({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
