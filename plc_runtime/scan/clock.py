"""Clocks the engine runs on. All times are integer nanoseconds on a monotonic base.

``RealClock`` sleeps to absolute deadlines on ``time.monotonic_ns``. ``VirtualClock`` jumps:
``sleep_until`` sets the time, and ``advance`` lets a test program "consume" virtual time,
so thousands of scans run in milliseconds and give the same numbers every run.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_ns(self) -> int: ...
    def sleep_until_ns(self, deadline_ns: int) -> None: ...
    def wall_time(self) -> float:
        """UNIX time in seconds matching now_ns() (for timestamps shown to clients)."""
        ...


class RealClock:
    """The monotonic clock; sleeps with ``time.sleep`` to absolute deadlines.

    ``spin_ns`` > 0 sleeps until that long before the deadline and busy-waits the rest,
    trading CPU for lower wake-up lateness (0, the default, never spins).
    """

    def __init__(self, spin_ns: int = 0) -> None:
        self.spin_ns = spin_ns
        self._offset = time.time() - time.monotonic()

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_until_ns(self, deadline_ns: int) -> None:
        remaining = deadline_ns - time.monotonic_ns() - self.spin_ns
        if remaining > 0:
            time.sleep(remaining / 1e9)
        if self.spin_ns:
            while time.monotonic_ns() < deadline_ns:
                pass

    def wall_time(self) -> float:
        return time.monotonic() + self._offset


class VirtualClock:
    """A clock that only moves when told. ``epoch`` is the wall time at virtual zero."""

    def __init__(self, start_ns: int = 0, epoch: float = 1_767_225_600.0) -> None:
        self._t = start_ns
        self.epoch = epoch

    def now_ns(self) -> int:
        return self._t

    def sleep_until_ns(self, deadline_ns: int) -> None:
        if deadline_ns > self._t:
            self._t = deadline_ns

    def advance(self, seconds: float) -> None:
        """Let virtual time pass (a program that "runs" this long, or a test's pause)."""
        if seconds < 0:
            raise ValueError("virtual time cannot go backwards")
        self._t += round(seconds * 1e9)

    def wall_time(self) -> float:
        return self.epoch + self._t / 1e9
