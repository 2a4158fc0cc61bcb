"""What the generated Python of an ST program calls at run time: single-precision
rounding, integer division and MOD as IEC defines them, array bounds checks, conversions
with IEC rounding, shifts and rotates. Pure functions, no I/O.
"""

from __future__ import annotations

import copy
import math
import struct
from collections.abc import Sequence
from typing import Any

__all__ = [
    "copy_value", "expt", "f32", "idiv", "imod", "ix", "mux", "r2i", "rnd", "rol", "ror",
    "st_range",
]

_F32 = struct.Struct("<f")
_pack, _unpack = _F32.pack, _F32.unpack


def f32(x: float) -> float:
    """``x`` rounded to the nearest single-precision value (what a REAL holds). A value
    beyond the REAL range raises OverflowError, which faults the task."""
    try:
        v: float = _unpack(_pack(x))[0]
        return v
    except OverflowError:
        raise OverflowError(f"{x!r} does not fit in a REAL (at most 3.4028235e38)") from None


def idiv(a: int, b: int) -> int:
    """Integer division, truncated toward zero (IEC, C), not floored as Python's //."""
    if b == 0:
        raise ZeroDivisionError("integer division by zero")
    q = abs(a) // abs(b)
    return q if (a >= 0) == (b > 0) else -q


def imod(a: int, b: int) -> int:
    """IEC MOD: ``a - (a / b) * b`` with truncating division, so the sign is a's;
    ``a MOD 0`` is 0, as the standard defines it."""
    if b == 0:
        return 0
    return a - idiv(a, b) * b


def ix(i: int, lo: int, hi: int) -> int:
    """An array index checked against its bounds, as an offset from the lower bound."""
    if lo <= i <= hi:
        return i - lo
    raise IndexError(f"array index {i} is outside the bounds {lo}..{hi}")


def st_range(start: int, stop: int, step: int) -> range:
    """The values of ``FOR i := start TO stop BY step`` (stop included)."""
    if step == 0:
        raise ValueError("FOR ... BY 0 never ends")
    return range(start, stop + 1 if step > 0 else stop - 1, step)


def r2i(x: float, lo: int, hi: int, to: str) -> int:
    """REAL -> integer with IEC rounding: to the nearest integer, halves away from zero
    (REAL_TO_INT(2.5) = 3, REAL_TO_INT(-2.5) = -3). A value that does not fit raises."""
    if not math.isfinite(x):
        raise OverflowError(f"{x!r} cannot be converted to {to}")
    r = math.floor(abs(x) + 0.5)
    v = r if x >= 0 else -r
    if not lo <= v <= hi:
        raise OverflowError(f"{x!r} does not fit in {to} ({lo}..{hi})")
    return v


def rnd(x: float) -> int:
    """Round half away from zero (TIME * REAL, REAL_TO_TIME)."""
    if not math.isfinite(x):
        raise OverflowError(f"{x!r} is not a finite TIME")
    r = math.floor(abs(x) + 0.5)
    return r if x >= 0 else -r


def expt(a: float, b: float) -> float:
    """``a ** b`` as EXPT: a real result; a negative base with a fractional exponent
    raises ValueError (math domain error)."""
    return math.pow(a, b)


def mux(k: int, values: Sequence[Any]) -> Any:
    if 0 <= k < len(values):
        return values[k]
    raise IndexError(f"MUX: K = {k} selects no input (0..{len(values) - 1})")


def rol(x: int, n: int, bits: int) -> int:
    mask = (1 << bits) - 1
    x &= mask
    n %= bits
    return ((x << n) | (x >> (bits - n))) & mask


def ror(x: int, n: int, bits: int) -> int:
    return rol(x, bits - n % bits, bits)


def copy_value(v: Any) -> Any:
    """ARRAY and STRUCT assignment copies the value (IEC value semantics)."""
    return copy.deepcopy(v)


def init(obj: Any, **values: Any) -> Any:
    """Set the initial values of a STRUCT or a user FB instance; returns it."""
    for k, v in values.items():
        setattr(obj, k, v)
    return obj
