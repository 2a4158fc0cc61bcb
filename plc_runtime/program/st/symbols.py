"""What the checker learns about a file and hands to the code generator: the symbols of
each POU, the type of every expression, and what every name and call refers to."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from . import nodes as n
from .fblib import FbSig
from .sttypes import Ty

SECTIONS = ("VAR", "VAR_INPUT", "VAR_OUTPUT", "VAR_IN_OUT", "VAR_TEMP")


@dataclass
class VarSym:
    name: str  # declared spelling
    ty: Ty
    section: str  # VAR, VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT, VAR_TEMP, or RESULT (a function's)
    constant: bool
    retain: bool
    init: Any  # the folded initial value (see check.Checker.fold_init), or None: the default
    pos: n.Pos

    @property
    def py(self) -> str:
        return f"v_{self.name}"


@dataclass
class PouInfo:
    pou: n.Pou
    vars: dict[str, VarSym] = field(default_factory=dict)  # by upper-case name, in order
    ret: Ty | None = None

    @property
    def kind(self) -> str:
        return self.pou.kind

    @property
    def name(self) -> str:
        return self.pou.name

    def section(self, *kinds: str) -> list[VarSym]:
        return [v for v in self.vars.values() if v.section in kinds]


@dataclass
class FbCall:
    """A function-block call: instance, (pin, expr, type) inputs, (pin, target, type) outputs."""

    instance: n.Expr
    sig: FbSig | None  # the library's block, or None for a user FB
    pou: PouInfo | None
    inputs: list[tuple[str, n.Expr, Ty]]
    outputs: list[tuple[str, n.Expr, Ty]]


@dataclass
class FuncCall:
    """A call of a standard function (``pou`` None) or of a user FUNCTION; ``args`` in
    formal order, each with the type it is converted to (None: the parameter's default)."""

    name: str
    pou: PouInfo | None
    args: list[tuple[n.Expr | None, Ty]]


@dataclass
class Checked:
    unit: n.Unit
    filename: str
    pous: dict[str, PouInfo]
    types: dict[int, Ty] = field(default_factory=dict)  # id(expr) -> its type
    refs: dict[int, Any] = field(default_factory=dict)  # id(Name) -> VarSym | int (enum/const)
    calls: dict[int, FbCall | FuncCall] = field(default_factory=dict)
    user_types: dict[str, Ty] = field(default_factory=dict)

    def type_of(self, e: n.Expr) -> Ty:
        return self.types[id(e)]

    def programs(self) -> list[PouInfo]:
        return [p for p in self.pous.values() if p.kind == "PROGRAM"]
