"""Scenario runs: deterministic, the paper's loop against an independent simulation, the
metrics against python-control's step_info, and the control goals of issue 4."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.linalg import expm

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDState
from plc_runtime.project.loader import load
from plc_runtime.reports.scenario import ScenarioRun, paper_project, run_scenario
from sim_plant.scenarios import load_scenarios

SCENARIOS = load_scenarios()
PAPER_RUNS: dict[tuple[str, str], ScenarioRun] = {}
SPRAY_RUNS: dict[str, ScenarioRun] = {}


def paper(name: str, controller: str) -> ScenarioRun:
    if (name, controller) not in PAPER_RUNS:
        PAPER_RUNS[name, controller] = run_scenario(SCENARIOS[name], controller=controller)
    return PAPER_RUNS[name, controller]


def spray(name: str) -> ScenarioRun:
    if name not in SPRAY_RUNS:
        SPRAY_RUNS[name] = run_scenario(SCENARIOS[name])
    return SPRAY_RUNS[name]


def test_the_scenarios_the_issue_names_exist() -> None:
    for name in ("paper-a", "paper-b", "flow-step", "section-switch", "clogging",
                 "field-run", "sensor-fault"):
        assert name in SCENARIOS
    assert SCENARIOS["paper-a"].controllers == ("pid", "fuzzy", "vufuzzy")


def test_runs_are_deterministic() -> None:
    a = run_scenario(SCENARIOS["clogging"], duration_s=6.0)
    b = run_scenario(SCENARIOS["clogging"], duration_s=6.0)
    assert a.data.keys() == b.data.keys()
    for key in a.data:
        assert np.array_equal(a.data[key], b.data[key]), key
    assert a.metrics == b.metrics


# ----------------------------------------------------------------- the paper's loop


def independent_paper_loop(controller: str, t: np.ndarray) -> np.ndarray:
    """The same controller block on G(s) = 43956 / (s (0.0037 s + 1)), discretised here
    with scipy's matrix exponential, in a plain Python loop (no engine, no driver)."""
    params = load(paper_project()).programs[0].params
    assert params.controller == "fuzzy"
    block = FuzzyPID(params.fuzzy, FuzzyPIDState(primed=True))  # at rest before the step
    k, a, dt = 43956.0, 0.0037, 5e-4
    m = np.zeros((3, 3))
    m[:2, :2] = np.array([[0.0, 1.0], [0.0, -1.0 / a]]) * dt
    m[:2, 2] = np.array([0.0, k / a]) * dt
    e = expm(m)
    x = np.zeros(2)
    y = np.empty(t.size)
    for i in range(t.size):
        y[i] = x[0]
        u = block.step(FuzzyPIDInputs(5.0, float(x[0]), fuzzy_enable=controller != "pid"),
                       dt).output
        x = e[:2, :2] @ x + e[:2, 2] * u
    return y


@pytest.mark.parametrize("controller", ["pid", "fuzzy"])
def test_the_engine_run_is_the_independent_closed_loop(controller: str) -> None:
    run = paper("paper-a", controller)
    t = run.data["t"]
    assert t[1] - t[0] == pytest.approx(5e-4)
    y_ref = independent_paper_loop(controller, t)
    np.testing.assert_allclose(run.data["paper.y"], y_ref, rtol=1e-7, atol=1e-9)


def test_metrics_agree_with_python_control_step_info() -> None:
    run = paper("paper-a", "pid")
    t, y = run.data["t"], run.data["paper.y"]
    ref = control.step_info(y, t, yfinal=5.0)
    m = run.metrics
    assert m["overshoot_pct"] == pytest.approx(ref["Overshoot"], rel=1e-9)
    assert m["peak"] == pytest.approx(ref["Peak"], rel=1e-12)
    assert m["peak_time_s"] == pytest.approx(ref["PeakTime"], abs=1e-12)
    dt = t[1] - t[0]
    assert m["rise_time_s"] == pytest.approx(ref["RiseTime"], abs=dt)
    assert ref["SettlingTime"] - dt <= m["settling_time_s"] <= ref["SettlingTime"]


COUNTS = ("peak_time_s", "rise_time_s", "settling_time_s", "iae")


@pytest.mark.parametrize("name", ["paper-a", "paper-b"])
def test_fuzzy_pid_beats_the_pid_with_the_same_gains_on_every_count(name: str) -> None:
    """Issue 18: less overshoot than the goal, and peak time, rise, settling, IAE no worse
    than the PID's, from the committed project files."""
    pid, fz = (paper(name, c).metrics for c in ("pid", "fuzzy"))
    goal = 5.0 if name == "paper-a" else 3.5
    assert fz["overshoot_pct"] <= goal < pid["overshoot_pct"]
    for key in COUNTS:
        assert fz[key] <= pid[key], key


