"""The Modbus address map of a project, and the checks a request must pass.

Built once from the tag declarations (``TagSpec.modbus``): four tables (coils, discrete
inputs, holding registers, input registers), each an array ``owner[address - base]`` giving
the entry that holds a register or bit (-1: not mapped). With ``holding_mirror`` the input
registers also appear, read-only, at the same addresses of the holding table.

Exception codes, in the order the Modbus spec checks them (``Refused.code``):

* 01 ILLEGAL FUNCTION: a function code other than 1, 2, 3, 4, 5, 6, 15, 16, or any write
  when the server is ``read_only``.
* 03 ILLEGAL DATA VALUE: a quantity outside the spec's limits (e.g. FC3 reading more than 125
  registers, FC16 writing more than 123), an FC5 value other than 0xFF00/0x0000, a value
  outside its tag's type or range, or not a finite number (NaN, inf).
* 02 ILLEGAL DATA ADDRESS: an address of the request that no tag holds, a write that covers
  only part of a multi-register value (e.g. FC6 to one half of a REAL), or a write to a
  read-only place (the holding-register mirror of an input register).

Pure: no I/O.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ...image.iectypes import IecType
from ...image.tagspec import TagSpec
from . import codec as modbus_codec

__all__ = [
    "FC_TABLE",
    "READ_FCS",
    "TABLES",
    "WRITE_FCS",
    "Entry",
    "ExceptionCode",
    "Refused",
    "RegisterMap",
    "Table",
]

TABLES = ("coil", "discrete_input", "holding_register", "input_register")
BIT_TABLES = ("coil", "discrete_input")
FC_TABLE = {
    1: "coil",
    5: "coil",
    15: "coil",
    2: "discrete_input",
    3: "holding_register",
    6: "holding_register",
    16: "holding_register",
    4: "input_register",
}
READ_FCS = frozenset({1, 2, 3, 4})
WRITE_FCS = frozenset({5, 6, 15, 16})
# largest quantity one request may carry (Modbus Application Protocol v1.1b3)
MAX_QUANTITY = {1: 2000, 2: 2000, 3: 125, 4: 125, 5: 1, 6: 1, 15: 1968, 16: 123}


class ExceptionCode(enum.IntEnum):
    """Modbus exception codes the server answers with."""

    ILLEGAL_FUNCTION = 0x01
    ILLEGAL_DATA_ADDRESS = 0x02
    ILLEGAL_DATA_VALUE = 0x03
    SERVER_DEVICE_FAILURE = 0x04
    SERVER_DEVICE_BUSY = 0x06
    GATEWAY_TARGET_FAILED = 0x0B


class Refused(ValueError):
    """A request the server answers with a Modbus exception; nothing was changed."""

    def __init__(self, code: ExceptionCode, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True, slots=True)
class Entry:
    """One tag's place in one table. ``writable`` is False for read-only places."""

    tag: TagSpec
    address: int
    count: int
    writable: bool
    mirror: bool = False

    @property
    def last(self) -> int:
        return self.address + self.count - 1


