"""plc-runtime tune fuzzy SCENARIO...: the fuzzy factors of the paper's loop, by search.

Differential evolution (scipy) over batch simulations (``plc_runtime.tuning``): every
candidate on every scenario named, scored against the PID with the same base gains.
Prints the best factors and their metrics beside the PID's, writes the Pareto front of
overshoot against rise time as a PNG (``--out``), the numbers as JSON (``--json``: keys
``candidates``, ``seconds``, ``best`` ...), and with ``--write`` puts the factors into the
project file (nothing else in it changes, as with ``user add``).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..project import ConfigError
from .user import UserEditError, _get, _insert_at, _splice, _validate, _write_atomic

LABELS = {"overshoot_pct": "overshoot % (of the step)",
          "overshoot_paper_pct": "overshoot % (paper: of the final value)",
          "peak": "peak", "peak_time_s": "peak time (s)", "rise_time_s": "rise 10-90 % (s)",
          "settling_time_s": "settling 2 % (s)", "iae": "IAE", "itae": "ITAE"}


def register(sub: Any) -> None:
    p = sub.add_parser("tune", help="find controller factors by a batch search")
    tsub = p.add_subparsers(dest="tune_command", required=True, metavar="WHAT")
    f = tsub.add_parser("fuzzy", help="the fuzzy factors of the paper's loop (paper-a, paper-b)")
    f.add_argument("scenario", nargs="+", help="paper-a and/or paper-b (all must be met)")
    f.add_argument("--config", "-c", metavar="FILE",
                   help="project file (default: the shipped paper.yaml)")
    f.add_argument("--budget", type=int, default=20000, metavar="N",
                   help="candidates to simulate (default 20000)")
    f.add_argument("--batch", type=int, default=2000, metavar="N",
                   help="candidates per generation (default 2000)")
    f.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    f.add_argument("--out", default="tune", metavar="DIR", help="folder of the PNG (tune/)")
    f.add_argument("--json", metavar="FILE", help="write the result as JSON")
    f.add_argument("--write", action="store_true",
                   help="put the best factors into the project file")
    f.set_defaults(func=cmd_tune_fuzzy)


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def result_json(res: Any) -> dict[str, Any]:
    """The JSON document of a search (``--json``)."""
    from ..tuning.batch import METRICS
    from ..tuning.search import RULE_ERRORS, pareto_front

    best = {**res.best_factors(), **{k: _num(v) for k, v in res.best_metrics(0).items()}}
    per = {name: {"best": {k: _num(v) for k, v in res.best_metrics(i).items()},
                  "pid": {k: _num(v) for k, v in res.pid[i].items()},
                  "overshoot_goal_pct": res.goals[i]}
           for i, name in enumerate(res.scenarios)}
    m0 = res.metrics[0]
    front = pareto_front(m0["rise_time_s"], m0["overshoot_pct"])
    by_rule: dict[str, Any] = {}
    for code, label in enumerate(RULE_ERRORS):
        k = res.factors["rule_error"] == code
        if not k.any():
            continue
        i = int(np.flatnonzero(k)[np.argmin(res.score[k])])
        by_rule[label] = {"candidates": int(k.sum()), "feasible": int((res.feasible & k).sum()),
                          "best_score": float(res.score[i]),
                          "best": {m: _num(float(res.metrics[0][m][i])) for m in METRICS}}
    return {
        "scenarios": list(res.scenarios),
        "candidates": res.candidates,
        "seconds": round(res.seconds, 3),
        "candidates_per_minute": round(res.rate_per_min),
        "generations": res.generations,
        "feasible": int(res.feasible.sum()),
        "best_meets_every_count": bool(res.feasible[res.best]),
        "best": best,
        "by_scenario": per,
        "by_rule_error": by_rule,
        "pareto_front": [{"rise_time_s": float(m0["rise_time_s"][i]),
                          "overshoot_pct": float(m0["overshoot_pct"][i]),
                          "meets_every_count": bool(res.feasible[i])} for i in front],
    }


def write_pareto(res: Any, out_dir: Path) -> list[Path]:
    from sim_plant.plots import plot_pareto

    from ..tuning.search import pareto_front

    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    for i, name in enumerate(res.scenarios):
        m = res.metrics[i]
        front = pareto_front(m["rise_time_s"], m["overshoot_pct"])
        path = out_dir / f"pareto_{name}.png"
        marks = {"PID (same base gains)": (res.pid[i]["rise_time_s"],
                                           res.pid[i]["overshoot_pct"]),
                 "best fuzzy PID": (m["rise_time_s"][res.best], m["overshoot_pct"][res.best])}
        plot_pareto(m["overshoot_pct"], m["rise_time_s"], res.feasible, front, path,
                    f"{name}: {res.candidates} candidates by differential evolution; "
                    f"{int(res.feasible.sum())} meet every count on "
                    f"{' and '.join(res.scenarios)}", marks, goal=res.goals[i],
                    rise_limit=res.pid[i]["rise_time_s"])
        files.append(path)
    return files


def cmd_tune_fuzzy(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )
    from rich.table import Table

    from sim_plant.scenarios import ScenarioError, load_scenarios

    from ..project import load
    from ..reports.scenario import paper_project
    from ..tuning.search import search

    if getattr(args, "log_level", "INFO") == "INFO":
        logging.getLogger().setLevel(logging.WARNING)
    err = Console(stderr=True)
    out = Console()
    if args.budget < 1 or args.batch < 1:
        print("plc-runtime tune: --budget and --batch must be >= 1", file=sys.stderr)
        return 2
    scenarios = load_scenarios()
    missing = [s for s in args.scenario if s not in scenarios]
    if missing:
        print(f"plc-runtime tune: no scenario {', '.join(missing)}; use paper-a, paper-b",
              file=sys.stderr)
        return 2
    path = Path(args.config) if args.config else paper_project()
    try:
        cfg = load(path)
        prog = next((p for p in cfg.programs if hasattr(p.params, "fuzzy")), None)
        if prog is None:
            print(f"plc-runtime tune: {path} has no program with fuzzy parameters",
                  file=sys.stderr)
            return 2
        dt = cfg.tasks[0].interval_ms / 1000.0
        with Progress(TextColumn("tune fuzzy"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("candidates"), TimeRemainingColumn(), console=err,
                      transient=True, disable=not err.is_terminal) as bar:
            task = bar.add_task("search", total=args.budget)
            res = search(prog.params.fuzzy, [scenarios[s] for s in args.scenario], dt,
                         args.budget, seed=args.seed, batch=args.batch,
                         progress=lambda done, total: bar.update(task, completed=done,
                                                                total=total))
    except ConfigError as exc:
        for issue in exc.issues:
            print(issue, file=sys.stderr)
        return 2
    except ScenarioError as exc:
        print(f"plc-runtime tune: {exc}", file=sys.stderr)
        return 2
    factors = res.best_factors()
    table = Table("factor", "value", title="best factors")
    for k, v in factors.items():
        table.add_row(k, v if isinstance(v, str) else f"{v:.6g}")
    out.print(table)
    for i, name in enumerate(res.scenarios):
        t = Table("metric", "PID", "fuzzy PID", title=name)
        best = res.best_metrics(i)
        for k, label in LABELS.items():
            t.add_row(label, f"{res.pid[i][k]:.5g}", f"{best[k]:.5g}")
        out.print(t)
    verdict = ("meets every count" if res.feasible[res.best]
               else "NO candidate met every count; this is the best score")
    out.print(f"{res.candidates} candidates in {res.seconds:.1f} s "
              f"({res.rate_per_min:,.0f}/min); {int(res.feasible.sum())} met every count; "
              f"best: {verdict}")
    files = write_pareto(res, Path(args.out))
    out.print("wrote " + ", ".join(str(f) for f in files))
    if args.json:
        Path(args.json).write_text(json.dumps(result_json(res), indent=2) + "\n",
                                   encoding="utf-8")
    if args.write:
        try:
            write_fuzzy_factors(path, factors)
        except ProjectEditError as exc:
            print(f"plc-runtime tune: {exc}", file=sys.stderr)
            return 2
        out.print(f"wrote the factors into {path}")
    return 0 if res.feasible[res.best] else 1



# --- --write: the factors into the project file, as text (as `user add` edits it) -------
# The YAML is composed to find where each value sits, only those scalars are replaced (a
# comment after a value stays), a missing key is added after the mapping's last key, and
# the edited text is loaded and validated before it atomically replaces the file.


class ProjectEditError(ValueError):
    """The project file cannot be edited safely; the message says what to do instead."""


def _node_at(root: yaml.Node | None, path: list[str | int]) -> yaml.MappingNode:
    if root is None:
        raise ProjectEditError("the project file is empty")
    node = root
    where = ""
    for key in path:
        where = f"{where}.{key}" if where else str(key)
        if isinstance(key, int):
            if not isinstance(node, yaml.SequenceNode) or key >= len(node.value):
                raise ProjectEditError(f"the project file has no '{where}'")
            node = node.value[key]
        else:
            found = _get(node, key)
            if found is None:
                raise ProjectEditError(f"the project file has no '{where}'")
            node = found[1]
    if not isinstance(node, yaml.MappingNode) or getattr(node, "flow_style", False) or (
            not node.value):
        raise ProjectEditError(f"'{where}' is not a block mapping with keys; edit it by hand")
    return node


def set_values(text: str, path: list[str | int], values: dict[str, str]) -> str:
    """``text`` with the mapping at ``path`` holding ``values`` (YAML scalars as text)."""
    root = yaml.compose(text, Loader=yaml.SafeLoader)
    node = _node_at(root, path)
    edits: list[tuple[int, int, str]] = []
    missing: list[str] = []
    for key, value in values.items():
        found = _get(node, key)
        if found is None:
            missing.append(key)
            continue
        v = found[1]
        if not isinstance(v, yaml.ScalarNode):
            raise ProjectEditError(f"'{key}' is not a plain value; edit it by hand")
        edits.append((v.start_mark.index, v.end_mark.index, value))
    for start, end, value in sorted(edits, reverse=True):
        text = text[:start] + value + text[end:]
    if missing:
        node = _node_at(yaml.compose(text, Loader=yaml.SafeLoader), path)
        pad = " " * node.value[0][0].start_mark.column
        text = _splice(text, _insert_at(text, node), [f"{pad}{k}: {values[k]}" for k in missing])
    return text


def _paper_program(cfg: object) -> int:
    for i, prog in enumerate(getattr(cfg, "programs", ())):
        if hasattr(prog.params, "fuzzy"):
            return i
    raise ProjectEditError("the project has no program with fuzzy parameters (paper_loop)")


def write_fuzzy_factors(path: Path, factors: dict[str, float | str]) -> None:
    """Put ``factors`` into ``programs[i].params.fuzzy`` of the project file at ``path``."""
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ProjectEditError(f"cannot read {path}: {exc.strerror}") from None
    try:
        cfg = _validate(text, str(path), path)
        index = _paper_program(cfg)
        values = {k: (v if isinstance(v, str) else f"{v:.6g}") for k, v in factors.items()}
        new_text = set_values(text, ["programs", index, "params", "fuzzy"], values)
        new_cfg = _validate(new_text, str(path), path)
    except UserEditError as exc:
        raise ProjectEditError(str(exc)) from None
    got = new_cfg.programs[index].params.fuzzy
    for k, v in values.items():
        want = v if isinstance(factors[k], str) else float(v)
        if getattr(got, k) != want:  # pragma: no cover - a bug in the text edit
            raise ProjectEditError(f"the edited file does not hold {k} = {v}; nothing written")
    _write_atomic(path, new_text)


__all__ = ["ProjectEditError", "cmd_tune_fuzzy", "register", "result_json", "set_values",
           "write_fuzzy_factors", "write_pareto"]
