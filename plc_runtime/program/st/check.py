"""Pass 3: check a parsed file against the types, with a symbol table per POU.

``check(unit, filename)`` returns a ``symbols.Checked`` (the type of every expression, what
every name and call refers to) or raises ``StError`` listing every problem at once, each
as ``FILE:LINE:COL: what to fix``. Later errors that only follow from an earlier one are
not reported (an expression of unknown type checks as anything).
"""

from __future__ import annotations

import difflib
import struct
from collections.abc import Iterable
from typing import Any

from . import nodes as n
from .errors import StError, StIssue
from .fblib import LIBRARY, FbSig
from .functions import FORMALS, VARIADIC, is_function, type_call
from .sttypes import (
    ANY_INT,
    ANY_REAL,
    BOOL,
    ELEMENTARY,
    LREAL,
    REAL,
    TIME,
    ArrayT,
    Elem,
    EnumT,
    FbT,
    StructT,
    Ty,
    common,
    int_range,
    is_bits,
    is_int,
    is_literal,
    is_num,
    is_real,
    real_of,
    widens,
)
from .symbols import SECTIONS, Checked, FbCall, FuncCall, PouInfo, VarSym

__all__ = ["check"]
_F32 = struct.Struct("<f")


def check(unit: n.Unit, filename: str = "<st>") -> Checked:
    return Checker(unit, filename).run()


def _hint(word: str, choices: Iterable[str]) -> str:
    near = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean '{near[0]}'?" if near else ""


