"""Retentive memory: atomic A/B commits, corruption fallback, and kill -9 at random moments."""

from __future__ import annotations

import json
import logging
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.project.loader import load, loads, with_overrides
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine
from plc_runtime.scan.retain import Generation, RetainStore, restore_values

HERE = Path(__file__).resolve().parent
PROJECT = """
project: {retain_interval_ms: 10}
tasks:
  - {name: main, interval_ms: 5, programs: [c]}
programs:
  - {name: c, class: "tests.programs_for_tests.engine_progs:RetainCounter"}
tags:
  - {name: r.n, type: DINT, retain: true}
  - {name: r.half, type: REAL, retain: true}
  - {name: r.odd, type: BOOL, retain: true}
  - {name: r.sp, type: REAL, retain: true, access: readwrite, range: [0, 10], initial: 1.0}
  - {name: volatile, type: INT, access: readwrite}
"""


def test_commit_and_load_alternate_generations(tmp_path: Path) -> None:
    store = RetainStore(tmp_path)
    assert store.load() is None
    assert store.commit({"a": 1}, 100.0) == 1
    assert store.commit({"a": 2}, 101.0) == 2
    assert store.commit({"a": 3}, 102.0) == 3
    a = store.read_generation(tmp_path / "retain-a.json")
    b = store.read_generation(tmp_path / "retain-b.json")
    assert isinstance(a, Generation) and isinstance(b, Generation)
    assert (a.seq, a.values, b.seq, b.values) == (3, {"a": 3}, 2, {"a": 2})
    fresh = RetainStore(tmp_path)
    g = fresh.load()
    assert g is not None and g.values == {"a": 3} and g.seq == 3
    # the next commit overwrites the older generation, never the newest
    fresh.commit({"a": 4}, 103.0)
    b2 = fresh.read_generation(tmp_path / "retain-b.json")
    assert isinstance(b2, Generation) and b2.seq == 4


