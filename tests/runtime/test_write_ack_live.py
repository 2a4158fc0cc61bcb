"""Acknowledged means latched, on a real `plc-runtime run` whose engine process is frozen.

Three Modbus clients write ``spray.flow_sp`` (holding 0) in a loop, each value unique, while a
fourth reads it every 10 ms; the engine process is frozen with SIGSTOP, the way a hung
program or a stalled host freezes it. A short freeze ends with SIGCONT (the same engine goes
on); a long one outlasts the supervisor's hang limit, so the engine is killed and restarted.

What must hold: no write is answered OK while the engine is frozen; writes that wait past
``comm.write_timeout_ms`` get exception 06 (or 04 once the engine is gone); no refused
value ever appears, not after SIGCONT and not after the restart; the value left at the end
is one the clients were told OK; reads keep answering, p99 within 50 ms, during the freeze.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from pymodbus.client import AsyncModbusTcpClient
from pymodbus.exceptions import ModbusException

from tests.runtime.support import RunningRuntime, project_without_opcua, wait_for

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]

WRITERS = 3
FROZEN_READ_P99_S = 0.050


def regs(v: float) -> list[int]:
    hi, lo = struct.unpack(">HH", struct.pack(">f", v))
    return [hi, lo]


def value(r: list[int]) -> float:
    return float(struct.unpack(">f", struct.pack(">HH", *r))[0])


def unique_value(k: int, n: int) -> float:
    """Writer k's n-th value: exact in a REAL, inside flow_sp's range [0, 12], never repeated."""
    return 1.0 + 3.0 * k + (n % 8000) / 4096.0


@dataclass
class Log:
    writes: list[tuple[int, float, float, float, int]] = field(default_factory=list)
    # (writer, value, sent, answered, 0 = OK / exception code / -1 = no answer)
    reads: list[tuple[float, float, float]] = field(default_factory=list)  # sent, answered, value


async def writer(k: int, port: int, log: Log, stop: asyncio.Event) -> None:
    c = AsyncModbusTcpClient("127.0.0.1", port=port, timeout=15, retries=0)
    assert await c.connect()
    try:
        n = 0
        while not stop.is_set():
            n += 1
            v = unique_value(k, n)
            t0 = time.monotonic()
            try:
                rr = await c.write_registers(0, regs(v), device_id=1)
                code = rr.exception_code if rr.isError() else 0
            except ModbusException:
                code = -1
            log.writes.append((k, v, t0, time.monotonic(), code))
            await asyncio.sleep(0.002)
    finally:
        c.close()


async def reader(port: int, log: Log, stop: asyncio.Event) -> None:
    c = AsyncModbusTcpClient("127.0.0.1", port=port, timeout=15, retries=0)
    assert await c.connect()
    try:
        while not stop.is_set():
            t0 = time.monotonic()
            rr = await c.read_holding_registers(0, count=2, device_id=1)
            assert not rr.isError(), rr
            log.reads.append((t0, time.monotonic(), value(rr.registers)))
            await asyncio.sleep(0.010)
    finally:
        c.close()


async def freeze_under_load(rt: RunningRuntime, freeze_s: float, log: Log) -> tuple[float, float]:
    stop = asyncio.Event()
    tasks = [asyncio.create_task(writer(k, rt.port, log, stop)) for k in range(WRITERS)]
    tasks.append(asyncio.create_task(reader(rt.port, log, stop)))
    await asyncio.sleep(1.5)
    engine = rt.pid_of("engine")
    t_stop = time.monotonic()
    os.kill(engine, signal.SIGSTOP)
    await asyncio.sleep(freeze_s)
    t_cont = time.monotonic()
    with contextlib.suppress(ProcessLookupError):  # killed by the supervisor meanwhile
        os.kill(engine, signal.SIGCONT)
    if freeze_s > 2.5:  # the supervisor judged it hung: wait for the new engine
        await asyncio.to_thread(wait_for, lambda: rt.pid_of("engine") != engine, 30,
                                "the engine restarted")
    await asyncio.sleep(1.5)
    stop.set()
    await asyncio.gather(*tasks)
    return t_stop, t_cont


async def final_value(port: int) -> float:
    c = AsyncModbusTcpClient("127.0.0.1", port=port, timeout=5, retries=0)
    assert await c.connect()
    try:
        rr = await c.read_holding_registers(0, count=2, device_id=1)
        assert not rr.isError()
        return value(rr.registers)
    finally:
        c.close()


@pytest.mark.parametrize(("freeze_s", "refusals"), [(1.6, {6}), (4.0, {4, 6})],
                         ids=["sigcont", "killed-and-restarted"])
def test_frozen_engine_no_false_ok_no_late_apply_reads_answer(
    tmp_path: Path, freeze_s: float, refusals: set[int]
) -> None:
    project = project_without_opcua(tmp_path)
    rt = RunningRuntime(project, tmp_path / "data")
    log = Log()
    try:
        rt.wait_ready()
        t_stop, t_cont = asyncio.run(freeze_under_load(rt, freeze_s, log))
        end_value = asyncio.run(final_value(rt.port))
    finally:
        rt.stop()
    restarted = "restarting it in STOP" in rt.log()
    assert restarted == (freeze_s > 2.5), rt.log()[-3000:]

    ok = {v for _k, v, _t0, _t1, code in log.writes if code == 0}
    refused = {v for _k, v, _t0, _t1, code in log.writes if code != 0}
    codes = {code for *_x, code in log.writes if code != 0}
    assert codes <= refusals, codes  # 06 (not taken in time), 04 (engine gone); no silence
    # the engine is frozen until SIGCONT, or until the supervisor killed it (not before its
    # hang limit, 2.16 s here); a new engine may answer after that
    frozen_until = min(t_cont, t_stop + 2.0)
    # the writes waiting when the engine froze, and those sent while it was frozen, refused
    during = [w for w in log.writes if t_stop + 0.1 < w[2] < frozen_until - 0.7]
    assert during and all(w[4] != 0 for w in during), during
    assert len(refused) >= WRITERS
    # no OK while frozen: an OK answered then was published before the freeze, so it came
    # soon after t_stop
    late_ok = [w for w in log.writes if w[4] == 0 and t_stop + 0.25 < w[3] < frozen_until]
    assert not late_ok, late_ok
    # no refused value ever appeared: not while running, not after SIGCONT, not after restart
    seen = {v for _t0, _t1, v in log.reads}
    assert not (seen & refused), sorted(seen & refused)[:5]
    assert end_value not in refused
    # what is left is a value the clients were told OK: the last write of one of the writers
    last_ok = {}
    for k, v, _t0, _t1, code in log.writes:
        if code == 0:
            last_ok[k] = v
    assert end_value in set(last_ok.values()), (end_value, last_ok)
    assert end_value in ok
    # reads went on from the last snapshot while the engine was frozen
    frozen_reads = np.array([t1 - t0 for t0, t1, _v in log.reads if t_stop < t0 < t_cont])
    assert len(frozen_reads) > 10 * freeze_s * 0.5
    p99 = float(np.percentile(frozen_reads, 99))
    assert p99 <= FROZEN_READ_P99_S, f"reads p99 {p99 * 1000:.1f} ms while the engine was frozen"
