"""The build pipeline: a design in, every artifact, ``summary.json`` and a report out.

The stages: the design file is validated into a :class:`tagdesign.design.Design` (SI specs);
:func:`tagdesign.models.build_models` turns it, once per build, into the
:class:`tagdesign.models.TagModels` (lens and its ray trace, pixel grid, patch, switch, beam
model), available to every step as :attr:`BuildContext.models`; the steps report on the models
and write the artifacts. Each step lives in its own module in :mod:`tagdesign.steps` and exposes
``STEP = BuildStep(name=..., order=..., run=...)``; the pipeline discovers them, runs them in
``order`` and gives each the results of the steps before it. :mod:`tagdesign.report` joins the
steps' sections into ``report.md`` (it does not import this module).

The build writes into a sibling scratch directory ``DIR.partial/`` and only moves its files into
``DIR`` when every step has succeeded; on failure ``DIR`` is left as it was, and
``DIR.partial/BUILD_FAILED.txt`` says which step failed. A build directory is marked by its
manifest (:mod:`tagdesign.manifest`), which lists every file the build wrote with its size and
SHA-256: a directory without one is never written into, and of an earlier build only the files
it lists are replaced (``--force``), so a user's own files in it stay. ``--only`` re-runs some
steps and replaces just their files, report sections and ``summary.json`` sections.
"""

from __future__ import annotations

import importlib
import json
import math
import os
import pkgutil
import shutil
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Callable

from . import manifest as mf
from .design import Design
from .errors import INPUT_ERRORS, BuildError, DesignError
from .models import TagModels, build_models
from .progress import ProgressFn, no_progress
from .report import ReportSection, table, write_report


@dataclass
class StepResult:
    """What one build step produced.

    Parameters
    ----------
    summary : dict
        Key figures for ``summary.json`` under the step's name; keys carry units
        (``radius_of_curvature_mm``). Values must be JSON-serialisable numbers, strings, lists
        or dicts.
    report_md : str
        The step's section of the report (Markdown, without the top heading); link artifacts by
        their path relative to the build directory.
    artifacts : list of str
        Files the step wrote, relative to the build directory.
    data : Any
        In-memory results for later steps (not serialised).
    title : str
        Heading of the report section (defaults to the step name).
    """

    summary: dict[str, Any] = field(default_factory=dict)
    report_md: str = ""
    artifacts: list[str] = field(default_factory=list)
    data: Any = None
    title: str = ""


@dataclass
class BuildContext:
    """What a step sees: the design, its models, the directory to write into, progress, earlier results.

    ``models`` is the design's :class:`tagdesign.models.TagModels`, built on first use (once per build).
    """

    design: Design
    out_dir: Path
    progress: ProgressFn = no_progress
    results: dict[str, StepResult] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    _models: TagModels | None = field(default=None, repr=False)
    _step: str | None = field(default=None, repr=False)
    _claims: list[tuple[str, str]] = field(default_factory=list, repr=False)

    @property
    def models(self) -> TagModels:
        """The design's models (:func:`tagdesign.models.build_models`), built once."""
        if self._models is None:
            self._models = build_models(self.design)
        return self._models

    def path(self, rel: str) -> Path:
        """Absolute path of an artifact ``rel`` (parents created).

        The running step claims ``rel``: every file written at ``rel``, under ``rel/`` or as
        ``rel.EXT`` is recorded as that step's in the build manifest.
        """
        if self._step is not None:
            self._claims.append((str(PurePosixPath(rel)), self._step))
        p = self.out_dir / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p


@dataclass(frozen=True)
class BuildStep:
    """One step: ``run(ctx) -> StepResult``; steps run in ascending ``order``."""

    name: str
    order: int
    run: Callable[[BuildContext], StepResult]
    description: str = ""
    heavy_imports: tuple[str, ...] | None = None
    """The libraries of :data:`tagdesign.build_preload.HEAVY_MODULES` the step imports (a parallel build
    imports them before it forks); ``None``: all of them."""


def discover_steps() -> list[BuildStep]:
    """All build steps in :mod:`tagdesign.steps`, sorted by order."""
    from . import steps as steps_pkg

    found = []
    for mod in pkgutil.iter_modules(steps_pkg.__path__):
        m = importlib.import_module(f"{steps_pkg.__name__}.{mod.name}")
        step = getattr(m, "STEP", None)
        if isinstance(step, BuildStep):
            found.append(step)
    return sorted(found, key=lambda s: (s.order, s.name))


