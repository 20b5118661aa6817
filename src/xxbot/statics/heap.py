"""Fewer passes of Python's cyclic garbage collector while a sweep runs.

A quasi-static sweep builds a few thousand small objects per station (its results, their
records and audits, the solver's evaluations) and keeps many of them: the collector's young
generation fills every 700 allocations (CPython's default) and its full passes traverse every
tracked object of the process, the compiled kernels' and the imported modules' too (about
136 000 after ``climb`` has run once). Measured 25 Dec (session 26) with ``gc.callbacks`` over
the eight 3-step grid climbs of ``tools/where_time_goes.py`` (after one warm-up climb, one
process): 211 young, 19 middle and 2 full passes, 0.26 s of about 4.9 s, the two full ones
0.18 s.

:func:`fewer_collections` keeps the objects that exist when the sweep starts out of the passes
(:func:`gc.freeze`: they are not garbage a sweep makes) and collects the young generation every
:data:`YOUNG_THRESHOLD` allocations; both are restored when the outermost sweep ends. Nothing is
left uncollected: a cycle the sweep makes is collected at a later pass, one it leaves behind
after the collector is restored. It changes no result: nothing in the statics depends on when
garbage is collected.
"""

from __future__ import annotations

import contextlib
import gc
import threading
from collections.abc import Iterator

#: The young generation's threshold during a sweep (allocations less deallocations of tracked
#: objects between its passes; CPython's default is 700).
YOUNG_THRESHOLD = 10_000

_LOCK = threading.Lock()
#: How many sweeps are running (in any thread), and what the first one changed: the thresholds
#: before it and whether it froze the heap.
_STATE: dict = {"depth": 0, "restore": None}


@contextlib.contextmanager
def fewer_collections() -> Iterator[None]:
    """Run the block with the heap that exists when it starts frozen and the young generation
    collected every :data:`YOUNG_THRESHOLD` allocations; on leaving the outermost such block
    (nested or in other threads: the last one to leave), the thresholds are restored and the
    heap unfrozen. The heap is frozen only where nothing else froze it (a server that froze its
    heap before forking keeps it frozen), and nothing is changed while the collector is
    disabled."""
    with _LOCK:
        _STATE["depth"] += 1
        if _STATE["depth"] == 1 and gc.isenabled():
            old = gc.get_threshold()
            froze = gc.get_freeze_count() == 0
            if froze:
                gc.freeze()
            gc.set_threshold(max(old[0], YOUNG_THRESHOLD), *old[1:])
            _STATE["restore"] = (old, froze)
    try:
        yield
    finally:
        with _LOCK:
            _STATE["depth"] -= 1
            restore = _STATE["restore"] if _STATE["depth"] == 0 else None
            if restore is not None:
                _STATE["restore"] = None
                old, froze = restore
                gc.set_threshold(*old)
                if froze:
                    gc.unfreeze()
