"""PID mode commands through the Modbus door (issue 19, point 1: "from any door").

A Modbus HMI writes the Mode holding register (40) and then the ModeActivate coil (20) in
two requests, at random moments against the cascade's cadences (pressure loop every 4th
scan, status publish every 10th); it waits for the coil to fall before the next command,
as an S7 faceplate's command bit is used. Every command must change the State input
register (40) once, to the mode written. A real pymodbus client on 127.0.0.1; the engine
on a virtual clock, stepped by the test.
"""

from __future__ import annotations

import asyncio
import random
from pathlib import Path

from modbus_support import served, until_queued
from pymodbus.client import AsyncModbusTcpClient

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.default_project.programs.spray_cascade import SprayCascade
from plc_runtime.project.loader import load, with_overrides

DEFAULT = PROJECT_FILE
MODE_HR, ACTIVATE_COIL, STATE_IR = 40, 20, 40  # the default project's map
COMMANDS = 200


async def test_mode_and_mode_activate_written_apart_are_each_taken_once(tmp_path: Path) -> None:
    cfg = with_overrides(load(DEFAULT), data_dir=tmp_path, modbus_port=0, opcua_enabled=False)
    async with served(cfg) as s:
        prog = s.engine.tasks[0].programs[0]
        assert isinstance(prog, SprayCascade)
        changes: list[int] = []
        last = prog.pid.state.State

        def step(n: int = 1) -> None:
            nonlocal last
            for _ in range(n):
                s.step()
                if prog.pid.state.State != last:
                    last = prog.pid.state.State
                    changes.append(last)

        async def latched(request: object) -> None:
            # a write is answered once the engine latched it: step the scan that does
            task = asyncio.ensure_future(request)  # type: ignore[arg-type]
            await until_queued(s.engine, task)
            step()
            assert not (await asyncio.wait_for(task, 5.0)).isError()

        step(300)  # spraying, automatic
        assert last == 3
        changes.clear()
        rng = random.Random(1912)
        c = AsyncModbusTcpClient("127.0.0.1", port=s.port, timeout=3, retries=0)
        await c.connect()
        try:
            modes = [4, 3] * (COMMANDS // 2)
            for m in modes:
                step(rng.randrange(0, 40))
                await latched(c.write_register(MODE_HR, m, device_id=1))
                step(rng.randrange(0, 4))  # the Mode alone may meet a status publish
                await latched(c.write_coil(ACTIVATE_COIL, True, device_id=1))
                for _ in range(20):
                    step()
                    if not (await c.read_coils(ACTIVATE_COIL, count=1, device_id=1)).bits[0]:
                        break
                rr = await c.read_input_registers(STATE_IR, count=1, device_id=1)
                assert rr.registers == [m]
        finally:
            c.close()
        assert changes == modes
