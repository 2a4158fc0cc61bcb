"""PIDCompact modes (State 0..5), ModeActivate / ManualEnable / Reset / ErrorAck, ErrorBits,
Warning and the error reaction."""

from __future__ import annotations

import math

import pytest

from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs, PIDOutputs

DT = 0.1
NAN = math.nan


class Driver:
    """Calls one block with pins that persist between calls, as tags do."""

    def __init__(self, **params: float | bool) -> None:
        base = {"Gain": 1.0, "Ti": 10.0, "OutputLowerLimit": -100.0}
        self.pid = PIDCompact(PIDCompactParams(**{**base, **params}))  # type: ignore[arg-type]
        self.pins = PIDInputs(Setpoint=50.0, Input=40.0, Mode=3)

    def __call__(self, **pins: float | bool | int) -> PIDOutputs:
        self.pins = self.pins._replace(**pins)
        return self.pid.step(self.pins, DT)

    def activate(self, mode: int) -> PIDOutputs:
        self(Mode=mode, ModeActivate=True)
        return self(ModeActivate=False)


def test_startup_follows_the_mode_pin() -> None:
    for mode in (0, 3, 4):
        d = Driver()
        assert d(Mode=mode).State == mode
    d = Driver(RunModeByStartup=False)
    out = d(Mode=3)
    assert out.State == 0 and out.Output == 0.0


def test_mode_activate_edge_switches_modes() -> None:
    d = Driver()
    assert d().State == 3
    assert d(Mode=4).State == 3  # a new Mode alone does nothing
    assert d(ModeActivate=True).State == 4  # the rising edge does
    assert d(Mode=0).State == 4  # ModeActivate held TRUE: no new edge
    assert d(ModeActivate=False).State == 4
    out = d.activate(0)
    assert out.State == 0 and out.Output == 0.0 and not out.Output_PWM
    assert d.activate(4).State == 4
    assert d.activate(3).State == 3


def test_mode_5_and_invalid_modes_cannot_be_selected() -> None:
    d = Driver()
    d()
    for bad in (5, 7, -1):
        out = d.activate(bad)
        assert out.State == 3
        assert out.Warning & 0x0080
    out = d(ErrorAck=True)
    assert out.Warning == 0


def test_tuning_modes_start_and_save_the_mode_to_return_to() -> None:
    d = Driver(InputUpperLimit=100.0)
    d(Mode=4, ManualValue=0.0)
    out = d.activate(1)
    assert out.State == 1 and out.Mode == 4
    out = d.activate(4)
    assert out.State == 4
    out = d.activate(2)
    assert out.State == 2 and out.Mode == 4


def test_manual_enable_forces_manual_and_returns_to_mode() -> None:
    d = Driver()
    d()
    out = d(ManualEnable=True, ManualValue=12.5)
    assert out.State == 4 and out.Output == 12.5
    assert out.Mode == 3  # unchanged
    out = d.activate(0)  # refused while ManualEnable is TRUE
    assert out.State == 4 and out.Warning & 0x0010
    d(Mode=3)
    out = d(ManualEnable=False)
    assert out.State == 3
    # the falling edge goes to the mode at the pin (an in/out pin written meanwhile)
    d(ManualEnable=True)
    d(Mode=0)
    assert d(ManualEnable=False).State == 0


def test_reset_holds_inactive_clears_errors_and_integral() -> None:
    d = Driver()
    for _ in range(20):
        d(Input=200.0)  # above InputUpperLimit 120: ErrorBits 0001, automatic goes on
    out = d(Input=40.0)
    assert out.State == 3 and out.ErrorBits == 0x0001 and out.Error
    _p, i, _d = d.pid.components
    assert i != 0.0
    out = d(Reset=True)
    assert out.State == 0 and out.ErrorBits == 0 and not out.Error and out.Output == 0.0
    assert d.pid.state.integral == 0.0
    assert d.activate(4).State == 0  # ModeActivate has no effect while Reset is TRUE
    assert d.pid.state.Warning & 0x0010
    d(Mode=3)
    out = d(Reset=False)  # the falling edge returns to Mode
    assert out.State == 3
    # fresh start: P + one integral step, no memory of before the reset
    assert out.Output == pytest.approx(10.0 + 1.0 * DT / 10.0 * 10.0)


