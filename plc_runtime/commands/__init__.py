"""Sub-commands of ``plc-runtime``; every module here registers one or more.

The argparse ``type`` functions below check numeric options as they are parsed, so that a
bad number is refused with exit 2 and a sentence (``argument --duration: must be > 0,
got -1``), never run with.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

__all__ = ["count", "port", "positive_number", "positive_seconds", "remote_port"]


def _number(text: str, kind: type[int] | type[float]) -> int | float:
    try:
        value = kind(text)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def positive_number(text: str) -> float:
    """A number > 0 (a speed factor)."""
    value = float(_number(text, float))
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


positive_seconds: Callable[[str], float] = positive_number  # a duration, a timeout, a period


def count(text: str) -> int:
    """A whole number >= 1."""
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def port(text: str) -> int:
    """A TCP port to listen on: 0..65535 (0: the OS picks one)."""
    value = int(_number(text, int))
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port in 0..65535, got {text}")
    return value


def remote_port(text: str) -> int:
    """A TCP port to connect to: 1..65535."""
    value = int(_number(text, int))
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"must be a port in 1..65535, got {text}")
    return value
