"""Scan-time and wake-up-lateness statistics of one task (or of the whole PLC).

Pure bookkeeping: the engine feeds it durations in nanoseconds. Percentiles are over a
sliding window of the last ``window`` cycles and are recomputed every ``every`` cycles (and
after the 1st and 10th), so the per-cycle cost stays a few array stores.
"""

from __future__ import annotations

import operator

import numpy as np


class ScanStats:
    def __init__(self, window: int = 1000, every: int = 100) -> None:
        self.window = window
        self.every = every
        self._late = np.zeros(window, dtype=np.float64)
        # numpy imports numpy.ma lazily at the first percentile (45-120 ms measured): pay it
        # here, at build time, not in the first scan of a real-clock run
        np.percentile(self._late[:1], (50, 99))
        self.reset()

    def reset(self) -> None:
        self.cycles = 0
        self.overruns = 0
        self.skipped = 0
        self.scan_ms = 0.0
        self.scan_min_ms = 0.0
        self.scan_max_ms = 0.0
        self._scan_sum_ms = 0.0
        self.late_ms = 0.0
        self.late_max_ms = 0.0
        self.late_p50_ms = 0.0
        self.late_p99_ms = 0.0
        self._n = 0  # samples since reset (for the window fill)
        self._late_nonzero = False

    @property
    def scan_mean_ms(self) -> float:
        return self._scan_sum_ms / self.cycles if self.cycles else 0.0

    def record(self, scan_ns: int, late_ns: int) -> None:
        scan_ms = scan_ns * 1e-6
        late_ms = late_ns * 1e-6
        n = self.cycles = self.cycles + 1
        self.scan_ms = scan_ms
        self._scan_sum_ms += scan_ms
        if scan_ms < self.scan_min_ms or n == 1:
            self.scan_min_ms = scan_ms
        if scan_ms > self.scan_max_ms:
            self.scan_max_ms = scan_ms
        self.late_ms = late_ms
        if late_ms > self.late_max_ms:
            self.late_max_ms = late_ms
        if late_ms or self._late_nonzero:  # a virtual clock is never late: skip the window
            self._late_nonzero = True
            self._late[self._n % self.window] = late_ms
        self._n += 1
        if self._late_nonzero and (self._n % self.every == 0 or self._n in (1, 10)):
            window = self._late[: min(self._n, self.window)]
            self.late_p50_ms, self.late_p99_ms = (float(v) for v in np.percentile(window, (50, 99)))


# diagnostics tag suffix -> ScanStats attribute
DIAG_FIELDS: tuple[tuple[str, str], ...] = (
    ("cycle_count", "cycles"),
    ("scan_time_ms", "scan_ms"),
    ("scan_time_min_ms", "scan_min_ms"),
    ("scan_time_max_ms", "scan_max_ms"),
    ("scan_time_mean_ms", "scan_mean_ms"),
    ("lateness_ms", "late_ms"),
    ("lateness_max_ms", "late_max_ms"),
    ("lateness_p50_ms", "late_p50_ms"),
    ("lateness_p99_ms", "late_p99_ms"),
    ("overruns", "overruns"),
    ("skipped", "skipped"),
)


class DiagWriter:
    """Writes a ScanStats into the diagnostics tags ``<prefix>.*`` with one numpy store per
    storage dtype (the per-cycle cost of diagnostics is two array assignments)."""

    def __init__(self, views: dict[np.dtype, tuple[np.ndarray, list[int], list[str]]]) -> None:
        self._groups = [(view, np.array(idx, dtype=np.intp), operator.attrgetter(*attrs))
                        for view, idx, attrs in views.values()]

    def write(self, stats: ScanStats) -> None:
        for view, idx, get in self._groups:
            view[idx] = get(stats)
