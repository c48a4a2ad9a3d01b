"""Execute every notebook in notebooks/ top to bottom, headless; any error fails its test.

The notebooks are kept as jupytext percent-format scripts (``notebooks/NN-*.py``, ``# %%`` cells):
those files are the source; an ``.ipynb`` is made from them on demand (pairing header, see
docs/notebooks.md) and not committed. Each one is read with jupytext and executed with nbclient in
a kernel of *this* interpreter, with the working directory set to a temporary directory
(``TMPDIR`` too, so what the notebooks write is cleaned up with it), ``PYTHONPATH`` giving it the
tagdesign under test (the installed one, or the checkout when it is not installed: see
``tests/conftest.py``), ``MPLBACKEND=Agg``, ``PYVISTA_OFF_SCREEN=true`` and ``PYTHONHASHSEED=0``
(the notebooks seed their own random draws). The ``assert`` statements in the notebooks check
their narrative claims; a failing one fails the test.

One kernel for the six (:class:`SharedKernel`; each kernel's start-up and the imports every notebook
makes, numpy, matplotlib, scipy, tagdesign, cost ~1.5 s of CPU a notebook): before each notebook,
:data:`RESET_CELL` empties the user namespace (``%reset -f``: a notebook that lacks an import still
fails) and puts back what a fresh kernel has of the state notebooks change: no open figures,
matplotlib's rc, numpy's print options, the warning filters, the environment, the working and
temporary directories (``test_shared_kernel_resets_between_notebooks`` checks each). A notebook that
fails shuts the kernel down: the next starts a fresh one. What is not reset: modules already
imported (an import is a no-op the second time) and their global state beyond the above.

Kernel: the ``python3`` kernelspec is used when it launches this interpreter (ipykernel's own spec
says ``python``, which jupyter_client replaces by ``sys.executable``; that is the case in /opt/tdenv
and in a venv with ipykernel installed). Otherwise a spec for ``sys.executable`` is written to a
temporary directory and used instead.

Robustness on a shared, loaded machine (several test runs at once):

- the kernel manager is an ``AsyncKernelManager``, as nbclient expects: with the blocking
  ``KernelManager`` this test used to pass, nbclient's event loop sat in the client's blocking wait
  for a cell's output, so neither its timeout nor its IOPub timeout could ever fire (a stuck cell
  hung the run; a slow one was never stopped: notebook 04 once took 364 s under a 300 s limit);
- every kernel is shut down when its notebook is done (``cleanup_kc=True``: nbclient leaves a kernel
  it did not create running, so each notebook used to leave an idle ~270 MB kernel behind until
  pytest exited);
- time limits: :data:`CELL_TIMEOUT_S` per cell and :data:`NOTEBOOK_TIMEOUT_S` for the whole
  notebook (nbclient's ``timeout`` is per cell only), kernel start-up :data:`STARTUP_TIMEOUT_S`;
  a timeout fails the test with each cell's time and the load average, and a notebook slower than
  :data:`SLOW_S` passes with a warning giving the same breakdown;
- the kernel talks over Unix sockets (``transport="ipc"``), not TCP ports that jupyter_client picks
  and another process can take before the kernel binds them ("Address already in use": the kernel
  dies or start-up times out);
- ``IPYTHONDIR`` is the test's temporary directory: no shared ``~/.ipython`` history database
  (SQLite, locked by every kernel on the machine; IPython moves a locked one aside as corrupt) and
  no user start-up scripts; its ``profile_default/ipython_kernel_config.py`` (:data:`KERNEL_CONFIG`)
  has the inline backend draw each figure once, at 40 dpi (what is tested is that the figure is made
  and shown, not its resolution; the default 'tight' bounding box draws every figure twice).
"""

from __future__ import annotations

import atexit
import json
import os
import shutil
import sys
import tempfile
import time
import warnings
from datetime import datetime
from pathlib import Path

import jupytext
import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel
from jupyter_client.manager import AsyncKernelManager
from jupyter_core.utils import run_sync
from nbclient import NotebookClient
from nbclient.exceptions import CellTimeoutError

from conftest import UNDER_TEST, subprocess_env

REPO = Path(__file__).resolve().parents[1]
NOTEBOOK_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("[0-9][0-9]-*.py"))
CELL_TIMEOUT_S = 120      # one cell (the slowest takes ~12 s on the shared 2-core machine at load ~8)
NOTEBOOK_TIMEOUT_S = 300  # the whole notebook, kernel start-up included (10-35 s each at load ~8)
STARTUP_TIMEOUT_S = 120   # kernel start-up (~2 s; nbclient's default 60 s is tight on a saturated machine)
SLOW_S = 90               # a notebook slower than this passes, with a warning giving each cell's time
SOCKET_PARENT = Path(tempfile.gettempdir())  # ipc sockets: a short path (AF_UNIX allows ~107 bytes)
KERNEL_CONFIG = """\
# the inline backend's PNGs: drawn once (no 'tight' bounding box, which draws every figure twice) at 40 dpi
c.InlineBackend.print_figure_kwargs = {"bbox_inches": None, "dpi": 40}
"""
EXPECTED = ("01-design-and-export", "02-fov-vs-pixel-count", "03-link-budget",
            "04-oscillators-and-frequency-plan", "05-localize-a-flight", "06-bench-test-a-tag")


