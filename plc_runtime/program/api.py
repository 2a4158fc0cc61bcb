"""The programs API: what a user program is and what it sees.

A program is a class in ``programs/`` beside the project file (or in any importable module),
named in the project file as ``module:Class``::

    from dataclasses import dataclass
    from plc_runtime.program import Program, ScanContext, TagBinder

    class Blink(Program):
        @dataclass(frozen=True)
        class Params:
            period_s: float = 1.0

        def setup(self, io: TagBinder) -> None:
            self.lamp = io.bool("lamp", write=True)     # a typed handle, bound once
            self.t = 0.0

        def scan(self, ctx: ScanContext) -> None:
            self.t = (self.t + ctx.dt_s) % self.params.period_s
            self.lamp.value = self.t < self.params.period_s / 2

``setup`` runs once when the runtime starts; it binds handles and creates the program's
function-block instances. ``scan`` runs once per cycle of its task. A program does no I/O
and never reads the clock: time comes from ``ctx.dt_s`` and ``ctx.t_s``. Tags bound with
``write=True`` are the program's outputs: in STOP and FAULT the engine sets the ones that
declare a ``safe`` value to it.
"""

from __future__ import annotations

import builtins
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

from ..image.iectypes import IecType
from ..image.tags import BoolHandle, FloatHandle, IntHandle, ProcessImage, Slot
from .lookup import find_program_module


@dataclass(frozen=True)
class NoParams:
    """Parameters of a program that takes none."""


class ScanContext(NamedTuple):
    """What a program knows about the cycle it runs in.

    ``dt_s`` is the nominal time since the task's previous cycle (the interval, or a
    multiple of it after skipped cycles), so it is exact on the virtual clock and free of
    jitter on the real one. ``t_s`` is the scheduled start of this cycle since the engine
    started. ``first_scan`` is true on the first cycle after start or after a return to RUN
    (the IEC/S7 first-scan bit).
    """

    task: str
    cycle: int
    t_s: float
    dt_s: float
    first_scan: bool


class TagBinder:
    """Hands out typed handles during ``setup`` and records which tags a program writes."""

    def __init__(self, image: ProcessImage, owner: str) -> None:
        self._image = image
        self.owner = owner
        self.written: dict[str, Slot] = {}

    def _bind(self, name: str, kinds: tuple[IecType, ...], what: str, write: builtins.bool) -> Any:
        slot = self._image.layout.slot(name)
        if slot.spec.type not in kinds:
            raise TypeError(
                f"program '{self.owner}' binds '{name}' as {what}, but it is {slot.spec.type}"
            )
        if write:
            self.written[name] = slot
        return self._image.handle(name, write=write)

    def bool(self, name: str, *, write: builtins.bool = False) -> BoolHandle:
        h: BoolHandle = self._bind(name, (IecType.BOOL,), "BOOL", write)
        return h

    def real(self, name: str, *, write: builtins.bool = False) -> FloatHandle:
        h: FloatHandle = self._bind(name, (IecType.REAL, IecType.LREAL), "REAL/LREAL", write)
        return h

    def int(self, name: str, *, write: builtins.bool = False) -> IntHandle:
        kinds = tuple(t for t in IecType if t.is_integer)
        h: IntHandle = self._bind(name, kinds, "an integer type", write)
        return h

    def has(self, name: str) -> builtins.bool:
        return name in self._image.layout


class Program:
    """Base class of user programs. Subclasses may define a frozen dataclass ``Params``."""

    Params: ClassVar[type] = NoParams

    def __init__(self, name: str, params: Any) -> None:
        self.name = name
        self.params = params

    def setup(self, io: TagBinder) -> None:
        """Bind handles and create function-block instances. Called once."""

    def scan(self, ctx: ScanContext) -> None:
        """One cycle of work."""
        raise NotImplementedError(f"program {type(self).__name__} has no scan()")


def resolve_program_class(ref: str, project_dir: Path | None = None) -> type[Program]:
    """Turn ``module:Class`` into the class. The module is looked up in ``programs/`` beside
    the project file (``project_dir``) first, then among installed modules, then beside the
    project file (see :mod:`plc_runtime.program.lookup`).

    Raises LookupError with a sentence saying what is missing.
    """
    module_name, sep, class_name = ref.partition(":")
    if not sep or not module_name or not class_name:
        raise LookupError(
            f"'{ref}' is not of the form module:Class (e.g. spray_cascade:SprayCascade)"
        )
    module = find_program_module(module_name, project_dir)
    cls = getattr(module, class_name, None)
    if cls is None:
        where = getattr(module, "__file__", None) or module.__name__
        raise LookupError(f"module '{module_name}' ({where}) has no class '{class_name}'")
    if not (isinstance(cls, type) and issubclass(cls, Program)):
        raise LookupError(f"'{ref}' is not a subclass of plc_runtime.program.Program")
    return cls
