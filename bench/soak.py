"""Soak: `plc-runtime run` for N minutes (default 10) while Modbus and OPC UA clients keep
connecting, reading, writing and disconnecting; memory (RSS) and open files of the
supervisor, engine and comm processes sampled every 10 s. A long benchmark, not a CI test.

    python -m bench.soak [--minutes 10]

Goal: RSS growth < 5 MB per process from the end of warm-up (first minute) to the end, and
no growth in open files.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from multiprocessing.synchronize import Event as MPEvent
from typing import Any

import psutil

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load

from .common import emit, machine
from .load import free_port, wait_listening


def churn_modbus(port: int, stop: MPEvent, out: Any) -> None:
    from pymodbus.client import ModbusTcpClient

    rng = random.Random(1)
    n = 0
    while not stop.is_set():
        c = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
        if c.connect():
            for _ in range(rng.randint(1, 20)):
                c.read_input_registers(0, count=10, device_id=1)
                c.write_registers(0, [0x4080, 0x0000], device_id=1)  # spray.flow_sp = 4.0
                n += 1
            c.close()
        time.sleep(rng.uniform(0, 0.1))
    out.put(n)


def churn_opcua(port: int, stop: MPEvent, out: Any) -> None:
    from asyncua import Client

    async def run() -> int:
        n = 0
        while not stop.is_set():
            try:
                async with Client(f"opc.tcp://127.0.0.1:{port}/plc", timeout=10) as c:
                    sub = await c.create_subscription(100, None)
                    await sub.subscribe_data_change([c.get_node("ns=2;s=spray.flow_pv")])
                    await asyncio.sleep(random.uniform(0.2, 1.0))
                    await c.get_node("ns=2;s=plc.cycle_count").read_value()
                    n += 1
            except Exception:
                await asyncio.sleep(0.5)
        return n

    out.put(asyncio.run(run()))


def sample(pids: dict[str, int]) -> dict[str, tuple[float, int]]:
    out = {}
    for role, pid in pids.items():
        p = psutil.Process(pid)
        out[role] = (p.memory_info().rss / 2**20, p.num_fds())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        mb, ua = free_port(), free_port()
        proc = subprocess.Popen(
            [sys.executable, "-m", "plc_runtime.cli", "run", "--data-dir", tmp,
             "--modbus-port", str(mb), "--opcua-port", str(ua), "--web-port", "0",
             "--log-level", "WARNING"],
            stderr=subprocess.DEVNULL, text=True, start_new_session=True)
        ctx = mp.get_context("spawn")
        stop = ctx.Event()
        out = ctx.Queue()
        try:
            wait_listening(mb, ua, proc)
            kids = psutil.Process(proc.pid).children()
            # the comm process runs niced (+5), the engine does not
            pids = {"supervisor": proc.pid}
            for k in kids:
                pids["comm" if k.nice() > 0 else "engine"] = k.pid
            clients = [ctx.Process(target=churn_modbus, args=(mb, stop, out)) for _ in range(2)]
            clients.append(ctx.Process(target=churn_opcua, args=(ua, stop, out)))
            for c in clients:
                c.start()
            t0 = time.monotonic()
            series = []
            while time.monotonic() - t0 < args.minutes * 60:
                time.sleep(10)
                series.append((time.monotonic() - t0, sample(pids)))
            stop.set()
            counts = [out.get(timeout=60) for _ in clients]
            for c in clients:
                c.join(30)
        finally:
            stop.set()
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
    warm = next((s for t, s in series if t >= 60), series[0][1])
    end = series[-1][1]
    growth = {r: round(end[r][0] - warm[r][0], 2) for r in end}
    fds = {r: (warm[r][1], end[r][1]) for r in end}
    emit("soak_memory_growth_mb", minutes=args.minutes, rss_growth_mb=growth,
         rss_end_mb={r: round(v[0], 1) for r, v in end.items()}, open_files_warm_end=fds,
         modbus_requests=counts[0] + counts[1], opcua_sessions=counts[2],
         goal="growth < 5 MB, open files stable", config=str(load(PROJECT_FILE).path),
         **machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
