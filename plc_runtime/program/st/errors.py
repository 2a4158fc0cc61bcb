"""How the ST compiler reports problems: ``FILE:LINE:COL: message``, all of them at once."""

from __future__ import annotations

from collections.abc import Iterable
from typing import NamedTuple


class StIssue(NamedTuple):
    file: str
    line: int
    col: int
    message: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.message}"


class StError(ValueError):
    """The source is refused; ``issues`` holds every problem found, in file order."""

    def __init__(self, issues: Iterable[StIssue]) -> None:
        self.issues = sorted(set(issues), key=lambda i: (i.file, i.line, i.col, i.message))
        super().__init__("\n".join(str(i) for i in self.issues))


class StRuntimeError(RuntimeError):
    """A scan of an ST program failed; the message starts with ``FILE:LINE``."""
