"""The descent of the paper's staircase: the sweep's recovery of a failed station from the same
state one step up the flight (translation invariance of the equilibrium on a regular flight)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.statics.climb import _terrain_period, _translated, default_staircase
from xxbot.statics.equilibrium import get_solver, solver_solve

ROBOT = default_robot()
DOWN = default_staircase("descend")


def test_the_period_of_a_regular_flight():
    solver = get_solver(ROBOT, DOWN)
    d, dchain = _terrain_period(solver)
    assert d == pytest.approx([0.25, -0.14], abs=1e-12)  # one step down: run, -rise
    assert dchain != 0
    up = get_solver(ROBOT, default_staircase("ascend"))
    assert _terrain_period(up)[0] == pytest.approx([0.25, 0.14], abs=1e-12)


def test_the_same_state_one_step_further_down_is_an_equilibrium():
    """The robot lying on the nosings (cold start at x_A = 1.32 m), moved a step down (1.57 m)
    and again (1.82 m): each is verified, and where the terrain under the robot repeats (1.57
    -> 1.82 m) the equilibrium is the same one translated: the same angles, tensions and
    terrain forces, the pose moved by (run, -rise), the potential energy lower by W rise."""
    solver = get_solver(ROBOT, DOWN)
    period = _terrain_period(solver)
    e1 = solver_solve(solver, 1.32, None)
    assert e1.success, e1.message
    e2 = solver_solve(solver, 1.57, _translated(solver, e1, 1, period), allow_fallback=False)
    assert e2.success, e2.message
    e3 = solver_solve(solver, 1.82, _translated(solver, e2, 1, period), allow_fallback=False)
    assert e3.success, e3.message
    assert e3.audit.max_relative_residual < 1e-6
    np.testing.assert_allclose(e3.q[2:], e2.q[2:], atol=1e-8)
    np.testing.assert_allclose(e3.q[:2] - e2.q[:2], [0.25, -0.14], atol=1e-8)
    assert e3.energy - e2.energy == pytest.approx(-ROBOT.weight * 0.14, abs=1e-6)
    assert e3.track.tension_up == pytest.approx(e2.track.tension_up, rel=1e-7)
    f2 = sorted(round(e.normal_force, 6) for e in e2.edges)
    f3 = sorted(round(e.normal_force, 6) for e in e3.edges)
    assert f3 == pytest.approx(f2, abs=1e-5)
    assert math.isclose(e3.stability.margin, e2.stability.margin, abs_tol=1e-8)
