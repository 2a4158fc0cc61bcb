"""Modbus TCP server over the tag table (pymodbus 3.16).

The register map comes from the tag declarations (``modbus: {table, address}``): BOOL in
coils (read-write) or discrete inputs (read); INT/UINT/WORD one register; DINT/UDINT/DWORD/
REAL/TIME two; LREAL four; read-only values in input registers, writable ones in holding
registers; with ``comm.modbus.holding_mirror`` the input registers also read (only) through
FC3 at the same addresses. Word order per ``comm.modbus.word_order`` (big: high word first).

How it meets the engine, through the gateway's two doors only:

* **Reads** (FC1-4): the pymodbus datastore hook fills the requested registers from the
  latest snapshot, encoded once per snapshot and table (``TableImage``), so a request never
  mixes two scans and many clients share one encoding.
* **Writes** (FC5, 6, 15, 16): decoded into tag values and handed to the write door
  (``comm.ack.WriteDoor``) as one request: type, range and access are checked for all
  values together, and an accepted request is applied at the next input latch, all at
  once. The response is sent only once the engine has latched it and published the
  snapshot that shows it (a read right after the response sees the value); if the engine
  does not take it within ``comm.write_timeout_ms`` the answer is exception 06 and the
  write is never applied. Other requests of the same connection wait behind it (Modbus TCP
  answers in order); other connections, and reads, do not. A refused request changes
  nothing; pymodbus' own register copy is scratch space, refilled from the snapshot on
  every read.

Exception codes: see ``modbus_map`` (01 function / read-only server, 02 address / partial
value / read-only place, 03 quantity / value, 04 the engine is not running, 06 the engine
did not take the write in time or too many writes wait, 0B another unit id); an unexpected
error in the hook is answered 04 by pymodbus and logged.
"""

from __future__ import annotations

import collections
import logging

from pymodbus.constants import ExcCodes
from pymodbus.pdu import ModbusPDU
from pymodbus.simulator import DataType, SimData, SimDevice

from ...image.tags import WriteRejected
from ...project.loader import PlcConfig
from .. import Gateway
from ..ack import WriteDoor
from .image import TableImage
from .regmap import (
    FC_TABLE,
    TABLES,
    ExceptionCode,
    Refused,
    RegisterMap,
    Table,
)
from .tcp import GuardedTcpServer, WriteSingleCoil

__all__ = ["ModbusServer", "exception_for_rejection"]

log = logging.getLogger("plc_runtime.comm.modbus")

_ADDRESS_REASONS = frozenset({"unknown", "access"})
_BUSY_REASONS = frozenset({"busy", "timeout"})


def exception_for_rejection(exc: WriteRejected) -> ExceptionCode:
    """The Modbus exception for a write the gateway refused.

    02 if a tag is unknown or not writable (the map should have caught it), 06 if the
    engine did not latch it within the write timeout or too many writes wait, 04 if the
    engine is not running, else 03 (a value of the wrong type, out of range, or not finite).
    """
    reasons = {reason for reason, _msg in exc.errors.values()}
    if reasons & _ADDRESS_REASONS:
        return ExceptionCode.ILLEGAL_DATA_ADDRESS
    if reasons & _BUSY_REASONS:
        return ExceptionCode.SERVER_DEVICE_BUSY
    if "offline" in reasons:
        return ExceptionCode.SERVER_DEVICE_FAILURE
    return ExceptionCode.ILLEGAL_DATA_VALUE


def _simdata(table: Table) -> list[SimData]:
    """One pymodbus block per tag, so unmapped gaps answer 02 in pymodbus too."""
    if table.bits:
        out = [SimData(e.address, values=[False], datatype=DataType.BITS) for e in table.entries]
        return out or [SimData(0, values=[False], datatype=DataType.BITS)]  # gate refuses all
    out = [
        SimData(e.address, values=[0] * e.count, datatype=DataType.REGISTERS) for e in table.entries
    ]
    return out or [SimData(0, datatype=DataType.INVALID)]


