"""PCB substrates for the patch array, with sources.

References
----------
.. [RO4350B] Rogers Corp., RO4000 series datasheet: RO4350B design Dk 3.66 (process Dk 3.48),
   Df 0.0037 at 10 GHz.
.. [RO4003C] Rogers Corp., RO4000 series datasheet: RO4003C design Dk 3.55, Df 0.0027 at 10 GHz.
.. [RO3003] Rogers Corp., RO3000 series datasheet: RO3003 design Dk 3.00, Df 0.0010 at 10 GHz.
.. [FR4] Typical FR-4 laminate: εr ≈ 4.4, tan δ ≈ 0.02 (poor at 24 GHz; for comparison only).
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import ArrayError


@dataclass(frozen=True)
class Substrate:
    """A PCB laminate.

    Parameters
    ----------
    name : str
        Laminate name.
    eps_r : float
        Design dielectric constant (dimensionless).
    loss_tangent : float
        Dissipation factor tan δ (dimensionless).
    source : str
        Datasheet the figures come from.
    """

    name: str
    eps_r: float
    loss_tangent: float
    source: str


SUBSTRATES: dict[str, Substrate] = {
    "RO4350B": Substrate("RO4350B", 3.66, 0.0037, "Rogers RO4000 datasheet (design Dk)"),
    "RO4003C": Substrate("RO4003C", 3.55, 0.0027, "Rogers RO4000 datasheet (design Dk)"),
    "RO3003": Substrate("RO3003", 3.00, 0.0010, "Rogers RO3000 datasheet (design Dk)"),
    "FR4": Substrate("FR-4", 4.4, 0.02, "typical FR-4 laminate"),
}


def get_substrate(name: str) -> Substrate:
    """Look up a built-in substrate by name (case-insensitive, dashes ignored).

    Parameters
    ----------
    name : str
        One of :data:`SUBSTRATES`.

    Returns
    -------
    Substrate

    Raises
    ------
    ArrayError
        If the name is not built in.
    """
    norm = name.replace("-", "").lower()
    for key, sub in SUBSTRATES.items():
        if key.replace("-", "").lower() == norm:
            return sub
    raise ArrayError(
        f"substrate {name!r} is not built in; allowed: {', '.join(SUBSTRATES)} "
        "or 'custom' with eps_r and loss_tangent"
    )
