"""The Modbus TCP server over loopback with the pymodbus client (and raw frames).

The engine runs on the virtual clock and the test steps it, so "applied at the next latch"
is checked exactly: a write is answered only after the scan that latches it
(``Served.latched`` checks that no answer comes before), and a read right after the answer
shows the value.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import struct
from collections.abc import AsyncIterator
from pathlib import Path

import numpy as np
import pytest
from modbus_support import (
    TYPES,
    Served,
    exception_of,
    load_project,
    raw_request,
    regs_of,
    served,
    types_yaml,
    until_queued,
    value_of,
)
from pymodbus.client import AsyncModbusTcpClient

from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.tags import Snapshot, WriteTicket
from plc_runtime.project.loader import load, with_overrides
from plc_runtime.scan.engine import ScanEngine

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(60)


@contextlib.asynccontextmanager
async def client_of(s: Served, **kw: object) -> AsyncIterator[AsyncModbusTcpClient]:
    c = AsyncModbusTcpClient("127.0.0.1", port=s.port, timeout=3, retries=0, **kw)
    assert await c.connect()
    try:
        yield c
    finally:
        c.close()


def user_values(s: Served) -> dict[str, bool | int | float]:
    snap = s.engine.snapshot()
    return {t.name: snap[t.name] for t in s.config.user_tags}


def stored(typ: str, v: float) -> float:
    return float(np.float32(v)) if typ == "REAL" else v


@pytest.mark.parametrize("order", ["big", "little"])
async def test_reads_every_type_from_input_registers(tmp_path: Path, order: str) -> None:
    async with served(load_project(types_yaml(word_order=order), tmp_path)) as s:
        for typ, _fmt, _h, _i, v in TYPES:
            s.engine.image.set(f"ro.{typ.lower()}", v)
        s.engine.image.set("ro.flag1", True)
        s.engine.image.set("ro.flag17", True)
        s.step()
        async with client_of(s) as c:
            rr = await c.read_input_registers(100, count=17, device_id=1)
            assert not rr.isError()
            for typ, fmt, _h, i_addr, v in TYPES:
                n = len(regs_of(fmt, v))
                got = rr.registers[i_addr - 100 : i_addr - 100 + n]
                assert got == regs_of(fmt, stored(typ, v), order), typ
                assert value_of(fmt, got, order) == stored(typ, v)
            bits = await c.read_discrete_inputs(0, count=2, device_id=1)
            assert bits.bits[:2] == [False, True]
            bits = await c.read_discrete_inputs(17, count=1, device_id=1)
            assert bits.bits[0] is True


@pytest.mark.parametrize("order", ["big", "little"])
async def test_writes_every_type_and_applies_at_the_next_latch(tmp_path: Path, order: str) -> None:
    async with served(load_project(types_yaml(word_order=order), tmp_path)) as s:
        s.step()
        async with client_of(s) as c:
            for typ, fmt, h_addr, _i, v in TYPES:
                name = f"rw.{typ.lower()}"
                regs = regs_of(fmt, v, order)
                if len(regs) == 1:
                    rr = await s.latched(c.write_register(h_addr, regs[0], device_id=1))  # FC6
                    assert not rr.isError() and rr.registers == regs  # the echo
                else:
                    rr = await s.latched(c.write_registers(h_addr, regs, device_id=1))  # FC16
                    assert not rr.isError(), typ
                # answered once the snapshot shows it: a read right after sees the value
                assert s.engine.snapshot()[name] == stored(typ, v), typ
                after = await c.read_holding_registers(h_addr, count=len(regs), device_id=1)
                assert value_of(fmt, after.registers, order) == stored(typ, v)
            rr = await s.latched(c.write_coil(1, True, device_id=1))  # FC5
            assert not rr.isError() and rr.bits[0] is True
            # FC15, one request
            rr = await s.latched(c.write_coils(0, [True, False, True], device_id=1))
            assert not rr.isError()
            snap = s.engine.snapshot()
            assert (snap["rw.flag0"], snap["rw.flag1"], snap["rw.flag2"]) == (True, False, True)
            rb = await c.read_coils(0, count=3, device_id=1)
            assert rb.bits[:3] == [True, False, True]


async def test_fc16_is_all_or_nothing(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.step()
        async with client_of(s) as c:
            # DINT, UDINT, DWORD fine; REAL 500 is outside its range [-100, 100]
            regs = regs_of("i", 5) + regs_of("I", 6) + regs_of("I", 7) + regs_of("f", 500.0)
            rr = await c.write_registers(3, regs, device_id=1)
            assert rr.isError() and rr.exception_code == 3
            s.step(2)
            snap = s.engine.snapshot()
            assert [snap[n] for n in ("rw.dint", "rw.udint", "rw.dword", "rw.real")] == [0] * 4
            regs[-2:] = regs_of("f", 50.0)
            rr = await s.latched(c.write_registers(3, regs, device_id=1))
            assert not rr.isError()
            snap = s.engine.snapshot()
            assert [snap[n] for n in ("rw.dint", "rw.udint", "rw.dword", "rw.real")] == [
                5,
                6,
                7,
                50.0,
            ]


async def test_every_exception_case_changes_nothing(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.step()
        before = user_values(s)
        nan = regs_of("f", math.nan)
        async with client_of(s) as c:
            cases = [
                # 02 ILLEGAL DATA ADDRESS
                ("read past the map", c.read_holding_registers(0, count=18, device_id=1), 2),
                ("read a gap", c.read_holding_registers(17, count=1, device_id=1), 2),
                ("read unmapped input", c.read_input_registers(0, count=1, device_id=1), 2),
                ("read unmapped coil", c.read_coils(3, count=1, device_id=1), 2),
                ("coils into unmapped", c.read_coils(0, count=4, device_id=1), 2),
                ("unmapped discrete", c.read_discrete_inputs(2, count=1, device_id=1), 2),
                ("FC6 to half a DINT", c.write_register(3, 1, device_id=1), 2),
                ("FC6 to half a REAL", c.write_register(10, 1, device_id=1), 2),
                ("FC16 to half a LREAL", c.write_registers(11, [0, 0], device_id=1), 2),
                ("FC16 straddling", c.write_registers(4, [0, 0], device_id=1), 2),
                ("write outside", c.write_registers(30, [1], device_id=1), 2),
                ("write gap", c.write_register(18, 1, device_id=1), 2),
                ("write unmapped coil", c.write_coil(5, True, device_id=1), 2),
                ("FC15 into unmapped", c.write_coils(1, [True, True, True], device_id=1), 2),
                # 03 ILLEGAL DATA VALUE
                ("REAL out of range", c.write_registers(9, regs_of("f", 101.0), device_id=1), 3),
                ("REAL NaN", c.write_registers(9, nan, device_id=1), 3),
                ("REAL inf", c.write_registers(9, regs_of("f", math.inf), device_id=1), 3),
                ("LREAL NaN", c.write_registers(11, regs_of("d", math.nan), device_id=1), 3),
                ("INT out of range", c.write_register(20, 11, device_id=1), 3),
                ("INT below range", c.write_register(20, 0xFFFF, device_id=1), 3),  # -1
                # 0B: another unit id
                ("other unit", c.read_holding_registers(0, count=1, device_id=2), 0x0B),
            ]
            for what, call, code in cases:
                rr = await call
                assert rr.isError(), what
                assert rr.exception_code == code, what
        s.step(2)
        assert user_values(s) == before
        assert s.server.stats["writes"] == 0


@pytest.mark.parametrize(
    ("what", "pdu", "code"),
    [
        ("FC3 quantity 126", struct.pack(">BHH", 3, 0, 126), 3),
        ("FC3 quantity 0", struct.pack(">BHH", 3, 0, 0), 3),
        ("FC4 quantity 126", struct.pack(">BHH", 4, 100, 126), 3),
        ("FC1 quantity 2001", struct.pack(">BHH", 1, 0, 2001), 3),
        ("FC5 value 0x1234", struct.pack(">BHH", 5, 0, 0x1234), 3),
        ("FC16 quantity 124", struct.pack(">BHHB", 16, 0, 124, 248) + bytes(248), 3),
        ("FC16 byte count wrong", struct.pack(">BHHB", 16, 0, 1, 4) + bytes(4), 3),
        ("FC22 mask write", struct.pack(">BHHH", 22, 0, 0xFFFF, 0), 1),
        ("FC23 read/write", struct.pack(">BHHHHB", 23, 0, 1, 0, 1, 2) + bytes(2), 1),
        ("FC8 diagnostics", struct.pack(">BHH", 8, 0, 0x1234), 1),
        ("FC43 device id", struct.pack(">BBBB", 43, 14, 1, 0), 1),
        ("FC65 unknown to pymodbus", struct.pack(">BHH", 65, 0, 0), 1),
    ],
)
async def test_exceptions_for_frames_a_client_library_will_not_send(
    tmp_path: Path, what: str, pdu: bytes, code: int
) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.step()
        before = user_values(s)
        resp = await raw_request(s.port, pdu)
        assert exception_of(resp, pdu[0]) == code, what
        s.step()
        assert user_values(s) == before


async def test_a_full_write_queue_answers_busy(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.engine.writes.maxlen = 1
        async with client_of(s) as c, client_of(s) as c2:
            first = asyncio.ensure_future(c.write_register(0, 1, device_id=1))
            await until_queued(s.engine, first)
            rr = await c2.write_register(1, 2, device_id=1)  # the queue holds one request
            assert rr.isError() and rr.exception_code == 6
            s.step()
            assert not (await first).isError()
            snap = s.engine.snapshot()
            assert (snap["rw.int"], snap["rw.uint"]) == (1, 0)
            assert not (await s.latched(c2.write_register(1, 2, device_id=1))).isError()
            assert s.engine.snapshot()["rw.uint"] == 2


class BrokenSubmit:
    """A gateway whose write door fails unexpectedly (reads still work)."""

    def __init__(self, engine: ScanEngine) -> None:
        self.engine = engine
        self.layout = engine.layout

    def snapshot(self) -> Snapshot:
        return self.engine.snapshot()

    def submit(self, writes: object, **kw: object) -> WriteTicket:
        raise RuntimeError("the write door is broken")

    def command(self, what: str, task: str | None = None) -> WriteTicket:
        raise RuntimeError("the write door is broken")


async def test_an_internal_failure_answers_04_and_the_server_keeps_serving(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = load_project(types_yaml(), tmp_path)
    engine = ScanEngine(cfg, retain=False)
    engine.image.set("ro.int", 5)
    engine.step()
    server = ModbusServer(cfg, BrokenSubmit(engine))
    await server.start()
    try:
        s = Served(cfg, engine, server)
        async with client_of(s) as c:
            rr = await c.write_register(0, 1, device_id=1)
            assert rr.isError() and rr.exception_code == 4
            rr = await c.read_input_registers(100, count=1, device_id=1)
            assert not rr.isError() and rr.registers == [5]
    finally:
        await server.stop()
    assert "the write door is broken" in caplog.text


async def test_register_responses_on_the_wire(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.engine.image.set("ro.int", -2)
        s.engine.image.set("ro.uint", 513)
        s.engine.image.set("ro.word", 0xABCD)
        s.engine.image.set("ro.dint", 0x01020304)
        s.step()
        resp = await raw_request(s.port, struct.pack(">BHH", 4, 100, 5))
        assert resp == struct.pack(">BBhHHi", 4, 10, -2, 513, 0xABCD, 0x01020304)
        resp = await raw_request(s.port, struct.pack(">BHH", 3, 0, 1))
        assert resp == bytes([3, 2, 0, 0])


async def test_fc5_accepts_exactly_ff00_and_0000(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        on = struct.pack(">BHH", 5, 2, 0xFF00)
        assert await s.latched(raw_request(s.port, on)) == on  # the request echoed
        assert s.engine.snapshot()["rw.flag2"] is True
        off = struct.pack(">BHH", 5, 2, 0x0000)
        assert await s.latched(raw_request(s.port, off)) == off
        assert s.engine.snapshot()["rw.flag2"] is False


async def test_read_only_server_refuses_every_write(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(read_only=True), tmp_path)) as s:
        s.step()
        before = user_values(s)
        async with client_of(s) as c:
            for call in (
                c.write_register(0, 1, device_id=1),
                c.write_registers(3, [0, 1], device_id=1),
                c.write_coil(0, True, device_id=1),
                c.write_coils(0, [True], device_id=1),
            ):
                rr = await call
                assert rr.isError() and rr.exception_code == 1
            rr = await c.read_holding_registers(0, count=17, device_id=1)
            assert not rr.isError()  # reads still work
        s.step()
        assert user_values(s) == before


async def test_holding_mirror_serves_inputs_to_fc3_read_only(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(holding_mirror=True), tmp_path)) as s:
        s.engine.image.set("ro.real", 12.5)
        s.engine.image.set("ro.dint", -77)
        s.step()
        async with client_of(s) as c:
            fc3 = await c.read_holding_registers(100, count=17, device_id=1)
            fc4 = await c.read_input_registers(100, count=17, device_id=1)
            assert not fc3.isError() and fc3.registers == fc4.registers
            assert value_of("f", fc3.registers[9:11]) == 12.5
            assert value_of("i", fc3.registers[3:5]) == -77
            rr = await c.write_registers(109, regs_of("f", 1.0), device_id=1)
            assert rr.isError() and rr.exception_code == 2
            rr = await s.latched(c.write_registers(9, regs_of("f", 1.0), device_id=1))
            assert not rr.isError()  # a real holding register
        assert s.engine.snapshot()["ro.real"] == 12.5


async def test_unit_id_is_configurable(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(unit_id=17), tmp_path)) as s:
        s.engine.image.set("ro.int", 42)
        s.step()
        async with client_of(s) as c:
            rr = await c.read_input_registers(100, count=1, device_id=17)
            assert not rr.isError() and rr.registers == [42]
            rr = await c.read_input_registers(100, count=1, device_id=1)
            assert rr.isError() and rr.exception_code == 0x0B


async def test_system_tags_are_served(tmp_path: Path) -> None:
    cfg = with_overrides(load(PROJECT_FILE), data_dir=tmp_path, modbus_port=0)
    async with served(cfg) as s:
        s.step(5)
        async with client_of(s) as c:
            rr = await c.read_input_registers(9000, count=3, device_id=1)
            assert rr.registers[0] == 1  # plc.state RUN
            assert value_of("I", rr.registers[1:3]) == s.engine.snapshot().cycle == 5
            rr = await c.read_discrete_inputs(9000, count=2, device_id=1)
            assert rr.bits[:2] == [False, False]  # plc.fault, plc.retain_error
            rr = await s.latched(c.write_coil(9001, True, device_id=1))  # plc.cmd_stop
            assert not rr.isError()
            rr = await c.read_input_registers(9000, count=1, device_id=1)
            assert rr.registers == [0]  # STOP
            rr = await c.read_coils(9001, count=1, device_id=1)
            assert rr.bits[0] is False  # command bits reset themselves
            # the default project's own process values
            rr = await c.read_holding_registers(0, count=4, device_id=1)
            assert value_of("f", rr.registers[0:2]) == 4.0  # spray.flow_sp initial
            assert value_of("f", rr.registers[2:4]) == 200.0  # spray.rate_sp initial


async def test_connection_limit(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(max_connections=2), tmp_path)) as s:
        s.step()
        async with client_of(s) as a, client_of(s) as b:
            reader, writer = await asyncio.open_connection("127.0.0.1", s.port)
            try:
                # the third connection is accepted by the OS and closed by the server
                assert await asyncio.wait_for(reader.read(1), 5.0) == b""
            finally:
                writer.close()
            for c in (a, b):
                rr = await c.read_holding_registers(0, count=1, device_id=1)
                assert not rr.isError()
            assert s.server.tcp is not None and s.server.tcp.refused_connections == 1
        # once one leaves, a new one is served
        for _ in range(100):
            if s.server.connections == 0:
                break
            await asyncio.sleep(0.01)
        async with client_of(s) as c:
            assert not (await c.read_holding_registers(0, count=1, device_id=1)).isError()


async def test_idle_connections_are_closed(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(idle_timeout_s=0.3), tmp_path)) as s:
        s.step()
        idle_r, idle_w = await asyncio.open_connection("127.0.0.1", s.port)
        busy_r, busy_w = await asyncio.open_connection("127.0.0.1", s.port)
        frame = struct.pack(">HHHBBHH", 1, 0, 6, 1, 3, 0, 1)
        try:
            for _ in range(8):  # 0.8 s of polling every 0.1 s keeps one connection open
                busy_w.write(frame)
                await busy_w.drain()
                assert len(await asyncio.wait_for(busy_r.readexactly(11), 2.0)) == 11
                await asyncio.sleep(0.1)
            assert await asyncio.wait_for(idle_r.read(1), 2.0) == b""
            assert s.server.tcp is not None and s.server.tcp.idle_closed == 1
        finally:
            for w in (idle_w, busy_w):
                w.close()


async def test_port_zero_start_stop_and_a_busy_port(tmp_path: Path) -> None:
    cfg = load_project(types_yaml(), tmp_path)
    engine = ScanEngine(cfg, retain=False)
    server = ModbusServer(cfg, engine)
    assert server.port is None
    await server.start()
    port = server.port
    assert port is not None and port > 0
    other = ModbusServer(with_overrides(cfg, modbus_port=port), engine)
    with pytest.raises(OSError, match="cannot listen"):
        await other.start()
    await server.stop()
    assert server.port is None
    with pytest.raises(OSError):
        await asyncio.open_connection("127.0.0.1", port)
