"""Pulse-width modulation of a PID output, as PID_Compact's ``Output_PWM`` does it.

The PWM period is the PID algorithm sample time; the pulse is output in whole task cycles
(the block's call cycle). At the start of each period the wanted on-time, in cycles, is
``duty * cycles_per_period + carry``:

- shorter than the minimum on-time: no pulse this period;
- leaving a break shorter than the minimum off-time: on for the whole period;
- otherwise rounded to the nearest whole cycle.

What was not output (or output too much) is the new ``carry``, added to the next period,
so the mean duty over many periods equals the commanded duty. Minimum on/off times are
rounded to whole cycles first. Example (Siemens manual): cycle 0.1 s, period 1 s, minimum
on-time 0.2 s, duty 15 %: no pulse in the first period, 0.3 s in the second, and so on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(slots=True)
class PWMState:
    """The modulator's memory: where it is in the current period and what it owes."""

    cycles_per_period: int = 1
    on_cycles: int = 0
    position: int = 0  # calls into the current period
    carry: float = 0.0  # on-time owed to the next period, in cycles


def whole_cycles(time_s: float, cycle_s: float) -> int:
    """``time_s`` rounded to a whole number of task cycles (at least 0)."""
    return max(0, math.floor(time_s / cycle_s + 0.5))


def start_period(
    pwm: PWMState, duty: float, cycles: int, min_on_cycles: int, min_off_cycles: int
) -> None:
    """Begin a PWM period of ``cycles`` calls with ``duty`` in [0, 1]."""
    # (comparisons rather than min/max: this runs at every algorithm step)
    if cycles < 1:
        cycles = 1
    duty = duty if 0.0 < duty < 1.0 else 1.0 if duty >= 1.0 else 0.0  # NaN: 0
    wanted = duty * cycles + pwm.carry
    if wanted < min_on_cycles or wanted <= 0.0:
        on = 0
    elif cycles - wanted < min_off_cycles:
        on = cycles
    else:
        on = math.floor(wanted + 0.5)  # 0..cycles, as 0 < wanted <= cycles here
    pwm.cycles_per_period = cycles
    pwm.on_cycles = on
    pwm.position = 0
    # Bounded: a period can owe at most one period either way.
    carry = wanted - on
    pwm.carry = carry if -cycles < carry < cycles else float(cycles if carry > 0 else -cycles)


def tick(pwm: PWMState) -> bool:
    """The pulse level for this call; advances one cycle in the period."""
    level = pwm.position < pwm.on_cycles
    pwm.position += 1
    return level
