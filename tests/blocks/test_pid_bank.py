"""PIDCompactBank gives the same numbers as N scalar PIDCompact blocks."""

from __future__ import annotations

import numpy as np
import pytest

from plc_runtime.blocks.pid_bank import PIDCompactBank
from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs, PIDParamError


def random_params(rng: np.random.Generator, n: int) -> list[PIDCompactParams]:
    def maybe_zero(lo: float, hi: float) -> float:
        return 0.0 if rng.random() < 0.25 else float(rng.uniform(lo, hi))

    return [
        PIDCompactParams(
            Gain=float(rng.uniform(0.0, 5.0)),
            Ti=maybe_zero(0.05, 10.0),
            Td=maybe_zero(0.01, 2.0),
            TdFiltRatio=maybe_zero(0.0, 1.0),
            PWeighting=float(rng.uniform(0.0, 1.0)),
            DWeighting=float(rng.uniform(0.0, 1.0)),
            InvertControl=bool(rng.random() < 0.3),
            OutputLowerLimit=float(rng.uniform(-100.0, 0.0)),
            OutputUpperLimit=float(rng.uniform(1.0, 100.0)),
            SetpointUpperLimit=float(rng.uniform(60.0, 130.0)),
            SetpointLowerLimit=float(rng.uniform(-10.0, 20.0)),
        )
        for _ in range(n)
    ]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_bank_equals_scalar_on_random_sequences(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, calls = 40, 300
    params = random_params(rng, n)
    bank = PIDCompactBank(params)
    scalars = [PIDCompact(p) for p in params]
    manual = np.zeros(n, dtype=bool)
    switched = at_hi = at_lo = sp_cut = 0
    for k in range(calls):
        dt = float(rng.choice([0.01, 0.05, 0.1]))
        sp = rng.uniform(-20.0, 140.0, n)  # also beyond the setpoint and PV limits
        pv = rng.uniform(-20.0, 140.0, n)
        dist = rng.uniform(-5.0, 5.0, n)
        if k % 9 == 0:
            new = rng.random(n) < 0.3
            switched += int(np.sum(new != manual))
            manual = new
        mv = rng.uniform(-150.0, 150.0, n)
        got = bank.step(sp, pv, dt, dist, manual, mv).copy()
        want = [
            pid.step(
                PIDInputs(
                    Setpoint=sp[i],
                    Input=pv[i],
                    Disturbance=dist[i],
                    ManualEnable=bool(manual[i]),
                    ManualValue=mv[i],
                ),
                dt,
            ).Output
            for i, pid in enumerate(scalars)
        ]
        # exact (stronger than the 1e-9 asked): the same arithmetic in the same order
        np.testing.assert_array_equal(got, np.array(want), err_msg=f"call {k}")
        auto = ~manual
        at_hi += int(np.sum(auto & (got == bank.out_hi)))
        at_lo += int(np.sum(auto & (got == bank.out_lo)))
        sp_cut += int(np.sum((sp > bank.sp_hi) | (sp < bank.sp_lo)))
        p, i_, d = bank.P, bank.I, bank.D
        comps = np.array([pid.components for pid in scalars])
        np.testing.assert_array_equal(np.stack([p, i_, d], axis=1), comps)
    assert switched > 50  # the sequences did exercise manual <-> automatic
    # ... and automatic at both output limits, and setpoints beyond their limits
    assert at_hi > 100 and at_lo > 100 and sp_cut > 1000


def test_bank_saturates_and_leaves_saturation_like_the_scalar() -> None:
    p = PIDCompactParams(Gain=1.0, Ti=1.0, OutputUpperLimit=10.0)
    bank = PIDCompactBank.uniform(p, 3)
    scalar = PIDCompact(p)
    for k in range(200):
        pv = 12.0 if k < 150 else 19.0
        out = bank.step(np.full(3, 20.0), np.full(3, pv), 0.1)
        assert out[0] == scalar.step(PIDInputs(Setpoint=20.0, Input=pv), 0.1).Output
    assert bank.I[0] == pytest.approx(2.0 + 0.1 * 50)


def test_bank_refuses_what_it_does_not_compute() -> None:
    with pytest.raises(PIDParamError, match="Cycle"):
        PIDCompactBank([PIDCompactParams(Cycle=0.5)])
    with pytest.raises(PIDParamError, match="at least one"):
        PIDCompactBank([])
