"""Every asyncua internal the OPC UA server relies on, behind one seam (asyncua 2.1).

asyncua documents ``Server`` and its methods, ``ua``, the user manager and permission
ruleset hooks, the certificate helpers and the history storage interface. The server here
needs more than that (its own sessions, a bounded transport, batched history, fast
publishing), and every such use is here, named for what it does, so that an upgrade has one
module to read; ``pyproject.toml`` pins the minor version this module was written against
and ``versions.py`` refuses to start on another:

* transport: ``BinaryServer._make_protocol()`` (the factory of a connection's protocol),
  which reads ``_policies``; the ``OPCUAProtocol(iserver=, policies=, clients=,
  closing_tasks=, limits=)`` constructor and its ``_buffer``, ``limits``, ``peer_name``;
  ``Server.bserver``, which ``Server.start()`` assigns before starting it (the one moment
  our protocol class can be swapped in: asyncua has no hook for it);
* sessions: ``InternalServer(user_manager=)`` with ``create_session(name, user,
  external)``, ``InternalSession(iserver, aspace, subscription_service, name, user=,
  external=)``, ``allow_remote_admin``, ``max_session_timeout_ms``, ``isession`` (the
  server's own session, used to add nodes), ``aspace``, ``endpoints``, ``certificate`` /
  ``private_key``, ``server_status_node`` / ``current_time_node``, ``history_manager``,
  ``_external_sessions``, ``subscription_service.subscriptions``;
* the address space: ``aspace[nodeid].attributes[AttributeIds.Value]`` (an
  ``AttributeValue`` with ``value`` and ``datachange_callbacks``), and ``_nodes.source``
  (the shelf a cached standard address space was loaded from);
* history: ``HistorySQLite``'s connection ``_db``, its file ``_db_file`` and its table name
  hook ``_get_table_name``; ``variant_to_binary`` / ``variant_from_binary``;
* the names of the loggers of asyncua's ``Server`` and of its certificate validation, and
  ``ServiceError`` (``asyncua.common.utils``), which a refused certificate raises;
* ``SECURITY_POLICY_TYPE_MAP`` (a policy type to its URI).

``tests/comm/test_compat_opcua.py`` checks each one, so an upgrade that moves one fails
with a sentence naming it.
"""

from __future__ import annotations

import shelve
from typing import Any

import aiosqlite
from asyncua import Server, ua
from asyncua.common.utils import Buffer, ServiceError
from asyncua.crypto.permission_rules import User, UserRole
from asyncua.crypto.security_policies import SECURITY_POLICY_TYPE_MAP
from asyncua.server.binary_server_asyncio import BinaryServer, OPCUAProtocol
from asyncua.server.history_sql import HistorySQLite
from asyncua.server.internal_server import InternalServer
from asyncua.server.internal_session import InternalSession
from asyncua.ua.ua_binary import variant_from_binary, variant_to_binary

__all__ = [
    "SERVER_LOGGER",
    "VALIDATOR_LOGGERS",
    "BinaryServerBase",
    "ConnectionProtocol",
    "HistorySQLiteBase",
    "InternalServerBase",
    "ServerWithProtocol",
    "ServiceError",
    "SessionBase",
    "address_space",
    "external_session_count",
    "internal_session",
    "listening_port",
    "make_protocol",
    "make_session",
    "new_internal_server",
    "offered_policy_uris",
    "open_connections",
    "policy_uri",
    "set_credentials",
    "set_history_storage",
    "shelf_of",
    "status_nodes",
    "store_value",
    "subscription_count",
    "value_attribute",
    "variant_from_bytes",
    "variant_to_bytes",
]

# where asyncua's Server logs (among others, "error starting server" with a traceback)
SERVER_LOGGER = "asyncua.server.server"
# where asyncua's certificate checks log (TrustStore, CertificateValidator); a refused
# certificate raises ServiceError (its ``code`` a StatusCode value)
VALIDATOR_LOGGERS = ("asyncuagds.validate", "asyncua.crypto.validator")


