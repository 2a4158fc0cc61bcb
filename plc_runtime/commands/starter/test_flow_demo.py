"""Scan-cycle tests of this project, on the virtual clock: run them with `pytest`."""

from collections.abc import Callable
from pathlib import Path

from plc_runtime.testing import PlcHarness

Harness = Callable[..., PlcHarness]     # the plc_harness fixture: plc_harness(project, ...)
PROJECT = Path(__file__).parent / "hmi_tags.yaml"


def test_flow_follows_its_setpoint(plc_harness: Harness) -> None:
    plc = plc_harness(PROJECT)              # a PlcHarness; retain files in tmp_path
    plc.run_for(5.0)                        # 5 virtual seconds, in milliseconds of real time
    assert abs(plc.read("spray.flow_pv") - 4.0) < 0.1      # the initial setpoint
    plc.write("spray.flow_sp", 6.0)         # a client write: checked now, applied at the latch
    trend = plc.record(["spray.flow_pv"], seconds=5.0)
    assert abs(trend["spray.flow_pv"][-1] - 6.0) < 0.1
    assert plc.read("plc.overruns") == 0


def test_stop_puts_the_pump_to_its_safe_value(plc_harness: Harness) -> None:
    plc = plc_harness(PROJECT)
    plc.run_for(5.0)
    assert plc.read("spray.pump_speed") > 0
    plc.command("stop")
    plc.run_for(0.1)
    assert plc.read("spray.pump_speed") == 0.0
