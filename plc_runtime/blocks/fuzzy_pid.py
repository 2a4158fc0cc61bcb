"""FuzzyPID: the paper's fuzzy self-tuning PID (Mustak et al., Sec. 3.1 and Table 1).

A PID in parallel form, u = Kp·e + Ki·∫e dt + Kd·de/dt (the paper's eqs. (1)-(4)), whose
three gains are retuned every step by a 49-rule Mamdani fuzzy system::

    e   = SP − PV   (PV − SP with invert_control)         ec = de/dt
    e_q = clip(Ke·e, −6, 6)      ec_q = clip(Kec·ec, −6, 6)   (quantisation)
    (d_p, d_i, d_d) = table(e_q, ec_q)                          (on [−6, 6])
    ΔK_g = Ku · scale_g · β · d_g        (gain_scaling "absolute")
    ΔK_g = Ku · scale_g · β · d_g · K_g0  (gain_scaling "relative")
    K_g  = max(0, K_g0 + ΔK_g)           (gains stay non-negative)

β = 1 unless the variable universe is on (``universe``, see ``fuzzy_vu``), which also
divides Ke·e and Kec·ec by their contraction-expansion factors before clipping. The
rules see e = SP − PV as the paper defines it (e ≥ 0, ec ≤ 0 on a rising step);
``rule_error="pv_minus_sp"`` feeds them −e and −ec instead, the PID law keeping e.
``fuzzy_enable`` False (an input) runs the plain PID on the base gains, so one block can
show both on a trend. ``infer`` is the reference inference; the block reads the
precomputed query table (``fuzzy_table``).

Discretisation (sample time dt = the call interval):

* P[k] = Kp[k]·e[k].
* D: backward difference r[k] = (x[k] − x[k−1]) / dt of x = e (or of −PV, with
  ``derivative_on="measurement"``, which spares setpoint steps), filtered by backward
  Euler of 1/(Tf·s + 1): rate[k] = (Tf·rate[k−1] + dt·r[k]) / (Tf + dt). D[k] =
  Kd[k]·rate[k]; ec = rate[k]. The first step after start or reset has rate = 0.
* I: backward Euler on the product Ki·e, I[k] = I[k−1] + Ki[k]·e[k]·dt, so the
  integral is held in output units and a change of Ki moves only future action.
* u[k] = clip(P + I + D, output_lower, output_upper).
* Anti-windup ``clamping`` (conditional integration): the increment is dropped when
  the unclipped output is beyond a limit and the increment pushes further out.
  ``back_calculation``: I[k] += min(1, dt/Tt)·(u − v), v the unclipped output, Tt =
  tracking_time_s (default Ti = Kp0/Ki0). ``none``: neither.
* Manual (``manual_enable``): u = clip(manual_value) and I tracks u − P − D, so the
  return to automatic is bumpless.
* A non-finite setpoint or PV (or manual value in manual) holds the last output, leaves
  the state unchanged and sets ``input_invalid``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from .fuzzy_infer import KnowledgeBase, exact_inference
from .fuzzy_rules import PRESETS, FuzzyConfigError, Memberships, RuleSpec, RuleTable
from .fuzzy_table import QueryTable, lookup, query_table
from .fuzzy_vu import ContractionExpansion, VariableUniverse

__all__ = [
    "FuzzyConfigError",
    "FuzzyPID",
    "FuzzyPIDInputError",
    "FuzzyPIDInputs",
    "FuzzyPIDOutputs",
    "FuzzyPIDParams",
    "FuzzyPIDState",
    "infer",
]

_KB_DEFAULT = KnowledgeBase(PRESETS["paper"])


def infer(
    e_q: float, ec_q: float, kb: KnowledgeBase = _KB_DEFAULT
) -> tuple[float, float, float]:
    """Reference Mamdani inference at one point: (ΔKp, ΔKi, ΔKd) on [−6, 6], unscaled.

    min for AND and implication, max aggregation, centroid over 1201 output points; the
    paper's Table 1 and triangular sets unless ``kb`` says otherwise. Exact (it samples the
    output universe, as ``infer_many``) and about 0.1 ms a call; the block's scan path uses
    the query table instead.
    """
    return exact_inference(kb)(e_q, ec_q)


class FuzzyPIDInputError(ValueError):
    """A step was called with a time step the block cannot use."""


def _finite(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise FuzzyConfigError(f"{name} is {value}; give a finite number")


@dataclass(frozen=True)
class FuzzyPIDParams:
    """Parameters of FuzzyPID (all buildable from the project file).

    Base gains: ``kp0`` and either ``ki0`` (1/s) / ``kd0`` (s), or the standard-form
    ``ti_s`` / ``td_s`` (Ki0 = Kp0/Ti, Kd0 = Kp0·Td); unset means 0 (no I, no D).
    ``ke``, ``kec``: quantisation factors (universe units per unit of e, of e/s).
    ``ku``: output scale; ``kp_scale``/``ki_scale``/``kd_scale``: one more factor per gain.
    ``rules``: a preset ("paper", "classic") and/or the rows of any gain's table;
    ``memberships``: the sets. ``universe``: the variable-universe option (default:
    fixed universes).
    Output limits in output units; they may be ±.inf in YAML.
    """

    kp0: float = 1.0
    ki0: float | None = None
    kd0: float | None = None
    ti_s: float | None = None
    td_s: float | None = None
    ke: float = 5.0
    kec: float = 0.8
    ku: float = 0.45
    kp_scale: float = 1.0
    ki_scale: float = 1.0
    kd_scale: float = 1.0
    gain_scaling: Literal["absolute", "relative"] = "absolute"
    rules: RuleSpec = field(default_factory=RuleSpec)
    memberships: Memberships = field(default_factory=Memberships)
    output_points: int = 1201
    universe: VariableUniverse = field(default_factory=VariableUniverse)
    output_upper: float = 100.0
    output_lower: float = 0.0
    anti_windup: Literal["clamping", "back_calculation", "none"] = "clamping"
    tracking_time_s: float | None = None
    derivative_filter_s: float = 0.0
    derivative_on: Literal["error", "measurement"] = "error"
    invert_control: bool = False
    rule_error: Literal["sp_minus_pv", "pv_minus_sp"] = "sp_minus_pv"

    def __post_init__(self) -> None:
        for name in ("kp0", "ki0", "kd0", "ti_s", "td_s", "ke", "kec", "ku", "kp_scale",
                     "ki_scale", "kd_scale", "tracking_time_s", "derivative_filter_s"):
            _finite(name, getattr(self, name))
            if (getattr(self, name) or 0.0) < 0.0:
                raise FuzzyConfigError(f"{name} is {getattr(self, name)}; it must be >= 0")
        if self.ki0 is not None and self.ti_s is not None:
            raise FuzzyConfigError("give either ki0 or ti_s, not both")
        if self.kd0 is not None and self.td_s is not None:
            raise FuzzyConfigError("give either kd0 or td_s, not both")
        if self.ti_s is not None and self.ti_s == 0.0:
            raise FuzzyConfigError("ti_s is 0; leave it out (no integral action) or give > 0")
        if self.ke == 0.0 or self.kec == 0.0:
            raise FuzzyConfigError("ke and kec must be > 0 (they map e and ec onto [-6, 6])")
        if self.tracking_time_s is not None and self.tracking_time_s == 0.0:
            raise FuzzyConfigError("tracking_time_s must be > 0")
        if math.isnan(self.output_upper) or math.isnan(self.output_lower):
            raise FuzzyConfigError("output limits must be numbers (use .inf for none)")
        if not self.output_upper > self.output_lower:
            raise FuzzyConfigError(
                f"output_upper ({self.output_upper}) must be above output_lower "
                f"({self.output_lower})"
            )
        self.knowledge_base()  # validates rules, memberships and output_points now

    def base_gains(self) -> tuple[float, float, float]:
        """(Kp0, Ki0, Kd0) in parallel form."""
        ki = self.ki0 if self.ki0 is not None else (
            self.kp0 / self.ti_s if self.ti_s is not None else 0.0)
        kd = self.kd0 if self.kd0 is not None else (
            self.kp0 * self.td_s if self.td_s is not None else 0.0)
        return self.kp0, ki, kd

    def rule_table(self) -> RuleTable:
        return self.rules.table()

    def knowledge_base(self) -> KnowledgeBase:
        return KnowledgeBase(self.rule_table(), self.memberships, self.output_points)

    def tracking_time(self) -> float:
        """Tt of back-calculation, s (inf when there is no integral action)."""
        if self.tracking_time_s is not None:
            return self.tracking_time_s
        kp, ki, _ = self.base_gains()
        return kp / ki if ki > 0.0 else math.inf


@dataclass(frozen=True, slots=True)
class FuzzyPIDInputs:
    """Inputs of one step. ``setpoint`` and ``pv`` in process units; ``manual_value`` in
    output units; ``fuzzy_enable`` False runs the plain PID on the base gains."""

    setpoint: float = 0.0
    pv: float = 0.0
    manual_enable: bool = False
    manual_value: float = 0.0
    fuzzy_enable: bool = True
    reset: bool = False


@dataclass(frozen=True, slots=True)
class FuzzyPIDState:
    """Everything the block remembers between steps."""

    integral: float = 0.0  # I term, output units
    prev_x: float = 0.0  # the differentiated signal at the previous step
    rate: float = 0.0  # filtered de/dt, process units/s
    output: float = 0.0
    primed: bool = False  # False until the first step (no derivative on it)


@dataclass(frozen=True, slots=True)
class FuzzyPIDOutputs:
    """What one step computed; every field may be published as a tag."""

    output: float  # u, output units
    error: float  # e
    rate: float  # ec = de/dt (filtered)
    e_q: float  # quantised inputs the rules saw, universe units
    ec_q: float
    dkp: float  # ΔKp, ΔKi, ΔKd after scaling
    dki: float
    dkd: float
    kp: float  # adjusted gains
    ki: float
    kd: float
    p: float  # the three terms of u
    i: float
    d: float
    alpha_e: float  # contraction-expansion factors (1 with fixed universes)
    alpha_ec: float
    beta: float
    limit_high: bool  # the unclipped output was above / below the limits
    limit_low: bool
    manual: bool
    input_invalid: bool


class _Resolved(NamedTuple):
    kp0: float
    ki0: float
    kd0: float
    sign: float
    on_error: bool
    relative: bool
    ke: float
    kec: float
    su: tuple[float, float, float]
    lo: float
    hi: float
    aw: str
    tt: float
    tf: float
    rule_sign: float
    vu_e: ContractionExpansion | None
    vu_ec: ContractionExpansion | None
    beta_mode: str


def _resolve(p: FuzzyPIDParams) -> _Resolved:
    kp0, ki0, kd0 = p.base_gains()
    vu = p.universe
    vu_e = vu.e if vu.e.form != "fixed" else None
    vu_ec = vu.ec if vu.ec.form != "fixed" else None
    return _Resolved(
        kp0, ki0, kd0, -1.0 if p.invert_control else 1.0, p.derivative_on == "error",
        p.gain_scaling == "relative", p.ke, p.kec,
        (p.ku * p.kp_scale, p.ku * p.ki_scale, p.ku * p.kd_scale),
        p.output_lower, p.output_upper, p.anti_windup, p.tracking_time(),
        p.derivative_filter_s, 1.0 if p.rule_error == "sp_minus_pv" else -1.0,
        vu_e, vu_ec, vu.output if vu.active else "none",
    )


class FuzzyPID:
    """The fuzzy self-tuning PID block: frozen ``params``, explicit ``state``.

    ``step(inputs, dt)`` advances ``self.state`` and returns the outputs;
    ``advance(state, inputs, dt)`` is the same step as a pure function. The first block
    of a rule base builds its query table (about 0.4 s, 2 MB); later ones share it.
    """

    def __init__(self, params: FuzzyPIDParams | None = None,
                 state: FuzzyPIDState | None = None) -> None:
        self.params = params if params is not None else FuzzyPIDParams()
        self.table: QueryTable = query_table(self.params.knowledge_base())
        self.state = state if state is not None else FuzzyPIDState()
        self._r = _resolve(self.params)

    def step(self, inputs: FuzzyPIDInputs, dt: float) -> FuzzyPIDOutputs:
        """One sample of dt seconds (> 0)."""
        self.state, out = self.advance(self.state, inputs, dt)
        return out

    def advance(self, state: FuzzyPIDState, inputs: FuzzyPIDInputs,
                dt: float) -> tuple[FuzzyPIDState, FuzzyPIDOutputs]:
        """Pure form of ``step``: returns (new state, outputs); changes nothing."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise FuzzyPIDInputError(f"dt is {dt}; a step needs a finite dt > 0 seconds")
        r = self._r
        kp0, ki0, kd0 = r.kp0, r.ki0, r.kd0
        u_rest = min(max(0.0, r.lo), r.hi)
        if inputs.reset:
            return FuzzyPIDState(output=u_rest), _idle(u_rest, kp0, ki0, kd0, False)
        sp, pv = inputs.setpoint, inputs.pv
        if not (math.isfinite(sp) and math.isfinite(pv)) or (
                inputs.manual_enable and not math.isfinite(inputs.manual_value)):
            return state, _idle(state.output, kp0, ki0, kd0, True)

        e = r.sign * (sp - pv)
        x = e if r.on_error else -r.sign * pv
        # No derivative on the first step: there is no previous sample yet.
        rate = (r.tf * state.rate + (x - state.prev_x)) / (r.tf + dt) if state.primed else 0.0
        xe = r.rule_sign * r.ke * e
        xec = r.rule_sign * r.kec * rate
        a_e = r.vu_e.alpha(xe) if r.vu_e is not None else 1.0
        a_ec = r.vu_ec.alpha(xec) if r.vu_ec is not None else 1.0
        e_q = min(max(xe / a_e, -6.0), 6.0)
        ec_q = min(max(xec / a_ec, -6.0), 6.0)
        beta = a_e if r.beta_mode == "e" else (a_e * a_ec if r.beta_mode == "e_ec" else 1.0)
        if inputs.fuzzy_enable:
            d_p, d_i, d_d = lookup(self.table, e_q, ec_q)
            f_p, f_i, f_d = r.su[0] * beta * d_p, r.su[1] * beta * d_i, r.su[2] * beta * d_d
            if r.relative:
                f_p, f_i, f_d = f_p * kp0, f_i * ki0, f_d * kd0
        else:
            f_p = f_i = f_d = 0.0
        kp = max(0.0, kp0 + f_p)
        ki = max(0.0, ki0 + f_i)
        kd = max(0.0, kd0 + f_d)

        p_term = kp * e
        d_term = kd * rate
        inc = ki * e * dt
        integral = state.integral + inc
        v = p_term + integral + d_term
        if inputs.manual_enable:
            v = min(max(inputs.manual_value, r.lo), r.hi)
            integral = v - p_term - d_term
        elif r.aw == "clamping" and ((v > r.hi and inc > 0.0) or (v < r.lo and inc < 0.0)):
            integral = state.integral
            v = p_term + integral + d_term
        u = min(max(v, r.lo), r.hi)
        i_term = integral
        if r.aw == "back_calculation" and not inputs.manual_enable:
            integral += min(1.0, dt / r.tt) * (u - v)
        new_state = FuzzyPIDState(integral, x, rate, u, True)
        out = FuzzyPIDOutputs(
            u, e, rate, e_q, ec_q, f_p, f_i, f_d, kp, ki, kd, p_term, i_term, d_term,
            a_e, a_ec, beta, v > r.hi, v < r.lo, inputs.manual_enable, False,
        )
        return new_state, out

    def reset(self) -> None:
        """Back to the initial state (integral 0, no derivative history)."""
        self.state = FuzzyPIDState()


def _idle(u: float, kp: float, ki: float, kd: float, invalid: bool) -> FuzzyPIDOutputs:
    nan = math.nan if invalid else 0.0
    return FuzzyPIDOutputs(u, nan, nan, 0.0, 0.0, 0.0, 0.0, 0.0, kp, ki, kd, 0.0, 0.0, 0.0,
                           1.0, 1.0, 1.0, False, False, False, invalid)
