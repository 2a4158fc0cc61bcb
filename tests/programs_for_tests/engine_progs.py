"""Programs used by the engine tests (importable as tests.programs_for_tests.engine_progs)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from plc_runtime.program import Program, ScanContext, TagBinder
from plc_runtime.scan.clock import VirtualClock

# The engine tests hand the virtual clock to programs that "consume" time.
CLOCK: dict[str, VirtualClock] = {}


class Counter(Program):
    """Counts its scans into a UDINT and sums dt into an LREAL."""

    @dataclass(frozen=True)
    class Params:
        count_tag: str = "t.count"
        time_tag: str = "t.time"

    params: Params

    def setup(self, io: TagBinder) -> None:
        self.count = io.int(self.params.count_tag, write=True)
        self.time = io.real(self.params.time_tag, write=True)
        self.first_scans = 0

    def scan(self, ctx: ScanContext) -> None:
        self.count.value = self.count.value + 1
        self.time.value = self.time.value + ctx.dt_s
        if ctx.first_scan:
            self.first_scans += 1


class Busy(Program):
    """Consumes virtual time each scan: ``busy_ms`` normally, ``spike_ms`` every ``every``-th."""

    @dataclass(frozen=True)
    class Params:
        busy_ms: float = 0.0
        spike_ms: float = 0.0
        every: int = 0

    params: Params

    def setup(self, io: TagBinder) -> None:
        self.n = 0

    def scan(self, ctx: ScanContext) -> None:
        self.n += 1
        ms = self.params.busy_ms
        if self.params.every and self.n % self.params.every == 0:
            ms = self.params.spike_ms
        CLOCK["clock"].advance(ms / 1000)


class Faulty(Program):
    """Drives an output; raises, or writes NaN, when the ``t.fail`` tag says so."""

    def setup(self, io: TagBinder) -> None:
        self.fail = io.int("t.fail")
        self.out = io.real("t.out", write=True)
        self.lamp = io.bool("t.lamp", write=True)

    def scan(self, ctx: ScanContext) -> None:
        self.out.value = 42.0
        self.lamp.value = True
        mode = self.fail.value
        if mode == 1:
            raise RuntimeError("boom")
        if mode == 2:
            self.out.value = float("nan")
        if mode == 3:  # a long computation (real-clock tests): 200 ms of busy work
            end = time.perf_counter() + 0.2
            while time.perf_counter() < end:
                pass
        if mode == 4:  # stuck for good (only the split runtime's supervisor gets out of it)
            while True:
                pass


class Echo(Program):
    """Copies t.in to t.echo every scan (to see when a client write reaches the program)."""

    def setup(self, io: TagBinder) -> None:
        self.inp = io.real("t.in")
        self.echo = io.real("t.echo", write=True)

    def scan(self, ctx: ScanContext) -> None:
        self.echo.value = self.inp.value


class BadBinding(Program):
    def setup(self, io: TagBinder) -> None:
        self.x = io.real("t.missing")


class RetainCounter(Program):
    """Counts scans into retained tags that must stay consistent with each other."""

    def setup(self, io: TagBinder) -> None:
        self.n = io.int("r.n", write=True)
        self.half = io.real("r.half", write=True)
        self.odd = io.bool("r.odd", write=True)

    def scan(self, ctx: ScanContext) -> None:
        n = self.n.value + 1
        self.n.value = n
        self.half.value = n * 0.5
        self.odd.value = n % 2 == 1


class BigLreals(Program):
    """Writes ``t.big`` (LREAL) into two LREAL outputs every scan."""

    def setup(self, io: TagBinder) -> None:
        self.big = io.real("t.big")
        self.outs = [io.real("t.x", write=True), io.real("t.y", write=True)]

    def scan(self, ctx: ScanContext) -> None:
        for out in self.outs:
            out.value = self.big.value


class Stall(Program):
    """Sleeps ``t.stall`` tenths of a second in the scan that sees it set, then clears it:
    an engine thread that does not come back for a while (in-process runtime tests)."""

    def setup(self, io: TagBinder) -> None:
        self.stall = io.int("t.stall", write=True)

    def scan(self, ctx: ScanContext) -> None:
        if self.stall.value:
            time.sleep(self.stall.value / 10)
            self.stall.value = 0
