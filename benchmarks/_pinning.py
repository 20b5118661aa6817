"""Pin a benchmark to one CPU, the idlest one (shared by the benchmark scripts).

On a shared machine the other jobs then disturb the timing least. Imports nothing heavy, so a
benchmark can pin itself before numpy is imported.
"""

from __future__ import annotations

import os
import time


def idle_times() -> dict[int, int]:
    """Idle plus iowait jiffies of every CPU, from ``/proc/stat``."""
    out = {}
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("cpu") and line[3].isdigit():
                name, *vals = line.split()
                out[int(name[3:])] = int(vals[3]) + int(vals[4])  # idle + iowait
    return out


def pin_one_core() -> str:
    """Pin this process to the allowed CPU that was idlest over the last 0.3 s; returns what
    was done, for the benchmark's header."""
    try:
        allowed = sorted(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return "not pinned (no sched_setaffinity)"
    try:
        a = idle_times()
        time.sleep(0.3)
        b = idle_times()
        cpu = max(allowed, key=lambda c: b.get(c, 0) - a.get(c, 0))
    except (OSError, ValueError, IndexError):
        cpu = allowed[-1]
    os.sched_setaffinity(0, {cpu})
    return f"pinned to CPU {cpu} of {len(allowed)}"
