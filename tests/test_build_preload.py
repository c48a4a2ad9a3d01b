"""The parallel build's pre-fork imports (tagdesign.build_preload)."""

import sys

from tagdesign.build_preload import HEAVY_MODULES, preload_for_fork


def test_preload_imports_the_heavy_modules_once():
    done = preload_for_fork()
    assert "cadquery" in done and "matplotlib.pyplot" in done
    for name in done:
        assert name in sys.modules and name in HEAVY_MODULES


def test_steps_declare_only_known_heavy_imports():
    """Each step's ``heavy_imports`` (what a parallel build preloads for it) names modules of HEAVY_MODULES;
    the steps that make CAD declare none (all of them are preloaded)."""
    from tagdesign.build import discover_steps

    steps = {s.name: s for s in discover_steps()}
    for s in steps.values():
        assert s.heavy_imports is None or set(s.heavy_imports) <= set(HEAVY_MODULES), s.name
    assert steps["lens"].heavy_imports is None and steps["array"].heavy_imports is None
    assert "cadquery" not in steps["design"].heavy_imports + steps["oscillator"].heavy_imports
    assert preload_for_fork(()) == []
