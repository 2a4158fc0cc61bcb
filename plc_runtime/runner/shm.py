"""Snapshots in shared memory, behind a seqlock, for comm servers in another process.

The region holds a 64-byte header, a copy of the image buffer, and a fault bitmap (one bit
per tag, in layout order). The single writer (the engine process, or the supervisor when
the engine is gone) makes the sequence number odd, copies, and makes it even again; a
reader copies the region and keeps the copy only if it saw the same even sequence number
before and after. So a reader never gets a torn snapshot, and the writer never waits for
a reader.

Header (little-endian): seq u64, cycle u64, t_s f64, wall_time f64, task index u32 (1-based
into the config's tasks; 0 none), writer pid u32.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Sequence
from multiprocessing import resource_tracker, shared_memory

import numpy as np

from ..image.tags import Layout, Snapshot

HEADER = 64
WRITER_GRACE_S = 0.05  # a writer on the same odd sequence number this long is stuck


def region_size(layout: Layout) -> int:
    return HEADER + layout.nbytes + (len(layout) + 7) // 8


class ShmSnapshots:
    """One shared-memory region of snapshots: ``publish`` (one writer), ``latest`` (readers)."""

    def __init__(self, layout: Layout, task_names: Sequence[str], name: str | None = None,
                 create: bool = False, foreign: bool = False) -> None:
        self.layout = layout
        self.task_names = list(task_names)
        self._task_index = {n: i + 1 for i, n in enumerate(self.task_names)}
        self._names = list(layout.specs)
        self._bit = {n: i for i, n in enumerate(self._names)}
        self.shm = shared_memory.SharedMemory(name=name, create=create,
                                              size=region_size(layout) if create else 0)
        if foreign:
            # A process that is not a multiprocessing child of the creator has a resource
            # tracker of its own, which (Python < 3.13, bpo-39959) would unlink the creator's
            # segment when this process ends. Children share the creator's tracker: no need.
            with contextlib.suppress(Exception):
                resource_tracker.unregister(self.shm._name, "shared_memory")  # type: ignore[attr-defined]
        buf = self.shm.buf
        self._hdr_u64 = np.ndarray((2,), dtype="<u8", buffer=buf, offset=0)
        self._hdr_f64 = np.ndarray((2,), dtype="<f8", buffer=buf, offset=16)
        self._hdr_u32 = np.ndarray((2,), dtype="<u4", buffer=buf, offset=32)
        self._n = layout.nbytes
        self._data = np.ndarray((self._n,), dtype=np.uint8, buffer=buf, offset=HEADER)
        nb = (len(layout) + 7) // 8
        self._faults = np.ndarray((nb,), dtype=np.uint8, buffer=buf, offset=HEADER + self._n)
        self._cached: Snapshot | None = None
        self._cached_seq = -1
        self._stuck_seq = -1  # a sequence number the writer was found stuck on

    @property
    def name(self) -> str:
        return self.shm.name

    @property
    def seq(self) -> int:
        return int(self._hdr_u64[0])

    def publish(self, snap: Snapshot) -> None:
        seq = int(self._hdr_u64[0])
        if seq & 1:  # a previous writer died mid-write; start a clean even sequence
            seq += 1
        self._hdr_u64[0] = seq + 1  # odd: writing
        self._data[:] = np.frombuffer(snap.data, dtype=np.uint8, count=self._n)
        self._hdr_u64[1] = snap.cycle
        self._hdr_f64[0] = snap.t_s
        self._hdr_f64[1] = snap.wall_time
        self._hdr_u32[0] = self._task_index.get(snap.task, 0)
        self._hdr_u32[1] = os.getpid()
        bits = np.zeros(len(self._names), dtype=bool)
        for n in snap.faults:
            i = self._bit.get(n)
            if i is not None:
                bits[i] = True
        self._faults[:] = np.packbits(bits, bitorder="little")[: self._faults.size]
        self._hdr_u64[0] = seq + 2  # even: done

    def latest(self, timeout_s: float = 1.0) -> Snapshot:
        """The newest complete snapshot (cached while the sequence number is unchanged).

        While a publication is under way (odd sequence number), the reader tries again. A
        writer that stays on the same odd number for ``WRITER_GRACE_S`` (a publication takes
        microseconds) is stuck, frozen in the middle (SIGSTOP, a stalled host): the reader
        then returns the last complete snapshot it took, and from then on at once while the
        number stays there, so a frozen writer never stalls the readers. A busy writer
        (the number moving on) is waited for, up to ``timeout_s``, as is a reader's first
        snapshot."""
        t0 = time.monotonic()
        deadline = t0 + timeout_s
        odd_seq, odd_since = -1, t0
        while True:
            s1 = int(self._hdr_u64[0])
            if s1 == self._cached_seq and self._cached is not None:
                return self._cached
            if not s1 & 1:
                data = self._data.tobytes()
                cycle = int(self._hdr_u64[1])
                t_s, wall = float(self._hdr_f64[0]), float(self._hdr_f64[1])
                task_i = int(self._hdr_u32[0])
                fbits = np.unpackbits(self._faults.copy(), bitorder="little")[: len(self._names)]
                if int(self._hdr_u64[0]) == s1:
                    task = self.task_names[task_i - 1] if 0 < task_i <= len(self.task_names) else ""
                    faults = frozenset(self._names[i] for i in np.flatnonzero(fbits))
                    snap = Snapshot(self.layout, data, cycle=cycle, t_s=t_s, wall_time=wall,
                                    task=task, faults=faults)
                    self._cached, self._cached_seq = snap, s1
                    return snap
            now = time.monotonic()
            if s1 & 1 and s1 != odd_seq:
                odd_seq, odd_since = s1, now
            stuck = s1 & 1 and (s1 == self._stuck_seq or now - odd_since > WRITER_GRACE_S)
            if stuck and self._cached is not None:
                self._stuck_seq = s1  # judged stuck once; later calls do not wait again
                return self._cached  # the last whole one; the one being written is not yet
            if now > deadline:
                raise TimeoutError("no complete snapshot in shared memory (writer stuck?)")
            time.sleep(0)  # let the writer finish

    @property
    def writer_pid(self) -> int:
        return int(self._hdr_u32[1])

    def close(self) -> None:
        # numpy views hold the buffer; drop them before closing the mapping
        del self._hdr_u64, self._hdr_f64, self._hdr_u32, self._data, self._faults
        self._cached = None
        self.shm.close()

    def unlink(self) -> None:
        self.shm.unlink()
