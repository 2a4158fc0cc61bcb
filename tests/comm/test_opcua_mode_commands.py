"""PID mode commands over OPC UA are taken exactly once, or refused (issue 19, point 1).

The default project (the spray cascade on the sim plant) runs on a virtual clock that a
thread advances one 10 ms cycle per millisecond of wall time, so the client's calls land
at random moments against the cascade's 40 ms pressure loop and 100 ms status publish (the
write-back that used to lose a Mode). The client is an asyncua client in another process.
Each call must answer Good only once the block took it: the thread records every change of
the block's State, and that record must be exactly the sequence of modes called.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import pytest
from opcua_client_worker import ClientProcess
from opcua_support import RunningServer, running

from plc_runtime.comm.passwords import hash_password
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.project.loader import UserSpec, load, with_overrides
from plc_runtime.scan.engine import ScanEngine

DEFAULT = PROJECT_FILE
PID = "ns=2;s=/PLC/Programs/cascade/pressure_pid"
CALLS = 300  # the 1000 of the issue run on the harness (tests/programs/test_cascade_modes.py)


@pytest.fixture(scope="module")
def rs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    cfg = with_overrides(load(DEFAULT), data_dir=tmp_path_factory.mktemp("modes"),
                         opcua_port=0, modbus_enabled=False)
    user = UserSpec("otto", "operator", hash_password("otto-pass-1", n=2**10))
    cfg = dataclasses.replace(cfg, opcua=dataclasses.replace(cfg.opcua, users=(user,)))
    with running(cfg, native_io=True) as server:
        server.engine.run_for(3.0)  # spraying, pressure PID in automatic
        yield server


@pytest.fixture(scope="module")
def client(rs: RunningServer) -> Iterator[ClientProcess]:
    proc = ClientProcess()
    proc.run("connect", rs.url, "otto", "otto-pass-1")
    yield proc
    proc.close()


def block_state(engine: ScanEngine) -> int:
    prog = engine.tasks[0].programs[0]
    assert isinstance(prog, SprayCascade)
    return prog.pid.state.State


class StateLog:
    """Every change of the block's State, seen after each cycle."""

    def __init__(self, engine: ScanEngine) -> None:
        self.last = block_state(engine)
        self.changes: list[int] = []

    def __call__(self, engine: ScanEngine) -> None:
        s = block_state(engine)
        if s != self.last:
            self.changes.append(s)
            self.last = s


def test_alternating_set_mode_calls_each_take_effect_once(
    rs: RunningServer, client: ClientProcess
) -> None:
    assert block_state(rs.engine) == 3
    modes = [4, 3] * (CALLS // 2)
    log = StateLog(rs.engine)
    with rs.stepping(on_step=log):
        statuses = client.run("mode_calls", PID, f"{PID}/SetMode", modes, 0.03, 19, timeout=120)
    assert statuses == ["Good"] * len(modes)
    assert log.changes == modes  # each call changed State once, in the order called
    snap = rs.engine.snapshot()
    assert snap["pid.pressure.Mode"] == 3 and snap["pid.pressure.ModeActivate"] is False


def test_a_refused_command_is_withdrawn_and_never_acts_later(
    rs: RunningServer, client: ClientProcess
) -> None:
    # nobody steps the engine: the block cannot take it; after 0.5 s the call is refused
    assert client.run("call", PID, f"{PID}/SetMode", [(4, "Int32")]) == ("BadTimeout", ["Good"])
    rs.step(20)  # the command and its withdrawal are latched together: nothing happens
    snap = rs.engine.snapshot()
    assert block_state(rs.engine) == 3 and snap["pid.pressure.State"] == 3
    assert snap["pid.pressure.Mode"] == 3 and snap["pid.pressure.ModeActivate"] is False


def test_manual_enable_or_a_stopped_task_refuse_at_once(
    rs: RunningServer, client: ClientProcess
) -> None:
    # ManualEnable is read at the status cadence (10 scans), then the block's next call (4)
    rs.engine.submit({"pid.pressure.ManualEnable": True})
    rs.step(15)
    assert block_state(rs.engine) == 4
    assert client.run("call", PID, f"{PID}/SetMode", [(3, "Int32")]) == (
        "BadInvalidState", ["Good"])
    rs.engine.submit({"pid.pressure.ManualEnable": False})
    rs.step(15)
    assert block_state(rs.engine) == 3  # its falling edge returns to Mode 3
    rs.engine.command("stop")
    rs.step()
    assert client.run("call", PID, f"{PID}/StartFineTuning", []) == ("BadInvalidState", [])
    rs.engine.command("run")
    rs.step(300)
    snap = rs.engine.snapshot()
    assert snap["pid.pressure.ModeActivate"] is False and block_state(rs.engine) == 3


def test_spray_enable_false_holds_the_block_in_reset_and_refuses(
    rs: RunningServer, client: ClientProcess
) -> None:
    rs.engine.submit({"spray.enable": False})
    rs.step(12)
    assert block_state(rs.engine) == 0
    with rs.stepping():
        result = client.run("call", PID, f"{PID}/SetMode", [(4, "Int32")])
    assert result == ("BadInvalidState", ["Good"])  # Warning 0010h: Reset holds it
    rs.engine.submit({"spray.enable": True})
    rs.step(12)
    assert block_state(rs.engine) == 3  # back to its Mode (3, not the refused 4)


def test_manual_then_fine_tuning_then_automatic(rs: RunningServer, client: ClientProcess) -> None:
    # the issue: "in manual, StartFineTuning and then SetMode(3) were both ignored"
    log = StateLog(rs.engine)
    with rs.stepping(on_step=log):
        assert client.run("call", PID, f"{PID}/SetMode", [(4, "Int32")])[0] == "Good"
        assert client.run("call", PID, f"{PID}/StartFineTuning", [])[0] == "Good"
        assert client.run("call", PID, f"{PID}/SetMode", [(3, "Int32")])[0] == "Good"
    assert log.changes == [4, 2, 3]
