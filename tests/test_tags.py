"""The process image: storage, handles, snapshots, and the write door."""

from __future__ import annotations

import itertools
import math
import struct
from multiprocessing import shared_memory

import numpy as np
import pytest

from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tags import Layout, ProcessImage, WriteRejected, validate_writes
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.project.loader import loads
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

PROGS = "tests.programs_for_tests.engine_progs"

ALL_TYPES = [
    TagSpec("b", IecType.BOOL, access="readwrite"),
    TagSpec("i", IecType.INT, access="readwrite", lo=-100, hi=100),
    TagSpec("di", IecType.DINT, access="readwrite"),
    TagSpec("ui", IecType.UINT, access="readwrite"),
    TagSpec("udi", IecType.UDINT, access="readwrite"),
    TagSpec("w", IecType.WORD, access="readwrite"),
    TagSpec("dw", IecType.DWORD, access="readwrite"),
    TagSpec("r", IecType.REAL, access="readwrite", lo=0, hi=10),
    TagSpec("lr", IecType.LREAL, access="readwrite"),
    TagSpec("t", IecType.TIME, access="readwrite"),
    TagSpec("ro", IecType.REAL, access="read"),
]


def test_layout_packs_aligned_groups() -> None:
    layout = Layout(ALL_TYPES)
    # one LREAL (8) + 5 four-byte (DINT, UDINT, DWORD, TIME, REAL x2 = 6) + 3 two-byte + 1 bool
    assert layout.nbytes == 8 + 6 * 4 + 3 * 2 + 1
    for slot in layout.slots.values():
        assert slot.offset % slot.dtype.itemsize == 0
    offsets = sorted((s.offset, s.offset + s.dtype.itemsize) for s in layout.slots.values())
    assert all(a_end <= b_start for (_a, a_end), (b_start, _b) in itertools.pairwise(offsets))


def test_image_stores_each_type_exactly() -> None:
    img = ProcessImage(Layout(ALL_TYPES))
    values = {"b": True, "i": -7, "di": -(2**31), "ui": 65535, "udi": 2**32 - 1, "w": 0xBEEF,
              "dw": 0xDEADBEEF, "r": 0.1, "lr": 1e300, "t": 90_000}
    for k, v in values.items():
        img.set(k, v)
    got = img.values()
    for k, v in values.items():
        if k == "r":
            assert got[k] == struct.unpack("<f", struct.pack("<f", 0.1))[0]
        else:
            assert got[k] == v and type(got[k]) is type(v)


def test_handles_are_typed_and_guard_writes() -> None:
    img = ProcessImage(Layout(ALL_TYPES))
    h = img.handle("i", write=True)
    h.value = 12
    assert img.get("i") == 12
    ro = img.handle("i")
    with pytest.raises(PermissionError, match="bound read-only"):
        ro.value = 3
    with pytest.raises(OverflowError):
        h.value = 40000  # does not fit an INT: programs fault rather than wrap


def test_image_in_shared_memory_is_seen_by_another_view() -> None:
    layout = Layout(ALL_TYPES)
    shm = shared_memory.SharedMemory(create=True, size=layout.nbytes)
    try:
        img = ProcessImage(layout, shm.buf)
        img.set("lr", 2.5)
        other = shared_memory.SharedMemory(name=shm.name)
        try:
            view = np.frombuffer(other.buf, dtype=np.uint8, count=layout.nbytes)
            s = layout.slot("lr")
            assert view[s.offset : s.offset + 8].view(np.float64)[0] == 2.5
            del view
        finally:
            other.close()
        del img
    finally:
        shm.close()
        shm.unlink()


def test_validate_writes_is_all_or_nothing() -> None:
    layout = Layout(ALL_TYPES)
    with pytest.raises(WriteRejected) as exc:
        validate_writes(layout, {"r": 5.0, "i": 1000, "ro": 1.0, "nope": 1, "b": 3,
                                 "lr": math.nan})
    errs = exc.value.errors
    assert errs["i"][0] == "range" and "outside the range [-100, 100]" in errs["i"][1]
    assert errs["ro"][0] == "access"
    assert errs["nope"][0] == "unknown"
    assert errs["b"][0] == "type"
    assert errs["lr"][0] == "nan"
    assert "r" not in errs
    ticket = validate_writes(layout, {"r": 5, "t": "T#2s"})
    assert [(s.spec.name, v) for s, v in ticket.items] == [("r", 5.0), ("t", 2000)]
    with pytest.raises(WriteRejected, match="holds no values"):
        validate_writes(layout, {})


def echo_engine() -> ScanEngine:
    cfg = loads(f"""
tasks:
  - {{name: main, interval_ms: 10, programs: [e]}}
programs:
  - {{name: e, class: "{PROGS}:Echo"}}
tags:
  - {{name: t.in, type: REAL, access: readwrite, range: [0, 100]}}
  - {{name: t.echo, type: REAL}}
  - {{name: t.n, type: INT, access: readwrite}}
""")
    return ScanEngine(cfg, VirtualClock(), retain=False)


def test_writes_apply_only_at_the_latch() -> None:
    eng = echo_engine()
    eng.run_for(0.05)
    ticket = eng.submit({"t.in": 7.5, "t.n": 3})
    # queued: neither the image nor the snapshot changed yet
    assert eng.image.get("t.in") == 0.0 and eng.snapshot()["t.in"] == 0.0
    assert ticket.applied_cycle is None
    before = eng.cycle
    eng.step()
    # applied at the latch of the very next cycle, before its programs ran; the first
    # snapshot that shows it carries that cycle's number
    snap = eng.snapshot()
    assert ticket.applied_cycle == before + 1 == snap.cycle
    assert (snap["t.in"], snap["t.echo"], snap["t.n"]) == (7.5, 7.5, 3)


def test_rejected_request_changes_nothing() -> None:
    eng = echo_engine()
    eng.submit({"t.in": 1.0})
    eng.step()
    with pytest.raises(WriteRejected):
        eng.submit({"t.in": 50.0, "t.n": 1.5})  # one bad item spoils the whole request
    eng.run_for(0.05)
    snap = eng.snapshot()
    assert (snap["t.in"], snap["t.n"]) == (1.0, 0)
    assert len(eng.writes) == 0


def test_snapshot_is_immutable_and_consistent() -> None:
    eng = echo_engine()
    eng.submit({"t.in": 2.0})
    eng.step()
    snap = eng.snapshot()
    eng.submit({"t.in": 3.0})
    eng.step()
    # the old snapshot still shows its own scan, whole
    assert (snap["t.in"], snap["t.echo"]) == (2.0, 2.0)
    assert eng.snapshot()["t.echo"] == 3.0
    with pytest.raises(ValueError):
        snap.array(np.dtype(np.float32))[0] = 9.0  # read-only view
    assert snap.cycle + 1 == eng.snapshot().cycle
    assert dict(snap)["t.in"] == 2.0
