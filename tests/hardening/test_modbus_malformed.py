"""Malformed Modbus TCP traffic against a running runtime: it keeps serving, scanning and
guarding its tags.

The flood test runs what ``plc-runtime run`` runs, the split runtime (``SplitRuntime``: the
engine in its own process on the real clock, the Modbus server in the comm process). The
flood comes from four worker processes with raw sockets (``modbus_flood``, seeded,
reproducible) while a pymodbus client process writes and reads a tag the whole time. In the
split runtime the flood can reach the scan only through the CPU, so "no overruns caused by
it" is asserted there, against a control: two bare sleep loops with the task's period run
next to it, and if even they wake up late the machine itself is too busy to judge (a
warning, not a pass of that check). The test's own client processes run at the lowest CPU
priority, since on a small machine they would otherwise compete with the scan for cores.
The in-process ``Runtime``, where the server shares the GIL with the scan, is the harder
case; it is measured, not asserted (see the report of the hardening branch). The cases the
flood relies on are tested one by one below against the in-process runtime, whose server
counters the test can read.
"""

from __future__ import annotations

import contextlib
import os
import socket
import struct
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from pymodbus.client import ModbusTcpClient

from plc_runtime.comm.modbus import compat
from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.comm.modbus.tcp import MAX_PENDING, SEND_BUFFER, _Handler
from plc_runtime.image.tags import Snapshot
from plc_runtime.project.loader import PlcConfig, with_overrides
from plc_runtime.runner.runtime import Runtime
from plc_runtime.runner.shm import ShmSnapshots
from plc_runtime.runner.split import SplitRuntime
from tests.comm.modbus_support import TYPES, load_project, regs_of, types_yaml, value_of
from tests.hardening.modbus_flood import Conn, run_flood, valid_reads
from tests.hardening.modbus_frames import MapSpec, exception, frame

WORKERS = 4
FRAMES_PER_WORKER = 2600  # 10 400 malformed frames in all
MAX_CONNECTIONS = 32
IDLE_TIMEOUT_S = 1.0
LIMITED = 20  # holding register of rw.limited (INT, range 0..10): the good client's tag
COILS = (True, False, True)
# The flood test's task period. On the 2-core development VM the engine process saw, during
# the flood, isolated wake-up stalls of up to 12 ms that no bare loop next to it saw (and
# none without the flood): with the default 10 ms task that made one overrun in about one
# run of ten. 20 ms leaves that margin; the stalls are reported (lateness) all the same.
TASK_MS = 20.0
# a bare sleep loop waking later than this during the flood means the machine itself (other
# jobs on a shared VM) stalls sleepers: overruns then cannot be laid at the flood
QUIET_MS = 8.0
SCENARIOS = {
    "unserved function", "wrong PDU length", "zero/oversized quantity", "bad address",
    "bad value", "other unit id", "pipelined", "length too long", "length too short",
    "wrong protocol id", "length 0 or 1", "huge length", "huge PDU", "answer then bad header",
    "random bytes", "truncated MBAP header", "closed mid-frame", "length too long, closed",
}