# --- transport ---


class ConnectionProtocol(OPCUAProtocol):
    """asyncua's protocol of one OPC UA TCP connection. ``data_received`` may look at
    ``buffered`` (what arrived and is not yet a whole chunk) before asyncua's framing takes
    the new bytes, and ``drop_buffered()`` forgets it."""

    @property
    def buffered(self) -> bytes:
        data: bytes = self._buffer
        return data

    def drop_buffered(self) -> None:
        self._buffer = b""


def make_protocol(bserver: BinaryServer, cls: type[OPCUAProtocol]) -> OPCUAProtocol:
    """A ``cls`` protocol for a new connection of ``bserver``, made as asyncua makes its own."""
    return cls(
        iserver=bserver.iserver,
        policies=bserver._policies,
        clients=bserver.clients,
        closing_tasks=bserver.closing_tasks,
        limits=bserver.limits,
    )


class BinaryServerBase(BinaryServer):
    """asyncua's ``BinaryServer`` whose connections get ``protocol_class`` protocols; its
    ``start()`` (listen), ``hostname`` and ``port`` are asyncua's."""

    protocol_class: type[OPCUAProtocol] = OPCUAProtocol

    def _make_protocol(self) -> OPCUAProtocol:
        return make_protocol(self, self.protocol_class)


class ServerWithProtocol(Server):
    """asyncua's ``Server`` whose binary server is a ``binary_server_class``.

    ``Server.start()`` assigns a new ``BinaryServer`` to ``bserver`` and then starts it;
    the assignment turns it into a ``binary_server_class`` (asyncua has no hook for it)."""

    binary_server_class: type[BinaryServerBase] = BinaryServerBase

    @property
    def bserver(self) -> BinaryServer | None:
        return self._plc_bserver

    @bserver.setter
    def bserver(self, value: BinaryServer | None) -> None:
        if value is not None and type(value) is BinaryServer:
            value.__class__ = self.binary_server_class
        self._plc_bserver: Any = value


def listening_port(server: Server) -> int:
    """The TCP port a started server listens on (the real one when asked for port 0)."""
    bserver = server.bserver
    if bserver is None:
        raise RuntimeError("the OPC UA server is not started")
    return int(bserver.port)


def open_connections(server: Server) -> int:
    """The number of open OPC UA TCP connections of a started server."""
    bserver = server.bserver
    return 0 if bserver is None else len(bserver.clients)


# --- sessions and the internal server ---

SessionBase = InternalSession  # a session; ``read`` / ``write`` / ``call`` / ``history_read``


class InternalServerBase(InternalServer):
    """asyncua's ``InternalServer`` whose sessions are ``session_class`` objects."""

    session_class: type[InternalSession] = InternalSession

    def __init__(self, user_manager: Any, *, max_session_timeout_s: float) -> None:
        super().__init__(user_manager=user_manager)
        self.allow_remote_admin = False  # asyncua's default gives "admin" any password
        self.max_session_timeout_ms = max_session_timeout_s * 1000

    def create_session(
        self, name: str, user: User | None = None, external: bool = False
    ) -> InternalSession:
        return make_session(self, self.session_class, name, user, external)


def make_session(
    iserver: InternalServer,
    cls: type[InternalSession],
    name: str,
    user: User | None,
    external: bool,
) -> InternalSession:
    """A ``cls`` session of ``iserver``, made as asyncua makes its own (``user`` None: an
    anonymous user)."""
    user = user if user is not None else User(role=UserRole.Anonymous)
    return cls(
        iserver, iserver.aspace, iserver.subscription_service, name, user=user, external=external
    )


def new_internal_server() -> InternalServer:
    """A bare asyncua ``InternalServer`` (to build the standard address space)."""
    return InternalServer()


