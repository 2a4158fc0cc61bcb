"""Shared pieces of the Modbus tests: test projects, a served engine, raw frames, mbpoll.

Values that tests compare against are computed here independently of the server's codec,
with ``struct`` (big-endian bytes, then the words in the configured order).
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import shutil
import struct
from collections.abc import AsyncIterator, Awaitable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import numpy as np
import pytest

from plc_runtime.comm.modbus.server import ModbusServer
from plc_runtime.program import Program, ScanContext, TagBinder
from plc_runtime.project.loader import PlcConfig, loads, with_overrides
from plc_runtime.scan.clock import VirtualClock
from plc_runtime.scan.engine import ScanEngine

HERE = Path(__file__).resolve().parent
R = TypeVar("R")

# (IEC type, struct format, holding address, input address, a value that fills every word)
TYPES: list[tuple[str, str, int, int, int | float]] = [
    ("INT", "h", 0, 100, -12345),
    ("UINT", "H", 1, 101, 54321),
    ("WORD", "H", 2, 102, 0xBEEF),
    ("DINT", "i", 3, 103, -123456789),
    ("UDINT", "I", 5, 105, 3_000_000_123),
    ("DWORD", "I", 7, 107, 0xDEADBEEF),
    ("REAL", "f", 9, 109, -3.25),
    ("LREAL", "d", 11, 111, 1234.5678901234),
    ("TIME", "i", 15, 115, 86_399_999),
]
N_REGS = {"h": 1, "H": 1, "i": 2, "I": 2, "f": 2, "d": 4}


def regs_of(fmt: str, value: float, word_order: str = "big") -> list[int]:
    """Registers of ``value`` packed as ``fmt``: independent of plc_runtime's codec."""
    raw = struct.pack(">" + fmt, value)
    words = [int.from_bytes(raw[i : i + 2], "big") for i in range(0, len(raw), 2)]
    return words[::-1] if word_order == "little" else words


def value_of(fmt: str, regs: list[int], word_order: str = "big") -> float:
    words = regs[::-1] if word_order == "little" else regs
    return struct.unpack(">" + fmt, b"".join(w.to_bytes(2, "big") for w in words))[0]


def types_yaml(
    *,
    word_order: str = "big",
    read_only: bool = False,
    holding_mirror: bool = False,
    unit_id: int = 1,
    max_connections: int = 16,
    idle_timeout_s: float = 60.0,
    programs: str = "",
    task_programs: str = "[]",
    extra_tags: str = "",
    interval_ms: float = 10,
) -> str:
    """A project with one tag of each IEC type, writable (holding) and read-only (input)."""
    tags = []
    for typ, _fmt, h_addr, i_addr, _v in TYPES:
        lo_hi = "    range: [-100, 100]\n" if typ == "REAL" else ""
        tags.append(
            f"  - name: rw.{typ.lower()}\n    type: {typ}\n    access: readwrite\n{lo_hi}"
            f"    modbus: {{table: holding_register, address: {h_addr}}}\n"
        )
        tags.append(
            f"  - name: ro.{typ.lower()}\n    type: {typ}\n"
            f"    modbus: {{table: input_register, address: {i_addr}}}\n"
        )
    tags.append(
        "  - name: rw.limited\n    type: INT\n    access: readwrite\n    range: [0, 10]\n"
        "    modbus: {table: holding_register, address: 20}\n"
    )
    for name, table, addr, access in (
        ("rw.flag0", "coil", 0, "readwrite"),
        ("rw.flag1", "coil", 1, "readwrite"),
        ("rw.flag2", "coil", 2, "readwrite"),
        ("ro.flag0", "discrete_input", 0, "read"),
        ("ro.flag1", "discrete_input", 1, "read"),
        ("ro.flag17", "discrete_input", 17, "read"),
    ):
        tags.append(
            f"  - name: {name}\n    type: BOOL\n    access: {access}\n"
            f"    modbus: {{table: {table}, address: {addr}}}\n"
        )
    return f"""
project: {{name: modbus-test}}
io: {{driver: none}}
tasks:
  - name: main
    interval_ms: {interval_ms}
    programs: {task_programs}
programs: {programs or "[]"}
comm:
  modbus:
    port: 0
    unit_id: {unit_id}
    word_order: {word_order}
    read_only: {str(read_only).lower()}
    holding_mirror: {str(holding_mirror).lower()}
    max_connections: {max_connections}
    idle_timeout_s: {idle_timeout_s}
  opcua: {{enabled: false}}
tags:
{"".join(tags)}{extra_tags}"""


def load_project(text: str, data_dir: Path) -> PlcConfig:
    return with_overrides(loads(text, base_dir=HERE), data_dir=data_dir)


@dataclass
class Served:
    """An engine on the virtual clock (stepped by the test) and its Modbus server."""

    config: PlcConfig
    engine: ScanEngine
    server: ModbusServer

    @property
    def port(self) -> int:
        assert self.server.port is not None
        return self.server.port

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.engine.step()

    async def latched(self, request: Awaitable[R], steps: int = 1) -> R:
        """A client write answered as the runtime answers it: only after the scan that
        latches it. Checks that no answer came before that scan, then steps the engine."""
        task = asyncio.ensure_future(request)
        await until_queued(self.engine, task)
        assert not task.done(), "a write was answered before the engine latched it"
        self.step(steps)
        return await asyncio.wait_for(task, 5.0)

    def force(self, name: str, value: bool | int | float) -> None:
        """Set a tag in the live image and publish it with one scan."""
        self.engine.image.set(name, self.engine.layout.specs[name].check(value))
        self.engine.step()


