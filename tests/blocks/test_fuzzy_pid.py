"""FuzzyPID: the PID law, the gain adjustment, anti-windup, modes, params from YAML."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
import yaml

from plc_runtime.blocks.fuzzy_pid import (
    FuzzyConfigError,
    FuzzyPID,
    FuzzyPIDInputError,
    FuzzyPIDInputs,
    FuzzyPIDParams,
    infer,
)
from plc_runtime.blocks.fuzzy_rules import CLASSIC_RULES, PAPER_RULES
from plc_runtime.program.params import build_params

WIDE = {"output_upper": 1e9, "output_lower": -1e9}
SPAN = 10.67  # output span of the paper's surface (see test_fuzzy_infer)


def run(block: FuzzyPID, seq: list[tuple[float, float]], dt: float, **kw: object) -> list:
    return [block.step(FuzzyPIDInputs(setpoint=sp, pv=pv, **kw), dt)  # type: ignore[arg-type]
            for sp, pv in seq]


def test_p_i_d_terms_by_hand() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=2.0, ki0=0.5, kd0=0.1, **WIDE))
    out = run(b, [(1.0, 0.0), (1.0, 0.2), (1.0, 0.5)], 0.1, fuzzy_enable=False)
    # e = 1, 0.8, 0.5; de/dt = 0 (first step), -2, -3; I = 0.05, 0.09, 0.115.
    assert [o.p for o in out] == pytest.approx([2.0, 1.6, 1.0])
    assert [o.i for o in out] == pytest.approx([0.05, 0.09, 0.115])
    assert [o.d for o in out] == pytest.approx([0.0, -0.2, -0.3])
    assert [o.output for o in out] == pytest.approx([2.05, 1.49, 0.815])
    assert [o.kp for o in out] == [2.0] * 3 and [o.dkp for o in out] == [0.0] * 3


def test_standard_form_gains() -> None:
    p = FuzzyPIDParams(kp0=2.0, ti_s=4.0, td_s=0.5)
    assert p.base_gains() == (2.0, 0.5, 1.0)
    assert p.tracking_time() == 4.0
    assert FuzzyPIDParams(kp0=3.0).base_gains() == (3.0, 0.0, 0.0)


def test_derivative_filter_by_hand() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=0.0, kd0=1.0, derivative_filter_s=0.3, **WIDE))
    out = run(b, [(0.0, 0.0), (1.0, 0.0), (1.0, 0.0)], 0.1, fuzzy_enable=False)
    # rate_k = (Tf rate_{k-1} + (e_k - e_{k-1})) / (Tf + dt): 0, 1/0.4 = 2.5, 0.3*2.5/0.4.
    assert [o.rate for o in out] == pytest.approx([0.0, 2.5, 1.875])
    assert [o.d for o in out] == pytest.approx([0.0, 2.5, 1.875])


def test_derivative_on_measurement_has_no_setpoint_kick() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=0.0, kd0=1.0, derivative_on="measurement", **WIDE))
    out = run(b, [(0.0, 0.0), (5.0, 0.0), (5.0, 0.5)], 0.1, fuzzy_enable=False)
    assert [o.d for o in out] == pytest.approx([0.0, 0.0, -5.0])


def test_invert_control_and_rule_error_signs() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=1.0, invert_control=True, **WIDE))
    o = b.step(FuzzyPIDInputs(setpoint=1.0, pv=1.5, fuzzy_enable=False), 0.1)
    assert o.error == 0.5 and o.output == 0.5
    b = FuzzyPID(FuzzyPIDParams(rule_error="pv_minus_sp", **WIDE))
    o = b.step(FuzzyPIDInputs(setpoint=1.0, pv=0.5), 0.1)
    assert o.error == 0.5 and o.e_q == -2.5  # the rules see -Ke·e


def test_gains_follow_the_reference_inference() -> None:
    p = FuzzyPIDParams(kp0=3.0, ki0=2.0, kd0=1.0, ke=2.0, kec=0.5, ku=0.45,
                       kp_scale=1.0, ki_scale=0.5, kd_scale=0.2, **WIDE)
    b = FuzzyPID(p)
    seq = [(1.0, 0.0), (1.0, 0.3), (1.0, 0.9), (1.0, 1.4), (1.0, 1.2), (-0.5, 1.0)]
    prev_e = None
    for o in run(b, seq, 0.2):
        rate = 0.0 if prev_e is None else (o.error - prev_e) / 0.2
        prev_e = o.error
        e_q = min(max(2.0 * o.error, -6.0), 6.0)
        ec_q = min(max(0.5 * rate, -6.0), 6.0)
        assert (o.e_q, o.ec_q) == pytest.approx((e_q, ec_q))
        ref = infer(e_q, ec_q)
        tol = 0.005 * SPAN * 0.45  # the table is within 0.5 % of the span
        assert o.dkp == pytest.approx(0.45 * 1.0 * ref[0], abs=tol * 1.0)
        assert o.dki == pytest.approx(0.45 * 0.5 * ref[1], abs=tol * 0.5)
        assert o.dkd == pytest.approx(0.45 * 0.2 * ref[2], abs=tol * 0.2)
        assert (o.kp, o.ki, o.kd) == (max(0.0, 3 + o.dkp), max(0.0, 2 + o.dki),
                                      max(0.0, 1 + o.dkd))
        assert o.output == pytest.approx(o.kp * o.error + o.i + o.kd * rate)


def test_quantisation_clips_to_the_universe() -> None:
    b = FuzzyPID(FuzzyPIDParams(**WIDE))  # Ke = 5, Kec = 0.8
    assert b.step(FuzzyPIDInputs(setpoint=2.0), 0.1).e_q == 6.0
    assert b.step(FuzzyPIDInputs(setpoint=-2.0), 0.1).ec_q == -6.0  # de/dt = -40 /s


def test_gains_never_negative_and_relative_scaling() -> None:
    # At e_q = 6, ec_q = 0 the paper's rule is "NM, PM, PM": ΔKp ≈ -0.45·4 = -1.8.
    b = FuzzyPID(FuzzyPIDParams(kp0=0.5, ki0=0.1, kd0=0.1, **WIDE))
    o = b.step(FuzzyPIDInputs(setpoint=10.0), 0.1)
    assert o.dkp < -0.5 and o.kp == 0.0 and o.p == 0.0
    r = FuzzyPID(FuzzyPIDParams(kp0=0.5, ki0=0.1, kd0=0.1, gain_scaling="relative",
                                kp_scale=0.2, **WIDE))
    o2 = r.step(FuzzyPIDInputs(setpoint=10.0), 0.1)
    ref = infer(6.0, 0.0)
    assert o2.dkp == pytest.approx(0.45 * 0.2 * ref[0] * 0.5, rel=0.01)
    assert o2.dki == pytest.approx(0.45 * ref[1] * 0.1, rel=0.01)
    assert o2.kp == pytest.approx(0.5 + o2.dkp)


def test_clamping_anti_windup_after_long_saturation() -> None:
    base = {"kp0": 0.0, "ki0": 1.0, "output_upper": 1.0, "output_lower": -1.0}
    clamp = FuzzyPID(FuzzyPIDParams(**base))
    none = FuzzyPID(FuzzyPIDParams(**base, anti_windup="none"))
    for b in (clamp, none):
        run(b, [(1.0, 0.0)] * 100, 0.1, fuzzy_enable=False)
    # Clamping stops integrating once the output is at the limit: I stays at 1.0;
    # without it I has grown to 100 · 0.1 = 10.
    assert clamp.state.integral == pytest.approx(1.0)
    assert none.state.integral == pytest.approx(10.0)
    back_c = run(clamp, [(-1.0, 0.0)], 0.1, fuzzy_enable=False)[0]
    back_n = run(none, [(-1.0, 0.0)], 0.1, fuzzy_enable=False)[0]
    assert back_c.output == pytest.approx(0.9)  # leaves the limit on the first step back
    assert back_n.output == 1.0 and back_n.limit_high  # still wound up


def test_back_calculation_by_hand() -> None:
    p = FuzzyPIDParams(kp0=1.0, ki0=1.0, output_upper=1.0, output_lower=-1.0,
                       anti_windup="back_calculation", tracking_time_s=0.5)
    b = FuzzyPID(p)
    o = run(b, [(3.0, 0.0)], 0.1, fuzzy_enable=False)[0]
    # v = 3 + 0.3 = 3.3, u = 1; I = 0.3 + (0.1/0.5)(1 - 3.3) = -0.16.
    assert o.output == 1.0 and o.i == pytest.approx(0.3)
    assert b.state.integral == pytest.approx(-0.16)


def test_manual_to_auto_is_bumpless() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=2.0, ki0=1.0, kd0=0.0, output_upper=100.0))
    run(b, [(10.0, 4.0)] * 5, 0.1, fuzzy_enable=False)
    m = run(b, [(10.0, 4.0)] * 3, 0.1, manual_enable=True, manual_value=30.0, fuzzy_enable=False)
    assert [o.output for o in m] == [30.0] * 3 and m[-1].manual
    a = run(b, [(10.0, 4.0)], 0.1, fuzzy_enable=False)[0]
    # Same P as in manual; the integral went on from 30 - P: only one Ki·e·dt step moves.
    assert a.output == pytest.approx(30.0 + 1.0 * 6.0 * 0.1)
    assert not a.manual
    # Manual values are clipped to the output limits.
    assert run(b, [(10.0, 4.0)], 0.1, manual_enable=True, manual_value=500.0)[0].output == 100.0


def test_reset_invalid_input_and_bad_dt() -> None:
    b = FuzzyPID(FuzzyPIDParams(kp0=1.0, ki0=1.0, output_lower=-10.0, output_upper=10.0))
    run(b, [(1.0, 0.0)] * 3, 0.1)
    before = b.state
    o = b.step(FuzzyPIDInputs(setpoint=1.0, pv=math.nan), 0.1)
    assert o.input_invalid and o.output == before.output and b.state == before
    with pytest.raises(FuzzyPIDInputError, match="dt is 0"):
        b.step(FuzzyPIDInputs(setpoint=1.0), 0.0)
    assert b.state == before
    o = b.step(FuzzyPIDInputs(reset=True), 0.1)
    assert o.output == 0.0 and b.state.integral == 0.0 and not b.state.primed


def test_advance_is_pure() -> None:
    b = FuzzyPID(FuzzyPIDParams())
    s0 = b.state
    s1, o1 = b.advance(s0, FuzzyPIDInputs(setpoint=1.0), 0.1)
    s2, o2 = b.advance(s0, FuzzyPIDInputs(setpoint=1.0), 0.1)
    assert b.state is s0 and s1 == s2 and o1 == o2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ki0": 1.0, "ti_s": 2.0}, "either ki0 or ti_s"),
        ({"kd0": 1.0, "td_s": 2.0}, "either kd0 or td_s"),
        ({"kp0": -1.0}, "kp0 is -1.0; it must be >= 0"),
        ({"ke": 0.0}, "ke and kec must be > 0"),
        ({"output_upper": 0.0}, "must be above output_lower"),
        ({"ku": math.inf}, "give a finite number"),
        ({"output_points": 200}, "at least 1201"),
    ],
)
def test_bad_params_refused(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(FuzzyConfigError, match=message):
        FuzzyPIDParams(**kwargs)  # type: ignore[arg-type]


PROJECT_YAML = """
kp0: 0.006
ki0: 0.01
kd0: 2.0e-6
ke: 5
kec: 0.8
ku: 0.45
kd_scale: 6.5
gain_scaling: relative
output_upper: .inf
output_lower: -.inf
rules:
  kp: ["PB PB PM PM PS PS ZO", "PB PB PM PM PS ZO ZO", "PM PM PM PS ZO NS NM",
       "PM PS PS ZO NS NM NM", "PS PS ZO NS NS NM NM", "ZO ZO NS NM NM NM NB",
       "ZO NS NS NM NM NB NB"]
  ki: ["NB NB NB NM NM 0 0", "NB NB NM NM NS 0 0", "NM NM NS NS 0 PS PS",
       "NM NS NS 0 PS PS PM", "NS NS 0 PS PS PM PM", "0 0 PS PM PM PB PB",
       "0 0 PS PM PB PB PB"]
  kd: ["PS PS ZO ZO ZO PB PB", "NS NS NS NS ZO NS PM", "NB NB NM NS ZO PS PM",
       "NB NM NM NS ZO PS PM", "NB NM NS NS ZO PS PS", "NM NS NS NS ZO PS PS",
       "PS ZO ZO ZO ZO PB PB"]
