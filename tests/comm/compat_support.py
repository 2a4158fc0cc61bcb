"""Helpers of the contract tests of the library internals behind the compat modules."""

from __future__ import annotations

import asyncio
import inspect
from collections.abc import Callable
from typing import Any

import pytest


def needs(ok: object, internal: str, used_by: str) -> None:
    """Fail with one sentence naming the internal unless ``ok``."""
    if not ok:
        pytest.fail(
            f"library internal changed: {internal} (which {used_by} relies on) is gone or "
            "has another shape in the installed version",
            pytrace=False,
        )


def params(func: Callable[..., Any]) -> list[str]:
    """The parameter names of a function, without ``self``."""
    names = list(inspect.signature(func).parameters)
    return names[1:] if names and names[0] == "self" else names


async def until(cond: Callable[[], bool], what: str, timeout_s: float = 10.0) -> None:
    """Wait (polling the loop) until ``cond()``; fail naming ``what`` after ``timeout_s``."""
    loop = asyncio.get_running_loop()
    end = loop.time() + timeout_s
    while not cond():
        if loop.time() > end:
            pytest.fail(f"timed out waiting until {what}")
        await asyncio.sleep(0.01)
