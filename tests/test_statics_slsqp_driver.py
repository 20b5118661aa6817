"""SciPy's SLSQP driven directly (:mod:`xxbot.statics.slsqp_driver`) against
``scipy.optimize.minimize(method="SLSQP")``: the same iterates, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics import slsqp_driver
from xxbot.statics.equilibrium import get_solver
from xxbot.statics.slsqp_driver import minimize_slsqp

needs_routine = pytest.mark.skipif(not slsqp_driver._DIRECT_OK[0],
                                   reason="this SciPy has no SLSQP routine to drive directly")


def _disc(z):
    """min (x - 2)^2 + (y - 1)^2 subject to x^2 + y^2 <= 1: the point (2, 1) / sqrt(5)."""
    f = (z[0] - 2.0) ** 2 + (z[1] - 1.0) ** 2
    g = np.array([2.0 * (z[0] - 2.0), 2.0 * (z[1] - 1.0)])
    c = np.array([1.0 - z[0] ** 2 - z[1] ** 2])
    return f, g, c, np.array([[-2.0 * z[0], -2.0 * z[1]]])


@pytest.mark.parametrize("direct", [True, False])
def test_analytic_minimum_on_the_constraint(direct):
    run = minimize_slsqp(_disc, np.array([0.1, -0.3]), maxiter=100, ftol=1e-12, direct=direct)
    assert run.success, run.message
    np.testing.assert_allclose(run.x, np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-8)


@needs_routine
def test_same_iterates_as_minimize_on_the_analytic_problem():
    a = minimize_slsqp(_disc, np.array([0.1, -0.3]), maxiter=100, ftol=1e-12)
    b = minimize_slsqp(_disc, np.array([0.1, -0.3]), maxiter=100, ftol=1e-12, direct=False)
    assert a.direct and not b.direct
    assert a.x.tobytes() == b.x.tobytes()
    assert (a.status, a.iterations) == (b.status, b.iterations)


@needs_routine
@pytest.mark.parametrize("s, kick", [(0.60, 0.0), (0.98, 0.05), (1.18, -0.05)])
def test_same_iterates_as_minimize_on_the_sweeps_energy(s, kick):
    """The fallback's problem (energy of eq. 10, track, gaps, stops; ``x_A = s``) from a pose
    off its minimum: the direct loop and ``minimize`` end on the same bits, with the same exit
    mode (here 8, a line search that found no descent, at 0.60 and 0.98 m, and 9, the
    iteration limit, at 1.18 m: the modes the sweep's fallbacks end with)."""
    solver = get_solver(default_robot(), Terrain.staircase(0.14, 0.25, 4))
    q0 = solver.initial_guess(s)
    q0[2:] += kick

    def evaluate(z):
        E, g, val, jac = solver.energy_and_constraints(np.concatenate([[s], z]))
        return E, g[1:], val, jac[:, 1:]

    a = minimize_slsqp(evaluate, q0[1:], maxiter=80, ftol=1e-12)
    b = minimize_slsqp(evaluate, q0[1:], maxiter=80, ftol=1e-12, direct=False)
    assert a.x.tobytes() == b.x.tobytes()
    assert (a.status, a.iterations) == (b.status, b.iterations)
    assert a.iterations > 1


def test_refused_routine_falls_back_to_minimize(monkeypatch):
    """Where SciPy's routine does not take the call, ``minimize`` solves it, and later calls
    go there directly."""
    def refuse(*args):
        raise TypeError("another interface")

    monkeypatch.setattr(slsqp_driver, "_ROUTINE", refuse)
    monkeypatch.setattr(slsqp_driver, "_DIRECT_OK", [True])
    run = minimize_slsqp(_disc, np.array([0.1, -0.3]), maxiter=100, ftol=1e-12)
    assert not run.direct and run.success
    assert slsqp_driver._DIRECT_OK == [False]
    np.testing.assert_allclose(run.x, np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-8)
