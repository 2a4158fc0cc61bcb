"""The sim_paper driver: G(s) = 43956 / (0.0037 s^2 + s) in a loop on the scan engine."""

from __future__ import annotations

from pathlib import Path

import control
import numpy as np
import pytest

from plc_runtime.io.sim_paper import PaperPlantDriver
from plc_runtime.project.loader import ConfigError
from plc_runtime.testing import PlcHarness

PROJECT = """
project: {name: paper-test}
io:
  driver: sim_paper
  params: {input_disturbance_tag: paper.load}
tasks:
  - {name: fast, interval_ms: 1, watchdog_ms: 100, programs: [loop]}
programs:
  - {name: loop, class: sim_paper_program:PLoop, params: {kp: 0.001}}
tags:
  - {name: paper.r, type: LREAL, access: readwrite, initial: 5.0}
  - {name: paper.y, type: LREAL}
  - {name: paper.u, type: LREAL}
  - {name: paper.load, type: LREAL, access: readwrite}
"""


def project(tmp_path: Path, text: str = PROJECT) -> Path:
    path = tmp_path / "paper.yaml"
    path.write_text(text)
    (tmp_path / "sim_paper_program.py").write_text(
        (Path(__file__).parent / "sim_paper_program.py").read_text()
    )
    return path


def test_closed_loop_matches_python_control(tmp_path: Path) -> None:
    with PlcHarness(project(tmp_path), data_dir=tmp_path) as plc:
        rec = plc.record(["paper.y"], 0.5)
    h, kp = 1e-3, 1e-3
    gd = control.sample_system(control.tf([43956.0], [0.0037, 1.0, 0.0]), h, method="zoh")
    cl = control.feedback(kp * gd, 1)
    t = h * np.arange(len(rec["t"]))
    _, y_ref = control.forced_response(cl, t, 5.0 * np.ones_like(t))
    assert np.allclose(rec["paper.y"], y_ref, rtol=1e-7, atol=1e-9)
    assert rec["paper.y"][-1] == pytest.approx(5.0, rel=1e-3)  # type 1: no offset


def test_a_load_disturbance_is_added_to_u(tmp_path: Path) -> None:
    with PlcHarness(project(tmp_path), data_dir=tmp_path) as plc:
        plc.run_for(0.3)
        plc.write("paper.load", 1e-4)
        plc.run_for(0.3)
        # a P loop on an integrating plant settles where kp (r - y) + d = 0: y = r + d / kp
        assert plc.read("paper.y") == pytest.approx(5.0 + 1e-4 / 1e-3, rel=1e-4)
        drv = plc.engine.driver
        assert isinstance(drv, PaperPlantDriver)
        drv.set_output_disturbance(0.5)
        plc.scan()
        assert plc.read("paper.y") == pytest.approx(drv.y + 0.5)


@pytest.mark.parametrize(
    ("old", "new", "msg"),
    [
        ("params: {input_disturbance_tag: paper.load}", "params: {y_tag: paper.yy}",
         "'paper.yy' (y_tag) is not declared"),
        ("{name: paper.u, type: LREAL}", "{name: paper.u, type: INT}", "must be REAL or LREAL"),
    ],
)
def test_bind_errors(tmp_path: Path, old: str, new: str, msg: str) -> None:
    text = PROJECT.replace(old, new)
    with pytest.raises(ConfigError) as err:
        PlcHarness(project(tmp_path, text), data_dir=tmp_path)
    assert msg in str(err.value)
