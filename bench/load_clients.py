"""Client processes of the load benchmark: Modbus pollers and an OPC UA monitor."""

from __future__ import annotations

import asyncio
import time
from multiprocessing.synchronize import Event as MPEvent
from typing import Any


def modbus_poller(port: int, offset: int, hz: float, stop: MPEvent, out: Any) -> None:
    """FC4 reads of 125 registers at ``hz`` until ``stop``; puts (reads, errors) in ``out``."""
    from pymodbus.client import ModbusTcpClient

    client = ModbusTcpClient("127.0.0.1", port=port, timeout=2)
    client.connect()
    period = 1.0 / hz
    t0 = time.monotonic()
    n = reads = errors = 0
    while not stop.is_set():
        try:
            res = client.read_input_registers(offset, count=125, device_id=1)
            if res.isError():
                errors += 1
            else:
                reads += 1
        except Exception:
            errors += 1
        n += 1
        delay = t0 + n * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    client.close()
    out.put(("modbus", reads, errors))


def opcua_monitor(port: int, names: list[str], interval_ms: float, stop: MPEvent,
                  out: Any) -> None:
    """Subscribe to ``names`` at ``interval_ms`` and count data-change notifications."""
    import logging

    from asyncua import Client

    # asyncua's client logs its publish loop's "client is disconnected" race at close as an
    # error with a traceback; the result is reported through ``out`` instead
    logging.getLogger("asyncua").setLevel(logging.CRITICAL)

    class Handler:
        count = 0

        def datachange_notification(self, node: Any, val: Any, data: Any) -> None:
            Handler.count += 1

        def status_change_notification(self, status: Any) -> None:
            Handler.status = status

        status: Any = None

    async def run() -> None:
        async with Client(f"opc.tcp://127.0.0.1:{port}/plc", timeout=30) as client:
            sub = await client.create_subscription(interval_ms, Handler())
            nodes = [client.get_node(f"ns=2;s={n}") for n in names]
            await sub.subscribe_data_change(nodes)
            while not stop.is_set():
                await asyncio.sleep(0.1)
            await sub.delete()

    try:
        asyncio.run(run())
        # a BadShutdown at the very end is the server stopping, not an error
        status = Handler.status
        ok = status is None or "2148270080" in repr(status)
        out.put(("opcua", Handler.count, 0 if ok else repr(status)))
    except Exception as exc:
        out.put(("opcua", Handler.count, repr(exc)))


def bare_loop(period_s: float, seconds: float, out: Any, realtime: bool = False) -> None:
    """The comparison loop; ``realtime``: with the SCHED_FIFO priority the engine takes."""
    import os

    from bench.common import bare_sleep_loop

    if realtime:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
    out.put(("bare", bare_sleep_loop(period_s, seconds), 0))
