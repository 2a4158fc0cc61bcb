"""ST programs in a project: loaded by the project loader, run by the engine through
PlcHarness on the virtual clock, faults naming the ST line, pins checked by ``check``."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from plc_runtime.image.systags import STATE_FAULT
from plc_runtime.project.loader import ConfigError, load, loads
from plc_runtime.testing import PlcHarness

HERE = Path(__file__).resolve().parent
DEMO = HERE / "projects" / "demo.yaml"


def test_demo_runs_its_timer_on_the_virtual_clock(tmp_path: Path) -> None:
    with PlcHarness(DEMO, data_dir=tmp_path) as plc:
        plc.write("demo.run", True)
        plc.write("demo.pv", 10.0)
        # the write is latched at the next cycle; TON's ET is 0 at the first scan with IN
        # and grows by the 100 ms cycle after that, so T#2s is reached at the 21st scan
        plc.scan(20)
        assert plc.read("demo.ready") is False
        assert plc.read("demo.elapsed") == 1900
        assert plc.read("demo.out") == 0.0
        plc.scan(1)
        assert plc.read("demo.ready") is True
        assert plc.read("demo.elapsed") == 2000
        assert plc.read("demo.out") == 2.5 * (40.0 - 10.0)  # LIMIT(0, 75, 100)
        assert plc.read("demo.starts") == 1
        plc.write("demo.pv", -10.0)  # 2.5 * 50 = 125, limited to 100
        plc.scan(2)
        assert plc.read("demo.out") == 100.0


def test_a_var_input_pin_follows_its_tag_and_restarts_the_timer(tmp_path: Path) -> None:
    with PlcHarness(DEMO, data_dir=tmp_path) as plc:
        plc.write("demo.delay", 500)
        plc.write("demo.run", True)
        plc.scan(5)
        assert plc.read("demo.ready") is False
        plc.scan(1)  # ET = 500 ms at the 6th scan
        assert plc.read("demo.ready") is True
        plc.write("demo.run", False)
        plc.scan(2)
        assert (plc.read("demo.ready"), plc.read("demo.elapsed")) == (False, 0)
        plc.write("demo.run", True)
        plc.scan(2)
        assert plc.read("demo.starts") == 2  # two rising edges of run


def test_var_retain_survives_a_restart(tmp_path: Path) -> None:
    for _ in range(3):
        with PlcHarness(DEMO, data_dir=tmp_path) as plc:
            plc.write("demo.run", True)
            plc.scan(3)
    with PlcHarness(DEMO, data_dir=tmp_path) as plc:
        plc.scan(1)
        assert plc.read("demo.total") == 3  # one start per run, kept across restarts
        assert plc.read("demo.starts") == 0  # not retained


DIV_ST = """\
PROGRAM div
VAR_INPUT d : INT; END_VAR
VAR_OUTPUT q : INT; y : REAL; END_VAR
VAR a : ARRAY[1..3] OF INT; END_VAR
q := 100 / d;
y := 1.0;
a[d - 1] := 1;
END_PROGRAM
"""
DIV_YAML = """\
project: {name: st-div}
io: {driver: none}
tasks:
  - {name: main, interval_ms: 10, programs: [div]}
programs:
  - {name: div, source: div.st, pins: {d: t.d, q: t.q, y: t.y}}
tags:
  - {name: t.d, type: INT, access: readwrite, initial: 4}
  - {name: t.q, type: INT, safe: -1}
  - {name: t.y, type: REAL, safe: 0.5}
"""


def _div_project(tmp_path: Path) -> Path:
    (tmp_path / "div.st").write_text(DIV_ST)
    (tmp_path / "div.yaml").write_text(DIV_YAML)
    return tmp_path / "div.yaml"


def test_division_by_zero_faults_the_task_naming_the_st_line(tmp_path: Path) -> None:
    with PlcHarness(_div_project(tmp_path), data_dir=tmp_path / "data") as plc:
        plc.scan(1)
        assert plc.read("t.q") == 25
        plc.write("t.d", 0)
        plc.scan(2)
        run = plc.engine.task("main")
        assert run.state == STATE_FAULT
        assert f"{tmp_path / 'div.st'}:5: division by zero" in run.fault_reason
        assert (plc.read("t.q"), plc.read("t.y")) == (-1, 0.5)  # the outputs' safe values


def test_an_array_index_out_of_bounds_faults_naming_the_line(tmp_path: Path) -> None:
    with PlcHarness(_div_project(tmp_path), data_dir=tmp_path / "data") as plc:
        plc.write("t.d", 5)  # a[4]: outside 1..3
        plc.scan(2)
        run = plc.engine.task("main")
        assert run.state == STATE_FAULT
        assert "div.st:7: IndexError: array index 4 is outside the bounds 1..3" \
            in run.fault_reason


PROJECT = """\
project: {{name: st-check}}
io: {{driver: none}}
tasks:
  - {{name: main, interval_ms: 10, programs: [p]}}
