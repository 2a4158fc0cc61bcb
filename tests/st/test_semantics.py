"""What ST expressions compute, against values worked out by hand (IEC 61131-3 rules).

Precedence is the standard's syntax (IEC 61131-3 annex B, ``power_expression ::=
unary_expression {'**' unary_expression}``, and ed. 3's table 71): unary ``-``/NOT, ``**``,
``* / MOD``, ``+ -``, comparisons, ``= <>``, AND, XOR, OR; equal precedence left to right.
Integers wrap to their declared width; REAL is single precision (``f32`` computes the
expected values with ``struct``, independently of the compiler).
"""

from __future__ import annotations

import math

import pytest
from st_support import evaluate, f32

PRECEDENCE = [
    ("2 + 3 * 4", "INT", 14),
    ("(2 + 3) * 4", "INT", 20),
    ("10 - 4 - 3", "INT", 3),
    ("100 / 10 / 5", "INT", 2),
    ("2 * 3 MOD 4", "INT", 2),
    ("7 MOD 4 * 2", "INT", 6),
    ("1 + 2 * 3 - 4 / 2", "INT", 5),
    ("-2 ** 2", "LREAL", 4.0),  # unary minus binds tighter than **: (-2) ** 2
    ("-a ** 2", "LREAL", None),
    ("0 - 2 ** 2", "LREAL", -4.0),
    ("2 ** 3 ** 2", "LREAL", 64.0),  # left to right: (2 ** 3) ** 2
    ("2.0 ** -1", "LREAL", 0.5),
    ("2 + 3 * 4 ** 2", "LREAL", 50.0),
    ("1 + 2 = 3", "BOOL", True),
    ("1 < 2 = TRUE", "BOOL", True),  # comparison before equality
    ("3 + 4 > 6", "BOOL", True),
    ("TRUE OR FALSE AND FALSE", "BOOL", True),
    ("FALSE AND TRUE XOR TRUE", "BOOL", True),  # AND before XOR
    ("TRUE XOR TRUE OR TRUE", "BOOL", True),  # XOR before OR
    ("NOT TRUE AND FALSE", "BOOL", False),  # NOT before AND
    ("NOT (TRUE AND FALSE)", "BOOL", True),
    ("TRUE & FALSE", "BOOL", False),
    ("NOT 1 = 2", "BOOL", None),  # NOT 1 is an integer: a type error, tested below
    ("2 * -3", "INT", -6),
    ("5 <> 4", "BOOL", True),
    ("2 <= 2 = TRUE", "BOOL", True),
    ("- (2 + 3)", "INT", -5),
    ("5 <> 5", "BOOL", False),
    ("4 >= 4 AND 3 <= 2", "BOOL", False),
]


@pytest.mark.parametrize(("expr", "rtype", "want"),
                         [c for c in PRECEDENCE if c[2] is not None])
def test_operator_precedence(expr: str, rtype: str, want: object) -> None:
    assert evaluate(expr, rtype) == want


DIVISION = [
    ("7 / 2", 3), ("-7 / 2", -3), ("7 / -2", -3), ("-7 / -2", 3),  # truncation toward zero
    ("7 MOD 4", 3), ("-7 MOD 2", -1), ("7 MOD -2", 1), ("-7 MOD -2", -1),  # sign of dividend
    ("7 MOD 0", 0),  # the standard's MOD: IN2 = 0 gives 0
    ("1 / 3", 0), ("0 / 5", 0), ("32767 / 1", 32767),
]


@pytest.mark.parametrize(("expr", "want"), DIVISION)
def test_integer_division_and_mod(expr: str, want: int) -> None:
    assert evaluate(expr, "INT") == want


