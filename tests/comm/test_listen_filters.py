"""The filters that hide a library's own "cannot start" traceback (the CLI says it in one
line) are on the library's logger only while a server starts, never for the whole process."""

from __future__ import annotations

import importlib
import logging
import socket

import pytest

from plc_runtime.comm.listen import ListenError, QuietListenErrors
from plc_runtime.comm.modbus import compat as mb_compat
from plc_runtime.comm.opcua import compat as ua_compat


def _ours(name: str) -> list[logging.Filter]:
    return [f for f in logging.getLogger(name).filters if isinstance(f, QuietListenErrors)]


def test_importing_the_servers_installs_no_filter() -> None:
    importlib.import_module("plc_runtime.comm.modbus.tcp")
    importlib.import_module("plc_runtime.comm.opcua.transport")
    assert _ours(mb_compat.LOGGER) == []
    assert _ours(ua_compat.SERVER_LOGGER) == []


async def test_a_failed_modbus_start_leaves_no_filter_behind() -> None:
    from pymodbus.simulator import DataType, SimData, SimDevice

    from plc_runtime.comm.modbus.tcp import GuardedTcpServer

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        device = SimDevice(id=1, simdata=[SimData(0, values=[0], datatype=DataType.REGISTERS)])
        server = GuardedTcpServer(device, address=("127.0.0.1", port), gate=lambda _pdu: None,
                                  max_connections=4, idle_timeout_s=1.0)
        with pytest.raises(ListenError):
            await server.start()
    assert _ours(mb_compat.LOGGER) == []