def _iserver(server: Server | InternalServer) -> InternalServer:
    return server if isinstance(server, InternalServer) else server.iserver


def internal_session(server: Server) -> InternalSession:
    """The server's own session (the Admin user): server-side calls such as add_nodes."""
    return _iserver(server).isession


def address_space(server: Server | InternalServer) -> Any:
    """The server's ``AddressSpace`` (``nodeid in aspace``, ``aspace[nodeid]``)."""
    return _iserver(server).aspace


def external_session_count(server: Server) -> int:
    """The number of client (external) sessions the server holds."""
    return len(_iserver(server)._external_sessions)


def subscription_count(server: Server) -> int:
    """The number of subscriptions the server holds (of every session)."""
    return len(_iserver(server).subscription_service.subscriptions)


def set_credentials(server: Server, certificate: Any, private_key: Any) -> None:
    """Give the server its application certificate and key (loaded objects, not files)."""
    iserver = _iserver(server)
    iserver.certificate = certificate
    iserver.private_key = private_key


def offered_policy_uris(server: Server) -> set[str]:
    """The security policy URIs of the endpoints a started server offers."""
    return {e.SecurityPolicyUri for e in _iserver(server).endpoints}


def policy_uri(policy: ua.SecurityPolicyType) -> str:
    """The URI of a security policy type."""
    return str(SECURITY_POLICY_TYPE_MAP[policy][0].URI)


def status_nodes(server: Server) -> tuple[Any, Any]:
    """The server's ServerStatus and ServerStatus.CurrentTime nodes."""
    iserver = _iserver(server)
    return iserver.server_status_node, iserver.current_time_node


def set_history_storage(server: Server, storage: Any) -> None:
    """Historize through ``storage`` (a ``HistoryStorageInterface``)."""
    _iserver(server).history_manager.set_storage(storage)


# --- the address space ---


def value_attribute(aspace: Any, nodeid: ua.NodeId) -> Any:
    """The stored Value attribute of a node (an asyncua ``AttributeValue``), to publish
    into with ``store_value``."""
    return aspace[nodeid].attributes[ua.AttributeIds.Value]


def store_value(attval: Any, dv: ua.DataValue) -> dict[int, Any]:
    """Store ``dv`` as a node's value (no checks); returns its data-change callbacks
    (handle -> coroutine function ``cb(handle, dv)``), which the caller awaits, as
    ``AddressSpace.write_attribute_value`` does."""
    attval.value = dv
    callbacks: dict[int, Any] = attval.datachange_callbacks
    return callbacks


def shelf_of(aspace: Any) -> shelve.Shelf[Any] | None:
    """The shelf an address space reads its standard nodes from, or None (in memory)."""
    source = getattr(getattr(aspace, "_nodes", None), "source", None)
    return source if isinstance(source, shelve.Shelf) else None


# --- history ---


class HistorySQLiteBase(HistorySQLite):
    """asyncua's SQLite history storage, with its connection, file and table names under
    names of ours: ``db``, ``db_file`` and the overridable ``table_name(node_id)``."""

    @property
    def db(self) -> aiosqlite.Connection:
        """The connection (None until ``init``, as in asyncua)."""
        conn: aiosqlite.Connection = self._db
        return conn

    @db.setter
    def db(self, conn: aiosqlite.Connection) -> None:
        self._db = conn

    @property
    def db_file(self) -> str:
        return str(self._db_file)

    def table_name(self, node_id: ua.NodeId) -> str:
        name: str = super()._get_table_name(node_id)
        return name

    def _get_table_name(self, node_id: ua.NodeId) -> str:
        return self.table_name(node_id)


def variant_to_bytes(var: ua.Variant) -> bytes:
    """A Variant in OPC UA binary encoding."""
    data: bytes = variant_to_binary(var)
    return data


def variant_from_bytes(data: bytes) -> ua.Variant:
    """A Variant from its OPC UA binary encoding."""
    return variant_from_binary(Buffer(data))
