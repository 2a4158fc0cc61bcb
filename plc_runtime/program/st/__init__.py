"""Programs in IEC 61131-3 Structured Text, compiled once to Python at load.

The compiler runs in passes, each a module that can be tested alone:

1. ``st.lark``: the grammar (lark, LALR);
2. ``parse``: the lark tree -> the syntax tree of ``nodes`` (frozen, with positions);
3. ``check`` (on ``check_decl`` and ``check_expr``): the symbol table and the types;
   every error as ``FILE:LINE:COL``;
4. ``codegen``: Python source, compiled once by ``compiler.compile_st``.

``program`` makes the compiled PROGRAM a ``plc_runtime.program.Program`` with pins to tags;
``fblib`` and ``functions`` hold the function blocks and standard functions ST may call;
``runtime`` what the generated code calls.
"""

from .compiler import CompiledUnit, compile_st
from .errors import StError, StIssue, StRuntimeError
from .program import StProgram, check_pins, st_program_class

__all__ = [
    "CompiledUnit",
    "StError",
    "StIssue",
    "StProgram",
    "StRuntimeError",
    "check_pins",
    "compile_st",
    "st_program_class",
]
