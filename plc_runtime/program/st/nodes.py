"""The typed syntax tree of a Structured Text file: frozen dataclasses with positions.

``parse.py`` builds it from the lark parse tree; ``check.py`` reads it. Every node carries
``pos``, the (line, column) where it starts in the source, both 1-based. Names keep the
spelling of the source; the checker folds case (ST identifiers are case-insensitive).
"""

from __future__ import annotations

from dataclasses import dataclass

Pos = tuple[int, int]  # line, column (1-based)


# ----------------------------------------------------------------- expressions

@dataclass(frozen=True, eq=False)
class Literal:
    """A constant. ``kind`` is 'int', 'real', 'bool', 'time' or 'enum'; ``type_name`` the
    type of a typed literal (``INT#5``, ``Color#Red``), else None; ``value`` is the Python
    value (TIME in milliseconds; an enum literal's value is its member name)."""

    pos: Pos
    kind: str
    value: bool | int | float | str
    type_name: str | None = None


@dataclass(frozen=True, eq=False)
class Name:
    pos: Pos
    id: str


@dataclass(frozen=True, eq=False)
class Member:
    """``base.name``: a struct field or a function-block pin."""

    pos: Pos
    base: Expr
    name: str


@dataclass(frozen=True, eq=False)
class Index:
    pos: Pos
    base: Expr
    indices: tuple[Expr, ...]


@dataclass(frozen=True, eq=False)
class Unary:
    pos: Pos
    op: str  # '-' or 'NOT'
    operand: Expr


@dataclass(frozen=True, eq=False)
class Binary:
    pos: Pos
    op: str  # upper case: OR XOR AND = <> < > <= >= + - * / MOD **
    left: Expr
    right: Expr


@dataclass(frozen=True, eq=False)
class Arg:
    """One argument of a call: positional (``name`` None), ``name := value``, or the output
    assignment ``name => target`` (``out`` True, ``value`` the target variable)."""

    pos: Pos
    name: str | None
    value: Expr
    out: bool = False


@dataclass(frozen=True, eq=False)
class Call:
    """A function call, or a function-block call when ``name`` is an FB instance."""

    pos: Pos
    name: str
    args: tuple[Arg, ...]


Expr = Literal | Name | Member | Index | Unary | Binary | Call


# ----------------------------------------------------------------- initial values

@dataclass(frozen=True, eq=False)
class ArrayInit:
    """``[1, 2, 3(0)]``: items, each (repeat count, value or None for the default)."""

    pos: Pos
    items: tuple[tuple[int, Init | None], ...]


@dataclass(frozen=True, eq=False)
class StructInit:
    """``(x := 1.0, y := 2)``: a struct's fields, or a function block's parameters."""

    pos: Pos
    fields: tuple[tuple[str, Init, Pos], ...]


Init = Expr | ArrayInit | StructInit


# ----------------------------------------------------------------- types

@dataclass(frozen=True, eq=False)
class NamedType:
    pos: Pos
    name: str


@dataclass(frozen=True, eq=False)
class ArrayType:
    pos: Pos
    ranges: tuple[tuple[Expr, Expr], ...]
    elem: TypeRef


TypeRef = NamedType | ArrayType


@dataclass(frozen=True, eq=False)
class StructDecl:
    pos: Pos
    name: str
    fields: tuple[VarDecl, ...]


@dataclass(frozen=True, eq=False)
class EnumDecl:
    pos: Pos
    name: str
    values: tuple[tuple[str, int | None, Pos], ...]
    default: str | None = None


TypeDecl = StructDecl | EnumDecl


# ----------------------------------------------------------------- declarations

@dataclass(frozen=True, eq=False)
class VarDecl:
    pos: Pos
    names: tuple[tuple[str, Pos], ...]
    type: TypeRef
    init: Init | None


@dataclass(frozen=True, eq=False)
class VarSection:
    """``kind`` is VAR, VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT, VAR_TEMP (VAR_GLOBAL and
    VAR_EXTERNAL parse, and the checker refuses them)."""

    pos: Pos
    kind: str
    constant: bool
    retain: bool
    decls: tuple[VarDecl, ...]


# ----------------------------------------------------------------- statements

@dataclass(frozen=True, eq=False)
class Assign:
    pos: Pos
    target: Expr
    value: Expr


@dataclass(frozen=True, eq=False)
class CallStmt:
    pos: Pos
    call: Call


@dataclass(frozen=True, eq=False)
class If:
    pos: Pos
    branches: tuple[tuple[Expr, tuple[Stmt, ...]], ...]
    orelse: tuple[Stmt, ...] | None


@dataclass(frozen=True, eq=False)
class CaseLabel:
    pos: Pos
    lo: Literal | Name
    hi: Literal | Name | None


@dataclass(frozen=True, eq=False)
class Case:
    pos: Pos
    selector: Expr
    clauses: tuple[tuple[tuple[CaseLabel, ...], tuple[Stmt, ...]], ...]
    orelse: tuple[Stmt, ...] | None


@dataclass(frozen=True, eq=False)
class For:
    pos: Pos
    var: Name
    start: Expr
    stop: Expr
    step: Expr | None
    body: tuple[Stmt, ...]


@dataclass(frozen=True, eq=False)
class While:
    pos: Pos
    cond: Expr
    body: tuple[Stmt, ...]


@dataclass(frozen=True, eq=False)
class Repeat:
    pos: Pos
    body: tuple[Stmt, ...]
    until: Expr


@dataclass(frozen=True, eq=False)
class Jump:
    """EXIT, CONTINUE or RETURN."""

    pos: Pos
    kind: str


Stmt = Assign | CallStmt | If | Case | For | While | Repeat | Jump


# ----------------------------------------------------------------- units

@dataclass(frozen=True, eq=False)
class Pou:
    """A PROGRAM, FUNCTION_BLOCK or FUNCTION (``return_type`` only for a FUNCTION)."""

    pos: Pos
    kind: str
    name: str
    return_type: TypeRef | None
    sections: tuple[VarSection, ...]
    body: tuple[Stmt, ...]


@dataclass(frozen=True, eq=False)
class Unit:
    """One source file: its types and POUs in file order."""

    types: tuple[TypeDecl, ...]
    pous: tuple[Pou, ...]
