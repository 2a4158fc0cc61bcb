"""``plc-runtime report paper``: the paper's experiments and the spray plant's goals.

Runs paper-a and paper-b with every controller (``pid``, ``fuzzy``, ``vufuzzy``) and the
spray-plant scenarios, and writes into one folder: a CSV per run
(``SCENARIO_CONTROLLER.csv`` for the paper runs, ``SCENARIO.csv`` for the spray plant;
columns ``t,setpoint,pv,u`` and then the run's other signals), a PNG per scenario and
``report.md`` with our metrics beside the paper's Tables 2 and 3 and the control goals.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_plant.plots import plot_paper, plot_spray
from sim_plant.scenarios import Scenario, load_scenarios

from .scenario import ScenarioRun, run_scenario

__all__ = ["PAPER_SCENARIOS", "SPRAY_SCENARIOS", "Report", "paper_report"]

PAPER_SCENARIOS = ("paper-a", "paper-b")
SPRAY_SCENARIOS = ("flow-step", "section-switch", "clogging", "field-run", "sensor-fault")
WINDOWS = {"paper-a": [(0.0, 0.08, "setpoint step 0 -> 5 at t = 0 (Table 2)")],
           "paper-b": [(0.0, 0.08, "setpoint step 0 -> 5 at t = 0"),
                       (2.0, 2.08, "second setpoint step 5 -> 15 at t = 2 s (Table 3)")]}
NAMES = {"pid": "PID", "fuzzy": "fuzzy PID", "vufuzzy": "variable-universe fuzzy PID"}
Progress = Callable[[str], None]


@dataclass
class Report:
    out_dir: Path
    paper: dict[str, dict[str, ScenarioRun]] = field(default_factory=dict)
    spray: dict[str, ScenarioRun] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)

    @property
    def goals_met(self) -> bool:
        runs = [r for d in self.paper.values() for r in d.values()] + list(self.spray.values())
        return all(r.passed for r in runs) and all(self.comparisons().values())

    def comparisons(self) -> dict[str, bool]:
        """Cross-controller goals: the fuzzy PID overshoots less than the PID (same gains)."""
        out = {}
        for name, runs in self.paper.items():
            if "pid" in runs and "fuzzy" in runs:
                out[f"{name}: fuzzy overshoot below the PID's"] = (
                    runs["fuzzy"].metrics["overshoot_pct"] < runs["pid"].metrics["overshoot_pct"]
                )
        return out


def _events(sc: Scenario) -> list[tuple[float, str]]:
    return [(e.t_s, e.text()) for e in sc.events if e.t_s > 0.0]


def paper_report(out_dir: str | Path, spray_config: str | Path | None = None,
                 paper_config: str | Path | None = None, spray: bool = True,
                 progress: Progress | None = None) -> Report:
    """Run everything and write the folder (see the module docstring)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scenarios = load_scenarios()
    rep = Report(out)
    for name in PAPER_SCENARIOS:
        sc = scenarios[name]
        runs: dict[str, ScenarioRun] = {}
        for ctrl in sc.controllers:
            if progress is not None:
                progress(f"{name} {ctrl}")
            run = run_scenario(sc, paper_config, controller=ctrl)
            path = out / f"{name}_{ctrl}.csv"
            run.write_csv(path)
            rep.files.append(path)
            runs[ctrl] = run
        rep.paper[name] = runs
        png = out / f"{name}.png"
        plot_paper({c: r.columns() for c, r in runs.items()},
                   f"{name}: {sc.description}", png, WINDOWS[name])
        rep.files.append(png)
    for name in SPRAY_SCENARIOS if spray else ():
        sc = scenarios[name]
        if progress is not None:
            progress(name)
        run = run_scenario(sc, spray_config)
        path = out / f"{name}.csv"
        run.write_csv(path)
        png = out / f"{name}.png"
        _plot_spray(run, png)
        rep.spray[name] = run
        rep.files += [path, png]
    md = out / "report.md"
    md.write_text(render(rep), encoding="utf-8")
    rep.files.append(md)
    return rep


def _plot_spray(run: ScenarioRun, png: Path) -> None:
    sc = run.scenario
    cols = run.columns()
    rate, counted = None, None
    if sc.measure.kind == "rate":
        rate = float(run.data[sc.measure.rate_target][-1])
        speed = run.data[sc.measure.speed]
        v_min = run.data[sc.measure.min_speed] if sc.measure.min_speed else 0.0 * speed
        counted = (speed >= v_min) & (speed > 0.0)
    plot_spray(cols, f"{sc.name}: {sc.description}", png, _events(sc), rate, counted)


