"""Shared test helpers: small project files written to a temporary folder."""

from __future__ import annotations

import os
import shutil
import tempfile
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

from plc_runtime.comm.opcua.aspace import CACHE_ENV

REPO = Path(__file__).resolve().parent.parent
_CACHE_ROOT: str | None = None


def pytest_configure(config: pytest.Config) -> None:
    """One OPC UA address-space cache for the whole run (servers in test subprocesses too),
    in a temporary folder rather than the user's ~/.cache."""
    global _CACHE_ROOT
    if CACHE_ENV not in os.environ:
        _CACHE_ROOT = tempfile.mkdtemp(prefix="plc-test-cache-")
        os.environ[CACHE_ENV] = _CACHE_ROOT


def pytest_unconfigure(config: pytest.Config) -> None:
    if _CACHE_ROOT is not None:
        os.environ.pop(CACHE_ENV, None)
        shutil.rmtree(_CACHE_ROOT, ignore_errors=True)


@pytest.fixture
def write_project(tmp_path: Path) -> Callable[[str], Path]:
    """Write a project file (dedented) to tmp_path and return its path."""

    def write(text: str, name: str = "project.yaml") -> Path:
        p = tmp_path / name
        p.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
        return p

    return write
