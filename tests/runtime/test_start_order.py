"""Both ways of running share one start order (issue 14.2): restore, publish, start the
servers, then the first deadline. A server start-up (asyncua's takes about half a second)
never falls inside the first cycle, so ``plc.lateness_max_ms`` does not carry it.

The order is checked on CLOCK_MONOTONIC (one clock for every process): the engine's first
deadline against the moment the servers were listening. The lateness read over Modbus is
then held against the servers' start-up time measured in the same run, not against an
absolute figure, so a loaded machine (whose noise is tens of milliseconds, where a start-up
is hundreds) does not fail it; the absolute figures are in BENCHMARKS.md (bench/startup.py).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import PlcConfig, load, with_overrides
from plc_runtime.runner.runtime import Runtime
from plc_runtime.runner.split import SplitRuntime
from plc_runtime.scan.clock import RealClock
from tests.runtime.support import free_port, wait_for

DIAG = ("plc.lateness_max_ms", "plc.overruns", "plc.skipped", "plc.cycle_count")


def project(tmp_path: Path) -> PlcConfig:
    return with_overrides(load(PROJECT_FILE), data_dir=tmp_path, modbus_port=free_port(),
                          opcua_port=free_port(), web_port=0)


def read_diag(cfg: PlcConfig) -> dict[str, bool | int | float]:
    with TagClient(cfg, port=cfg.modbus.port) as client:
        return client.read(DIAG)


@pytest.mark.slow
def test_in_process_the_first_deadline_comes_after_the_servers_listen(tmp_path: Path) -> None:
    cfg = project(tmp_path)
    rt = Runtime(cfg, RealClock())
    assert {s.name for s in rt.servers} == {"modbus", "opcua", "web"}
    listening: dict[str, int] = {}
    for server in rt.servers:
        start = server.start

        async def start_and_note(start=start, name=server.name):  # type: ignore[no-untyped-def]
            await start()
            listening[name] = time.monotonic_ns()

        server.start = start_and_note  # type: ignore[method-assign]
    began = time.monotonic_ns()
    th = threading.Thread(target=rt.run, kwargs={"duration_s": 30.0}, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.engine.t0_ns > 0, 60, "the first deadline")
        assert len(listening) == 3
        assert rt.engine.t0_ns >= max(listening.values())
        start_up_ms = (max(listening.values()) - began) / 1e6
        wait_for(lambda: rt.engine.cycle >= 300, 30, "3 s of scans")
        diag = read_diag(cfg)  # a real client, while it runs
    finally:
        rt.stop()
        th.join(30)
    assert not th.is_alive()
    assert diag["plc.cycle_count"] >= 300
    # before: the first cycle was due before the servers started, late by all of it
    assert diag["plc.lateness_max_ms"] < max(50.0, start_up_ms / 4), (diag, start_up_ms)
    assert diag["plc.skipped"] * 10.0 < max(50.0, start_up_ms / 4), (diag, start_up_ms)


@pytest.mark.slow
def test_split_the_first_deadline_comes_after_the_comm_process_listens(tmp_path: Path) -> None:
    cfg = project(tmp_path)
    rt = SplitRuntime(cfg)
    began = time.monotonic_ns()
    th = threading.Thread(target=rt.run, kwargs={"duration_s": 60.0}, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.ready_at is not None, 60, "the runtime to start")
        assert rt.servers_up_ns is not None and rt.first_deadline_ns is not None
        assert rt.first_deadline_ns >= rt.servers_up_ns
        start_up_ms = (rt.servers_up_ns - began) / 1e6
        wait_for(lambda: read_diag(cfg)["plc.cycle_count"] >= 300, 30, "3 s of scans")
        diag = read_diag(cfg)
    finally:
        rt.stop()
        th.join(30)
    assert not th.is_alive()
    assert diag["plc.lateness_max_ms"] < max(50.0, start_up_ms / 4), (diag, start_up_ms)
    assert diag["plc.skipped"] * 10.0 < max(50.0, start_up_ms / 4), (diag, start_up_ms)
