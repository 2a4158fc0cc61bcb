"""PIDCompact auto-tuning: rules by hand, identification against the known plants, the
closed loop the found gains give (python-control), phases, progress and failures."""

from __future__ import annotations

import math
from dataclasses import replace

import control as ct
import numpy as np
import pytest
from pid_testplants import (
    PAPER_DEN,
    PAPER_K_IN,
    PAPER_NUM,
    ZOHPlant,
    fopdt_plant,
    paper_plant,
    run_loop,
)
from scipy.optimize import brentq

from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs
from plc_runtime.blocks.pid_params import PIDGains
from plc_runtime.blocks.pid_rules import chr_gains, relay_gains
from plc_runtime.blocks.pid_tuning import first_harmonic_ratio

PAPER = {
    "dt": 1e-4,
    "sp": 5.0,
    "params": PIDCompactParams(OutputLowerLimit=-100.0, InputUpperLimit=10.0),
}
FOPDT = {"dt": 0.1, "sp": 50.0, "params": PIDCompactParams()}  # PV 0..120, output 0..100 %


def tune(
    plant: ZOHPlant,
    dt: float,
    sp: float,
    params: PIDCompactParams,
    mode: int,
    start: int = 0,
    t_max: float = 1000.0,
) -> tuple[PIDCompact, list]:
    """Start in ``start``, then a ModeActivate edge with Mode = ``mode``; run until the
    block leaves the tuning state."""
    pid = PIDCompact(params)

    def pins(k: int, y: float) -> PIDInputs:
        return PIDInputs(Setpoint=sp, Input=y, Mode=start if k == 0 else mode, ModeActivate=k == 1)

    run = run_loop(
        pid,
        plant,
        dt,
        round(t_max / dt),
        pins,
        stop=lambda o: o.State not in (1, 2) and o.SUT_State + o.TIR_State > 0,
    )
    return pid, run.outs


def step_from_rest(
    make_plant, dt: float, sp: float, params: PIDCompactParams, gains: PIDGains, t_end: float
) -> np.ndarray:
    p = replace(params, Gain=gains.Gain, Ti=gains.Ti, Td=gains.Td)
    run = run_loop(
        PIDCompact(p),
        make_plant(dt),
        dt,
        round(t_end / dt),
        lambda k, y: PIDInputs(Setpoint=sp, Input=y),
    )
    return run.y


def continuous_poles(g: ct.TransferFunction, gains: PIDGains) -> np.ndarray:
    s = ct.tf("s")
    c = gains.Gain * (
        1
        + (1 / (gains.Ti * s) if gains.Ti > 0 else 0 * s)
        + gains.Td * s / (gains.TdFiltRatio * gains.Td * s + 1)
    )
    return np.asarray(ct.poles(ct.feedback(c * g, 1)))


# ---------------------------------------------------------------- rules, by hand


def test_chien_hrones_reswick_rules() -> None:
    # Ks = 2, Tg = 10 s, Tu = 2 s: slope per unit = Ks / Tg = 0.2 /s
    assert chr_gains(0.2, 2.0, 10.0, "PID") == pytest.approx((0.6 * 10 / (2 * 2), 10.0, 1.0))
    assert chr_gains(0.2, 2.0, 10.0, "PI") == pytest.approx((0.35 * 10 / (2 * 2), 12.0, 0.0))
    gain, ti, _td = chr_gains(0.5, 0.1, None, "PID")  # integrating: Ti = 20 Tu
    assert (gain, ti) == pytest.approx((0.6 / 0.05, 2.0))
    with pytest.raises(ValueError):
        chr_gains(0.0, 1.0, 1.0)


