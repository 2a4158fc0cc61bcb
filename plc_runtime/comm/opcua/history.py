"""History of tags with ``history: true``: asyncua's SQLite storage, batched.

``PlcHistory`` is asyncua's ``HistorySQLite`` (same table layout, same HistoryRead path
through the server's HistoryManager) with four changes:

* values are buffered and written in one transaction per second (and before every read),
  in WAL mode, instead of an INSERT + COMMIT + DELETE + COMMIT per value;
* table names are plain ``<ns>_<identifier>`` (asyncua 2.1 quotes string identifiers with
  ``'``, which its own SQL-injection check then rejects);
* timestamps are stored as ISO text and parsed back as UTC, never through sqlite3's default
  converters (deprecated since Python 3.12);
* old values are dropped relative to the newest source timestamp of the tag, so the kept
  window (``history_period_s``) does not depend on the host clock agreeing with the scan's;
* reads run in a worker thread with a connection of its own (``read_page``), in pages, so a
  client reading thousands of values never holds up the event loop the publisher records on.

The publisher feeds it directly (``record``), since it knows what changed. Clients' HistoryRead
requests are answered by ``history_read``, which pages through ``read_page``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import sqlite3
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import aiosqlite
from asyncua import ua

from . import compat

__all__ = ["PAGE_MAX", "PlcHistory", "RawQuery"]

log = logging.getLogger("plc_runtime.comm.opcua")

PAGE_MAX = 500  # values in one answer: asyncua encodes an answer in one go (500: ~10 ms)
_FAR_FUTURE = datetime(9999, 1, 1, tzinfo=UTC)
_Row = tuple[str | None, str | None, int, str, str, bytes]
Cursor = tuple[str, int]  # (SourceTimestamp text, _Id) of the last row handed out


@dataclass(frozen=True, slots=True)
class RawQuery:
    """The values of ``node`` with ``lo <= SourceTimestamp <= hi``, in time order (newest
    first when ``descending``)."""

    node: ua.NodeId
    lo: datetime
    hi: datetime
    descending: bool = False


def _ts(dt: datetime | None) -> str | None:
    if dt is None:
        return None
    if dt.tzinfo is None:
        dt = dt.replace(tzinfo=UTC)
    return dt.astimezone(UTC).strftime("%Y-%m-%d %H:%M:%S.%f+00:00")


def _parse_ts(text: str | None) -> datetime | None:
    if text is None:
        return None
    dt = datetime.fromisoformat(text)
    return dt if dt.tzinfo is not None else dt.replace(tzinfo=UTC)


class PlcHistory(compat.HistorySQLiteBase):
    """asyncua's SQLite history storage with batched writes (see the module docstring)."""

    def __init__(
        self,
        path: Path,
        period: timedelta,
        *,
        flush_interval_s: float = 1.0,
        max_response: int = PAGE_MAX,
    ) -> None:
        super().__init__(str(path), max_history_data_response_size=max_response)
        self.path = path
        self.period = period
        self.flush_interval_s = flush_interval_s
        self._buffer: dict[ua.NodeId, list[_Row]] = {}
        self._aliases: dict[ua.NodeId, ua.NodeId] = {}
        self._known: set[ua.NodeId] = set()
        self._newest: dict[ua.NodeId, datetime] = {}
        self._task: asyncio.Task[None] | None = None
        self._flushing = asyncio.Lock()  # a read waits for a flush in progress to commit
        self._reader = ThreadPoolExecutor(1, thread_name_prefix="opcua-history-read")
        self._local = threading.local()
        self._reader_conns: list[sqlite3.Connection] = []
        self._stopped = False
        self.recorded = 0

    async def init(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = await aiosqlite.connect(self.db_file)
        await self.db.execute("PRAGMA journal_mode=WAL")
        await self.db.execute("PRAGMA synchronous=NORMAL")
        self._task = asyncio.create_task(self._flush_loop(), name="opcua-history")

    async def stop(self) -> None:
        if self.db is None or self._stopped:  # never initialised, or stopped already
            return                               # (asyncua stops it when start fails, and again)
        self._stopped = True
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        with contextlib.suppress(aiosqlite.Error, ValueError):
            await self.flush()
        await asyncio.get_running_loop().run_in_executor(self._reader, self._close_reader)
        self._reader.shutdown(wait=True)
        await super().stop()

    def _close_reader(self) -> None:
        for conn in self._reader_conns:
            conn.close()
        self._reader_conns.clear()

    def table_name(self, node_id: ua.NodeId) -> str:
        return f"{node_id.NamespaceIndex}_{node_id.Identifier}"

    async def new_historized_node(
        self, node_id: ua.NodeId, period: timedelta | None, count: int = 0
    ) -> None:
        await super().new_historized_node(node_id, period, count)
        table = self.table_name(node_id)
        await self.db.execute(
            f'CREATE INDEX IF NOT EXISTS "{table}_src" ON "{table}" (SourceTimestamp)'
        )
        await self.db.commit()
        self._known.add(node_id)

    def alias(self, alias_id: ua.NodeId, node_id: ua.NodeId) -> None:
        """HistoryRead of ``alias_id`` (a pin node) reads the history of ``node_id``."""
        self._aliases[alias_id] = node_id

    def historized(self, node_id: ua.NodeId) -> ua.NodeId | None:
        """The node whose history a HistoryRead of ``node_id`` reads (a pin node reads its
        tag's), or None when ``node_id`` has no history."""
        node_id = self._aliases.get(node_id, node_id)
        return node_id if node_id in self._known else None

    def record(self, nodeid: ua.NodeId, dv: ua.DataValue) -> None:
        var = dv.Value if dv.Value is not None else ua.Variant()
        status = dv.StatusCode.value if dv.StatusCode is not None else 0
        row = (
            _ts(dv.ServerTimestamp),
            _ts(dv.SourceTimestamp),
            status,
            str(var.Value),
            var.VariantType.name,
            compat.variant_to_bytes(var),
        )
        self._buffer.setdefault(nodeid, []).append(row)
        if dv.SourceTimestamp is not None:
            self._newest[nodeid] = dv.SourceTimestamp
        self.recorded += 1

    async def save_node_value(self, node_id: ua.NodeId, datavalue: ua.DataValue) -> None:
        self.record(node_id, datavalue)

    async def _flush_loop(self) -> None:
        while True:
            await asyncio.sleep(self.flush_interval_s)
            try:
                await self.flush()
            except aiosqlite.Error as exc:
                log.error("OPC UA history: writing %s failed: %s", self.path, exc)

    async def flush(self) -> None:
        """Write the buffered values in one transaction and drop those past the period."""
        async with self._flushing:
            await self._flush()

    async def _flush(self) -> None:
        if not self._buffer:
            return
        buffer, self._buffer = self._buffer, {}
        for nodeid, rows in buffer.items():
            table = self.table_name(nodeid)
            await self.db.executemany(
                f'INSERT INTO "{table}" VALUES (NULL, ?, ?, ?, ?, ?, ?)', rows
            )
            newest = self._newest.get(nodeid)
            if newest is not None:
                await self.db.execute(
                    f'DELETE FROM "{table}" WHERE SourceTimestamp < ?', (_ts(newest - self.period),)
                )
        await self.db.commit()

    async def read_node_history(
        self, node_id: ua.NodeId, start: datetime | None, end: datetime | None, nb_values: int
    ) -> tuple[list[ua.DataValue], datetime | None]:
        """asyncua's storage interface: up to ``nb_values`` values (0: a page), and the
        source time the next read starts from if more are left."""
        primary = self.historized(node_id)
        if primary is None:
            return [], None
        epoch = ua.get_win_epoch()
        start = None if start is None or start == epoch else start
        end = None if end is None or end == epoch else end
        if start is None:  # no start: newest first, back from the end
            query = RawQuery(primary, epoch, end or _FAR_FUTURE, descending=True)
        elif end is None:
            query = RawQuery(primary, start, _FAR_FUTURE)
        else:
            lo, hi = (start, end) if start <= end else (end, start)
            query = RawQuery(primary, lo, hi, descending=start > end)
        cap = self.max_history_data_response_size
        limit = cap if nb_values <= 0 else min(nb_values, cap)
        values, more = await self.read_page(query, None, limit)
        if more is None or (0 < nb_values <= cap):
            return values, None
        nxt, _ = await self.read_page(query, more, 1)
        return values, nxt[0].SourceTimestamp if nxt else None

    async def read_page(
        self, query: RawQuery, after: Cursor | None, limit: int
    ) -> tuple[list[ua.DataValue], Cursor | None]:
        """Up to ``limit`` values of ``query`` after ``after``, and the cursor to read on
        from when more are left (else None). The buffered values are written first; the
        query runs in the reader thread."""
        await self.flush()
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(self._reader, self._select, query, after, limit)

    def _select(
        self, query: RawQuery, after: Cursor | None, limit: int
    ) -> tuple[list[ua.DataValue], Cursor | None]:
        conn: sqlite3.Connection | None = getattr(self._local, "conn", None)
        if conn is None:
            conn = self._local.conn = sqlite3.connect(self.db_file)
            self._reader_conns.append(conn)
        table = self.table_name(query.node)
        cmp, order = ("<", "DESC") if query.descending else (">", "ASC")
        where = "SourceTimestamp BETWEEN ? AND ?"
        args: list[Any] = [_ts(query.lo), _ts(query.hi)]
        if after is not None:
            where += f" AND (SourceTimestamp, _Id) {cmp} (?, ?)"
            args += list(after)
        sql = (
            f"SELECT ServerTimestamp, SourceTimestamp, StatusCode, VariantBinary, _Id "
            f'FROM "{table}" WHERE {where} '
            f"ORDER BY SourceTimestamp {order}, _Id {order} LIMIT ?"
        )
        rows = conn.execute(sql, (*args, limit + 1)).fetchall()
        more: Cursor | None = None
        if len(rows) > limit:
            rows = rows[:limit]
            more = (rows[-1][1], rows[-1][4])
        return [self._datavalue(r) for r in rows], more

    @staticmethod
    def _datavalue(row: Any) -> ua.DataValue:
        return ua.DataValue(
            compat.variant_from_bytes(row[3]),
            StatusCode=ua.StatusCode(row[2]),
            SourceTimestamp=_parse_ts(row[1]),
            ServerTimestamp=_parse_ts(row[0]),
        )
