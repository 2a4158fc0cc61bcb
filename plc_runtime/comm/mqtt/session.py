"""The Sparkplug B 3.0 session state of one edge node with one device: pure, no I/O, no clock.

What the specification asks of an edge node, kept here and nowhere else:

* **bdSeq** (birth/death sequence): 0..255, wrapping. The NDEATH that the broker holds as
  the connection's will carries it as a metric ``bdSeq``; the NBIRTH of the same connection
  carries the same number. ``new_connection()`` steps it before every (re)connect.
* **seq**: every NBIRTH starts at 0; DBIRTH, DDATA, ... then count 1, 2, ... 255, 0, 1, ...
  NDEATH carries none.
* **Aliases**: each published tag has a fixed alias (1..N in declaration order), announced
  with its name in the DBIRTH; DDATA then sends aliases only. ``Node Control/Rebirth`` has
  alias 0 in the NBIRTH.
* **Report by exception**: DDATA holds only the tags whose value moved by more than their
  deadband (any change for BOOL, a deadband of 0 or none) since they were last published;
  a birth resets that reference to the values it announced.

The caller (the connection) hands in tag values and the time stamp in ms, and gets back
(topic, payload bytes) to publish.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from google.protobuf.message import DecodeError

from ...image.iectypes import IecType
from ...image.tagspec import TagSpec
from .proto import DataType, Payload

Values = Mapping[str, bool | int | float]

__all__ = ["NAMESPACE", "REBIRTH", "CommandError", "MetricDef", "Session", "datatype_of"]

NAMESPACE = "spBv1.0"
REBIRTH = "Node Control/Rebirth"
BDSEQ = "bdSeq"

_DATATYPE = {
    IecType.BOOL: DataType.Boolean,
    IecType.INT: DataType.Int16,
    IecType.DINT: DataType.Int32,
    IecType.TIME: DataType.Int32,  # ms, as stored
    IecType.UINT: DataType.UInt16,
    IecType.WORD: DataType.UInt16,
    IecType.UDINT: DataType.UInt32,
    IecType.DWORD: DataType.UInt32,
    IecType.REAL: DataType.Float,
    IecType.LREAL: DataType.Double,
}
_SIGNED = frozenset({DataType.Int8, DataType.Int16, DataType.Int32, DataType.Int64})
_WIDTH = {DataType.Int8: 8, DataType.Int16: 16, DataType.UInt8: 8, DataType.UInt16: 16}


class CommandError(ValueError):
    """An NCMD/DCMD payload this node cannot take (malformed, unknown metric, wrong kind)."""


def datatype_of(iec: IecType) -> int:
    return _DATATYPE[iec]


@dataclass(frozen=True, slots=True)
class MetricDef:
    name: str
    alias: int
    datatype: int
    spec: TagSpec
    deadband: float


def _set_value(m: Any, datatype: int, value: bool | int | float) -> None:
    if datatype == DataType.Boolean:
        m.boolean_value = bool(value)
    elif datatype == DataType.Float:
        m.float_value = float(value)
    elif datatype == DataType.Double:
        m.double_value = float(value)
    elif datatype in (DataType.Int64, DataType.UInt64):
        m.long_value = int(value) & 0xFFFF_FFFF_FFFF_FFFF
    else:  # 8/16/32-bit integers: int_value, a negative one as its width's two's complement
        m.int_value = int(value) & ((1 << _WIDTH.get(datatype, 32)) - 1)


def _get_value(m: Any, datatype: int) -> bool | int | float:
    """The value a command metric carries, read for a tag of ``datatype``."""
    kind = m.WhichOneof("value")
    if kind is None:
        raise CommandError(f"metric {m.name or m.alias} carries no value")
    if kind in ("string_value", "bytes_value"):
        raise CommandError(f"metric {m.name or m.alias}: a {kind} cannot be written to a tag")
    raw = getattr(m, kind)
    if kind == "int_value" and datatype in _SIGNED:
        # senders differ: the width's two's complement (as sent here) or the 32-bit one
        width = _WIDTH.get(datatype, 32)
        if raw >= 2**31:
            return int(raw) - 2**32
        if raw >= 2 ** (width - 1):
            return int(raw) - 2**width
    if kind == "long_value" and datatype in _SIGNED and raw >= 2**63:
        return int(raw) - 2**64
    return raw


def _moved(last: bool | int | float | None, now: bool | int | float, deadband: float) -> bool:
    if last is None:
        return True
    if isinstance(now, float) or isinstance(last, float):
        a, b = float(last), float(now)
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) != math.isnan(b)
        return abs(b - a) > deadband if deadband > 0 else a != b
    if isinstance(now, bool) or deadband <= 0:
        return now != last
    return abs(now - last) > deadband


class Session:
    """bdSeq, seq, aliases and the last published values of one edge node and its device."""

    def __init__(
        self,
        tags: Iterable[TagSpec],
        *,
        group_id: str,
        edge_node_id: str,
        device_id: str,
        deadband: Mapping[str, float] | None = None,
        default_deadband: float = 0.0,
        bd_seq: int = 0,
    ) -> None:
        deadband = deadband or {}
        self.metrics: tuple[MetricDef, ...] = tuple(
            MetricDef(
                t.name, i, datatype_of(t.type), t, float(deadband.get(t.name, default_deadband))
            )
            for i, t in enumerate(tags, start=1)
        )
        self.by_name = {m.name: m for m in self.metrics}
        self.by_alias = {m.alias: m for m in self.metrics}
        self.group_id = group_id
        self.edge_node_id = edge_node_id
        self.device_id = device_id
        self.bd_seq = bd_seq % 256
        self.seq = 0  # the seq of the next message
        self.born = False
        self._last: dict[str, bool | int | float] = {}

    # --- topics ---

    def topic(self, kind: str) -> str:
        node = f"{NAMESPACE}/{self.group_id}/{kind}/{self.edge_node_id}"
        return f"{node}/{self.device_id}" if kind.startswith("D") else node

    # --- the sequence numbers ---

    def new_connection(self) -> None:
        """Before a reconnect: the next bdSeq (the first connection uses the initial one)."""
        self.bd_seq = (self.bd_seq + 1) % 256
        self.born = False

    def _next_seq(self) -> int:
        seq, self.seq = self.seq, (self.seq + 1) % 256
        return seq

    # --- payloads ---

    def ndeath(self) -> bytes:
        """The NDEATH payload (the connection's will): the bdSeq metric, no seq."""
        p = Payload()
        m = p.metrics.add(name=BDSEQ, datatype=DataType.Int64)
        m.long_value = self.bd_seq
        return bytes(p.SerializeToString())

    def births(self, values: Values, ts_ms: int) -> list[tuple[str, bytes]]:
        """NBIRTH (seq 0) and DBIRTH (seq 1) with every tag's value, name, alias, datatype,
        unit and range; the reference values for report by exception become these."""
        self.seq = 0
        nb = Payload(timestamp=ts_ms, seq=self._next_seq())
        m = nb.metrics.add(name=BDSEQ, datatype=DataType.Int64, timestamp=ts_ms)
        m.long_value = self.bd_seq
        m = nb.metrics.add(name=REBIRTH, alias=0, datatype=DataType.Boolean, timestamp=ts_ms)
        m.boolean_value = False

        db = Payload(timestamp=ts_ms, seq=self._next_seq())
        for md in self.metrics:
            value = values[md.name]
            m = db.metrics.add(name=md.name, alias=md.alias, datatype=md.datatype, timestamp=ts_ms)
            _set_value(m, md.datatype, value)
            self._properties(m, md.spec)
            self._last[md.name] = value
        self.born = True
        return [
            (self.topic("NBIRTH"), bytes(nb.SerializeToString())),
            (self.topic("DBIRTH"), bytes(db.SerializeToString())),
        ]

    @staticmethod
    def _properties(m: Any, spec: TagSpec) -> None:
        props: list[tuple[str, int, str, object]] = []
        if spec.unit:
            props.append(("engUnit", DataType.String, "string_value", spec.unit))
        if spec.lo is not None:
            props.append(("engLow", DataType.Double, "double_value", float(spec.lo)))
        if spec.hi is not None:
            props.append(("engHigh", DataType.Double, "double_value", float(spec.hi)))
        props.append(("readOnly", DataType.Boolean, "boolean_value", not spec.writable))
        for key, dtype, field, value in props:
            m.properties.keys.append(key)
            pv = m.properties.values.add(type=dtype)
            setattr(pv, field, value)

    def changes(self, values: Values) -> list[MetricDef]:
        """The tags whose value moved past their deadband since last published."""
        return [
            md for md in self.metrics
            if _moved(self._last.get(md.name), values[md.name], md.deadband)
        ]

    def ddata(self, values: Values, ts_ms: int) -> tuple[str, bytes] | None:
        """A DDATA of the changes (aliases only), or None when nothing moved."""
        if not self.born:
            raise RuntimeError("DDATA before the births of this connection")
        moved = self.changes(values)
        if not moved:
            return None
        p = Payload(timestamp=ts_ms, seq=self._next_seq())
        for md in moved:
            value = values[md.name]
            m = p.metrics.add(alias=md.alias, timestamp=ts_ms)
            _set_value(m, md.datatype, value)
            self._last[md.name] = value
        return self.topic("DDATA"), bytes(p.SerializeToString())

    # --- commands ---

    @staticmethod
    def _decode(raw: bytes) -> Any:
        try:
            return Payload.FromString(raw)
        except (DecodeError, ValueError) as exc:
            raise CommandError(f"not a Sparkplug B payload: {exc}") from None

    def ncmd_rebirth(self, raw: bytes) -> bool:
        """True when an NCMD asks for Node Control/Rebirth (by name or by its alias 0)."""
        for m in self._decode(raw).metrics:
            if (m.name == REBIRTH or (not m.name and m.HasField("alias") and m.alias == 0)):
                return bool(m.WhichOneof("value") == "boolean_value" and m.boolean_value)
        return False

    def dcmd_writes(self, raw: bytes) -> list[tuple[str, bool | int | float]]:
        """The (tag, value) writes a DCMD asks for, by name or alias; CommandError if any
        metric is unknown or carries no usable value (then none of them is taken)."""
        out: list[tuple[str, bool | int | float]] = []
        for m in self._decode(raw).metrics:
            md = self.by_name.get(m.name) if m.name else self.by_alias.get(m.alias)
            if md is None:
                raise CommandError(f"no metric {m.name or m.alias} on this device")
            out.append((md.name, _get_value(m, md.datatype)))
        if not out:
            raise CommandError("a DCMD without metrics")
        return out
