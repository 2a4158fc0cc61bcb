"""Client writes from the comm process to the engine process, and the engine's answers.

Requests travel over a Unix socket; what became of each one is kept in an ``AckBoard``, a
small file both processes map, with one slot per request in flight.

* The comm side (``WriteOutbox``, on the comm process's event loop, never blocking it)
  gives each request a sequence number, records it PENDING in its slot, then sends
  ``4-byte big-endian length + JSON {"seq": int, "src": str, "w": [[name, value], ...]}``.
* The engine (``WriteInbox``), at each input latch, reads whatever complete requests
  arrived, without blocking, validates each again against the layout, and takes only
  those still PENDING (-> TAKEN); once the snapshot that shows them is published it marks
  them APPLIED and sends one byte on the connection so the comm side looks.
* A comm side that gave up waiting cancels a request: PENDING -> CANCELLED, and the engine
  drops it whenever it reads it, however late (a frozen engine resuming, say). If it was
  TAKEN already, it is going to be applied, and the comm side waits for that instead.

Take and cancel hold an exclusive ``flock`` on the board, so exactly one of them wins;
neither side ever waits for the lock (a side that finds it held tries again a moment
later), and the kernel releases it when a process dies. If the connection ends, the
engine that read its requests is gone: what it had not published is lost, and the comm
side refuses it ('offline'). A half-sent request is dropped with its connection, never
applied in part.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import json
import logging
import mmap
import os
import selectors
import socket
import struct
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..image.tags import APPLIED, Layout, Snapshot, WriteRejected, WriteTicket, validate_writes

log = logging.getLogger("plc_runtime.runner.writebus")
MAX_FRAME = 1 << 20

SLOTS = 4096  # requests that can be in flight at once (the doors' max_pending is below it)
FREE, PENDING, TAKEN, CANCELLED, DONE = 0, 1, 2, 3, 4
_SLOT_WORDS = 4  # seq, state, cycle, spare (little-endian u64)
RETRY_S = 0.001


class AckBoard:
    """The shared record of each request's fate (see the module docstring)."""

    SIZE = SLOTS * _SLOT_WORDS * 8

    @classmethod
    def create(cls, path: str | Path) -> None:
        with open(path, "wb") as f:
            f.truncate(cls.SIZE)

    def __init__(self, path: str | Path) -> None:
        # each process opens the file itself: a flock belongs to one open file description
        self._fd = os.open(path, os.O_RDWR)
        self._mm = mmap.mmap(self._fd, self.SIZE)
        self._slots = np.ndarray((SLOTS, _SLOT_WORDS), dtype="<u8", buffer=self._mm)

    @contextlib.contextmanager
    def locked(self) -> Iterator[bool]:
        """The exclusive lock if it is free this instant (True), else False; never waits."""
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(self._fd, fcntl.LOCK_UN)

    def get(self, seq: int) -> tuple[int, int]:
        """(state, cycle) of request ``seq``; FREE if its slot holds another request now."""
        row = self._slots[seq % SLOTS]
        if int(row[0]) != seq:
            return FREE, 0
        return int(row[1]), int(row[2])

    def put(self, seq: int, state: int, cycle: int = 0) -> None:
        row = self._slots[seq % SLOTS]
        row[2] = cycle  # before the state: a reader that sees DONE sees its cycle
        row[0] = seq
        row[1] = state

    def close(self) -> None:
        del self._slots
        self._mm.close()
        os.close(self._fd)


# --- the engine side ---------------------------------------------------------------------


@dataclass
class _Request:
    conn: socket.socket
    seq: int
    ticket: WriteTicket


