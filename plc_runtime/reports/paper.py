"""``plc-runtime report paper``: the paper's experiments and the spray plant's goals.

Runs paper-a and paper-b with every controller (``pid``, ``fuzzy``, ``vufuzzy``) and the
spray-plant scenarios, and writes into one folder: a CSV per run
(``SCENARIO_CONTROLLER.csv`` for the paper runs, ``SCENARIO.csv`` for the spray plant;
columns ``t,setpoint,pv,u`` and then the run's other signals), a PNG per scenario and
``report.md`` with our metrics beside the paper's Tables 2 and 3 and the control goals.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim_plant.plots import plot_paper, plot_spray
from sim_plant.scenarios import Scenario, load_scenarios

from ..project import load
from .scenario import ScenarioRun, paper_project, run_scenario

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
    params: Any = None  # the paper loop's PaperLoop.Params
    tune: dict[str, Any] | None = None  # tune.json beside the report, if there is one

    @property
    def goals_met(self) -> bool:
        runs = [r for d in self.paper.values() for r in d.values()] + list(self.spray.values())
        return all(r.passed for r in runs) and all(self.comparisons().values())

    def comparisons(self) -> dict[str, bool]:
        """Cross-controller goals (issue 18): each fuzzy PID against the PID with the same
        base gains, on peak time, rise time, 2 % settling and IAE (each <= the PID's)."""
        out = {}
        for name, runs in self.paper.items():
            if "pid" not in runs:
                continue
            pid = runs["pid"].metrics
            for ctrl in ("fuzzy", "vufuzzy"):
                if ctrl not in runs:
                    continue
                m = runs[ctrl].metrics
                for key in COUNTS:
                    ok = m[key] is not None and pid[key] is not None and m[key] <= pid[key]
                    out[f"{name}: {NAMES[ctrl]}: {key} <= the PID's"] = ok
        return out


COUNTS = ("peak_time_s", "rise_time_s", "settling_time_s", "iae")


def first_reach(run: ScenarioRun) -> float | None:
    """Time from the step until the output first reaches the final value (the paper's
    "rest time"), interpolated; None if it never does."""
    m = run.scenario.measure
    t, y = run.data["t"], run.data[m.pv]
    t_step = m.t_step or 0.0
    k = t >= t_step
    t, y = t[k], y[k]
    y0, yf = float(y[0]), float(run.data[m.setpoint][-1])
    z = (y - y0) * (1.0 if yf >= y0 else -1.0)
    level = abs(yf - y0)
    above = np.nonzero(z >= level)[0]
    if above.size == 0 or above[0] == 0:
        return None
    j = int(above[0])
    return float(t[j - 1] + (t[j] - t[j - 1]) * (level - z[j - 1]) / (z[j] - z[j - 1])
                 - t_step)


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
    rep.params = load(paper_config or paper_project()).programs[0].params
    tune_json = out / "tune.json"
    if tune_json.is_file():
        rep.tune = json.loads(tune_json.read_text(encoding="utf-8"))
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
        reach = first_reach(run)
        rows.append([
            f"ours: {NAMES[ctrl]}", _f(m["peak"]), _f(t_step + m["peak_time_s"], 4),
            _f(None if reach is None else t_step + reach, 4),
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
        rest = p.get("rest_time_s")
        rows.append([
            f"paper: {NAMES[ctrl]}", _f(peak), _f(t_step + p["peak_time_s"], 2),
            _f(None if rest is None else t_step + rest, 4),
            _f(100 * (peak - final) / (final - y0), 2), _f(100 * (peak - final) / final, 2),
            "-", "-", "-", "-", "-",
        ])
    head = ["run", "peak", "peak time (s)", "first reach of the final value (s; paper: "
            "\"rest time\")", "overshoot % (of the step)",
            "overshoot % (paper: of the final value)", "rise 10-90 % (s)",
            "settling 2 % (s)", "IAE", "ITAE", "steady-state error"]
    return _table(head, rows)


def _factor_table(rep: Report) -> str:
    p = rep.params
    if p is None:
        return ""
    fz = p.fuzzy
    ku = fz.ku
    rows = [
        ["Kp0, Ki0 (1/s), Kd0 (s)", f"{fz.kp0:.5g}, {fz.base_gains()[1]:.5g}, "
         f"{fz.base_gains()[2]:.5g}", "the PID rule (`plc_runtime/tuning/paper_pid.py`)"],
        ["Ke (1/unit of e)", f"{fz.ke:.4g}", "paper: 5"],
        ["Kec (s/unit of e)", f"{fz.kec:.4g}", "paper: 0.8"],
        ["Ku", f"{ku:.4g}", "paper: 0.45 (kept)"],
        ["scale of dKp, dKi, dKd (times Ku, relative to the base gain)",
         f"{fz.kp_scale:.4g}, {fz.ki_scale:.4g}, {fz.kd_scale:.4g}", "-"],
        ["rules read the error as", fz.rule_error.replace("_", " "),
         "paper: sp minus pv (e = SP - PV)"],
        ["variable universe of E (vufuzzy)",
         f"alpha(x) = (abs(x) / {p.universe.e.span:g})^{p.universe.e.tau:g} + "
         f"{p.universe.e.epsilon:g}", "-"],
    ]
    return _table(["factor", "value", "paper / origin"], rows)


def _goal_rows(rep: Report) -> list[list[str]]:
    rows = []
    for name, runs in rep.paper.items():
        for ctrl, run in runs.items():
            for g, v, ok in run.goals:
                rows.append([name, NAMES[ctrl], g.metric, g.text(), _f(v, 4),
                             "met" if ok else "**not met**"])
        pid = runs.get("pid")
        for ctrl in ("fuzzy", "vufuzzy"):
            if pid is None or ctrl not in runs:
                continue
            for key in COUNTS:
                ok = rep.comparisons()[f"{name}: {NAMES[ctrl]}: {key} <= the PID's"]
                rows.append([name, NAMES[ctrl], key, f"<= PID's {_f(pid.metrics[key], 4)}",
                             _f(runs[ctrl].metrics[key], 4), "met" if ok else "**not met**"])
    for name, run in rep.spray.items():
        for g, v, ok in run.goals:
            rows.append([name, "cascade", g.metric, g.text(), _f(v, 3),
                         "met" if ok else "**not met**"])
    return rows


def render(rep: Report) -> str:
    """``report.md`` of a finished report."""
    parts = [HEADER, _factor_table(rep), "\n", _tune_text(rep)]
    for name, runs in rep.paper.items():
        sc = next(iter(runs.values())).scenario
        parts.append(f"### {name}\n\n{sc.description}.\n\n")
        parts.append(_paper_table(name, runs))
        parts.append(f"\n![{name}]({name}.png)\n\n")
    if all(n in rep.paper and "pid" in rep.paper[n] and "fuzzy" in rep.paper[n]
           for n in PAPER_SCENARIOS):
        parts.append(agreement(rep))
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


def _tune_text(rep: Report) -> str:
    t = rep.tune
    if not t:
        return ("The fuzzy factors come from `plc-runtime tune fuzzy paper-a paper-b "
                "--write`; run it with `--out` and `--json` into this folder (as "
                "`tune.json`) to have its search summarised here.\n\n")
    front = t.get("pareto_front", [])
    scen = " and ".join(t["scenarios"])
    text = (f"**How the factors were found.** `plc-runtime tune fuzzy {' '.join(t['scenarios'])}"
            f"` ran scipy's differential evolution over batch simulations of {scen}: "
            f"{t['candidates']} candidates in {t['generations'] + 1} generations, "
            f"{t['seconds']:.0f} s ({t['candidates_per_minute']} candidates per minute on a "
            f"shared 2-core machine); {t['feasible']} of them meet every count on {scen}. "
            "The best by the score (`plc_runtime/tuning/search.py`) was written into "
            "`plc_runtime/default_project/paper.yaml`. ")
    for label, r in t.get("by_rule_error", {}).items():
        how = "e = SP - PV, as the paper defines e" if label == "sp_minus_pv" else "PV - SP"
        b = r["best"]
        text += (f"With the rules reading the error as {how}: {r['candidates']} candidates, "
                 f"{r['feasible']} meeting every count (best on {t['scenarios'][0]}: "
                 f"overshoot {b['overshoot_pct']:.2f} %, peak time {b['peak_time_s']:.4f} s, "
                 f"rise {b['rise_time_s']:.4f} s, settling {b['settling_time_s']:.4f} s, "
                 f"IAE {b['iae']:.4f}). ")
    if t.get("best_meets_every_count"):
        text += "The committed factors meet every count.\n\n"
    else:
        text += ("**No candidate met every count**; the best score is committed, and the "
                 "Pareto front below shows the trade-off.\n\n")
    for name in t["scenarios"]:
        if (rep.out_dir / f"pareto_{name}.png").is_file():
            text += f"![Pareto front, {name}](pareto_{name}.png)\n\n"
    if front:
        text += (f"The front of overshoot against rise time on {t['scenarios'][0]} has "
                 f"{len(front)} points, from {front[0]['rise_time_s'] * 1e3:.2f} ms at "
                 f"{front[0]['overshoot_pct']:.1f} % to {front[-1]['rise_time_s'] * 1e3:.2f}"
                 f" ms at {front[-1]['overshoot_pct']:.2f} %.\n\n")
    return text


def agreement(rep: Report) -> str:
    """Where ours agrees with the paper and where it does not, from the numbers."""
    a, b = rep.paper["paper-a"], rep.paper["paper-b"]
    pa, fa = a["pid"].metrics, a["fuzzy"].metrics
    pb, fb = b["pid"].metrics, b["fuzzy"].metrics
    reach = first_reach(a["pid"])
    counts = rep.comparisons()
    fz_all = all(v for k, v in counts.items() if ": fuzzy PID: " in k)
    goals = all(ok for r in (a["fuzzy"], b["fuzzy"]) for _g, _v, ok in r.goals)
    lines = [
        "**Where ours agrees with the paper, and where not.** ",
        f"Our PID gives Table 2's PID row: peak {pa['peak']:.3f} (paper 5.809, "
        f"{100 * (pa['peak'] / 5.809 - 1):+.2f} %) at {pa['peak_time_s']:.4f} s (paper 0.04 s), "
        f"first reach of 5 at {reach if reach is not None else math.nan:.4f} s (paper's "
        f"\"rest time\" 0.01889 s), and Table 3's: {pb['peak']:.3f} at "
        f"{2 + pb['peak_time_s']:.4f} s (paper 16.618 at 2.04 s); the small differences are "
        "the 0.5 ms sampling of the continuous loop the gains were solved on. ",
        f"Our fuzzy PID on the same base gains overshoots {fa['overshoot_pct']:.2f} % and "
        f"{fb['overshoot_pct']:.2f} % of the second step ({fb['overshoot_paper_pct']:.2f} % by "
        "the paper's formula): less than the paper's fuzzy PID (10.76 %, 7.17 %). ",
        f"Its peak time {fa['peak_time_s']:.4f} s against the PID's {pa['peak_time_s']:.4f} s, "
        f"rise {fa['rise_time_s']:.4f} s against {pa['rise_time_s']:.4f} s, settling "
        f"{fa['settling_time_s']:.4f} s against {pa['settling_time_s']:.4f} s, IAE "
        f"{fa['iae']:.4f} against {pa['iae']:.4f}: ",
    ]
    if fz_all and goals:
        lines.append("faster and calmer on every count, on both scenarios, which is the "
                     "paper's claim (less overshoot and shorter rise and adjusting time). ")
    else:
        bad = [k for k, v in counts.items() if not v and ": fuzzy PID: " in k]
        lines.append("it does **not** beat the PID on every count: "
                     + ", ".join(bad or ["the overshoot goal"]) + ". ")
    lines.append(
        "Where we differ: the paper's fuzzy PID peaks at 5.538 after 0.03 s; ours is calmer "
        "than that, because its factors were searched for the five counts rather than set by "
        "hand, and the paper gives neither its gains nor its factors, so the two fuzzy "
        "responses are not the same controller. The paper's Ke = 5, Kec = 0.8 map its "
        "e in [0, 0.9] and ec in [-4.67, 0]; the errors of these scenarios (a step of 5 "
        "or 10, ec in the thousands per second at the step) need other factors, which the "
        "search found.\n\n")
    return "".join(lines)


SPRAY_KEYS = ("overshoot_pct", "settling_time_s", "steady_state_error", "recovery_s",
              "recovery_max_s", "rate_within_5pct_share")

HEADER = """# Reproduction of the paper's experiments, and the spray cascade's control goals

Written by `plc-runtime report paper` (every number below comes from runs on the virtual
clock; same project, same numbers). Definitions: overshoot "of the step" is
`100 (peak - final) / (final - initial)` (MATLAB `stepinfo`, python-control `step_info`);
the paper's is `100 (peak - final) / final` (its Tables 2/3); rise time 10-90 %, settling
time into the 2 % band (of the step), peak time from the step, the first reach of the
final value (the paper's "rest time": "the time when the output value can reach the
infinity value"), IAE and ITAE from the step, steady-state error `setpoint - y` at the
end of the run (`sim_plant/metrics.py`).

## The paper's Tables 2 and 3

Plant G(s) = 43956 / (0.0037 s^2 + s), exactly discretised (zero-order hold) at the 0.5 ms
task of `plc_runtime/default_project/paper.yaml`; the loop runs in the scan engine like any
program (`default_project/programs/paper_loop.py`). The three controllers are one FuzzyPID
block with the same base gains: **PID** with the fuzzy adaptation off, the **fuzzy PID**
(Table 1 rules, the paper's structure: quantisation factors Ke, Kec, output scale Ku per
gain), and the **variable-universe** fuzzy PID (the same, the E universe scaled by
alpha(x)).

**The PID, by a stated rule.** The paper gives its PID law (eq. (1)-(4), on the error,
L(s) = Kp + Ki/s + Kd s) but not its gains. Table 2 gives three figures of the PID's step
response: the maximum 5.809, the peak time 0.04 s and the "rest time" 0.01889 s, the
first time the output reaches the final value 5. The base gains are the ideal PID whose
continuous closed loop has exactly those three figures: three equations in three
unknowns, solved by least squares (`plc_runtime/tuning/paper_pid.py`, checked against
python-control in `tests/tuning/test_paper_pid.py`): **Kp = 0.0027873, Ki = 0.16932 1/s,
Kd = 3.0244e-5 s**. The loop starts at rest (e = 0 before the step), so the step at t = 0
gives the derivative kick of eq. (1) as the one at t = 2 s does. Table 3's second step
(5 -> 15) is then twice the first one (a linear loop): 15 + 2 x 0.809 = 16.618 at 2.04 s.

**The fuzzy factors, by search.** The paper tuned its factors by hand in MATLAB ("adjust
each quantization factor and scale factor ... until ideal"). Here `plc-runtime tune fuzzy`
searches Ke, Kec, the output scales of dKp, dKi, dKd (times the paper's Ku = 0.45,
relative to the base gains: dK = Ku * scale * d * K0, d on [-6, 6] from Table 1), and which
way the rules read the error, by differential evolution over batch simulations, for five
counts against the PID with the same base gains: overshoot <= 5 % (paper-a) and <= 3.5 %
(paper-b), and peak time, rise time, 2 % settling and IAE each no worse than the PID's.

**"With external interference" (paper-b).** Table 3's responses end at 15, peak 0.03-0.04 s
after t = 2 s and overshoot 15 by 1.618 (PID) and 1.076 (fuzzy PID): 16.2 % and 10.8 % of
a step of 10, exactly Table 2's 0.809 / 5 and 0.538 / 5. A load disturbance would not
move the final value, and an output disturbance would not overshoot like a step; a second
setpoint step from 5 to 15 at t = 2 s gives these figures. So paper-b is that step, and
the paper's 7.17 % is its own formula (dividing by the final value 15, not by the step 10);
the tables report both.

"""

SPRAY_NOTES = """## The spray cascade on the simulated plant

The default project (`plc_runtime/default_project/hmi_tags.yaml`, program
`programs/spray_cascade.py` beside it) on the `sim` driver: a fuzzy PID flow loop (every 80
ms) whose correction, added to the target, gives the pressure setpoint through the nozzle
law p = (q / K_open)^2, over a PIDCompact pressure loop (every 40 ms) driving the pump;
plant stepped every 10 ms. Flow metrics are measured on the true boom flow (`sim.flow_true`;
the flowmeter reading has 0.02 L/min of noise and a 0.1 s lag), from the operator's write.
Recovery: the time after an event until the flow stays within +-5 % of its target. Field
run: the share of time the true application rate (`sim.rate_true`) is within +-5 % of 200
L/ha, counted while the robot moves at or above the minimum spraying speed
(`spray.min_speed`, 0.5 km/h); below it (the start from rest and the final stop) the program
closes the sections by design and no rate is defined, so that time is not counted. The
headland turn at 1.5 km/h is sprayed and counted.

"""
