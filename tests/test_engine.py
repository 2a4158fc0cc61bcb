"""The scan engine on the virtual clock: exact counts, overruns, FAULT and recovery."""

from __future__ import annotations

import itertools
import math

import pytest

from plc_runtime.image.systags import STATE_FAULT, STATE_RUN, STATE_STOP
from plc_runtime.project.loader import PlcConfig, loads
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine
from tests.programs_for_tests import engine_progs

PROGS = "tests.programs_for_tests.engine_progs"


def three_tasks() -> PlcConfig:
    return loads(f"""
tasks:
  - {{name: fast, interval_ms: 10, programs: [c10]}}
  - {{name: mid, interval_ms: 20, programs: [c20]}}
  - {{name: slow, interval_ms: 100, programs: [c100]}}
programs:
  - {{name: c10, class: "{PROGS}:Counter", params: {{count_tag: n10, time_tag: s10}}}}
  - {{name: c20, class: "{PROGS}:Counter", params: {{count_tag: n20, time_tag: s20}}}}
  - {{name: c100, class: "{PROGS}:Counter", params: {{count_tag: n100, time_tag: s100}}}}
tags:
  - {{name: n10, type: UDINT}}
  - {{name: n20, type: UDINT}}
  - {{name: n100, type: UDINT}}
  - {{name: s10, type: LREAL}}
  - {{name: s20, type: LREAL}}
  - {{name: s100, type: LREAL}}
""")


def test_exact_scan_counts_over_ten_virtual_seconds() -> None:
    eng = ScanEngine(three_tasks(), VirtualClock(), retain=False)
    eng.run_for(10.0)
    snap = eng.snapshot()
    # deadlines at 0, T, 2T, ... strictly before 10 s
    assert (snap["n10"], snap["n20"], snap["n100"]) == (1000, 500, 100)
    assert snap["task.fast.cycle_count"] == 1000
    assert snap["task.mid.cycle_count"] == 500
    assert snap["task.slow.cycle_count"] == 100
    assert snap["plc.cycle_count"] == 1600
    # programs got the nominal dt: 1000 cycles x 10 ms (the first one gets one interval)
    assert snap["s10"] == pytest.approx(10.0, abs=1e-9)
    assert snap["s100"] == pytest.approx(10.0, abs=1e-9)
    assert snap["plc.overruns"] == 0 and snap["plc.lateness_max_ms"] == 0.0
    assert eng.time_s == pytest.approx(10.0)
    # and again: the next 10 s continue the same grid
    eng.run_for(10.0)
    assert eng.snapshot()["n20"] == 1000


def busy_config(busy_ms: float, spike_ms: float, every: int, policy: str = "skip") -> PlcConfig:
    return loads(f"""
tasks:
  - {{name: main, interval_ms: 10, overrun: {policy}, watchdog_ms: 1000, programs: [c, b]}}
programs:
  - {{name: c, class: "{PROGS}:Counter", params: {{count_tag: n, time_tag: s}}}}
  - {{name: b, class: "{PROGS}:Busy", params: {{busy_ms: {busy_ms}, spike_ms: {spike_ms}, every: {every}}}}}
tags:
  - {{name: n, type: UDINT}}
  - {{name: s, type: LREAL}}
""")


def test_overrun_skip_and_count() -> None:
    clock = VirtualClock()
    engine_progs.CLOCK["clock"] = clock
    # 2 ms of work per scan, and every 10th scan 25 ms: that scan ends 15 ms after its next
    # deadline (deadlines d+10 and d+20 passed), so 2 deadlines are skipped.
    eng = ScanEngine(busy_config(2, 25, 10), clock, retain=False)
    eng.run_for(1.0)
    snap = eng.snapshot()
    # per 10 scans: 9 normal (10 ms each) + 1 spike occupying 30 ms of the grid = 120 ms
    # 1000 ms / 120 ms -> 8 full groups (960 ms, 80 scans) + scans at 960, 970, 980, 990
    assert snap["n"] == 84
    assert snap["task.main.overruns"] == 8
    assert snap["task.main.skipped"] == 16
    assert snap["task.main.scan_time_max_ms"] == pytest.approx(25.0)
    assert snap["task.main.scan_time_min_ms"] == pytest.approx(2.0)
    # dt after a skip covers the skipped deadlines: s = 10 ms x all deadlines run or skipped
    assert snap["s"] == pytest.approx((84 + 16) * 0.010)


