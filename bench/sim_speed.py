"""How much faster than real time the default project runs on the virtual clock.

The default project (``hmi_tags.yaml``: the spray cascade on the ``sim`` plant, a 10 ms
task) is run on the virtual clock; the factor is virtual seconds per CPU second
(``time.process_time``, so another process on the machine does not count). The headline is
the median of the rounds, with the slowest and fastest round beside it and every round
listed. Run side by side, interleaved round by round, so a busy machine hits all alike:

* ``engine``: the same project with a program that does nothing and no plant (the
  engine's own cost per cycle: latch, snapshot, diagnostics);
* ``engine+sim``: the plant stepped and a program holding the pump at 60 % with the
  sections open (what the plant and its tags cost);
* ``cascade``: the default project as shipped.

The goal is a median ``cascade`` factor >= 400x real time (25 us per 10 ms cycle). The
program's own scan time is also measured directly (per scan, median and mean, timed around
``scan``). The load average is printed: CPU time still grows when other jobs share the
cores (caches, frequency), so compare figures of one run.

Run: ``python -m bench.sim_speed [--rounds 15] [--seconds 5]`` (prints JSON lines).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from bench.common import emit, machine
from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.program import Program, ScanContext, TagBinder
from plc_runtime.project.loader import PlcConfig, load
from plc_runtime.testing import PlcHarness

ROOT = Path(__file__).resolve().parents[1]
GOAL = 400.0  # median real-time factor of the cascade (issue 20)


class Idle(Program):
    def scan(self, ctx: ScanContext) -> None:
        pass


class HoldPump(Program):
    """Pump at 60 % (a little change every scan, as a controller's output has), all open."""

    def setup(self, io: TagBinder) -> None:
        self.pump = io.real("spray.pump_speed", write=True)
        self.valves = [io.bool(f"spray.section_{j}", write=True) for j in (1, 2, 3)]

    def scan(self, ctx: ScanContext) -> None:
        self.pump.value = 60.0 + 0.01 * (ctx.cycle % 2)
        for v in self.valves:
            v.value = True


def with_program(cfg: PlcConfig, cls: type[Program]) -> PlcConfig:
    """``cfg`` with ``cls`` as its program; the safe values go (the project refuses a safe
    value on a tag no program writes, and a safe value costs nothing while running)."""
    prog = cfg.programs[0]
    tags = tuple(replace(t, safe=None) for t in cfg.tags)
    return replace(cfg, programs=(replace(prog, cls=cls, params=None),), tags=tags)


def harness(cfg: PlcConfig, driver: str | None = None) -> PlcHarness:
    plc = PlcHarness(cfg, driver=driver, retain=False)
    plc.run_for(3.0)  # past the start-up transient: spraying at the setpoint
    return plc


def cpu_seconds(plc: PlcHarness, seconds: float) -> float:
    t0 = time.process_time()
    plc.run_for(seconds)
    return time.process_time() - t0


def scan_times_us(plc: PlcHarness, seconds: float) -> list[float]:
    prog = plc.engine.tasks[0].programs[0]
    inner = prog.scan
    out: list[float] = []
    clock = time.perf_counter_ns

    def timed(ctx: ScanContext) -> None:
        t0 = clock()
        inner(ctx)
        out.append((clock() - t0) / 1000.0)

    prog.scan = timed  # type: ignore[method-assign]
    plc.run_for(seconds)
    prog.scan = inner  # type: ignore[method-assign]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(PROJECT_FILE))
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--seconds", type=float, default=5.0, help="virtual seconds per round")
    args = ap.parse_args(argv)
    cfg = load(args.config)
    interval_s = cfg.tasks[0].interval_ms / 1000.0
    sides: dict[str, Callable[[], PlcHarness]] = {
        "engine": lambda: harness(with_program(cfg, Idle), driver="none"),
        "engine+sim": lambda: harness(with_program(cfg, HoldPump)),
        "cascade": lambda: harness(cfg),
    }
    plcs = {name: make() for name, make in sides.items()}
    taken: dict[str, list[float]] = {name: [] for name in plcs}
    for _ in range(args.rounds):
        for name, plc in plcs.items():
            taken[name].append(cpu_seconds(plc, args.seconds))
    cycles = args.seconds / interval_s
    med = {name: statistics.median(t) for name, t in taken.items()}
    us = {name: m / cycles * 1e6 for name, m in med.items()}
    emit("sim_speed_machine", **machine(), interval_ms=cfg.tasks[0].interval_ms,
         loadavg=[round(x, 2) for x in os.getloadavg()])
    for name in plcs:
        factors = [args.seconds / t for t in taken[name]]
        emit("sim_speed", side=name, us_per_cycle_median=round(us[name], 2),
             realtime_factor_median=round(args.seconds / med[name], 1),
             realtime_factor_min=round(min(factors), 1),
             realtime_factor_max=round(max(factors), 1),
             rounds=[round(f, 1) for f in factors])
    scans = scan_times_us(plcs["cascade"], args.seconds)
    factor = args.seconds / med["cascade"]
    emit("sim_speed_breakdown",
         engine_us=round(us["engine"], 2),
         sim_driver_us=round(us["engine+sim"] - us["engine"], 2),
         cascade_program_us=round(us["cascade"] - us["engine+sim"], 2),
         cascade_scan_median_us=round(statistics.median(scans), 2),
         cascade_scan_mean_us=round(statistics.fmean(scans), 2),
         goal_median_factor=GOAL,
         cascade_median_factor=round(factor, 1),
         goal_met=factor >= GOAL,
         loadavg=[round(x, 2) for x in os.getloadavg()])
    for plc in plcs.values():
        plc.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
