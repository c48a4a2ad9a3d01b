"""Print the F = 20 mm PTFE lens design space (the numbers behind docs/lens.md) and ray-trace timings.

Run: ``python benchmarks/lens_design_space.py`` from the repository root.
"""

from __future__ import annotations

import math
import time
import warnings


from lens.equations import centered_grid_points_m, lens_geometry
from lens.errors import LensError, LensWarning
from lens.materials import get_material, mass_kg
from lens.raytrace import focal_surface, pixel_beam_map, spherical_aberration, tir_free_semi_aperture_m

LAM = 299_792_458.0 / 24.125e9
XY = centered_grid_points_m(7.35e-3, pixel_count=29)


def row(rule: str, D_mm: float, board_mm: float | None) -> str:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LensWarning)
        try:
            g = lens_geometry(2.1, 20e-3, D_mm * 1e-3, 3e-3, radius_from=rule, edge_thickness_m=1e-3, wavelength_m=LAM)
        except LensError as exc:
            return f"| {rule} | {D_mm:g} | impossible: {str(exc)[:60]}... |"
        d = g.back_focal_distance_m if board_mm is None else board_mm * 1e-3
        bm = pixel_beam_map(g, XY, d)
        sa = spherical_aberration(g)
        fs = focal_surface(g, n_angles=2)
    tir = 2 * tir_free_semi_aperture_m(g) * 1e3
    fov = math.degrees(2 * bm.off_axis_rad.max())
    m = mass_kg(get_material("PTFE"), g.volume_m3) * 1e3
    return (f"| {rule} | {D_mm:g} | {g.radius_m * 1e3:.2f} | {g.center_thickness_m * 1e3:.2f} | "
            f"{g.focal_length_thick_m * 1e3:.2f} | {g.back_focal_distance_m * 1e3:.2f} | {fs.focus_distance_m[0] * 1e3:.2f} | "
            f"{(sa.paraxial_focus_m - sa.marginal_focus_m) * 1e3:.2f} | {tir:.1f} | {d * 1e3:.2f} | {fov:.1f} | "
            f"{bm.efficiency.mean():.3f} | {bm.efficiency.min():.3f} | {m:.2f} |")


def main() -> None:
    print("| rule | D (mm) | R (mm) | t_c (mm) | EFL (mm) | BFD (mm) | on-axis best focus (mm) | LSA (mm) | "
          "TIR-free D (mm) | board (mm) | FOV traced (deg) | eff. mean | eff. min | mass (g) |")
    print("|" + "---|" * 14)
    for rule in ("eq13", "back_focal_distance"):
        for D in (16, 20, 22, 26, 30, 34):
            print(row(rule, D, 20.0))
    print()
    g = lens_geometry(2.1, 20e-3, 20e-3, 3e-3, radius_from="back_focal_distance", edge_thickness_m=1e-3, wavelength_m=LAM)
    for n in (29, 113, 441):
        xy = centered_grid_points_m(7.35e-3 * (29 / n) ** 0.5, pixel_count=n)
        t = time.perf_counter()
        pixel_beam_map(g, xy, 20e-3)
        print(f"pixel_beam_map: {n} pixels, 300 rays each: {time.perf_counter() - t:.2f} s")


if __name__ == "__main__":
    main()
