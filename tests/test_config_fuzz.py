"""Config fuzz: malformed variants of the default project are refused with FILE:LINE and exit
code 2, and nothing is started; random damage never crashes the loader."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from plc_runtime.cli import main
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import ConfigError, loads

REPO = Path(__file__).resolve().parent.parent
DEFAULT = PROJECT_FILE.read_text()


def sub(old: str, new: str, count: int = 1) -> str:
    assert old in DEFAULT, old
    return DEFAULT.replace(old, new, count)


VARIANTS: dict[str, str] = {
    "tab indentation": sub("  - name: main", "\t- name: main"),
    "unclosed flow mapping": sub("{table: coil, address: 0}", "{table: coil, address: 0"),
    "unknown top-level key": DEFAULT + "extras: 1\n",
    "misspelt task key": sub("interval_ms: 10", "intervall_ms: 10"),
    "interval zero": sub("interval_ms: 10", "interval_ms: 0"),
    "interval negative": sub("interval_ms: 10", "interval_ms: -5"),
    "interval text": sub("interval_ms: 10", "interval_ms: ten"),
    "watchdog zero": sub("watchdog_ms: 150", "watchdog_ms: 0"),
    "overrun policy unknown": sub("overrun: skip", "overrun: wait"),
    "program missing": sub("programs: [cascade]", "programs: [cascade2]"),
    "program class missing": sub("class: spray_cascade:SprayCascade", "class: spray_cascade:Nope"),
    "program class malformed": sub("class: spray_cascade:SprayCascade", "class: spray_cascade"),
    "program params unknown": sub("flow_controller: fuzzy", "flow_controler: fuzzy"),
    "program params wrong type": sub("flow_every: 8", "flow_every: eight"),
    "io driver unknown": sub("driver: sim", "driver: profibus"),
    "io param unknown": sub("seed: 1", "seeed: 1"),
    "io param invalid": sub("speed_profile: [[0.0, 0.0], [2.0, 2.0]]", "speed_profile: [[0.0, 0.0], [0.0, 2.0]]"),
    "io tag missing": sub("    seed: 1\n", "    seed: 1\n    tags: {flow_pv: spray.flow}\n"),
    "modbus port too big": sub("port: 5020", "port: 99999"),
    "modbus unit id text": sub("unit_id: 1", "unit_id: one"),
    "word order unknown": sub("word_order: big", "word_order: middle"),
    "opcua endpoint scheme": sub("endpoint: opc.tcp://127.0.0.1:4840/plc", "endpoint: tcp://127.0.0.1:4840"),
    "security mode unknown": sub("security: [none]", "security: [basic128]"),
    "tag type unknown": sub("type: REAL", "type: FLOAT"),
    "tag name with space": sub("name: spray.flow_pv", "name: spray flow pv"),
    "duplicate tag": DEFAULT + "  - name: spray.flow_pv\n    type: REAL\n",
    "overlapping holding registers": sub("{table: holding_register, address: 2}", "{table: holding_register, address: 1}"),
    "overlapping coils": sub("{table: coil, address: 1}", "{table: coil, address: 0}"),
    "BOOL in a register": sub("{table: coil, address: 1}", "{table: holding_register, address: 50}"),
    "REAL in a coil": sub("{table: holding_register, address: 0}", "{table: coil, address: 7}"),
    "read-only tag in holding registers": sub("{table: input_register, address: 0}", "{table: holding_register, address: 20}"),
    "initial out of range": sub("initial: 4.0", "initial: 40.0"),
    "initial wrong type": sub("initial: 4.0", "initial: four"),
    "safe out of range": sub("safe: 0.0", "safe: 101.0"),
    "range reversed": sub("range: [0, 12]", "range: [12, 0]"),
    "range one number": sub("range: [0, 12]", "range: [12]"),
    "retain not boolean": sub("retain: true", "retain: maybe"),
    "access unknown": sub("access: readwrite", "access: write"),
    "reserved tag name": sub("name: robot.speed", "name: plc.speed"),
    "duplicate key": sub("    retain: true\n", "    retain: true\n    retain: false\n"),
    "address negative": sub("{table: input_register, address: 8}", "{table: input_register, address: -8}"),
    "not a mapping": "- a\n- b\n",
    "empty file": "",
}


def test_at_least_thirty_variants() -> None:
    assert len(VARIANTS) >= 30


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_variant_refused_nothing_started(name: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "project.yaml"
    cfg.write_text(VARIANTS[name])
    data = tmp_path / "data"
    code = main(["run", "--config", str(cfg), "--duration", "5", "--data-dir", str(data),
                 "--in-process"])
    err = capsys.readouterr().err
    assert code == 2, err
    located = [ln for ln in err.splitlines() if re.match(rf"^{re.escape(str(cfg))}:\d+:\d+: \S", ln)]
    assert located, err
    assert not data.exists()  # no retain file, no data folder: nothing started


def test_check_agrees_with_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for name, text in VARIANTS.items():
        cfg = tmp_path / "p.yaml"
        cfg.write_text(text)
        assert main(["check", str(cfg)]) == 2, name
    capsys.readouterr()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_random_damage_never_crashes_the_loader(data: st.DataObject) -> None:
    text = DEFAULT
    for _ in range(data.draw(st.integers(1, 4))):
        if not text:
            break
        i = data.draw(st.integers(0, len(text) - 1))
        kind = data.draw(st.sampled_from(["delete", "insert", "replace", "cut"]))
        ch = data.draw(st.sampled_from(list(":-[]{}#&*!|>'\"%@` \n\t0123456789abcxyzTRUE.")))
        if kind == "delete":
            text = text[:i] + text[i + 1 :]
        elif kind == "insert":
            text = text[:i] + ch + text[i:]
        elif kind == "replace":
            text = text[:i] + ch + text[i + 1 :]
        else:
            text = text[:i]
    try:
        loads(text, filename="fuzz.yaml", base_dir=PROJECT_FILE.parent)
    except ConfigError as exc:
        assert exc.issues
        for issue in exc.issues:
            assert issue.line >= 1 and issue.col >= 1 and issue.message