async def until_queued(engine: ScanEngine, task: asyncio.Future[object]) -> None:
    """Wait (up to 5 s of the loop's time) until a write waits in the engine's queue, or
    ``task`` finished without one (a refusal)."""
    for _ in range(5000):
        if len(engine.writes) or task.done():
            return
        await asyncio.sleep(0.001)
    raise AssertionError("no write reached the engine's queue in 5 s")


@contextlib.asynccontextmanager
async def served(config: PlcConfig) -> AsyncIterator[Served]:
    engine = ScanEngine(config, VirtualClock(), retain=False)
    engine.start()
    server = ModbusServer(config, engine)
    await server.start()
    try:
        yield Served(config, engine, server)
    finally:
        await server.stop()
        engine.close()


# --- raw Modbus TCP frames (for what the pymodbus client refuses to send) ---------------


async def raw_request(port: int, pdu: bytes, unit: int = 1, tid: int = 7) -> bytes:
    """Send one MBAP frame carrying ``pdu``; return the response PDU (function code first)."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    try:
        writer.write(struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu)
        await writer.drain()
        head = await asyncio.wait_for(reader.readexactly(7), 5.0)
        r_tid, proto, length, r_unit = struct.unpack(">HHHB", head)
        assert (r_tid, proto, r_unit) == (tid, 0, unit)
        return await asyncio.wait_for(reader.readexactly(length - 1), 5.0)
    finally:
        writer.close()
        with contextlib.suppress(OSError):
            await writer.wait_closed()


def exception_of(response: bytes, function_code: int) -> int:
    """The exception code of a response PDU (fails if it is not an exception for the FC)."""
    assert response[0] == function_code | 0x80, f"not an exception response: {response.hex()}"
    return response[1]


# --- mbpoll -----------------------------------------------------------------------------


def mbpoll_path() -> str:
    """mbpoll's path; skips the test without it, fails it if PLC_REQUIRE_MBPOLL is set."""
    path = shutil.which("mbpoll")
    if path is None:
        if os.environ.get("PLC_REQUIRE_MBPOLL"):
            pytest.fail("PLC_REQUIRE_MBPOLL is set but mbpoll is not installed")
        pytest.skip("mbpoll is not installed (apt-get install mbpoll)")
    return path


async def mbpoll(port: int, *args: str) -> tuple[int, str]:
    """Run mbpoll once against 127.0.0.1:port; (exit code, stdout+stderr)."""
    proc = await asyncio.create_subprocess_exec(
        mbpoll_path(),
        "-m",
        "tcp",
        "-p",
        str(port),
        "-1",
        "-o",
        "2",
        *args,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
    )
    out, _ = await asyncio.wait_for(proc.communicate(), 20.0)
    assert proc.returncode is not None
    return proc.returncode, out.decode()


def mbpoll_values(output: str) -> dict[int, str]:
    """``{reference: value text}`` from mbpoll's ``[ref]: value`` lines."""
    out: dict[int, str] = {}
    for line in output.splitlines():
        line = line.strip()
        if line.startswith("[") and "]:" in line:
            ref, _, val = line[1:].partition("]:")
            out[int(ref)] = val.strip()
    return out


# --- the pattern program of the live tests ------------------------------------------------

N_PATTERN = 8


def pattern(seq: int) -> np.ndarray:
    """The REAL values the pattern program writes in the scan with sequence number ``seq``.

    Both words of every value change from one scan to the next (the sign flips every scan,
    the low mantissa bits move), so a value whose two registers come from different scans,
    or a request that mixes scans, does not match the sequence number read with it.
    """
    k = np.arange(N_PATTERN, dtype=np.float64)
    sign = 1.0 - 2.0 * (seq % 2)
    return (sign * ((seq % 100_003) * 1.000_37 + 1000.0 * k + 0.123)).astype(np.float32)


class PatternProgram(Program):
    """Writes ``seq`` = the task cycle and ``p0..p7`` = pattern(seq) every scan, and copies
    the holding-register tag ``cmd`` to the input-register tag ``echo``."""

    def setup(self, io: TagBinder) -> None:
        self.seq = io.int("live.seq", write=True)
        self.p = [io.real(f"live.p{k}", write=True) for k in range(N_PATTERN)]
        self.cmd = io.int("live.cmd")
        self.echo = io.int("live.echo", write=True)

    def scan(self, ctx: ScanContext) -> None:
        self.seq.value = ctx.cycle
        for h, v in zip(self.p, pattern(ctx.cycle).tolist(), strict=True):
            h.value = v
        self.echo.value = self.cmd.value


def live_tags() -> str:
    """Tags of the pattern program: seq (UDINT) at input 200, p0..p7 (REAL) at 202..217,
    echo (DINT) at 218; cmd (DINT) at holding 200."""
    out = [
        "  - name: live.seq\n    type: UDINT\n    modbus: {table: input_register, address: 200}\n"
    ]
    for k in range(N_PATTERN):
        out.append(
            f"  - name: live.p{k}\n    type: REAL\n"
            f"    modbus: {{table: input_register, address: {202 + 2 * k}}}\n"
        )
    out.append(
        "  - name: live.echo\n    type: DINT\n"
        "    modbus: {table: input_register, address: 218}\n"
        "  - name: live.cmd\n    type: DINT\n    access: readwrite\n"
        "    modbus: {table: holding_register, address: 200}\n"
    )
    return "".join(out)
