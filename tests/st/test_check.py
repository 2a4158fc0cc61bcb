"""The checker reports every error of a file at once, each as FILE:LINE:COL: what to fix.

The expected column is found in the source text itself (where the offending token starts),
so each case states exactly which token an error must point at.
"""

from __future__ import annotations

import pytest
from st_support import errors

BAD = """\
PROGRAM bad
VAR_INPUT sp : REAL; END_VAR
VAR CONSTANT k : INT := 3; END_VAR
VAR n : INT; n : DINT; t : TON; x : REAL; i : INT; q : Widget; a : ARRAY[1..3] OF INT; END_VAR
n := spp + 1;
n := sp;
n := 40000;
t(IN := TRUE, PTT := T#1s);
t(IN := TRUE, Q := FALSE);
IF n THEN x := 1.0; END_IF;
EXIT;
x := SQRTT(2.0);
k := 4;
CASE n OF 1..5: x := 0.0; 4: x := 1.0; END_CASE;
a[4] := 1;
x := LIMIT(1.0, 2.0);
x := t(IN := TRUE);
FOR i := 1 TO 3 DO i := 2; END_FOR;
t.Q := TRUE;
END_PROGRAM
"""
LINES = BAD.splitlines()


def at(line: int, token: str, nth: int = 0) -> str:
    """FILE:LINE:COL of the nth occurrence of ``token`` on ``line`` (1-based)."""
    text = LINES[line - 1]
    col = -1
    for _ in range(nth + 1):
        col = text.index(token, col + 1)
    return f"bad.st:{line}:{col + 1}"


EXPECTED = [
    (4, "n", 1, "variable 'n' is declared twice in bad"),
    (4, "Widget", 0, "unknown type 'Widget'"),
    (5, "spp", 0, "unknown variable 'spp'; did you mean 'sp'?"),
    (6, "sp", 0, "type mismatch: cannot assign REAL to INT; convert with REAL_TO_INT"),
    (7, "40000", 0, "40000 does not fit in INT (-32768..32767)"),
    (8, "PTT", 0, "TON has no pin 'PTT'; did you mean 'PT'?"),
    (9, "Q", 0, "'Q' is an output of TON; read it as t.Q, or write Q => variable"),
    (10, "n", 0, "the condition of IF must be BOOL, not INT"),
    (11, "EXIT", 0, "EXIT outside a FOR, WHILE or REPEAT loop"),
    (12, "SQRTT", 0, "unknown function 'SQRTT'; did you mean 'SQRT'?"),
    (13, "k", 0, "'k' is a CONSTANT; it cannot be assigned"),
    (14, "4:", 0, "this label overlaps the label at line 14"),
    (15, "4", 0, "index 4 is outside the bounds 1..3"),
    (16, "LIMIT", 0, "LIMIT takes 3 arguments, not 2"),
    (17, "t(", 0, "'t' is a function-block instance: call it as a statement (t(...);) and "
                  "read its outputs (t.Q)"),
    (18, "i :=", 1, "'i' is the control variable of a FOR loop; it cannot be assigned inside "
                    "the loop"),
    (19, "Q", 0, "'Q' is an output of TON; only the block writes it"),
]


def test_every_error_of_a_file_is_reported_at_once_with_its_position() -> None:
    got = errors(BAD, "bad.st")
    want = [f"{at(line, tok, nth)}: {msg}" for line, tok, nth, msg in EXPECTED]
    assert got == sorted(want, key=lambda s: tuple(int(x) for x in s.split(":")[1:3]))


@pytest.mark.parametrize(("line", "token", "nth", "message"), EXPECTED)
def test_each_error_names_its_token(line: int, token: str, nth: int, message: str) -> None:
    assert f"{at(line, token, nth)}: {message}" in errors(BAD, "bad.st")


SYNTAX = [
    # (source, line, column, start of the message)
    ("PROGRAM p\nVAR a : INT; END_VAR\na := 1\na := 2;\nEND_PROGRAM\n", 3, 7,
     "syntax error: missing ';' after '1' (the next statement starts at line 4)"),
    ("PROGRAM p\nVAR a : INT; END_VAR\na := $;\nEND_PROGRAM\n", 3, 6,
     "syntax error: unexpected character '$'"),
    ("PROGRAM p\nVAR a : BOOL; END_VAR\nIF a THEN a := FALSE;\nEND_PROGRAM\n", 4, 1,
     "syntax error: unexpected 'END_PROGRAM'"),
    ("PROGRAM p\nVAR a : INT; END_VAR\na := (1 + 2;\nEND_PROGRAM\n", 3, 12,
     "syntax error: unexpected ';'"),
    ("PROGRAM p\nVAR a INT; END_VAR\nEND_PROGRAM\n", 2, 7, "syntax error: unexpected 'INT'"),
    ("PROGRAM p\nVAR a : INT; END_VAR\na := 1;\n", 3, 8,
     "syntax error: unexpected the end of the file"),
    ("PROGRAM p\nVAR a : TIME; END_VAR\n\n  a := T#5x;\nEND_PROGRAM\n", 4, 9,
     "syntax error: unexpected character '#'"),
    ("PROGRAM p\nVAR a : INT; END_VAR\nWHILE a < 3 a := a + 1; END_WHILE;\nEND_PROGRAM\n", 3, 13,
     "syntax error: unexpected 'a'"),
]


@pytest.mark.parametrize(("src", "line", "col", "message"), SYNTAX)
def test_a_syntax_error_names_its_line_and_column(src: str, line: int, col: int,
                                                  message: str) -> None:
    err = errors(src, "s.st")[0]
    assert err.startswith(f"s.st:{line}:{col}: {message}")


