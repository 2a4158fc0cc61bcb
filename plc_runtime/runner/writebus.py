"""Client writes from the comm process to the engine process, over a Unix socket.

The engine listens (``WriteInbox``) and, at each input latch, reads whatever complete
requests arrived, without blocking; each is validated again against the layout (it was
validated on the comm side already, so the protocol could answer at once) and queued as a
``WriteTicket``. A comm process connects (``WriteOutbox``); if it dies mid-request, its
half-sent request is dropped with its connection, never applied in part. While the engine
is down, ``send`` fails and the comm side refuses writes with reason 'offline'.

Frames: 4-byte big-endian length + JSON ``{"src": str, "w": [[name, value], ...]}``.
"""

from __future__ import annotations

import json
import logging
import selectors
import socket
import struct
import threading
from collections.abc import Sequence
from pathlib import Path

from ..image.tags import Layout, WriteRejected, WriteTicket, validate_writes

log = logging.getLogger("plc_runtime.runner.writebus")
MAX_FRAME = 1 << 20


class WriteInbox:
    def __init__(self, path: str | Path, layout: Layout) -> None:
        self.path = str(path)
        self.layout = layout
        Path(self.path).unlink(missing_ok=True)
        self._srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._srv.bind(self.path)
        self._srv.listen(8)
        self._srv.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._srv, selectors.EVENT_READ, None)
        self._bufs: dict[socket.socket, bytearray] = {}

    def drain(self) -> list[WriteTicket]:
        """Complete requests that arrived since the last call (never blocks)."""
        out: list[WriteTicket] = []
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
            out += self._frames(sock, buf)
        return out

    def _frames(self, sock: socket.socket, buf: bytearray) -> list[WriteTicket]:
        out: list[WriteTicket] = []
        while len(buf) >= 4:
            (n,) = struct.unpack_from(">I", buf)
            if n > MAX_FRAME:
                log.error("write bus: frame of %d bytes refused; closing the connection", n)
                self._drop(sock)
                return out
            if len(buf) < 4 + n:
                break
            raw = bytes(buf[4 : 4 + n])
            del buf[: 4 + n]
            try:
                msg = json.loads(raw)
                out.append(validate_writes(self.layout, [tuple(p) for p in msg["w"]],
                                           source=str(msg.get("src", "comm"))))
            except WriteRejected as exc:
                log.warning("write bus: request refused at the engine: %s", exc)
            except (ValueError, KeyError, TypeError) as exc:
                log.error("write bus: malformed request dropped: %r", exc)
        return out

    def _drop(self, sock: socket.socket) -> None:
        self._sel.unregister(sock)
        self._bufs.pop(sock, None)
        sock.close()

    def close(self) -> None:
        for sock in list(self._bufs):
            self._drop(sock)
        self._sel.close()
        self._srv.close()
        Path(self.path).unlink(missing_ok=True)


class WriteOutbox:
    """The comm side: sends validated requests to the engine; thread-safe."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        self._lock = threading.Lock()
        self._sock: socket.socket | None = None

    def _connect(self) -> socket.socket:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(1.0)
        s.connect(self.path)
        return s

    def send(self, source: str, items: Sequence[tuple[str, object]]) -> None:
        """Send one request; raise ConnectionError if the engine cannot be reached."""
        data = json.dumps({"src": source, "w": items}).encode()
        frame = struct.pack(">I", len(data)) + data
        with self._lock:
            for attempt in (1, 2):  # one reconnect: the engine may have restarted
                try:
                    if self._sock is None:
                        self._sock = self._connect()
                    self._sock.sendall(frame)
                    return
                except OSError as exc:
                    if self._sock is not None:
                        self._sock.close()
                    self._sock = None
                    if attempt == 2:
                        raise ConnectionError(f"engine not reachable: {exc}") from exc

    def close(self) -> None:
        with self._lock:
            if self._sock is not None:
                self._sock.close()
                self._sock = None
