"""Benchmark: Modbus TCP FC3 reads of 125 registers per second, plc-runtime vs bare pymodbus,
and the scan's wake-up lateness while it is polled.

Run from the repository root::

    python -m bench.modbus                      # 1 and 4 clients, 6 rounds of 2 s per side
    python -m bench.modbus --clients 1 2 4 --seconds 10 --switch-interval 0.0005

Each side runs in its own process with nothing else in it:

* **runtime**: the default project (the spray cascade on the simulated plant, 10 ms task) plus 125
  holding registers of mixed types, run by ``plc_runtime.runner.runtime.Runtime`` on the real
  clock, its Modbus server in the comm thread, every read answered from the latest
  snapshot through the gate and the datastore hook;
* **bare**: a plain ``pymodbus`` ``ModbusTcpServer`` over a ``SimDevice`` with 125 holding
  registers and no hook: pymodbus as it ships. It is *not* an upper bound for our side: the
  runtime's server replaces pymodbus's request framer and its FC3/FC4 register encoder
  (``comm/modbus/tcp.py``, ``comm/modbus/image.py``: one snapshot's registers encoded once
  and sliced per request), so the two sides do different work per read.

Clients are separate processes running a minimal blocking socket loop (one request in
flight per client), so the client side costs little and is the same for both. The CPU
time each server process uses per read (psutil) is reported too: it is steadier than
reads per second on a shared machine, and the runtime's includes its scan. The runtime
process records each cycle's wake-up lateness (actual start minus deadline) itself, idle
and while being polled. Rounds alternate between the two sides (ABBA), and the figures are
medians over rounds, because a shared machine drifts. Output: one JSON line per figure,
with the ratio runtime / bare (goal >= 0.8).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import itertools
import json
import multiprocessing as mp
import os
import platform
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import yaml

from plc_runtime.default_project import PROJECT_FILE

ROOT = Path(__file__).resolve().parents[1]
BASE = 1000  # first holding register of the benchmark block (clear of the default project)
COUNT = 125
# 125 registers: 31 REAL (62), 15 DINT (30), 33 INT (33)
BLOCK = [("REAL", 2)] * 31 + [("DINT", 2)] * 15 + [("INT", 1)] * 33


def bench_project(folder: Path) -> Path:
    """The default project plus a 125-register holding block; Modbus on port 0, no OPC UA."""
    data = yaml.safe_load(PROJECT_FILE.read_text(encoding="utf-8"))
    for prog in data["programs"]:  # written elsewhere: name the program by its module path
        prog["class"] = "plc_runtime.default_project.programs." + prog["class"]
    address = BASE
    for i, (typ, n) in enumerate(BLOCK):
        data["tags"].append(
            {
                "name": f"bench.r{i:03d}",
                "type": typ,
                "access": "readwrite",
                "initial": i,
                "modbus": {"table": "holding_register", "address": address},
            }
        )
        address += n
    assert address - BASE == COUNT
    data.setdefault("comm", {}).setdefault("modbus", {})["port"] = 0
    data["comm"]["opcua"] = {"enabled": False}
    data["project"]["data_dir"] = str(folder / "plc-data")
    path = folder / "bench_modbus.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


# --- the two servers (child processes) ---------------------------------------------------


def serve_runtime(config: str, switch_interval: float | None) -> None:
    """Child: run the project; report lateness per phase named on stdin ('phase X', 'end')."""
    from plc_runtime.comm.modbus.server import ModbusServer
    from plc_runtime.project.loader import load
    from plc_runtime.runner.runtime import Runtime
    from plc_runtime.scan.clock import RealClock

    if switch_interval:
        sys.setswitchinterval(switch_interval)

    class RecordingClock(RealClock):
        def __init__(self) -> None:
            super().__init__()
            self.late_ns: list[int] = []

        def sleep_until_ns(self, deadline_ns: int) -> None:
            super().sleep_until_ns(deadline_ns)
            self.late_ns.append(time.monotonic_ns() - deadline_ns)

    clock = RecordingClock()
    rt = Runtime(load(config), clock)
    server = next(s for s in rt.servers if isinstance(s, ModbusServer))
    marks: list[tuple[str, int]] = []

    def control() -> None:
        while server.port is None:
            time.sleep(0.01)
        print(f"port {server.port}", flush=True)
        for line in sys.stdin:
            cmd, _, arg = line.strip().partition(" ")
            if cmd == "phase":
                marks.append((arg, len(clock.late_ns)))
            elif cmd == "end":
                break
        marks.append(("", len(clock.late_ns)))
        rt.stop()

    threading.Thread(target=control, daemon=True).start()
    rt.run()
    late = np.array(clock.late_ns, dtype=np.float64) / 1e6
    phases: dict[str, list[np.ndarray]] = {}
    for (name, lo), (_next, hi) in itertools.pairwise(marks):
        if name not in ("", "-"):
            phases.setdefault(name, []).append(late[lo:hi])
    for name, parts in phases.items():
        w = np.concatenate(parts)
        if len(w):
            stats = {
                "phase": name,
                "cycles": len(w),
                "p50_ms": round(float(np.percentile(w, 50)), 3),
                "p99_ms": round(float(np.percentile(w, 99)), 3),
                "max_ms": round(float(w.max()), 3),
            }
            print("stats " + json.dumps(stats), flush=True)
    snap = rt.engine.snapshot()
    print(
        "stats "
        + json.dumps(
            {
                "phase": "engine_tags",
                "plc.lateness_p99_ms": round(float(snap["plc.lateness_p99_ms"]), 3),
                "plc.lateness_max_ms": round(float(snap["plc.lateness_max_ms"]), 3),
                "plc.overruns": snap["plc.overruns"],
            }
        ),
        flush=True,
    )


def serve_bare() -> None:
    """Child: a bare pymodbus server with the same 125 holding registers."""
    from pymodbus.server import ModbusTcpServer
    from pymodbus.simulator import DataType, SimData, SimDevice

    async def main() -> None:
        device = SimDevice(
            id=1,
            simdata=(
                [SimData(0, values=[False], datatype=DataType.BITS)],
                [SimData(0, values=[False], datatype=DataType.BITS)],
                [SimData(BASE, values=list(range(COUNT)), datatype=DataType.REGISTERS)],
                [SimData(0, datatype=DataType.REGISTERS)],
            ),
        )
        server = ModbusTcpServer(device, address=("127.0.0.1", 0))
        await server.serve_forever(background=True)
        port = server.transport.sockets[0].getsockname()[1]  # type: ignore[attr-defined]
        print(f"port {port}", flush=True)
        await asyncio.get_running_loop().run_in_executor(None, sys.stdin.read)
        await server.shutdown()

    asyncio.run(main())


# --- clients ------------------------------------------------------------------------------


def client_loop(port: int, seconds: float, start_at: float) -> int:
    """Blocking FC3 reads of COUNT registers at BASE for ``seconds``; returns reads done."""
    frame = struct.pack(">HHHBBHH", 1, 0, 6, 1, 3, BASE, COUNT)
    want = 9 + 2 * COUNT
    with socket.create_connection(("127.0.0.1", port)) as sock:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        while time.time() < start_at:
            time.sleep(0.001)
        end = time.monotonic() + seconds
        n = 0
        while time.monotonic() < end:
            sock.sendall(frame)
            got = b""
            while len(got) < want:
                chunk = sock.recv(want - len(got))
                if not chunk:
                    raise ConnectionError("server closed the connection")
                got += chunk
            if got[7] != 3:
                raise RuntimeError(f"exception response {got.hex()}")
            n += 1
        return n


def measure(port: int, clients: int, seconds: float) -> float:
    """Total FC3 reads per second of ``clients`` client processes."""
    ctx = mp.get_context("spawn")
    start_at = time.time() + 1.0  # every client connected before the clock starts
    with ctx.Pool(clients) as pool:
        counts = pool.starmap(client_loop, [(port, seconds, start_at)] * clients)
    return sum(counts) / seconds


@contextlib.contextmanager
def child(*args: str) -> Any:
    proc = subprocess.Popen(
        [sys.executable, "-m", "bench.modbus", *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        assert proc.stdout is not None
        line = proc.stdout.readline()
        if not line.startswith("port "):
            raise RuntimeError(f"server child did not start: {line!r}")
        yield proc, int(line.split()[1])
    finally:
        if proc.poll() is None:
            with contextlib.suppress(BrokenPipeError):
                assert proc.stdin is not None
                proc.stdin.close()
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def send(proc: subprocess.Popen[str], line: str) -> None:
    assert proc.stdin is not None
    proc.stdin.write(line + "\n")
    proc.stdin.flush()


def run(
    clients_list: list[int], seconds: float, rounds: int, switch_interval: float | None
) -> None:
    machine = {
        "machine": platform.platform(),
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "loadavg_1min_at_start": round(os.getloadavg()[0], 2),
    }
    print(json.dumps({"bench": "modbus", **machine}), flush=True)
    si = ["--switch-interval", str(switch_interval)] if switch_interval else []
    reads: dict[tuple[str, int], list[float]] = {}
    cpu_us: dict[tuple[str, int], list[float]] = {}  # server CPU time per read
    with tempfile.TemporaryDirectory() as tmp:
        config = bench_project(Path(tmp))
        with (
            child("_bare") as (bare, bare_port),
            child("_runtime", str(config), *si) as (
                rt,
                rt_port,
            ),
        ):
            time.sleep(1.0)  # let the runtime settle
            send(rt, "phase idle")
            time.sleep(seconds)
            # interleaved rounds in ABBA order, so drifts of the machine hit both sides alike
            for c in clients_list:
                for r in range(rounds):
                    for side in ("bare", "runtime") if r % 2 == 0 else ("runtime", "bare"):
                        proc = psutil.Process(bare.pid if side == "bare" else rt.pid)
                        send(rt, "phase -" if side == "bare" else f"phase polled_{c}_clients")
                        cpu0 = sum(proc.cpu_times()[:2])
                        rps = measure(bare_port if side == "bare" else rt_port, c, seconds)
                        cpu = sum(proc.cpu_times()[:2]) - cpu0
                        reads.setdefault((side, c), []).append(rps)
                        cpu_us.setdefault((side, c), []).append(cpu / (rps * seconds) * 1e6)
            send(rt, "end")
            assert rt.stdout is not None
            stats = [json.loads(x[6:]) for x in rt.stdout if x.startswith("stats ")]
    for c in clients_list:
        rt_rps = float(np.median(reads[("runtime", c)]))
        bare_rps = float(np.median(reads[("bare", c)]))
        pairs = np.array(reads[("runtime", c)]) / np.array(reads[("bare", c)])
        print(
            json.dumps(
                {
                    "bench": "modbus_fc3_125_registers",
                    "clients": c,
                    "runtime_reads_per_s": round(rt_rps, 1),
                    "bare_pymodbus_reads_per_s": round(bare_rps, 1),
                    "ratio": round(rt_rps / bare_rps, 3),
                    "ratio_of_rounds_median": round(float(np.median(pairs)), 3),
                    "runtime_server_cpu_us_per_read": round(
                        float(np.median(cpu_us[("runtime", c)])), 1
                    ),
                    "bare_server_cpu_us_per_read": round(float(np.median(cpu_us[("bare", c)])), 1),
                    "goal": 0.8,
                    "rounds": rounds,
                    "seconds_each": seconds,
                    "runtime_rounds": [round(x) for x in reads[("runtime", c)]],
                    "bare_rounds": [round(x) for x in reads[("bare", c)]],
                }
            ),
            flush=True,
        )
    for s in stats:
        print(
            json.dumps(
                {
                    "bench": "modbus_scan_lateness",
                    "interval_ms": 10,
                    "switch_interval_s": switch_interval or sys.getswitchinterval(),
                    **s,
                }
            ),
            flush=True,
        )


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args and args[0] == "_bare":
        serve_bare()
        return 0
    if args and args[0] == "_runtime":
        p = argparse.ArgumentParser()
        p.add_argument("config")
        p.add_argument("--switch-interval", type=float)
        a = p.parse_args(args[1:])
        serve_runtime(a.config, a.switch_interval)
        return 0
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("--clients", type=int, nargs="+", default=[1, 4])
    p.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    p.add_argument("--rounds", type=int, default=6, help="interleaved rounds per side")
    p.add_argument(
        "--switch-interval", type=float, help="sys.setswitchinterval in the runtime process"
    )
    a = p.parse_args(args)
    run(a.clients, a.seconds, a.rounds, a.switch_interval)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
