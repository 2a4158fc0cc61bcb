"""The doors between processes: seqlock snapshots in shared memory, the write socket."""

from __future__ import annotations

import socket
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tags import Layout
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.runner.shm import ShmSnapshots
from plc_runtime.runner.writebus import WriteInbox, WriteOutbox
from tests.split_writer_child import SPECS

HERE = Path(__file__).resolve().parent


def test_reader_in_another_process_never_sees_a_torn_snapshot() -> None:
    layout = Layout(SPECS)
    shm = ShmSnapshots(layout, ["main"], create=True)
    try:
        proc = subprocess.Popen([sys.executable, str(HERE / "split_writer_child.py"), shm.name,
                                 "2.0"], stdout=subprocess.PIPE, text=True)
        reads = distinct = 0
        last = -1
        end = time.monotonic() + 2.5
        while proc.poll() is None and time.monotonic() < end:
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
        out, _ = proc.communicate(timeout=10)
        assert proc.returncode == 0
        published = int(out)
        assert published > 1000 and distinct > 100, (published, distinct, reads)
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


LAYOUT = Layout([TagSpec("sp", IecType.REAL, access="readwrite", lo=0, hi=10),
                 TagSpec("n", IecType.INT, access="readwrite")])


def test_write_socket_delivers_whole_requests(tmp_path: Path) -> None:
    inbox = WriteInbox(tmp_path / "w.sock", LAYOUT)
    out = WriteOutbox(tmp_path / "w.sock")
    try:
        out.send("modbus", [("sp", 2.5), ("n", 7)])
        out.send("opcua", [("n", 8)])
        got = []
        for _ in range(100):
            got += inbox.drain()
            if len(got) == 2:
                break
            time.sleep(0.01)
        assert [[(s.spec.name, v) for s, v in t.items] for t in got] == [
            [("sp", 2.5), ("n", 7)], [("n", 8)]]
        assert [t.source for t in got] == ["modbus", "opcua"]
    finally:
        out.close()
        inbox.close()


def test_half_sent_request_is_dropped_with_its_connection(tmp_path: Path) -> None:
    inbox = WriteInbox(tmp_path / "w.sock", LAYOUT)
    try:
        raw = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        raw.connect(str(tmp_path / "w.sock"))
        body = b'{"src": "x", "w": [["n", 1]]}'
        raw.sendall(struct.pack(">I", len(body)) + body[:10])  # the sender dies mid-frame
        raw.close()
        got = []
        for _ in range(20):
            got += inbox.drain()
            time.sleep(0.01)
        assert got == []
        # and a request the engine would refuse is dropped, not applied
        out = WriteOutbox(tmp_path / "w.sock")
        out.send("x", [("sp", 99.0)])
        for _ in range(20):
            got += inbox.drain()
            time.sleep(0.01)
        assert got == []
        out.close()
    finally:
        inbox.close()


def test_outbox_reports_an_absent_engine(tmp_path: Path) -> None:
    with pytest.raises(ConnectionError, match="engine not reachable"):
        WriteOutbox(tmp_path / "nobody.sock").send("x", [("n", 1)])
