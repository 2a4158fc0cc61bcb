"""The ST compiler's front door: source text -> checked tree -> Python, compiled once.

``compile_st(text, filename)`` runs the passes (``parse``, ``check``, ``codegen``) and
``compile``s the generated source into a namespace; it raises ``StError`` with every
problem as ``FILE:LINE:COL: message``. Pure: the caller reads the file and hands in the text.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .check import check
from .codegen import Generated, generate
from .errors import StError, StIssue
from .parse import parse
from .symbols import Checked, PouInfo

__all__ = ["CompiledUnit", "compile_st", "st_line_of"]


@dataclass(frozen=True)
class CompiledUnit:
    filename: str
    checked: Checked
    generated: Generated
    namespace: dict[str, Any]
    code_name: str  # the file name the generated code runs under (for tracebacks)

    @property
    def source(self) -> str:
        return self.generated.source

    def pou(self, name: str) -> PouInfo | None:
        return self.checked.pous.get(name.upper())

    def python_class(self, pou: PouInfo) -> Any:
        return self.namespace[self.generated.classes[pou.name.upper()]]

    def program_named(self, name: str | None) -> PouInfo:
        """The PROGRAM ``name``, or the file's only PROGRAM; raises LookupError."""
        progs = self.checked.programs()
        if name is None:
            if len(progs) == 1:
                return progs[0]
            listed = ", ".join(p.name for p in progs) or "none"
            raise LookupError(f"{self.filename} declares {len(progs)} PROGRAMs ({listed}); "
                              "name one with 'pou:'")
        info = self.checked.pous.get(name.upper())
        if info is None or info.kind != "PROGRAM":
            listed = ", ".join(p.name for p in progs) or "none"
            raise LookupError(f"{self.filename} has no PROGRAM '{name}' (its PROGRAMs: {listed})")
        return info


def compile_st(text: str, filename: str = "<st>") -> CompiledUnit:
    unit = parse(text, filename)
    checked = check(unit, filename)
    generated = generate(checked)
    code_name = f"<st {filename}>"
    try:
        code = compile(generated.source, code_name, "exec")
    except SyntaxError as exc:  # a bug of the code generator, said as such
        raise StError([StIssue(filename, 1, 1, f"internal error: the generated Python does "
                                               f"not compile ({exc}); please report it")]) from exc
    namespace: dict[str, Any] = {"__name__": f"plc_runtime.st:{filename}"}
    exec(code, namespace)
    return CompiledUnit(filename, checked, generated, namespace, code_name)


def st_line_of(unit: CompiledUnit, exc: BaseException) -> int | None:
    """The ST line where ``exc`` was raised (the innermost frame of generated code)."""
    line = None
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_filename == unit.code_name:
            m = unit.generated.line_map
            line = m[tb.tb_lineno] if tb.tb_lineno < len(m) else None
        tb = tb.tb_next
    return line
