"""Every pymodbus internal the Modbus server relies on, behind one seam (pymodbus 3.16).

pymodbus documents its servers (``ModbusTcpServer(context, address=, custom_pdu=)``,
``serve_forever``, ``shutdown``), ``SimDevice`` and its PDU classes. ``tcp.py`` needs more
than that to frame, gate and bound connections itself, and every such use is here, named for
what it does, so that an upgrade has one module to read and ``pyproject.toml`` pins the minor
version this module was written against (``versions.py`` refuses to start on another):

* the per-connection handler ``ServerRequestHandler`` (``pymodbus.server.requesthandler``):
  its constructor ``(owner, trace_packet, trace_pdu, trace_connect)``, its ``server``,
  ``transport``, ``last_pdu`` / ``last_addr``, ``handle_request()`` (serves ``last_pdu``
  from the datastore), ``server_send(pdu, addr)``, ``send(data, addr)``, ``close()`` and the
  hooks ``callback_disconnected`` / ``callback_data`` / ``data_received``;
* the server's ``callback_new_connection()`` hook (which handler a new connection gets),
  ``active_connections`` (handlers by id), ``decoder.decode(pdu)`` (bytes to a request with
  the custom PDUs), ``comm_params.source_address`` and ``transport`` (the listener);
* ``ModbusPDU.verifyCount``, which ``decode`` calls to refuse a quantity outside the spec;
* the datastore's ``async_getValues(device_id, fc, address, count)`` that a request's
  ``datastore_update(context, device_id)`` is given (a ``SimCore``);
* the name of the logger pymodbus logs to (``pymodbus.logging.Log``).

``tests/comm/test_compat_modbus.py`` checks each one, so an upgrade that moves one fails
with a sentence naming it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ModbusPDU
from pymodbus.server import ModbusTcpServer
from pymodbus.server.requesthandler import ServerRequestHandler

__all__ = [
    "LOGGER",
    "AnyQuantity",
    "ConnectionHandler",
    "TcpServer",
    "connection_handlers",
    "current_request",
    "decode_request",
    "listen_address",
    "listener",
    "read_datastore",
    "set_request",
]

# where pymodbus logs (its ``Log`` class), e.g. "Failed to start server"
LOGGER = "pymodbus.logging"


class ConnectionHandler(ServerRequestHandler):
    """pymodbus' handler of one client connection, made from its server alone.

    Its ``handle_request()`` serves the current request (``set_request``) from the datastore
    and answers it; ``server_send(pdu, addr)`` answers; ``send``, ``close``, ``transport``
    and ``server`` are pymodbus' (see the module docstring). A subclass takes over framing
    in ``data_received`` (pymodbus' own framer is never used) and is told of the end of the
    connection by ``on_disconnected()``."""

    def __init__(self, owner: ModbusTcpServer) -> None:
        super().__init__(owner, owner.trace_packet, owner.trace_pdu, owner.trace_connect)

    def on_disconnected(self) -> None:
        """Called once the connection is lost or closed."""

    def callback_disconnected(self, exc: Exception | None) -> None:
        self.on_disconnected()
        super().callback_disconnected(exc)

    def callback_data(self, data: bytes, addr: tuple[Any, ...] | None = None) -> int:
        # pymodbus' framing; a subclass frames in ``data_received`` and never gets here
        raise RuntimeError("this Modbus handler frames its own data in data_received")


class TcpServer(ModbusTcpServer):
    """``ModbusTcpServer`` that asks ``new_connection()`` for each connection's handler."""

    def new_connection(self) -> ConnectionHandler:
        return ConnectionHandler(self)

    def callback_new_connection(self) -> ConnectionHandler:
        return self.new_connection()


def set_request(handler: ServerRequestHandler, pdu: ModbusPDU) -> None:
    """Make ``pdu`` the request that ``handler.handle_request()`` serves next."""
    handler.last_pdu, handler.last_addr = pdu, None


def current_request(handler: ServerRequestHandler) -> ModbusPDU | None:
    """The request ``handler.handle_request()`` serves (None if there is none)."""
    pdu: ModbusPDU | None = handler.last_pdu
    return pdu


def decode_request(server: ModbusTcpServer, pdu: bytes) -> ModbusPDU | None:
    """A request PDU (function code first) decoded with the server's request classes
    (its ``custom_pdu`` included), or None if it cannot be decoded."""
    request: ModbusPDU | None = server.decoder.decode(pdu)
    return request


def connection_handlers(server: ModbusTcpServer) -> list[Any]:
    """The handlers of the server's open connections (a copy)."""
    return list(server.active_connections.values())


def listen_address(server: ModbusTcpServer) -> tuple[str, int] | None:
    """The (host, port) the server was asked to listen on."""
    address: tuple[str, int] | None = server.comm_params.source_address
    return address


def listener(server: ModbusTcpServer) -> Any:
    """The listening ``asyncio.Server`` once ``serve_forever`` has returned, else None."""
    return server.transport or None


async def read_datastore(
    context: Any, device_id: int, function_code: int, address: int, count: int
) -> Sequence[int] | ExcCodes:
    """Values from the datastore a request's ``datastore_update`` is given, or the
    exception code the access hook answered."""
    values: Sequence[int] | ExcCodes = await context.async_getValues(
        device_id, function_code, address, count
    )
    return values


class AnyQuantity:
    """Mixin for a request class: decode any quantity (pymodbus' ``decode`` refuses one
    outside the spec through ``verifyCount``); the caller checks the quantity itself."""

    def verifyCount(self, max_count: int, count: int = -1) -> None:
        return None
