"""``tagdesign init FILE``: write a commented starter design file (the paper's tag)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ._args import add_force
from ._outputs import Outputs

ORDER = 10


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("init", help="write a commented starter design file",
                       description="Write a commented starter design file: the DragonFly 24 GHz tag and its radar.")
    p.add_argument("file", type=Path, help="design file to create (.toml)")
    add_force(p, "FILE")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..design import default_design_text  # imported on use: `tagdesign --help` stays fast

    f: Path = args.file
    with Outputs(force=args.force) as outs:   # refuses an existing FILE without --force (exit 2)
        outs.file(f, "FILE").write_text(default_design_text(), encoding="utf-8")
    print(f"wrote {f} (edit it, then: tagdesign check {f})")
    return 0
