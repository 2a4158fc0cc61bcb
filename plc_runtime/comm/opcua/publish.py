"""Publishing: the values that changed since the last published snapshot go to their nodes.

Each dtype group of the snapshot is compared with the previous one in numpy, so the Python
work is proportional to the number of changed tags. A changed tag gets one ``DataValue``
(source timestamp = the scan's wall time, server timestamp = now) written to each of its
nodes (the tag variable and any function-block pin that shows it), which triggers asyncua's
data-change notifications for subscribed clients. Tags whose sensor is in fault are published
``BadSensorFailure`` with a null value (OPC UA Part 4, 7.7.1: a Bad value is not used), once
when the fault begins; a tag gets one value per snapshot, so a fault that begins or ends on
the scan its value changed is not published (nor historized) twice.

The values are stored into the nodes' Value attributes directly and the node's data-change
callbacks are awaited, as ``AddressSpace.write_attribute_value`` does, minus its per-call
lookups and type checks (the variant types are right by construction); ``compat`` holds
the asyncua internals this takes (``value_attribute``, ``store_value``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, Protocol

import numpy as np
from asyncua import ua

from ...image.iectypes import IecType
from ...image.tags import Layout, Snapshot
from . import compat
from .model import IEC_VARIANT

__all__ = ["HistorySink", "PublishedValue", "Publisher"]

log = logging.getLogger("plc_runtime.comm.opcua")

GOOD = ua.StatusCode(ua.StatusCodes.Good)
SENSOR_FAULT = ua.StatusCode(ua.StatusCodes.BadSensorFailure)
_NULL = ua.Variant(None, ua.VariantType.Null)


class PublishedValue(ua.DataValue):
    """A published DataValue. It holds a scalar and is never changed once made, so a copy
    may share it: asyncua deep-copies every value for every monitored item, which for a
    DataValue with two timestamps costs more than all the rest of a notification."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any]) -> PublishedValue:
        return self


class HistorySink(Protocol):
    def record(self, nodeid: ua.NodeId, dv: ua.DataValue) -> None: ...


@dataclass(slots=True)
class _Entry:
    name: str
    vtype: ua.VariantType
    attvals: tuple[Any, ...]  # asyncua AttributeValue objects of the tag's Value attributes
    history: ua.NodeId | None


@dataclass(slots=True)
class _Group:
    dtype: np.dtype
    entries: list[_Entry | None]
    to_py: Callable[[np.ndarray], list[Any]]
    is_float: bool


def _tolist(a: np.ndarray) -> list[Any]:
    return a.tolist()


def _tobools(a: np.ndarray) -> list[Any]:
    return a.astype(bool).tolist()


class Publisher:
    """Writes changed snapshot values into an asyncua address space."""

    def __init__(
        self,
        aspace: Any,
        layout: Layout,
        tag_nodes: Mapping[str, Iterable[ua.NodeId]],
        history: HistorySink | None = None,
    ) -> None:
        self.layout = layout
        self.history = history
        counts = {dt: n for dt, _off, n in layout.groups}
        groups: dict[np.dtype, _Group] = {}
        for name, nodeids in tag_nodes.items():
            slot = layout.slot(name)
            spec = slot.spec
            g = groups.get(slot.dtype)
            if g is None:
                conv = _tobools if spec.type is IecType.BOOL else _tolist
                g = groups[slot.dtype] = _Group(
                    slot.dtype, [None] * counts[slot.dtype], conv, spec.type.is_float
                )
            ids = list(nodeids)
            attvals = tuple(compat.value_attribute(aspace, nid) for nid in ids)
            g.entries[slot.index] = _Entry(
                name, IEC_VARIANT[spec.type], attvals, ids[0] if spec.history else None
            )
        self._groups = list(groups.values())
        self._entries = {e.name: e for g in self._groups for e in g.entries if e is not None}
        self._prev: Snapshot | None = None
        self._prev_faults: frozenset[str] = frozenset()
        self.published = 0  # values published since start (each tag once per change)

    @property
    def last(self) -> Snapshot | None:
        return self._prev

    async def publish(self, snap: Snapshot) -> int:
        """Publish what changed since the previous call; returns the number of tags."""
        if snap is self._prev:
            return 0
        src = datetime.fromtimestamp(snap.wall_time, UTC)
        srv = datetime.now(UTC)
        faults = snap.faults
        was_faulty = self._prev_faults
        prev = self._prev
        done: set[str] = set()  # a tag gets one value per snapshot, however it changed
        n = 0
        for g in self._groups:
            new = snap.array(g.dtype)
            if prev is None:
                idx = np.arange(len(new))
            else:
                old = prev.array(g.dtype)
                diff = new != old
                if g.is_float:
                    diff &= ~(np.isnan(new) & np.isnan(old))
                idx = np.flatnonzero(diff)
                if not len(idx):
                    continue
            entries = g.entries
            for i, value in zip(idx.tolist(), g.to_py(new[idx]), strict=True):
                e = entries[i]
                if e is None:
                    continue
                if faults and e.name in faults:
                    if e.name in was_faulty:  # already Bad, and a Bad value is not used
                        continue
                    dv = PublishedValue(_NULL, SENSOR_FAULT, src, srv)
                else:
                    dv = PublishedValue(ua.Variant(value, e.vtype), GOOD, src, srv)
                await self._store(e, dv)
                done.add(e.name)
                n += 1
        if faults != was_faulty:
            for name in faults ^ was_faulty:
                e = self._entries.get(name)
                if e is None or name in done:
                    continue
                if name in faults:
                    dv = PublishedValue(_NULL, SENSOR_FAULT, src, srv)
                else:
                    dv = PublishedValue(ua.Variant(snap[name], e.vtype), GOOD, src, srv)
                await self._store(e, dv)
                n += 1
            self._prev_faults = faults
        self._prev = snap
        self.published += n
        return n

    async def _store(self, e: _Entry, dv: ua.DataValue) -> None:
        for av in e.attvals:
            callbacks = compat.store_value(av, dv)
            if callbacks:
                for handle, cb in list(callbacks.items()):
                    try:
                        await cb(handle, dv)
                    except Exception:  # one broken monitored item must not stop publishing
                        log.exception("OPC UA: data-change callback of %s failed", e.name)
        if e.history is not None and self.history is not None:
            self.history.record(e.history, dv)
