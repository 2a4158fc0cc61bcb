"""ST programs: how long the compile at load takes, and one scan of a compiled ST program
against the same program written by hand in Python (same blocks, same tags).

    python -m bench.st_scan [--scans N] [--rounds R]

The program is ``tests/st/projects/st/demo.st`` (a TON, an R_TRIG, a counter, a LIMIT on a
proportional output), bound to the demo project's tags; the Python twin is ``PyDemo`` below.
Both run through their ``scan(ctx)`` with the pins read and written through tag handles,
as the engine calls them, without the engine around them.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from bench.common import emit, machine
from plc_runtime.blocks.iec import R_TRIG, TON
from plc_runtime.image.tags import Layout, ProcessImage
from plc_runtime.program import Program, ScanContext, TagBinder
from plc_runtime.program.st import compile_st
from plc_runtime.project.loader import load

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "tests" / "st" / "projects" / "demo.yaml"
DEMO_ST = ROOT / "tests" / "st" / "projects" / "st" / "demo.st"


class PyDemo(Program):
    """demo.st by hand, as a Python program would be written."""

    def setup(self, io: TagBinder) -> None:
        self.run, self.sp, self.pv = io.bool("demo.run"), io.real("demo.sp"), io.real("demo.pv")
        self.delay = io.int("demo.delay")
        self.out = io.real("demo.out", write=True)
        self.ready = io.bool("demo.ready", write=True)
        self.starts = io.int("demo.starts", write=True)
        self.elapsed = io.int("demo.elapsed", write=True)
        self.total = io.int("demo.total", write=True)
        self.t, self.edge, self.gain = TON(), R_TRIG(), 2.5
        self.n_starts = self.n_total = 0

    def scan(self, ctx: ScanContext) -> None:
        run = self.run.value
        ready = self.t(IN=run, PT=self.delay.value / 1000.0, dt=ctx.dt_s)
        if self.edge(CLK=run):
            self.n_starts = (self.n_starts + 1 + 32768) % 65536 - 32768
            self.n_total += 1
        out = min(max(self.gain * (self.sp.value - self.pv.value), 0.0), 100.0) if ready else 0.0
        self.out.value = out
        self.ready.value = ready
        self.starts.value = self.n_starts
        self.elapsed.value = round(self.t.ET * 1000.0)
        self.total.value = self.n_total


def _time_scans(prog: Program, image: ProcessImage, scans: int) -> float:
    """Mean µs per scan over ``scans`` scans, run toggling demo.run every 50 scans."""
    run = image.handle("demo.run", write=True)
    t0 = time.perf_counter_ns()
    for k in range(scans):
        if k % 50 == 0:
            run.value = not run.value
        prog.scan(ScanContext("main", k + 1, k * 0.01, 0.01, k == 0))
    return (time.perf_counter_ns() - t0) / scans / 1000.0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scans", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args(argv)
    text = DEMO_ST.read_text()
    compiles = []
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        compile_st(text, str(DEMO_ST))
        compiles.append((time.perf_counter() - t0) * 1000.0)
    cfg = load(DEMO)
    st_us: list[float] = []
    py_us: list[float] = []
    for _ in range(args.rounds):
        for cls, out in ((cfg.program("demo").cls, st_us), (PyDemo, py_us)):
            image = ProcessImage(Layout(cfg.tags))
            prog = cls("demo", None)
            prog.setup(TagBinder(image, "demo"))
            out.append(_time_scans(prog, image, args.scans))
    later = compiles[1:] or compiles
    emit("st compile of demo.st (parse, check, codegen, compile)",
         first_ms=round(compiles[0], 1),  # includes building the LALR parser, once a process
         median_ms=round(statistics.median(later), 2),
         min_ms=round(min(later), 2), max_ms=round(max(later), 2), machine=machine())
    emit("one scan of demo.st vs the same program in Python",
         st_median_us=round(statistics.median(st_us), 2),
         st_spread_us=[round(min(st_us), 2), round(max(st_us), 2)],
         python_median_us=round(statistics.median(py_us), 2),
         python_spread_us=[round(min(py_us), 2), round(max(py_us), 2)],
         ratio=round(statistics.median(st_us) / statistics.median(py_us), 2),
         scans=args.scans, rounds=args.rounds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