@pytest.mark.parametrize(
    "rule, expected",
    [
        ("ZN_PID", (0.6 * 4, 0.5 * 8, 0.125 * 8)),
        ("ZN_PI", (0.45 * 4, 8 / 1.2, 0.0)),
        ("ZN_P", (0.5 * 4, 0.0, 0.0)),
        ("automatic", (4 / 2.2, 2.2 * 8, 8 / 6.3)),
        ("fast", (4 / 3, 0.5 * 8, 8 / 3)),
        ("slow", (4 / 4.4, 2.2 * 8, 8 / 6.3)),
    ],
)
def test_relay_rules(rule: str, expected: tuple[float, float, float]) -> None:
    assert relay_gains(4.0, 8.0, rule) == pytest.approx(expected)  # type: ignore[arg-type]


def test_first_harmonic_ratio_of_a_known_oscillation() -> None:
    # u: +d for half a period, -d for the other; y = A sin(ωt - θ). Then
    # U1 = 4d/(jω), Y1 = (A P / 2) e^{-j(θ + π/2)}, so Y1/U1 = A π / (4 d) · e^{-jθ}
    d, amp, theta, period, n = 2.0, 3.0, 0.4, 5.0, 2000
    h = period / n
    omega = 2 * math.pi / period
    samples = [
        (k * h, amp * math.sin(omega * k * h - theta), d if k < n // 2 else -d) for k in range(n)
    ]
    g = first_harmonic_ratio(samples, period, amp * math.sin(2 * math.pi - theta))
    want = amp * math.pi / (4 * d) * complex(math.cos(-theta), math.sin(-theta))
    assert abs(g - want) < 1e-4 * abs(want)


# ---------------------------------------------------------------- identification


def test_pretuning_identifies_the_fopdt_plant() -> None:
    pid, outs = tune(fopdt_plant(0.1), 0.1, 50.0, FOPDT["params"], mode=1)
    assert outs[-1].State == 3 and outs[-1].SUT_State == 9900 and outs[-1].ErrorBits == 0
    # 2 e^{-2s}/(10 s + 1) seen through a 0.1 s zero-order hold: Tu = 2.05, Tg = 10, Ks = 2
    model = pid.state.step_model
    assert model is not None and model.Ks is not None and model.Tg is not None
    assert (model.Tu, model.Tg, model.Ks) == pytest.approx((2.05, 10.0, 2.0), rel=0.05)
    # the steady output that holds 50 is 25 %: the integral is preset to it
    assert model.u_steady == pytest.approx(25.0, rel=0.05)
    want = chr_gains(2.0 / 10.0, 2.05, 10.0, "PID")
    assert (pid.gains.Gain, pid.gains.Ti, pid.gains.Td) == pytest.approx(want, rel=0.05)


def test_fine_tuning_measures_the_ultimate_point() -> None:
    dt, K, T, L = 0.1, 2.0, 10.0, 2.0
    pid = PIDCompact(replace(FOPDT["params"], FineTuneRule="ZN_P"))
    plant = fopdt_plant(dt, K, T, L)
    run = run_loop(
        pid,
        plant,
        dt,
        3000,
        lambda k, y: PIDInputs(Setpoint=50.0, Input=y, Mode=2, ModeActivate=k == 1),
        stop=lambda o: o.State == 3 and o.TIR_State == 9900,
    )
    assert run.outs[-1].TIR_State == 9900
    # phase -180°: atan(ωT) + ω (L + dt/2) = π (the hold adds half a sample of delay);
    # the relay's hysteresis and the period's quantisation to whole samples (dt / Pu =
    # 1.3 %) keep the measurement a few % off that
    w = brentq(lambda w: math.atan(w * T) + w * (L + dt / 2) - math.pi, 0.01, 5.0)
    ku, pu = math.sqrt(1 + (w * T) ** 2) / K, 2 * math.pi / w
    assert pid.state.Ku == pytest.approx(ku, rel=0.05)
    assert pid.state.Pu == pytest.approx(pu, rel=0.05)
    assert (run.outs[-1].Gain, run.outs[-1].Ti) == (0.5 * pid.state.Ku, 0.0)  # ZN_P


# ---------------------------------------------------------------- the found loops


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("plant_name", ["paper", "fopdt"])
def test_tuning_gives_a_stable_loop_within_10_percent_overshoot(plant_name: str, mode: int) -> None:
    cfg = PAPER if plant_name == "paper" else FOPDT
    make = paper_plant if plant_name == "paper" else fopdt_plant
    dt, sp, params = cfg["dt"], cfg["sp"], cfg["params"]
    assert isinstance(dt, float) and isinstance(sp, float) and isinstance(params, PIDCompactParams)
    pid, outs = tune(make(dt), dt, sp, params, mode)
    last = outs[-1]
    assert last.State == 3 and last.ErrorBits == 0  # success switches to automatic
    assert (last.SUT_State if mode == 1 else last.TIR_State) == 9900
    gains = pid.gains
    t_end = 0.3 if plant_name == "paper" else 300.0
    y = step_from_rest(make, dt, sp, params, gains, t_end)
    info = ct.step_info(y, np.arange(len(y)) * dt, yfinal=sp)
    assert info["Overshoot"] <= 10.0
    tail = y[len(y) * 3 // 4 :]
    assert np.all(np.abs(tail - sp) <= 0.02 * sp)  # settled and staying there
    if plant_name == "paper":
        g = PAPER_K_IN * ct.tf(PAPER_NUM, PAPER_DEN)
    else:
        num, den = ct.pade(2.0, 6)
        g = ct.tf([2.0], [10.0, 1.0]) * ct.tf(num, den)
    assert np.all(continuous_poles(g, gains).real < 0)


def test_fine_tuning_from_automatic_uses_the_running_loop() -> None:
    params = replace(FOPDT["params"], Gain=1.0, Ti=20.0)
    _pid, outs = tune(fopdt_plant(0.1), 0.1, 50.0, params, mode=2, start=3)
    phases = [o.TIR_State for o in outs]
    assert -100 not in phases  # no pretuning first
    assert phases.index(300) < phases.index(400) < phases.index(9900)
    assert outs[-1].State == 3 and outs[-1].Mode == 3


# ---------------------------------------------------------------- phases and progress


def test_pretuning_phases_progress_and_mode_pin() -> None:
    _pid, outs = tune(fopdt_plant(0.1), 0.1, 50.0, FOPDT["params"], mode=1, start=4)
    tuning = [o for o in outs if o.State == 1]
    phases = [o.SUT_State for o in tuning]
    assert phases[0] == 100 and 200 in phases
    assert phases == sorted(phases)  # 100 → 200 → 300
    progress = [o.ProgressStatus for o in tuning]
    assert progress == sorted(progress) and progress[-1] > 80.0
    assert all(o.Mode == 4 for o in tuning)  # the mode to return to
    assert outs[-1].ProgressStatus == 100.0 and outs[-1].Mode == 3


def test_fine_tuning_from_inactive_pretunes_first() -> None:
    _pid, outs = tune(fopdt_plant(0.1), 0.1, 50.0, FOPDT["params"], mode=2)
    phases = [o.TIR_State for o in outs if o.State == 2]
    assert phases[0] == -100 and phases[-1] in (400, 500)
    assert outs[-1].SUT_State == 9900 and outs[-1].TIR_State == 9900


# ---------------------------------------------------------------- failures


def test_pretuning_too_close_to_the_setpoint_restores_mode_and_gains() -> None:
    params = replace(FOPDT["params"], Gain=0.7, Ti=9.0)
    pid = PIDCompact(params)
    plant = fopdt_plant(0.1)
    for _ in range(600):  # manual, PV settles at 2 · 22 = 44 near the setpoint 50
        plant.step(
            pid.step(PIDInputs(Setpoint=50.0, Input=plant.y, Mode=4, ManualValue=22.0), 0.1).Output
        )
    out = None
    for k in range(100):
        out = pid.step(
            PIDInputs(Setpoint=50.0, Input=plant.y, Mode=1, ModeActivate=k == 0, ManualValue=22.0),
            0.1,
        )
        plant.step(out.Output)
    assert out is not None
    assert out.ErrorBits == 0x0008 and out.SUT_State == 1
    assert out.State == 4 and out.Output == 22.0  # back to manual
    assert pid.gains == params.gains()


def test_setpoint_change_during_tuning_cancels_it() -> None:
    params = replace(FOPDT["params"], Gain=0.5, Ti=15.0, CancelTuningLevel=5.0)
    pid = PIDCompact(params)
    plant = fopdt_plant(0.1)
    states = []
    for k in range(400):
        sp = 50.0 if k < 30 else 56.0  # during the step test
        out = pid.step(
            PIDInputs(Setpoint=sp, Input=plant.y, Mode=3 if k < 2 else 1, ModeActivate=k == 2), 0.1
        )
        plant.step(out.Output)
        states.append(out.State)
    assert 1 in states
    assert out.ErrorBits == 0x0010 and out.State == 3  # back to automatic
    assert pid.gains == params.gains()


def test_pv_limit_violation_cancels_tuning() -> None:
    params = replace(FOPDT["params"], Gain=0.8, Ti=12.0)
    pid = PIDCompact(params)
    plant = fopdt_plant(0.1)
    out = None
    for k in range(60):
        pv = plant.y if k != 40 else 130.0  # one reading above InputUpperLimit 120
        out = pid.step(
            PIDInputs(
                Setpoint=50.0,
                Input=pv,
                Mode=4 if k == 0 else 2,
                ModeActivate=k == 1,
                ManualValue=0.0,
            ),
            0.1,
        )
        plant.step(out.Output)
        if k == 39:
            assert out.State == 2
    assert out is not None
    assert out.ErrorBits == 0x0001 and out.State == 4 and out.TIR_State == 1
    assert pid.gains == params.gains()


def test_no_steady_oscillation_fails_with_0004() -> None:
    class Drifting(ZOHPlant):
        """An FOPDT whose gain switches between 2 and 4 every 15 s: shorter than three
        relay periods (about 8 s each), so no three periods ever agree."""

        def __init__(self, dt: float) -> None:
            super().__init__([1.0], [10.0, 1.0], dt, delay_s=2.0, k_in=2.0)
            self.t, self.dt = 0.0, dt

        def step(self, u: float) -> float:
            self.t += self.dt
            self.k_in = 2.0 if int(self.t // 15.0) % 2 == 0 else 4.0
            return super().step(u)

    params = FOPDT["params"]
    pid, outs = tune(Drifting(0.1), 0.1, 50.0, params, mode=2, start=3, t_max=2000.0)
    last = outs[-1]
    assert last.ErrorBits & 0x0004 and last.TIR_State == 1
    assert last.State == 3 and pid.gains == params.gains()


def test_tuning_timeout() -> None:
    class Dead(ZOHPlant):
        def step(self, u: float) -> float:
            return 0.0

    params = replace(FOPDT["params"], TuneTimeout=20.0)
    _pid, outs = tune(Dead([1.0], [1.0, 1.0], 0.1), 0.1, 50.0, params, mode=1, start=4)
    assert outs[-1].ErrorBits == 0x80000 and outs[-1].State == 4
    assert len(outs) == pytest.approx(200, abs=5)


def test_failure_without_recover_mode_goes_inactive() -> None:
    class Dead(ZOHPlant):
        def step(self, u: float) -> float:
            return 0.0

    params = replace(FOPDT["params"], TuneTimeout=5.0, ActivateRecoverMode=False)
    _pid, outs = tune(Dead([1.0], [1.0, 1.0], 0.1), 0.1, 50.0, params, mode=1, start=3)
    assert outs[-1].State == 0 and outs[-1].Output == 0.0 and outs[-1].ErrorBits == 0x80000


def test_pretuning_request_during_fine_tuning_is_refused() -> None:
    pid = PIDCompact(FOPDT["params"])
    plant = fopdt_plant(0.1)
    for k in range(60):
        mode = 2 if k < 50 else 1
        out = pid.step(
            PIDInputs(Setpoint=50.0, Input=plant.y, Mode=mode, ModeActivate=k in (1, 51)), 0.1
        )
        plant.step(out.Output)
    assert out.State == 2 and out.ErrorBits == 0x0020


def test_pretuning_needs_room_at_the_output() -> None:
    pid = PIDCompact(FOPDT["params"])
    out = None
    for k in range(30):  # manual at 100 %: no step upward is possible
        out = pid.step(
            PIDInputs(
                Setpoint=100.0,
                Input=10.0,
                Mode=4 if k == 0 else 1,
                ModeActivate=k == 1,
                ManualValue=100.0,
            ),
            0.1,
        )
    assert out is not None and out.ErrorBits == 0x0080 and out.State == 4


def test_pretuning_detects_control_logic_that_does_not_match() -> None:
    params = replace(FOPDT["params"], InvertControl=True)  # but the plant is direct-acting
    pid = PIDCompact(params)
    plant = fopdt_plant(0.1)
    out = None
    for k in range(400):  # manual at 10 %: PV 20; pretuning toward 90 steps the output down
        out = pid.step(
            PIDInputs(
                Setpoint=90.0,
                Input=plant.y,
                Mode=4 if k < 300 else 1,
                ModeActivate=k == 300,
                ManualValue=10.0,
            ),
            0.1,
        )
        plant.step(out.Output)
    assert out is not None and out.ErrorBits == 0x0080 and out.State == 4


class Noisy(ZOHPlant):
    """A plant read through a noisy sensor with an offset (the PV stays above 0)."""

    def __init__(self, plant: ZOHPlant, sigma: float, offset: float, seed: int) -> None:
        self.__dict__.update(plant.__dict__)
        self.rng = np.random.default_rng(seed)
        self.sigma, self.offset = sigma, offset

    @property
    def y(self) -> float:
        return (
            float(self.cd @ self.x) + self.offset + self.sigma * float(self.rng.standard_normal())
        )


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize(
    "name, plant",
    [
        ("fopdt, noise 0.2 % of range", lambda dt: Noisy(fopdt_plant(dt), 0.25, 10.0, 7)),
        ("third-order lag", lambda dt: ZOHPlant([1.5], [125.0, 75.0, 15.0, 1.0], dt)),
    ],
)
def test_tuning_copes_with_noise_and_higher_order(name: str, plant, mode: int) -> None:  # type: ignore[no-untyped-def]
    dt, sp = 0.1, 60.0
    pid, outs = tune(plant(dt), dt, sp, FOPDT["params"], mode, t_max=2000.0)
    assert outs[-1].State == 3 and outs[-1].ErrorBits == 0, name
    clean = (lambda dt: fopdt_plant(dt)) if "fopdt" in name else plant
    y = step_from_rest(clean, dt, sp, FOPDT["params"], pid.gains, 600.0)
    info = ct.step_info(y, np.arange(len(y)) * dt, yfinal=sp)
    assert info["Overshoot"] <= 10.0, name
    assert abs(y[-1] - sp) <= 0.02 * sp, name


@pytest.mark.parametrize("mode", [1, 2])
def test_a_successful_tuning_ends_at_progress_100(mode: int) -> None:
    _pid, outs = tune(fopdt_plant(0.1), 0.1, 50.0, FOPDT["params"], mode=mode)
    tuning = [o.ProgressStatus for o in outs if o.State == mode]
    assert outs[-1].State == 3 and outs[-1].ErrorBits == 0
    assert outs[-1].ProgressStatus == 100.0
    assert max(tuning) <= 100.0
    assert outs[-1].TIR_State == (9900 if mode == 2 else 0)  # fine tuning's end counts too
