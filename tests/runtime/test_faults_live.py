"""Faults on a running runtime: a program that raises, runs too long, or outputs NaN puts its
task in FAULT with safe outputs and alarm tags, the servers keep answering, and a command
brings it back."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from plc_runtime.comm.modbus.tagclient import TagClient, TagClientError
from plc_runtime.image.systags import STATE_FAULT, STATE_RUN, STATE_STOP
from plc_runtime.project.loader import load
from plc_runtime.runner.split import HANG_MARGIN_S
from tests.runtime.support import RunningRuntime, wait_for

pytestmark = pytest.mark.slow

PROJECT = """
tasks:
  - {name: main, interval_ms: 10, watchdog_ms: 50, programs: [f]}
programs:
  - {name: f, class: "tests.programs_for_tests.engine_progs:Faulty"}
comm:
  opcua: {enabled: false}
tags:
  - {name: t.fail, type: INT, access: readwrite, range: [0, 3], modbus: {table: holding_register, address: 0}}
  - {name: t.out, type: REAL, safe: -1.0, modbus: {table: input_register, address: 0}}
  - {name: t.lamp, type: BOOL, safe: false, modbus: {table: discrete_input, address: 0}}
"""


@pytest.mark.parametrize(("mode", "alarm"), [(1, "task.main.fault"), (2, "task.main.fault"),
                                             (3, "task.main.watchdog")])
def test_fault_safe_outputs_servers_answer_command_recovers(tmp_path: Path, mode: int,
                                                             alarm: str) -> None:
    project = tmp_path / "p.yaml"
    project.write_text(PROJECT)
    cfg = load(project)
    rt = RunningRuntime(project, tmp_path / "data")
    try:
        rt.wait_ready()
        with TagClient(cfg, port=rt.port) as c:
            wait_for(lambda: c.read(["t.out"])["t.out"] == 42.0, 10, "the program running")
            c.write({"t.fail": mode})
            wait_for(lambda: c.read(["plc.state"])["plc.state"] == STATE_FAULT, 10, "FAULT")
            v = c.read(["t.out", "t.lamp", "task.main.state", "plc.fault", alarm])
            assert v == {"t.out": -1.0, "t.lamp": False, "task.main.state": STATE_FAULT,
                         "plc.fault": True, alarm: True}
            # the servers keep answering while the task is faulted
            c1 = c.read(["plc.cycle_count"])["plc.cycle_count"]
            wait_for(lambda: c.read(["plc.cycle_count"])["plc.cycle_count"] > c1 + 5, 5,
                     "cycles going on in FAULT")
            c.write({"t.fail": 0, "plc.cmd_reset": True})
            wait_for(lambda: c.read(["plc.state"])["plc.state"] == STATE_RUN, 10, "RUN")
            wait_for(lambda: c.read(["t.out"])["t.out"] == 42.0, 5, "outputs back")
            assert c.read(["task.main.fault", "task.main.watchdog"]) == {
                "task.main.fault": False, "task.main.watchdog": False}
        assert ("FAULT" in rt.log()) and ("boom" in rt.log() if mode == 1 else True)
    finally:
        assert rt.stop() == 0


def test_a_program_stuck_in_a_loop_is_killed_and_the_engine_restarts_in_stop(
    tmp_path: Path,
) -> None:
    """The in-engine watchdog cannot interrupt an endless loop; the supervisor sees no new
    scan for watchdog + interval + margin, kills the engine process, shows FAULT with safe
    outputs, and restarts the engine in STOP; plc.cmd_run brings it back."""
    project = tmp_path / "p.yaml"
    project.write_text(PROJECT.replace("range: [0, 3]", "range: [0, 4]"))
    cfg = load(project)
    limit = 0.050 + 0.010 + HANG_MARGIN_S  # watchdog_ms 50, interval_ms 10
    rt = RunningRuntime(project, tmp_path / "data")
    try:
        rt.wait_ready()
        with TagClient(cfg, port=rt.port) as c:
            wait_for(lambda: c.read(["t.out"])["t.out"] == 42.0, 10, "the program running")
            t0 = time.monotonic()
            # taken at a latch whose scan never ends, so never published: not acknowledged
            # (04 once the supervisor killed the engine that held it, or no answer at all)
            with pytest.raises(TagClientError, match=r"exception 04|no answer"):
                c.write({"t.fail": 4})
            wait_for(lambda: c.read(["plc.state"])["plc.state"] == STATE_FAULT, 15, "FAULT")
            assert time.monotonic() - t0 >= limit - 0.1  # not before the limit
            assert c.read(["t.out", "t.lamp", "plc.fault"]) == {
                "t.out": -1.0, "t.lamp": False, "plc.fault": True}
            wait_for(lambda: c.read(["plc.state"])["plc.state"] == STATE_STOP, 15,
                     "the engine restarted in STOP")
            assert c.read(["t.fail", "t.out"]) == {"t.fail": 0, "t.out": -1.0}
            c.write({"plc.cmd_run": True})
            wait_for(lambda: c.read(["plc.state"])["plc.state"] == STATE_RUN, 10, "RUN")
            wait_for(lambda: c.read(["t.out"])["t.out"] == 42.0, 5, "outputs back")
        assert "published no scan" in rt.log()
    finally:
        assert rt.stop() == 0
