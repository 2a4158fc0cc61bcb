"""IEC 61131-3 elementary data types as the process image stores them.

Each type has a numpy dtype (its storage in the image), a Modbus register count, natural
limits, and a checker that turns an outside value into the stored Python value or says
exactly why it cannot. Pure: no I/O.

TIME is stored as a signed 32-bit count of milliseconds, as on an S7-1200 (T#-24d20h31m23s648ms
to T#24d20h31m23s647ms). In the project file it may be written as an integer (ms) or as an
IEC literal such as ``T#1m30s`` or ``T#250ms``.
"""

from __future__ import annotations

import enum
import math
import re
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TYPE_INFO",
    "IecType",
    "TypeInfo",
    "ValueError_",
    "check_value",
    "format_time",
    "parse_time_literal",
]


class IecType(enum.StrEnum):
    BOOL = "BOOL"
    INT = "INT"
    DINT = "DINT"
    UINT = "UINT"
    UDINT = "UDINT"
    WORD = "WORD"
    DWORD = "DWORD"
    REAL = "REAL"
    LREAL = "LREAL"
    TIME = "TIME"

    @property
    def info(self) -> TypeInfo:
        return TYPE_INFO[self]

    @property
    def is_float(self) -> bool:
        return self in (IecType.REAL, IecType.LREAL)

    @property
    def is_integer(self) -> bool:
        return self not in (IecType.BOOL, IecType.REAL, IecType.LREAL)


@dataclass(frozen=True, slots=True)
class TypeInfo:
    """Storage facts of one IEC type."""

    dtype: np.dtype
    registers: int  # Modbus 16-bit registers (BOOL: one coil / discrete input)
    lo: float  # natural lower limit
    hi: float  # natural upper limit


_F32_MAX = float(np.finfo(np.float32).max)
_F64_MAX = float(np.finfo(np.float64).max)

TYPE_INFO: dict[IecType, TypeInfo] = {
    IecType.BOOL: TypeInfo(np.dtype(np.uint8), 1, 0, 1),
    IecType.INT: TypeInfo(np.dtype(np.int16), 1, -(2**15), 2**15 - 1),
    IecType.DINT: TypeInfo(np.dtype(np.int32), 2, -(2**31), 2**31 - 1),
    IecType.UINT: TypeInfo(np.dtype(np.uint16), 1, 0, 2**16 - 1),
    IecType.UDINT: TypeInfo(np.dtype(np.uint32), 2, 0, 2**32 - 1),
    IecType.WORD: TypeInfo(np.dtype(np.uint16), 1, 0, 2**16 - 1),
    IecType.DWORD: TypeInfo(np.dtype(np.uint32), 2, 0, 2**32 - 1),
    IecType.REAL: TypeInfo(np.dtype(np.float32), 2, -_F32_MAX, _F32_MAX),
    IecType.LREAL: TypeInfo(np.dtype(np.float64), 4, -_F64_MAX, _F64_MAX),
    IecType.TIME: TypeInfo(np.dtype(np.int32), 2, -(2**31), 2**31 - 1),
}


class ValueError_(ValueError):
    """A value that a tag cannot take. ``reason`` is one of 'type', 'range', 'nan'."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


_TIME_RE = re.compile(
    r"^(?:T|TIME)#(-)?"
    r"(?:(\d+(?:\.\d+)?)d_?)?(?:(\d+(?:\.\d+)?)h_?)?(?:(\d+(?:\.\d+)?)m(?!s)_?)?"
    r"(?:(\d+(?:\.\d+)?)s_?)?(?:(\d+(?:\.\d+)?)ms)?$",
    re.IGNORECASE,
)
_TIME_FACTORS_MS = (86_400_000, 3_600_000, 60_000, 1000, 1)


def parse_time_literal(text: str) -> int:
    """Parse an IEC TIME literal (``T#1h2m3s4ms``) into integer milliseconds.

    Raises ValueError with a sentence naming the expected form.
    """
    m = _TIME_RE.match(text.strip())
    if m is None or not any(m.group(i) for i in range(2, 7)):
        raise ValueError(f"'{text}' is not an IEC TIME literal; write e.g. T#1m30s, T#250ms")
    total = 0.0
    for group, factor in zip(m.groups()[1:], _TIME_FACTORS_MS, strict=True):
        if group:
            total += float(group) * factor
    ms = round(total)
    return -ms if m.group(1) else ms


def format_time(ms: int) -> str:
    """Format milliseconds as an IEC TIME literal (``T#1m30s``)."""
    sign = "-" if ms < 0 else ""
    rest = abs(int(ms))
    parts = []
    for unit, factor in zip(("d", "h", "m", "s", "ms"), _TIME_FACTORS_MS, strict=True):
        q, rest = divmod(rest, factor)
        if q:
            parts.append(f"{q}{unit}")
    return f"T#{sign}{''.join(parts) or '0ms'}"


def check_value(
    typ: IecType, value: object, lo: float | None = None, hi: float | None = None
) -> bool | int | float:
    """Return ``value`` as the Python value a tag of ``typ`` stores, or raise ValueError_.

    BOOL takes bool (and the integers 0 and 1); integer types take int (or a float with no
    fraction part, or for TIME a literal string); REAL/LREAL take int or float, finite.
    ``lo``/``hi`` narrow the natural limits of the type (the tag's declared range).
    """
    info = TYPE_INFO[typ]
    if typ is IecType.BOOL:
        if isinstance(value, bool | np.bool_):
            return bool(value)
        if isinstance(value, int | np.integer) and int(value) in (0, 1):
            return bool(value)
        raise ValueError_(f"BOOL takes true/false, not {_show(value)}", "type")
    if typ.is_float:
        if isinstance(value, bool | np.bool_) or not isinstance(
            value, int | float | np.integer | np.floating
        ):
            raise ValueError_(f"{typ} takes a number, not {_show(value)}", "type")
        f = float(value)
        if not math.isfinite(f):
            raise ValueError_(f"{typ} takes a finite number, not {f}", "nan")
        if not info.lo <= f <= info.hi:
            raise ValueError_(f"{f} does not fit in a {typ}", "range")
        _check_range(f, lo, hi)
        return f
    # integer types
    if isinstance(value, str) and typ is IecType.TIME:
        try:
            iv = parse_time_literal(value)
        except ValueError as exc:
            raise ValueError_(str(exc), "type") from None
    elif isinstance(value, bool | np.bool_):
        raise ValueError_(f"{typ} takes an integer, not the boolean {value}", "type")
    elif isinstance(value, int | np.integer) or (
        isinstance(value, float | np.floating) and math.isfinite(value) and value == int(value)
    ):
        iv = int(value)
    else:
        raise ValueError_(f"{typ} takes an integer, not {_show(value)}", "type")
    if not info.lo <= iv <= info.hi:
        raise ValueError_(f"{iv} does not fit in a {typ} ({int(info.lo)}..{int(info.hi)})", "range")
    _check_range(iv, lo, hi)
    return iv


def _check_range(v: float, lo: float | None, hi: float | None) -> None:
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise ValueError_(f"{_num(v)} is outside the range [{_num(lo)}, {_num(hi)}]", "range")


def _num(v: float | None) -> str:
    if v is None:
        return "-inf"
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(float(v))


def _show(value: object) -> str:
    text = repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{type(value).__name__} {text}"
