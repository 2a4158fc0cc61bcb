"""PaperLoop: the paper's single loop on its reference plant, for the reproduction runs.

The ``sim_paper`` I/O driver steps G(s) = 43956 / (0.0037 s² + s) between ``paper.u``
(this program's output) and ``paper.y``; the program closes the loop on ``paper.r`` with
one of three controllers, all the same FuzzyPID block with the same base gains:

* ``pid``: the fuzzy adaptation off (``fuzzy_enable`` FALSE): the plain parallel PID
  u = Kp0 e + Ki0 ∫e dt + Kd0 de/dt;
* ``fuzzy``: the paper's fuzzy self-tuning PID (Table 1 rules, Ke, Kec, Ku);
* ``vufuzzy``: the same with variable universes (``universe``).

So the three differ only in the gain adaptation: the comparison the paper makes. The base
gains are the paper's PID by the rule of ``plc_runtime.tuning.paper_pid``; the fuzzy
factors are found by ``plc-runtime tune fuzzy`` (``plc_runtime.tuning.search``). The
gains in use and the fuzzy system's internals are written to tags for the CSV files.
Project: ``plc_runtime/default_project/paper.yaml`` (a 0.5 ms task: the plant's lag is 3.7 ms).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Literal

from plc_runtime.blocks.fuzzy_pid import (
    FuzzyPID,
    FuzzyPIDInputs,
    FuzzyPIDParams,
    FuzzyPIDState,
)
from plc_runtime.blocks.fuzzy_vu import ContractionExpansion, VariableUniverse
from plc_runtime.program import Program, ScanContext, TagBinder
from plc_runtime.tuning.paper_pid import PAPER_PID

__all__ = ["CONTROLLERS", "PaperLoop"]

CONTROLLERS = ("pid", "fuzzy", "vufuzzy")


def _paper_fuzzy() -> FuzzyPIDParams:
    # The base gains of plc_runtime.tuning.paper_pid (Table 2's PID row) and the paper's
    # Ke, Kec, Ku; the project file gives the tuned factors.
    kp0, ki0, kd0 = PAPER_PID
    return FuzzyPIDParams(
        kp0=kp0, ki0=ki0, kd0=kd0, ke=5.0, kec=0.8, ku=0.45, gain_scaling="relative",
        derivative_on="error", output_upper=math.inf, output_lower=-math.inf,
    )


def _paper_universe() -> VariableUniverse:
    return VariableUniverse(e=ContractionExpansion("power", tau=0.5, epsilon=0.1))


class PaperLoop(Program):
    @dataclass(frozen=True)
    class Params:
        """controller: pid | fuzzy | vufuzzy; fuzzy: the block (base gains and fuzzy
        factors, shared by all three); universe: the variable universes of vufuzzy."""

        controller: Literal["pid", "fuzzy", "vufuzzy"] = "fuzzy"
        fuzzy: FuzzyPIDParams = field(default_factory=_paper_fuzzy)
        universe: VariableUniverse = field(default_factory=_paper_universe)

    params: Params

    def setup(self, io: TagBinder) -> None:
        p = self.params
        block = p.fuzzy
        if p.controller == "vufuzzy":
            block = replace(block, universe=p.universe)
        elif block.universe.active:  # pid and fuzzy: fixed universes, whatever was given
            block = replace(block, universe=VariableUniverse())
        # The loop was at rest before the run (r = y = 0, e = 0): the derivative history
        # is primed with that, so the step at t = 0 gets the derivative kick of eq. (1)
        # like any later step (paper-b's at 2 s), as the continuous PID has it.
        self.block = FuzzyPID(block, FuzzyPIDState(primed=True))
        self.fuzzy_on = p.controller != "pid"
        self.r = io.real("paper.r")
        self.y = io.real("paper.y")
        self.u = io.real("paper.u", write=True)
        names = ("kp", "ki", "kd", "dkp", "dki", "dkd", "e_q", "ec_q", "alpha_e")
        self.extras = [io.real(f"paper.{n}", write=True) for n in names]

    def scan(self, ctx: ScanContext) -> None:
        out = self.block.step(FuzzyPIDInputs(self.r.value, self.y.value,
                                             fuzzy_enable=self.fuzzy_on), ctx.dt_s)
        self.u.value = out.output
        h = self.extras
        h[0].value = out.kp
        h[1].value = out.ki
        h[2].value = out.kd
        h[3].value = out.dkp
        h[4].value = out.dki
        h[5].value = out.dkd
        h[6].value = out.e_q
        h[7].value = out.ec_q
        h[8].value = out.alpha_e
