"""ST statements, POUs and data types, run scan by scan; expected values by hand."""

from __future__ import annotations

import pytest
from st_support import Run

from plc_runtime.program.st import compile_st


def test_if_elsif_else_picks_the_first_true_branch() -> None:
    src = """PROGRAM p VAR_INPUT x : INT; END_VAR VAR_OUTPUT s : INT; END_VAR
    IF x < 0 THEN s := -1; ELSIF x = 0 THEN s := 0; ELSIF x > 100 THEN s := 2;
    ELSE s := 1; END_IF
    END_PROGRAM"""
    r = Run(src)
    assert [r(x=x)["s"] for x in (-5, 0, 7, 101)] == [-1, 0, 1, 2]


def test_case_with_lists_ranges_and_else() -> None:
    src = """PROGRAM p VAR_INPUT x : INT; END_VAR VAR_OUTPUT s : INT; END_VAR
    CASE x OF
      1, 2: s := 10;
      3..5: s := 20;
      7, 9..10: s := 30;
      -3..-1: s := 40;
    ELSE
      s := 99;
    END_CASE;
    END_PROGRAM"""
    r = Run(src)
    got = {x: r(x=x)["s"] for x in range(-4, 12)}
    want = {-4: 99, -3: 40, -2: 40, -1: 40, 0: 99, 1: 10, 2: 10, 3: 20, 4: 20, 5: 20,
            6: 99, 7: 30, 8: 99, 9: 30, 10: 30, 11: 99}
    assert got == want


def test_case_without_else_leaves_everything_as_it_was() -> None:
    src = """PROGRAM p VAR_INPUT x : INT; END_VAR VAR s : INT := 5; END_VAR
    CASE x OF 1: s := 1; END_CASE; END_PROGRAM"""
    assert Run(src)(x=3)["s"] == 5


def test_case_on_an_enumeration() -> None:
    src = """TYPE Mode : (Off, Hand, Auto := 10); END_TYPE
    PROGRAM p VAR m : Mode; s : INT; k : INT; END_VAR
    CASE m OF Off: s := 1; Hand: s := 2; Auto: s := 3; END_CASE;
    k := k + 1;
    IF k = 1 THEN m := Mode#Auto; END_IF;
    END_PROGRAM"""
    r = Run(src)
    assert r()["s"] == 1  # the first member is the default
    assert r()["s"] == 3
    assert r["m"] == 10


def test_for_with_negative_by_counts_down_and_includes_the_end() -> None:
    src = """PROGRAM p VAR i : INT; s : INT; n : INT; END_VAR
    s := 0; n := 0;
    FOR i := 10 TO 1 BY -3 DO s := s + i; n := n + 1; END_FOR;
    END_PROGRAM"""
    r = Run(src)()
    assert (r["s"], r["n"]) == (10 + 7 + 4 + 1, 4)


@pytest.mark.parametrize(("head", "count"), [
    ("i := 1 TO 0", 0), ("i := 0 TO 10 BY 2", 6), ("i := 5 TO 5", 1), ("i := -3 TO 3", 7),
    ("i := 0 TO -10 BY -5", 3), ("i := 32760 TO 32767 BY 10", 1),
])
def test_for_iteration_counts(head: str, count: int) -> None:
    src = f"PROGRAM p VAR i : INT; n : INT; END_VAR n := 0; FOR {head} DO n := n + 1; " \
          "END_FOR; END_PROGRAM"
    assert Run(src)()["n"] == count


def test_exit_leaves_only_the_innermost_loop_and_continue_skips() -> None:
    src = """PROGRAM p VAR i : INT; j : INT; s : INT; odd : INT; END_VAR
    s := 0; odd := 0;
    FOR i := 1 TO 3 DO
      FOR j := 1 TO 10 DO
        IF j > i THEN EXIT; END_IF;
        s := s + 1;
      END_FOR;
    END_FOR;
    FOR i := 1 TO 10 DO
      IF i MOD 2 = 0 THEN CONTINUE; END_IF;
      odd := odd + i;
    END_FOR;
    END_PROGRAM"""
    r = Run(src)()
    assert r["s"] == 1 + 2 + 3
    assert r["odd"] == 1 + 3 + 5 + 7 + 9


