"""PID mode commands through a real `plc-runtime run` (issue 19, point 1).

The production layout: the engine in its own process on the real clock, the OPC UA server
in the comm process, which sees the engine only through shared-memory snapshots and the
write socket; the client in a third process. Every SetMode answers Good only once the
block took it, and the State node then shows the mode; a refused one says why.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from plc_runtime.comm.passwords import hash_password
from plc_runtime.default_project import PROJECT_FILE, portable_text
from tests.comm.opcua_client_worker import ClientProcess
from tests.runtime.support import RunningRuntime

pytestmark = pytest.mark.slow

PID = "ns=2;s=/PLC/Programs/cascade/pressure_pid"
STATE = "ns=2;s=pid.pressure.State"
PASSWORD = "otto-pass-1"


@pytest.fixture
def runtime(tmp_path: Path) -> Iterator[RunningRuntime]:
    text = portable_text(PROJECT_FILE)
    user = (f"    users:\n      - name: otto\n        role: operator\n"
            f"        password_hash: '{hash_password(PASSWORD, n=2**10)}'\n")
    assert "    anonymous: read\n" in text
    text = text.replace("    anonymous: read\n", "    anonymous: read\n" + user, 1)
    text = text.replace("  modbus:\n", "  modbus:\n    enabled: false\n", 1)
    path = tmp_path / "project.yaml"
    path.write_text(text)
    rt = RunningRuntime(path, tmp_path / "data")
    try:
        rt.wait_ready(60.0)
        yield rt
    finally:
        rt.stop()


def test_set_mode_calls_through_the_process_split(runtime: RunningRuntime) -> None:
    client = ClientProcess()
    try:
        url = f"opc.tcp://127.0.0.1:{runtime.opcua_port}/plc"
        client.run("connect", url, "otto", PASSWORD)
        modes = [4, 3] * 20
        got = client.run("mode_calls", PID, f"{PID}/SetMode", modes, 0.1, 7, STATE, timeout=120)
        assert got == [f"Good, State {m}" for m in modes]
        # ManualEnable TRUE locks the mode: refused at once, nothing written
        assert client.run("write", [("ns=2;s=pid.pressure.ManualEnable", True, "Boolean")]) == [
            "Good"]
        assert client.run("call", PID, f"{PID}/SetMode", [(0, "Int32")]) == (
            "BadInvalidState", ["Good"])
    finally:
        client.close()
