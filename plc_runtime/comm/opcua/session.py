"""asyncua's internal server with client Write and Call routed through our gates.

asyncua hands a session's Write request to its attribute service item by item (a refused
item does not stop the ones before it) and its Call request to the method service without
the user. ``PlcSession`` takes both over for client (external) sessions: a Write goes to the
``WriteGate`` as a whole, a Call of one of our methods to the ``MethodGate`` with the
session user's rights. Reads of UserAccessLevel and UserExecutable answer for the session's
user (asyncua stores one value for everybody), so a client greys out what it may not do.
HistoryRead goes to the ``HistoryService`` (``history_read``), which keeps a session's
continuation points until it uses, releases or closes them. The server's own internal
session is otherwise left as asyncua made it. Session timeouts are capped at
``MAX_SESSION_TIMEOUT_S``.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from asyncua import ua

from . import compat
from .access import rights_of
from .aspace import build_cache, cache_dir, load_cache
from .gate import MethodGate, WriteGate
from .history_read import HistoryService

__all__ = ["PlcInternalServer", "PlcSession"]

MAX_SESSION_TIMEOUT_S = 30  # s: what a client asking for more (asyncua asks 1 h) gets
_USER_ACCESS_LEVEL = ua.AttributeIds.UserAccessLevel
_USER_EXECUTABLE = ua.AttributeIds.UserExecutable
_CURRENT_WRITE = ua.AccessLevel.CurrentWrite.mask


class PlcSession(compat.SessionBase):
    iserver: PlcInternalServer

    def _who(self) -> str:
        user = self.user
        name = getattr(user, "name", None)
        return f"user '{name}'" if name else "anonymous"

    async def read(self, params: ua.ReadParameters) -> list[ua.DataValue]:
        results = await super().read(params)
        wgate, mgate = self.iserver.write_gate, self.iserver.method_gate
        if not self.external or wgate is None or mgate is None:
            return results
        rights = None
        for i, rv in enumerate(params.NodesToRead):
            attr = rv.AttributeId
            if attr == _USER_ACCESS_LEVEL:
                spec = wgate.node_tags.get(rv.NodeId)
                if spec is None or not results[i].StatusCode.is_good():
                    continue
                rights = rights_of(self.user) if rights is None else rights
                if not wgate.may_write(rights, spec):
                    level = results[i].Value.Value & ~_CURRENT_WRITE
                    results[i] = ua.DataValue(ua.Variant(level, ua.VariantType.Byte))
            elif attr == _USER_EXECUTABLE and mgate.handles(rv.NodeId):
                rights = rights_of(self.user) if rights is None else rights
                ok = mgate.may_call(rights, rv.NodeId)
                results[i] = ua.DataValue(ua.Variant(ok, ua.VariantType.Boolean))
        return results

    async def write(self, params: ua.WriteParameters) -> list[ua.StatusCode]:
        if not self.external:
            return await super().write(params)
        gate = self.iserver.write_gate
        if gate is None:
            return [ua.StatusCode(ua.StatusCodes.BadInvalidState) for _ in params.NodesToWrite]
        return await gate.write(rights_of(self.user), params.NodesToWrite, self._who())

    async def history_read(self, params: ua.HistoryReadParameters) -> list[ua.HistoryReadResult]:
        service = self.iserver.history_service
        if service is None:
            return await super().history_read(params)
        return await service.read(self, params)

    async def close_session(self, delete_subs: bool = True) -> None:
        if self.iserver.history_service is not None:
            self.iserver.history_service.forget(self)
        await super().close_session(delete_subs)

    async def call(self, params: list[ua.CallMethodRequest]) -> list[ua.CallMethodResult]:
        gate = self.iserver.method_gate
        if not self.external or gate is None:
            return await super().call(params)
        rights = rights_of(self.user)
        results: list[ua.CallMethodResult] = []
        for req in params:
            if gate.handles(req.MethodId):
                results.append(await gate.call(rights, req, self._who()))
            else:  # the server's standard methods (GetMonitoredItems, ...)
                results.extend(await super().call([req]))
        return results


class PlcInternalServer(compat.InternalServerBase):
    """Creates ``PlcSession`` sessions; the gates are set once the model is built."""

    session_class = PlcSession

    def __init__(self, user_manager: Any) -> None:
        # a client that vanishes leaves its session (and subscriptions, still sampled) until
        # the session timeout; asyncua grants up to 10 min, a PLC keeps it short
        super().__init__(user_manager, max_session_timeout_s=MAX_SESSION_TIMEOUT_S)
        self.write_gate: WriteGate | None = None
        self.method_gate: MethodGate | None = None
        self.history_service: HistoryService | None = None

    async def load_standard_address_space(self, shelf_file: Path | None = None) -> None:
        """The standard nodes from the cache of ``opcua_aspace`` when there is a good one;
        else built as asyncua does and then cached for the next start."""
        folder = cache_dir()
        if shelf_file is not None or folder is None:
            await super().load_standard_address_space(shelf_file)
            return
        aspace = compat.address_space(self)
        if await asyncio.to_thread(load_cache, aspace, folder):
            return
        await super().load_standard_address_space(None)
        await asyncio.to_thread(build_cache, aspace, folder)
