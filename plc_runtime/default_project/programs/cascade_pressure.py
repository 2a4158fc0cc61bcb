"""The cascade's inner loop: line pressure -> pump speed, with the sensor trips.

Each call (every ``pressure_every`` scans) has two halves, so that the program can close
the sections between them when spraying must stop:

1. ``supervise()``: the raw words of both sensors (32767 overflow / wire break, -32768
   underflow), the latched trips and their acknowledgment; returns whether the pump may
   run (``spray.enable`` and no pressure trip);
2. ``control(dt, p_sp, run)``: one call of the PIDCompact (or of the FuzzyPID of
   ``pressure_controller: fuzzy``) with the pressure setpoint of the flow loop.

A trip latches until acknowledged (``spray.alarm_ack`` or the PID's ErrorAck) once the
fault is gone; the acknowledgment activates the PID's Mode again. A reaction that returns
to automatic by itself (ActivateRecoverMode) is held in manual at 0 until then.

The PIDCompact inactive while spraying is enabled (a failed tuning: with
ActivateRecoverMode FALSE, the project's choice, it goes inactive with output 0; any
other error reaction; Mode 0) is treated as a trip: ``stopped`` makes the program close
the sections, and ``alarm.pressure_loop`` is set until the PID runs again (SetMode(3),
bumpless from the pump at 0). Spraying with the pump off would put an unmetered dribble
on the crop and raise the pressure-low and flow alarms two seconds later.
"""

from __future__ import annotations

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs
from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs, PIDOutputs
from plc_runtime.blocks.pid_params import (
    AUTOMATIC,
    FINE_TUNING,
    INACTIVE,
    MANUAL,
    PRETUNING,
)
from plc_runtime.program import TagBinder

from .cascade_alarms import CascadeAlarms
from .cascade_pins import PIDCompactPins
from .cascade_tags import CascadeTags

__all__ = ["RAW_OVERFLOW", "RAW_UNDERFLOW", "PressureLoop"]

RAW_OVERFLOW, RAW_UNDERFLOW = 32767, -32768
TUNING = (PRETUNING, FINE_TUNING)
_new = tuple.__new__  # builds the PIDInputs NamedTuple without its Python-level __new__


