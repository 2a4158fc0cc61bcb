"""The checker's expression pass: names, members, operators, calls of functions and
function blocks, and the implicit conversions of an assignment."""

from __future__ import annotations

from . import nodes as n
from .check_decl import Declarations, _convert_hint, _hint, _NotConst
from .fblib import LIBRARY, FbSig
from .functions import FORMALS, VARIADIC, is_function, type_call
from .sttypes import (
    ANY_INT,
    ANY_REAL,
    BOOL,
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
    real_of,
    widens,
)
from .symbols import FbCall, FuncCall, PouInfo, VarSym


class Expressions(Declarations):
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
