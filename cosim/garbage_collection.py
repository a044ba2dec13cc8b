"""Garbage collection of a `cosim run`: none during start-up, the start-up heap frozen for the
stepping loop, and none at interpreter exit.

Start-up (numpy, scipy, numba, pydantic, the FMUs' modules, validation, planning, the state probe)
leaves about a million objects that live until the process ends, and almost no cyclic garbage.
Python's collector traversed them all in each full collection: ~0.55 s of collections during the
start-up of Example 2 and ~0.5 s more in the collections of interpreter finalisation, a third of
what the process spent outside its stepping loop. So `cosim run` starts with the collector off
(`deferred`); just before the first step (`stepping`) the start-up heap is frozen (`gc.freeze`:
later collections skip it) and the collector is on again, so the loop collects its own cycles as
before; and at exit the heap is frozen again so that finalisation does not traverse it.

Outside `deferred` (cosim used as a library, sweeps) nothing changes: `stepping` does nothing.
"""

from __future__ import annotations

import atexit
import gc
from collections.abc import Iterator
from contextlib import contextmanager

_deferred = False  # inside `deferred`, the collector off, start-up not yet frozen
_froze = False  # `stepping` froze the heap (undone when `deferred` ends)
_exit_freeze_registered = False


@contextmanager
def deferred() -> Iterator[None]:
    """The collector off until `stepping` (or the end of the block); its state restored afterwards."""
    global _deferred, _froze, _exit_freeze_registered
    was_enabled = gc.isenabled()
    if not _exit_freeze_registered:
        atexit.register(gc.freeze)  # finalisation then skips the heap alive at exit
        _exit_freeze_registered = True
    gc.disable()
    _deferred, _froze = True, False
    try:
        yield
    finally:
        if _froze:
            gc.unfreeze()  # a caller in the same process (tests) gets its heap collected again
        _deferred, _froze = False, False
        (gc.enable if was_enabled else gc.disable)()


def stepping() -> None:
    """Before the first step of a run: freeze what start-up left, collect again (inside `deferred`)."""
    global _deferred, _froze
    if _deferred:
        _deferred, _froze = False, True
        gc.freeze()
        gc.enable()
