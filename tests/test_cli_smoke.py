"""One real ``python -P -m tagdesign`` subprocess per command (everything else runs in-process
through the ``cli`` fixture): the entry point, exit statuses and output streams of a fresh
interpreter, importing the same tagdesign as the suite (see ``tests/conftest.py``)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import MODE, UNDER_TEST, subprocess_env, tagdesign_command

COMMANDS = ("build", "check", "emulate", "init", "link", "oscillator", "plan", "simulate", "sweep", "track", "verify")
# never imported by `tagdesign --help` (each costs 0.1-2 s of start-up; the track command imports
# localizer.pipeline, scipy.fft and numba only when a track runs)
HEAVY = ("cadquery", "OCP", "vtk", "vtkmodules", "pyvista", "trimesh", "skrf", "h5py", "matplotlib", "ezdxf",
         "serial", "scipy.fft", "scipy.optimize", "scipy.stats", "scipy.signal", "scipy.interpolate", "numba",
         "lens.equations", "localizer.pipeline", "tagdesign.design", "tagdesign.build", "tagdesign.link")


def run(*args: object, cwd: Path, timeout: float = 300, command: list[str] | None = None,
        env: dict[str, str] | None = None):
    """Run the real command line; returns the CompletedProcess (text mode)."""
    argv = (command or tagdesign_command()) + [str(a) for a in args]
    return subprocess.run(argv, capture_output=True, text=True, cwd=cwd, env=env or subprocess_env(), timeout=timeout)


def _assert_clean_error(proc, status: int, needle: str) -> None:
    assert proc.returncode == status, proc.stderr + proc.stdout
    assert "Traceback" not in proc.stderr and needle in proc.stderr, proc.stderr


@pytest.fixture(scope="module")
def capture(tmp_path_factory):
    """A 0.1 s single-tag capture (made in-process) for the commands that read one."""
    from localizer.scenarios import make_scenario
    from localizer.simulate import simulate_to_capture

    d = tmp_path_factory.mktemp("smoke")
    return simulate_to_capture(make_scenario("static", seed=5, duration_s=0.1), d / "static.h5", seed=5)


def test_subprocess_imports_the_tagdesign_under_test(tmp_path):
    proc = subprocess.run([sys.executable, "-P", "-c", "import tagdesign; print(tagdesign.__file__)"],
                          capture_output=True, text=True, cwd=tmp_path, env=subprocess_env(), timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()).resolve().parent == UNDER_TEST


def test_help_lists_every_command_without_heavy_imports(tmp_path):
    """``tagdesign --help`` (the console script when installed) imports none of the heavy libraries."""
    script = Path(sys.executable).with_name("tagdesign")
    cmd = [str(script)] if MODE == "installed" and script.exists() else tagdesign_command()
    proc = subprocess.run([*cmd, "--help"], capture_output=True, text=True, cwd=tmp_path, timeout=60,
                          env={**subprocess_env(), "PYTHONPROFILEIMPORTTIME": "1"})
    assert proc.returncode == 0, proc.stderr
    for name in COMMANDS:
        assert re.search(rf"^\s+{name}\s", proc.stdout, re.M), name
    imported = _imported(proc.stderr)
    assert len(imported) > 20  # the import-time profile was written
    heavy = sorted(m for m in imported if any(m == h or m.startswith(h + ".") for h in HEAVY))
    assert not heavy, f"`tagdesign --help` imports {heavy[:8]}"


def test_init_then_check(tmp_path):
    proc = run("init", "d.toml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    proc = run("check", "d.toml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "dragonfly" in proc.stdout


def test_check_bad_input(tmp_path, cli):
    """In-process (``check`` has its one subprocess above; ``verify``'s bad input is the subprocess one)."""
    rc, _, err = cli("check", "missing.toml", cwd=tmp_path)
    assert rc == 2 and "Traceback" not in err and "missing.toml" in err, err


def _imported(stderr: str) -> set[str]:
    """The modules named in a ``PYTHONPROFILEIMPORTTIME=1`` process's import-time profile."""
    return {ln.split("|")[-1].strip() for ln in stderr.splitlines() if ln.startswith("import time:")}


def test_build(tmp_path):
    """A (parallel, the default --jobs 2) build of steps that make no CAD never imports CadQuery/OCP."""
    argv = tagdesign_command("build", "--out", "out", "--only", "design", "oscillator", "--quiet")
    proc = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=300,
                          env={**subprocess_env(), "PYTHONPROFILEIMPORTTIME": "1"})
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["design_name"] == "dragonfly-24ghz" and "oscillator" in s
    imported = _imported(proc.stderr)
    assert "tagdesign.build" in imported  # the import-time profile was written
    cad = sorted(m for m in imported if m.split(".")[0] in ("cadquery", "OCP", "pyvista", "vtk", "trimesh"))
    assert not cad, f"`tagdesign build --only design oscillator` imports {cad[:8]}"