def test_while_and_repeat() -> None:
    src = """PROGRAM p VAR n : DINT; k : INT; i : INT; s : INT; END_VAR
    n := 1; WHILE n < 100 DO n := n * 2; END_WHILE;
    k := 0; REPEAT k := k + 1; UNTIL TRUE END_REPEAT;
    i := 0; s := 0;
    REPEAT
      i := i + 1;
      IF i MOD 2 = 0 THEN CONTINUE; END_IF;   (* CONTINUE still tests UNTIL *)
      s := s + i;
    UNTIL i >= 9 END_REPEAT;
    END_PROGRAM"""
    r = Run(src)()
    assert (r["n"], r["k"], r["i"], r["s"]) == (128, 1, 9, 25)


def test_return_ends_the_body() -> None:
    src = """PROGRAM p VAR a : INT; b : INT; END_VAR
    a := 1; RETURN; b := 1; END_PROGRAM"""
    r = Run(src)()
    assert (r["a"], r["b"]) == (1, 0)


def test_functions_with_formal_positional_and_default_inputs() -> None:
    src = """FUNCTION scale : REAL
      VAR_INPUT x : REAL; k : REAL := 2.0; off : REAL; END_VAR
      scale := x * k + off;
    END_FUNCTION
    FUNCTION fact : DINT
      VAR_INPUT n : INT; END_VAR VAR i : INT; END_VAR
      fact := 1;
      FOR i := 2 TO n DO fact := fact * i; END_FOR;
    END_FUNCTION
    FUNCTION sign : INT VAR_INPUT x : REAL; END_VAR
      sign := 0; IF x > 0.0 THEN sign := 1; RETURN; END_IF; IF x < 0.0 THEN sign := -1; END_IF;
    END_FUNCTION
    PROGRAM p VAR a : REAL; b : REAL; c : DINT; d : INT; e : INT; END_VAR
    a := scale(x := 3.0, off := 1.0);
    b := scale(1.5, 4.0, 0.5);
    c := fact(10);
    d := sign(-2.0) + sign(0.0) * 10 + sign(DINT_TO_REAL(fact(3))) * 100;
    e := DINT_TO_INT(fact(n := 7));
    END_PROGRAM"""
    r = Run(src)()
    assert (r["a"], r["b"], r["c"], r["d"], r["e"]) == (7.0, 6.5, 3628800, 99, 5040)


def test_function_locals_start_fresh_at_every_call() -> None:
    src = """FUNCTION bump : INT VAR_INPUT x : INT; END_VAR VAR n : INT := 10; END_VAR
    n := n + x; bump := n; END_FUNCTION
    PROGRAM p VAR a : INT; b : INT; END_VAR a := bump(1); b := bump(1); END_PROGRAM"""
    r = Run(src)()
    assert (r["a"], r["b"]) == (11, 11)


FB_SRC = """
FUNCTION_BLOCK Pulses   (* counts rising edges of IN, and how long IN was high *)
  VAR_INPUT IN : BOOL; END_VAR
  VAR_OUTPUT count : INT; high : TIME; END_VAR
  VAR_IN_OUT total : DINT; END_VAR
  VAR edge : R_TRIG; t : TON; tmp_seen : BOOL; END_VAR
  VAR_TEMP scratch : INT; END_VAR
  edge(CLK := IN);
  scratch := scratch + 1;          (* always 1: VAR_TEMP starts fresh at every call *)
  IF edge.Q THEN count := count + scratch; total := total + 1; END_IF;
  t(IN := IN, PT := T#1h);
  high := t.ET;
END_FUNCTION_BLOCK

PROGRAM p
  VAR_INPUT a : BOOL; b : BOOL; END_VAR
  VAR pa : Pulses; pb : Pulses; total : DINT; ca : INT; hb : TIME; END_VAR
  pa(IN := a, total := total);
  pb(IN := b, total := total, count => ca);
  hb := pb.high;
END_PROGRAM
"""


