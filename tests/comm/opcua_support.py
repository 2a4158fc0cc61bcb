"""The server side of the OPC UA tests: the test project, a plant, and a running server.

The engine runs on a ``VirtualClock`` and only moves when a test calls ``step``, or when a
client write waits for it: a client's Write is answered only once the engine latched it, so
a helper thread (``latcher``) runs one cycle whenever a write waits in the engine's queue
(the test's own steps and the helper's are serialised). The OPC UA server runs on its own
thread and loop (``runtime.CommThread``, as in production) on 127.0.0.1 with a port the OS
picks. ``publish()`` runs one publish on the server's loop and returns once the snapshot is
in the address space, so a test needs no sleeps for reads.
"""

from __future__ import annotations

import asyncio
import dataclasses
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from plc_runtime.comm.opcua.server import OpcuaServer
from plc_runtime.image.tags import FloatHandle, ProcessImage
from plc_runtime.io import IODriver
from plc_runtime.project.loader import PlcConfig, UserSpec, load, with_overrides
from plc_runtime.runner.runtime import CommThread
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

PROJECT = Path(__file__).with_name("opcua_project.yaml")


def project(data_dir: Path, **opcua: Any) -> PlcConfig:
    """The test project with its data in ``data_dir``, a free port, and ``comm.opcua`` changes."""
    cfg = with_overrides(load(PROJECT), data_dir=data_dir, opcua_port=0)
    if opcua:
        if "users" in opcua:
            opcua["users"] = tuple(UserSpec(*u) for u in opcua["users"])
        if "security" in opcua:
            opcua["security"] = tuple(opcua["security"])
        cfg = dataclasses.replace(cfg, opcua=dataclasses.replace(cfg.opcua, **opcua))
    return cfg


class Plant(IODriver):
    """Writes ``pressure`` into sensor.pressure each latch; ``fault`` marks the sensor bad."""

    def __init__(self) -> None:
        super().__init__(None)
        self.pressure = 2.0
        self.fault = False

    def bind(self, image: ProcessImage) -> None:
        h = image.handle("sensor.pressure", write=True)
        assert isinstance(h, FloatHandle)
        self._p = h

    def read_inputs(self, t_s: float, dt_s: float) -> None:
        self._p.value = self.pressure

    def faults(self) -> frozenset[str]:
        return frozenset({"sensor.pressure"}) if self.fault else frozenset()


class RunningServer:
    """``native_io``: the project's own I/O driver (e.g. the sim plant) instead of ``Plant``."""

    def __init__(self, cfg: PlcConfig, native_io: bool = False) -> None:
        self.cfg = cfg
        self.clock = VirtualClock()
        self.plant = Plant()
        driver = None if native_io else self.plant
        self.engine = ScanEngine(cfg, self.clock, driver, retain=False)
        self.engine.start()
        self.server = OpcuaServer(cfg, self.engine)
        self.comm = CommThread([self.server])
        self.lock = threading.Lock()  # one engine cycle at a time (test or latcher)
        self.latches = 0  # cycles the latcher ran for waiting client writes
        self.latching = True  # False: waiting client writes stay waiting (a frozen engine)
        self._stop = threading.Event()
        self._latcher = threading.Thread(target=self._latch_waiting, daemon=True)

    def _latch_waiting(self) -> None:
        while not self._stop.wait(0.002):
            if self.latching and len(self.engine.writes):
                with self.lock:
                    self.engine.step()
                    self.latches += 1

    @property
    def url(self) -> str:
        return self.server.endpoint_url

    def nid(self, ident: str) -> str:
        return f"ns={self.server.ns};s={ident}"

    def step(self, n: int = 1) -> None:
        """Run ``n`` engine cycles, then publish the last one."""
        with self.lock:
            for _ in range(n):
                self.engine.step()
        self.publish()

    def publish(self) -> int:
        fut = asyncio.run_coroutine_threadsafe(self.server.publish_now(), self.comm.loop)
        return fut.result(10)

    @contextmanager
    def stepping(
        self, period_s: float = 0.001, on_step: Callable[[ScanEngine], None] | None = None
    ) -> Iterator[None]:
        """The engine steps by itself (one cycle each ``period_s`` of wall time) inside the
        block: for calls that answer only once the program acted on them. ``on_step`` is
        called after each cycle, in the stepping thread."""
        done = threading.Event()

        def loop() -> None:
            while not done.is_set():
                self.engine.step()
                if on_step is not None:
                    on_step(self.engine)
                time.sleep(period_s)

        t = threading.Thread(target=loop, name="engine-steps", daemon=True)
        t.start()
        try:
            yield
        finally:
            done.set()
            t.join(10)
        self.publish()

    def on_loop(self, coro: Any) -> Any:
        return asyncio.run_coroutine_threadsafe(coro, self.comm.loop).result(10)


@contextmanager
def running(cfg: PlcConfig, native_io: bool = False) -> Iterator[RunningServer]:
    rs = RunningServer(cfg, native_io)
    rs.comm.start()
    rs._latcher.start()
    try:
        yield rs
    finally:
        rs._stop.set()
        rs._latcher.join(5)
        rs.comm.stop()
        rs.engine.close()
