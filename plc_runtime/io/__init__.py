"""I/O drivers: the layer between the process image and a plant (simulated or real).

A driver is a class with a frozen ``Params`` dataclass (validated from ``io.params`` of the
project file) and four steps the engine calls:

* ``bind(image)``: once; resolve the handles of the tags it writes (inputs) and reads
  (outputs). Raise ``LookupError``/``TypeError`` with a sentence for a tag that is missing or
  of the wrong type; the runtime reports it against the ``io`` section and does not start.
* ``read_inputs(t_s, dt_s)``: at each input latch; advance the plant by ``dt_s`` (the time
  since the previous latch, from the engine's clock) and copy sensor values into input tags.
* ``write_outputs()``: after the programs ran; take actuator commands from output tags.
* ``close()``: at stop.

``faults()`` names the tags whose source is in fault (a broken wire, a stuck sensor), so
the protocol servers can mark them Bad. A driver does its own I/O; the simulated plant
models it steps stay pure.
"""

from __future__ import annotations

import importlib
from typing import Any, ClassVar

from ..image.tags import ProcessImage
from ..program.api import NoParams
from ..program.params import suggest


class IODriver:
    Params: ClassVar[type] = NoParams

    def __init__(self, params: Any) -> None:
        self.params = params

    @classmethod
    def for_check(cls, params: Any) -> IODriver:
        """A driver to bind against a scratch image in ``plc-runtime check``. The built-in
        drivers hold nothing when built, so this is the driver itself; a driver that opens
        hardware in ``__init__`` overrides it with one that does not."""
        return cls(params)

    def bind(self, image: ProcessImage) -> None:
        """Resolve handles. Called once, before the first scan."""

    def read_inputs(self, t_s: float, dt_s: float) -> None:
        """Advance the plant by dt_s and latch sensor values into input tags."""

    def write_outputs(self) -> None:
        """Take actuator commands from output tags."""

    def faults(self) -> frozenset[str]:
        return frozenset()

    def close(self) -> None:
        """Release what the driver holds."""


class NullDriver(IODriver):
    """No plant: inputs are whatever clients and programs write."""


# name -> "module:Class", imported on use so a driver's dependencies load only when chosen
DRIVERS: dict[str, str] = {
    "none": "plc_runtime.io:NullDriver",
    "stub": "plc_runtime.io.stub:FirstOrderStub",
    "sim": "plc_runtime.io.sim:SimDriver",
    "sim_paper": "plc_runtime.io.sim_paper:PaperPlantDriver",
}


def resolve_driver(name: str) -> type[IODriver]:
    ref = DRIVERS.get(name)
    if ref is None:
        near = suggest(name, DRIVERS) if isinstance(name, str) else ""
        raise LookupError(f"unknown I/O driver '{name}': use one of {', '.join(DRIVERS)}{near}")
    module_name, _, cls_name = ref.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise LookupError(f"I/O driver '{name}' is not available: {exc}") from exc
    cls: type[IODriver] = getattr(module, cls_name)
    return cls