def _launches_this_python(argv0: str) -> bool:
    """True if a kernelspec's argv[0] starts sys.executable (jupyter_client maps bare 'python')."""
    v = sys.version_info
    if argv0 in ("python", f"python{v[0]}", f"python{v[0]}.{v[1]}"):
        return True
    try:
        return Path(argv0).resolve() == Path(sys.executable).resolve()
    except OSError:
        return False


def kernel_manager(tmp_dir: Path, force_own_spec: bool = False,
                   socket_prefix: Path | None = None) -> AsyncKernelManager:
    """An AsyncKernelManager for a python3 kernel running this interpreter (see the module docstring).

    Asynchronous, as nbclient expects: with a blocking ``KernelManager`` its client blocks the event
    loop while it waits for a cell's output, so no timeout (cell, IOPub, kernel alive) can fire.

    ``socket_prefix``: the kernel's five channels are the Unix sockets ``<prefix>-1`` ... ``-5``
    (``transport="ipc"``) instead of TCP ports on 127.0.0.1.
    """
    transport = {} if socket_prefix is None else {"transport": "ipc", "ip": str(socket_prefix)}
    if not force_own_spec:
        ksm = KernelSpecManager()
        try:
            spec = ksm.get_kernel_spec("python3")
        except NoSuchKernel:
            spec = None
        if spec is not None and spec.argv and _launches_this_python(spec.argv[0]):
            return AsyncKernelManager(kernel_name="python3", kernel_spec_manager=ksm, **transport)
    kdir = tmp_dir / "kernels" / "python3"
    kdir.mkdir(parents=True, exist_ok=True)
    (kdir / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python 3 ({sys.prefix})", "language": "python"}), encoding="utf-8")
    ksm = KernelSpecManager(kernel_dirs=[str(tmp_dir / "kernels")])
    return AsyncKernelManager(kernel_name="python3", kernel_spec_manager=ksm, **transport)


@pytest.fixture
def kernel_env(monkeypatch, tmp_path):
    """The environment every notebook kernel inherits (its temporary files go under tmp_path)."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))  # not the shared ~/.ipython (see above)
    profile = tmp_path / "ipython" / "profile_default"
    profile.mkdir(parents=True)
    (profile / "ipython_kernel_config.py").write_text(KERNEL_CONFIG, encoding="utf-8")
    monkeypatch.setenv("PYTHONPATH", subprocess_env()["PYTHONPATH"])
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("PYVISTA_OFF_SCREEN", "true")
    monkeypatch.setenv("PYTHONHASHSEED", "0")


def _stamp(s: str) -> float:
    return datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()


def cell_times(nb) -> str:
    """Each executed code cell's time (s) from nbclient's timing metadata, and the one still running."""
    parts = []
    for i, cell in enumerate(nb.cells):
        ex = cell.get("metadata", {}).get("execution", {})
        if cell.cell_type != "code" or "iopub.execute_input" not in ex:
            continue
        if "shell.execute_reply" in ex:
            parts.append(f"cell {i}: {_stamp(ex['shell.execute_reply']) - _stamp(ex['iopub.execute_input']):.1f}")
        else:
            parts.append(f"cell {i}: still running after {time.time() - _stamp(ex['iopub.execute_input']):.0f}")
    return ", ".join(parts) or "no cell started"


def _load() -> str:
    try:
        return "load average %.1f %.1f %.1f" % os.getloadavg()
    except OSError:
        return "load average unknown"


class SharedKernel:
    """One kernel for the workflow notebooks of this module, reset before each notebook (see the module docstring).

    The kernel starts with the first notebook (in that test's :func:`kernel_env`); :data:`RESET_CELL` then runs
    before every notebook. A notebook that fails or times out shuts it down: the next one starts a fresh kernel.
    """

    def __init__(self) -> None:
        self.km: AsyncKernelManager | None = None
        self.sockets: Path | None = None

    def manager(self, tmp_path: Path) -> AsyncKernelManager:
        if self.km is None or not self.km.has_kernel:
            self.shutdown()
            self.sockets = Path(tempfile.mkdtemp(prefix="tdnb-", dir=SOCKET_PARENT)) if os.name == "posix" else None
            prefix = (self.sockets / "k" if self.sockets is not None and len(str(self.sockets / "k-5")) < 100
                      else None)
            self.km = kernel_manager(tmp_path, socket_prefix=prefix)
        return self.km

    def shutdown(self) -> None:
        if self.km is not None and self.km.has_kernel:
            run_sync(self.km.shutdown_kernel)(now=True)
        self.km = None
        if self.sockets is not None:
            shutil.rmtree(self.sockets, ignore_errors=True)
            self.sockets = None


RESET_CELL = """\
%reset -f
import os as _os, sys as _sys, tempfile as _tempfile, warnings as _warnings
_s = _sys.__dict__.setdefault("_tagdesign_notebook_test_state", dict())
if not _s:  # a fresh kernel: what the process state is before any notebook ran
    import numpy as _np
    _s.update(environ=dict(_os.environ), filters=list(_warnings.filters), printoptions=_np.get_printoptions())
else:
    import matplotlib as _mpl
    import numpy as _np
    if "matplotlib.pyplot" in _sys.modules:
        _sys.modules["matplotlib.pyplot"].close("all")
    _mpl.rc_file_defaults()  # the notebook's own %matplotlib inline sets the inline backend's again
    _np.set_printoptions(**_s["printoptions"])
    _warnings.filters[:] = _s["filters"]
    _os.environ.clear()
    _os.environ.update(_s["environ"])
_os.environ["TMPDIR"] = {tmp!r}
_tempfile.tempdir = None
_os.chdir({work!r})
%reset -f
"""
"""Run before each notebook in the shared kernel: an empty user namespace (a missing import still fails), no
open figures, matplotlib's rc, numpy's print options, the warning filters and the environment as a fresh
kernel has them, and this test's working and temporary directories."""


def run_notebook(nb, tmp_path: Path, force_own_spec: bool = False, name: str = "notebook",
                 shared: SharedKernel | None = None):
    """Execute ``nb`` in place in ``tmp_path/work``; raises nbclient's CellExecutionError on error.

    In a fresh kernel, shut down afterwards; with ``shared``, in that kernel after :data:`RESET_CELL` (which
    is not left in ``nb``), shut down only if the notebook fails. Fails the test (with each cell's time) when
    the kernel does not start within :data:`STARTUP_TIMEOUT_S`, a cell runs longer than
    :data:`CELL_TIMEOUT_S` or the notebook longer than :data:`NOTEBOOK_TIMEOUT_S`.
    """
    work = tmp_path / "work"
    work.mkdir()
    sockets = None
    if shared is None:
        sockets = Path(tempfile.mkdtemp(prefix="tdnb-", dir=SOCKET_PARENT)) if os.name == "posix" else None
        prefix = sockets / "k" if sockets is not None and len(str(sockets / "k-5")) < 100 else None
        km = kernel_manager(tmp_path, force_own_spec, socket_prefix=prefix)
    else:
        km = shared.manager(tmp_path)
        nb.cells.insert(0, nbformat.v4.new_code_cell(RESET_CELL.format(work=str(work), tmp=os.environ["TMPDIR"])))
    t0 = time.monotonic()
    deadline = t0 + NOTEBOOK_TIMEOUT_S

    def cell_timeout(cell) -> int:  # noqa: ARG001 - nbclient passes the cell
        return max(1, min(CELL_TIMEOUT_S, int(deadline - time.monotonic())))

    client = NotebookClient(nb, km=km, timeout_func=cell_timeout, startup_timeout=STARTUP_TIMEOUT_S,
                            allow_errors=False, resources={"metadata": {"path": str(work)}})
    done = False
    try:
        # cleanup_kc: shut the kernel down afterwards (we own km); a shared one stays up
        client.execute(cleanup_kc=shared is None)
        done = True
    except CellTimeoutError:
        what = ("the notebook's" if time.monotonic() >= deadline - 1 else "a cell's")
        pytest.fail(f"{name}: {what} time limit ({NOTEBOOK_TIMEOUT_S} s per notebook, {CELL_TIMEOUT_S} s per cell) "
                    f"ran out after {time.monotonic() - t0:.0f} s; {cell_times(nb)}; {_load()}", pytrace=False)
    except RuntimeError as exc:
        if not str(exc).startswith("Kernel"):
            raise
        atexit.unregister(client._cleanup_kernel)  # nbclient leaves it registered when start-up fails
        pytest.fail(f"{name}: the kernel did not start ({exc}; start-up limit {STARTUP_TIMEOUT_S} s, "
                    f"{time.monotonic() - t0:.0f} s elapsed; {_load()})", pytrace=False)
    finally:
        if shared is None:
            if km.has_kernel:
                run_sync(km.shutdown_kernel)(now=True)
            if sockets is not None:
                shutil.rmtree(sockets, ignore_errors=True)
        else:
            nb.cells.pop(0)
            if client.kc is not None:
                client.kc.stop_channels()
            if not done:
                shared.shutdown()
    elapsed = time.monotonic() - t0
    if elapsed > SLOW_S:
        warnings.warn(f"{name} took {elapsed:.0f} s (more than {SLOW_S} s): {cell_times(nb)}; {_load()}",
                      stacklevel=2)
    return nb


def _without_version(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("#       jupytext_version:"))


def test_all_notebooks_present_and_well_formed():
    """Every workflow notebook is there, as a canonical percent-format script paired with an .ipynb."""
    names = [p.stem for p in NOTEBOOKS]
    assert sorted(names) == sorted(EXPECTED), f"notebooks/ holds {names}; expected {list(EXPECTED)}"
    for p in NOTEBOOKS:
        text = p.read_text(encoding="utf-8")
        nb = jupytext.reads(text, fmt="py:percent")
        nbformat.validate(nb)
        meta = nb.metadata
        assert meta.get("kernelspec", {}).get("name") == "python3", p.name
        assert meta["jupytext"]["text_representation"]["format_name"] == "percent", p.name
        assert set(meta["jupytext"]["formats"].split(",")) == {"ipynb", "py:percent"}, p.name
        # what jupytext writes back is the file itself: opening and saving it in Jupyter changes nothing
        assert _without_version(jupytext.writes(nb, fmt="py:percent")) == _without_version(text), (
            f"{p.name} is not in jupytext's canonical percent format: run jupytext --to py:percent {p.name}")
        kinds = [c.cell_type for c in nb.cells]
        assert kinds.count("markdown") >= 3 and kinds.count("code") >= 3, p.name
        for i, cell in enumerate(nb.cells):
            assert "_helpers" not in cell.source, f"{p.name} cell {i} uses a private helper module"


def test_own_kernelspec_runs(tmp_path, kernel_env):
    """The fallback kernelspec (written on the fly for sys.executable) starts and imports the repo."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import sys, os, tagdesign\nprint(sys.executable)\nprint(os.getcwd())\n"
                                          "print(tagdesign.__file__)")]
    run_notebook(nb, tmp_path, force_own_spec=True)
    text = nb.cells[0].outputs[0]["text"].split("\n")
    assert Path(text[0]).resolve() == Path(sys.executable).resolve()
    assert Path(text[1]).resolve() == (tmp_path / "work").resolve()
    assert Path(text[2]).resolve().parent == UNDER_TEST  # the kernel imports the tagdesign under test


@pytest.fixture(scope="module")
def shared_kernel():
    """The kernel the workflow notebooks run in, one after the other (shut down after the last)."""
    k = SharedKernel()
    yield k
    k.shutdown()


def test_shared_kernel_resets_between_notebooks(tmp_path, kernel_env, shared_kernel):
    """What one notebook leaves in the shared kernel is gone for the next: its names, figures, rc settings,
    print options, warning filters, environment and working directory."""
    first = nbformat.v4.new_notebook()
    first.cells = [nbformat.v4.new_code_cell(
        "import os, warnings, numpy as np, matplotlib, matplotlib.pyplot as plt\n"
        "leftover = 1; fig = plt.figure(); matplotlib.rcParams['lines.linewidth'] = 7.0\n"
        "np.set_printoptions(precision=2); warnings.simplefilter('error'); os.environ['TD_LEFTOVER'] = '1'\n"
        "os.chdir('/')")]
    second = nbformat.v4.new_notebook()
    second.cells = [nbformat.v4.new_code_cell(
        "import os, warnings, numpy as np, matplotlib, matplotlib.pyplot as plt\n"
        "print('leftover' in dir(), plt.get_fignums(), matplotlib.rcParams['lines.linewidth'],\n"
        "      np.get_printoptions()['precision'], warnings.filters[0][0] == 'error', 'TD_LEFTOVER' in os.environ)\n"
        "print(os.getcwd())")]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    run_notebook(first, tmp_path / "a", shared=shared_kernel)
    run_notebook(second, tmp_path / "b", shared=shared_kernel)
    text = second.cells[0].outputs[0]["text"].split("\n")
    assert text[0] == f"False [] {matplotlib_default('lines.linewidth')} 8 False False", text
    assert Path(text[1]).resolve() == (tmp_path / "b" / "work").resolve()
    assert len(second.cells) == 1  # the reset cell is not left in the notebook


def matplotlib_default(key: str):
    import matplotlib

    return matplotlib.rc_params()[key]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, kernel_env, shared_kernel):
    """The notebook runs top to bottom without an error (its asserts hold) and shows at least one figure."""
    nb = jupytext.read(path)
    run_notebook(nb, tmp_path, name=path.name, shared=shared_kernel)
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.outputs
                 if "image/png" in o.get("data", {}))
    assert images >= 1, f"{path.name} displayed no figure"
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
