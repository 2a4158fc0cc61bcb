"""Run a scenario (``sim_plant.scenarios``) on the virtual clock and measure it.

``run_scenario(scenario, config=None, controller=None)`` loads the project (the spray
project or the paper's), sets the paper loop's controller, runs the engine with its I/O
driver from rest for the scenario's duration, applies the events at their times (before
the cycle due then), records every cycle of the first task (the whole process image,
copied once per cycle and decoded at the end), and computes the metrics of the scenario's
measure and its goals. Same project, same seed: the same numbers, every run.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sim_plant.ground import SpeedProfile, field_pass
from sim_plant.metrics import step_metrics, within_band_share
from sim_plant.scenarios import Event, Goal, Scenario, ScenarioError

from ..default_project import PAPER_FILE, PROJECT_FILE
from ..io.sim import SimDriver
from ..project.loader import PlcConfig, load
from ..testing import PlcHarness

__all__ = ["ScenarioRun", "default_project", "paper_project", "run_scenario"]

# spray-project tags recorded after the measured ones (those the project declares)
SPRAY_COLUMNS = ("spray.flow_pv", "spray.flow_ref", "spray.pressure_sp", "spray.pressure_pv",
                 "sim.pressure_true", "sim.pump_speed_actual", "robot.speed", "sim.rate_true",
                 "spray.rate_sp", "spray.spraying")
STEP_KEYS = ("overshoot_pct", "overshoot_paper_pct", "peak", "peak_time_s", "rise_time_s",
             "settling_time_s", "iae", "itae", "steady_state_error")
Progress = Callable[[float, float], None]


def default_project() -> Path:
    """``hmi_tags.yaml`` of the current folder, else the one shipped beside the package."""
    here = Path("hmi_tags.yaml")
    return here if here.is_file() else PROJECT_FILE


def paper_project() -> Path:
    return PAPER_FILE


def _col_name(tag: str) -> str:
    return tag.split(".", 1)[-1] if tag.startswith(("paper.", "sim.", "spray.")) else (
        tag.replace(".", "_"))


@dataclass
class ScenarioRun:
    """One run: the recorded columns (``data``: ``t`` and tag names), metrics and goals."""

    scenario: Scenario
    controller: str | None
    data: dict[str, np.ndarray]
    metrics: dict[str, Any]
    goals: list[tuple[Goal, Any, bool]] = field(default_factory=list)
    pv_unit: str = ""  # the unit of the measured signal (from its tag)

    @property
    def passed(self) -> bool:
        return all(ok for _g, _v, ok in self.goals)

    def columns(self) -> dict[str, np.ndarray]:
        """CSV columns: ``t, setpoint, pv, u``, then the other recorded tags."""
        m = self.scenario.measure
        out = {"t": self.data["t"], "setpoint": self.data[m.setpoint], "pv": self.data[m.pv],
               "u": self.data[m.u]}
        for name, col in self.data.items():
            if name not in ("t", m.setpoint, m.pv, m.u):
                key = _col_name(name)
                out[key if key not in out else name] = col
        return out

    def write_csv(self, path: str | Path) -> None:
        cols = self.columns()
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for row in zip(*cols.values(), strict=True):
                w.writerow([f"{v:.9g}" for v in row])

    def json(self) -> dict[str, Any]:
        return {"scenario": self.scenario.name, "controller": self.controller,
                **self.metrics, "goals_met": self.passed,
                "goals": [{"metric": g.metric, "goal": g.text(), "value": v, "met": ok}
                          for g, v, ok in self.goals]}


def _project(sc: Scenario, config: PlcConfig | str | Path | None,
             controller: str | None) -> PlcConfig:
    if config is None:
        config = paper_project() if sc.project == "paper" else default_project()
    cfg = config if isinstance(config, PlcConfig) else load(config)
    if sc.project != "paper":
        if controller not in (None, "cascade"):
            raise ScenarioError(f"scenario '{sc.name}' runs the spray project's own "
                                f"controllers; --controller {controller} is for paper-a/-b")
        return cfg
    ctrl = controller or sc.default_controller
    if ctrl not in sc.controllers:
        raise ScenarioError(f"scenario '{sc.name}' runs with {', '.join(sc.controllers)}, "
                            f"not {ctrl}")
    programs = tuple(
        replace(p, params=replace(p.params, controller=ctrl))
        if hasattr(p.params, "controller") else p
        for p in cfg.programs
    )
    return replace(cfg, programs=programs)


def _apply(plc: PlcHarness, ev: Event) -> None:
    a = ev.args
    if ev.kind == "write":
        plc.engine.submit(a, source="scenario")
        return
    drv = plc.engine.driver
    if not isinstance(drv, SimDriver):
        raise ScenarioError(f"a {ev.kind} event needs the sim I/O driver")
    if ev.kind == "fault":
        drv.set_fault(str(a["sensor"]), int(a["code"]))
    elif ev.kind == "clog":
        drv.set_clog(float(a["fraction"]), nozzles=a.get("nozzles"), section=a.get("section"))
    elif ev.kind == "speed":
        drv.set_speed(float(a["kmh"]))
    else:  # speed_profile
        if "field_pass" in a:
            profile = field_pass(**(a["field_pass"] or {}))
        else:
            profile = SpeedProfile(tuple((float(t), float(v)) for t, v in a["points"]))
        drv.set_speed_profile(profile, start_s=ev.t_s)


def _recorded(sc: Scenario, cfg: PlcConfig) -> list[str]:
    m = sc.measure
    names = [m.setpoint, m.pv, m.u, *sc.columns]
    names += [n for n in (m.rate, m.rate_target, m.speed, m.min_speed) if n]
    if sc.project != "paper":
        names += SPRAY_COLUMNS
    declared = {t.name for t in cfg.tags}
    missing = [n for n in (m.setpoint, m.pv, m.u) if n not in declared]
    if missing:
        raise ScenarioError(f"scenario '{sc.name}': the project declares no tag "
                            f"{', '.join(missing)}")
    return list(dict.fromkeys(n for n in names if n in declared))


def run_scenario(
    sc: Scenario,
    config: PlcConfig | str | Path | None = None,
    controller: str | None = None,
    duration_s: float | None = None,
    progress: Progress | None = None,
) -> ScenarioRun:
    """Run ``sc`` and measure it (see the module docstring)."""
    cfg = _project(sc, config, controller)
    ctrl = (controller or sc.default_controller) if sc.project == "paper" else None
    duration = sc.duration_s if duration_s is None else duration_s
    if not duration > 0:
        raise ScenarioError("the duration must be > 0 s")
    names = _recorded(sc, cfg)
    with PlcHarness(cfg, retain=False) as plc:
        data = _record(plc, sc, names, duration, progress)
    metrics = measure(sc, data)
    goals = [(g, metrics.get(g.metric), g.met(metrics.get(g.metric)))
             for g in sc.goals_for(ctrl)]
    unit = next((t.unit for t in cfg.tags if t.name == sc.measure.pv), "")
    return ScenarioRun(sc, ctrl, data, metrics, goals, unit)


def _record(plc: PlcHarness, sc: Scenario, names: list[str], duration: float,
            progress: Progress | None) -> dict[str, np.ndarray]:
    eng = plc.engine
    task = eng.tasks[0]
    n_max = int(duration / (task.spec.interval_ns / 1e9)) + 2
    buf = eng.image.buffer
    rows = np.empty((n_max, buf.size), dtype=np.uint8)
    times = np.empty(n_max)
    events = [e for e in sc.events if e.t_s < duration]
    t0 = plc.clock.now_ns()
    end = t0 + round(duration * 1e9)
    k = 0
    next_report = 0.0
    while True:
        due = eng.next_due().next_ns
        while events and t0 + round(events[0].t_s * 1e9) <= due:
            _apply(plc, events.pop(0))
        if due >= end:
            break
        run = eng.step()
        if run is task and k < n_max:
            rows[k] = buf
            times[k] = eng.time_s
            k += 1
        if progress is not None and eng.time_s >= next_report:
            progress(eng.time_s, duration)
            next_report = eng.time_s + duration / 100.0
    if progress is not None:
        progress(duration, duration)
    layout = eng.layout
    out = {"t": times[:k].copy()}
    for name in names:
        s = layout.slot(name)
        size = s.dtype.itemsize
        raw = np.ascontiguousarray(rows[:k, s.offset : s.offset + size])
        out[name] = raw.view(s.dtype).ravel().astype(float)
    return out


# ----------------------------------------------------------------- measures


def _clean(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def _recovery(t: np.ndarray, y: np.ndarray, sp: np.ndarray, t0: float, t1: float,
              band: float) -> float:
    """Time after ``t0`` until ``y`` stays within ``band`` of ``sp`` up to ``t1``."""
    k = (t >= t0) & (t < t1)
    tt, off = t[k], np.abs(y[k] - sp[k]) > band * np.abs(sp[k])
    if not off.any():
        return 0.0
    j = int(np.nonzero(off)[0][-1])
    return math.nan if j == tt.size - 1 else float(tt[j + 1] - t0)


def measure(sc: Scenario, data: dict[str, np.ndarray]) -> dict[str, Any]:
    """The metrics of ``sc`` on recorded ``data`` (JSON-ready: NaN is None)."""
    m = sc.measure
    t, y, r = data["t"], data[m.pv], data[m.setpoint]
    end = float(t[-1]) + 1e-9
    ev_times = [e.t_s for e in sc.events if e.t_s > 0.0] or [0.0]
    out: dict[str, Any] = dict.fromkeys(STEP_KEYS)
    if m.kind in ("step", "recovery"):
        t_step = m.t_step if m.t_step is not None else ev_times[0]
        t_end = ev_times[1] if m.kind == "recovery" and len(ev_times) > 1 else end
        w = t < t_end
        final = float(r[w][-1]) if m.final_is_setpoint else None
        sm = step_metrics(t[w], y[w], r[w], u=data[m.u][w], t_step=t_step, final=final,
                          final_window_s=m.final_window_s)
        out.update({k: v for k, v in sm.as_dict().items() if k in STEP_KEYS or k in (
            "initial", "final", "reference", "t_step_s")})
        if m.kind == "recovery" and np.ptp(r[w][t[w] >= t_step]) == 0.0:
            # a disturbance at a constant setpoint: no step to measure a response to
            for k in STEP_KEYS[:6]:
                out[k] = None
        if final is not None:  # the error that is left at the end of the record
            tw, yw = t[w], y[w]
            tail = tw >= tw[-1] - m.final_window_s
            out["steady_state_error"] = float(r[w][-1] - np.mean(yw[tail]))
    if m.kind == "recovery":
        bounds = [*ev_times, end]
        rec = [_recovery(t, y, r, a, b, m.band) for a, b in itertools.pairwise(bounds)]
        out["recovery_s"] = [_clean(x) for x in rec]
        out["recovery_max_s"] = _clean(max(rec)) if all(map(math.isfinite, rec)) else None
    elif m.kind == "rate":
        speed = data[m.speed]
        v_min = data[m.min_speed] if m.min_speed else np.zeros_like(speed)
        moving = (speed >= v_min) & (speed > 0.0)
        share = within_band_share(t, data[m.rate], data[m.rate_target], m.band, where=moving)
        out["rate_within_5pct_share"] = _clean(share)
        out["time_counted_s"] = float(np.sum(np.diff(t, append=t[-1] + t[-1] - t[-2])[moving]))
    elif m.kind == "fault":
        out.update(_fault_metrics(sc, data))
    return out


def _fault_metrics(sc: Scenario, data: dict[str, np.ndarray]) -> dict[str, Any]:
    m = sc.measure
    t = data["t"]
    pump = data[m.u]
    closed = data["spray.spraying"] < 0.5 if "spray.spraying" in data else pump <= 0.0
    stopped = (pump <= 0.0) & closed
    after = t >= m.fault_at
    idx = np.nonzero(after & stopped)[0]
    stop = float(t[idx[0]] - m.fault_at) if idx.size else math.nan
    held = bool(np.all(stopped[(t >= m.fault_at + stop) & (t < m.ack_at)])) if idx.size else False
    rec = _recovery(t, data[m.pv], data[m.setpoint], m.ack_at, float(t[-1]) + 1e-9, m.band)
    out: dict[str, Any] = {"stop_time_s": _clean(stop), "stopped_until_ack": held,
                           "recovery_after_ack_s": _clean(rec)}
    if "alarm.pressure_sensor" in data:
        alarm = data["alarm.pressure_sensor"] > 0.5
        out["alarm_during_fault"] = bool(np.all(alarm[(t >= m.fault_at + 0.2) & (t < m.ack_at)]))
        out["alarm_cleared_after_ack"] = not bool(alarm[-1])
    return out
