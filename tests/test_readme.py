"""The README keeps its promises: the two commands first, a generated tag table, the example."""

from __future__ import annotations

import argparse
import re
from pathlib import Path
from typing import Any

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.tagtable import to_markdown
from plc_runtime.project.loader import load

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text()


def test_starts_with_the_two_commands() -> None:
    blocks = re.findall(r"```bash\n(.*?)\n```", README, re.S)
    assert blocks[0] == 'pip install -e ".[test]" && plc-runtime run'
    assert blocks[1] == "pytest"
    assert README.index(blocks[0]) < 200


def test_tag_table_is_generated_from_the_default_project() -> None:
    table = README.split("<!-- tags:begin -->\n")[1].split("<!-- tags:end -->")[0]
    expected = to_markdown(load(PROJECT_FILE).user_tags)
    assert table == expected, "regenerate with: plc-runtime tags --format md --user-only"


def test_modbus_map_is_the_generated_full_table() -> None:
    section = README.split("### The map of the default project")[1].split("### ")[0]
    expected = to_markdown(load(PROJECT_FILE).tags)
    assert expected in section, "regenerate with: plc-runtime tags --format md"


def _subparsers(parser: argparse.ArgumentParser, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                full = f"{prefix}{name}"
                inner = _subparsers(sub, f"{full} ")
                out.update(inner or {full: sub})
    return out


def test_command_table_names_every_option() -> None:
    """Each row of the command table shows every option of its command (from the parser)."""
    from plc_runtime.cli import build_parser

    section = README.split("## Command line\n")[1].split("\n## ")[0]
    rows = [line for line in section.splitlines() if line.startswith("| `plc-runtime ")]
    missing = []
    for command, sub in _subparsers(build_parser()).items():
        row = next((r for r in rows if r.startswith(f"| `plc-runtime {command} ")
                    or r.startswith(f"| `plc-runtime {command}`")), None)
        assert row is not None, f"no row for plc-runtime {command}"
        cell = row.split(" | ")[0]
        for action in sub._actions:
            longs = [o for o in action.option_strings if o.startswith("--") and o != "--help"]
            if longs and not any(o in cell for o in longs):
                missing.append(f"{command} {longs[0]}")
    assert not missing, f"options missing from the README's command table: {missing}"


def test_write_rejected_comes_from_plc_runtime_testing(tmp_path: Path) -> None:
    from plc_runtime.testing import PlcHarness, WriteRejected

    assert re.search(r"`WriteRejected`, from\s+`plc_runtime\.testing`", README)
    plc = PlcHarness(PROJECT_FILE, data_dir=tmp_path)
    try:
        plc.run_for(0.1)
        before = plc.read("spray.flow_sp")
        with pytest.raises(WriteRejected) as err:
            plc.write("spray.flow_sp", 50.0)  # declared range 0..15
        assert err.value.errors["spray.flow_sp"][0] == "range"
        plc.run_for(0.1)
        assert plc.read("spray.flow_sp") == before
    finally:
        plc.close()


def test_password_minimum_and_command_wording() -> None:
    from plc_runtime.comm.passwords import MIN_PASSWORD_LENGTH

    assert f"at least {MIN_PASSWORD_LENGTH} characters" in README
    # command("reset") is a PlcHarness method, not something plc-runtime offers
    assert "`plc-runtime`'s `command(" not in README
    assert "`command(\"reset\")` of a `PlcHarness`" in README


def test_engineering_units_sentence_matches_the_model() -> None:
    """The README says which analog tags get EngineeringUnits; the model code decides it
    (tests/comm/test_opcua_server.py checks the server against the same rule)."""
    section = README.split("### Node ids and the tree")[1].split("### ")[0]
    assert "`EngineeringUnits` only when the\n  tag declares a `unit`" in section
    assert "A tag with a\n  range but no unit has no `EngineeringUnits` property" in section
