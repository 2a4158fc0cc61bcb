"""``Runtime.run`` changes the interpreter's thread switch interval only while it runs.

The in-process runtime lowers ``sys.setswitchinterval`` so that the comm thread gets the GIL
more often; a test process, or an application embedding the runtime, gets its own interval
back when the run ends, however it ends.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from plc_runtime.project.loader import PlcConfig, with_overrides
from plc_runtime.runner.runtime import Runtime
from tests.comm.modbus_support import load_project, types_yaml

OURS = 0.0042  # an interval nobody else uses, so a leak cannot go unnoticed


@pytest.fixture(autouse=True)
def known_interval() -> Iterator[None]:
    saved = sys.getswitchinterval()
    sys.setswitchinterval(OURS)
    try:
        yield
    finally:
        sys.setswitchinterval(saved)


def wait_for(pred: Callable[[], bool], timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.01)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def project(tmp_path: Path, port: int = 0) -> PlcConfig:
    return with_overrides(load_project(types_yaml(), tmp_path), modbus_port=port)


def test_the_switch_interval_is_lowered_while_running_and_restored_after(tmp_path: Path) -> None:
    rt = Runtime(project(tmp_path))
    th = threading.Thread(target=rt.run, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.engine.cycle > 3, 20, "the runtime to scan")
        assert sys.getswitchinterval() == pytest.approx(0.0005)
    finally:
        rt.stop()
        th.join(30)
    assert not th.is_alive()
    assert sys.getswitchinterval() == pytest.approx(OURS)


def test_the_switch_interval_is_restored_when_the_servers_fail_to_start(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        rt = Runtime(project(tmp_path, port=taken.getsockname()[1]))
        with pytest.raises(OSError, match="cannot listen"):
            rt.run()
    assert sys.getswitchinterval() == pytest.approx(OURS)


def test_a_runtime_without_servers_leaves_the_switch_interval_alone(tmp_path: Path) -> None:
    rt = Runtime(project(tmp_path), comm=False)
    seen: list[float] = []
    th = threading.Thread(target=rt.run, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.engine.cycle > 3, 20, "the runtime to scan")
        seen.append(sys.getswitchinterval())
    finally:
        rt.stop()
        th.join(30)
    assert seen == [pytest.approx(OURS)]
    assert sys.getswitchinterval() == pytest.approx(OURS)
