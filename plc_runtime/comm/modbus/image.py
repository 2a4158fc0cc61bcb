"""The register image of one table, encoded from one snapshot, cached per snapshot.

Every read request is answered from one snapshot, so the registers of one value and of one
request always come from the same scan. Encoding is vectorised: one numpy call per group of
tags of the same IEC type, and only when a client reads a table whose image is older than
the latest snapshot, so many clients polling the same scan share one encoding.

Register tables encode to ``uint16[end - base]`` indexed by ``address - base``. Bit tables
pack to 16-bit words the way pymodbus stores them (bit ``i`` of word ``w`` is the bit at
address ``16 * (word_base + w) + i``), indexed by ``address // 16 - word_base``.

Pure: no I/O.
"""

from __future__ import annotations

import numpy as np

from ...image.iectypes import IecType
from ...image.tags import Layout, Snapshot
from . import codec as modbus_codec
from .regmap import Table

__all__ = ["TableImage"]


class TableImage:
    """Encodes one table from snapshots; ``current(snap)`` is cached per snapshot."""

    def __init__(self, table: Table, layout: Layout, word_order: str = "big") -> None:
        if word_order not in modbus_codec.WORD_ORDERS:
            raise ValueError(f"word_order must be 'big' or 'little', not {word_order!r}")
        self.table = table
        self.word_order = word_order
        self.bits = table.bits
        if self.bits:
            self.word_base = table.base // 16
            self.size = -(-(table.end - 16 * self.word_base) // 16) if len(table) else 0
        else:
            self.word_base = table.base
            self.size = table.end - table.base
        # (iec type, dtype, slot indices, positions (n, registers) relative to the base)
        self._groups: list[tuple[IecType, np.dtype, np.ndarray, np.ndarray]] = []
        groups: dict[IecType, tuple[list[int], list[list[int]]]] = {}
        first = 16 * self.word_base if self.bits else table.base
        for e in table.entries:
            slot = layout.slot(e.tag.name)
            idx, pos = groups.setdefault(e.tag.type, ([], []))
            idx.append(slot.index)
            pos.append(list(range(e.address - first, e.address - first + e.count)))
        for typ, (idx, pos) in groups.items():
            self._groups.append(
                (
                    typ,
                    typ.info.dtype,
                    np.array(idx, dtype=np.intp),
                    np.array(pos, dtype=np.intp).reshape(len(idx), -1),
                )
            )
        self._snap: Snapshot | None = None
        self._words = np.zeros(self.size, dtype=np.uint16)

    def encode(self, snap: Snapshot) -> np.ndarray:
        """The table's registers (or packed bit words) for ``snap``; a new array."""
        if self.bits:
            flat = np.zeros(16 * self.size, dtype=np.uint8)
            for _typ, dtype, idx, pos in self._groups:
                flat[pos[:, 0]] = snap.array(dtype)[idx] != 0
            return np.packbits(flat, bitorder="little").view("<u2").astype(np.uint16)
        regs = np.zeros(self.size, dtype=np.uint16)
        for typ, dtype, idx, pos in self._groups:
            regs[pos] = modbus_codec.encode_array(typ, snap.array(dtype)[idx], self.word_order)
        return regs

    def current(self, snap: Snapshot) -> np.ndarray:
        """``encode(snap)``, re-encoded only when ``snap`` is not the one encoded last."""
        if snap is not self._snap:
            self._words = self.encode(snap)
            self._snap = snap
        return self._words

    @property
    def encoded_snapshot(self) -> Snapshot | None:
        return self._snap

    def words(self, snap: Snapshot, word_address: int, count: int) -> list[int]:
        """``count`` registers (bit tables: packed words) from ``word_address``, from ``snap``."""
        arr = self.current(snap)
        lo = word_address - self.word_base
        words: list[int] = arr[lo : lo + count].tolist()
        return words