def _jsonable(x: Any) -> Any:
    """Convert numpy scalars/arrays and paths to JSON types; NaN/inf become None."""
    try:
        import numpy as np
    except ImportError:  # pragma: no cover
        np = None
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if np is not None and isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if np is not None and isinstance(x, np.generic):
        return _jsonable(x.item())
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    return x


def check_step_names(only: list[str] | None, steps: list[BuildStep]) -> None:
    """Refuse ``--only`` names that are not build steps (with a did-you-mean)."""
    import difflib

    names = [s.name for s in steps]
    for n in only or ():
        if n not in names:
            close = difflib.get_close_matches(n, names, n=1, cutoff=0.5)
            hint = f"did you mean {close[0]}? " if close else ""
            raise DesignError("command line", "--only", n, f"{hint}one of {', '.join(names)}", problem="unknown step")


def design_digest(design: Design) -> str:
    """SHA-256 of the validated design (file units, defaults filled in): which design a build holds."""
    import hashlib

    return hashlib.sha256(json.dumps(_jsonable(dict(design.raw)), sort_keys=True, default=str).encode()).hexdigest()


def _refuse(out: Path, problem: str, allowed: str) -> DesignError:
    return DesignError("command line", "--out", str(out), allowed, problem=problem)


def _existing_build(out: Path, force: bool, only: list[str] | None, digest: str) -> dict[str, Any] | None:
    """The manifest of the earlier build in ``out`` (None: ``out`` is new or empty); refuses anything else."""
    if not out.exists() and not out.is_symlink():
        return None
    if out.is_symlink() or not out.is_dir():
        raise _refuse(out, "refusing to overwrite: it exists and is not a directory", "a new or empty directory, "
                      "or an earlier tagdesign build")
    if not any(out.iterdir()):
        return None
    try:
        m = mf.read_manifest(out)
    except mf.ManifestError as exc:
        raise _refuse(out, f"refusing to overwrite files that are not a tagdesign build ({exc})",
                      "a new or empty directory, or an earlier tagdesign build (it holds "
                      f"{mf.MANIFEST_NAME})") from None
    if not force:
        raise _refuse(out, "holds an earlier build (never overwritten without --force)",
                      "a new or empty directory, or --force to replace the files the earlier build wrote "
                      "(other files stay)")
    if only and m.get("design_digest") != digest:
        raise _refuse(out, "the earlier build is of another design, so --only would mix two designs",
                      "the same design, or a whole build (no --only)")
    changed = mf.changed_files(out, m)
    if changed:
        raise _refuse(out, f"{out / changed[0]} changed since the build wrote it"
                      + (f" (and {len(changed) - 1} more)" if len(changed) > 1 else ""),
                      "move changed files away first: a build only replaces files exactly as it wrote them")
    return m


def _scratch(d: Path, marker: str) -> None:
    """Remove scratch directory ``d`` if it is the build's (holds ``marker``); refuse if it is anything else."""
    if not d.exists() and not d.is_symlink():
        return
    if not mf.is_marked(d, marker):
        raise DesignError("command line", "--out", str(d.with_name(d.name.rsplit(".", 1)[0])),
                          f"move {d} away: a build only removes a {d.name.rsplit('.', 1)[-1]} directory it made",
                          problem=f"{d} exists and is not the build's (no {marker})")
    shutil.rmtree(d)


