"""The descent of the paper's staircase: the sweep's recovery of a failed station from the same
state one step up the flight (translation invariance of the equilibrium on a regular flight)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.statics.climb import (
    _continuous,
    _fill_back,
    _follow,
    _terrain_period,
    _translated,
    default_staircase,
)
from xxbot.statics.equilibrium import get_solver, solver_solve
from xxbot.statics.result import Jump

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



def test_a_failed_station_is_filled_from_the_branch_after_it():
    """A failed station between two verified ones of one branch (the robot lying on the
    nosings, x_A 1.32 -> 1.34 m) is solved by following the later station back
    (:func:`_fill_back`): verified, continuous with both neighbours, and the snap-through the
    later station carried is gone (the branch went on: no snap-through is left or invented)."""
    solver = get_solver(ROBOT, DOWN)
    old = solver_solve(solver, 1.32, None)  # lying on the first two nosings
    mid = _follow(solver, old, None, 1.33, 0.001, 20)[0]  # the sweep's sub-steps
    later = _follow(solver, mid, None, 1.34, 0.001, 20)[0]
    assert old.success and mid is not None and later is not None
    assert mid.success and later.success
    failed = dataclasses.replace(mid, audit=dataclasses.replace(mid.audit, success=False))
    jump = Jump(s_before=old.s, s_after=later.s, pitch_change=later.pitch - old.pitch,
                energy_released=0.0, where="placeholder")
    out = [old, failed, dataclasses.replace(later, jump=jump)]
    _fill_back(solver, out, 0.01)
    filled = out[1]
    assert filled is not failed and filled.success
    assert filled.audit.max_relative_residual < 1e-6
    assert filled.q[0] == pytest.approx(1.33, abs=1e-9)
    assert _continuous(old, filled, 0.01) and _continuous(filled, later, 0.01)
    np.testing.assert_allclose(filled.q, mid.q, atol=1e-7)  # the same equilibrium again
    assert filled.jump is None and out[2].jump is None
    assert out[0] is old
