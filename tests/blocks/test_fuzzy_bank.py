"""FuzzyPIDBank gives the numbers of N scalar FuzzyPID blocks."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from plc_runtime.blocks.fuzzy_bank import FuzzyPIDBank
from plc_runtime.blocks.fuzzy_pid import (
    FuzzyConfigError,
    FuzzyPID,
    FuzzyPIDInputError,
    FuzzyPIDInputs,
    FuzzyPIDParams,
)
from plc_runtime.blocks.fuzzy_rules import RuleSpec
from plc_runtime.blocks.fuzzy_vu import ContractionExpansion, VariableUniverse

EXPO = ContractionExpansion(form="exponential", lam=0.7, k=0.3)
POWER = ContractionExpansion(form="power", tau=0.6, epsilon=0.1)

PARAMS = [
    FuzzyPIDParams(kp0=1.0, ki0=0.5, kd0=0.1, output_lower=-5.0, output_upper=5.0),
    FuzzyPIDParams(kp0=2.0, ti_s=3.0, td_s=0.2, anti_windup="back_calculation",
                   universe=VariableUniverse(e=EXPO, ec=EXPO), output_lower=-1.0,
                   output_upper=1.0),
    FuzzyPIDParams(kp0=0.5, ki0=1.0, universe=VariableUniverse(e=POWER, output="e_ec"),
                   derivative_on="measurement", invert_control=True, gain_scaling="relative",
                   derivative_filter_s=0.05, output_lower=-2.0, output_upper=3.0),
    FuzzyPIDParams(kp0=0.2, ki0=2.0, kd0=0.0, anti_windup="none", rule_error="pv_minus_sp",
                   ke=1.0, kec=0.1, kp_scale=0.3, ki_scale=2.0, output_lower=-math.inf,
                   output_upper=math.inf),
    FuzzyPIDParams(kp0=3.0, ki0=0.0, kd0=0.5, universe=VariableUniverse(ec=POWER, output="none"),
                   output_lower=0.0, output_upper=10.0),
]


def compare(scalar: object, bank: object, i: int, where: str) -> None:
    for f in fields(scalar):  # type: ignore[arg-type]
        a, b = getattr(scalar, f.name), getattr(bank, f.name)[i]
        if isinstance(a, bool):
            assert a == bool(b), (where, f.name)
        elif math.isnan(a):
            assert math.isnan(b), (where, f.name)
        else:
            assert b == pytest.approx(a, rel=1e-12, abs=1e-12), (where, f.name)


def test_bank_equals_scalar_on_random_sequences() -> None:
    rng = np.random.default_rng(42)
    n_rep = 4
    params = PARAMS * n_rep
    bank = FuzzyPIDBank(params)
    blocks = [FuzzyPID(p) for p in params]
    n = len(params)
    for k in range(400):
        sp = rng.normal(0.0, 1.5, n)
        pv = sp + rng.normal(0.0, 1.0, n) * (1.0 if k % 50 < 25 else 0.05)
        man = rng.random(n) < 0.05
        mv = rng.normal(0.0, 2.0, n)
        rst = rng.random(n) < 0.01
        fz = rng.random(n) > 0.05
        if k in (100, 101):
            pv[3] = math.nan
        if k == 200:
            mv[0], man[0] = math.inf, True
        out = bank.step(sp, pv, 0.05, manual_enable=man, manual_value=mv, fuzzy_enable=fz,
                        reset=rst)
        for i, blk in enumerate(blocks):
            o = blk.step(FuzzyPIDInputs(float(sp[i]), float(pv[i]), bool(man[i]), float(mv[i]),
                                        bool(fz[i]), bool(rst[i])), 0.05)
            compare(o, out, i, f"step {k}, instance {i}")
            compare(blk.state, bank.state, i, f"state after step {k}, instance {i}")
    assert bank.state.instance(0) == blocks[0].state


def test_bank_of_one_params_and_broadcast_inputs() -> None:
    bank = FuzzyPIDBank(PARAMS[0], n=3)
    out = bank.step(1.0, np.array([0.0, 0.5, 1.0]), 0.1)
    single = [FuzzyPID(PARAMS[0]).step(FuzzyPIDInputs(1.0, pv), 0.1) for pv in (0.0, 0.5, 1.0)]
    assert out.output.tolist() == pytest.approx([s.output for s in single])
    assert bank.n == 3 and bank.state.instance(2).primed


def test_bank_refuses_mixed_rule_bases_and_bad_dt() -> None:
    other = FuzzyPIDParams(rules=RuleSpec(preset="classic"))
    with pytest.raises(FuzzyConfigError, match="share rules"):
        FuzzyPIDBank([PARAMS[0], other])
    with pytest.raises(FuzzyConfigError, match="at least one instance"):
        FuzzyPIDBank(PARAMS[0])
    bank = FuzzyPIDBank(PARAMS[0], n=2)
    with pytest.raises(FuzzyPIDInputError):
        bank.step(0.0, 0.0, -0.1)


def test_step_auto_equals_the_scalar_blocks() -> None:
    """The search's fast step: every kind of instance above (limits, back-calculation,
    variable universes, measurement derivative, inverted), automatic mode."""
    rng = np.random.default_rng(5)
    params = PARAMS * 3
    bank = FuzzyPIDBank(params)
    blocks = [FuzzyPID(p) for p in params]
    for k in range(300):
        sp = float(rng.normal(0.0, 1.5))
        pv = rng.normal(0.0, 1.5, len(params))
        u = bank.step_auto(sp, pv, 0.01).copy()
        want = [b.step(FuzzyPIDInputs(sp, float(pv[i])), 0.01).output
                for i, b in enumerate(blocks)]
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12, err_msg=f"step {k}")


def test_candidates_bank_is_its_instances() -> None:
    base = PARAMS[3]
    ke = np.array([0.5, 1.0, 4.0])
    bank = FuzzyPIDBank.candidates(base, ke=ke, kp_scale=np.array([0.0, 1.0, 2.0]),
                                   rule_error=np.array(["sp_minus_pv", "pv_minus_sp",
                                                        "sp_minus_pv"]))
    assert bank.instance_params(1) == FuzzyPIDParams(
        **{**{f.name: getattr(base, f.name) for f in fields(base)},
           "ke": 1.0, "kp_scale": 1.0, "rule_error": "pv_minus_sp"})
    blocks = [FuzzyPID(p) for p in bank.params]
    rng = np.random.default_rng(9)
    for _ in range(100):
        pv = rng.normal(0.0, 2.0, 3)
        u = bank.step_auto(1.0, pv, 0.02).copy()
        want = [b.step(FuzzyPIDInputs(1.0, float(pv[i])), 0.02).output
                for i, b in enumerate(blocks)]
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12)
