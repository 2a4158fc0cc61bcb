"""Benchmark: the spray plant step against scipy's ODE solvers, and the sim driver's cost.

1. ``plant_step``: 20 s of the default plant at 10 ms scans, pump command changing every
   scan (as in closed loop) and two sections switching. Ours: ``SprayPlant.step`` per
   scan. Comparison: ``scipy.integrate.solve_ivp`` (LSODA, rtol 1e-6) over each scan
   interval with the same held inputs, the way a simulator built on scipy would step it.
   Prints the time per scan of each, the ratio, and the largest pressure difference.
2. ``sim_driver``: engine cycles of the default project (hmi_tags.yaml) with the ``sim``
   driver against the same with the ``none`` driver (no plant), so the difference is what
   the plant, the sensors and the tag traffic cost per scan.

Run: ``.venv/bin/python bench/plant_step.py`` (prints JSON lines).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from plc_runtime.default_project import PROJECT_FILE
from plc_runtime.io.sim import SimDriver
from plc_runtime.testing import PlcHarness
from sim_plant.hydraulics import relief_flow_lpm
from sim_plant.pump import pump_flow_lpm
from sim_plant.spray import SprayInputs, SprayPlant, SprayPlantParams

DT = 0.01
SECONDS = 20.0
ROOT = Path(__file__).resolve().parents[1]


def script(n: int) -> list[tuple[float, tuple[bool, bool, bool]]]:
    rng = np.random.default_rng(1)
    out = []
    for i in range(n):
        t = i * DT
        cmd = (55.0 if t < 5 else 75.0 if t < 12 else 60.0) + float(rng.normal(0.0, 0.5))
        secs = (True, True, True) if t < 8 or t >= 15 else (True, False, True)
        out.append((cmd, secs))
    return out


def ours(steps: list[tuple[float, tuple[bool, bool, bool]]]) -> tuple[float, np.ndarray]:
    plant = SprayPlant()
    base = plant.inputs(0.0)
    st = plant.initial_state()
    p = np.empty(len(steps))
    t0 = time.process_time()
    sections = base.sections
    for i, (cmd, secs) in enumerate(steps):
        if secs != sections:
            sections = secs
        st, out = plant.step(st, SprayInputs(cmd, sections, base.bypass_open, base.clog), DT)
        p[i] = out.pressure_bar
    return time.process_time() - t0, p


def scipy_run(steps: list[tuple[float, tuple[bool, bool, bool]]]) -> tuple[float, np.ndarray]:
    prm = SprayPlantParams()
    k_sec = [n * prm.boom.k for n in prm.boom.sections]
    kb = prm.bypass.k_full_lpm_per_sqrt_bar * prm.bypass.opening
    c60 = 60.0 * prm.pipe.compliance_l_per_bar

    def rhs(_t: float, x: np.ndarray, u: float, cmds: tuple[float, ...]) -> list[float]:
        s, pr, *v = x
        pr = max(pr, 0.0)
        k = kb + sum(vj * kj for vj, kj in zip(v, k_sec, strict=True))
        q = pump_flow_lpm(prm.pump, s, pr) - k * math.sqrt(pr) - relief_flow_lpm(prm.relief, pr)
        dv = [(c - vj) / prm.valve_tau_s for c, vj in zip(cmds, v, strict=True)]
        return [(u - s) / prm.pump.drive_tau_s, q / c60, *dv]

    x = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
    p = np.empty(len(steps))
    t0 = time.process_time()
    for i, (cmd, secs) in enumerate(steps):
        cmds = tuple(1.0 if c else 0.0 for c in secs)
        sol = solve_ivp(
            rhs, (0.0, DT), x, method="LSODA", rtol=1e-6, atol=1e-9, args=(cmd / 100.0, cmds)
        )
        x = sol.y[:, -1]
        p[i] = x[1]
    return time.process_time() - t0, p


def engine_us_per_cycle(driver: object) -> float:
    plc = PlcHarness(PROJECT_FILE, driver=driver)  # type: ignore[arg-type]
    plc.run_for(2.0)
    best = math.inf
    for _ in range(5):
        t0 = time.process_time()
        plc.run_for(10.0)
        best = min(best, time.process_time() - t0)
    plc.close()
    return best / 1000 * 1e6


def main() -> None:
    steps = script(round(SECONDS / DT))
    t_ours, p_ours = ours(steps)
    t_scipy, p_scipy = scipy_run(steps)
    n = len(steps)
    print(
        json.dumps(
            {
                "bench": "plant_step",
                "scans": n,
                "ours_us_per_scan": round(t_ours / n * 1e6, 2),
                "scipy_lsoda_us_per_scan": round(t_scipy / n * 1e6, 2),
                "ratio_scipy_over_ours": round(t_scipy / t_ours, 1),
                "max_pressure_difference_bar": float(np.max(np.abs(p_ours - p_scipy))),
            }
        )
    )
    sim = min(engine_us_per_cycle(SimDriver()) for _ in range(2))
    none = min(engine_us_per_cycle("none") for _ in range(2))
    print(
        json.dumps(
            {
                "bench": "sim_driver",
                "engine_cycle_us_with_sim": round(sim, 2),
                "engine_cycle_us_without_plant": round(none, 2),
                "sim_driver_us_per_scan": round(sim - none, 2),
                "realtime_factor_with_sim_at_10ms": round(10_000 / sim, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
