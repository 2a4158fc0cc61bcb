"""The types of the ST compiler: elementary, ARRAY, STRUCT, enumerations, function blocks.

Integers carry their width and signedness; ``ANY_INT`` / ``ANY_REAL`` are the types of an
untyped literal (``5``, ``1.5``), which take the type their context needs. Implicit
conversions are the IEC 61131-3 ed. 3 widening ones (INT -> DINT -> LINT, UINT -> DINT,
INT -> REAL, DINT -> LREAL, REAL -> LREAL, BYTE -> WORD ...); anything narrower needs an
explicit ``*_TO_*``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Elem:
    name: str

    def __str__(self) -> str:
        return {"ANY_INT": "an integer literal", "ANY_REAL": "a real literal"}.get(
            self.name, self.name)


@dataclass(frozen=True)
class ArrayT:
    dims: tuple[tuple[int, int], ...]
    elem: Ty

    def __str__(self) -> str:
        d = ", ".join(f"{lo}..{hi}" for lo, hi in self.dims)
        return f"ARRAY[{d}] OF {self.elem}"


@dataclass(frozen=True)
class StructT:
    name: str
    fields: tuple[tuple[str, Ty], ...]  # declared spelling, in order

    def __str__(self) -> str:
        return self.name

    def field(self, name: str) -> tuple[str, Ty] | None:
        for f, t in self.fields:
            if f.upper() == name.upper():
                return f, t
        return None


@dataclass(frozen=True)
class EnumT:
    name: str
    members: tuple[tuple[str, int], ...]
    default: int = 0

    def __str__(self) -> str:
        return self.name

    def value(self, member: str) -> int | None:
        for m, v in self.members:
            if m.upper() == member.upper():
                return v
        return None


@dataclass(frozen=True)
class FbT:
    """A function-block type: a user FUNCTION_BLOCK or one of the library's."""

    name: str
    builtin: bool

    def __str__(self) -> str:
        return self.name


Ty = Elem | ArrayT | StructT | EnumT | FbT

# (bits, signed)
INTS: dict[str, tuple[int, bool]] = {
    "SINT": (8, True), "INT": (16, True), "DINT": (32, True), "LINT": (64, True),
    "USINT": (8, False), "UINT": (16, False), "UDINT": (32, False), "ULINT": (64, False),
}
BITS: dict[str, int] = {"BYTE": 8, "WORD": 16, "DWORD": 32, "LWORD": 64}
REALS = ("REAL", "LREAL")
ELEMENTARY = ("BOOL", *INTS, *BITS, *REALS, "TIME")
TIME_BITS = 32  # TIME is a DINT of milliseconds, as on an S7-1200 and in the process image

BOOL, TIME, DINT = Elem("BOOL"), Elem("TIME"), Elem("DINT")
REAL, LREAL = Elem("REAL"), Elem("LREAL")
ANY_INT, ANY_REAL = Elem("ANY_INT"), Elem("ANY_REAL")

_WIDER: dict[str, tuple[str, ...]] = {
    "SINT": ("INT", "DINT", "LINT", "REAL", "LREAL"),
    "INT": ("DINT", "LINT", "REAL", "LREAL"),
    "DINT": ("LINT", "LREAL"),
    "LINT": (),
    "USINT": ("UINT", "UDINT", "ULINT", "INT", "DINT", "LINT", "REAL", "LREAL"),
    "UINT": ("UDINT", "ULINT", "DINT", "LINT", "REAL", "LREAL"),
    "UDINT": ("ULINT", "LINT", "LREAL"),
    "ULINT": (),
    "BYTE": ("WORD", "DWORD", "LWORD"),
    "WORD": ("DWORD", "LWORD"),
    "DWORD": ("LWORD",),
    "LWORD": (),
    "REAL": ("LREAL",),
}


def name_of(t: Ty) -> str:
    return t.name if isinstance(t, Elem) else ""


def is_int(t: Ty) -> bool:
    """An integer or bit-string type, or an integer literal."""
    return isinstance(t, Elem) and (t.name in INTS or t.name in BITS or t is ANY_INT
                                    or t.name == "ANY_INT")


def is_real(t: Ty) -> bool:
    return isinstance(t, Elem) and t.name in ("REAL", "LREAL", "ANY_REAL")


def is_num(t: Ty) -> bool:
    return is_int(t) or is_real(t)


def is_bits(t: Ty) -> bool:
    return isinstance(t, Elem) and t.name in BITS


def is_literal(t: Ty) -> bool:
    return isinstance(t, Elem) and t.name in ("ANY_INT", "ANY_REAL")


def int_range(t: Ty) -> tuple[int, int] | None:
    """The value range of an integer type (bit strings are unsigned); None for others."""
    if not isinstance(t, Elem):
        return None
    if t.name in INTS:
        bits, signed = INTS[t.name]
    elif t.name in BITS:
        bits, signed = BITS[t.name], False
    elif t.name == "TIME":
        bits, signed = TIME_BITS, True
    else:
        return None
    return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)


def widens(src: Ty, dst: Ty) -> bool:
    """Whether a value of ``src`` converts implicitly to ``dst`` (without loss)."""
    if src == dst:
        return True
    if isinstance(src, Elem) and isinstance(dst, Elem):
        if src.name == "ANY_INT":
            return is_num(dst)
        if src.name == "ANY_REAL":
            return is_real(dst)
        return dst.name in _WIDER.get(src.name, ())
    return False


def common(a: Ty, b: Ty) -> Ty | None:
    """The type both operands convert to, or None."""
    if a == b:
        return a
    if widens(a, b):
        return b
    if widens(b, a):
        return a
    if is_literal(a) and is_literal(b):
        return ANY_REAL
    for lit, other in ((a, b), (b, a)):  # an integer and a real literal: a real type
        if lit == ANY_REAL and is_int(other):
            for r in (Elem("REAL"), Elem("LREAL")):
                if widens(other, r):
                    return r
    return None


def real_of(t: Ty) -> Elem:
    """The real type a numeric value is computed in by the float functions (SQRT, **)."""
    if t == REAL or (widens(t, REAL) and not is_literal(t)):
        return REAL
    return LREAL


def default_value(t: Ty) -> Any:
    """The IEC default initial value of an elementary or enumerated type."""
    if isinstance(t, EnumT):
        return t.default
    if t == BOOL:
        return False
    if is_real(t):
        return 0.0
    return 0
