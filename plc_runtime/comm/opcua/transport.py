"""asyncua's OPC UA TCP transport with a bound on what a client can make it buffer.

asyncua 2.1 reads a chunk's MessageSize from its 8-byte header and buffers until that many
bytes arrived, checking the size against its receive buffer (64 KiB) only once the whole
chunk is in: a client that announces a 2 GiB chunk and streams bytes makes the server hold
all of them, and copy the growing buffer on every read (measured: 20 MB buffered within
0.4 s, the event loop, and with it Modbus in the same process, busy copying). Here the
header of every chunk is checked as soon as it arrives: a chunk larger than the server's
receive buffer size (``Server.limits.max_recv_buffer``, which a client's Hello can only
lower) or smaller than a header closes the connection at once, before anything is kept. So
does a message type a client does not send (asyncua logs a traceback for each such chunk
and keeps the connection; OPC UA Part 6 closes it).

asyncua has no hook for the protocol class; ``PlcUaServer`` gets it in through
``compat.ServerWithProtocol`` (the one seam to asyncua's internals).
"""

from __future__ import annotations

import logging

from ..listen import listen_error, quiet_listen_errors
from . import compat

__all__ = ["GuardedProtocol", "PlcUaServer"]

log = logging.getLogger("plc_runtime.comm.opcua")

_HEADER = 8  # MessageType (3), ChunkType (1), MessageSize (4, little-endian, header included)
_CLIENT_MESSAGES = frozenset({b"HEL", b"OPN", b"MSG", b"CLO"})  # what a client sends (Part 6)
_CHUNK_TYPES = frozenset({b"F", b"C", b"A"})  # final, continued, abort


class GuardedProtocol(compat.ConnectionProtocol):
    """One OPC UA TCP connection that refuses oversized chunks before buffering them."""

    def data_received(self, data: bytes) -> None:
        if self.transport is None:
            return
        limit = int(self.limits.max_recv_buffer)
        buf = self.buffered + data  # the headers of every chunk that starts in here
        pos = 0
        while len(buf) - pos >= _HEADER:
            kind, chunk = bytes(buf[pos : pos + 3]), buf[pos + 3 : pos + 4]
            size = int.from_bytes(buf[pos + 4 : pos + 8], "little")
            if kind not in _CLIENT_MESSAGES or chunk not in _CHUNK_TYPES:
                self._refuse(f"a chunk of message type {kind!r}{chunk!r}")
                return
            if not _HEADER <= size <= limit:
                self._refuse(
                    f"a {kind.decode()} chunk of {size} bytes (the receive buffer is {limit} bytes)"
                )
                return
            pos += size
        super().data_received(data)

    def _refuse(self, what: str) -> None:
        log.warning("OPC UA: closing connection from %s: %s", self.peer_name, what)
        self.drop_buffered()
        if self.transport is not None:
            self.transport.close()


class _GuardedBinaryServer(compat.BinaryServerBase):
    """Makes ``GuardedProtocol`` connections; a port it cannot bind says why in one line."""

    protocol_class = GuardedProtocol

    async def start(self) -> None:
        try:
            await super().start()
        except OSError as exc:
            host, port = str(self.hostname or "0.0.0.0"), int(self.port or 0)
            raise listen_error("OPC UA", host, port, "--opcua-port", exc.errno) from exc


class PlcUaServer(compat.ServerWithProtocol):
    """asyncua's ``Server`` whose binary server uses ``GuardedProtocol``."""

    binary_server_class = _GuardedBinaryServer

    async def start(self) -> None:
        # asyncua logs "error starting server" with the traceback of what we raise as one
        # sentence; quiet only while starting
        with quiet_listen_errors(compat.SERVER_LOGGER):
            await super().start()
