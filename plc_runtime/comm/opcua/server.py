"""OPC UA server over the tag table (asyncua).

``OpcuaServer(config, gateway)`` builds the information model from the project (see
``opcua_model``), publishes changed values from each new snapshot (``opcua_publish``), turns
client writes and method calls into the gateway's submit and command doors
(``opcua_gate``), historizes ``history: true`` tags in SQLite (``opcua_history``), and
serves the endpoints and logins of ``comm.opcua`` (``opcua_security``, ``opcua_access``).
It runs on the asyncio loop it is started on; ``runtime.CommThread`` gives it a thread of
its own so that asyncua's work never runs in the scan's thread.
"""

from __future__ import annotations

import asyncio
import contextlib
import copy
import ipaddress
import logging
import urllib.parse
from datetime import UTC, datetime, timedelta
from typing import Any

from asyncua import Server, ua
from asyncua.crypto.permission_rules import User, UserRole

from ...project.loader import PlcConfig
from .. import Gateway
from ..ack import WriteDoor
from . import compat
from .access import PlcPermissions, PlcUserManager, rights_of
from .aspace import close_cache
from .gate import MethodGate, WriteGate
from .history import PlcHistory
from .history_read import HistoryService
from .model import MethodBinding, ModelPlan, add_model, plan_model
from .publish import Publisher
from .security import POLICIES, Credentials, OpcuaSecurityError, load_credentials
from .session import PlcInternalServer
from .transport import PlcUaServer
from .trust import quiet_validator_logs, trusted_client_validator

__all__ = ["HISTORY_FILE", "OpcuaServer"]

log = logging.getLogger("plc_runtime.comm.opcua")

HISTORY_FILE = "opcua_history.sqlite3"
MIN_PUBLISH_MS = 10.0  # polling faster than this costs the scan more GIL time than it gives
_INTERNAL_USER = User(role=UserRole.Admin)  # server-side calls (asyncua's internal session)