memberships:
  e: {peaks: [-6, -3, -1, 0, 1, 3, 6]}
universe:
  e: {form: power, tau: 0.4, epsilon: 0.05}
  output: e
"""


def test_params_from_project_yaml() -> None:
    p, errors = build_params(FuzzyPIDParams, yaml.safe_load(PROJECT_YAML))
    assert errors == [] and p is not None
    assert p.base_gains() == (0.006, 0.01, 2e-6)
    assert p.output_upper == math.inf and p.kd_scale == 6.5
    assert (p.rule_table().indices == CLASSIC_RULES.indices).all()  # written as the classic
    assert p.memberships.e.peaks == (-6, -3, -1, 0, 1, 3, 6)
    assert p.universe is not None and p.universe.e.form == "power" and p.universe.ec.form == "fixed"
    FuzzyPID(p).step(FuzzyPIDInputs(setpoint=1.0), 0.001)  # a table builds for it


def test_rule_presets_from_yaml() -> None:
    p, errors = build_params(FuzzyPIDParams, {"rules": {"preset": "classic"}})
    assert errors == [] and p is not None and p.rule_table() == CLASSIC_RULES
    p, errors = build_params(FuzzyPIDParams, {})
    assert p is not None and p.rule_table() == PAPER_RULES
    # One gain's rows replace the preset's; the others stay.
    p, errors = build_params(FuzzyPIDParams, {"rules": {"preset": "classic",
                                                        "kd": ["ZO ZO ZO ZO ZO ZO ZO"] * 7}})
    assert errors == [] and p is not None
    assert (p.rule_table().indices[:2] == CLASSIC_RULES.indices[:2]).all()
    assert (p.rule_table().indices[2] == 3).all()


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"kee": 5}, "unknown parameter 'kee'; did you mean 'ke'?"),
        ({"rules": {"kp": ["PB"] * 7}}, "has 1 entries"),
        ({"rules": {"preset": "textbook"}}, "must be 'paper' or 'classic'"),
        ({"universe": {"e": {"form": "exponential", "lam": 1.5}}}, "lam is 1.5"),
        ({"ti_s": 0}, "ti_s is 0"),
    ],
)
def test_bad_yaml_gives_errors(data: dict[str, object], message: str) -> None:
    p, errors = build_params(FuzzyPIDParams, data)
    assert p is None and any(message in msg for _path, msg in errors), errors


def test_replace_keeps_validation() -> None:
    with pytest.raises(FuzzyConfigError):
        replace(FuzzyPIDParams(), output_lower=200.0)