class ModbusServer:
    """The Modbus TCP comm server: ``await start()`` (returns once listening), ``await stop()``.

    ``port`` is the port it listens on (the real one when configured as 0). ``stats`` counts
    requests per function code and exceptions per code.
    """

    name = "modbus"

    def __init__(self, config: PlcConfig, gateway: Gateway) -> None:
        self.config = config
        self.settings = config.modbus
        self.gateway = gateway
        self.door = WriteDoor(gateway, config.write_timeout_ms / 1000.0)
        self.map = RegisterMap(config.tags, holding_mirror=self.settings.holding_mirror)
        self.images = {
            name: TableImage(self.map.table(name), gateway.layout, self.settings.word_order)
            for name in TABLES
        }
        self.stats: collections.Counter[str] = collections.Counter()
        self._server: GuardedTcpServer | None = None

    # --- lifecycle ---

    async def start(self) -> None:
        s = self.settings
        device = SimDevice(
            id=s.unit_id,
            simdata=tuple(_simdata(self.map.table(t)) for t in TABLES),  # type: ignore[arg-type]
            action=self._datastore_hook,
        )
        server = GuardedTcpServer(
            device,
            address=(s.host, s.port),
            gate=self.gate,
            max_connections=s.max_connections,
            idle_timeout_s=s.idle_timeout_s,
        )
        await server.start()
        self._server = server
        host, port = server.bound_address
        counts = ", ".join(f"{len(self.map.table(t))} {t}" for t in TABLES)
        log.info(
            "Modbus TCP listening on %s:%d, unit %d, word order %s%s: %s",
            host,
            port,
            s.unit_id,
            s.word_order,
            ", read-only" if s.read_only else "",
            counts,
        )

    async def stop(self) -> None:
        server, self._server = self._server, None
        if server is not None:
            await server.stop()
            log.info("Modbus TCP stopped")

    @property
    def port(self) -> int | None:
        return self._server.bound_address[1] if self._server is not None else None

    @property
    def connections(self) -> int:
        return self._server.connections if self._server is not None else 0

    @property
    def tcp(self) -> GuardedTcpServer | None:
        return self._server

    # --- the request gate (whole request, before pymodbus' datastore) ---

    def gate(self, pdu: ModbusPDU) -> int | None:
        """The exception code for a decoded request, or None to let pymodbus serve it."""
        fc = pdu.function_code
        self.stats[f"fc{fc}"] += 1
        code = self._check(pdu)
        if code is not None:
            self.stats[f"exception_{code:02x}"] += 1
        return code

    def _check(self, pdu: ModbusPDU) -> int | None:
        if pdu.dev_id != self.settings.unit_id:
            log.debug(
                "Modbus: request for unit %d, this is unit %d", pdu.dev_id, self.settings.unit_id
            )
            return ExceptionCode.GATEWAY_TARGET_FAILED
        fc = pdu.function_code
        if fc == 5 and isinstance(pdu, WriteSingleCoil) and pdu.raw_value not in (0, 0xFF00):
            log.debug("Modbus: FC5 value 0x%04X is neither 0xFF00 nor 0x0000", pdu.raw_value)
            return ExceptionCode.ILLEGAL_DATA_VALUE
        count = 1 if fc in (5, 6) else pdu.count
        try:
            self.map.check_request(fc, pdu.address, count, read_only=self.settings.read_only)
        except Refused as exc:
            log.debug(
                "Modbus: FC%d at %d x%d refused (%02X): %s", fc, pdu.address, count, exc.code, exc
            )
            return exc.code
        return None

    # --- the datastore hook (pymodbus calls it for every read and write it lets through) ---

    async def _datastore_hook(
        self,
        function_code: int,
        start_address: int,
        address: int,
        count: int,
        registers: list[int],
        set_values: list[int] | list[bool] | None,
    ) -> ExcCodes | None:
        if set_values is None:
            self._fill(function_code, start_address, address, count, registers)
            return None
        return await self._write(function_code, address, set_values)

    def _fill(
        self, function_code: int, start: int, address: int, count: int, registers: list[int]
    ) -> None:
        if function_code in (5, 6):
            return  # the echo of an accepted FC5/FC6 write: answer what was written
        image = self.images[FC_TABLE[function_code]]
        # bit tables: pymodbus hands over the 16-bit words that hold the requested bits
        word = address // 16 if image.bits else address
        registers[word - start : word - start + count] = image.words(
            self.gateway.snapshot(), word, count
        )

    async def _write(
        self, function_code: int, address: int, values: list[int] | list[bool]
    ) -> ExcCodes | None:
        try:
            writes = self.map.decode_write(function_code, address, values, self.settings.word_order)
            await self.door.write(writes, source="modbus")
        except Refused as exc:
            self.stats[f"exception_{exc.code:02x}"] += 1
            log.debug("Modbus: write FC%d at %d refused: %s", function_code, address, exc)
            return ExcCodes(exc.code)
        except WriteRejected as exc:
            code = exception_for_rejection(exc)
            self.stats[f"exception_{code:02x}"] += 1
            log.info(
                "Modbus: write FC%d at %d refused (%02X): %s", function_code, address, code, exc
            )
            return ExcCodes(code)
        self.stats["writes"] += 1
        return None
