"""An ST PROGRAM as a ``plc_runtime.program.Program``, with its pins to tags.

``st_program_class(unit, pou, pins)`` makes the class the scan engine runs like any
Python program: ``setup`` binds the pins (VAR_INPUT read, VAR_OUTPUT / VAR_IN_OUT /
VAR RETAIN written, so they are the program's outputs and take their safe values in STOP
and FAULT), ``scan`` reads the VAR_INPUT and VAR_IN_OUT pins, runs the body once and
writes the VAR_OUTPUT, VAR_IN_OUT and RETAIN pins. A VAR RETAIN variable is pinned to a
``retain: true`` tag and takes the tag's (restored) value at the first scan.

``check_pins`` says what is wrong with a program entry's pins, for the project loader.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from ...image.tagspec import TagSpec
from ..api import Program, ScanContext, TagBinder
from .compiler import CompiledUnit, st_line_of
from .errors import StRuntimeError
from .fblib import Env
from .sttypes import Elem
from .symbols import PouInfo, VarSym

__all__ = ["StProgram", "check_pins", "st_program_class"]

PINNABLE = ("VAR_INPUT", "VAR_OUTPUT", "VAR_IN_OUT")


def _describe(exc: BaseException) -> str:
    if isinstance(exc, ZeroDivisionError):
        return "division by zero"
    if isinstance(exc, ValueError) and "math domain" in str(exc):
        return "math domain error (SQRT or LN of a negative number, ASIN of more than 1, ...)"
    if isinstance(exc, RecursionError):
        return "calls nested too deep"
    return f"{type(exc).__name__}: {exc}"


class StProgram(Program):
    """Base of the classes ``st_program_class`` makes; one per program entry."""

    unit: ClassVar[CompiledUnit]
    pou: ClassVar[PouInfo]
    pins: ClassVar[dict[str, str]]  # variable (declared spelling) -> tag

    def setup(self, io: TagBinder) -> None:
        self.env = Env()
        self.instance = self.unit.python_class(self.pou)(self.env)
        self._in: list[tuple[str, Any]] = []
        self._out: list[tuple[str, Any]] = []
        self._restore: list[tuple[str, Any]] = []
        for var, tag in self.pins.items():
            v = self.pou.vars[var.upper()]
            write = v.section != "VAR_INPUT" or v.retain
            h = _bind(io, v, tag, write)
            if v.section in ("VAR_INPUT", "VAR_IN_OUT"):
                self._in.append((v.py, h))
            if write:
                self._out.append((v.py, h))
            if v.retain:
                self._restore.append((v.py, h))

    def scan(self, ctx: ScanContext) -> None:
        self.env.dt = ctx.dt_s
        if ctx.first_scan and ctx.cycle > 1:
            self._warm_restart()
        inst = self.instance
        if self._restore:  # the retained values, restored into their tags at start
            for attr, h in self._restore:
                setattr(inst, attr, h.value)
            self._restore = []
        for attr, h in self._in:
            setattr(inst, attr, h.value)
        try:
            inst()
        except Exception as exc:
            line = st_line_of(self.unit, exc)
            where = f"{self.unit.filename}:{line}" if line else self.unit.filename
            raise StRuntimeError(f"{where}: {_describe(exc)}") from exc
        for attr, h in self._out:
            h.value = getattr(inst, attr)

    def _warm_restart(self) -> None:
        """Back in RUN after STOP or FAULT: an IEC warm restart. Every variable and FB
        instance takes its initial value again, the VAR RETAIN ones keep theirs."""
        old = self.instance
        self.instance = self.unit.python_class(self.pou)(self.env)
        for v in self.pou.vars.values():
            if v.retain:
                setattr(self.instance, v.py, getattr(old, v.py))

    def variables(self) -> dict[str, Any]:
        """The current value of every elementary variable of the program (for tests)."""
        return {v.name: getattr(self.instance, v.py) for v in self.pou.vars.values()
                if v.section != "VAR_TEMP" and isinstance(v.ty, Elem)}


def _bind(io: TagBinder, v: VarSym, tag: str, write: bool) -> Any:
    t = v.ty.name if isinstance(v.ty, Elem) else ""
    if t == "BOOL":
        return io.bool(tag, write=write)
    if t in ("REAL", "LREAL"):
        return io.real(tag, write=write)
    return io.int(tag, write=write)


def st_program_class(unit: CompiledUnit, pou: PouInfo, pins: Mapping[str, str]
                     ) -> type[StProgram]:
    attrs = {"unit": unit, "pou": pou, "pins": dict(pins), "__module__": __name__,
             "__doc__": f"ST PROGRAM {pou.name} of {unit.filename}"}
    return type(f"St_{pou.name}", (StProgram,), attrs)


def check_pins(pou: PouInfo, pins: Mapping[str, str], tags: Mapping[str, TagSpec]
               ) -> list[tuple[str | None, str]]:
    """Problems of a program entry's pins, each (variable or None, message)."""
    out: list[tuple[str | None, str]] = []
    for var, tag in pins.items():
        v = pou.vars.get(var.upper())
        if v is None:
            names = ", ".join(x.name for x in pou.vars.values()
                              if x.section in PINNABLE or x.retain) or "none"
            out.append((var, f"PROGRAM {pou.name} has no variable '{var}' (pinnable: {names})"))
            continue
        if v.section not in PINNABLE and not v.retain:
            out.append((var, f"'{v.name}' is declared in {v.section}; only VAR_INPUT, "
                             "VAR_OUTPUT, VAR_IN_OUT and VAR RETAIN variables can be pinned"))
            continue
        if v.constant:
            out.append((var, f"'{v.name}' is a CONSTANT; it cannot be pinned"))
            continue
        spec = tags.get(tag)
        if spec is None:
            out.append((var, f"no tag named '{tag}'"))
            continue
        vt = v.ty.name if isinstance(v.ty, Elem) else str(v.ty)
        if vt != spec.type.value:
            out.append((var, f"'{v.name}' is {vt} but tag '{tag}' is "
                             f"{spec.type.value}; the types must match"))
            continue
        if v.retain and not spec.retain:
            out.append((var, f"'{v.name}' is VAR RETAIN but tag '{tag}' is not "
                             "retain: true; retain the tag, or drop RETAIN"))
    for v in pou.vars.values():
        if v.retain and not any(p.upper() == v.name.upper() for p in pins):
            out.append((None, f"VAR RETAIN variable '{v.name}' of {pou.name} is not pinned; "
                              "pin it to a tag with retain: true (the retentive memory "
                              "keeps tags)"))
    return out
