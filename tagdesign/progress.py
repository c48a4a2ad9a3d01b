"""Progress reporting for long work (sweeps, simulations, long captures).

Lower packages take a ``progress`` callable ``progress(done, total, what)`` and never print;
the command line passes :func:`stderr_progress`.
"""

from __future__ import annotations

import sys
import time
from typing import Callable

ProgressFn = Callable[[int, int, str], None]


class StderrProgress:
    """A progress callback printing ``what: done/total (pct) elapsed, eta`` to stderr.

    On a terminal it redraws one line; otherwise it prints a line every ``step_pct`` percent so
    logs stay short. Calls are throttled to ``min_interval_s``.
    """

    def __init__(self, step_pct: float = 10.0, min_interval_s: float = 0.2, stream=None):
        self.step_pct, self.min_interval_s = step_pct, min_interval_s
        self.stream = stream if stream is not None else sys.stderr
        self._t0: dict[str, float] = {}
        self._last_pct: dict[str, float] = {}
        self._last_t = 0.0

    def __call__(self, done: int, total: int, what: str) -> None:
        now = time.monotonic()
        t0 = self._t0.setdefault(what, now)
        pct = 100.0 * done / total if total else 100.0
        tty = getattr(self.stream, "isatty", lambda: False)()
        finished = done >= total
        if tty:
            if not finished and now - self._last_t < self.min_interval_s:
                return
        else:
            last = self._last_pct.get(what, -1e9)
            if not finished and pct - last < self.step_pct:
                return
            self._last_pct[what] = pct
        self._last_t = now
        el = now - t0
        eta = f", ~{el / done * (total - done):.0f} s left" if done and not finished else ""
        msg = f"{what}: {done}/{total} ({pct:5.1f} %) {el:6.1f} s elapsed{eta}"
        if tty:
            self.stream.write("\r" + msg + ("\n" if finished else ""))
        else:
            self.stream.write(msg + "\n")
        self.stream.flush()
        if finished:
            self._t0.pop(what, None)
            self._last_pct.pop(what, None)


def stderr_progress() -> StderrProgress:
    """A fresh :class:`StderrProgress` for one command."""
    return StderrProgress()


def no_progress(done: int, total: int, what: str) -> None:
    """A progress callback that does nothing."""
