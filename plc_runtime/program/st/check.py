"""Pass 3: check a parsed file against the types, with a symbol table per POU.

``check(unit, filename)`` returns a ``symbols.Checked`` (the type of every expression, what
every name and call refers to) or raises ``StError`` listing every problem at once, each
as ``FILE:LINE:COL: what to fix``. Later errors that only follow from an earlier one are
not reported (an expression of unknown type checks as anything).
"""

from __future__ import annotations

from . import nodes as n
from .check_decl import _NotConst
from .check_expr import Expressions
from .errors import StError
from .fblib import LIBRARY
from .functions import is_function
from .sttypes import (
    BOOL,
    ELEMENTARY,
    EnumT,
    FbT,
    Ty,
    is_int,
)
from .symbols import Checked, PouInfo, VarSym

__all__ = ["check"]


def check(unit: n.Unit, filename: str = "<st>") -> Checked:
    return Checker(unit, filename).run()


class Checker(Expressions):
    """The passes in order: types, declarations of every POU (so that a POU may use one
    declared after it), then the bodies."""

    def run(self) -> Checked:
        for td in self.unit.types:
            key = td.name.upper()
            if key in self.type_decls or key in ELEMENTARY or key in LIBRARY:
                self.err(td.pos, f"type '{td.name}' is declared twice (or is a built-in name)")
                continue
            self.type_decls[key] = td
        for key in self.type_decls:
            self.user_type(key)
        for pou in self.unit.pous:
            key = pou.name.upper()
            if key in self.out.pous or key in self.type_decls or key in LIBRARY \
                    or is_function(key):
                self.err(pou.pos, f"'{pou.name}' is declared twice (or is a built-in name)")
                continue
            self.out.pous[key] = PouInfo(pou)
        for info in self.out.pous.values():
            self.declare(info)
        for info in self.out.pous.values():
            self.pou = info
            self.body(info.pou.body)
        if not self.unit.pous:
            self.err((1, 1), "the file declares no PROGRAM, FUNCTION_BLOCK or FUNCTION")
        if self.issues:
            raise StError(self.issues)
        return self.out

    # ------------------------------------------------------------- statements
    def body(self, stmts: tuple[n.Stmt, ...]) -> None:
        for s in stmts:
            self.stmt(s)

    def stmt(self, s: n.Stmt) -> None:
        if isinstance(s, n.Assign):
            target = self.check_target(s.target)
            value = self.expr(s.value)
            if target is not None and value is not None:
                self.assignable(value, target, s.value)
        elif isinstance(s, n.CallStmt):
            self.call(s.call, statement=True)
        elif isinstance(s, n.If):
            for cond, body in s.branches:
                self.condition(cond, "IF")
                self.body(body)
            if s.orelse is not None:
                self.body(s.orelse)
        elif isinstance(s, n.Case):
            self.case(s)
        elif isinstance(s, n.For):
            self.for_(s)
        elif isinstance(s, n.While | n.Repeat):
            self.loops += 1
            if isinstance(s, n.While):
                self.condition(s.cond, "WHILE")
            self.body(s.body)
            self.loops -= 1
            if isinstance(s, n.Repeat):
                self.condition(s.until, "UNTIL")
        elif isinstance(s, n.Jump) and s.kind in ("EXIT", "CONTINUE") and not self.loops:
            self.err(s.pos, f"{s.kind} outside a FOR, WHILE or REPEAT loop")

    def condition(self, e: n.Expr, what: str) -> None:
        t = self.expr(e)
        if t is not None and t != BOOL:
            self.err(e.pos, f"the condition of {what} must be BOOL, not {t}")

    def check_target(self, e: n.Expr) -> Ty | None:
        if isinstance(e, n.Name):
            t = self.expr(e)
            ref = self.out.refs.get(id(e))
            if isinstance(ref, VarSym):
                if ref.constant:
                    self.err(e.pos, f"'{ref.name}' is a CONSTANT; it cannot be assigned")
                    return None
                if ref.name.upper() in self.for_vars:
                    self.err(e.pos, f"'{ref.name}' is the control variable of a FOR loop; "
                                    "it cannot be assigned inside the loop")
                    return None
                if isinstance(ref.ty, FbT):
                    self.err(e.pos, f"'{ref.name}' is a function-block instance; "
                                    "it cannot be assigned")
                    return None
                return t
            if ref is not None:
                self.err(e.pos, f"'{e.id}' is an enumeration value, not a variable")
            return None
        if isinstance(e, n.Member):
            t = self.expr(e)
            base = self.out.types.get(id(e.base))
            if isinstance(base, FbT) and t is not None:
                if base.builtin:
                    pin = LIBRARY[base.name.upper()].pin(e.name)
                    if pin is not None and pin[2] == "out":
                        self.err(e.pos, f"'{pin[0]}' is an output of {base.name}; "
                                        "only the block writes it")
                        return None
                    if base.name in ("PIDCompact", "FuzzyPID"):
                        self.err(e.pos, f"give {base.name}'s inputs in its call: "
                                        f"{_root_name(e)}({e.name} := ...)")
                        return None
                else:
                    v = self.out.pous[base.name.upper()].vars[e.name.upper()]
                    if v.section == "VAR_OUTPUT":
                        self.err(e.pos, f"'{v.name}' is an output of {base.name}; "
                                        "only the block writes it")
                        return None
            root = e.base
            while isinstance(root, n.Member | n.Index):
                root = root.base
            if isinstance(root, n.Name):
                ref = self.out.refs.get(id(root))
                if isinstance(ref, VarSym) and ref.constant:
                    self.err(e.pos, f"'{ref.name}' is a CONSTANT; it cannot be assigned")
                    return None
            return t
        if isinstance(e, n.Index):
            return self.expr(e)
        self.err(e.pos, "this is not a variable; only variables can be assigned")
        return None

    def case(self, s: n.Case) -> None:
        t = self.expr(s.selector)
        if t is not None and not (is_int(t) or isinstance(t, EnumT)):
            self.err(s.selector.pos, f"CASE takes an integer or an enumeration, not {t}")
            t = None
        seen: list[tuple[int, int, n.Pos]] = []
        for labels, body in s.clauses:
            for lab in labels:
                lo = self.case_value(lab.lo, t)
                hi = lo if lab.hi is None else self.case_value(lab.hi, t)
                if lo is None or hi is None:
                    continue
                if lo > hi:
                    self.err(lab.pos, f"the range {lo}..{hi} is empty; write the low end first")
                    continue
                for a, b, pos in seen:
                    if lo <= b and a <= hi:
                        self.err(lab.pos, f"this label overlaps the label at line {pos[0]}")
                        break
                seen.append((lo, hi, lab.pos))
            self.body(body)
        if s.orelse is not None:
            self.body(s.orelse)

    def case_value(self, e: n.Literal | n.Name, sel: Ty | None) -> int | None:
        t = self.expr(e)
        if t is None or sel is None:
            return None
        if not self.assignable(t, sel, e):
            return None
        try:
            v = self.evaluate(e)
        except _NotConst:
            self.err(e.pos, "a CASE label must be a constant")
            return None
        return v if isinstance(v, int) else None

    def for_(self, s: n.For) -> None:
        t = self.check_target(s.var)
        ref = self.out.refs.get(id(s.var))
        if t is not None and not is_int(t):
            self.err(s.var.pos, f"the FOR control variable must be an integer, not {t}")
            t = None
        if isinstance(ref, VarSym) and ref.section in ("VAR_IN_OUT", "RESULT"):
            self.err(s.var.pos, "the FOR control variable must be a local variable")
        for part in (s.start, s.stop, s.step):
            if part is None:
                continue
            pt = self.expr(part)
            if pt is not None and t is not None:
                self.assignable(pt, t, part)
        if isinstance(s.step, n.Literal) and s.step.value == 0:
            self.err(s.step.pos, "FOR ... BY 0 never ends")
        self.loops += 1
        self.for_vars.append(s.var.id.upper())
        self.body(s.body)
        self.for_vars.pop()
        self.loops -= 1


def _root_name(e: n.Expr) -> str:
    while isinstance(e, n.Member | n.Index):
        e = e.base
    return e.id if isinstance(e, n.Name) else "instance"
