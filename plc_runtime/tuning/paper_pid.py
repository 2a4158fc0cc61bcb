"""The paper's PID: the base gains by a stated rule, from the PID row of Table 2.

The paper (Mustak et al.) gives the PID law (eqs. (1)-(4): u = Kp e + Ki ∫e dt + Kd de/dt,
L(s) = Kp + Ki/s + Kd s, on the error) and the plant G(s) = K / (a s² + s), K = 43956,
a = 0.0037 s (eq. (5)), but not its gains. Table 2 gives three figures of the PID's
response to a step to 5: the maximum 5.809, the peak time 0.04 s and the "rest time"
0.01889 s, which the paper defines as "the time when the output value can reach the
infinity value", i.e. the first time y reaches its final value 5.

**Rule.** The base gains are the ideal PID of eq. (4) whose continuous closed loop

    T(s) = K (Kd s² + Kp s + Ki) / (a s³ + (1 + K Kd) s² + K Kp s + K Ki)

has exactly those three figures: three equations in three unknowns, solved here by
least squares (scipy) on the analytic step response. The solution is unique in the
region searched and needs no weighting: Kp = 0.0027873, Ki = 0.16932 1/s,
Kd = 3.0244e-5 s (Ti = 16.5 ms, Td = 10.9 ms). ``calibrate()`` recomputes it; the tests
check the committed gains against python-control's closed loop.

A step from rest on an ideal PID on the error carries a derivative kick (an impulse of
area Kd·Δr); the discrete block gives the same area in one sample when its derivative
history is primed with the error before the step (``programs/paper_loop.py`` starts
the block at rest, e = 0), so Table 3's second step (5 -> 15, linear: twice the first
step's deviations) follows with the same gains: peak 15 + 2·0.809 = 16.618 at 2.04 s.

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PAPER_PID", "TABLE2_PID", "PIDFigures", "calibrate", "closed_loop", "figures"]

K, A = 43956.0, 0.0037  # G(s) = K / (A s^2 + s)


@dataclass(frozen=True)
class PIDFigures:
    """What Table 2 gives of a step response: maximum, peak time, time to first reach
    the final value ("rest time"), for a step of ``step`` from rest."""

    peak: float
    peak_time_s: float
    rest_time_s: float
    step: float = 5.0


TABLE2_PID = PIDFigures(peak=5.809, peak_time_s=0.04, rest_time_s=0.01889)

# The gains calibrate() finds, to five significant digits (committed in default_project/paper.yaml).
PAPER_PID = (0.0027873, 0.16932, 3.0244e-5)


def closed_loop(kp: float, ki: float, kd: float) -> tuple[list[float], list[float]]:
    """Numerator and denominator of T(s) = C G / (1 + C G), C = Kp + Ki/s + Kd s."""
    return ([K * kd, K * kp, K * ki], [A, 1.0 + K * kd, K * kp, K * ki])


def step_response(kp: float, ki: float, kd: float, t: np.ndarray) -> np.ndarray:
    """Unit step response of ``closed_loop`` at times ``t``, by partial fractions of
    T(s)/s (its poles are distinct for any gains near the paper's)."""
    num, den = closed_loop(kp, ki, kd)
    den_s = np.polymul(den, [1.0, 0.0])
    poles = np.roots(den_s)
    res = np.polyval(num, poles) / np.polyval(np.polyder(den_s), poles)
    y = (res[None, :] * np.exp(np.outer(t, poles))).sum(axis=1)
    return np.asarray(y.real)


def figures(kp: float, ki: float, kd: float, step: float = 5.0,
            t_end_s: float = 0.2, points: int = 40001) -> PIDFigures:
    """Peak, peak time and first time at the final value of the continuous closed loop
    (``step_response``; peak refined by a parabola, crossing interpolated)."""
    t = np.linspace(0.0, t_end_s, points)
    y = step * step_response(kp, ki, kd, t)
    h = t[1] - t[0]
    i = int(np.argmax(y))
    if 0 < i < y.size - 1:
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2.0 * y1 + y2
        d = 0.5 * (y0 - y2) / den if den != 0.0 else 0.0
        peak, t_peak = y1 - 0.25 * (y0 - y2) * d, t[i] + d * h
    else:
        peak, t_peak = float(y[i]), float(t[i])
    above = np.nonzero(y >= step)[0]
    if above.size == 0 or above[0] == 0:
        rest = math.nan
    else:
        j = int(above[0])
        rest = float(t[j - 1] + h * (step - y[j - 1]) / (y[j] - y[j - 1]))
    return PIDFigures(float(peak), float(t_peak), rest, step)


def calibrate(target: PIDFigures = TABLE2_PID) -> tuple[float, float, float]:
    """(Kp, Ki 1/s, Kd s): the ideal PID whose step response has ``target``'s figures."""
    from scipy.optimize import least_squares  # only here: the block's users need no scipy

    def residual(x: np.ndarray) -> list[float]:
        f = figures(math.exp(x[0]), math.exp(x[1]), x[2] * 1e-6, target.step)
        if not math.isfinite(f.rest_time_s):
            return [10.0, 10.0, 10.0]
        return [f.peak / target.peak - 1.0, f.peak_time_s / target.peak_time_s - 1.0,
                f.rest_time_s / target.rest_time_s - 1.0]

    # Start: the PI that the symmetric optimum gives for this plant (Kd = 0).
    x0 = np.array([math.log(1.0 / (3.0 * K * A)), math.log(1.0 / (27.0 * K * A * A)), 0.0])
    sol = least_squares(residual, x0, diff_step=1e-4, xtol=1e-12, ftol=1e-12)
    return math.exp(sol.x[0]), math.exp(sol.x[1]), float(sol.x[2]) * 1e-6
