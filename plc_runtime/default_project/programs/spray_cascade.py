"""SprayCascade: the default program, the paper's cascade (flow loop over a pressure loop).

::

    flow target   q* = flow_sp · W_open / W_boom           (rate_mode FALSE)
                  q* = rate_sp · v · W_open / 600          (rate_mode TRUE; v in km/h)
    flow loop     Δq = FuzzyPID(q_ref, flow_pv)            q_ref: q* through the expected lag
    pressure SP   p* = ((q* + Δq) / K_open)²               (feedforward: the nozzle law)
    pressure loop pump = PIDCompact(p*, pressure raw word)

**Feedforward.** The nozzle law q = K √p, with K_open the coefficient of the open nozzles
(ISO size at 3 bar), turns the flow demand into the pressure that gives it. The flow loop
then only corrects what the model misses (clogging, wear, sensor offsets), with the same
loop gain at every operating point. It compares the flow reading with ``q_ref``, the
target passed through the lags the reading is expected to show (``reference_lags_s``: the
pressure loop and the flowmeter), so a setpoint step does not wind up its integral (a
two-degree-of-freedom structure). ``feedforward: false`` makes the fuzzy PID's output the
pressure setpoint itself (bar) against the raw target: the paper's plain cascade.

**Targets.** ``section_compensation`` scales the operator's flow setpoint (the full boom)
to the open width, so closing a section keeps the flow per nozzle (and the application
rate). In rate mode the target anticipates the ground speed by ``speed_lead_s``
(v + T dv/dt) to make up for the loop's lag while accelerating, and below
``spray.min_speed`` the sections close (standing or creeping: no rate to keep).

**Cadence.** The plant is stepped every scan (10 ms). The loops run as an S7 program
runs PID_Compact in a cyclic interrupt OB: the pressure loop every ``pressure_every``
scans (default 4: 40 ms, a fifth of the 0.2 s the pressure takes to rise to 63 %), the
flow loop, as the outer loop of a cascade should, slower: every ``flow_every`` scans
(default 8: 80 ms), on other scans than the pressure loop, so no scan carries both
blocks. Alarms, status pins, the PID's manual pins and client gain writes are handled
every ``status_every`` scans (10: 100 ms, an HMI's refresh); setpoints, sections and
command bits at each loop call.

**Spraying** (sections open) needs ``spray.enable``, no pressure-sensor trip, a pressure
PID that is not inactive (a failed tuning leaves it inactive, pump off: the sections close
and ``alarm.pressure_loop`` says why until SetMode(3)), a flow target above 0 and open
sections. Not spraying holds the pressure setpoint (spraying
resumes at once) and freezes the flow loop; when spraying resumes, its correction is held
for ``startup_hold_s`` while the pump comes up; while the PIDCompact tunes itself
(pretuning or fine tuning, started over its Mode pins) the pressure setpoint is held
where it was, as a cascade's outer loop must. ``spray.enable`` FALSE is the safe stop:
pump off (the PIDCompact is held in Reset, so its Mode returns with enable) and sections
closed; STOP and FAULT of the task give the same through the outputs' ``safe`` values.

**Sensor faults.** A raw word of 32767 (overflow, wire break) or -32768 (underflow) trips.
The PIDCompact reads ``io.pressure_raw`` at Input_PER, so on the pressure transducer its
configured error reaction acts (the default project: ActivateRecoverMode FALSE, inactive,
output 0); the program forces the pump off, closes the sections and sets
``alarm.pressure_sensor``. The trip latches: once the fault is gone, an acknowledgment
(``spray.alarm_ack`` or the PID's ErrorAck) clears the error and activates the PID's Mode
again (automatic). A flowmeter fault sets ``alarm.flow_sensor`` and freezes the flow
loop; spraying goes on under pressure control (the feedforward) while it lasts.

**Pieces.** This module holds the parameters and the cadence; the loops and the alarms are
their own modules: ``cascade_flow`` (targets, sections, the flow loop and the nozzle law),
``cascade_pressure`` (sensor trips and the pressure loop), ``cascade_alarms``,
``cascade_pins`` (the controllers' pins as tags) and ``cascade_tags`` (every tag name, in
``Params.tags``, with the default project's names as defaults).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDParams
from plc_runtime.blocks.fuzzy_vu import ContractionExpansion, VariableUniverse
from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams
from plc_runtime.blocks.pid_params import Scaling
from plc_runtime.program import Program, ScanContext, TagBinder

from .cascade_alarms import CascadeAlarms
from .cascade_flow import FlowLoop
from .cascade_pins import FuzzyPins, PIDCompactPins
from .cascade_pressure import PressureLoop
from .cascade_tags import CascadeTags

__all__ = ["SprayCascade"]


def _flow_pid() -> FuzzyPIDParams:
    # output: a flow correction, L/min. ke = 5: 1.2 L/min of error fills the universe.
    # ku * scale * 6 < 1 keeps every adjusted gain above 0 (relative scaling).
    return FuzzyPIDParams(
        kp0=0.3, ki0=2.0, kd0=0.0, ke=5.0, kec=0.8, ku=0.45, gain_scaling="relative",
        kp_scale=0.35, ki_scale=0.35, output_upper=5.0, output_lower=-5.0,
        derivative_on="measurement",
    )


def _flow_universe() -> VariableUniverse:
    return VariableUniverse(e=ContractionExpansion("power", tau=0.5, epsilon=0.1))


def _pressure_pid() -> PIDCompactParams:
    return PIDCompactParams(
        Gain=15.0, Ti=0.2, Td=0.0, InputPerOn=True,
        InputScaling=Scaling(UpperPointOut=10.0), InputUpperLimit=11.0, InputLowerLimit=-1.0,
        OutputUpperLimit=100.0, OutputLowerLimit=0.0, ActivateRecoverMode=False,
        FineTuneHysteresis=0.05,
    )


def _pressure_fuzzy() -> FuzzyPIDParams:
    return FuzzyPIDParams(kp0=15.0, ki0=75.0, ke=3.0, kec=0.3, ku=0.45,
                          gain_scaling="relative", kp_scale=0.35, ki_scale=0.35,
                          output_upper=100.0, output_lower=0.0, derivative_on="measurement")


class SprayCascade(Program):
    @dataclass(frozen=True)
    class Params:
        """Parameters of the cascade (the ``params:`` of the program in the project file).

        Parameters
        ----------
        flow_controller : "fuzzy" or "vufuzzy" (``flow_pid`` with ``flow_universe``).
        flow_pid : the flow loop's FuzzyPID; output L/min with the feedforward, else bar.
        flow_universe : the variable universes of "vufuzzy".
        pressure_controller : "pidcompact" or "fuzzy" (``pressure_fuzzy``, output %).
        pressure_pid, pressure_fuzzy : the pressure loop; PV bar, output pump speed %.
        flow_every, pressure_every, status_every : cadences, in scans (module docstring).
        feedforward : pressure setpoint from the nozzle law.
        reference_lags_s : the two lags (s) of the reference the flow loop compares with.
        pressure_min_bar, pressure_max_bar : limits of the pressure setpoint.
        section_width_m, nozzles_per_section : the boom, one entry per section.
        nozzle_lpm_at_3bar : nominal nozzle flow (ISO 10625: 0.4 L/min per size unit).
        section_compensation : scale the operator's flow setpoint to the open width.
        speed_lead_s : rate mode: anticipation of the ground speed, s.
        startup_hold_s : the flow correction is held this long when spraying starts,
        section_hold_s : and this long after a section opened or closed.
        pressure_high_delay_s, pressure_low_delay_s, flow_deviation_delay_s : alarm delays.
        flow_deviation : the flow-deviation alarm's limit, a fraction of the target.
        tags : the tag names it reads and writes (``CascadeTags``; defaults: the default
            project's names).
        """

        flow_controller: Literal["fuzzy", "vufuzzy"] = "fuzzy"
        flow_pid: FuzzyPIDParams = field(default_factory=_flow_pid)
        flow_universe: VariableUniverse = field(default_factory=_flow_universe)
        pressure_controller: Literal["pidcompact", "fuzzy"] = "pidcompact"
        pressure_pid: PIDCompactParams = field(default_factory=_pressure_pid)
        pressure_fuzzy: FuzzyPIDParams = field(default_factory=_pressure_fuzzy)
        flow_every: int = 8
        pressure_every: int = 4
        status_every: int = 10
        feedforward: bool = True
        reference_lags_s: tuple[float, float] = (0.28, 0.1)
        pressure_min_bar: float = 0.0
        pressure_max_bar: float = 5.8
        section_width_m: tuple[float, ...] = (2.0, 2.0, 2.0)
        nozzles_per_section: tuple[int, ...] = (4, 4, 4)
        nozzle_lpm_at_3bar: float = 0.40
        section_compensation: bool = True
        speed_lead_s: float = 0.2
        startup_hold_s: float = 1.0
        section_hold_s: float = 0.3
        pressure_high_delay_s: float = 1.0
        pressure_low_delay_s: float = 2.0
        flow_deviation_delay_s: float = 2.0
        flow_deviation: float = 0.10
        tags: CascadeTags = field(default_factory=CascadeTags)

        def __post_init__(self) -> None:
            n = len(self.section_width_m)
            if n == 0 or len(self.nozzles_per_section) != n:
                raise ValueError(
                    "section_width_m and nozzles_per_section need one entry per section "
                    f"(got {n} and {len(self.nozzles_per_section)})"
                )
            if min(self.section_width_m) <= 0 or min(self.nozzles_per_section) < 1:
                raise ValueError("section widths must be > 0 m and sections need a nozzle")
            if min(self.flow_every, self.pressure_every, self.status_every) < 1:
                raise ValueError("flow_every, pressure_every and status_every must be >= 1")
            if not 0.0 <= self.pressure_min_bar < self.pressure_max_bar:
                raise ValueError("need 0 <= pressure_min_bar < pressure_max_bar")
            if min(*self.reference_lags_s, self.startup_hold_s, self.section_hold_s,
                   self.speed_lead_s) < 0:
                raise ValueError("reference lags, hold times and speed_lead_s must be >= 0 s")
            if self.nozzle_lpm_at_3bar <= 0:
                raise ValueError("nozzle_lpm_at_3bar must be > 0 L/min")
            if not 0.0 < self.flow_deviation < 1.0:
                raise ValueError("flow_deviation is a fraction of the target, in (0, 1)")

    params: Params

    # ------------------------------------------------------------------ setup

    def setup(self, io: TagBinder) -> None:
        p = self.params
        t = p.tags
        self.flow_pv = io.real(t.flow_pv)
        self.pressure_pv = io.real(t.pressure_pv)
        self.speed = io.real(t.speed)
        self.flow_ref = io.real(t.flow_ref, write=True)
        self.rate_pv = io.real(t.rate_pv, write=True)
        self.alarms = CascadeAlarms(
            io, t, p.pressure_high_delay_s, p.pressure_low_delay_s, p.flow_deviation_delay_s
        )
        self.flow = FlowLoop(io, p)
        pfuzzy = FuzzyPID(p.pressure_fuzzy) if p.pressure_controller == "fuzzy" else None
        self.pressure = PressureLoop(io, t, p.pressure_pid, pfuzzy, self.alarms)
        self._fe, self._pe, self._se = p.flow_every, p.pressure_every, p.status_every
        self._pphase = 1 % p.pressure_every  # interleaved with the flow loop
        self._reset_state()

    # the blocks, for tests and tools
    @property
    def pid(self) -> PIDCompact:
        return self.pressure.pid

    @property
    def flow_pins(self) -> FuzzyPins:
        return self.flow.pins

    @property
    def pid_pins(self) -> PIDCompactPins:
        return self.pressure.pins

    def _reset_state(self) -> None:
        """At start and at a return to RUN: fresh loops (the sensor trips stay latched)."""
        self.n_scan = 0
        self.flow_dt = self.press_dt = self.status_dt = 0.0
        self.pressure.reset()
        self.flow.reset()

    # ------------------------------------------------------------------ scan

    def scan(self, ctx: ScanContext) -> None:
        dt = ctx.dt_s
        if ctx.first_scan and ctx.cycle > 1:  # back in RUN after STOP or FAULT
            self._reset_state()
            self.flow.pins.block.reset()
            self.pressure.hold_reset = True  # one call with Reset: the PID restarts inactive
            dt = min(dt, 0.1)
        n = self.n_scan = self.n_scan + 1
        self.flow_dt += dt
        self.press_dt += dt
        self.status_dt += dt
        if n % self._pe == self._pphase:
            self._pressure_step()
        if n % self._fe == 0:
            self._flow_step()
        if n % self._se == 0:
            self._status_step()

    def _pressure_step(self) -> None:
        dt, self.press_dt = self.press_dt, 0.0
        loop = self.pressure
        run = loop.supervise()
        if self.flow.spraying and not run:
            self._flow_step()  # close the sections now, not at the flow loop's next turn
        loop.control(dt, self.flow.p_sp, run)
        if self.flow.spraying and loop.stopped:
            self._flow_step()  # the PID went inactive (pump off): close them now too

    def _flow_step(self) -> None:
        dt, self.flow_dt = self.flow_dt, 0.0
        loop = self.pressure
        self.flow.step(dt, loop.run and not loop.stopped, loop.q_bad, loop.tuning)

    def _status_step(self) -> None:
        """Alarms, status pins, gain tags a client wrote, display values."""
        dt, self.status_dt = self.status_dt, 0.0
        flow = self.flow
        q_pv = flow.q_pv
        spraying = flow.spraying
        self.alarms.step(dt, self.pressure_pv.value, q_pv, flow.q_target, spraying,
                         self.params.flow_deviation)
        flow.publish(spraying)
        self.pressure.publish()
        self.flow_ref.value = flow.q_ref
        v = self.speed.value
        w = flow.w_open
        self.rate_pv.value = 600.0 * q_pv / (v * w) if spraying and v > 0.0 else 0.0
