"""The cascade's outer loop: the flow target, the sections, and the pressure setpoint.

::

    flow target   q* = flow_sp · W_open / W_boom           (rate_mode FALSE)
                  q* = rate_sp · v · W_open / 600          (rate_mode TRUE; v in km/h)
    flow loop     Δq = FuzzyPID(q_ref, flow_pv)            q_ref: q* through the expected lag
    pressure SP   p* = ((q* + Δq) / K_open)²               (feedforward: the nozzle law)

One ``step`` (every ``flow_every`` scans, or at once when spraying must stop) reads the
section switches, computes the target, opens or closes the section valves, and runs the
FuzzyPID while spraying; the pressure loop reads ``p_sp``. See ``spray_cascade`` for why.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs
from plc_runtime.program import TagBinder

from .cascade_pins import FuzzyPins

if TYPE_CHECKING:
    from .spray_cascade import SprayCascade

__all__ = ["FlowLoop"]


class FlowLoop:
    """The flow loop of one cascade, with its parameters (``SprayCascade.Params``)."""

    def __init__(self, io: TagBinder, params: SprayCascade.Params) -> None:
        p = self.params = params
        t = p.tags
        n = self.n_sec = len(p.section_width_m)
        self.width_m = p.section_width_m
        self.boom_width_m = sum(p.section_width_m)
        k_nozzle = p.nozzle_lpm_at_3bar / math.sqrt(3.0)
        self.k_section = tuple(k_nozzle * c for c in p.nozzles_per_section)
        self.rate_mode = io.bool(t.rate_mode)
        self.flow_sp = io.real(t.flow_sp)
        self.rate_sp = io.real(t.rate_sp)
        self.min_speed = io.real(t.min_speed)
        self.section_on = [io.bool(t.section(t.section_switch, j + 1)) for j in range(n)]
        self.speed = io.real(t.speed)
        self.flow_pv = io.real(t.flow_pv)
        self.valves = [io.bool(t.section(t.section_valve, j + 1), write=True) for j in range(n)]
        self.spraying_tag = io.bool(t.spraying, write=True)
        self.pressure_sp = io.real(t.pressure_sp, write=True)
        self.flow_target = io.real(t.flow_target, write=True)
        self.open_width = io.real(t.open_width, write=True)
        flow_params = p.flow_pid
        if p.flow_controller == "vufuzzy":
            flow_params = replace(flow_params, universe=p.flow_universe)
        self.pins = FuzzyPins(io, t.flow_pid, FuzzyPID(flow_params))
        self.reset()

    def reset(self) -> None:
        """At start and at a return to RUN: a fresh loop, sections closed."""
        self.q_pv = 0.0
        self.p_sp = 0.0
        self.q_target = 0.0
        self.w_open = self.k_open = 0.0
        self.q_ref1 = self.q_ref = 0.0
        self._ref_dt = -1.0
        self._ref_a = (0.0, 0.0)
        self.v_prev = math.nan
        self.spraying = False
        self.valve_cmd: tuple[bool, ...] = (False,) * self.n_sec
        self.flow_held = True
        self.hold_left = 0.0

    # ------------------------------------------------------------------ target, sections

    def _target(self, dt: float, w_open: float) -> float:
        p = self.params
        if self.rate_mode.value:
            v = self.speed.value
            v_ff = v
            if p.speed_lead_s > 0.0 and dt > 0.0 and self.v_prev == self.v_prev:
                v_ff = max(0.0, v + p.speed_lead_s * (v - self.v_prev) / dt)
            self.v_prev = v
            if v < self.min_speed.value or v <= 0.0:
                return 0.0
            return self.rate_sp.value * v_ff * w_open / 600.0
        self.v_prev = math.nan
        if p.section_compensation:
            return self.flow_sp.value * w_open / self.boom_width_m
        return self.flow_sp.value if w_open > 0.0 else 0.0

    def step(self, dt: float, may_spray: bool, q_bad: bool, tuning: bool) -> None:
        """``may_spray``: the pressure loop runs; ``q_bad``: the flowmeter is in fault;
        ``tuning``: the pressure PID tunes itself (hold the pressure setpoint)."""
        on = [h.value for h in self.section_on]
        w_open = k_open = 0.0
        for j in range(self.n_sec):
            if on[j]:
                w_open += self.width_m[j]
                k_open += self.k_section[j]
        q_target = self._target(dt, w_open)
        spraying = may_spray and q_target > 0.0 and k_open > 0.0
        if spraying and dt > 0.0:
            if tuning:  # the pressure loop is being tuned: its setpoint must stay put
                self.flow_held = True
            else:
                self._loop(dt, q_target, k_open, q_bad)
        elif not spraying:
            self.flow_held = True
            self.q_ref1 = self.q_ref = self.k_open = 0.0
        self.spraying = spraying
        self.w_open = w_open
        if q_target != self.q_target:
            self.q_target = q_target
            self.flow_target.value = q_target
        cmd = tuple([spraying and o for o in on])
        if cmd != self.valve_cmd:
            self.valve_cmd = cmd
            for h, c in zip(self.valves, cmd, strict=True):
                h.value = c
            self.spraying_tag.value = spraying
            self.open_width.value = w_open if spraying else 0.0

    # ------------------------------------------------------------------ the loop

    def _reference(self, dt: float, q_target: float, k_open: float) -> float:
        """The target through the lags the reading is expected to show (feedforward)."""
        p = self.params
        if k_open != self.k_open and self.k_open > 0.0:
            # a section opened or closed: at the same pressure the true flow follows
            # within the valve's 50 ms, the reading with the flowmeter's lag; the
            # correction holds while the line's pressure transient passes
            self.q_ref1 *= k_open / self.k_open
            self.hold_left = max(self.hold_left, p.section_hold_s)
        self.k_open = k_open
        if dt != self._ref_dt:
            self._ref_dt = dt
            a = [1.0 - math.exp(-dt / t) if t > 0.0 else 1.0 for t in p.reference_lags_s]
            self._ref_a = (a[0], a[1])
        a1, a2 = self._ref_a
        self.q_ref1 += a1 * (q_target - self.q_ref1)
        self.q_ref = self.q_ref + a2 * (self.q_ref1 - self.q_ref)
        return self.q_ref

    def _loop(self, dt: float, q_target: float, k_open: float, q_bad: bool) -> None:
        p = self.params
        pins = self.pins
        block = pins.block
        if self.flow_held:  # resuming: no derivative from a stale sample
            block.state = replace(block.state, primed=False)
            self.flow_held = False
            self.hold_left = p.startup_hold_s
        ff = p.feedforward
        ref = self._reference(dt, q_target, k_open) if ff else q_target
        q_pv = self.q_pv = self.flow_pv.value
        manual = pins.manual.value
        man_value = 0.0
        if manual:
            p_man = min(max(pins.manual_value.value, p.pressure_min_bar), p.pressure_max_bar)
            man_value = k_open * math.sqrt(p_man) - q_target if ff else p_man
        elif self.hold_left > 0.0:  # the pump is still coming up: hold the correction
            self.hold_left -= dt
            manual, man_value = True, block.state.output
        if q_bad:  # no flow reading: hold the correction, pressure control goes on
            u = block.state.output
        else:
            fuzzy = pins.fuzzy_enable.value
            before = block.state
            out = block.step(FuzzyPIDInputs(ref, q_pv, manual, man_value, fuzzy), dt)
            u = out.output
            p_sp = self._pressure_for(u, q_target, k_open)
            p_lim = min(max(p_sp, p.pressure_min_bar), p.pressure_max_bar)
            if p_lim != p_sp and not manual:
                # anti-windup across the nozzle law: the pressure setpoint is at a limit,
                # so the loop's output tracks the value that gives it (bumpless)
                u = k_open * math.sqrt(p_lim) - q_target if ff else p_lim
                block.state, out = block.advance(
                    before, FuzzyPIDInputs(ref, q_pv, True, u, fuzzy), dt
                )
            pins.last = out
        p_sp = self._pressure_for(u, q_target, k_open)
        self.p_sp = p_sp = min(max(p_sp, p.pressure_min_bar), p.pressure_max_bar)
        self.pressure_sp.value = p_sp

    def _pressure_for(self, u: float, q_target: float, k_open: float) -> float:
        """The pressure setpoint (bar) of a flow-loop output, before its limits."""
        if not self.params.feedforward:
            return u
        q_dem = q_target + u
        return (q_dem / k_open) ** 2 if q_dem > 0.0 else 0.0

    def publish(self, spraying: bool) -> None:
        """At the status cadence: base-gain writes, and the status pins while spraying."""
        pins = self.pins
        pins.apply_gain_writes()
        if spraying:
            pins.publish_status()
