"""Scan determinism under communication load: the runtime (engine and comm servers in
separate processes, as `plc-runtime run` runs them) at 10 ms and 2 ms while an OPC UA client
process monitors 500 tags at 100 ms and 4 Modbus client processes poll at 20 Hz, against a
bare sleep-to-deadline loop in its own process, alternating in rounds within one run.
Also prints the bare loop's lateness measured *during* the load (the machine's noise floor).

    python -m bench.load [--seconds 20] [--rounds 2] [--intervals 10 2]

Goal: runtime p99 <= 1.5x the bare loop, 0 overruns (2 ms: stretch goal).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.project.loader import load

from .common import emit, machine, pct
from .load_clients import bare_loop, modbus_poller, opcua_monitor

N_TAGS = 500


def bench_project(folder: Path, interval_ms: float) -> Path:
    lines = [
        "tasks:",
        f"  - {{name: main, interval_ms: {interval_ms}, watchdog_ms: 1000, programs: [pattern]}}",
        "programs:",
        f"  - {{name: pattern, class: 'bench.bench_programs:Pattern', "
        f"params: {{count: {N_TAGS}}}}}",
        "comm:",
        "  modbus: {max_connections: 32}",
        "tags:",
    ]
    for i in range(N_TAGS):
        lines.append(f"  - {{name: b.v{i:03d}, type: REAL, unit: bar, range: [-10, 600], "
                     f"modbus: {{table: input_register, address: {2 * i}}}}}")
    p = folder / f"load_{interval_ms}.yaml"
    p.write_text("\n".join(lines) + "\n")
    return p


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_loaded(project: Path, seconds: float, data: Path) -> dict[str, Any]:
    mb_port, ua_port = free_port(), free_port()
    data.mkdir(parents=True, exist_ok=True)
    log = data / "lateness.f64"
    env = dict(os.environ, PLC_LATENESS_LOG=str(log))
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(project),
         "--data-dir", str(data), "--modbus-port", str(mb_port), "--opcua-port", str(ua_port),
         "--web-port", "0", "--log-level", "WARNING"],
        env=env, stderr=subprocess.PIPE, text=True, start_new_session=True)
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    out = ctx.Queue()
    try:
        cfg = load(project)
        t_ready = wait_listening(mb_port, ua_port, proc)
        clients = [ctx.Process(target=modbus_poller, args=(mb_port, 250 * k, 20.0, stop, out))
                   for k in range(4)]
        clients.append(ctx.Process(target=opcua_monitor, args=(
            ua_port, [f"b.v{i:03d}" for i in range(N_TAGS)], 100.0, stop, out)))
        noise = ctx.Process(target=bare_loop, args=(0.010, seconds, out))
        for c in clients:
            c.start()
        noise.start()
        time.sleep(seconds)
        with TagClient(cfg, port=mb_port) as tc:
            diag = tc.read(["plc.overruns", "plc.cycle_count", "plc.lateness_max_ms"])
        stop.set()
        results = [out.get(timeout=60) for _ in range(len(clients) + 1)]
        for c in [*clients, noise]:
            c.join(30)
    finally:
        stop.set()
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    samples = np.frombuffer(log.read_bytes(), dtype=np.float64)
    return {"samples": samples[100:], "diag": diag, "clients": results, "ready_s": t_ready}


def wait_listening(mb_port: int, ua_port: int, proc: subprocess.Popen[str],
                   timeout: float = 60) -> float:
    import socket

    t0 = time.monotonic()
    pending = {mb_port, ua_port}
    while pending:
        if proc.poll() is not None:
            raise RuntimeError(f"runtime exited: {proc.stderr.read() if proc.stderr else ''}")
        if time.monotonic() - t0 > timeout:
            raise TimeoutError("servers did not start")
        for port in list(pending):
            with socket.socket() as s:
                s.settimeout(0.2)
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    pending.discard(port)
        time.sleep(0.05)
    return time.monotonic() - t0


def run_bare(interval_ms: float, seconds: float, realtime: bool = False) -> np.ndarray:
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    p = ctx.Process(target=bare_loop, args=(interval_ms / 1000, seconds, out, realtime))
    p.start()
    _, samples, _ = out.get(timeout=seconds + 60)
    p.join()
    return np.asarray(samples)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0, help="per side per round")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--intervals", type=float, nargs="+", default=[10.0, 2.0])
    args = ap.parse_args(argv)
    try:  # can this machine give a process SCHED_FIFO (the engine asks for it)?
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        rt_ok = True
    except (AttributeError, OSError):
        rt_ok = False
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for interval in args.intervals:
            project = bench_project(folder, interval)
            ours, bare, bare_rt, noise = [], [], [], []
            overruns = 0
            clients: list[Any] = []
            for r in range(args.rounds):
                res = run_loaded(project, args.seconds, folder / f"data{interval}_{r}")
                ours.append(res["samples"])
                overruns += int(res["diag"]["plc.overruns"])
                clients += res["clients"]
                noise += [np.asarray(c[1]) for c in res["clients"] if c[0] == "bare"]
                bare.append(run_bare(interval, args.seconds))
                if rt_ok:
                    bare_rt.append(run_bare(interval, args.seconds, realtime=True))
            o, b = pct(np.concatenate(ours)), pct(np.concatenate(bare))
            brt = pct(np.concatenate(bare_rt)) if bare_rt else {}
            nz = pct(np.concatenate(noise)) if noise else {}
            reads = sum(c[1] for c in clients if c[0] == "modbus")
            notes = sum(c[1] for c in clients if c[0] == "opcua")
            errors = [c[2] for c in clients if c[0] in ("modbus", "opcua") and c[2]]
            emit("scan_lateness_under_load_ms", interval_ms=interval, runtime=o, bare=b,
                 bare_realtime=brt, bare_during_load_10ms=nz,
                 ratio_p99=round(o["p99"] / b["p99"], 3),
                 ratio_p99_vs_realtime_bare=round(o["p99"] / brt["p99"], 3) if brt else None,
                 overruns=overruns, modbus_reads=reads, opcua_notifications=notes,
                 client_errors=errors[:5], load="OPC UA client monitoring 500 tags at 100 ms"
                 " + 4 Modbus clients polling 125 registers at 20 Hz",
                 goal="ratio_p99 <= 1.5, 0 overruns" + (" (stretch)" if interval < 10 else ""),
                 **machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
