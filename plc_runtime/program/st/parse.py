"""Pass 1 and 2: Structured Text source -> lark parse tree -> the syntax tree of ``nodes``.

The grammar is ``st.lark`` beside this module (LALR, so a parse is linear in the source).
``parse(text, filename)`` returns a ``nodes.Unit`` or raises ``StError`` with every syntax
error (the first of each line) as ``FILE:LINE:COL: message``: after an error the parser
inserts a missing ';' or skips the token, and goes on. Pure: the caller reads the file.
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Any

from lark import Lark, Token, Transformer, Tree, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from ...image.iectypes import parse_time_literal
from . import nodes as n
from .errors import StError, StIssue

__all__ = ["parse"]

# what the parser expects, in words a controls engineer reads
_TOKEN_WORDS = {
    "IDENT": "a name", "SEMICOLON": "';'", "INTEGER": "a number", "LPAR": "'('",
    "RPAR": "')'", "COLON": "':'", "__ANON_0": "':='", "THEN": "THEN", "DO": "DO",
    "END_IF": "END_IF", "END_VAR": "END_VAR", "OF": "OF", "COMMA": "','",
}


# operators after a complete operand are always possible; listing them hides the point
_NOT_SHOWN = {"ADD_OP", "MUL_OP", "CMP_OP", "EQ_OP", "AND", "OR", "XOR", "POW", "LSQB", "DOT"}


_OPERAND = {"IDENT", "INTEGER", "BASED_INT", "REAL_LIT", "TIME_LIT", "TYPED_LIT", "ENUM_LIT",
            "TRUE", "FALSE", "LPAR", "UNARY_OP", "ADD_OP"}


@functools.cache
def _parser() -> Lark:
    grammar = resources.files(__package__).joinpath("st.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=True, maybe_placeholders=True)


MAX_SYNTAX_ERRORS = 20
# what recovery may insert before an offending token: a missing ';', ')', ']', operand,
# THEN, DO or OF (the commonest slips, in the order tried)
_MENDS = (("SEMICOLON", ";"), ("RPAR", ")"), ("RSQB", "]"), ("INTEGER", "0"),
          ("THEN", "THEN"), ("DO", "DO"), ("OF", "OF"))


def parse(text: str, filename: str = "<st>") -> n.Unit:
    issues: list[StIssue] = []

    def note(exc: UnexpectedInput) -> None:
        issue = _syntax_issue(exc, text, filename)
        if len(issues) < MAX_SYNTAX_ERRORS and all(i.line != issue.line for i in issues):
            issues.append(issue)  # one per line: the rest of a line follows from its first

    def recover(exc: UnexpectedInput) -> bool:
        """Note the error and go on: a missing ';' is inserted, anything else skipped, so
        that every syntax error of the file is reported at once."""
        note(exc)
        if not isinstance(exc, UnexpectedToken):
            return True
        if exc.token.type == "$END" or len(issues) >= MAX_SYNTAX_ERRORS:
            return False
        ip = exc.interactive_parser
        accepts = ip.accepts()
        for kind, value in _MENDS:  # the first token that lets the offending one follow
            if kind not in accepts:
                continue
            trial = ip.copy()
            try:
                trial.feed_token(Token(kind, value))
                trial.feed_token(exc.token)
            except UnexpectedInput:
                continue
            ip.feed_token(Token(kind, value))
            ip.feed_token(exc.token)
            return True
        return True  # skip the token

    try:
        tree = _parser().parse(text, on_error=recover)
    except UnexpectedInput as exc:
        note(exc)
    if issues:  # a tree mended by recovery is not checked: its type errors would be guesses
        raise StError(issues)
    builder = _Build(filename)
    unit = builder.transform(tree)
    if builder.issues:
        raise StError(builder.issues)
    assert isinstance(unit, n.Unit)
    return unit


def _syntax_issue(exc: UnexpectedInput, text: str, filename: str) -> StIssue:
    line, col = exc.line if exc.line > 0 else 1, exc.column if exc.column > 0 else 1
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        what = "the end of the file" if tok.type == "$END" else f"'{tok}'"
        history = getattr(exc, "token_history", None) or []
        prev = history[-1] if history else None
        if "SEMICOLON" in exc.expected and prev is not None and prev.end_line is not None \
                and prev.end_line < (tok.line or 0):
            # the commonest slip: a statement without its ';' (named where it is missing)
            return StIssue(filename, prev.end_line, (prev.end_column or 1),
                           f"syntax error: missing ';' after '{prev}' (the next statement "
                           f"starts at line {tok.line})")
        ip = getattr(exc, "interactive_parser", None)
        acceptable = ip.accepts() if ip is not None else exc.expected  # exact, not LALR's
        shown = set(acceptable) - _NOT_SHOWN
        operand = "INTEGER" in shown and "IDENT" in shown
        if operand:  # one phrase for the dozen tokens that can start an operand
            shown -= _OPERAND
        expected = sorted(_TOKEN_WORDS.get(e, e) for e in shown if not e.startswith("__"))
        if operand:
            expected.insert(0, "a value (a name, a number, a literal or '(')")
        if "';'" in expected:  # the commonest slip first
            expected.remove("';'")
            expected.insert(0, "';'")
        hint = f"; expected {', '.join(expected[:8])}" if expected else ""
        if tok.type == "$END":
            line, col = _end_pos(text)
        return StIssue(filename, line, col, f"syntax error: unexpected {what}{hint}")
    if isinstance(exc, UnexpectedCharacters):
        at = exc.pos_in_stream or 0
        ch = text[at] if at < len(text) else "?"
        return StIssue(filename, line, col, f"syntax error: unexpected character '{ch}'")
    if isinstance(exc, UnexpectedEOF):
        line, col = _end_pos(text)
        return StIssue(filename, line, col, "syntax error: the file ends inside a declaration")
    return StIssue(filename, line, col, f"syntax error: {exc}")


def _end_pos(text: str) -> tuple[int, int]:
    lines = text.rstrip().splitlines() or [""]
    return len(lines), len(lines[-1]) + 1


def _pos(x: Any) -> n.Pos:
    if isinstance(x, Token):
        return (x.line or 1, x.column or 1)
    meta = getattr(x, "meta", x)
    return (getattr(meta, "line", 1), getattr(meta, "column", 1))


def _int_text(text: str) -> int:
    t = text.replace("_", "")
    base, sep, digits = t.partition("#")
    return int(digits, int(base)) if sep else int(t)


@v_args(meta=True)
class _Build(Transformer[Token, Any]):
    """lark tree -> nodes; a literal that does not make sense is reported, not raised."""

    def __init__(self, filename: str) -> None:
        super().__init__()
        self.filename = filename
        self.issues: list[StIssue] = []

    def _err(self, pos: n.Pos, msg: str) -> None:
        self.issues.append(StIssue(self.filename, pos[0], pos[1], msg))

    # ------------------------------------------------------------- file and types
    def start(self, meta: Any, items: list[Any]) -> n.Unit:
        types: list[n.TypeDecl] = []
        pous: list[n.Pou] = []
        for it in items:
            if isinstance(it, list):
                types += it
            else:
                pous.append(it)
        return n.Unit(tuple(types), tuple(pous))

    def data_type_decl(self, meta: Any, items: list[Any]) -> list[Any]:
        return items

    def struct_type_decl(self, meta: Any, items: list[Any]) -> n.StructDecl:
        return n.StructDecl(_pos(meta), str(items[0]), tuple(items[1:]))

    def struct_elem(self, meta: Any, items: list[Any]) -> n.VarDecl:
        name, typ, init = items
        return n.VarDecl(_pos(meta), ((str(name), _pos(name)),), typ, init)

    def enum_type_decl(self, meta: Any, items: list[Any]) -> n.EnumDecl:
        default = items[-1]
        return n.EnumDecl(_pos(meta), str(items[0]), tuple(items[1:-1]),
                          None if default is None else str(default))

    def enum_value(self, meta: Any, items: list[Any]) -> tuple[str, int | None, n.Pos]:
        return (str(items[0]), items[1], _pos(items[0]))

    def signed_int(self, meta: Any, items: list[Any]) -> int:
        sign, digits = (items if len(items) == 2 else (None, items[0]))
        v = _int_text(str(digits))
        return -v if sign == "-" else v

    def elem_or_named(self, meta: Any, items: list[Any]) -> n.NamedType:
        return n.NamedType(_pos(meta), str(items[0]))

    def array_type(self, meta: Any, items: list[Any]) -> n.ArrayType:
        return n.ArrayType(_pos(meta), tuple(items[:-1]), items[-1])

    def subrange(self, meta: Any, items: list[Any]) -> tuple[n.Expr, n.Expr]:
        return (items[0], items[1])

    # ------------------------------------------------------------- POUs
    def pou_decl(self, meta: Any, items: list[Any]) -> n.Pou:
        pou: n.Pou = items[0]
        return pou

    def _pou(self, kind: str, meta: Any, name: Token, ret: Any, rest: list[Any]) -> n.Pou:
        sections = tuple(r for r in rest[:-1])
        return n.Pou(_pos(meta), kind, str(name), ret, sections, rest[-1])

    def program_decl(self, meta: Any, items: list[Any]) -> n.Pou:
        return self._pou("PROGRAM", meta, items[0], None, items[1:])

    def fb_decl(self, meta: Any, items: list[Any]) -> n.Pou:
        return self._pou("FUNCTION_BLOCK", meta, items[0], None, items[1:])

    def function_decl(self, meta: Any, items: list[Any]) -> n.Pou:
        return self._pou("FUNCTION", meta, items[0], items[1], items[2:])

    def body(self, meta: Any, items: list[Any]) -> tuple[n.Stmt, ...]:
        return tuple(i for i in items if i is not None)

    def var_section(self, meta: Any, items: list[Any]) -> n.VarSection:
        kind = str(items[0]).upper()
        quals = [str(q).upper() for q in items[1:] if isinstance(q, Token)]
        decls = tuple(i for i in items[1:] if isinstance(i, n.VarDecl))
        return n.VarSection(_pos(meta), kind, "CONSTANT" in quals, "RETAIN" in quals, decls)

    def var_qualifier(self, meta: Any, items: list[Any]) -> Token:
        tok: Token = items[0]
        return tok

    def var_decl(self, meta: Any, items: list[Any]) -> n.VarDecl:
        names = tuple((str(t), _pos(t)) for t in items[:-2])
        return n.VarDecl(_pos(meta), names, items[-2], items[-1])

    def array_init(self, meta: Any, items: list[Any]) -> n.ArrayInit:
        out: list[tuple[int, Any]] = []
        for it in items:
            out.append(it if isinstance(it, tuple) else (1, it))
        return n.ArrayInit(_pos(meta), tuple(out))

    def repeat_init(self, meta: Any, items: list[Any]) -> tuple[int, Any]:
        return (_int_text(str(items[0])), items[1])

    def struct_init(self, meta: Any, items: list[Any]) -> n.StructInit:
        return n.StructInit(_pos(meta), tuple(items))

    def field_init(self, meta: Any, items: list[Any]) -> tuple[str, Any, n.Pos]:
        return (str(items[0]), items[1], _pos(items[0]))

    # ------------------------------------------------------------- statements
    def assignment(self, meta: Any, items: list[Any]) -> n.Assign:
        return n.Assign(_pos(meta), items[0], items[1])

    def call_statement(self, meta: Any, items: list[Any]) -> n.CallStmt:
        return n.CallStmt(_pos(meta), items[0])

    def empty_stmt(self, meta: Any, items: list[Any]) -> None:
        return None

    def exit_stmt(self, meta: Any, items: list[Any]) -> n.Jump:
        return n.Jump(_pos(meta), "EXIT")

    def continue_stmt(self, meta: Any, items: list[Any]) -> n.Jump:
        return n.Jump(_pos(meta), "CONTINUE")

    def return_stmt(self, meta: Any, items: list[Any]) -> n.Jump:
        return n.Jump(_pos(meta), "RETURN")

    def if_stmt(self, meta: Any, items: list[Any]) -> n.If:
        branches = [(items[0], items[1])] + [b for b in items[2:-1]]
        return n.If(_pos(meta), tuple(branches), items[-1])

    def elsif_part(self, meta: Any, items: list[Any]) -> tuple[n.Expr, tuple[n.Stmt, ...]]:
        return (items[0], items[1])

    def else_part(self, meta: Any, items: list[Any]) -> tuple[n.Stmt, ...]:
        body: tuple[n.Stmt, ...] = items[0]
        return body

    def case_stmt(self, meta: Any, items: list[Any]) -> n.Case:
        return n.Case(_pos(meta), items[0], tuple(items[1:-1]), items[-1])

    def case_element(self, meta: Any, items: list[Any]) -> tuple[Any, ...]:
        return (tuple(items[:-1]), items[-1])

    def case_label(self, meta: Any, items: list[Any]) -> n.CaseLabel:
        return n.CaseLabel(_pos(meta), items[0], items[1])

    def constant_value(self, meta: Any, items: list[Any]) -> n.Literal | n.Name:
        if len(items) == 2:  # a sign
            lit = self._literal(items[1])
            if isinstance(lit.value, int | float) and not isinstance(lit.value, bool):
                v = -lit.value if str(items[0]) == "-" else lit.value
                return n.Literal(_pos(items[0]), lit.kind, v, lit.type_name)
            return lit
        tok = items[0]
        if tok.type == "LABEL_IDENT":
            return n.Name(_pos(tok), str(tok))
        return self._literal(tok)

    def for_stmt(self, meta: Any, items: list[Any]) -> n.For:
        var, start, stop, step, body = items
        return n.For(_pos(meta), n.Name(_pos(var), str(var)), start, stop, step, body)

    def while_stmt(self, meta: Any, items: list[Any]) -> n.While:
        return n.While(_pos(meta), items[0], items[1])

    def repeat_stmt(self, meta: Any, items: list[Any]) -> n.Repeat:
        return n.Repeat(_pos(meta), items[0], items[1])

    # ------------------------------------------------------------- expressions
    def binary(self, meta: Any, items: list[Any]) -> n.Binary:
        left, op, right = items
        o = str(op).upper()
        return n.Binary(_pos(op), "AND" if o == "&" else o, left, right)

    def unary(self, meta: Any, items: list[Any]) -> n.Expr:
        op, operand = items
        o = str(op).upper()
        if o == "-" and isinstance(operand, n.Literal) and operand.kind in ("int", "real") \
                and operand.type_name is None and _pos(op)[0] == operand.pos[0]:
            # -5 is one literal (so INT#-32768 and -32768 fit an INT)
            return n.Literal(_pos(op), operand.kind, -operand.value, None)  # type: ignore[operator]
        return n.Unary(_pos(op), o, operand)

    def call(self, meta: Any, items: list[Any]) -> n.Call:
        args = tuple(a for a in items[1:] if a is not None)
        return n.Call(_pos(items[0]), str(items[0]), args)

    def positional_arg(self, meta: Any, items: list[Any]) -> n.Arg:
        return n.Arg(_pos(meta), None, items[0])

    def input_arg(self, meta: Any, items: list[Any]) -> n.Arg:
        return n.Arg(_pos(items[0]), str(items[0]), items[1])

    def output_arg(self, meta: Any, items: list[Any]) -> n.Arg:
        return n.Arg(_pos(items[0]), str(items[0]), items[2], out=True)

    def variable(self, meta: Any, items: list[Any]) -> n.Expr:
        expr: n.Expr = n.Name(_pos(items[0]), str(items[0]))
        for part in items[1:]:
            kind, pos, payload = part
            expr = n.Member(pos, expr, payload) if kind == "member" else n.Index(pos, expr, payload)
        return expr

    def member(self, meta: Any, items: list[Any]) -> tuple[str, n.Pos, str]:
        return ("member", _pos(items[0]), str(items[0]))

    def index(self, meta: Any, items: list[Any]) -> tuple[str, n.Pos, tuple[Any, ...]]:
        return ("index", _pos(meta), tuple(items))

    def literal(self, meta: Any, items: list[Any]) -> n.Literal:
        return self._literal(items[0])

    def _literal(self, tok: Token) -> n.Literal:
        pos, text, kind = _pos(tok), str(tok), tok.type
        try:
            if kind in ("INTEGER", "BASED_INT"):
                return n.Literal(pos, "int", _int_text(text))
            if kind == "REAL_LIT":
                return n.Literal(pos, "real", float(text.replace("_", "")))
            if kind in ("TRUE", "FALSE"):
                return n.Literal(pos, "bool", kind == "TRUE")
            if kind == "TIME_LIT":
                return n.Literal(pos, "time", parse_time_literal(text.replace("_", "")))
            if kind == "ENUM_LIT":
                tname, _, member = text.partition("#")
                if tname.upper() == "BOOL":
                    return self._typed("BOOL", member, pos)
                return n.Literal(pos, "enum", member, tname)
            if kind == "TYPED_LIT":
                tname, _, rest = text.partition("#")
                return self._typed(tname.upper(), rest, pos)
        except ValueError as exc:
            self._err(pos, f"'{text}' is not a valid literal: {exc}")
            return n.Literal(pos, "int", 0)
        raise AssertionError(kind)  # pragma: no cover - the grammar has no other literal

    def _typed(self, tname: str, rest: str, pos: n.Pos) -> n.Literal:
        if tname == "BOOL":
            up = rest.upper()
            if up in ("TRUE", "1"):
                return n.Literal(pos, "bool", True, "BOOL")
            if up in ("FALSE", "0"):
                return n.Literal(pos, "bool", False, "BOOL")
            raise ValueError("BOOL# takes TRUE, FALSE, 0 or 1")
        sign = -1 if rest.startswith("-") else 1
        body = rest.lstrip("+-")
        if tname in ("REAL", "LREAL"):
            v = float(_int_text(body)) if "#" in body else float(body.replace("_", ""))
            return n.Literal(pos, "real", sign * v, tname)
        if "." in body or ("e" in body.lower() and "#" not in body):
            raise ValueError(f"{tname} takes an integer")
        return n.Literal(pos, "int", sign * _int_text(body), tname)

    def __default__(self, data: Any, children: list[Any], meta: Any) -> Any:
        return Tree(data, children, meta)  # pragma: no cover - every rule has a method
