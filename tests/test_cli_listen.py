"""A port in use is said in one line, exit 1, in the split and the in-process layout.

The port is held by a listening socket of the test on 127.0.0.1 (a port the OS picked). Both
ways the runtime learns of it are tried: the check before start (through the command), and a
server's own start (the comm process of the split layout, and each server in-process).
"""

from __future__ import annotations

import asyncio
import logging
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from plc_runtime.comm.listen import ListenError
from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.comm.opcua.server import OpcuaServer
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import load, with_overrides
from plc_runtime.runner.split import SplitRuntime
from plc_runtime.scan.engine import ScanEngine

REPO = Path(__file__).resolve().parent.parent
DEFAULT = str(PROJECT_FILE)


@pytest.fixture
def held(request: pytest.FixtureRequest) -> Iterator[int]:
    """A port of 127.0.0.1 that another program listens on."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def _in_use(port: int, door: str, option: str, host: str = "127.0.0.1") -> str:
    return f"cannot listen on {host}:{port} ({door}): address already in use; pick another with {option}"


def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", DEFAULT, "--duration", "2",
         "--data-dir", str(tmp_path), *args],
        capture_output=True, text=True, timeout=120, cwd=REPO,
    )


@pytest.mark.parametrize("layout", [[], ["--in-process"]], ids=["split", "in-process"])
def test_opcua_port_in_use_is_one_line_and_exit_1(
    tmp_path: Path, held: int, layout: list[str]
) -> None:
    proc = _run(tmp_path, "--opcua-port", str(held), "--modbus-port", "0", *layout)
    assert proc.returncode == 1, proc.stderr
    lines = proc.stderr.splitlines()
    assert _in_use(held, "OPC UA", "--opcua-port") in lines
    assert "Traceback" not in proc.stderr
    assert not [line for line in lines if " ERROR " in line]  # said once, by the line above


def test_modbus_port_in_use_in_process(tmp_path: Path, held: int) -> None:
    proc = _run(tmp_path, "--modbus-port", str(held), "--opcua-port", "0", "--in-process")
    assert proc.returncode == 1, proc.stderr
    assert _in_use(held, "Modbus TCP", "--modbus-port") in proc.stderr.splitlines()
    assert "Traceback" not in proc.stderr


def test_the_traceback_shows_at_debug(tmp_path: Path, held: int) -> None:
    proc = _run(tmp_path, "--modbus-port", str(held), "--no-comm", "--log-level", "debug")
    assert proc.returncode == 0  # --no-comm: nothing listens, nothing is in the way
    proc = _run(tmp_path, "--modbus-port", str(held), "--opcua-port", "0",
                "--log-level", "debug")
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "ListenError" in proc.stderr


def test_host_option_is_where_both_servers_listen(tmp_path: Path) -> None:
    with socket.socket() as s:  # 127.0.0.2 is loopback too, and not 127.0.0.1
        s.bind(("127.0.0.2", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = _run(tmp_path, "--host", "127.0.0.2", "--modbus-port", str(port),
                    "--opcua-port", "0")
    assert proc.returncode == 1, proc.stderr
    assert _in_use(port, "Modbus TCP", "--modbus-port", "127.0.0.2") in proc.stderr


def test_split_comm_process_that_cannot_listen(tmp_path: Path, held: int) -> None:
    """Past the command's check (the port taken in between): the comm process tells the
    supervisor, which raises the same sentence and stops the engine."""
    cfg = with_overrides(load(DEFAULT), data_dir=tmp_path, opcua_port=held, modbus_port=0)
    runtime = SplitRuntime(cfg)
    with pytest.raises(ListenError) as err:
        runtime.run(30)
    assert str(err.value) == _in_use(held, "OPC UA", "--opcua-port")
    assert runtime.engine_proc is not None and runtime.engine_proc.exitcode is not None
    assert runtime.comm_proc is not None and runtime.comm_proc.exitcode == 1


@pytest.mark.parametrize("door", ["modbus", "opcua"])
def test_a_server_start_raises_the_sentence_without_a_logged_traceback(
    tmp_path: Path, held: int, door: str, caplog: pytest.LogCaptureFixture
) -> None:
    cfg = with_overrides(load(DEFAULT), data_dir=tmp_path, modbus_port=held, opcua_port=held)
    engine = ScanEngine(cfg, retain=False)
    server = ModbusServer(cfg, engine) if door == "modbus" else OpcuaServer(cfg, engine)
    want = (_in_use(held, "Modbus TCP", "--modbus-port") if door == "modbus"
            else _in_use(held, "OPC UA", "--opcua-port"))

    async def start() -> None:
        try:
            await server.start()
        finally:
            await server.stop()

    logging.getLogger().setLevel(logging.INFO)
    with pytest.raises(ListenError) as err:
        asyncio.run(start())
    engine.close()
    assert str(err.value) == want
    assert not [r for r in caplog.records if r.exc_info or r.levelno >= logging.WARNING]