class WriteInbox:
    """The engine's end: ``drain`` at each latch, ``acknowledge`` after each publish."""

    def __init__(self, path: str | Path, layout: Layout, board: AckBoard) -> None:
        self.path = str(path)
        self.layout = layout
        self.board = board
        Path(self.path).unlink(missing_ok=True)
        self._srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._srv.bind(self.path)
        self._srv.listen(8)
        self._srv.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._srv, selectors.EVENT_READ, None)
        self._bufs: dict[socket.socket, bytearray] = {}
        self._arrived: list[_Request] = []  # read, not yet taken (the lock was held)
        self._taken: list[_Request] = []  # taken, not yet marked DONE on the board
        self.dropped = 0  # requests read after their door had cancelled them

    def drain(self) -> list[WriteTicket]:
        """The requests that arrived and are still wanted, taken (never blocks)."""
        self._read()
        if not self._arrived:
            return []
        out: list[WriteTicket] = []
        with self.board.locked() as ok:
            if not ok:
                return []  # the comm side holds the lock this instant: at the next latch
            for req in self._arrived:
                state, _ = self.board.get(req.seq)
                if state == PENDING:
                    self.board.put(req.seq, TAKEN)
                    self._taken.append(req)
                    out.append(req.ticket)
                else:  # cancelled by its door (timed out): never applied
                    self.dropped += 1
                    log.info("write bus: request %d dropped: its client was refused already",
                             req.seq)
        self._arrived = []
        return out

    def acknowledge(self, _snap: Snapshot | None = None) -> None:
        """Publisher hook, after the shared-memory snapshot: mark what it shows as DONE."""
        if not self._taken:
            return
        with self.board.locked() as ok:
            if not ok:
                return  # at the next publish
            conns = set()
            keep = []
            for req in self._taken:
                t = req.ticket
                if t.state != APPLIED:
                    keep.append(req)  # taken at a latch whose snapshot is not out yet
                    continue
                if self.board.get(req.seq)[0] == TAKEN:
                    self.board.put(req.seq, DONE, t.applied_cycle or 0)
                conns.add(req.conn)
            self._taken = keep
        for conn in conns:
            with contextlib.suppress(OSError):  # full (the comm side looks anyway) or gone
                conn.send(b"!")

    def _read(self) -> None:
        for key, _ev in self._sel.select(0):
            sock = key.fileobj
            assert isinstance(sock, socket.socket)
            if sock is self._srv:
                try:
                    conn, _ = self._srv.accept()
                except BlockingIOError:
                    continue
                conn.setblocking(False)
                self._sel.register(conn, selectors.EVENT_READ, None)
                self._bufs[conn] = bytearray()
                continue
            try:
                data = sock.recv(65536)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                data = b""
            if not data:
                self._drop(sock)
                continue
            buf = self._bufs[sock]
            buf += data
            self._frames(sock, buf)

    def _frames(self, sock: socket.socket, buf: bytearray) -> None:
        while len(buf) >= 4:
            (n,) = struct.unpack_from(">I", buf)
            if n > MAX_FRAME:
                log.error("write bus: frame of %d bytes refused; closing the connection", n)
                self._drop(sock)
                return
            if len(buf) < 4 + n:
                break
            raw = bytes(buf[4 : 4 + n])
            del buf[: 4 + n]
            try:
                msg = json.loads(raw)
                seq = int(msg["seq"])
                ticket = validate_writes(self.layout, [tuple(p) for p in msg["w"]],
                                         source=str(msg.get("src", "comm")))
            except WriteRejected as exc:
                log.warning("write bus: request refused at the engine: %s", exc)
                continue
            except (ValueError, KeyError, TypeError) as exc:
                log.error("write bus: malformed request dropped: %r", exc)
                continue
            self._arrived.append(_Request(sock, seq, ticket))

    def _drop(self, sock: socket.socket) -> None:
        self._sel.unregister(sock)
        self._bufs.pop(sock, None)
        # its sender is gone and was told nothing more: what it sent and we did not take
        # stays untaken
        self._arrived = [r for r in self._arrived if r.conn is not sock]
        sock.close()

    def close(self) -> None:
        self.acknowledge()  # what the last publication showed: its clients hear OK, not 04
        for sock in list(self._bufs):
            self._drop(sock)
        self._sel.close()
        self._srv.close()
        Path(self.path).unlink(missing_ok=True)


# --- the comm side -----------------------------------------------------------------------


@dataclass(eq=False)
class RemoteTicket(WriteTicket):
    """A ticket whose request went to an engine in another process."""

    seq: int = 0
    outbox: Any = None

    def cancel(self) -> bool | None:
        outbox: WriteOutbox = self.outbox
        return outbox.cancel(self)