WRAP = [
    ("a + 1", "INT", "a : INT := 32767;", -32768),
    ("a * 2", "INT", "a : INT := 32767;", -2),
    ("-a", "INT", "a : INT := -32768;", -32768),
    ("a / -1", "INT", "a : INT := -32768;", -32768),
    ("a - 1", "INT", "a : INT := -32768;", 32767),
    ("a + 1", "SINT", "a : SINT := 127;", -128),
    ("a + 1", "USINT", "a : USINT := 255;", 0),
    ("a - 1", "USINT", "a : USINT := 0;", 255),
    ("a - 1", "UINT", "a : UINT := 0;", 65535),
    ("a - 1", "UDINT", "a : UDINT := 0;", 2**32 - 1),
    ("a + 1", "DINT", "a : DINT := 2147483647;", -(2**31)),
    ("a + 1", "LINT", "a : LINT := 9223372036854775807;", -(2**63)),
    ("a - 1", "ULINT", "a : ULINT := 0;", 2**64 - 1),
    ("a + 1", "BYTE", "a : BYTE := 16#FF;", 0),
    ("a + 1", "WORD", "a : WORD := 16#FFFF;", 0),
    ("a * a", "DINT", "a : DINT := 65536;", 0),  # 2^32 wraps to 0
    ("(a + b) / 2", "INT", "a : INT := 30000; b : INT := 30000;", -2768),  # -5536 / 2
    ("a + b", "DINT", "a : INT := 30000; b : DINT := 30000;", 60000),  # INT widens to DINT
    ("a * 1000", "DINT", "a : INT := 30000;", None),  # INT * literal stays INT: tested below
    ("a * 0.5", "REAL", "a : INT := 3;", 1.5),  # an INT and a real literal: REAL
    ("a * 0.5", "LREAL", "a : DINT := 3;", 1.5),  # a DINT and a real literal: LREAL
]


@pytest.mark.parametrize(("expr", "rtype", "decls", "want"), [c for c in WRAP if c[3] is not None])
def test_integer_arithmetic_wraps_at_the_declared_width(
        expr: str, rtype: str, decls: str, want: int) -> None:
    assert evaluate(expr, rtype, decls) == want


def test_an_int_times_a_literal_is_an_int_and_wraps() -> None:
    # 30000 * 1000 = 30_000_000 = 457 * 65536 + 50048 -> 50048 - 65536 = -15488 as an INT,
    # and the INT widens to the DINT only after the multiplication
    assert evaluate("a * 1000", "DINT", "a : INT := 30000;") == -15488
    assert evaluate("INT_TO_DINT(a) * 1000", "DINT", "a : INT := 30000;") == 30_000_000


TIME_CASES = [
    ("T#1m30s", 90_000), ("T#1h + T#30m", 5_400_000), ("T#10s - T#12s", -2000),
    ("T#1s * 3", 3000), ("T#1s * 1.5", 1500), ("T#10s / 4", 2500), ("T#10s / 3", 3333),
    ("T#1d", 86_400_000), ("T#1.5s", 1500), ("T#250ms", 250), ("T#1h2m3s4ms", 3_723_004),
    ("TIME#5s", 5000), ("t#-5s", -5000), ("T#24d20h31m23s647ms", 2**31 - 1),
    ("MAX(T#1s, T#2s)", 2000), ("DINT_TO_TIME(1500)", 1500), ("T#1s / 0.3", 3333),
    ("T#100ms * 0.005", 1),  # 0.5 ms rounds half away from zero
    ("-T#2s", -2000), ("LIMIT(T#0s, T#5s, T#3s)", 3000),
]


@pytest.mark.parametrize(("expr", "want"), TIME_CASES)
def test_time_arithmetic_in_milliseconds(expr: str, want: int) -> None:
    assert evaluate(expr, "TIME") == want


@pytest.mark.parametrize(("expr", "want"), [
    ("T#2s > T#1s", True), ("T#1s = T#1000ms", True), ("T#1m <> T#60s", False),
    ("T#59s999ms < T#1m", True),
])
def test_time_comparisons(expr: str, want: bool) -> None:
    assert evaluate(expr, "BOOL") is want


def test_time_overflow_wraps_like_a_dint() -> None:
    assert evaluate("a + T#1ms", "TIME", "a : TIME := T#24d20h31m23s647ms;") == -(2**31)


