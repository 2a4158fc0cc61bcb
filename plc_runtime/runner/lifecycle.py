"""The one start order of every run, in-process (``runtime``) and split (``split``):

1. **restore**: retained values (and the task states) into the image;
2. **publish**: that image as the first snapshot, so that no client ever reads the initial
   values of retained tags in place of the restored ones;
3. **servers**: start the comm servers (in-process), or wait until the comm process says
   they listen (split): a server start-up (asyncua's takes about half a second of CPU)
   never falls inside a scan cycle;
4. **freeze**: what exists now (modules, the config, the image, the servers' address
   space) is moved out of the garbage collector's passes (``gc.freeze``), which would
   otherwise stall a scan walking it;
5. **deadlines**: the engine's first deadline is now (``ScanEngine.start``).

``started`` is that sequence as a context manager; leaving it gives the heap back to the
collector (``gc.unfreeze``), so an in-process run leaves no process-wide trace.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterator

from ..scan.engine import ScanEngine

__all__ = ["started"]


@contextlib.contextmanager
def started(engine: ScanEngine, servers_up: Callable[[], None]) -> Iterator[None]:
    """Run steps 1-5 (``servers_up`` is step 3: it returns once the servers listen, or
    raises); inside, the engine's deadlines run from the moment after the servers came up."""
    engine.restore()
    first = engine.snapshot()
    for publish in engine.publishers:
        publish(first)
    servers_up()
    gc.collect()
    gc.freeze()
    try:
        engine.start()
        yield
    finally:
        gc.unfreeze()
