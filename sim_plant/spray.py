"""The spray plant: pump -> line (compliance) -> section valves -> nozzle boom, with a bypass
back to the tank and a relief valve.

Signals and units: pump command in % of rated speed, pressures in bar (gauge), flows in
L/min, valve openings and clogging as fractions 0..1, time in s.

State (``SprayState``): pump speed fraction, line pressure, opening of each section valve.
Inputs (``SprayInputs``): pump command, section valve commands (open/closed), bypass
opening, clogging fraction of every nozzle. Each step holds the inputs (zero-order hold)
and integrates in substeps of at most ``max_substep_s`` (default 10 ms: one substep per
scan of a 10 ms task; against a tight-tolerance ODE solver the pressure stays within
7 mbar through a 40 -> 95 % speed step, 2 mbar with 5 ms substeps):

1. drive:  ``s`` follows the command with the drive lag (exact, see ``pump``);
2. valves: each section valve's opening ``v_j`` follows its command (1 open, 0 closed)
   with a first-order lag ``valve_tau_s`` (exact), a 12 V solenoid valve;
3. line:   pressure from the flow balance, implicit step (see ``hydraulics``), with
   ``K = sum_j v_j * K_j + bypass_opening * k_bypass``, ``K_j`` the clog-scaled nozzle
   coefficients of section ``j``.

Steady state (relief closed) follows from ``q_pump(p, s) = K sqrt(p)``; for a parabolic
pump curve (``curve_linear = 0``) it is ``p = s**2 p0 qf**2 / (qf**2 + K**2 p0)``: pressure
scales with speed squared, flow with speed.

Default plant ("small robot"): 12 nozzles ISO 110-01 (orange) at 0.5 m in 3 sections of 4
(6 m boom, K = 2.77 L/min/sqrt(bar)): 3.4 L/min at 1.5 bar, 4.8 at 3 bar, 6.2 at 5 bar.
With the default pump and bypass these need about 49 %, 70 % and 90 % pump speed, and the
boom flow is nearly linear in the speed (0.069 L/min per %). The line's time constant is
40-70 ms and the drive's 0.15 s: after a speed step the pressure is at 63 % of its change
in 0.21-0.23 s and at 90 % in 0.41-0.44 s. With all sections closed at full speed the
relief valve holds 6.3 bar.

Pure: no I/O, no clock. ``SprayPlant`` caches only derived constants.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from .hydraulics import BypassParams, LineSolver, PipeParams, ReliefParams, relief_flow_lpm
from .nozzles import BoomParams, section_conductances
from .pump import PumpParams, pump_flow_lpm

# builds a NamedTuple without its Python-level __new__ (the step runs every scan)
_new = tuple.__new__

__all__ = [
    "SprayInputs",
    "SprayOutputs",
    "SprayPlant",
    "SprayPlantParams",
    "SprayState",
    "speed_for_flow_pct",
    "steady_state",
]


@dataclass(frozen=True)
class SprayPlantParams:
    """All parameters of the spray plant (defaults: the small robot described above)."""

    pump: PumpParams = field(default_factory=PumpParams)
    pipe: PipeParams = field(default_factory=PipeParams)
    bypass: BypassParams = field(default_factory=BypassParams)
    relief: ReliefParams = field(default_factory=ReliefParams)
    boom: BoomParams = field(default_factory=BoomParams)
    valve_tau_s: float = 0.05
    max_substep_s: float = 0.01

    def __post_init__(self) -> None:
        if self.valve_tau_s <= 0:
            raise ValueError("valve_tau_s must be > 0")
        if not 0 < self.max_substep_s <= 0.1:
            raise ValueError("max_substep_s must be within (0, 0.1] s")


class SprayState(NamedTuple):
    pump_speed_frac: float  # 0..1 of rated speed
    pressure_bar: float  # line pressure
    valve_open: tuple[float, ...]  # per section, 0 closed .. 1 open
    # integrator memory (BDF2): the pressure one substep back and that substep's length
    pressure_prev_bar: float = 0.0
    substep_s: float = 0.0


class SprayInputs(NamedTuple):
    pump_cmd_pct: float  # pump speed command, % (clamped to 0..100)
    sections: tuple[bool, ...]  # section valve commands, True = open
    bypass_open: float  # bypass valve opening 0..1
    clog: tuple[float, ...]  # per nozzle, 0 clean .. 1 blocked


class SprayOutputs(NamedTuple):
    pressure_bar: float
    pump_speed_pct: float
    pump_flow_lpm: float
    boom_flow_lpm: float  # through the nozzles (what the flowmeter sees)
    bypass_flow_lpm: float
    relief_flow_lpm: float
    section_flow_lpm: tuple[float, ...]


class SprayPlant:
    """``step(state, inputs, dt_s) -> (state, outputs)`` for the spray plant."""

    def __init__(self, params: SprayPlantParams | None = None) -> None:
        self.params = params or SprayPlantParams()
        self._clog_key: tuple[float, ...] | None = None
        self._section_k: tuple[float, ...] = ()
        self._dt_key = -1.0
        self._sub: tuple[int, float, float, float] = (1, 0.0, 0.0, 0.0)
        self._key_sections: tuple[bool, ...] | None = None
        self._key_clog: tuple[float, ...] | None = None
        self._key_bypass = math.nan
        self._prep: tuple[list[float], tuple[float, ...], float, float] = ([], (), 0.0, 0.0)
        self._settled_key: list[float] | None = None
        self._settled: tuple[float, ...] = ()
        p = self.params
        self._line = LineSolver(p.pump, p.relief)
        self._c60 = 60.0 * p.pipe.compliance_l_per_bar

    @property
    def sections(self) -> int:
        return len(self.params.boom.sections)

    def clean(self) -> tuple[float, ...]:
        """The clog vector of a clean boom."""
        return (0.0,) * self.params.boom.nozzle_count

    def initial_state(
        self, pressure_bar: float = 0.0, pump_speed_frac: float = 0.0, valve_open: float = 1.0
    ) -> SprayState:
        return SprayState(
            pump_speed_frac, pressure_bar, (valve_open,) * self.sections, pressure_bar, 0.0
        )

    def inputs(
        self,
        pump_cmd_pct: float,
        sections: Sequence[bool] | None = None,
        bypass_open: float | None = None,
        clog: Sequence[float] | None = None,
    ) -> SprayInputs:
        """Inputs with defaults: all sections open, bypass at its setting, clean nozzles."""
        p = self.params
        return SprayInputs(
            pump_cmd_pct,
            tuple(sections) if sections is not None else (True,) * self.sections,
            p.bypass.opening if bypass_open is None else bypass_open,
            tuple(clog) if clog is not None else self.clean(),
        )

    def section_k(self, clog: tuple[float, ...]) -> tuple[float, ...]:
        if clog is not self._clog_key and clog != self._clog_key:
            self._section_k = section_conductances(self.params.boom, clog)
        self._clog_key = clog
        return self._section_k

    def _prepare(self, inputs: SprayInputs) -> tuple[list[float], tuple[float, ...], float, float]:
        """(valve targets, section k, bypass k, k with the valves at their targets) of
        ``inputs``, cached on the identity of its tuples: only the pump command changes
        from scan to scan in closed loop, the rest is the same objects."""
        if (
            inputs.sections is self._key_sections
            and inputs.clog is self._key_clog
            and inputs.bypass_open == self._key_bypass
        ):
            return self._prep
        if len(inputs.sections) != self.sections:
            raise ValueError(f"sections needs {self.sections} commands, not {len(inputs.sections)}")
        ks = self.section_k(inputs.clog)
        kb = self.params.bypass.k_full_lpm_per_sqrt_bar * min(1.0, max(0.0, inputs.bypass_open))
        cmds = [1.0 if c else 0.0 for c in inputs.sections]
        k_settled = kb + sum([c * k for c, k in zip(cmds, ks, strict=True)])
        self._prep = (cmds, ks, kb, k_settled)
        self._key_sections, self._key_clog = inputs.sections, inputs.clog
        self._key_bypass = inputs.bypass_open
        return self._prep

    def _substeps(self, dt_s: float) -> tuple[int, float, float, float]:
        """(count, length, drive factor, valve factor) of the substeps of ``dt_s``, cached."""
        if dt_s != self._dt_key:
            p = self.params
            n = min(1000, max(1, math.ceil(dt_s / p.max_substep_s - 1e-9)))
            h = dt_s / n
            a_d = math.exp(-h / p.pump.drive_tau_s)
            a_v = math.exp(-h / p.valve_tau_s)
            self._sub = (n, h, a_d, a_v)
            self._dt_key = dt_s
        return self._sub

    def step(
        self, state: SprayState, inputs: SprayInputs, dt_s: float
    ) -> tuple[SprayState, SprayOutputs]:
        cmds, ks, kb, k_out = self._prepare(inputs)
        s, pr, valves, pr_prev, h_prev = state
        h = h_prev
        if dt_s > 0.0:
            u = inputs.pump_cmd_pct
            u = 0.0 if u <= 0.0 else (1.0 if u >= 100.0 else u / 100.0)
            n, h, a_d, a_v = self._sub if dt_s == self._dt_key else self._substeps(dt_s)
            cap = self._c60 / h  # backward Euler; BDF2 uses 1.5 * cap
            solve = self._line.solve
            settled = self._settled if cmds is self._settled_key else self._settled_valves(cmds)
            moving = valves is not settled and valves != settled
            v = list(valves) if moving else cmds
            for _ in range(n):
                s = u + (s - u) * a_d
                if moving:
                    k_out = kb
                    for j, c in enumerate(cmds):
                        vj = c + (v[j] - c) * a_v
                        if abs(vj - c) < 1e-12:  # settled: snap (and keep out of subnormals)
                            vj = c
                        v[j] = vj
                        k_out += vj * ks[j]
                    moving = v != cmds
                if h == h_prev:
                    nxt = solve((4.0 * pr - pr_prev) / 3.0, 2.0 * pr - pr_prev, s, k_out, 1.5 * cap)
                else:
                    nxt = solve(pr, pr, s, k_out, cap)
                    h_prev = h
                pr_prev, pr = pr, nxt
            if abs(s - u) < 1e-12:
                s = u
            valves = tuple(v) if moving else settled
        return _new(SprayState, (s, pr, valves, pr_prev, h)), self._flows(s, pr, valves, ks, kb)

    def _settled_valves(self, cmds: list[float]) -> tuple[float, ...]:
        if cmds is not self._settled_key:
            self._settled = tuple(cmds)
            self._settled_key = cmds
        return self._settled

    def outputs(self, state: SprayState, inputs: SprayInputs) -> SprayOutputs:
        """The flows that go with a state (no time passes)."""
        _cmds, ks, kb, _k = self._prepare(inputs)
        return self._flows(state.pump_speed_frac, state.pressure_bar, state.valve_open, ks, kb)

    def _flows(
        self, s: float, pr: float, valves: tuple[float, ...], ks: tuple[float, ...], kb: float
    ) -> SprayOutputs:
        root = math.sqrt(pr) if pr > 0.0 else 0.0
        sec = tuple([vj * kj * root for vj, kj in zip(valves, ks, strict=True)])
        ln = self._line
        over = pr - ln.pc
        return _new(
            SprayOutputs,
            (
                pr,
                100.0 * s,
                ln.pump_flow(s, pr),
                sum(sec),
                kb * root,
                ln.kr * over if over > 0.0 else 0.0,
                sec,
            ),
        )


def _k_open(plant: SprayPlant, inputs: SprayInputs) -> tuple[float, float]:
    p = plant.params
    ks = plant.section_k(inputs.clog)
    k_boom = sum(k for k, c in zip(ks, inputs.sections, strict=True) if c)
    kb = p.bypass.k_full_lpm_per_sqrt_bar * min(1.0, max(0.0, inputs.bypass_open))
    return k_boom, kb


def steady_state(plant: SprayPlant, inputs: SprayInputs) -> SprayOutputs:
    """The equilibrium the plant settles to with ``inputs`` held (valves at their commands).

    Solved by bisection on sqrt(p) of ``q_pump(p) = q_out(p)``.
    """
    p = plant.params
    s = min(100.0, max(0.0, inputs.pump_cmd_pct)) / 100.0
    k_boom, kb = _k_open(plant, inputs)
    k = k_boom + kb
    lo, hi = 0.0, math.sqrt(s * s * p.pump.shutoff_bar)
    for _ in range(200):
        r = 0.5 * (lo + hi)
        net = pump_flow_lpm(p.pump, s, r * r) - k * r - relief_flow_lpm(p.relief, r * r)
        if net > 0.0:
            lo = r
        else:
            hi = r
    valves = tuple(1.0 if c else 0.0 for c in inputs.sections)
    return plant.outputs(SprayState(s, lo * lo, valves, lo * lo, 0.0), inputs)


def speed_for_flow_pct(plant: SprayPlant, boom_flow_lpm: float, inputs: SprayInputs) -> float:
    """Pump speed (%) that holds ``boom_flow_lpm`` through the open sections in steady state.

    Closed form: the pressure is ``(q / K_boom)**2``; the pump must deliver the boom,
    bypass and relief flows at that pressure, and ``p = s**2 H(q_pump / s)`` is a quadratic
    in ``s``. ``inputs.pump_cmd_pct`` is ignored. May exceed 100 % (the flow is out of reach).
    """
    p = plant.params
    k_boom, kb = _k_open(plant, inputs)
    if k_boom <= 0.0:
        raise ValueError("no open, unclogged nozzle: no pump speed gives a boom flow")
    pr = (boom_flow_lpm / k_boom) ** 2
    q = boom_flow_lpm + kb * math.sqrt(pr) + relief_flow_lpm(p.relief, pr)
    x = q / p.pump.free_flow_lpm
    a = p.pump.curve_linear
    # p0 s^2 - p0 a x s - p0 (1-a) x^2 - pr = 0
    c = (1.0 - a) * x * x + pr / p.pump.shutoff_bar
    s = 0.5 * (a * x + math.sqrt(a * a * x * x + 4.0 * c))
    return 100.0 * s
