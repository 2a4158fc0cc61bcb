"""plc-runtime init: a small working project to start from.

It writes the project of the README's FlowDemo (``starter/`` beside this module): a project
file on the simulated plant, one program in ``programs/``, and a scan-cycle test that uses
the ``plc_harness`` pytest fixture. ``pytest`` in that folder runs the test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

STARTER = Path(__file__).resolve().parent / "starter"
FILES = ("hmi_tags.yaml", "programs/flow_demo.py", "test_flow_demo.py")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "init", help="write a small working project (project file, a program, a test) to DIR"
    )
    p.add_argument("dir", nargs="?", default=".", metavar="DIR",
                   help="folder of the new project (made if missing; default: here)")
    p.set_defaults(func=cmd_init)


def write_starter(folder: Path) -> list[Path]:
    """Copy the starter project into ``folder``; FileExistsError (nothing written) if a file
    it would write is already there."""
    targets = [folder / f for f in FILES]
    present = [t for t in targets if t.exists()]
    if present:
        raise FileExistsError(", ".join(str(t) for t in present))
    for name, target in zip(FILES, targets, strict=True):
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text((STARTER / name).read_text(encoding="utf-8"), encoding="utf-8")
    return targets


def cmd_init(args: argparse.Namespace) -> int:
    folder = Path(args.dir)
    if folder.exists() and not folder.is_dir():
        print(f"plc-runtime init: {folder} is a file, not a folder", file=sys.stderr)
        return 2
    try:
        written = write_starter(folder)
    except FileExistsError as exc:
        print(f"plc-runtime init: would overwrite {exc}; nothing was written", file=sys.stderr)
        return 2
    for path in written:
        print(f"wrote {path}")
    cd = "" if folder.resolve() == Path.cwd().resolve() else f"cd {folder} && "
    print(f"next: {cd}plc-runtime check && pytest && plc-runtime run")
    return 0
