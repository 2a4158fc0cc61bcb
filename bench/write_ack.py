"""Benchmark: write-to-acknowledgement latency over Modbus TCP at a 10 ms task.

Run from the repository root::

    python -m bench.write_ack                    # 6 rounds of 300 writes per side
    python -m bench.write_ack --rounds 4 --writes 500

A client writes ``spray.flow_sp`` (FC16, 2 registers at holding 0) one request at a time,
with a random pause of 0-10 ms between writes so that requests arrive at every phase of
the scan cycle, and times each request from send to answer:

* **runtime**: ``plc-runtime run`` (the process split, default project, 10 ms task, OPC UA
  off). The answer comes only once the engine has latched the write at the start of a
  cycle and published the snapshot that shows it, so it costs the wait for the next cycle
  (0-10 ms, 5 ms on average) plus the cycle itself, on top of the protocol round trip.
* **bare**: a plain ``pymodbus`` ``ModbusTcpServer`` over a ``SimDevice`` with the same two
  holding registers and no hook, which answers as soon as it stored the registers: the
  protocol round trip alone, what a fire-and-forget write costs.

Both servers run in their own processes and the same blocking socket client serves both;
rounds alternate between the sides (ABBA) and the figures are pooled over rounds, with the
median of each round given for the spread. Output: JSON lines.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import random
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from bench.common import emit, machine, pct
from plc_runtime.default_project import PROJECT_FILE

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def serve_bare(port: int) -> None:
    """Child: a bare pymodbus server with two holding registers at 0; until stdin closes."""
    from pymodbus.server import ModbusTcpServer
    from pymodbus.simulator import DataType, SimData, SimDevice

    async def main() -> None:
        device = SimDevice(id=1, simdata=[SimData(0, values=[0, 0], datatype=DataType.REGISTERS)])
        server = ModbusTcpServer(device, address=("127.0.0.1", port))
        await server.serve_forever(background=True)
        print("ready", flush=True)
        await asyncio.get_running_loop().run_in_executor(None, sys.stdin.read)
        await server.shutdown()

    asyncio.run(main())


@contextlib.contextmanager
def bare_server() -> Iterator[int]:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "bench.write_ack", "--bare", str(port)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert proc.stdout is not None
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError("the bare server did not start")
        yield port
    finally:
        with contextlib.suppress(BrokenPipeError):
            assert proc.stdin is not None
            proc.stdin.close()
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def runtime_server(folder: Path) -> Iterator[int]:
    text = PROJECT_FILE.read_text(encoding="utf-8").replace(  # written elsewhere
        "class: spray_cascade:", "class: plc_runtime.default_project.programs.spray_cascade:")
    project = folder / "project.yaml"
    project.write_text(text.replace("  opcua:\n", "  opcua:\n    enabled: false\n", 1))
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(project),
         "--data-dir", str(folder / "data"), "--modbus-port", str(port)],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, cwd=ROOT,
        start_new_session=True,
    )
    ready = threading.Event()

    def read() -> None:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "ready in" in line:
                ready.set()

    threading.Thread(target=read, daemon=True).start()
    try:
        if not ready.wait(60):
            raise RuntimeError("plc-runtime run did not start")
        yield port
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def write_loop(port: int, n: int, seed: int) -> list[float]:
    """``n`` FC16 writes of a REAL at holding 0, one at a time; each latency in ms."""
    rng = random.Random(seed)
    out: list[float] = []
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        for i in range(n):
            value = 4.0 + (i % 50) / 10.0  # inside flow_sp's range, changing every write
            body = struct.pack(">BHHB", 16, 0, 2, 4) + struct.pack(">f", value)
            frame = struct.pack(">HHHB", i & 0xFFFF, 0, len(body) + 1, 1) + body
            time.sleep(rng.uniform(0.0, 0.010))  # any phase of the scan cycle
            t0 = time.perf_counter()
            sock.sendall(frame)
            got = b""
            while len(got) < 12:
                chunk = sock.recv(12 - len(got))
                if not chunk:
                    raise ConnectionError("server closed the connection")
                got += chunk
            out.append((time.perf_counter() - t0) * 1000)
            if got[7] != 16:
                raise RuntimeError(f"write {i} refused: {got.hex()}")
    return out


def run(rounds: int, writes: int) -> None:
    emit("write_ack machine", **machine())
    samples: dict[str, list[float]] = {"runtime": [], "bare": []}
    medians: dict[str, list[float]] = {"runtime": [], "bare": []}
    with tempfile.TemporaryDirectory(prefix="bench-ack-") as tmp, \
            runtime_server(Path(tmp)) as rt_port, bare_server() as bare_port:
        ports = {"runtime": rt_port, "bare": bare_port}
        write_loop(rt_port, 50, 0)  # warm up both
        write_loop(bare_port, 50, 0)
        for r in range(rounds):
            order = ("runtime", "bare") if r % 2 == 0 else ("bare", "runtime")
            for side in order:
                lat = write_loop(ports[side], writes, seed=r)
                samples[side] += lat
                medians[side].append(round(float(np.median(lat)), 3))
    rt, bare = pct(samples["runtime"]), pct(samples["bare"])
    emit("Modbus FC16 write-to-ack latency, 10 ms task (ms)", runtime=rt, bare=bare,
         runtime_round_medians=medians["runtime"], bare_round_medians=medians["bare"],
         added_p50_ms=round(rt["p50"] - bare["p50"], 3),
         added_p99_ms=round(rt["p99"] - bare["p99"], 3))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--writes", type=int, default=300)
    ap.add_argument("--bare", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.bare is not None:
        serve_bare(args.bare)
        return 0
    run(args.rounds, args.writes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
