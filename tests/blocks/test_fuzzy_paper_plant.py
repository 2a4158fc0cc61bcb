"""The paper's comparison on its plant G(s) = 43956 / (0.0037 s² + s).

A plain PID and the fuzzy PID with the same base gains, on an exact zero-order-hold
discretisation of the plant (computed here with scipy, checked against python-control),
a step to 5 and, at t = 2 s, a step to 15 (the paper's "with interference" case). The
paper reports overshoots of 16.18 % (PID) and 10.76 % (fuzzy PID) for the first step;
the goal here is below the PID and at most 5 %, and at most 3.5 % for the second.

Settings of this block-level check (the reproduction project, programs/paper.yaml, has
its own: the paper's PID by plc_runtime.tuning.paper_pid and searched factors): Kp0 = 0.006, Ki0 = 0.01 1/s,
Kd0 = 2e-6 s; the paper's Ke = 5, Kec = 0.8, Ku = 0.45; relative gain scaling with
per-gain scales 0.3 / 0.5 / 6.5; D on the measurement; no output limits; dt = 0.5 ms.
"""

from __future__ import annotations

import math

import control
import numpy as np
from scipy.linalg import expm

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDParams

K, TAU = 43956.0, 0.0037  # G(s) = K / (s (TAU s + 1))
DT = 5e-4
BASE = {"kp0": 0.006, "ki0": 0.01, "kd0": 2e-6, "output_upper": math.inf,
        "output_lower": -math.inf, "derivative_on": "measurement"}
FUZZY = {"gain_scaling": "relative", "kp_scale": 0.3, "ki_scale": 0.5, "kd_scale": 6.5}


def zoh(dt: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([[0.0, 1.0], [0.0, -1.0 / TAU]])
    b = np.array([[0.0], [K / TAU]])
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2:] = a * dt, b * dt
    e = expm(m)
    return e[:2, :2], e[:2, 2]


def simulate(params: FuzzyPIDParams, fuzzy: bool) -> tuple[np.ndarray, list[float]]:
    ad, bd = zoh(DT)
    block = FuzzyPID(params)
    x = np.zeros(2)
    ys, kds = [], []
    for k in range(round(4.0 / DT)):
        sp = 5.0 if k * DT < 2.0 - 1e-9 else 15.0
        o = block.step(FuzzyPIDInputs(setpoint=sp, pv=float(x[0]), fuzzy_enable=fuzzy), DT)
        x = ad @ x + bd * o.output
        ys.append(float(x[0]))
        kds.append(o.kd)
    return np.array(ys), kds


def overshoots(y: np.ndarray) -> tuple[float, float, float]:
    """(first step, second step relative to the step, second step as the paper divides)."""
    half = round(2.0 / DT)
    a, b = y[:half], y[half:]
    return ((a.max() - 5.0) / 5.0 * 100, (b.max() - 15.0) / 10.0 * 100,
            (b.max() - 15.0) / 15.0 * 100)


def test_zoh_matches_python_control() -> None:
    ad, bd = zoh(DT)
    sysd = control.c2d(control.ss([[0, 1], [0, -1 / TAU]], [[0], [K / TAU]], [[1, 0]], [[0]]),
                       DT, method="zoh")
    np.testing.assert_allclose(ad, sysd.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(bd, np.asarray(sysd.B).ravel(), rtol=1e-10)


def test_fuzzy_pid_overshoots_less_than_pid_on_the_paper_plant() -> None:
    y_pid, _ = simulate(FuzzyPIDParams(**BASE), fuzzy=False)  # type: ignore[arg-type]
    y_fz, kds = simulate(FuzzyPIDParams(**BASE, **FUZZY), fuzzy=True)  # type: ignore[arg-type]
    pid, fz = overshoots(y_pid), overshoots(y_fz)
    assert pid[0] > 10.0  # a PID of the paper's kind (it reports 16 %)
    assert fz[0] < pid[0] and fz[0] <= 5.0
    assert fz[1] < pid[1] and fz[1] <= 3.5 and fz[2] <= 3.5
    for y in (y_pid, y_fz):  # both settle on each setpoint
        assert abs(y[int(1.9 / DT)] - 5.0) < 0.025 and abs(y[-1] - 15.0) < 0.05
    # The self-tuning shows in the gains: Kd swings well above its base and back.
    assert max(kds) > 5 * BASE["kd0"] and kds[-1] < BASE["kd0"]  # type: ignore[operator]
