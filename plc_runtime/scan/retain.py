"""Retentive memory: tags with ``retain: true`` survive restarts, crashes and ``kill -9``.

Two generations, ``retain-a.json`` and ``retain-b.json``, are written in turn, so the newest
good copy is never the file being written. One commit is: write ``retain-X.json.tmp``,
flush and fsync it, rename it over ``retain-X.json``, fsync the folder. Each file holds its
sequence number and a SHA-256 of its payload; at load the valid file with the highest
sequence wins, and a corrupt or partial one is reported and skipped (falling back to the
other generation, or to the initial values when neither is good).

``RetainStore`` does the file work; ``RetainWriter`` runs commits on a background thread so
the scan never waits for a disk (the engine hands it a copy of the values, newest wins).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import queue
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ..image.iectypes import ValueError_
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


def _digest(payload: dict[str, object]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class RetainStore:
    """Atomic A/B storage of retained values in ``folder``."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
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
        """Write one generation durably; return its sequence number."""
        seq = self.seq + 1
        payload = {"format": FORMAT, "seq": seq, "saved_at": saved_at, "values": dict(values)}
        data = json.dumps({"payload": payload, "sha256": _digest(payload)}).encode()
        target = self.files[self._next]
        tmp = target.with_suffix(".json.tmp")
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
        dfd = os.open(self.folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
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
    """Commits on a background thread; ``submit`` never blocks (the newest values win)."""

    def __init__(
        self,
        store: RetainStore,
        on_commit: Callable[[int, dict[str, Value]], None] | None = None,
        on_error: Callable[[Exception], None] | None = None,
    ) -> None:
        self.store = store
        self.on_commit = on_commit
        self.on_error = on_error
        self._q: queue.Queue[tuple[dict[str, Value], float] | None] = queue.Queue(maxsize=1)
        self._thread = threading.Thread(target=self._run, name="retain-writer", daemon=True)
        self._thread.start()

    def submit(self, values: dict[str, Value], saved_at: float) -> None:
        item = (values, saved_at)
        while True:
            try:
                self._q.put_nowait(item)
                return
            except queue.Full:
                with contextlib.suppress(queue.Empty):
                    self._q.get_nowait()  # drop the older pending copy

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            self._commit(*item)

    def _commit(self, values: dict[str, Value], saved_at: float) -> None:
        try:
            seq = self.store.commit(values, saved_at)
        except OSError as exc:
            log.error("retain: commit failed: %s", exc)
            if self.on_error:
                self.on_error(exc)
            return
        if self.on_commit:
            self.on_commit(seq, values)

    def close(self, final: tuple[dict[str, Value], float] | None = None) -> None:
        """Stop the thread after pending work; then commit ``final`` synchronously."""
        self.submit_stop()
        self._thread.join()
        if final is not None:
            self._commit(*final)

    def submit_stop(self) -> None:
        while True:
            try:
                self._q.put(None, timeout=0.1)
                return
            except queue.Full:
                continue