def test_reset_released_while_manual_enable_is_true_goes_manual() -> None:
    d = Driver()
    d(Reset=True, ManualEnable=True)
    assert d.pins.Reset
    out = d(Reset=False, ManualValue=5.0)
    assert out.State == 4 and out.Output == 5.0


def test_error_bits_latch_until_error_ack() -> None:
    d = Driver()
    d(Input=-1.0)  # below InputLowerLimit 0
    out = d(Input=40.0)
    assert out.ErrorBits == 0x0001 and out.Error and out.State == 3
    out = d(ErrorAck=True)
    assert out.ErrorBits == 0 and not out.Error
    # an error still pending at the acknowledgement is set again at once
    out = d(ErrorAck=False, Input=130.0)
    out = d(ErrorAck=True)
    assert out.ErrorBits == 0x0001


def test_errors_without_recover_mode_go_inactive_until_mode_activate() -> None:
    d = Driver(ActivateRecoverMode=False)
    d()
    out = d(Input=130.0)
    assert out.State == 0 and out.Output == 0.0 and out.ErrorBits == 0x0001
    out = d(Input=40.0)
    assert out.State == 0  # stays inactive after the error has gone
    assert d.activate(3).State == 3


@pytest.mark.parametrize(
    "pins, params, bit",
    [
        ({"Input": NAN}, {}, 0x0200),
        ({"Input_PER": 32767.0}, {"InputPerOn": True}, 0x0002),
        ({"Input_PER": -32768.0}, {"InputPerOn": True}, 0x0002),
        ({"Setpoint": math.inf}, {}, 0x1000),
    ],
)
def test_invalid_values_give_substitute_output_then_recover(
    pins: dict[str, float], params: dict[str, bool], bit: int
) -> None:
    d = Driver(SubstituteOutput=7.0, **params)
    good = {"Input": 40.0, "Input_PER": 11059.2, "Setpoint": 50.0}
    for _ in range(5):
        last = d(**good)
    assert last.State == 3
    out = d(**pins)
    assert out.State == 5 and out.Output == 7.0 and out.ErrorBits & bit
    out = d(**good)  # recovered: automatic, bumpless from the substitute value
    assert out.State == 3 and out.Output == 7.0
    assert out.ErrorBits & bit  # still latched


def test_substitute_output_can_hold_the_last_valid_output() -> None:
    d = Driver(SetSubstituteOutput=False)
    for _ in range(5):
        last = d()
    out = d(Input=NAN)
    assert out.State == 5 and out.Output == last.Output
    assert out.ScaledInput == 40.0  # the last valid PV is shown


def test_invalid_disturbance_counts_as_zero() -> None:
    d = Driver(Ti=0.0)
    out = d(Disturbance=NAN)
    assert out.State == 3 and out.ErrorBits == 0x40000
    assert out.Output == pytest.approx(10.0)


def test_invalid_manual_value_uses_the_substitute_output() -> None:
    d = Driver(SubstituteOutput=3.0)
    out = d(ManualEnable=True, ManualValue=NAN)
    assert out.State == 4 and out.Output == 3.0 and out.ErrorBits == 0x10000


def test_manual_value_is_limited_with_a_warning() -> None:
    d = Driver(OutputUpperLimit=80.0)
    out = d(ManualEnable=True, ManualValue=95.0)
    assert out.Output == 80.0 and out.Warning & 0x0100
    out = d(ManualValue=50.0)
    assert out.Output == 50.0 and not out.Warning & 0x0100  # clears itself


