"""The web HMI in a real `plc-runtime run` (engine and comm in two processes, real clock):
served from the comm process, reads from the shared-memory snapshots, and a write answered
200 only once the engine process has latched it (read back at once through Modbus, another
door, with no wait)."""

from __future__ import annotations

import asyncio
import re
import struct
from pathlib import Path

import aiohttp
from pymodbus.client import AsyncModbusTcpClient

from plc_runtime.comm.passwords import hash_password
from plc_runtime.default_project import portable_text
from tests.runtime.support import RunningRuntime

PASSWORD = "op-secret-1"


def project_with_operator(tmp: Path) -> Path:
    text = portable_text()
    users = (f"    users:\n      - name: operator\n        role: operator\n"
             f"        password_hash: \"{hash_password(PASSWORD)}\"\n")
    assert "  opcua:\n" in text
    p = tmp / "project.yaml"
    p.write_text(text.replace("  opcua:\n", "  opcua:\n    enabled: false\n" + users, 1))
    return p


async def test_web_write_is_latched_by_the_engine_process_before_its_200(tmp_path: Path) -> None:
    rt = RunningRuntime(project_with_operator(tmp_path), tmp_path / "data")
    try:
        rt.wait_ready()
        m = re.search(r"web HMI on (http://127\.0\.0\.1:\d+)/", rt.log())
        assert m, rt.log()
        url = m.group(1)
        modbus = AsyncModbusTcpClient("127.0.0.1", port=rt.port)
        await modbus.connect()
        async with aiohttp.ClientSession(cookie_jar=aiohttp.CookieJar(unsafe=True)) as s:
            async with s.get(f"{url}/api/tags?names=plc.cycle_count") as r:
                first = (await r.json())["plc.cycle_count"]
            for _ in range(200):  # live from the engine process (10 ms scans, real clock)
                async with s.get(f"{url}/api/tags?names=plc.cycle_count") as r:
                    if (await r.json())["plc.cycle_count"] > first:
                        break
                await asyncio.sleep(0.05)
            else:
                raise AssertionError("plc.cycle_count did not move in 10 s")
            async with s.post(f"{url}/api/login",
                              json={"user": "operator", "password": PASSWORD}) as r:
                csrf = (await r.json())["csrf"]
            for value in (7.25, 2.5):
                async with s.post(f"{url}/api/write", json={"spray.flow_sp": value},
                                  headers={"X-CSRF-Token": csrf}) as r:
                    assert r.status == 200, await r.text()
                # spray.flow_sp is holding registers 0-1 (REAL, high word first)
                regs = (await modbus.read_holding_registers(0, count=2, device_id=1)).registers
                raw = (regs[0] << 16 | regs[1]).to_bytes(4, "big")
                assert struct.unpack(">f", raw)[0] == value
        modbus.close()
    finally:
        assert rt.stop() == 0, rt.log()
