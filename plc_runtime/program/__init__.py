"""The programs API: what a user program (and an I/O driver's parameters) is built from.

``api`` holds the ``Program`` base class, ``ScanContext``, ``TagBinder`` and the lookup of a
program class named ``module:Class``; ``params`` builds a frozen ``Params`` dataclass from
project-file data. The project loader and the scan engine both stand on this floor, so it
imports only :mod:`plc_runtime.image`.

Users import from here: ``from plc_runtime.program import Program, ScanContext, TagBinder``.
"""

from .api import (
    BoolHandle,
    FloatHandle,
    IntHandle,
    NoParams,
    Program,
    ScanContext,
    TagBinder,
    resolve_program_class,
)

__all__ = [
    "BoolHandle",
    "FloatHandle",
    "IntHandle",
    "NoParams",
    "Program",
    "ScanContext",
    "TagBinder",
    "resolve_program_class",
]
