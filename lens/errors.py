"""Errors and warnings raised by the lens package.

A :class:`LensError` is raised for a lens that cannot be built or analysed (for example an
aperture wider than the sphere allows). Its message names the parameter, the value and what is
allowed; ``tagdesign``'s command line reports it as bad input (exit status 2). The optional
``parameter``/``value``/``allowed`` attributes let a caller (the design loader) re-label the error
with its own key names.

A :class:`LensWarning` flags a usable but suspicious lens (a thin-lens focal length that is off
from the thick-lens one by more than a few percent, a board far out of focus) and says how to fix it.
"""

from __future__ import annotations

from typing import Any


class LensError(ValueError):
    """A lens parameter outside what can be built; the message names field, value and allowed range.

    Parameters
    ----------
    message : str
        Full human-readable message.
    parameter : str, optional
        Name of the offending Python parameter, SI (e.g. ``"aperture_m"``).
    value : Any, optional
        The offending value, in the parameter's SI unit.
    allowed : str, optional
        What would be allowed, in words.
    """

    def __init__(self, message: str, parameter: str | None = None, value: Any = None, allowed: str | None = None):
        super().__init__(message)
        self.parameter, self.value, self.allowed = parameter, value, allowed


class LensWarning(UserWarning):
    """Suspicious but buildable lens; the message says by how much and how to fix it."""
