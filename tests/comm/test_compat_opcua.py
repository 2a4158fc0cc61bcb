"""Contracts of the library internals behind ``plc_runtime/comm/opcua/compat.py`` (asyncua).

One test per internal the OPC UA server uses. Each checks that the internal still exists with
the shape the compat module was written against (``inspect.signature``, ``hasattr``) and,
where that is cheap, that it still does what compat relies on. A failure says which
internal moved and which compat function relies on it: fix that function (and only it),
then widen the pin in ``pyproject.toml`` and ``plc_runtime/comm/versions.py``.
"""

from __future__ import annotations

import asyncio
import inspect
import socket
from datetime import timedelta
from pathlib import Path

from tests.comm.compat_support import needs, params, until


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
    for name in ("_policies", "clients", "closing_tasks", "limits", "iserver", "port",
                 "hostname"):  # fmt: skip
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

    class Binary(compat.BinaryServerBase):
        protocol_class = Recorder

    class Server(compat.ServerWithProtocol):
        binary_server_class = Binary

    server = Server()
    await server.init()
    server.disable_clock()
    server.set_endpoint("opc.tcp://127.0.0.1:0/contract/")
    await server.start()
    try:
        needs(type(server.bserver) is Binary and isinstance(server.bserver, BinaryServer),
              "Server.bserver", "opcua compat.ServerWithProtocol")  # fmt: skip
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


def test_asyncua_logger_names_and_service_error() -> None:
    import asyncua.crypto.truststore as truststore
    import asyncua.crypto.validator as validator
    import asyncua.server.server as server

    from plc_runtime.comm.opcua import compat

    needs(
        getattr(getattr(server, "_logger", None), "name", None) == compat.SERVER_LOGGER,
        f"the logger of asyncua.server.server ({compat.SERVER_LOGGER!r})",
        "opcua compat.SERVER_LOGGER (transport's filter of listen errors)",
    )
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
