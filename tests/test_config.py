"""The project file loader: every refusal names FILE:LINE:COL and says what to fix."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.iectypes import IecType
from plc_runtime.project.loader import ConfigError, load, loads

REPO = Path(__file__).resolve().parent.parent

BASE = """\
tasks:
  - name: main
    interval_ms: 10
    programs: [p]
programs:
  - name: p
    class: tests.programs_for_tests.engine_progs:Echo
tags:
  - name: t.in
    type: REAL
    access: readwrite
    range: [0, 100]
    modbus: {table: holding_register, address: 0}
  - name: t.echo
    type: REAL
    modbus: {table: input_register, address: 0}
"""


def errors_of(text: str, filename: str = "proj.yaml") -> list[tuple[int, int, str]]:
    with pytest.raises(ConfigError) as exc:
        loads(textwrap.dedent(text), filename=filename)
    for issue in exc.value.issues:
        assert str(issue).startswith(f"{filename}:{issue.line}:{issue.col}: ")
    return [(i.line, i.col, i.message) for i in exc.value.issues]


def test_base_is_valid() -> None:
    cfg = loads(BASE)
    assert [t.name for t in cfg.user_tags] == ["t.in", "t.echo"]
    spec = cfg.tag("t.in")
    assert spec.type is IecType.REAL and (spec.lo, spec.hi) == (0.0, 100.0)
    assert spec.modbus is not None and (spec.modbus.address, spec.modbus.count) == (0, 2)
    assert cfg.tasks[0].watchdog_ms == 150.0 and cfg.tasks[0].overrun == "skip"


def test_default_project_is_valid() -> None:
    cfg = load(PROJECT_FILE)
    assert cfg.tag("spray.flow_sp").writable
    assert cfg.tag("spray.enable").initial is True


# (description, file text, expected (line, message fragment) pairs)
CASES: list[tuple[str, str, list[tuple[int, str]]]] = [
    ("yaml syntax", BASE.replace("    interval_ms: 10", "    interval_ms: [10"),
     [(4, "YAML syntax error")]),
    ("unknown key with suggestion", BASE.replace("    access: readwrite", "    acess: readwrite"),
     [(11, "unknown key 'acess'; did you mean 'access'?")]),
    ("unknown IEC type", BASE.replace("    type: REAL\n    access", "    type: FLOAT\n    access"),
     [(10, "'FLOAT' is not allowed; use one of BOOL, INT")]),
    ("wrong type of a field", BASE.replace("    interval_ms: 10", "    interval_ms: fast"),
     [(3, "tasks[0].interval_ms: must be a number, not the text 'fast'")]),
    ("duplicate tag", BASE + "  - name: t.in\n    type: INT\n",
     [(17, "duplicate tag name 't.in' (first declared on line 9)")]),
    ("overlapping REAL registers",
     BASE.replace("{table: input_register, address: 0}", "{table: input_register, address: 0}")
     + "  - name: t.x\n    type: REAL\n    modbus: {table: input_register, address: 1}\n",
     [(19, "'t.x' (input_register 1-2) overlaps 't.echo' (input_register 0-1)")]),
    ("duplicate address", BASE + "  - name: t.y\n    type: INT\n    access: readwrite\n"
     "    modbus: {table: holding_register, address: 1}\n",
     [(20, "'t.y' (holding_register 1-1) overlaps 't.in' (holding_register 0-1)")]),
    ("initial out of range", BASE.replace("    range: [0, 100]", "    range: [0, 100]\n    initial: 150"),
     [(13, "initial value: 150 is outside the range [0, 100]")]),
    ("safe out of range", BASE.replace("    range: [0, 100]", "    range: [0, 100]\n    safe: -1"),
     [(13, "safe value: -1 is outside the range [0, 100]")]),
    ("program does not exist", BASE.replace("    programs: [p]", "    programs: [q]"),
     [(4, "no program named 'q' in 'programs'")]),
    ("program class missing", BASE.replace("engine_progs:Echo", "engine_progs:Nope"),
     [(7, "has no class 'Nope'")]),
    ("program module missing", BASE.replace("tests.programs_for_tests.engine_progs:Echo", "nosuchmod:X"),
     [(7, "no program module 'nosuchmod'")]),
    ("BOOL in a register", BASE + "  - name: t.b\n    type: BOOL\n    modbus: {table: input_register, address: 5}\n",
     [(19, "a BOOL goes in coil (readwrite) or discrete_input (read)")]),
    ("readwrite in input registers", BASE.replace("{table: holding_register, address: 0}", "{table: input_register, address: 4}"),
     [(13, "'t.in' is readwrite but input_register is read-only for Modbus clients")]),
    ("range reversed", BASE.replace("    range: [0, 100]", "    range: [100, 0]"),
     [(12, "range low 100 is above high 0")]),
    ("INT initial too big", BASE + "  - name: t.i\n    type: INT\n    initial: 40000\n",
     [(19, "initial value: 40000 does not fit in a INT (-32768..32767)")]),
    ("bad tag name", BASE.replace("  - name: t.echo", "  - name: t echo"),
     [(14, "'t echo' is not a valid name")]),
    ("missing type", BASE + "  - name: t.z\n", [(17, "missing required key 'type'")]),
    ("duplicate mapping key", BASE.replace("    access: readwrite", "    access: readwrite\n    access: read"),
     [(12, "duplicate key 'access' (first given on line 11)")]),
    ("reserved prefix", BASE + "  - name: plc.mine\n    type: INT\n", [(17, "prefixes plc. and task. are reserved")]),
    ("tasks missing", "tags: []\n", [(1, "missing required key 'tasks'")]),
    ("bad overrun policy", BASE.replace("    interval_ms: 10", "    interval_ms: 10\n    overrun: skp"),
     [(4, "'skp' is not allowed; did you mean 'skip'?")]),
    ("unknown program parameter", BASE.replace("engine_progs:Echo", "engine_progs:Counter\n    params: {cnt_tag: x}"),
     [(8, "unknown parameter 'cnt_tag'; did you mean 'count_tag'?")]),
    ("unknown io driver", BASE + "io:\n  driver: modbus-rtu\n", [(18, "unknown I/O driver 'modbus-rtu'")]),
    ("bad opcua endpoint", BASE + "comm:\n  opcua:\n    endpoint: http://localhost/\n",
     [(19, "is not an OPC UA endpoint")]),
    ("bad modbus host", BASE + "comm:\n  modbus:\n    host: my-plc\n", [(19, "'my-plc' is not an IP address")]),
    ("port out of bounds", BASE + "comm:\n  modbus:\n    port: 70000\n",
     [(19, "70000 is out of bounds: must be at most 65535")]),
    ("REAL past the last address", BASE + "  - name: t.w\n    type: REAL\n    modbus: {table: input_register, address: 65535}\n",
     [(19, "takes 2 registers and runs past the last address 65535")]),
    ("not a mapping", "- just\n- a list\n", [(1, "must be a mapping")]),
    ("range on BOOL", BASE + "  - name: t.b\n    type: BOOL\n    range: [0, 1]\n", [(19, "a BOOL takes no range")]),
]


@pytest.mark.parametrize(("text", "expected"), [(c[1], c[2]) for c in CASES],
                         ids=[c[0] for c in CASES])
def test_refused_with_line_and_message(text: str, expected: list[tuple[int, str]]) -> None:
    found = errors_of(text)
    for line, fragment in expected:
        assert any(ln == line and fragment in msg for ln, _c, msg in found), (
            f"expected line {line}: {fragment!r}; got {found}")
    assert len(found) == len(expected), found


def test_every_error_reported_in_one_pass() -> None:
    text = (BASE.replace("    access: readwrite", "    acess: readwrite")
            .replace("    programs: [p]", "    programs: [q]")
            + "  - name: t.echo\n    type: INT\n")
    found = errors_of(text)
    lines = sorted(ln for ln, _c, _m in found)
    assert lines == [4, 11, 17], found


def test_column_points_at_the_key() -> None:
    found = errors_of(BASE.replace("    access: readwrite", "    acess: readwrite"))
    assert found[0][:2] == (11, 5)


def test_unreadable_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"missing.yaml:1:1: cannot read the file"):
        load(tmp_path / "missing.yaml")


def test_time_values_and_defaults(tmp_path: Path) -> None:
    cfg = loads(BASE + "  - name: t.delay\n    type: TIME\n    access: readwrite\n"
                "    range: [T#100ms, T#10s]\n    initial: T#2s\n"
                "  - name: t.lvl\n    type: REAL\n    range: [4, 20]\n")
    delay = cfg.tag("t.delay")
    assert (delay.lo, delay.hi, delay.initial) == (100.0, 10_000.0, 2000)
    # no initial given and 0 outside the range: the nearest bound
    assert cfg.tag("t.lvl").initial == 4.0


def test_system_tags_generated() -> None:
    cfg = loads(BASE)
    names = {t.name for t in cfg.tags if t.system}
    for n in ("plc.cycle_count", "plc.scan_time_ms", "plc.scan_time_max_ms", "plc.lateness_ms",
              "plc.lateness_max_ms", "plc.overruns", "plc.state", "task.main.cycle_count",
              "task.main.state", "task.main.overruns", "plc.cmd_run", "task.main.cmd_run"):
        assert n in names
    assert cfg.tag("plc.cycle_count").type is IecType.UDINT
    assert cfg.tag("plc.state").type is IecType.INT
    assert cfg.tag("plc.lateness_ms").type is IecType.REAL


def test_config_is_frozen() -> None:
    cfg = loads(BASE)
    with pytest.raises(AttributeError):
        cfg.tasks[0].interval_ms = 5  # type: ignore[misc]


def test_each_missing_key_is_reported_once() -> None:
    # jsonschema reports each missing required key as an error of its own
    assert errors_of("comm: {}\n") == [
        (1, 1, "missing required key 'tasks'"),
        (1, 1, "missing required key 'tags'"),
    ]


def test_every_error_is_reported_even_beside_a_missing_key_or_a_reserved_name() -> None:
    """A missing required key does not hide an undeclared program in the same task, and a
    tag with a reserved name still has its range checked (issue 19, 4.1)."""
    text = (
        "tasks:\n"
        "  - {name: main, programs: [x, nope]}\n"          # no interval_ms; 'nope' undeclared
        "programs:\n"
        "  - {name: x, class: 'nosuch:Prog'}\n"
        "tags:\n"
        "  - {name: plc.mine, type: REAL, range: [10, 0]}\n"  # reserved prefix AND reversed
    )
    with pytest.raises(ConfigError) as exc:
        loads(text, filename="p.yaml")
    got = [str(i) for i in exc.value.issues]
    # columns counted by hand from the text above
    assert got[0] == "p.yaml:2:5: tasks[0]: missing required key 'interval_ms'"
    assert got[1] == "p.yaml:2:32: tasks[0].programs[1]: no program named 'nope' in 'programs'"
    assert got[2].startswith("p.yaml:4:22: programs[0].class: no program module 'nosuch'")
    assert got[3].startswith("p.yaml:6:12: tags[0].name: 'plc.mine': the prefixes plc. and task.")
    assert got[4] == "p.yaml:6:41: tags[0].range: range low 10 is above high 0; write [low, high]"
    assert len(got) == 5


def test_write_timeout_default_and_bounds() -> None:
    assert loads(BASE).write_timeout_ms == 500.0  # 10 ms task: 500 ms
    slow = BASE.replace("    interval_ms: 10", "    interval_ms: 400")
    assert loads(slow).write_timeout_ms == 1200.0  # 3 cycles of the fastest task
    assert loads(BASE + "comm:\n  write_timeout_ms: 80\n").write_timeout_ms == 80.0
    errs = errors_of(BASE + "comm:\n  write_timeout_ms: 5\n")
    assert len(errs) == 1 and "shorter than one cycle of the fastest task (10 ms)" in errs[0][2]
    errs = errors_of(BASE + "comm:\n  write_timeout_ms: 0\n")
    assert len(errs) == 1 and "must be more than 0" in errs[0][2]
