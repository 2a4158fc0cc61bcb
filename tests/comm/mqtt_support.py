"""A real Mosquitto on 127.0.0.1 (started and stopped by the test) and a paho subscriber
that decodes with pysparkplug, independently of the code under test."""

from __future__ import annotations

import contextlib
import os
import queue
import shutil
import signal
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import paho.mqtt.client as mqtt
import pytest


def mosquitto_binary() -> str:
    for p in (shutil.which("mosquitto"), "/usr/sbin/mosquitto"):
        if p and os.access(p, os.X_OK):
            return p
    if os.environ.get("PLC_REQUIRE_MOSQUITTO"):
        pytest.fail("mosquitto is required (PLC_REQUIRE_MOSQUITTO) but not installed")
    pytest.skip("mosquitto is not installed (apt-get install mosquitto)")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Broker:
    port: int
    proc: subprocess.Popen[bytes]
    conf: Path
    log: Path

    @property
    def url(self) -> str:
        return f"mqtt://127.0.0.1:{self.port}"

    def kill(self) -> None:
        """SIGKILL the broker (an outage: no clean disconnects, no wills sent)."""
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait(5)

    def start_again(self) -> None:
        """A new broker on the same port (nothing kept: persistence is off)."""
        with self.log.open("ab") as log:
            self.proc = subprocess.Popen([mosquitto_binary(), "-c", str(self.conf)],
                                         stdout=log, stderr=subprocess.STDOUT)
        if not _wait_listening(self.port, self.proc):
            pytest.fail(f"mosquitto did not start again; log: {self.log.read_text()}")


@contextlib.contextmanager
def mosquitto(tmp: Path) -> Iterator[Broker]:
    binary = mosquitto_binary()
    for _attempt in range(5):  # the free port may be taken by someone else meanwhile
        port = free_port()
        conf = tmp / "mosquitto.conf"
        conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
        log = (tmp / "mosquitto.log").open("wb")
        proc = subprocess.Popen([binary, "-c", str(conf)], stdout=log, stderr=subprocess.STDOUT)
        if _wait_listening(port, proc):
            break
        _stop(proc)
    else:
        pytest.fail(f"mosquitto did not start; log: {(tmp / 'mosquitto.log').read_text()}")
    log.close()
    broker = Broker(port, proc, conf, tmp / "mosquitto.log")
    try:
        yield broker
    finally:
        _stop(broker.proc)


def _wait_listening(port: int, proc: subprocess.Popen[bytes]) -> bool:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
            return True
        time.sleep(0.05)
    return False


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGTERM)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(5)


class Subscriber:
    """A paho client on spBv1.0/#: ``get(kind)`` returns the next (topic, raw) of that kind
    (NBIRTH, DBIRTH, DDATA, NDEATH, ...), skipping others; ``publish`` sends a command."""

    def __init__(self, port: int) -> None:
        self.messages: queue.Queue[tuple[str, bytes]] = queue.Queue()
        self.client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id="test-host")
        subscribed = queue.Queue[bool]()
        self.client.on_connect = lambda c, *_a: c.subscribe("spBv1.0/#", qos=1)
        self.client.on_subscribe = lambda *_a: subscribed.put(True)
        self.client.on_message = lambda _c, _u, m: self.messages.put((m.topic, bytes(m.payload)))
        self.client.connect("127.0.0.1", port, keepalive=10)
        self.client.loop_start()
        subscribed.get(timeout=10)

    def get(self, kind: str, timeout: float = 10.0) -> tuple[str, bytes]:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {kind} within {timeout} s")
            try:
                topic, raw = self.messages.get(timeout=left)
            except queue.Empty:
                continue
            if topic.split("/")[2] == kind:
                return topic, raw

    def none_of(self, kind: str, within: float) -> None:
        """No message of ``kind`` arrives within ``within`` seconds."""
        try:
            topic, _raw = self.get(kind, within)
        except AssertionError:
            return
        raise AssertionError(f"unexpected {kind} on {topic}")

    def publish(self, topic: str, payload: bytes) -> None:
        self.client.publish(topic, payload, qos=0).wait_for_publish(5)

    def close(self) -> None:
        self.client.disconnect()
        self.client.loop_stop()
