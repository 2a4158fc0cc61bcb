"""Retentive memory: tags with ``retain: true`` survive restarts, crashes and ``kill -9``.

Two generations, ``retain-a.json`` and ``retain-b.json``, are written in turn, so the newest
good copy is never the file being written. One commit is: write ``retain-X.json.tmp``
(every byte: a short write on a nearly full disk is an error, never a truncated file),
fsync it, rename it over ``retain-X.json``, fsync the folder. Each file holds its sequence
number and a SHA-256 of its payload; at load the valid file with the highest sequence wins,
and a corrupt or partial one is reported and skipped (falling back to the other generation,
or to the initial values when neither is good).

``RetainStore`` does the file work (through ``FileOps``, the seam a test replaces to make a
disk fail); ``RetainWriter`` runs commits on a background thread so the scan never waits
for a disk; ``RetentiveMemory`` is the engine's bookkeeping: what is committed, what is in
flight, whether the last attempt failed (``plc.retain_error``), and the retry.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import queue
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..image.iectypes import IecType, ValueError_
from ..image.tags import ProcessImage
from ..image.tagspec import TagSpec

log = logging.getLogger("plc_runtime.scan.retain")

FORMAT = "plc-runtime-retain/1"
Value = bool | int | float


@dataclass(frozen=True)
class Generation:
    path: Path
    seq: int
    saved_at: float
    values: dict[str, Value]


class FileOps:
    """The system calls of a commit, one method each: the seam through which a test makes a
    disk fail (full, read-only, fsync error) where it cannot make a real one fail."""

    def open(self, path: Path, flags: int, mode: int) -> int:
        return os.open(path, flags, mode)

    def write(self, fd: int, data: bytes) -> int:
        return os.write(fd, data)

    def fsync(self, fd: int) -> None:
        os.fsync(fd)

    def replace(self, src: Path, dst: Path) -> None:
        os.replace(src, dst)


def _digest(payload: dict[str, object]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class RetainStore:
    """Atomic A/B storage of retained values in ``folder``."""

    def __init__(self, folder: Path, fs: FileOps | None = None) -> None:
        self.folder = Path(folder)
        self.fs = fs or FileOps()
        self.files = (self.folder / "retain-a.json", self.folder / "retain-b.json")
        self.seq = 0
        self._next = 0  # index of the file the next commit writes

    def read_generation(self, path: Path) -> Generation | str:
        """The generation in ``path``, or a sentence saying why it is unusable."""
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            return "missing"
        except OSError as exc:
            return f"unreadable ({exc.strerror})"
        try:
            doc = json.loads(raw)
            payload = doc["payload"]
            if doc.get("sha256") != _digest(payload):
                return "corrupt (checksum mismatch)"
            if payload.get("format") != FORMAT:
                return f"of an unknown format {payload.get('format')!r}"
            return Generation(
                path, int(payload["seq"]), float(payload["saved_at"]), dict(payload["values"])
            )
        except (ValueError, KeyError, TypeError, AttributeError):
            return "corrupt (not a complete retain file)"

    def load(self) -> Generation | None:
        """The newest good generation (warning about bad ones), or None at a cold start."""
        self.folder.mkdir(parents=True, exist_ok=True)
        found: list[Generation] = []
        problems: list[tuple[Path, str]] = []
        for p in self.files:
            g = self.read_generation(p)
            if isinstance(g, Generation):
                found.append(g)
            elif g != "missing":
                problems.append((p, g))
        best = max(found, key=lambda g: g.seq) if found else None
        for p, why in problems:
            if best is not None:
                log.warning(
                    "retain file %s is %s; using %s (seq %d)", p, why, best.path.name, best.seq
                )
            else:
                log.warning(
                    "retain file %s is %s; no good copy, starting from initial values", p, why
                )
        if best is None:
            self.seq, self._next = 0, 0
            return None
        self.seq = best.seq
        self._next = 1 - self.files.index(best.path)
        return best

    def commit(self, values: Mapping[str, Value], saved_at: float) -> int:
        """Write one generation durably and return its sequence number, or raise OSError
        with nothing changed that a later load would read (the newest good generation is
        never touched; the temporary file is removed)."""
        seq = self.seq + 1
        payload = {"format": FORMAT, "seq": seq, "saved_at": saved_at, "values": dict(values)}
        data = json.dumps({"payload": payload, "sha256": _digest(payload)}).encode()
        target = self.files[self._next]
        tmp = target.with_suffix(".json.tmp")
        fs = self.fs
        self.folder.mkdir(parents=True, exist_ok=True)
        try:
            fd = fs.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            try:
                done = 0
                while done < len(data):  # a write may take less than asked on a filling disk
                    n = fs.write(fd, data[done:])
                    if n <= 0:
                        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                    done += n
                fs.fsync(fd)
            finally:
                os.close(fd)
            fs.replace(tmp, target)
        except OSError:
            with contextlib.suppress(OSError):
                tmp.unlink()  # give back the space; the next attempt writes it afresh
            raise
        dfd = fs.open(self.folder, os.O_RDONLY, 0)
        try:
            fs.fsync(dfd)
        finally:
            os.close(dfd)
        self.seq = seq
        self._next = 1 - self._next
        return seq


def restore_values(generation: Generation | None, specs: Mapping[str, TagSpec]) -> dict[str, Value]:
    """The retained values that still fit the current declaration of their tag."""
    if generation is None:
        return {}
    out: dict[str, Value] = {}
    for name, value in generation.values.items():
        spec = specs.get(name)
        if spec is None or not spec.retain:
            log.info("retain: '%s' is no longer a retained tag; its saved value is dropped", name)
            continue
        try:
            out[name] = spec.check(value)
        except ValueError_ as exc:
            log.warning(
                "retain: saved value of '%s' does not fit its declaration (%s); "
                "using the initial value",
                name,
                exc,
            )
    return out


class RetainWriter:
    """Commits on a background thread, one at a time; ``submit`` never blocks. Each result,
    ``(seq, values, None)`` or ``(0, values, error)``, is put in ``results`` for the engine's
    thread to take (nothing else is shared with the thread)."""

    def __init__(self, store: RetainStore) -> None:
        self.store = store
        self.results: queue.SimpleQueue[tuple[int, dict[str, Value], Exception | None]] = (
            queue.SimpleQueue()
        )
        self._q: queue.SimpleQueue[tuple[dict[str, Value], float] | None] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="retain-writer", daemon=True)
        self._thread.start()

    def submit(self, values: dict[str, Value], saved_at: float) -> None:
        self._q.put((values, saved_at))

    def _run(self) -> None:
        while (item := self._q.get()) is not None:
            values, saved_at = item
            try:
                self.results.put((self.store.commit(values, saved_at), values, None))
            except Exception as exc:  # any failure is an alarm, never a silent stuck writer
                self.results.put((0, values, exc))

    def close(self, timeout_s: float | None = None) -> bool:
        """Stop the thread after the work already submitted (its results stay in results);
        False if it is still busy after ``timeout_s`` (a disk that does not answer)."""
        self._q.put(None)
        self._thread.join(timeout_s)
        return not self._thread.is_alive()


class RetainNotSaved(RuntimeError):
    """A clean stop could not commit the retained values; ``unsaved`` maps each name that
    differs from the disk to (its value now, its value on disk or None)."""

    def __init__(
        self,
        unsaved: dict[str, tuple[Value, Value | None]],
        reason: str,
        specs: Mapping[str, TagSpec] | None = None,
    ) -> None:
        self.unsaved = unsaved
        self.reason = reason

        def show(name: str, v: Value | None) -> str:
            if v is None:
                return "nothing"
            spec = (specs or {}).get(name)
            if spec is not None and spec.type is IecType.REAL and isinstance(v, float):
                return str(np.float32(v))  # 0.3 as written, not its float32 widened
            return repr(v)

        listed = ", ".join(
            f"{n} = {show(n, now)} (on disk: {show(n, disk)})"
            for n, (now, disk) in unsaved.items()
        )
        tail = f": {listed}" if listed else ""
        super().__init__(f"retained values not saved ({reason}){tail}")


class RetentiveMemory:
    """The engine's retain bookkeeping over the retained tags of ``image``, called from the
    engine's thread: ``restore`` at start, ``housekeeping`` after each cycle, ``close`` at a
    clean stop.

    * **committed**: the values of the newest generation on disk (None at a cold start,
      before the first commit). What counts as changed is measured against these, so a
      value whose commit failed stays changed until a commit of it succeeds.
    * **in flight**: values handed to the background writer whose result is not back yet
      (one commit at a time).
    * **error**: why the last attempt failed, or "" once one succeeded; it is the
      ``plc.retain_error`` alarm. A failed commit is retried at every retain interval, with
      the values of that moment, until one succeeds.

    A commit still in flight after ``stall_s`` (a disk that hangs rather than fails) is an
    alarm too, and a clean stop waits at most ``stop_wait_s`` for it. With ``background``
    False (the virtual clock), commits run in the housekeeping call.
    """

    stop_wait_s = 10.0  # below the supervisor's 15 s, so that the engine can say what is lost

    def __init__(
        self,
        store: RetainStore,
        image: ProcessImage,
        interval_ns: int,
        wall_time: Callable[[], float],
        *,
        background: bool,
        on_commit: Callable[[int, dict[str, Value]], None] | None = None,
    ) -> None:
        self.store = store
        self.image = image
        self.names = [n for n, spec in image.layout.specs.items() if spec.retain]
        self.interval_ns = interval_ns
        self.wall_time = wall_time
        self.on_commit = on_commit
        self.committed: dict[str, Value] | None = None
        self.in_flight: dict[str, Value] | None = None
        self.error = ""
        self.failures = 0  # failed attempts since the last success
        self.stall_ns = max(5_000_000_000, 5 * interval_ns)
        self._next_ns = 0
        self._in_flight_ns = 0
        self._writer = RetainWriter(store) if background else None

    @property
    def seq(self) -> int:
        """The sequence number of the newest committed generation (0: none)."""
        return self.store.seq

    def restore(self) -> None:
        """Load the newest good generation and put its values (those that still fit their
        tag) into the image. At a cold start nothing is committed: the first housekeeping
        commits the initial values."""
        gen = self.store.load()
        values = restore_values(gen, self.image.layout.specs)
        for name, value in values.items():
            self.image.set(name, value)
        if gen is not None:
            self.committed = dict(gen.values)
            log.info(
                "retain: restored %d value(s) from %s (seq %d)", len(values), gen.path.name, gen.seq
            )

    def values(self) -> dict[str, Value]:
        """The retained values the image holds now."""
        get = self.image.get
        return {n: get(n) for n in self.names}

    def unsaved(self, values: Mapping[str, Value]) -> dict[str, tuple[Value, Value | None]]:
        """The names whose value in ``values`` is not the committed one: (now, on disk)."""
        disk = self.committed or {}
        return {n: (v, disk.get(n)) for n, v in values.items() if n not in disk or disk[n] != v}

    def housekeeping(self, now_ns: int) -> None:
        """Take the writer's results; at the retain interval, commit what changed (or retry
        after a failure)."""
        self._collect()
        if self.in_flight is not None:
            if now_ns - self._in_flight_ns > self.stall_ns and not self.error:
                self.failures += 1
                self._report(f"the disk has not finished a commit in {self.stall_ns / 1e9:g} s",
                             self.in_flight, "waiting for it")
            return
        if now_ns < self._next_ns:
            return
        self._next_ns = now_ns + self.interval_ns
        values = self.values()
        if values == self.committed and not self.error:
            return
        if self._writer is not None:
            self.in_flight, self._in_flight_ns = values, now_ns
            self._writer.submit(values, self.wall_time())
        else:
            self._attempt(values)

    def close(self) -> None:
        """Clean stop: wait for the writer, then commit the image's values if they are not
        on disk yet. Raise RetainNotSaved (after logging what is lost) when that fails."""
        values = self.values()
        if self._writer is not None:
            done = self._writer.close(self.stop_wait_s)
            self._writer = None
            self._collect()
            if not done:  # it may still land; what is known is that it is not saved now
                reason = f"the disk has not finished a commit in {self.stop_wait_s:g} s"
                exc = RetainNotSaved(self.unsaved(values), reason, self.image.layout.specs)
                log.error("retain: stopping with values not saved: %s", exc)
                raise exc
        if values == self.committed:
            return
        self._attempt(values)
        if values != self.committed:
            exc = RetainNotSaved(self.unsaved(values), self.error, self.image.layout.specs)
            log.error("retain: stopping with values not saved: %s", exc)
            raise exc

    def _attempt(self, values: dict[str, Value]) -> None:
        try:
            seq = self.store.commit(values, self.wall_time())
        except Exception as exc:  # OSError mostly; anything else must not stop the scan
            self._failed(values, exc)
            return
        self._succeeded(seq, values)

    def _collect(self) -> None:
        if self._writer is None:
            return
        results = self._writer.results
        while not results.empty():
            seq, values, exc = results.get()
            self.in_flight = None
            if exc is None:
                self._succeeded(seq, values)
            else:
                self._failed(values, exc)

    def _succeeded(self, seq: int, values: dict[str, Value]) -> None:
        self.committed = values
        if self.error:
            log.warning(
                "retain: committed seq %d after %d failed attempt(s); plc.retain_error cleared",
                seq,
                self.failures,
            )
        else:
            log.debug("retain: committed seq %d", seq)
        self.error, self.failures = "", 0
        if self.on_commit is not None:
            self.on_commit(seq, values)

    def _failed(self, values: dict[str, Value], exc: Exception) -> None:
        reason = str(exc) if isinstance(exc, OSError) else f"{type(exc).__name__}: {exc}"
        self.failures += 1
        self._report(reason, values, f"retrying every {self.interval_ns / 1e9:g} s")

    def _report(self, reason: str, values: dict[str, Value], then: str) -> None:
        if reason != self.error:  # the first failure, or a different one: say it once
            names = ", ".join(self.unsaved(values)) or "none (a retry)"
            log.error(
                "retain: commit failed: %s; plc.retain_error set, %s; not saved: %s",
                reason,
                then,
                names,
            )
        self.error = reason
