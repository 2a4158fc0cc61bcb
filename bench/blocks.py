"""Block benchmarks, side by side in one run: 1000 PIDCompact loops per scan (vectorised)
vs 1000 simple-pid calls (goal >= 10x faster, <= 2 ms per scan; not the same work, see
pid_bench), and 1000 scalar PIDCompact calls vs the same (goal >= 0.5x its speed); one
FuzzyPID evaluation vs scikit-fuzzy's ControlSystemSimulation with the same 49 rules
(goal >= 1000x), with the largest output difference over a grid.

    python -m bench.blocks
"""

from __future__ import annotations

import sys

from . import fuzzy_bench, pid_bench


def main(argv: list[str] | None = None) -> int:
    pid_bench.main()
    fuzzy_bench.main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
