"""Contracts of the library internals behind ``plc_runtime/comm/modbus/compat.py`` (pymodbus).

One test per internal the Modbus server uses. Each checks that the internal still exists with
the shape the compat module was written against (``inspect.signature``, ``hasattr``) and,
where that is cheap, that it still does what compat relies on. A failure says which
internal moved and which compat function relies on it: fix that function (and only it),
then widen the pin in ``pyproject.toml`` and ``plc_runtime/comm/versions.py``.
"""

from __future__ import annotations

import asyncio
import inspect
import socket
from typing import Any

import pytest

from tests.comm.compat_support import needs, params, until


def _device() -> Any:
    from pymodbus.simulator import DataType, SimData, SimDevice

    return SimDevice(id=1, simdata=[SimData(0, values=[7, 8, 9], datatype=DataType.REGISTERS)])


def _any_quantity_fc3() -> type[Any]:
    from pymodbus.pdu.register_message import ReadHoldingRegistersRequest

    from plc_runtime.comm.modbus import compat

    class AnyFC3(compat.AnyQuantity, ReadHoldingRegistersRequest):
        pass

    return AnyFC3


def test_pymodbus_handler_constructor() -> None:
    from pymodbus.server.requesthandler import ServerRequestHandler

    needs(
        params(ServerRequestHandler.__init__)
        == ["owner", "trace_packet", "trace_pdu", "trace_connect"],
        "ServerRequestHandler(owner, trace_packet, trace_pdu, trace_connect)",
        "modbus compat.ConnectionHandler",
    )


async def test_pymodbus_handler_knows_its_server() -> None:
    from plc_runtime.comm.modbus import compat

    server = compat.TcpServer(_device(), address=("127.0.0.1", 0))
    for name in ("trace_packet", "trace_pdu", "trace_connect"):
        needs(hasattr(server, name), f"ModbusTcpServer.{name}", "modbus compat.ConnectionHandler")
    handler = compat.ConnectionHandler(server)
    needs(handler.server is server, "ServerRequestHandler.server", "tcp._Handler")


def test_pymodbus_handler_methods() -> None:
    from pymodbus.server.requesthandler import ServerRequestHandler as H

    shapes = {
        "handle_request": [],
        "server_send": ["pdu", "addr"],
        "send": ["data", "addr"],
        "close": ["reconnect"],
        "callback_disconnected": ["exc"],
        "callback_data": ["data", "addr"],
        "data_received": ["data"],
        "connection_made": ["transport"],
    }
    for name, want in shapes.items():
        fn = getattr(H, name, None)
        needs(
            fn is not None and params(fn) == want,
            f"ServerRequestHandler.{name}({', '.join(want)})",
            "modbus compat.ConnectionHandler and tcp._Handler",
        )
    needs(
        inspect.iscoroutinefunction(H.handle_request),
        "ServerRequestHandler.handle_request (a coroutine)",
        "tcp._Handler._serve_pending",
    )


async def test_pymodbus_last_pdu_is_the_request_handle_request_serves() -> None:
    from plc_runtime.comm.modbus import compat

    server = compat.TcpServer(_device(), address=("127.0.0.1", 0), custom_pdu=[_any_quantity_fc3()])
    handler = compat.ConnectionHandler(server)
    request = compat.decode_request(server, bytes.fromhex("0300010002"))  # FC3 at 1, 2 regs
    assert request is not None
    request.dev_id, request.transaction_id = 1, 77
    sent: list[tuple[Any, Any]] = []
    handler.server_send = lambda pdu, addr: sent.append((pdu, addr))  # type: ignore[method-assign]
    compat.set_request(handler, request)
    needs(
        compat.current_request(handler) is request,
        "ServerRequestHandler.last_pdu",
        "modbus compat.set_request / current_request",
    )
    await handler.handle_request()
    needs(
        len(sent) == 1 and sent[0][1] is None,
        "ServerRequestHandler.handle_request() answering last_pdu through server_send(pdu, "
        "last_addr)",
        "modbus compat.set_request",
    )
    answer = sent[0][0]
    needs(
        list(answer.registers) == [8, 9] and answer.transaction_id == 77,
        "ServerRequestHandler.handle_request() serving last_pdu from the datastore",
        "modbus compat.set_request",
    )


async def test_pymodbus_decoder_decodes_with_the_custom_pdus() -> None:
    from plc_runtime.comm.modbus import compat

    cls = _any_quantity_fc3()
    server = compat.TcpServer(_device(), address=("127.0.0.1", 0), custom_pdu=[cls])
    needs(
        hasattr(server, "decoder") and params(server.decoder.decode) == ["frame"],
        "ModbusTcpServer.decoder.decode(frame)",
        "modbus compat.decode_request",
    )
    request = compat.decode_request(server, bytes.fromhex("030000007e"))  # 126 registers
    needs(
        isinstance(request, cls) and request.count == 126,
        "ModbusTcpServer.decoder decoding with the classes of custom_pdu",
        "modbus compat.decode_request",
    )
    needs(
        compat.decode_request(server, bytes.fromhex("030001")) is None,
        "ModbusTcpServer.decoder.decode returning None for a short PDU",
        "modbus compat.decode_request",
    )


