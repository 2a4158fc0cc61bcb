"""A retain commit that fails: plc.retain_error at once, a retry at every retain interval
against the last committed values, the alarm cleared by the first commit that succeeds, and
a clean stop that names what it could not save. On a real full (and read-only) filesystem
where the test may mount one (root), and through the FileOps seam for disk full, read-only
folder and fsync error."""

from __future__ import annotations

import errno
import logging
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import PlcConfig, loads, with_overrides
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine
from plc_runtime.scan.retain import FileOps, Generation, RetainNotSaved, RetainStore
from tests.small_fs import fill, mounted_tmpfs, need_root, remount

PROJECT = """
project: {retain_interval_ms: 10}
tasks:
  - {name: main, interval_ms: 5, programs: [e]}
programs:
  - {name: e, class: "tests.programs_for_tests.engine_progs:Echo"}
tags:
  - {name: t.in, type: REAL, access: readwrite}
  - {name: t.echo, type: REAL}
  - {name: r.sp, type: REAL, retain: true, access: readwrite, range: [0, 10], initial: 1.0}
  - {name: r.count, type: DINT, retain: true, access: readwrite}
"""


def config(data: Path) -> PlcConfig:
    return with_overrides(loads(PROJECT), data_dir=data)


def on_disk(data: Path) -> dict[str, object]:
    """The values of the newest good generation in ``data`` ({} if none), read as a restart
    would, without the engine."""
    store = RetainStore(data)
    gens = [g for f in store.files if isinstance(g := store.read_generation(f), Generation)]
    return max(gens, key=lambda g: g.seq).values if gens else {}


def run_until(eng: ScanEngine, pred: Callable[[], bool], what: str) -> None:
    """Run scans until ``pred``; the bound is on the wall clock only because a background
    writer is a real thread doing real I/O (with it off, ``pred`` holds at once)."""
    end = time.monotonic() + 20
    while not pred():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        if eng.retain is not None and eng.retain.in_flight is not None:
            # the writer thread works in real time: let it, instead of racing the virtual
            # clock past the stall bound (5 virtual s) while it is scheduled out
            time.sleep(0.0005)
        eng.run_for(0.01)


def alarm(eng: ScanEngine) -> bool:
    return bool(eng.snapshot()["plc.retain_error"])


@pytest.fixture
def small(tmp_path: Path) -> Iterator[Path]:
    need_root()
    with mounted_tmpfs(tmp_path / "small") as where:
        yield where


# --- a real small filesystem ---------------------------------------------------------------


@pytest.mark.parametrize("background", [False, True], ids=["inline", "writer-thread"])
def test_full_disk_raises_the_alarm_retries_and_saves_the_value_once_space_is_back(
    small: Path, background: bool, caplog: pytest.LogCaptureFixture
) -> None:
    data = small / "data"
    eng = ScanEngine(config(data), VirtualClock(), retain_in_background=background)
    eng.submit({"r.sp": 5.5})
    run_until(eng, lambda: on_disk(data).get("r.sp") == 5.5, "5.5 committed")
    assert not alarm(eng)
    filler = fill(small)
    eng.submit({"r.sp": 7.25})
    with caplog.at_level(logging.ERROR, "plc_runtime.scan.retain"):
        run_until(eng, lambda: alarm(eng), "plc.retain_error")
        assert eng.retain is not None
        tries = eng.retain.failures
        run_until(eng, lambda: eng.retain is not None and eng.retain.failures >= tries + 3,
                  "retries")
    assert "No space left on device" in caplog.text and "not saved: r.sp" in caplog.text
    assert caplog.text.count("commit failed") == 1  # said once, not at every retry
    assert on_disk(data)["r.sp"] == 5.5  # the last good generation, untouched
    # a failed attempt gives its space back: no temporary file, unless the writer thread is
    # in the middle of the next attempt (its result not yet taken by the engine)
    assert eng.retain is not None
    assert not list(data.glob("*.tmp")) or eng.retain.in_flight is not None
    assert alarm(eng) and eng.snapshot()["r.sp"] == 7.25
    filler.unlink()
    # nothing is written again: the value still differs from the committed one, so it goes
    run_until(eng, lambda: not alarm(eng), "the alarm cleared")
    assert on_disk(data)["r.sp"] == 7.25
    eng.close()
    eng2 = ScanEngine(config(data), VirtualClock())
    eng2.start()
    assert eng2.image.get("r.sp") == 7.25
    eng2.close()


