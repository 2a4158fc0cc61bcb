"""The Sparkplug B edge node against a real Mosquitto on 127.0.0.1, watched by a paho
subscriber on spBv1.0/# and decoded by pysparkplug (not by the code under test)."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass
from pathlib import Path

import pysparkplug as psp
import pytest
from mqtt_support import Broker, Subscriber, mosquitto
from pysparkplug import _protobuf as pspb

from plc_runtime.comm.mqtt.server import MqttServer
from plc_runtime.project.loader import PlcConfig, loads, with_overrides
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

GROUP, EDGE, DEVICE = "farm", "robot1", "plc"
TOPIC = f"spBv1.0/{GROUP}/{{}}/{EDGE}"


def project(accept: str = "true", period_ms: int = 20) -> str:
    return f"""
project: {{name: {EDGE}}}
io: {{driver: none}}
tasks: [{{name: main, interval_ms: 10}}]
comm:
  modbus: {{enabled: false}}
  opcua: {{enabled: false}}
  web: {{enabled: false}}
  mqtt:
    enabled: true
    group_id: {GROUP}
    device_id: {DEVICE}
    publish_period_ms: {period_ms}
    deadband: {{spray.flow: 0.5}}
    accept_commands: {accept}
tags:
  - {{name: spray.flow, type: REAL, unit: L/min, range: [0, 120]}}
  - {{name: spray.flow_sp, type: REAL, unit: L/min, range: [0, 100], access: readwrite}}
  - {{name: pump.on, type: BOOL, access: readwrite}}
  - {{name: count, type: INT}}
