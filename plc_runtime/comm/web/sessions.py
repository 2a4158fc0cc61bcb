"""Web login sessions: an unguessable cookie token, the user's role and a CSRF token.

The roles and their rights are ``comm.access``'s (the OPC UA users). A session ends after
``IDLE_S`` without a request, or at logout. Pure: the clock is injected.
"""

from __future__ import annotations

import hmac
import secrets
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from ..access import READ, ROLE_RIGHTS

__all__ = ["ANONYMOUS", "IDLE_S", "MAX_SESSIONS", "Session", "Sessions"]

IDLE_S = 8 * 3600.0  # one shift
MAX_SESSIONS = 1000  # the oldest are dropped past this: bounded memory


@dataclass
class Session:
    user: str
    role: str
    csrf: str
    last_seen: float

    @property
    def rights(self) -> frozenset[str]:
        return ROLE_RIGHTS.get(self.role, frozenset())

    def csrf_ok(self, token: str | None) -> bool:
        return token is not None and hmac.compare_digest(token.encode(), self.csrf.encode())


ANONYMOUS_RIGHTS = frozenset({READ})
ANONYMOUS = "anonymous"


class Sessions:
    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self.clock = now
        self._by_token: OrderedDict[str, Session] = OrderedDict()

    def open(self, user: str, role: str) -> tuple[str, Session]:
        """A new session for a logged-in user: (cookie token, session)."""
        token = secrets.token_urlsafe(32)
        session = Session(user, role, secrets.token_urlsafe(32), self.clock())
        self._by_token[token] = session
        while len(self._by_token) > MAX_SESSIONS:
            self._by_token.popitem(last=False)
        return token, session

    def get(self, token: str | None) -> Session | None:
        """The live session of a cookie token (its idle time restarts), or None."""
        if not token:
            return None
        session = self._by_token.get(token)
        if session is None:
            return None
        now = self.clock()
        if now - session.last_seen > IDLE_S:
            del self._by_token[token]
            return None
        session.last_seen = now
        self._by_token.move_to_end(token)
        return session

    def close(self, token: str | None) -> None:
        if token:
            self._by_token.pop(token, None)

    def __len__(self) -> int:
        return len(self._by_token)