class OpcuaServer:
    """The OPC UA server of a project. ``start()`` returns once it listens."""

    name = "opcua"

    def __init__(self, config: PlcConfig, gateway: Gateway) -> None:
        self.config = config
        self.gateway = gateway
        self.door = WriteDoor(gateway, config.write_timeout_ms / 1000.0)
        self.settings = config.opcua
        fastest = min((t.interval_ms for t in config.tasks), default=100.0)
        self.publish_interval_ms = max(MIN_PUBLISH_MS, fastest)
        self.server: Server | None = None
        self.plan: ModelPlan | None = None
        self.publisher: Publisher | None = None
        self.history: PlcHistory | None = None
        self.credentials: Credentials | None = None
        self.ns = 0
        self.port = 0
        self._task: asyncio.Task[None] | None = None
        self._publish_lock = asyncio.Lock()  # one publish at a time, or an older one could win
        self._scoped = contextlib.ExitStack()  # process-wide settings held while it runs

    @property
    def application_uri(self) -> str:
        name = urllib.parse.quote(self.config.project.name, safe="-_.")
        return f"urn:plc-runtime:{name}:server"

    @property
    def endpoint_url(self) -> str:
        """The endpoint clients connect to (with the real port once started)."""
        url = urllib.parse.urlparse(self.settings.endpoint)
        port = self.port or url.port
        host = url.hostname or "127.0.0.1"
        host = f"[{host}]" if ":" in host else host  # an IPv6 literal
        return urllib.parse.urlunparse(url._replace(netloc=f"{host}:{port}"))

    # --- lifecycle ---

    async def start(self) -> None:
        st = self.settings
        url = urllib.parse.urlparse(st.endpoint)
        host = url.hostname or "127.0.0.1"
        if st.anonymous == "off" and not st.users:
            raise OpcuaSecurityError(
                "comm.opcua: anonymous is 'off' and no users are configured, so no client "
                "could log in; add a user with `plc-runtime user add` or set anonymous: read"
            )
        self.credentials = creds = load_credentials(
            st, self.config.project.data_dir, self.application_uri, host, self._server_name()
        )
        iserver = PlcInternalServer(PlcUserManager(st.users, st.anonymous))
        server = PlcUaServer(iserver=iserver)
        server.name = self._server_name()
        server.product_uri = "urn:plc-runtime"
        server.manufacturer_name = "plc-runtime"
        # asyncua's own 1 s clock task makes stop() wait up to a second; the publish loop
        # keeps ServerStatus.CurrentTime going instead (clients watch it as a heartbeat)
        server.disable_clock()
        if any(t.history for t in self.config.tags):
            self.history = PlcHistory(
                self.config.project.data_dir / HISTORY_FILE,
                timedelta(seconds=st.history_period_s),
            )
            compat.set_history_storage(server, self.history)
        self.server = server
        try:
            await server.init()
            await self._configure(server, creds, host)
            await self._build(server)
            await server.start()
            self._check_endpoints(server)
        except BaseException:
            await self._shutdown()
            raise
        self.port = compat.listening_port(server)
        self._task = asyncio.create_task(self._publish_loop(), name="opcua-publish")
        log.info(
            "OPC UA server on %s (security: %s; anonymous: %s; %d user(s); ns=%d %s)",
            self.endpoint_url,
            ", ".join(st.security),
            st.anonymous,
            len(st.users),
            self.ns,
            st.namespace,
        )

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        await self._shutdown()

    async def _shutdown(self) -> None:
        server, self.server = self.server, None
        try:
            if server is not None:
                try:
                    await server.stop()
                finally:
                    close_cache(compat.address_space(server))
        finally:
            self._scoped.close()

    # --- building ---

    def _server_name(self) -> str:
        return f"plc-runtime {self.config.project.name}"

    async def _configure(self, server: Server, creds: Credentials | None, host: str) -> None:
        st = self.settings
        await server.set_application_uri(creds.application_uri if creds else self.application_uri)
        server.set_endpoint(st.endpoint)
        server.set_security_policy([POLICIES[s] for s in st.security], PlcPermissions())
        tokens: list[type] = []
        if st.anonymous == "read":
            tokens.append(ua.AnonymousIdentityToken)
        if st.users:
            tokens.append(ua.UserNameIdentityToken)
        server.set_identity_tokens(tokens)
        if creds is not None:
            compat.set_credentials(server, creds.certificate, creds.private_key)
        if st.trusted_clients is not None:
            validator, count = await trusted_client_validator(st.trusted_clients)
            self._scoped.enter_context(quiet_validator_logs())
            server.set_certificate_validator(validator)
            if all(s == "none" for s in st.security):
                log.warning(
                    "OPC UA: trusted_clients is set but only the None endpoint is on, where "
                    "clients send no certificate; add basic256sha256_sign_encrypt"
                )
            elif count == 0:
                log.warning(
                    "OPC UA: %s holds no certificate: no client can open a secure session",
                    st.trusted_clients,
                )
            else:
                log.info(
                    "OPC UA: %d trusted client certificate(s) in %s", count, st.trusted_clients
                )
        if st.users and all(s == "none" for s in st.security):
            log.warning(
                "OPC UA: only the None endpoint is on, so user passwords %s; add "
                "basic256sha256_sign_encrypt to comm.opcua.security",
                "are encrypted with the server certificate only"
                if creds
                else "travel in plain text",
            )
        if "none" in st.security and not _is_loopback(host):
            log.warning(
                "OPC UA: the None endpoint (no signing, no encryption) listens on %s, "
                "not only on this machine",
                host,
            )

    async def _build(self, server: Server) -> None:
        self.ns = await server.register_namespace(self.settings.namespace)
        snap = self.gateway.snapshot()
        plan = self.plan = plan_model(self.config, self.ns, snap, self.publish_interval_ms)
        await add_model(compat.internal_session(server), plan)
        aspace = compat.address_space(server)
        write_gate = WriteGate(self.door, plan.node_tags, lambda nodeid: nodeid in aspace)
        program_tasks = {p: t.name for t in self.config.tasks for p in t.programs}
        method_gate = MethodGate(self.door, plan.methods, program_tasks)
        for nodeid, binding in plan.methods.items():
            server.link_method(server.get_node(nodeid), self._internal_method(method_gate, binding))
        if self.history is not None:
            period = timedelta(seconds=self.settings.history_period_s)
            for spec in self.config.tags:
                if spec.history:
                    primary, *pins = plan.tag_nodes[spec.name]
                    await self.history.new_historized_node(primary, period)
                    for pin in pins:
                        self.history.alias(pin, primary)
        self.publisher = Publisher(aspace, snap.layout, plan.tag_nodes, self.history)
        await self.publisher.publish(snap)
        iserver: PlcInternalServer = server.iserver
        iserver.write_gate = write_gate
        iserver.method_gate = method_gate
        iserver.history_service = HistoryService(self.history, lambda nodeid: nodeid in aspace)

    @staticmethod
    def _internal_method(gate: MethodGate, binding: MethodBinding) -> Any:
        async def call(parent: ua.NodeId, *args: ua.Variant) -> ua.CallMethodResult:
            req = ua.CallMethodRequest(
                ObjectId=parent, MethodId=binding.nodeid, InputArguments=list(args)
            )
            return await gate.call(rights_of(_INTERNAL_USER), req, "server")

        return call

    def _check_endpoints(self, server: Server) -> None:
        offered = compat.offered_policy_uris(server)
        for s in self.settings.security:
            if compat.policy_uri(POLICIES[s]) not in offered:
                raise OpcuaSecurityError(
                    f"comm.opcua.security: the {s} endpoint could not be created "
                    "(no usable certificate)"
                )

    # --- publishing ---

    async def publish_now(self) -> int:
        """Publish the gateway's latest snapshot now; returns the number of changed tags."""
        if self.publisher is None:
            return 0
        async with self._publish_lock:
            return await self.publisher.publish(self.gateway.snapshot())

    async def _tick_clock(self) -> None:
        """ServerStatus.CurrentTime := now (what asyncua's disabled clock task did)."""
        server = self.server
        if server is None:
            return
        now = datetime.now(UTC)
        status_node, time_node = compat.status_nodes(server)
        status = copy.copy(await status_node.read_value())
        status.CurrentTime = now
        await status_node.write_value(status)
        await time_node.write_value(now)

    async def _publish_loop(self) -> None:
        loop = asyncio.get_running_loop()
        period = self.publish_interval_ms / 1000.0
        deadline = loop.time()
        next_tick = deadline
        while True:
            if loop.time() >= next_tick:
                next_tick = loop.time() + 1.0
                try:
                    await self._tick_clock()
                except Exception:
                    log.exception("OPC UA: updating ServerStatus.CurrentTime failed")
            deadline += period
            delay = deadline - loop.time()
            if delay < 0:  # fell behind: skip the missed slots rather than bunch up
                deadline = loop.time()
                delay = 0.0
            await asyncio.sleep(delay)
            try:
                await self.publish_now()
            except Exception:
                log.exception("OPC UA: publishing failed")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
