"""Helpers of the ST tests: compile a snippet, run a PROGRAM's body, read its variables."""

from __future__ import annotations

import struct
from typing import Any

import pytest

from plc_runtime.program.st import StError, compile_st
from plc_runtime.program.st.compiler import CompiledUnit
from plc_runtime.program.st.fblib import Env


def f32(x: float) -> float:
    """x rounded to single precision, computed independently of the compiler (struct)."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0])


class Run:
    """One instance of a PROGRAM of a compiled unit, stepped by hand (dt seconds a scan)."""

    def __init__(self, src: str, pou: str | None = None, dt: float = 0.1,
                 filename: str = "t.st") -> None:
        self.unit: CompiledUnit = compile_st(src, filename)
        self.info = self.unit.program_named(pou)
        self.env = Env()
        self.env.dt = dt
        self.inst = self.unit.python_class(self.info)(self.env)

    def __call__(self, n: int = 1, **inputs: Any) -> Run:
        for k, v in inputs.items():
            setattr(self.inst, self.info.vars[k.upper()].py, v)
        for _ in range(n):
            self.inst()
        return self

    def __getitem__(self, name: str) -> Any:
        return getattr(self.inst, self.info.vars[name.upper()].py)


def evaluate(expr: str, rtype: str, decls: str = "", n: int = 1) -> Any:
    """``r : rtype := expr`` in a one-line PROGRAM; the value of r after n scans."""
    src = f"PROGRAM p\nVAR r : {rtype}; {decls} END_VAR\nr := {expr};\nEND_PROGRAM\n"
    return Run(src)(n)["r"]


def errors(src: str, filename: str = "t.st") -> list[str]:
    """Every error the compiler reports for ``src``, as FILE:LINE:COL: message."""
    with pytest.raises(StError) as info:
        compile_st(src, filename)
    return [str(i) for i in info.value.issues]
