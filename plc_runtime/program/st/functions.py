"""The standard functions of IEC 61131-3 that ST programs may call: their typing rule (for
the checker) and the Python they become (for the code generator).

``type_call(name, args)`` returns (result type, the types the arguments are converted to)
or raises ``ValueError`` with a sentence to show at the call. ``FORMALS`` names the formal
parameters (``LIMIT(MN := 0, IN := x, MX := 100)``).
"""

from __future__ import annotations

from .sttypes import (
    ANY_INT,
    ANY_REAL,
    BOOL,
    DINT,
    ELEMENTARY,
    LREAL,
    TIME,
    Elem,
    Ty,
    common,
    is_bits,
    is_int,
    is_literal,
    is_num,
    is_real,
    real_of,
    widens,
)

FLOAT_FUNCS = {"SQRT": "_m.sqrt", "LN": "_m.log", "LOG": "_m.log10", "EXP": "_m.exp",
               "SIN": "_m.sin", "COS": "_m.cos", "TAN": "_m.tan", "ASIN": "_m.asin",
               "ACOS": "_m.acos", "ATAN": "_m.atan"}
SHIFTS = ("SHL", "SHR", "ROL", "ROR")
FORMALS: dict[str, tuple[str, ...]] = {
    **{f: ("IN",) for f in (*FLOAT_FUNCS, "ABS", "MOVE", "TRUNC")},
    **{f: ("IN", "N") for f in SHIFTS},
    "LIMIT": ("MN", "IN", "MX"),
    "SEL": ("G", "IN0", "IN1"),
}
VARIADIC = {"MIN": "IN", "MAX": "IN", "MUX": "IN"}  # MIN(IN1, IN2, ...), MUX(K, IN0, ...)


def conversion(name: str) -> tuple[Elem, Elem] | None:
    src, sep, dst = name.upper().partition("_TO_")
    if sep and src in ELEMENTARY and dst in ELEMENTARY:
        return Elem(src), Elem(dst)
    return None


def is_function(name: str) -> bool:
    up = name.upper()
    return up in FORMALS or up in VARIADIC or conversion(up) is not None


def _common_all(types: list[Ty]) -> Ty:
    t = types[0]
    for u in types[1:]:
        c = common(t, u)
        if c is None:
            raise ValueError(f"the arguments have no common type ({t} and {u})")
        t = c
    return t


def type_call(name: str, args: list[Ty]) -> tuple[Ty, list[Ty]]:
    up = name.upper()
    conv = conversion(up)
    if conv is not None:
        src, dst = conv
        _count(up, args, 1)
        if not widens(args[0], src) and not (is_literal(args[0]) and is_num(src)):
            raise ValueError(f"{up} takes {src}, not {args[0]}")
        return dst, [src]
    if up in FLOAT_FUNCS:
        _count(up, args, 1)
        if not is_num(args[0]):
            raise ValueError(f"{up} takes a REAL or LREAL, not {args[0]}")
        r = real_of(args[0])
        return (ANY_REAL if is_literal(args[0]) else r), [r]
    if up == "ABS":
        _count(up, args, 1)
        if not is_num(args[0]):
            raise ValueError(f"ABS takes a number, not {args[0]}")
        return args[0], [args[0]]
    if up == "TRUNC":
        _count(up, args, 1)
        if not is_real(args[0]):
            raise ValueError(f"TRUNC takes a REAL or LREAL, not {args[0]}")
        return DINT, [args[0]]
    if up == "MOVE":
        _count(up, args, 1)
        return args[0], [args[0]]
    if up in ("MIN", "MAX"):
        if len(args) < 2:
            raise ValueError(f"{up} takes at least 2 arguments")
        t = _common_all(args)
        if not (is_num(t) or t == TIME):
            raise ValueError(f"{up} takes numbers or TIME values, not {t}")
        return t, [t] * len(args)
    if up == "LIMIT":
        _count(up, args, 3)
        t = _common_all(args)
        if not (is_num(t) or t == TIME):
            raise ValueError(f"LIMIT takes numbers or TIME values, not {t}")
        return t, [t] * 3
    if up == "SEL":
        _count(up, args, 3)
        if args[0] != BOOL:
            raise ValueError(f"SEL's G must be BOOL, not {args[0]}")
        t = _common_all(args[1:])
        return t, [BOOL, t, t]
    if up == "MUX":
        if len(args) < 2:
            raise ValueError("MUX takes K and at least one input")
        if not is_int(args[0]):
            raise ValueError(f"MUX's K must be an integer, not {args[0]}")
        t = _common_all(args[1:])
        return t, [args[0], *([t] * (len(args) - 1))]
    if up in SHIFTS:
        _count(up, args, 2)
        if not is_int(args[0]) or args[0] == ANY_INT:
            raise ValueError(f"{up} takes a typed bit string or integer (e.g. WORD#16#00FF), "
                             f"not {args[0]}")
        if not is_int(args[1]):
            raise ValueError(f"{up}'s N must be an integer, not {args[1]}")
        return args[0], [args[0], args[1]]
    raise ValueError(f"unknown function '{name}'")  # pragma: no cover


def _count(name: str, args: list[Ty], n: int) -> None:
    if len(args) != n:
        raise ValueError(f"{name} takes {n} argument{'s' if n > 1 else ''}, not {len(args)}")


def bits_of(t: Ty) -> int:
    from .sttypes import BITS, INTS
    assert isinstance(t, Elem)
    return BITS[t.name] if t.name in BITS else INTS[t.name][0]


def unsigned(t: Ty) -> bool:
    from .sttypes import INTS
    return is_bits(t) or (isinstance(t, Elem) and t.name in INTS and not INTS[t.name][1])


__all__ = ["FORMALS", "LREAL", "VARIADIC", "conversion", "is_function", "type_call"]
