"""The SQLite history storage and the publisher, without a server or network."""

from __future__ import annotations

import asyncio
import itertools
import sqlite3
import threading
import time
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from asyncua import ua

from plc_runtime.comm.opcua.history import PlcHistory
from plc_runtime.comm.opcua.publish import Publisher
from plc_runtime.project.loader import loads
from plc_runtime.scan.engine import ScanEngine
from tests.comm.opcua_client_worker import ClientProcess
from tests.comm.opcua_support import RunningServer, project, running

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


# --- HistoryRead through a real client (OPC UA Part 11), the client in its own process ------

EPOCH = datetime(2026, 1, 1, tzinfo=UTC)  # the VirtualClock's wall time at zero
FILL_T0 = EPOCH + timedelta(seconds=1)
FILL_N = 3000  # values of t.real_rw, 10 ms apart, from FILL_T0
PRESSURE = "ns=2;s=sensor.pressure"
SETPOINT = "ns=2;s=t.real_rw"


def _filled_value(i: int) -> float:
    return float(i) / 8.0  # exact in a Float (the tag is a REAL)


@pytest.fixture(scope="module")
def rs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningServer]:
    with running(project(tmp_path_factory.mktemp("history"))) as server:
        history = server.server.history
        assert history is not None
        node = server.server.plan.tag_nodes["t.real_rw"][0] if server.server.plan else None
        assert node is not None

        async def fill() -> None:
            for i in range(FILL_N):
                t = FILL_T0 + timedelta(milliseconds=10 * i)
                v = ua.Variant(_filled_value(i), ua.VariantType.Float)
                history.record(node, ua.DataValue(v, ua.StatusCode(0), t, t))

        server.on_loop(fill())
        yield server


@pytest.fixture(scope="module")
def client(rs: RunningServer) -> Iterator[ClientProcess]:
    proc = ClientProcess()
    proc.run("connect", rs.url)
    yield proc
    proc.close()


def _iso(t: datetime) -> str:
    return t.isoformat()


FILL_WINDOW = (_iso(FILL_T0), _iso(FILL_T0 + timedelta(seconds=60)))


def test_num_values_per_node_pages_with_continuation_points(client: ClientProcess) -> None:
    got: list[tuple[float, str]] = []
    point: str | None = None
    pages = 0
    while True:
        [(status, rows, point)] = client.run(
            "history_pages", [SETPOINT], *FILL_WINDOW, 100, [point]
        )
        assert status == "Good"
        pages += 1
        assert len(rows) == (100 if point is not None else FILL_N - 100 * (pages - 1))
        got.extend((v, ts) for v, _s, ts in rows)
        if point is None:
            break
    assert pages == FILL_N // 100
    want = [
        (_filled_value(i), _iso(FILL_T0 + timedelta(milliseconds=10 * i))) for i in range(FILL_N)
    ]
    assert got == want  # every value once, in time order: no duplicate, no gap


def test_backward_reads_page_newest_first(client: ClientProcess) -> None:
    # only endTime and numValuesPerNode: back from the end (Part 11, 6.4.3.1)
    got: list[float] = []
    point: str | None = None
    while True:
        [(status, rows, point)] = client.run(
            "history_pages", [SETPOINT], None, FILL_WINDOW[1], 700, [point]
        )
        assert status == "Good"
        got.extend(v for v, _s, _t in rows)
        if point is None:
            break
    # ... down to the first value of all: t.real_rw's initial 1.5, published at start
    assert got == [_filled_value(i) for i in reversed(range(FILL_N))] + [1.5]


