"""``python -m bench``: every benchmark, side by side comparisons, one JSON line per figure.

    python -m bench              # all but the soak (about 10 minutes)
    python -m bench --quick      # shorter runs, for a smoke test (about 3 minutes)
    python -m bench --only load startup
    python -m bench.soak         # the 10-minute soak, separately
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time

BENCHES: dict[str, tuple[list[str], list[str]]] = {
    # module of bench/: (full args, quick args); each has main(argv) -> int
    "scan_timing": ([], ["--rounds", "2", "--seconds", "2"]),
    "load": ([], ["--seconds", "6", "--rounds", "1"]),
    "modbus": ([], ["--rounds", "2", "--seconds", "1"]),
    "opcua": ([], ["--reps", "10", "--seconds", "5"]),
    "opcua_history": ([], ["--rounds", "2"]),
    "blocks": ([], []),
    "sim_speed": ([], []),
    "startup": ([], ["--runs", "2"]),
    "write_ack": ([], ["--rounds", "2", "--writes", "100"]),
    "tune_bench": ([], ["--sizes", "1000", "--rounds", "1", "--scalar", "3"]),
    "st_scan": ([], ["--rounds", "3", "--scans", "5000"]),
    # needs Debian's mosquitto; the 20 robots: python -m bench.mqtt_fleet --robots 20
    "mqtt_fleet": (["--robots", "5"], ["--robots", "2", "--seconds", "3"]),
    "web_latency": ([], ["--seconds", "5"]),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", nargs="+", choices=sorted(BENCHES))
    args = ap.parse_args()
    for name in args.only or list(BENCHES):
        full, quick = BENCHES[name]
        t0 = time.monotonic()
        print(f"# {name}", file=sys.stderr, flush=True)
        importlib.import_module(f"bench.{name}").main(quick if args.quick else full)
        print(f"# {name}: {time.monotonic() - t0:.0f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
