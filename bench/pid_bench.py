"""PIDCompact benchmarks, 1000 loops per scan, every side over the same scans and inputs,
in interleaved rounds (median, min and max of the rounds; CPU time of this process):

- PIDCompactBank (numpy, one array per pin) against 1000 ``simple_pid.PID`` calls. **Not the
  same work**: the bank does PIDCompact's law (setpoint limits, two degrees of freedom,
  filtered D, conditional integration, Disturbance, manual with bumpless return) as array
  operations; simple-pid does its simpler law (P and D on the error, unfiltered D,
  integral clamped to the limits) in Python, and reads the clock at each call.
- 1000 scalar PIDCompact calls, as a program makes them (``PIDInputs(Setpoint=, Input=)``
  built for each call), against the same 1000 simple-pid calls. The block does more per
  call: PV and setpoint monitoring, warnings, modes, Output_PER, Output_PWM, 19 output pins.

Run ``python -m bench.pid_bench``; prints one JSON line per figure. Goals: the bank at
least 10x faster than simple-pid and at most 2 ms per scan; the scalar block at least 0.5x
simple-pid's speed per call.
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from collections.abc import Callable

import numpy as np

from plc_runtime.blocks.pid_bank import PIDCompactBank
from plc_runtime.blocks.pid_compact import PIDCompact, PIDCompactParams, PIDInputs

N_LOOPS = 1000
DT = 0.01
GAIN, TI, TD = 2.0, 5.0, 0.5


def _per_scan(run_scan: Callable[[int], None], scans: int) -> float:
    t0 = time.process_time()
    for k in range(scans):
        run_scan(k)
    return (time.process_time() - t0) / scans


def measure(n: int = N_LOOPS, scans: int = 40, rounds: int = 9) -> dict[str, list[float]]:
    import simple_pid

    rng = np.random.default_rng(0)
    sp = rng.uniform(20.0, 80.0, (scans, n))
    pv = rng.uniform(0.0, 100.0, (scans, n))
    params = PIDCompactParams(Gain=GAIN, Ti=TI, Td=TD, TdFiltRatio=0.0)

    bank = PIDCompactBank.uniform(params, n)

    def bank_scan(k: int) -> None:
        bank.step(sp[k], pv[k], DT)

    # simple-pid's parallel form: Ki = Kp / Ti, Kd = Kp * Td; same limits
    pids = [
        simple_pid.PID(
            GAIN, GAIN / TI, GAIN * TD, setpoint=50.0, sample_time=None, output_limits=(0.0, 100.0)
        )
        for _ in range(n)
    ]
    sp_l, pv_l = sp.tolist(), pv.tolist()

    def simple_scan(k: int) -> None:
        row_sp, row_pv = sp_l[k], pv_l[k]
        for i, pid in enumerate(pids):
            pid.setpoint = row_sp[i]
            pid(row_pv[i], dt=DT)

    scalar = [PIDCompact(params) for _ in range(n)]

    def scalar_scan(k: int) -> None:
        row_sp, row_pv = sp_l[k], pv_l[k]
        for i, pid in enumerate(scalar):
            pid.step(PIDInputs(Setpoint=row_sp[i], Input=row_pv[i]), DT)

    # Interleaved rounds over the same scans: load on the machine hits every side alike.
    runs: dict[str, list[float]] = {"bank_s": [], "simple_pid_s": [], "scalar_s": []}
    for _ in range(rounds):
        runs["bank_s"].append(_per_scan(bank_scan, scans))
        runs["simple_pid_s"].append(_per_scan(simple_scan, scans))
        runs["scalar_s"].append(_per_scan(scalar_scan, scans))
    return runs


def _ms(values: list[float]) -> dict[str, float]:
    return {
        "median_ms": round(statistics.median(values) * 1e3, 4),
        "min_ms": round(min(values) * 1e3, 4),
        "max_ms": round(max(values) * 1e3, 4),
    }


def main() -> None:
    r = measure()
    machine = f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}"
    bank, simple, scalar = (statistics.median(r[k]) for k in ("bank_s", "simple_pid_s", "scalar_s"))
    # per round, the two sides of that round: the spread of the ratio itself
    bank_ratios = [s / b for s, b in zip(r["simple_pid_s"], r["bank_s"], strict=True)]
    scalar_ratios = [s / c for s, c in zip(r["simple_pid_s"], r["scalar_s"], strict=True)]
    lines = [
        {
            "figure": "pid_bank_1000_loops_per_scan (not the same work: see the docstring)",
            "ours": _ms(r["bank_s"]),
            "simple_pid": _ms(r["simple_pid_s"]),
            "ratio_median": round(simple / bank, 1),
            "ratio_min_max": [round(min(bank_ratios), 1), round(max(bank_ratios), 1)],
            "goal": ">= 10x faster and <= 2 ms per scan",
            "met": simple / bank >= 10 and bank <= 2e-3,
            "machine": machine,
        },
        {
            "figure": "pid_scalar_1000_calls_per_scan (speed ratio: simple-pid time / ours)",
            "ours": _ms(r["scalar_s"]),
            "simple_pid": _ms(r["simple_pid_s"]),
            "ours_us_per_call": round(scalar / N_LOOPS * 1e6, 2),
            "simple_pid_us_per_call": round(simple / N_LOOPS * 1e6, 2),
            "ratio_median": round(simple / scalar, 2),
            "ratio_min_max": [round(min(scalar_ratios), 2), round(max(scalar_ratios), 2)],
            "goal": ">= 0.5x simple-pid's speed per call",
            "met": simple / scalar >= 0.5,
            "machine": machine,
        },
    ]
    for line in lines:
        print(json.dumps(line))


if __name__ == "__main__":
    main()
