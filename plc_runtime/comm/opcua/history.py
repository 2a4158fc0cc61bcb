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
  window (``history_period_s``) does not depend on the host clock agreeing with the scan's.

The publisher feeds it directly (``record``), since it knows what changed.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import aiosqlite
from asyncua import ua
from asyncua.common.utils import Buffer
from asyncua.server.history_sql import HistorySQLite
from asyncua.ua.ua_binary import variant_from_binary, variant_to_binary

__all__ = ["PlcHistory"]

log = logging.getLogger("plc_runtime.comm.opcua")

_FAR_FUTURE = datetime(9999, 1, 1, tzinfo=UTC)
_Row = tuple[str | None, str | None, int, str, str, bytes]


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


class PlcHistory(HistorySQLite):
    """asyncua's SQLite history storage with batched writes (see the module docstring)."""

    def __init__(
        self,
        path: Path,
        period: timedelta,
        *,
        flush_interval_s: float = 1.0,
        max_response: int = 10_000,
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
        self.recorded = 0

    async def init(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._db = await aiosqlite.connect(self._db_file)
        await self._db.execute("PRAGMA journal_mode=WAL")
        await self._db.execute("PRAGMA synchronous=NORMAL")
        self._task = asyncio.create_task(self._flush_loop(), name="opcua-history")

    async def stop(self) -> None:
        if self._db is None:  # never initialised (the server failed to start)
            return
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None
        with contextlib.suppress(aiosqlite.Error, ValueError):
            await self.flush()
        await super().stop()

    def _get_table_name(self, node_id: ua.NodeId) -> str:
        return f"{node_id.NamespaceIndex}_{node_id.Identifier}"

    async def new_historized_node(
        self, node_id: ua.NodeId, period: timedelta | None, count: int = 0
    ) -> None:
        await super().new_historized_node(node_id, period, count)
        table = self._get_table_name(node_id)
        await self._db.execute(
            f'CREATE INDEX IF NOT EXISTS "{table}_src" ON "{table}" (SourceTimestamp)'
        )
        await self._db.commit()
        self._known.add(node_id)

    def alias(self, alias_id: ua.NodeId, node_id: ua.NodeId) -> None:
        """HistoryRead of ``alias_id`` (a pin node) reads the history of ``node_id``."""
        self._aliases[alias_id] = node_id

    def record(self, nodeid: ua.NodeId, dv: ua.DataValue) -> None:
        var = dv.Value if dv.Value is not None else ua.Variant()
        status = dv.StatusCode.value if dv.StatusCode is not None else 0
        row = (
            _ts(dv.ServerTimestamp),
            _ts(dv.SourceTimestamp),
            status,
            str(var.Value),
            var.VariantType.name,
            variant_to_binary(var),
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
        if not self._buffer:
            return
        buffer, self._buffer = self._buffer, {}
        for nodeid, rows in buffer.items():
            table = self._get_table_name(nodeid)
            await self._db.executemany(
                f'INSERT INTO "{table}" VALUES (NULL, ?, ?, ?, ?, ?, ?)', rows
            )
            newest = self._newest.get(nodeid)
            if newest is not None:
                await self._db.execute(
                    f'DELETE FROM "{table}" WHERE SourceTimestamp < ?', (_ts(newest - self.period),)
                )
        await self._db.commit()

    async def read_node_history(
        self, node_id: ua.NodeId, start: datetime | None, end: datetime | None, nb_values: int
    ) -> tuple[list[ua.DataValue], datetime | None]:
        node_id = self._aliases.get(node_id, node_id)
        if node_id not in self._known:
            return [], None
        await self.flush()
        epoch = ua.get_win_epoch()
        order = "ASC"
        if start is None or start == epoch:
            order, start = "DESC", epoch
        if end is None or end == epoch:
            end = _FAR_FUTURE
        lo, hi = (start, end) if start < end else (end, start)
        if start > end:
            order = "DESC"
        cap = self.max_history_data_response_size
        limit = cap + 1 if nb_values <= 0 or nb_values > cap else nb_values
        table = self._get_table_name(node_id)
        sql = (
            f'SELECT ServerTimestamp, SourceTimestamp, StatusCode, VariantBinary FROM "{table}" '
            f"WHERE SourceTimestamp BETWEEN ? AND ? ORDER BY _Id {order} LIMIT ?"
        )
        results: list[ua.DataValue] = []
        async with self._db.execute(sql, (_ts(lo), _ts(hi), limit)) as cursor:
            async for row in cursor:
                results.append(self._datavalue(row))
        cont = None
        if len(results) > cap:
            cont = results[cap].SourceTimestamp
            results = results[:cap]
        return results, cont

    @staticmethod
    def _datavalue(row: Any) -> ua.DataValue:
        return ua.DataValue(
            variant_from_binary(Buffer(row[3])),
            StatusCode=ua.StatusCode(row[2]),
            SourceTimestamp=_parse_ts(row[1]),
            ServerTimestamp=_parse_ts(row[0]),
        )
