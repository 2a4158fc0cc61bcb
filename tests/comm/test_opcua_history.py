"""The SQLite history storage and the publisher, without a server or network."""

from __future__ import annotations

import asyncio
import sqlite3
from datetime import UTC, datetime, timedelta
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from asyncua import ua

from plc_runtime.comm.opcua.history import PlcHistory
from plc_runtime.comm.opcua.publish import Publisher
from plc_runtime.project.loader import loads
from plc_runtime.scan.engine import ScanEngine

T0 = datetime(2026, 1, 1, tzinfo=UTC)
NODE = ua.NodeId("area.flow", 2)


def dv(value: float, seconds: float, status: int = 0) -> ua.DataValue:
    t = T0 + timedelta(seconds=seconds)
    return ua.DataValue(ua.Variant(value, ua.VariantType.Double), ua.StatusCode(status), t, t)


def run(coro: Any) -> Any:
    return asyncio.run(coro)


async def _filled(path: Path, period_s: float = 3600.0) -> PlcHistory:
    h = PlcHistory(path, timedelta(seconds=period_s), flush_interval_s=3600)
    await h.init()
    await h.new_historized_node(NODE, h.period)
    for i in range(10):
        h.record(NODE, dv(float(i), i * 0.5))
    return h


def test_read_raw_in_time_order(tmp_path: Path) -> None:
    async def go() -> None:
        h = await _filled(tmp_path / "h.sqlite3")
        got, cont = await h.read_node_history(
            NODE, T0 + timedelta(seconds=1), T0 + timedelta(seconds=3), 0
        )
        assert [d.Value.Value for d in got] == [2.0, 3.0, 4.0, 5.0, 6.0]
        assert [d.SourceTimestamp for d in got] == [
            T0 + timedelta(seconds=s) for s in (1, 1.5, 2, 2.5, 3)
        ]
        assert cont is None
        # no start time: newest first (as asyncua's storage does); a count limits the answer
        got, _ = await h.read_node_history(NODE, None, None, 3)
        assert [d.Value.Value for d in got] == [9.0, 8.0, 7.0]
        # start after end: newest first between them
        got, _ = await h.read_node_history(NODE, T0 + timedelta(seconds=1), T0, 0)
        assert [d.Value.Value for d in got] == [2.0, 1.0, 0.0]
        await h.stop()

    run(go())


def test_values_are_in_asyncua_table_layout_after_stop(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite3"

    async def go() -> None:
        h = await _filled(path)
        await h.stop()

    run(go())
    with sqlite3.connect(path) as db:
        rows = db.execute('SELECT Value, VariantType, StatusCode FROM "2_area.flow" ORDER BY _Id')
        assert [r for r in rows] == [(str(float(i)), "Double", 0) for i in range(10)]


def test_history_survives_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "h.sqlite3"

    async def first() -> None:
        h = await _filled(path)
        await h.stop()

    async def second() -> list[float]:
        h = PlcHistory(path, timedelta(hours=1))
        await h.init()
        await h.new_historized_node(NODE, h.period)  # the table exists: kept
        got, _ = await h.read_node_history(NODE, T0, T0 + timedelta(hours=1), 0)
        await h.stop()
        return [d.Value.Value for d in got]

    run(first())
    assert run(second()) == [float(i) for i in range(10)]


def test_old_values_are_dropped_relative_to_the_newest(tmp_path: Path) -> None:
    async def go() -> list[float]:
        h = await _filled(tmp_path / "h.sqlite3", period_s=2.0)  # newest at 4.5 s
        got, _ = await h.read_node_history(NODE, T0, T0 + timedelta(hours=1), 0)
        await h.stop()
        return [d.Value.Value for d in got]

    assert run(go()) == [5.0, 6.0, 7.0, 8.0, 9.0]  # sources at 2.5 .. 4.5 s


def test_continuation_when_the_answer_is_too_long(tmp_path: Path) -> None:
    async def go() -> None:
        h = await _filled(tmp_path / "h.sqlite3")
        h.max_history_data_response_size = 4
        got, cont = await h.read_node_history(NODE, T0, T0 + timedelta(hours=1), 0)
        assert [d.Value.Value for d in got] == [0.0, 1.0, 2.0, 3.0]
        assert cont == T0 + timedelta(seconds=2)  # where the next read starts
        await h.stop()

    run(go())


def test_alias_and_unknown_nodes(tmp_path: Path) -> None:
    async def go() -> None:
        h = await _filled(tmp_path / "h.sqlite3")
        pin = ua.NodeId("/PLC/Programs/p/pid/Input", 2)
        h.alias(pin, NODE)
        got, _ = await h.read_node_history(pin, T0, T0 + timedelta(hours=1), 2)
        assert [d.Value.Value for d in got] == [0.0, 1.0]
        assert await h.read_node_history(ua.NodeId("other", 2), None, None, 0) == ([], None)
        await h.stop()

    run(go())


# --- the publisher ------------------------------------------------------------------------

PUB = """
tasks: [{name: main, interval_ms: 10}]
tags:
  - {name: a, type: REAL, access: readwrite}
  - {name: b, type: BOOL, access: readwrite}
  - {name: c, type: DINT, access: readwrite}
"""


class _Attr:
    def __init__(self) -> None:
        self.value: ua.DataValue | None = None
        self.seen: list[ua.DataValue] = []

        async def cb(_handle: int, value: ua.DataValue) -> None:
            self.seen.append(value)

        self.datachange_callbacks = {1: cb}


def test_publisher_sends_only_changes_with_scan_timestamps() -> None:
    cfg = loads(PUB)
    engine = ScanEngine(cfg, retain=False)
    engine.start()
    nodes = {t.name: [ua.NodeId(t.name, 2)] for t in cfg.tags}
    attrs = {n[0]: _Attr() for n in nodes.values()}
    aspace = {
        nid: SimpleNamespace(attributes={ua.AttributeIds.Value: a}) for nid, a in attrs.items()
    }
    pub = Publisher(aspace, engine.layout, nodes)

    async def go() -> None:
        first = engine.snapshot()
        assert await pub.publish(first) == len(cfg.tags)  # everything, once
        assert await pub.publish(first) == 0  # the same snapshot again: nothing
        engine.submit({"a": 1.25, "b": True})
        engine.step()
        snap = engine.snapshot()
        changed = {n for n in snap if snap[n] != first[n]}
        assert {"a", "b"} <= changed
        assert await pub.publish(snap) == len(changed)
        wall = datetime.fromtimestamp(snap.wall_time, UTC)
        for name, want in (("a", 1.25), ("b", True)):
            got = attrs[ua.NodeId(name, 2)].value
            assert got is not None and got.Value.Value == want
            assert got.SourceTimestamp == wall and got.StatusCode.is_good()
        assert len(attrs[ua.NodeId("c", 2)].seen) == 1  # unchanged since the first publish
        assert attrs[ua.NodeId("a", 2)].seen[-1].Value.VariantType == ua.VariantType.Float

    run(go())
