"""Eight clients poll while the engine runs on the real clock, and nothing torn is read.

The pattern program writes a sequence number (the cycle) and eight REALs derived from it in
every scan; a client reads all of them in one request, so a value whose two registers come
from different scans, or a request mixing scans, shows as a mismatch with the sequence
number read alongside. A ninth connection writes a command that the program echoes, to
measure the scans from a client write to its effect.
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from modbus_support import (
    N_PATTERN,
    live_tags,
    load_project,
    pattern,
    regs_of,
    types_yaml,
    value_of,
)
from pymodbus.client import ModbusTcpClient

from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.image.tags import Layout, Snapshot, WriteTicket
from plc_runtime.runner.runtime import CommThread
from plc_runtime.scan.clock import RealClock
from plc_runtime.scan.engine import ScanEngine

pytestmark = [pytest.mark.timeout(60), pytest.mark.slow]

N_CLIENTS = 8
POLL_S = 2.0
READ_COUNT = 2 + 2 * N_PATTERN + 2  # seq, p0..p7, echo


class RecordingGateway:
    """The engine's doors, recording the published cycle at each accepted submit."""

    def __init__(self, engine: ScanEngine) -> None:
        self.engine = engine
        self.layout: Layout = engine.layout
        self.submits: list[tuple[int, WriteTicket]] = []

    def snapshot(self) -> Snapshot:
        return self.engine.snapshot()

    def submit(
        self,
        writes: Mapping[str, object] | Iterable[tuple[str, object]],
        *,
        source: str = "client",
        allow_read_only: bool = False,
    ) -> WriteTicket:
        cycle = self.engine.snapshot().cycle
        ticket = self.engine.submit(writes, source=source, allow_read_only=allow_read_only)
        self.submits.append((cycle, ticket))
        return ticket

    def command(self, what: str, task: str | None = None) -> WriteTicket:
        return self.engine.command(what, task)


@dataclass
class PollResult:
    reads: int = 0
    bad: list[str] = field(default_factory=list)
    seqs: list[int] = field(default_factory=list)


def expected_words(seq: int) -> list[int]:
    words: list[int] = []
    for v in pattern(seq).tolist():
        words += regs_of("f", v)
    return words


def poll(port: int, stop: threading.Event, out: PollResult) -> None:
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=3, retries=0)
    assert client.connect()
    try:
        last = -1
        while not stop.is_set():
            rr = client.read_input_registers(200, count=READ_COUNT, device_id=1)
            if rr.isError():
                out.bad.append(f"exception {rr}")
                continue
            regs = rr.registers
            seq = int(value_of("I", regs[0:2]))
            out.reads += 1
            out.seqs.append(seq)
            if regs[2 : 2 + 2 * N_PATTERN] != expected_words(seq):
                got = [value_of("f", regs[i : i + 2]) for i in range(2, 2 + 2 * N_PATTERN, 2)]
                out.bad.append(f"seq {seq}: {got} != {pattern(seq).tolist()}")
            if seq < last:
                out.bad.append(f"seq went back from {last} to {seq}")
            last = seq
    finally:
        client.close()


@dataclass
class WriteProbe:
    seen: dict[int, tuple[int, int]] = field(default_factory=dict)  # value -> (before, seen)
    errors: list[str] = field(default_factory=list)


def write_probe(port: int, stop: threading.Event, out: WriteProbe) -> None:
    client = ModbusTcpClient("127.0.0.1", port=port, timeout=3, retries=0)
    assert client.connect()
    try:
        value = 1000
        while not stop.is_set():
            value += 1
            before = client.read_input_registers(200, count=2, device_id=1)
            seq_before = int(value_of("I", before.registers))
            rr = client.write_registers(200, regs_of("i", value), device_id=1)
            if rr.isError():
                out.errors.append(f"write {value}: {rr}")
                return
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                r = client.read_input_registers(200, count=READ_COUNT, device_id=1)
                if value_of("i", r.registers[-2:]) == value:
                    out.seen[value] = (seq_before, int(value_of("I", r.registers[0:2])))
                    break
            else:
                out.errors.append(f"echo of {value} never seen")
                return
            time.sleep(0.05)
    finally:
        client.close()


def test_eight_clients_read_no_torn_or_mixed_scan(tmp_path: Path) -> None:
    cfg = load_project(
        types_yaml(
            programs="[{name: pattern, class: 'modbus_support:PatternProgram'}]",
            task_programs="[pattern]",
            extra_tags=live_tags(),
            interval_ms=5,
        ),
        tmp_path,
    )
    engine = ScanEngine(cfg, RealClock(), retain=False)
    gateway = RecordingGateway(engine)
    server = ModbusServer(cfg, gateway)
    stop_engine = threading.Event()

    def run_engine() -> None:
        while not stop_engine.is_set():
            engine.step()

    engine.start()
    engine_thread = threading.Thread(target=run_engine, name="engine", daemon=True)
    engine_thread.start()
    comm = CommThread([server])
    stop_clients = threading.Event()
    results = [PollResult() for _ in range(N_CLIENTS)]
    probe = WriteProbe()
    try:
        comm.start()
        assert server.port is not None
        deadline = time.monotonic() + 5
        while engine.snapshot().cycle == 0:  # before the first scan nothing is a pattern yet
            assert time.monotonic() < deadline
            time.sleep(0.001)
        threads = [
            threading.Thread(target=poll, args=(server.port, stop_clients, r), daemon=True)
            for r in results
        ]
        threads.append(
            threading.Thread(target=write_probe, args=(server.port, stop_clients, probe))
        )
        for t in threads:
            t.start()
        time.sleep(POLL_S)  # the load phase: real time on purpose
        stop_clients.set()
        for t in threads:
            t.join(10)
        assert not any(t.is_alive() for t in threads)
    finally:
        stop_clients.set()
        comm.stop()
        stop_engine.set()
        engine_thread.join(10)
        engine.close()

    for r in results:
        assert r.bad == []
        assert r.reads > 20
        assert r.seqs[-1] > r.seqs[0]  # the engine ran while they polled
    assert probe.errors == []
    assert len(probe.seen) >= 5
    total = sum(r.reads for r in results)
    assert server.stats["fc4"] >= total and server.stats["fc16"] == len(gateway.submits)
    assert not any(k.startswith("exception") for k in server.stats)
    distinct = len({s for r in results for s in r.seqs})
    assert distinct > 20, f"{total} reads saw only {distinct} scans"

    # scans from a client write to its effect, exactly, from the engine's own records:
    # the write is applied in the first cycle after the last one published when it came
    lat = [t.applied_cycle - cyc for cyc, t in gateway.submits if t.applied_cycle is not None]
    assert len(lat) == len(gateway.submits) >= 5
    assert set(lat) <= {1, 2}, lat
    applied = {int(v): t.applied_cycle for _c, t in gateway.submits for _s, v in t.items}
    for value, (seq_before, seq_seen) in probe.seen.items():
        # the client saw the echo in the scan the write was applied in, or later, never before
        assert seq_seen >= applied[value] > seq_before
    client_lat = np.array([seen - before for before, seen in probe.seen.values()])
    print(
        f"\n{N_CLIENTS} clients: {total} reads of {READ_COUNT} registers in {POLL_S} s, "
        f"{distinct} distinct scans, 0 torn; write->effect in cycles: engine "
        f"{dict(sorted(Counter(lat).items()))}, client-observed "
        f"{dict(sorted(Counter(client_lat.tolist()).items()))}"
    )
