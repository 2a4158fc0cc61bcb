"""Program entries that name a Structured Text source (``source: st/demo.st``).

The loader calls ``build_st_program`` for such an entry: it reads the file (relative to the
project file), compiles it once (``plc_runtime.program.st``) and returns the ProgramSpec, or
reports every ST error as ``FILE.st:LINE:COL``. The pins are checked against the tag table
by ``check_st_pins`` once the tags are built (a pin to a missing tag, a type that differs
from the tag's, a VAR RETAIN variable on a tag that is not retained).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..image.tagspec import TagSpec
from ..program.api import NoParams
from ..program.st import StError, check_pins, compile_st, st_program_class
from ..program.st.symbols import PouInfo
from .model import ConfigIssue, ProgramSpec
from .report import Reporter
from .yamlmarks import Path as YPath

__all__ = ["StPending", "build_st_program", "check_st_pins", "st_display_path"]


@dataclass(frozen=True)
class StPending:
    """An ST program entry whose pins wait for the tag table."""

    path: YPath
    pou: PouInfo
    pins: dict[str, str]


def st_display_path(report: Reporter, source: str) -> str:
    """The ST file as errors name it: beside the project file, as the user wrote it."""
    p = Path(source)
    return str(p if p.is_absolute() else Path(report.file).parent / p)


def build_st_program(report: Reporter, base_dir: Path, path: YPath, d: dict[str, Any]
                     ) -> tuple[ProgramSpec, StPending] | None:
    if "class" in d:
        report.err((*path, "source"), "give either class: (a Python program) or source: "
                                      "(a Structured Text file), not both")
        return None
    if d.get("params"):
        report.err((*path, "params"), "an ST program takes no params; declare VAR CONSTANT "
                                      "values in the .st file, or pin variables to tags")
        return None
    source = d["source"]
    file = Path(source) if Path(source).is_absolute() else base_dir / source
    shown = st_display_path(report, source)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        report.err((*path, "source"), f"cannot read the ST source '{source}': {exc.strerror}")
        return None
    except UnicodeDecodeError as exc:
        report.err((*path, "source"), f"the ST source '{source}' is not UTF-8 text: {exc.reason}")
        return None
    try:
        unit = compile_st(text, shown)
    except StError as exc:
        for i in exc.issues:
            report.issues.append(ConfigIssue(i.file, i.line, i.col, i.message))
        report.bad.add(tuple(path))
        return None
    try:
        pou = unit.program_named(d.get("pou"))
    except LookupError as exc:
        report.err((*path, "pou" if "pou" in d else "source"), str(exc))
        return None
    pins = dict(d.get("pins") or {})
    cls = st_program_class(unit, pou, pins)
    spec = ProgramSpec(d["name"], f"{source}:{pou.name}", cls, NoParams(), report.where(path))
    return spec, StPending(path, pou, pins)


def check_st_pins(report: Reporter, pending: list[StPending], tags: Mapping[str, TagSpec]
                  ) -> None:
    for p in pending:
        for var, message in check_pins(p.pou, p.pins, tags):
            if var is None:
                report.err((*p.path, "pins") if p.pins else p.path, message)
            else:
                report.err((*p.path, "pins", var), message)
