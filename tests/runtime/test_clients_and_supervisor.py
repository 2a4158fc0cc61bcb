"""A real `plc-runtime run` (engine and comm in separate processes) driven by the
read/write/health commands; the supervisor restarting a comm process; no orphans."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from plc_runtime.cli import main
from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.project.loader import load
from tests.runtime.support import RunningRuntime, alive, project_without_opcua, wait_for

pytestmark = pytest.mark.slow


@pytest.fixture
def runtime(tmp_path: Path):
    rt = RunningRuntime(project_without_opcua(tmp_path), tmp_path / "data")
    try:
        rt.wait_ready()
        yield rt
    finally:
        rt.stop()


def cli(rt: RunningRuntime, *args: str) -> int:
    return main([args[0], "--config", str(rt.config), "--port", str(rt.port), *args[1:]])


def test_read_write_health(runtime: RunningRuntime, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli(runtime, "health") == 0
    assert capsys.readouterr().out.startswith("healthy: RUN, 1 task(s) in RUN, cycle ")
    assert cli(runtime, "read", "spray.flow_sp") == 0
    assert capsys.readouterr().out.strip() == "spray.flow_sp=4 L/min"
    assert cli(runtime, "write", "spray.flow_sp=6.5") == 0
    capsys.readouterr()
    cfg = load(runtime.config)
    with TagClient(cfg, port=runtime.port) as client:
        wait_for(lambda: client.read(["spray.flow_sp"])["spray.flow_sp"] == 6.5, 5, "write")
        wait_for(lambda: abs(client.read(["spray.flow_pv"])["spray.flow_pv"] - 6.5) < 0.2, 15,
                 "the flow following the new setpoint")
    # refused before anything is sent: out of range, read-only, unknown, not a number
    for bad in ("spray.flow_sp=50", "spray.flow_pv=1", "nope=1", "spray.flow_sp=abc"):
        assert cli(runtime, "write", bad) == 2, bad
        assert "nothing was written" in capsys.readouterr().err
    # STOP through a command coil: unhealthy; RUN again: healthy
    assert cli(runtime, "write", "plc.cmd_stop=true") == 0
    wait_for(lambda: cli(runtime, "health") == 1, 5, "STOP")
    assert "unhealthy: PLC in STOP" in capsys.readouterr().out
    assert cli(runtime, "write", "plc.cmd_run=true") == 0
    wait_for(lambda: cli(runtime, "health") == 0, 5, "RUN")


def test_health_needs_every_task_in_run(
    runtime: RunningRuntime, capsys: pytest.CaptureFixture[str]
) -> None:
    # the only task stopped, the PLC itself still in RUN and cycling: not healthy
    assert cli(runtime, "write", "task.main.cmd_stop=true") == 0
    wait_for(lambda: cli(runtime, "health") == 1, 5, "task STOP")
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "unhealthy: task 'main' in STOP"
    with TagClient(load(runtime.config), port=runtime.port) as client:
        assert client.read(["plc.state"])["plc.state"] == 1  # what health used to look at
    assert cli(runtime, "write", "task.main.cmd_run=true") == 0
    wait_for(lambda: cli(runtime, "health") == 0, 5, "task RUN")
    assert capsys.readouterr().out.splitlines()[-1].startswith("healthy: RUN, 1 task(s) in RUN")


def test_health_of_nothing_is_unhealthy(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.runtime.support import free_port

    cfg = project_without_opcua(tmp_path)
    assert main(["health", "--config", str(cfg), "--port", str(free_port()),
                 "--timeout", "0.5"]) == 1
    assert "unhealthy: cannot connect" in capsys.readouterr().out


def test_comm_process_restarted_while_the_scan_goes_on(runtime: RunningRuntime) -> None:
    cfg = load(runtime.config)
    engine = runtime.pid_of("engine")
    comm = runtime.pid_of("comm")
    with TagClient(cfg, port=runtime.port) as client:
        before = client.read(["plc.cycle_count"])["plc.cycle_count"]
    os.kill(comm, signal.SIGKILL)
    wait_for(lambda: runtime.count("comm process") >= 2 and runtime.pid_of("comm") != comm,
             20, "a new comm process")
    with TagClient(cfg, port=runtime.port) as client:
        after = client.read(["plc.cycle_count", "plc.state"])
    assert runtime.pid_of("engine") == engine  # the engine was never restarted
    assert after["plc.state"] == 1
    assert after["plc.cycle_count"] > before  # and it kept counting, from where it was
    assert "comm process" in runtime.log() and "died" in runtime.log()


def test_no_orphans_when_the_supervisor_is_killed(runtime: RunningRuntime) -> None:
    engine, comm = runtime.pid_of("engine"), runtime.pid_of("comm")
    assert alive(engine) and alive(comm)
    runtime.stop(signal.SIGKILL)
    wait_for(lambda: not alive(engine) and not alive(comm), 15, "the children to exit")
