"""The checker's declarations pass: TYPE declarations, the variables of each POU, their
initial values folded to Python values, and constant expressions (array bounds, CASE
labels). ``check_expr`` adds expressions and calls on top, ``check`` the statements."""

from __future__ import annotations

import difflib
import struct
from collections.abc import Iterable
from typing import Any

from . import nodes as n
from .errors import StIssue
from .fblib import LIBRARY
from .sttypes import (
    ELEMENTARY,
    REAL,
    ArrayT,
    Elem,
    EnumT,
    FbT,
    StructT,
    Ty,
    int_range,
    is_int,
    is_literal,
    is_real,
)
from .symbols import SECTIONS, Checked, PouInfo, VarSym

_F32 = struct.Struct("<f")


def _hint(word: str, choices: Iterable[str]) -> str:
    near = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{near[0]}'?" if near else ""


class Declarations:
    """State shared by the checker's passes, and the declarations pass itself."""

    def __init__(self, unit: n.Unit, filename: str) -> None:
        self.unit = unit
        self.file = filename
        self.issues: list[StIssue] = []
        self.out = Checked(unit, filename, {})
        self.type_decls: dict[str, n.TypeDecl] = {}
        self.resolving: set[str] = set()
        self.pou: PouInfo | None = None
        self.loops = 0
        self.for_vars: list[str] = []

    def err(self, pos: n.Pos, msg: str) -> None:
        self.issues.append(StIssue(self.file, pos[0], pos[1], msg))

    # implemented by the expression pass (check_expr.Expressions)
    def expr(self, e: n.Expr) -> Ty | None:
        raise NotImplementedError

    def assignable(self, src: Ty, dst: Ty, e: n.Expr | None, pos: n.Pos | None = None) -> bool:
        raise NotImplementedError

    def member_type(self, ty: Ty, name: str, pos: n.Pos, init_of: bool = False
                    ) -> tuple[str, Ty] | None:
        raise NotImplementedError

    # implemented by the statement pass (check.Checker)
    def check_target(self, e: n.Expr) -> Ty | None:
        raise NotImplementedError

    # ------------------------------------------------------------- types
    def user_type(self, key: str) -> Ty | None:
        if key in self.out.user_types:
            return self.out.user_types[key]
        td = self.type_decls[key]
        if key in self.resolving:
            self.err(td.pos, f"type '{td.name}' contains itself")
            return None
        self.resolving.add(key)
        ty: Ty | None
        if isinstance(td, n.EnumDecl):
            members: list[tuple[str, int]] = []
            nxt = 0
            for name, value, pos in td.values:
                if any(m.upper() == name.upper() for m, _ in members):
                    self.err(pos, f"'{name}' is listed twice in enumeration '{td.name}'")
                v = nxt if value is None else value
                members.append((name, v))
                nxt = v + 1
            default = members[0][1] if members else 0
            if td.default is not None:
                hit = [v for m, v in members if m.upper() == td.default.upper()]
                if not hit:
                    self.err(td.pos, f"the initial value '{td.default}' is not a member "
                                     f"of '{td.name}'")
                default = hit[0] if hit else default
            ty = EnumT(td.name, tuple(members), default)
        else:
            fields: list[tuple[str, Ty]] = []
            for decl in td.fields:
                ft = self.resolve(decl.type)
                if ft is not None and _has_fb(ft):
                    self.err(decl.type.pos, "a STRUCT cannot hold a function-block instance; "
                                            "declare the instance in the POU")
                    ft = None
                for fname, fpos in decl.names:
                    if any(f.upper() == fname.upper() for f, _ in fields):
                        self.err(fpos, f"field '{fname}' is declared twice in '{td.name}'")
                    if ft is not None:
                        fields.append((fname, ft))
            ty = StructT(td.name, tuple(fields))
        self.resolving.discard(key)
        self.out.user_types[key] = ty
        # field initial values are checked once the type exists (they may be enum members)
        if isinstance(td, n.StructDecl):
            for decl in td.fields:
                ft = self.resolve(decl.type)
                if decl.init is not None and ft is not None:
                    self.fold_init(decl.init, ft)
        return ty

    def resolve(self, ref: n.TypeRef) -> Ty | None:
        if isinstance(ref, n.NamedType):
            key = ref.name.upper()
            if key in ELEMENTARY:
                return Elem(key)
            if key in self.type_decls:
                return self.user_type(key)
            if key in LIBRARY:
                return FbT(LIBRARY[key].name, True)
            pou = self.out.pous.get(key)
            if pou is not None and pou.kind == "FUNCTION_BLOCK":
                return FbT(pou.name, False)
            if pou is not None:
                self.err(ref.pos, f"'{ref.name}' is a {pou.kind}, not a type")
                return None
            choices = [*ELEMENTARY, *self.type_decls, *(s.name for s in LIBRARY.values())]
            self.err(ref.pos, f"unknown type '{ref.name}'{_hint(key, choices)}")
            return None
        elem = self.resolve(ref.elem)
        dims = []
        for lo_e, hi_e in ref.ranges:
            lo, hi = self.const_int(lo_e), self.const_int(hi_e)
            if lo is None or hi is None:
                return None
            if lo > hi:
                self.err(lo_e.pos, f"array bounds {lo}..{hi}: the lower bound is above the upper")
                return None
            dims.append((lo, hi))
        if elem is None:
            return None
        return ArrayT(tuple(dims), elem)

    # ------------------------------------------------------------- declarations
    def declare(self, info: PouInfo) -> None:
        pou = info.pou
        self.pou = info
        if pou.kind == "FUNCTION":
            assert pou.return_type is not None
            info.ret = self.resolve(pou.return_type)
        for sec in pou.sections:
            kind = sec.kind
            if kind not in SECTIONS:
                self.err(sec.pos, f"{kind} is not supported; declare the variable in the "
                                  "PROGRAM and pin it to a tag")
                continue
            if pou.kind == "FUNCTION" and kind in ("VAR_OUTPUT", "VAR_IN_OUT"):
                self.err(sec.pos, f"{kind} in a FUNCTION is not supported; return a value, "
                                  "or make it a FUNCTION_BLOCK")
                continue
            if sec.retain and (kind in ("VAR_TEMP", "VAR_IN_OUT") or pou.kind == "FUNCTION"):
                self.err(sec.pos, f"{kind} cannot be RETAIN")
            for decl in sec.decls:
                ty = self.resolve(decl.type)
                if isinstance(ty, ArrayT) and _has_fb(ty):
                    self.err(decl.type.pos, "arrays of function blocks are not supported; "
                                            "declare one instance per element")
                    ty = None
                if ty is not None and pou.kind == "FUNCTION" and _has_fb(ty):
                    self.err(decl.type.pos, "a FUNCTION keeps no state between calls, so it "
                                            "cannot hold a function-block instance")
                    ty = None
                if ty is not None and isinstance(ty, FbT) and kind != "VAR":
                    self.err(decl.type.pos, f"a function-block instance belongs in VAR, "
                                            f"not {kind}")
                    ty = None
                init = None
                if decl.init is not None and ty is not None:
                    init = self.fold_init(decl.init, ty)
                elif sec.constant and ty is not None:
                    self.err(decl.pos, "a VAR CONSTANT needs an initial value (:= ...)")
                for name, pos in decl.names:
                    key = name.upper()
                    if key in info.vars or (pou.kind == "FUNCTION" and key == pou.name.upper()):
                        self.err(pos, f"variable '{name}' is declared twice in {pou.name}")
                        continue
                    if ty is not None:
                        info.vars[key] = VarSym(name, ty, kind, sec.constant, sec.retain,
                                                init, pos)
        self.pou = None

    def fold_init(self, init: n.Init, ty: Ty) -> Any:
        """The initial value as a Python value (lists for arrays, dicts for structs and
        block parameters), or None after an error."""
        if isinstance(ty, ArrayT):
            if not isinstance(init, n.ArrayInit):
                self.err(init.pos, f"an {ty} is initialised with [v1, v2, n(v), ...]")
                return None
            size = 1
            for lo, hi in ty.dims:
                size *= hi - lo + 1
            flat: list[Any] = []
            for count, item in init.items:
                v = None if item is None else self.fold_init(item, ty.elem)
                flat += [v] * count
            if len(flat) > size:
                self.err(init.pos, f"{len(flat)} initial values for an array of {size}")
                return None
            return flat
        if isinstance(ty, StructT | FbT):
            if not isinstance(init, n.StructInit):
                self.err(init.pos, f"a {ty} is initialised with (name := value, ...)")
                return None
            out: dict[str, Any] = {}
            for fname, value, fpos in init.fields:
                ft = self.member_type(ty, fname, fpos, init_of=True)
                if ft is None:
                    continue
                out[fname if not isinstance(ty, StructT) else (ty.field(fname) or (fname,))[0]] \
                    = self.fold_init(value, ft[1])
            return out
        if isinstance(init, n.ArrayInit | n.StructInit):
            self.err(init.pos, f"a {ty} is initialised with a single value")
            return None
        return self.const_value(init, ty)

    def const_value(self, e: n.Expr, ty: Ty) -> Any:
        src = self.expr(e)
        if src is None:
            return None
        if not self.assignable(src, ty, e):
            return None
        try:
            v = self.evaluate(e)
        except _NotConst as exc:
            self.err(exc.pos, "an initial value must be a constant expression")
            return None
        return self.convert_const(v, ty, e.pos)

    def convert_const(self, v: Any, ty: Ty, pos: n.Pos) -> Any:
        if is_real(ty):
            v = float(v)
            if ty == REAL:
                try:
                    v = _F32.unpack(_F32.pack(v))[0]
                except OverflowError:
                    self.err(pos, f"{v} does not fit in a REAL")
                    return None
            return v
        rng = int_range(ty)
        if rng is not None and isinstance(v, int) and not isinstance(v, bool) \
                and not rng[0] <= v <= rng[1]:
            self.err(pos, f"{v} does not fit in {ty} ({rng[0]}..{rng[1]})")
            return None
        return v

    def const_int(self, e: n.Expr) -> int | None:
        t = self.expr(e)
        if t is not None and not is_int(t):
            self.err(e.pos, f"an array bound must be an integer, not {t}")
            return None
        try:
            v = self.evaluate(e)
        except _NotConst as exc:
            self.err(exc.pos, "an array bound must be a constant")
            return None
        return v if isinstance(v, int) else None

    def evaluate(self, e: n.Expr) -> Any:
        """Fold a constant expression (literals, constants, enum members, operators)."""
        if isinstance(e, n.Literal):
            if e.kind == "enum":
                ref = self.out.refs.get(id(e))
                if ref is None:
                    raise _NotConst(e.pos)
                return ref
            return e.value
        if isinstance(e, n.Name):
            ref = self.out.refs.get(id(e))
            if isinstance(ref, VarSym) and ref.constant and ref.init is not None:
                return ref.init
            if isinstance(ref, int) and not isinstance(ref, bool):
                return ref
            raise _NotConst(e.pos)
        if isinstance(e, n.Unary):
            v = self.evaluate(e.operand)
            return (not v if isinstance(v, bool) else ~v) if e.op == "NOT" else -v
        if isinstance(e, n.Binary) and e.op in ("+", "-", "*", "/", "MOD"):
            a, b = self.evaluate(e.left), self.evaluate(e.right)
            if e.op == "+":
                return a + b
            if e.op == "-":
                return a - b
            if e.op == "*":
                return a * b
            if b == 0 and e.op == "MOD":
                return 0  # the standard's MOD
            if b == 0:
                self.err(e.pos, "division by zero in a constant")
                raise _NotConst(e.pos)
            if e.op == "/":
                return a / b if isinstance(a, float) or isinstance(b, float) \
                    else (abs(a) // abs(b)) * (1 if (a >= 0) == (b >= 0) else -1)
            return a - b * int(a / b)
        raise _NotConst(e.pos)


class _NotConst(Exception):
    def __init__(self, pos: n.Pos) -> None:
        self.pos = pos


def _has_fb(t: Ty) -> bool:
    if isinstance(t, FbT):
        return True
    if isinstance(t, ArrayT):
        return _has_fb(t.elem)
    if isinstance(t, StructT):
        return any(_has_fb(f) for _, f in t.fields)
    return False


def _convert_hint(a: Ty, b: Ty) -> str:
    if isinstance(a, Elem) and isinstance(b, Elem) and not is_literal(a) and not is_literal(b):
        return f"; convert with {a.name}_TO_{b.name}"
    return ""
