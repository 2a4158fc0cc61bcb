"""``plc-runtime simulate`` and ``plc-runtime report paper``: files, keys, exit codes."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from plc_runtime.cli import main

STEP_KEYS = ("overshoot_pct", "overshoot_paper_pct", "peak", "peak_time_s", "rise_time_s",
             "settling_time_s", "iae", "itae", "steady_state_error")


def test_list(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("paper-a", "paper-b", "flow-step", "section-switch", "clogging",
                 "field-run", "sensor-fault"):
        assert name in out


def test_simulate_writes_json_csv_and_plot(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    js, cs, png = tmp_path / "m.json", tmp_path / "r.csv", tmp_path / "p.png"
    code = main(["simulate", "flow-step", "--json", str(js), "--csv", str(cs),
                 "--plot", str(png), "--check"])
    assert code == 0
    out = capsys.readouterr().out
    assert "overshoot (of the step)" in out and "settling time 2 %" in out and "met" in out
    data = json.loads(js.read_text())
    for key in STEP_KEYS:
        assert isinstance(data[key], float), key
    assert data["scenario"] == "flow-step" and data["goals_met"] is True
    rows = list(csv.reader(cs.open()))
    assert rows[0][:4] == ["t", "setpoint", "pv", "u"]
    assert len(rows) == 1 + 1000  # 10 s of 10 ms cycles
    assert float(rows[-1][1]) == 6.0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_field_run_json_has_the_rate_share(tmp_path: Path) -> None:
    js = tmp_path / "f.json"
    assert main(["simulate", "field-run", "--duration", "20", "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert 0.0 <= data["rate_within_5pct_share"] <= 1.0
    assert all(key in data for key in STEP_KEYS)  # present; null where there is no step


def test_paper_scenario_with_a_controller(tmp_path: Path) -> None:
    js = tmp_path / "p.json"
    assert main(["simulate", "paper-a", "--controller", "pid", "--duration", "0.3",
                 "--json", str(js)]) == 0
    data = json.loads(js.read_text())
    assert data["controller"] == "pid" and data["overshoot_pct"] > 10.0


@pytest.mark.parametrize(("args", "msg"), [
    (["simulate", "nope"], "no scenario 'nope'"),
    (["simulate", "flow-step", "--controller", "pid"], "paper-a/-b"),
    (["simulate", "flow-step", "--duration", "0"], "argument --duration: must be > 0, got 0"),
])
def test_bad_arguments_exit_2(args: list[str], msg: str,
                              capsys: pytest.CaptureFixture[str]) -> None:
    try:
        code = main(args)
    except SystemExit as exc:  # refused by the argument parser
        code = exc.code
    assert code == 2
    assert msg in capsys.readouterr().err


def test_a_bad_project_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("tasks: []\ntags:\n  - {name: a, type: FLOAT}\n")
    assert main(["simulate", "flow-step", "--config", str(bad)]) == 2
    assert f"{bad}:3:" in capsys.readouterr().err


@pytest.mark.slow
def test_report_paper_writes_every_file(tmp_path: Path) -> None:
    out = tmp_path / "rep"
    assert main(["report", "paper", "--out", str(out)]) == 0
    for scen in ("paper-a", "paper-b"):
        for ctrl in ("pid", "fuzzy", "vufuzzy"):
            path = out / f"{scen}_{ctrl}.csv"
            head = next(csv.reader(path.open()))
            assert head[:4] == ["t", "setpoint", "pv", "u"] and "kp" in head
        assert (out / f"{scen}.png").stat().st_size > 10_000
    md = (out / "report.md").read_text()
    for paper_figure in ("5.809", "5.538", "16.618", "16.076", "16.18", "10.76", "7.17"):
        assert paper_figure in md
    assert "overshoot % (of the step)" in md and "overshoot % (paper: of the final value)" in md
    assert "All goals met." in md and "**not met**" not in md
    for scen in ("flow-step", "section-switch", "clogging", "field-run", "sensor-fault"):
        assert (out / f"{scen}.png").exists() and f"### {scen}" in md
