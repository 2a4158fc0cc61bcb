"""Parameters, pins and codes of PIDCompact (names as in the S7 PID_Compact V2 block).

``PIDCompactParams`` is the block's configuration (what TIA Portal keeps in the
technology object: ``Config.*``, ``Retain.CtrlParams.*``, the error reaction); it is
frozen and built from project-file data by ``plc_runtime.program.params.build_params``, so a
program can embed it in its own ``Params``::

    programs:
      - name: spray
        class: spray_cascade:SprayCascade
        params:
          pressure_pid: {Gain: 2.5, Ti: 0.8, OutputLowerLimit: 0.0}

Gains live on in the block's state (``PIDGains``) so tuning and ``retune`` can change
them at run time; the params hold their initial values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import NamedTuple

from .pid_rules import FineTuneRule, PretuneRule

REAL_MAX = 3.402823e38  # the largest S7 REAL: Siemens' "no limit"
PER_FULL_SCALE = 27648  # S7 analog value of 100 %

# ErrorBits (DWORD), PID_Compact V2 codes
ERR_INPUT_LIMITS = 0x0001  # Input outside InputLowerLimit..InputUpperLimit
ERR_INPUT_PER = 0x0002  # invalid Input_PER (overflow / wire break 7FFFh, underflow 8000h)
ERR_FINE_OSCILLATION = 0x0004  # fine tuning: the oscillation could not be maintained
ERR_PRETUNE_TOO_CLOSE = 0x0008  # pretuning: PV too close to the setpoint
ERR_SETPOINT_CHANGED = 0x0010  # setpoint changed by more than CancelTuningLevel
ERR_PRETUNE_IN_FINE = 0x0020  # pretuning requested during fine tuning
ERR_PRETUNE_OUTPUT_LIMITS = 0x0080  # output limits leave no room for the test
ERR_INVALID_TUNING_RESULT = 0x0100  # tuning gave invalid parameters
ERR_INPUT_INVALID = 0x0200  # Input is not a finite number
ERR_CALCULATION = 0x0400  # the output value could not be calculated
ERR_SETPOINT_INVALID = 0x1000  # Setpoint is not a finite number
ERR_MANUAL_VALUE = 0x10000  # ManualValue is not a finite number (manual mode)
ERR_DISTURBANCE = 0x40000  # Disturbance is not a finite number (treated as 0)
ERR_TUNING_TIMEOUT = 0x80000  # ours, not Siemens': tuning exceeded TuneTimeout

# Warning (DWORD)
WARN_NO_INFLECTION = 0x0001  # pretuning found no inflection point (integrating process)
WARN_SETPOINT_LIMITED = 0x0004
WARN_MODE_LOCKED = 0x0010  # mode not changed: Reset or ManualEnable is TRUE
WARN_INPUT_WARNING = 0x0040  # PV reached a warning limit
WARN_INVALID_MODE = 0x0080  # ModeActivate with Mode not in 0..4
WARN_MANUAL_LIMITED = 0x0100  # ManualValue limited to the output limits
WARN_SELF_CLEARING = WARN_SETPOINT_LIMITED | WARN_INPUT_WARNING | WARN_MANUAL_LIMITED

# States
INACTIVE, PRETUNING, FINE_TUNING, AUTOMATIC, MANUAL, SUBSTITUTE = range(6)


class PIDParamError(ValueError):
    """A PIDCompact parameter is out of range; the message says which and how to fix it."""


class PIDStepError(ValueError):
    """``step`` was called with a time step it cannot use."""


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise PIDParamError(msg)


def _finite(**values: float) -> None:
    for name, v in values.items():
        _check(math.isfinite(v), f"{name} must be a finite number, not {v!r}")


@dataclass(frozen=True)
class PIDGains:
    """The PID parameters in use (S7 ``Retain.CtrlParams``).

    Gain is dimensionless when PV and output share units (in general output units per PV
    unit); Ti and Td are in s. TdFiltRatio is a (derivative delay T1 = a·Td), PWeighting is
    b, DWeighting is c of the law in ``pid_compact``.
    """

    Gain: float = 1.0
    Ti: float = 20.0  # 0 switches the integral action off
    Td: float = 0.0  # 0 switches the derivative action off
    TdFiltRatio: float = 0.2
    PWeighting: float = 1.0
    DWeighting: float = 1.0

    def __post_init__(self) -> None:
        _finite(**{f.name: getattr(self, f.name) for f in fields(self)})
        _check(self.Gain >= 0, "Gain must be >= 0; use InvertControl for reverse action")
        _check(self.Ti >= 0, "Ti must be >= 0 s (0 switches the integral action off)")
        _check(self.Td >= 0, "Td must be >= 0 s (0 switches the derivative action off)")
        _check(self.TdFiltRatio >= 0, "TdFiltRatio must be >= 0")
        _check(0 <= self.PWeighting <= 1, "PWeighting must lie in 0..1")
        _check(0 <= self.DWeighting <= 1, "DWeighting must lie in 0..1")


@dataclass(frozen=True)
class Scaling:
    """Input_PER → ScaledInput: two points of a straight line (S7 ``Config.InputScaling``)."""

    UpperPointIn: float = float(PER_FULL_SCALE)
    LowerPointIn: float = 0.0
    UpperPointOut: float = 100.0
    LowerPointOut: float = 0.0

    def __post_init__(self) -> None:
        _finite(**{f.name: getattr(self, f.name) for f in fields(self)})
        _check(self.UpperPointIn != self.LowerPointIn, "InputScaling points In must differ")

    def scale(self, raw: float) -> float:
        span_in = self.UpperPointIn - self.LowerPointIn
        span_out = self.UpperPointOut - self.LowerPointOut
        return self.LowerPointOut + (raw - self.LowerPointIn) * span_out / span_in


@dataclass(frozen=True)
class PIDCompactParams:
    """Configuration of one PIDCompact. Times in s; output values in output units
    (% by default); PV values in PV units (the units of Input / ScaledInput)."""

    # PID parameters (initial; see PIDGains)
    Gain: float = 1.0
    Ti: float = 20.0
    Td: float = 0.0
    TdFiltRatio: float = 0.2
    PWeighting: float = 1.0
    DWeighting: float = 1.0
    Cycle: float = 0.0  # PID algorithm sample time; 0: every call (see module docs)
    # control logic and process value
    InvertControl: bool = False
    InputPerOn: bool = False  # True: the PV is Input_PER scaled by InputScaling
    InputScaling: Scaling = field(default_factory=Scaling)
    InputUpperLimit: float = 120.0
    InputLowerLimit: float = 0.0
    InputUpperWarning: float = REAL_MAX
    InputLowerWarning: float = -REAL_MAX
    SetpointUpperLimit: float = REAL_MAX
    SetpointLowerLimit: float = -REAL_MAX
    # output
    OutputUpperLimit: float = 100.0
    OutputLowerLimit: float = 0.0
    MinimumOnTime: float = 0.0  # Output_PWM
    MinimumOffTime: float = 0.0
    # error reaction
    ActivateRecoverMode: bool = True
    SetSubstituteOutput: bool = True
    SubstituteOutput: float = 0.0
    RunModeByStartup: bool = True  # start in the mode given at the Mode pin
    # tuning
    CancelTuningLevel: float = 10.0  # allowed setpoint change during tuning, PV units
    PretuneRule: PretuneRule = "PID"
    FineTuneRule: FineTuneRule = "automatic"
    RunIn: bool = False  # fine tuning without pretuning: reach the setpoint at full output
    PretuneMinDistance: float = 0.3  # |SP - PV| needed, as a fraction of the PV range
    FineTuneAmplitude: float = 10.0  # relay amplitude, output units
    FineTuneHysteresis: float = 0.0  # relay hysteresis, PV units; 0: 3 σ of the PV noise,
    # at least 0.1 % of the PV range
    TuneTimeout: float = 3600.0  # for the pretuning and for the fine tuning, each

    def __post_init__(self) -> None:
        self.gains()  # checks the PID parameters
        _finite(
            Cycle=self.Cycle,
            InputUpperLimit=self.InputUpperLimit,
            InputLowerLimit=self.InputLowerLimit,
            OutputUpperLimit=self.OutputUpperLimit,
            OutputLowerLimit=self.OutputLowerLimit,
            SubstituteOutput=self.SubstituteOutput,
            MinimumOnTime=self.MinimumOnTime,
            MinimumOffTime=self.MinimumOffTime,
        )
        _check(self.Cycle >= 0, "Cycle must be >= 0 s (0: the PID algorithm runs every call)")
        _check(
            self.InputLowerLimit < self.InputUpperLimit,
            "InputLowerLimit must be below InputUpperLimit",
        )
        _check(
            self.InputLowerWarning < self.InputUpperWarning,
            "InputLowerWarning must be below InputUpperWarning",
        )
        _check(
            self.SetpointLowerLimit < self.SetpointUpperLimit,
            "SetpointLowerLimit must be below SetpointUpperLimit",
        )
        _check(
            self.OutputLowerLimit < self.OutputUpperLimit,
            "OutputLowerLimit must be below OutputUpperLimit",
        )
        _check(
            self.OutputLowerLimit <= self.SubstituteOutput <= self.OutputUpperLimit,
            "SubstituteOutput must lie within OutputLowerLimit..OutputUpperLimit",
        )
        _check(
            self.MinimumOnTime >= 0 and self.MinimumOffTime >= 0,
            "MinimumOnTime and MinimumOffTime must be >= 0 s",
        )
        _check(self.CancelTuningLevel > 0, "CancelTuningLevel must be > 0")
        _check(0 < self.PretuneMinDistance < 1, "PretuneMinDistance must lie in (0, 1)")
        _check(self.FineTuneAmplitude > 0, "FineTuneAmplitude must be > 0 (output units)")
        _check(self.FineTuneHysteresis >= 0, "FineTuneHysteresis must be >= 0")
        _check(self.TuneTimeout > 0, "TuneTimeout must be > 0 s")

    def gains(self) -> PIDGains:
        return PIDGains(
            self.Gain, self.Ti, self.Td, self.TdFiltRatio, self.PWeighting, self.DWeighting
        )


class PIDInputs(NamedTuple):
    """The input pins of one call. ``Mode`` defaults to 3 so that a block given only
    Setpoint and Input controls in automatic from its first call (RunModeByStartup).
    (A NamedTuple: immutable and cheap to build once per scan.)"""

    Setpoint: float = 0.0
    Input: float = 0.0
    Input_PER: float = 0.0
    Disturbance: float = 0.0
    ManualEnable: bool = False
    ManualValue: float = 0.0
    ErrorAck: bool = False
    Reset: bool = False
    ModeActivate: bool = False
    Mode: int = AUTOMATIC


class PIDOutputs(NamedTuple):
    """The output pins of one call, plus what a program publishes about tuning.

    ``Mode`` is the value of the S7 in/out pin after the call (tuning stores the mode to
    return to there); ``SUT_State`` / ``TIR_State`` are the pretuning / fine-tuning phase
    numbers and ``ProgressStatus`` the progress of the running phase in %. ``Gain``,
    ``Ti``, ``Td`` are the PID parameters in use (the tuning result after a tuning).
    """

    ScaledInput: float
    Output: float
    Output_PER: int
    Output_PWM: bool
    SetpointLimit_H: bool
    SetpointLimit_L: bool
    InputWarning_H: bool
    InputWarning_L: bool
    State: int
    Error: bool
    ErrorBits: int
    Warning: int
    Mode: int
    SUT_State: int
    TIR_State: int
    ProgressStatus: float
    Gain: float
    Ti: float
    Td: float


# What a call needs of the params, worked out once (by ``PIDCompact`` when its params are
# set): a plain tuple (faster to unpack than a NamedTuple) of the PV limits, the PV warning
# limits, the setpoint limits within the PV limits, the output limits and Cycle (s).
Limits = tuple[float, float, float, float, float, float, float, float, float]


def call_limits(p: PIDCompactParams) -> Limits:
    return (
        p.InputLowerLimit,
        p.InputUpperLimit,
        p.InputLowerWarning,
        p.InputUpperWarning,
        max(p.SetpointLowerLimit, p.InputLowerLimit),
        min(p.SetpointUpperLimit, p.InputUpperLimit),
        p.OutputLowerLimit,
        p.OutputUpperLimit,
        p.Cycle,
    )
