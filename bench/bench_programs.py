"""Programs of the benchmark projects (importable as bench.bench_programs:NAME)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from plc_runtime.image.tags import FloatHandle
from plc_runtime.program import Program, ScanContext, TagBinder


class Pattern(Program):
    """Writes a changing value into ``count`` REAL tags ``b.v000``... every scan, so every
    tag changes every scan (the worst case for publishing)."""

    @dataclass(frozen=True)
    class Params:
        count: int = 500

    params: Params

    def setup(self, io: TagBinder) -> None:
        self.tags: list[FloatHandle] = [io.real(f"b.v{i:03d}", write=True)
                                        for i in range(self.params.count)]

    def scan(self, ctx: ScanContext) -> None:
        base = math.sin(ctx.t_s)
        for i, h in enumerate(self.tags):
            h.value = base + i
