"""The HistoryRead service (OPC UA Part 11 raw reads, Part 4 5.10.3) over ``PlcHistory``.

asyncua's HistoryManager answers Good with no values for a node that does not exist or has no
history, gives no continuation point when ``numValuesPerNode`` cuts an answer short, and
ignores ``releaseContinuationPoints``. ``HistoryService`` answers instead:

* a node that does not exist: ``BadNodeIdUnknown``; a node without history, or a read other
  than a raw one (processed, at-time, modified, events): ``BadHistoryOperationUnsupported``;
  fewer than two of startTime, endTime and numValuesPerNode: ``BadHistoryOperationInvalid``;
* at most ``numValuesPerNode`` values (and at most ``PAGE_MAX``), with a continuation point
  when more are left; reading on with it returns the next values, each exactly once (the
  point holds the last row handed out, not a timestamp that several values may share);
* continuation points belong to the session that got them, are used once, are freed by
  ``releaseContinuationPoints`` and when the session closes; a session holds at most
  ``MAX_POINTS`` (``BadNoContinuationPoints`` beyond), an unknown one is
  ``BadContinuationPointInvalid``.

Bounding values (``returnBounds``) are not returned, and ``timestampsToReturn`` is not applied:
every value comes with both its timestamps.
"""

from __future__ import annotations

import secrets
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from datetime import UTC, datetime

from asyncua import ua

from .history import PAGE_MAX, Cursor, PlcHistory, RawQuery

__all__ = ["MAX_POINTS", "HistoryService"]

MAX_POINTS = 10  # continuation points a session may hold at once
_EPOCH = ua.get_win_epoch()
_FAR_FUTURE = datetime(9999, 1, 1, tzinfo=UTC)
_UNSUPPORTED = ua.StatusCodes.BadHistoryOperationUnsupported


@dataclass(frozen=True, slots=True)
class _Point:
    query: RawQuery
    after: Cursor


def _status(code: int) -> ua.HistoryReadResult:
    return ua.HistoryReadResult(StatusCode=ua.StatusCode(code))


def _given(t: datetime | None) -> datetime | None:
    if t is None:
        return None
    t = t if t.tzinfo is not None else t.replace(tzinfo=UTC)
    return None if t <= _EPOCH else t


def _query(node: ua.NodeId, details: ua.ReadRawModifiedDetails) -> RawQuery | None:
    """The query the details ask for, or None when fewer than two of the three are given."""
    start, end = _given(details.StartTime), _given(details.EndTime)
    count = details.NumValuesPerNode
    if (start is not None) + (end is not None) + (count > 0) < 2:
        return None
    if start is not None and end is not None:
        lo, hi = (start, end) if start <= end else (end, start)
        return RawQuery(node, lo, hi, descending=start > end)
    if start is not None:  # forward from the start, as many as asked
        return RawQuery(node, start, _FAR_FUTURE)
    assert end is not None  # backward from the end
    return RawQuery(node, _EPOCH, end, descending=True)


class HistoryService:
    """Answers HistoryRead requests; ``exists(nodeid)`` says whether a node is in the
    address space (for telling an unknown node from one without history)."""

    def __init__(
        self,
        storage: PlcHistory | None,
        exists: Callable[[ua.NodeId], bool],
        *,
        page_max: int = PAGE_MAX,
        max_points: int = MAX_POINTS,
    ) -> None:
        self.storage = storage
        self.exists = exists
        self.page_max = page_max
        self.max_points = max_points
        self._points: dict[Hashable, dict[bytes, _Point]] = {}

    def sessions_holding_points(self) -> int:
        return sum(1 for points in self._points.values() if points)

    def forget(self, session: Hashable) -> None:
        """The session closed: its continuation points are freed."""
        self._points.pop(session, None)

    async def read(
        self, session: Hashable, params: ua.HistoryReadParameters
    ) -> list[ua.HistoryReadResult]:
        details = params.HistoryReadDetails
        raw = isinstance(details, ua.ReadRawModifiedDetails) and not details.IsReadModified
        results = []
        for rv in params.NodesToRead:
            if params.ReleaseContinuationPoints:
                results.append(self._release(session, rv))
            elif not raw:
                results.append(self._refusal(rv.NodeId, _UNSUPPORTED))
            else:
                assert isinstance(details, ua.ReadRawModifiedDetails)
                results.append(await self._read_raw(session, details, rv))
        if session in self._points and not self._points[session]:
            del self._points[session]
        return results

    def _refusal(self, nodeid: ua.NodeId, code: int) -> ua.HistoryReadResult:
        if not self.exists(nodeid):
            return _status(ua.StatusCodes.BadNodeIdUnknown)
        return _status(code)

    def _release(self, session: Hashable, rv: ua.HistoryReadValueId) -> ua.HistoryReadResult:
        if not rv.ContinuationPoint:
            return _status(ua.StatusCodes.Good)
        if self._points.get(session, {}).pop(bytes(rv.ContinuationPoint), None) is None:
            return _status(ua.StatusCodes.BadContinuationPointInvalid)
        return _status(ua.StatusCodes.Good)

    async def _read_raw(
        self, session: Hashable, details: ua.ReadRawModifiedDetails, rv: ua.HistoryReadValueId
    ) -> ua.HistoryReadResult:
        node = self.storage.historized(rv.NodeId) if self.storage is not None else None
        if node is None or self.storage is None:
            return self._refusal(rv.NodeId, _UNSUPPORTED)
        mine = self._points.setdefault(session, {})
        after: Cursor | None = None
        if rv.ContinuationPoint:
            point = mine.pop(bytes(rv.ContinuationPoint), None)
            if point is None or point.query.node != node:
                return _status(ua.StatusCodes.BadContinuationPointInvalid)
            query, after = point.query, point.after
        else:
            q = _query(node, details)
            if q is None:
                return _status(ua.StatusCodes.BadHistoryOperationInvalid)
            query = q
        count = details.NumValuesPerNode
        limit = min(count, self.page_max) if count > 0 else self.page_max
        values, more = await self.storage.read_page(query, after, limit)
        token = None
        if more is not None:
            if len(mine) >= self.max_points:
                return _status(ua.StatusCodes.BadNoContinuationPoints)
            token = secrets.token_bytes(16)
            mine[token] = _Point(query, more)
        return ua.HistoryReadResult(
            StatusCode=ua.StatusCode(ua.StatusCodes.Good),
            ContinuationPoint=token,
            HistoryData=ua.HistoryData(DataValues=values),
        )