# ----------------------------------------------------------------- markdown


def _f(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float | int | np.floating):
        return f"{float(v):.{digits}f}"
    if isinstance(v, list):
        return ", ".join(_f(x, digits) for x in v)
    return str(v)


def _table(head: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _paper_table(name: str, runs: dict[str, ScenarioRun]) -> str:
    sc = next(iter(runs.values())).scenario
    paper = sc.paper or {}
    t_step = sc.measure.t_step or 0.0
    rows = []
    for ctrl, run in runs.items():
        m = run.metrics
        rows.append([
            f"ours: {NAMES[ctrl]}", _f(m["peak"]), _f(t_step + m["peak_time_s"], 4),
            _f(m["overshoot_pct"], 2), _f(m["overshoot_paper_pct"], 2),
            _f(m["rise_time_s"], 4), _f(m["settling_time_s"], 4), _f(m["iae"], 4),
            _f(m["itae"], 5), _f(m["steady_state_error"], 4),
        ])
    for ctrl in ("pid", "fuzzy"):
        p = paper.get(ctrl)
        if not p:
            continue
        y0 = 5.0 if name == "paper-b" else 0.0
        final, peak = p["final"], p["peak"]
        rows.append([
            f"paper: {NAMES[ctrl]}", _f(peak), _f(t_step + p["peak_time_s"], 2),
            _f(100 * (peak - final) / (final - y0), 2), _f(100 * (peak - final) / final, 2),
            "-", "-", "-", "-", "-",
        ])
    head = ["run", "peak", "peak time (s)", "overshoot % (of the step)",
            "overshoot % (paper: of the final value)", "rise 10-90 % (s)",
            "settling 2 % (s)", "IAE", "ITAE", "steady-state error"]
    return _table(head, rows)


def _goal_rows(rep: Report) -> list[list[str]]:
    rows = []
    for name, runs in rep.paper.items():
        for ctrl, run in runs.items():
            for g, v, ok in run.goals:
                rows.append([name, NAMES[ctrl], g.metric, g.text(), _f(v, 2),
                             "met" if ok else "**not met**"])
    for text, ok in rep.comparisons().items():
        scen, what = text.split(": ", 1)
        rows.append([scen, "fuzzy vs PID", what, "fuzzy < PID", "",
                     "met" if ok else "**not met**"])
    for name, run in rep.spray.items():
        for g, v, ok in run.goals:
            rows.append([name, "cascade", g.metric, g.text(), _f(v, 3),
                         "met" if ok else "**not met**"])
    return rows


def render(rep: Report) -> str:
    """``report.md`` of a finished report."""
    parts = [HEADER]
    for name, runs in rep.paper.items():
        sc = next(iter(runs.values())).scenario
        parts.append(f"### {name}\n\n{sc.description}.\n\n")
        parts.append(_paper_table(name, runs))
        parts.append(f"\n![{name}]({name}.png)\n\n")
    if all(n in rep.paper for n in PAPER_SCENARIOS):
        a, b = rep.paper["paper-a"], rep.paper["paper-b"]
        parts.append(PAPER_NOTES.format(
            pid=a["pid"].metrics["overshoot_pct"], fz_a=a["fuzzy"].metrics["overshoot_pct"],
            fz_b=b["fuzzy"].metrics["overshoot_pct"],
            fz_b_paper=b["fuzzy"].metrics["overshoot_paper_pct"],
            vu_a=a["vufuzzy"].metrics["overshoot_pct"],
            vu_b=b["vufuzzy"].metrics["overshoot_pct"]))
    parts.append("## Control goals\n\n")
    parts.append(_table(["scenario", "controller", "metric", "goal", "ours", ""],
                        _goal_rows(rep)))
    parts.append("\nAll goals met.\n\n" if rep.goals_met else "\nSome goals are NOT met.\n\n")
    if rep.spray:
        parts.append(SPRAY_NOTES)
        for name, run in rep.spray.items():
            m = run.metrics
            parts.append(f"### {name}\n\n{run.scenario.description}.\n\n")
            keys = [k for k in (*SPRAY_KEYS, *run.metrics) if m.get(k) is not None
                    and k not in ("initial", "reference", "t_step_s", "final")]
            keys = list(dict.fromkeys(keys))
            parts.append(_table(["metric", "value"], [[k, _f(m[k], 3)] for k in keys]))
            parts.append(f"\n![{name}]({name}.png)\n\n")
    return "".join(parts)


SPRAY_KEYS = ("overshoot_pct", "settling_time_s", "steady_state_error", "recovery_s",
              "recovery_max_s", "rate_within_5pct_share")

HEADER = """# Reproduction of the paper's experiments, and the spray cascade's control goals

Written by `plc-runtime report paper` (every number below comes from runs on the virtual
clock; same project, same numbers). Definitions: overshoot "of the step" is
`100 (peak - final) / (final - initial)` (MATLAB `stepinfo`, python-control `step_info`);
the paper's is `100 (peak - final) / final` (its Tables 2/3); rise time 10-90 %, settling
time into the 2 % band (of the step), peak time from the step, IAE and ITAE from the step,
steady-state error `setpoint - y` at the end of the run (`sim_plant/metrics.py`).

## The paper's Tables 2 and 3

Plant G(s) = 43956 / (0.0037 s^2 + s), exactly discretised (zero-order hold) at the
0.5 ms task of `programs/paper.yaml`; the loop runs in the scan engine like any program
(`programs/paper_loop.py`). The three controllers are one FuzzyPID block with the same
base gains: **PID** with the fuzzy adaptation off, the paper's **fuzzy PID** (Table 1
rules, Ke = 5, Kec = 0.8, Ku = 0.45), and the **variable-universe** fuzzy PID (E universe
scaled by alpha(x) = (|x|/6)^0.5 + 0.1).

**Base gains, and the rule behind them.** The paper does not give its PID gains. We take
Kp0 = 0.006 ~ 1/(a K) = 1/(0.0037 * 43956): the proportional loop
K Kp0 / (s (a s + 1) + K Kp0) then has damping 0.5, whose textbook overshoot of 16 % is
the one of the paper's PID (Table 2: 16.2 %); Ki0 = 0.01 1/s and Kd0 = 2e-6 s are small
(the plant integrates: no integral action is needed for the setpoint; D on the
measurement). The fuzzy PIDs use the same base gains: the comparison isolates the gain
adaptation. The fuzzy system changes each gain relative to its base,
dK = Ku * scale * d * K0 with scales 0.3 / 0.5 / 6.5 for Kp / Ki / Kd (d on [-6, 6] from
the rules), chosen so that the rules' swing stays inside what each base gain can take.

**"With external interference" (paper-b).** Table 3's responses end at 15, peak 0.03-0.04 s
after t = 2 s and overshoot 15 by 1.618 (PID) and 1.076 (fuzzy PID): 16.2 % and 10.8 % of
a step of 10, exactly Table 2's 0.809 / 5 and 0.538 / 5. A load disturbance would not
move the final value, and an output disturbance would not overshoot like a step; a second
setpoint step from 5 to 15 at t = 2 s gives these figures. So paper-b is that step, and
the paper's 7.17 % is its own formula (dividing by the final value 15, not by the step 10);
the table reports both.

"""

PAPER_NOTES = """Our PID reproduces the paper's PID overshoot ({pid:.1f} % against 16.2 %) by the
rule above. Our fuzzy PID on the same base gains overshoots {fz_a:.1f} % (paper: 10.76 %)
and {fz_b:.1f} % of the second step ({fz_b_paper:.1f} % by the paper's formula; paper:
7.17 %); the variable-universe one {vu_a:.1f} % and {vu_b:.1f} %. The paper's peak times
(0.03-0.04 s) are later than ours; it gives neither its gains nor its solver settings. Its
"rest time" is not defined usefully (shorter than the peak time) and is not compared.

"""

SPRAY_NOTES = """## The spray cascade on the simulated plant

The default project (`hmi_tags.yaml`, program `programs/spray_cascade.py`) on the `sim`
driver: a fuzzy PID flow loop (every 80 ms) whose correction, added to the target, gives
the pressure setpoint through the nozzle law p = (q / K_open)^2, over a PIDCompact pressure
loop (every 40 ms) driving the pump; plant stepped every 10 ms. Flow metrics are measured
on the true boom flow (`sim.flow_true`; the flowmeter reading has 0.02 L/min of noise and
a 0.1 s lag), from the operator's write. Recovery: the time after an event until the flow
stays within +-5 % of its target. Field run: the share of time the true application rate
(`sim.rate_true`) is within +-5 % of 200 L/ha, counted while the robot moves at or above
the minimum spraying speed (`spray.min_speed`, 0.5 km/h); below it (the start from rest
and the final stop) the program closes the sections by design and no rate is defined, so
that time is not counted. The headland turn at 1.5 km/h is sprayed and counted.

"""