def test_overrun_catch_up() -> None:
    clock = VirtualClock()
    engine_progs.CLOCK["clock"] = clock
    eng = ScanEngine(busy_config(2, 25, 10, "catch_up"), clock, retain=False)
    eng.run_for(1.0)
    snap = eng.snapshot()
    # nothing is skipped: every deadline before 1 s runs (some late)
    assert snap["task.main.skipped"] == 0
    assert snap["task.main.overruns"] >= 8
    assert snap["n"] >= 99
    late = eng.task("main").stats.late_max_ms
    assert late == pytest.approx(15.0)  # the scan after the spike starts 15 ms late


def fault_config() -> PlcConfig:
    return loads(f"""
tasks:
  - {{name: main, interval_ms: 10, programs: [f]}}
  - {{name: other, interval_ms: 10, programs: [c]}}
programs:
  - {{name: f, class: "{PROGS}:Faulty"}}
  - {{name: c, class: "{PROGS}:Counter", params: {{count_tag: n, time_tag: s}}}}
tags:
  - {{name: t.fail, type: INT, access: readwrite}}
  - {{name: t.out, type: REAL, safe: -1.0}}
  - {{name: t.lamp, type: BOOL, safe: false}}
  - {{name: n, type: UDINT}}
  - {{name: s, type: LREAL}}
""")


@pytest.mark.parametrize(("mode", "reason"), [(1, "raised RuntimeError: boom"),
                                              (2, "non-finite output value in t.out")])
def test_fault_safe_outputs_and_recovery(mode: int, reason: str,
                                         caplog: pytest.LogCaptureFixture) -> None:
    eng = ScanEngine(fault_config(), VirtualClock(), retain=False)
    eng.run_for(0.1)
    snap = eng.snapshot()
    assert (snap["t.out"], snap["t.lamp"]) == (42.0, True)
    eng.submit({"t.fail": mode})
    eng.run_for(0.1)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_FAULT and snap["task.main.fault"] is True
    assert snap["plc.state"] == STATE_FAULT and snap["plc.fault"] is True
    assert (snap["t.out"], snap["t.lamp"]) == (-1.0, False)  # declared safe values
    assert reason in eng.task("main").fault_reason
    # logged once, with the traceback for an exception
    faults = [r for r in caplog.records if "FAULT" in r.getMessage()]
    assert len(faults) == 1
    if mode == 1:
        assert "Traceback" in faults[0].getMessage()
    # the other task keeps running
    n_before = snap["n"]
    eng.run_for(0.1)
    assert eng.snapshot()["n"] == n_before + 10
    # still failing: a reset faults again at once; fixed: a reset returns it to RUN
    eng.submit({"t.fail": 0})
    eng.command("reset")
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_RUN and snap["plc.state"] == STATE_RUN
    assert snap["t.out"] == 42.0
    assert snap["plc.cmd_reset"] is False  # command bits reset themselves


def test_reset_by_writable_tag_and_stop_run() -> None:
    eng = ScanEngine(fault_config(), VirtualClock(), retain=False)
    eng.submit({"t.fail": 1})
    eng.run_for(0.05)
    assert eng.snapshot()["task.main.state"] == STATE_FAULT
    eng.submit({"t.fail": 0})
    eng.submit({"task.main.cmd_run": True}, source="modbus")  # a client writes the tag
    eng.run_for(0.05)
    assert eng.snapshot()["task.main.state"] == STATE_RUN
    eng.command("stop")
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["plc.state"] == STATE_STOP and snap["task.other.state"] == STATE_STOP
    assert snap["t.out"] == -1.0
    n = snap["n"]
    eng.run_for(0.05)
    assert eng.snapshot()["n"] == n  # programs do not run in STOP
    eng.command("run")
    eng.run_for(0.05)
    assert eng.snapshot()["plc.state"] == STATE_RUN and eng.snapshot()["n"] == n + 5


