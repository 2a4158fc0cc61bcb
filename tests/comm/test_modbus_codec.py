"""Register encoding of every IEC type, against hand-computed words and ``struct``."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from modbus_support import regs_of, value_of
from pymodbus.client import ModbusTcpClient

from plc_runtime.comm.modbus import codec
from plc_runtime.image.iectypes import IecType

FMT = {
    IecType.INT: "h",
    IecType.UINT: "H",
    IecType.WORD: "H",
    IecType.DINT: "i",
    IecType.UDINT: "I",
    IecType.DWORD: "I",
    IecType.TIME: "i",
    IecType.REAL: "f",
    IecType.LREAL: "d",
}


@pytest.mark.parametrize(
    ("typ", "value", "big"),
    [
        (IecType.INT, -1, [0xFFFF]),
        (IecType.INT, -32768, [0x8000]),
        (IecType.UINT, 65535, [0xFFFF]),
        (IecType.WORD, 0x1234, [0x1234]),
        (IecType.DINT, -2, [0xFFFF, 0xFFFE]),
        (IecType.DINT, 0x12345678, [0x1234, 0x5678]),
        (IecType.UDINT, 0xDEADBEEF, [0xDEAD, 0xBEEF]),
        (IecType.DWORD, 65536, [0x0001, 0x0000]),
        (IecType.TIME, 1000, [0x0000, 0x03E8]),  # T#1s
        (IecType.REAL, 1.0, [0x3F80, 0x0000]),  # IEEE 754: 0x3F800000
        (IecType.REAL, -2.5, [0xC020, 0x0000]),  # 0xC0200000
        (IecType.LREAL, 1.0, [0x3FF0, 0, 0, 0]),  # 0x3FF0000000000000
        (IecType.LREAL, -0.1, [0xBFB9, 0x9999, 0x9999, 0x999A]),  # 0xBFB999999999999A
    ],
)
def test_hand_computed_words(typ: IecType, value: float, big: list[int]) -> None:
    assert codec.encode(typ, value, "big") == big
    assert codec.encode(typ, value, "little") == big[::-1]
    assert codec.decode(typ, big, "big") == value
    assert codec.decode(typ, big[::-1], "little") == value
    assert codec.register_count(typ) == len(big)


def _values(typ: IecType) -> st.SearchStrategy[float]:
    info = typ.info
    if typ is IecType.REAL:
        return st.floats(width=32, allow_nan=False, allow_infinity=False)
    if typ is IecType.LREAL:
        return st.floats(allow_nan=False, allow_infinity=False)
    return st.integers(int(info.lo), int(info.hi))


@pytest.mark.parametrize("typ", list(FMT))
@pytest.mark.parametrize("order", ["big", "little"])
@given(data=st.data())
def test_matches_struct_and_round_trips(typ: IecType, order: str, data: st.DataObject) -> None:
    value = data.draw(_values(typ))
    regs = codec.encode(typ, value, order)
    assert regs == regs_of(FMT[typ], value, order)
    back = codec.decode(typ, regs, order)
    assert back == value and type(back) is (float if typ.is_float else int)


@pytest.mark.parametrize("typ", [IecType.DINT, IecType.REAL, IecType.LREAL])
@pytest.mark.parametrize("order", ["big", "little"])
def test_agrees_with_pymodbus_convert(typ: IecType, order: str) -> None:
    dt = {
        IecType.DINT: ModbusTcpClient.DATATYPE.INT32,
        IecType.REAL: ModbusTcpClient.DATATYPE.FLOAT32,
        IecType.LREAL: ModbusTcpClient.DATATYPE.FLOAT64,
    }[typ]
    for value in (-7, 0, 123456, -0.5 if typ.is_float else -1):
        regs = ModbusTcpClient.convert_to_registers(value, dt, word_order=order)
        assert codec.encode(typ, value, order) == regs
        assert codec.decode(typ, regs, order) == value


@pytest.mark.parametrize("order", ["big", "little"])
def test_array_form_equals_scalar_form(order: str) -> None:
    rng = np.random.default_rng(5)
    for typ in FMT:
        info = typ.info
        if typ.is_float:
            vals = rng.normal(0, 1e3, 50).astype(info.dtype)
        else:
            vals = rng.integers(int(info.lo), int(info.hi), 50, endpoint=True).astype(info.dtype)
        arr = codec.encode_array(typ, vals, order)
        assert arr.shape == (50, info.registers) and arr.dtype == np.uint16
        for v, row in zip(vals.tolist(), arr.tolist(), strict=True):
            assert row == regs_of(FMT[typ], v, order)
        back = codec.decode_array(typ, arr, order)
        assert back.dtype == info.dtype and (back == vals).all()


def test_nan_and_inf_decode_as_such() -> None:
    assert math.isnan(codec.decode(IecType.REAL, [0x7FC0, 0x0000]))
    assert codec.decode(IecType.REAL, [0x7F80, 0x0000]) == math.inf
    assert codec.decode(IecType.LREAL, [0xFFF0, 0, 0, 0]) == -math.inf


def test_refuses_what_is_not_a_register_value() -> None:
    with pytest.raises(TypeError, match="coil"):
        codec.encode(IecType.BOOL, 1)
    with pytest.raises(ValueError, match="word_order"):
        codec.encode(IecType.INT, 1, "middle")
    with pytest.raises(ValueError, match="2 register"):
        codec.decode(IecType.REAL, [1])
    with pytest.raises(ValueError, match=r"0\.\.65535"):
        codec.decode(IecType.INT, [70000])
    with pytest.raises(ValueError, match="does not fit"):
        codec.encode(IecType.INT, 40000)
    with pytest.raises(ValueError, match="integer"):
        codec.encode(IecType.DINT, 1.5)


def test_value_of_helper_is_the_inverse_of_regs_of() -> None:
    # the test helpers themselves, against struct directly
    assert regs_of("f", 1.0) == [0x3F80, 0]
    assert value_of("f", [0, 0x3F80], "little") == 1.0
    assert value_of("i", regs_of("i", -5, "little"), "little") == -5
    assert struct.pack(">d", value_of("d", regs_of("d", 2.5))) == struct.pack(">d", 2.5)