def run_build(design: Design, out_dir: str | Path, progress: ProgressFn = no_progress,
              only: list[str] | None = None, options: dict[str, Any] | None = None,
              log: Callable[[str], None] = lambda s: None, models: TagModels | None = None,
              jobs: int = 1, force: bool = False) -> dict[str, Any]:
    """Build every artifact of a design into ``out_dir``.

    Parameters
    ----------
    design : Design
        Validated design.
    out_dir : str or Path
        Target directory: new, empty, or (with ``force``) an earlier build, i.e. a directory with a
        valid manifest (:mod:`tagdesign.manifest`). Of an earlier build only the files its manifest
        lists are replaced, once the new build is complete; any other file stays.
    progress : callable
        ``progress(done, total, what)`` for long steps.
    only : list of str, optional
        Run only these steps. On an earlier build of the same design their files are replaced in
        place and every other step's files, report section and ``summary.json`` section stay.
    options : dict, optional
        Free-form options passed to steps (``ctx.options``).
    log : callable
        Receives one line per finished step.
    models : TagModels, optional
        The design's models if already built (default: built on first use).
    jobs : int
        Processes the steps run in (forked after the models are built; each step's ``data`` stays in
        its process). 1 runs them one after the other in this process.
    force : bool
        Allow replacing an earlier build (the ``--force`` of the command line).

    Returns
    -------
    dict
        The summary written to ``summary.json``.

    Raises
    ------
    DesignError
        For an unknown step name, or if ``out_dir`` (or ``DIR.partial``/``DIR.old``) holds anything
        the build may not replace (nothing is touched then).
    BuildError
        If a step fails; ``out_dir`` is left untouched.
    """
    out = Path(out_dir).resolve()
    all_steps = discover_steps()
    check_step_names(only, all_steps)
    digest = design_digest(design)
    old = _existing_build(out, force, only, digest)
    partial = out.with_name(out.name + ".partial")
    old_dir = out.with_name(out.name + ".old")
    _scratch(partial, mf.PARTIAL_MARKER)
    if old is not None:
        _scratch(old_dir, mf.OLD_MARKER)
    partial.mkdir(parents=True)
    mf.write_marker(partial, mf.PARTIAL_MARKER, f"scratch of a build into {out}")

    ctx = BuildContext(design=design, out_dir=partial, progress=progress, options=dict(options or {}), _models=models)
    steps = [s for s in all_steps if only is None or s.name in only]
    timings: dict[str, float] = {}
    build_warnings: list[str] = []
    claims: list[tuple[str, str]] = []

    def keep(step: BuildStep, res: StepResult, seconds: float, caught, step_claims=()) -> None:
        timings[step.name] = seconds
        claims.extend(step_claims)
        for w in caught:  # shown as usual, and kept for summary.json and the report
            msg = str(w.message)
            if msg not in build_warnings:
                build_warnings.append(msg)
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        ctx.results[step.name] = res
        log(f"  {step.name:<14s} {seconds:7.2f} s  {len(res.artifacts)} artifact(s)")

    if jobs > 1 and len(steps) > 1 and hasattr(os, "fork"):
        _run_parallel(ctx, steps, jobs, partial, keep)
    else:
        for step in steps:
            t0 = time.perf_counter()
            ctx._step, ctx._claims = step.name, []
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    res = step.run(ctx)
            except INPUT_ERRORS as exc:
                _fail(partial, step.name, exc)
                raise
            except Exception as exc:  # noqa: BLE001 - reported with the step's name
                _fail(partial, step.name, exc)
                raise BuildError(step.name, f"{type(exc).__name__}: {exc}") from exc
            finally:
                ctx._step = None
            keep(step, res, time.perf_counter() - t0, caught, ctx._claims)

    kept = {} if old is None or not only else {n: st for n, st in old["steps"].items()
                                                 if n not in ctx.results and not n.startswith("_")}
    summary = _merged_summary(design, ctx.results, timings, build_warnings, out if kept else None, list(kept))
    order = {st.name: i for i, st in enumerate(all_steps)}
    by_name = {n: ReportSection(st.get("title") or n, st.get("report_md", ""), tuple(st.get("artifacts", ())))
               for n, st in kept.items()}
    by_name.update({n: ReportSection(r.title or n, r.report_md, tuple(r.artifacts)) for n, r in ctx.results.items()})
    sections = [by_name[n] for n in sorted(by_name, key=lambda n: order.get(n, 1 << 30))]
    if build_warnings:
        sections.insert(0, ReportSection("Warnings", "\n".join(f"* {w}" for w in build_warnings) + "\n"))
    total = sum(timings.values())
    sections.append(ReportSection("Build times", table(
        [(f"step {n}", round(t, 2), "s") for n, t in timings.items()] + [("total", round(total, 2), "s")])))
    write_report(partial, design, sections, summary)
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")

    new_files = sorted(mf.scan_files(partial))
    manifest = _manifest(digest, ctx.results, claims, new_files, partial, old, kept, out)
    _commit(out, partial, old_dir, old, manifest, new_files, kept)
    return summary


def _owner(rel: str, claims: list[tuple[str, str]], results: dict[str, StepResult]) -> str:
    """The step that wrote ``rel``: the longest path it claimed (``rel``, ``rel/...``, ``rel.EXT``), else
    the step listing it as an artifact, else :data:`tagdesign.manifest.MISC_ENTRY`."""
    best, owner = -1, None
    for c, step in claims:
        if (rel == c or rel.startswith(c + "/") or rel.startswith(c + ".")) and len(c) > best:
            best, owner = len(c), step
    if owner is None:
        owner = next((n for n, r in results.items() if rel in {str(PurePosixPath(a)) for a in r.artifacts}),
                     mf.MISC_ENTRY)
    return owner


