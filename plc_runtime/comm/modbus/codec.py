"""IEC values <-> Modbus registers, for every IEC type, in either word order.

A register is 16 bits, sent high byte first (Modbus fixes that). Values wider than one
register take consecutive registers; ``word_order`` says which comes first:

* ``"big"`` (the default): the most significant word first, as OpenPLC maps %MD and as a
  Siemens S7 stores a DINT/REAL; a REAL 1.0 (0x3F800000) is ``[0x3F80, 0x0000]``.
* ``"little"``: the least significant word first ("word swap"); 1.0 is ``[0x0000, 0x3F80]``.
  An LREAL's four words are fully reversed.

Register counts: INT/UINT/WORD 1; DINT/UDINT/DWORD/REAL/TIME 2; LREAL 4. TIME is a signed
32-bit count of milliseconds. BOOL lives in coils and discrete inputs, not in registers.

Pure: no I/O. The array functions are what the server uses (one call per dtype group per
scan); the scalar ones are their one-value form.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ...image.iectypes import IecType

__all__ = ["WORD_ORDERS", "decode", "decode_array", "encode", "encode_array", "register_count"]

WORD_ORDERS = ("big", "little")


def register_count(typ: IecType) -> int:
    """Registers one value of ``typ`` takes (BOOL: 1 coil or discrete input)."""
    return typ.info.registers


def _check(typ: IecType, word_order: str) -> None:
    if typ is IecType.BOOL:
        raise TypeError("a BOOL is a coil or discrete input, not a register value")
    if word_order not in WORD_ORDERS:
        raise ValueError(f"word_order must be 'big' or 'little', not {word_order!r}")


def encode_array(typ: IecType, values: np.ndarray, word_order: str = "big") -> np.ndarray:
    """Registers of many values of one type: an ``(n, registers)`` uint16 array.

    ``values`` may have any numeric dtype; it is converted to the type's storage dtype first
    (the caller passes stored values, so this never wraps or rounds).
    """
    _check(typ, word_order)
    n_regs = typ.info.registers
    be = np.ascontiguousarray(values, dtype=typ.info.dtype.newbyteorder(">"))
    regs = be.view(">u2").reshape(-1, n_regs)
    if word_order == "little" and n_regs > 1:
        regs = regs[:, ::-1]
    return regs.astype(np.uint16)


def decode_array(typ: IecType, registers: np.ndarray, word_order: str = "big") -> np.ndarray:
    """Values of an ``(n, registers)`` array of 16-bit registers, as the type's storage dtype."""
    _check(typ, word_order)
    n_regs = typ.info.registers
    regs = np.asarray(registers, dtype=np.uint16).reshape(-1, n_regs)
    if word_order == "little" and n_regs > 1:
        regs = regs[:, ::-1]
    be = np.ascontiguousarray(regs, dtype=">u2")
    return be.view(typ.info.dtype.newbyteorder(">")).reshape(-1).astype(typ.info.dtype)


def encode(typ: IecType, value: int | float, word_order: str = "big") -> list[int]:
    """The registers of one value. The value must fit the type (ints are not wrapped)."""
    _check(typ, word_order)
    if typ.is_integer:
        info = typ.info
        if isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{typ} takes an integer, not {value!r}")
        if not info.lo <= value <= info.hi:
            raise ValueError(f"{value} does not fit in a {typ}")
    row = encode_array(typ, np.array([value]), word_order)[0]
    return [int(r) for r in row]


def decode(typ: IecType, registers: Sequence[int], word_order: str = "big") -> int | float:
    """The Python value (int, or float for REAL/LREAL) of one value's registers."""
    _check(typ, word_order)
    if len(registers) != typ.info.registers:
        raise ValueError(f"a {typ} takes {typ.info.registers} register(s), not {len(registers)}")
    if any(not 0 <= r <= 0xFFFF for r in registers):
        raise ValueError(f"registers are 16-bit values 0..65535, not {list(registers)}")
    value = decode_array(typ, np.array(registers, dtype=np.uint16), word_order)[0]
    return float(value) if typ.is_float else int(value)
