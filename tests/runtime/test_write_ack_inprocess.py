"""Acknowledged means latched, in the in-process runtime (engine thread + comm thread).

The program stalls the engine thread for 1.5 s (it sleeps in its scan, as a program
waiting on something would). The write that asked for the stall was taken before it, so
it is answered OK once the stall is over (not refused at the timeout); a write sent during
the stall is refused with exception 06 after ``comm.write_timeout_ms`` and never applied;
reads keep answering from the last snapshot.
"""

from __future__ import annotations

import asyncio
import struct
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymodbus.client import AsyncModbusTcpClient

from plc_runtime.project.loader import loads, with_overrides
from plc_runtime.runner.runtime import Runtime

pytestmark = [pytest.mark.slow, pytest.mark.timeout(60)]

PROJECT = """
tasks:
  - {name: main, interval_ms: 10, watchdog_ms: 5000, programs: [stall]}
programs:
  - {name: stall, class: "tests.programs_for_tests.engine_progs:Stall"}
comm:
  write_timeout_ms: 300
  modbus: {port: 0}
  opcua: {enabled: false}
tags:
  - {name: t.stall, type: INT, access: readwrite, range: [0, 50], modbus: {table: holding_register, address: 0}}
  - {name: t.sp, type: REAL, access: readwrite, range: [0, 100], modbus: {table: holding_register, address: 2}}
"""


def regs(v: float) -> list[int]:
    return list(struct.unpack(">HH", struct.pack(">f", v)))


def value(r: list[int]) -> float:
    return float(struct.unpack(">f", struct.pack(">HH", *r))[0])


async def scenario(port: int) -> dict[str, object]:
    clients = [AsyncModbusTcpClient("127.0.0.1", port=port, timeout=10, retries=0)
               for _ in range(3)]
    for c in clients:
        assert await c.connect()
    stall_c, write_c, read_c = clients
    try:
        rr = await write_c.write_registers(2, regs(1.25), device_id=1)
        assert not rr.isError()
        rr = await read_c.read_holding_registers(2, count=2, device_id=1)
        assert value(rr.registers) == 1.25  # OK means a read right after sees it
        t0 = time.monotonic()
        stall = asyncio.ensure_future(stall_c.write_register(0, 15, device_id=1))  # 1.5 s
        await asyncio.sleep(0.2)
        t1 = time.monotonic()
        refused = await write_c.write_registers(2, regs(9.5), device_id=1)
        t_refused = time.monotonic() - t1
        lat = []
        while not stall.done():
            r0 = time.monotonic()
            rr = await read_c.read_holding_registers(2, count=2, device_id=1)
            lat.append(time.monotonic() - r0)
            assert not rr.isError() and value(rr.registers) == 1.25
            await asyncio.sleep(0.01)
        stalled = await stall
        t_stall = time.monotonic() - t0
        await asyncio.sleep(0.2)  # cycles after the stall: the refused write stays refused
        rr = await read_c.read_holding_registers(2, count=2, device_id=1)
        return {"refused": refused, "t_refused": t_refused, "stalled": stalled,
                "t_stall": t_stall, "lat": lat, "after": value(rr.registers)}
    finally:
        for c in clients:
            c.close()


def test_a_stalled_engine_thread_refuses_late_writes_and_keeps_reads_going(
    tmp_path: Path,
) -> None:
    cfg = with_overrides(loads(PROJECT, base_dir=Path(__file__).parents[2]), data_dir=tmp_path)
    assert cfg.write_timeout_ms == 300
    rt = Runtime(cfg)
    th = threading.Thread(target=rt.run, daemon=True)
    th.start()
    try:
        server = rt.servers[0]
        for _ in range(500):
            if getattr(server, "port", None):
                break
            time.sleep(0.01)
        assert server.port
        out = asyncio.run(scenario(server.port))
    finally:
        rt.stop()
        th.join(20)
    refused = out["refused"]
    assert refused.isError() and refused.exception_code == 6  # type: ignore[attr-defined]
    assert 0.3 <= out["t_refused"] < 1.3  # type: ignore[operator]
    stalled = out["stalled"]
    assert not stalled.isError()  # type: ignore[attr-defined]  # taken before: answered OK
    assert out["t_stall"] >= 1.5  # type: ignore[operator]  # ... once its scan was published
    assert out["after"] == 1.25  # the refused 9.5 was never applied
    lat = np.array(out["lat"])
    assert len(lat) > 10 and float(np.percentile(lat, 99)) <= 0.05
    assert rt.servers[0].door.timeouts == 1  # type: ignore[attr-defined]
