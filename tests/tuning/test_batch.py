"""The batch simulation of candidates: every candidate's metrics against a scalar re-run
(FuzzyPID and PaperPlant in a plain loop, measured by sim_plant.metrics), and a few
against the scan engine itself."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from plc_runtime.blocks.fuzzy_bank import FuzzyPIDBank
from plc_runtime.blocks.fuzzy_pid import FuzzyConfigError, FuzzyPID, FuzzyPIDInputs, FuzzyPIDState
from plc_runtime.project import load
from plc_runtime.reports.scenario import paper_project, run_scenario
from plc_runtime.tuning.batch import METRICS, combine, paper_run, simulate
from plc_runtime.tuning.search import pareto_front, score
from sim_plant.metrics import step_metrics
from sim_plant.reference import PaperPlant
from sim_plant.scenarios import load_scenarios

SCENARIOS = load_scenarios()
CFG = load(paper_project())
BASE = CFG.programs[0].params.fuzzy
DT = 5e-4


def random_candidates(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"ke": 10 ** rng.uniform(-1, 3, n), "kec": 10 ** rng.uniform(-5, 0, n),
            "kp_scale": 10 ** rng.uniform(-3, 1, n), "ki_scale": 10 ** rng.uniform(-3, 1, n),
            "kd_scale": 10 ** rng.uniform(-3, 1, n),
            "rule_error": rng.choice(["sp_minus_pv", "pv_minus_sp"], n)}


def scalar_rerun(params: object, setpoint: np.ndarray) -> np.ndarray:
    """One candidate alone: the block on the plant, in the engine's order."""
    block = FuzzyPID(params, FuzzyPIDState(primed=True))  # type: ignore[arg-type]
    plant = PaperPlant()
    x = plant.initial_state()
    u = 0.0
    y = np.empty(setpoint.size)
    for k in range(setpoint.size):
        if k:
            x, _ = plant.step(x, u, DT)
        y[k] = x[0]
        u = block.step(FuzzyPIDInputs(float(setpoint[k]), x[0]), DT).output
    return y


def assert_metrics_agree(got: dict[str, float], want: dict[str, float | None]) -> None:
    for m in METRICS:
        w = want[m]
        if w is None or not math.isfinite(w):
            assert math.isnan(got[m]), m
        else:
            assert got[m] == pytest.approx(w, rel=1e-9, abs=1e-12), m


def test_every_candidate_agrees_with_a_scalar_rerun() -> None:
    run = paper_run(SCENARIOS["paper-a"], DT)
    cols = random_candidates(16, seed=7)
    bank = FuzzyPIDBank.candidates(BASE, **cols)
    res = simulate(bank, run)[0]
    t = np.arange(run.steps) * DT
    finite = 0
    for i in range(bank.n):
        y = scalar_rerun(bank.instance_params(i), run.setpoint)
        if not np.all(np.isfinite(y)):
            assert all(math.isnan(res[m][i]) for m in METRICS)
            continue
        finite += 1
        want = step_metrics(t, y, run.setpoint, t_step=0.0, final=5.0).as_dict()
        assert_metrics_agree({m: float(res[m][i]) for m in METRICS}, want)
    assert finite >= 8  # the check covered real responses


def test_candidates_agree_with_the_scan_engine_on_both_scenarios() -> None:
    runs = [paper_run(SCENARIOS[s], DT) for s in ("paper-a", "paper-b")]
    both = combine(runs)
    assert both.steps == 8000 and [w.k0 for w in both.windows] == [0, 4000]
    cols = random_candidates(2, seed=11)
    bank = FuzzyPIDBank.candidates(BASE, **cols)
    res = simulate(bank, both)
    prog = CFG.programs[0]
    for i in range(bank.n):
        p = bank.instance_params(i)
        cfg = replace(CFG, programs=(replace(prog, params=replace(prog.params, fuzzy=p)),))
        for w, name in enumerate(("paper-a", "paper-b")):
            want = run_scenario(SCENARIOS[name], cfg, controller="fuzzy").metrics
            assert_metrics_agree({m: float(res[w][m][i]) for m in METRICS}, want)


def test_zero_scales_are_the_pid() -> None:
    zero = np.zeros(1)
    bank = FuzzyPIDBank.candidates(BASE, kp_scale=zero, ki_scale=zero, kd_scale=zero)
    res = simulate(bank, paper_run(SCENARIOS["paper-a"], DT))[0]
    want = run_scenario(SCENARIOS["paper-a"], controller="pid").metrics
    assert_metrics_agree({m: float(res[m][0]) for m in METRICS}, want)


def test_candidate_columns_are_checked() -> None:
    with pytest.raises(FuzzyConfigError, match="no candidate column"):
        FuzzyPIDBank.candidates(BASE, kx=np.ones(2))
    with pytest.raises(FuzzyConfigError, match="same length"):
        FuzzyPIDBank.candidates(BASE, ke=np.ones(2), kec=np.ones(3))
    with pytest.raises(FuzzyConfigError, match="ke must be > 0"):
        FuzzyPIDBank.candidates(BASE, ke=np.array([1.0, 0.0]))
    with pytest.raises(FuzzyConfigError, match="finite numbers >= 0"):
        FuzzyPIDBank.candidates(BASE, kp_scale=np.array([-1.0]))
    with pytest.raises(FuzzyConfigError, match="rule_error"):
        FuzzyPIDBank.candidates(BASE, rule_error=np.array(["up"]))


def test_pareto_front_by_hand() -> None:
    x = np.array([1.0, 2.0, 3.0, 2.5, 1.5, np.nan])
    y = np.array([5.0, 3.0, 1.0, 4.0, 5.5, 0.0])
    # (1,5) (2,3) (3,1) are not dominated; (2.5,4) by (2,3); (1.5,5.5) by (1,5)
    assert pareto_front(x, y).tolist() == [0, 1, 2]


def test_score_meets_counts_only_when_all_are_met() -> None:
    pid = [{"overshoot_pct": 16.0, "peak_time_s": 0.04, "rise_time_s": 0.012,
            "settling_time_s": 0.12, "iae": 0.06}]
    m = [{"overshoot_pct": np.array([4.0, 4.0, 6.0, np.nan]),
          "peak_time_s": np.array([0.02, 0.05, 0.02, 0.02]),
          "rise_time_s": np.array([0.01, 0.01, 0.01, 0.01]),
          "settling_time_s": np.array([0.05, 0.05, 0.05, 0.05]),
          "iae": np.array([0.03, 0.03, 0.03, 0.03])}]
    s, ok = score(m, pid, [5.0])
    assert ok.tolist() == [True, False, False, False]
    assert s[0] < 2.0 < s[1] and s[3] == 1e6
