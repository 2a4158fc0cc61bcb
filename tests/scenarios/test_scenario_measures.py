"""The scenario file's checks, and the measures on hand-built records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from plc_runtime.reports.scenario import measure
from sim_plant.scenarios import Event, Goal, Measure, Scenario, ScenarioError, load_scenarios

BASE = """
s:
  project: default
  duration_s: 5.0
  events: [{t: 1.0, write: {spray.flow_sp: 5.0}}]
  measure: {kind: step, pv: sim.flow_true, setpoint: spray.flow_target, u: spray.pump_speed}
"""


@pytest.mark.parametrize(("old", "new", "msg"), [
    ("duration_s: 5.0", "duration_s: -1", "duration_s must be > 0"),
    ("duration_s: 5.0", "duration_s: soon", "must be a finite number"),
    ("project: default", "project: other", "project must be default or paper"),
    ("{t: 1.0, write:", "{t: 9.0, write:", "within 0 <= t < duration_s"),
    ("write: {spray", "push: {spray", "unknown event 'push'"),
    ("kind: step", "kind: bode", "measure.kind must be one of"),
    ("pv: sim.flow_true", "pv: 3", "measure.pv must name a tag"),
    ("duration_s: 5.0", "duration_s: 5.0\n  goals: {iae: {max: 1, min: 0}}", "exactly one of"),
    ("duration_s: 5.0", "duration_s: 5.0\n  controllers: [lqr]", "unknown controller"),
    ("duration_s: 5.0", "duration_s: 5.0\n  colour: red", "unknown key"),
])
def test_malformed_scenarios_are_refused(tmp_path: Path, old: str, new: str, msg: str) -> None:
    assert old in BASE
    path = tmp_path / "s.yaml"
    path.write_text(BASE.replace(old, new))
    with pytest.raises(ScenarioError, match=msg) as err:
        load_scenarios(path)
    assert "scenario 's'" in str(err.value)


def test_goals() -> None:
    g = Goal("overshoot_pct", "max", 5.0, ("fuzzy",))
    assert g.met(4.9) and not g.met(5.1) and not g.met(None) and not g.met(float("nan"))
    assert g.applies("fuzzy") and not g.applies("pid")
    assert Goal("sse", "abs_max", 0.1).met(-0.05) and not Goal("sse", "abs_max", 0.1).met(-0.2)
    assert Goal("share", "min", 0.95).met(0.96)


def scenario(m: Measure, events: tuple[Event, ...]) -> Scenario:
    return Scenario("x", "", "default", 10.0, events, m)


def test_recovery_times_of_a_hand_built_record() -> None:
    t = np.round(np.arange(0.0, 10.0, 0.1), 10)
    sp = np.full(t.size, 4.0)
    y = sp.copy()
    y[(t >= 2.0) & (t < 2.75)] = 3.5  # -12.5 % until 2.7 s: back in the band at 2.8 s
    y[(t >= 6.0) & (t < 6.35)] = 4.3  # +7.5 % until 6.3 s: back at 6.4 s
    y[t >= 6.35] = 4.15  # inside the 5 % band
    m = Measure("recovery", "y", "r", "u")
    ev = (Event(2.0, "clog", {}), Event(6.0, "clog", {}))
    out = measure(scenario(m, ev), {"t": t, "y": y, "r": sp, "u": 0 * t})
    assert out["recovery_s"] == pytest.approx([0.8, 0.4])
    assert out["recovery_max_s"] == pytest.approx(0.8)
    assert out["overshoot_pct"] is None  # no setpoint step: no step response
    # IAE between the events: 0.5 L/min for 0.8 s minus the half-samples at the edges
    assert out["iae"] == pytest.approx(0.5 * 0.8, abs=0.5 * 0.1)


def test_the_rate_share_counts_only_the_time_moving_fast_enough() -> None:
    t = np.arange(0.0, 10.0, 0.5)  # 20 samples of 0.5 s
    speed = np.where(t < 2.0, 0.2, 2.0)  # 4 samples below 0.5 km/h: not counted
    rate = np.full(t.size, 200.0)
    rate[t < 2.0] = 0.0  # sections closed while creeping
    rate[(t >= 5.0) & (t < 6.0)] = 215.0  # 2 samples 7.5 % high
    d = {"t": t, "y": 0 * t, "r": 0 * t, "u": 0 * t, "rate": rate, "target": 0 * t + 200.0,
         "v": speed, "vmin": 0 * t + 0.5}
    m = Measure("rate", "y", "r", "u", rate="rate", rate_target="target", speed="v",
                min_speed="vmin")
    out = measure(scenario(m, ()), d)
    assert out["rate_within_5pct_share"] == pytest.approx(14 / 16)
    assert out["time_counted_s"] == pytest.approx(8.0)


def test_fault_measure_of_a_hand_built_record() -> None:
    t = np.round(np.arange(0.0, 10.0, 0.01), 10)
    pump = np.where((t >= 4.03) & (t < 8.0), 0.0, 60.0)
    spraying = np.where((t >= 4.02) & (t < 8.05), 0.0, 1.0)
    alarm = ((t >= 4.01) & (t < 8.0)).astype(float)
    flow = np.where((t >= 4.05) & (t < 8.6), 1.0, 4.0)
    d = {"t": t, "y": flow, "r": 0 * t + 4.0, "u": pump, "spray.spraying": spraying,
         "alarm.pressure_sensor": alarm}
    m = Measure("fault", "y", "r", "u", fault_at=4.0, ack_at=8.0)
    out = measure(scenario(m, ()), d)
    assert out["stop_time_s"] == pytest.approx(0.03)
    assert out["stopped_until_ack"] and out["alarm_during_fault"]
    assert out["alarm_cleared_after_ack"]
    assert out["recovery_after_ack_s"] == pytest.approx(0.6)