"""


@pytest.fixture
def broker(tmp_path: Path) -> Iterator[Broker]:
    with mosquitto(tmp_path) as b:
        yield b


@pytest.fixture
def sub(broker: Broker) -> Iterator[Subscriber]:
    s = Subscriber(broker.port)
    yield s
    s.close()


@dataclass
class Node:
    engine: ScanEngine
    server: MqttServer
    birth: psp.DBirth

    def force(self, name: str, value: bool | int | float) -> None:
        self.engine.image.set(name, self.engine.layout.specs[name].check(value))


def config(broker: Broker, tmp: Path, **kw: str) -> PlcConfig:
    cfg = loads(project(**kw), base_dir=tmp)  # type: ignore[arg-type]
    return with_overrides(cfg, data_dir=tmp / "data", mqtt_broker=broker.url)


@contextlib.asynccontextmanager
async def node(broker: Broker, sub: Subscriber, tmp: Path, **kw: str) -> AsyncIterator[Node]:
    cfg = config(broker, tmp, **kw)
    engine = ScanEngine(cfg, VirtualClock(), retain=False)
    engine.start()
    engine.step()

    async def scans() -> None:  # the engine keeps scanning (virtual time) while the test runs
        while True:
            engine.step()
            await asyncio.sleep(0.005)

    stepper = asyncio.create_task(scans())
    server = MqttServer(cfg, engine)
    await server.start()
    try:
        await asyncio.wait_for(server.connected.wait(), 10)
        _t, raw = await asyncio.to_thread(sub.get, "DBIRTH")
        yield Node(engine, server, psp.DBirth.decode(raw))
    finally:
        stepper.cancel()
        await server.stop()
        engine.close()


async def test_births_and_ddata_on_change(broker: Broker, sub: Subscriber, tmp_path: Path) -> None:
    async with node(broker, sub, tmp_path) as n:
        birth = n.birth
        assert birth.seq == 1
        assert {m.name: (m.datatype, m.value) for m in birth.metrics} == {
            "spray.flow": (psp.DataType.FLOAT, 0.0),
            "spray.flow_sp": (psp.DataType.FLOAT, 0.0),
            "pump.on": (psp.DataType.BOOLEAN, False),
            "count": (psp.DataType.INT16, 0),
        }
        # nothing changes: no DDATA
        await asyncio.to_thread(sub.none_of, "DDATA", 0.3)
        n.force("spray.flow", 0.4)  # within the deadband
        await asyncio.to_thread(sub.none_of, "DDATA", 0.3)
        n.force("spray.flow", 0.75)
        n.force("count", -5)
        topic, raw = await asyncio.to_thread(sub.get, "DDATA")
        assert topic == TOPIC.format("DDATA") + f"/{DEVICE}"
        d1 = psp.DData.decode(raw, birth=birth)
        assert {m.name: m.value for m in d1.metrics} == {"spray.flow": 0.75, "count": -5}
        pb = pspb.Payload.FromString(raw)  # aliases only, no names
        assert sorted(m.alias for m in pb.metrics) == [1, 4] and not any(m.name for m in pb.metrics)
        n.force("pump.on", True)
        _t, raw = await asyncio.to_thread(sub.get, "DDATA")
        d2 = psp.DData.decode(raw, birth=birth)
        assert {m.name: m.value for m in d2.metrics} == {"pump.on": True}
        assert d2.seq == (d1.seq + 1) % 256 == 3


async def test_nbirth_has_bdseq_and_rebirth_control(broker: Broker, sub: Subscriber,
                                                   tmp_path: Path) -> None:
    async with node(broker, sub, tmp_path) as n:
        sub.messages.queue.clear()
        cmd = psp.NCmd(timestamp=1, metrics=(psp.Metric(1, "Node Control/Rebirth",
                                                        psp.DataType.BOOLEAN, True),))
        await asyncio.to_thread(sub.publish, TOPIC.format("NCMD"), cmd.encode(include_dtypes=True))
        topic, raw = await asyncio.to_thread(sub.get, "NBIRTH")
        assert topic == TOPIC.format("NBIRTH")
        nb = psp.NBirth.decode(raw)
        assert nb.seq == 0
        names = {m.name: m.value for m in nb.metrics}
        assert names["bdSeq"] == n.server.session.bd_seq == 0
        assert names["Node Control/Rebirth"] is False
        _t, raw = await asyncio.to_thread(sub.get, "DBIRTH")
        assert psp.DBirth.decode(raw).seq == 1
        assert n.server.stats["births"] == 2


def dcmd(*metrics: psp.Metric) -> bytes:
    return bytes(psp.DCmd(timestamp=1, metrics=metrics).encode(include_dtypes=True))


async def test_dcmd_write_accepted_and_refused(broker: Broker, sub: Subscriber,
                                               tmp_path: Path) -> None:
    async with node(broker, sub, tmp_path) as n:
        topic = TOPIC.format("DCMD") + f"/{DEVICE}"
        good = dcmd(psp.Metric(1, "spray.flow_sp", psp.DataType.FLOAT, 42.5))
        await asyncio.to_thread(sub.publish, topic, good)
        _t, raw = await asyncio.to_thread(sub.get, "DDATA")
        assert {m.name: m.value for m in psp.DData.decode(raw, birth=n.birth).metrics} == {
            "spray.flow_sp": 42.5}
        assert n.engine.snapshot()["spray.flow_sp"] == 42.5
        assert n.server.stats["commands"] == 1
        refused = [
            dcmd(psp.Metric(1, "spray.flow", psp.DataType.FLOAT, 5.0)),  # read-only
            dcmd(psp.Metric(1, "spray.flow_sp", psp.DataType.FLOAT, 150.0)),  # out of range
            b"\x12\x07garbage",  # not a payload
            # one bad metric refuses the whole command
            dcmd(psp.Metric(1, "pump.on", psp.DataType.BOOLEAN, True),
                 psp.Metric(1, "spray.flow_sp", psp.DataType.FLOAT, -1.0)),
        ]
        for raw_cmd in refused:
            await asyncio.to_thread(sub.publish, topic, raw_cmd)
        for _ in range(200):
            if n.server.stats["commands_refused"] == len(refused):
                break
            await asyncio.sleep(0.02)
        assert n.server.stats["commands_refused"] == len(refused)
        await asyncio.to_thread(sub.none_of, "DDATA", 0.3)  # nothing changed
        snap = n.engine.snapshot()
        assert (snap["spray.flow"], snap["spray.flow_sp"], snap["pump.on"]) == (0.0, 42.5, False)
        assert n.server.connected.is_set()  # the node stays up


async def test_dcmd_refused_when_commands_are_off(broker: Broker, sub: Subscriber,
                                                  tmp_path: Path) -> None:
    async with node(broker, sub, tmp_path, accept="false") as n:
        cmd = dcmd(psp.Metric(1, "spray.flow_sp", psp.DataType.FLOAT, 42.5))
        await asyncio.to_thread(sub.publish, TOPIC.format("DCMD") + f"/{DEVICE}", cmd)
        for _ in range(200):
            if n.server.stats["commands_refused"]:
                break
            await asyncio.sleep(0.02)
        assert n.server.stats["commands_refused"] == 1
        assert n.engine.snapshot()["spray.flow_sp"] == 0.0


def test_sigkill_of_the_runtime_delivers_the_ndeath_will(broker: Broker, sub: Subscriber,
                                                         tmp_path: Path) -> None:
    (tmp_path / "p.yaml").write_text(project())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(tmp_path / "p.yaml"),
         "--in-process", "--mqtt-broker", broker.url, "--data-dir", str(tmp_path / "d"),
         "--duration", "60"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        _t, raw = sub.get("NBIRTH", 30)
        bd_seq = {m.name: m.value for m in psp.NBirth.decode(raw).metrics}["bdSeq"]
        sub.get("DBIRTH")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        topic, raw = sub.get("NDEATH", 10)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
    assert topic == TOPIC.format("NDEATH")
    death = psp.NDeath.decode(raw)
    assert death.bd_seq_metric.name == "bdSeq" and death.bd_seq_metric.value == bd_seq


def test_split_mode_comm_process_killed_and_restarted(broker: Broker, sub: Subscriber,
                                                      tmp_path: Path) -> None:
    """The default mode (engine and comm in separate processes): SIGKILL of the comm
    process brings the broker's NDEATH; the supervisor restarts it and the new connection
    is born with the next bdSeq (kept in data_dir), so the old NDEATH cannot be taken for
    the new session's."""
    (tmp_path / "p.yaml").write_text(project())
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    err = (tmp_path / "err.log").open("wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "plc_runtime.cli", "run", "--config", str(tmp_path / "p.yaml"),
         "--mqtt-broker", broker.url, "--data-dir", str(tmp_path / "d"), "--duration", "60"],
        env=env, stdout=subprocess.DEVNULL, stderr=err,
    )
    try:
        _t, raw = sub.get("NBIRTH", 30)
        first = {m.name: m.value for m in psp.NBirth.decode(raw).metrics}["bdSeq"]
        found = None
        end = time.monotonic() + 30  # the log line may follow the NBIRTH by a moment
        while found is None and time.monotonic() < end:
            found = re.search(r"comm process (\d+) ready", (tmp_path / "err.log").read_text())
            if found is None:
                time.sleep(0.05)
        assert found, (tmp_path / "err.log").read_text()
        os.kill(int(found.group(1)), signal.SIGKILL)
        _t, raw = sub.get("NDEATH", 10)
        assert psp.NDeath.decode(raw).bd_seq_metric.value == first
        _t, raw = sub.get("NBIRTH", 30)
        second = {m.name: m.value for m in psp.NBirth.decode(raw).metrics}["bdSeq"]
        assert second == (first + 1) % 256
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
        _t, raw = sub.get("NDEATH", 10)  # a clean stop sends it itself
        assert psp.NDeath.decode(raw).bd_seq_metric.value == second
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(10)
        err.close()


