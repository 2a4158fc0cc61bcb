"""The ``cascade`` fixture: harnesses of the default project (spray cascade, sim driver)."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from cascade_helpers import DEFAULT, with_params

from plc_runtime.project.loader import load
from plc_runtime.testing import PlcHarness


@pytest.fixture
def cascade(tmp_path: Path) -> Iterator[Callable[..., PlcHarness]]:
    """``cascade(**params)``: a harness of the default project, retain files in tmp_path."""
    made: list[PlcHarness] = []

    def factory(**params: Any) -> PlcHarness:
        cfg = with_params(load(DEFAULT), **params) if params else load(DEFAULT)
        h = PlcHarness(cfg, data_dir=tmp_path / "data")
        made.append(h)
        return h

    yield factory
    for h in made:
        h.close()
