"""Issue 18's "done when", checked from the report's CSV files with python-control: the
fuzzy PIDs beat the PID with the same base gains on all five counts, on both scenarios."""

from __future__ import annotations

import csv
from pathlib import Path

import control
import numpy as np
import pytest

from plc_runtime.reports.scenario import run_scenario
from sim_plant.scenarios import load_scenarios

SCENARIOS = load_scenarios()


def from_csv(name: str, controller: str, tmp: Path) -> dict[str, float]:
    """step_info and a trapezoid IAE of the CSV's step (paper-b: from its step at 2 s)."""
    path = tmp / f"{name}_{controller}.csv"
    run_scenario(SCENARIOS[name], controller=controller).write_csv(path)
    with open(path, encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t"]) for r in rows])
    y = np.array([float(r["pv"]) for r in rows])
    r = np.array([float(r["setpoint"]) for r in rows])
    t0, y0 = (2.0, 5.0) if name == "paper-b" else (0.0, 0.0)
    k = t >= t0 - 1e-9
    t, y, r = t[k] - t0, y[k] - y0, r[k] - y0  # the step from rest, as step_info wants it
    info = control.step_info(y, t, yfinal=float(r[-1]))
    err = np.abs(r - y)
    return {"overshoot": info["Overshoot"], "peak_time": info["PeakTime"],
            "rise": info["RiseTime"], "settling": info["SettlingTime"],
            "iae": float(np.sum(0.5 * (err[1:] + err[:-1]) * np.diff(t)))}


@pytest.mark.parametrize("name,goal", [("paper-a", 5.0), ("paper-b", 3.5)])
def test_fuzzy_pids_beat_the_pid_on_all_five_counts(name: str, goal: float,
                                                    tmp_path: Path) -> None:
    pid = from_csv(name, "pid", tmp_path)
    assert pid["peak_time"] == pytest.approx(0.04, rel=0.10)  # Table 2/3's PID
    assert pid["overshoot"] == pytest.approx(16.18, abs=0.3)
    for ctrl in ("fuzzy", "vufuzzy"):
        fz = from_csv(name, ctrl, tmp_path)
        assert fz["overshoot"] <= goal, ctrl
        for key in ("peak_time", "rise", "settling", "iae"):
            assert fz[key] <= pid[key], (ctrl, key, fz[key], pid[key])
