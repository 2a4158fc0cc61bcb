"""plc-runtime st show | check: the Structured Text compiler from the command line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ..program.st import StError, compile_st


def _compile(path: str) -> Any:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        print(f"{path}:1:1: cannot read the file: {exc}", file=sys.stderr)
        return None
    try:
        return compile_st(text, path)
    except StError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        print(f"{path}: {len(exc.issues)} error(s)", file=sys.stderr)
        return None


def cmd_show(args: argparse.Namespace) -> int:
    unit = _compile(args.file)
    if unit is None:
        return 2
    print(unit.source, end="")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    code = 0
    for f in args.files:
        unit = _compile(f)
        if unit is None:
            code = 2
        else:
            pous = ", ".join(f"{p.kind} {p.name}" for p in unit.checked.pous.values())
            print(f"{f}: OK ({pous})")
    return code


def register(sub: Any) -> None:
    p = sub.add_parser("st", help="Structured Text: show the Python a .st file compiles to")
    ssub = p.add_subparsers(dest="st_command", required=True, metavar="ACTION")
    s = ssub.add_parser("show", help="print the Python generated from FILE.st")
    s.add_argument("file", metavar="FILE.st")
    s.set_defaults(func=cmd_show)
    c = ssub.add_parser("check", help="check .st files alone (errors as FILE:LINE:COL)")
    c.add_argument("files", nargs="+", metavar="FILE.st")
    c.set_defaults(func=cmd_check)