def test_pymodbus_verify_count_is_how_decode_refuses_a_quantity() -> None:
    from pymodbus.pdu import ModbusPDU
    from pymodbus.pdu.register_message import ReadHoldingRegistersRequest

    needs(
        params(ModbusPDU.verifyCount) == ["max_count", "count"],
        "ModbusPDU.verifyCount(max_count, count)",
        "modbus compat.AnyQuantity",
    )
    with pytest.raises(ValueError):  # pymodbus' own class refuses 126 registers
        ReadHoldingRegistersRequest().decode(bytes.fromhex("0000007e"))
    relaxed = _any_quantity_fc3()()
    relaxed.decode(bytes.fromhex("0000007e"))
    needs(relaxed.count == 126, "ModbusPDU.decode checking the quantity through verifyCount",
          "modbus compat.AnyQuantity")


async def test_pymodbus_datastore_get_values() -> None:
    from pymodbus.pdu import ModbusPDU

    from plc_runtime.comm.modbus import compat

    needs(
        params(ModbusPDU.datastore_update) == ["context", "device_id"],
        "ModbusPDU.datastore_update(context, device_id)",
        "tcp._ReadRegisters",
    )
    server = compat.TcpServer(_device(), address=("127.0.0.1", 0))
    needs(
        params(server.context.async_getValues) == ["device_id", "func_code", "address", "count"],
        "the server context's async_getValues(device_id, func_code, address, count)",
        "modbus compat.read_datastore",
    )
    values = await compat.read_datastore(server.context, 1, 3, 0, 3)
    needs(list(values) == [7, 8, 9], "the server context's async_getValues returning the values",
          "modbus compat.read_datastore")  # fmt: skip


async def test_pymodbus_listen_address() -> None:
    from plc_runtime.comm.modbus import compat

    server = compat.TcpServer(_device(), address=("127.0.0.1", 0))
    needs(
        compat.listen_address(server) == ("127.0.0.1", 0),
        "ModbusTcpServer.comm_params.source_address",
        "modbus compat.listen_address",
    )
    needs(compat.listener(server) is None, "ModbusTcpServer.transport (None before listening)",
          "modbus compat.listener")  # fmt: skip
    needs(
        isinstance(getattr(server, "active_connections", None), dict),
        "ModbusTcpServer.active_connections (a dict of handlers)",
        "modbus compat.connection_handlers",
    )
    needs(
        params(type(server).callback_new_connection) == [],
        "ModbusTcpServer.callback_new_connection()",
        "modbus compat.TcpServer",
    )


async def test_pymodbus_connection_hooks_over_tcp() -> None:
    """A connection gets the handler ``new_connection`` makes, is listed in
    ``active_connections``, receives through ``data_received``, answers through ``send``,
    and is told of its end by ``on_disconnected`` (pymodbus' ``callback_disconnected``)."""
    from plc_runtime.comm.modbus import compat

    events: list[tuple[Any, ...]] = []

    class Recorder(compat.ConnectionHandler):
        def data_received(self, data: bytes) -> None:
            events.append(("data", data))
            self.send(b"echo:" + data)

        def on_disconnected(self) -> None:
            events.append(("gone",))

    class Server(compat.TcpServer):
        def new_connection(self) -> Recorder:
            return Recorder(self)

    server = Server(_device(), address=("127.0.0.1", 0))
    await server.serve_forever(background=True)
    try:
        sock_listener = compat.listener(server)
        needs(sock_listener is not None and sock_listener.sockets,
              "ModbusTcpServer.transport (the listening asyncio.Server)", "modbus compat.listener")  # fmt: skip
        port = sock_listener.sockets[0].getsockname()[1]
        client = await asyncio.to_thread(socket.create_connection, ("127.0.0.1", port), 5.0)
        try:
            await until(lambda: bool(compat.connection_handlers(server)), "a handler is listed")
            handlers = compat.connection_handlers(server)
            needs(
                len(handlers) == 1 and isinstance(handlers[0], Recorder),
                "ModbusTcpServer.callback_new_connection() making the connection's handler",
                "modbus compat.TcpServer",
            )
            needs(handlers[0].transport is not None, "ServerRequestHandler.transport",
                  "tcp._Handler")  # fmt: skip
            await asyncio.to_thread(client.sendall, b"abc")
            echo = await asyncio.to_thread(client.recv, 100)
            needs(("data", b"abc") in events and echo == b"echo:abc",
                  "ServerRequestHandler.data_received / send(data)", "tcp._Handler")  # fmt: skip
        finally:
            client.close()
        await until(lambda: ("gone",) in events, "the handler is told the connection ended")
        needs(
            not compat.connection_handlers(server),
            "ModbusTcpServer.active_connections dropping a closed connection",
            "modbus compat.connection_handlers",
        )
    finally:
        await server.shutdown()


def test_pymodbus_logger_name() -> None:
    from pymodbus.logging import Log

    from plc_runtime.comm.modbus import compat

    needs(
        getattr(getattr(Log, "_logger", None), "name", None) == compat.LOGGER,
        f"the logger of pymodbus' Log ({compat.LOGGER!r})",
        "modbus compat.LOGGER (tcp's filter of listen errors)",
    )