programs:
  - name: p
{entry}
tags:
  - {{name: t.flag, type: BOOL, access: readwrite}}
  - {{name: t.real, type: REAL}}
  - {{name: t.count, type: DINT}}
  - {{name: t.kept, type: DINT, retain: true}}
"""
ST = """\
PROGRAM p
VAR_INPUT flag : BOOL; END_VAR
VAR_OUTPUT level : REAL; n : INT; END_VAR
VAR RETAIN kept : DINT; END_VAR
VAR inner : INT; END_VAR
level := 1.0;
END_PROGRAM
"""


def _load(tmp_path: Path, entry: str, st: str = ST) -> list[str]:
    (tmp_path / "st").mkdir(exist_ok=True)
    (tmp_path / "st" / "p.st").write_text(st)
    text = PROJECT.format(entry=entry)
    try:
        loads(text, "proj.yaml", base_dir=tmp_path)
    except ConfigError as exc:
        return [str(i) for i in exc.issues]
    return []


def test_good_pins_load(tmp_path: Path) -> None:
    entry = "    source: st/p.st\n    pins: {flag: t.flag, level: t.real, kept: t.kept}"
    assert _load(tmp_path, entry) == []


def test_check_reports_every_pin_problem_at_its_line(tmp_path: Path) -> None:
    entry = ("    source: st/p.st\n"
             "    pins:\n"
             "      flag: t.flagg\n"          # line 9: no such tag
             "      level: t.count\n"         # line 10: REAL var, DINT tag
             "      inner: t.count\n"         # line 11: not pinnable
             "      kept: t.count\n"          # line 12: RETAIN on a tag that is not retained
             "      nope: t.real\n")          # line 13: no such variable
    got = _load(tmp_path, entry)
    assert got == [
        "proj.yaml:9:13: programs[0].pins.flag: no tag named 't.flagg'",
        "proj.yaml:10:14: programs[0].pins.level: 'level' is REAL but tag 't.count' is DINT;"
        " the types must match",
        "proj.yaml:11:14: programs[0].pins.inner: 'inner' is declared in VAR; only "
        "VAR_INPUT, VAR_OUTPUT, VAR_IN_OUT and VAR RETAIN variables can be pinned",
        "proj.yaml:12:13: programs[0].pins.kept: 'kept' is VAR RETAIN but tag 't.count' is "
        "not retain: true; retain the tag, or drop RETAIN",
        "proj.yaml:13:13: programs[0].pins.nope: PROGRAM p has no variable 'nope' "
        "(pinnable: flag, level, n, kept)",
    ]


def test_an_unpinned_var_retain_is_refused(tmp_path: Path) -> None:
    got = _load(tmp_path, "    source: st/p.st\n    pins: {flag: t.flag}")
    assert len(got) == 1 and "VAR RETAIN variable 'kept' of p is not pinned" in got[0]


def test_st_errors_are_reported_in_the_st_file(tmp_path: Path) -> None:
    bad = ST.replace("level := 1.0;", "level := flag;\nn := 70000;")
    got = _load(tmp_path, "    source: st/p.st\n    pins: {kept: t.kept}", bad)
    # named beside the project file, as the entry names it (loads() was given "proj.yaml")
    assert got == [
        "st/p.st:6:10: type mismatch: cannot assign BOOL to REAL; convert with BOOL_TO_REAL",
        "st/p.st:7:6: 70000 does not fit in INT (-32768..32767)",
    ]


@pytest.mark.parametrize(("entry", "message"), [
    ("    source: st/none.st", "cannot read the ST source 'st/none.st'"),
    ("    source: st/p.st\n    pou: q\n    pins: {kept: t.kept}",
     "has no PROGRAM 'q' (its PROGRAMs: p)"),
    ("    source: st/p.st\n    class: x:Y", "give either class:"),
    ("    pins: {a: b}", "missing required key 'class' (a Python program, module:Class) or "
                         "'source'"),
    ("    source: st/p.st\n    params: {a: 1}\n    pins: {kept: t.kept}",
     "an ST program takes no params"),
])
def test_bad_entries(tmp_path: Path, entry: str, message: str) -> None:
    got = _load(tmp_path, entry)
    assert any(message in e for e in got), got


def test_plc_runtime_check_reports_st_errors_and_st_show_prints_python(tmp_path: Path) -> None:
    shutil.copytree(HERE / "projects", tmp_path / "p")
    st = tmp_path / "p" / "st" / "demo.st"
    st.write_text(st.read_text().replace("ready := t.Q;", "ready := t.QQ;"))
    env_py = [sys.executable, "-m", "plc_runtime.cli"]
    r = subprocess.run([*env_py, "check", str(tmp_path / "p" / "demo.yaml")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    line = next(i for i, t in enumerate(st.read_text().splitlines(), 1) if "t.QQ" in t)
    col = st.read_text().splitlines()[line - 1].index("QQ") + 1
    assert f"{st}:{line}:{col}: TON has no pin 'QQ'; did you mean 'Q'?" in r.stderr
    r = subprocess.run([*env_py, "st", "show", str(HERE / "projects" / "st" / "demo.st")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    assert "class P_demo:" in r.stdout and "def __call__(self):" in r.stdout
    compile(r.stdout, "shown.py", "exec")  # what it prints is the Python that runs


def test_the_demo_project_file_loads() -> None:
    cfg = load(DEMO)
    assert cfg.program("demo").ref == "st/demo.st:demo"


def test_the_readme_example_compiles_and_its_pins_are_the_demos() -> None:
    import re

    from plc_runtime.program.st import compile_st

    readme = (HERE.parents[1] / "README.md").read_text()
    section = readme.split("## Structured Text programs")[1].split("\n## ")[0]
    src = re.findall(r"```\n(PROGRAM.*?)```", section, re.S)[0]
    unit = compile_st(src, "readme.st")
    prog = unit.program_named(None)
    pins = re.search(r"pins: \{(.*?)\}", section)
    assert pins is not None
    for pair in pins.group(1).split(","):
        var = pair.split(":")[0].strip()
        assert var.upper() in prog.vars


def test_a_return_to_run_is_a_warm_restart_that_keeps_only_retain(tmp_path: Path) -> None:
    with PlcHarness(DEMO, data_dir=tmp_path) as plc:
        plc.write("demo.run", True)
        plc.scan(25)
        assert (plc.read("demo.starts"), plc.read("demo.total"), plc.read("demo.ready")) \
            == (1, 1, True)
        plc.command("stop")
        plc.scan(3)
        assert plc.read("demo.out") == 0.0  # its safe value in STOP
        plc.command("run")
        plc.scan(2)  # the command is latched at the first of these cycles, which runs in RUN
        # fresh R_TRIG sees run TRUE again (a start), fresh TON starts from 0; total is RETAIN
        assert plc.read("demo.starts") == 1
        assert plc.read("demo.total") == 2
        assert plc.read("demo.ready") is False
        assert plc.read("demo.elapsed") == 100  # 0 ms at the first scan in RUN, then +100


def test_st_check_checks_files_alone(tmp_path: Path) -> None:
    good, bad = tmp_path / "good.st", tmp_path / "bad.st"
    good.write_text("FUNCTION_BLOCK f VAR_INPUT a : INT; END_VAR END_FUNCTION_BLOCK\n")
    bad.write_text("PROGRAM p\nVAR a : INT; END_VAR\na := b;\nEND_PROGRAM\n")
    r = subprocess.run([sys.executable, "-m", "plc_runtime.cli", "st", "check", str(good),
                        str(bad)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert f"{good}: OK (FUNCTION_BLOCK f)" in r.stdout
    assert f"{bad}:3:6: unknown variable 'b'" in r.stderr
