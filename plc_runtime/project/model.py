"""The frozen objects a project file is loaded into, and the error that refuses one."""

from __future__ import annotations

import urllib.parse
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

from ..image.tagspec import TagSpec
from ..io import IODriver
from ..program.api import Program

Where = tuple[str, int, int]  # file, line, column


class ConfigIssue(NamedTuple):
    file: str
    line: int
    col: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.message}"


class ConfigError(ValueError):
    """The project file is refused. ``issues`` holds every problem found."""

    def __init__(self, issues: Iterable[ConfigIssue]) -> None:
        self.issues = sorted(issues, key=lambda i: (i.file, i.line, i.col))
        super().__init__("\n".join(str(i) for i in self.issues))


@dataclass(frozen=True)
class TaskSpec:
    name: str
    interval_ms: float
    programs: tuple[str, ...]
    watchdog_ms: float
    overrun: str  # skip | catch_up
    priority: int
    where: Where

    @property
    def interval_ns(self) -> int:
        return round(self.interval_ms * 1_000_000)


@dataclass(frozen=True)
class ProgramSpec:
    name: str
    ref: str
    cls: type[Program]
    params: Any
    where: Where


@dataclass(frozen=True)
class IoSpec:
    driver: str
    cls: type[IODriver]
    params: Any
    where: Where


@dataclass(frozen=True)
class ModbusSettings:
    enabled: bool = True
    host: str = "127.0.0.1"
    port: int = 5020
    unit_id: int = 1
    word_order: str = "big"
    max_connections: int = 16
    idle_timeout_s: float = 60.0
    read_only: bool = False
    holding_mirror: bool = False


@dataclass(frozen=True)
class UserSpec:
    name: str
    role: str
    password_hash: str


@dataclass(frozen=True)
class OpcuaSettings:
    enabled: bool = True
    endpoint: str = "opc.tcp://127.0.0.1:4840/plc"
    namespace: str = "urn:plc-runtime"
    security: tuple[str, ...] = ("none",)
    certificate: Path | None = None
    private_key: Path | None = None
    trusted_clients: Path | None = None  # folder of trusted client certificates
    anonymous: str = "read"
    users: tuple[UserSpec, ...] = ()
    history_period_s: float = 3600.0


@dataclass(frozen=True)
class MqttSettings:
    """``comm.mqtt``: a Sparkplug B 3.0 edge node publishing to a broker (off by default)."""

    enabled: bool = False
    broker: str = "mqtt://127.0.0.1:1883"
    username: str = ""
    password_env: str = ""  # the name of an environment variable holding the password
    group_id: str = "plc-runtime"
    edge_node_id: str = ""  # "" until loaded: the project name
    device_id: str = "plc"
    publish_period_ms: float = 100.0
    deadband: float = 0.0  # for every tag not listed in tag_deadband
    tag_deadband: tuple[tuple[str, float], ...] = ()
    accept_commands: bool | tuple[str, ...] = False  # DCMD writes: none, all readwrite, these

    @property
    def host_port(self) -> tuple[str, int]:
        url = urllib.parse.urlparse(self.broker)
        return url.hostname or "127.0.0.1", url.port or 1883


@dataclass(frozen=True)
class WebSettings:
    """``comm.web``: the operator web HMI (users and roles are ``comm.opcua``'s)."""

    enabled: bool = True
    host: str = "127.0.0.1"
    port: int = 8080
    certificate: Path | None = None  # TLS (HTTPS) when both are given
    private_key: Path | None = None


@dataclass(frozen=True)
class ProjectSettings:
    name: str = "plc"
    description: str = ""
    data_dir: Path = Path(".plc-data")
    retain_interval_ms: int = 1000
    modbus_register_base: int = 9000
    modbus_coil_base: int = 9000


@dataclass(frozen=True)
class InstanceSpec:
    """A function-block instance shown to clients: its pins are tags."""

    name: str
    type: str
    program: str
    description: str
    pins: tuple[tuple[str, str], ...]  # (pin, tag name), in file order
    where: Where

    def pin(self, name: str) -> str | None:
        return dict(self.pins).get(name)