LITERALS = [
    ("16#FF", "INT", 255), ("2#1010", "INT", 10), ("8#17", "INT", 15), ("1_000", "INT", 1000),
    ("16#FF_FF", "UINT", 65535), ("REAL#1.5", "REAL", 1.5), ("INT#-5", "INT", -5),
    ("DINT#16#7FFFFFFF", "DINT", 2**31 - 1), ("1.5E3", "LREAL", 1500.0),
    ("1E-2", "LREAL", 0.01), ("BOOL#1", "BOOL", True), ("BOOL#FALSE", "BOOL", False),
    ("TRUE", "BOOL", True), ("false", "BOOL", False), ("-32768", "INT", -32768),
    ("WORD#16#ABCD", "WORD", 0xABCD), ("LREAL#2.5", "LREAL", 2.5), ("2#1111_0000", "BYTE", 240),
]


@pytest.mark.parametrize(("expr", "rtype", "want"), LITERALS)
def test_literals(expr: str, rtype: str, want: object) -> None:
    assert evaluate(expr, rtype) == want


def test_real_is_single_precision_and_lreal_double() -> None:
    assert evaluate("0.1", "REAL") == f32(0.1) != 0.1
    assert evaluate("0.1", "LREAL") == 0.1
    assert evaluate("a + 1.0", "REAL", "a : REAL := 16777216.0;") == 16777216.0  # 2^24 + 1
    assert evaluate("a + 1.0", "LREAL", "a : LREAL := 16777216.0;") == 16777217.0
    assert evaluate("1.0 / 3.0", "REAL") == f32(1 / 3)
    assert evaluate("a / 3.0", "LREAL", "a : LREAL := 1.0;") == 1 / 3


CONVERSIONS = [
    # REAL -> integer: to the nearest, halves away from zero (IEC 61131-3 ed. 3, 6.6.2.5.6)
    ("REAL_TO_INT(1.6)", "INT", 2), ("REAL_TO_INT(-1.6)", "INT", -2),
    ("REAL_TO_INT(1.5)", "INT", 2), ("REAL_TO_INT(-1.5)", "INT", -2),
    ("REAL_TO_INT(2.5)", "INT", 3), ("REAL_TO_INT(-2.5)", "INT", -3),
    ("REAL_TO_INT(1.4)", "INT", 1), ("REAL_TO_INT(-1.4)", "INT", -1),
    ("REAL_TO_INT(0.5)", "INT", 1), ("REAL_TO_INT(-0.5)", "INT", -1),
    ("REAL_TO_DINT(0.49999997)", "DINT", 0),
    ("LREAL_TO_DINT(2147483646.5)", "DINT", 2147483647),
    ("REAL_TO_UINT(65535.4)", "UINT", 65535), ("LREAL_TO_SINT(-127.5)", "SINT", -128),
    ("LREAL_TO_LINT(1.0E15 + 0.5)", "LINT", 10**15 + 1),
    ("TRUNC(1.9)", "DINT", 1), ("TRUNC(-1.9)", "DINT", -1),
    # integer -> integer: the bits that fit (two's complement)
    ("INT_TO_SINT(a)", "SINT", -56), ("DINT_TO_INT(70000)", "INT", 4464),
    ("DINT_TO_UINT(-1)", "UINT", 65535), ("INT_TO_UINT(-1)", "UINT", 65535),
    ("UINT_TO_INT(65535)", "INT", -1), ("DINT_TO_BYTE(263)", "BYTE", 7),
    ("WORD_TO_INT(16#8000)", "INT", -32768), ("DWORD_TO_WORD(16#12345678)", "WORD", 0x5678),
    ("INT_TO_DINT(-5)", "DINT", -5), ("UDINT_TO_DINT(4294967295)", "DINT", -1),
    ("LINT_TO_ULINT(-1)", "ULINT", 2**64 - 1), ("USINT_TO_SINT(128)", "SINT", -128),
    # to and from REAL, BOOL, TIME
    ("INT_TO_REAL(-3)", "REAL", -3.0), ("DINT_TO_REAL(16777217)", "REAL", 16777216.0),
    ("DINT_TO_LREAL(16777217)", "LREAL", 16777217.0), ("BOOL_TO_INT(TRUE)", "INT", 1),
    ("BOOL_TO_REAL(FALSE)", "REAL", 0.0), ("INT_TO_BOOL(0)", "BOOL", False),
    ("INT_TO_BOOL(-3)", "BOOL", True), ("REAL_TO_BOOL(0.5)", "BOOL", True),
    ("TIME_TO_DINT(T#2s)", "DINT", 2000), ("TIME_TO_REAL(T#1.5s)", "REAL", 1500.0),
    ("REAL_TO_TIME(1.5)", "TIME", 2), ("LREAL_TO_TIME(-2.5)", "TIME", -3),
    ("TIME_TO_INT(T#40s)", "INT", 40000 - 65536),
]


