"""Contracts of the library internals behind ``modbus/compat.py`` and ``opcua/compat.py``.

One test per internal the comm servers use. Each checks that the internal still exists with
the shape the compat module was written against (``inspect.signature``, ``hasattr``) and,
where that is cheap, that it still does what compat relies on. A failure says which
internal moved and which compat function relies on it: fix that function (and only it),
then widen the pin in ``pyproject.toml`` and ``plc_runtime/comm/versions.py``.
"""

from __future__ import annotations

import asyncio
import inspect
import socket
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest

# --- helpers ---


def needs(ok: object, internal: str, used_by: str) -> None:
    """Fail with one sentence naming the internal unless ``ok``."""
    if not ok:
        pytest.fail(
            f"library internal changed: {internal} (which {used_by} relies on) is gone or "
            "has another shape in the installed version",
            pytrace=False,
        )


def params(func: Callable[..., Any]) -> list[str]:
    """The parameter names of a function, without ``self``."""
    names = list(inspect.signature(func).parameters)
    return names[1:] if names and names[0] == "self" else names


async def until(cond: Callable[[], bool], what: str, timeout_s: float = 10.0) -> None:
    """Wait (polling the loop) until ``cond()``; fail naming ``what`` after ``timeout_s``."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while not cond():
        if loop.time() > end:
            pytest.fail(f"timed out waiting until {what}")
        await asyncio.sleep(0.01)


# ===================================================================== pymodbus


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


# ===================================================================== asyncua


def test_asyncua_protocol_constructor_and_factory() -> None:
    from asyncua.server.binary_server_asyncio import BinaryServer, OPCUAProtocol

    needs(
        params(OPCUAProtocol.__init__)
        == ["iserver", "policies", "clients", "closing_tasks", "limits"],
        "OPCUAProtocol(iserver, policies, clients, closing_tasks, limits)",
        "opcua compat.make_protocol",
    )
    needs(
        params(getattr(BinaryServer, "_make_protocol", lambda self, *a: None)) == [],
        "BinaryServer._make_protocol()",
        "opcua compat.ServerWithProtocol",
    )
    needs(
        "self._make_protocol" in inspect.getsource(BinaryServer.start),
        "BinaryServer.start() listening with self._make_protocol as the protocol factory",
        "opcua compat.ServerWithProtocol",
    )


def test_asyncua_server_start_assigns_bserver() -> None:
    from asyncua import Server

    src = inspect.getsource(Server.start)
    needs(
        "self.bserver = BinaryServer(" in src
        and src.index("self.bserver = BinaryServer(") < src.index("self.bserver.start()"),
        "Server.start() assigning a new BinaryServer to self.bserver before starting it",
        "opcua compat.ServerWithProtocol",
    )


async def test_asyncua_binary_server_attributes() -> None:
    from asyncua.common.connection import TransportLimits
    from asyncua.server.binary_server_asyncio import BinaryServer

    from plc_runtime.comm.opcua import compat

    bserver = BinaryServer(compat.new_internal_server(), "127.0.0.1", 0, TransportLimits())
    for name in ("_policies", "clients", "closing_tasks", "limits", "iserver", "port"):
        needs(hasattr(bserver, name), f"BinaryServer.{name}", "opcua compat.make_protocol")
    proto = compat.make_protocol(bserver, compat.ConnectionProtocol)
    needs(proto.policies is bserver._policies and proto.clients is bserver.clients,
          "OPCUAProtocol.policies / clients", "opcua compat.make_protocol")  # fmt: skip


def test_asyncua_protocol_buffer() -> None:
    from asyncua.common.connection import TransportLimits
    from asyncua.server.binary_server_asyncio import BinaryServer

    from plc_runtime.comm.opcua import compat

    bserver = BinaryServer(compat.new_internal_server(), "127.0.0.1", 0, TransportLimits())
    proto = compat.make_protocol(bserver, compat.ConnectionProtocol)
    assert isinstance(proto, compat.ConnectionProtocol)
    for name in ("limits", "peer_name", "transport"):
        needs(hasattr(proto, name), f"OPCUAProtocol.{name}", "transport.GuardedProtocol")
    needs(hasattr(proto.limits, "max_recv_buffer"), "TransportLimits.max_recv_buffer",
          "transport.GuardedProtocol")  # fmt: skip
    needs(proto.buffered == b"", "OPCUAProtocol._buffer", "opcua compat.ConnectionProtocol")
    part = b"HELF\x20\x00"  # 6 of a header's 8 bytes: asyncua waits for the rest
    proto.data_received(part)
    needs(
        proto.buffered == part,
        "OPCUAProtocol._buffer holding what is not yet a whole chunk",
        "opcua compat.ConnectionProtocol.buffered",
    )
    proto.drop_buffered()
    assert proto.buffered == b""


async def test_asyncua_connections_get_the_protocol_class(tmp_path: Path) -> None:
    """Over TCP: a started server's connections are of ``protocol_class`` (the bserver swap),
    and asyncua keeps an unfinished chunk in what ``buffered`` reads."""
    from asyncua.server.binary_server_asyncio import BinaryServer

    from plc_runtime.comm.opcua import compat

    made: list[compat.ConnectionProtocol] = []

    class Recorder(compat.ConnectionProtocol):
        def connection_made(self, transport: asyncio.BaseTransport) -> None:
            made.append(self)
            super().connection_made(transport)

    class Server(compat.ServerWithProtocol):
        protocol_class = Recorder

    server = Server()
    await server.init()
    server.disable_clock()
    server.set_endpoint("opc.tcp://127.0.0.1:0/contract/")
    await server.start()
    try:
        needs(isinstance(server.bserver, BinaryServer), "Server.bserver", "opcua compat")
        port = compat.listening_port(server)
        needs(port > 0, "BinaryServer.port (the real port when asked for 0)",
              "opcua compat.listening_port")  # fmt: skip
        client = await asyncio.to_thread(socket.create_connection, ("127.0.0.1", port), 5.0)
        try:
            await until(lambda: bool(made), "the server made a protocol for the connection")
            needs(
                compat.open_connections(server) == 1,
                "BinaryServer.clients",
                "opcua compat.open_connections",
            )
            await asyncio.to_thread(client.sendall, b"HELF\x20\x00")
            await until(lambda: made[0].buffered == b"HELF\x20\x00",
                        "the partial header is buffered")  # fmt: skip
        finally:
            client.close()
    finally:
        await server.stop()
    needs(made and type(made[0]) is Recorder,
          "Server.start() assigning bserver, then BinaryServer._make_protocol() making the "
          "connections", "opcua compat.ServerWithProtocol")  # fmt: skip


async def test_asyncua_internal_server_sessions() -> None:
    from asyncua import ua
    from asyncua.crypto.permission_rules import UserRole
    from asyncua.server.internal_server import InternalServer
    from asyncua.server.internal_session import InternalSession

    from plc_runtime.comm.opcua import compat

    needs(params(InternalServer.__init__) == ["user_manager"], "InternalServer(user_manager)",
          "opcua compat.InternalServerBase")  # fmt: skip
    needs(
        params(InternalServer.create_session) == ["name", "user", "external"],
        "InternalServer.create_session(name, user, external)",
        "opcua compat.InternalServerBase",
    )
    needs(
        params(InternalSession.__init__)
        == ["internal_server", "aspace", "submgr", "name", "user", "external"],
        "InternalSession(internal_server, aspace, submgr, name, user, external)",
        "opcua compat.make_session",
    )
    import asyncua.server.uaprocessor as uaprocessor

    needs(
        "self.iserver.create_session(" in inspect.getsource(uaprocessor),
        "asyncua creating client sessions through InternalServer.create_session",
        "opcua compat.InternalServerBase",
    )

    class Session(compat.SessionBase):
        pass

    class Iserver(compat.InternalServerBase):
        session_class = Session

    iserver = Iserver(None, max_session_timeout_s=30)
    needs(iserver.allow_remote_admin is False, "InternalServer.allow_remote_admin",
          "opcua compat.InternalServerBase")  # fmt: skip
    session = iserver.create_session("contract", external=True)
    needs(
        isinstance(session, Session)
        and session.external is True
        and session.iserver is iserver
        and session.user.role == UserRole.Anonymous,
        "InternalSession.external / iserver / user",
        "session.PlcSession",
    )
    result = await session.create_session(
        ua.CreateSessionParameters(RequestedSessionTimeout=3_600_000)
    )
    needs(
        result.RevisedSessionTimeout == 30_000,
        "InternalServer.max_session_timeout_ms capping a session's timeout",
        "opcua compat.InternalServerBase",
    )


def test_asyncua_session_services() -> None:
    from asyncua.server.internal_session import InternalSession

    shapes = {"read": ["params"], "write": ["params"], "call": ["params"],
              "history_read": ["params"], "add_nodes": ["params"]}  # fmt: skip
    for name, want in shapes.items():
        fn = getattr(InternalSession, name, None)
        needs(
            fn is not None and inspect.iscoroutinefunction(fn) and params(fn) == want,
            f"async InternalSession.{name}({', '.join(want)})",
            "session.PlcSession and model.add_model",
        )


def test_asyncua_internal_server_attributes() -> None:
    from plc_runtime.comm.opcua import compat

    iserver = compat.new_internal_server()
    for name in ("isession", "aspace", "subscription_service", "endpoints", "certificate",
                 "private_key", "server_status_node", "current_time_node", "history_manager",
                 "_external_sessions"):  # fmt: skip
        needs(hasattr(iserver, name), f"InternalServer.{name}", "opcua compat")
    needs(hasattr(iserver.subscription_service, "subscriptions"),
          "SubscriptionService.subscriptions", "opcua compat.subscription_count")  # fmt: skip
    needs(params(iserver.history_manager.set_storage) == ["storage"],
          "HistoryManager.set_storage(storage)", "opcua compat.set_history_storage")  # fmt: skip
    needs(compat.internal_session(iserver) is iserver.isession, "InternalServer.isession",
          "opcua compat.internal_session")  # fmt: skip
    needs(compat.external_session_count(iserver) == 0, "InternalServer._external_sessions",
          "opcua compat.external_session_count")  # fmt: skip


def test_asyncua_policy_uris() -> None:
    from asyncua import ua

    from plc_runtime.comm.opcua import compat

    base = "http://opcfoundation.org/UA/SecurityPolicy#"  # OPC UA Part 7
    needs(
        compat.policy_uri(ua.SecurityPolicyType.NoSecurity) == base + "None"
        and compat.policy_uri(ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt)
        == base + "Basic256Sha256",
        "SECURITY_POLICY_TYPE_MAP (policy type -> (policy class with URI, ...))",
        "opcua compat.policy_uri",
    )


async def test_asyncua_node_value_attribute_and_datachange_callbacks() -> None:
    from asyncua import ua
    from asyncua.server.address_space import AddressSpace, AttributeValue, NodeData

    from plc_runtime.comm.opcua import compat

    aspace = AddressSpace()
    nodeid = ua.NodeId(1, 2)
    node = NodeData(nodeid)
    needs(isinstance(getattr(node, "attributes", None), dict), "NodeData.attributes",
          "opcua compat.value_attribute")  # fmt: skip
    stored = AttributeValue(ua.DataValue(ua.Variant(1, ua.VariantType.Int32)))
    needs(hasattr(stored, "value") and hasattr(stored, "datachange_callbacks"),
          "AttributeValue.value / datachange_callbacks", "opcua compat.store_value")  # fmt: skip
    node.attributes[ua.AttributeIds.Value] = stored
    aspace[nodeid] = node
    got: list[tuple[int, ua.DataValue]] = []

    async def on_change(handle: int, dv: ua.DataValue) -> None:
        got.append((handle, dv))

    _status, handle = aspace.add_datachange_callback(nodeid, ua.AttributeIds.Value, on_change)
    attval = compat.value_attribute(aspace, nodeid)
    needs(attval is stored, "NodeData.attributes[AttributeIds.Value]",
          "opcua compat.value_attribute")  # fmt: skip
    dv = ua.DataValue(ua.Variant(42, ua.VariantType.Int32))
    callbacks = compat.store_value(attval, dv)
    needs(
        set(callbacks) == {handle},
        "AttributeValue.datachange_callbacks holding the monitored items' callbacks",
        "opcua compat.store_value",
    )
    for h, cb in callbacks.items():
        await cb(h, dv)
    assert got == [(handle, dv)]
    needs(
        aspace.read_attribute_value(nodeid, ua.AttributeIds.Value).Value.Value == 42,
        "AttributeValue.value being what a Read returns",
        "opcua compat.store_value",
    )


def test_asyncua_shelf_of_a_loaded_address_space(tmp_path: Path) -> None:
    from asyncua import ua
    from asyncua.server.address_space import AddressSpace, NodeData

    from plc_runtime.comm.opcua import compat

    built = AddressSpace()
    nodeid = ua.NodeId(7, 0)
    built[nodeid] = NodeData(nodeid)
    needs(compat.shelf_of(built) is None, "AddressSpace._nodes", "opcua compat.shelf_of")
    built.make_aspace_shelf(tmp_path / "shelf")
    loaded = AddressSpace()
    loaded.load_aspace_shelf(tmp_path / "shelf")
    shelf = compat.shelf_of(loaded)
    try:
        needs(shelf is not None, "AddressSpace._nodes.source (the shelf after "
              "load_aspace_shelf)", "opcua compat.shelf_of")  # fmt: skip
        assert nodeid in loaded
    finally:
        if shelf is not None:
            shelf.close()


async def test_asyncua_history_sqlite_internals(tmp_path: Path) -> None:
    from asyncua import ua
    from asyncua.server.history_sql import HistorySQLite

    from plc_runtime.comm.opcua import compat

    needs(
        params(HistorySQLite.__init__) == ["path", "max_history_data_response_size"],
        "HistorySQLite(path, max_history_data_response_size)",
        "history.PlcHistory",
    )

    class History(compat.HistorySQLiteBase):
        def table_name(self, node_id: ua.NodeId) -> str:
            return f"contract_{node_id.Identifier}"

    path = tmp_path / "h.sqlite3"
    history = History(str(path), max_history_data_response_size=7)
    needs(history.db is None and history.db_file == str(path), "HistorySQLite._db / _db_file",
          "opcua compat.HistorySQLiteBase")  # fmt: skip
    needs(history.max_history_data_response_size == 7,
          "HistorySQLite.max_history_data_response_size", "history.PlcHistory")  # fmt: skip
    await history.init()
    try:
        needs(history.db is not None, "HistorySQLite.init() opening HistorySQLite._db",
              "opcua compat.HistorySQLiteBase")  # fmt: skip
        await history.new_historized_node(ua.NodeId(5, 2), timedelta(seconds=60))
        async with history.db.execute("SELECT name FROM sqlite_master WHERE type='table'") as cur:
            tables = [row[0] async for row in cur]
        needs(
            "contract_5" in tables,
            "HistorySQLite.new_historized_node naming its table through _get_table_name",
            "opcua compat.HistorySQLiteBase.table_name",
        )
    finally:
        await history.stop()


def test_asyncua_variant_binary() -> None:
    from asyncua import ua

    from plc_runtime.comm.opcua import compat

    for var in (ua.Variant(3.25, ua.VariantType.Double), ua.Variant(-7, ua.VariantType.Int32),
                ua.Variant(True, ua.VariantType.Boolean)):  # fmt: skip
        data = compat.variant_to_bytes(var)
        needs(
            isinstance(data, bytes) and compat.variant_from_bytes(data) == var,
            "ua_binary.variant_to_binary / variant_from_binary(Buffer)",
            "opcua compat.variant_to_bytes / variant_from_bytes",
        )
    # OPC UA Part 6, 5.2.2.16: the encoding byte is the type id; a Double is 8 bytes after it
    assert compat.variant_to_bytes(ua.Variant(3.25, ua.VariantType.Double))[0] == 11


def test_asyncua_validator_loggers_and_service_error() -> None:
    import asyncua.crypto.truststore as truststore
    import asyncua.crypto.validator as validator

    from plc_runtime.comm.opcua import compat

    for module in (truststore, validator):
        logger = getattr(module, "_logger", None)
        needs(
            logger is not None and logger.name in compat.VALIDATOR_LOGGERS,
            f"the logger of {module.__name__} ({getattr(logger, 'name', None)!r})",
            "opcua compat.VALIDATOR_LOGGERS (trust.quiet_validator_logs)",
        )
    needs(
        "raise ServiceError(" in inspect.getsource(validator)
        and params(compat.ServiceError.__init__) == ["code"],
        "CertificateValidator refusing with ServiceError(code)",
        "trust.trusted_client_validator",
    )


def test_asyncua_user_manager_and_permission_hooks() -> None:
    from asyncua.crypto.permission_rules import PermissionRuleset
    from asyncua.server.user_managers import UserManager

    needs(
        params(UserManager.get_user) == ["iserver", "username", "password", "certificate"],
        "UserManager.get_user(iserver, username, password, certificate)",
        "access.PlcUserManager",
    )
    needs(
        params(PermissionRuleset.check_validity) == ["user", "action_type", "body"],
        "PermissionRuleset.check_validity(user, action_type, body)",
        "access.PlcPermissions",
    )
