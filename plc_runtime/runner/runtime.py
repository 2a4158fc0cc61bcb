"""Run a project for real: the engine on a clock, the I/O driver, and the comm servers.

In this in-process mode the engine runs in the calling thread (so signals reach it) and the
comm servers run on an asyncio event loop in a thread of their own; they meet only at the
engine's thread-safe doors (snapshot, submit, command).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import signal
import sys
import threading
import time
from collections.abc import Iterator
from types import FrameType

from ..comm import CommServer, enabled_servers
from ..project.loader import PlcConfig
from ..scan.clock import Clock, RealClock
from ..scan.engine import ScanEngine
from .lifecycle import started

log = logging.getLogger("plc_runtime.runner.runtime")


class ScaledClock:
    """Virtual time that runs ``speed`` times faster than real time (``--virtual --speed``)."""

    def __init__(self, speed: float) -> None:
        if speed <= 0:
            raise ValueError("speed must be > 0")
        self.speed = speed
        self._real0 = time.monotonic_ns()
        self._wall0 = time.time()

    def now_ns(self) -> int:
        return round((time.monotonic_ns() - self._real0) * self.speed)

    def sleep_until_ns(self, deadline_ns: int) -> None:
        remaining = (deadline_ns - self.now_ns()) / self.speed
        if remaining > 0:
            time.sleep(remaining / 1e9)

    def wall_time(self) -> float:
        return self._wall0 + self.now_ns() / 1e9


class CommThread:
    """An asyncio loop in its own thread running the comm servers."""

    def __init__(self, servers: list[CommServer]) -> None:
        self.servers = servers
        self.loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self.loop.run_forever, name="comm", daemon=True)
        self._started: list[CommServer] = []

    def start(self, timeout: float = 30.0) -> None:
        self._thread.start()
        fut = asyncio.run_coroutine_threadsafe(self._start_all(), self.loop)
        try:
            fut.result(timeout)
        except BaseException:
            self.stop()
            raise

    async def _start_all(self) -> None:
        for server in self.servers:
            await server.start()
            self._started.append(server)

    async def _stop_all(self) -> None:
        errors = []
        for server in reversed(self._started):  # only what started, in reverse order
            try:
                await server.stop()
            except Exception as exc:  # gather, keep stopping the others
                errors.append(exc)
                log.error("stopping %s failed: %r", server.name, exc)
        self._started.clear()

    def stop(self, timeout: float = 15.0) -> None:
        if self._thread.is_alive():
            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(self._stop_all(), self.loop).result(timeout)
            self.loop.call_soon_threadsafe(self.loop.stop)
            self._thread.join(timeout)
        if not self.loop.is_running():
            self.loop.close()


@contextlib.contextmanager
def stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """SIGINT and SIGTERM set ``stop`` while inside (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, _frame: FrameType | None) -> None:
        log.info("received %s, stopping", signal.Signals(signum).name)
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


@contextlib.contextmanager
def switch_interval(seconds: float) -> Iterator[None]:
    """``sys.setswitchinterval(seconds)`` while inside; the interval it replaced after."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(old)


def _nothing() -> None:
    """No servers to start."""


class Runtime:
    """Engine + I/O + comm servers, started and stopped together."""

    def __init__(self, config: PlcConfig, clock: Clock | None = None, *, comm: bool = True) -> None:
        self.config = config
        self.engine = ScanEngine(config, clock or RealClock())
        self.servers = enabled_servers(config, self.engine) if comm else []
        self.stop_event = threading.Event()

    def run(self, duration_s: float | None = None) -> None:
        """Run until ``duration_s`` of engine time passed, SIGINT/SIGTERM, or ``stop()``."""
        engine = self.engine
        comm = CommThread(self.servers) if self.servers else None
        # the servers share the GIL with the scan here: switch threads more often while
        # they run (a process-wide setting, given back when the run ends)
        scoped = switch_interval(0.0005) if comm is not None else contextlib.nullcontext()
        try:
            # restore, publish, start the servers, then the first deadline (``lifecycle``)
            with started(engine, comm.start if comm is not None else _nothing), scoped:
                log.info(
                    "running %s: %d task(s), %d tag(s)",
                    self.config.project.name,
                    len(engine.tasks),
                    len(engine.layout),
                )
                self._loop(engine, duration_s)
        finally:
            if comm is not None:
                comm.stop()
            engine.close()
            log.info("stopped after %d cycles", engine.cycle)

    def _loop(self, engine: ScanEngine, duration_s: float | None) -> None:
        with stop_on_signals(self.stop_event):
            end_ns = None if duration_s is None else engine.t0_ns + round(duration_s * 1e9)
            while not self.stop_event.is_set():
                if end_ns is not None and engine.next_due().next_ns >= end_ns:
                    engine.clock.sleep_until_ns(end_ns)
                    break
                engine.step()

    def stop(self) -> None:
        self.stop_event.set()