def _manifest(digest: str, results: dict[str, StepResult], claims: list[tuple[str, str]], new_files: list[str],
              partial: Path, old: dict[str, Any] | None, kept: dict[str, Any], out: Path) -> dict[str, Any]:
    """The new build's manifest: this run's files by step, plus the kept steps' entries of the earlier one."""
    m: dict[str, Any] = {"format": mf.MANIFEST_FORMAT, "version": mf.MANIFEST_VERSION, "design_digest": digest,
                         "tagdesign_version": _version(), "files": {}, "steps": {}}
    fresh = set(new_files)
    for n, st in kept.items():   # files the user removed, or this run rewrote, leave the kept entry
        st = dict(st, files=[rel for rel in st["files"] if (out / rel).is_file() and rel not in fresh])
        m["steps"][n] = st
        for rel in st["files"]:
            m["files"][rel] = old["files"][rel]
    if kept and old is not None:   # unclaimed files of the earlier build stay with --only
        misc = [rel for rel in old["steps"].get(mf.MISC_ENTRY, {}).get("files", [])
                if (out / rel).is_file() and rel not in fresh]
        m["steps"][mf.MISC_ENTRY] = {"files": misc}
        for rel in misc:
            m["files"][rel] = old["files"][rel]
    for n, r in results.items():
        m["steps"][n] = {"files": [], "title": r.title or n, "report_md": r.report_md, "artifacts": list(r.artifacts)}
    m["steps"][mf.REPORT_ENTRY] = {"files": []}
    for rel in new_files:
        owner = mf.REPORT_ENTRY if rel in ("report.md", "summary.json") else _owner(rel, claims, results)
        m["steps"].setdefault(owner, {"files": []})["files"].append(rel)
        m["files"][rel] = mf.file_entry(partial / rel)
    return m


