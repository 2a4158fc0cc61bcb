"""Pass 4: the checked syntax tree -> Python source, compiled once at load.

Each PROGRAM and FUNCTION_BLOCK becomes a class whose ``__call__`` is the body; its
variables are attributes ``v_<name>`` (VAR_TEMP are locals). A FUNCTION becomes a Python
function, a STRUCT a class with ``__slots__``. ``Generated.line_map`` maps every line of
the Python source to the ST line it came from, so a scan error names the ST line.

Semantics (also in the README):

* integers are Python ints wrapped to the declared width after every ``+ - *``, unary
  minus, division and conversion (two's complement, as CODESYS and TwinCAT do);
* REAL values are rounded to single precision whenever they are stored (intermediate
  results of one expression are double precision);
* ``/`` of integers truncates toward zero; division by zero raises (a task fault);
  ``MOD 0`` is 0, as the standard defines it;
* TIME is a DINT of milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import nodes as n
from .fblib import LIBRARY
from .functions import FLOAT_FUNCS, bits_of, conversion, unsigned
from .sttypes import (
    BOOL,
    INTS,
    REAL,
    TIME,
    ArrayT,
    Elem,
    EnumT,
    FbT,
    StructT,
    Ty,
    default_value,
    int_range,
    is_int,
    is_literal,
    is_real,
)
from .symbols import Checked, FbCall, FuncCall, PouInfo, VarSym

__all__ = ["Generated", "generate"]

_HEADER = '''\
# Python generated from {file} by plc-runtime (ST compiler); do not edit.
import math as _m
from plc_runtime.program.st.runtime import (
    copy_value as _copy, expt as _expt, f32 as _f32, idiv as _idiv, imod as _imod, init as _init,
    ix as _ix, mux as _mux, r2i as _r2i, rnd as _rnd, rol as _rol, ror as _ror,
    st_range as _range,
)
from plc_runtime.program.st.fblib import LIBRARY as _LIB
'''


@dataclass(frozen=True)
class Generated:
    source: str
    line_map: tuple[int, ...]  # Python line (1-based, index 0 unused) -> ST line (0: none)
    classes: dict[str, str]  # upper-case POU name -> Python name


def generate(checked: Checked) -> Generated:
    return _Gen(checked).run()


def _pyname(pou: PouInfo) -> str:
    return ("F_" if pou.kind == "FUNCTION" else "P_") + pou.name


class _Gen:
    def __init__(self, c: Checked) -> None:
        self.c = c
        self.lines: list[str] = []
        self.map: list[int] = [0]
        self.st_line = 0
        self.indent = 0
        self.pou: PouInfo | None = None
        self.tmp = 0

    def emit(self, text: str) -> None:
        for part in text.split("\n"):
            self.lines.append("    " * self.indent + part)
            self.map.append(self.st_line)

    def run(self) -> Generated:
        self.emit(_HEADER.format(file=self.c.filename).rstrip("\n"))
        for t in self.c.user_types.values():
            if isinstance(t, StructT):
                self.struct(t)
        classes = {}
        for key, pou in self.c.pous.items():
            self.pou = pou
            classes[key] = _pyname(pou)
            if pou.kind == "FUNCTION":
                self.function(pou)
            else:
                self.block(pou)
        return Generated("\n".join(self.lines) + "\n", tuple(self.map), classes)

    # ------------------------------------------------------------- declarations
    def struct(self, t: StructT) -> None:
        self.emit("")
        self.emit(f"class S_{t.name}:")
        self.indent += 1
        slots = ", ".join(repr(f"v_{f}") for f, _ in t.fields)
        self.emit(f"__slots__ = ({slots}{',' if len(t.fields) == 1 else ''})")
        self.emit("")
        self.emit("def __init__(self):")
        self.indent += 1
        decl = next(d for d in self.c.unit.types if d.name.upper() == t.name.upper())
        assert isinstance(decl, n.StructDecl)
        inits: dict[str, n.Init] = {}
        for vd in decl.fields:
            for fname, _ in vd.names:
                if vd.init is not None:
                    inits[fname.upper()] = vd.init
        for f, ft in t.fields:
            init = inits.get(f.upper())
            v = None if init is None else self._fold_field(init, ft)
            self.emit(f"self.v_{f} = {self.value(ft, v, None)}")
        if not t.fields:
            self.emit("pass")
        self.indent -= 2

    def block(self, pou: PouInfo) -> None:
        self.st_line = pou.pou.pos[0]
        self.emit("")
        self.emit(f"class {_pyname(pou)}:")
        self.indent += 1
        self.emit(f"# {pou.kind} {pou.name}")
        self.emit("def __init__(self, env):")
        self.indent += 1
        self.emit("self._env = env")
        for v in pou.vars.values():
            if v.section != "VAR_TEMP":
                self.st_line = v.pos[0]
                self.emit(f"self.{v.py} = {self.value(v.ty, v.init)}")
        self.indent -= 1
        self.st_line = pou.pou.pos[0]
        self.emit("")
        self.emit("def __call__(self):")
        self.indent += 1
        for v in pou.section("VAR_TEMP"):
            self.st_line = v.pos[0]
            self.emit(f"{v.py} = {self.value(v.ty, v.init)}")
        self.body(pou.pou.body)
        self.indent -= 2

    def function(self, pou: PouInfo) -> None:
        self.st_line = pou.pou.pos[0]
        self.emit("")
        params = ", ".join(f"{v.py}={self.value(v.ty, v.init)}" for v in pou.section("VAR_INPUT"))
        self.emit(f"def {_pyname(pou)}({params}):")
        self.indent += 1
        for v in pou.vars.values():
            if v.section != "VAR_INPUT":
                self.st_line = v.pos[0]
                self.emit(f"{v.py} = {self.value(v.ty, v.init)}")
        assert pou.ret is not None
        self.emit(f"_ret = {self.value(pou.ret, None)}")
        self.body(pou.pou.body)
        self.emit("return _ret")
        self.indent -= 1

    def default(self, t: Ty, env: str | None) -> str:
        return self.value(t, None, env)

    def value(self, t: Ty, v: Any, env: str | None = "env") -> str:
        """Python code building a value of ``t`` from a folded initial value ``v``."""
        env = env or "None"
        if isinstance(t, ArrayT):
            size = 1
            for lo, hi in t.dims:
                size *= hi - lo + 1
            flat = list(v or []) + [None] * (size - len(v or []))
            if all(x is None for x in flat) and not isinstance(t.elem, ArrayT | StructT | FbT):
                return self._nested_default(t, self.value(t.elem, None, env))
            codes = [self.value(t.elem, x, env) for x in flat]
            return self._nested(t.dims, codes)
        if isinstance(t, StructT):
            base = f"S_{t.name}()"
            if not v:
                return base
            parts = []
            for fname, fv in v.items():
                f = t.field(fname)
                assert f is not None
                parts.append(f"v_{f[0]}={self.value(f[1], fv, env)}")
            return f"_init({base}, {', '.join(parts)})"
        if isinstance(t, FbT) and t.builtin:
            key = t.name.upper()
            init = {k: self.value(LIBRARY[key].params[k], x, env) for k, x in (v or {}).items()}
            body = ", ".join(f"{k!r}: {c}" for k, c in init.items())
            return f"_LIB[{key!r}].factory({env}, {{{body}}})"
        if isinstance(t, FbT):
            base = f"P_{self.c.pous[t.name.upper()].name}({env})"
            if not v:
                return base
            fb = self.c.pous[t.name.upper()]
            parts = [f"{fb.vars[k.upper()].py}={self.value(fb.vars[k.upper()].ty, x, env)}"
                     for k, x in v.items()]
            return f"_init({base}, {', '.join(parts)})"
        if v is None:
            v = default_value(t)
        if is_real(t):
            return repr(float(v)) if v == v and abs(v) != float("inf") else f"float({str(v)!r})"
        return repr(v)

    def _fold_field(self, init: n.Init, t: Ty) -> Any:
        from .check import Checker  # folding needs the checker's constant evaluator
        ch = Checker(self.c.unit, self.c.filename)
        ch.out = self.c
        return ch.fold_init(init, t)

    def _nested_default(self, t: ArrayT, elem: str) -> str:
        code = elem
        for lo, hi in reversed(t.dims):
            code = f"[{code} for _ in range({hi - lo + 1})]"
        return code

    def _nested(self, dims: tuple[tuple[int, int], ...], codes: list[str]) -> str:
        if len(dims) == 1:
            return "[" + ", ".join(codes) + "]"
        inner = len(codes) // (dims[0][1] - dims[0][0] + 1)
        return "[" + ", ".join(self._nested(dims[1:], codes[i:i + inner])
                               for i in range(0, len(codes), inner)) + "]"

    # ------------------------------------------------------------- statements
    def body(self, stmts: tuple[n.Stmt, ...]) -> None:
        if not stmts:
            self.emit("pass")
        for s in stmts:
            self.st_line = s.pos[0]
            self.stmt(s)

    def stmt(self, s: n.Stmt) -> None:
        if isinstance(s, n.Assign):
            t = self.c.type_of(s.target)
            self.emit(f"{self.ex(s.target)} = {self.store(s.value, t)}")
        elif isinstance(s, n.CallStmt):
            call = self.c.calls[id(s.call)]
            if isinstance(call, FbCall):
                self.fb_call(call)
            else:
                self.emit(self.func_call(call))
        elif isinstance(s, n.If):
            for i, (cond, body) in enumerate(s.branches):
                self.st_line = cond.pos[0]
                self.emit(f"{'if' if i == 0 else 'elif'} {self.ex(cond)}:")
                self.indent += 1
                self.body(body)
                self.indent -= 1
            if s.orelse is not None:
                self.emit("else:")
                self.indent += 1
                self.body(s.orelse)
                self.indent -= 1
        elif isinstance(s, n.Case):
            self.case(s)
        elif isinstance(s, n.For):
            t = self.c.type_of(s.var)
            step = "1" if s.step is None else self.store(s.step, t)
            self.emit(f"for {self.ex(s.var)} in _range({self.store(s.start, t)}, "
                      f"{self.store(s.stop, t)}, {step}):")
            self.indent += 1
            self.body(s.body)
            self.indent -= 1
        elif isinstance(s, n.While):
            self.emit(f"while {self.ex(s.cond)}:")
            self.indent += 1
            self.body(s.body)
            self.indent -= 1
        elif isinstance(s, n.Repeat):
            self.tmp += 1
            flag = f"_first{self.tmp}"
            self.emit(f"{flag} = True")
            self.st_line = s.until.pos[0]
            self.emit(f"while {flag} or not {self.ex(s.until)}:")
            self.indent += 1
            self.st_line = s.pos[0]
            self.emit(f"{flag} = False")
            self.body(s.body)
            self.indent -= 1
        elif isinstance(s, n.Jump):
            assert self.pou is not None
            if s.kind == "EXIT":
                self.emit("break")
            elif s.kind == "CONTINUE":
                self.emit("continue")
            else:
                self.emit("return _ret" if self.pou.kind == "FUNCTION" else "return")

    def case(self, s: n.Case) -> None:
        self.tmp += 1
        sel = f"_case{self.tmp}"
        self.emit(f"{sel} = {self.ex(s.selector)}")
        for i, (labels, body) in enumerate(s.clauses):
            tests = []
            for lab in labels:
                lo = self.ex(lab.lo)
                if lab.hi is None:
                    tests.append(f"{sel} == {lo}")
                else:
                    tests.append(f"{lo} <= {sel} <= {self.ex(lab.hi)}")
            self.st_line = labels[0].pos[0]
            self.emit(f"{'if' if i == 0 else 'elif'} {' or '.join(tests)}:")
            self.indent += 1
            self.body(body)
            self.indent -= 1
        if s.orelse is not None:
            self.emit("else:" if s.clauses else "if True:")
            self.indent += 1
            self.body(s.orelse)
            self.indent -= 1

    def fb_call(self, call: FbCall) -> None:
        inst = self.ex(call.instance)
        if call.sig is not None:
            args = ", ".join(f"{p}={self.store(e, t)}" for p, e, t in call.inputs)
            self.emit(f"{inst}({args})")
            for p, target, t in call.outputs:
                self.emit(f"{self.ex(target)} = {self.conv(f'{inst}.{p}', call.sig.outputs[p], t)}")
            return
        assert call.pou is not None
        copy_out = []
        for p, e, t in call.inputs:
            v = call.pou.vars[p.upper()]
            self.emit(f"{inst}.{v.py} = {self.store(e, t)}")
            if v.section == "VAR_IN_OUT":
                copy_out.append((v, e))
        self.emit(f"{inst}()")
        for v, e in copy_out:
            self.emit(f"{self.ex(e)} = {inst}.{v.py}")
        for p, target, t in call.outputs:
            v = call.pou.vars[p.upper()]
            self.emit(f"{self.ex(target)} = {self.conv(f'{inst}.{v.py}', v.ty, t)}")

    # ------------------------------------------------------------- expressions
    def store(self, e: n.Expr, dst: Ty) -> str:
        """``e`` converted to ``dst`` for a store (REAL rounding, copies of aggregates)."""
        src = self.c.type_of(e)
        code = self.ex(e)
        if isinstance(dst, ArrayT | StructT):
            return f"_copy({code})" if isinstance(e, n.Name | n.Member | n.Index) else code
        if dst == REAL and isinstance(e, n.Literal):
            from .runtime import f32
            return repr(f32(float(e.value)))
        return self.conv(code, src, dst, plain=isinstance(e, n.Name | n.Member | n.Index))

    def conv(self, code: str, src: Ty, dst: Ty, plain: bool = False) -> str:
        if src == dst:
            if dst == REAL and not plain:
                return f"_f32({code})"
            return code
        if dst == REAL:
            return f"_f32({code})"
        if is_real(dst):
            return f"float({code})" if is_int(src) else code
        if is_literal(src) and is_int(dst):
            return code if plain or code.lstrip("-").isdigit() else self.wrap(code, dst)
        return code  # an implicit widening: the value fits

    def wrap(self, code: str, t: Ty) -> str:
        rng = int_range(t)
        if rng is None:
            return code
        lo, hi = rng
        if lo == 0:
            return f"(({code}) & {hi:#x})"
        return f"(((({code}) + {-lo:#x}) & {hi - lo:#x}) - {-lo:#x})"

    def access(self, v: VarSym) -> str:
        assert self.pou is not None
        if v.section == "RESULT":
            return "_ret"
        if v.constant and isinstance(v.ty, Elem | EnumT) and v.init is not None:
            return self.value(v.ty, v.init)
        if self.pou.kind == "FUNCTION" or v.section == "VAR_TEMP":
            return v.py
        return f"self.{v.py}"

    def ex(self, e: n.Expr) -> str:
        if isinstance(e, n.Literal):
            if e.kind == "enum":
                return str(self.c.refs[id(e)])
            if e.kind == "real":
                return repr(float(e.value))
            return repr(e.value)
        if isinstance(e, n.Name):
            ref = self.c.refs[id(e)]
            return self.access(ref) if isinstance(ref, VarSym) else str(ref)
        if isinstance(e, n.Member):
            base_t = self.c.type_of(e.base)
            base = self.ex(e.base)
            if isinstance(base_t, StructT):
                f = base_t.field(e.name)
                assert f is not None
                return f"{base}.v_{f[0]}"
            assert isinstance(base_t, FbT)
            if base_t.builtin:
                pin = LIBRARY[base_t.name.upper()].pin(e.name)
                assert pin is not None
                return f"{base}.{pin[0]}"
            return f"{base}.{self.c.pous[base_t.name.upper()].vars[e.name.upper()].py}"
        if isinstance(e, n.Index):
            arr = self.c.type_of(e.base)
            assert isinstance(arr, ArrayT)
            code = self.ex(e.base)
            for i, (lo, hi) in zip(e.indices, arr.dims, strict=True):
                if isinstance(i, n.Literal) and isinstance(i.value, int):
                    code += f"[{i.value - lo}]"  # checked at compile time
                else:
                    code += f"[_ix({self.ex(i)}, {lo}, {hi})]"
            return code
        if isinstance(e, n.Unary):
            t = self.c.type_of(e)
            x = self.ex(e.operand)
            if e.op == "NOT":
                return f"(not {x})" if t == BOOL else self.wrap(f"~{x}", t)
            return self.wrap(f"-{x}", t) if is_int(t) or t == TIME else f"(-{x})"
        if isinstance(e, n.Binary):
            return self.binary(e)
        if isinstance(e, n.Call):
            call = self.c.calls[id(e)]
            assert isinstance(call, FuncCall)
            return self.func_call(call)
        raise AssertionError(e)  # pragma: no cover

    def binary(self, e: n.Binary) -> str:
        t = self.c.type_of(e)
        lt, rt = self.c.type_of(e.left), self.c.type_of(e.right)
        a, b = self.ex(e.left), self.ex(e.right)
        op = e.op
        if op in ("AND", "OR", "XOR"):
            if t == BOOL:
                return {"AND": f"({a} and {b})", "OR": f"({a} or {b})", "XOR": f"({a} != {b})"}[op]
            return f"({a} {dict(AND='&', OR='|', XOR='^')[op]} {b})"
        if op in ("=", "<>", "<", ">", "<=", ">="):
            return f"({a} {dict({'=': '==', '<>': '!='}).get(op, op)} {b})"
        if op == "**":
            return f"_expt({a}, {b})"
        if t == TIME:
            if op in ("+", "-"):
                return self.wrap(f"{a} {op} {b}", t)
            other = rt if lt == TIME else lt
            if op == "*":
                return self.wrap(f"{a} * {b}" if is_int(other) else f"_rnd({a} * {b})", t)
            return self.wrap(f"_idiv({a}, {b})" if is_int(other) else f"_rnd({a} / {b})", t)
        if is_int(t):
            if op == "/":
                code = f"_idiv({a}, {b})"
            elif op == "MOD":
                return f"_imod({a}, {b})"
            else:
                code = f"({a} {op} {b})"
            return code if is_literal(t) else self.wrap(code, t)
        if op == "MOD":  # pragma: no cover - the checker refuses MOD of reals
            raise AssertionError(op)
        return f"({a} {op} {b})"

    def func_call(self, call: FuncCall) -> str:
        if call.pou is not None:
            args = []
            for (e, t), v in zip(call.args, call.pou.section("VAR_INPUT"), strict=True):
                args.append(self.value(v.ty, v.init, None) if e is None else self.store(e, t))
            return f"F_{call.pou.name}({', '.join(args)})"
        name = call.name
        exprs = [e for e, _ in call.args]
        assert all(x is not None for x in exprs)
        arg = [self.store(e, t) for e, t in call.args if e is not None]
        conv = conversion(name)
        if conv is not None:
            return self.convert(arg[0], conv[0], conv[1])
        if name in FLOAT_FUNCS:
            return f"{FLOAT_FUNCS[name]}({arg[0]})"
        if name == "ABS":
            t = call.args[0][1]
            return self.wrap(f"abs({arg[0]})", t) if is_int(t) and not is_literal(t) \
                else f"abs({arg[0]})"
        if name == "TRUNC":
            return self.wrap(f"int({arg[0]})", Elem("DINT"))
        if name == "MOVE":
            return arg[0]
        if name in ("MIN", "MAX"):
            return f"{name.lower()}({', '.join(arg)})"
        if name == "LIMIT":
            return f"min(max({arg[1]}, {arg[0]}), {arg[2]})"
        if name == "SEL":
            return f"({arg[2]} if {arg[0]} else {arg[1]})"
        if name == "MUX":
            return f"_mux({arg[0]}, ({', '.join(arg[1:])},))"
        t = call.args[0][1]
        bits = bits_of(t)
        if name == "SHL":
            return self.wrap(f"{arg[0]} << {arg[1]}", t) if not unsigned(t) \
                else f"(({arg[0]} << {arg[1]}) & {(1 << bits) - 1:#x})"
        if name == "SHR":
            return f"({arg[0]} >> {arg[1]})" if not unsigned(t) else \
                f"(({arg[0]} & {(1 << bits) - 1:#x}) >> {arg[1]})"
        fn = "_rol" if name == "ROL" else "_ror"
        return self.wrap(f"{fn}({arg[0]}, {arg[1]}, {bits})", t)

    def convert(self, code: str, src: Elem, dst: Elem) -> str:
        """``SRC_TO_DST``: integers wrap to the destination's width (bit truncation);
        REAL -> integer rounds to nearest, halves away from zero, and faults when out of
        range; BOOL -> number is 0/1; number -> BOOL is <> 0; TIME counts milliseconds."""
        if dst == BOOL:
            return f"({code} != 0)" if src != BOOL else code
        if src == BOOL:
            return f"(1.0 if {code} else 0.0)" if is_real(dst) else f"(1 if {code} else 0)"
        if is_real(src) and (is_int(dst) or dst == TIME):
            if dst == TIME:
                return self.wrap(f"_rnd({code})", dst)
            lo, hi = int_range(dst) or (0, 0)
            return f"_r2i({code}, {lo}, {hi}, {dst.name!r})"
        if is_real(dst):
            return f"_f32({code})" if dst == REAL else f"float({code})"
        if dst.name in INTS or is_int(dst) or dst == TIME:
            return self.wrap(code, dst)
        return code


