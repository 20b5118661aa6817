"""What the statics' work costs, for whoever measures it (``benchmarks/``, ``tools/``); the
solver itself does not use this module."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from xxbot.statics import kernels


@contextlib.contextmanager
def counted_evaluations() -> Iterator[list[int]]:
    """Count the compiled residual evaluations made within the block.

    Every Newton run of the solver is one call of :func:`xxbot.statics.kernels.newton` (the
    solver calls it through its module), which reports its evaluations; within the block
    that function is wrapped so that they are added up in the yielded one-element list
    (about a microsecond a run), and it is restored after. At a fixed BLAS thread count the
    count of a climb is the same on every run of the same code, where its time moves with the
    machine.
    """
    total = [0]
    newton = kernels.newton

    def counted(*args):
        out = newton(*args)
        total[0] += out[3]
        return out

    kernels.newton = counted
    try:
        yield total
    finally:
        kernels.newton = newton
