import math
from dataclasses import replace

import numpy as np
import pytest

from sim_plant.sensors import (
    FLOWMETER,
    RAW_NOMINAL,
    RAW_OVERFLOW,
    RAW_UNDERFLOW,
    NoiseSource,
    SensorFault,
    SensorParams,
    SensorState,
    decode_raw,
    encode_raw,
    sensor_step,
    set_fault,
)


@pytest.mark.parametrize(
    ("bar", "raw"),
    [
        (0.0, 0),
        (10.0, 27648),
        (5.0, 13824),
        (2.5, 6912),
        (3.0, 8294),  # 3/10 * 27648 = 8294.4
        (11.0, 30413),  # overshoot range: 30412.8
        (11.75, 32486),  # still overshoot (<= 32511)
        (11.8, RAW_OVERFLOW),  # 32624.6 > 32511: overflow
        (-1.0, -2765),  # undershoot range: -2764.8
        (-1.76, RAW_UNDERFLOW),  # -4866.0 < -4864: underflow
    ],
)
def test_s7_raw_encoding_of_a_0_10_bar_transducer(bar: float, raw: int) -> None:
    assert encode_raw(bar, 0.0, 10.0) == raw


def test_raw_decoding_and_the_wire_break_value() -> None:
    assert decode_raw(27648, 0.0, 10.0) == 10.0
    assert decode_raw(13824, 0.0, 10.0) == 5.0
    # the S7 overflow word scaled linearly, as NORM_X/SCALE_X do: 32767/27648 * 10 bar
    assert decode_raw(RAW_OVERFLOW, 0.0, 10.0) == pytest.approx(11.8515, abs=1e-4)
    assert decode_raw(RAW_OVERFLOW, 0.0, 10.0) == pytest.approx(32767 / 27648 * 10)
    # any value survives a round trip within half a count
    for v in np.linspace(0.0, 10.0, 37):
        assert abs(decode_raw(encode_raw(v, 0.0, 10.0), 0.0, 10.0) - v) <= 5.0 / RAW_NOMINAL
    assert encode_raw(math.nan, 0.0, 10.0) == RAW_OVERFLOW


def quiet(**kw: float) -> SensorParams:
    return SensorParams(noise_std=0.0, **kw)


def test_lag_is_exact_first_order() -> None:
    p = quiet(tau_s=0.1)
    st = SensorState(0.0)
    for _ in range(20):
        st = sensor_step(p, st, 4.0, 0.0, 0.01)
    assert st.lagged == pytest.approx(4.0 * (1 - math.exp(-0.2 / 0.1)), rel=1e-12)
    assert st.raw == round(st.lagged / 10 * 27648)
    # no lag: the reading is the value
    assert sensor_step(quiet(tau_s=0.0), SensorState(0.0), 3.0, 0.0, 0.01).raw == 8294


def test_noise_scales_with_noise_std() -> None:
    p = SensorParams(tau_s=0.0, noise_std=0.5)
    st = sensor_step(p, SensorState(5.0), 5.0, 1.0, 0.01)  # one sigma up
    assert st.raw == round(5.5 / 10 * 27648)


def test_wire_break_stuck_and_drift() -> None:
    p = quiet(tau_s=0.0, drift_per_s=0.05)
    st = sensor_step(p, SensorState(0.0), 3.0, 0.0, 0.01)
    broken = sensor_step(p, set_fault(st, SensorFault.WIRE_BREAK), 3.0, 0.0, 0.01)
    assert broken.raw == 32767
    stuck = set_fault(st, SensorFault.STUCK)
    for v in (1.0, 6.0, 9.0):
        stuck = sensor_step(p, stuck, v, 0.0, 0.01)
        assert stuck.raw == 8294  # frozen at the value when the fault began
    drifting = set_fault(st, SensorFault.DRIFT)
    for _ in range(1000):  # 10 s at 0.05 bar/s: +0.5 bar
        drifting = sensor_step(p, drifting, 3.0, 0.0, 0.01)
    assert drifting.drift == pytest.approx(0.5)
    assert drifting.raw == round(3.5 / 10 * 27648)
    healed = sensor_step(p, set_fault(drifting, SensorFault.NONE), 3.0, 0.0, 0.01)
    assert healed.raw == 8294 and healed.drift == 0.0
    assert set_fault(st, 0) is st  # same fault: nothing changes


def test_noise_source_is_the_seeded_numpy_stream() -> None:
    a, b = NoiseSource(7, block=16), NoiseSource(7, block=16)
    xs = [a.next() for _ in range(40)]  # crosses two block boundaries
    assert xs == [b.next() for _ in range(40)]
    expected = np.random.default_rng(7)
    ref = np.concatenate([expected.standard_normal(16) for _ in range(3)])[:40]
    assert np.array_equal(np.array(xs), ref)
    assert xs != [NoiseSource(8, block=16).next() for _ in range(40)]


def test_default_flowmeter_and_bad_params() -> None:
    assert (FLOWMETER.tau_s, FLOWMETER.noise_std, FLOWMETER.hi) == (0.1, 0.02, 10.0)
    with pytest.raises(ValueError, match="hi > lo"):
        SensorParams(lo=5.0, hi=5.0)
    with pytest.raises(ValueError, match="noise_std"):
        SensorParams(noise_std=-1.0)


def test_a_flowmeter_never_reads_below_zero_flow() -> None:
    """At zero flow the noise cannot make a turbine meter read a negative flow: the reading
    is max(0, noise), computed here sample by sample from the same seeded stream."""
    noise, check = NoiseSource(3), NoiseSource(3)
    state = SensorState(0.0)
    raws = []
    for _ in range(2000):
        state = sensor_step(FLOWMETER, state, 0.0, noise.next(), 0.01)
        n = check.next()
        assert state.raw == round(max(0.0, FLOWMETER.noise_std * n) / 10.0 * RAW_NOMINAL)
        raws.append(state.raw)
    assert min(raws) == 0 and max(raws) > 0  # the floor held half the samples, not all
    assert sum(r == 0 for r in raws) > 500
    assert min(decode_raw(r, FLOWMETER.lo, FLOWMETER.hi) for r in raws) == 0.0
    # a drifting flowmeter does not go below zero either
    state = set_fault(SensorState(0.0), SensorFault.DRIFT)
    state = sensor_step(replace(FLOWMETER, drift_per_s=-1.0), state, 0.0, 0.0, 1.0)
    assert state.raw == 0


def test_a_pressure_transducer_still_undershoots() -> None:
    """No floor: its 4-20 mA signal goes below 4 mA, into the S7 undershoot range."""
    noise = NoiseSource(3)
    state = SensorState(0.0)
    raws = []
    for _ in range(500):
        state = sensor_step(SensorParams(), state, 0.0, noise.next(), 0.01)
        raws.append(state.raw)
    assert min(raws) < 0
    with pytest.raises(ValueError, match="floor"):
        SensorParams(floor=math.nan)
