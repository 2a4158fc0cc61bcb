"""Acknowledged means latched: the one write path of every client door.

A door (Modbus, OPC UA, and every later one) hands a client's request to ``WriteDoor.write``
and answers the client by what it returns:

* it returns the ticket once the engine has latched the request into the process image and
  published the snapshot that shows it (``ticket.applied_cycle``): answer Good / OK. A client
  that reads right after the answer sees its value.
* it raises ``WriteRejected``: answer the protocol's refusal. Besides the validation reasons
  (range, type, access, ...), 'timeout' means the engine did not latch the request within
  ``timeout_s`` (``comm.write_timeout_ms``); the request has been cancelled, so the engine
  will never apply it, not even when it resumes later. 'offline' means the engine is not
  running (or died before it published the request), and 'busy' that too many requests are
  waiting already (``max_pending``).

The door's event loop never blocks: the wait is an ``await`` (the engine, in a thread or in
another process, finishes the ticket and the loop is woken with ``call_soon_threadsafe``).
If the engine took the request just as the timeout struck, the answer waits for the
published snapshot instead of refusing a write that is going to be applied.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Iterable, Mapping

from ..image.tags import APPLIED, LOST, WriteRejected, WriteTicket
from . import Gateway

__all__ = ["DEFAULT_TIMEOUT_S", "WriteDoor"]

log = logging.getLogger("plc_runtime.comm.ack")

DEFAULT_TIMEOUT_S = 0.5
CANCEL_RETRY_S = 0.001  # a remote cancel that cannot tell at once (the engine holds the lock)


def _refusal(ticket: WriteTicket, reason: str, message: str) -> WriteRejected:
    return WriteRejected({n: (reason, message) for n in ticket.names})


class WriteDoor:
    """Submits through a ``Gateway`` and waits for the engine's acknowledgement."""

    def __init__(
        self, gateway: Gateway, timeout_s: float = DEFAULT_TIMEOUT_S, max_pending: int = 1000
    ) -> None:
        if timeout_s <= 0:
            raise ValueError("the write timeout must be > 0 s")
        self.gateway = gateway
        self.timeout_s = timeout_s
        self.max_pending = max_pending
        self.pending = 0
        self.timeouts = 0  # requests refused because the engine did not latch them in time

    async def write(
        self,
        writes: Mapping[str, object] | Iterable[tuple[str, object]],
        *,
        source: str = "client",
        allow_read_only: bool = False,
    ) -> WriteTicket:
        """Submit one request (checked as a whole) and return once it is acknowledged."""
        if self.pending >= self.max_pending:
            names = list(writes) if isinstance(writes, Mapping) else [n for n, _v in writes]
            raise WriteRejected(
                {str(n): ("busy", f"{self.pending} writes are waiting for the engine already")
                 for n in names}
            )
        ticket = self.gateway.submit(writes, source=source, allow_read_only=allow_read_only)
        return await self.wait(ticket)

    async def command(self, what: str, task: str | None = None) -> WriteTicket:
        """A PLC or task command (run, stop, reset), acknowledged like a write."""
        return await self.wait(self.gateway.command(what, task))

    async def wait(self, ticket: WriteTicket) -> WriteTicket:
        """Wait for a submitted ticket's outcome; raise WriteRejected unless it was applied."""
        loop = asyncio.get_running_loop()
        finished = loop.create_future()

        def wake(_t: WriteTicket) -> None:
            loop.call_soon_threadsafe(_resolve, finished)

        self.pending += 1
        try:
            ticket.add_done_callback(wake)
            try:
                await asyncio.wait_for(asyncio.shield(finished), self.timeout_s)
            except TimeoutError:
                if await self._cancel(ticket):
                    self.timeouts += 1
                    log.info("write %d from %s refused: not latched within %g ms (%s)",
                             ticket.id, ticket.source, self.timeout_s * 1000,
                             ", ".join(ticket.names))
                    if ticket.state == LOST:
                        raise self._lost(ticket) from None
                    raise _refusal(
                        ticket, "timeout",
                        f"the scan engine did not take the write within "
                        f"{self.timeout_s * 1000:g} ms; it was not applied and never will be",
                    ) from None
                await finished  # the engine took it as the timeout struck: its outcome
        finally:
            self.pending -= 1
        if ticket.state == APPLIED:
            return ticket
        raise self._lost(ticket)

    @staticmethod
    def _lost(ticket: WriteTicket) -> WriteRejected:
        return _refusal(ticket, "offline", "the scan engine stopped before it applied the "
                        "write; it was not applied")

    @staticmethod
    async def _cancel(ticket: WriteTicket) -> bool:
        while True:
            answer = ticket.cancel()
            if answer is not None:
                return answer
            await asyncio.sleep(CANCEL_RETRY_S)


def _resolve(fut: asyncio.Future[None]) -> None:
    if not fut.done():
        fut.set_result(None)
