"""Benchmark: FuzzyPID's run-time path against scikit-fuzzy's ControlSystemSimulation.

Both sides get the same 49 rules (the paper's Table 1), the same seven triangular sets on
[-6, 6] and the same 1201-point output universe. Printed, one JSON object per line:

* ``fuzzy_eval``: one inference (our query-table lookup) vs one ``compute()``: *not* the
  same work (a table lookup against a full inference); the like-for-like row is
* ``fuzzy_infer``: one exact online inference (``infer``: rule strengths, min/max
  aggregation and the 1201-point centroid, as scikit-fuzzy does) vs one ``compute()``, on
  the same points, with the largest difference in % of the output span;
* ``fuzzy_step``: one whole FuzzyPID step (PID law included) vs one ``compute()``;
* ``fuzzy_bank``: 1000 instances stepped by FuzzyPIDBank vs 1000 FuzzyPID steps;
* ``fuzzy_accuracy``: the largest output difference from scikit-fuzzy over a grid of
  inputs, for the table and for the reference ``infer`` (scikit-fuzzy integrates the
  piecewise-linear aggregate exactly; ours sums the 1201 samples, as MATLAB does);
* ``fuzzy_table_build``: the one-off cost of building the query table.

Run: ``python -m bench.fuzzy_bench``.
"""

from __future__ import annotations

import json
import platform
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from plc_runtime.blocks.fuzzy_bank import FuzzyPIDBank
from plc_runtime.blocks.fuzzy_infer import KnowledgeBase, infer_many
from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDParams, infer
from plc_runtime.blocks.fuzzy_rules import PAPER_RULES, SET_NAMES
from plc_runtime.blocks.fuzzy_table import lookup, lookup_array, query_table

GAINS = ("kp", "ki", "kd")


def skfuzzy_simulation() -> Any:
    """scikit-fuzzy's version of the paper's fuzzy system."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    u = np.linspace(-6.0, 6.0, 1201)
    e = ctrl.Antecedent(u, "e")
    ec = ctrl.Antecedent(u, "ec")
    outs = [ctrl.Consequent(u, g, defuzzify_method="centroid") for g in GAINS]
    for var in (e, ec, *outs):
        for i, name in enumerate(SET_NAMES):
            peak = -6.0 + 2.0 * i
            var[name] = fuzz.trimf(u, [max(peak - 2.0, -6.0), peak, min(peak + 2.0, 6.0)])
    idx = PAPER_RULES.indices
    rules = [
        ctrl.Rule(e[SET_NAMES[j]] & ec[SET_NAMES[i]],
                  tuple(outs[g][SET_NAMES[idx[g, i, j]]] for g in range(3)))
        for i in range(7) for j in range(7)
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def sk_eval(sim: Any, e_q: float, ec_q: float) -> tuple[float, float, float]:
    sim.input["e"] = e_q
    sim.input["ec"] = ec_q
    sim.compute()
    return sim.output["kp"], sim.output["ki"], sim.output["kd"]


def per_call_s(fn: Callable[[int], object], n: int, repeat: int = 3) -> float:
    """Best of ``repeat`` timings of n calls, seconds per call."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for k in range(n):
            fn(k)
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def emit(**fields: object) -> None:
    print(json.dumps(fields), flush=True)


def main() -> None:
    rng = np.random.default_rng(1)
    pts = rng.uniform(-6.0, 6.0, size=(4096, 2))
    kb = KnowledgeBase(PAPER_RULES)

    query_table.cache_clear()
    t0 = time.perf_counter()
    table = query_table(kb)
    emit(figure="fuzzy_table_build", seconds=round(time.perf_counter() - t0, 3),
         refined_cells=table.refined_cells, kbytes=table.nbytes // 1024)

    sim = skfuzzy_simulation()
    n_sk = 20
    t_sk = per_call_s(lambda k: sk_eval(sim, *pts[k % 4096]), n_sk)
    t_ours = per_call_s(lambda k: lookup(table, *pts[k % 4096]), 20000)
    emit(figure="fuzzy_eval", ours_us=round(t_ours * 1e6, 2), skfuzzy_us=round(t_sk * 1e6, 1),
         ratio=round(t_sk / t_ours), goal=">= 1000")

    infer(0.0, 0.0, kb)  # builds its precomputed matrices once, like the table above
    t_inf = per_call_s(lambda k: infer(pts[k % 4096][0], pts[k % 4096][1], kb), 4000)
    sk_pts = np.array([sk_eval(sim, *pts[k]) for k in range(40)]).T
    inf_pts = np.array([infer(pts[k][0], pts[k][1], kb) for k in range(40)]).T
    inf_span = 12.0  # the output universe [-6, 6]
    emit(figure="fuzzy_infer", ours_us=round(t_inf * 1e6, 2), skfuzzy_us=round(t_sk * 1e6, 1),
         ratio=round(t_sk / t_inf), goal=">= 1000", points=40,
         max_diff_pct_span=round(float(np.abs(inf_pts - sk_pts).max() / inf_span * 100), 4))

    block = FuzzyPID(FuzzyPIDParams(kp0=1.0, ki0=0.5, kd0=0.05, output_lower=-100.0))
    inputs = [FuzzyPIDInputs(setpoint=float(a), pv=float(b) / 5.0) for a, b in pts]
    t_step = per_call_s(lambda k: block.step(inputs[k % 4096], 0.01), 20000)
    emit(figure="fuzzy_step", ours_us=round(t_step * 1e6, 2), skfuzzy_us=round(t_sk * 1e6, 1),
         ratio=round(t_sk / t_step), goal=">= 1000")

    bank = FuzzyPIDBank(block.params, n=1000)
    sp = rng.uniform(-1, 1, 1000)
    t_bank = per_call_s(lambda k: bank.step(sp, 0.001 * k, 0.01), 300)
    emit(figure="fuzzy_bank", instances=1000, bank_ms=round(t_bank * 1e3, 3),
         scalar_loop_ms=round(t_step * 1e6, 2),  # 1000 steps of t_step s
         ratio=round(t_step * 1000 / t_bank, 1))

    # scikit-fuzzy needs ~0.1 s a point, so the grid is the 13 integer points per axis
    # plus random points.
    g = np.linspace(-6.0, 6.0, 13)
    grid = [(a, b) for a in g for b in g] + [tuple(p) for p in pts[:60]]
    sk = np.array([sk_eval(sim, a, b) for a, b in grid]).T
    e_arr, ec_arr = np.array(grid).T
    ours = lookup_array(table, e_arr, ec_arr)
    ref = infer_many(kb, e_arr, ec_arr)
    span = sk.max(axis=1) - sk.min(axis=1)
    emit(figure="fuzzy_accuracy", points=len(grid),
         table_vs_skfuzzy_max=round(float(np.abs(ours - sk).max()), 5),
         table_vs_skfuzzy_pct_span=round(float((np.abs(ours - sk).max(axis=1) / span).max() * 100),
                                         3),
         infer_vs_skfuzzy_max=round(float(np.abs(ref - sk).max()), 6),
         table_vs_infer_pct_span=round(float((np.abs(ours - ref).max(axis=1) / span).max() * 100),
                                       3))
    emit(figure="fuzzy_machine", python=platform.python_version(), machine=platform.machine(),
         numpy=np.__version__)


if __name__ == "__main__":
    main()
