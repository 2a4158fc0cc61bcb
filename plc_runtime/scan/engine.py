"""The scan engine: cyclic tasks over the process image, IEC 61131 style.

One cycle of a task, at its deadline:

1. **latch**: apply every queued client write (all at once), act on command bits, and let
   the I/O driver advance the plant and copy sensor values into input tags;
2. **execute**: run the task's programs in order (if the task is in RUN);
3. **outputs**: a task in STOP or FAULT puts the tags its programs write to their safe
   values; then the I/O driver takes the outputs;
4. **publish**: diagnostics tags are updated and the image becomes the new snapshot;
5. **housekeeping**: the retentive memory commits what changed (or retries a failed commit)
   at its interval.

Deadlines are absolute (``start + n * interval`` in integer nanoseconds, never a relative
sleep) on an injected clock. Overrun policy per task: ``skip`` (default; the deadlines that
passed while a cycle ran late are skipped and counted) or ``catch_up`` (they run back to
back). A program that raises, outputs NaN/inf, or runs longer than ``watchdog_ms`` puts its
task into FAULT. The watchdog is checked when the program returns: Python cannot preempt a
running function, so a program that never returns is not stopped by it (the process split
of ``plc-runtime run`` lets the supervisor do that).
"""

from __future__ import annotations

import logging
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from math import isfinite

import numpy as np

from ..image.safestate import SafeState
from ..image.systags import STATE_FAULT, STATE_NAMES, STATE_RUN, STATE_STOP
from ..image.tags import (
    Handle,
    Layout,
    ProcessImage,
    Slot,
    Snapshot,
    WriteQueue,
    WriteTicket,
    validate_writes,
)
from ..io import IODriver
from ..program.api import Program, ScanContext
from ..project.binding import bind_driver, bind_task, check_safe_values
from ..project.loader import ConfigError, ConfigIssue, PlcConfig, TaskSpec
from .clock import Clock, VirtualClock
from .retain import RetainStore, RetentiveMemory
from .scanstats import DIAG_FIELDS, DiagWriter, ScanStats

log = logging.getLogger("plc_runtime.scan.engine")

@dataclass
class TaskRun:
    """The live state of one task."""

    spec: TaskSpec
    programs: list[Program]
    safe: SafeState  # its share of the PLC's safe state: the outputs it writes
    # (item getter of a float dtype group, indices, names) of the tags the task writes
    float_outputs: list[tuple[Callable[[int], float], list[int], list[str]]]
    state: int = STATE_RUN
    fault_reason: str = ""
    next_ns: int = 0
    last_ns: int | None = None
    cycle: int = 0
    first_scan: bool = True
    stats: ScanStats = field(default_factory=ScanStats)
    diag: DiagWriter | None = None
    h_state: Handle | None = None
    h_fault: Handle | None = None
    h_watchdog: Handle | None = None
    h_cmd_run: Handle | None = None
    h_cmd_stop: Handle | None = None


