"""Scripted scan-cycle tests of control programs, on the virtual clock.

::

    from plc_runtime.testing import PlcHarness

    def test_flow_reaches_setpoint(tmp_path):
        plc = PlcHarness("hmi_tags.yaml", data_dir=tmp_path)
        plc.write("spray.flow_sp", 6.0)          # a client write: checked, applied at the latch
        plc.run_for(5.0)                         # 5 virtual seconds, in milliseconds of real time
        assert abs(plc.read("spray.flow_pv") - 6.0) < 0.05

The harness loads a project, runs the engine on a ``VirtualClock`` with the project's I/O
driver (or another: ``driver="none"``, ``"stub"``, ``"sim"``, ``"sim_paper"`` or an
``IODriver`` instance), and never starts network servers. ``driver_params`` are the
driver's ``io.params`` as a project file would give them, checked the same way (a driver
other than the project's gets its defaults without them; ``"stub"`` has none for its tags)::

    PlcHarness(cfg, driver="stub", driver_params={"pv_tag": "loop.pv", "cv_tag": "loop.cv"})
 ``read`` returns what a client would see (the last
published snapshot); ``force`` sets a tag in the live image directly, for inputs of a
project with no plant. With pytest, the ``plc_harness`` fixture builds harnesses whose
retain files go to the test's temporary folder.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..image.tags import Snapshot, WriteRejected, WriteTicket
from ..io import IODriver, resolve_driver
from ..program.params import Error, build_params
from ..project.loader import PlcConfig, load, with_overrides
from ..scan.clock import VirtualClock
from ..scan.engine import ScanEngine

__all__ = ["HarnessError", "PlcHarness", "WriteRejected"]  # WriteRejected: what write() raises


class HarnessError(ValueError):
    """A harness asked for something the project cannot give (a driver's parameters)."""


def _explain(errors: list[Error]) -> str:
    return "; ".join(
        f"{'.'.join(str(k) for k in path)}: {msg}" if path else msg for path, msg in errors
    )


def with_driver(cfg: PlcConfig, name: str | None, params: Mapping[str, object] | None) -> PlcConfig:
    """``cfg`` with I/O driver ``name`` (None: the project's) and ``params`` (its io.params)."""
    name = cfg.io.driver if name is None else name
    if params is None and name == cfg.io.driver:
        return cfg
    cls = resolve_driver(name)
    built, errors = build_params(cls.Params, {} if params is None else dict(params))
    if errors and params is None:
        needed = [
            f.name
            for f in dataclasses.fields(cls.Params)
            if f.init
            and f.default is dataclasses.MISSING
            and f.default_factory is dataclasses.MISSING
        ]
        example = ", ".join(f"{n!r}: ..." for n in needed)
        raise HarnessError(
            f"I/O driver {name!r} needs parameters the project does not give it "
            f"({_explain(errors)}); pass them: PlcHarness(..., driver={name!r}, "
            f"driver_params={{{example}}})"
        )
    if errors:
        raise HarnessError(f"driver_params of I/O driver {name!r}: {_explain(errors)}")
    return replace(cfg, io=replace(cfg.io, driver=name, cls=cls, params=built))


class PlcHarness:
    def __init__(
        self,
        config: PlcConfig | str | Path,
        *,
        driver: IODriver | str | None = None,
        driver_params: Mapping[str, object] | None = None,
        data_dir: str | Path | None = None,
        retain: bool | None = None,
    ) -> None:
        cfg = config if isinstance(config, PlcConfig) else load(config)
        if data_dir is not None:
            cfg = with_overrides(cfg, data_dir=Path(data_dir))
        if isinstance(driver, IODriver):
            if driver_params is not None:
                raise TypeError(
                    "driver_params go with a driver name; an IODriver instance already has "
                    "its params"
                )
        else:
            cfg = with_driver(cfg, driver, driver_params)
            driver = None
        self.config = cfg
        self.clock = VirtualClock()
        self.engine = ScanEngine(
            cfg, self.clock, driver, retain=data_dir is not None if retain is None else retain
        )
        self.engine.start()

    # --- time ---

    def run_for(self, seconds: float) -> None:
        """Run every cycle due in the next ``seconds`` of virtual time."""
        self.engine.run_for(seconds)

    def scan(self, n: int = 1, task: str | None = None) -> None:
        """Run until ``task`` (default: the first task) has completed ``n`` more cycles."""
        run = self.engine.task(task) if task else self.engine.tasks[0]
        target = run.cycle + n
        while run.cycle < target:
            self.engine.step()

    @property
    def time_s(self) -> float:
        return self.engine.time_s

    # --- tags ---

    def snapshot(self) -> Snapshot:
        return self.engine.snapshot()

    def read(self, name: str) -> bool | int | float:
        """A tag as clients see it: from the last published snapshot."""
        return self.engine.snapshot()[name]

    def write(self, name: str, value: object) -> WriteTicket:
        """A client write: validated now (WriteRejected if bad), applied at the next latch."""
        return self.engine.submit({name: value}, source="test")

    def write_many(self, values: Mapping[str, object]) -> WriteTicket:
        return self.engine.submit(values, source="test")

    def force(self, name: str, value: bool | int | float) -> None:
        """Set a tag in the live image now (bypasses the write door; for test inputs)."""
        spec = self.engine.layout.specs[name]
        self.engine.image.set(name, spec.check(value))

    def command(self, what: str, task: str | None = None) -> WriteTicket:
        return self.engine.command(what, task)

    def record(
        self, names: Sequence[str], seconds: float, every: int = 1, task: str | None = None
    ) -> dict[str, np.ndarray]:
        """Run ``seconds`` and return arrays of the given tags (and ``t``), sampled after every
        ``every``-th cycle of ``task`` (default the first task)."""
        run = self.engine.task(task) if task else self.engine.tasks[0]
        end = self.clock.now_ns() + round(seconds * 1e9)
        rows: list[list[float]] = []
        img = self.engine.image
        while self.engine.next_due().next_ns < end:
            r = self.engine.step()
            if r is run and run.cycle % every == 0:
                rows.append([self.engine.time_s, *(float(img.get(n)) for n in names)])
        self.clock.sleep_until_ns(end)
        arr = np.array(rows, dtype=float).reshape(-1, len(names) + 1)
        out = {"t": arr[:, 0]}
        out.update({n: arr[:, i + 1] for i, n in enumerate(names)})
        return out

    def close(self) -> None:
        self.engine.close()

    def __enter__(self) -> PlcHarness:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
