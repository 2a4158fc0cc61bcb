"""Wake-up lateness of the engine on the real clock vs a bare sleep-to-deadline loop.

Runs the default project (engine + I/O driver + programs, no comm servers) at a 10 ms task
interval and a bare loop at the same period, alternating them in rounds within one run so
both see the same machine load, and prints p50/p99/max lateness and the p99 ratio (goal
<= 1.2x). Then the virtual-clock speed: scans per second and times real time.

    python -m bench.scan_timing [--rounds 6] [--seconds 5] [--config FILE]
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.project.loader import PlcConfig, load, with_overrides
from plc_runtime.scan.clock import RealClock, VirtualClock
from plc_runtime.scan.engine import ScanEngine

from .common import bare_sleep_loop, emit, machine, pct


def with_interval(cfg: PlcConfig, interval_ms: float) -> PlcConfig:
    tasks = tuple(replace(t, interval_ms=interval_ms) for t in cfg.tasks[:1]) + cfg.tasks[1:]
    return replace(cfg, tasks=tasks)


def engine_lateness(cfg: PlcConfig, seconds: float) -> tuple[list[float], int]:
    eng = ScanEngine(cfg, RealClock())
    eng.start()
    main = eng.tasks[0]
    end = eng.clock.now_ns() + round(seconds * 1e9)
    out: list[float] = []
    while eng.next_due().next_ns < end:
        run = eng.step()
        if run is main:
            out.append(run.stats.late_ms)
    overruns = main.stats.overruns
    eng.close()
    return out, overruns


def virtual_speed(cfg: PlcConfig, virtual_s: float) -> dict[str, float]:
    eng = ScanEngine(cfg, VirtualClock())
    eng.start()
    t0 = time.perf_counter()
    eng.run_for(virtual_s)
    wall = time.perf_counter() - t0
    cycles = eng.cycle
    eng.close()
    return {"scans": cycles, "wall_s": round(wall, 3), "scans_per_s": round(cycles / wall),
            "x_real_time": round(virtual_s / wall, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default=str(PROJECT_FILE))
    ap.add_argument("--rounds", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=5.0, help="per side per round")
    ap.add_argument("--interval-ms", type=float, default=10.0)
    ap.add_argument("--virtual-seconds", type=float, default=100.0)
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = with_interval(with_overrides(load(args.config), data_dir=Path(tmp)),
                            args.interval_ms)
        eng_s: list[float] = []
        bare_s: list[float] = []
        overruns = 0
        for _ in range(args.rounds):
            samples, ov = engine_lateness(cfg, args.seconds)
            eng_s += samples
            overruns += ov
            bare_s += bare_sleep_loop(args.interval_ms / 1000, args.seconds)
        e, b = pct(eng_s), pct(bare_s)
        emit("scan_lateness_ms", interval_ms=args.interval_ms, engine=e, bare=b,
             ratio_p99=round(e["p99"] / b["p99"], 3), ratio_p50=round(e["p50"] / b["p50"], 3),
             engine_overruns=overruns, goal="ratio_p99 <= 1.2", **machine())
        emit("virtual_clock_speed", interval_ms=args.interval_ms,
             **virtual_speed(cfg, args.virtual_seconds), goal="x_real_time >= 200")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
