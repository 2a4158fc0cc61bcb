"""How the project loader reports problems: each one as ``FILE:LINE:COL: message`` at the
YAML node it is about, all of them collected in one pass (see ``loader.py``)."""

from __future__ import annotations

from .model import ConfigIssue, Where
from .yamlmarks import Marks
from .yamlmarks import Path as YPath

__all__ = ["Reporter", "article", "describe"]


def _fmt_path(path: YPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


class Reporter:
    """Collects the issues of one file; ``bad`` remembers where errors were, so that later
    checks do not pile consequences on top of a reported problem. ``marks`` (where each
    value stood in the file) are set once the YAML is read. One reporter is passed to every
    pass over the file."""

    def __init__(self, filename: str) -> None:
        self.file = filename
        self.issues: list[ConfigIssue] = []
        self.marks = Marks()
        self.bad: set[YPath] = set()

    # --- reporting ---

    def err(self, path: YPath, message: str, *, key: bool = False, prefix: bool = True) -> None:
        line, col = self.marks.at(path, key=key)
        label = f"{_fmt_path(path)}: " if prefix and path else ""
        issue = ConfigIssue(self.file, line, col, label + message)
        if issue not in self.issues:  # jsonschema may report one problem in two errors
            self.issues.append(issue)
        self.bad.add(tuple(path))

    def where(self, path: YPath) -> Where:
        line, col = self.marks.at(path)
        return (self.file, line, col)

    def is_bad(self, path: YPath) -> bool:
        """True if an error was reported at, above or below ``path``."""
        n = len(path)
        return any(b[:n] == path or path[: len(b)] == b for b in self.bad)

    def is_bad_within(self, path: YPath) -> bool:
        """True if an error was reported at or below ``path`` (not above it)."""
        n = len(path)
        return any(b[:n] == path for b in self.bad)


def article(word: str) -> str:
    return {
        "integer": "an integer",
        "object": "a mapping",
        "array": "a list",
        "string": "a string",
        "number": "a number",
        "boolean": "true or false",
    }.get(word, word)


def describe(v: object) -> str:
    if v is None:
        return "empty (null)"
    if isinstance(v, bool):
        return f"the boolean {str(v).lower()}"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, str):
        return f"the text '{v}'"
    return f"{type(v).__name__} {v!r}"
