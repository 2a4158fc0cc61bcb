"""PIDCompact: the S7-1200/1500 PID_Compact V2 block (pins, modes, errors, tuning).

Use::

    pid = PIDCompact(PIDCompactParams(Gain=2.0, Ti=5.0, OutputLowerLimit=0.0))
    out = pid.step(PIDInputs(Setpoint=40.0, Input=pv), dt)   # once per scan
    pump.value = out.Output
    pid.state, pid.components                                  # inspect

In a program, feed the pins from tags each scan, write ``out.Mode`` back to the Mode tag
(it is an in/out pin; write it only while the tag still holds ``pid.state.mode_pin``, the
value the block saw, or a client's Mode written between two calls is lost), publish
``State``, ``ErrorBits``, ``SUT_State``/``TIR_State``, ``ProgressStatus`` and the gains in
use (``Gain``, ``Ti``, ``Td``, best as retained tags), and call
``pid.retune(Gain=tag.value, ...)`` when a client has written a gain tag (``retune``
returns False and does nothing when the values are the ones in use).

The control law (PIDT1, 2 degrees of freedom), its discretisation and anti-windup: ``pid_law``.

The algorithm runs every call when ``Cycle`` is 0, else whenever the accumulated call
time reaches ``Cycle`` (to half a call), so its sample time is a whole multiple of the
call cycle; the output holds between algorithm steps. Everything else (monitoring,
modes, manual value, Output_PWM) runs at every call. Output_PWM: see ``pid_pwm``.

Modes (``State``): 0 inactive (Output 0), 1 pretuning, 2 fine tuning, 3 automatic,
4 manual, 5 substitute output with error monitoring. A rising edge at ModeActivate
switches to ``Mode`` (0..4); ManualEnable TRUE forces manual, its falling edge returns to
``Mode``; Reset TRUE holds inactive and clears errors, warnings and the integral, its
falling edge returns to ``Mode``. ``Mode`` behaves as the S7 in/out pin: a change at the
pin is taken as written; the block writes it when tuning starts (the mode to return to)
and ends (3). Transfers into automatic by ModeActivate or ManualEnable are bumpless (the
integral is set so that the first automatic output equals the last output; after a tuning
that output is the tuning's estimate of the steady-state output), from inactive too: the
output starts from the 0 it held (the present actuator value) and moves by the integral,
not by a P-kick. Only at start-up and when Reset is released does the controller start
fresh (integral 0, output P + D).

Errors latch in ``ErrorBits`` (and ``Error``) until a rising edge at ErrorAck or Reset,
while still-pending errors set their bits again. Reaction in automatic: with
ActivateRecoverMode FALSE any error → inactive; with TRUE, Input outside the PV limits
keeps automatic, invalid Input / Input_PER / Setpoint or a failed calculation → state 5
(SubstituteOutput if SetSubstituteOutput, else the last valid output) and back to
automatic, bumpless, once they are gone; an invalid Disturbance counts as 0. During
tuning any error cancels it (restoring the gains from before), then → the saved mode
(ActivateRecoverMode) or inactive; a pretuning request during fine tuning is refused
(0020h). In manual the ManualValue is used (SubstituteOutput if it is invalid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .pid_law import LawCoeffs, PIDCompactState, coeffs, law_step, track
from .pid_params import (
    AUTOMATIC,
    ERR_CALCULATION,
    ERR_DISTURBANCE,
    ERR_INPUT_INVALID,
    ERR_INPUT_LIMITS,
    ERR_INPUT_PER,
    ERR_MANUAL_VALUE,
    ERR_PRETUNE_IN_FINE,
    ERR_SETPOINT_CHANGED,
    ERR_SETPOINT_INVALID,
    FINE_TUNING,
    INACTIVE,
    MANUAL,
    PER_FULL_SCALE,
    PRETUNING,
    SUBSTITUTE,
    WARN_INPUT_WARNING,
    WARN_INVALID_MODE,
    WARN_MANUAL_LIMITED,
    WARN_MODE_LOCKED,
    WARN_SELF_CLEARING,
    WARN_SETPOINT_LIMITED,
    PIDCompactParams,
    PIDGains,
    PIDInputs,
    PIDOutputs,
    PIDParamError,
    PIDStepError,
    call_limits,
)
from .pid_pwm import start_period, tick, whole_cycles
from .pid_tuning import DONE, FAILED, FineTuner, Pretuner, TuneLimits

__all__ = [
    "PIDCompact",
    "PIDCompactParams",
    "PIDCompactState",
    "PIDGains",
    "PIDInputs",
    "PIDOutputs",
    "PIDParamError",
    "PIDStepError",
]

# Errors that put automatic into state 5 (ActivateRecoverMode TRUE)
SUBSTITUTE_ERRORS = ERR_INPUT_PER | ERR_INPUT_INVALID | ERR_CALCULATION | ERR_SETPOINT_INVALID
TUNING_STATES = (PRETUNING, FINE_TUNING)
_new_tuple = tuple.__new__  # a NamedTuple built from a tuple, without its __new__
_INF = math.inf


@dataclass(slots=True)
class _Scan:
    """What monitoring found in one call."""

    pending: int = 0
    warn: int = 0
    sp_h: bool = False
    sp_l: bool = False
    warn_h: bool = False
    warn_l: bool = False


class PIDCompact:
    """One PID_Compact instance: ``step(PIDInputs, dt_s) -> PIDOutputs``."""

    def __init__(self, params: PIDCompactParams | None = None) -> None:
        self.params = params if params is not None else PIDCompactParams()
        self.state = PIDCompactState(gains=self.params.gains())
        self._pwm_dt = 0.0
        self._pwm_cycles = (1, 0, 0)

    @property
    def params(self) -> PIDCompactParams:
        return self._params

    @params.setter
    def params(self, params: PIDCompactParams) -> None:
        self._params = params
        self._lim = call_limits(params)
        self._k_gains: PIDGains | None = None  # the gains self._k was computed from
        self._k = coeffs(params.gains(), params.InvertControl)

    # ----------------------------------------------------------------- public API

    @property
    def components(self) -> tuple[float, float, float]:
        """(P, I, D) of the last algorithm step, output units (as simple-pid's)."""
        s = self.state
        return s.P, s.I, s.D

    @property
    def gains(self) -> PIDGains:
        return self.state.gains

    def retune(
        self,
        Gain: float | None = None,
        Ti: float | None = None,
        Td: float | None = None,
        TdFiltRatio: float | None = None,
        PWeighting: float | None = None,
        DWeighting: float | None = None,
    ) -> bool:
        """Change the PID parameters in use; the ones not given stay. Returns whether
        anything changed (calling it every scan with unchanged values is free). The
        integral is kept in output units, so the output moves only through P and D."""
        given = {
            "Gain": Gain,
            "Ti": Ti,
            "Td": Td,
            "TdFiltRatio": TdFiltRatio,
            "PWeighting": PWeighting,
            "DWeighting": DWeighting,
        }
        changes = {k: float(v) for k, v in given.items() if v is not None}
        new = replace(self.state.gains, **changes)
        if new == self.state.gains:
            return False
        if self.state.State in TUNING_STATES:
            raise PIDParamError(
                "cannot change the PID parameters while tuning; "
                "wait for State 3 or stop the tuning with Mode/ModeActivate"
            )
        self.state.gains = new
        return True

    def step(self, inp: PIDInputs, dt: float) -> PIDOutputs:
        """One call of the block, ``dt`` s after the previous one.

        The common call is done here in one pass: automatic, no command at the pins, valid
        inputs within the PV limits. Any other call, or one whose law step fails, goes
        to ``_full_step``, which gives the same result for the common call too."""
        s = self.state
        if not 0.0 < dt < _INF:  # also false for NaN
            raise PIDStepError(f"dt must be a positive number of seconds, not {dt!r}")
        w, x, raw, dist, manual, _mv, ack, reset, activate, mode = inp
        if (
            s.State != AUTOMATIC or manual or ack or reset or activate or mode != s.mode_pin
            or s.prev_manual or s.prev_ack or s.prev_reset or s.prev_activate
        ):  # fmt: skip
            return self._full_step(inp, dt)
        pv_lo, pv_hi, warn_lo, warn_hi, sp_lo, sp_hi, out_lo, out_hi, cycle = self._lim
        if self._params.InputPerOn:
            if not -32768 < raw < 32767:  # also false for NaN
                return self._full_step(inp, dt)
            x = self._params.InputScaling.scale(raw)
        # within the PV limits (which are finite) means finite; one check for the others
        if not (pv_lo <= x <= pv_hi and -_INF < w + dist < _INF):
            return self._full_step(inp, dt)
        sp = w if w > sp_lo else sp_lo  # min(sp_hi, max(sp_lo, w)) without the calls
        if sp >= sp_hi:
            sp = sp_hi
        since = s.since_alg + dt
        due = since >= cycle - 0.5 * dt
        if due:
            k = self._k if s.gains is self._k_gains else self._coeffs()
            u = law_step(s, k, out_lo, out_hi, sp, x, dist, since)
            if u is None:  # nothing was changed yet
                return self._full_step(inp, dt)
            s.since_alg = 0.0
        else:
            u = s.output
            s.since_alg = since
        warn_h, warn_l = x >= warn_hi, x <= warn_lo
        warn = WARN_INPUT_WARNING if warn_h or warn_l else 0
        if w > sp_hi or w < sp_lo:
            warn |= WARN_SETPOINT_LIMITED
        s.Warning = s.Warning & ~WARN_SELF_CLEARING | warn
        s.pv, s.sp = x, sp
        s.output = s.last_valid = u
        if due:
            if dt != self._pwm_dt:
                self._pwm_setup(dt)
            start_period(s.pwm, u / 100.0, *self._pwm_cycles)
        return self._outputs(u, tick(s.pwm), w >= sp_hi, w <= sp_lo, warn_h, warn_l)

    def _full_step(self, inp: PIDInputs, dt: float) -> PIDOutputs:
        """Any call: monitoring, commands, error reaction, modes, tuning, the law, PWM."""
        p, s = self.params, self.state
        scan = self._monitor(inp)
        pending = scan.pending
        s.Warning &= ~WARN_SELF_CLEARING
        warn = scan.warn | self._commands(inp)
        if s.State == MANUAL and not math.isfinite(inp.ManualValue):
            pending |= ERR_MANUAL_VALUE
        s.ErrorBits |= pending
        self._react(pending)

        s.since_alg += dt
        due = s.first_call or s.since_alg >= p.Cycle - 0.5 * dt
        h = max(p.Cycle, dt) if s.first_call else s.since_alg
        s.first_call = False
        if due:
            s.since_alg = 0.0
        dist = inp.Disturbance if math.isfinite(inp.Disturbance) else 0.0
        u = self._output(inp, due, h, dist, pending)
        if u is None:  # the calculation failed; nothing of it was kept
            s.ErrorBits |= ERR_CALCULATION
            self._react(ERR_CALCULATION)
            u = self._output(inp, False, h, dist, pending)
            u = 0.0 if u is None else u
        if s.State == MANUAL and u != inp.ManualValue and math.isfinite(inp.ManualValue):
            warn |= WARN_MANUAL_LIMITED
        s.output = u
        if s.State in (AUTOMATIC, MANUAL):
            s.last_valid = u
        s.Warning |= warn
        if due:
            if dt != self._pwm_dt:
                self._pwm_setup(dt)
            start_period(s.pwm, u / 100.0, *self._pwm_cycles)
        pwm = tick(s.pwm) if s.State != INACTIVE else False
        return self._outputs(u, pwm, scan.sp_h, scan.sp_l, scan.warn_h, scan.warn_l)

    def _pwm_setup(self, dt: float) -> None:
        """Whole cycles per PWM period and in the minimum on/off times, for calls dt s apart."""
        p = self._params
        self._pwm_dt = dt
        self._pwm_cycles = (
            whole_cycles(max(p.Cycle, dt), dt),
            whole_cycles(p.MinimumOnTime, dt),
            whole_cycles(p.MinimumOffTime, dt),
        )

    def _coeffs(self) -> LawCoeffs:
        """The law's coefficients for the gains in use (tuning and retune change them)."""
        g = self.state.gains
        if g is not self._k_gains:
            self._k_gains, self._k = g, coeffs(g, self._params.InvertControl)
        return self._k

    # ----------------------------------------------------------------- monitoring

    def _monitor(self, inp: PIDInputs) -> _Scan:
        """Scale the PV, limit the setpoint, and find the pending errors and warnings."""
        p, s = self.params, self.state
        scan = _Scan()
        if p.InputPerOn:
            raw = inp.Input_PER
            if math.isfinite(raw) and -32768 < raw < 32767:
                s.pv = p.InputScaling.scale(raw)
            else:
                scan.pending |= ERR_INPUT_PER
        elif math.isfinite(inp.Input):
            s.pv = inp.Input
        else:
            scan.pending |= ERR_INPUT_INVALID
        if not scan.pending:
            if not p.InputLowerLimit <= s.pv <= p.InputUpperLimit:
                scan.pending |= ERR_INPUT_LIMITS
            scan.warn_h = s.pv >= p.InputUpperWarning
            scan.warn_l = s.pv <= p.InputLowerWarning
            if scan.warn_h or scan.warn_l:
                scan.warn |= WARN_INPUT_WARNING
        if math.isfinite(inp.Setpoint):
            lo, hi = self._lim[4:6]
            scan.sp_h, scan.sp_l = inp.Setpoint >= hi, inp.Setpoint <= lo
            s.sp = min(hi, max(lo, inp.Setpoint))
            if inp.Setpoint > hi or inp.Setpoint < lo:
                scan.warn |= WARN_SETPOINT_LIMITED
        else:
            scan.pending |= ERR_SETPOINT_INVALID
        if not math.isfinite(inp.Disturbance):
            scan.pending |= ERR_DISTURBANCE
        if s.State in TUNING_STATES and abs(s.sp - s.tune_sp) > p.CancelTuningLevel:
            scan.pending |= ERR_SETPOINT_CHANGED
        return scan

    # ----------------------------------------------------------------- modes

    def _commands(self, inp: PIDInputs) -> int:
        """Edges at Reset, ErrorAck, ManualEnable, ModeActivate and the Mode pin.
        Returns the warnings they raise."""
        p, s = self.params, self.state
        reset_rise = inp.Reset and not s.prev_reset
        reset_fall = s.prev_reset and not inp.Reset
        ack_rise = inp.ErrorAck and not s.prev_ack
        act_rise = inp.ModeActivate and not s.prev_activate
        man_fall = s.prev_manual and not inp.ManualEnable
        first = s.first_call
        s.prev_reset, s.prev_ack = inp.Reset, inp.ErrorAck
        s.prev_activate, s.prev_manual = inp.ModeActivate, inp.ManualEnable
        if inp.Mode != s.mode_pin:  # a write to the in/out pin
            s.Mode, s.mode_pin = inp.Mode, inp.Mode
        if reset_rise or ack_rise:
            s.ErrorBits = 0
            s.Warning = 0
        if inp.Reset:
            if reset_rise or first:
                self._go_inactive()
            return WARN_MODE_LOCKED if act_rise else 0
        if inp.ManualEnable:  # rising edge, or Reset released while it is TRUE
            if s.State != MANUAL:
                self._cancel_tuning()
                s.State = MANUAL
            return WARN_MODE_LOCKED if act_rise else 0
        if reset_fall or man_fall or (first and p.RunModeByStartup):
            return self._enter(s.Mode, fresh=reset_fall or first)
        if act_rise:
            return self._enter(inp.Mode)
        return 0

    def _enter(self, mode: int, fresh: bool = False) -> int:
        """Switch to ``mode``; returns a warning if it is not a mode one can select.
        ``fresh``: a start or a released Reset, where automatic starts from scratch."""
        s = self.state
        if mode not in range(5):
            return WARN_INVALID_MODE
        if mode == INACTIVE:
            self._go_inactive()
        elif mode in TUNING_STATES:
            self._start_tuning(mode)
        elif mode == AUTOMATIC:
            self._cancel_tuning()
            s.Mode = AUTOMATIC
            if s.State != AUTOMATIC:
                # from inactive too (the output 0 it held): no P-kick of the actuator
                s.bumpless = not (fresh and s.State == INACTIVE)
                s.State = AUTOMATIC
        else:
            self._cancel_tuning()
            s.Mode = MANUAL
            s.State = MANUAL
        return 0

    def _go_inactive(self) -> None:
        s = self.state
        self._cancel_tuning()
        s.State = INACTIVE
        s.integral = s.deriv = 0.0
        s.v_prev = None
        s.bumpless = False

    def _react(self, pending: int) -> None:
        """The error reaction for the errors pending in this call."""
        p, s = self.params, self.state
        if s.State in TUNING_STATES and pending & ~ERR_MANUAL_VALUE & ~ERR_DISTURBANCE:
            self._end_tuning_failed()
        elif s.State == AUTOMATIC and pending & ~ERR_MANUAL_VALUE:
            if not p.ActivateRecoverMode:
                self._go_inactive()
            elif pending & SUBSTITUTE_ERRORS:
                s.State = SUBSTITUTE
        elif s.State == SUBSTITUTE and not pending & SUBSTITUTE_ERRORS:
            s.State = AUTOMATIC
            s.bumpless = True

    # ----------------------------------------------------------------- tuning

    def _start_tuning(self, mode: int) -> None:
        p, s = self.params, self.state
        if s.State == mode:
            return
        if mode == PRETUNING and s.State == FINE_TUNING:
            s.ErrorBits |= ERR_PRETUNE_IN_FINE
            if not p.ActivateRecoverMode:
                self._go_inactive()
            return
        if s.State in TUNING_STATES:  # pretuning → fine tuning: return where we came from
            came_from = s.tune_return
            self._cancel_tuning()
        else:
            came_from = s.State if s.State != SUBSTITUTE else AUTOMATIC
        limits = TuneLimits(
            p.OutputLowerLimit,
            p.OutputUpperLimit,
            p.InputLowerLimit,
            p.InputUpperLimit,
            -1 if p.InvertControl else 1,
            p.TuneTimeout,
        )
        s.saved_gains = s.gains
        s.tune_return = came_from
        s.Mode = came_from  # the S7 block shows where a failed tuning returns to here
        s.tune_sp = s.sp
        s.SUT_State = s.TIR_State = 0
        s.pretuner = s.finetuner = None
        pv_range = p.InputUpperLimit - p.InputLowerLimit
        far = abs(s.sp - s.pv) > p.PretuneMinDistance * pv_range
        if mode == PRETUNING or (came_from != AUTOMATIC and not p.RunIn and far):
            s.pretuner = Pretuner(
                limits, s.output, p.PretuneRule, min_distance=p.PretuneMinDistance
            )
        if mode == FINE_TUNING:
            run_in = came_from != AUTOMATIC and s.pretuner is None
            s.finetuner = FineTuner(
                limits,
                p.FineTuneRule,
                p.FineTuneAmplitude,
                p.FineTuneHysteresis,
                run_in,
                u0=s.output,
            )
        s.State = mode

    def _cancel_tuning(self) -> None:
        s = self.state
        if s.State in TUNING_STATES and s.saved_gains is not None:
            s.gains = s.saved_gains
        s.pretuner = s.finetuner = None

    def _end_tuning_failed(self) -> None:
        """Cancel a tuning: gains from before it, then the saved mode or inactive."""
        p, s = self.params, self.state
        pre, fine = s.pretuner, s.finetuner
        if pre is not None:
            s.ErrorBits |= pre.error_bits
            if pre.status != DONE:
                s.SUT_State = FAILED
        if fine is not None:
            s.ErrorBits |= fine.error_bits
        if s.State == FINE_TUNING:
            s.TIR_State = FAILED
        self._cancel_tuning()
        back = s.tune_return
        s.Mode = back
        if p.ActivateRecoverMode and back in (AUTOMATIC, MANUAL):
            s.State = back
            s.bumpless = back == AUTOMATIC
        else:
            self._go_inactive()

    def _tune(self, pv: float, sp: float, h: float, dist: float) -> float:
        """One algorithm step of tuning; returns the output."""
        s = self.state
        pre, fine = s.pretuner, s.finetuner
        if pre is not None and pre.status != DONE:
            u = pre.step(pv, sp, h)
            s.SUT_State, s.ProgressStatus = pre.phase, pre.progress
            s.Warning |= pre.warning_bits
            if fine is not None:
                s.TIR_State = -100  # "pretuning is performed first"
            if pre.status == FAILED:
                self._end_tuning_failed()
                return s.output
            if pre.status == DONE and pre.gains is not None:
                s.step_model = pre.model
                s.gains = replace(s.gains, Gain=pre.gains[0], Ti=pre.gains[1], Td=pre.gains[2])
                if fine is None:
                    return self._tuning_done(u)
                fine.u0 = u
            self._track(sp, pv, dist, h, u)
            return u
        assert fine is not None
        u_law = self._law(sp, pv, dist, h) if fine.phase == 300 else s.output
        u_law = s.output if u_law is None else u_law
        lo, hi = self.params.OutputLowerLimit, self.params.OutputUpperLimit
        u_hold = min(hi, max(lo, s.P + s.I + dist))  # the law without its D kick
        u = fine.step(pv, sp, u_law, h, u_hold)
        s.TIR_State, s.ProgressStatus = fine.phase, fine.progress
        if fine.status == FAILED:
            self._end_tuning_failed()
            return s.output
        if fine.status == DONE and fine.gains is not None:
            s.Ku, s.Pu = fine.Ku, fine.Pu
            s.gains = replace(s.gains, Gain=fine.gains[0], Ti=fine.gains[1], Td=fine.gains[2])
            return self._tuning_done(u)
        if fine.phase != 300:
            self._track(sp, pv, dist, h, u)
        return u

    def _tuning_done(self, u: float) -> float:
        s = self.state
        s.pretuner = s.finetuner = None
        s.saved_gains = None
        s.Mode = AUTOMATIC
        s.State = AUTOMATIC
        s.output = u
        s.bumpless = True
        return u

    # ----------------------------------------------------------------- the law

    def _output(
        self, inp: PIDInputs, due: bool, h: float, dist: float, pending: int
    ) -> float | None:
        """The output of this call for the current state (None: the law failed)."""
        p, s = self.params, self.state
        lo, hi = p.OutputLowerLimit, p.OutputUpperLimit
        if s.State == INACTIVE:
            return 0.0
        if s.State == MANUAL:
            mv = inp.ManualValue
            u = min(hi, max(lo, mv)) if math.isfinite(mv) else p.SubstituteOutput
            if due and not pending & (ERR_INPUT_INVALID | ERR_INPUT_PER):
                self._track(s.sp, s.pv, dist, h, u)
            return u
        if s.State == SUBSTITUTE:
            u = p.SubstituteOutput if p.SetSubstituteOutput else s.last_valid
            s.bumpless = True
            return u
        if not due:
            return s.output
        if s.State in TUNING_STATES:
            u = self._tune(s.pv, s.sp, h, dist)
            if s.State not in TUNING_STATES:  # it ended: the output of the new state
                return self._output(inp, False, h, dist, pending)
            return u
        return self._law(s.sp, s.pv, dist, h)

    def _law(self, sp: float, pv: float, dist: float, h: float) -> float | None:
        p = self.params
        return law_step(
            self.state, self._coeffs(), p.OutputLowerLimit, p.OutputUpperLimit, sp, pv, dist, h
        )

    def _track(self, sp: float, pv: float, dist: float, h: float, u: float) -> None:
        track(self.state, self._coeffs(), sp, pv, dist, h, u)

    # ----------------------------------------------------------------- outputs

    def _outputs(
        self, u: float, pwm: bool, sp_h: bool, sp_l: bool, warn_h: bool, warn_l: bool
    ) -> PIDOutputs:
        s = self.state
        per = math.floor(u * PER_FULL_SCALE / 100.0 + 0.5)
        if not -32768 <= per <= 32767:
            per = -32768 if per < 0 else 32767
        g = s.gains
        # positional, in PIDOutputs' field order (a keyword call costs three times as much)
        return _new_tuple(
            PIDOutputs,
            (
                s.pv,  # ScaledInput
                u,  # Output
                per,  # Output_PER
                pwm,  # Output_PWM
                sp_h,  # SetpointLimit_H
                sp_l,  # SetpointLimit_L
                warn_h,  # InputWarning_H
                warn_l,  # InputWarning_L
                s.State,
                s.ErrorBits != 0,  # Error
                s.ErrorBits,
                s.Warning,
                s.Mode,
                s.SUT_State,
                s.TIR_State,
                s.ProgressStatus,
                g.Gain,
                g.Ti,
                g.Td,
            ),
        )
