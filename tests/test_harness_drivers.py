"""Every I/O driver the README offers runs through ``PlcHarness(config, driver=NAME)``.

The plants' answers are checked against their own equations: the stub's first-order lag
(ZOH), the sim driver's speed profile, and the paper plant's integrator
(G(s) = 43956 / (0.0037 s^2 + s): a constant u ramps y at 43956 u per second once the
0.0037 s lag has died out).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.io import DRIVERS, NullDriver
from plc_runtime.io.sim import SimDriver
from plc_runtime.io.sim_paper import PaperPlantDriver
from plc_runtime.io.stub import FirstOrderStub
from plc_runtime.program import NoParams
from plc_runtime.project.loader import PlcConfig, load, loads
from plc_runtime.testing import HarnessError, PlcHarness

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()

LOOP = """
project: {name: harness-drivers}
io: {driver: none}
tasks:
  - {name: main, interval_ms: 10, programs: []}
programs: []
tags:
  - {name: loop.pv, type: REAL}
  - {name: loop.cv, type: REAL, access: readwrite}
  - {name: loop.flag, type: BOOL, access: readwrite}
  - {name: paper.u, type: LREAL, access: readwrite}
  - {name: paper.y, type: LREAL}
"""
STUB = {"pv_tag": "loop.pv", "cv_tag": "loop.cv", "gain": 2.0, "time_constant_s": 0.5,
        "offset": 1.0}


def loop_project(text: str = LOOP) -> PlcConfig:
    return loads(text, "loop.yaml")


def test_the_readme_offers_every_driver_there_is() -> None:
    """So the tests below, one per driver, cover every driver a reader is offered."""
    offered = README.split("`PlcHarness(config, driver=", 1)[1].split(")", 1)[0]
    assert {name for name in DRIVERS if f'"{name}"' in offered} == set(DRIVERS)


def test_stub_follows_its_first_order_lag() -> None:
    with PlcHarness(loop_project(), driver="stub", driver_params=STUB) as plc:
        assert isinstance(plc.engine.driver, FirstOrderStub)
        plc.run_for(5.0)  # ten time constants with cv = 0: pv at the offset
        assert plc.read("loop.pv") == pytest.approx(1.0, abs=1e-3)
        plc.write("loop.cv", 3.0)
        rec = plc.record(["loop.pv"], 1.0)
    # after the step, the deviation from gain * cv + offset = 7 shrinks by exp(-dt/tau)
    # per 10 ms latch (the lag is integrated exactly over each latch interval)
    dev = 7.0 - rec["loop.pv"]
    moving = dev[dev < 5.99]  # once the new command reached the plant
    assert len(moving) > 50
    assert np.allclose(moving[1:] / moving[:-1], math.exp(-0.01 / 0.5), rtol=1e-4)


def test_stub_without_its_tags_says_which_parameters_to_pass() -> None:
    with pytest.raises(HarnessError) as err:
        PlcHarness(loop_project(), driver="stub")
    msg = str(err.value)
    assert "missing parameter 'pv_tag'" in msg and "missing parameter 'cv_tag'" in msg
    assert "driver_params={'pv_tag': ..., 'cv_tag': ...}" in msg


def test_driver_params_are_checked_like_a_project_file() -> None:
    with pytest.raises(HarnessError, match=r"unknown parameter 'pv_tg'; did you mean 'pv_tag'"):
        PlcHarness(loop_project(), driver="stub", driver_params={"pv_tg": "loop.pv"})
    with pytest.raises(HarnessError, match=r"time_constant_s: must be a number, not 'slow'"):
        PlcHarness(loop_project(), driver="stub",
                   driver_params=dict(STUB, time_constant_s="slow"))
    with pytest.raises(HarnessError, match=r"time_constant_s must be > 0"):
        PlcHarness(loop_project(), driver="stub", driver_params=dict(STUB, time_constant_s=0))


def test_a_stub_tag_of_the_wrong_type_is_refused_at_start() -> None:
    with pytest.raises(Exception, match=r"stub plant tag 'loop.flag' must be REAL or LREAL"):
        PlcHarness(loop_project(), driver="stub", driver_params=dict(STUB, cv_tag="loop.flag"))


def test_an_unknown_driver_name_suggests_the_nearest() -> None:
    with pytest.raises(LookupError, match=r"unknown I/O driver 'stb'.*did you mean 'stub'"):
        PlcHarness(loop_project(), driver="stb")


def test_driver_params_do_not_go_with_a_driver_instance() -> None:
    with pytest.raises(TypeError, match="driver_params go with a driver name"):
        PlcHarness(loop_project(), driver=NullDriver(NoParams()), driver_params=STUB)


def test_none_replaces_the_projects_own_plant() -> None:
    stubbed = LOOP.replace(
        "io: {driver: none}",
        "io: {driver: stub, params: {pv_tag: loop.pv, cv_tag: loop.cv, offset: 4.0}}",
    )
    with PlcHarness(loop_project(stubbed)) as plc:  # the project's stub moves pv
        plc.run_for(10.0)
        assert plc.read("loop.pv") == pytest.approx(4.0, abs=1e-3)
    with PlcHarness(loop_project(stubbed), driver="none") as plc:
        assert isinstance(plc.engine.driver, NullDriver)
        plc.force("loop.pv", 2.5)
        plc.run_for(10.0)
        assert plc.read("loop.pv") == 2.5  # nothing drives it


def test_params_for_the_projects_own_driver_replace_its_io_params() -> None:
    stubbed = LOOP.replace(
        "io: {driver: none}",
        "io: {driver: stub, params: {pv_tag: loop.pv, cv_tag: loop.cv, offset: 4.0}}",
    )
    with PlcHarness(loop_project(stubbed), driver_params=dict(STUB, offset=-3.0)) as plc:
        plc.run_for(10.0)
        assert plc.read("loop.pv") == pytest.approx(-3.0, abs=1e-3)


def test_sim_runs_the_spray_plant_with_the_given_speed_profile(tmp_path: Path) -> None:
    cfg = load(PROJECT_FILE)
    cfg = replace(cfg, io=replace(cfg.io, driver="none", cls=NullDriver, params=NoParams()))
    profile = {"speed_profile": [[0.0, 0.0], [1.0, 3.0]], "speed_accel_kmh_s": 50.0}
    with PlcHarness(cfg, driver="sim", driver_params=profile, data_dir=tmp_path) as plc:
        assert isinstance(plc.engine.driver, SimDriver)
        plc.run_for(0.5)
        half = plc.read("robot.speed")
        plc.run_for(1.5)
        # linear between the breakpoints, then held
        assert half == pytest.approx(1.5, abs=0.05)
        assert plc.read("robot.speed") == pytest.approx(3.0, abs=1e-6)
    with PlcHarness(cfg, driver="sim", data_dir=tmp_path) as plc:  # the driver's defaults
        plc.run_for(3.0)
        assert plc.read("robot.speed") == pytest.approx(2.0, abs=1e-6)


def test_sim_paper_integrates_a_constant_u() -> None:
    with PlcHarness(loop_project(), driver="sim_paper", driver_params={"initial_y": 2.5}) as plc:
        assert isinstance(plc.engine.driver, PaperPlantDriver)
        plc.scan()
        assert plc.read("paper.y") == pytest.approx(2.5)
        u = 1e-5
        plc.write("paper.u", u)
        plc.run_for(0.2)  # 54 lag time constants: the exponential is gone
        y1, t1 = plc.read("paper.y"), plc.time_s
        plc.run_for(0.3)
        y2, t2 = plc.read("paper.y"), plc.time_s
    assert (y2 - y1) / (t2 - t1) == pytest.approx(43956.0 * u, rel=1e-6)
