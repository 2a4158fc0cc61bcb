"""The address map, the request checks and the per-snapshot register image (no network)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from modbus_support import TYPES, load_project, regs_of, types_yaml

from plc_runtime.comm.modbus.image import TableImage
from plc_runtime.comm.modbus.regmap import ExceptionCode, Refused, RegisterMap
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.tags import ProcessImage
from plc_runtime.project.loader import PlcConfig, load

ROOT = Path(__file__).resolve().parents[2]
A, V, E = (
    ExceptionCode.ILLEGAL_DATA_ADDRESS,
    ExceptionCode.ILLEGAL_DATA_VALUE,
    ExceptionCode.ILLEGAL_FUNCTION,
)


@pytest.fixture
def cfg(tmp_path: Path) -> PlcConfig:
    return load_project(types_yaml(), tmp_path)


def code_of(m: RegisterMap, fc: int, address: int, count: int, **kw: bool) -> int | None:
    try:
        m.check_request(fc, address, count, **kw)
    except Refused as exc:
        return exc.code
    return None


def test_tables_hold_each_type_at_its_declared_place(cfg: PlcConfig) -> None:
    m = RegisterMap(cfg.tags)
    counts = {"INT": 1, "UINT": 1, "WORD": 1, "DINT": 2, "UDINT": 2, "DWORD": 2}
    counts |= {"REAL": 2, "TIME": 2, "LREAL": 4}
    for typ, _fmt, h_addr, i_addr, _v in TYPES:
        for table, addr, name in (
            ("holding_register", h_addr, f"rw.{typ.lower()}"),
            ("input_register", i_addr, f"ro.{typ.lower()}"),
        ):
            t = m.table(table)
            for a in range(addr, addr + counts[typ]):
                e = t.entry_at(a)
                assert e is not None and e.tag.name == name and e.count == counts[typ]
    assert m.table("holding_register").entry_at(17) is None  # the gap before rw.limited
    assert m.table("coil").entry_at(2).tag.name == "rw.flag2"
    assert m.table("discrete_input").entry_at(17).tag.name == "ro.flag17"


def test_system_tags_of_the_default_project_are_mapped() -> None:
    cfg = load(PROJECT_FILE)
    m = RegisterMap(cfg.tags)
    ir, di, co = m.table("input_register"), m.table("discrete_input"), m.table("coil")
    assert ir.entry_at(9000).tag.name == "plc.state"
    assert ir.entry_at(9001).tag.name == "plc.cycle_count"
    assert di.entry_at(9000).tag.name == "plc.fault"
    assert co.entry_at(9000).tag.name == "plc.cmd_run"
    assert co.entry_at(9000).writable
    assert ir.entry_at(0).tag.name == "spray.flow_pv"
    assert m.table("holding_register").entry_at(0).tag.name == "spray.flow_sp"
    every = {t.name for t in cfg.tags if t.modbus}
    mapped = {e.tag.name for t in m.tables.values() for e in t.entries}
    assert mapped == every


@pytest.mark.parametrize(
    ("fc", "address", "count", "kw", "code"),
    [
        (3, 0, 17, {}, None),  # every holding register from INT to TIME
        (4, 100, 17, {}, None),
        (1, 0, 3, {}, None),
        (2, 0, 2, {}, None),
        (16, 3, 6, {}, None),  # DINT + UDINT + DWORD, whole
        (6, 0, 1, {}, None),
        (5, 2, 1, {}, None),
        (15, 0, 3, {}, None),
        (3, 0, 18, {}, A),  # runs into the gap at 17
        (3, 17, 1, {}, A),
        (4, 0, 1, {}, A),  # input registers start at 100
        (3, 100, 1, {}, A),  # no mirror: holding has nothing at 100
        (1, 0, 4, {}, A),  # coil 3 is not mapped
        (2, 0, 3, {}, A),  # discrete input 2 is not mapped (17 is)
        (2, 17, 1, {}, None),
        (3, 65535, 1, {}, A),
        (6, 3, 1, {}, A),  # FC6 to the high word of a DINT
        (6, 4, 1, {}, A),  # ... and to its low word
        (16, 4, 2, {}, A),  # low word of the DINT + high word of the UDINT
        (16, 11, 3, {}, A),  # 3 of the 4 LREAL registers
        (3, 0, 0, {}, V),
        (3, 0, 126, {}, V),  # over the FC3 limit of 125
        (4, 100, 126, {}, V),
        (1, 0, 2001, {}, V),
        (16, 0, 124, {}, V),  # over the FC16 limit of 123
        (15, 0, 1969, {}, V),
        (22, 0, 1, {}, E),  # mask write: not served
        (23, 0, 1, {}, E),
        (8, 0, 1, {}, E),
        (16, 0, 1, {"read_only": True}, E),
        (5, 0, 1, {"read_only": True}, E),
        (3, 0, 1, {"read_only": True}, None),
    ],
)
def test_request_checks(
    cfg: PlcConfig, fc: int, address: int, count: int, kw: dict[str, bool], code: int | None
) -> None:
    assert code_of(RegisterMap(cfg.tags), fc, address, count, **kw) == code


def test_mirror_shows_input_registers_read_only(cfg: PlcConfig) -> None:
    m = RegisterMap(cfg.tags, holding_mirror=True)
    assert code_of(m, 3, 100, 17) is None
    e = m.table("holding_register").entry_at(109)
    assert e is not None and e.mirror and not e.writable and e.tag.name == "ro.real"
    assert code_of(m, 16, 109, 2) == A
    assert code_of(m, 6, 100, 1) == A
    with pytest.raises(Refused, match="mirror"):
        m.decode_write(16, 109, [0, 0])


@pytest.mark.parametrize("order", ["big", "little"])
def test_decode_write_gives_tag_values(cfg: PlcConfig, order: str) -> None:
    m = RegisterMap(cfg.tags)
    regs = (
        regs_of("i", -123456789, order)
        + regs_of("I", 3_000_000_123, order)
        + regs_of("I", 0xDEADBEEF, order)
        + regs_of("f", -3.25, order)
    )
    got = m.decode_write(16, 3, regs, order)
    assert got == {
        "rw.dint": -123456789,
        "rw.udint": 3_000_000_123,
        "rw.dword": 0xDEADBEEF,
        "rw.real": -3.25,
    }
    assert m.decode_write(6, 0, [0xFFFF]) == {"rw.int": -1}
    assert m.decode_write(15, 0, [True, False, True]) == {
        "rw.flag0": True,
        "rw.flag1": False,
        "rw.flag2": True,
    }


@pytest.mark.parametrize("order", ["big", "little"])
def test_image_encodes_a_snapshot(cfg: PlcConfig, order: str) -> None:
    m = RegisterMap(cfg.tags)
    from plc_runtime.image.tags import Layout

    layout = Layout(cfg.tags)
    img = ProcessImage(layout)
    for typ, _fmt, _h, _i, v in TYPES:
        img.set(f"ro.{typ.lower()}", v)
    img.set("ro.flag1", True)
    img.set("ro.flag17", True)
    snap = img.freeze(cycle=1)

    ir = TableImage(m.table("input_register"), layout, order)
    words = ir.current(snap)
    assert ir.current(snap) is words  # cached for the same snapshot
    for typ, fmt, _h, i_addr, v in TYPES:
        n = len(regs_of(fmt, v))
        expect = regs_of(fmt, float(np.float32(v)) if typ == "REAL" else v, order)
        assert ir.words(snap, i_addr, n) == expect, typ

    di = TableImage(m.table("discrete_input"), layout, order)
    # bits 0..31 in two words: bit 1 and bit 17 set (bit i of word w = address 16 w + i)
    assert di.words(snap, 0, 2) == [1 << 1, 1 << 1]

    img.set("ro.int", 7)
    snap2 = img.freeze(cycle=2)
    assert ir.words(snap2, 100, 1) == [7]  # a new snapshot is encoded again
    assert ir.words(snap, 100, 1) == regs_of("h", -12345)  # and an old one is still exact
    assert ir.encoded_snapshot is snap


def test_overlapping_entries_are_refused() -> None:
    from plc_runtime.comm.modbus.regmap import Entry, Table
    from plc_runtime.image.iectypes import IecType
    from plc_runtime.image.tagspec import TagSpec

    a = TagSpec("a", IecType.REAL)
    b = TagSpec("b", IecType.INT)
    with pytest.raises(ValueError, match="overlaps"):
        Table("holding_register", [Entry(a, 0, 2, True), Entry(b, 1, 1, True)])