def _merged_summary(design: Design, results: dict[str, StepResult], timings: dict[str, float],
                    build_warnings: list[str], earlier: Path | None, kept: list[str]) -> dict[str, Any]:
    """summary.json: this run's steps, plus (``--only`` on an earlier build) the kept steps' sections."""
    base: dict[str, Any] = {}
    if earlier is not None:
        try:
            base = json.loads((earlier / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            base = {}
        base = base if isinstance(base, dict) else {}
    summary: dict[str, Any] = {
        "tagdesign_version": _version(),
        "design_name": design.name,
        "design_file": design.source_label,
        "units_note": "SI values carry their unit in the key name; CAD files are in millimetres",
    }
    times = {k: v for k, v in (base.get("build_time_s") or {}).items() if k in kept} \
        if isinstance(base.get("build_time_s"), dict) else {}
    sections = {name: base[name] for name in kept if name in base}
    sections.update({name: res.summary for name, res in results.items()})
    order = {s.name: i for i, s in enumerate(discover_steps())}
    for name in sorted(sections, key=lambda n: order.get(n, 1 << 30)):
        summary[name] = sections[name]
    times.update({k: round(v, 3) for k, v in timings.items()})
    summary["build_time_s"] = times
    old_warnings = [w for w in base.get("warnings", []) if isinstance(w, str)] if kept else []
    summary["warnings"] = list(dict.fromkeys(old_warnings + list(build_warnings)))
    return _jsonable(summary)


def _commit(out: Path, partial: Path, old_dir: Path, old: dict[str, Any] | None, manifest: dict[str, Any],
            new_files: list[str], kept: dict[str, Any]) -> None:
    """Move the finished build from ``partial`` into ``out``, replacing only the earlier build's own files.

    Order (each state a crash can leave is safe to build over again): the replaced files of the
    earlier build move to the marked ``DIR.old/``; the new manifest is written; the new files move
    in; the scratch directories go.
    """
    if old is None:
        if out.exists():
            out.rmdir()             # empty (checked): nothing to lose
        mf.write_manifest(partial, manifest)
        (partial / mf.PARTIAL_MARKER).unlink()
        partial.rename(out)
        return
    misc = old["steps"].get(mf.MISC_ENTRY, {}).get("files", []) if kept else []
    keep = {rel for s in kept.values() for rel in s["files"]} | set(misc)
    replaced = [rel for rel in old["files"] if rel not in keep]
    ours = set(old["files"])
    clash = [rel for rel in new_files if (out / rel).exists() and rel not in ours]
    if not clash:   # a new file where the user keeps a directory or file of the same name
        clash = [rel for rel in new_files for par in PurePosixPath(rel).parents
                 if str(par) != "." and (out / par).exists() and not (out / par).is_dir()]
    if clash:
        raise _refuse(out, f"{out / clash[0]} is in the way and the earlier build did not write it",
                      f"move it away (the new build is in {partial})")
    old_dir.mkdir()
    mf.write_marker(old_dir, mf.OLD_MARKER, f"replaced files of the build in {out}")
    for rel in replaced:
        src = out / rel
        if src.is_file() and not src.is_symlink():
            (old_dir / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, old_dir / rel)
    mf.write_manifest(out, manifest)
    for rel in new_files:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        os.replace(partial / rel, out / rel)
    mf.remove_empty_dirs(out, [r for r in replaced if r not in manifest["files"]])
    shutil.rmtree(old_dir)
    shutil.rmtree(partial)


STEP_COST = {"lens": 9.0, "array": 11.0, "fab": 2.5, "link": 1.2, "oscillator": 0.2, "design": 0.0}
"""Rough CPU seconds of each step on the default design, to balance the processes of a parallel build."""


def _run_parallel(ctx: BuildContext, steps: list[BuildStep], jobs: int, partial: Path, keep) -> None:
    """Run the steps in ``jobs`` forked processes (longest first onto the least loaded), then keep
    their results in step order. The models are built once, before the fork, and shared."""
    import multiprocessing as mp
    import pickle

    ctx.models  # noqa: B018 - built here, inherited by every process
    from .build_preload import HEAVY_MODULES, preload_for_fork

    # CadQuery, matplotlib, pyvista imported once here, shared copy-on-write by the processes; only those the
    # steps use (``--only design oscillator`` does not pay CadQuery's ~3 s of import)
    wanted = {m for st in steps for m in (HEAVY_MODULES if st.heavy_imports is None else st.heavy_imports)}
    preload_for_fork(tuple(m for m in HEAVY_MODULES if m in wanted))
    groups: list[list[BuildStep]] = [[] for _ in range(min(jobs, len(steps)))]
    load = [0.0] * len(groups)
    for st in sorted(steps, key=lambda st: -STEP_COST.get(st.name, 1.0)):
        k = load.index(min(load))
        groups[k].append(st)
        load[k] += STEP_COST.get(st.name, 1.0)
    fork = mp.get_context("fork")
    queue = fork.SimpleQueue()
    procs = [fork.Process(target=_worker, args=(ctx, sorted(g, key=lambda st: st.order), queue)) for g in groups if g]
    for p in procs:
        p.start()
    done: dict[str, tuple] = {}
    failure = None
    for _ in range(sum(len(g) for g in groups)):
        name, payload = queue.get()
        if payload[0] == "error":
            failure = failure or (name, payload)
            break
        done[name] = payload
    for p in procs:
        if failure is not None:
            p.terminate()
        p.join()
    if failure is not None:
        name, (_, exc_blob, text, tb) = failure
        try:
            exc = pickle.loads(exc_blob)  # from our own forked step process (IPC), never from an input file
        except Exception:  # noqa: BLE001 - an exception that does not survive pickling
            exc = None
        (partial / "BUILD_FAILED.txt").write_text(f"tagdesign build failed in step {name!r}: {text}\n\n{tb}",
                                                  encoding="utf-8")
        if isinstance(exc, INPUT_ERRORS):
            raise exc
        raise BuildError(name, text)
    for st in steps:
        _, res, seconds, caught, step_claims = done[st.name]
        keep(st, res, seconds, [warnings.WarningMessage(m, c, f, ln) for m, c, f, ln in caught], step_claims)


def _worker(ctx: BuildContext, steps: list[BuildStep], queue) -> None:
    """Run steps in a forked process; send each result (without ``data``) or the first error back."""
    import pickle

    for st in steps:
        t0 = time.perf_counter()
        ctx._step, ctx._claims = st.name, []
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                res = st.run(ctx)
        except BaseException as exc:  # noqa: BLE001 - handed to the parent, which raises it
            try:
                blob = pickle.dumps(exc)
            except Exception:  # noqa: BLE001
                blob = b""
            queue.put((st.name, ("error", blob, f"{type(exc).__name__}: {exc}", "".join(traceback.format_exception(exc)))))
            return
        ctx.results[st.name] = res
        lean = StepResult(summary=res.summary, report_md=res.report_md, artifacts=list(res.artifacts), title=res.title)
        msgs = [(str(w.message), w.category, w.filename, w.lineno) for w in caught]
        queue.put((st.name, ("ok", lean, time.perf_counter() - t0, msgs, list(ctx._claims))))


def _fail(partial: Path, step: str, exc: BaseException) -> None:
    (partial / "BUILD_FAILED.txt").write_text(
        f"tagdesign build failed in step {step!r}: {type(exc).__name__}: {exc}\n\n"
        + "".join(traceback.format_exception(exc)), encoding="utf-8")


def _version() -> str:
    from . import __version__

    return __version__
