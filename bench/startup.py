"""Start-up time: from starting `plc-runtime run` (the default project) to both its servers
accepting connections, against a bare asyncua + pymodbus server process started the same way.

    python -m bench.startup [--runs 5]

Goal: <= 3 s. The runtime reads asyncua's standard address space from its cache
(plc_runtime/comm/opcua/aspace.py); the first start on a machine builds that cache and is
reported on its own (``first_start_s``), in a cache folder of this benchmark's own.

Then the scan's timing after a start, in both modes (split, the default, and
``--in-process``): ``plc.lateness_max_ms``, ``plc.overruns`` and ``plc.skipped`` read over
Modbus 3 s after both servers listen. Goal: lateness max < 50 ms and 0 overruns (the first
deadline comes after the servers are up: ``plc_runtime.runner.lifecycle``).
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load

from .common import emit, machine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def time_to_listen(cmd: list[str], ports: list[int], timeout: float = 60,
                   then: Callable[[], None] | None = None) -> float:
    """Seconds from starting ``cmd`` until every port accepts; ``then`` runs after that,
    before the process is stopped."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        pending = set(ports)
        while pending:
            if proc.poll() is not None:
                raise RuntimeError(f"{cmd[:4]} exited with {proc.returncode}")
            if time.monotonic() - t0 > timeout:
                raise TimeoutError("not listening")
            for port in list(pending):
                with socket.socket() as s:
                    if s.connect_ex(("127.0.0.1", port)) == 0:
                        pending.discard(port)
            time.sleep(0.01)
        took = time.monotonic() - t0
        if then is not None:
            then()
        return took
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--config", default=str(PROJECT_FILE))
    args = ap.parse_args(argv)
    ours, bare = [], []
    first = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["PLC_RUNTIME_CACHE_DIR"] = f"{tmp}/cache"
        for i in range(-1, args.runs):
            mb, ua = free_port(), free_port()
            t = time_to_listen(
                [sys.executable, "-m", "plc_runtime.cli", "run", "--config", args.config,
                 "--data-dir", f"{tmp}/d{i}", "--modbus-port", str(mb), "--opcua-port", str(ua),
                 "--web-port", "0"],
                [mb, ua])
            if i < 0:
                first = t  # builds the address-space cache
                continue
            ours.append(t)
            mb, ua = free_port(), free_port()
            bare.append(time_to_listen([sys.executable, "-m", "bench.bare_servers", str(mb),
                                        str(ua)], [mb, ua]))
        for mode in ("split", "in-process"):
            timing_after_start(args.config, args.runs, mode, tmp)
    o, b = float(np.median(ours)), float(np.median(bare))
    emit("start_to_both_servers_listening_s", runtime_median=round(o, 3),
         runtime_max=round(max(ours), 3), bare_median=round(b, 3), ratio=round(o / b, 3),
         first_start_s=round(first, 3), runs=args.runs, goal="runtime <= 3 s",
         **machine())
    return 0


def timing_after_start(config: str, runs: int, mode: str, tmp: str) -> None:
    cfg = load(config)
    seen: list[dict[str, bool | int | float]] = []
    for i in range(runs):
        mb, ua = free_port(), free_port()

        def read(mb: int = mb) -> None:
            time.sleep(3.0)
            with TagClient(cfg, port=mb) as client:
                seen.append(client.read(["plc.lateness_max_ms", "plc.overruns", "plc.skipped"]))

        extra = ["--in-process"] if mode == "in-process" else []
        time_to_listen(
            [sys.executable, "-m", "plc_runtime.cli", "run", "--config", config, *extra,
             "--data-dir", f"{tmp}/{mode}{i}", "--modbus-port", str(mb), "--opcua-port", str(ua)],
            [mb, ua], then=read)
    late = [float(s["plc.lateness_max_ms"]) for s in seen]
    emit(f"scan_timing_3s_after_start_{mode.replace('-', '_')}",
         lateness_max_ms_median=round(float(np.median(late)), 2),
         lateness_max_ms_max=round(max(late), 2),
         overruns=[int(s["plc.overruns"]) for s in seen],
         skipped=[int(s["plc.skipped"]) for s in seen], runs=runs,
         goal="lateness max < 50 ms, 0 overruns", **machine())


if __name__ == "__main__":
    sys.exit(main())
