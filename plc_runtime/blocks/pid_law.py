"""The automatic-mode law of PIDCompact and the state it works on.

Pure functions over ``PIDCompactState``. ``PIDCompactBank`` repeats the same arithmetic in
the same order with numpy, so both give identical numbers.

Control law (PIDT1, two degrees of freedom), w setpoint, x process value::

    y = Kp·[(b·w − x) + 1/(Ti·s)·(w − x) + Td·s/(a·Td·s + 1)·(c·w − x)] + Disturbance

Kp = Gain, b = PWeighting, c = DWeighting, a = TdFiltRatio; InvertControl negates the
PID part. Ti = 0 switches the integral action off (it then keeps its last value as a
bias, so manual → automatic stays bumpless), Td = 0 the derivative action.

Discretisation, with h the algorithm sample time (the accumulated call time since the
last algorithm step) and k the step index:

- P_k = Kp·(b·w_k − x_k)
- I_k = I_{k−1} + Kp·h/Ti·(w_k − x_k)            (backward Euler; I is in output units,
  so changing Gain or Ti at run time does not make the output jump through I)
- D_k = (T1·D_{k−1} + Kp·Td·(v_k − v_{k−1})) / (T1 + h), v = c·w − x, T1 = a·Td
  (backward Euler of the filtered derivative: stable for every h, a = 0 allowed).
  On the first step v_{k−1} = v_k: no derivative kick at start.
- Output = clamp(P + I + D + Disturbance, OutputLowerLimit, OutputUpperLimit)

Anti-windup by conditional integration (clamping): an integral step that would drive
the unlimited output beyond a limit is cut to what brings the output exactly to the
limit (and dropped if P + D + Disturbance alone are beyond it). The integral stays at
its value from the moment of saturation, and the output leaves the limit as soon as the
error reverses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .pid_params import AUTOMATIC, INACTIVE, PIDGains
from .pid_pwm import PWMState
from .pid_tuning import FineTuner, Pretuner, StepModel


@dataclass(slots=True)
class PIDCompactState:
    """Everything a PIDCompact remembers between calls (inspect it as ``pid.state``)."""

    gains: PIDGains
    State: int = INACTIVE
    Mode: int = AUTOMATIC  # the S7 in/out pin's value
    ErrorBits: int = 0
    Warning: int = 0
    integral: float = 0.0  # I, output units
    deriv: float = 0.0  # D (filter state), output units
    v_prev: float | None = None  # c·w − x of the last algorithm step; None: start fresh
    P: float = 0.0
    I: float = 0.0  # noqa: E741 (the textbook name)
    D: float = 0.0
    output: float = 0.0
    last_valid: float = 0.0  # last output of automatic or manual mode
    bumpless: bool = False  # set the integral from the output at the next law step
    pv: float = 0.0  # last valid ScaledInput
    sp: float = 0.0  # last valid (limited) setpoint
    since_alg: float = 0.0
    first_call: bool = True
    mode_pin: int | None = None
    prev_reset: bool = False
    prev_ack: bool = False
    prev_activate: bool = False
    prev_manual: bool = False
    pwm: PWMState = field(default_factory=PWMState)
    pretuner: Pretuner | None = None
    finetuner: FineTuner | None = None
    saved_gains: PIDGains | None = None
    tune_sp: float = 0.0
    tune_return: int = INACTIVE  # the state a tuning was started from
    SUT_State: int = 0
    TIR_State: int = 0
    ProgressStatus: float = 0.0
    step_model: StepModel | None = None  # what the last successful pretuning found
    Ku: float = 0.0  # ultimate gain and period found by the last successful fine tuning
    Pu: float = 0.0


# The gains as the law uses them, computed once per PIDGains by ``coeffs``: a plain tuple
# (kps, b, c, Ti, Td, t1, kpd), as unpacking one is faster than a NamedTuple's fields.
# kps = sign·Kp (sign -1 with InvertControl), b = PWeighting, c = DWeighting, Ti and Td
# in s (0: that action off), t1 = a·Td the derivative delay in s, kpd = sign·Kp·Td.
LawCoeffs = tuple[float, float, float, float, float, float, float]


def coeffs(g: PIDGains, invert: bool) -> LawCoeffs:
    kps = (-1.0 if invert else 1.0) * g.Gain
    return kps, g.PWeighting, g.DWeighting, g.Ti, g.Td, g.TdFiltRatio * g.Td, kps * g.Td


def pd_terms(
    s: PIDCompactState, k: LawCoeffs, sp: float, pv: float, h: float
) -> tuple[float, float, float]:
    """(P, D, v) of a step, v = c·w − x, without changing the state."""
    kps, b, c, _ti, td, t1, kpd = k
    v = c * sp - pv
    v_prev = v if s.v_prev is None else s.v_prev
    D = (t1 * s.deriv + kpd * (v - v_prev)) / (t1 + h) if td > 0 else 0.0
    return kps * (b * sp - pv), D, v


def law_step(
    s: PIDCompactState,
    k: LawCoeffs,
    lo: float,
    hi: float,
    sp: float,
    pv: float,
    dist: float,
    h: float,
) -> float | None:
    """One algorithm step in automatic mode: the limited output, or None (and no state
    change) if it is not a finite number. Output limits ``lo``..``hi``; ``h`` in s."""
    if s.bumpless:
        track(s, k, sp, pv, dist, h, s.output)
        return s.output
    kps, b, c, ti, td, t1, kpd = k  # pd_terms, inline: this runs at every step
    P = kps * (b * sp - pv)
    v = c * sp - pv
    v_prev = v if s.v_prev is None else s.v_prev
    D = (t1 * s.deriv + kpd * (v - v_prev)) / (t1 + h) if td > 0 else 0.0
    i0 = s.integral
    d_i = kps * h / ti * (sp - pv) if ti > 0 else 0.0
    integral = i0 + d_i
    u = P + integral + D + dist
    if u > hi and d_i > 0:  # integrate only until the output reaches the limit
        integral = min(integral, max(i0, hi - P - D - dist))
        u = P + integral + D + dist
    elif u < lo and d_i < 0:
        integral = max(integral, min(i0, lo - P - D - dist))
        u = P + integral + D + dist
    if not math.isfinite(u):
        return None
    s.integral, s.deriv, s.v_prev = integral, D, v
    s.P, s.I, s.D = P, integral, D
    # min(hi, max(lo, u)) without the calls (lo < hi)
    return u if lo < u < hi else lo if u <= lo else hi


def track(
    s: PIDCompactState, k: LawCoeffs, sp: float, pv: float, dist: float, h: float, u: float
) -> None:
    """Follow an output ``u`` set from outside the law (manual, tuning, substitute), so
    that automatic mode starts from it: bumpless transfer."""
    P, D, v = pd_terms(s, k, sp, pv, h)
    if not math.isfinite(P + D):
        return
    s.integral = u - P - D - dist
    s.deriv, s.v_prev = D, v
    s.P, s.I, s.D = P, s.integral, D
    s.bumpless = False