def test_watchdog_faults_a_long_program() -> None:
    clock = VirtualClock()
    engine_progs.CLOCK["clock"] = clock
    cfg = loads(f"""
tasks:
  - {{name: main, interval_ms: 10, watchdog_ms: 50, programs: [b]}}
programs:
  - {{name: b, class: "{PROGS}:Busy", params: {{busy_ms: 1, spike_ms: 60, every: 5}}}}
tags: []
""")
    eng = ScanEngine(cfg, clock, retain=False)
    eng.run_for(0.2)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_FAULT and snap["task.main.watchdog"] is True
    assert "ran 60.0 ms, longer than watchdog_ms = 50" in eng.task("main").fault_reason


def echo_config() -> PlcConfig:
    return loads(f"""
tasks:
  - {{name: main, interval_ms: 10, programs: [e]}}
programs:
  - {{name: e, class: "{PROGS}:Echo"}}
tags:
  - {{name: t.in, type: REAL, access: readwrite, range: [0, 100]}}
  - {{name: t.echo, type: REAL}}
  - {{name: t.n, type: INT, access: readwrite}}
""")


def test_first_scan_flag() -> None:
    cfg = three_tasks()
    eng = ScanEngine(cfg, VirtualClock(), retain=False)
    eng.run_for(0.1)
    prog = eng.task("fast").programs[0]
    assert isinstance(prog, engine_progs.Counter) and prog.first_scans == 1
    eng.command("stop")
    eng.run_for(0.02)
    eng.command("run")
    eng.run_for(0.02)
    assert prog.first_scans == 2


def test_dt_is_nan_free_and_time_monotonic() -> None:
    eng = ScanEngine(three_tasks(), VirtualClock(), retain=False)
    times = []
    for _ in range(50):
        eng.step()
        times.append(eng.snapshot().t_s)
    assert all(b >= a for a, b in itertools.pairwise(times))
    assert all(math.isfinite(t) for t in times)


def test_finite_lreal_outputs_near_the_limit_are_not_a_fault() -> None:
    """Two outputs of 1.5e308 (their sum overflows a float) are finite: no FAULT; an
    infinite one is."""
    cfg = loads(f"""
tasks:
  - {{name: main, interval_ms: 10, programs: [b]}}
programs:
  - {{name: b, class: "{PROGS}:BigLreals"}}
tags:
  - {{name: t.big, type: LREAL, access: readwrite}}
  - {{name: t.x, type: LREAL, safe: 0.0}}
  - {{name: t.y, type: LREAL, safe: 0.0}}
""")
    eng = ScanEngine(cfg, VirtualClock(), retain=False)
    eng.submit({"t.big": 1.5e308})
    eng.run_for(0.1)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_RUN
    assert (snap["t.x"], snap["t.y"]) == (1.5e308, 1.5e308)
    eng.image.set("t.big", math.inf)  # past the door (which refuses infinities): the program
    eng.run_for(0.02)
    snap = eng.snapshot()
    assert snap["task.main.state"] == STATE_FAULT
    assert eng.task("main").fault_reason == "non-finite output value in t.x, t.y"
    assert (snap["t.x"], snap["t.y"]) == (0.0, 0.0)


def test_an_engine_started_in_stop_shows_safe_outputs_from_its_first_image() -> None:
    """(The supervisor restarts a dead engine in STOP: clients must never see the outputs'
    initial values as if the program had written them.)"""
    eng = ScanEngine(fault_config(), VirtualClock(), retain=False, start_state=STATE_STOP)
    first = eng.snapshot()
    assert (first["t.out"], first["t.lamp"]) == (-1.0, False)  # declared safe values
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["plc.state"] == STATE_STOP and snap["n"] == 0  # no program ran
    assert (snap["t.out"], snap["t.lamp"]) == (-1.0, False)
    eng.submit({"plc.cmd_run": True})
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert snap["plc.state"] == STATE_RUN and (snap["t.out"], snap["t.lamp"]) == (42.0, True)