class ScanEngine:
    """Runs the tasks of a project on a clock. Only the engine's thread touches the image.

    Thread-safe doors for the outside: ``snapshot()``, ``submit()`` and ``command()``.
    """

    def __init__(
        self,
        config: PlcConfig,
        clock: Clock | None = None,
        driver: IODriver | None = None,
        image: ProcessImage | None = None,
        *,
        retain: bool = True,
        retain_in_background: bool | None = None,
        start_state: int = STATE_RUN,
    ) -> None:
        self.config = config
        self.clock: Clock = clock or VirtualClock()
        self.layout = image.layout if image is not None else Layout(config.tags)
        self.image = image or ProcessImage(self.layout)
        self.driver = driver or config.io.cls(config.io.params)
        self.writes = WriteQueue()
        self._latched: list[WriteTicket] = []  # taken at this cycle's latch, not yet published
        self.cycle = 0
        self.plc_state = start_state
        # extra doors: more write sources drained at each latch (e.g. a WriteInbox from a comm
        # process), and callbacks given each new snapshot (e.g. a shared-memory publisher)
        self.inbound: list[Callable[[], list[WriteTicket]]] = []
        self.publishers: list[Callable[[Snapshot], None]] = []
        self.plc_stats = ScanStats()
        self._plc_diag = self._diag_writer("plc")
        # retentive memory, set up at restore (None: retain off, or no tag is retained)
        self.retain: RetentiveMemory | None = None
        self._retain_wanted = retain and any(t.retain for t in config.tags)
        self._retain_bg = (
            not isinstance(self.clock, VirtualClock)
            if retain_in_background is None
            else retain_in_background
        )
        self._h_retain_error = self.image.handle("plc.retain_error", write=True)
        self._latest: Snapshot | None = None
        self.tasks: list[TaskRun] = []
        self._t0_ns = 0
        self._last_latch_ns: int | None = None
        self._started = False
        self._restored = False
        self._bind()

    # --- building ---

    def _bind(self) -> None:
        issues: list[ConfigIssue] = []
        all_written: set[str] = set()
        for tspec in self.config.tasks:
            programs, written = bind_task(self.config, tspec, self.image, issues)
            all_written.update(written)
            run = self._task_run(tspec, programs, written)
            run.state = self.plc_state
            if run.state != STATE_RUN:  # starting in STOP: outputs safe from the first image
                self._apply_safe(run)
            self.tasks.append(run)
        bind_driver(self.config, self.driver, self.image, issues)
        check_safe_values(self.config, self.layout.specs, all_written, issues)
        if issues:
            raise ConfigError(issues)
        if len(self.tasks) == 1:  # the PLC's statistics are its one task's: count once,
            self.plc_stats = self.tasks[0].stats  # and write both sets of tags in one go
            self.tasks[0].diag = self._diag_writer("plc", f"task.{self.tasks[0].spec.name}")
            self._plc_diag = DiagWriter({})

    def _task_run(
        self, tspec: TaskSpec, programs: list[Program], written: Mapping[str, Slot]
    ) -> TaskRun:
        safe = SafeState(self.layout, written)
        groups: dict[object, tuple[Callable[[int], float], list[int], list[str]]] = {}
        for s in written.values():
            if s.spec.type.is_float:
                # item access on the dtype group's memoryview gives Python floats
                get = self.image.view(s).data.__getitem__
                g = groups.setdefault(s.dtype, (get, [], []))
                g[1].append(s.index)
                g[2].append(s.spec.name)
        floats = list(groups.values())
        run = TaskRun(tspec, programs, safe, floats)
        prefix = f"task.{tspec.name}"
        run.diag = self._diag_writer(prefix)
        run.h_state = self.image.handle(f"{prefix}.state", write=True)
        run.h_fault = self.image.handle(f"{prefix}.fault", write=True)
        run.h_watchdog = self.image.handle(f"{prefix}.watchdog", write=True)
        run.h_cmd_run = self.image.handle(f"{prefix}.cmd_run", write=True)
        run.h_cmd_stop = self.image.handle(f"{prefix}.cmd_stop", write=True)
        return run

    # --- the doors ---

    def snapshot(self) -> Snapshot:
        """The image as the last completed cycle left it (before the first: initial values)."""
        snap = self._latest
        if snap is None:
            snap = self.image.freeze(cycle=0, t_s=0.0, wall_time=self.clock.wall_time())
        return snap

    def submit(
        self,
        writes: Mapping[str, object] | Iterable[tuple[str, object]],
        *,
        source: str = "client",
        allow_read_only: bool = False,
    ) -> WriteTicket:
        """Validate a whole request and queue it for the next latch; WriteRejected if bad."""
        ticket = validate_writes(
            self.layout, writes, source=source, allow_read_only=allow_read_only
        )
        self.writes.put(ticket)
        return ticket

    def command(self, what: str, task: str | None = None) -> WriteTicket:
        """'run', 'stop' or 'reset' the PLC, or 'run'/'stop' one task; acts at the next latch."""
        if task is None:
            if what not in ("run", "stop", "reset"):
                raise ValueError(f"unknown PLC command '{what}'; use run, stop or reset")
            return self.submit({f"plc.cmd_{what}": True}, source="command")
        if what not in ("run", "stop"):
            raise ValueError(f"unknown task command '{what}'; use run or stop")
        return self.submit({f"task.{task}.cmd_{what}": True}, source="command")

    # --- lifecycle ---

    def start(self) -> None:
        """Restore retained values and set the first deadlines. Called once."""
        if self._started:
            return
        self._started = True
        self._t0_ns = self.clock.now_ns()
        for run in self.tasks:
            run.next_ns = self._t0_ns
        self.restore()
        self._latest = self.image.freeze(cycle=0, t_s=0.0, wall_time=self.clock.wall_time())
        for publish in self.publishers:
            publish(self._latest)

    def restore(self) -> None:
        """Put the retained values (and the task states) into the image, once; ``start``
        does it if it was not done before. A process that publishes the image before its
        first deadline calls this first, so that no client ever reads the initial values of
        retained tags in place of the restored ones."""
        if self._restored:
            return
        self._restored = True
        self._restore_retain()
        for run in self.tasks:
            self._write_task_state(run)

    def close(self) -> None:
        """Clean stop: outputs to safe values, final retain commit, driver closed. Raises
        ``RetainNotSaved`` (naming the values) when the retained values cannot be committed."""
        for run in self.tasks:
            self._apply_safe(run)
        try:
            self.driver.write_outputs()
        finally:
            try:
                if self.retain is not None:
                    self.retain.close()
            finally:
                self.driver.close()

    def _restore_retain(self) -> None:
        if not self._retain_wanted:
            return
        project = self.config.project
        self.retain = RetentiveMemory(
            RetainStore(project.data_dir),
            self.image,
            project.retain_interval_ms * 1_000_000,
            self.clock.wall_time,
            background=self._retain_bg,
        )
        self.retain.restore()

    # --- running ---

    def next_due(self) -> TaskRun:
        if len(self.tasks) == 1:
            return self.tasks[0]
        return min(self.tasks, key=lambda r: (r.next_ns, r.spec.priority))

    def step(self) -> TaskRun:
        """Sleep to the earliest deadline and run that task's cycle."""
        if not self._started:
            self.start()
        run = self.next_due()
        self.clock.sleep_until_ns(run.next_ns)
        self._cycle(run)
        return run

    def run_until_ns(self, t_ns: int) -> None:
        if not self._started:
            self.start()
        while self.tasks and self.next_due().next_ns < t_ns:
            self.step()
        self.clock.sleep_until_ns(t_ns)

    def run_for(self, seconds: float) -> None:
        """Run every cycle due in the next ``seconds`` of engine time."""
        if not self._started:
            self.start()
        self.run_until_ns(self.clock.now_ns() + round(seconds * 1e9))

    @property
    def t0_ns(self) -> int:
        """The clock's time of the first deadlines (0 before ``start``)."""
        return self._t0_ns

    @property
    def time_s(self) -> float:
        return (self.clock.now_ns() - self._t0_ns) / 1e9

    def _cycle(self, run: TaskRun) -> None:
        deadline = run.next_ns
        start = self.clock.now_ns()
        self.cycle += 1
        run.cycle += 1
        # nominal time since the previous cycle; the first cycle gets one interval
        prev = run.last_ns if run.last_ns is not None else deadline - run.spec.interval_ns
        dt_s = (deadline - prev) / 1e9
        run.last_ns = deadline
        t_s = (deadline - self._t0_ns) / 1e9

        self._latch(deadline, t_s)
        if run.state == STATE_RUN:
            self._execute(run, ScanContext(run.spec.name, run.cycle, t_s, dt_s, run.first_scan))
        if run.state != STATE_RUN:
            self._apply_safe(run)
        try:
            self.driver.write_outputs()
        except Exception as exc:
            self._fault(run, f"I/O driver failed writing outputs: {exc!r}", exc)
        end = self.clock.now_ns()

        self._schedule(run, deadline, end)
        run.stats.record(end - start, start - deadline)
        if self.plc_stats is not run.stats:
            self.plc_stats.record(end - start, start - deadline)
        assert run.diag is not None
        run.diag.write(run.stats)
        if self.plc_stats is not run.stats:
            self._plc_diag.write(self.plc_stats)
        snap = self._latest = self.image.freeze(
            cycle=self.cycle,
            t_s=t_s,
            wall_time=self.clock.wall_time(),
            task=run.spec.name,
            faults=self.driver.faults(),
        )
        if self._latched:  # acknowledged once a published snapshot shows them
            latched, self._latched = self._latched, []
            for ticket in latched:
                ticket.mark_applied(self.cycle)
        for publish in self.publishers:
            publish(snap)
        self._housekeeping(end)

    def _latch(self, deadline: int, t_s: float) -> None:
        tickets = self.writes.drain()
        for source in self.inbound:
            tickets += source()
        if tickets:
            img = self.image
            for ticket in tickets:
                if not ticket.claim():
                    continue  # its door gave up waiting and refused it: never apply it
                for slot, value in ticket.items:
                    img.view(slot)[slot.index] = value
                self._latched.append(ticket)
            self._commands()
        dt_io = (deadline - self._last_latch_ns) / 1e9 if self._last_latch_ns is not None else 0.0
        self._last_latch_ns = deadline
        try:
            self.driver.read_inputs(t_s, dt_io)
        except Exception as exc:
            for run in self.tasks:
                self._fault(run, f"I/O driver failed reading inputs: {exc!r}", exc)

    def _execute(self, run: TaskRun, ctx: ScanContext) -> None:
        watchdog_ns = round(run.spec.watchdog_ms * 1e6)
        clock = self.clock
        for prog in run.programs:
            t0 = clock.now_ns()
            try:
                prog.scan(ctx)
            except Exception as exc:
                self._fault(run, f"program '{prog.name}' raised {type(exc).__name__}: {exc}", exc)
                return
            took = clock.now_ns() - t0
            if took > watchdog_ns:
                assert run.h_watchdog is not None
                run.h_watchdog.value = True
                self._fault(
                    run,
                    f"watchdog: program '{prog.name}' ran {took / 1e6:.1f} ms, "
                    f"longer than watchdog_ms = {run.spec.watchdog_ms:g}",
                )
                return
        for get, idx, names in run.float_outputs:
            # one C-level pass: a NaN or infinity makes the (float64) sum non-finite; a sum of
            # finite LREALs that overflows is told apart by the exact check below
            if not isfinite(sum(map(get, idx))):
                bad = [n for n, i in zip(names, idx, strict=True) if not isfinite(get(i))]
                if bad:
                    self._fault(run, f"non-finite output value in {', '.join(bad)}")
                    return
        run.first_scan = False

    def _schedule(self, run: TaskRun, deadline: int, end: int) -> None:
        period = run.spec.interval_ns
        nxt = deadline + period
        if end > nxt:
            run.stats.overruns += 1
            if self.plc_stats is not run.stats:
                self.plc_stats.overruns += 1
            if run.spec.overrun == "skip":
                missed = -(-(end - nxt) // period)
                run.stats.skipped += missed
                if self.plc_stats is not run.stats:
                    self.plc_stats.skipped += missed
                nxt += missed * period
        run.next_ns = nxt

    def _apply_safe(self, run: TaskRun) -> None:
        run.safe.apply(self.image)

    # --- states and commands ---

    def _fault(self, run: TaskRun, reason: str, exc: BaseException | None = None) -> None:
        if run.state == STATE_FAULT:
            return
        run.state = STATE_FAULT
        run.fault_reason = reason
        self._apply_safe(run)
        if exc is not None:
            tb = "".join(traceback.format_exception(exc))
            log.error("task '%s' -> FAULT: %s\n%s", run.spec.name, reason, tb.rstrip())
        else:
            log.error("task '%s' -> FAULT: %s", run.spec.name, reason)
        self._write_task_state(run)

    def _set_task_state(self, run: TaskRun, state: int) -> None:
        if run.state == state:
            return
        if state == STATE_RUN:
            run.first_scan = True
            run.fault_reason = ""
            assert run.h_watchdog is not None
            run.h_watchdog.value = False
        log.info("task '%s': %s -> %s", run.spec.name, STATE_NAMES[run.state], STATE_NAMES[state])
        run.state = state
        if state != STATE_RUN:
            self._apply_safe(run)
        self._write_task_state(run)

    def _write_task_state(self, run: TaskRun) -> None:
        assert run.h_state is not None and run.h_fault is not None
        run.h_state.value = run.state
        run.h_fault.value = run.state == STATE_FAULT
        self._write_plc_diag()

    def _commands(self) -> None:
        img = self.image
        if img.get("plc.cmd_stop"):
            img.set("plc.cmd_stop", False)
            self.plc_state = STATE_STOP
            for run in self.tasks:
                if run.state == STATE_RUN:
                    self._set_task_state(run, STATE_STOP)
            log.info("PLC -> STOP")
        if img.get("plc.cmd_run"):
            img.set("plc.cmd_run", False)
            self.plc_state = STATE_RUN
            for run in self.tasks:
                self._set_task_state(run, STATE_RUN)
            log.info("PLC -> RUN")
        if img.get("plc.cmd_reset"):
            img.set("plc.cmd_reset", False)
            for run in self.tasks:
                if run.state == STATE_FAULT and self.plc_state == STATE_RUN:
                    self._set_task_state(run, STATE_RUN)
        for run in self.tasks:
            assert run.h_cmd_run is not None and run.h_cmd_stop is not None
            if run.h_cmd_stop.value:
                run.h_cmd_stop.value = False
                self._set_task_state(run, STATE_STOP)
            if run.h_cmd_run.value:
                run.h_cmd_run.value = False
                if self.plc_state == STATE_RUN:
                    self._set_task_state(run, STATE_RUN)
                else:
                    log.warning("task '%s' stays in STOP: the PLC is in STOP", run.spec.name)

    @property
    def state(self) -> int:
        if any(r.state == STATE_FAULT for r in self.tasks):
            return STATE_FAULT
        return self.plc_state

    def task(self, name: str) -> TaskRun:
        for r in self.tasks:
            if r.spec.name == name:
                return r
        raise KeyError(name)

    def _write_plc_diag(self) -> None:
        """The PLC state and alarm bits (on changes; the statistics are written each cycle)."""
        img = self.image
        img.set("plc.state", self.state)
        img.set("plc.fault", self.state == STATE_FAULT)
        self._plc_diag.write(self.plc_stats)

    def _diag_writer(self, *prefixes: str) -> DiagWriter:
        groups: dict[np.dtype, tuple[np.ndarray, list[int], list[str]]] = {}
        for prefix in prefixes:
            for suffix, attr in DIAG_FIELDS:
                slot = self.layout.slot(f"{prefix}.{suffix}")
                g = groups.setdefault(slot.dtype, (self.image.view(slot), [], []))
                g[1].append(slot.index)
                g[2].append(attr)
        return DiagWriter(groups)

    # --- housekeeping ---

    def _housekeeping(self, now_ns: int) -> None:
        if self.retain is not None:
            self.retain.housekeeping(now_ns)
            self._h_retain_error.value = bool(self.retain.error)  # in the next snapshot
