"""The function blocks seen from ST: TIME pins in milliseconds, dt from the scan, and the
same answers as the Python blocks (or as the IEC timing diagrams, worked by hand)."""

from __future__ import annotations

import pytest
from st_support import Run

from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDParams
from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs

TIMERS = """PROGRAM p
VAR_INPUT x : BOOL; END_VAR
VAR on : TON := (PT := T#300ms); off : TOF := (PT := T#300ms); pulse : TP := (PT := T#300ms);
    qon : BOOL; qoff : BOOL; qp : BOOL; eton : TIME; END_VAR
on(IN := x); off(IN := x); pulse(IN := x);
qon := on.Q; qoff := off.Q; qp := pulse.Q; eton := on.ET;
END_PROGRAM"""


def test_ton_tof_tp_against_their_timing_diagrams() -> None:
    r = Run(TIMERS, dt=0.1)
    x = [1, 1, 1, 1, 1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 0, 0]
    seen = []
    for v in x:
        r(x=bool(v))
        seen.append((int(r["qon"]), int(r["qoff"]), int(r["qp"])))
    # TON: Q once IN has been TRUE for 300 ms (the 4th scan of IN, ET 0,100,200,300)
    assert [s[0] for s in seen] == [0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    # TOF: Q follows IN up, falls 300 ms after IN falls (the scan that sees the fall is
    # time 0 of the delay, so Q is FALSE at the 4th scan after it)
    assert [s[1] for s in seen] == [1, 1, 1, 1, 1, 1, 1, 1, 0, 1, 1, 1, 1, 1, 1, 0]
    # TP: 300 ms pulses from rising edges, not retriggered while running
    assert [s[2] for s in seen] == [1, 1, 1, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0]


def test_counters_and_latches() -> None:
    src = """PROGRAM p VAR_INPUT cu : BOOL; cd : BOOL; r : BOOL; ld : BOOL; END_VAR
    VAR up : CTU := (PV := 3); down : CTD := (PV := 2); both : CTUD := (PV := 2);
        sr : SR; rs : RS; ft : F_TRIG; falls : INT; END_VAR
    up(CU := cu, R := r); down(CD := cd, LD := ld); both(CU := cu, CD := cd, R := r);
    sr(S1 := cu, R := r); rs(S := cu, R1 := r); ft(CLK := cu);
    IF ft.Q THEN falls := falls + 1; END_IF;
    END_PROGRAM"""
    r = Run(src)
    for _ in range(4):  # four rising edges of cu
        r(cu=True)
        r(cu=False)
    up, both = r["up"], r["both"]
    assert (up.CV, up.Q, both.CV, both.QU) == (4, True, 4, True)
    assert r["falls"] == 4
    r(ld=True)
    r(ld=False, cd=True)
    assert (r["down"].CV, r["down"].Q) == (1, False)
    r(cd=False)
    r(cd=True)
    assert (r["down"].CV, r["down"].Q) == (0, True)
    r(cu=True, r=True)  # set and reset together: SR sets, RS resets
    assert (r["sr"].Q1, r["rs"].Q1, r["up"].CV) == (True, False, 0)


def test_a_timer_input_written_outside_the_call_is_used_by_the_next_call() -> None:
    src = """PROGRAM p VAR t : TON; q : BOOL; END_VAR
    t.PT := T#200ms; t.IN := TRUE; t(); q := t.Q; END_PROGRAM"""
    r = Run(src, dt=0.1)
    assert [r()["q"] for _ in range(4)] == [False, False, True, True]


def test_pidcompact_in_st_matches_the_python_block() -> None:
    src = """PROGRAM p VAR_INPUT sp : REAL; pv : REAL; END_VAR VAR_OUTPUT y : REAL; st : INT;
    END_VAR VAR pid : PIDCompact := (Gain := 2.0, Ti := 5.0, OutputUpperLimit := 80.0); END_VAR
    pid(Setpoint := sp, Input := pv);
    y := pid.Output; st := pid.State;
    END_PROGRAM"""
    r = Run(src, dt=0.1)
    ref = PIDCompact(PIDCompactParams(Gain=2.0, Ti=5.0, OutputUpperLimit=80.0))
    pv = 0.0
    for k in range(50):
        sp = 30.0 if k < 25 else 10.0
        r(sp=sp, pv=pv)
        out = ref.step(PIDInputs(Setpoint=sp, Input=pv), 0.1)
        assert r["y"] == pytest.approx(out.Output, rel=1e-6)  # REAL: single precision
        assert r["st"] == out.State == 3
        pv += 0.05 * (out.Output - pv)


def test_fuzzypid_in_st_matches_the_python_block() -> None:
    src = """PROGRAM p VAR_INPUT sp : REAL; pv : REAL; END_VAR VAR_OUTPUT u : REAL; END_VAR
    VAR f : FuzzyPID := (kp0 := 1.5, ke := 4.0); END_VAR
    f(setpoint := sp, pv := pv); u := f.output;
    END_PROGRAM"""
    r = Run(src, dt=0.05)
    ref = FuzzyPID(FuzzyPIDParams(kp0=1.5, ke=4.0))
    pv = 0.0
    for _ in range(40):
        r(sp=1.0, pv=pv)
        out = ref.step(FuzzyPIDInputs(setpoint=1.0, pv=pv), 0.05)
        assert r["u"] == pytest.approx(out.output, rel=1e-6)
        pv += 0.1 * (out.output - pv)
