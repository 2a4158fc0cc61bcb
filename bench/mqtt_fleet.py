"""Fleet benchmark (issue 17): N runtimes (``--in-process``, real time, the default project's
10 ms scans on the simulated plant) publish Sparkplug B to one local Mosquitto; a paho
subscriber on spBv1.0/# measures

* latency from the scan to the subscriber: receive time minus the DDATA's timestamp (the
  wall time at which the scan's snapshot was published), p50/p99/max;
* messages per second (DDATA received);
* broker CPU: Mosquitto's user+system time over the measured window, in % of one core.

    python -m bench.mqtt_fleet --robots 20 --seconds 10

Needs Debian's mosquitto. Every process it starts, it stops by its PID.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import paho.mqtt.client as mqtt
import yaml

from bench.common import emit, machine, pct
from plc_runtime.comm.mqtt.proto import Payload  # imported before the clock runs
from plc_runtime.default_project import PROJECT_FILE, portable_text

REPO = Path(__file__).resolve().parents[1]
PROJECT = PROJECT_FILE


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _project(tmp: Path, i: int, port: int, period_ms: int) -> Path:
    data = yaml.safe_load(portable_text(PROJECT))
    data["project"]["name"] = f"robot{i:02d}"
    data["project"]["data_dir"] = str(tmp / f"data{i}")
    comm = data.setdefault("comm", {})
    comm["modbus"] = {"enabled": False}
    comm["opcua"] = {"enabled": False}
    comm["mqtt"] = {"enabled": True, "broker": f"mqtt://127.0.0.1:{port}", "group_id": "fleet",
                    "publish_period_ms": period_ms}
    path = REPO / f".bench-mqtt-robot{i:02d}.yaml"  # beside the original: same program lookup
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--period-ms", type=int, default=10, help="publish_period_ms")
    args = ap.parse_args(argv)
    binary = shutil.which("mosquitto") or "/usr/sbin/mosquitto"
    tmp = Path(tempfile.mkdtemp(prefix="bench-mqtt-"))
    port = _free_port()
    (tmp / "m.conf").write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\n")
    broker = subprocess.Popen([binary, "-c", str(tmp / "m.conf")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    robots: list[subprocess.Popen[bytes]] = []
    paths: list[Path] = []
    lat_ms: list[float] = []
    count = [0]
    measuring = threading.Event()
    lock = threading.Lock()

    born: set[str] = set()
    subscribed = threading.Event()

    def on_message(_c: object, _u: object, m: mqtt.MQTTMessage) -> None:
        if "/NBIRTH/" in m.topic:
            with lock:
                born.add(m.topic)
        if not measuring.is_set() or "/DDATA/" not in m.topic:
            return
        now = time.time()
        ts = Payload.FromString(m.payload).timestamp
        with lock:
            lat_ms.append(now * 1000 - ts)
            count[0] += 1

    sub = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="bench-host")
    try:
        deadline = time.monotonic() + 10
        while True:  # until the broker listens
            try:
                socket.create_connection(("127.0.0.1", port), 0.5).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.05)
        sub.on_message = on_message
        sub.on_connect = lambda c, *_a: c.subscribe("spBv1.0/#")
        sub.on_subscribe = lambda *_a: subscribed.set()
        sub.connect("127.0.0.1", port)
        sub.loop_start()
        if not subscribed.wait(10):
            raise RuntimeError("the subscriber could not subscribe")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), *sys.path])}
        for i in range(args.robots):
            paths.append(_project(tmp, i, port, args.period_ms))
            robots.append(subprocess.Popen(
                [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(paths[-1]),
                 "--in-process", "--log-level", "WARNING"],
                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.monotonic() + 60 + 3 * args.robots
        while len(born) < args.robots and time.monotonic() < deadline:  # start-up
            time.sleep(0.2)
        if len(born) < args.robots:
            raise RuntimeError(f"only {len(born)} of {args.robots} robots were born")
        time.sleep(1.0)
        cpu0, t0 = _cpu_s(broker.pid), time.monotonic()
        measuring.set()
        time.sleep(args.seconds)
        measuring.clear()
        cpu1, t1 = _cpu_s(broker.pid), time.monotonic()
        alive = sum(r.poll() is None for r in robots)
        with lock:
            emit("mqtt_fleet", robots=args.robots, alive=alive, period_ms=args.period_ms,
                 seconds=round(t1 - t0, 2), latency_ms=pct(lat_ms),
                 msgs_per_s=round(count[0] / (t1 - t0), 1),
                 broker_cpu_pct=round(100 * (cpu1 - cpu0) / (t1 - t0), 1), **machine())
    finally:
        for r in robots:
            if r.poll() is None:
                os.kill(r.pid, signal.SIGTERM)
        for r in robots:
            try:
                r.wait(20)
            except subprocess.TimeoutExpired:
                os.kill(r.pid, signal.SIGKILL)
                r.wait(5)
        sub.loop_stop()
        if broker.poll() is None:
            os.kill(broker.pid, signal.SIGTERM)
            broker.wait(5)
        for p in paths:
            with contextlib.suppress(OSError):
                p.unlink()
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
