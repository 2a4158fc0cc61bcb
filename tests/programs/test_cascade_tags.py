"""The cascade's tag names come from ``Params.tags`` (issue 12, point 4).

A project that renames the operator's tags, the section switches and the pressure PID's
pins, and names them under ``params: tags:``, sprays exactly as the default project does.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from cascade_helpers import DEFAULT

from plc_runtime.default_project import portable_text
from plc_runtime.default_project.programs.cascade_tags import CascadeTags
from plc_runtime.project.loader import ConfigError, load
from plc_runtime.testing import PlcHarness

RENAMES = {
    "spray.enable": "boom.enable",
    "spray.flow_sp": "boom.flow_setpoint",
    "alarm.active": "alarm.any",
    "pid.pressure.": "pump_pid.",
    **{f"spray.section_{n}_on": f"boom.switch{n}" for n in (1, 2, 3)},
}
TAGS = """      tags:
        enable: boom.enable
        flow_sp: boom.flow_setpoint
        alarm_active: alarm.any
        pressure_pid: pump_pid
        section_switch: boom.switch{n}
"""


def renamed_project(tmp_path: Path, tags: str = TAGS) -> Path:
    # a copy elsewhere names the default project's program by its module path
    text = portable_text(DEFAULT)
    for old, new in RENAMES.items():
        text = text.replace(old, new)
    text = text.replace("      flow_controller: fuzzy", tags + "      flow_controller: fuzzy", 1)
    path = tmp_path / "renamed.yaml"
    path.write_text(text)
    return path


def test_a_project_with_other_tag_names_sprays_as_the_default_one(tmp_path: Path) -> None:
    path = renamed_project(tmp_path)
    assert not re.search(r"spray\.enable|pid\.pressure\.|spray\.section_\d_on", path.read_text())
    with PlcHarness(load(path), data_dir=tmp_path / "r") as plc:
        plc.write("boom.flow_setpoint", 3.0)
        plc.run_for(5.0)
        assert plc.read("spray.spraying") and plc.read("spray.flow_target") == pytest.approx(3.0)
        assert plc.read("sim.flow_true") == pytest.approx(3.0, rel=0.01)
        assert plc.read("pump_pid.State") == 3
        plc.write("boom.switch2", False)
        plc.run_for(1.0)
        assert plc.read("spray.section_2") is False and plc.read("spray.section_1") is True
        plc.write_many({"pump_pid.Mode": 4, "pump_pid.ModeActivate": True,
                        "pump_pid.ManualValue": 30.0})
        plc.run_for(0.2)
        assert plc.read("pump_pid.State") == 4 and plc.read("spray.pump_speed") == 30.0
        plc.write("boom.enable", False)
        plc.scan(2)
        assert plc.read("spray.pump_speed") == 0.0 and not plc.read("spray.spraying")
        assert not plc.read("alarm.any")


def test_a_tag_name_the_project_lacks_is_a_setup_error(tmp_path: Path) -> None:
    path = renamed_project(tmp_path, TAGS.replace("boom.enable", "boom.enabled"))
    with pytest.raises(ConfigError, match=r"no tag named .boom\.enabled"):
        PlcHarness(load(path), data_dir=tmp_path / "r")


def test_section_patterns_need_the_section_number() -> None:
    with pytest.raises(ValueError, match=r"section_valve must hold '\{n\}'"):
        CascadeTags(section_valve="spray.section")
    with pytest.raises(ValueError, match="cannot be empty"):
        CascadeTags(enable="")
    assert CascadeTags().section(CascadeTags().section_switch, 2) == "spray.section_2_on"
