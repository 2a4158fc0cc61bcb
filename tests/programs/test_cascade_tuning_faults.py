"""A failed tuning of the pressure PID stops spraying, and automatic resumes bumpless
(issue 19, point 2).

The default project runs the PIDCompact with ActivateRecoverMode FALSE, so a tuning that
fails leaves it inactive with output 0 (pump off). The cascade treats that as a trip:
sections closed, ``spray.spraying`` FALSE, ``alarm.pressure_loop``; no pressure-low or
flow-deviation alarm follows. SetMode(3) resumes from the pump at 0 through the integral,
not with a P-kick. Expected values come from the project's parameters, not from runs.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from plc_runtime.blocks.pid_params import ERR_PRETUNE_TOO_CLOSE
from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.testing import PlcHarness

Cascade = Callable[..., PlcHarness]
SECTIONS = ("spray.section_1", "spray.section_2", "spray.section_3")


def params(plc: PlcHarness) -> SprayCascade.Params:
    prog = plc.engine.tasks[0].programs[0]
    assert isinstance(prog, SprayCascade)
    return prog.params


def mode(plc: PlcHarness, m: int) -> None:
    plc.write_many({"pid.pressure.Mode": m, "pid.pressure.ModeActivate": True})


def failed_pretuning(cascade: Cascade) -> PlcHarness:
    plc = cascade()
    plc.run_for(4.0)  # steady: 2.08 bar
    p = params(plc).pressure_pid
    # pretuning needs the PV 30 % of the PV range (-1..11 bar: 3.6 bar) from the setpoint
    assert abs(plc.read("spray.pressure_sp") - plc.read("spray.pressure_pv")) < (
        p.PretuneMinDistance * (p.InputUpperLimit - p.InputLowerLimit)
    )
    mode(plc, 1)
    plc.run_for(0.2)
    assert plc.read("pid.pressure.State") == 1 and plc.read("spray.spraying")
    plc.run_for(0.5)  # 10 noise samples of 40 ms, then the test
    return plc


def test_a_failed_pretuning_stops_spraying_with_a_clear_alarm(cascade: Cascade) -> None:
    plc = failed_pretuning(cascade)
    assert plc.read("pid.pressure.State") == 0
    assert plc.read("pid.pressure.ErrorBits") & ERR_PRETUNE_TOO_CLOSE
    assert plc.read("pid.pressure.SUT_State") == 1  # failed
    assert plc.read("spray.pump_speed") == 0.0
    assert not plc.read("spray.spraying") and not any(plc.read(s) for s in SECTIONS)
    assert plc.read("alarm.pressure_loop") and plc.read("alarm.active")
    plc.run_for(3.0)  # more than the 2 s delays of the process alarms
    assert plc.read("sim.flow_true") < 0.01
    assert not plc.read("alarm.pressure_low") and not plc.read("alarm.flow_deviation")
    assert plc.read("alarm.pressure_loop")


def test_set_mode_3_after_it_resumes_bumpless_from_the_pump_at_zero(cascade: Cascade) -> None:
    plc = failed_pretuning(cascade)
    plc.run_for(2.0)
    p = params(plc)
    gain, ti = p.pressure_pid.Gain, p.pressure_pid.Ti
    h = p.pressure_every * 0.01  # s between two calls of the PID
    p_sp = plc.read("spray.pressure_sp")
    mode(plc, 3)
    rec = plc.record(["spray.pump_speed", "spray.pressure_pv", "pid.pressure.State"], 3.0)
    u = rec["spray.pump_speed"]
    assert rec["pid.pressure.State"][-1] == 3
    # the first call in automatic holds the output the block had (0); the next ones move
    # it by the integral, Gain * h / Ti * error, with the pressure still near 0. A fresh
    # start would jump to the P part, Gain * error = 31 %.
    steps = np.unique(u[: round(0.3 / 0.01)])
    kick = gain * p_sp
    integral_step = gain * h / ti * p_sp
    assert steps[0] == 0.0
    assert steps[1] == pytest.approx(integral_step, rel=0.05)
    assert np.all(np.diff(steps) <= 1.05 * integral_step) and steps[1] < kick / 4
    assert plc.read("spray.spraying") and not plc.read("alarm.pressure_loop")
    assert not plc.read("alarm.active")
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.02)


def test_mode_0_by_the_operator_also_closes_the_sections(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(3.0)
    mode(plc, 0)
    plc.scan(5)  # the pressure loop's next call
    assert plc.read("spray.pump_speed") == 0.0 and not plc.read("spray.spraying")
    assert plc.read("alarm.pressure_loop")
    plc.write("spray.enable", False)  # the safe stop by the operator is no alarm
    plc.scan(5)
    assert not plc.read("alarm.pressure_loop") and not plc.read("alarm.active")


def test_a_successful_fine_tuning_ends_at_progress_100(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(5.0)
    mode(plc, 2)
    rec = plc.record(["pid.pressure.State", "pid.pressure.ProgressStatus"], 12.0)
    tuning = rec["pid.pressure.State"] == 2
    assert tuning.any() and plc.read("pid.pressure.State") == 3
    assert plc.read("pid.pressure.TIR_State") == 9900 and plc.read("pid.pressure.ErrorBits") == 0
    assert plc.read("pid.pressure.ProgressStatus") == 100.0
    assert rec["pid.pressure.ProgressStatus"][tuning].max() < 100.0  # 100 only at the end
    assert plc.read("spray.spraying") and not plc.read("alarm.active")