async def test_broker_outage_reconnects_with_the_next_bdseq(broker: Broker, sub: Subscriber,
                                                            tmp_path: Path) -> None:
    async with node(broker, sub, tmp_path) as n:
        assert n.server.session.bd_seq == 0
        sub.close()
        broker.kill()
        for _ in range(500):
            if not n.server.connected.is_set():
                break
            await asyncio.sleep(0.01)
        assert not n.server.connected.is_set()
        n.force("spray.flow", 50.0)  # changes while the broker is away
        await asyncio.sleep(0.2)
        broker.start_again()
        sub2 = await asyncio.to_thread(Subscriber, broker.port)
        try:
            if n.server.connected.is_set():  # the node was back before sub2 subscribed
                cmd = psp.NCmd(timestamp=1, metrics=(psp.Metric(1, "Node Control/Rebirth",
                                                                psp.DataType.BOOLEAN, True),))
                await asyncio.to_thread(sub2.publish, TOPIC.format("NCMD"),
                                        cmd.encode(include_dtypes=True))
            _t, raw = await asyncio.to_thread(sub2.get, "NBIRTH", 30)
            assert {m.name: m.value for m in psp.NBirth.decode(raw).metrics}["bdSeq"] == 1
            _t, raw = await asyncio.to_thread(sub2.get, "DBIRTH")
            birth = psp.DBirth.decode(raw)
            assert {m.name: m.value for m in birth.metrics}["spray.flow"] == 50.0
            n.force("count", 3)  # live data resumes
            _t, raw = await asyncio.to_thread(sub2.get, "DDATA")
            assert {m.name: m.value for m in psp.DData.decode(raw, birth=birth).metrics} == {
                "count": 3}
        finally:
            sub2.close()
