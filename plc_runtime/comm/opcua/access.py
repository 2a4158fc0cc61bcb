"""Who may do what on the OPC UA server: users, roles and their rights.

asyncua's defaults are replaced, never used: its ``PermissiveUserManager`` accepts the user
"admin" with any password and grants it the Admin role. Here a login is checked against the
salted hashes of ``comm.opcua.users``; nobody ever gets asyncua's Admin role (which may add
and delete nodes), and anonymous sessions exist only with ``anonymous: read``.

Rights, by role:

============  =============================================================================
viewer        browse, read, subscribe, HistoryRead
operator      + write tags declared ``access: readwrite``; call the methods of
              function-block instances (SetMode, StartPretuning, ... on a PID)
engineer      everything: + the PLC object's Run, Stop, ResetFault and writes to the
              runtime's own command tags (``plc.cmd_*``, ``task.*.cmd_*``)
anonymous     as viewer (``anonymous: read``) or no session at all (``anonymous: off``)
============  =============================================================================

Tags declared ``access: read`` are read-only for every role (BadNotWritable).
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
from ..passwords import PasswordHashError, hash_password, verify_password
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

READ = "read"
WRITE = "write"
WRITE_SYSTEM = "write_system"
CALL = "call"
CALL_PLC = "call_plc"

ROLE_RIGHTS: dict[str, frozenset[str]] = {
    "viewer": frozenset({READ}),
    "operator": frozenset({READ, WRITE, CALL}),
    "engineer": frozenset({READ, WRITE, CALL, WRITE_SYSTEM, CALL_PLC}),
}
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
        self.users = {u.name: u for u in users}
        self.anonymous = anonymous
        # verifying a made-up hash for unknown names keeps their timing like a real user's
        self._dummy = hash_password("x" * 16)
        self.throttle = throttle if throttle is not None else LoginThrottle()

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
        throttle = self.throttle
        wait = throttle.locked_for(username)
        if wait > 0.0:  # refused without spending a password check on it
            log.warning(
                "OPC UA: login refused for user '%s': locked for %.0f s more after %d failed "
                "logins",
                username,
                wait,
                throttle.failures(username),
            )
            return None
        spec = self.users.get(username)
        try:
            ok = verify_password(password or "", spec.password_hash if spec else self._dummy)
        except PasswordHashError:
            ok = False
        if spec is None or not ok:
            lock = throttle.failed(username)
            if lock > 0.0:
                log.warning(
                    "OPC UA: login refused for user '%s' (%d failed logins: locked for %.0f s)",
                    username,
                    throttle.failures(username),
                    lock,
                )
            else:
                log.warning("OPC UA: login refused for user '%s'", username)
            return None
        throttle.succeeded(username)
        log.info("OPC UA: user '%s' logged in (%s)", username, spec.role)
        return PlcUser(
            role=UserRole.User, name=username, plc_role=spec.role, rights=ROLE_RIGHTS[spec.role]
        )


class PlcPermissions(PermissionRuleset):
    """Every session may use the ordinary services; nobody may add or delete nodes.

    Writes and calls are allowed through here and then checked item by item against the
    user's rights (so a refused item gets its own status code, not a failed request).
    """

    def __init__(self) -> None:
        self._allowed = frozenset(ua.NodeId(t) for t in USER_TYPES)

    def check_validity(self, user: Any, action_type_id: Any, body: Any) -> bool:
        return action_type_id in self._allowed
