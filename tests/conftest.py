"""Test configuration: headless plotting, seeded randomness helpers, CLI runner."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("PYVISTA_OFF_SCREEN", "true")

import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def cli():
    """Run ``python -m tagdesign ARGS`` in a subprocess: returns (exit status, stdout, stderr)."""
    return _run_cli


def _run_cli(*args: str, cwd: Path | None = None, timeout: float = 600) -> tuple[int, str, str]:
    proc = subprocess.run([sys.executable, "-m", "tagdesign", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return proc.returncode, proc.stdout, proc.stderr
