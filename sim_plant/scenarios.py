"""Simulation scenarios as data: ``scenarios.yaml`` beside this file, loaded and checked.

A scenario is a run on the virtual clock from rest: which project (``default``: the spray
project; ``paper``: the paper's reference loop, ``plc_runtime/default_project/paper.yaml``),
how long, what happens when (events), what is measured, and the goals.
``plc_runtime.reports.scenario`` runs them; ``plc-runtime simulate --list`` lists them.

Keys of a scenario:

* ``description``; ``project``: ``default`` or ``paper``; ``duration_s``;
* ``controllers``: the controllers a paper scenario is run with (``pid``, ``fuzzy``,
  ``vufuzzy``; the first one that is not ``pid`` is the default of ``simulate``);
* ``events``: a list of ``{t: s, KIND: args}``, KIND one of

  - ``write: {tag: value, ...}``: a client write through the write door;
  - ``fault: {sensor: pressure|flow, code: 0..3}``: a sensor fault of the ``sim`` driver
    (0 none, 1 stuck, 2 wire break, 3 drift);
  - ``clog: {fraction: 0..1, section: n}`` or ``{fraction, nozzles: [n, ...]}``;
  - ``speed: {kmh: v}``: a new ground speed (reached at the driver's acceleration);
  - ``speed_profile: {points: [[t, kmh], ...]}`` or ``{field_pass: {...}}`` (the
    arguments of ``sim_plant.ground.field_pass``), from the event's time on;

* ``measure``: ``kind`` and the tags measured: ``pv``, ``setpoint``, ``u`` (the CSV's
  ``pv``, ``setpoint``, ``u`` columns), and per kind:

  - ``step``: ``t_step`` (default: the first event), ``final_window_s``: step metrics
    (``sim_plant.metrics.step_metrics``) of pv against setpoint from t_step; with
    ``final_is_setpoint`` the final value is the setpoint (the steady state of a loop with
    integral action, the paper's "infinity value"), not the last samples;
  - ``recovery``: ``band`` (0.05): after each event, the time until pv stays within
    ``band`` of the setpoint (``recovery_s``, ``recovery_max_s``), plus the step metrics
    from the first event to the second;
  - ``rate``: ``rate``, ``rate_target``, ``speed``, ``min_speed`` (tags), ``band``: the
    share of the time the robot moves at or above the minimum speed that the rate is
    within ``band`` of its target (``rate_within_5pct_share``);
  - ``fault``: ``fault_at``, ``ack_at``, ``band``: the time from the fault until the pump
    is off and every section closed (``stop_time_s``) and from the acknowledgment until
    the flow is back within the band for good (``recovery_after_ack_s``);

* ``columns``: more tags for the CSV; ``goals``: ``{metric: {max|min|abs_max: x,
  controllers: [...]}}``; ``paper``: the paper's figures per controller, for the report.

Pure: reads the YAML file, no clock, no engine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

__all__ = [
    "CONTROLLERS",
    "SCENARIO_FILE",
    "Event",
    "Goal",
    "Measure",
    "Scenario",
    "ScenarioError",
    "load_scenarios",
]

SCENARIO_FILE = Path(__file__).with_name("scenarios.yaml")
CONTROLLERS = ("pid", "fuzzy", "vufuzzy")
EVENT_KINDS = ("write", "fault", "clog", "speed", "speed_profile")
MEASURE_KINDS = ("step", "recovery", "rate", "fault")
_SCENARIO_KEYS = {"description", "project", "controllers", "duration_s", "events", "measure",
                  "columns", "goals", "paper"}
_MEASURE_KEYS = {"kind", "pv", "setpoint", "u", "t_step", "final_window_s", "final_is_setpoint",
                 "band", "rate",
                 "rate_target", "speed", "min_speed", "fault_at", "ack_at"}


class ScenarioError(ValueError):
    """A scenario file entry is malformed; the message names the scenario and the key."""


_FAULTS = {0: "cleared", 1: "stuck", 2: "wire break", 3: "drift"}


@dataclass(frozen=True)
class Event:
    t_s: float
    kind: str  # one of EVENT_KINDS
    args: dict[str, Any]

    def text(self) -> str:
        """A short label for plots and tables."""
        a = self.args
        if self.kind == "write":
            return ", ".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}"
                             for k, v in a.items())
        if self.kind == "fault":
            return f"{a.get('sensor')} sensor: {_FAULTS.get(a.get('code', -1), a.get('code'))}"
        if self.kind == "clog":
            nozzles = a.get("nozzles")
            where = (f"section {a['section']}" if "section" in a
                     else "every nozzle" if nozzles is None
                     else "nozzle " + ", ".join(str(n) for n in nozzles))
            return f"{where} clogged {100 * float(a.get('fraction', 0)):.0f} %"
        if self.kind == "speed":
            return f"speed -> {a.get('kmh')} km/h"
        return "speed profile " + ("field pass" if "field_pass" in a else "set")


@dataclass(frozen=True)
class Measure:
    kind: str
    pv: str
    setpoint: str
    u: str
    t_step: float | None = None
    final_window_s: float = 0.0
    final_is_setpoint: bool = False
    band: float = 0.05
    rate: str = ""
    rate_target: str = ""
    speed: str = ""
    min_speed: str = ""
    fault_at: float = math.nan
    ack_at: float = math.nan


@dataclass(frozen=True)
class Goal:
    metric: str
    bound: str  # max | min | abs_max
    value: float
    controllers: tuple[str, ...] = ()  # empty: every controller

    def applies(self, controller: str | None) -> bool:
        return not self.controllers or controller in self.controllers

    def met(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        if self.bound == "max":
            return value <= self.value
        if self.bound == "min":
            return value >= self.value
        return abs(value) <= self.value

    def text(self) -> str:
        sign = {"max": "<=", "min": ">=", "abs_max": "abs <="}[self.bound]
        return f"{sign} {self.value:g}"


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    project: str  # default | paper
    duration_s: float
    events: tuple[Event, ...]
    measure: Measure
    columns: tuple[str, ...] = ()
    goals: tuple[Goal, ...] = ()
    controllers: tuple[str, ...] = ()
    paper: dict[str, dict[str, float]] | None = None

    @property
    def default_controller(self) -> str | None:
        for c in self.controllers:
            if c != "pid":
                return c
        return self.controllers[0] if self.controllers else None

    def goals_for(self, controller: str | None) -> tuple[Goal, ...]:
        return tuple(g for g in self.goals if g.applies(controller))


def _fail(name: str, msg: str) -> ScenarioError:
    return ScenarioError(f"scenario '{name}': {msg}")


def _number(name: str, key: str, v: object) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise _fail(name, f"{key} must be a finite number, not {v!r}")
    return float(v)


def _event(name: str, d: object) -> Event:
    if not isinstance(d, dict) or "t" not in d or len(d) != 2:
        raise _fail(name, f"an event is {{t: seconds, KIND: args}}, not {d!r}")
    t = _number(name, "event t", d["t"])
    (kind,) = (k for k in d if k != "t")
    if kind not in EVENT_KINDS:
        raise _fail(name, f"unknown event '{kind}'; use one of {', '.join(EVENT_KINDS)}")
    args = d[kind]
    if not isinstance(args, dict):
        raise _fail(name, f"the arguments of a {kind} event are a mapping, not {args!r}")
    return Event(t, kind, dict(args))


def _measure(name: str, d: object) -> Measure:
    if not isinstance(d, dict):
        raise _fail(name, "measure must be a mapping")
    unknown = set(d) - _MEASURE_KEYS
    if unknown:
        raise _fail(name, f"unknown measure key(s) {sorted(unknown)}")
    if d.get("kind") not in MEASURE_KINDS:
        raise _fail(name, f"measure.kind must be one of {', '.join(MEASURE_KINDS)}")
    for key in ("pv", "setpoint", "u"):
        if not isinstance(d.get(key), str):
            raise _fail(name, f"measure.{key} must name a tag")
    m = Measure(**d)
    if m.kind == "rate" and not (m.rate and m.rate_target and m.speed):
        raise _fail(name, "a rate measure names rate, rate_target and speed tags")
    if m.kind == "fault" and not (math.isfinite(m.fault_at) and math.isfinite(m.ack_at)):
        raise _fail(name, "a fault measure gives fault_at and ack_at (s)")
    return m


def _goals(name: str, d: object) -> tuple[Goal, ...]:
    if d is None:
        return ()
    if not isinstance(d, dict):
        raise _fail(name, "goals must be a mapping of metric -> {max|min|abs_max: x}")
    out = []
    for metric, spec in d.items():
        if not isinstance(spec, dict):
            raise _fail(name, f"goal {metric} must be a mapping")
        ctrl = tuple(spec.get("controllers", ()))
        bounds = [k for k in spec if k != "controllers"]
        if len(bounds) != 1 or bounds[0] not in ("max", "min", "abs_max"):
            raise _fail(name, f"goal {metric} needs exactly one of max, min, abs_max")
        out.append(Goal(metric, bounds[0], _number(name, f"goal {metric}", spec[bounds[0]]),
                        ctrl))
    return tuple(out)


def _scenario(name: str, d: object) -> Scenario:
    if not isinstance(d, dict):
        raise _fail(name, "must be a mapping")
    unknown = set(d) - _SCENARIO_KEYS
    if unknown:
        raise _fail(name, f"unknown key(s) {sorted(unknown)}")
    project = d.get("project", "default")
    if project not in ("default", "paper"):
        raise _fail(name, f"project must be default or paper, not {project!r}")
    controllers = tuple(d.get("controllers", ()))
    bad = [c for c in controllers if c not in CONTROLLERS]
    if bad:
        raise _fail(name, f"unknown controller(s) {bad}; use {', '.join(CONTROLLERS)}")
    duration = _number(name, "duration_s", d.get("duration_s"))
    if duration <= 0:
        raise _fail(name, "duration_s must be > 0")
    events = tuple(sorted((_event(name, e) for e in d.get("events", ())),
                          key=lambda e: e.t_s))
    if any(not 0.0 <= e.t_s < duration for e in events):
        raise _fail(name, "every event must happen within 0 <= t < duration_s")
    return Scenario(
        name=name,
        description=" ".join(str(d.get("description", "")).split()),
        project=project,
        duration_s=duration,
        events=events,
        measure=_measure(name, d.get("measure")),
        columns=tuple(d.get("columns", ())),
        goals=_goals(name, d.get("goals")),
        controllers=controllers,
        paper=d.get("paper"),
    )


def load_scenarios(path: str | Path | None = None) -> dict[str, Scenario]:
    """All scenarios of ``path`` (default: ``scenarios.yaml`` beside this module), by name."""
    file = Path(path) if path is not None else SCENARIO_FILE
    data = yaml.safe_load(file.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ScenarioError(f"{file}: a scenario file is a mapping of name -> scenario")
    return {str(name): _scenario(str(name), d) for name, d in data.items()}
