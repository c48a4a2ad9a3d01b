"""What a parallel build loads once, before it forks its step processes (:func:`tagdesign.build.run_build`).

The lens, array and fab steps each import CadQuery/OCP (~3 s of CPU and ~0.5 GB resident on the shared
2-core machine), matplotlib and pyvista. Imported in the parent, they are shared copy-on-write by the
forked processes instead of being imported once per process.
"""

from __future__ import annotations

import importlib

HEAVY_MODULES = ("cadquery", "matplotlib.pyplot", "pyvista", "trimesh")
"""Libraries imported before the fork."""


def preload_for_fork(modules: tuple[str, ...] = HEAVY_MODULES) -> list[str]:
    """Import ``modules`` (default :data:`HEAVY_MODULES`) and, with matplotlib, load its default font;
    returns the modules imported.

    A library that is missing is skipped here: the step that needs it reports the error.
    """
    done = []
    for name in modules:
        try:
            importlib.import_module(name)
            done.append(name)
        except Exception:  # noqa: BLE001 - a missing optional library fails later in the step that needs it
            pass
    if "matplotlib.pyplot" not in done:
        return done
    try:  # every process's first text would otherwise read and parse the font file again
        from matplotlib import font_manager

        font_manager.get_font(font_manager.findfont(font_manager.FontProperties()))
    except Exception:  # noqa: BLE001 - warm-up only
        pass
    return done
