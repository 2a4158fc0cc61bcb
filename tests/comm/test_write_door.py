"""The write door every client door uses (``comm.ack``), against a ScanEngine on the virtual
clock: the engine moves only when the test steps it, so "answered once latched", "refused
after the bound" and "never applied later" are checked exactly. The race of a cancel with
the engine's take is checked on the ticket itself."""

from __future__ import annotations

import asyncio
import threading

import pytest

from plc_runtime.comm.ack import WriteDoor
from plc_runtime.image.tags import APPLIED, CANCELLED, LATCHED, PENDING, WriteRejected
from plc_runtime.project.loader import loads
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

PROJECT = """
tasks:
  - {name: main, interval_ms: 10, programs: [e]}
programs:
  - {name: e, class: "tests.programs_for_tests.engine_progs:Echo"}
tags:
  - {name: t.in, type: REAL, access: readwrite, range: [0, 100]}
  - {name: t.echo, type: REAL}
"""


def engine() -> ScanEngine:
    eng = ScanEngine(loads(PROJECT), VirtualClock(), retain=False)
    eng.start()
    return eng


async def until_queued(eng: ScanEngine) -> None:
    for _ in range(2000):
        if len(eng.writes):
            return
        await asyncio.sleep(0.001)
    raise AssertionError("nothing queued")


def test_cancel_and_take_exclude_each_other() -> None:
    eng = engine()
    refused = eng.submit({"t.in": 5.0})
    assert refused.cancel() is True and refused.state == CANCELLED
    taken = eng.submit({"t.in": 6.0})
    eng.step()
    assert refused.applied_cycle is None and refused.state == CANCELLED  # dropped
    assert taken.state == APPLIED and taken.applied_cycle == eng.snapshot().cycle
    assert eng.snapshot()["t.in"] == 6.0
    late = eng.submit({"t.in": 7.0})
    assert late.claim() is True and late.state == LATCHED  # as the engine's latch does
    assert late.cancel() is False  # the engine has it: it is going to be applied
    assert late.state == LATCHED
    assert eng.submit({"t.in": 1.0}).state == PENDING


async def test_answered_only_once_the_snapshot_shows_it() -> None:
    eng = engine()
    door = WriteDoor(eng, timeout_s=5.0)
    write = asyncio.ensure_future(door.write({"t.in": 12.5}, source="test"))
    await until_queued(eng)
    await asyncio.sleep(0.05)
    assert not write.done()  # not latched yet: no answer
    eng.step()
    ticket = await asyncio.wait_for(write, 2.0)
    snap = eng.snapshot()
    assert ticket.applied_cycle == snap.cycle and snap["t.in"] == 12.5


async def test_not_latched_within_the_bound_is_refused_and_never_applied() -> None:
    eng = engine()
    door = WriteDoor(eng, timeout_s=0.05)
    loop = asyncio.get_running_loop()
    t0 = loop.time()
    with pytest.raises(WriteRejected) as exc:
        await door.write({"t.in": 33.0}, source="test")
    assert loop.time() - t0 >= 0.05
    assert exc.value.errors["t.in"][0] == "timeout"
    assert "never will be" in str(exc.value)
    eng.run_for(0.1)  # the engine resumes: the refused value stays out
    assert eng.snapshot()["t.in"] == 0.0 and eng.snapshot()["t.echo"] == 0.0
    assert door.timeouts == 1 and door.pending == 0


async def test_taken_as_the_timeout_strikes_is_answered_ok_not_refused() -> None:
    eng = engine()
    door = WriteDoor(eng, timeout_s=0.05)
    write = asyncio.ensure_future(door.write({"t.in": 4.0}, source="test"))
    await until_queued(eng)
    ticket = eng.writes._items[0]
    assert ticket.claim()  # the engine takes it ... and is stalled before publishing
    await asyncio.sleep(0.15)  # the bound passes meanwhile
    assert not write.done()
    threading.Thread(target=ticket.mark_applied, args=(99,)).start()  # published now
    assert (await asyncio.wait_for(write, 2.0)).applied_cycle == 99
    assert door.timeouts == 0


async def test_too_many_waiting_writes_are_refused_busy_at_once() -> None:
    eng = engine()
    door = WriteDoor(eng, timeout_s=5.0, max_pending=2)
    waiting = [asyncio.ensure_future(door.write({"t.in": float(v)})) for v in (1, 2)]
    await asyncio.sleep(0.01)
    with pytest.raises(WriteRejected) as exc:
        await door.write({"t.in": 3.0})
    assert exc.value.errors["t.in"][0] == "busy"
    eng.step()
    assert [t.state for t in await asyncio.gather(*waiting)] == [APPLIED, APPLIED]
    assert eng.snapshot()["t.in"] == 2.0


def test_the_door_refuses_a_bound_that_is_not_positive() -> None:
    with pytest.raises(ValueError, match="> 0"):
        WriteDoor(engine(), timeout_s=0)
