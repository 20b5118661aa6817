"""statics.diagnostics.counted_evaluations: the compiled residual evaluations of a block,
counted the same on every run of the same solve, with the Newton kernel restored after."""

from __future__ import annotations

import pytest

from xxbot.description.io import default_robot
from xxbot.statics import kernels
from xxbot.statics.climb import default_staircase
from xxbot.statics.diagnostics import counted_evaluations
from xxbot.statics.equilibrium import StationSolver, solver_solve


def _cold_solve_counted() -> tuple[int, bool]:
    solver = StationSolver(default_robot(), default_staircase("ascend"))
    with counted_evaluations() as evaluations:
        eq = solver_solve(solver, 1.01, None)
    return evaluations[0], eq.audit.success


def test_a_solve_is_counted_the_same_and_the_kernel_restored():
    newton = kernels.newton
    first, verified = _cold_solve_counted()
    assert verified and first >= 1
    assert kernels.newton is newton
    assert _cold_solve_counted()[0] == first


def test_the_kernel_is_restored_after_an_error():
    newton = kernels.newton
    with pytest.raises(RuntimeError), counted_evaluations():
        raise RuntimeError("inside the block")
    assert kernels.newton is newton
