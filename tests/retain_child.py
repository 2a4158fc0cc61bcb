"""Child process of the retain crash test: prints what it restored, then counts until killed.

Usage: python tests/retain_child.py PROJECT.yaml DATA_DIR
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from plc_runtime.project.loader import load, with_overrides
from plc_runtime.scan.clock import RealClock
from plc_runtime.scan.engine import ScanEngine

NAMES = ("r.n", "r.half", "r.odd")


def main() -> None:
    cfg = with_overrides(load(sys.argv[1]), data_dir=Path(sys.argv[2]))
    eng = ScanEngine(cfg, RealClock(), retain=True, retain_in_background=True)

    def committed(seq: int, values: dict[str, object]) -> None:
        print("COMMIT", seq, json.dumps(values), flush=True)

    eng.start()  # restores; the first commit comes at the first housekeeping
    assert eng.retain is not None
    eng.retain.on_commit = committed
    snap = eng.image.values()
    print("RESTORED", eng.retain.seq, json.dumps({n: snap[n] for n in NAMES}), flush=True)
    while True:
        eng.step()


if __name__ == "__main__":
    main()
