"""The plc-runtime command: exit codes, the tags CSV, the schema, a short real run."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml

from plc_runtime.cli import main
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load

REPO = Path(__file__).resolve().parent.parent
DEFAULT = str(PROJECT_FILE)


def test_check_ok(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", DEFAULT]) == 0
    out = capsys.readouterr().out
    user_tags = load(DEFAULT).user_tags
    yaml_names = [t["name"] for t in yaml.safe_load(Path(DEFAULT).read_text())["tags"]]
    assert [t.name for t in user_tags] == yaml_names
    assert "OK" in out and f"{len(yaml_names)} tag(s)" in out


def test_check_reports_every_error_and_exits_2(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "tasks:\n  - name: main\n    interval_ms: 10\n    programs: [nope]\n"
        "tags:\n  - name: a\n    type: FLOAT\n  - name: b\n    type: INT\n    initial: 99999\n"
    )
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert f"{bad}:4:16: tasks[0].programs[0]: no program named 'nope' in 'programs'" in err
    assert any(line.startswith(f"{bad}:7:11: tags[0].type: 'FLOAT' is not allowed") for line in err)
    assert any(line.startswith(f"{bad}:10:14: tags[1].initial: initial value: 99999 does not fit")
               for line in err)
    assert err[-1] == f"{bad}: 3 error(s); nothing was started"


def test_check_finds_program_bindings_to_missing_tags(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "p.yaml"
    p.write_text("tasks:\n  - {name: main, interval_ms: 10, programs: [x]}\nprograms:\n"
                 "  - {name: x, class: 'tests.programs_for_tests.engine_progs:BadBinding'}\n"
                 "tags: []\n")
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:4:5: program 'x': setup failed" in err and "no tag named 't.missing'" in err


def test_run_refuses_bad_config_with_exit_2(tmp_path: Path) -> None:
    p = tmp_path / "p.yaml"
    p.write_text("tags: []\n")
    assert main(["run", "--config", str(p), "--duration", "0.1", "--no-comm"]) == 2


def test_tags_csv_columns_and_rows(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tags", "--config", DEFAULT, "--format", "csv"]) == 0
    text = capsys.readouterr().out
    reader = csv.DictReader(io.StringIO(text))
    assert reader.fieldnames == ["name", "type", "unit", "access", "retain", "modbus_table",
                                 "modbus_address", "modbus_count", "opcua_nodeid", "description"]
    rows = {r["name"]: r for r in reader}
    # independently read from the YAML itself
    raw = yaml.safe_load(Path(DEFAULT).read_text())
    for t in raw["tags"]:
        r = rows[t["name"]]
        assert r["type"] == t["type"]
        assert r["access"] == t.get("access", "read")
        assert r["retain"] == ("true" if t.get("retain") else "false")
        assert r["modbus_table"] == t["modbus"]["table"]
        assert int(r["modbus_address"]) == t["modbus"]["address"]
        want = {"BOOL": 1, "INT": 1, "UINT": 1, "WORD": 1, "LREAL": 4}.get(t["type"], 2)
        assert int(r["modbus_count"]) == want
        assert r["opcua_nodeid"] == f"ns=2;s={t['name']}"
    assert rows["plc.cycle_count"]["modbus_table"] == "input_register"


def test_tags_md_and_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["tags", "--config", DEFAULT, "--format", "md", "--user-only"]) == 0
    md = capsys.readouterr().out
    assert md.startswith("| Tag | Type |") and "`spray.flow_sp`" in md
    assert "holding_register 0..1" in md and "plc.state" not in md
    assert main(["tags", "--config", DEFAULT]) == 0
    assert "spray.flow_pv" in capsys.readouterr().out


def test_schema_validates_the_default_project(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(yaml.safe_load(Path(DEFAULT).read_text()), schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"tasks": [], "tags": [{"name": "x", "type": "REAL", "oops": 1}]},
                            schema)


def test_bad_arguments_exit_2() -> None:
    with pytest.raises(SystemExit) as exc:
        main(["run", "--duration", "abc"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == 2


def test_run_for_a_duration_exits_0(tmp_path: Path) -> None:
    """The real command in a real process, on the real clock, stopped by --duration."""
    proc = subprocess.run(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", DEFAULT, "--duration", "1",
         "--data-dir", str(tmp_path), "--no-comm"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )
    assert proc.returncode == 0, proc.stderr
    assert "stopped after" in proc.stderr
    cycles = int(proc.stderr.split("stopped after ")[1].split()[0])
    assert 95 <= cycles <= 101  # 1 s of a 10 ms task


def test_sigterm_stops_cleanly_and_flushes_retain(tmp_path: Path) -> None:
    import signal
    import time

    from plc_runtime.scan.retain import RetainStore

    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", DEFAULT,
         "--data-dir", str(tmp_path), "--no-comm"],
        stderr=subprocess.PIPE, text=True, cwd=REPO,
    )
    try:
        assert proc.stderr is not None
        for line in proc.stderr:
            if "running spray-robot" in line:
                break
        time.sleep(0.3)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    g = RetainStore(tmp_path).load()
    assert g is not None
    cfg = load(DEFAULT)
    assert set(g.values) == {t.name for t in cfg.tags if t.retain}


def test_log_level_is_accepted_in_any_case() -> None:
    from plc_runtime.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["--log-level", "debug", "check"]).log_level == "DEBUG"
    run = parser.parse_args(["run", "--log-level", "Warning"])
    assert run.log_level_override == "WARNING"
    with pytest.raises(SystemExit):
        parser.parse_args(["run", "--log-level", "verbose"])


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--duration", "-1"], "argument --duration: must be > 0, got -1"),
        (["run", "--duration", "0"], "argument --duration: must be > 0, got 0"),
        (["run", "--duration", "nan"], "argument --duration: must be a finite number, got 'nan'"),
        (["run", "--virtual", "--speed", "-2"], "argument --speed: must be > 0, got -2"),
        (["run", "--modbus-port", "70000"], "argument --modbus-port: must be a port in 0..65535"),
        (["run", "--opcua-port", "-1"], "argument --opcua-port: must be a port in 0..65535"),
        (["run", "--opcua-port", "4840.5"], "argument --opcua-port: must be a whole number"),
        (["read", "x", "--timeout", "0"], "argument --timeout: must be > 0, got 0"),
        (["read", "x", "--every", "-0.5"], "argument --every: must be > 0, got -0.5"),
        (["read", "x", "--every", "1", "--count", "0"], "argument --count: must be >= 1, got 0"),
        (["read", "x", "--port", "0"], "argument --port: must be a port in 1..65535, got 0"),
        (["write", "x=1", "--timeout", "-3"], "argument --timeout: must be > 0, got -3"),
        (["health", "--timeout", "inf"], "argument --timeout: must be a finite number"),
        (["simulate", "flow-step", "--duration", "-5"], "argument --duration: must be > 0"),
    ],
)
def test_numeric_arguments_are_checked_as_parsed(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
