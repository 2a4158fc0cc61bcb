"""Passes 1 and 2 alone: the grammar reads the standard's syntax, and the syntax tree keeps
every node's position (line, column) in the source."""

from __future__ import annotations

from plc_runtime.program.st import nodes as n
from plc_runtime.program.st.parse import _parser, parse

SRC = """\
TYPE Mode : (Off, Auto := 3); END_TYPE
(* a comment (* is not nested *)
FUNCTION_BLOCK Fb
VAR_INPUT x : INT := 2; END_VAR
END_FUNCTION_BLOCK
program Lower  // keywords are case-insensitive
var retain k : DINT; end_var
VAR a, b : ARRAY[1..2, 0..3] OF REAL; END_VAR
  k := -k + 16#10 * 2;
  if k > 0 then k := 0; end_if
END_PROGRAM
"""


def test_the_grammar_parses_the_standards_syntax() -> None:
    tree = _parser().parse(SRC)
    kinds = [t.data for t in tree.iter_subtrees_topdown()]
    assert "data_type_decl" in kinds and "fb_decl" in kinds and "program_decl" in kinds
    assert kinds.count("var_section") == 3


def test_the_syntax_tree_keeps_positions() -> None:
    unit = parse(SRC, "x.st")
    (mode,) = unit.types
    assert isinstance(mode, n.EnumDecl) and mode.pos == (1, 6)
    assert mode.values == (("Off", None, (1, 14)), ("Auto", 3, (1, 19)))
    fb, prog = unit.pous
    assert (fb.kind, fb.name, fb.pos) == ("FUNCTION_BLOCK", "Fb", (3, 1))
    decl = fb.sections[0].decls[0]
    assert decl.names == (("x", (4, 11)),)
    assert isinstance(decl.init, n.Literal) and decl.init.pos == (4, 22)
    assert (prog.kind, prog.name) == ("PROGRAM", "Lower")
    retain, arrays = prog.sections
    assert (retain.kind, retain.retain, retain.constant) == ("VAR", True, False)
    assert [name for name, _ in arrays.decls[0].names] == ["a", "b"]
    assert isinstance(arrays.decls[0].type, n.ArrayType)
    assign, if_ = prog.body
    assert isinstance(assign, n.Assign) and assign.pos == (9, 3)
    # -k + 16#10 * 2: the multiplication binds tighter, unary minus tightest
    add = assign.value
    assert isinstance(add, n.Binary) and add.op == "+" and add.pos == (9, 11)
    assert isinstance(add.left, n.Unary) and add.left.pos == (9, 8)
    mul = add.right
    assert isinstance(mul, n.Binary) and mul.op == "*"
    assert isinstance(mul.left, n.Literal) and mul.left.value == 16 and mul.left.pos == (9, 13)
    assert isinstance(if_, n.If) and if_.pos == (10, 3)
    (cond, body), = if_.branches
    assert isinstance(cond, n.Binary) and cond.op == ">" and body[0].pos == (10, 17)


def test_literals_become_values() -> None:
    unit = parse("PROGRAM p VAR a : TIME := T#1h1ms; b : WORD := WORD#2#1010; c : LREAL "
                 ":= 1.5E-3; d : INT := -5; END_VAR END_PROGRAM")
    inits = [d.init for d in unit.pous[0].sections[0].decls]
    assert [(i.kind, i.value, i.type_name) for i in inits if isinstance(i, n.Literal)] == [
        ("time", 3_600_001, None), ("int", 10, "WORD"), ("real", 0.0015, None),
        ("int", -5, None)]
