"""Safe stops, sensor faults and alarms of the spray cascade (issue 8, point 4).

A wire break on the pressure transducer reads 32767 (S7 overflow); the PIDCompact sees it
at Input_PER and takes its configured error reaction (the default project:
ActivateRecoverMode FALSE -> inactive, output 0); the program stops spraying and latches
the alarm until it is acknowledged after the fault has cleared.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from plc_runtime.blocks.pid_compact import PIDCompact
from plc_runtime.blocks.pid_params import ERR_INPUT_PER
from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.io.sim import SimDriver
from plc_runtime.testing import PlcHarness
from sim_plant.sensors import SensorFault

Cascade = Callable[..., PlcHarness]
SPRAY_OUTPUTS = ("spray.section_1", "spray.section_2", "spray.section_3", "spray.spraying")


def stopped(plc: PlcHarness) -> bool:
    return plc.read("spray.pump_speed") == 0.0 and not any(plc.read(n) for n in SPRAY_OUTPUTS)


def program_pid(plc: PlcHarness) -> PIDCompact:
    prog = plc.engine.tasks[0].programs[0]
    assert isinstance(prog, SprayCascade)
    return prog.pid


def sim(plc: PlcHarness) -> SimDriver:
    drv = plc.engine.driver
    assert isinstance(drv, SimDriver)
    return drv


def test_enable_false_is_the_safe_stop_and_enable_true_sprays_again(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(4.0)
    plc.write("spray.enable", False)
    plc.scan(2)  # one pressure-loop call and the sections follow at once
    assert stopped(plc)
    plc.run_for(1.0)
    assert plc.read("sim.flow_true") < 0.01 and plc.read("sim.pump_speed_actual") < 0.1
    assert plc.read("pid.pressure.State") == 0  # held in Reset
    assert plc.read("pid.pressure.Mode") == 3  # its mode comes back with enable
    assert not plc.read("alarm.active")  # a stop by the operator is not an alarm
    plc.write("spray.enable", True)
    plc.run_for(3.0)
    assert plc.read("pid.pressure.State") == 3 and plc.read("spray.spraying")
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.01)


def test_stop_and_fault_of_the_task_use_the_safe_values(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(3.0)
    plc.command("stop")
    plc.scan(1)
    assert stopped(plc)
    plc.run_for(1.0)
    assert plc.read("sim.flow_true") < 0.01
    plc.command("run")
    plc.run_for(3.0)  # back in RUN: the loops restart from rest
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.01)
    assert plc.read("pid.pressure.State") == 3


@pytest.mark.parametrize("ack_tag", ["spray.alarm_ack", "pid.pressure.ErrorAck"])
def test_pressure_wire_break_stops_spraying_until_acknowledged(cascade: Cascade,
                                                               ack_tag: str) -> None:
    plc = cascade()
    plc.run_for(4.0)
    assert plc.read("spray.spraying")
    sim(plc).set_fault("pressure", SensorFault.WIRE_BREAK)
    plc.scan(2)
    assert plc.read("io.pressure_raw") == 32767
    assert stopped(plc)
    assert plc.read("alarm.pressure_sensor") and plc.read("alarm.sensor_fault")
    assert plc.read("alarm.active")
    plc.run_for(0.2)
    # PIDCompact's configured reaction: inactive (ActivateRecoverMode FALSE), output 0
    assert plc.read("pid.pressure.State") == 0
    assert plc.read("pid.pressure.ErrorBits") & ERR_INPUT_PER
    assert plc.read("pid.pressure.Error")
    assert not plc.read("alarm.pressure_high")  # 32767 reads 11.85 bar: no process alarm
    plc.run_for(2.0)
    assert stopped(plc) and plc.read("sim.flow_true") < 0.01

    plc.write(ack_tag, True)  # acknowledged while the wire is still broken: no effect
    plc.run_for(0.5)
    assert plc.read(ack_tag) is False  # the command bit resets itself
    assert stopped(plc) and plc.read("alarm.pressure_sensor")
    assert plc.read("pid.pressure.State") == 0

    sim(plc).set_fault("pressure", SensorFault.NONE)
    plc.run_for(1.0)  # repaired, not acknowledged: still stopped, alarm latched
    assert stopped(plc) and plc.read("alarm.pressure_sensor")

    plc.write(ack_tag, True)
    plc.run_for(0.2)
    assert plc.read("pid.pressure.State") == 3  # back to its Mode, automatic
    assert plc.read("pid.pressure.ErrorBits") == 0
    assert not plc.read("alarm.pressure_sensor") and not plc.read("alarm.active")
    plc.run_for(2.8)
    assert plc.read("spray.spraying")
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.05)


def test_a_recover_mode_reaction_is_held_at_zero_until_acknowledged(cascade: Cascade) -> None:
    # ActivateRecoverMode TRUE: the block goes to state 5 (substitute output 0) and would
    # return to automatic by itself when the fault clears; the trip still holds the pump
    plc = cascade(pressure_pid={"ActivateRecoverMode": True})
    plc.run_for(3.0)
    sim(plc).set_fault("pressure", SensorFault.WIRE_BREAK)
    plc.run_for(0.5)
    assert plc.read("pid.pressure.State") == 5 and stopped(plc)
    sim(plc).set_fault("pressure", SensorFault.NONE)
    rec = plc.record(["pid.pressure.State", "spray.pump_speed"], 1.0)
    assert stopped(plc)
    # the PID returned to automatic by itself; the trip holds it in manual at 0, its
    # integral tracking that output (no winding up against a pump held off)
    assert rec["pid.pressure.State"][-50:].tolist() == [4] * 50
    st = program_pid(plc).state
    assert st.output == 0.0 and st.P + st.I + st.D == pytest.approx(0.0, abs=1e-9)
    plc.write("spray.alarm_ack", True)
    plc.run_for(3.0)
    assert plc.read("pid.pressure.State") == 3
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.05)


def test_flowmeter_wire_break_keeps_spraying_on_pressure_control(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(4.0)
    sim(plc).set_fault("flow", SensorFault.WIRE_BREAK)
    rec = plc.record(["sim.flow_true", "spray.pump_speed"], 3.0)
    assert plc.read("alarm.flow_sensor") and plc.read("alarm.sensor_fault")
    assert plc.read("spray.spraying")
    # the reading is 11.85 L/min, but the flow loop holds: the nozzle law keeps ~4 L/min
    assert abs(rec["sim.flow_true"] - 4.0).max() < 0.2
    assert not plc.read("alarm.flow_deviation")
    sim(plc).set_fault("flow", SensorFault.NONE)
    plc.write("spray.alarm_ack", True)
    plc.run_for(1.0)
    assert not plc.read("alarm.flow_sensor") and not plc.read("alarm.active")


def test_pressure_alarms_with_their_delays(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(4.0)  # 2.08 bar
    plc.write("spray.pressure_high_limit", 1.5)
    plc.run_for(0.85)
    assert not plc.read("alarm.pressure_high")  # TON 1 s
    plc.run_for(0.3)
    assert plc.read("alarm.pressure_high") and plc.read("alarm.active")
    plc.write_many({"spray.pressure_high_limit": 6.0, "spray.pressure_low_limit": 3.0})
    plc.run_for(1.85)
    assert not plc.read("alarm.pressure_high") and not plc.read("alarm.pressure_low")
    plc.run_for(0.3)  # TON 2 s
    assert plc.read("alarm.pressure_low")
    plc.write("spray.enable", False)  # not spraying: no low-pressure alarm
    plc.run_for(0.2)
    assert not plc.read("alarm.pressure_low") and not plc.read("alarm.active")


def test_flow_deviation_alarm_after_two_seconds_off_by_ten_percent(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(4.0)
    # 9 L/min needs 10.5 bar; the pressure setpoint stops at 5.8 bar: 6.67 L/min at most
    plc.write("spray.flow_sp", 9.0)
    plc.run_for(1.8)
    assert not plc.read("alarm.flow_deviation")
    plc.run_for(0.5)
    assert plc.read("alarm.flow_deviation")
    assert plc.read("spray.pressure_sp") == pytest.approx(5.8)
    plc.write("spray.flow_sp", 4.0)
    plc.run_for(2.0)
    assert not plc.read("alarm.flow_deviation")
