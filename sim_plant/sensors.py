"""Analog sensors the S7 way: lag, seeded noise, faults, and the raw 0..27648 word.

Measurement. A transducer's reading follows the true value with a first-order lag (exact
over a step with the value held), plus white noise and, when drifting, an offset:

    y' = (x - y) / tau_s,    reading = y + noise_std * n + drift,   n ~ N(0, 1).

Raw value. The reading is converted as an S7-1200 analog input does (S7-1200 System
Manual, "Analog input representation" for voltage and current): the measuring range
``lo..hi`` maps linearly to 0..27648 (rounded to an integer), readings above the range
continue into the overshoot range up to 32511, below it down to -4864 (the 4-20 mA
undershoot range, 1.185 mA); beyond these the module reports overflow 32767 (16#7FFF) or
underflow -32768 (16#8000). A broken wire reads 32767. Scaling back
(``decode_raw``, like NORM_X + SCALE_X) is linear in the raw value, so 32767 on a
0-10 bar transducer reads 11.85 bar: a program must check the raw word (or the alarm
limits) to see a wire break, exactly as on the PLC.

Physical range. A transducer may also have a ``floor``: the lowest value it can indicate
at all, whatever the noise. A flowmeter's is 0: a turbine meter counts pulses, and no
pulses is no flow, never a negative one (without the floor its noise at zero flow would read
-0.03 L/min, outside the tag's range). A pressure transducer has none: its 4-20 mA signal
does undershoot, into the S7 undershoot range.

Faults (``SensorFault``): STUCK freezes the raw word at its value when the fault began;
WIRE_BREAK reads 32767; DRIFT adds an offset growing at ``drift_per_s`` (units per second)
from the moment it began. Clearing a fault (NONE) returns to normal readings and drops
the drift offset.

Noise is drawn from a numpy ``Generator`` seeded explicitly (``NoiseSource``), in blocks,
so a run with the same seed gives the same readings bit for bit. The step function takes
the normal sample as an input and stays pure.

Defaults: a 0-10 bar pressure transducer (4-20 mA, 10 ms lag, 0.01 bar noise) and a
0-10 L/min turbine flowmeter with a 4-20 mA transmitter (0.1 s lag from its pulse
averaging, 0.02 L/min noise).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "FLOWMETER",
    "PRESSURE_TRANSDUCER",
    "RAW_NOMINAL",
    "RAW_OVERFLOW",
    "RAW_OVERSHOOT_MAX",
    "RAW_UNDERFLOW",
    "RAW_UNDERSHOOT_MIN",
    "FlowmeterParams",
    "NoiseSource",
    "SensorFault",
    "SensorParams",
    "SensorState",
    "decode_raw",
    "encode_raw",
    "sensor_step",
    "set_fault",
]

# builds a NamedTuple without its Python-level __new__ (the step runs every scan)
_new = tuple.__new__

RAW_NOMINAL = 27648  # the S7 nominal full scale
RAW_OVERSHOOT_MAX = 32511  # highest value of the overshoot range
RAW_UNDERSHOOT_MIN = -4864  # lowest value of the undershoot range (4-20 mA: 1.185 mA)
RAW_OVERFLOW = 32767  # 16#7FFF: overflow, or a broken wire
RAW_UNDERFLOW = -32768  # 16#8000: underflow


class SensorFault(enum.IntEnum):
    """Injected sensor faults; the values are the codes of the ``sim.fault_*`` tags."""

    NONE = 0
    STUCK = 1
    WIRE_BREAK = 2
    DRIFT = 3


# enum members as plain names: looking them up on the class costs more than the step
_NONE, _STUCK, _WIRE_BREAK = SensorFault.NONE, SensorFault.STUCK, SensorFault.WIRE_BREAK


@dataclass(frozen=True)
class SensorParams:
    """An analog transducer (defaults: the 0-10 bar pressure transducer).

    Parameters
    ----------
    lo, hi : measuring range in engineering units (mapped to raw 0..27648).
    tau_s : time constant of the first-order lag (0: none).
    noise_std : standard deviation of the white noise, engineering units.
    drift_per_s : rate of the drift fault, engineering units per second.
    floor : the lowest reading the transducer can give (None: no floor; the signal may
        undershoot ``lo``).
    """

    lo: float = 0.0
    hi: float = 10.0
    tau_s: float = 0.01
    noise_std: float = 0.01
    drift_per_s: float = 0.05
    floor: float | None = None

    def __post_init__(self) -> None:
        if not self.hi > self.lo:
            raise ValueError("sensor range needs hi > lo")
        if self.tau_s < 0 or self.noise_std < 0:
            raise ValueError("sensor tau_s and noise_std must be >= 0")
        if self.floor is not None and not math.isfinite(self.floor):
            raise ValueError("sensor floor must be a finite number (or null)")


@dataclass(frozen=True)
class FlowmeterParams(SensorParams):
    """A flowmeter: the defaults of a 0-10 L/min turbine meter with a 4-20 mA transmitter,
    which never reads below zero flow."""

    tau_s: float = 0.1
    noise_std: float = 0.02
    floor: float | None = 0.0


PRESSURE_TRANSDUCER = SensorParams()
FLOWMETER = FlowmeterParams()


class SensorState(NamedTuple):
    lagged: float  # the lagged true value, engineering units
    fault: SensorFault = SensorFault.NONE
    stuck_raw: int = 0  # the raw word frozen by a STUCK fault
    drift: float = 0.0  # the offset accumulated by a DRIFT fault
    raw: int = 0  # the last raw word


def encode_raw(value: float, lo: float, hi: float) -> int:
    """Engineering value -> S7 raw word (0..27648 nominal, overshoot/undershoot, 32767/-32768)."""
    if not math.isfinite(value):
        return RAW_OVERFLOW
    raw = round((value - lo) / (hi - lo) * RAW_NOMINAL)
    if raw > RAW_OVERSHOOT_MAX:
        return RAW_OVERFLOW
    if raw < RAW_UNDERSHOOT_MIN:
        return RAW_UNDERFLOW
    return raw


def decode_raw(raw: int, lo: float, hi: float) -> float:
    """S7 raw word -> engineering value, linearly (NORM_X then SCALE_X, no clamping)."""
    return lo + (hi - lo) * raw / RAW_NOMINAL


def sensor_step(
    params: SensorParams, state: SensorState, true_value: float, noise: float, dt_s: float
) -> SensorState:
    """Advance the sensor by ``dt_s`` and read it; ``noise`` is a N(0, 1) sample."""
    if params.tau_s > 0.0 and dt_s > 0.0:
        lagged = true_value + (state.lagged - true_value) * math.exp(-dt_s / params.tau_s)
    elif dt_s > 0.0 or params.tau_s == 0.0:
        lagged = true_value
    else:
        lagged = state.lagged
    fault = state.fault
    drift = state.drift
    floor = params.floor
    if fault is _NONE:
        reading = lagged + params.noise_std * noise
        if floor is not None and reading < floor:
            reading = floor
        raw = encode_raw(reading, params.lo, params.hi)
    elif fault is _WIRE_BREAK:
        raw = RAW_OVERFLOW
    elif fault is _STUCK:
        raw = state.stuck_raw
    else:  # DRIFT
        drift += params.drift_per_s * dt_s
        reading = lagged + params.noise_std * noise + drift
        if floor is not None and reading < floor:
            reading = floor
        raw = encode_raw(reading, params.lo, params.hi)
    return _new(SensorState, (lagged, fault, state.stuck_raw, drift, raw))


def set_fault(state: SensorState, fault: SensorFault | int) -> SensorState:
    """The state with ``fault`` beginning now (STUCK freezes the current raw word)."""
    f = SensorFault(fault)
    if f is state.fault:
        return state
    return SensorState(state.lagged, f, state.raw, 0.0, state.raw)


class NoiseSource:
    """Standard-normal samples from ``numpy.random.default_rng(seed)``, drawn in blocks."""

    def __init__(self, seed: int | np.random.SeedSequence, block: int = 4096) -> None:
        self._rng = np.random.default_rng(seed)
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        i = self._i
        if i >= len(self._buf):
            self._buf = self._rng.standard_normal(self._block).tolist()
            i = 0
        self._i = i + 1
        return self._buf[i]
