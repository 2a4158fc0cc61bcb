"""Live values for the pages: each new snapshot, encoded once, sent to every WebSocket.

``encode`` turns a snapshot into JSON-ready values (a REAL as the shortest decimal that is
the same float32, so 0.2 shows as 0.2; a non-finite REAL as null). ``Broadcaster`` polls
the gateway every ``period_s`` (20 Hz by default: a scan reaches a page within about one
period), and hands each client the values that changed since its last message. A client
that cannot keep up gets the newest values merged into one message, never a backlog (it
acknowledges each message, see ``LiveClient``), so a slow browser costs memory for one
message and delays no other client.

Message: ``{"cycle", "t", "wall", "values": {name: value}, "faults": [names]}``, where
``wall`` is the UNIX time the engine published the snapshot (pages measure their lag by it).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ...image.iectypes import IecType
from ...image.tags import Layout, Snapshot

__all__ = ["Broadcaster", "LiveClient", "encode"]

log = logging.getLogger("plc_runtime.comm.web")

JsonValue = bool | int | float | None


def encode(layout: Layout, snap: Snapshot) -> dict[str, JsonValue]:
    out: dict[str, JsonValue] = {}
    for name, slot in layout.slots.items():
        v = snap[name]
        if slot.spec.type is IecType.REAL:
            f = float(v)
            out[name] = float(str(np.float32(f))) if math.isfinite(f) else None
        elif slot.spec.type is IecType.LREAL:
            out[name] = float(v) if math.isfinite(float(v)) else None
        else:
            out[name] = v
    return out


class LiveClient:
    """One page's stream: values waiting to be sent, merged (newest wins).

    Flow control: after each message the client sends ``ack`` once it has shown it, and the
    next message goes only then. A page that falls behind (a busy machine, a slow browser)
    thus gets the newest values in one message when it is ready, instead of a queue of old
    ones in the socket buffers: what it shows is at most one message old.
    """

    def __init__(self, send: Callable[[dict[str, Any]], Any]) -> None:
        self.send = send
        self.pending: dict[str, JsonValue] = {}
        self.header: dict[str, Any] = {}
        self.ready = asyncio.Event()
        self.acked = asyncio.Event()
        self.acked.set()

    def offer(self, header: dict[str, Any], values: dict[str, JsonValue]) -> None:
        self.pending.update(values)
        self.header = header
        self.ready.set()

    async def pump(self) -> None:
        """Send until the connection fails or the task is cancelled."""
        while True:
            await self.acked.wait()
            await self.ready.wait()
            self.ready.clear()
            self.acked.clear()
            values, self.pending = self.pending, {}
            await self.send({**self.header, "values": values})


class Broadcaster:
    def __init__(self, snapshot: Callable[[], Snapshot], layout: Layout,
                 period_s: float = 0.05) -> None:
        self.snapshot = snapshot
        self.layout = layout
        self.period_s = period_s
        self.clients: set[LiveClient] = set()
        self.listeners: list[Callable[[Snapshot, dict[str, JsonValue]], None]] = []
        self.values: dict[str, JsonValue] = {}
        self.header: dict[str, Any] = {}
        self._cycle: int | None = None
        self._wall: float | None = None
        self._task: asyncio.Task[None] | None = None

    def poll(self) -> bool:
        """Take the gateway's snapshot; offer what changed. False if it is the same scan."""
        snap = self.snapshot()
        if snap.cycle == self._cycle and snap.wall_time == self._wall:
            return False
        self._cycle, self._wall = snap.cycle, snap.wall_time
        values = encode(self.layout, snap)
        changed = {k: v for k, v in values.items() if self.values.get(k, object()) != v
                   or type(self.values.get(k)) is not type(v)}
        self.values = values
        self.header = {"cycle": snap.cycle, "t": snap.t_s, "wall": snap.wall_time,
                       "faults": sorted(snap.faults)}
        for client in self.clients:
            client.offer(self.header, changed)
        for listen in self.listeners:
            try:
                listen(snap, values)
            except Exception:
                log.exception("web HMI: a snapshot listener failed")
        return True

    def join(self, client: LiveClient) -> None:
        """A new page: it gets every value of the latest scan first, then the changes."""
        self.poll()
        self.clients.add(client)
        client.offer(self.header, dict(self.values))

    def leave(self, client: LiveClient) -> None:
        self.clients.discard(client)

    def start(self) -> None:
        self.poll()
        self._task = asyncio.create_task(self._run(), name="web-live")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time()
        while True:
            deadline += self.period_s
            delay = deadline - loop.time()
            if delay < 0:  # fell behind: skip the missed slots
                deadline, delay = loop.time(), 0.0
            await asyncio.sleep(delay)
            try:
                self.poll()
            except Exception:
                log.exception("web HMI: reading the snapshot failed")