def test_link(tmp_path):
    proc = run("link", "--distance-m", "3", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "[radar]" in proc.stdout and "SNR" in proc.stdout


def test_oscillator(tmp_path):
    """A command that makes no plot: matplotlib is not imported (the CLI sets the Agg backend through
    MPLBACKEND until a command imports it)."""
    proc = run("oscillator", "250k", "--json", cwd=tmp_path,
               env={**subprocess_env(), "MPLBACKEND": "TkAgg", "PYTHONPROFILEIMPORTTIME": "1"})
    assert proc.returncode == 0, proc.stderr
    imported = _imported(proc.stderr)
    assert "tagdesign.cli" in imported and not {"matplotlib", "localizer.pipeline"} & imported
    assert json.loads(proc.stdout)["setting"]["achieved_hz"] == pytest.approx(250e3, rel=0.01)


def test_plan(tmp_path):
    proc = run("plan", "--tags", "2", "--out", "plan", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len(json.loads((tmp_path / "plan" / "frequency-plan.json").read_text())["tags"]) == 2


def test_simulate(tmp_path):
    proc = run("simulate", "--scenario", "bench", "--out", "b.h5", "--duration-s", "0.02", "--seed", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "b.h5").stat().st_size > 0 and "wrote" in proc.stdout


def test_sweep(tmp_path):
    proc = run("sweep", "--out", "sw", "--pitch-mm", "7.35", "--pixel-counts", "1,5", "--focal-mm", "20",
               "--aperture-mm", "20", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert len((tmp_path / "sw" / "sweep.csv").read_text().splitlines()) == 1 + 2


def test_track(tmp_path, capture):
    proc = run("track", capture, "--out", "t.csv", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "error statistics" in proc.stdout and (tmp_path / "t.csv").exists()


def test_verify_bad_input(tmp_path):
    from tagdesign.design import default_design_path

    _assert_clean_error(run("verify", default_design_path(), "--capture", "/nonexistent/cap.h5", "--distance-m", "3", "--out", "r",
                            "--quiet", cwd=tmp_path), 2, "file not found")


def test_emulate_streams_to_a_reader(tmp_path):
    """``emulate --pty``: prints the pty, streams a simulated capture to a reader, exits 0."""
    from localizer.capture import CaptureReader
    from localizer.serial_port import SerialChirpReader

    cap = tmp_path / "st.h5"
    proc = subprocess.Popen(tagdesign_command("emulate", "--pty", "--scenario", "static", "--duration", "0.05",
                                              "--sim-out", cap, "--speed", "0", "--reader-timeout", "60", "--quiet"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            env=subprocess_env())
    try:
        first = proc.stdout.readline()
        assert first.startswith("pty: /dev/"), first + proc.stderr.read()
        with CaptureReader(cap) as r:
            prof, n = r.profile, r.n_chirps
        with SerialChirpReader.for_profile(first.split()[1], prof, idle_timeout_s=30) as rd:
            got = list(rd.chirps())
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert len(got) == n > 0 and "sent " in out
