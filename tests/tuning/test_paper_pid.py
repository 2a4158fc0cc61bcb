"""The paper's PID: the rule's gains against python-control, and the engine run against
Table 2's and Table 3's PID rows."""

from __future__ import annotations

import csv
from pathlib import Path

import control
import numpy as np
import pytest

from plc_runtime.project import load
from plc_runtime.reports.scenario import ScenarioRun, paper_project, run_scenario
from plc_runtime.tuning.paper_pid import PAPER_PID, TABLE2_PID, calibrate
from sim_plant.scenarios import load_scenarios

K, A, DT = 43956.0, 0.0037, 5e-4
SCENARIOS = load_scenarios()
RUNS: dict[str, ScenarioRun] = {}


def pid_run(name: str) -> ScenarioRun:
    if name not in RUNS:
        RUNS[name] = run_scenario(SCENARIOS[name], controller="pid")
    return RUNS[name]


def first_reach(t: np.ndarray, y: np.ndarray, level: float) -> float:
    j = int(np.nonzero(y >= level)[0][0])
    return float(t[j - 1] + (t[j] - t[j - 1]) * (level - y[j - 1]) / (y[j] - y[j - 1]))


def test_committed_gains_give_table_2_in_python_controls_continuous_loop() -> None:
    kp, ki, kd = PAPER_PID
    g = control.tf([K], [A, 1.0, 0.0])
    c = control.tf([kd, kp, ki], [1.0, 0.0])  # eq. (4): Kp + Ki/s + Kd s
    t = np.linspace(0.0, 0.3, 300001)  # 1 us
    y = 5.0 * np.squeeze(control.step_response(control.feedback(c * g), t).outputs)
    info = control.step_info(y, t, yfinal=5.0)
    assert info["Peak"] == pytest.approx(TABLE2_PID.peak, rel=1e-5)
    assert info["PeakTime"] == pytest.approx(TABLE2_PID.peak_time_s, abs=2e-6)
    assert first_reach(t, y, 5.0) == pytest.approx(TABLE2_PID.rest_time_s, abs=2e-6)
    assert info["Overshoot"] == pytest.approx(100 * (5.809 - 5) / 5, abs=0.01)


def test_the_rule_recomputes_the_committed_gains() -> None:
    for got, committed in zip(calibrate(), PAPER_PID, strict=True):
        assert got == pytest.approx(committed, rel=1e-4)


def test_project_file_holds_the_rules_gains() -> None:
    fz = load(paper_project()).programs[0].params.fuzzy
    assert (fz.kp0, fz.ki0, fz.kd0) == PAPER_PID
    assert fz.derivative_on == "error"


def test_engine_pid_run_is_python_controls_discrete_loop() -> None:
    """The scan engine's PID-only run, sample for sample, against python-control's
    closed loop of the ZOH plant and the block's discrete PID (backward differences,
    the integral with the current error, derivative history primed at rest)."""
    run = pid_run("paper-a")
    kp, ki, kd = PAPER_PID
    gd = control.c2d(control.tf([K], [A, 1.0, 0.0]), DT, method="zoh")
    z = control.tf([1.0, 0.0], [1.0], DT)
    cd = kp + ki * DT * z / (z - 1) + kd * (z - 1) / (DT * z)
    t = run.data["t"]
    ref = 5.0 * np.squeeze(control.step_response(control.feedback(cd * gd), t).outputs)
    np.testing.assert_allclose(run.data["paper.y"], ref, rtol=1e-6, atol=1e-8)


def test_engine_pid_reproduces_table_2_pid_row_from_its_csv(tmp_path: Path) -> None:
    path = tmp_path / "a.csv"
    pid_run("paper-a").write_csv(path)
    with open(path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    y = np.array([float(r["pv"]) for r in rows])
    info = control.step_info(y, t, yfinal=5.0)
    assert info["Peak"] == pytest.approx(5.809, rel=0.01)
    assert info["PeakTime"] == pytest.approx(0.04, rel=0.10)


def test_engine_pid_reproduces_table_3_pid_row() -> None:
    m = pid_run("paper-b").metrics
    assert m["peak"] == pytest.approx(16.618, rel=0.01)
    assert 2.0 + m["peak_time_s"] == pytest.approx(2.04, abs=0.004)  # 10 % of 0.04 s
    # the second step (5 -> 15) is twice the first one: the same shape (a linear loop)
    a = pid_run("paper-a").metrics
    assert m["overshoot_pct"] == pytest.approx(a["overshoot_pct"], rel=1e-6)
    assert m["peak_time_s"] == pytest.approx(a["peak_time_s"], abs=1e-9)
