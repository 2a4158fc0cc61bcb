"""A server that cannot listen says so in one sentence (shared by every door).

``ListenError`` is what a comm server's ``start()`` raises when its address cannot be bound:
``cannot listen on 127.0.0.1:4840 (OPC UA): address already in use; pick another with
--opcua-port``. The command line prints that line alone (the traceback only with
``--log-level DEBUG``); in the split layout the comm process hands it to the supervisor.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import socket
from collections.abc import Iterator

__all__ = [
    "ListenError",
    "QuietListenErrors",
    "bind_errno",
    "check_free",
    "listen_error",
    "quiet_listen_errors",
]

_REASONS = {
    errno.EADDRINUSE: "address already in use",
    errno.EADDRNOTAVAIL: "not an address of this machine",
    errno.EACCES: "permission denied (ports below 1024 need privileges)",
}


class ListenError(OSError):
    """A comm server could not listen; ``str()`` is the whole sentence for the user."""

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(code, message)
        self.message = message

    def __str__(self) -> str:
        return self.message

    def __reduce__(self) -> tuple[type[ListenError], tuple[str, int | None]]:
        return (ListenError, (self.message, self.errno))


def listen_error(door: str, host: str, port: int, option: str, code: int | None) -> ListenError:
    """The error for ``door`` ("OPC UA", "Modbus TCP") failing to bind ``host:port``."""
    reason = _REASONS.get(code or 0) or (os.strerror(code).lower() if code else "unknown error")
    hint = "--host" if code == errno.EADDRNOTAVAIL else option
    shown = f"[{host}]" if ":" in host else host
    return ListenError(
        f"cannot listen on {shown}:{port} ({door}): {reason}; pick another with {hint}", code
    )


def bind_errno(host: str, port: int) -> int | None:
    """The errno that binding ``host:port`` gives now (None if it binds), for libraries that
    swallow the original error."""
    try:
        infos = socket.getaddrinfo(host or None, port, type=socket.SOCK_STREAM)
    except socket.gaierror:
        return errno.EADDRNOTAVAIL
    family, kind, proto, _name, addr = infos[0]
    with socket.socket(family, kind, proto) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as asyncio's servers do
        try:
            s.bind(addr)
        except OSError as exc:
            return exc.errno
    return None


def check_free(addresses: list[tuple[str, str, int, str]]) -> None:
    """Raise the ``ListenError`` of the first ``(door, host, port, option)`` that cannot be
    bound now (port 0 always can). A check before the servers start, so that a port in use is
    said at once rather than after the OPC UA address space was built; the servers' own start
    still reports a port taken in between."""
    for door, host, port, option in addresses:
        if port == 0:
            continue
        code = bind_errno(host, port)
        if code is not None:
            raise listen_error(door, host, port, option, code)


class QuietListenErrors(logging.Filter):
    """Drops a library's "error starting server" record with its traceback when the error is a
    ``ListenError`` (the CLI prints the sentence), unless the root logger is at DEBUG."""

    def filter(self, record: logging.LogRecord) -> bool:
        if logging.getLogger().isEnabledFor(logging.DEBUG):
            return True
        exc = record.exc_info[1] if record.exc_info else None
        if isinstance(exc, ListenError):
            return False
        return not record.getMessage().startswith("Failed to start server")


@contextlib.contextmanager
def quiet_listen_errors(logger_name: str) -> Iterator[None]:
    """``QuietListenErrors`` on a library's logger while a server starts, and only then, so
    the rest of the process keeps the library's log as it is."""
    flt = QuietListenErrors()
    logger = logging.getLogger(logger_name)
    logger.addFilter(flt)
    try:
        yield
    finally:
        logger.removeFilter(flt)
