"""Benchmark: candidate closed-loop simulations of paper-a per minute, batch vs scalar.

Each candidate is the full paper-a scenario: 2 s at the project's 0.5 ms sample time,
4000 steps of the fuzzy PID on G(s) = 43956 / (0.0037 s² + s), with its step metrics.

* ``tune_batch``: ``plc_runtime.tuning.batch.simulate`` over a FuzzyPIDBank of N random
  candidates (the search's inner loop), for several N; wall and CPU time;
* ``tune_scalar``: the same candidates one at a time, FuzzyPID.step and PaperPlant.step
  in a Python loop and ``sim_plant.metrics.step_metrics`` (the scalar re-run of the tests);
* ``tune_engine``: one candidate through the scan engine (``run_scenario``), for scale.

The machine is shared: wall time counts the time other processes take the CPU, CPU time
(``time.process_time``) only ours; both are printed, with the load average.

Run: ``python -m bench.tune_bench [--sizes 1000 4000 8000] [--rounds 3]``.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from plc_runtime.blocks.fuzzy_bank import FuzzyPIDBank
from plc_runtime.blocks.fuzzy_pid import FuzzyPID, FuzzyPIDInputs, FuzzyPIDState
from plc_runtime.project import load
from plc_runtime.reports.scenario import paper_project, run_scenario
from plc_runtime.tuning.batch import paper_run, simulate
from sim_plant.metrics import step_metrics
from sim_plant.reference import PaperPlant
from sim_plant.scenarios import load_scenarios

from .common import emit, machine

DT = 5e-4


def candidates(n: int, seed: int = 1) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"ke": 10 ** rng.uniform(-1, 3, n), "kec": 10 ** rng.uniform(-5, 0, n),
            "kp_scale": 10 ** rng.uniform(-3, 1, n), "ki_scale": 10 ** rng.uniform(-3, 1, n),
            "kd_scale": 10 ** rng.uniform(-3, 1, n),
            "rule_error": rng.choice(["sp_minus_pv", "pv_minus_sp"], n)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000, 8000])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scalar", type=int, default=20, help="candidates run one at a time")
    args = ap.parse_args(argv)
    sc = load_scenarios()["paper-a"]
    cfg = load(paper_project())
    base = cfg.programs[0].params.fuzzy
    run = paper_run(sc, DT)
    emit("tune_machine", **machine(), load_average=os.getloadavg())
    for n in args.sizes:
        walls, cpus = [], []
        for r in range(args.rounds):
            bank = FuzzyPIDBank.candidates(base, **candidates(n, seed=r))
            w0, c0 = time.perf_counter(), time.process_time()
            simulate(bank, run)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        per_min = [60.0 * n / w for w in walls]
        per_min_cpu = [60.0 * n / c for c in cpus]
        emit("tune_batch", candidates=n, steps=run.steps,
             per_min_wall_median=round(float(np.median(per_min))),
             per_min_wall=[round(x) for x in per_min],
             per_min_cpu_median=round(float(np.median(per_min_cpu))),
             per_min_cpu=[round(x) for x in per_min_cpu], load_average=os.getloadavg())
    cols = candidates(args.scalar, seed=99)
    bank = FuzzyPIDBank.candidates(base, **cols)
    t = np.arange(run.steps) * DT
    w0, c0 = time.perf_counter(), time.process_time()
    for i in range(args.scalar):
        block = FuzzyPID(bank.instance_params(i), FuzzyPIDState(primed=True))
        plant = PaperPlant()
        x = plant.initial_state()
        u = 0.0
        y = np.empty(run.steps)
        for k in range(run.steps):
            if k:
                x, _ = plant.step(x, u, DT)
            y[k] = x[0]
            u = block.step(FuzzyPIDInputs(float(run.setpoint[k]), x[0]), DT).output
        if np.all(np.isfinite(y)):
            step_metrics(t, y, run.setpoint, t_step=0.0, final=5.0)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    emit("tune_scalar", candidates=args.scalar, per_min_wall=round(60.0 * args.scalar / wall),
         per_min_cpu=round(60.0 * args.scalar / cpu), load_average=os.getloadavg())
    w0, c0 = time.perf_counter(), time.process_time()
    run_scenario(sc, controller="fuzzy")
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    emit("tune_engine", per_min_wall=round(60.0 / wall, 1), per_min_cpu=round(60.0 / cpu, 1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
