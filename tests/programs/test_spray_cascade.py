"""The spray cascade on the simulated plant: targets, the nozzle-law feedforward, modes.

Expected values are computed here from the boom (12 ISO 110-01 nozzles, 0.40 L/min at
3 bar: q = K sqrt(p)) and the sprayer formula q = rate * v * W / 600, not taken from runs.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest
from cascade_helpers import K_BOOM, K_NOZZLE

from plc_runtime.io.sim import SimDriver
from plc_runtime.testing import PlcHarness

Cascade = Callable[..., PlcHarness]


def driver(plc: PlcHarness) -> SimDriver:
    drv = plc.engine.driver
    assert isinstance(drv, SimDriver)
    return drv


def test_the_default_project_sprays_at_its_flow_setpoint(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(5.0)
    assert plc.read("spray.spraying") is True
    assert all(plc.read(f"spray.section_{j}") for j in (1, 2, 3))
    assert plc.read("spray.flow_target") == pytest.approx(4.0)
    # 4 L/min through the whole boom needs p = (4 / K)^2 = 2.083 bar
    assert plc.read("sim.flow_true") == pytest.approx(4.0, abs=0.04)
    assert plc.read("spray.pressure_sp") == pytest.approx((4.0 / K_BOOM) ** 2, rel=0.03)
    assert plc.read("pid.pressure.State") == 3 and plc.read("pid.pressure.Mode") == 3
    assert plc.read("pid.pressure.ErrorBits") == 0
    assert not plc.read("alarm.active")
    assert plc.read("plc.overruns") == 0


def test_a_section_switched_off_keeps_the_flow_per_nozzle(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(4.0)
    plc.write("spray.section_3_on", False)
    plc.run_for(3.0)
    assert plc.read("spray.section_3") is False and plc.read("spray.section_1") is True
    assert plc.read("spray.open_width_m") == pytest.approx(4.0)
    assert plc.read("spray.flow_target") == pytest.approx(4.0 * 4.0 / 6.0)
    assert plc.read("sim.flow_true") == pytest.approx(4.0 * 4.0 / 6.0, rel=0.01)
    # same flow per nozzle: the same pressure as with the whole boom
    assert plc.read("sim.pressure_true") == pytest.approx((4.0 / K_BOOM) ** 2, rel=0.02)


def test_without_compensation_the_remaining_sections_take_the_whole_flow(
    cascade: Cascade,
) -> None:
    plc = cascade(section_compensation=False)
    plc.run_for(3.0)
    plc.write("spray.section_3_on", False)
    plc.run_for(4.0)
    assert plc.read("spray.flow_target") == pytest.approx(4.0)
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.01)
    assert plc.read("sim.pressure_true") == pytest.approx((4.0 / (8 * K_NOZZLE)) ** 2, rel=0.02)


@pytest.mark.parametrize(("rate", "sections_on", "flow"), [
    (200.0, (True, True, True), 200.0 * 2.0 * 6.0 / 600.0),  # 4.0 L/min
    (300.0, (True, True, True), 300.0 * 2.0 * 6.0 / 600.0),  # 6.0 L/min
    (200.0, (True, False, True), 200.0 * 2.0 * 4.0 / 600.0),  # 2.67 L/min over 4 m
])
def test_rate_mode_target_from_rate_speed_and_open_width(
    cascade: Cascade, rate: float, sections_on: tuple[bool, ...], flow: float
) -> None:
    plc = cascade()
    plc.write_many({"spray.rate_mode": True, "spray.rate_sp": rate,
                    **{f"spray.section_{j + 1}_on": on for j, on in enumerate(sections_on)}})
    plc.run_for(6.0)  # the default profile: 0 -> 2 km/h in 2 s, then held
    assert plc.read("robot.speed") == pytest.approx(2.0)
    assert plc.read("spray.flow_target") == pytest.approx(flow, rel=1e-6)
    assert plc.read("sim.flow_true") == pytest.approx(flow, rel=0.015)
    assert plc.read("sim.rate_true") == pytest.approx(rate, rel=0.015)
    assert plc.read("spray.rate_pv") == pytest.approx(rate, rel=0.03)  # from the flowmeter


def test_rate_mode_closes_the_sections_below_the_minimum_speed(cascade: Cascade) -> None:
    plc = cascade()
    plc.write("spray.rate_mode", True)
    plc.run_for(5.0)
    p_before = plc.read("spray.pressure_sp")
    driver(plc).set_speed(0.3, accel_kmh_s=100.0)  # below spray.min_speed = 0.5 km/h
    plc.run_for(1.0)
    assert plc.read("spray.flow_target") == 0.0
    assert plc.read("spray.spraying") is False
    assert not any(plc.read(f"spray.section_{j}") for j in (1, 2, 3))
    assert plc.read("sim.flow_true") < 0.01
    # the pressure is held (spraying resumes at once) and no alarm is raised
    assert plc.read("spray.pressure_sp") == p_before
    assert plc.read("sim.pressure_true") == pytest.approx(p_before, abs=0.1)
    driver(plc).set_speed(2.0, accel_kmh_s=100.0)
    plc.run_for(2.0)
    assert plc.read("spray.spraying") is True
    assert plc.read("sim.flow_true") == pytest.approx(4.0, rel=0.02)
    assert not plc.read("alarm.active")


def test_manual_pressure_setpoint_gives_the_nozzle_flow(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(2.0)
    plc.write_many({"pid.flow.ManualEnable": True, "pid.flow.ManualValue": 3.0})
    plc.run_for(3.0)
    assert plc.read("spray.pressure_sp") == pytest.approx(3.0, rel=1e-6)
    assert plc.read("sim.pressure_true") == pytest.approx(3.0, abs=0.02)
    # 12 nozzles at their rated 3 bar: 12 * 0.40 L/min
    assert plc.read("sim.flow_true") == pytest.approx(4.8, abs=0.02)
    plc.write("pid.flow.ManualEnable", False)  # bumpless back: the loop takes it to 4.0
    plc.run_for(3.0)
    assert plc.read("sim.flow_true") == pytest.approx(4.0, abs=0.04)


def test_fuzzy_enable_off_runs_the_base_gains(cascade: Cascade) -> None:
    plc = cascade()
    plc.run_for(1.0)
    plc.write("spray.flow_sp", 5.0)
    plc.run_for(0.3)
    assert plc.read("pid.flow.dKp") != 0.0  # the rules act on a large error
    plc.write("pid.flow.FuzzyEnable", False)
    plc.run_for(0.3)
    assert plc.read("pid.flow.dKp") == 0.0 and plc.read("pid.flow.dKi") == 0.0
    assert plc.read("pid.flow.Kp") == pytest.approx(plc.read("pid.flow.Kp0"))
    assert plc.read("pid.flow.Ki") == pytest.approx(plc.read("pid.flow.Ki0"))


@pytest.mark.parametrize("params", [
    {"flow_controller": "vufuzzy"},
    {"pressure_controller": "fuzzy"},
    {"feedforward": False, "flow_pid": {"kp0": 0.2, "ki0": 1.0, "output_lower": 0.0,
                                         "output_upper": 5.0}},
    {"flow_every": 1, "pressure_every": 1},
])
def test_the_other_controller_choices_reach_the_setpoint(cascade: Cascade,
                                                         params: dict[str, object]) -> None:
    plc = cascade(**params)
    plc.run_for(4.0)
    plc.write("spray.flow_sp", 5.0)
    rec = plc.record(["sim.flow_true"], 6.0)
    tail = rec["sim.flow_true"][rec["t"] > rec["t"][-1] - 1.0]
    assert abs(tail.mean() - 5.0) < 0.05
    assert rec["sim.flow_true"].max() < 5.5


def test_bad_parameters_are_refused() -> None:
    from plc_runtime.default_project.programs.spray_cascade import SprayCascade

    with pytest.raises(ValueError, match="one entry per section"):
        SprayCascade.Params(section_width_m=(2.0, 2.0), nozzles_per_section=(4, 4, 4))
    with pytest.raises(ValueError, match="must be >= 1"):
        SprayCascade.Params(flow_every=0)
    with pytest.raises(ValueError, match="pressure_min_bar"):
        SprayCascade.Params(pressure_min_bar=6.0)
