"""The ``tagdesign`` command line.

Subcommands live one per module in :mod:`tagdesign.commands`; each module defines
``register(subparsers)`` which adds its parser and sets ``func`` (returning an exit status).

Exit status: 0 success, 1 internal error (or a failed check, for ``verify``), 2 bad input (a bad
value or file, or a file that cannot be read or written: ``OSError``, also inside a build step).
Bad input prints one ``error:`` line naming the file or option, the value and what is allowed;
never a traceback (``--debug`` shows one for internal errors).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import warnings

from . import __version__
from .errors import INPUT_ERRORS, BuildError


def _format_warning(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
    return f"warning: {message}\n"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own usage errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        self.exit(2, f"error: {message}\n")

    def _get_values(self, action, arg_strings):  # noqa: ANN001, ANN202
        # argparse drops a "--" value (``--opt=--``) and hands the option an empty list, unconverted
        if action.option_strings and action.nargs is None and not [a for a in arg_strings if a != "--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value")
        return super()._get_values(action, arg_strings)


def _os_error(exc: OSError) -> str:
    """One line for an operating-system error: the file(s) and the reason."""
    names = " -> ".join(str(f) for f in (exc.filename, exc.filename2) if f is not None)
    return f"{names}: {exc.strerror or exc}" if names else str(exc.strerror or exc)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every discovered subcommand."""
    from . import commands as commands_pkg

    p = _Parser(prog="tagdesign", description="Design, build and verify lens mmWave backscatter tags "
                "(DragonFly) and localize them with one MIMO FMCW radar.")
    p.add_argument("--version", action="version", version=f"tagdesign {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    order = []
    for mod in pkgutil.iter_modules(commands_pkg.__path__):
        m = importlib.import_module(f"{commands_pkg.__name__}.{mod.name}")
        if hasattr(m, "register"):
            order.append((getattr(m, "ORDER", 50), mod.name, m))
    for _, _, m in sorted(order, key=lambda t: (t[0], t[1])):
        m.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    warnings.formatwarning = _format_warning
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # a usage error (2), --help or --version (0): returned, as every other status
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    # Commands only write files: a non-interactive backend, whatever the machine's display. matplotlib
    # itself is imported only by a command that plots (~0.2 s of start-up otherwise): until then the
    # backend is chosen through the environment, which matplotlib reads when it is imported.
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.formatwarning = _format_warning
            rc = args.func(args)
        return int(rc or 0)
    except INPUT_ERRORS as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except BuildError as exc:
        cause = exc.__cause__
        if isinstance(cause, OSError) and not args.debug:   # the disk, not the code: full, read-only, gone
            print(f"error: build step {exc.step!r} could not write: {_os_error(cause)}", file=sys.stderr)
            return 2
        print(f"error: {exc}", file=sys.stderr)
        if args.debug and cause is not None:
            import traceback

            traceback.print_exception(cause)
        else:
            print("(internal error; rerun with --debug for the traceback)", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a file or directory the command was given cannot be read or written
        if args.debug:
            raise
        print(f"error: {_os_error(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - last line of defence: no traceback for users
        if args.debug:
            raise
        print(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
