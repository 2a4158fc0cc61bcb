"""PIDCompact analog and pulse I/O (Input_PER, Output_PER, Output_PWM) and its parameters."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from plc_runtime.blocks.pid_compact import (
    PIDCompact,
    PIDCompactParams,
    PIDInputs,
    PIDParamError,
)
from plc_runtime.blocks.pid_params import PIDGains, Scaling
from plc_runtime.program.params import build_params


def manual(pid: PIDCompact, value: float, calls: int, dt: float) -> list[bool]:
    return [
        pid.step(PIDInputs(ManualEnable=True, ManualValue=value, Input=10.0), dt).Output_PWM
        for _ in range(calls)
    ]


@pytest.mark.parametrize("duty", [0.0, 3.0, 37.0, 50.0, 62.5, 99.0, 100.0])
def test_pwm_duty_equals_output_within_one_cycle(duty: float) -> None:
    cycles = 10  # PWM period 1 s = PID sample time, called every 0.1 s
    pid = PIDCompact(PIDCompactParams(Cycle=1.0))
    pulses = manual(pid, duty, cycles * 40, 0.1)
    periods = [pulses[i : i + cycles] for i in range(0, len(pulses), cycles)]
    for period in periods:
        on = sum(period)
        assert abs(on / cycles - duty / 100) <= 1 / cycles  # one cycle's resolution
        assert period == [True] * on + [False] * (cycles - on)  # one pulse per period
    # the rounding error is carried: over 40 periods the mean is exact to 1 cycle in 40
    assert abs(sum(pulses) / len(pulses) - duty / 100) <= 1 / len(pulses)


def test_pwm_minimum_on_time_carries_the_missed_pulse() -> None:
    # Siemens' example: cycle 100 ms, period 1 s, minimum on 200 ms, output 15 %
    pid = PIDCompact(PIDCompactParams(Cycle=1.0, MinimumOnTime=0.2))
    pulses = manual(pid, 15.0, 40, 0.1)
    on = [sum(pulses[i : i + 10]) for i in range(0, 40, 10)]
    assert on == [0, 3, 0, 3]


def test_pwm_minimum_off_time() -> None:
    pid = PIDCompact(PIDCompactParams(Cycle=1.0, MinimumOffTime=0.2))
    pulses = manual(pid, 90.0, 40, 0.1)
    on = [sum(pulses[i : i + 10]) for i in range(0, 40, 10)]
    # a 0.1 s break is too short: on for the whole period, owing 1 cycle, then 8 on
    assert on == [10, 8, 10, 8]


def test_pwm_period_follows_the_algorithm_and_holds_between() -> None:
    pid = PIDCompact(PIDCompactParams(Cycle=0.5, Gain=1.0, Ti=0.0, OutputLowerLimit=0.0))
    # automatic, output 30 % computed at calls 0, 5, 10; the pulse is 1.5 of 5 cycles
    pulses = [pid.step(PIDInputs(Setpoint=40.0, Input=10.0), 0.1).Output_PWM for _ in range(20)]
    on = [sum(pulses[i : i + 5]) for i in range(0, 20, 5)]
    assert on == [2, 1, 2, 1]  # 2 (carry -0.5), 1 (carry 0), ...: mean 1.5 = 30 %


def test_output_per_scaling() -> None:
    pid = PIDCompact(PIDCompactParams(OutputLowerLimit=-100.0))
    for value, per in [(100.0, 27648), (50.0, 13824), (-100.0, -27648), (33.3, 9207), (0.0, 0)]:
        out = pid.step(PIDInputs(ManualEnable=True, ManualValue=value, Input=10.0), 0.1)
        assert out.Output == value
        assert out.Output_PER == per  # round(value / 100 · 27648)


def test_input_per_scaling() -> None:
    pid = PIDCompact(PIDCompactParams(InputPerOn=True, Ti=0.0))
    out = pid.step(PIDInputs(Setpoint=60.0, Input_PER=13824.0), 0.1)
    assert out.ScaledInput == pytest.approx(50.0)  # 13824 of 27648 → 50 % of 0..100
    assert out.Output == pytest.approx(10.0)  # Gain 1 · (60 - 50)
    custom = Scaling(
        UpperPointIn=27648.0, LowerPointIn=0.0, UpperPointOut=150.0, LowerPointOut=-50.0
    )
    pid = PIDCompact(PIDCompactParams(InputPerOn=True, InputScaling=custom))
    assert pid.step(PIDInputs(Input_PER=6912.0), 0.1).ScaledInput == pytest.approx(0.0)
    assert pid.step(PIDInputs(Input_PER=27648.0), 0.1).ScaledInput == pytest.approx(150.0)


def test_params_from_project_file_data() -> None:
    data = {
        "Gain": 2,
        "Ti": 0.8,
        "Td": 0.05,
        "PWeighting": 0.8,
        "OutputLowerLimit": -100,
        "InputScaling": {"UpperPointOut": 10.0},
        "FineTuneRule": "ZN_PI",
        "InvertControl": True,
    }
    params, errors = build_params(PIDCompactParams, data)
    assert errors == []
    assert params is not None
    assert params.Gain == 2.0 and params.InputScaling.UpperPointOut == 10.0
    assert params.FineTuneRule == "ZN_PI" and params.InvertControl
    _p, errors = build_params(PIDCompactParams, {"Gian": 2.0})
    assert errors and "did you mean 'Gain'" in errors[0][1]
    _p, errors = build_params(PIDCompactParams, {"FineTuneRule": "quick"})
    assert errors and "automatic" in errors[0][1]
    _p, errors = build_params(PIDCompactParams, {"PWeighting": 1.5})
    assert errors and "PWeighting must lie in 0..1" in errors[0][1]


def test_a_program_embeds_pid_params_in_its_own() -> None:
    @dataclass(frozen=True)
    class LoopParams:
        pressure_pid: PIDCompactParams = field(default_factory=PIDCompactParams)
        flow_pid: PIDCompactParams = field(default_factory=lambda: PIDCompactParams(Ti=2.0))

    params, errors = build_params(LoopParams, {"pressure_pid": {"Gain": 2.5, "Td": 0.1}})
    assert errors == [] and params is not None
    assert params.pressure_pid.gains() == PIDGains(Gain=2.5, Ti=20.0, Td=0.1)
    assert params.flow_pid.Ti == 2.0
    _p, errors = build_params(LoopParams, {"pressure_pid": {"Ti": -1}})
    assert errors == [(("pressure_pid",), "Ti must be >= 0 s (0 switches the integral action off)")]


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"Gain": -1.0}, "InvertControl"),
        ({"Ti": -2.0}, "Ti must be >= 0"),
        ({"OutputLowerLimit": 100.0}, "OutputLowerLimit must be below"),
        ({"InputLowerLimit": 200.0}, "InputLowerLimit must be below"),
        ({"SubstituteOutput": 150.0}, "SubstituteOutput must lie within"),
        ({"Cycle": -0.1}, "Cycle must be >= 0"),
        ({"Gain": float("nan")}, "finite"),
    ],
)
def test_bad_params_are_refused_with_a_fix(kw: dict[str, float], message: str) -> None:
    with pytest.raises(PIDParamError, match=message):
        PIDCompactParams(**kw)  # type: ignore[arg-type]


def test_bad_dt_is_refused_and_changes_nothing() -> None:
    from plc_runtime.blocks.pid_compact import PIDStepError

    pid = PIDCompact(PIDCompactParams())
    pid.step(PIDInputs(Setpoint=50.0, Input=40.0), 0.1)
    before = repr(pid.state)
    for dt in (0.0, -0.1, float("nan")):
        with pytest.raises(PIDStepError, match="positive"):
            pid.step(PIDInputs(Setpoint=50.0, Input=40.0), dt)
    assert repr(pid.state) == before
