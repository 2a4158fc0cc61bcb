"""Property: every IEC type round-trips through the server's register path, both word orders.

``tests/comm/test_modbus_codec.py`` already round-trips each type's *scalar* codec
(``encode``/``decode``) with hypothesis against ``struct``. This file covers what the server
actually does with a whole table: a snapshot holding random values of every type is encoded
by ``TableImage`` (what FC1-FC4 answer), the words must equal ``struct``'s packing of each
value in the configured word order, and the same words carried by a write request
(``RegisterMap.decode_write``, what FC15/FC16 carry) must give back exactly the values,
including -0.0, subnormals and the extremes of every type, and BOOL through the packed bit
words of coils.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from plc_runtime.comm.modbus.image import TableImage
from plc_runtime.comm.modbus.regmap import RegisterMap
from plc_runtime.image.tags import Layout, ProcessImage
from plc_runtime.project.loader import PlcConfig
from tests.comm.modbus_support import TYPES, load_project, regs_of, types_yaml

FLAGS = ("rw.flag0", "rw.flag1", "rw.flag2")  # coils 0, 1, 2


def _value(typ: str) -> st.SearchStrategy[float]:
    if typ == "REAL":  # rw.real has range [-100, 100]; ro.real is unbounded
        return st.floats(width=32, allow_nan=False, allow_infinity=False)
    if typ == "LREAL":
        return st.floats(allow_nan=False, allow_infinity=False)
    fmt = dict((t, f) for t, f, *_ in TYPES)[typ]
    bits = 8 * struct.calcsize(fmt)
    if fmt.islower():
        return st.integers(-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
    return st.integers(0, 2**bits - 1)


VALUES = st.fixed_dictionaries({typ: _value(typ) for typ, *_ in TYPES})


def _project(order: str) -> tuple[PlcConfig, RegisterMap, Layout]:
    cfg = load_project(types_yaml(word_order=order), Path("/nonexistent-data-dir"))
    return cfg, RegisterMap(cfg.tags), Layout(cfg.tags)


PROJECTS = {order: _project(order) for order in ("big", "little")}


def _same(a: float, b: float) -> bool:
    """Equal, and -0.0 is not 0.0 (the sign bit is part of the value on the wire)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@pytest.mark.parametrize("order", ["big", "little"])
@given(values=VALUES, flags=st.tuples(st.booleans(), st.booleans(), st.booleans()))
def test_a_table_round_trips_through_image_and_write_decoding(
    order: str, values: dict[str, float], flags: tuple[bool, bool, bool]
) -> None:
    _cfg, regmap, layout = PROJECTS[order]
    img = ProcessImage(layout)
    for typ, *_ in TYPES:
        # the holding tags are written through the same path; rw.real's range is the
        # engine's business, not the encoding's, so it gets a value inside it
        rw = values[typ] if typ != "REAL" else max(-100.0, min(100.0, values[typ]))
        img.set(f"rw.{typ.lower()}", rw)
        img.set(f"ro.{typ.lower()}", values[typ])
    for name, bit in zip(FLAGS, flags, strict=True):
        img.set(name, bit)
    snap = img.freeze(cycle=1)

    holding = TableImage(regmap.table("holding_register"), layout, order)
    inputs = TableImage(regmap.table("input_register"), layout, order)
    expect_holding: list[int] = []
    for typ, fmt, h_addr, i_addr, _v in TYPES:
        n = struct.calcsize(fmt) // 2
        stored = snap[f"ro.{typ.lower()}"]
        assert inputs.words(snap, i_addr, n) == regs_of(fmt, stored, order), typ
        expect_holding += regs_of(fmt, snap[f"rw.{typ.lower()}"], order)
        assert h_addr + n == len(expect_holding)
    words = holding.words(snap, 0, len(expect_holding))
    assert words == expect_holding

    # the same words in an FC16 give back every value exactly, with its Python type
    back = regmap.decode_write(16, 0, words, order)
    assert set(back) == {f"rw.{typ.lower()}" for typ, *_ in TYPES}
    for typ, *_ in TYPES:
        got, want = back[f"rw.{typ.lower()}"], snap[f"rw.{typ.lower()}"]
        assert _same(got, want), (typ, got, want)
        assert type(got) is (float if typ in ("REAL", "LREAL") else int), typ
    # a REAL read back is the float32 nearest the value set, nothing else
    assert _same(snap["ro.real"], float(np.float32(values["REAL"])))

    # BOOL: the coils' packed word (bit i = coil i) and an FC15 of those bits
    coils = TableImage(regmap.table("coil"), layout, order)
    assert coils.words(snap, 0, 1) == [sum(1 << i for i, b in enumerate(flags) if b)]
    assert regmap.decode_write(15, 0, list(flags), order) == dict(zip(FLAGS, flags, strict=True))


@given(values=VALUES)
def test_word_order_only_reverses_the_words(values: dict[str, float]) -> None:
    """Of one value, the little-endian words are the big-endian words reversed."""
    _cfg, regmap, layout = PROJECTS["big"]
    img = ProcessImage(layout)
    for typ, *_ in TYPES:
        img.set(f"ro.{typ.lower()}", values[typ])
    snap = img.freeze(cycle=1)
    big = TableImage(regmap.table("input_register"), layout, "big")
    little = TableImage(regmap.table("input_register"), layout, "little")
    for _typ, fmt, _h, i_addr, _v in TYPES:
        n = struct.calcsize(fmt) // 2
        assert little.words(snap, i_addr, n) == big.words(snap, i_addr, n)[::-1]
