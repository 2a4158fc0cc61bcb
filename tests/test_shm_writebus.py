"""The doors between processes: seqlock snapshots in shared memory, the write socket and
its acknowledgement board (the engine side driven by hand, as the engine's latch and
publish would; the comm side on the test's event loop)."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import struct
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tags import (
    APPLIED,
    LATCHED,
    LOST,
    Layout,
    ProcessImage,
    WriteTicket,
    validate_writes,
)
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.runner.shm import WRITER_GRACE_S, ShmSnapshots
from plc_runtime.runner.writebus import AckBoard, RemoteTicket, WriteInbox, WriteOutbox
from tests.split_writer_child import SPECS

HERE = Path(__file__).resolve().parent


def test_reader_in_another_process_never_sees_a_torn_snapshot() -> None:
    """A reader racing a writer in another process sees only whole snapshots. It reads until
    it has seen 100 distinct publications (at most 30 s: on a loaded machine the two
    processes may get the cores in long turns, so a fixed window could see only a few)."""
    layout = Layout(SPECS)
    shm = ShmSnapshots(layout, ["main"], create=True)
    try:
        proc = subprocess.Popen([sys.executable, str(HERE / "split_writer_child.py"), shm.name,
                                 "30.0"], stdout=subprocess.PIPE, text=True)
        reads = distinct = 0
        last = -1
        end = time.monotonic() + 31.0
        while proc.poll() is None and time.monotonic() < end and distinct <= 100:
            snap = shm.latest()
            reads += 1
            n = snap["n"]
            if n == 0:
                continue
            # every value of one snapshot comes from the same publication
            assert snap.cycle == n
            assert all(snap[f"r{i}"] == float(n % 1_000_000) for i in range(64))
            assert all(snap[f"l{i}"] == float(n) for i in range(16))
            assert snap.faults == (frozenset({"r3"}) if n % 2 else frozenset())
            assert snap.task == "main"
            assert n >= last
            distinct += n != last
            last = n
        proc.terminate()  # the writer stops at SIGTERM and prints how many it published
        out, _ = proc.communicate(timeout=10)
        assert proc.returncode == 0
        published = int(out)
        assert published > 100 and distinct > 100, (published, distinct, reads)
    finally:
        shm.close()
        shm.unlink()


def test_cached_while_unchanged() -> None:
    layout = Layout([TagSpec("x", IecType.INT)])
    shm = ShmSnapshots(layout, [], create=True)
    try:
        from plc_runtime.image.tags import ProcessImage
        img = ProcessImage(layout)
        img.set("x", 5)
        shm.publish(img.freeze(cycle=1))
        a = shm.latest()
        assert a is shm.latest() and a["x"] == 5
        img.set("x", 6)
        shm.publish(img.freeze(cycle=2))
        assert shm.latest()["x"] == 6
    finally:
        shm.close()
        shm.unlink()


def test_a_writer_frozen_mid_publication_does_not_stall_readers() -> None:
    layout = Layout(SPECS)
    shm = ShmSnapshots(layout, ["main"], create=True)
    reader = ShmSnapshots(layout, ["main"], name=shm.name)
    fresh = ShmSnapshots(layout, ["main"], name=shm.name)
    try:
        img = ProcessImage(layout)
        img.set("n", 7)
        shm.publish(img.freeze(cycle=7))
        assert reader.latest()["n"] == 7
        shm._hdr_u64[0] += 1  # the writer stopped half-way through the next publication
        img.set("n", 8)
        shm._data[:] = np.frombuffer(img.freeze().data, dtype=np.uint8)  # half-written
        t0 = time.monotonic()
        snap = reader.latest(timeout_s=5.0)
        assert time.monotonic() - t0 < 1.0  # after a short grace, not after the timeout
        assert (snap["n"], snap.cycle) == (7, 7)  # the last whole snapshot
        t0 = time.monotonic()
        assert reader.latest(timeout_s=5.0).cycle == 7
        assert time.monotonic() - t0 < WRITER_GRACE_S  # judged stuck: no new wait
        with pytest.raises(TimeoutError):  # a reader that never had one waits, then says so
            fresh.latest(timeout_s=0.1)
    finally:
        fresh.close()
        reader.close()
        shm.close()
        shm.unlink()


LAYOUT = Layout([TagSpec("sp", IecType.REAL, access="readwrite", lo=0, hi=10),
                 TagSpec("n", IecType.INT, access="readwrite")])


@contextlib.contextmanager
def bus(tmp_path: Path) -> Iterator[tuple[WriteInbox, WriteOutbox, AckBoard]]:
    """An engine-side inbox and a comm-side outbox, each with its own view of one board."""
    AckBoard.create(tmp_path / "w.ack")
    engine_board, comm_board = AckBoard(tmp_path / "w.ack"), AckBoard(tmp_path / "w.ack")
    inbox = WriteInbox(tmp_path / "w.sock", LAYOUT, engine_board)
    out = WriteOutbox(tmp_path / "w.sock", comm_board)
    try:
        yield inbox, out, comm_board
    finally:
        inbox.close()
        engine_board.close()
        comm_board.close()


def send(out: WriteOutbox, source: str, writes: dict[str, object]) -> RemoteTicket:
    return out.send(source, validate_writes(LAYOUT, writes).items)


async def drain(inbox: WriteInbox, n: int) -> list[WriteTicket]:
    """What the engine takes at its latches until ``n`` requests were read (taken or not)."""
    got: list[WriteTicket] = []
    for _ in range(400):
        got += inbox.drain()
        if len(got) + inbox.dropped >= n:
            return got
        await asyncio.sleep(0.005)
    raise AssertionError(f"{n} request(s) did not arrive")


def publish(inbox: WriteInbox, taken: list[WriteTicket], cycle: int) -> None:
    """What the engine does with what it took: apply, publish, acknowledge."""
    for t in taken:
        assert t.claim()
        t.mark_applied(cycle)
    inbox.acknowledge(ProcessImage(LAYOUT).freeze(cycle=cycle))


async def finished(ticket: WriteTicket) -> str:
    for _ in range(400):
        if ticket.done():
            return ticket.state
        await asyncio.sleep(0.005)
    raise AssertionError("the ticket never finished")


async def test_requests_arrive_whole_and_are_acknowledged_once_published(
    tmp_path: Path,
) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        t1 = send(out, "modbus", {"sp": 2.5, "n": 7})
        t2 = send(out, "opcua", {"n": 8})
        got = await drain(inbox, 2)
        assert [[(s.spec.name, v) for s, v in t.items] for t in got] == [
            [("sp", 2.5), ("n", 7)], [("n", 8)]]
        assert [t.source for t in got] == ["modbus", "opcua"]
        await asyncio.sleep(0.05)
        assert not t1.done() and not t2.done()  # taken, but no snapshot shows them yet
        publish(inbox, got, cycle=41)
        assert await finished(t1) == APPLIED and await finished(t2) == APPLIED
        assert (t1.applied_cycle, t2.applied_cycle) == (41, 41)
        await out.close()


async def test_a_cancelled_request_is_never_applied_however_late_it_is_read(
    tmp_path: Path,
) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        t = send(out, "modbus", {"n": 5})
        await asyncio.sleep(0.05)  # sent, but the engine is not reading (frozen, say)
        assert t.cancel() is True  # the door gave up: the client is refused
        keep = send(out, "modbus", {"n": 6})
        got = await drain(inbox, 2)  # the engine resumes and reads both
        assert [[v for _s, v in x.items] for x in got] == [[6]]
        assert inbox.dropped == 1
        publish(inbox, got, cycle=3)
        assert await finished(keep) == APPLIED
        await out.close()


async def test_a_request_taken_as_its_door_gives_up_is_applied_not_refused(
    tmp_path: Path,
) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        t = send(out, "modbus", {"n": 5})
        got = await drain(inbox, 1)
        assert t.cancel() is False  # too late to cancel: the engine has it
        assert t.state == LATCHED
        publish(inbox, got, cycle=9)
        assert await finished(t) == APPLIED and t.applied_cycle == 9
        await out.close()


async def test_take_and_cancel_exclude_each_other_through_the_lock(tmp_path: Path) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        other = AckBoard(tmp_path / "w.ack")  # a third open file: a lock of its own
        try:
            t = send(out, "modbus", {"n": 1})
            await asyncio.sleep(0.05)
            with other.locked() as ok:
                assert ok
                assert inbox.drain() == []  # the engine does not take while it is held
                assert t.cancel() is None  # nor can the comm side tell
            got = await drain(inbox, 1)
            assert len(got) == 1
            publish(inbox, got, cycle=2)
            assert await finished(t) == APPLIED
        finally:
            other.close()
        await out.close()


async def test_half_sent_request_is_dropped_with_its_connection(tmp_path: Path) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        raw = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        raw.connect(str(tmp_path / "w.sock"))
        body = b'{"seq": 1, "src": "x", "w": [["n", 1]]}'
        raw.sendall(struct.pack(">I", len(body)) + body[:10])  # the sender dies mid-frame
        raw.close()
        for _ in range(20):
            assert inbox.drain() == []
            await asyncio.sleep(0.01)
        # a request the engine would refuse (out of range) is dropped, not applied
        raw = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        raw.connect(str(tmp_path / "w.sock"))
        body = b'{"seq": 2, "src": "x", "w": [["sp", 99.0]]}'
        raw.sendall(struct.pack(">I", len(body)) + body)
        for _ in range(20):
            assert inbox.drain() == []
            await asyncio.sleep(0.01)
        raw.close()
        await out.close()


async def test_an_absent_engine_refuses_the_write(tmp_path: Path) -> None:
    AckBoard.create(tmp_path / "w.ack")
    board = AckBoard(tmp_path / "w.ack")
    out = WriteOutbox(tmp_path / "nobody.sock", board)
    try:
        t = send(out, "x", {"n": 1})
        assert await finished(t) == LOST
    finally:
        await out.close()
        board.close()


async def test_a_write_taken_by_an_engine_that_died_unpublished_is_refused(
    tmp_path: Path,
) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        t = send(out, "x", {"n": 1})
        assert len(await drain(inbox, 1)) == 1
        inbox.close()  # the engine goes, its connection with it, before it published
        assert await finished(t) == LOST
        await out.close()


async def test_an_engine_that_stops_cleanly_acknowledges_what_it_published(
    tmp_path: Path,
) -> None:
    with bus(tmp_path) as (inbox, out, _board):
        t = send(out, "x", {"n": 3})
        got = await drain(inbox, 1)
        assert got[0].claim()
        got[0].mark_applied(12)  # published by the last cycle, not yet marked on the board
        inbox.close()  # the engine's clean stop
        assert await finished(t) == APPLIED and t.applied_cycle == 12
        await out.close()
