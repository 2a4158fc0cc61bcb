"""The supervisor: engine in its own process, a FAULT shown when it dies, restart in STOP."""

from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.systags import STATE_FAULT, STATE_RUN, STATE_STOP
from plc_runtime.image.tags import APPLIED, Snapshot, validate_writes
from plc_runtime.project.loader import load, with_overrides
from plc_runtime.runner.shm import ShmSnapshots
from plc_runtime.runner.split import SplitRuntime
from plc_runtime.runner.writebus import AckBoard, WriteOutbox

REPO = Path(__file__).resolve().parent.parent


def wait_for(pred: Callable[[], bool], timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


async def write_through_bus(rt: SplitRuntime, writes: dict[str, object]) -> str:
    """Send one request over the runtime's write bus, as its comm process does; its outcome."""
    board = AckBoard(str(Path(rt.inbox_path).with_suffix(".ack")))
    out = WriteOutbox(rt.inbox_path, board)
    try:
        ticket = out.send("test", validate_writes(rt.layout, writes).items)
        for _ in range(1000):
            if ticket.done():
                break
            await asyncio.sleep(0.01)
        return ticket.state
    finally:
        await out.close()
        board.close()


@pytest.mark.slow
def test_engine_death_shows_fault_and_restarts_in_stop(tmp_path: Path) -> None:
    cfg = with_overrides(load(PROJECT_FILE), data_dir=tmp_path,
                         modbus_enabled=False, opcua_enabled=False)
    rt = SplitRuntime(cfg, restart_backoff_s=0.2)
    th = threading.Thread(target=rt.run, kwargs={"duration_s": 60}, daemon=True)
    th.start()
    try:
        wait_for(lambda: rt.ready_at is not None, what="start")
        reader = ShmSnapshots(rt.layout, [t.name for t in cfg.tasks], name=rt.shm.name)
        snap: Callable[[], Snapshot] = reader.latest
        c0 = snap().cycle
        wait_for(lambda: snap().cycle > c0 + 20, what="cycles")
        assert snap()["plc.state"] == STATE_RUN
        wait_for(lambda: snap()["spray.pump_speed"] > 0, what="pump running")
        pid = rt.pids["engine"]
        assert pid is not None and pid != os.getpid()
        os.kill(pid, signal.SIGKILL)
        wait_for(lambda: snap()["plc.state"] == STATE_FAULT, what="FAULT")
        s = snap()
        assert s["spray.pump_speed"] == 0.0  # its declared safe value
        assert s["plc.fault"] is True and s["task.main.state"] == STATE_FAULT
        # restarted in STOP, by a new process
        wait_for(lambda: snap()["plc.state"] == STATE_STOP and rt.pids["engine"] != pid,
                 what="restart in STOP")
        c1 = snap().cycle
        wait_for(lambda: snap().cycle > c1 + 5, what="cycles in STOP")
        assert snap()["spray.pump_speed"] == 0.0
        # an operator returns it to RUN through the write door
        assert asyncio.run(write_through_bus(rt, {"plc.cmd_run": True})) == APPLIED
        assert snap()["plc.state"] == STATE_RUN  # acknowledged: the snapshot shows it
        wait_for(lambda: snap()["spray.pump_speed"] > 0, what="pump running again")
        assert rt.engine_restarts == 1
        reader.close()
    finally:
        rt.stop()
        th.join(30)
    assert not th.is_alive()
    assert all(p is None or not p.is_alive() for p in (rt.engine_proc, rt.comm_proc))
