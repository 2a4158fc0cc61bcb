"""Benchmark of the OPC UA server: publish cost, and what it does to the scan.

Run: ``python -m bench.opcua [--tags 1000] [--reps 40] [--seconds 10]``. Prints JSON lines:

* ``opcua_publish``: a scan changes ``--tags`` REAL tags; publishing that snapshot
  (``OpcuaServer.publish_now``: numpy diff, DataValues with source/server timestamps and
  status, for the changed diagnostics tags too) against a bare asyncua loop of
  ``server.write_attribute_value(nodeid, DataValue(Variant(v, Float)))`` over the same
  nodes, values precomputed; medians of ``--reps`` alternating runs, with no subscriber and
  with a client process monitoring all the tags. ``ratio`` = ours / bare (target <= 1.2).
* ``scan_lateness``: a 10 ms task on the real clock whose program changes 100 of 500 tags
  every 100 ms, alone ("bare", before and after) and with the OPC UA server on its own
  thread and loop while a client process connects, subscribes to all 500 tags at 100 ms and
  monitors them; wake-up lateness p50 / p99 / max over all cycles of ``--seconds``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

from asyncua import Client, ua

from plc_runtime.comm.opcua.server import OpcuaServer
from plc_runtime.program import FloatHandle, Program, ScanContext, TagBinder
from plc_runtime.project.loader import PlcConfig, loads, with_overrides
from plc_runtime.runner.runtime import CommThread
from plc_runtime.scan.clock import RealClock, VirtualClock
from plc_runtime.scan.engine import ScanEngine


class Churn(Program):
    """Changes ``changed`` of the ``b.t*`` tags every ``every`` scans (a moving window)."""

    @dataclass(frozen=True)
    class Params:
        tags: int = 500
        changed: int = 100
        every: int = 10

    params: Params

    def setup(self, io: TagBinder) -> None:
        self.h: list[FloatHandle] = [
            io.real(f"b.t{i}", write=True) for i in range(self.params.tags)
        ]
        self.pos = 0

    def scan(self, ctx: ScanContext) -> None:
        p = self.params
        if ctx.cycle % p.every:
            return
        for k in range(p.changed):
            h = self.h[(self.pos + k) % p.tags]
            h.value = (h.value + 1.0) % 1000.0
        self.pos = (self.pos + p.changed) % p.tags


def project(
    n: int, data_dir: Path, program: bool, changed: int = 100, every: int = 10
) -> PlcConfig:
    lines = [
        "project: {name: bench}",
        "tasks: [{name: main, interval_ms: 10, watchdog_ms: 1000"
        + (", programs: [churn]" if program else "")
        + "}]",
        "comm: {modbus: {enabled: false}, opcua: {endpoint: 'opc.tcp://127.0.0.1:0/plc'}}",
    ]
    if program:
        params = f"{{tags: {n}, changed: {changed}, every: {every}}}"
        churn = f"{{name: churn, class: 'bench.opcua:Churn', params: {params}}}"
        lines.append(f"programs: [{churn}]")
    lines.append("tags:")
    lines += [
        f"  - {{name: b.t{i}, type: REAL, unit: bar, range: [0, 1000], description: bench {i}}}"
        for i in range(n)
    ]
    return with_overrides(loads("\n".join(lines) + "\n"), data_dir=data_dir)


# --- the client process -------------------------------------------------------------------


def _client(url: str, nodeids: list[str], conn: Any) -> None:
    async def go() -> None:
        count = 0

        class Handler:
            def datachange_notification(self, node: Any, val: Any, data: Any) -> None:
                nonlocal count
                count += 1

        async with Client(url, timeout=30) as c:
            sub = await c.create_subscription(100, Handler())
            await sub.subscribe_data_change([c.get_node(n) for n in nodeids])
            conn.send("subscribed")
            while not conn.poll():
                await asyncio.sleep(0.05)
            conn.recv()
            conn.send(count)

    asyncio.run(go())


class ClientProc:
    def __init__(self, url: str, nodeids: list[str]) -> None:
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_client, args=(url, nodeids, child), daemon=True)
        self.proc.start()

    def wait_subscribed(self, timeout: float = 60.0) -> None:
        if not self.conn.poll(timeout):
            raise TimeoutError("the client did not subscribe")
        assert self.conn.recv() == "subscribed"

    def stop(self) -> int:
        self.conn.send("stop")
        count = int(self.conn.recv()) if self.conn.poll(30) else -1
        self.proc.join(10)
        if self.proc.is_alive():
            self.proc.terminate()
        return count


async def _wait(conn: Any, timeout: float = 60.0) -> None:
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout
    while not conn.poll():
        if loop.time() > end:
            raise TimeoutError("the client did not subscribe")
        await asyncio.sleep(0.02)
    assert conn.recv() == "subscribed"


# --- publish cost ---------------------------------------------------------------------------


async def publish_bench(n: int, reps: int, data_dir: Path) -> list[dict[str, Any]]:
    cfg = project(n, data_dir, program=True, changed=n, every=1)
    engine = ScanEngine(cfg, VirtualClock(), retain=False)
    engine.start()
    server = OpcuaServer(cfg, engine)
    await server.start()
    out = []
    try:
        assert server.server is not None
        names = [f"b.t{i}" for i in range(n)]
        nodeids = [ua.NodeId(x, server.ns) for x in names]
        for subscribers in (0, 1):
            client = None
            if subscribers:
                client = ClientProc(server.endpoint_url, [x.to_string() for x in nodeids])
                await _wait(client.conn)
            ours, bare, counts = [], [], []
            for rep in range(reps + 3):
                engine.step()  # the program changes all n tags (and the diagnostics change)
                t0 = time.perf_counter()
                changed = await server.publish_now()
                t1 = time.perf_counter()
                snap = engine.snapshot()
                values = [snap[x] + 0.5 for x in names]
                t2 = time.perf_counter()
                for nid, v in zip(nodeids, values, strict=True):
                    await server.server.write_attribute_value(
                        nid, ua.DataValue(ua.Variant(v, ua.VariantType.Float))
                    )
                t3 = time.perf_counter()
                if rep >= 3:
                    ours.append(t1 - t0)
                    bare.append(t3 - t2)
                    counts.append(changed)
                await asyncio.sleep(0.15 if subscribers else 0.01)  # notifications go out
            notes = client.stop() if client is not None else 0
            o, b = statistics.median(ours) * 1e3, statistics.median(bare) * 1e3
            out.append(
                {
                    "bench": "opcua_publish",
                    "tags": n,
                    "tags_published": int(statistics.median(counts)),
                    "monitoring_clients": subscribers,
                    "ours_ms": round(o, 3),
                    "bare_write_attribute_value_ms": round(b, 3),
                    "ratio": round(o / b, 3),
                    "reps": reps,
                    "notifications_received": notes,
                }
            )
    finally:
        await server.stop()
    return out


# --- scan lateness -------------------------------------------------------------------------


def _lateness(engine: ScanEngine, seconds: float) -> list[float]:
    engine.start()
    run = engine.tasks[0]
    end = engine.clock.now_ns() + round(seconds * 1e9)
    late: list[float] = []
    while engine.clock.now_ns() < end:
        engine.step()
        late.append(run.stats.late_ms)
    return late


def _summary(case: str, late: list[float], **extra: Any) -> dict[str, Any]:
    q = statistics.quantiles(late, n=100)
    return {
        "bench": "scan_lateness",
        "case": case,
        "cycles": len(late),
        "p50_ms": round(statistics.median(late), 3),
        "p99_ms": round(q[98], 3),
        "max_ms": round(max(late), 3),
        **extra,
    }


def lateness_bench(seconds: float, data_dir: Path, n: int = 500) -> list[dict[str, Any]]:
    out = []
    cfg = project(n, data_dir, program=True)
    engine = ScanEngine(cfg, RealClock(), retain=False)
    out.append(_summary("bare", _lateness(engine, seconds)))
    engine.close()

    engine = ScanEngine(cfg, RealClock(), retain=False)
    server = OpcuaServer(cfg, engine)  # its own thread and loop, as plc-runtime run does
    comm = CommThread([server])
    comm.start()
    try:
        # the client connects and subscribes while the scan is measured, so the burst of
        # creating 500 monitored items is in the figures too
        client = ClientProc(server.endpoint_url, [f"ns={server.ns};s=b.t{i}" for i in range(n)])
        late = _lateness(engine, seconds)
        in_window = client.conn.poll()
        client.wait_subscribed()
        notes = client.stop()
    finally:
        comm.stop()
        engine.close()
    out.append(
        _summary(
            f"opcua_own_thread_client_monitoring_{n}",
            late,
            notifications_received=notes,
            subscribed_during_run=in_window,
            published=server.publisher.published if server.publisher else 0,
        )
    )
    # the same bare run again: how much of a difference is the host's own noise
    engine = ScanEngine(cfg, RealClock(), retain=False)
    out.append(_summary("bare_again", _lateness(engine, seconds)))
    engine.close()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tags", type=int, default=1000)
    ap.add_argument("--reps", type=int, default=40)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--skip-lateness", action="store_true")
    args = ap.parse_args(argv)
    machine = {
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "loadavg_1m": round(os.getloadavg()[0], 2),
    }
    print(json.dumps({"bench": "machine", **machine, "uname": " ".join(platform.uname())}))
    with TemporaryDirectory() as tmp:
        for row in asyncio.run(publish_bench(args.tags, args.reps, Path(tmp))):
            print(json.dumps(row), flush=True)
        if not args.skip_lateness:
            for row in lateness_bench(args.seconds, Path(tmp)):
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
