"""Crash safety: retained setpoints written over Modbus survive SIGKILL of the whole runtime
at random moments; every restart restores exactly the last committed values; no retain file
is ever corrupt."""

from __future__ import annotations

import os
import random
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from plc_runtime.comm.modbus.tagclient import TagClient
from plc_runtime.default_project import PROJECT_FILE, portable_text
from plc_runtime.project.loader import load
from plc_runtime.scan.retain import Generation, RetainStore
from tests.runtime.support import RunningRuntime, project_without_opcua, wait_group_gone

pytestmark = pytest.mark.slow
RETAINED = ("spray.flow_sp", "spray.rate_sp", "spray.enable")


def test_sigkill_at_random_moments(tmp_path: Path) -> None:
    text = portable_text(PROJECT_FILE)
    assert "retain_interval_ms: 1000" in text
    project = project_without_opcua(tmp_path, text.replace("retain_interval_ms: 1000",
                                                           "retain_interval_ms: 50"))
    cfg = load(project)
    assert all(cfg.tag(n).retain for n in RETAINED)
    data = tmp_path / "data"
    rng = random.Random(8)
    written: dict[str, set[object]] = {n: {cfg.tag(n).initial} for n in RETAINED}
    last_disk: Generation | None = None
    kills = 0
    for _round in range(20):
        rt = RunningRuntime(project, data)
        try:
            rt.wait_ready()
            with TagClient(cfg, port=rt.port) as client:
                now = client.read(RETAINED)
                if last_disk is not None:
                    # restored exactly what was last committed before the kill
                    assert now == {n: last_disk.values[n] for n in RETAINED}, (now, last_disk)
                for n, v in now.items():
                    assert v in written[n]  # only values a client wrote (or the initial)
                for _ in range(rng.randint(1, 8)):
                    values = {"spray.flow_sp": round(rng.uniform(0, 12), 3),
                              "spray.rate_sp": round(rng.uniform(0, 1000), 2),
                              "spray.enable": rng.random() < 0.5}
                    for n, v in values.items():
                        # what the tag stores: REAL values as float32
                        written[n].add(v if n == "spray.enable" else float(np.float32(v)))
                    client.write(values)
                    time.sleep(rng.uniform(0, 0.15))
            os.killpg(rt.proc.pid, signal.SIGKILL)  # the whole runtime: supervisor, engine, comm
            kills += 1
        finally:
            rt.stop(signal.SIGKILL)
            wait_group_gone(rt.proc.pid)  # no retain write may land after the reading below
        store = RetainStore(data)
        for f in store.files:  # no corrupt file, ever
            if f.exists():
                assert isinstance(store.read_generation(f), Generation), f
        last_disk = store.load()
        assert last_disk is not None
    assert kills >= 20
