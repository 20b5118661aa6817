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


def cpu_model() -> str:
    """The CPU's model name, family and model numbers and whether it has AVX-512, from
    ``/proc/cpuinfo`` (``platform.processor()`` elsewhere): a virtual machine's model name may
    be only the vendor's line ("AMD EPYC")."""
    info: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break  # the first CPU's block
                key, _, value = line.partition(":")
                info[key.strip()] = value.strip()
    except OSError:
        pass
    if "model name" in info:
        avx512 = "AVX-512" if "avx512f" in info.get("flags", "").split() else "no AVX-512"
        return (f"{info['model name']} (family {info.get('cpu family', '?')}, model "
                f"{info.get('model', '?')}, {avx512})")
    import platform

    return platform.processor() or platform.machine()


def python_reference_ms() -> float:
    """Best of five timings of ``sum(i * i for i in range(10**6))`` [ms]: how fast this machine
    runs plain Python, so that the absolute numbers of two machines can be compared (125 ms
    on the 2 GHz AMD EPYC of 23-24 Dec 2026, 33 ms on the AVX-512 AMD EPYC of 24 Dec late)."""
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        sum(i * i for i in range(10**6))
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def machine_line() -> str:
    """``machine: <CPU model>, <n> CPUs; plain Python reference (...) <ms> ms`` for a
    benchmark's header (:func:`cpu_model`, :func:`python_reference_ms`)."""
    return (f"machine: {cpu_model()}, {os.cpu_count()} CPUs; plain Python reference "
            f"(sum of 10**6 squares) {python_reference_ms():.1f} ms")