class WriteOutbox:
    """The comm side. Use it from one event loop only; nothing here blocks that loop."""

    def __init__(self, path: str | Path, board: AckBoard) -> None:
        self.path = str(path)
        self.board = board
        # unique across comm process restarts: the engine may still hold requests of an
        # earlier comm process, and tells them apart by their number
        self._seq = time.monotonic_ns()
        self._backlog: list[RemoteTicket] = []  # not sent yet
        self._inflight: dict[int, RemoteTicket] = {}  # seq -> sent, outcome not known yet
        self._writer: asyncio.StreamWriter | None = None
        self._pump: asyncio.Task[None] | None = None
        self._listener: asyncio.Task[None] | None = None

    def send(self, source: str, items: Sequence[tuple[Any, bool | int | float]]) -> RemoteTicket:
        """Queue one validated request (``items`` as a ticket's: (slot, value)) for the
        engine; returns at once. Call it from the event loop's thread."""
        busy = {s % SLOTS for s in self._inflight}
        self._seq += 1
        while self._seq % SLOTS in busy:  # never reuse the slot of a request in flight
            self._seq += 1
        ticket = RemoteTicket(tuple(items), source, seq=self._seq, outbox=self)
        self._backlog.append(ticket)
        if self._pump is None or self._pump.done():
            self._pump = asyncio.get_running_loop().create_task(self._send_backlog())
        return ticket

    @property
    def in_flight(self) -> int:
        return len(self._backlog) + len(self._inflight)

    async def _send_backlog(self) -> None:
        while self._backlog:
            if self._writer is None and not await self._connect():
                return
            with self.board.locked() as ok:
                if ok:
                    batch, self._backlog = self._backlog, []
                    for t in batch:
                        self.board.put(t.seq, PENDING)
                        self._inflight[t.seq] = t
            if not ok:  # the engine is taking requests this instant
                await asyncio.sleep(RETRY_S)
                continue
            writer = self._writer
            assert writer is not None
            for t in batch:
                data = json.dumps({"seq": t.seq, "src": t.source,
                                   "w": [(s.spec.name, v) for s, v in t.items]}).encode()
                writer.write(struct.pack(">I", len(data)) + data)  # buffered, never blocks

    async def _connect(self) -> bool:
        try:
            reader, writer = await asyncio.open_unix_connection(self.path)
        except OSError as exc:
            log.warning("write bus: engine not reachable (%s): %d write(s) refused", exc,
                        len(self._backlog))
            backlog, self._backlog = self._backlog, []
            for t in backlog:
                t.mark_lost()
            return False
        self._writer = writer
        self._listener = asyncio.get_running_loop().create_task(self._listen(reader, writer))
        return True

    async def _listen(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            while await reader.read(4096):
                self._look()
        except OSError:
            pass
        finally:
            if self._writer is writer:
                self._writer = None
            writer.close()
            self._engine_gone()

    def _look(self) -> None:
        """The engine says it marked requests DONE: finish those tickets."""
        for seq, t in list(self._inflight.items()):
            state, cycle = self.board.get(seq)
            if state == DONE:
                del self._inflight[seq]
                t.claim()
                t.mark_applied(cycle)
            elif state == TAKEN:
                t.claim()

    def _engine_gone(self) -> None:
        """The connection ended, so did the engine that read it: nobody can take what it
        did not publish (a new engine listens on a new connection)."""
        self._look()
        lost, self._inflight = list(self._inflight.values()), {}
        if lost:
            log.warning("write bus: the engine went away; %d write(s) in flight refused",
                        len(lost))
        for t in lost:
            t.mark_lost()

    def cancel(self, ticket: RemoteTicket) -> bool | None:
        """See ``WriteTicket.cancel``: True never applied, False taken, None ask again."""
        if ticket in self._backlog:
            self._backlog.remove(ticket)
            return WriteTicket.cancel(ticket)
        if ticket.seq not in self._inflight:
            return WriteTicket.cancel(ticket)  # finished already
        with self.board.locked() as ok:
            if not ok:
                return None
            state, cycle = self.board.get(ticket.seq)
            if state in (PENDING, FREE):  # FREE: not even recorded (cannot happen)
                if state == PENDING:
                    self.board.put(ticket.seq, CANCELLED)
                del self._inflight[ticket.seq]
                return WriteTicket.cancel(ticket)
        ticket.claim()
        if state == DONE:
            del self._inflight[ticket.seq]
            ticket.mark_applied(cycle)
        return False

    async def close(self) -> None:
        for task in (self._pump, self._listener):
            if task is not None and not task.done():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        self._engine_gone()
        for t in self._backlog:
            t.mark_lost()
        self._backlog = []
