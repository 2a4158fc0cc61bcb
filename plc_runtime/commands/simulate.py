"""plc-runtime simulate | report: scenario runs on the virtual clock, the paper's report."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

from ..project.loader import ConfigError
from . import positive_seconds

UNITS = {"overshoot_pct": "%", "overshoot_paper_pct": "%", "peak_time_s": "s",
         "rise_time_s": "s", "settling_time_s": "s", "recovery_s": "s", "recovery_max_s": "s",
         "stop_time_s": "s", "recovery_after_ack_s": "s", "time_counted_s": "s",
         "rate_within_5pct_share": "(0..1)"}
LABELS = {"overshoot_pct": "overshoot (of the step)",
          "overshoot_paper_pct": "overshoot (paper: of the final value)",
          "peak": "peak", "peak_time_s": "peak time", "rise_time_s": "rise time 10-90 %",
          "settling_time_s": "settling time 2 %", "iae": "IAE", "itae": "ITAE",
          "steady_state_error": "steady-state error",
          "rate_within_5pct_share": "rate within +-5 % of target (share of time)"}
LONG_RUN_S = 10.0  # scenarios at least this long get a progress bar


def register(sub: Any) -> None:
    p = sub.add_parser("simulate", help="run a scenario on the virtual clock and measure it")
    p.add_argument("scenario", nargs="?", help="scenario name (see --list)")
    p.add_argument("--list", action="store_true", help="list the scenarios")
    p.add_argument("--config", "-c", metavar="FILE",
                   help="project file (default: hmi_tags.yaml here, else the shipped "
                   "default project; its paper.yaml for paper-*)")
    p.add_argument("--controller", choices=["pid", "fuzzy", "vufuzzy"],
                   help="paper scenarios: the controller (default fuzzy)")
    p.add_argument("--duration", type=positive_seconds, metavar="S", help="run S seconds instead")
    p.add_argument("--csv", metavar="FILE", help="write the run (t,setpoint,pv,u,...) as CSV")
    p.add_argument("--plot", metavar="FILE.png", help="write a plot of the run")
    p.add_argument("--json", metavar="FILE", help="write the metrics as one JSON object")
    p.add_argument("--check", action="store_true", help="exit 1 if a goal is not met")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("report", help="run the paper's experiments and write the report")
    p.add_argument("what", choices=["paper"], help="paper: Tables 2/3 and the control goals")
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (report/)")
    p.add_argument("--config", "-c", metavar="FILE", help="spray project (hmi_tags.yaml)")
    p.add_argument("--no-spray", action="store_true", help="only the paper's scenarios")
    p.set_defaults(func=cmd_report)


def _quiet(args: argparse.Namespace) -> None:
    """The binding and state messages of INFO are noise around a metrics table."""
    if getattr(args, "log_level", "INFO") == "INFO":
        logging.getLogger().setLevel(logging.WARNING)


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(_fmt(x) for x in v)
    return str(v)


def cmd_simulate(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
    from rich.table import Table

    from sim_plant.scenarios import ScenarioError, load_scenarios

    from ..reports.scenario import run_scenario

    _quiet(args)
    out = Console()
    err = Console(stderr=True)
    scenarios = load_scenarios()
    if args.list or not args.scenario:
        table = Table("scenario", "project", "duration (s)", "description", box=None)
        for item in scenarios.values():
            table.add_row(item.name, item.project, f"{item.duration_s:g}", item.description)
        out.print(table)
        return 0 if args.list else 2
    sc = scenarios.get(args.scenario)
    if sc is None:
        print(f"no scenario '{args.scenario}'; use one of {', '.join(scenarios)}",
              file=sys.stderr)
        return 2
    duration = args.duration if args.duration is not None else sc.duration_s
    show = duration >= LONG_RUN_S and err.is_terminal
    try:
        with Progress(TextColumn(f"{sc.name}"), BarColumn(),
                      TextColumn("{task.completed:.1f}/{task.total:.1f} s virtual"),
                      TimeRemainingColumn(), console=err, transient=True,
                      disable=not show) as bar:
            task = bar.add_task("run", total=duration)
            run = run_scenario(sc, args.config, args.controller, duration,
                               progress=lambda done, total: bar.update(task, completed=done))
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        return 2
    except (ScenarioError, OSError) as exc:
        print(f"plc-runtime simulate: {exc}", file=sys.stderr)
        return 2
    goals = {g.metric: (g, ok) for g, _v, ok in run.goals}
    title = f"{sc.name}" + (f" ({run.controller})" if run.controller else "")
    table = Table("metric", "value", "unit", "goal", "", title=title)
    for key, value in run.metrics.items():
        if key in ("initial", "reference", "t_step_s") or key.startswith("u_") or value is None:
            continue
        unit = UNITS.get(key, "")
        if not unit and key in ("peak", "steady_state_error", "final"):
            unit = run.pv_unit
        if key in ("iae", "itae") and run.pv_unit:
            unit = f"{run.pv_unit}*s" + ("^2" if key == "itae" else "")
        g = goals.get(key)
        table.add_row(LABELS.get(key, key), _fmt(value), unit, g[0].text() if g else "",
                      ("met" if g[1] else "NOT MET") if g else "")
    out.print(table)
    if args.csv:
        run.write_csv(args.csv)
    if args.json:
        Path(args.json).write_text(json.dumps(run.json(), indent=2) + "\n", encoding="utf-8")
    if args.plot:
        _plot(run, args.plot)
    return 1 if args.check and not run.passed else 0


def _plot(run: Any, path: str) -> None:
    from sim_plant.plots import plot_paper

    from ..reports.paper import WINDOWS, _plot_spray

    sc = run.scenario
    if sc.project == "paper":
        plot_paper({run.controller: run.columns()}, f"{sc.name}: {sc.description}", path,
                   WINDOWS.get(sc.name, [(0.0, float(run.data["t"][-1]), "")]))
    else:
        _plot_spray(run, Path(path))


def cmd_report(args: argparse.Namespace) -> int:
    from sim_plant.scenarios import ScenarioError

    from ..reports.paper import paper_report

    _quiet(args)
    try:
        rep = paper_report(args.out, spray_config=args.config, spray=not args.no_spray,
                           progress=lambda what: print(f"running {what}", file=sys.stderr))
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        return 2
    except (ScenarioError, OSError) as exc:
        print(f"plc-runtime report: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {len(rep.files)} file(s) to {rep.out_dir}/ (report.md); "
          f"goals {'met' if rep.goals_met else 'NOT all met'}")
    return 0
