"""PIDCompact.step takes the common call (automatic, quiet pins, valid inputs) in one
pass; every call must give exactly what the general path (``_full_step``) gives."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs
from plc_runtime.blocks.pid_params import AUTOMATIC

STATE_FIELDS = [
    f.name
    for f in dataclasses.fields(PIDCompact().state)
    if f.name not in ("pretuner", "finetuner", "step_model")  # objects, compared by identity
]


def same(a: object, b: object) -> bool:
    """Equal and of the same type; NaN equals NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b and type(a) is type(b)


def random_inputs(rng: np.random.Generator, k: int) -> tuple[PIDInputs, float]:
    quiet = rng.random() < 0.85  # mostly the common call
    bad = [math.nan, math.inf, -math.inf, 1e308]

    edges = [0.0, -0.0, 5.0, 10.0, 80.0, 90.0, 100.0, 120.0, -50.0]  # the limits in PARAMS

    def value(lo: float, hi: float) -> float:
        r = rng.random()
        if r < 0.03:
            return float(rng.choice(bad))
        return float(rng.choice(edges)) if r < 0.15 else float(rng.uniform(lo, hi))

    inp = PIDInputs(
        Setpoint=value(-20.0, 140.0),
        Input=value(-20.0, 140.0),
        Input_PER=float(rng.uniform(-500.0, 30000.0)) if rng.random() < 0.95 else 32767.0,
        Disturbance=value(-5.0, 5.0) if rng.random() < 0.5 else 0.0,
        ManualEnable=not quiet and rng.random() < 0.4,
        ManualValue=value(-150.0, 150.0),
        ErrorAck=not quiet and rng.random() < 0.3,
        Reset=not quiet and rng.random() < 0.1,
        ModeActivate=not quiet and rng.random() < 0.3,
        Mode=AUTOMATIC if quiet or rng.random() < 0.6 else int(rng.choice([0, 1, 2, 4, 7])),
    )
    return inp, float(rng.choice([0.01, 0.01, 0.05, 0.1]))


PARAMS = [
    PIDCompactParams(Gain=2.0, Ti=5.0, Td=0.5, TdFiltRatio=0.1),
    PIDCompactParams(Gain=1.5, Ti=0.0, Td=0.0, InvertControl=True, OutputLowerLimit=-50.0),
    PIDCompactParams(
        Gain=3.0, Ti=2.0, Td=0.2, PWeighting=0.5, DWeighting=0.0, Cycle=0.05,
        InputUpperWarning=90.0, InputLowerWarning=10.0, SetpointUpperLimit=80.0,
        SetpointLowerLimit=5.0, MinimumOnTime=0.1, MinimumOffTime=0.05,
    ),
    PIDCompactParams(Gain=15.0, Ti=0.2, InputPerOn=True, ActivateRecoverMode=False),
    PIDCompactParams(Gain=1.0, Ti=1.0, SetSubstituteOutput=False, RunModeByStartup=False),
]  # fmt: skip


@pytest.mark.parametrize("index", range(len(PARAMS)))
def test_step_equals_the_general_path_call_for_call(index: int) -> None:
    rng = np.random.default_rng(100 + index)
    fast, full = PIDCompact(PARAMS[index]), PIDCompact(PARAMS[index])
    quiet_auto = 0
    for k in range(3000):
        inp, dt = random_inputs(rng, k)
        if k % 500 == 250:  # a gain change at run time, as a client's write does it
            gain, td = float(rng.uniform(0.5, 4.0)), float(rng.uniform(0.0, 1.0))
            for pid in (fast, full):
                if pid.state.State == AUTOMATIC:
                    pid.retune(Gain=gain, Td=td)
        was_auto = fast.state.State == AUTOMATIC
        got, want = fast.step(inp, dt), full._full_step(inp, dt)
        quiet_auto += was_auto and not (inp.ManualEnable or inp.Reset or inp.ModeActivate)
        assert len(got) == len(want)
        for name, a, b in zip(got._fields, got, want, strict=True):
            assert same(a, b), f"call {k}, {name}: step {a!r}, general path {b!r}"
        for name in STATE_FIELDS:
            a, b = getattr(fast.state, name), getattr(full.state, name)
            assert same(a, b), f"call {k}, state.{name}: step {a!r}, general path {b!r}"
        assert fast.components == full.components
    assert quiet_auto > 500  # the common call was exercised, not only the general one