def test_every_syntax_error_of_a_file_is_reported_at_once() -> None:
    src = ("PROGRAM p\nVAR a : INT; b : BOOL; END_VAR\n"
           "a := 1\n"                       # line 3: missing ';'
           "b := a > ;\n"                   # line 5... no: line 4, a missing operand
           "IF b THEN a := 2; END_IF;\n"     # line 5: fine
           "a := (a + 1;\n"                 # line 6: missing ')'
           "END_PROGRAM\n")
    got = errors(src, "m.st")
    assert [e.split(": ", 1)[0] for e in got] == ["m.st:3:7", "m.st:4:10", "m.st:6:12"]
    assert got[0].endswith("missing ';' after '1' (the next statement starts at line 4)")


@pytest.mark.parametrize(("src", "message"), [
    ("PROGRAM p VAR a : INT; END_VAR a := 1.5; END_PROGRAM",
     "t.st:1:37: type mismatch: a real literal cannot be assigned to INT"),
    ("PROGRAM p VAR a : BOOL; END_VAR a := 1; END_PROGRAM",
     "t.st:1:38: type mismatch: cannot assign an integer literal to BOOL"),
    ("PROGRAM p VAR a : INT; END_VAR a := a + T#1s; END_PROGRAM",
     "t.st:1:39: '+' cannot combine INT and TIME"),
    ("PROGRAM p VAR a : DINT; b : INT; END_VAR b := a; END_PROGRAM",
     "t.st:1:47: type mismatch: cannot assign DINT to INT; convert with DINT_TO_INT"),
    ("PROGRAM p VAR a : UINT; b : INT; END_VAR b := a; END_PROGRAM",
     "t.st:1:47: type mismatch: cannot assign UINT to INT; convert with UINT_TO_INT"),
    ("PROGRAM p VAR a : REAL; END_VAR a := a MOD 2.0; END_PROGRAM", "MOD takes integers"),
    ("PROGRAM p VAR c : CTU; END_VAR c(CU := TRUE, PV := 2.5); END_PROGRAM",
     "a real literal cannot be assigned to INT"),
    ("PROGRAM p VAR c : CTU; END_VAR c(TRUE); END_PROGRAM",
     "give function-block inputs by name: c(IN := ...)"),
    ("PROGRAM p VAR c : TON; END_VAR c(IN := TRUE, IN := FALSE); END_PROGRAM",
     "pin 'IN' is given twice"),
    ("PROGRAM p VAR t : TON := (PTT := T#1s); END_VAR END_PROGRAM",
     "TON has no parameter 'PTT'; did you mean 'PT'?"),
    ("PROGRAM p VAR p : PIDCompact := (Gain := 2.0, Tii := 3.0); END_VAR END_PROGRAM",
     "PIDCompact has no parameter 'Tii'; did you mean 'Ti'?"),
    ("FUNCTION f : INT VAR t : TON; END_VAR f := 1; END_FUNCTION",
     "a FUNCTION keeps no state between calls"),
    ("FUNCTION f : INT VAR_INPUT a : INT; END_VAR f := f(a); END_FUNCTION",
     "f calls itself; recursion is not allowed"),
    ("PROGRAM p VAR a : ARRAY[1..2] OF INT := [1, 2, 3]; END_VAR END_PROGRAM",
     "3 initial values for an array of 2"),
    ("PROGRAM p VAR a : ARRAY[1..2] OF INT; END_VAR a[1, 1] := 0; END_PROGRAM",
     "ARRAY[1..2] OF INT takes 1 index(es), not 2"),
    ("TYPE S : STRUCT a : INT; END_STRUCT END_TYPE PROGRAM p VAR s : S; END_VAR s.b := 1;"
     " END_PROGRAM", "'S' has no field 'b'"),
    ("PROGRAM p VAR x : INT; END_VAR FOR x := 1 TO 5 BY 0 DO ; END_FOR; END_PROGRAM",
     "FOR ... BY 0 never ends"),
    ("PROGRAM p VAR CONSTANT k : INT; END_VAR END_PROGRAM",
     "a VAR CONSTANT needs an initial value"),
    ("PROGRAM p VAR a : INT; END_VAR a := 7 / 0; END_PROGRAM", "division by zero in a constant"),
    ("PROGRAM p VAR u : UINT; END_VAR u := -u; END_PROGRAM", "unary minus of an unsigned UINT"),
    ("PROGRAM p VAR w : WORD; END_VAR w := SHL(16#FF, 2); END_PROGRAM",
     "SHL takes a typed bit string or integer"),
    ("PROGRAM p END_PROGRAM PROGRAM p END_PROGRAM", "'p' is declared twice"),
    ("PROGRAM p VAR x : INT; END_VAR q(); END_PROGRAM PROGRAM q END_PROGRAM",
     "'q' is a PROGRAM; programs are run by tasks, not called"),
    ("PROGRAM p VAR x : TON; END_VAR x := x; END_PROGRAM",
     "'x' is a function-block instance; it cannot be assigned"),
    ("TYPE S : STRUCT t : TON; END_STRUCT END_TYPE PROGRAM p END_PROGRAM",
     "a STRUCT cannot hold a function-block instance"),
    ("PROGRAM p VAR ts : ARRAY[1..2] OF TON; END_VAR END_PROGRAM",
     "arrays of function blocks are not supported"),
    ("PROGRAM p VAR pid : PIDCompact; END_VAR pid.Setpoint := 1.0; END_PROGRAM",
     "give PIDCompact's inputs in its call: pid(Setpoint := ...)"),
])
def test_type_errors(src: str, message: str) -> None:
    got = errors(src)
    assert any(message in e for e in got), got
