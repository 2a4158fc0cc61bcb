"""Child of the shared-memory test: publishes consistent snapshots as fast as it can, for
the seconds given or until SIGTERM, then prints how many it published."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from plc_runtime.image.iectypes import IecType
from plc_runtime.image.tags import Layout, ProcessImage
from plc_runtime.image.tagspec import TagSpec
from plc_runtime.runner.shm import ShmSnapshots

SPECS = [TagSpec(f"r{i}", IecType.REAL) for i in range(64)] + [
    TagSpec(f"l{i}", IecType.LREAL) for i in range(16)] + [TagSpec("n", IecType.UDINT)]


def main() -> None:
    layout = Layout(SPECS)
    shm = ShmSnapshots(layout, ["main"], name=sys.argv[1], foreign=True)
    img = ProcessImage(layout)
    end = time.monotonic() + float(sys.argv[2])
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(True))
    n = 0
    while time.monotonic() < end and not stop:
        n += 1
        for i in range(64):
            img.set(f"r{i}", float(n % 1_000_000))
        for i in range(16):
            img.set(f"l{i}", float(n))
        img.set("n", n)
        shm.publish(img.freeze(cycle=n, t_s=n * 0.01, wall_time=0.0, task="main",
                               faults=frozenset({"r3"}) if n % 2 else frozenset()))
    shm.close()
    print(n, flush=True)


if __name__ == "__main__":
    main()