class PressureLoop:
    """The pressure loop of one cascade; ``pfuzzy`` is set for ``pressure_controller: fuzzy``."""

    def __init__(
        self,
        io: TagBinder,
        tags: CascadeTags,
        pid_params: PIDCompactParams,
        pfuzzy: FuzzyPID | None,
        alarms: CascadeAlarms,
    ) -> None:
        self.enable = io.bool(tags.enable)
        self.alarm_ack = io.bool(tags.alarm_ack, write=True)
        self.pressure_pv = io.real(tags.pressure_pv)
        self.raw_p = io.int(tags.pressure_raw)
        self.raw_q = io.int(tags.flow_raw)
        self.pump = io.real(tags.pump_speed, write=True)
        self.alarms = alarms
        self.pid = PIDCompact(pid_params)
        self.pins = PIDCompactPins(io, tags.pressure_pid, self.pid)
        self.pfuzzy = pfuzzy
        self.trip_p = self.trip_q = self.restart_pid = self.held = False
        self._act_given = False  # ModeActivate as given to the block at its last call
        self.pid_out: PIDOutputs | None = None
        self.pid_per = pid_params.InputPerOn
        self.read_commands()
        self.reset()

    def reset(self) -> None:
        """At start and at a return to RUN (the trips stay latched)."""
        self.enabled = False
        self.run = False
        self.q_bad = False
        self.hold_reset = False
        # what supervise() read, for control() in the same call
        self._activate = self._pid_ack = self._p_bad = self._ack = False
        self._raw_p = 0

    @property
    def tuning(self) -> bool:
        """Whether the PIDCompact is tuning itself (the flow loop must hold its setpoint)."""
        return self.pfuzzy is None and self.pid.state.State in TUNING

    @property
    def stopped(self) -> bool:
        """Whether the PIDCompact is inactive (pump off): nothing may spray."""
        return self.pfuzzy is None and self.pid.state.State == INACTIVE

    # ------------------------------------------------------------------ commands, trips

    def read_commands(self) -> None:
        """The PID's manual pins and Mode (read at the status cadence and with ModeActivate:
        a client's manual value needs no 10 ms answer; Mode is read at every call too)."""
        pins = self.pins
        self.pid_manual = pins.manual.value
        self.pid_manual_value = pins.manual_value.value
        self.pid_mode = pins.mode.value

    def supervise(self) -> bool:
        """Sensors, trips and acknowledgment; returns whether the pump may run."""
        enable = self.enabled = self.enable.value
        raw_p = self._raw_p = self.raw_p.value
        raw_q = self.raw_q.value
        p_bad = raw_p >= RAW_OVERFLOW or raw_p <= RAW_UNDERFLOW
        self.q_bad = q_bad = raw_q >= RAW_OVERFLOW or raw_q <= RAW_UNDERFLOW
        pins = self.pins
        self._activate = pins.activate.value
        pid_ack = self._pid_ack = pins.ack.value
        ack = pid_ack or self.alarm_ack.value
        if ack or p_bad or q_bad or self.trip_p or self.trip_q:
            self._trips(p_bad, q_bad)
        self._p_bad = p_bad
        self._ack = ack
        run = self.run = enable and not self.trip_p
        return run

    def _trips(self, p_bad: bool, q_bad: bool) -> None:
        """Latch the sensor trips; an acknowledgment clears those whose fault is gone."""
        pid_ack = self.pins.ack.value
        op_ack = self.alarm_ack.value
        ack = pid_ack or op_ack
        trip_p = self.trip_p or p_bad
        trip_q = self.trip_q or q_bad
        if ack:
            if op_ack:
                self.alarm_ack.value = False
            if trip_p and not p_bad:
                trip_p = False
                # the error reaction left the PID inactive: activate its Mode again
                self.restart_pid = True
            if trip_q and not q_bad:
                trip_q = False
        if trip_p != self.trip_p or trip_q != self.trip_q:
            self.trip_p, self.trip_q = trip_p, trip_q
            self.alarms.set_trips(trip_p, trip_q)

    # ------------------------------------------------------------------ the controller

    def control(self, dt: float, p_sp: float, run: bool) -> None:
        """One call of the controller with the pressure setpoint ``p_sp`` (bar)."""
        pins = self.pins
        activate = self._activate
        if self.pfuzzy is not None:
            self._fuzzy_step(dt, p_sp, run)
        else:
            activate = self._pid_step(dt, p_sp, run, activate)
        if activate and pins.activate.value:  # taken: the command bit resets itself
            pins.activate.value = False
            if self.pid_out is not None and self.pfuzzy is None:
                pins.publish(self.pid_out)  # a client waits to see the mode it commanded
        if self._pid_ack:
            pins.ack.value = False

    def _pid_step(self, dt: float, p_sp: float, run: bool, activate: bool) -> bool:
        pid = self.pid
        enable = self.enabled
        if activate:
            self.read_commands()
        else:  # the in/out Mode pin at every call: a withdrawn command is undone at once
            self.pid_mode = self.pins.mode.value
        manual, man_value, mode = self.pid_manual, self.pid_manual_value, self.pid_mode
        if self.trip_p and enable and (
            self.held or (not self._p_bad and pid.state.State == AUTOMATIC)
        ):
            # a reaction that returns to automatic by itself (recover mode): hold it in
            # manual at 0 until the acknowledgment, then back to its Mode, bumpless
            self.held = True
            manual, man_value = True, 0.0
        elif self.held:
            self.held = False
        if self.restart_pid:
            self.restart_pid = False
            activate = True
        if activate and self._act_given:
            # the block acts on ModeActivate's rising edge: a command right after one it
            # took at its last call waits for the next call (ModeActivate stays TRUE)
            activate = False
            self.restart_pid = self.restart_pid or not self._activate
        self._act_given = activate
        reset = not enable or self.hold_reset
        self.hold_reset = False
        # Input is read only without Input_PER (the default project scales the raw word)
        pv = self.pressure_pv.value if not self.pid_per else 0.0
        out = pid.step(
            _new(PIDInputs, (p_sp, pv, self._raw_p, 0.0, manual, man_value, self._ack, reset,
                             activate, mode)),
            dt,
        )
        self.pump.value = out.Output if run else 0.0
        self.pid_out = out
        # a failed tuning or another error reaction (or Mode 0) left the pump off while
        # spraying is enabled: an alarm, and the program closes the sections
        self.alarms.set_loop_inactive(enable and out.State == INACTIVE and not self.trip_p)
        return activate

    def _fuzzy_step(self, dt: float, p_sp: float, run: bool) -> None:
        """The pressure loop on a FuzzyPID; the PID's State pin shows 0, 3 or 4."""
        block = self.pfuzzy
        assert block is not None
        pins = self.pins
        if not run:
            block.reset()
            self.pump.value = 0.0
            state = INACTIVE
        else:
            manual = pins.manual.value
            out = block.step(
                FuzzyPIDInputs(p_sp, self.pressure_pv.value, manual, pins.manual_value.value),
                dt,
            )
            self.pump.value = out.output
            state = MANUAL if manual else AUTOMATIC
        if pins.state.value != state:
            pins.state.value = state

    def publish(self) -> None:
        """At the status cadence: manual pins, gain writes, status pins."""
        pins = self.pins
        self.read_commands()
        pins.apply_gain_writes()
        if self.pid_out is not None:
            pins.publish(self.pid_out)
