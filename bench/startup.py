"""Start-up time: from starting `plc-runtime run` (the default project) to both its servers
accepting connections, against a bare asyncua + pymodbus server process started the same way.

    python -m bench.startup [--runs 5]

Goal: <= 3 s. The runtime reads asyncua's standard address space from its cache
(plc_runtime/comm/opcua/aspace.py); the first start on a machine builds that cache and is
reported on its own (``first_start_s``), in a cache folder of this benchmark's own.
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

import numpy as np

from plc_runtime.default_project import PROJECT_FILE

from .common import emit, machine


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def time_to_listen(cmd: list[str], ports: list[int], timeout: float = 60) -> float:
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
        return time.monotonic() - t0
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
                 "--data-dir", f"{tmp}/d{i}", "--modbus-port", str(mb), "--opcua-port", str(ua)],
                [mb, ua])
            if i < 0:
                first = t  # builds the address-space cache
                continue
            ours.append(t)
            mb, ua = free_port(), free_port()
            bare.append(time_to_listen([sys.executable, "-m", "bench.bare_servers", str(mb),
                                        str(ua)], [mb, ua]))
    o, b = float(np.median(ours)), float(np.median(bare))
    emit("start_to_both_servers_listening_s", runtime_median=round(o, 3),
         runtime_max=round(max(ours), 3), bare_median=round(b, 3), ratio=round(o / b, 3),
         first_start_s=round(first, 3), runs=args.runs, goal="runtime <= 3 s",
         **machine())
    return 0


if __name__ == "__main__":
    sys.exit(main())
