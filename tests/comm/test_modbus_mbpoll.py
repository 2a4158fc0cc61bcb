"""The server against an independent client: Debian's ``mbpoll`` (libmodbus).

Without mbpoll these tests skip, unless ``PLC_REQUIRE_MBPOLL`` is set (CI sets it), in
which case they fail. ``-0`` makes mbpoll use 0-based (PDU) addresses like the tag table;
``-B`` asks for big-endian word order (high word first), mbpoll's default being low word
first.
"""

from __future__ import annotations

import asyncio
import threading
import time
from pathlib import Path

import pytest
from modbus_support import (
    TYPES,
    load_project,
    mbpoll,
    mbpoll_path,
    mbpoll_values,
    regs_of,
    served,
    types_yaml,
    value_of,
)

from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load, with_overrides
from plc_runtime.runner.runtime import Runtime, ScaledClock

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.timeout(90)


def test_missing_mbpoll_skips_or_fails_as_ci_asks(monkeypatch: pytest.MonkeyPatch) -> None:
    import modbus_support

    monkeypatch.setattr(modbus_support.shutil, "which", lambda _name: None)
    monkeypatch.delenv("PLC_REQUIRE_MBPOLL", raising=False)
    with pytest.raises(pytest.skip.Exception):
        mbpoll_path()
    monkeypatch.setenv("PLC_REQUIRE_MBPOLL", "1")
    with pytest.raises(pytest.fail.Exception, match="PLC_REQUIRE_MBPOLL"):
        mbpoll_path()


def signed32(v: int) -> int:
    return v - (1 << 32) if v >= 1 << 31 else v


def as_u16(v: int) -> int:
    return v & 0xFFFF


def order_flags(order: str) -> list[str]:
    return ["-B"] if order == "big" else []


@pytest.mark.parametrize("order", ["big", "little"])
async def test_mbpoll_reads_every_type(tmp_path: Path, order: str) -> None:
    t = {typ: (fmt, h, i, v) for typ, fmt, h, i, v in TYPES}
    async with served(load_project(types_yaml(word_order=order), tmp_path)) as s:
        for typ, (_fmt, _h, _i, v) in t.items():
            s.engine.image.set(f"ro.{typ.lower()}", v)
        s.engine.image.set("ro.flag1", True)
        s.step()
        p, wo = s.port, order_flags(order)

        rc, out = await mbpoll(p, "-0", "-t", "3", "-r", "100", "-c", "3", "127.0.0.1")
        got = mbpoll_values(out)
        assert rc == 0, out
        # 16-bit registers print as "unsigned (signed)"
        assert got[100] == f"{as_u16(-12345)} (-12345)"
        assert got[101].split()[0] == "54321"
        assert got[102].split()[0] == str(0xBEEF)

        rc, out = await mbpoll(p, "-0", "-t", "3:int", *wo, "-r", "103", "-c", "3", "127.0.0.1")
        got = mbpoll_values(out)
        assert rc == 0, out
        assert int(got[103]) == t["DINT"][3]
        assert int(got[105]) == signed32(int(t["UDINT"][3]))  # mbpoll shows 32-bit signed
        assert int(got[107]) == signed32(int(t["DWORD"][3]))
        rc, out = await mbpoll(p, "-0", "-t", "3:int", *wo, "-r", "115", "127.0.0.1")
        assert int(mbpoll_values(out)[115]) == t["TIME"][3]

        rc, out = await mbpoll(p, "-0", "-t", "3:float", *wo, "-r", "109", "127.0.0.1")
        assert float(mbpoll_values(out)[109]) == t["REAL"][3]

        # LREAL: mbpoll has no 64-bit type; read its four registers and combine them here
        rc, out = await mbpoll(p, "-0", "-t", "3:hex", "-r", "111", "-c", "4", "127.0.0.1")
        words = [int(mbpoll_values(out)[r], 16) for r in range(111, 115)]
        assert value_of("d", words, order) == t["LREAL"][3]

        rc, out = await mbpoll(p, "-0", "-t", "1", "-r", "0", "-c", "2", "127.0.0.1")
        assert mbpoll_values(out) == {0: "0", 1: "1"}

        # without -0, references are 1-based: reference 101 is address 100
        rc, out = await mbpoll(p, "-t", "3", "-r", "101", "127.0.0.1")
        assert mbpoll_values(out)[101] == f"{as_u16(-12345)} (-12345)"


