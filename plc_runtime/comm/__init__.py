"""Protocol adapters. They touch the engine through a ``Gateway`` only.

A gateway has three doors: ``snapshot()`` (the last completed scan, immutable),
``submit(writes, source=...)`` (validated as a whole; raises ``WriteRejected`` or returns a
queued ``WriteTicket`` that the engine applies at the next input latch) and ``command()``.
In-process, the ``ScanEngine`` itself is the gateway (thread-safe); when the comm servers run
in their own process, a shared-memory gateway with the same methods stands in for it (called
from the comm process's event loop).

A protocol server never answers a client from ``submit`` alone: it writes through
``ack.WriteDoor``, which waits (asynchronously) until the engine has latched the request and
published the snapshot that shows it, and refuses it, cancelled for good, when that takes
longer than ``comm.write_timeout_ms``. One door, one meaning of "acknowledged".

A comm server is a class ``Server(config, gateway)`` with ``async start()`` (returns once it
listens; raises on failure) and ``async stop()``, registered in ``SERVERS``.

Layout: one sub-package per door (``modbus/``, ``opcua/``, ``web/``: the operator HMI);
what every door shares lives here in ``comm/`` itself (``access``: roles, rights and the
login check; ``passwords``: login hashes; ``throttle``: failed-login throttling; ``ack``: the
write door and what an acknowledgement means; ``mode_command``: PID mode commands), so a new
door reuses it instead of copying it. Rule: comm imports the image and the project floors,
never the scan core or the runners: the gateway is its only way in.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterable, Mapping
from typing import Protocol

from ..image.tags import Layout, Snapshot, WriteTicket
from ..project.loader import PlcConfig
from .versions import SUPPORTED, check_libraries


class Gateway(Protocol):
    layout: Layout

    def snapshot(self) -> Snapshot: ...

    def submit(
        self,
        writes: Mapping[str, object] | Iterable[tuple[str, object]],
        *,
        source: str = "client",
        allow_read_only: bool = False,
    ) -> WriteTicket: ...

    def command(self, what: str, task: str | None = None) -> WriteTicket: ...


class CommServer(Protocol):
    name: str

    async def start(self) -> None: ...

    async def stop(self) -> None: ...


# config section -> "module:Class"
SERVERS: dict[str, str] = {
    "modbus": "plc_runtime.comm.modbus.server:ModbusServer",
    "opcua": "plc_runtime.comm.opcua.server:OpcuaServer",
    "mqtt": "plc_runtime.comm.mqtt.server:MqttServer",
    "web": "plc_runtime.comm.web.server:WebServer",
}


def enabled_sections(config: PlcConfig) -> list[str]:
    """The comm servers (sections of ``SERVERS``) the config enables."""
    return [section for section in SERVERS if getattr(config, section).enabled]


def enabled_servers(config: PlcConfig, gateway: Gateway) -> list[CommServer]:
    """Instances of every comm server that is enabled in the config and installed.

    Raises ``versions.UnsupportedLibrary`` if the library of one is of another version than
    the one its internals were written against."""
    sections = enabled_sections(config)
    check_libraries(s for s in sections if s in SUPPORTED)
    out: list[CommServer] = []
    for section, ref in SERVERS.items():
        if section not in sections:
            continue
        module_name, _, cls_name = ref.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # that adapter is not part of this build yet
            raise
        out.append(getattr(module, cls_name)(config, gateway))
    return out