def test_a_session_holds_at_most_ten_continuation_points(client: ClientProcess) -> None:
    points = []
    for _ in range(10):
        [(status, _rows, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 1)
        assert status == "Good" and point is not None
        points.append(point)
    [(status, rows, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 1)
    assert (status, rows, point) == ("BadNoContinuationPoints", [], None)
    # reading on with one frees it and hands out the next: still ten
    [(status, rows, nxt)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 1, [points[0]])
    assert status == "Good" and rows[0][0] == _filled_value(1) and nxt is not None
    released = client.run(
        "history_pages", [SETPOINT] * 10, *FILL_WINDOW, 1, [nxt, *points[1:]], True
    )
    assert [r[0] for r in released] == ["Good"] * 10
    [(status, _rows, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 1)
    assert status == "Good" and point is not None
    client.run("history_pages", [SETPOINT], *FILL_WINDOW, 1, [point], True)


def test_zero_values_per_node_still_pages_long_answers(client: ClientProcess) -> None:
    # numValuesPerNode 0 means "no maximum", but the server may answer in pieces (Part 11)
    [(status, rows, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 0)
    assert status == "Good" and point is not None and 0 < len(rows) < FILL_N
    # asyncua's own client follows the continuation points to the end
    rows = client.run("history", SETPOINT, *FILL_WINDOW, 0)
    assert [v for v, _s, _t in rows] == [_filled_value(i) for i in range(FILL_N)]


def test_release_continuation_points(client: ClientProcess) -> None:
    [(_s, first, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 100)
    assert point is not None and len(first) == 100
    released = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 100, [point], True)
    assert released == [("Good", [], None)]  # released: no values, no new point
    [(status, rows, again)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 100, [point])
    assert (status, rows, again) == ("BadContinuationPointInvalid", [], None)
    # a point nobody was given is refused too
    [(status, _r, _p)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 100, ["00" * 16])
    assert status == "BadContinuationPointInvalid"


def test_continuation_points_end_with_their_session(
    rs: RunningServer, client: ClientProcess
) -> None:
    service = rs.server.server.iserver.history_service if rs.server.server else None
    assert service is not None
    [(_s, _rows, point)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 10)
    assert point is not None
    client.run("disconnect")
    client.run("connect", rs.url)
    [(status, rows, _p)] = client.run("history_pages", [SETPOINT], *FILL_WINDOW, 10, [point])
    assert (status, rows) == ("BadContinuationPointInvalid", [])  # another session's
    assert service.sessions_holding_points() == 0


def test_no_history_and_unknown_nodes_are_refused(client: ClientProcess) -> None:
    nodes = [SETPOINT, "ns=2;s=t.bool_rw", "ns=2;s=no.such.tag", "i=2255"]
    answers = client.run("history_pages", nodes, *FILL_WINDOW, 5)
    assert [a[0] for a in answers] == [
        "Good",
        "BadHistoryOperationUnsupported",  # a tag without history: true
        "BadNodeIdUnknown",
        "BadHistoryOperationUnsupported",  # a standard node (NamespaceArray): no history
    ]
    assert [len(a[1]) for a in answers] == [5, 0, 0, 0]
    # two of startTime, endTime and numValuesPerNode must be given (Part 11, 6.4.3.1)
    [(status, _r, _p)] = client.run("history_pages", [SETPOINT], FILL_WINDOW[0], None, 0)
    assert status == "BadHistoryOperationInvalid"


def test_a_sensor_fault_and_its_end_are_stored_once(
    rs: RunningServer, client: ClientProcess
) -> None:
    rs.plant.pressure = 3.0
    rs.step(2)  # the first scan has the source time of the image published before it
    t0 = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    rs.plant.fault, rs.plant.pressure = True, 3.5  # the fault and a new (unused) value
    rs.step()
    t1 = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    rs.plant.pressure = 3.75  # still in fault: nothing new for a client to see
    rs.step()
    rs.plant.fault, rs.plant.pressure = False, 4.0  # back, with another value
    rs.step()
    t3 = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    [(status, rows, _p)] = client.run(
        "history_pages", [PRESSURE], _iso(t0), _iso(t3 + timedelta(seconds=1)), 0
    )
    assert status == "Good"
    assert rows == [
        (3.0, "Good", _iso(t0)),
        (None, "BadSensorFailure", _iso(t1)),
        (4.0, "Good", _iso(t3)),
    ]


def test_the_recorder_keeps_up_while_a_client_reads_a_long_history(
    rs: RunningServer, client: ClientProcess
) -> None:
    """While a client reads 5573 values, a 10 ms series goes on being recorded: the scan
    steps every 10 ms of real time and the server's own publish loop records sensor.pressure.

    What is checked is how long the server's event loop ran without a turn for anything
    else, in CPU time of its thread (a probe task notes ``time.thread_time()`` each turn),
    which host load does not stretch; and, as a coarse check in wall time, the gaps of the
    recorded series."""
    n_read = 5573
    node = rs.server.plan.tag_nodes["sensor.pressure"][0] if rs.server.plan else None
    history = rs.server.history
    assert node is not None and history is not None
    base = FILL_T0 + timedelta(seconds=100)  # a window of its own for the long read
    one = ua.Variant(1.0, ua.VariantType.Float)

    async def fill() -> None:
        for i in range(n_read):
            t = base + timedelta(milliseconds=i)
            history.record(node, ua.DataValue(one, ua.StatusCode(0), t, t))

    rs.on_loop(fill())
    stop = threading.Event()
    probe_stop = asyncio.Event()
    busiest = [0.0]  # s of the loop thread's CPU time between two turns of the probe

    async def probe() -> None:
        last = time.thread_time()
        while not probe_stop.is_set():
            await asyncio.sleep(0.002)
            now = time.thread_time()
            busiest[0] = max(busiest[0], now - last)
            last = now

    def stepper() -> None:
        steps = 0
        deadline = time.monotonic()
        while not stop.is_set():
            steps += 1
            rs.plant.pressure = float(steps % 1000) / 100.0 + 5.0
            rs.engine.step()
            deadline += 0.010
            time.sleep(max(0.0, deadline - time.monotonic()))

    rs.publish()
    start = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    thread = threading.Thread(target=stepper, name="stepper")
    thread.start()
    probing = asyncio.run_coroutine_threadsafe(probe(), rs.comm.loop)
    try:
        time.sleep(0.3)
        window = (_iso(base), _iso(base + timedelta(milliseconds=n_read - 1)))
        rows = client.run("history", PRESSURE, *window, 0, timeout=60)
        time.sleep(0.3)
    finally:
        stop.set()
        thread.join(10)
        rs.comm.loop.call_soon_threadsafe(probe_stop.set)
        probing.result(10)
    assert len(rows) == n_read
    rs.publish()
    end = datetime.fromtimestamp(rs.engine.snapshot().wall_time, UTC)
    series = client.run("history", PRESSURE, _iso(start), _iso(end), 0, timeout=60)
    stamps = [datetime.fromisoformat(ts) for _v, _s, ts in series]
    gaps_ms = [(b - a).total_seconds() * 1000 for a, b in itertools.pairwise(stamps)]
    # one answer of 5573 values held the loop 66-100 ms; a page of 500 takes about 10-15 ms
    assert busiest[0] < 0.040, busiest[0]
    assert len(stamps) > 50 and max(gaps_ms) < 400
