"""``instances[].type`` names a real block (issue 14.4): a misspelt type is refused at load
with a did-you-mean, instead of an instance that silently loses its PID methods."""

from __future__ import annotations

import inspect
from pathlib import Path

import pytest

import plc_runtime.blocks.fuzzy_pid
import plc_runtime.blocks.iec
import plc_runtime.blocks.pid_compact
from plc_runtime.cli import main
from plc_runtime.comm.opcua.model import is_pid
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import ConfigError, load, loads
from plc_runtime.project.schema import BLOCK_TYPES, PID_BLOCK_TYPES

DEFAULT = PROJECT_FILE.read_text()


def load_default(text: str) -> object:
    return loads(text, filename="p.yaml", base_dir=PROJECT_FILE.parent)


def test_a_misspelt_block_type_is_refused_with_a_did_you_mean() -> None:
    assert DEFAULT.count("type: PIDCompact\n") == 1
    line = DEFAULT[: DEFAULT.index("type: PIDCompact\n")].count("\n") + 1
    with pytest.raises(ConfigError) as info:
        load_default(DEFAULT.replace("type: PIDCompact\n", "type: PIDCompcat\n"))
    (issue,) = info.value.issues  # that one problem, nothing else
    assert (issue.line, issue.col) == (line, 11)
    assert issue.message.startswith(
        "instances[0].type: 'PIDCompcat' is not allowed; did you mean 'PIDCompact'?; use one of ")
    assert "FuzzyPID" in issue.message and "TON" in issue.message


def test_check_exits_2_on_a_misspelt_type(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "programs").symlink_to(PROJECT_FILE.parent / "programs")
    project = tmp_path / "hmi_tags.yaml"
    project.write_text(DEFAULT.replace("type: FuzzyPID\n", "type: FuzyPID\n"))
    assert main(["check", str(project)]) == 2
    err = capsys.readouterr().err
    assert "instances[1].type: 'FuzyPID' is not allowed; did you mean 'FuzzyPID'?" in err


def test_every_known_type_is_a_block_of_the_package() -> None:
    classes = {
        name
        for mod in (plc_runtime.blocks.iec, plc_runtime.blocks.pid_compact, plc_runtime.blocks.fuzzy_pid)
        for name, obj in vars(mod).items()
        if inspect.isclass(obj) and hasattr(obj, "step") and not name.startswith("_")
    }
    aliases = {"PID_Compact": "PIDCompact"}  # S7's name
    assert {aliases.get(t, t) for t in BLOCK_TYPES} <= classes
    assert len(set(BLOCK_TYPES)) == len(BLOCK_TYPES)


def test_every_known_type_loads_and_only_the_pid_ones_get_pid_methods() -> None:
    cfg = load(PROJECT_FILE)
    inst = cfg.instances[0]
    for t in BLOCK_TYPES:
        text = DEFAULT.replace("type: PIDCompact\n", f"type: {t}\n")
        got = load_default(text).instances[0]  # type: ignore[attr-defined]
        assert got.type == t
        assert is_pid(got) == (t in PID_BLOCK_TYPES)
    assert is_pid(inst) and set(PID_BLOCK_TYPES) == {"PIDCompact", "PID_Compact"}
