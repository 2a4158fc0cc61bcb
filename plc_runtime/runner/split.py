"""The process split: engine and comm servers in separate processes, under a supervisor.

``plc-runtime run`` uses it by default, so protocol load cannot steal scan time (the GIL
makes a thread no better than sharing the event loop). Measured on the 2-core machine with
asyncua 2.1: a 10 ms scan loop beside an asyncua server updating 100 of 500 variables every
100 ms, with a client monitoring all 500, woke late by p99 0.21-0.23 ms alone, 3.1 ms when
the server shared its event loop, 2.5-3.7 ms when the server had its own thread, and
0.23 ms when the server ran in its own process:

* the **engine process** runs the scan on the real clock, owns the I/O driver and the
  retain files, publishes each snapshot into shared memory (``shm.ShmSnapshots``, a
  seqlock) and drains client writes from a Unix socket (``writebus.WriteInbox``) at each
  input latch;
* the **comm process** runs the Modbus and OPC UA servers on an asyncio loop, reading
  snapshots from shared memory and sending validated writes over the socket, through a
  ``ShmGateway`` that has the same doors as the engine; the engine marks each write it
  took and published on a shared ``writebus.AckBoard``, which is what a client's OK waits
  for (``comm.ack``);
* the **supervisor** (the process you started) starts both, restarts a comm process that
  died while the scan keeps running, and if the engine process dies, publishes a FAULT
  snapshot (``plc.state`` = 2, the whole safe state of ``safestate``, every other tag at
  the engine's last value) so clients see it, then
  restarts the engine in STOP: an operator returns it to RUN with ``plc.cmd_run``. An
  engine that publishes no scan for ``hang_limit_s`` (a program stuck in an endless loop,
  which no in-process watchdog can interrupt) is killed and handled the same way.
"""

from __future__ import annotations

import array
import asyncio
import contextlib
import ctypes
import gc
import logging
import multiprocessing as mp
import os
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from multiprocessing.process import BaseProcess
from multiprocessing.queues import Queue as MPQueue
from multiprocessing.synchronize import Event as MPEvent
from pathlib import Path
from typing import Any

from ..comm import SERVERS, enabled_servers
from ..comm.listen import ListenError
from ..image.safestate import SafeState
from ..image.systags import STATE_FAULT, STATE_RUN, STATE_STOP
from ..image.tags import Layout, ProcessImage, Snapshot, WriteTicket, validate_writes
from ..project.loader import PlcConfig
from ..scan.clock import RealClock
from ..scan.engine import ScanEngine
from ..scan.retain import RetainNotSaved
from .lifecycle import started
from .runtime import stop_on_signals
from .shm import ShmSnapshots
from .writebus import AckBoard, WriteInbox, WriteOutbox

log = logging.getLogger("plc_runtime.runner.split")


def _die_with_parent(parent: int) -> None:
    """Ask Linux to send SIGTERM when the supervisor dies (even by SIGKILL), so no orphaned
    engine keeps the outputs or a comm process keeps the ports."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: the engine loop watches getppid() too
        pass
    if os.getppid() != parent:  # it died before prctl took effect
        os.kill(os.getpid(), signal.SIGTERM)


_MCL_CURRENT, _MCL_FUTURE = 1, 2  # <sys/mman.h> on Linux
HANG_MARGIN_S = 2.0  # see SplitRuntime.hang_limit_s
EXIT_RETAIN_NOT_SAVED = 3  # the engine process's exit code when its final retain commit failed


def _engine_priority() -> str:
    """Give the scan the CPU first: real-time FIFO scheduling where permitted (root or
    CAP_SYS_NICE, as a PLC runtime is usually run), else a higher nice level, else as is."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
        return "real-time (SCHED_FIFO 10)"
    except (AttributeError, OSError):
        pass
    try:
        os.nice(-10)
        return "nice -10"
    except OSError:
        return "normal (no permission to raise it)"