@pytest.mark.parametrize("damage", ["flip", "truncate", "empty", "garbage"])
def test_corrupt_newest_falls_back_to_last_good(tmp_path: Path, damage: str,
                                                caplog: pytest.LogCaptureFixture) -> None:
    store = RetainStore(tmp_path)
    store.commit({"x": 1.5}, 1.0)  # a
    store.commit({"x": 2.5}, 2.0)  # b: the newest
    newest = tmp_path / "retain-b.json"
    raw = newest.read_bytes()
    if damage == "flip":
        i = raw.index(b"2.5")
        raw = raw[:i] + b"9.5" + raw[i + 3 :]  # valid JSON, wrong checksum
    elif damage == "truncate":
        raw = raw[: len(raw) // 2]
    elif damage == "empty":
        raw = b""
    else:
        raw = os.urandom(64)
    newest.write_bytes(raw)
    with caplog.at_level(logging.WARNING):
        g = RetainStore(tmp_path).load()
    assert g is not None and g.values == {"x": 1.5} and g.seq == 1
    assert "retain-b.json is corrupt" in caplog.text and "using retain-a.json" in caplog.text


def test_both_corrupt_is_a_cold_start(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    for n in ("a", "b"):
        (tmp_path / f"retain-{n}.json").write_text("{")
    with caplog.at_level(logging.WARNING):
        assert RetainStore(tmp_path).load() is None
    assert "no good copy, starting from initial values" in caplog.text


def test_restore_checks_the_current_declaration(caplog: pytest.LogCaptureFixture) -> None:
    specs = {
        "a": TagSpec("a", IecType.INT, retain=True),
        "b": TagSpec("b", IecType.REAL, retain=True, lo=0, hi=1),
        "c": TagSpec("c", IecType.INT, retain=False),
    }
    g = Generation(Path("x"), 1, 0.0, {"a": 5, "b": 7.0, "c": 1, "gone": 3})
    with caplog.at_level(logging.INFO):
        assert restore_values(g, specs) == {"a": 5}
    assert "'b' does not fit its declaration" in caplog.text


def test_engine_restores_and_flushes_at_stop(tmp_path: Path) -> None:
    cfg = loads(PROJECT)
    cfg = with_overrides(cfg, data_dir=tmp_path)
    eng = ScanEngine(cfg, VirtualClock())
    eng.submit({"r.sp": 7.25, "volatile": 9})
    eng.run_for(0.5)  # 100 scans of 5 ms
    eng.close()
    eng2 = ScanEngine(cfg, VirtualClock())
    eng2.start()
    vals = eng2.image.values()
    assert (vals["r.n"], vals["r.half"], vals["r.odd"], vals["r.sp"]) == (100, 50.0, False, 7.25)
    assert vals["volatile"] == 0  # not retained: back to its initial value


def test_restored_values_are_in_the_first_snapshot_before_the_first_scan(
    tmp_path: Path,
) -> None:
    """The split runtime publishes the image before its first deadline: ``restore()`` puts
    the retained values there first, and ``start()`` does not restore them a second time."""
    cfg = with_overrides(loads(PROJECT), data_dir=tmp_path)
    eng = ScanEngine(cfg, VirtualClock())
    eng.submit({"r.sp": 7.25})
    eng.run_for(0.1)
    eng.close()
    eng2 = ScanEngine(cfg, VirtualClock())
    assert eng2.snapshot()["r.sp"] == 1.0  # the declared initial value: nothing read yet
    eng2.restore()
    assert eng2.snapshot()["r.sp"] == 7.25
    eng2.image.set("r.sp", 3.0)  # as if a write had been latched meanwhile
    eng2.start()
    assert eng2.snapshot()["r.sp"] == 3.0  # not overwritten by a second restore
    eng2.close()


def _read_until(proc: subprocess.Popen[str], prefix: str, timeout: float = 20.0) -> str:
    assert proc.stdout is not None
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if line.startswith(prefix):
            return line
        if not line and proc.poll() is not None:
            break
    raise AssertionError(f"child did not print {prefix!r}")


@pytest.mark.slow
def test_kill_minus_nine_at_random_moments(tmp_path: Path) -> None:
    project = tmp_path / "p.yaml"
    project.write_text(PROJECT)
    data = tmp_path / "data"
    rng = random.Random(20261214)
    store_names = ("r.n", "r.half", "r.odd")
    last_n = 0
    last_logged_seq = 0
    on_disk: Generation | None = None
    kills = 0
    cmd = [sys.executable, str(HERE / "retain_child.py"), str(project), str(data)]
    for _round in range(12):
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True, cwd=HERE.parent)
        try:
            restored = _read_until(proc, "RESTORED").split(" ", 2)
            seq, values = int(restored[1]), json.loads(restored[2])
            if on_disk is not None:
                # what it restored is exactly the newest good generation on disk at the kill
                assert seq == on_disk.seq and values == {k: on_disk.values[k] for k in store_names}
                assert seq >= last_logged_seq
            # consistent: all three values come from the same scan
            assert values["r.half"] == values["r.n"] * 0.5
            assert values["r.odd"] == (values["r.n"] % 2 == 1)
            assert values["r.n"] >= last_n  # never goes back to an older copy
            last_n = values["r.n"]
            last_logged_seq = seq
            _read_until(proc, "COMMIT")  # it is committing
            time.sleep(rng.uniform(0.02, 0.3))  # a random moment (wall clock: a real process)
            # read what it logged as committed so far, without blocking
            os.kill(proc.pid, signal.SIGKILL)
            kills += 1
            proc.wait(10)
            assert proc.stdout is not None
            for line in proc.stdout.read().splitlines():
                if line.startswith("COMMIT"):
                    last_logged_seq = int(line.split(" ", 2)[1])
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
        # no corrupt file, ever: every generation file present is complete and checksummed
        store = RetainStore(data)
        for f in store.files:
            if f.exists():
                assert isinstance(store.read_generation(f), Generation), f
        g = store.load()
        assert g is not None
        on_disk = g
        assert on_disk.seq >= last_logged_seq
    assert kills >= 10
    assert last_n > 0


def test_default_project_retains_operator_setpoints(tmp_path: Path) -> None:
    cfg = with_overrides(load(PROJECT_FILE), data_dir=tmp_path)
    eng = ScanEngine(cfg, VirtualClock())
    eng.submit({"spray.flow_sp": 6.5})
    eng.run_for(0.1)
    eng.close()
    eng2 = ScanEngine(cfg, VirtualClock())
    eng2.start()
    assert eng2.image.get("spray.flow_sp") == 6.5