@pytest.mark.parametrize("order", ["big", "little"])
async def test_mbpoll_writes_every_type(tmp_path: Path, order: str) -> None:
    t = {typ: (fmt, h, i, v) for typ, fmt, h, i, v in TYPES}
    async with served(load_project(types_yaml(word_order=order), tmp_path)) as s:
        s.step()
        p, wo = s.port, order_flags(order)

        async def write(name: str, expect: float, *args: str) -> None:
            assert s.engine.snapshot()[name] in (0, False)
            rc, out = await s.latched(mbpoll(p, "-0", *args))  # answered after the latch
            assert rc == 0 and "Written" in out, out
            assert s.engine.snapshot()[name] == expect, name

        # 16-bit (FC6); mbpoll takes 16-bit values as unsigned
        await write("rw.int", -5, "-t", "4", "-r", "0", "127.0.0.1", str(as_u16(-5)))
        await write("rw.uint", 54321, "-t", "4", "-r", "1", "127.0.0.1", "54321")
        await write("rw.word", 0xBEEF, "-t", "4", "-r", "2", "127.0.0.1", str(0xBEEF))
        # 32-bit (FC16)
        for typ, name in (
            ("DINT", "rw.dint"),
            ("UDINT", "rw.udint"),
            ("DWORD", "rw.dword"),
            ("TIME", "rw.time"),
        ):
            _fmt, h, _i, v = t[typ]
            await write(
                name, v, "-t", "4:int", *wo, "-r", str(h), "127.0.0.1", "--", str(signed32(int(v)))
            )
        await write("rw.real", -3.25, "-t", "4:float", *wo, "-r", "9", "127.0.0.1", "--", "-3.25")
        # LREAL: its four registers in one FC16
        words = [str(w) for w in regs_of("d", t["LREAL"][3], order)]
        await write("rw.lreal", t["LREAL"][3], "-t", "4", "-r", "11", "127.0.0.1", *words)
        # coils: FC15 for several, FC5 for one
        rc, out = await s.latched(mbpoll(p, "-0", "-t", "0", "-r", "0", "127.0.0.1", "1", "0", "1"))
        assert rc == 0, out
        snap = s.engine.snapshot()
        assert (snap["rw.flag0"], snap["rw.flag1"], snap["rw.flag2"]) == (True, False, True)
        await write("rw.flag1", True, "-t", "0", "-r", "1", "127.0.0.1", "1")
        rc, out = await mbpoll(p, "-0", "-t", "0", "-r", "0", "-c", "3", "127.0.0.1")
        assert mbpoll_values(out) == {0: "1", 1: "1", 2: "1"}


async def test_mbpoll_sees_the_exception_codes(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(), tmp_path)) as s:
        s.step()
        p = s.port
        cases = [
            (("-t", "4", "-r", "17", "127.0.0.1"), "Illegal data address"),  # a gap
            (("-t", "3", "-r", "0", "127.0.0.1"), "Illegal data address"),  # outside the map
            (("-t", "4", "-r", "3", "127.0.0.1", "5"), "Illegal data address"),  # half a DINT
            (("-t", "4:float", "-B", "-r", "9", "127.0.0.1", "500"), "Illegal data value"),
            (("-t", "4", "-r", "20", "127.0.0.1", "11"), "Illegal data value"),  # INT range
            (("-a", "3", "-t", "4", "-r", "0", "127.0.0.1"), "Target device failed to respond"),
        ]
        for args, message in cases:
            rc, out = await mbpoll(p, "-0", *args)
            assert rc != 0 and message in out, (args, out)
        s.step()
        assert s.server.stats["writes"] == 0
        assert s.engine.snapshot()["rw.real"] == 0.0


async def test_mbpoll_against_a_read_only_server(tmp_path: Path) -> None:
    async with served(load_project(types_yaml(read_only=True), tmp_path)) as s:
        s.step()
        rc, out = await mbpoll(s.port, "-0", "-t", "4", "-r", "0", "127.0.0.1", "1")
        assert rc != 0 and "Illegal function" in out, out
        rc, out = await mbpoll(s.port, "-0", "-t", "4", "-r", "0", "127.0.0.1")
        assert rc == 0, out


async def _read_flow(port: int) -> float:
    rc, out = await mbpoll(port, "-0", "-B", "-t", "3:float", "-r", "0", "127.0.0.1")
    assert rc == 0, out
    return float(mbpoll_values(out)[0])


@pytest.mark.slow
async def test_flow_follows_a_setpoint_written_with_mbpoll(tmp_path: Path) -> None:
    """The README session: the default project under ``Runtime``, on a clock running 5x
    real time (threads, sockets and mbpoll are real; the plant just settles 5x faster)."""
    cfg = with_overrides(
        load(PROJECT_FILE), data_dir=tmp_path, modbus_port=0, opcua_enabled=False
    )
    rt = Runtime(cfg, ScaledClock(5.0))
    thread = threading.Thread(target=rt.run, name="runtime", daemon=True)
    thread.start()
    try:
        server = next(x for x in rt.servers if isinstance(x, ModbusServer))
        deadline = time.monotonic() + 10
        while server.port is None:
            assert time.monotonic() < deadline, "the Modbus server did not start"
            await asyncio.sleep(0.02)
        port = server.port
        rc, out = await mbpoll(port, "-0", "-B", "-t", "4:float", "-r", "0", "127.0.0.1", "6")
        assert rc == 0 and "Written 1 references" in out, out
        rc, out = await mbpoll(port, "-0", "-B", "-t", "4:float", "-r", "0", "127.0.0.1")
        assert float(mbpoll_values(out)[0]) == 6.0
        flows = []
        deadline = time.monotonic() + 20
        while not flows or flows[-1] < 5.5:
            assert time.monotonic() < deadline, f"flow did not follow 6 L/min: {flows}"
            flows.append(await _read_flow(port))
            await asyncio.sleep(0.2)
        rc, out = await mbpoll(port, "-0", "-B", "-t", "4:float", "-r", "0", "127.0.0.1", "2")
        assert rc == 0, out
        deadline = time.monotonic() + 20
        while flows[-1] > 2.5:
            assert time.monotonic() < deadline, f"flow did not follow 2 L/min: {flows}"
            flows.append(await _read_flow(port))
            await asyncio.sleep(0.2)
        assert max(flows) < 7.0  # no wild overshoot: it settles on the setpoint
    finally:
        rt.stop()
        thread.join(15)
    assert not thread.is_alive()
