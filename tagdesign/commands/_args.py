"""Shared argument types and the one overwrite rule of every command that writes a file.

Argument types
    :func:`number` builds an ``argparse`` type for a finite float (or integer) inside a range;
    :data:`POSITIVE_S` & co. are the common ones. A bad value is an argparse usage error, so it
    exits 2 with one line that names the option's value and the allowed range
    (``argument --stop-after: -5 is not allowed; allowed: a finite number > 0 and <= 1e+06 (seconds)``).

Overwrite rule
    No command overwrites a file it did not write unless told to: :class:`Outputs` (in
    :mod:`tagdesign.commands._outputs`) refuses an existing path (exit 2) unless ``--force`` is
    given, then replaces only regular files, and only once the whole command succeeded.
    ``build`` follows the same rule for its output directory (see :mod:`tagdesign.build`);
    ``--force`` is added with :func:`add_force`.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

from ._outputs import Outputs, check_new_file  # noqa: F401  (the overwrite rule lives there; re-exported)

MAX_SECONDS = 1.0e6
"""Upper bound of every duration/timeout option (s): about 11.6 days, far beyond any session."""


def number(*, gt: float | None = None, ge: float | None = None, le: float | None = None, lt: float | None = None,
           integer: bool = False, unit: str = "") -> Callable[[str], float]:
    """An argparse ``type=`` for a finite number within bounds.

    Parameters
    ----------
    gt, ge, le, lt : float, optional
        Bounds (exclusive ``gt``/``lt``, inclusive ``ge``/``le``).
    integer : bool
        Accept integers only (returns ``int``).
    unit : str
        Unit for the message (``"seconds"``).

    Returns
    -------
    callable
        ``str -> float`` (or ``int``) raising :class:`argparse.ArgumentTypeError` with the
        allowed range; NaN and infinities are always refused.
    """
    parts = [f"{op} {int(v)}" if integer and float(v).is_integer() else f"{op} {v:g}"
             for op, v in ((">", gt), (">=", ge), ("<", lt), ("<=", le)) if v is not None]  # exact integer bounds
    allowed = f"{'an integer' if integer else 'a finite number'}{' ' + ' and '.join(parts) if parts else ''}" \
              + (f" ({unit})" if unit else "")

    def convert(text: str) -> float:
        shown = text if len(text) <= 40 else text[:37] + "..."
        try:
            if integer:
                v: float = int(text.strip(), 10)
            else:
                v = float(text)
        except (ValueError, OverflowError):
            raise argparse.ArgumentTypeError(f"{shown!r} is not {'an integer' if integer else 'a number'}; "
                                             f"allowed: {allowed}") from None
        ok = (math.isfinite(v) and (gt is None or v > gt) and (ge is None or v >= ge)
              and (lt is None or v < lt) and (le is None or v <= le))
        if not ok:
            raise argparse.ArgumentTypeError(f"{shown} is not allowed; allowed: {allowed}")
        return v

    convert.__name__ = "integer" if integer else "number"  # argparse names the type in its messages
    return convert


POSITIVE_S = number(gt=0.0, le=MAX_SECONDS, unit="seconds")
"""A duration or timeout: finite, > 0, at most :data:`MAX_SECONDS`."""
INTERVAL_S = number(ge=0.01, le=3600.0, unit="seconds")
"""A reporting interval: 10 ms to one hour."""
SNR_DB = number(ge=-100.0, le=200.0, unit="dB")
"""An SNR or threshold in dB."""
SEED = number(ge=0, le=2**63 - 1, integer=True)
"""A random seed: a non-negative integer (numpy refuses negative seeds)."""
BAUDRATE = number(ge=50, le=100_000_000, integer=True, unit="bit/s")
"""A serial line rate."""
VOLTS_PER_LSB = number(gt=0.0, le=1.0e3, unit="V per ADC code")
"""An ADC scale."""


def add_force(p: argparse.ArgumentParser, what: str) -> None:
    """Add ``--force``: allow replacing ``what`` when it exists (never a file the command did not write otherwise)."""
    p.add_argument("--force", action="store_true",
                   help=f"replace {what} if it exists (regular files only; without it an existing file is never "
                        "overwritten: exit 2)")