class Table:
    """One Modbus table: its entries and the owner of every address from ``base``."""

    def __init__(self, name: str, entries: Iterable[Entry]) -> None:
        self.name = name
        self.bits = name in BIT_TABLES
        self.entries: list[Entry] = sorted(entries, key=lambda e: e.address)
        if self.entries:
            self.base = self.entries[0].address
            self.end = max(e.last for e in self.entries) + 1
        else:
            self.base = self.end = 0
        self.owner = np.full(self.end - self.base, -1, dtype=np.int32)
        for i, e in enumerate(self.entries):
            span = self.owner[e.address - self.base : e.last + 1 - self.base]
            if (span != -1).any():
                raise ValueError(f"'{e.tag.name}' overlaps another tag in the {name} table")
            span[:] = i
        # holes[i]: unmapped addresses below base + i, so a range check is two list lookups
        self._holes: list[int] = [0, *np.cumsum(self.owner < 0).tolist()]

    def __len__(self) -> int:
        return len(self.entries)

    def entry_at(self, address: int) -> Entry | None:
        i = address - self.base
        if 0 <= i < len(self.owner) and self.owner[i] >= 0:
            return self.entries[int(self.owner[i])]
        return None

    def _span(self, address: int, count: int) -> np.ndarray:
        """Owners of ``address .. address+count-1``, or Refused(02) if any is unmapped."""
        lo = address - self.base
        hi = lo + count
        if lo < 0 or hi > len(self.owner):
            raise Refused(
                ExceptionCode.ILLEGAL_DATA_ADDRESS,
                f"{self.name} {address}..{address + count - 1} is outside the map",
            )
        owners = self.owner[lo:hi]
        if (owners < 0).any():
            gap = address + int(np.argmax(owners < 0))
            raise Refused(
                ExceptionCode.ILLEGAL_DATA_ADDRESS, f"no tag at {self.name} address {gap}"
            )
        return owners

    def check_read(self, address: int, count: int) -> None:
        """Refused(02) unless every address of the range is mapped."""
        lo = address - self.base
        hi = lo + count
        if lo < 0 or hi > len(self.owner) or self._holes[hi] != self._holes[lo]:
            self._span(address, count)  # raises, saying where

    def check_write(self, address: int, count: int) -> list[Entry]:
        """The entries a write of ``count`` registers/bits at ``address`` sets, whole, in order.

        Refused(02) if an address is unmapped, a value is covered only in part, or a place is
        read-only.
        """
        owners = self._span(address, count)
        out: list[Entry] = []
        prev = -1
        for i in owners.tolist():
            if i == prev:
                continue
            prev = i
            e = self.entries[i]
            if e.address < address or e.last > address + count - 1:
                raise Refused(
                    ExceptionCode.ILLEGAL_DATA_ADDRESS,
                    f"'{e.tag.name}' is {self.name} {e.address}..{e.last}; "
                    f"write all {e.count} registers of a {e.tag.type} in one request",
                )
            if not e.writable:
                why = "a read-only mirror of an input register" if e.mirror else "read-only"
                raise Refused(
                    ExceptionCode.ILLEGAL_DATA_ADDRESS,
                    f"'{e.tag.name}' at {self.name} {e.address} is {why}",
                )
            out.append(e)
        return out


class RegisterMap:
    """The four tables of a project, from its tag declarations."""

    def __init__(self, tags: Iterable[TagSpec], *, holding_mirror: bool = False) -> None:
        by_table: dict[str, list[Entry]] = {t: [] for t in TABLES}
        for tag in tags:
            m = tag.modbus
            if m is None:
                continue
            if m.table not in by_table:
                raise ValueError(f"'{tag.name}': unknown Modbus table '{m.table}'")
            writable = tag.writable and m.table in ("coil", "holding_register")
            by_table[m.table].append(Entry(tag, m.address, m.count, writable))
            if holding_mirror and m.table == "input_register":
                by_table["holding_register"].append(
                    Entry(tag, m.address, m.count, False, mirror=True)
                )
        self.tables = {name: Table(name, entries) for name, entries in by_table.items()}

    def table(self, name: str) -> Table:
        return self.tables[name]

    def for_fc(self, function_code: int) -> Table:
        return self.tables[FC_TABLE[function_code]]

    def check_request(
        self, function_code: int, address: int, count: int, *, read_only: bool = False
    ) -> None:
        """Check a request's function, quantity and addresses; Refused with the code if bad."""
        if function_code not in FC_TABLE:
            raise Refused(
                ExceptionCode.ILLEGAL_FUNCTION,
                f"function code {function_code} is not served (use 1-6, 15, 16)",
            )
        if read_only and function_code in WRITE_FCS:
            raise Refused(ExceptionCode.ILLEGAL_FUNCTION, "the server is read-only")
        limit = MAX_QUANTITY[function_code]
        if not 1 <= count <= limit:
            raise Refused(
                ExceptionCode.ILLEGAL_DATA_VALUE,
                f"function {function_code} takes a quantity of 1..{limit}, not {count}",
            )
        if address + count > 0x10000:
            raise Refused(
                ExceptionCode.ILLEGAL_DATA_ADDRESS, f"{address}+{count} runs past address 65535"
            )
        table = self.for_fc(function_code)
        if function_code in WRITE_FCS:
            table.check_write(address, count)
        else:
            table.check_read(address, count)

    def decode_write(
        self,
        function_code: int,
        address: int,
        values: Sequence[int] | Sequence[bool],
        word_order: str = "big",
    ) -> dict[str, bool | int | float]:
        """The tag values a write request carries (not yet range-checked: submit does that).

        Refused(02) for the same address problems ``check_request`` finds.
        """
        table = self.for_fc(function_code)
        entries = table.check_write(address, len(values))
        out: dict[str, bool | int | float] = {}
        for e in entries:
            part = values[e.address - address : e.address - address + e.count]
            if e.tag.type is IecType.BOOL:
                out[e.tag.name] = bool(part[0])
            else:
                out[e.tag.name] = modbus_codec.decode(
                    e.tag.type, [int(v) for v in part], word_order
                )
        return out