def _lock_memory() -> str:
    """Keep the engine's pages in RAM (``mlockall``), as real-time runtimes do: a page the
    kernel reclaimed would stall a scan on a fault. Needs CAP_IPC_LOCK or a large enough
    RLIMIT_MEMLOCK; without them the engine runs as before."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) == 0:
            return "locked in RAM"
        return f"not locked ({os.strerror(ctypes.get_errno())})"
    except (OSError, AttributeError) as exc:
        return f"not locked ({exc})"


def _child_setup(level: int, parent: int, on_term: Callable[[], None] | None = None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the supervisor's to handle
    if on_term is None:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    else:
        signal.signal(signal.SIGTERM, lambda _s, _f: on_term())
    _die_with_parent(parent)
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)-7s %(processName)s "
                        "%(name)s: %(message)s")
    for noisy in ("pymodbus", "asyncua"):
        logging.getLogger(noisy).setLevel(max(logging.WARNING, level))


def engine_main(config: PlcConfig, shm_name: str, inbox_path: str, stop: MPEvent,
                ready: MPQueue[Any], servers_up: MPEvent, start_state: int, level: int,
                parent: int) -> None:
    terminated = threading.Event()  # SIGTERM (also sent when the supervisor dies): clean stop
    _child_setup(level, parent, terminated.set)
    log.info("engine process priority: %s; memory %s", _engine_priority(), _lock_memory())
    eng = ScanEngine(config, RealClock(), start_state=start_state)
    shm = ShmSnapshots(eng.layout, [t.name for t in config.tasks], name=shm_name)
    board = AckBoard(_board_path(inbox_path))
    inbox = WriteInbox(inbox_path, eng.layout, board)
    eng.inbound.append(inbox.drain)
    eng.publishers.append(shm.publish)
    eng.publishers.append(inbox.acknowledge)  # after the snapshot is out: acknowledged
    # benchmarks ask for every cycle's wake-up lateness of the first task (ms, float64 file)
    lateness_log = os.environ.get("PLC_LATENESS_LOG")
    samples = array.array("d")
    first = eng.tasks[0] if eng.tasks else None
    code = 0

    def wait_for_servers() -> None:
        """The image is published: say so, then wait until the supervisor has seen the comm
        servers listen (at once after a restart of the engine alone)."""
        ready.put(("engine", os.getpid(), []))
        while not servers_up.wait(0.05):
            if stop.is_set() or terminated.is_set():
                return

    try:
        # restore, publish, wait for the servers, freeze the heap, first deadline now
        with started(eng, wait_for_servers):
            ready.put(("scan", os.getpid(), [eng.t0_ns]))
            while not (stop.is_set() or terminated.is_set()):
                run = eng.step()
                if not eng.cycle & 255 and os.getppid() != parent:
                    break  # the supervisor is gone (where PR_SET_PDEATHSIG is not available)
                if lateness_log and run is first:
                    samples.append(run.stats.late_ms)
    finally:
        try:
            eng.close()
        except RetainNotSaved:
            code = EXIT_RETAIN_NOT_SAVED  # close() logged which values
        finally:
            inbox.close()
            board.close()
            shm.close()
            if lateness_log:
                Path(lateness_log).write_bytes(samples.tobytes())
    if code:
        sys.exit(code)


def _board_path(inbox_path: str) -> str:
    return str(Path(inbox_path).with_suffix(".ack"))


class ShmGateway:
    """The engine's doors, seen from the comm process. ``submit`` must be called from the
    event loop the outbox belongs to; the ticket it returns is finished (applied, or lost
    when the engine went away) by that loop, and cancelled through the ack board."""

    def __init__(self, layout: Layout, snapshots: ShmSnapshots, outbox: WriteOutbox) -> None:
        self.layout = layout
        self._snapshots = snapshots
        self._outbox = outbox

    def snapshot(self) -> Snapshot:
        return self._snapshots.latest()

    def submit(self, writes: Mapping[str, object] | Iterable[tuple[str, object]], *,
               source: str = "client", allow_read_only: bool = False) -> WriteTicket:
        ticket = validate_writes(self.layout, writes, source=source,
                                 allow_read_only=allow_read_only)
        return self._outbox.send(source, ticket.items)

    def command(self, what: str, task: str | None = None) -> WriteTicket:
        name = f"plc.cmd_{what}" if task is None else f"task.{task}.cmd_{what}"
        if name not in self.layout:
            raise ValueError(f"unknown command '{what}'")
        return self.submit({name: True}, source="command")


def comm_main(config: PlcConfig, shm_name: str, inbox_path: str, stop: MPEvent,
              ready: MPQueue[Any], level: int, parent: int) -> None:
    _child_setup(level, parent)
    with contextlib.suppress(OSError):
        os.nice(5)  # under CPU contention the scan wins over the protocol servers
    layout = Layout(config.tags)
    snapshots = ShmSnapshots(layout, [t.name for t in config.tasks], name=shm_name)
    board = AckBoard(_board_path(inbox_path))
    outbox = WriteOutbox(inbox_path, board)
    gateway = ShmGateway(layout, snapshots, outbox)
    servers = enabled_servers(config, gateway)

    async def serve() -> bool:
        started = []
        try:
            # building asyncua's standard address space makes ~10^6 objects: without the
            # collector's passes over them it takes a quarter less time
            gc.disable()
            for server in servers:
                try:
                    await server.start()
                except ListenError as exc:  # the supervisor says it, in one line
                    ready.put(("failed", os.getpid(), str(exc)))
                    return False
                started.append(server)
            gc.collect()
            gc.freeze()
            gc.enable()
            ready.put(("comm", os.getpid(), [s.name for s in started]))
            while not stop.is_set():
                await asyncio.sleep(0.05)
            return True
        finally:
            for server in reversed(started):
                try:
                    await server.stop()
                except Exception as exc:
                    log.error("stopping %s failed: %r", server.name, exc)
            await outbox.close()

    try:
        listened = asyncio.run(serve())
    finally:
        board.close()
        snapshots.close()
    if not listened:
        sys.exit(1)


class SplitRuntime:
    """Supervisor of the engine and comm processes."""

    def __init__(self, config: PlcConfig, *, restart_backoff_s: float = 1.0) -> None:
        self.config = config
        self.layout = Layout(config.tags)
        self.restart_backoff_s = restart_backoff_s
        # fork: the children start with the modules the supervisor already imported (numpy,
        # asyncua, pymodbus), which halves the start-up time; it runs no threads yet
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        self.ctx: Any = mp.get_context(method)
        self.stop_event = threading.Event()
        self.engine_restarts = 0
        self.comm_restarts = 0
        self.engine_hangs = 0
        self._seen_seq = -1  # the snapshot sequence last seen changing, and when
        self._seen_at = 0.0
        # no new scan for this long means the engine is stuck (a program in an endless
        # loop, which the in-engine watchdog cannot interrupt): the longest a cycle may take,
        # the gap to the next one, and a margin for a stalled machine
        self.hang_limit_s = (
            max((t.watchdog_ms for t in config.tasks), default=0.0) / 1000.0
            + min((t.interval_ms for t in config.tasks), default=0.0) / 1000.0
            + HANG_MARGIN_S
        )
        self.safe_state = SafeState(self.layout)
        self.engine_proc: BaseProcess | None = None
        self.comm_proc: BaseProcess | None = None
        self.ready_at: float | None = None
        # CLOCK_MONOTONIC (one clock for every process): when the supervisor had seen the
        # comm servers listen, and the engine's first deadline (``lifecycle``)
        self.servers_up_ns: int | None = None
        self.first_deadline_ns: int | None = None

    def _server_names(self) -> list[str]:
        return [s for s in SERVERS if getattr(self.config, s).enabled]

    def _start_engine(self, start_state: int) -> BaseProcess:
        p = self.ctx.Process(
            target=engine_main, name="plc-engine",
            args=(self.config, self.shm.name, self.inbox_path, self._stop, self._ready,
                  self._servers_up, start_state, logging.getLogger().getEffectiveLevel(),
                  os.getpid()),
        )
        p.start()
        return p

    def _start_comm(self) -> BaseProcess:
        p = self.ctx.Process(
            target=comm_main, name="plc-comm",
            args=(self.config, self.shm.name, self.inbox_path, self._stop, self._ready,
                  logging.getLogger().getEffectiveLevel(), os.getpid()),
        )
        p.start()
        return p

    def publish_fault(self) -> None:
        """The engine is gone: show clients FAULT, with every output at its safe value (no
        task runs: the whole safe state, see ``safestate``)."""
        last = self.shm.latest()
        img = ProcessImage.from_snapshot(last)  # the engine's last values, not the initial
        self.safe_state.apply(img)
        img.set("plc.state", STATE_FAULT)
        img.set("plc.fault", True)
        for t in self.config.tasks:
            img.set(f"task.{t.name}.state", STATE_FAULT)
            img.set(f"task.{t.name}.fault", True)
        self.shm.publish(img.freeze(cycle=last.cycle + 1, t_s=last.t_s,
                                    wall_time=time.time(), task="", faults=last.faults))

    def _wait_ready(self, want: set[str], timeout_s: float = 60.0) -> None:
        end = time.monotonic() + timeout_s
        while want:
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"{', '.join(sorted(want))} did not start in {timeout_s} s")
            try:
                role, pid, info = self._ready.get(timeout=min(left, 0.2))
            except Exception:
                procs = {"engine": self.engine_proc, "scan": self.engine_proc,
                         "comm": self.comm_proc}
                for role_name in list(want):
                    p = procs[role_name]
                    if p is not None and p.exitcode is not None:
                        raise RuntimeError(f"the {role_name} process exited with code "
                                           f"{p.exitcode} while starting") from None
                continue
            if role == "failed":
                raise ListenError(info)
            want.discard(role)
            if role == "scan":  # the engine set its first deadline
                if self.first_deadline_ns is None:
                    self.first_deadline_ns = info[0]
                continue
            log.info("%s process %d ready%s", role, pid, f" ({', '.join(info)})" if info else "")

    def run(self, duration_s: float | None = None) -> None:
        self._stop: MPEvent = self.ctx.Event()
        self._servers_up: MPEvent = self.ctx.Event()  # the engine sets no deadline before it
        self._ready: MPQueue[Any] = self.ctx.Queue()
        self._tmp = tempfile.mkdtemp(prefix="plc-")  # short path: AF_UNIX limits it to 108
        self.inbox_path = str(Path(self._tmp) / "writes.sock")
        AckBoard.create(_board_path(self.inbox_path))
        self.shm = ShmSnapshots(self.layout, [t.name for t in self.config.tasks], create=True)
        self.shm.publish(ProcessImage(self.layout).freeze(wall_time=time.time()))
        t0 = time.monotonic()
        try:
            with stop_on_signals(self.stop_event):
                want = {"engine"}
                if self._server_names():  # first: the servers take longest to start
                    self.comm_proc = self._start_comm()
                    want.add("comm")
                self.engine_proc = self._start_engine(STATE_RUN)
                self._wait_ready(want)
                self.servers_up_ns = time.monotonic_ns()
                self._servers_up.set()
                self._wait_ready({"scan"})
                self.ready_at = time.monotonic() - t0
                log.info("running %s in 2 processes, ready in %.2f s", self.config.project.name,
                         self.ready_at)
                self._supervise(t0, duration_s)
        finally:
            self._shutdown()
        eng = self.engine_proc
        if eng is not None and eng.exitcode == EXIT_RETAIN_NOT_SAVED:
            raise RetainNotSaved({}, "the engine process could not commit them at its stop; "
                                 "its log above names them")

    def _engine_hung(self) -> bool:
        """True when the engine published no scan for ``hang_limit_s`` (checked twice, a
        moment apart, so that a supervisor waking from a stall of its own does not judge
        before the engine has had the CPU)."""
        seq, now = self.shm.seq, time.monotonic()
        if seq != self._seen_seq:
            self._seen_seq, self._seen_at = seq, now
            return False
        if now - self._seen_at < self.hang_limit_s:
            return False
        time.sleep(0.2)
        return self.shm.seq == seq

    def _watch_from_now(self) -> None:
        self._seen_seq, self._seen_at = self.shm.seq, time.monotonic()

    def _supervise(self, t0: float, duration_s: float | None) -> None:
        self._watch_from_now()
        while not self.stop_event.wait(0.05):
            if duration_s is not None and time.monotonic() - t0 >= duration_s:
                return
            eng = self.engine_proc
            if eng is not None and eng.is_alive() and self._engine_hung():
                log.error("engine process %s published no scan for %.1f s (a program stuck "
                          "in a loop the watchdog cannot interrupt?): killing it",
                          eng.pid, time.monotonic() - self._seen_at)
                self.engine_hangs += 1
                eng.kill()
                eng.join(5)
            if eng is not None and not eng.is_alive():
                log.error("engine process %s died (exit code %s): outputs to safe values, "
                          "FAULT shown to clients; restarting it in STOP", eng.pid, eng.exitcode)
                self.publish_fault()
                self.engine_restarts += 1
                if self.stop_event.wait(self.restart_backoff_s):
                    return
                self.engine_proc = self._start_engine(STATE_STOP)
                self._wait_ready({"engine"})
                self._watch_from_now()
            comm = self.comm_proc
            if comm is not None and not comm.is_alive():
                log.error("comm process %s died (exit code %s); restarting it, the scan goes on",
                          comm.pid, comm.exitcode)
                self.comm_restarts += 1
                if self.stop_event.wait(self.restart_backoff_s):
                    return
                self.comm_proc = self._start_comm()
                try:
                    self._wait_ready({"comm"})
                except ListenError as exc:  # taken meanwhile: the scan goes on, retry later
                    log.error("comm process could not restart: %s", exc)

    def _shutdown(self) -> None:
        if hasattr(self, "_stop"):
            self._stop.set()
        for p in (self.comm_proc, self.engine_proc):
            if p is None:
                continue
            p.join(15)
            if p.is_alive():
                log.error("%s did not stop in 15 s; killing it", p.name)
                p.kill()
                p.join(5)
        if hasattr(self, "shm"):
            self.shm.close()
            with contextlib.suppress(FileNotFoundError):
                self.shm.unlink()
        if hasattr(self, "_tmp"):
            shutil.rmtree(self._tmp, ignore_errors=True)
        log.info("stopped (engine restarts %d, of them %d after a hang; comm restarts %d)",
                 self.engine_restarts, self.engine_hangs, self.comm_restarts)

    def stop(self) -> None:
        self.stop_event.set()

    @property
    def pids(self) -> dict[str, int | None]:
        return {"engine": self.engine_proc.pid if self.engine_proc else None,
                "comm": self.comm_proc.pid if self.comm_proc else None}


__all__ = ["STATE_RUN", "STATE_STOP", "ShmGateway", "SplitRuntime"]