def test_setpoint_limits_and_warning_limits() -> None:
    d = Driver(
        SetpointUpperLimit=60.0,
        SetpointLowerLimit=10.0,
        InputUpperWarning=90.0,
        InputLowerWarning=5.0,
        Ti=0.0,
    )
    out = d(Setpoint=75.0, Input=40.0)
    assert out.SetpointLimit_H and not out.SetpointLimit_L and out.Warning & 0x0004
    assert out.Output == pytest.approx(60.0 - 40.0)  # controls to the limited setpoint
    out = d(Setpoint=2.0)
    assert out.SetpointLimit_L and out.Output == pytest.approx(10.0 - 40.0)
    out = d(Setpoint=50.0, Input=95.0)
    assert out.InputWarning_H and not out.InputWarning_L and out.Warning == 0x0040
    out = d(Input=3.0)
    assert out.InputWarning_L and out.Warning == 0x0040
    out = d(Input=40.0)
    assert out.Warning == 0 and out.ErrorBits == 0


def test_the_setpoint_is_also_limited_to_the_pv_limits() -> None:
    d = Driver(Ti=0.0, InputUpperLimit=100.0)
    out = d(Setpoint=150.0, Input=40.0)
    assert out.SetpointLimit_H and out.Output == pytest.approx(60.0)


def test_calculation_failure_goes_to_substitute_and_keeps_the_state_finite() -> None:
    d = Driver(Gain=1e300, Ti=1.0, InputUpperLimit=1e20, SubstituteOutput=1.0)
    d(Setpoint=0.0, Input=0.0)
    out = d(Setpoint=1e15)  # P = 1e300 · 1e15 overflows to inf
    assert out.State == 5 and out.ErrorBits == 0x0400 and out.Output == 1.0
    assert math.isfinite(d.pid.state.integral)
    out = d(Setpoint=0.0, Input=0.0)
    assert out.State == 3 and math.isfinite(out.Output)


def test_leaving_tuning_by_hand_restores_the_gains() -> None:
    d = Driver(InputUpperLimit=100.0, Gain=0.5, Ti=7.0)
    d(Mode=3, Input=10.0)
    # 3 → 1 → 4 (ManualEnable) → 3 (its falling edge: the mode saved when tuning began)
    assert d.activate(1).State == 1
    out = d(ManualEnable=True, ManualValue=4.0)
    assert out.State == 4 and out.Output == 4.0
    out = d(ManualEnable=False)
    assert out.State == 3 and out.Mode == 3
    # 3 → 1 → 2: fine tuning asked for during pretuning keeps the mode to return to
    assert d.activate(1).State == 1
    out = d.activate(2)
    assert out.State == 2 and out.Mode == 3
    # 2 → 0 by ModeActivate
    out = d.activate(0)
    assert out.State == 0 and out.Output == 0.0
    assert d.pid.gains == d.pid.params.gains()


def test_substitute_state_can_be_left_by_hand() -> None:
    d = Driver(SubstituteOutput=5.0)
    d()
    assert d(Input=NAN).State == 5
    out = d(ManualEnable=True, ManualValue=9.0)  # 5 → 4
    assert out.State == 4 and out.Output == 9.0
    d(ManualEnable=False)
    assert math.isnan(d.pins.Input)  # still invalid: back to 3, and 5 again at once
    assert d().State == 5
    assert d.activate(0).State == 0  # 5 → 0


def test_automatic_from_inactive_is_bumpless_and_reset_release_starts_fresh() -> None:
    # Gain 2, Ti 5 s, h = DT = 0.1 s, error 50 - 40 = 10: the integral moves the output by
    # Gain * h / Ti * e = 0.4 per step; a P-kick would be Gain * e = 20
    d = Driver(Gain=2.0, Ti=5.0, OutputLowerLimit=0.0, ActivateRecoverMode=False)
    d()
    assert d(Input=130.0).State == 0  # an error: inactive, output 0
    d(Input=40.0)
    first = d(Mode=3, ModeActivate=True)
    assert first.State == 3 and first.Output == 0.0  # from the 0 it held
    assert d(ModeActivate=False).Output == pytest.approx(0.4)
    assert d().Output == pytest.approx(0.8)
    d(Reset=True)
    released = d(Reset=False)  # a released Reset starts from scratch: P + one I step
    assert released.State == 3 and released.Output == pytest.approx(20.0 + 0.4)