class Checker:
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

    # ------------------------------------------------------------- names and members
    def lookup(self, name: str, pos: n.Pos) -> VarSym | int | None:
        info = self.pou
        assert info is not None
        key = name.upper()
        if key in info.vars:
            return info.vars[key]
        if info.kind == "FUNCTION" and key == info.name.upper() and info.ret is not None:
            return VarSym(info.name, info.ret, "RESULT", False, False, None, info.pou.pos)
        hits = [(t, v) for t in self.out.user_types.values() if isinstance(t, EnumT)
                for m, v in t.members if m.upper() == key]
        if len(hits) == 1:
            return hits[0][1]
        if len(hits) > 1:
            self.err(pos, f"'{name}' is a member of several enumerations; write Type#{name}")
            return None
        known = [v.name for v in info.vars.values()]
        self.err(pos, f"unknown variable '{name}'{_hint(name, known)}")
        return None

    def member_type(self, ty: Ty, name: str, pos: n.Pos, init_of: bool = False
                    ) -> tuple[str, Ty] | None:
        if isinstance(ty, StructT):
            f = ty.field(name)
            if f is None:
                self.err(pos, f"'{ty.name}' has no field '{name}'"
                              f"{_hint(name, [x for x, _ in ty.fields])}")
            return f
        if isinstance(ty, FbT) and ty.builtin:
            sig = LIBRARY[ty.name.upper()]
            if init_of:
                for p, t in sig.params.items():
                    if p.upper() == name.upper():
                        return p, t
                self.err(pos, f"{sig.name} has no parameter '{name}'"
                              f"{_hint(name, list(sig.params))}")
                return None
            pin = sig.pin(name)
            if pin is None:
                self.err(pos, f"{sig.name} has no pin '{name}'"
                              f"{_hint(name, [*sig.inputs, *sig.outputs])}")
                return None
            return pin[0], pin[1]
        if isinstance(ty, FbT):
            fb = self.out.pous[ty.name.upper()]
            v = fb.vars.get(name.upper())
            ok = ("VAR_INPUT", "VAR_OUTPUT", "VAR_IN_OUT") + (("VAR",) if init_of else ())
            if v is None or v.section not in ok:
                self.err(pos, f"'{ty.name}' has no input or output '{name}'"
                              f"{_hint(name, [x.name for x in fb.section(*ok)])}")
                return None
            return v.name, v.ty
        self.err(pos, f"'{ty}' has no members (it is not a STRUCT or a function block)")
        return None

    # ------------------------------------------------------------- expressions
    def expr(self, e: n.Expr) -> Ty | None:
        t = self._expr(e)
        if t is not None:
            self.out.types[id(e)] = t
        return t

    def _expr(self, e: n.Expr) -> Ty | None:
        if isinstance(e, n.Literal):
            return self.literal(e)
        if isinstance(e, n.Name):
            ref = self.lookup(e.id, e.pos)
            if ref is None:
                return None
            self.out.refs[id(e)] = ref
            if isinstance(ref, VarSym):
                return ref.ty
            return next(t for t in self.out.user_types.values() if isinstance(t, EnumT)
                        and any(v == ref for _, v in t.members)
                        and any(m.upper() == e.id.upper() for m, _ in t.members))
        if isinstance(e, n.Member):
            base = self.expr(e.base)
            if base is None:
                return None
            m = self.member_type(base, e.name, e.pos)
            return None if m is None else m[1]
        if isinstance(e, n.Index):
            return self.index(e)
        if isinstance(e, n.Unary):
            return self.unary(e)
        if isinstance(e, n.Binary):
            return self.binary(e)
        if isinstance(e, n.Call):
            return self.call(e, statement=False)
        raise AssertionError(e)  # pragma: no cover

    def literal(self, e: n.Literal) -> Ty | None:
        if e.kind == "enum":
            t = self.out.user_types.get(str(e.type_name).upper())
            if not isinstance(t, EnumT):
                self.err(e.pos, f"'{e.type_name}' is not an enumeration type")
                return None
            v = t.value(str(e.value))
            if v is None:
                self.err(e.pos, f"'{e.value}' is not a member of '{t.name}'"
                                f"{_hint(str(e.value), [m for m, _ in t.members])}")
                return None
            self.out.refs[id(e)] = v
            return t
        if e.kind == "bool":
            return BOOL
        if e.kind == "time":
            if not -(2**31) <= int(e.value) < 2**31:
                self.err(e.pos, "the TIME literal does not fit in a TIME (about ±24.8 days)")
            return TIME
        if e.type_name is not None:
            t = Elem(e.type_name)
            self.convert_const(e.value, t, e.pos)
            return t
        return ANY_INT if e.kind == "int" else ANY_REAL

    def index(self, e: n.Index) -> Ty | None:
        base = self.expr(e.base)
        idx = [self.expr(i) for i in e.indices]
        if base is None:
            return None
        if not isinstance(base, ArrayT):
            self.err(e.pos, f"'{base}' is not an array; it cannot be indexed")
            return None
        if len(e.indices) != len(base.dims):
            self.err(e.pos, f"{base} takes {len(base.dims)} index(es), not {len(e.indices)}")
            return None
        for i, t, (lo, hi) in zip(e.indices, idx, base.dims, strict=True):
            if t is not None and not is_int(t):
                self.err(i.pos, f"an array index must be an integer, not {t}")
            elif isinstance(i, n.Literal) and isinstance(i.value, int) \
                    and not lo <= i.value <= hi:
                self.err(i.pos, f"index {i.value} is outside the bounds {lo}..{hi}")
        return base.elem

    def unary(self, e: n.Unary) -> Ty | None:
        t = self.expr(e.operand)
        if t is None:
            return None
        if e.op == "NOT":
            if t == BOOL or is_int(t):
                return t
            self.err(e.pos, f"NOT takes a BOOL or a bit string, not {t}")
            return None
        if is_num(t) or t == TIME:
            if isinstance(t, Elem) and (is_bits(t) or t.name.startswith("U")):
                self.err(e.pos, f"unary minus of an unsigned {t}; convert it to a signed type")
                return None
            return t
        self.err(e.pos, f"unary minus takes a number or a TIME, not {t}")
        return None

    def binary(self, e: n.Binary) -> Ty | None:
        a, b = self.expr(e.left), self.expr(e.right)
        if a is None or b is None:
            return None
        op = e.op
        bad = f"'{op}' cannot combine {a} and {b}"
        if op in ("AND", "OR", "XOR"):
            if a == BOOL and b == BOOL:
                return BOOL
            c = common(a, b)
            if c is not None and is_int(c):
                return c
            self.err(e.pos, f"{bad}; {op} takes two BOOLs or two bit strings")
            return None
        if op in ("=", "<>", "<", ">", "<=", ">="):
            c = common(a, b)
            ok = c is not None and (c in (BOOL, TIME) or is_num(c) or isinstance(c, EnumT))
            if ok and op not in ("=", "<>") and c == BOOL:
                ok = False
            if not ok:
                self.err(e.pos, bad + _convert_hint(a, b))
                return None
            self.out.types[id(e.left)] = self.out.types[id(e.right)] = c  # type: ignore[assignment]
            return BOOL
        if op == "**":
            if is_num(a) and is_num(b):
                reals = [real_of(t) for t in (a, b) if not is_literal(t)]
                return LREAL if LREAL in reals else REAL if reals else ANY_REAL
            self.err(e.pos, f"{bad}; ** takes numbers")
            return None
        if a == TIME or b == TIME:
            if op in ("+", "-") and a == b:
                return TIME
            if op == "*" and (is_num(a) or is_num(b)):
                return TIME
            if op == "/" and a == TIME and is_num(b):
                return TIME
            self.err(e.pos, f"{bad}; TIME takes TIME +/- TIME, TIME * number, TIME / number")
            return None
        c = common(a, b)
        if c is None or not is_num(c):
            self.err(e.pos, bad + _convert_hint(a, b))
            return None
        if op == "MOD" and not is_int(c):
            self.err(e.pos, f"MOD takes integers, not {c}")
            return None
        return c

    # ------------------------------------------------------------- calls
    def call(self, e: n.Call, statement: bool) -> Ty | None:
        key = e.name.upper()
        info = self.pou
        assert info is not None
        inst = info.vars.get(key)
        if inst is not None and isinstance(inst.ty, FbT):
            if not statement:
                self.err(e.pos, f"'{e.name}' is a function-block instance: call it as a "
                                f"statement ({e.name}(...);) and read its outputs ({e.name}.Q)")
                return None
            self.fb_call(e, inst)
            return None
        if inst is not None:
            self.err(e.pos, f"'{e.name}' is a variable of type {inst.ty}, not a function")
            return None
        user = self.out.pous.get(key)
        if user is not None and user.kind == "FUNCTION":
            return self.user_call(e, user)
        if user is not None:
            self.err(e.pos, f"'{e.name}' is a {user.kind}; declare an instance "
                            f"(x : {e.name};) and call that" if user.kind == "FUNCTION_BLOCK"
                     else f"'{e.name}' is a PROGRAM; programs are run by tasks, not called")
            return None
        if key in LIBRARY:
            self.err(e.pos, f"{LIBRARY[key].name} is a function block: declare an instance "
                            f"(t : {LIBRARY[key].name};) and call that")
            return None
        if not is_function(key):
            names = [*FORMALS, *VARIADIC, *(p.name for p in self.out.pous.values())]
            self.err(e.pos, f"unknown function '{e.name}'{_hint(key, names)}")
            for a in e.args:
                self.expr(a.value)
            return None
        return self.std_call(e, key)

    def std_call(self, e: n.Call, key: str) -> Ty | None:
        formals = FORMALS.get(key, ("IN",))
        exprs: list[n.Expr] = []
        named = [a for a in e.args if a.name is not None]
        if named and len(named) != len(e.args):
            self.err(e.pos, f"{key}: give every argument by name, or none")
            return None
        if named:
            if key in VARIADIC:
                self.err(e.pos, f"{key} takes its arguments in order, without names")
                return None
            by = {a.name.upper(): a for a in named if a.name}
            for a in named:
                if a.out or str(a.name).upper() not in formals:
                    self.err(a.pos, f"{key} has no input '{a.name}' (its inputs: "
                                    f"{', '.join(formals)})")
                    return None
            missing = [f for f in formals if f not in by]
            if missing:
                self.err(e.pos, f"{key}: missing input {', '.join(missing)}")
                return None
            exprs = [by[f].value for f in formals]
        else:
            exprs = [a.value for a in e.args]
        types = [self.expr(x) for x in exprs]
        if any(t is None for t in types):
            return None
        try:
            ret, params = type_call(key, [t for t in types if t is not None])
        except ValueError as exc:
            self.err(e.pos, str(exc))
            return None
        self.out.calls[id(e)] = FuncCall(key, None, list(zip(exprs, params, strict=True)))
        return ret

    def user_call(self, e: n.Call, fn: PouInfo) -> Ty | None:
        inputs = fn.section("VAR_INPUT")
        args: list[tuple[n.Expr | None, Ty]] = [(None, v.ty) for v in inputs]
        positional = [a for a in e.args if a.name is None]
        if positional and len(positional) != len(e.args):
            self.err(e.pos, f"{fn.name}: give every argument by name, or none")
            return fn.ret
        if len(positional) > len(inputs):
            self.err(e.pos, f"{fn.name} takes {len(inputs)} input(s), not {len(positional)}")
            return fn.ret
        for i, a in enumerate(e.args):
            if a.name is None:
                slot = i
            else:
                slot = next((j for j, v in enumerate(inputs)
                             if v.name.upper() == a.name.upper()), -1)
                if slot < 0 or a.out:
                    self.err(a.pos, f"{fn.name} has no input '{a.name}'"
                                    f"{_hint(a.name, [v.name for v in inputs])}")
                    continue
            t = self.expr(a.value)
            if t is not None and self.assignable(t, inputs[slot].ty, a.value):
                args[slot] = (a.value, inputs[slot].ty)
        if fn.pou is self.pou.pou if self.pou else False:
            self.err(e.pos, f"{fn.name} calls itself; recursion is not allowed in ST")
        self.out.calls[id(e)] = FuncCall(fn.name, fn, args)
        return fn.ret

    def fb_call(self, e: n.Call, inst: VarSym) -> None:
        assert isinstance(inst.ty, FbT)
        sig: FbSig | None = LIBRARY.get(inst.ty.name.upper()) if inst.ty.builtin else None
        pou = None if sig is not None else self.out.pous[inst.ty.name.upper()]
        call = FbCall(n.Name(e.pos, e.name), sig, pou, [], [])
        self.expr(call.instance)
        seen: set[str] = set()
        for a in e.args:
            if a.name is None:
                self.err(a.pos, f"give function-block inputs by name: {e.name}(IN := ...)")
                continue
            pin = self.fb_pin(inst.ty, sig, pou, a.name, a.pos)
            if pin is None:
                self.expr(a.value)
                continue
            pname, pty, kind = pin
            if pname.upper() in seen:
                self.err(a.pos, f"pin '{pname}' is given twice")
            seen.add(pname.upper())
            t = self.expr(a.value)
            if a.out:
                if kind != "out":
                    self.err(a.pos, f"'{pname}' is an input of {inst.ty.name}; "
                                    f"write {pname} := value")
                    continue
                self.check_target(a.value)
                if t is not None and self.assignable(pty, t, None, a.pos):
                    call.outputs.append((pname, a.value, t))
            else:
                if kind == "out":
                    self.err(a.pos, f"'{pname}' is an output of {inst.ty.name}; read it as "
                                    f"{e.name}.{pname}, or write {pname} => variable")
                    continue
                if t is not None and self.assignable(t, pty, a.value):
                    call.inputs.append((pname, a.value, pty))
        self.out.calls[id(e)] = call

    def fb_pin(self, ty: FbT, sig: FbSig | None, pou: PouInfo | None, name: str,
               pos: n.Pos) -> tuple[str, Ty, str] | None:
        if sig is not None:
            if name.upper() == "MODE" and sig.name == "PIDCompact":
                return "Mode", Elem("INT"), "in"
            pin = sig.pin(name)
            if pin is None:
                self.err(pos, f"{sig.name} has no pin '{name}'"
                              f"{_hint(name, [*sig.inputs, *sig.outputs])}")
            return pin
        assert pou is not None
        v = pou.vars.get(name.upper())
        kinds = {"VAR_INPUT": "in", "VAR_IN_OUT": "in", "VAR_OUTPUT": "out"}
        if v is None or v.section not in kinds:
            self.err(pos, f"'{ty.name}' has no input or output '{name}'"
                          f"{_hint(name, [x.name for x in pou.section(*kinds)])}")
            return None
        return v.name, v.ty, kinds[v.section]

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

    # ------------------------------------------------------------- conversions
    def assignable(self, src: Ty, dst: Ty, e: n.Expr | None, pos: n.Pos | None = None) -> bool:
        where = e.pos if e is not None else pos or (1, 1)
        if widens(src, dst) and not (src == ANY_INT and dst == TIME):
            rng = int_range(dst)
            if src == ANY_INT and rng is not None and e is not None:
                try:
                    v = self.evaluate(e)
                except _NotConst:
                    return True
                if isinstance(v, int) and not rng[0] <= v <= rng[1]:
                    self.err(where, f"{v} does not fit in {dst} ({rng[0]}..{rng[1]})")
                    return False
            return True
        if src == ANY_REAL and is_int(dst):
            self.err(where, f"type mismatch: a real literal cannot be assigned to {dst}; "
                            f"write an integer, or convert with LREAL_TO_{dst}")
            return False
        self.err(where, f"type mismatch: cannot assign {src} to {dst}" + _convert_hint(src, dst))
        return False


class _NotConst(Exception):
    def __init__(self, pos: n.Pos) -> None:
        self.pos = pos


def _root_name(e: n.Expr) -> str:
    while isinstance(e, n.Member | n.Index):
        e = e.base
    return e.id if isinstance(e, n.Name) else "instance"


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
