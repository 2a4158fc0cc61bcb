"""The README's FlowDemo and its testing example, run on the project they belong with: the one
``plc-runtime init`` writes (the sim plant with its sections open), not the default project,
whose cascade opens the sections (issue 19, 4.5)."""

from __future__ import annotations

import re
from pathlib import Path

from plc_runtime.commands.init import STARTER, write_starter
from plc_runtime.testing import PlcHarness

README = (Path(__file__).resolve().parent.parent / "README.md").read_text()


def block(first_line: str) -> str:
    """The README's python block that starts with ``first_line``."""
    found = re.search(rf"```python\n({re.escape(first_line)}\n.*?)```", README, re.S)
    assert found is not None, first_line
    return found.group(1)


FLOW_DEMO = block("from dataclasses import dataclass")
TEST_EXAMPLE = block('"""Scan-cycle tests of this project, on the virtual clock: run them with `pytest`."""')


def test_the_readme_examples_are_the_files_init_writes() -> None:
    assert FLOW_DEMO == (STARTER / "programs" / "flow_demo.py").read_text()
    assert TEST_EXAMPLE == (STARTER / "test_flow_demo.py").read_text()


def readme_project(folder: Path) -> Path:
    """The init project with the README's FlowDemo text as its program."""
    write_starter(folder)
    (folder / "programs" / "flow_demo.py").write_text(FLOW_DEMO)
    return folder / "hmi_tags.yaml"


def test_the_readme_flowdemo_gives_its_flow(tmp_path: Path) -> None:
    with PlcHarness(readme_project(tmp_path / "p"), data_dir=tmp_path / "d") as plc:
        assert plc.config.programs[0].cls.__module__.endswith(".flow_demo")
        assert plc.read("spray.flow_pv") == 0.0  # from rest: pump stopped, no flow
        trend = plc.record(["spray.flow_pv", "spray.pump_speed"], seconds=5.0)
        # the initial setpoint (4 L/min) is reached and held for the last second
        assert all(abs(q - 4.0) < 0.1 for q in trend["spray.flow_pv"][-100:])
        assert 0.0 < trend["spray.pump_speed"][-1] < 100.0  # in control, not saturated
        plc.write("spray.flow_sp", 6.0)
        trend = plc.record(["spray.flow_pv"], seconds=5.0)
        assert all(abs(q - 6.0) < 0.1 for q in trend["spray.flow_pv"][-100:])
        assert plc.read("plc.overruns") == 0


def test_the_readme_testing_example_passes(plc_harness, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    project = readme_project(tmp_path / "p")
    namespace = {"__file__": str(project.parent / "test_flow_demo.py")}
    exec(compile(TEST_EXAMPLE, "README.md", "exec"), namespace)
    tests = [f for name, f in namespace.items() if name.startswith("test_")]
    assert len(tests) == 2
    for test in tests:
        test(plc_harness)
