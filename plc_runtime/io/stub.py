"""A first-order stub plant, so a project runs before (or without) the spray simulation.

The process value follows ``pv' = (gain * cv + offset - pv) / time_constant_s``, integrated
exactly over each latch interval (zero-order hold on the command).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..image.tags import FloatHandle, ProcessImage
from . import IODriver


class FirstOrderStub(IODriver):
    @dataclass(frozen=True)
    class Params:
        pv_tag: str  # REAL input tag the plant writes
        cv_tag: str  # REAL output tag the plant reads (the command)
        gain: float = 1.0
        time_constant_s: float = 1.0
        offset: float = 0.0

        def __post_init__(self) -> None:
            if self.time_constant_s <= 0:
                raise ValueError("time_constant_s must be > 0")

    params: Params

    def bind(self, image: ProcessImage) -> None:
        pv = image.handle(self.params.pv_tag, write=True)
        cv = image.handle(self.params.cv_tag)
        for h in (pv, cv):
            if not isinstance(h, FloatHandle):
                raise TypeError(f"stub plant tag '{h.name}' must be REAL or LREAL")
        self._pv: FloatHandle = pv  # type: ignore[assignment]
        self._cv: FloatHandle = cv  # type: ignore[assignment]
        self._y = self._pv.value
        self._u = 0.0

    def read_inputs(self, t_s: float, dt_s: float) -> None:
        p = self.params
        target = p.gain * self._u + p.offset
        self._y = target + (self._y - target) * math.exp(-dt_s / p.time_constant_s)
        self._pv.value = self._y

    def write_outputs(self) -> None:
        self._u = self._cv.value