def test_paper_a_fuzzy_overshoots_less_than_the_pid_with_the_same_gains() -> None:
    pid, fz, vu = (paper("paper-a", c).metrics for c in ("pid", "fuzzy", "vufuzzy"))
    assert 12.0 < pid["overshoot_pct"] < 20.0  # a PID of the paper's kind (16.2 %)
    assert fz["overshoot_pct"] < pid["overshoot_pct"] and fz["overshoot_pct"] <= 5.0
    assert vu["overshoot_pct"] <= 5.0
    # a step from 0: both definitions agree
    assert fz["overshoot_paper_pct"] == pytest.approx(fz["overshoot_pct"])
    for m in (pid, fz, vu):
        assert abs(m["steady_state_error"]) < 0.01  # settled by the end of the run
    assert all(ok for _g, _v, ok in paper("paper-a", "fuzzy").goals)


def test_paper_b_second_step_overshoot_by_both_definitions() -> None:
    for ctrl in ("fuzzy", "vufuzzy"):
        m = paper("paper-b", ctrl).metrics
        assert m["overshoot_pct"] <= 3.5 and m["overshoot_paper_pct"] <= 3.5
        # the second step goes from 5 to 15: the paper's formula divides by 15, not 10
        peak = m["peak"]
        assert m["overshoot_paper_pct"] == pytest.approx(100 * (peak - 15.0) / 15.0)
        assert m["overshoot_pct"] == pytest.approx(
            100 * (peak - 15.0) / (15.0 - m["initial"]))
    pid = paper("paper-b", "pid").metrics
    assert pid["overshoot_pct"] > paper("paper-b", "fuzzy").metrics["overshoot_pct"]


# ----------------------------------------------------------------- the spray plant


def test_flow_step_goals() -> None:
    run = spray("flow-step")
    m = run.metrics
    assert m["overshoot_pct"] <= 5.0
    assert m["settling_time_s"] <= 3.0
    assert abs(m["steady_state_error"]) <= 0.03  # 0.5 % of 6 L/min, noise included
    assert run.data["spray.flow_target"][-1] == 6.0
    # the same settling time from the record, by hand: last sample outside 6 +- 2 % of 2
    t, y = run.data["t"], run.data["sim.flow_true"]
    outside = np.nonzero((t >= 5.0) & (np.abs(y - m["final"]) > 0.02 * 2.0))[0]
    assert t[outside[-1]] - 5.0 <= m["settling_time_s"] <= t[outside[-1] + 1] - 5.0
    assert run.passed


@pytest.mark.parametrize("name", ["section-switch", "clogging"])
def test_disturbances_recover_within_two_seconds(name: str) -> None:
    run = spray(name)
    rec = run.metrics["recovery_s"]
    assert len(rec) == 2 and all(r is not None and r <= 2.0 for r in rec)
    # the disturbance did throw the flow out of the band first
    t, y, r = run.data["t"], run.data["sim.flow_true"], run.data["spray.flow_target"]
    first = SCENARIOS[name].events[0].t_s
    window = (t > first) & (t < first + 0.5)
    assert np.max(np.abs(y[window] - r[window]) / r[window]) > 0.05
    assert run.passed


def test_field_run_keeps_the_rate_within_five_percent() -> None:
    run = spray("field-run")
    share = run.metrics["rate_within_5pct_share"]
    assert share >= 0.95
    # recomputed by hand: each sample stands for one 10 ms cycle while moving >= 0.5 km/h
    d = run.data
    moving = d["robot.speed"] >= 0.5
    inside = np.abs(d["sim.rate_true"] - 200.0) <= 10.0
    assert share == pytest.approx(np.sum(moving & inside) / np.sum(moving), abs=1e-9)
    assert run.metrics["time_counted_s"] == pytest.approx(0.01 * np.sum(moving), abs=1e-6)
    assert run.metrics["time_counted_s"] > 50.0  # the turn (1.5 km/h) is counted
    assert d["robot.speed"].max() == pytest.approx(2.5)


def test_sensor_fault_stops_and_recovers_after_the_acknowledgment() -> None:
    run = spray("sensor-fault")
    m = run.metrics
    assert m["stop_time_s"] is not None and m["stop_time_s"] <= 0.1
    assert m["stopped_until_ack"] and m["alarm_during_fault"] and m["alarm_cleared_after_ack"]
    assert m["recovery_after_ack_s"] is not None and m["recovery_after_ack_s"] <= 3.0
    d = run.data
    during = (d["t"] > 4.2) & (d["t"] < 8.0)
    assert np.all(d["pid.pressure.State"][during] == 0)  # inactive: the error reaction
    assert d["pid.pressure.State"][-1] == 3
    assert math.isclose(d["spray.pump_speed"][during].max(), 0.0)
