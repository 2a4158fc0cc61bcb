"""The search of the fuzzy factors: differential evolution over batch simulations.

The factors are the paper's (Sec. 3.1): the quantisation factors Ke and Kec and an output
scale per gain (ΔKp, ΔKi, ΔKd; ``kp_scale``/``ki_scale``/``kd_scale`` times the paper's
Ku = 0.45), plus which way the rules read the error (``rule_error``: the paper's
e = SP − PV, or PV − SP). The base gains stay the PID's.

Every candidate is run on every scenario asked for (``batch.simulate``; paper-a is the
first 2 s of paper-b, so both are measured on one run) and scored against the PID with
the same base gains on the same run. The five counts of issue 18 are constraints:

* overshoot (of the step) <= the scenario's goal for the fuzzy PID (5 %, 3.5 %);
* peak time, rise time 10-90 %, 2 % settling time and IAE each <= the PID's.

``score`` = 10 x (sum of the relative violations) + the mean of the four ratios to the
PID + overshoot / goal, summed over the scenarios: a candidate that meets every count
scores below 10 x 0 + 2 per scenario, one that does not is pushed away in proportion to
how far it misses. NaN (a response that blows up or never settles) scores 1e6.

scipy's ``differential_evolution`` (vectorised: one generation is one batch) minimises
it over log10 bounds of the factors; ``rule_error`` is an integer variable. Every
evaluated candidate is kept, for the Pareto front of overshoot against rise time.
Pure computation; the CLI (``plc_runtime.commands.tune``) does the files.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from sim_plant.scenarios import Scenario

from ..blocks.fuzzy_bank import FuzzyPIDBank
from ..blocks.fuzzy_pid import FuzzyPIDParams
from .batch import METRICS, PaperRun, combine, paper_run, simulate

__all__ = ["COUNTS", "FACTORS", "SearchResult", "pareto_front", "search"]

F = npt.NDArray[np.float64]
# name, log10 lower, log10 upper
FACTORS: tuple[tuple[str, float, float], ...] = (
    ("ke", -1.0, 3.0),
    ("kec", -5.0, 0.0),
    ("kp_scale", -3.0, 1.0),
    ("ki_scale", -3.0, 1.0),
    ("kd_scale", -3.0, 1.0),
)
RULE_ERRORS = ("sp_minus_pv", "pv_minus_sp")
COUNTS = ("peak_time_s", "rise_time_s", "settling_time_s", "iae")
BAD = 1e6


@dataclass
class SearchResult:
    scenarios: tuple[str, ...]
    candidates: int
    seconds: float
    factors: dict[str, F]  # every evaluated candidate, per factor
    metrics: list[dict[str, F]]  # per scenario, every evaluated candidate
    score: F
    feasible: npt.NDArray[np.bool_]
    pid: list[dict[str, float]]  # per scenario
    goals: list[float]  # overshoot goal per scenario
    best: int  # index into the candidates
    generations: int = 0
    message: str = ""
    extra: dict[str, object] = field(default_factory=dict)

    def best_factors(self) -> dict[str, float | str]:
        out: dict[str, float | str] = {}
        for name, col in self.factors.items():
            if name == "rule_error":
                out[name] = RULE_ERRORS[int(col[self.best])]
            else:
                out[name] = float(col[self.best])
        return out

    def best_metrics(self, i: int = 0) -> dict[str, float]:
        return {m: float(self.metrics[i][m][self.best]) for m in METRICS}

    @property
    def rate_per_min(self) -> float:
        return 60.0 * self.candidates / self.seconds if self.seconds > 0 else math.nan


def overshoot_goal(sc: Scenario, controller: str = "fuzzy") -> float:
    for g in sc.goals_for(controller):
        if g.metric == "overshoot_pct" and g.bound == "max":
            return g.value
    return 5.0


def _bank(base: FuzzyPIDParams, cols: dict[str, F]) -> FuzzyPIDBank:
    kw: dict[str, npt.ArrayLike] = {k: v for k, v in cols.items() if k != "rule_error"}
    if "rule_error" in cols:
        kw["rule_error"] = np.asarray(RULE_ERRORS)[cols["rule_error"].astype(int)]
    return FuzzyPIDBank.candidates(base, **kw)


def evaluate(base: FuzzyPIDParams, run: PaperRun, cols: dict[str, F],
             chunk: int = 4096) -> list[dict[str, F]]:
    """Metrics of candidates ``cols`` (factor arrays) on every window of ``run``."""
    n = next(iter(cols.values())).size
    parts: list[list[dict[str, F]]] = []
    for a in range(0, n, chunk):
        sub = {k: v[a : a + chunk] for k, v in cols.items()}
        parts.append(simulate(_bank(base, sub), run))
    return [{m: np.concatenate([p[w][m] for p in parts]) for m in METRICS}
            for w in range(len(run.windows))]


def score(metrics: list[dict[str, F]], pid: list[dict[str, float]],
          goals: list[float]) -> tuple[F, npt.NDArray[np.bool_]]:
    """(score, meets every count) of each candidate; see the module docstring."""
    n = metrics[0]["iae"].size
    total = np.zeros(n)
    ok = np.ones(n, dtype=bool)
    for m, p, goal in zip(metrics, pid, goals, strict=True):
        viol = np.maximum(0.0, m["overshoot_pct"] / goal - 1.0)
        ratios = np.zeros(n)
        for c in COUNTS:
            ratio = m[c] / p[c]
            viol = viol + np.maximum(0.0, ratio - 1.0)
            ratios += ratio
        s = 10.0 * viol + ratios / len(COUNTS) + m["overshoot_pct"] / goal
        ok &= viol == 0.0
        total += s
    bad = ~np.isfinite(total)
    total[bad] = BAD
    ok &= ~bad
    return total, ok


def pareto_front(x: F, y: F) -> npt.NDArray[np.int64]:
    """Indices of the points not dominated in (x, y), both minimised, sorted by x."""
    good = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    order = good[np.lexsort((y[good], x[good]))]
    front = []
    best_y = math.inf
    for i in order:
        if y[i] < best_y:
            front.append(i)
            best_y = y[i]
    return np.asarray(front, dtype=np.int64)


def search(base: FuzzyPIDParams, scenarios: list[Scenario], dt_s: float, budget: int,
           seed: int = 1, batch: int = 2000,
           progress: Callable[[int, int], None] | None = None) -> SearchResult:
    """Differential evolution of the factors for ``scenarios`` (about ``budget``
    candidates in generations of about ``batch``)."""
    from scipy.optimize import differential_evolution

    run = combine([paper_run(sc, dt_s) for sc in scenarios])
    goals = [overshoot_goal(sc) for sc in scenarios]
    zero = np.zeros(1)
    pid_m = evaluate(base, run, {"kp_scale": zero, "ki_scale": zero, "kd_scale": zero})
    pid = [{m: float(w[m][0]) for m in METRICS} for w in pid_m]
    names = [f[0] for f in FACTORS]
    dims = len(FACTORS) + 1
    popsize = max(1, round(batch / dims))
    pop = popsize * dims
    maxiter = max(0, round(budget / pop) - 1)
    seen_x: list[F] = []
    seen_m: list[list[dict[str, F]]] = []
    seen_s: list[F] = []
    seen_ok: list[npt.NDArray[np.bool_]] = []
    done = [0]
    t0 = time.perf_counter()

    def cost(x: F) -> F:
        x = np.atleast_2d(np.asarray(x, dtype=float).T).T  # (dims, S)
        cols = {name: 10.0 ** x[i] for i, name in enumerate(names)}
        cols["rule_error"] = np.rint(x[-1])
        m = evaluate(base, run, cols)
        s, ok = score(m, pid, goals)
        seen_x.append(x.copy())
        seen_m.append(m)
        seen_s.append(s)
        seen_ok.append(ok)
        done[0] += x.shape[1]
        if progress is not None:
            progress(done[0], pop * (maxiter + 1))
        return s

    bounds = [(lo, hi) for _n, lo, hi in FACTORS] + [(0.0, 1.0)]
    res = differential_evolution(
        cost, bounds, popsize=popsize, maxiter=maxiter, seed=seed, polish=False,
        vectorized=True, updating="deferred", init="sobol" if _pow2(pop) else "latinhypercube",
        integrality=[False] * len(FACTORS) + [True], tol=0.0, atol=0.0,
    )
    seconds = time.perf_counter() - t0
    xs = np.concatenate(seen_x, axis=1)
    factors = {name: 10.0 ** xs[i] for i, name in enumerate(names)}
    factors["rule_error"] = np.rint(xs[-1])
    metrics = [{m: np.concatenate([b[w][m] for b in seen_m]) for m in METRICS}
               for w in range(len(scenarios))]
    s = np.concatenate(seen_s)
    ok = np.concatenate(seen_ok)
    best = int(np.argmin(np.where(ok, s, s + BAD))) if ok.any() else int(np.argmin(s))
    return SearchResult(tuple(sc.name for sc in scenarios), int(xs.shape[1]), seconds,
                        factors, metrics, s, ok, pid, goals, best, int(res.nit),
                        str(res.message))


def _pow2(n: int) -> bool:
    return n > 0 and n & (n - 1) == 0
