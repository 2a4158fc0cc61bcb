"""One safe state, declared on the tags: the engine (a task in STOP or FAULT, the PLC in
STOP) and the supervisor (the engine process killed) put the same outputs to the same
values; a safe value on a tag no program writes is refused."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from plc_runtime.image.safestate import SafeState
from plc_runtime.image.systags import STATE_FAULT, STATE_RUN, STATE_STOP
from plc_runtime.image.tags import Layout
from plc_runtime.project.loader import ConfigError, PlcConfig, loads, with_overrides
from plc_runtime.runner.shm import ShmSnapshots
from plc_runtime.runner.split import SplitRuntime
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

PROGS = "tests.programs_for_tests.engine_progs"
PROJECT = f"""
tasks:
  - {{name: main, interval_ms: 10, programs: [f]}}
  - {{name: other, interval_ms: 10, programs: [e, c]}}
programs:
  - {{name: f, class: "{PROGS}:Faulty"}}
  - {{name: e, class: "{PROGS}:Echo"}}
  - {{name: c, class: "{PROGS}:Counter", params: {{count_tag: n, time_tag: s}}}}
tags:
  - {{name: t.fail, type: INT, access: readwrite}}
  - {{name: t.out, type: REAL, safe: -1.0}}
  - {{name: t.lamp, type: BOOL, safe: false}}
  - {{name: t.in, type: REAL, access: readwrite, initial: 3.0}}
  - {{name: t.echo, type: REAL, safe: -2.5}}
  - {{name: n, type: UDINT}}
  - {{name: s, type: LREAL}}
"""
# the declared safe values, read off the tag list above
SAFE = {"t.out": -1.0, "t.lamp": False, "t.echo": -2.5}
MAIN_SAFE = {"t.out": -1.0, "t.lamp": False}  # the outputs task main writes
RUNNING = {"t.out": 42.0, "t.lamp": True, "t.echo": 3.0}  # what the programs write


def config() -> PlcConfig:
    return loads(PROJECT)


def outputs(snap: object) -> dict[str, object]:
    return {n: snap[n] for n in SAFE}  # type: ignore[index]


def test_the_safe_state_is_every_tag_that_declares_a_safe_value() -> None:
    layout = Layout(config().tags)
    assert dict((s.spec.name, v) for s, v in SafeState(layout).pairs) == SAFE
    assert SafeState(layout, ["t.out", "t.in", "n"]).names == ["t.out"]


def test_plc_stop_puts_the_whole_safe_state_and_run_gives_the_outputs_back() -> None:
    eng = ScanEngine(config(), VirtualClock(), retain=False)
    eng.run_for(0.05)
    assert outputs(eng.snapshot()) == RUNNING
    eng.command("stop")
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["plc.state"] == STATE_STOP
    assert outputs(snap) == SAFE
    eng.command("run")
    eng.run_for(0.05)
    assert outputs(eng.snapshot()) == RUNNING


def test_a_faulted_task_puts_its_own_outputs_to_safe_the_other_task_drives_on() -> None:
    eng = ScanEngine(config(), VirtualClock(), retain=False)
    eng.run_for(0.05)
    eng.submit({"t.fail": 1})
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_FAULT and snap["task.other.state"] == STATE_RUN
    assert outputs(snap) == {**MAIN_SAFE, "t.echo": 3.0}
    n = snap["n"]
    eng.run_for(0.05)
    assert eng.snapshot()["n"] == n + 5  # the other task still runs
    # and when the other task faults too, no task runs: the whole safe state
    eng.image.set("s", float("inf"))  # past the door; Counter adds dt to it: non-finite
    eng.run_for(0.02)
    snap = eng.snapshot()
    assert snap["task.other.state"] == STATE_FAULT
    assert outputs(snap) == SAFE


def test_a_safe_value_on_a_tag_no_program_writes_is_refused() -> None:
    text = PROJECT + "  - {name: t.spare, type: REAL, access: readwrite, safe: 1.0}\n"
    line = text.splitlines().index("  - {name: t.spare, type: REAL, access: readwrite, "
                                   "safe: 1.0}") + 1
    with pytest.raises(ConfigError) as info:
        ScanEngine(loads(text), VirtualClock(), retain=False)
    (issue,) = info.value.issues
    assert issue.line == line
    assert "tag 't.spare' declares a safe value but no program writes it" in issue.message


def wait_for(pred: Callable[[], bool], timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
def test_the_supervisor_shows_the_same_safe_state_after_sigkill_of_the_engine(
    tmp_path: Path,
) -> None:
    cfg = with_overrides(config(), data_dir=tmp_path, modbus_enabled=False,
                         opcua_enabled=False)
    rt = SplitRuntime(cfg, restart_backoff_s=0.5)
    th = threading.Thread(target=rt.run, kwargs={"duration_s": 60}, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.ready_at is not None, what="start")
        reader = ShmSnapshots(rt.layout, [t.name for t in cfg.tasks], name=rt.shm.name)
        wait_for(lambda: reader.latest()["n"] > 10, what="cycles")
        assert outputs(reader.latest()) == RUNNING
        pid = rt.pids["engine"]
        assert pid is not None and pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        wait_for(lambda: reader.latest()["plc.state"] == STATE_FAULT, what="FAULT")
        snap = reader.latest()
        assert outputs(snap) == SAFE  # every output of both tasks, as the engine's STOP
        assert snap["n"] > 10  # a tag without a safe value keeps its last value
        assert snap["t.in"] == 3.0
        reader.close()
    finally:
        rt.stop()
        th.join(30)
    assert not th.is_alive()
