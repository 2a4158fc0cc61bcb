"""Who may do what through any door: roles, their rights, and the check of a login.

Every door (OPC UA today; the web HMI and MQTT later) maps its sessions onto these roles.

Rights, by role:

============  =============================================================================
viewer        browse, read, subscribe, read history
operator      + write tags declared ``access: readwrite``; call the methods of
              function-block instances (SetMode, StartPretuning, ... on a PID)
engineer      everything: + the PLC's Run, Stop, ResetFault and writes to the
              runtime's own command tags (``plc.cmd_*``, ``task.*.cmd_*``)
anonymous     as viewer (``anonymous: read``) or no session at all (``anonymous: off``)
============  =============================================================================

Tags declared ``access: read`` are read-only for every role.

``Logins`` checks a user name and password against the salted hashes of the project's
users (``passwords``), with failed-login throttling (``throttle``); an unknown name costs
the same password check as a known one, so timing does not tell them apart.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from ..project.loader import UserSpec
from .passwords import PasswordHashError, hash_password, verify_password
from .throttle import LoginThrottle

__all__ = ["CALL", "CALL_PLC", "READ", "ROLE_RIGHTS", "WRITE", "WRITE_SYSTEM", "Logins"]

log = logging.getLogger("plc_runtime.comm")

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


class Logins:
    """The project's users; ``check`` answers a login with the user's role, or None.

    ``door`` names the protocol in the log lines ("OPC UA", "web", ...), which go to
    ``logger`` (the door's own).
    """

    def __init__(
        self, users: Iterable[UserSpec], throttle: LoginThrottle | None = None,
        door: str = "OPC UA", logger: logging.Logger | None = None,
    ) -> None:
        self.users = {u.name: u for u in users}
        self.door = door
        self.log = logger or log
        # verifying a made-up hash for unknown names keeps their timing like a real user's
        self._dummy = hash_password("x" * 16)
        self.throttle = throttle if throttle is not None else LoginThrottle()

    def check(self, username: str, password: str | None) -> str | None:
        throttle = self.throttle
        wait = throttle.locked_for(username)
        if wait > 0.0:  # refused without spending a password check on it
            self.log.warning(
                "%s: login refused for user '%s': locked for %.0f s more after %d failed "
                "logins",
                self.door,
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
                self.log.warning(
                    "%s: login refused for user '%s' (%d failed logins: locked for %.0f s)",
                    self.door,
                    username,
                    throttle.failures(username),
                    lock,
                )
            else:
                self.log.warning("%s: login refused for user '%s'", self.door, username)
            return None
        throttle.succeeded(username)
        self.log.info("%s: user '%s' logged in (%s)", self.door, username, spec.role)
        return spec.role
