"""Failed-login throttling (plc_runtime.comm.throttle) and its use in the user manager.

Expected locks are worked out by hand from the rule in the module's docstring: 5 free
failures, then 1 s doubled per further failure, at most 60 s.
"""

from __future__ import annotations

import pytest

from plc_runtime.comm import access as shared_access
from plc_runtime.comm.opcua.access import PlcUserManager
from plc_runtime.comm.passwords import hash_password
from plc_runtime.comm.throttle import FORGET_S, MAX_NAMES, LoginThrottle
from plc_runtime.project.loader import UserSpec


class FakeClock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def test_locks_double_after_the_free_attempts_up_to_a_minute() -> None:
    clock = FakeClock()
    th = LoginThrottle(clock)
    locks = []
    for _ in range(14):
        locks.append(th.failed("otto"))
        clock.t += 100.0  # past any lock, within FORGET_S
    assert locks == [0, 0, 0, 0, 0, 1, 2, 4, 8, 16, 32, 60, 60, 60]
    assert th.failures("otto") == 14


def test_a_lock_runs_out_and_success_clears_the_count() -> None:
    clock = FakeClock()
    th = LoginThrottle(clock)
    for _ in range(7):
        th.failed("otto")
    assert th.locked_for("otto") == pytest.approx(2.0)
    clock.t += 1.5
    assert th.locked_for("otto") == pytest.approx(0.5)
    clock.t += 0.5
    assert th.locked_for("otto") == 0.0
    th.succeeded("otto")
    assert th.failures("otto") == 0
    assert th.failed("otto") == 0.0  # free attempts again


def test_names_are_counted_apart_and_forgotten() -> None:
    clock = FakeClock()
    th = LoginThrottle(clock)
    for _ in range(6):
        th.failed("mallory")
    assert th.locked_for("mallory") == pytest.approx(1.0)
    assert th.locked_for("otto") == 0.0
    clock.t += FORGET_S + 1.0
    assert th.failed("mallory") == 0.0  # a long quiet spell starts afresh
    assert th.failures("mallory") == 1


def test_memory_is_bounded_by_dropping_the_oldest_names() -> None:
    th = LoginThrottle(FakeClock())
    for i in range(MAX_NAMES + 50):
        th.failed(f"u{i}")
    assert th.failures("u0") == 0 and th.failures("u49") == 0
    assert th.failures("u50") == 1 and th.failures(f"u{MAX_NAMES + 49}") == 1


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Counts the password checks the user manager makes."""
    calls: list[str] = []
    real = shared_access.verify_password

    def verify(password: str, stored: str) -> bool:
        calls.append(password)
        return real(password, stored)

    monkeypatch.setattr(shared_access, "verify_password", verify)
    return calls


def test_a_locked_user_is_refused_without_a_password_check(counted: list[str]) -> None:
    clock = FakeClock()
    users = [UserSpec("otto", "operator", hash_password("right-pass", n=2**10))]
    um = PlcUserManager(users, "read", LoginThrottle(clock))
    for _ in range(5):
        assert um.get_user(None, "otto", "wrong") is None
    assert um.get_user(None, "otto", "right-pass") is not None  # 5 failures are free
    for _ in range(6):
        assert um.get_user(None, "otto", "wrong") is None
    checks = len(counted)
    assert checks == 12
    assert um.get_user(None, "otto", "right-pass") is None  # locked: even the right one
    assert len(counted) == checks  # and no scrypt spent on it
    clock.t += 1.0
    user = um.get_user(None, "otto", "right-pass")
    assert user is not None and user.name == "otto"
    assert um.throttle.failures("otto") == 0


def test_unknown_names_are_throttled_too() -> None:
    clock = FakeClock()
    um = PlcUserManager([], "read", LoginThrottle(clock))
    for _ in range(6):
        assert um.get_user(None, "root", "guess") is None
    assert um.throttle.locked_for("root") == pytest.approx(1.0)
    assert um.get_user(None) is not None  # anonymous reading is not affected
