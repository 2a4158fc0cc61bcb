"""The client-facing pins of the spray cascade's two controllers, as tags.

The project's ``instances:`` section names these tags as the pins of an OPC UA object per
controller; the OPC UA server maps the instance's methods to pin writes (SetMode(m) ->
Mode = m and ModeActivate; StartPretuning -> Mode 1 + ModeActivate; StartFineTuning ->
Mode 2 + ModeActivate; AcknowledgeError -> ErrorAck). So the program reads the command
pins every scan, hands them to the block, and writes the command bits back to FALSE once
it acted on them (self-resetting, as the S7 HMI faceplate expects).

Mode is an in/out pin: the program writes the block's Mode back to it (a tuning's start
and end change it), but only over a value the block has already seen. A client's Mode
written between two calls of the block stays until the block has taken it, whatever the
cadences of the status publish and of the loop (issue 19: a write-back at the status
cadence used to put the old Mode back before the loop's next call, and the command was
lost). Two mode commands written before the block's next call are one command, the last.

Values are written only when they change (a comparison costs less than a numpy store), and
a gain tag a client wrote is told apart from one the block wrote by the float32 value the
program last stored there (REAL tags round to float32).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import replace

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDOutputs
from plc_runtime.blocks.pid_compact import PIDCompact, PIDOutputs, PIDParamError
from plc_runtime.image.tags import FloatHandle
from plc_runtime.program import TagBinder

__all__ = ["FuzzyPins", "PIDCompactPins"]


class PIDCompactPins:
    """Tags ``PREFIX.Pin`` of one PIDCompact (prefix e.g. ``pid.pressure``).

    Commands (client-writable): Mode, ModeActivate, ErrorAck, ManualEnable, ManualValue,
    Gain, Ti, Td. Status (written by the program): State, Error, ErrorBits, Warning,
    SUT_State, TIR_State, ProgressStatus.
    """

    def __init__(self, io: TagBinder, prefix: str, pid: PIDCompact) -> None:
        p = prefix + "."
        self.pid = pid
        self.mode = io.int(p + "Mode", write=True)
        self.activate = io.bool(p + "ModeActivate", write=True)
        self.ack = io.bool(p + "ErrorAck", write=True)
        self.manual = io.bool(p + "ManualEnable")
        self.manual_value = io.real(p + "ManualValue")
        self.gains = (
            io.real(p + "Gain", write=True),
            io.real(p + "Ti", write=True),
            io.real(p + "Td", write=True),
        )
        self.state = io.int(p + "State", write=True)
        self.error = io.bool(p + "Error", write=True)
        self.error_bits = io.int(p + "ErrorBits", write=True)
        self.warning = io.int(p + "Warning", write=True)
        self.sut = io.int(p + "SUT_State", write=True)
        self.tir = io.int(p + "TIR_State", write=True)
        self.progress = io.real(p + "ProgressStatus", write=True)
        # cold start: the project's parameters; a warm start's retained values replace them
        self._shown = [math.nan] * 3
        self._synced = pid.gains
        self._sync()
        self.mode.value = pid.state.Mode
        self._last: tuple[int, bool, int, int, int, int, float] | None = None

    def _sync(self) -> None:
        """Show the gains in use in the gain tags."""
        g = self._synced = self.pid.gains
        for i, (h, v) in enumerate(zip(self.gains, (g.Gain, g.Ti, g.Td), strict=True)):
            h.value = v
            self._shown[i] = h.value  # as float32 rounded it

    def apply_gain_writes(self) -> None:
        """``retune`` the block with the gain tags a client changed (before ``publish``)."""
        hg, hti, htd = self.gains
        g, ti, td = hg.value, hti.value, htd.value
        shown = self._shown
        if g == shown[0] and ti == shown[1] and td == shown[2]:
            return
        # refused (e.g. during tuning): the tags show the gains in use again
        with contextlib.suppress(PIDParamError, ValueError):
            self.pid.retune(Gain=g, Ti=ti, Td=td)
        self._sync()

    def publish(self, out: PIDOutputs) -> None:
        """Write the status pins (those that changed) and the gains after a tuning."""
        status = (
            out.State,
            out.Error,
            out.ErrorBits,
            out.Warning,
            out.SUT_State,
            out.TIR_State,
            out.ProgressStatus,
        )
        if status != self._last:
            self._last = status
            self.state.value = out.State
            self.error.value = out.Error
            self.error_bits.value = out.ErrorBits
            self.warning.value = out.Warning
            self.sut.value = out.SUT_State
            self.tir.value = out.TIR_State
            self.progress.value = out.ProgressStatus
            if self.pid.gains != self._synced:  # a tuning changed them
                self._sync()
        pin = self.mode.value
        if out.Mode != pin and pin == self.pid.state.mode_pin:
            # the block's Mode goes back to the in/out pin only over a value the block has
            # seen: a client's Mode that is still on its way to the block (written between
            # two calls of it) is never overwritten, so a mode command is never lost
            self.mode.value = out.Mode


class FuzzyPins:
    """Tags ``PREFIX.Pin`` of one FuzzyPID (prefix e.g. ``pid.flow``).

    Commands: Kp0, Ki0, Kd0 (base gains), FuzzyEnable, ManualEnable, ManualValue.
    Status: Output, Kp, Ki, Kd (the gains in use), dKp, dKi, dKd (the fuzzy corrections),
    e_q, ec_q (the quantised inputs the rules saw).
    """

    def __init__(self, io: TagBinder, prefix: str, block: FuzzyPID) -> None:
        p = prefix + "."
        self.block = block
        self.base = (
            io.real(p + "Kp0", write=True),
            io.real(p + "Ki0", write=True),
            io.real(p + "Kd0", write=True),
        )
        self.fuzzy_enable = io.bool(p + "FuzzyEnable")
        self.manual = io.bool(p + "ManualEnable")
        self.manual_value = io.real(p + "ManualValue")
        self.output = io.real(p + "Output", write=True)
        self._status: list[FloatHandle] = [
            io.real(p + name, write=True)
            for name in ("Kp", "Ki", "Kd", "dKp", "dKi", "dKd", "e_q", "ec_q")
        ]
        self._shown = [math.nan] * 3
        self._store_base(block.params.base_gains())
        self.last: FuzzyPIDOutputs | None = None

    def _store_base(self, values: tuple[float, float, float]) -> None:
        for i, (h, v) in enumerate(zip(self.base, values, strict=True)):
            h.value = v
            self._shown[i] = h.value

    def apply_gain_writes(self) -> FuzzyPID:
        """A new block (same state, same query table) if a client changed a base gain."""
        kp, ki, kd = (h.value for h in self.base)
        s = self._shown
        if kp == s[0] and ki == s[1] and kd == s[2]:
            return self.block
        old = self.block
        try:
            params = replace(old.params, kp0=kp, ki0=ki, kd0=kd, ti_s=None, td_s=None)
            self.block = FuzzyPID(params, old.state)
        except ValueError:
            pass  # a negative or non-finite gain: keep the block, show its gains again
        self._store_base(self.block.params.base_gains())
        return self.block

    def publish_status(self) -> None:
        """Write the outputs of the last step (``last``) to the status tags."""
        out = self.last
        if out is None:
            return
        self.output.value = out.output
        h = self._status
        h[0].value = out.kp
        h[1].value = out.ki
        h[2].value = out.kd
        h[3].value = out.dkp
        h[4].value = out.dki
        h[5].value = out.dkd
        h[6].value = out.e_q
        h[7].value = out.ec_q
