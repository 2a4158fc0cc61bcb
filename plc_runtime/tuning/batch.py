"""N candidate controllers on the paper's plant at once, with their step metrics.

``simulate(bank, run)`` steps a ``FuzzyPIDBank`` of N candidates (``step_auto``) against N
copies of G(s) = 43956 / (0.0037 s² + s) (the exact zero-order hold of
``sim_plant.reference``, the same floats as ``PaperPlant.step``) in the order the scan
engine runs the paper's project: at scan k the plant has been stepped with the output of
scan k-1, the program reads y[k], the setpoint r[k], and computes u[k]. The first scan
reads the plant at rest. So candidate i gives, sample for sample, the run of
``plc-runtime simulate`` with its factors (the tests check it against the engine).

The metrics of each measured step (``StepWindow``: from ``t_step`` to the window's end, the
final value the setpoint) are computed as the run goes, with the definitions and the
crossing interpolations of ``sim_plant.metrics.step_metrics``, so no (N x steps) record is
kept: peak and peak time, rise 10-90 %, settling into the 2 % band, IAE, ITAE, both
overshoots. A candidate whose response blows up gets NaN (and fails every goal).

Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sim_plant.reference import PaperPlant, PaperPlantParams
from sim_plant.scenarios import Scenario, ScenarioError

from ..blocks.fuzzy_bank import FuzzyPIDBank, FuzzyPIDBankState

__all__ = ["METRICS", "PaperRun", "StepWindow", "combine", "paper_run", "simulate"]

F = npt.NDArray[np.float64]
METRICS = ("overshoot_pct", "overshoot_paper_pct", "peak", "peak_time_s", "rise_time_s",
           "settling_time_s", "iae", "itae")


@dataclass(frozen=True)
class StepWindow:
    """One measured step: samples k0 <= k < k1, setpoint ``final`` from ``initial``."""

    k0: int
    k1: int
    t_step: float


@dataclass(frozen=True)
class PaperRun:
    """What ``simulate`` runs: the setpoint per scan, the sample time and the windows."""

    name: str
    dt_s: float
    setpoint: F  # r[k], one per scan
    windows: tuple[StepWindow, ...]

    @property
    def steps(self) -> int:
        return int(self.setpoint.size)


def combine(runs: list[PaperRun]) -> PaperRun:
    """One run for several whose setpoints are prefixes of the longest (paper-a is the
    first 2 s of paper-b): every window measured on the same samples."""
    longest = max(runs, key=lambda r: r.steps)
    for r in runs:
        if r.dt_s != longest.dt_s or not np.array_equal(r.setpoint,
                                                        longest.setpoint[: r.steps]):
            raise ScenarioError(f"{r.name} and {longest.name} cannot share one run")
    windows = tuple(w for r in runs for w in r.windows)
    return PaperRun("+".join(r.name for r in runs), longest.dt_s, longest.setpoint, windows)


def paper_run(sc: Scenario, dt_s: float) -> PaperRun:
    """The batch form of a paper scenario: setpoint writes to ``paper.r`` and one step
    measure (``final_is_setpoint``), as ``paper-a`` and ``paper-b`` are."""
    m = sc.measure
    if sc.project != "paper" or m.kind != "step" or not m.final_is_setpoint:
        raise ScenarioError(f"scenario '{sc.name}' is not a paper step scenario; "
                            "tune fuzzy runs paper-a / paper-b")
    dt_ns = round(dt_s * 1e9)
    n = round(sc.duration_s * 1e9) // dt_ns
    t_ns = np.arange(n, dtype=np.int64) * dt_ns
    r = np.zeros(n)
    for ev in sc.events:
        if ev.kind != "write" or set(ev.args) != {m.setpoint}:
            raise ScenarioError(f"scenario '{sc.name}': only setpoint writes can be batched")
        r[t_ns >= round(ev.t_s * 1e9)] = float(ev.args[m.setpoint])
    t_step = m.t_step if m.t_step is not None else 0.0
    k0 = int(np.searchsorted(t_ns, round(t_step * 1e9), side="left"))
    return PaperRun(sc.name, dt_ns / 1e9, r, (StepWindow(k0, n, t_step),))


class _Tracker:
    """Streaming step metrics of one window for N candidates (see ``step_metrics``)."""

    def __init__(self, w: StepWindow, n: int, final: float, initial: F, band: float = 0.02,
                 rise: tuple[float, float] = (0.1, 0.9)) -> None:
        self.w = w
        self.yf = final
        self.y0 = initial.copy()
        step = final - self.y0
        self.sign = np.where(step >= 0, 1.0, -1.0)
        self.abs_step = np.abs(step)
        self.lo, self.hi = rise[0] * self.abs_step, rise[1] * self.abs_step
        self.band = band * self.abs_step
        self.zmax = np.full(n, -np.inf)
        self.peak = np.full(n, np.nan)
        self.t_pk = np.zeros(n)
        self.t_lo = np.full(n, np.nan)
        self.t_hi = np.full(n, np.nan)
        self.t_settle = np.full(n, w.t_step)  # never outside: t[k0] (set at k0)
        self.pending = np.zeros(n, dtype=bool)  # last sample was outside the band
        self.d_prev = np.zeros(n)
        self.z_prev = np.zeros(n)
        self.t_prev = 0.0
        self.iae = np.zeros(n)
        self.itae = np.zeros(n)
        self.err_prev = np.zeros(n)
        self.first = True
        all_idx = np.arange(n)
        self.waiting = [all_idx, all_idx.copy()]  # not yet past the 10 % / 90 % levels

    def update(self, t: float, y: F, r: float) -> None:
        z = self.sign * (y - self.y0)
        better = z > self.zmax
        np.copyto(self.zmax, z, where=better)
        np.copyto(self.peak, y, where=better)
        np.copyto(self.t_pk, t, where=better)
        # the rise thresholds: only the candidates that have not crossed yet are looked at
        for which in (0, 1):
            idx = self.waiting[which]
            if idx.size == 0:
                continue
            level = (self.lo, self.hi)[which][idx]
            zi = z[idx]
            new = zi >= level
            if new.any():
                hit = idx[new]
                out = (self.t_lo, self.t_hi)[which]
                if self.first:
                    out[hit] = t
                else:
                    z0 = self.z_prev[hit]
                    out[hit] = self.t_prev + (t - self.t_prev) * (level[new] - z0) / (
                        zi[new] - z0)
                self.waiting[which] = idx[~new]
        if self.first:
            self.t_settle[:] = t
        dev = np.abs(y - self.yf)
        outside = dev > self.band
        entered = self.pending & ~outside
        if entered.any():
            d0, d1 = self.d_prev[entered], dev[entered]
            self.t_settle[entered] = self.t_prev + (t - self.t_prev) * (
                d0 - self.band[entered]) / (d0 - d1)
        self.pending = outside
        self.d_prev = dev
        err = np.abs(r - y)
        if not self.first:
            h = t - self.t_prev
            self.iae += 0.5 * (err + self.err_prev) * h
            self.itae += 0.5 * ((t - self.w.t_step) * err
                                + (self.t_prev - self.w.t_step) * self.err_prev) * h
        self.err_prev = err
        self.z_prev = z
        self.t_prev = t
        self.first = False

    def result(self) -> dict[str, F]:
        ok = self.abs_step > 0
        beyond = np.maximum(0.0, self.sign * (self.peak - self.yf))
        with np.errstate(invalid="ignore", divide="ignore"):
            overshoot = np.where(ok, 100.0 * beyond / self.abs_step, np.nan)
            paper = 100.0 * beyond / abs(self.yf) if self.yf != 0.0 else np.full_like(
                beyond, np.nan)
        settle = np.where(self.pending, np.nan, self.t_settle - self.w.t_step)
        out = {
            "overshoot_pct": overshoot,
            "overshoot_paper_pct": paper,
            "peak": self.peak.copy(),
            "peak_time_s": self.t_pk - self.w.t_step,
            "rise_time_s": self.t_hi - self.t_lo,
            "settling_time_s": settle,
            "iae": self.iae.copy(),
            "itae": self.itae.copy(),
        }
        bad = ~np.isfinite(out["peak"]) | ~np.isfinite(out["iae"])
        for v in out.values():
            v[bad] = np.nan
        return out


def simulate(bank: FuzzyPIDBank, run: PaperRun,
             plant: PaperPlantParams | None = None,
             progress: Callable[[int], None] | None = None) -> list[dict[str, F]]:
    """Run every candidate of ``bank`` through ``run`` from rest; the metrics of each window
    (a dict of METRICS, one array of N each). ``progress(k)`` is called every 100 scans.

    The bank starts at rest with its derivative history primed (e = 0 before the run), as
    ``programs/paper_loop.py`` starts its block.
    """
    n = bank.n
    bank.state = FuzzyPIDBankState.initial(n, primed=True)
    ad, bd = PaperPlant(plant).zoh(run.dt_s)
    a12, a22 = float(ad[0, 1]), float(ad[1, 1])
    b1, b2 = float(bd[0, 0]), float(bd[1, 0])
    y = np.zeros(n)
    dy = np.zeros(n)
    u = np.zeros(n)
    dt = run.dt_s
    trackers: list[_Tracker | None] = [None] * len(run.windows)
    results: list[dict[str, F] | None] = [None] * len(run.windows)
    r = run.setpoint
    with np.errstate(invalid="ignore", over="ignore"):
        for k in range(run.steps):
            if k:
                y, dy = y + a12 * dy + b1 * u, a22 * dy + b2 * u  # PaperPlant.step
            t = k * round(dt * 1e9) / 1e9
            for i, w in enumerate(run.windows):
                if k == w.k0:
                    trackers[i] = _Tracker(w, n, float(r[w.k1 - 1]), y)
                tr = trackers[i]
                if tr is not None and k < w.k1:
                    tr.update(t, y, float(r[k]))
                if tr is not None and k == w.k1 - 1:
                    results[i] = tr.result()
                    trackers[i] = None
            u = bank.step_auto(float(r[k]), y, dt)
            if progress is not None and k % 100 == 99:
                progress(k + 1)
    if progress is not None:
        progress(run.steps)
    return [res if res is not None else {m: np.full(n, math.nan) for m in METRICS}
            for res in results]
