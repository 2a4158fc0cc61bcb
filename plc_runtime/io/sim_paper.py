"""The ``sim_paper`` I/O driver: the paper's reference plant between two REAL tags.

For the reproduction of the paper's MATLAB runs (Tables 2 and 3) on the scan engine: a
program computes the controller output into ``u_tag``; the driver steps
G(s) = 43956 / (0.0037 s^2 + s) (``sim_plant.reference``, exact zero-order hold) by the
engine's ``dt_s`` and writes the output into ``y_tag``. Its lag of 3.7 ms wants a task of
1 ms or faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from sim_plant.reference import PaperPlant, PaperPlantParams

from ..image.tags import Handle, ProcessImage
from . import IODriver

__all__ = ["PaperPlantDriver"]


class PaperPlantDriver(IODriver):
    """The paper's reference plant G(s) = 43956 / (0.0037 s^2 + s) between two REAL tags.

    Each latch steps the exactly discretised plant (``sim_plant.reference``) by ``dt_s``
    with the controller output of the previous scan held (zero-order hold), then writes
    ``y``. Disturbances for the "external interference" runs: ``set_input_disturbance``
    (a load added to ``u``) and ``set_output_disturbance`` (added to the measured ``y``), or
    the optional tags naming them.
    """

    @dataclass(frozen=True)
    class Params:
        plant: PaperPlantParams = field(default_factory=PaperPlantParams)
        u_tag: str = "paper.u"  # REAL, written by the program: the controller output
        y_tag: str = "paper.y"  # REAL, written by the driver: the plant output
        input_disturbance_tag: str = ""  # REAL, optional: added to u
        output_disturbance_tag: str = ""  # REAL, optional: added to y
        initial_y: float = 0.0

    params: Params

    def __init__(self, params: Params | None = None) -> None:
        super().__init__(params if params is not None else PaperPlantDriver.Params())
        self.plant = PaperPlant(self.params.plant)
        self.state = self.plant.initial_state(self.params.initial_y)
        self.u = 0.0
        self.input_disturbance = 0.0
        self.output_disturbance = 0.0
        self._dist: list[tuple[str, Handle[Any]]] = []

    def bind(self, image: ProcessImage) -> None:
        p = self.params
        specs = image.layout.specs
        for key in ("u_tag", "y_tag", "input_disturbance_tag", "output_disturbance_tag"):
            name = getattr(p, key)
            if not name:
                if key in ("u_tag", "y_tag"):
                    raise LookupError(f"paper plant driver: {key} must name a REAL tag")
                continue
            if name not in specs:
                raise LookupError(
                    f"paper plant driver: tag '{name}' ({key}) is not declared in the project"
                )
            if not specs[name].type.is_float:
                raise TypeError(
                    f"paper plant driver: tag '{name}' ({key}) must be REAL or LREAL, "
                    f"but it is {specs[name].type}"
                )
        self._u = image.handle(p.u_tag)
        self._y = image.handle(p.y_tag, write=True)
        self._dist = [
            (key, image.handle(name))
            for key, name in (
                ("input", p.input_disturbance_tag),
                ("output", p.output_disturbance_tag),
            )
            if name
        ]
        self.write_outputs()

    def set_input_disturbance(self, value: float) -> None:
        """A load added to the controller output from the next latch on."""
        self.input_disturbance = float(value)

    def set_output_disturbance(self, value: float) -> None:
        """An offset added to the measured output from the next latch on."""
        self.output_disturbance = float(value)

    @property
    def y(self) -> float:
        """The plant output without the output disturbance."""
        return self.state[0]

    def read_inputs(self, t_s: float, dt_s: float) -> None:
        for key, h in self._dist:
            if key == "input":
                self.input_disturbance = float(h.value)
            else:
                self.output_disturbance = float(h.value)
        if dt_s > 0.0:
            self.state, _y = self.plant.step(self.state, self.u + self.input_disturbance, dt_s)
        self._y.value = self.state[0] + self.output_disturbance

    def write_outputs(self) -> None:
        u = float(self._u.value)
        self.u = u if math.isfinite(u) else 0.0