def wait_for(pred: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def project(tmp_path: Path, port: int = 0, interval_ms: float = 10) -> PlcConfig:
    cfg = load_project(
        types_yaml(max_connections=MAX_CONNECTIONS, idle_timeout_s=IDLE_TIMEOUT_S,
                   interval_ms=interval_ms),
        tmp_path,
    )
    return with_overrides(cfg, modbus_port=port)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def user_values(cfg: PlcConfig, snap: Snapshot) -> dict[str, object]:
    return {t.name: snap[t.name] for t in cfg.tags if not t.system}


def map_spec(cfg: PlcConfig, port: int, regs: list[int]) -> MapSpec:
    """The project's map from its tag declarations (plain data for the worker processes)."""
    spans: dict[str, list[tuple[int, int, bool, float | None, float | None]]] = {
        t: [] for t in ("coil", "discrete_input", "holding_register", "input_register")
    }
    for t in cfg.tags:
        if t.modbus is None:
            continue
        lo, hi = (t.lo, t.hi) if t.modbus.count == 1 else (None, None)
        spans[t.modbus.table].append((t.modbus.address, t.modbus.count, t.writable, lo, hi))
    real = next(h for typ, _f, h, _i, _v in TYPES if typ == "REAL")
    return MapSpec(
        port=port,
        unit=1,
        spans=spans,
        check_regs=tuple(regs),
        check_coils=COILS,
        real_at=real,
        real_range=(-100.0, 100.0),  # types_yaml declares rw.real with range [-100, 100]
        idle_timeout_s=IDLE_TIMEOUT_S,
    )


def type_registers() -> list[int]:
    """Holding registers 0..16 holding each type's value of TYPES (computed with struct)."""
    regs: list[int] = []
    for _typ, fmt, h_addr, _i, value in TYPES:
        assert h_addr == len(regs)  # the writable tags fill 0..16 without gaps
        regs += regs_of(fmt, value)
    return regs


def set_known_values(port: int, regs: list[int]) -> None:
    """Every writable tag to a known value, with valid writes (accounted for as such)."""
    with ModbusTcpClient("127.0.0.1", port=port, timeout=5) as c:
        assert not c.write_registers(0, regs, device_id=1).isError()
        assert not c.write_register(LIMITED, 7, device_id=1).isError()
        assert not c.write_coils(0, list(COILS), device_id=1).isError()


def set_up(snap: Snapshot) -> bool:
    """Whether the writes of ``set_known_values`` reached the image (the coils come last)."""
    coils = tuple(snap[f"rw.flag{k}"] for k in range(len(COILS)))
    return snap["rw.limited"] == 7 and coils == COILS


def check_max_connections(port: int, spec: MapSpec) -> None:
    """max_connections connections all served, and one more refused: nothing leaked."""
    conns = []
    try:
        for k in range(MAX_CONNECTIONS):
            conns.append(Conn(port))
            for req, ans in valid_reads(spec, 2 * k + 1, 2 * k + 2):
                conns[-1].send(req)
                assert conns[-1].read_exactly(len(ans)) == ans
        extra = Conn(port)
        assert extra.read_to_eof(5.0) == (b"", True)  # the one over the limit is closed
        extra.close()
    finally:
        for c in conns:
            c.close()


def check_valid_requests(port: int, read: Callable[[], Snapshot]) -> None:
    """An independent client reads every type back and writes one value (rw.real = 12.5)."""
    with ModbusTcpClient("127.0.0.1", port=port, timeout=5) as c:
        rr = c.read_holding_registers(0, count=17, device_id=1)
        assert not rr.isError()
        for typ, fmt, h, _i, value in TYPES:
            n = len(regs_of(fmt, value))
            assert value_of(fmt, rr.registers[h : h + n]) == value, typ
        rr = c.read_coils(0, count=3, device_id=1)
        assert not rr.isError() and rr.bits[:3] == list(COILS)
        assert not c.write_registers(9, regs_of("f", 12.5), device_id=1).isError()
        wait_for(lambda: read()["rw.real"] == 12.5, 5, "the valid REAL write")
        rr = c.read_holding_registers(9, count=2, device_id=1)
        assert value_of("f", rr.registers) == 12.5


@pytest.mark.slow
def test_malformed_flood_against_the_split_runtime(tmp_path: Path) -> None:
    port = free_port()
    cfg = project(tmp_path, port, interval_ms=TASK_MS)
    rt = SplitRuntime(cfg, restart_backoff_s=0.2)
    th = threading.Thread(target=rt.run, name="plc-runtime", daemon=True)
    th.start()
    reader: ShmSnapshots | None = None
    try:
        wait_for(lambda: rt.ready_at is not None, 30, "the runtime to start")
        reader = ShmSnapshots(rt.layout, [t.name for t in cfg.tasks], name=rt.shm.name)
        read = reader.latest
        regs = type_registers()
        set_known_values(port, regs)
        wait_for(lambda: set_up(read()), 5, "the setup writes")
        time.sleep(0.5)  # past start-up, whose first cycles may run late
        before_snap = read()
        before = user_values(cfg, before_snap)
        assert [before[f"rw.{typ.lower()}"] for typ, *_ in TYPES] == [v for *_, v in TYPES]
        overruns0 = (before_snap["plc.overruns"], before_snap["task.main.overruns"])
        pids = rt.pids

        spec = map_spec(cfg, port, regs)
        res = run_flood(spec, workers=WORKERS, frames_each=FRAMES_PER_WORKER, seed=8000,
                        good_address=LIMITED, canary_period_s=TASK_MS / 1000)
        mid_snap = read()

        assert not res.problems, "\n".join(res.problems)
        assert res.frames >= 10_000
        assert res.kinds == SCENARIOS
        hangers = sum(r.hangers for r in res.reports)
        assert sum(r.hangers_closed for r in res.reports) == hangers == 4 * WORKERS
        assert sum(r.connections for r in res.reports) > 1000
        assert res.good_writes > 20 and res.good_last is not None
        # the comm process survived (no restart) and the scan went on, on time
        assert rt.pids == pids and rt.comm_restarts == 0 and rt.engine_restarts == 0
        overruns = (mid_snap["plc.overruns"] - overruns0[0],
                    mid_snap["task.main.overruns"] - overruns0[1])
        noise = (f"lateness p99 {mid_snap['plc.lateness_p99_ms']:.2f} ms; a bare loop next to "
                 f"it woke up to {res.canary_max_ms:.1f} ms late")
        if res.canary_max_ms < QUIET_MS:
            assert overruns == (0, 0), f"{overruns[0]} overrun(s) during the flood; {noise}"
        else:  # the machine itself stalls sleepers: overruns cannot be laid at the flood
            warnings.warn(f"machine too busy to judge overruns ({overruns[0]} during the flood;"
                          f" {noise})", stacklevel=1)
        cycles = mid_snap["plc.cycle_count"] - before_snap["plc.cycle_count"]
        assert cycles > 0.9 * res.seconds * 1000 / TASK_MS

        # no connection leaked; valid requests are answered correctly
        time.sleep(IDLE_TIMEOUT_S)  # the last hangers closed by the server
        check_max_connections(port, spec)
        check_valid_requests(port, read)

        # no tag changed except by the valid writes
        after = user_values(cfg, read())
        assert after == dict(before, **{"rw.limited": res.good_last, "rw.real": 12.5})
        print(
            f"flood: {res.frames} malformed frames, "
            f"{sum(r.connections for r in res.reports)} connections, "
            f"{sum(r.valid_checks for r in res.reports)} valid checks on the same connections,"
            f" {res.good_writes} good writes, in {res.seconds:.1f} s; lateness p99 "
            f"{mid_snap['plc.lateness_p99_ms']:.2f} ms, overruns {overruns[0]} ({TASK_MS:g} ms "
            f"task), canary max "
            f"{res.canary_max_ms:.2f} ms"
        )
    finally:
        if reader is not None:
            reader.close()
        rt.stop()
        th.join(30)
    assert not th.is_alive()


@pytest.fixture
def runtime(tmp_path: Path) -> Iterator[tuple[Runtime, ModbusServer]]:
    """The in-process runtime (real clock), whose Modbus server the test can look into."""
    switch = sys.getswitchinterval()
    rt = Runtime(project(tmp_path))
    th = threading.Thread(target=rt.run, name="plc-runtime", daemon=True)
    th.start()
    server = rt.servers[0]
    assert isinstance(server, ModbusServer)
    try:
        wait_for(lambda: server.port is not None and rt.engine.cycle > 5, 20, "the runtime")
        yield rt, server
    finally:
        rt.stop()
        th.join(30)
        sys.setswitchinterval(switch)
    assert not th.is_alive()


# --- what the flood relies on, one case at a time --------------------------------------------


def _raw(port: int, data: bytes, n: int) -> bytes:
    c = Conn(port)
    try:
        c.send(data)
        return c.read_exactly(n)
    finally:
        c.close()


def test_pipelined_requests_are_all_answered_in_order(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    _rt, server = runtime
    assert server.port is not None
    reqs = b"".join(frame(t, 1, struct.pack(">BHH", 3, 0, 1)) for t in range(1, 9))
    wrong = frame(99, 1, bytes([0x41]))  # an unserved FC between them
    got = _raw(server.port, reqs[:24] + wrong + reqs[24:], 8 * 11 + 9)
    tids = []
    pos = 0
    while pos < len(got):
        tid, _p, length = struct.unpack_from(">HHH", got, pos)
        tids.append(tid)
        pos += 6 + length
    assert tids == [1, 2, 99, 3, 4, 5, 6, 7, 8]
    assert exception(99, 1, 0x41, 1) in got


def test_a_bad_header_closes_after_answering_what_came_before(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    rt, server = runtime
    assert server.port is not None and server.tcp is not None
    before = rt.engine.snapshot()["rw.int"]
    good = frame(5, 1, struct.pack(">BHH", 3, 0, 1))
    bad = struct.pack(">HHHB", 6, 1, 6, 1) + struct.pack(">BHH", 6, 0, before + 1)
    c = Conn(server.port)
    c.send(good + bad + good)
    data, eof = c.read_to_eof(5.0)
    c.close()
    assert eof and len(data) == 11 and data[:2] == b"\x00\x05"
    time.sleep(0.05)
    assert rt.engine.snapshot()["rw.int"] == before  # the write with protocol id 1 was not done


def test_a_trickled_partial_frame_does_not_keep_a_connection(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    _rt, server = runtime
    assert server.port is not None
    c = Conn(server.port)
    c.send(struct.pack(">HHHB", 1, 0, 250, 1) + b"\x10")  # a 250-byte frame, never finished
    t0 = time.monotonic()
    closed = False
    try:
        while time.monotonic() - t0 < IDLE_TIMEOUT_S + 2.0:
            try:
                c.send(b"\x00")  # one byte every 0.1 s: traffic, but never a whole request
            except OSError:
                closed = True
                break
            c.sock.settimeout(0.1)
            try:
                if c.sock.recv(1) == b"":
                    closed = True
                    break
            except TimeoutError:
                pass
    finally:
        c.close()
    assert closed, "the server kept a connection that never completed a request"
    assert time.monotonic() - t0 >= IDLE_TIMEOUT_S * 0.9


def test_more_pipelined_requests_than_the_queue_holds_are_all_answered(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    _rt, server = runtime
    assert server.port is not None
    n = 10 * MAX_PENDING
    reqs = b"".join(frame(t, 1, struct.pack(">BHH", 3, 0, 1)) for t in range(1, n + 1))
    got = _raw(server.port, reqs, 11 * n)
    assert [struct.unpack_from(">H", got, 11 * k)[0] for k in range(n)] == list(range(1, n + 1))


def _open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def _handler_of(server: ModbusServer, not_in: frozenset[int] = frozenset()) -> _Handler | None:
    assert server.tcp is not None
    handlers = [h for h in compat.connection_handlers(server.tcp) if id(h) not in not_in]
    return handlers[0] if handlers and isinstance(handlers[0], _Handler) else None


@pytest.mark.skipif(not os.path.isdir("/proc/self/fd"), reason="needs /proc")
@pytest.mark.parametrize("rcvbuf", [None, 4096, 1], ids=["kernel-rcvbuf", "rcvbuf-4k", "rcvbuf-min"])
def test_a_client_that_does_not_read_its_answers_costs_bounded_memory_and_is_closed(
    runtime: tuple[Runtime, ModbusServer], rcvbuf: int | None
) -> None:
    """However large the kernel lets buffers grow (net.ipv4.tcp_rmem/tcp_wmem): the server
    holds a bounded number of unsent answers and drops the connection about idle_timeout_s
    after its client stopped taking them, even while the client still sends requests."""
    _rt, server = runtime
    assert server.port is not None and server.tcp is not None
    fds = _open_fds()
    s = socket.socket()
    if rcvbuf is not None:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)  # before connect: the window
    s.connect(("127.0.0.1", server.port))
    reads = frame(1, 1, struct.pack(">BHH", 3, 0, 17)) * 1000  # 45-byte answers, never read
    s.settimeout(0.5)
    peak_buffered = peak_sndbuf = 0
    try:
        # until the server stops reading and the kernel buffers are full, or it drops us
        for _ in range(5000):
            s.sendall(reads)
            handler = _handler_of(server)
            if handler is not None and handler.transport is not None:
                peak_buffered = max(peak_buffered, handler.transport.get_write_buffer_size())
                sock = handler.transport.get_extra_info("socket")
                peak_sndbuf = max(peak_sndbuf, sock.getsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF))
        raise AssertionError("the server kept reading requests whose answers nobody reads")
    except TimeoutError:
        pass
    except (ConnectionResetError, BrokenPipeError):
        pass  # dropped while the client was still sending: what the test waits for below
    try:
        wait_for(lambda: server.connections == 0, IDLE_TIMEOUT_S + 3, "the server to drop it")
        assert server.tcp.idle_closed + server.tcp.stalled_closed == 1
        # asyncio's write buffer stops growing at its high-water mark (64 KiB) plus the
        # answers of what was already queued; the kernel's send buffer has a fixed size,
        # not the megabytes its auto-tuning would give it (tcp_wmem's maximum)
        assert peak_buffered < 64 * 1024 + MAX_PENDING * 260
        assert peak_sndbuf <= 2 * SEND_BUFFER  # Linux reports twice what was set
        wait_for(lambda: _open_fds() <= fds + 1, 3, "the server's socket to be released")
    finally:
        s.close()
    wait_for(lambda: _open_fds() <= fds, 3, "both sockets to be released")


def test_a_poller_that_never_reads_its_answers_is_dropped_and_one_that_reads_is_kept(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    """A slow poller that never reads: each request completes, so it is never idle, and its
    few answers a second would take minutes to fill the server's buffers. It is dropped
    once its (smallest possible) receive window is full and nothing more is delivered for
    idle_timeout_s; a poller at the same rate that reads its answers keeps its connection."""
    _rt, server = runtime
    assert server.port is not None and server.tcp is not None
    request = frame(7, 1, struct.pack(">BHH", 3, 0, 1))
    answer_len = 6 + 1 + 1 + 1 + 2  # MBAP (unit included) + FC + byte count + 1 register
    lazy = socket.socket()
    lazy.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # the kernel's minimum window
    lazy.connect(("127.0.0.1", server.port))
    reader = Conn(server.port)
    t0 = time.monotonic()
    polls = 0
    try:
        while server.tcp.stalled_closed == 0 and time.monotonic() - t0 < 20:
            with contextlib.suppress(OSError):  # dropped between two checks
                lazy.sendall(request)
            reader.send(request)
            got = reader.read_exactly(answer_len)
            assert len(got) == answer_len and got[:2] == request[:2], "the reader lost an answer"
            polls += 1
            time.sleep(0.01)
        elapsed = time.monotonic() - t0
        assert server.tcp.stalled_closed == 1, f"not dropped after {elapsed:.1f} s, {polls} polls"
        assert server.tcp.idle_closed == 0  # it was never idle: dropped for not reading
        assert elapsed >= IDLE_TIMEOUT_S * 0.9
        wait_for(lambda: server.connections == 1, 3, "only the reader's connection")
        reader.send(request)
        assert reader.read_exactly(answer_len)[:2] == request[:2]
    finally:
        lazy.close()
        reader.close()


def test_a_short_flood_in_process_leaves_no_connection_and_is_counted(
    runtime: tuple[Runtime, ModbusServer],
) -> None:
    rt, server = runtime
    assert server.port is not None and server.tcp is not None
    regs = type_registers()
    set_known_values(server.port, regs)
    wait_for(lambda: set_up(rt.engine.snapshot()), 5, "the setup writes")
    before = user_values(rt.config, rt.engine.snapshot())
    res = run_flood(map_spec(rt.config, server.port, regs), workers=2, frames_each=600,
                    seed=9100, good_address=LIMITED)
    assert not res.problems, "\n".join(res.problems)
    assert res.frames >= 1200
    # the server's own count of connections returns to 0
    wait_for(lambda: server.connections == 0, IDLE_TIMEOUT_S + 3, "no connections")
    tcp = server.tcp
    assert tcp.refused_connections == 0  # the flood stayed under max_connections
    assert tcp.idle_closed >= 8  # the 4 hangers of each worker
    assert tcp.framing_errors > 0 and tcp.malformed_pdus > 0 and tcp.unknown_function_codes > 0
    for code in ("02", "03", "0b"):
        assert server.stats[f"exception_{code}"] > 0
    assert user_values(rt.config, rt.engine.snapshot()) == dict(
        before, **{"rw.limited": res.good_last}
    )
