"""Failed-login throttling for the OPC UA server.

A password check costs about 50 ms of scrypt on the comm process's event loop, so guessing
is slow already; this makes it slower still, and keeps a guesser from spending that loop's
time. Per user name (known or not): the first ``FREE_ATTEMPTS`` failures cost nothing
extra; each further failure locks the name for ``BASE_LOCK_S`` doubled per failure, up to
``MAX_LOCK_S``. While a name is locked, every login with it is refused at once, without a
password check, even a correct one. A successful login clears the name's count; so does
``FORGET_S`` without a failure.

Trade-off (stated in SECURITY.md): someone who can reach the port can keep an operator's
name locked by failing on purpose; the lock stays short (at most a minute) so the operator
gets in between tries, and the warning in the log names the user.

Pure: the clock is injected.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["BASE_LOCK_S", "FREE_ATTEMPTS", "MAX_LOCK_S", "LoginThrottle"]

FREE_ATTEMPTS = 5
BASE_LOCK_S = 1.0
MAX_LOCK_S = 60.0
FORGET_S = 600.0  # a name with no failure for this long starts afresh
MAX_NAMES = 1000  # names tracked at once (the oldest are dropped): bounded memory


@dataclass
class _Record:
    failures: int = 0
    locked_until: float = 0.0
    last_failure: float = 0.0


class LoginThrottle:
    def __init__(self, now: Callable[[], float] = time.monotonic) -> None:
        self.clock = now  # public: a test (or an embedding) may swap it
        self._names: OrderedDict[str, _Record] = OrderedDict()

    def locked_for(self, name: str) -> float:
        """Seconds the name stays locked (0: a login may be checked now)."""
        rec = self._names.get(name)
        if rec is None:
            return 0.0
        return max(0.0, rec.locked_until - self.clock())

    def failures(self, name: str) -> int:
        rec = self._names.get(name)
        return 0 if rec is None else rec.failures

    def failed(self, name: str) -> float:
        """Record a failed login; returns the lock that follows it (s, 0 for none)."""
        now = self.clock()
        rec = self._names.pop(name, None)
        if rec is None or now - rec.last_failure > FORGET_S:
            rec = _Record()
        self._names[name] = rec  # most recent last
        while len(self._names) > MAX_NAMES:
            self._names.popitem(last=False)
        rec.failures += 1
        rec.last_failure = now
        over = rec.failures - FREE_ATTEMPTS
        lock = 0.0 if over <= 0 else min(MAX_LOCK_S, BASE_LOCK_S * 2.0 ** (over - 1))
        rec.locked_until = now + lock
        return lock

    def succeeded(self, name: str) -> None:
        self._names.pop(name, None)
