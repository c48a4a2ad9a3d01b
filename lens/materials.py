"""Dielectric materials for mmWave lenses, with sources.

Values are room-temperature figures near 10–30 GHz; loss tangents of plastics vary by grade and
(for 3D prints) by infill and print direction, so treat them as design starting points and
replace them with a measurement of the stock you machine or print.

References
----------
.. [Lamb96] J. W. Lamb, "Miscellaneous data on materials for millimetre and submillimetre
   optics", Int. J. Infrared Millim. Waves 17(12), 1996.
.. [Riddle03] B. Riddle, J. Baker-Jarvis, J. Krupka, "Complex permittivity measurements of
   common plastics over variable temperatures", IEEE Trans. MTT 51(3), 2003.
.. [CLec] C-Lec Plastics, Rexolite 1422 datasheet (εr 2.53, tan δ 6.6e-4 at 10 GHz).
.. [Felicio16] J. M. Felício et al., "Complex permittivity and anisotropy measurement of
   3D-printed PLA at microwaves and millimeter-waves", ICECom 2016.
.. [DragonFly] Harisha, Hester, Eid, DragonFly, section 4.1 (PTFE lens).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import LensError


@dataclass(frozen=True)
class Material:
    """A lens dielectric.

    Parameters
    ----------
    name : str
        Display name.
    eps_r : float
        Relative permittivity (dimensionless, >= 1).
    loss_tangent : float
        Dielectric loss tangent tan δ (dimensionless, >= 0).
    density_kg_m3 : float
        Mass density (kg/m³).
    source : str
        Where the figures come from.
    """

    name: str
    eps_r: float
    loss_tangent: float
    density_kg_m3: float
    source: str

    @property
    def refractive_index(self) -> float:
        """Refractive index n = √εr (dimensionless; non-magnetic material)."""
        return self.eps_r**0.5


MATERIALS: dict[str, Material] = {
    "PTFE": Material("PTFE", 2.1, 2.0e-4, 2200.0, "Lamb 1996; DragonFly §4.1 (machined PTFE lens)"),
    "HDPE": Material("HDPE", 2.35, 3.0e-4, 950.0, "Lamb 1996"),
    "Rexolite": Material("Rexolite 1422", 2.53, 6.6e-4, 1050.0, "C-Lec Rexolite 1422 datasheet; Riddle 2003"),
    "PLA": Material("PLA (3D printed, 100 % infill)", 2.8, 0.015, 1240.0, "Felício 2016 (2.75, 0.011); issue #3 figures"),
    "ABS": Material("ABS (3D printed, 100 % infill)", 2.5, 0.006, 1040.0, "Riddle 2003 (≈2.48, ≈0.005 near 10 GHz)"),
}


def get_material(name: str) -> Material:
    """Look up a built-in lens material by name (case-insensitive).

    Parameters
    ----------
    name : str
        One of :data:`MATERIALS` (``PTFE``, ``HDPE``, ``Rexolite``, ``PLA``, ``ABS``).

    Returns
    -------
    Material
        The material with its εr, tan δ, density (kg/m³) and source.

    Raises
    ------
    LensError
        If the name is not a built-in material.
    """
    for key, mat in MATERIALS.items():
        if key.lower() == name.lower():
            return mat
    raise LensError(
        f"lens material {name!r} is not built in; allowed: {', '.join(MATERIALS)} "
        "or 'custom' with eps_r, loss_tangent and density_g_cm3"
    )


# --------------------------------------------------------------------------------------------
# Loss and mass
# --------------------------------------------------------------------------------------------
C0_M_S = 299_792_458.0
"""Speed of light in vacuum (m/s)."""


def attenuation_np_per_m(material: Material, frequency_hz: float) -> float:
    """Field attenuation constant of a low-loss dielectric, ``alpha = pi f sqrt(eps_r) tan_delta / c`` (Np/m).

    From k = k0 sqrt(eps_r (1 - j tan_delta)) ~ k0 sqrt(eps_r) (1 - j tan_delta / 2) for tan_delta << 1.

    Parameters
    ----------
    material : Material
    frequency_hz : float
        Frequency (Hz), > 0.

    Returns
    -------
    float
        alpha (Np/m); the power falls as exp(-2 alpha L).
    """
    if not frequency_hz > 0:
        raise LensError(f"frequency {frequency_hz!r} Hz: must be > 0", "frequency_hz", frequency_hz, "> 0")
    return math.pi * frequency_hz * math.sqrt(material.eps_r) * material.loss_tangent / C0_M_S


def dielectric_loss_db(material: Material, path_length_m, frequency_hz: float):
    """One-way dielectric power loss along a path inside the material (dB, positive = loss).

    Parameters
    ----------
    material : Material
    path_length_m : float or ndarray
        Geometric path length inside the dielectric (m).
    frequency_hz : float
        Frequency (Hz).

    Returns
    -------
    float or ndarray
        ``20 log10(e) alpha L`` (dB). A retrodirective tag passes the lens twice: double it for RCS.
    """
    return 20.0 * math.log10(math.e) * attenuation_np_per_m(material, frequency_hz) * path_length_m


def normal_reflectance(eps_r: float) -> float:
    """Power reflectance of one air-dielectric surface at normal incidence, ``((n-1)/(n+1))^2`` (dimensionless)."""
    n = math.sqrt(eps_r)
    return ((n - 1.0) / (n + 1.0)) ** 2


def surface_reflection_loss_db(eps_r: float, surfaces: int = 2) -> float:
    """One-way loss from reflections at ``surfaces`` uncoated surfaces at normal incidence (dB, positive = loss)."""
    return -10.0 * surfaces * math.log10(1.0 - normal_reflectance(eps_r))


def mass_kg(material: Material, volume_m3: float) -> float:
    """Mass of ``volume_m3`` (m^3) of the material (kg)."""
    return material.density_kg_m3 * volume_m3
