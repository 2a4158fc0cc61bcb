"""The controllers' pins as tags: what the OPC UA methods write, the program acts on.

SetMode(m) -> Mode = m, ModeActivate TRUE; StartFineTuning -> Mode 2 + ModeActivate;
AcknowledgeError -> ErrorAck TRUE (see the fault tests); gains written by clients are
applied with ``retune`` and survive a restart (retained).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.testing import PlcHarness

Cascade = Callable[..., PlcHarness]


def program(plc: PlcHarness) -> SprayCascade:
    prog = plc.engine.tasks[0].programs[0]
    assert isinstance(prog, SprayCascade)
    return prog


def test_set_mode_manual_and_back_to_automatic(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(3.0)
    plc.write_many({"pid.pressure.ManualValue": 50.0})
    plc.write_many({"pid.pressure.Mode": 4, "pid.pressure.ModeActivate": True})
    plc.scan(2)
    assert plc.read("pid.pressure.ModeActivate") is False  # self-resetting
    assert plc.read("spray.pump_speed") == 50.0
    plc.run_for(0.2)
    assert plc.read("pid.pressure.State") == 4 and plc.read("pid.pressure.Mode") == 4
    plc.write_many({"pid.pressure.Mode": 3, "pid.pressure.ModeActivate": True})
    rec = plc.record(["spray.pump_speed"], 0.2)
    assert abs(rec["spray.pump_speed"][0] - 50.0) < 3.0  # manual -> automatic is bumpless
    plc.run_for(2.0)
    assert plc.read("pid.pressure.State") == 3
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.01)


def test_a_mode_write_without_mode_activate_changes_nothing(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(2.0)
    plc.write("pid.pressure.Mode", 0)
    plc.run_for(0.5)
    assert plc.read("pid.pressure.State") == 3 and plc.read("spray.pump_speed") > 0.0


def test_gain_writes_are_applied_and_retained(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(2.0)
    plc.write_many({"pid.pressure.Gain": 12.0, "pid.pressure.Ti": 0.25,
                    "pid.flow.Kp0": 0.2, "pid.flow.Ki0": 1.5})
    plc.run_for(1.5)  # past the retain interval (1 s)
    prog = program(plc)
    assert prog.pid.gains.Gain == 12.0
    assert prog.pid.gains.Ti == pytest.approx(0.25)
    assert prog.flow_pins.block.params.base_gains()[:2] == pytest.approx((0.2, 1.5))
    assert plc.read("pid.flow.Kp0") == pytest.approx(0.2)
    plc.close()
    warm = cascade()  # the same data folder: a warm start
    warm.run_for(0.2)
    prog = program(warm)
    assert prog.pid.gains.Gain == 12.0 and prog.pid.gains.Ti == pytest.approx(0.25)
    assert prog.flow_pins.block.params.kp0 == pytest.approx(0.2)
    assert warm.read("pid.pressure.Gain") == 12.0


def test_fine_tuning_from_automatic_holds_the_pressure_setpoint(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(5.0)
    gain0 = plc.read("pid.pressure.Gain")
    plc.write_many({"pid.pressure.Mode": 2, "pid.pressure.ModeActivate": True})
    plc.run_for(0.2)
    assert plc.read("pid.pressure.State") == 2
    assert plc.read("pid.pressure.TIR_State") in (300, 400)
    rec = plc.record(["spray.pressure_sp", "pid.pressure.State", "spray.pump_speed"], 10.0)
    tuning = rec["pid.pressure.State"] == 2
    assert np.ptp(rec["spray.pressure_sp"][tuning]) == 0.0  # the outer loop held it
    assert np.ptp(rec["spray.pump_speed"][tuning]) > 10.0  # the relay moved the pump
    assert plc.read("pid.pressure.State") == 3 and plc.read("pid.pressure.TIR_State") == 9900
    assert plc.read("pid.pressure.ErrorBits") == 0
    tuned = program(plc).pid.gains
    assert tuned.Gain != gain0 and plc.read("pid.pressure.Gain") == pytest.approx(tuned.Gain)
    assert plc.read("pid.pressure.Ti") == pytest.approx(tuned.Ti)
    plc.write("spray.flow_sp", 5.0)  # the tuned loop still controls
    plc.run_for(4.0)
    assert plc.read("sim.flow_true") == pytest.approx(5.0, rel=0.02)