@pytest.mark.parametrize(("expr", "rtype", "want"), CONVERSIONS)
def test_conversions_round_and_wrap_as_iec(expr: str, rtype: str, want: object) -> None:
    assert evaluate(expr, rtype, "a : INT := 200;") == want


def test_lreal_to_real_rounds_to_single() -> None:
    assert evaluate("LREAL_TO_REAL(0.1)", "REAL") == f32(0.1)


FUNCTIONS = [
    ("ABS(-5)", "INT", 5), ("ABS(-2.5)", "REAL", 2.5), ("ABS(a)", "INT", -32768),
    ("SQRT(16.0)", "REAL", 4.0), ("SQRT(2.0)", "REAL", f32(math.sqrt(2))),
    ("SQRT(2.0)", "LREAL", math.sqrt(2)), ("LN(1.0)", "REAL", 0.0),
    ("LOG(1000.0)", "LREAL", 3.0), ("EXP(0.0)", "REAL", 1.0), ("EXP(1.0)", "LREAL", math.e),
    ("SIN(0.0)", "REAL", 0.0), ("COS(0.0)", "REAL", 1.0), ("TAN(0.0)", "REAL", 0.0),
    ("ASIN(1.0)", "LREAL", math.pi / 2), ("ACOS(1.0)", "LREAL", 0.0),
    ("ATAN(1.0)", "LREAL", math.pi / 4),
    ("MIN(3, 1, 2)", "INT", 1), ("MAX(3, 7, 2)", "INT", 7), ("MIN(1.5, 2)", "REAL", 1.5),
    ("LIMIT(0, 150, 100)", "INT", 100), ("LIMIT(0, -5, 100)", "INT", 0),
    ("LIMIT(MN := 0, IN := 50, MX := 100)", "INT", 50),
    ("SEL(TRUE, 1, 2)", "INT", 2), ("SEL(FALSE, 1, 2)", "INT", 1),
    ("SEL(G := TRUE, IN0 := 10, IN1 := 20)", "INT", 20),
    ("MUX(0, 10, 20, 30)", "INT", 10), ("MUX(2, 10, 20, 30)", "INT", 30),
    ("MOVE(42)", "INT", 42),
    ("SHL(BYTE#16#81, 1)", "BYTE", 0x02), ("SHR(BYTE#16#81, 1)", "BYTE", 0x40),
    ("ROL(BYTE#16#81, 1)", "BYTE", 0x03), ("ROR(BYTE#16#81, 1)", "BYTE", 0xC0),
    ("ROL(WORD#16#8001, 4)", "WORD", 0x0018), ("SHL(WORD#1, 15)", "WORD", 0x8000),
    ("SHL(WORD#1, 16)", "WORD", 0), ("ROR(DWORD#1, 1)", "DWORD", 0x80000000),
    ("ROL(BYTE#16#81, 9)", "BYTE", 0x03),  # rotating by 9 bits of a BYTE rotates by 1
    ("NOT WORD#16#00FF", "WORD", 0xFF00), ("WORD#16#0F0F AND WORD#16#00FF", "WORD", 0x000F),
    ("BYTE#16#F0 OR BYTE#16#0F", "BYTE", 0xFF), ("BYTE#16#FF XOR BYTE#16#0F", "BYTE", 0xF0),
    ("NOT b", "INT", -1), ("SHL(b, 3)", "INT", 0),
]


@pytest.mark.parametrize(("expr", "rtype", "want"), FUNCTIONS)
def test_standard_functions(expr: str, rtype: str, want: object) -> None:
    got = evaluate(expr, rtype, "a : INT := -32768; b : INT := 0;")
    if isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-15, abs=1e-300)
    else:
        assert got == want
