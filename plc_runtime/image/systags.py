"""The runtime's own tags: diagnostics and command bits, generated for every project.

PLC-wide tags are named ``plc.*`` and per-task tags ``task.<name>.*``; user tags may not use
these prefixes. Diagnostics are read-only input registers allocated upwards from
``project.system_tags.modbus_register_base`` (default 9000), alarms are discrete inputs and
commands are coils, both upwards from ``modbus_coil_base`` (default 9000). Command bits are
self-resetting: write TRUE, the engine acts at the next latch and writes FALSE back.

``plc.state`` / ``task.<name>.state`` codes: 0 STOP, 1 RUN, 2 FAULT.
"""

from __future__ import annotations

from collections.abc import Iterable

from .iectypes import IecType
from .tagspec import ModbusMap, TagSpec

STATE_STOP, STATE_RUN, STATE_FAULT = 0, 1, 2
STATE_NAMES = {STATE_STOP: "STOP", STATE_RUN: "RUN", STATE_FAULT: "FAULT"}
RESERVED_PREFIXES = ("plc.", "task.")

# (suffix, type, unit, description); shared by plc.* and task.<name>.*
_DIAG: tuple[tuple[str, IecType, str, str], ...] = (
    ("state", IecType.INT, "", "0 STOP, 1 RUN, 2 FAULT"),
    ("cycle_count", IecType.UDINT, "", "cycles run since start"),
    ("scan_time_ms", IecType.REAL, "ms", "duration of the last cycle"),
    ("scan_time_min_ms", IecType.REAL, "ms", "shortest cycle since start or reset"),
    ("scan_time_max_ms", IecType.REAL, "ms", "longest cycle since start or reset"),
    ("scan_time_mean_ms", IecType.REAL, "ms", "mean cycle duration"),
    ("lateness_ms", IecType.REAL, "ms", "wake-up lateness of the last cycle against its deadline"),
    ("lateness_max_ms", IecType.REAL, "ms", "largest wake-up lateness since start or reset"),
    ("lateness_p50_ms", IecType.REAL, "ms", "median wake-up lateness, sliding window"),
    ("lateness_p99_ms", IecType.REAL, "ms", "99th percentile wake-up lateness, sliding window"),
    ("overruns", IecType.UDINT, "", "cycles that ended after their next deadline"),
    ("skipped", IecType.UDINT, "", "deadlines skipped after overruns (skip policy)"),
)
_PLC_ALARMS = (
    ("fault", "a task is in FAULT"),
    ("retain_error", "the last retain commit failed: retained values not saved (retried)"),
)
_TASK_ALARMS = (("fault", "the task is in FAULT"), ("watchdog", "a program ran past watchdog_ms"))
_PLC_CMDS = (
    ("cmd_run", "TRUE: go to RUN (faulted tasks are reset)"),
    ("cmd_stop", "TRUE: go to STOP (outputs to their safe values)"),
    ("cmd_reset", "TRUE: reset faulted tasks to RUN"),
)
_TASK_CMDS = (
    ("cmd_run", "TRUE: this task to RUN (resets its fault)"),
    ("cmd_stop", "TRUE: this task to STOP"),
)


def system_tag_specs(
    task_names: Iterable[str], register_base: int = 9000, coil_base: int = 9000
) -> list[TagSpec]:
    specs: list[TagSpec] = []
    reg = register_base
    bit_in = coil_base
    coil = coil_base

    def add_group(
        prefix: str, alarms: tuple[tuple[str, str], ...], cmds: tuple[tuple[str, str], ...]
    ) -> None:
        nonlocal reg, bit_in, coil
        for suffix, typ, unit, desc in _DIAG:
            n = typ.info.registers
            specs.append(
                TagSpec(
                    name=f"{prefix}.{suffix}",
                    type=typ,
                    unit=unit,
                    description=desc,
                    modbus=ModbusMap("input_register", reg, n),
                    system=True,
                    opcua_path=_path(prefix, suffix),
                )
            )
            reg += n
        for suffix, desc in alarms:
            specs.append(
                TagSpec(
                    name=f"{prefix}.{suffix}",
                    type=IecType.BOOL,
                    description=desc,
                    modbus=ModbusMap("discrete_input", bit_in, 1),
                    system=True,
                    opcua_path=_path(prefix, suffix),
                )
            )
            bit_in += 1
        for suffix, desc in cmds:
            specs.append(
                TagSpec(
                    name=f"{prefix}.{suffix}",
                    type=IecType.BOOL,
                    description=desc,
                    access="readwrite",
                    modbus=ModbusMap("coil", coil, 1),
                    system=True,
                    opcua_path=_path(prefix, suffix),
                )
            )
            coil += 1

    add_group("plc", _PLC_ALARMS, _PLC_CMDS)
    for name in task_names:
        add_group(f"task.{name}", _TASK_ALARMS, _TASK_CMDS)
    return specs


def _path(prefix: str, suffix: str) -> str:
    return "/".join((*prefix.split("."), suffix))
