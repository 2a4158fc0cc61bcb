"""``plc-runtime tune fuzzy``: the files it writes, its JSON keys, and --write."""

from __future__ import annotations

import difflib
import json
import shutil
from pathlib import Path

from plc_runtime.cli import main
from plc_runtime.commands.tune import set_values
from plc_runtime.project import load
from plc_runtime.reports.scenario import paper_project

FACTORS = ("ke", "kec", "kp_scale", "ki_scale", "kd_scale", "rule_error")


def project_copy(tmp_path: Path) -> Path:
    src = paper_project()
    shutil.copy(src, tmp_path / "paper.yaml")
    (tmp_path / "programs").mkdir()  # its program, found beside the copy as a user's would be
    shutil.copy(src.parent / "programs" / "paper_loop.py", tmp_path / "programs" / "paper_loop.py")
    return tmp_path / "paper.yaml"


def test_tune_writes_json_png_and_the_factors(tmp_path: Path) -> None:
    cfg = project_copy(tmp_path)
    before = cfg.read_text(encoding="utf-8")
    out = tmp_path / "out"
    js = tmp_path / "tune.json"
    code = main(["tune", "fuzzy", "paper-a", "--config", str(cfg), "--budget", "12",
                 "--batch", "6", "--out", str(out), "--json", str(js), "--write"])
    doc = json.loads(js.read_text(encoding="utf-8"))
    assert code == (0 if doc["best_meets_every_count"] else 1)
    assert doc["candidates"] == 12 and doc["seconds"] > 0
    for key in (*FACTORS, "overshoot_pct", "peak_time_s", "rise_time_s", "settling_time_s",
                "iae"):
        assert key in doc["best"], key
    assert (out / "pareto_paper-a.png").stat().st_size > 1000
    # --write: the factors are in the file, every other line is as it was
    after = cfg.read_text(encoding="utf-8")
    fz = load(cfg).programs[0].params.fuzzy
    for key in FACTORS:
        want = doc["best"][key]
        got = getattr(fz, key)
        assert got == want if isinstance(want, str) else abs(got / want - 1) < 1e-5, key
    diff = [line for line in difflib.ndiff(before.splitlines(), after.splitlines())
            if line[:1] in "+-"]
    assert diff and all(line[2:].split(":")[0].strip() in FACTORS for line in diff)
    assert len(after.splitlines()) == len(before.splitlines())  # every key was there


def test_set_values_keeps_comments_and_adds_missing_keys() -> None:
    text = "a:\n  b:\n    x: 1   # keep me\n    y: 2\nc: 3\n"
    got = set_values(text, ["a", "b"], {"x": "5", "z": "pv_minus_sp"})
    assert got == "a:\n  b:\n    x: 5   # keep me\n    y: 2\n    z: pv_minus_sp\nc: 3\n"


def test_bad_scenario_and_budget_are_refused(capsys: object) -> None:
    assert main(["tune", "fuzzy", "nope"]) == 2
    assert main(["tune", "fuzzy", "flow-step", "--budget", "6", "--batch", "6"]) == 2
    assert main(["tune", "fuzzy", "paper-a", "--budget", "0"]) == 2
