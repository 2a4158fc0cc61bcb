"""The server side of the web HMI tests: the default project on a virtual clock, and a
running ``WebServer`` on 127.0.0.1 with a port the OS picks, in its own thread and loop
(``runtime.CommThread``, as in production).

The engine moves only when a test calls ``step`` (API tests), or, for the browser tests,
when ``pace()`` runs it in a thread of its own at about real time, so that a page sees the
plant move. Users: ``operator``/``engineer``/``viewer``, password ``PASSWORDS[user]``.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from plc_runtime.comm.passwords import hash_password
from plc_runtime.comm.web.server import WebServer
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import PlcConfig, UserSpec, load, with_overrides
from plc_runtime.runner.runtime import CommThread
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

PROJECT = PROJECT_FILE  # loaded in place: its programs/ is beside it
PASSWORDS = {"operator": "op-secret-1", "engineer": "eng-secret-2", "viewer": "view-secret-3"}
_HASHES = {u: hash_password(p) for u, p in PASSWORDS.items()}


def project(data_dir: Path, anonymous: str = "read") -> PlcConfig:
    cfg = with_overrides(load(PROJECT), data_dir=data_dir, web_port=0,
                         modbus_enabled=False, opcua_enabled=False)
    users = tuple(UserSpec(u, u, h) for u, h in _HASHES.items())
    return dataclasses.replace(
        cfg, opcua=dataclasses.replace(cfg.opcua, users=users, anonymous=anonymous)
    )


class RunningWeb:
    def __init__(self, cfg: PlcConfig) -> None:
        self.cfg = cfg
        self.clock = VirtualClock()
        self.engine = ScanEngine(cfg, self.clock, retain=False)
        self.engine.start()
        self.server = WebServer(cfg, self.engine)
        self.comm = CommThread([self.server])
        self._pacer: threading.Thread | None = None
        self._stop = threading.Event()

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.server.port}"

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.engine.step()

    def pace(self) -> None:
        """Run the engine in a thread at about real time until the server stops."""
        def run() -> None:
            while not self._stop.is_set():
                self.engine.run_for(0.02)
                time.sleep(0.02)

        self._pacer = threading.Thread(target=run, name="pacer", daemon=True)
        self._pacer.start()

    def close(self) -> None:
        self._stop.set()
        if self._pacer is not None:
            self._pacer.join(10)
        self.comm.stop()
        self.engine.close()


@contextmanager
def running(cfg: PlcConfig) -> Iterator[RunningWeb]:
    rw = RunningWeb(cfg)
    rw.comm.start()
    try:
        yield rw
    finally:
        rw.close()
