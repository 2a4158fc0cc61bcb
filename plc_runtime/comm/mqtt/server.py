"""The Sparkplug B edge node's connection to an MQTT broker (paho-mqtt 2.x): the only I/O.

* **Will**: the NDEATH (with this connection's bdSeq) is registered with the broker as the
  connection's will (QoS 1, not retained), so a runtime that dies is announced by the
  broker. Before paho reconnects, the session steps bdSeq and the will is replaced.
* **Births**: on every connect, NBIRTH then DBIRTH with every user tag of the last snapshot.
* **Data**: every ``publish_period_ms`` the comm loop takes ``gateway.snapshot()`` and sends a
  DDATA of what moved past its deadband (nothing when nothing did).
* **Commands**: NCMD ``Node Control/Rebirth`` (true) sends the births again (seq from 0, the
  same bdSeq). A DCMD is decoded into tag writes, which go through the acknowledged write
  door (``comm.ack.WriteDoor``) when ``comm.mqtt.accept_commands`` allows them; a refused or
  malformed DCMD is logged and counted (``stats['commands_refused']``) and changes nothing.
  Sparkplug has no reply to a command: the result shows in the next DDATA.
* **Clean stop**: the node publishes its NDEATH itself, then disconnects.

paho runs its own network thread; the session state is touched under one lock from it (the
will on disconnect) and from the comm event loop (births, data, commands), which never waits
on the network.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import logging
import os
import threading
import time
from typing import Any

import paho.mqtt.client as mqtt

from ...image.tags import Snapshot, WriteRejected
from ...project.loader import PlcConfig
from .. import Gateway
from ..ack import WriteDoor
from .session import CommandError, Session

__all__ = ["MqttServer"]

log = logging.getLogger("plc_runtime.comm.mqtt")

KEEPALIVE_S = 10
BDSEQ_FILE = "mqtt-bdseq"  # in project.data_dir: the last bdSeq used, across restarts
STOP_FLUSH_S = 2.0


class MqttServer:
    """The ``comm.mqtt`` comm server: ``await start()``, ``await stop()``.

    ``connected`` is set while the broker has accepted the connection and the births of it
    are sent; ``stats`` counts births, ddata, commands and commands_refused.
    """

    name = "mqtt"

    def __init__(self, config: PlcConfig, gateway: Gateway) -> None:
        s = self.settings = config.mqtt
        self.gateway = gateway
        self.door = WriteDoor(gateway, config.write_timeout_ms / 1000.0)
        self.session = Session(
            config.user_tags,
            group_id=s.group_id,
            edge_node_id=s.edge_node_id or config.project.name,
            device_id=s.device_id,
            deadband=dict(s.tag_deadband),
            default_deadband=s.deadband,
        )
        self.stats: collections.Counter[str] = collections.Counter()
        self.connected = asyncio.Event()
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._client: mqtt.Client | None = None
        self._last_cycle = -1
        self._bdseq_path = config.project.data_dir / BDSEQ_FILE

    # --- lifecycle ---

    async def start(self) -> None:
        s = self.settings
        self._loop = asyncio.get_running_loop()
        self.session.bd_seq = (self._read_bdseq() + 1) % 256
        self._save_bdseq()
        password = None
        if s.password_env:
            password = os.environ.get(s.password_env)
            if password is None:
                raise RuntimeError(
                    f"comm.mqtt.password_env names {s.password_env}, which is not set"
                )
        client = mqtt.Client(
            mqtt.CallbackAPIVersion.VERSION2,
            client_id=f"{self.session.group_id}.{self.session.edge_node_id}",
            clean_session=True,  # Sparkplug 3.0 on MQTT 3.1.1
            protocol=mqtt.MQTTv311,
        )
        if s.username:
            client.username_pw_set(s.username, password)
        client.will_set(self.session.topic("NDEATH"), self.session.ndeath(), qos=1)
        client.reconnect_delay_set(1, 10)
        client.on_connect = self._on_connect
        client.on_disconnect = self._on_disconnect
        client.on_message = self._on_message
        host, port = s.host_port
        client.connect_async(host, port, keepalive=KEEPALIVE_S)
        client.loop_start()
        self._client = client
        self._task = self._loop.create_task(self._publish_loop(), name="mqtt-ddata")
        log.info("MQTT: Sparkplug B edge node %s/%s/%s, broker %s:%d, %d tags",
                 self.session.group_id, self.session.edge_node_id, self.session.device_id,
                 host, port, len(self.session.metrics))

    async def stop(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        client, self._client = self._client, None
        if client is None:
            return
        if self.connected.is_set():
            with self._lock:
                info = client.publish(self.session.topic("NDEATH"), self.session.ndeath(), qos=1)
            await asyncio.to_thread(info.wait_for_publish, STOP_FLUSH_S)
        client.disconnect()
        await asyncio.to_thread(client.loop_stop)
        self.connected.clear()
        log.info("MQTT edge node stopped")

    # --- bdSeq across restarts: a restarted node (a comm process the supervisor restarts)
    # takes the next number, so a host never confuses the old connection's NDEATH with the
    # new one's ---

    def _read_bdseq(self) -> int:
        try:
            return int(self._bdseq_path.read_text().strip()) % 256
        except FileNotFoundError:
            return -1
        except (OSError, ValueError) as exc:
            log.warning("MQTT: cannot read %s (%s); bdSeq starts at 0", self._bdseq_path, exc)
            return -1

    def _save_bdseq(self) -> None:
        try:
            self._bdseq_path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self._bdseq_path.with_suffix(".tmp")
            tmp.write_text(f"{self.session.bd_seq}\n")
            os.replace(tmp, self._bdseq_path)
        except OSError as exc:
            log.warning("MQTT: cannot save bdSeq to %s: %s", self._bdseq_path, exc)

    # --- paho's thread ---

    def _on_connect(
        self, client: mqtt.Client, _u: Any, _flags: Any, reason: Any, _p: Any
    ) -> None:
        if reason.is_failure:
            log.warning("MQTT: the broker refused the connection: %s", reason)
            return
        client.subscribe([(self.session.topic("NCMD"), 0), (self.session.topic("DCMD"), 0)])
        assert self._loop is not None
        self._loop.call_soon_threadsafe(self._births, "connect")

    def _on_disconnect(
        self, client: mqtt.Client, _u: Any, _flags: Any, reason: Any, _p: Any
    ) -> None:
        with self._lock:
            self.session.new_connection()  # the next connection's bdSeq, and its will
            client.will_set(self.session.topic("NDEATH"), self.session.ndeath(), qos=1)
            self._save_bdseq()
        if self._loop is not None and not self._loop.is_closed():
            self._loop.call_soon_threadsafe(self.connected.clear)
        if self._client is not None:  # not our own stop
            log.warning("MQTT: disconnected from the broker (%s); reconnecting", reason)

    def _on_message(self, _c: mqtt.Client, _u: Any, msg: mqtt.MQTTMessage) -> None:
        assert self._loop is not None
        if msg.topic == self.session.topic("NCMD"):
            self._loop.call_soon_threadsafe(self._ncmd, bytes(msg.payload))
        elif msg.topic == self.session.topic("DCMD"):
            asyncio.run_coroutine_threadsafe(self._dcmd(bytes(msg.payload)), self._loop)

    # --- the comm loop ---

    def _values(self, snap: Snapshot) -> dict[str, bool | int | float]:
        return {m.name: snap[m.name] for m in self.session.metrics}

    @staticmethod
    def _ts_ms(snap: Snapshot) -> int:
        return int((snap.wall_time or time.time()) * 1000)

    def _births(self, why: str) -> None:
        client = self._client
        if client is None:
            return
        snap = self.gateway.snapshot()
        with self._lock:
            for topic, payload in self.session.births(self._values(snap), self._ts_ms(snap)):
                client.publish(topic, payload, qos=0)
            self._last_cycle = snap.cycle
        self.stats["births"] += 1
        self.connected.set()
        log.info("MQTT: NBIRTH/DBIRTH sent (%s), bdSeq %d", why, self.session.bd_seq)

    async def _publish_loop(self) -> None:
        period = self.settings.publish_period_ms / 1000.0
        while True:
            await asyncio.sleep(period)
            client = self._client
            if client is None or not self.connected.is_set():
                continue
            snap = self.gateway.snapshot()
            if snap.cycle == self._last_cycle:
                continue
            with self._lock:
                if not self.session.born:
                    continue
                msg = self.session.ddata(self._values(snap), self._ts_ms(snap))
                self._last_cycle = snap.cycle
                if msg is not None:
                    client.publish(msg[0], msg[1], qos=0)
                    self.stats["ddata"] += 1

    def _ncmd(self, raw: bytes) -> None:
        try:
            rebirth = self.session.ncmd_rebirth(raw)
        except CommandError as exc:
            self.stats["commands_refused"] += 1
            log.warning("MQTT: NCMD refused: %s", exc)
            return
        if rebirth:
            self._births("rebirth requested")

    async def _dcmd(self, raw: bytes) -> None:
        try:
            writes = self.session.dcmd_writes(raw)
            self._check_allowed([name for name, _v in writes])
            await self.door.write(writes, source="mqtt")
        except (CommandError, WriteRejected) as exc:
            self.stats["commands_refused"] += 1
            log.warning("MQTT: DCMD refused, nothing written: %s", exc)
            return
        self.stats["commands"] += 1
        log.info("MQTT: DCMD written: %s", ", ".join(f"{n}={v!r}" for n, v in writes))

    def _check_allowed(self, names: list[str]) -> None:
        accept = self.settings.accept_commands
        if accept is False:
            raise CommandError("comm.mqtt.accept_commands is false: no writes over MQTT")
        if accept is not True:
            refused = [n for n in names if n not in accept]
            if refused:
                raise CommandError(
                    f"not in comm.mqtt.accept_commands: {', '.join(refused)}"
                )
