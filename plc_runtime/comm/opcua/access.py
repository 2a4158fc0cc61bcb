"""OPC UA sessions mapped onto the runtime's roles (``comm.access``).

asyncua's defaults are replaced, never used: its ``PermissiveUserManager`` accepts the user
"admin" with any password and grants it the Admin role. Here a login is checked by
``comm.access.Logins`` against the salted hashes of ``comm.opcua.users``; nobody ever gets
asyncua's Admin role (which may add and delete nodes), and anonymous sessions exist only
with ``anonymous: read``. Tags declared ``access: read`` are read-only for every role
(BadNotWritable).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from asyncua import ua
from asyncua.crypto.permission_rules import USER_TYPES, PermissionRuleset, User, UserRole
from asyncua.server.user_managers import UserManager

from ...project.loader import UserSpec
from ..access import CALL, CALL_PLC, READ, ROLE_RIGHTS, WRITE, WRITE_SYSTEM, Logins
from ..throttle import LoginThrottle

__all__ = [
    "CALL",
    "CALL_PLC",
    "READ",
    "ROLE_RIGHTS",
    "WRITE",
    "WRITE_SYSTEM",
    "PlcPermissions",
    "PlcUser",
    "PlcUserManager",
    "rights_of",
]

log = logging.getLogger("plc_runtime.comm.opcua")

_ALL = ROLE_RIGHTS["engineer"]


@dataclass
class PlcUser(User):
    """A session's user: asyncua's role (never Admin) plus our role and rights."""

    plc_role: str = "anonymous"
    rights: frozenset[str] = field(default_factory=frozenset)


def rights_of(user: User | None) -> frozenset[str]:
    """The rights of a session user; the server's own internal session has them all."""
    if isinstance(user, PlcUser):
        return user.rights
    if user is not None and user.role == UserRole.Admin:
        return _ALL  # asyncua's internal session (server-side code), never a client
    return frozenset()


class PlcUserManager(UserManager):
    """Checks logins against the config's users; ``anonymous`` is 'read' or 'off'."""

    def __init__(
        self,
        users: Iterable[UserSpec],
        anonymous: str,
        throttle: LoginThrottle | None = None,
    ) -> None:
        self.logins = Logins(users, throttle, door="OPC UA", logger=log)
        self.throttle = self.logins.throttle
        self.anonymous = anonymous

    def get_user(
        self,
        iserver: Any,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> User | None:
        if username is None:
            if self.anonymous == "read":
                return PlcUser(
                    role=UserRole.Anonymous, plc_role="anonymous", rights=ROLE_RIGHTS["viewer"]
                )
            log.warning("OPC UA: anonymous login refused (anonymous: off)")
            return None
        role = self.logins.check(username, password)
        if role is None:
            return None
        return PlcUser(role=UserRole.User, name=username, plc_role=role, rights=ROLE_RIGHTS[role])


class PlcPermissions(PermissionRuleset):
    """Every session may use the ordinary services; nobody may add or delete nodes.

    Writes and calls are allowed through here and then checked item by item against the
    user's rights (so a refused item gets its own status code, not a failed request).
    """

    def __init__(self) -> None:
        self._allowed = frozenset(ua.NodeId(t) for t in USER_TYPES)

    def check_validity(self, user: Any, action_type_id: Any, body: Any) -> bool:
        return action_type_id in self._allowed