def test_nested_fb_instances_keep_their_own_state() -> None:
    r = Run(FB_SRC, dt=0.1)
    for a, b in [(1, 0), (0, 1), (1, 1), (0, 1), (1, 1)]:
        r(a=bool(a), b=bool(b))
    pa, pb = r["pa"], r["pb"]
    # a: 1 0 1 0 1 -> 3 rising edges; b: 0 1 1 1 1 -> 1 rising edge, high for 4 scans
    assert (pa.v_count, pb.v_count) == (3, 1)
    assert r["ca"] == 1  # the output assignment count => ca
    assert r["total"] == 4  # VAR_IN_OUT: both instances counted into the caller's total
    assert r["hb"] == 300  # TON's ET: 0 ms at the first scan of IN, then +100 ms a scan


def test_arrays_multi_dimensional_with_initial_values() -> None:
    src = """PROGRAM p
    VAR v : ARRAY[1..4] OF INT := [1, 2, 3, 4]; m : ARRAY[0..1, 1..3] OF INT := [1, 2, 3, 4];
        z : ARRAY[-2..2] OF REAL := [2(1.5), 3(0.0)]; i : INT; j : INT; s : INT; t : DINT;
    END_VAR
    s := 0; FOR i := 1 TO 4 DO s := s + v[i]; END_FOR;
    t := 0; FOR i := 0 TO 1 DO FOR j := 1 TO 3 DO t := t * 10 + m[i, j]; END_FOR; END_FOR;
    v[2] := v[1] + v[4];
    END_PROGRAM"""
    r = Run(src)()
    assert r["s"] == 10
    assert r["t"] == 123400  # row-major: m[0,1..3] = 1,2,3; m[1,1..3] = 4,0,0
    assert r["v"] == [1, 5, 3, 4]
    assert r["z"] == [1.5, 1.5, 0.0, 0.0, 0.0]


def test_struct_assignment_copies_the_value() -> None:
    src = """TYPE Pt : STRUCT x : REAL := 1.0; y : INT := 2; END_STRUCT;
              Seg : STRUCT a : Pt; b : Pt; END_STRUCT; END_TYPE
    PROGRAM p VAR s : Seg; q : Pt; pts : ARRAY[1..2] OF Pt; n : INT; END_VAR
    q := s.a;
    s.a.x := 5.0;
    pts[2] := s.a;
    s.a.y := 7;
    n := pts[2].y + q.y * 10;
    END_PROGRAM"""
    r = Run(src)()
    assert r["q"].v_x == 1.0 and r["s"].v_a.v_x == 5.0
    assert r["pts"][1].v_x == 5.0 and r["n"] == 2 + 20


def test_var_keeps_its_value_between_scans_and_var_temp_does_not() -> None:
    src = """PROGRAM p VAR n : INT; END_VAR VAR_TEMP t : INT := 3; END_VAR VAR_OUTPUT o : INT;
    END_VAR n := n + 1; t := t + 1; o := t; END_PROGRAM"""
    r = Run(src)(5)
    assert (r["n"], r["o"]) == (5, 4)


def test_constants_are_folded_into_array_bounds() -> None:
    src = """PROGRAM p VAR CONSTANT N : INT := 3; M : INT := N * 2 - 1; END_VAR
    VAR a : ARRAY[0..M] OF INT; END_VAR a[M] := N; END_PROGRAM"""
    r = Run(src)()
    assert r["a"] == [0, 0, 0, 0, 0, 3]


def test_the_compiled_source_is_plain_python_compiled_once() -> None:
    unit = compile_st("PROGRAM p VAR a : INT; END_VAR a := a + 1; END_PROGRAM", "x.st")
    assert "class P_p" in unit.source
    assert "self.v_a = " in unit.source and "& 0xffff" in unit.source  # INT wraps in 16 bits
