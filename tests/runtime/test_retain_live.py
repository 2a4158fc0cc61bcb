"""The issue-13 case through `plc-runtime run` (engine, comm and supervisor processes): the
data folder on a small real filesystem that fills up. plc.retain_error shows over Modbus and
OPC UA, clears once space is back and the value is committed, and a SIGTERM stop that cannot
commit exits non-zero naming the value it could not save."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.default_project import PROJECT_FILE, portable_text
from plc_runtime.project.loader import load
from tests.comm.opcua_client_worker import ClientProcess
from tests.runtime.support import RunningRuntime, wait_for
from tests.small_fs import fill, mounted_tmpfs, need_root
from tests.test_retain_faults import on_disk

pytestmark = pytest.mark.slow


@pytest.fixture
def small(tmp_path: Path) -> Iterator[Path]:
    need_root()
    with mounted_tmpfs(tmp_path / "small") as where:
        yield where


def test_full_disk_alarm_over_modbus_and_opcua_and_a_stop_that_names_what_is_lost(
    tmp_path: Path, small: Path
) -> None:
    text = portable_text(PROJECT_FILE)
    assert "retain_interval_ms: 1000" in text
    project = tmp_path / "project.yaml"
    text = text.replace("retain_interval_ms: 1000", "retain_interval_ms: 100")
    # OPC UA history keeps its SQLite file in the data folder too: not on this small disk
    project.write_text(text.replace("    history: true\n", ""))
    cfg = load(project)
    assert cfg.tag("spray.flow_sp").retain
    data = small / "data"
    rt = RunningRuntime(project, data)
    opcua = ClientProcess()
    try:
        rt.wait_ready(60)
        opcua.run("connect", f"opc.tcp://127.0.0.1:{rt.opcua_port}/plc")

        def ua_alarm() -> bool:
            return bool(opcua.run("read", "ns=2;s=plc.retain_error")[0])

        with TagClient(cfg, port=rt.port) as c:

            def mb_alarm() -> bool:
                return bool(c.read(["plc.retain_error"])["plc.retain_error"])

            c.write({"spray.flow_sp": 5.5})
            wait_for(lambda: on_disk(data).get("spray.flow_sp") == 5.5, 10, "5.5 committed")
            assert not mb_alarm() and not ua_alarm()
            filler = fill(small)
            c.write({"spray.flow_sp": 7.25})
            wait_for(mb_alarm, 10, "plc.retain_error over Modbus")
            wait_for(ua_alarm, 10, "plc.retain_error over OPC UA")
            assert on_disk(data)["spray.flow_sp"] == 5.5
            filler.unlink()
            wait_for(lambda: not mb_alarm(), 10, "the alarm cleared")
            assert not ua_alarm()
            assert on_disk(data)["spray.flow_sp"] == 7.25  # no second write was needed
            fill(small)
            c.write({"spray.flow_sp": 8.5})
            wait_for(mb_alarm, 10, "plc.retain_error again")
    finally:
        opcua.close()
        code = rt.stop()  # SIGTERM: a clean stop
    log = rt.log()
    assert code == 1, log
    assert re.search(r"retain: stopping with values not saved: .*"
                     r"spray\.flow_sp = 8\.5 \(on disk: 7\.25\)", log), log
    assert "stopped, but retained values not saved" in log
    assert on_disk(data)["spray.flow_sp"] == 7.25
