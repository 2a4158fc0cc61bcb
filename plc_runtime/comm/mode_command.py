"""Mode commands to a PIDCompact instance: taken exactly once by the block, or refused.

A mode command (SetMode(m), StartPretuning = Mode 1, StartFineTuning = Mode 2) is the
write {Mode: m, ModeActivate: TRUE} of the instance's pins; the owning program hands it to
the block at the block's next call and resets ModeActivate. A door that answers a client
(an OPC UA method today, the HMI's faceplate later) runs it with ``run_mode_command``,
which answers only once the outcome shows in the snapshots:

============  ==============================================================  ==========
outcome       seen as                                                         nothing
                                                                              written?
============  ==============================================================  ==========
taken         the State pin shows the mode                                    (taken)
not_running   the task of the instance's program is not in RUN               yes
locked        ManualEnable is TRUE (it forces manual, ModeActivate is         yes
              ignored), or the block's Warning gains 0010h (Reset held) or
              0080h (not a mode)                                              withdrawn
refused       the block's ErrorBits gain a bit while State is not the mode    withdrawn
              (e.g. 0020h: pretuning requested during fine tuning)
timeout       none of these within ``timeout_s``                              withdrawn
============  ==============================================================  ==========

"Withdrawn": the command is taken back with {Mode: the Mode before, ModeActivate: FALSE},
so a refused command never acts later (a Mode pin is an in/out pin: the block takes a new
value even without ModeActivate). A command whose State already is the mode is a no-op
and taken at once. Commands to one instance run one at a time (``ModeCommander`` holds a
lock per instance), so that a second command never replaces a first one that the block has
not taken yet. Without a State pin nothing can be seen: the command is written and taken
as queued.

Every write goes through the acknowledged door (``comm.ack.WriteDoor``): the command is
latched before its outcome is awaited, and a command the engine does not latch in time is
refused by the door (``WriteRejected`` 'timeout', never applied later). The outcome is then
read from the gateway's latest snapshots, the same in-process and over the process split.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from ..image.systags import STATE_NAMES, STATE_RUN
from ..image.tags import Snapshot, validate_writes
from ..project.loader import InstanceSpec
from .ack import WriteDoor

__all__ = ["MODE_TIMEOUT_S", "ModeCommander", "ModeResult"]

log = logging.getLogger("plc_runtime.comm")

# The cascade's pressure loop takes a command within 40 ms (80 ms right after another).
# Longer waits hurt: asyncua serves a connection's requests one after the other, and its
# client gives up on a connection whose 1 s watchdog read is not answered within 1 s.
MODE_TIMEOUT_S = 0.5
POLL_S = 0.004
WARN_MODE_LOCKED, WARN_INVALID_MODE = 0x0010, 0x0080  # PIDCompact's Warning bits

Outcome = Literal["taken", "not_running", "locked", "refused", "timeout"]


@dataclass(frozen=True)
class ModeResult:
    outcome: Outcome
    reason: str = ""

    @property
    def taken(self) -> bool:
        return self.outcome == "taken"


@dataclass(frozen=True)
class _Pins:
    mode: str
    activate: str
    state: str | None
    warning: str | None
    error_bits: str | None
    manual: str | None
    task_state: str | None

    @classmethod
    def of(cls, inst: InstanceSpec, task_state: str | None) -> _Pins | None:
        mode, activate = inst.pin("Mode"), inst.pin("ModeActivate")
        if mode is None or activate is None:
            return None
        return cls(mode, activate, inst.pin("State"), inst.pin("Warning"),
                   inst.pin("ErrorBits"), inst.pin("ManualEnable"), task_state)


def _get(snap: Snapshot, name: str | None, default: int = 0) -> int:
    return int(snap[name]) if name is not None else default


class ModeCommander:
    """Runs mode commands through a write door; ``program_tasks``: program -> task name."""

    def __init__(
        self,
        door: WriteDoor,
        program_tasks: Mapping[str, str],
        timeout_s: float = MODE_TIMEOUT_S,
    ) -> None:
        self.door = door
        self.gateway = door.gateway
        self.program_tasks = dict(program_tasks)
        self.timeout_s = timeout_s
        self._locks: dict[str, asyncio.Lock] = {}

    def supported(self, inst: InstanceSpec) -> bool:
        return _Pins.of(inst, None) is not None

    async def run(self, inst: InstanceSpec, mode: int, source: str = "client") -> ModeResult:
        """Write the command and wait for its outcome (WriteRejected if the write is bad)."""
        task = self.program_tasks.get(inst.program)
        pins = _Pins.of(inst, f"task.{task}.state" if task is not None else None)
        if pins is None:
            raise LookupError(f"instance '{inst.name}' has no Mode and ModeActivate pins")
        # a bad Mode is refused before anything else (WriteRejected, the tag's range)
        validate_writes(self.gateway.layout, {pins.mode: mode, pins.activate: True},
                        allow_read_only=True)
        lock = self._locks.setdefault(inst.name, asyncio.Lock())
        async with lock:
            return await self._run(pins, mode, source)

    async def _run(self, pins: _Pins, mode: int, source: str) -> ModeResult:
        gw = self.gateway
        loop = asyncio.get_running_loop()
        end = loop.time() + self.timeout_s
        before = gw.snapshot()
        while before[pins.activate]:  # another door's command is still on its way
            if loop.time() >= end:
                return ModeResult("timeout", "a mode command from elsewhere is still pending")
            await asyncio.sleep(POLL_S)
            before = gw.snapshot()
        refusal = self._precheck(pins, before)
        if refusal is not None:
            return refusal
        old_mode = int(before[pins.mode])
        # answered once latched; a refusal (the engine did not latch it) propagates
        await self.door.write({pins.mode: mode, pins.activate: True}, source=source,
                              allow_read_only=True)
        if pins.state is None or before[pins.state] == mode:
            return ModeResult("taken")  # nothing to see, or a no-op
        warn0, err0 = _get(before, pins.warning), _get(before, pins.error_bits)
        while loop.time() < end:
            await asyncio.sleep(POLL_S)
            result = self._outcome(pins, mode, gw.snapshot(), warn0, err0)
            if result is not None:
                if not result.taken:
                    await self._withdraw(pins, old_mode, source)
                return result
        await self._withdraw(pins, old_mode, source)
        if gw.snapshot()[pins.state] == mode:  # taken in the meantime after all
            await self._write({pins.mode: mode}, source)
            return ModeResult("taken")
        return ModeResult("timeout", f"the block did not take Mode {mode} within "
                          f"{self.timeout_s:g} s; the command was withdrawn")

    @staticmethod
    def _precheck(pins: _Pins, snap: Snapshot) -> ModeResult | None:
        if pins.task_state is not None and snap[pins.task_state] != STATE_RUN:
            state = STATE_NAMES.get(int(snap[pins.task_state]), "?")
            return ModeResult("not_running", f"the program's task is in {state}")
        if pins.manual is not None and snap[pins.manual]:
            return ModeResult("locked", "ManualEnable is TRUE (it forces manual)")
        return None

    @staticmethod
    def _outcome(
        pins: _Pins, mode: int, snap: Snapshot, warn0: int, err0: int
    ) -> ModeResult | None:
        assert pins.state is not None
        if snap[pins.state] == mode:
            return ModeResult("taken")
        new_warn = _get(snap, pins.warning) & ~warn0
        if new_warn & WARN_MODE_LOCKED:
            return ModeResult("locked", "the block's Reset or ManualEnable holds it (0010h)")
        if new_warn & WARN_INVALID_MODE:
            return ModeResult("locked", f"{mode} is not a mode of the block (0080h)")
        new_err = _get(snap, pins.error_bits) & ~err0
        if new_err:
            return ModeResult("refused", f"the block answered with ErrorBits {new_err:04X}h")
        return None

    async def _withdraw(self, pins: _Pins, old_mode: int, source: str) -> None:
        await self._write({pins.mode: old_mode, pins.activate: False}, source)

    async def _write(self, writes: dict[str, object], source: str) -> None:
        try:
            await self.door.write(writes, source=source, allow_read_only=True)
        except Exception as exc:  # the engine is gone: nothing can act on the command either
            log.warning("withdrawing a mode command failed: %s", exc)
