"""Read and write tags of a running runtime by name, over Modbus TCP.

The project file says where each tag sits in the Modbus map and how wide it is; this
client turns tag names into Modbus requests (FC1/2/3/4 to read, FC5/FC16 to write) with the
project's unit id and word order. It backs ``plc-runtime read``, ``write`` and ``health``.
A tag with no Modbus address cannot be reached this way (ValueError, naming it).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException

from ...image.iectypes import IecType
from ...image.tagspec import TagSpec
from ...project.loader import PlcConfig
from . import codec as modbus_codec

EXCEPTION_NAMES = {1: "ILLEGAL FUNCTION", 2: "ILLEGAL DATA ADDRESS", 3: "ILLEGAL DATA VALUE",
                   4: "SERVER DEVICE FAILURE", 6: "SERVER DEVICE BUSY",
                   11: "GATEWAY TARGET DEVICE FAILED TO RESPOND"}


class TagClientError(RuntimeError):
    """The runtime could not be reached, or it refused the request (the sentence says why)."""


class TagClient:
    def __init__(self, config: PlcConfig, host: str = "127.0.0.1", port: int | None = None,
                 timeout_s: float = 2.0) -> None:
        self.config = config
        self.host = host
        self.port = config.modbus.port if port is None else port
        self.unit = config.modbus.unit_id
        self.word_order = config.modbus.word_order
        self._specs = {t.name: t for t in config.tags}
        self._client = ModbusTcpClient(host, port=self.port, timeout=timeout_s, retries=1)

    def __enter__(self) -> TagClient:
        if not self._client.connect():
            raise TagClientError(f"cannot connect to Modbus TCP at {self.host}:{self.port}")
        return self

    def __exit__(self, *exc: object) -> None:
        self._client.close()

    def spec(self, name: str) -> TagSpec:
        spec = self._specs.get(name)
        if spec is None:
            raise ValueError(f"no tag named '{name}' in {self.config.path}")
        if spec.modbus is None:
            raise ValueError(f"tag '{name}' has no Modbus address in {self.config.path}")
        return spec

    def _call(self, what: str, fn: object, *args: object, **kw: object) -> object:
        try:
            res = fn(*args, device_id=self.unit, **kw)  # type: ignore[operator]
        except ModbusException as exc:
            raise TagClientError(f"{what}: no answer from {self.host}:{self.port} ({exc})") from exc
        if res.isError():
            code = getattr(res, "exception_code", 0)
            raise TagClientError(f"{what}: refused with exception {code:02X} "
                                 f"{EXCEPTION_NAMES.get(code, '')}".rstrip())
        return res

    def read(self, names: Iterable[str]) -> dict[str, bool | int | float]:
        """One request per tag (each value comes whole from one scan)."""
        c = self._client
        readers = {"coil": c.read_coils, "discrete_input": c.read_discrete_inputs,
                   "holding_register": c.read_holding_registers,
                   "input_register": c.read_input_registers}
        out: dict[str, bool | int | float] = {}
        for name in names:
            spec = self.spec(name)
            mb = spec.modbus
            assert mb is not None
            res = self._call(f"reading {name}", readers[mb.table], mb.address, count=mb.count)
            if spec.type is IecType.BOOL:
                out[name] = bool(res.bits[0])  # type: ignore[attr-defined]
            else:
                out[name] = modbus_codec.decode(spec.type, res.registers,  # type: ignore[attr-defined]
                                                self.word_order)
        return out

    def write(self, values: Mapping[str, object]) -> None:
        """Check every value against its tag first, then write them one tag at a time."""
        checked = []
        for name, value in values.items():
            spec = self.spec(name)
            if not spec.writable:
                raise ValueError(f"tag '{name}' is read-only for clients")
            checked.append((spec, spec.check(value)))
        for spec, value in checked:
            mb = spec.modbus
            assert mb is not None
            if spec.type is IecType.BOOL:
                self._call(f"writing {spec.name}", self._client.write_coil, mb.address,
                           bool(value))
            else:
                regs = modbus_codec.encode(spec.type, value, self.word_order)
                self._call(f"writing {spec.name}", self._client.write_registers, mb.address,
                           regs)


def parse_assignment(text: str, config: PlcConfig) -> tuple[str, object]:
    """``name=value`` from the command line, the value parsed for the tag's type."""
    name, sep, raw = text.partition("=")
    if not sep:
        raise ValueError(f"'{text}' is not NAME=VALUE")
    spec = next((t for t in config.tags if t.name == name), None)
    if spec is None:
        raise ValueError(f"no tag named '{name}'")
    raw = raw.strip()
    value: object
    if spec.type is IecType.BOOL:
        low = raw.lower()
        if low not in ("true", "false", "1", "0", "on", "off"):
            raise ValueError(f"{name} is a BOOL: write true or false, not '{raw}'")
        value = low in ("true", "1", "on")
    elif spec.type.is_float:
        value = float(raw)
    elif spec.type is IecType.TIME and raw.upper().startswith(("T#", "TIME#")):
        value = raw
    else:
        value = int(raw, 0)
    return name, value
