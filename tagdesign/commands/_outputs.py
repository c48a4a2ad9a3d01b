"""The one overwrite rule, for every command that writes files: :class:`Outputs`.

A command registers each file (or output directory) it is going to write *before* the work starts;
an existing one stops it at once with exit 2 (one ``error:`` line naming the option and the path and
saying to pass ``--force``). The command then writes into scratch names the :class:`Outputs` hands
out — ``NAME`` inside a hidden sibling directory ``.NAME.PID-HEX.partial/`` for a file (the file
keeps its name: tools that show or parse it see the real one), a hidden sibling directory for an
output directory — and only when everything succeeded are the scratch files renamed over their
final names (``os.replace``, atomic per file). A command that fails, is interrupted or refused
leaves nothing behind: no half-written file, no header-only CSV, an earlier file untouched, its
scratch (its own, just created) removed.

``--force`` replaces an existing **regular file** only: never a directory, a symlink, a device or a
FIFO, and never anything the command would not itself write (in an output directory only the file
names the command produces are replaced; the user's other files stay).

The live recordings (``track --record``) stream into their final name so that a crash keeps what
was received; they use :func:`check_new_file` (a check that never deletes anything) instead.
"""

from __future__ import annotations

import os
import secrets
import shutil
import stat
from pathlib import Path

from ..errors import DesignError


def _refuse_existing(path: Path, option: str, force: bool, *, is_dir_ok: bool = False) -> None:
    """Raise the one overwrite error if ``path`` exists (and may not be replaced)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise DesignError("command line", option, str(path), "a path that can be created",
                          problem=f"cannot use it ({exc.strerror})") from None
    if is_dir_ok and stat.S_ISDIR(st.st_mode):
        return
    if not stat.S_ISREG(st.st_mode):
        raise DesignError("command line", option, str(path),
                          "a path that does not exist yet (--force replaces regular files only)",
                          problem="exists and is not a regular file")
    if not force:
        raise DesignError("command line", option, str(path),
                          "a file that does not exist yet; pass --force to replace it",
                          problem="exists (refusing to overwrite it without --force)")


def check_new_file(path: Path, option: str, force: bool) -> None:
    """Check that ``path`` may be written: it does not exist, or ``force`` and it is a regular file.

    Never deletes anything (the writer replaces the file when it opens it). The parent directory
    must exist.

    Raises
    ------
    tagdesign.errors.DesignError
        Naming the option and the path (exit 2).
    """
    path = Path(path)
    _refuse_existing(path, option, force)
    parent = path.parent
    if not parent.is_dir():
        raise DesignError("command line", option, str(path), "a path in an existing directory",
                          problem=f"directory {parent} does not exist")


def check_new_directory(path: Path, option: str, force: bool, names: tuple[str, ...] | list[str] = ()) -> None:
    """Check, before the work, that output directory ``path`` may receive the files ``names``.

    ``path`` may be missing (its parent must exist) or a directory; each of ``names`` (relative
    paths) inside it must not exist, or ``force`` and be a regular file. Nothing is created.
    """
    path = Path(path)
    _refuse_existing(path, option, force, is_dir_ok=True)
    if not path.exists() and not path.parent.is_dir():
        raise DesignError("command line", option, str(path), "a directory whose parent exists",
                          problem=f"directory {path.parent} does not exist")
    for rel in names:
        _refuse_existing(path / rel, option, force)


def _scratch_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(4)}.partial")


class Outputs:
    """The files one command run writes, committed all together or not at all.

    Use as a context manager: leaving the block normally commits (renames every scratch file
    over its final name), leaving it by an exception discards every scratch file and directory.

    Parameters
    ----------
    force : bool
        Replace existing regular files (``--force``).
    """

    def __init__(self, force: bool = False) -> None:
        self.force = bool(force)
        self._files: list[tuple[Path, Path, str]] = []     # (final, scratch, option)
        self._dirs: list[tuple[Path, Path, str]] = []      # (final dir, scratch dir, option)
        self._done = False

    # --- registration (before the work) ---------------------------------------------------
    def file(self, path: Path, option: str) -> Path:
        """Register output file ``path`` (given by ``option``); returns the scratch path to write.

        Raises
        ------
        DesignError
            If ``path`` exists (and not ``force``, or it is not a regular file) or its directory
            does not exist.
        """
        path = Path(path)
        if any(path == f for f, _, _ in self._files):
            raise DesignError("command line", option, str(path), "a file no other output of this command uses",
                              problem="given twice")
        check_new_file(path, option, self.force)
        scratch = _scratch_name(path)     # a scratch directory: the file inside keeps its real name
        scratch.mkdir()
        tmp = scratch / path.name
        self._files.append((path, tmp, option))
        return tmp

    def directory(self, path: Path, option: str, names: tuple[str, ...] | list[str] = ()) -> Path:
        """Register output directory ``path``; returns an empty scratch directory to write into.

        ``path`` may exist (a directory): only the files the command writes into the scratch
        directory are moved into it, each following the rule of :meth:`file`. ``names`` (relative
        paths the command is known to write) are checked now, so a refusal comes before the work;
        whatever else the command writes is checked at commit, before anything moves.
        """
        path = Path(path)
        check_new_directory(path, option, self.force, names)
        tmp = _scratch_name(path)
        tmp.mkdir()
        self._dirs.append((path, tmp, option))
        return tmp

    def final(self, scratch: Path) -> Path:
        """The final path of a scratch path (file, directory or a file inside a scratch directory)."""
        scratch = Path(scratch)
        for f, t, _ in self._files:
            if scratch == t:
                return f
        for d, t, _ in self._dirs:
            if scratch == t or t in scratch.parents:
                return d / scratch.relative_to(t)
        return scratch

    # --- commit / discard -----------------------------------------------------------------
    def _dir_moves(self) -> list[tuple[Path, Path, str]]:
        moves = []
        for d, t, opt in self._dirs:
            for dirpath, _, filenames in os.walk(t):
                for name in sorted(filenames):
                    src = Path(dirpath, name)
                    moves.append((src, d / src.relative_to(t), opt))
        return moves

    def commit(self) -> None:
        """Check every destination again, then rename every scratch file over its final name."""
        if self._done:
            return
        moves = [(t, f, opt) for f, t, opt in self._files if t.exists()] + self._dir_moves()
        for _, dest, opt in moves:          # nothing moves unless every destination may be written
            _refuse_existing(dest, opt, self.force)
            for parent in dest.parents:     # a file where the command needs a directory
                if parent.exists() or parent.is_symlink():
                    if not parent.is_dir():
                        raise DesignError("command line", opt, str(parent), "a directory",
                                          problem="exists and is not a directory")
                    break
        for src, dest, _ in moves:
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dest)
        self._done = True
        self.discard()

    def discard(self) -> None:
        """Remove every scratch file and directory (created by this object, so ours to remove)."""
        for _, t, _ in self._files:
            shutil.rmtree(t.parent, ignore_errors=True)
        for _, t, _ in self._dirs:
            shutil.rmtree(t, ignore_errors=True)
        self._files.clear()
        self._dirs.clear()

    def __enter__(self) -> "Outputs":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:  # noqa: ANN001
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self.discard()
                raise
        else:
            self.discard()
