"""Benchmark of OPC UA HistoryRead: how long a long read holds the server's event loop.

Run: ``python -m bench.opcua_history [--values 5573] [--rounds 5]``. Prints JSON lines:

* ``history_read``: a client process reads ``--values`` raw values of one tag (asyncua's
  ``read_raw_history``, which follows the continuation points) from a server whose history
  holds them. A probe task on the server's loop wakes every 2 ms and notes the loop thread's
  CPU time (``busiest_cpu_ms``: the most CPU the loop spent between two turns of the probe,
  i.e. the longest stretch nothing else on the loop could run, the publisher included) and
  its wall-clock lateness (``lag_ms``). ``pages`` = answers of at most 500 values (what the
  server does); ``one_answer`` = the same server with the page size raised past the read
  (everything in one answer, as before pages), for comparison. Medians over ``--rounds``.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import statistics
import sys
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from asyncua import Client, ua

from plc_runtime.comm.opcua.history import PAGE_MAX
from plc_runtime.comm.opcua.server import OpcuaServer
from plc_runtime.project.loader import loads, with_overrides
from plc_runtime.runner.runtime import CommThread
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

from .common import emit, machine

PROJECT = """
project: {name: bench-history}
tasks: [{name: main, interval_ms: 10}]
comm: {modbus: {enabled: false}, opcua: {endpoint: 'opc.tcp://127.0.0.1:0/plc'}}
tags:
  - {name: h.value, type: REAL, unit: bar, range: [0, 10], history: true, description: h}
"""
T0 = datetime(2025, 12, 31, 23, 59, tzinfo=UTC)


def _client(url: str, nodeid: str, start: str, end: str, conn: Any) -> None:
    async def go() -> None:
        async with Client(url, timeout=60) as c:
            node = c.get_node(nodeid)
            conn.send("ready")
            while conn.recv() == "read":
                t = time.perf_counter()
                rows = await node.read_raw_history(
                    datetime.fromisoformat(start), datetime.fromisoformat(end), 0
                )
                conn.send((len(rows), time.perf_counter() - t))

    asyncio.run(go())


async def _probe(stop: asyncio.Event, out: dict[str, float]) -> None:
    loop = asyncio.get_running_loop()
    last_cpu, last_wall = time.thread_time(), loop.time()
    while not stop.is_set():
        await asyncio.sleep(0.002)
        cpu, wall = time.thread_time(), loop.time()
        out["cpu"] = max(out["cpu"], cpu - last_cpu)
        out["lag"] = max(out["lag"], wall - last_wall - 0.002)
        last_cpu, last_wall = cpu, wall


def run(values: int, rounds: int) -> None:
    with TemporaryDirectory() as tmp:
        cfg = with_overrides(loads(PROJECT), data_dir=Path(tmp))
        engine = ScanEngine(cfg, VirtualClock(), retain=False)
        engine.start()
        server = OpcuaServer(cfg, engine)
        comm = CommThread([server])
        comm.start()
        try:
            assert server.history is not None and server.plan is not None
            history, node = server.history, server.plan.tag_nodes["h.value"][0]

            async def fill() -> None:
                for i in range(values):
                    t = T0 + timedelta(milliseconds=i)
                    v = ua.Variant(float(i % 100), ua.VariantType.Float)
                    history.record(node, ua.DataValue(v, ua.StatusCode(0), t, t))
                await history.flush()

            asyncio.run_coroutine_threadsafe(fill(), comm.loop).result(60)
            end = T0 + timedelta(milliseconds=values - 1)
            ctx = mp.get_context("spawn")
            conn, child = ctx.Pipe()
            proc = ctx.Process(
                target=_client,
                args=(server.endpoint_url, f"ns={server.ns};s=h.value", T0.isoformat(),
                      end.isoformat(), child),
                daemon=True,
            )
            proc.start()
            assert conn.poll(60) and conn.recv() == "ready"
            service = server.server.iserver.history_service if server.server else None
            assert service is not None
            for label, page in (("pages", PAGE_MAX), ("one_answer", values + 1)):
                service.page_max = page
                cpu, lag, secs = [], [], []
                for _ in range(rounds):
                    out = {"cpu": 0.0, "lag": 0.0}
                    stop = asyncio.Event()
                    fut = asyncio.run_coroutine_threadsafe(_probe(stop, out), comm.loop)
                    time.sleep(0.1)
                    conn.send("read")
                    n, took = conn.recv()
                    assert n == values, n
                    comm.loop.call_soon_threadsafe(stop.set)
                    fut.result(10)
                    cpu.append(out["cpu"] * 1000)
                    lag.append(out["lag"] * 1000)
                    secs.append(took)
                emit(
                    "history_read",
                    variant=label,
                    values=values,
                    page=min(page, values),
                    busiest_cpu_ms={"median": round(statistics.median(cpu), 1),
                                    "min": round(min(cpu), 1), "max": round(max(cpu), 1)},
                    lag_ms={"median": round(statistics.median(lag), 1),
                            "min": round(min(lag), 1), "max": round(max(lag), 1)},
                    read_s={"median": round(statistics.median(secs), 3),
                            "min": round(min(secs), 3), "max": round(max(secs), 3)},
                    rounds=rounds,
                    **machine(),
                )
            conn.send("stop")
            proc.join(10)
            if proc.is_alive():
                proc.terminate()
        finally:
            comm.stop()
            engine.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--values", type=int, default=5573)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    run(args.values, args.rounds)
    return 0


if __name__ == "__main__":
    sys.exit(main())
