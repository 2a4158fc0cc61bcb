"""Shared by the cascade tests: the default project and the nozzle law of its boom."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import PlcConfig

REPO = Path(__file__).resolve().parents[2]
DEFAULT = PROJECT_FILE
# the default boom: 12 ISO 110-01 nozzles (0.40 L/min at 3 bar each), 3 sections of 2 m
K_NOZZLE = 0.40 / math.sqrt(3.0)  # L/min per sqrt(bar)
K_BOOM = 12 * K_NOZZLE


def with_params(cfg: PlcConfig, **changes: Any) -> PlcConfig:
    """The project with the cascade's Params changed (nested dataclasses by dict)."""
    prog = cfg.programs[0]
    params = prog.params
    for key, value in changes.items():
        if isinstance(value, dict):
            value = replace(getattr(params, key), **value)
        params = replace(params, **{key: value})
    return replace(cfg, programs=(replace(prog, params=params),))