@dataclass(frozen=True)
class PlcConfig:
    path: Path
    project: ProjectSettings
    io: IoSpec
    tasks: tuple[TaskSpec, ...]
    programs: tuple[ProgramSpec, ...]
    modbus: ModbusSettings
    opcua: OpcuaSettings
    tags: tuple[TagSpec, ...]  # user tags first, then the system tags
    instances: tuple[InstanceSpec, ...] = ()
    mqtt: MqttSettings = MqttSettings()
    # how long a client write waits for the engine to latch it before it is refused
    write_timeout_ms: float = 500.0
    web: WebSettings = field(default_factory=WebSettings)
    tag_where: dict[str, Where] = field(default_factory=dict, compare=False, repr=False)

    @property
    def user_tags(self) -> tuple[TagSpec, ...]:
        return tuple(t for t in self.tags if not t.system)

    def tag(self, name: str) -> TagSpec:
        for t in self.tags:
            if t.name == name:
                return t
        raise KeyError(name)

    def program(self, name: str) -> ProgramSpec:
        for p in self.programs:
            if p.name == name:
                return p
        raise KeyError(name)


def with_overrides(
    cfg: PlcConfig,
    *,
    data_dir: Path | None = None,
    modbus_port: int | None = None,
    opcua_port: int | None = None,
    modbus_enabled: bool | None = None,
    opcua_enabled: bool | None = None,
    host: str | None = None,
    mqtt_broker: str | None = None,
    web_port: int | None = None,
    web_enabled: bool | None = None,
) -> PlcConfig:
    """A copy of ``cfg`` with command-line overrides applied (they are validated here too)."""
    project = cfg.project if data_dir is None else replace(cfg.project, data_dir=Path(data_dir))
    modbus = cfg.modbus
    if modbus_port is not None:
        if not 0 <= modbus_port <= 65535:
            raise ValueError(f"Modbus port {modbus_port} is not in 0..65535")
        modbus = replace(modbus, port=modbus_port)
    if modbus_enabled is not None:
        modbus = replace(modbus, enabled=modbus_enabled)
    opcua = cfg.opcua
    if opcua_port is not None:
        if not 0 <= opcua_port <= 65535:
            raise ValueError(f"OPC UA port {opcua_port} is not in 0..65535")
        url = urllib.parse.urlparse(opcua.endpoint)
        netloc = f"{url.hostname}:{opcua_port}"
        opcua = replace(opcua, endpoint=urllib.parse.urlunparse(url._replace(netloc=netloc)))
    if opcua_enabled is not None:
        opcua = replace(opcua, enabled=opcua_enabled)
    web = cfg.web
    if web_port is not None:
        if not 0 <= web_port <= 65535:
            raise ValueError(f"web HMI port {web_port} is not in 0..65535")
        web = replace(web, port=web_port)
    if web_enabled is not None:
        web = replace(web, enabled=web_enabled)
    if host is not None:  # every server listens there (e.g. 0.0.0.0 inside a container)
        modbus = replace(modbus, host=host)
        web = replace(web, host=host)
        url = urllib.parse.urlparse(opcua.endpoint)
        netloc = f"{host}:{url.port}" if url.port else host
        opcua = replace(opcua, endpoint=urllib.parse.urlunparse(url._replace(netloc=netloc)))
    mqtt = cfg.mqtt
    if mqtt_broker is not None:  # also turns the edge node on
        if not broker_url_ok(mqtt_broker):
            raise ValueError(f"'{mqtt_broker}' is not an MQTT broker URL; write mqtt://HOST:PORT")
        mqtt = replace(mqtt, broker=mqtt_broker, enabled=True)
    return replace(cfg, project=project, modbus=modbus, opcua=opcua, web=web, mqtt=mqtt)


def broker_url_ok(url: str) -> bool:
    """``mqtt://HOST:PORT`` (mqtts:// is not supported yet)."""
    try:
        u = urllib.parse.urlparse(url)
        return (u.scheme == "mqtt" and bool(u.hostname) and u.port is not None
                and not u.path.strip("/"))
    except ValueError:
        return False
