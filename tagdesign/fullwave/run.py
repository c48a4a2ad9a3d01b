"""Driver of the full-wave reference: one Meep run per distinct feed position, as independent tasks.

Each run is :mod:`tagdesign.fullwave.meep_lens` in a child process under the Python Meep is built
for (Debian's ``python3-meep`` is built for ``/usr/bin/python3`` and its numpy, not for a venv),
with a JSON input and JSON + NPZ outputs (no pickle). The child prints ``@@progress`` lines; the
driver turns them into progress and an ETA.

Many runs (feeds, designs, resolutions) are independent tasks on Dask (``dask.distributed``): a local
cluster by default, or a running scheduler given by address (``scheduler="tcp://host:8786"``; the
work directory must then be on a filesystem the workers share). One large model on many cores is
Meep's own MPI build instead (``apt-get install python3-meep-mpi-default``; ``mpirun -np N
/usr/bin/python3 meep_lens.py IN.json OUT``), see docs/fullwave.md.

Symmetry: the square grid behind the round lens is invariant under the 8 symmetries of the square
(mirrors in x, y and the diagonal). Pixels related by them have mirrored beams, so only one
representative per orbit is simulated (|x| >= |y| >= 0); the x-polarized feed is kept, i.e. the
diagonal mirror, which swaps the polarization, is taken as a symmetry of the beam (the analytic
model is polarization-blind too).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

INSTALL_HINT = "apt-get install -y python3-meep python3-matplotlib"
"""The command that installs the solver (Debian/Ubuntu)."""

SCRIPT = Path(__file__).with_name("meep_lens.py")
ProgressFn = Callable[[str], None]


class FullwaveError(RuntimeError):
    """The full-wave solver is missing or a run failed (the message says which and what to do)."""


def find_python(python: str | None = None) -> str:
    """The interpreter that has Meep: ``python``, $TAGDESIGN_MEEP_PYTHON, or /usr/bin/python3."""
    return python or os.environ.get("TAGDESIGN_MEEP_PYTHON") or "/usr/bin/python3"


def meep_version(python: str | None = None) -> str:
    """Meep's version under ``python`` (see :func:`find_python`).

    Raises
    ------
    FullwaveError
        If that interpreter is missing or cannot import meep; the message gives the install command.
    """
    py = find_python(python)
    if shutil.which(py) is None and not Path(py).exists():
        raise FullwaveError(f"the full-wave solver needs {py} with Meep; install it with: {INSTALL_HINT}")
    try:
        r = subprocess.run([py, "-c", "import meep; print(meep.__version__)"], capture_output=True, text=True,
                           timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise FullwaveError(f"cannot run {py} ({exc}); install the solver with: {INSTALL_HINT}") from None
    lines = [ln for ln in r.stdout.splitlines() if ln.strip() and not ln.startswith("Elapsed")]
    if r.returncode != 0 or not lines:
        raise FullwaveError(f"Meep is not importable by {py} ({(r.stderr.strip().splitlines() or ['no output'])[-1]}); "
                            f"install it with: {INSTALL_HINT}")
    return lines[0].strip()


# --------------------------------------------------------------------------------------------
# Cases
# --------------------------------------------------------------------------------------------
def distinct_positions(xy_m: np.ndarray, tol_m: float = 1e-6) -> list[dict[str, Any]]:
    """Group pixel positions into orbits of the square's 8 symmetries.

    Parameters
    ----------
    xy_m : ndarray (N, 2)
        Pixel centres (m).

    Returns
    -------
    list of dict
        Per orbit: ``x_m``, ``y_m`` (the representative, x >= y >= 0), ``members`` (indices).
    """
    xy = np.asarray(xy_m, float).reshape(-1, 2)
    keys: dict[tuple[int, int], list[int]] = {}
    for i, (x, y) in enumerate(xy):
        a, b = sorted((abs(x), abs(y)), reverse=True)
        keys.setdefault((int(round(a / tol_m)), int(round(b / tol_m))), []).append(i)
    out = [{"x_m": k[0] * tol_m, "y_m": k[1] * tol_m, "members": v} for k, v in keys.items()]
    return sorted(out, key=lambda o: (o["x_m"] ** 2 + o["y_m"] ** 2, o["y_m"]))


def case_config(geom, board_distance_m: float, feed_xy_m, frequency_hz: float, patch, board: dict, *,
                resolution_per_mm: float = 1.5, pml_mm: float | None = None, margin_mm: float | None = None,
                holder: dict | None = None, lens_present: bool = True, substrate: bool = False,
                far_field: dict | None = None, decay_transits: float = 2.0) -> dict[str, Any]:
    """The JSON input of one Meep run (mm, Hz), from SI geometry.

    Parameters
    ----------
    geom : lens.equations.LensGeometry
    board_distance_m : float
        Patch plane to the lens's back vertex (m).
    feed_xy_m : (float, float)
        Feed position in the board plane (m).
    frequency_hz : float
    patch : pixel_array.patch.PatchDesign
        Its length + 2 ΔL sets the slot separation, its width the slot length.
    board : dict
        ``width_m``, ``height_m``, ``thickness_m`` (ground depth below the patch plane), ``eps_r``.
    resolution_per_mm : float
        FDTD cells per mm.
    pml_mm, margin_mm : float, optional
        PML thickness and the air gap around the structure (default λ/2 and λ/4).
    holder : dict, optional
        ``eps_r``, ``loss_tangent``, ``width_mm``, ``height_mm``, ``wall_mm``, ``plate_bottom_mm``,
        ``plate_top_mm``, ``bore_mm`` (see :func:`holder_config`).
    lens_present : bool
        False: the feed on its board alone.
    substrate : bool
        Model the substrate as a dielectric block (needs >= 4 cells/mm across a 1.2 mm board).
    far_field : dict, optional
        ``grid_step_deg``, ``grid_max_deg``, ``cut_step_deg``.
    decay_transits : float
        Run time after the source, in light transits of the cell diagonal (times n).

    Returns
    -------
    dict
    """
    lam_mm = 299_792_458.0 / frequency_hz * 1e3
    return {
        "frequency_hz": float(frequency_hz), "resolution_per_mm": float(resolution_per_mm),
        "pml_mm": float(pml_mm if pml_mm is not None else 0.5 * lam_mm),
        "margin_mm": float(margin_mm if margin_mm is not None else 0.25 * lam_mm),
        "lens": {"eps_r": float(geom.eps_r), "loss_tangent": 0.0, "radius_mm": geom.radius_m * 1e3,
                 "aperture_mm": geom.aperture_m * 1e3, "center_thickness_mm": geom.center_thickness_m * 1e3,
                 "sag_mm": geom.sag_m * 1e3, "edge_thickness_mm": geom.edge_thickness_m * 1e3,
                 "rim_mm": geom.rim_m * 1e3},
        "lens_present": bool(lens_present),
        "board_distance_mm": board_distance_m * 1e3,
        "board": {"width_mm": board["width_m"] * 1e3, "height_mm": board["height_m"] * 1e3,
                  "ground_depth_mm": board["thickness_m"] * 1e3, "present": True,
                  "substrate_eps_r": float(board["eps_r"]) if substrate else None},
        "holder": holder,
        "feed": {"x_mm": float(feed_xy_m[0]) * 1e3, "y_mm": float(feed_xy_m[1]) * 1e3,
                 "slot_separation_mm": (patch.length_m + 2 * patch.delta_l_m) * 1e3,
                 "slot_length_mm": patch.width_m * 1e3},
        "far_field": far_field or {"grid_step_deg": 2.0, "grid_max_deg": 70.0, "cut_step_deg": 0.5},
        "decay_transits": float(decay_transits),
    }


def dipole_config(frequency_hz: float, *, resolution_per_mm: float = 1.0, margin_mm: float = 8.0,
                  decay_transits: float = 2.0) -> dict[str, Any]:
    """The closed-form check of the solver chain: a Hertzian (point) electric dipole along x in free space.

    Its directivity is exactly 1.5 (1.76 dBi) broadside, with the pattern 1.5 (1 − u_x²) [Balanis 4.2];
    the run goes through the same flux box and near-to-far code as every lens run.
    """
    lam_mm = 299_792_458.0 / frequency_hz * 1e3
    return {
        "frequency_hz": float(frequency_hz), "resolution_per_mm": float(resolution_per_mm),
        "pml_mm": 0.5 * lam_mm, "margin_mm": float(margin_mm),
        "lens": {"eps_r": 1.0, "radius_mm": 1.0, "aperture_mm": 1.0, "center_thickness_mm": 1.0, "sag_mm": 0.0,
                 "edge_thickness_mm": 1.0},
        "lens_present": False, "board_distance_mm": 0.0,
        "board": {"width_mm": 0.0, "height_mm": 0.0, "ground_depth_mm": 0.0, "present": False, "substrate_eps_r": None},
        # the dipole mid-way between the box's floor and roof (>= 1.5 λ from the PML: its reactive near field must
        # not touch the absorber)
        "holder": None, "feed": {"type": "dipole", "x_mm": 0.0, "y_mm": 0.0, "z_mm": lam_mm - 0.5},
        "use_symmetry": True, "check_near2far": True,
        "far_field": {"grid_step_deg": 5.0, "grid_max_deg": 60.0, "cut_step_deg": 2.0},
        "decay_transits": float(decay_transits),
    }


def holder_config(geom, board_distance_m: float, board_width_m: float, board_height_m: float,
                  eps_r: float = 2.7, loss_tangent: float = 0.01) -> dict[str, Any]:
    """The printed holder of :func:`lens.cad.holder_params` as Meep blocks (mm); PLA-like ε by default."""
    from lens.cad import holder_params

    p = holder_params(geom, board_distance_m, board_width_m, board_height_m)
    return {"eps_r": float(eps_r), "loss_tangent": float(loss_tangent), "width_mm": p.board_width_mm,
            "height_mm": p.board_height_mm, "wall_mm": p.wall_mm, "plate_bottom_mm": p.seat_z_mm - p.plate_mm,
            "plate_top_mm": p.top_z_mm, "bore_mm": p.bore_mm}


# --------------------------------------------------------------------------------------------
# One run (a Dask task)
# --------------------------------------------------------------------------------------------
def run_case(cfg: dict[str, Any], workdir: str, name: str, python: str | None = None,
             timeout_s: float = 6 * 3600.0) -> dict[str, Any]:
    """Run one Meep case in a child process; returns its summary (plus ``npz`` path and ``name``).

    The child's progress lines are copied to ``workdir/name.progress.json`` (the latest one), which
    the driver polls for the ETA. Safe to call on a Dask worker.

    Raises
    ------
    FullwaveError
        If the child fails (its last stderr lines are in the message).
    """
    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    inp, prefix, prog = wd / f"{name}.in.json", wd / name, wd / f"{name}.progress.json"
    cached = cached_result(wd, name, cfg)
    if cached is not None:
        return cached
    # this run's own earlier summary (another input under the same name) must not outlive a failed rerun
    # and then be matched against the new input
    (wd / f"{name}.json").unlink(missing_ok=True)
    inp.write_text(json.dumps(cfg, indent=1), encoding="utf-8")
    py = find_python(python)
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH="")
    t0 = time.time()
    with open(wd / f"{name}.stderr.txt", "w", encoding="utf-8") as err:
        proc = subprocess.Popen([py, str(SCRIPT), str(inp), str(prefix)], stdout=subprocess.PIPE, stderr=err,
                                text=True, env=env)
        assert proc.stdout is not None
        for line in proc.stdout:
            if line.startswith("@@progress "):
                prog.write_text(line[len("@@progress "):], encoding="utf-8")
            if time.time() - t0 > timeout_s:
                proc.kill()
                break
        rc = proc.wait()
    if rc != 0 or not (wd / f"{name}.json").exists():
        tail = (wd / f"{name}.stderr.txt").read_text(encoding="utf-8", errors="replace").strip().splitlines()[-5:]
        raise FullwaveError(f"Meep run {name!r} failed (exit {rc}): " + " | ".join(tail))
    out = json.loads((wd / f"{name}.json").read_text(encoding="utf-8"))
    out.update(name=name, npz=str(wd / f"{name}.npz"), wall_s=time.time() - t0)
    return out


def cached_result(workdir: Path, name: str, cfg: dict[str, Any]) -> dict[str, Any] | None:
    """An earlier run's summary in ``workdir`` whose stored input equals ``cfg`` exactly, else None.

    Lets an interrupted or extended reference (more pixels, another resolution) reuse the runs it
    already has in the same output directory, under its own name or any other (at most 500 inputs
    of at most 1 MiB are looked at); any change of geometry, feed or resolution reruns.
    """
    want = json.loads(json.dumps(cfg))
    own = workdir / f"{name}.in.json"
    others = sorted(q for q in workdir.glob("*.in.json") if q != own)[:500]
    for inp in ([own] if own.exists() else []) + others:
        stem = inp.name[: -len(".in.json")]
        summ, npz = workdir / f"{stem}.json", workdir / f"{stem}.npz"
        try:
            if not (inp.is_file() and summ.is_file() and npz.is_file()):
                continue
            if inp.stat().st_size > 1 << 20 or summ.stat().st_size > 1 << 20:
                continue
            if json.loads(inp.read_text(encoding="utf-8")) != want:
                continue
            out = json.loads(summ.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(out, dict) and "peak_directivity_dbi" in out:
            out.update(name=name, npz=str(npz), wall_s=0.0, cached=stem)
            return out
    return None


def cost_weight(cfg: dict[str, Any]) -> float:
    """Relative cost of a case: (cells/mm)⁴ (cells³ × time steps) over its symmetry reduction.

    A feed on the x = 0 or y = 0 plane keeps that mirror (half the cells each), as in
    :mod:`tagdesign.fullwave.meep_lens`; used only to share out the ETA between runs of different size.
    """
    f = cfg.get("feed", {}) if isinstance(cfg.get("feed"), dict) else {}
    mirrors = 0
    if cfg.get("use_symmetry", True):
        mirrors = int(abs(float(f.get("x_mm", 0.0))) < 1e-9) + int(abs(float(f.get("y_mm", 0.0))) < 1e-9)
    return float(cfg.get("resolution_per_mm", 1.0)) ** 4 / 2 ** mirrors


def _eta_line(workdir: Path, names: list[str], done: set[str], t0: float, n_parallel: int,
              weights: dict[str, float] | None = None) -> str:
    """Progress of all cases from their progress files: cost-weighted fraction simulated, ETA.

    Each running case's own rate (its ``elapsed_s`` over its fraction of simulated time) sets the
    seconds per unit :func:`cost_weight`; cases not started yet are charged at that rate.
    """
    w = weights or {n: 1.0 for n in names}
    spent = remaining = 0.0
    rates = []
    unstarted = 0.0
    for n in names:
        if n in done:
            continue
        try:
            p = json.loads((workdir / f"{n}.progress.json").read_text(encoding="utf-8"))
            frac = min(0.98, float(p["t"]) / max(float(p["t_end"]), 1e-9)) if p.get("stage") == "run" else 0.0
            el = float(p.get("elapsed_s", 0.0))
        except (OSError, ValueError, KeyError, TypeError):
            frac, el = 0.0, 0.0
        if frac > 0.02 and el > 0:
            rates.append(el / frac / w[n])
            remaining += el * (1 - frac) / frac
            spent += w[n] * frac
        else:
            unstarted += w[n]
    total = sum(w[n] for n in names)
    f = (sum(w[n] for n in done) + spent) / max(total, 1e-12)
    el = time.time() - t0
    if rates:
        eta = (remaining + unstarted * float(np.median(rates))) / max(n_parallel, 1)
    elif f > 0.02:
        eta = el * (1 - f) / f
    else:
        eta = float("nan")
    eta_s = "ETA --" if not math.isfinite(eta) else f"ETA {eta / 60:.1f} min"
    return f"fullwave: {len(done)}/{len(names)} runs done, {100 * f:.0f} % simulated, {el / 60:.1f} min elapsed, {eta_s}"


def run_cases(cases: dict[str, dict], workdir: str | Path, *, scheduler: str | None = None,
              n_workers: int | None = None, python: str | None = None, progress: ProgressFn = print,
              poll_s: float = 5.0) -> dict[str, dict]:
    """Run independent Meep cases as Dask tasks; returns {name: summary}.

    Parameters
    ----------
    cases : dict
        name -> input config (:func:`case_config`).
    workdir : path
        Where inputs, outputs and progress files go (shared with the workers).
    scheduler : str, optional
        Address of a running Dask scheduler; default a local cluster of ``n_workers`` single-threaded
        worker processes (default: the CPU count, at most the number of cases).
    python : str, optional
        Interpreter with Meep.
    progress : callable
        Called with one status line (runs done, fraction simulated, ETA) every ``poll_s`` seconds.

    Raises
    ------
    FullwaveError
        If a run fails.
    """
    from dask.distributed import Client, LocalCluster, wait

    wd = Path(workdir)
    wd.mkdir(parents=True, exist_ok=True)
    reused = {n: c for n in cases if (c := cached_result(wd, n, cases[n])) is not None}
    if reused:
        progress(f"fullwave: reusing {len(reused)} earlier run(s) with identical input in {wd}: "
                 + ", ".join(sorted(reused)))
    names = [n for n in cases if n not in reused]
    if not names:
        return reused
    cluster = None
    if scheduler:
        client = Client(scheduler)
        par = max(1, sum(client.nthreads().values()))
    else:
        nw = max(1, min(n_workers or (os.cpu_count() or 1), len(names)))
        cluster = LocalCluster(n_workers=nw, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=40)
        client = Client(cluster)
        par = nw
    try:
        futs = {client.submit(run_case, cases[n], str(wd), n, python, pure=False, key=f"fullwave-{n}-{time.time_ns()}"): n
                for n in names}
        t0 = time.time()
        done: set[str] = set()
        results: dict[str, dict] = dict(reused)
        pending = set(futs)
        while pending:
            try:
                finished, pending = wait(pending, timeout=poll_s, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished within poll_s: report progress and wait again
                finished = set()
            for f in finished:
                n = futs[f]
                if f.status == "error":
                    exc = f.exception()
                    raise FullwaveError(str(exc)) from None
                results[n] = f.result()
                done.add(n)
            progress(_eta_line(wd, names, done, t0, par, {n: cost_weight(cases[n]) for n in names}))
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def load_pattern(npz_path: str | Path) -> dict[str, np.ndarray]:
    """A run's far-field arrays (directivity, linear) from its NPZ file (no pickle)."""
    with np.load(npz_path, allow_pickle=False) as z:
        return {k: np.asarray(z[k]) for k in z.files}