def test_read_only_filesystem_raises_the_alarm_until_it_is_writable_again(small: Path) -> None:
    data = small / "data"
    eng = ScanEngine(config(data), VirtualClock(), retain_in_background=False)
    eng.submit({"r.sp": 2.5})
    eng.run_for(0.02)
    assert on_disk(data)["r.sp"] == 2.5
    remount(small, "ro")
    eng.submit({"r.sp": 3.5})
    eng.run_for(0.02)
    assert eng.retain is not None and "Read-only file system" in eng.retain.error
    assert alarm(eng)
    remount(small, "rw")
    eng.run_for(0.02)
    assert not alarm(eng) and on_disk(data)["r.sp"] == 3.5
    eng.close()


def test_clean_stop_on_a_full_disk_fails_naming_the_values_not_saved(
    small: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = small / "data"
    eng = ScanEngine(config(data), VirtualClock())
    eng.submit({"r.sp": 5.5, "r.count": 3})
    eng.run_for(0.02)
    fill(small)
    eng.submit({"r.sp": 7.25})
    eng.run_for(0.02)
    with caplog.at_level(logging.ERROR), pytest.raises(RetainNotSaved) as info:
        eng.close()
    assert info.value.unsaved == {"r.sp": (7.25, 5.5)}  # r.count (3) is on disk
    assert "r.sp = 7.25 (on disk: 5.5)" in caplog.text
    assert "No space left on device" in str(info.value)
    assert on_disk(data) == {"r.sp": 5.5, "r.count": 3}


# --- the injected seam: disk full, read-only folder, fsync error ---------------------------


class FailingDisk(FileOps):
    """Real file operations, until ``fault`` is set: then the named one fails."""

    def __init__(self) -> None:
        self.fault: str | None = None
        self.attempts = 0

    def open(self, path: Path, flags: int, mode: int) -> int:
        if flags & os.O_WRONLY:
            self.attempts += 1
            if self.fault == "read-only":
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
        return super().open(path, flags, mode)

    def write(self, fd: int, data: bytes) -> int:
        if self.fault == "full":  # what a filling disk does: part of it, then nothing
            if len(data) > 1:
                return super().write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(fd, data)

    def fsync(self, fd: int) -> None:
        if self.fault == "fsync":
            raise OSError(errno.EIO, os.strerror(errno.EIO))
        super().fsync(fd)


FAULTS = {"full": "No space left on device", "read-only": "Read-only file system",
          "fsync": "Input/output error"}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_injected_fault_alarm_retry_each_interval_and_recovery(
    tmp_path: Path, fault: str
) -> None:
    data = tmp_path / "data"
    eng = ScanEngine(config(data), VirtualClock(), retain_in_background=False)
    eng.start()
    assert eng.retain is not None
    disk = FailingDisk()
    eng.retain.store.fs = disk
    eng.submit({"r.sp": 4.0})
    eng.run_for(0.02)
    assert on_disk(data)["r.sp"] == 4.0 and not alarm(eng)
    seq = eng.retain.seq
    disk.fault = fault
    eng.submit({"r.sp": 6.0})
    eng.run_for(0.01)  # one retain interval: one attempt, and it fails
    assert FAULTS[fault] in eng.retain.error
    eng.run_for(0.005)  # the next snapshot shows it
    assert alarm(eng)
    before = disk.attempts
    eng.run_for(0.1)  # 100 ms at a 10 ms retain interval: 10 retries, all failing
    assert disk.attempts - before == 10
    assert eng.retain.seq == seq and on_disk(data)["r.sp"] == 4.0
    assert not list(data.glob("*.tmp"))
    disk.fault = None
    eng.run_for(0.015)
    assert not alarm(eng) and eng.retain.error == "" and eng.retain.seq == seq + 1
    assert on_disk(data)["r.sp"] == 6.0
    # and a clean stop while the fault is back fails, naming the value
    disk.fault = fault
    eng.submit({"r.sp": 9.0})
    eng.run_for(0.005)
    with pytest.raises(RetainNotSaved, match=r"r\.sp = 9\.0 \(on disk: 6\.0\)"):
        eng.close()
    assert on_disk(data)["r.sp"] == 6.0


def test_a_short_write_never_becomes_a_generation(tmp_path: Path) -> None:
    """On a filling disk ``write`` takes part of the data: a commit that ignored the count
    renamed a truncated file over a generation and counted it as saved."""
    store = RetainStore(tmp_path, FailingDisk())
    store.load()
    store.commit({"x": 1.5}, 1.0)
    assert isinstance(store.fs, FailingDisk)
    store.fs.fault = "full"
    with pytest.raises(OSError, match="No space left"):
        store.commit({"x": 2.5}, 2.0)
    assert store.seq == 1
    for f in store.files:  # whatever is there is complete
        if f.exists():
            assert isinstance(store.read_generation(f), Generation)
    assert RetainStore(tmp_path).load() == store.read_generation(store.files[0])


def test_unchanged_values_are_not_written_again(tmp_path: Path) -> None:
    eng = ScanEngine(config(tmp_path), VirtualClock())
    eng.submit({"r.sp": 4.0})
    eng.run_for(0.05)
    assert eng.retain is not None
    seq = eng.retain.seq
    assert seq == 1  # the first commit holds the written value
    eng.run_for(0.5)
    assert eng.retain.seq == seq
    eng.submit({"r.sp": 4.5})
    eng.run_for(0.02)
    assert eng.retain.seq == seq + 1
    eng.close()


def test_plc_runtime_run_in_process_exits_1_naming_what_a_full_disk_kept_from_it(
    small: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """A cold start on a disk already full: not even the initial values can be committed;
    the in-process runtime runs (with the alarm) and its clean stop exits 1 naming them."""
    from plc_runtime.cli import main

    data = small / "data"
    data.mkdir()
    fill(small)
    project = PROJECT_FILE
    with caplog.at_level(logging.INFO):
        code = main(["run", "--config", str(project), "--data-dir", str(data), "--virtual",
                     "--no-comm", "--duration", "0.5"])
    assert code == 1
    assert "stopped, but retained values not saved ([Errno 28] No space left on device)" \
        in caplog.text
    # the initial values, REALs as declared (0.2, not the float32 0.20000000298023224)
    assert "spray.flow_sp = 4.0 (on disk: nothing)" in caplog.text
    assert "pid.pressure.Ti = 0.2 (on disk: nothing)" in caplog.text
    assert on_disk(data) == {}


class HangingDisk(FileOps):
    """fsync blocks until ``release`` is set: a disk that hangs rather than fails."""

    def __init__(self) -> None:
        self.hang = threading.Event()
        self.release = threading.Event()

    def fsync(self, fd: int) -> None:
        if self.hang.is_set():
            self.release.wait(30)
        super().fsync(fd)


def test_a_disk_that_hangs_raises_the_alarm_and_a_stop_does_not_wait_for_it_forever(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = tmp_path / "data"
    eng = ScanEngine(config(data), VirtualClock(), retain_in_background=True)
    eng.start()
    assert eng.retain is not None
    disk = HangingDisk()
    eng.retain.store.fs = disk
    try:
        mem = eng.retain
        eng.submit({"r.sp": 4.0})
        # committed as the engine sees it (the file lands before the writer reports back)
        run_until(eng, lambda: mem.in_flight is None and (mem.committed or {}).get("r.sp")
                  == 4.0, "4.0 committed")
        disk.hang.set()
        eng.submit({"r.sp": 6.0})
        eng.run_for(0.02)  # at the next retain interval 6.0 goes to the (idle) writer
        assert mem.in_flight == {"r.sp": 6.0, "r.count": 0}
        eng.run_for(4.9)  # virtual: a commit in flight for less than 5 s is no alarm
        assert not alarm(eng)
        eng.run_for(0.2)
        assert alarm(eng) and "has not finished a commit in 5 s" in eng.retain.error
        disk.release.set()  # the disk answers again: the commit lands, the alarm clears
        run_until(eng, lambda: not alarm(eng), "the alarm cleared")
        assert on_disk(data)["r.sp"] == 6.0
        disk.release.clear()
        eng.submit({"r.sp": 7.0})
        eng.run_for(0.02)  # the commit of 7.0 hangs
        eng.retain.stop_wait_s = 0.2
        with caplog.at_level(logging.ERROR), pytest.raises(RetainNotSaved) as info:
            eng.close()
        assert info.value.unsaved == {"r.sp": (7.0, 6.0)}
        assert "has not finished a commit in 0.2 s" in caplog.text
    finally:
        disk.release.set()
