"""The descent of the paper's staircase: the sweep's recovery of a failed station from the same
state one step up the flight (translation invariance of the equilibrium on a regular flight)."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.statics.climb import (
    TIP_NEAR,
    _annotate_falls,
    _continuous,
    _fill_back,
    _fill_from_landings,
    _follow,
    _rotated,
    _terrain_period,
    _tip_candidates,
    _tip_pose,
    _translated,
    climb,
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


# --------------------------------------------------------------------- tipping over a nosing
def test_a_rigid_rotation_keeps_the_suspension_and_the_distances_to_the_pivot():
    """:func:`_rotated` turns the whole robot as one body: every spring length and arm
    rotation is unchanged, every point keeps its distance to the pivot, the pitch changes by
    the angle."""
    solver = get_solver(ROBOT, DOWN)
    m = solver.model
    q = ROBOT.design_dofs.copy()
    q[0], q[1] = 1.2, 0.9
    pivot = np.array([1.5, 0.56])
    q2 = _rotated(q, pivot, math.radians(-17.0))
    f1, f2 = m.frame(q), m.frame(q2)
    np.testing.assert_allclose(m.springs(f2, hessian=False)[0], m.springs(f1, hessian=False)[0],
                               atol=1e-12)
    np.testing.assert_allclose(m.arm_rotations(q2), m.arm_rotations(q), atol=1e-12)
    d1 = np.linalg.norm(f1.pos - pivot, axis=1)
    d2 = np.linalg.norm(f2.pos - pivot, axis=1)
    np.testing.assert_allclose(d2, d1, atol=1e-12)
    assert q2[2] - q[2] == pytest.approx(math.radians(-17.0), abs=1e-15)


def _over_the_last_nosing():
    """The robot balancing on its front bogie over the last nosing (x_A = 1.96 m, margin
    below 1 mm): the state of the sweep at 1.19 m over the top nosing (a sweep from the top
    landing) moved three steps down the flight, then followed to 1.96 m."""
    r = climb(ROBOT, DOWN, "descend", 0.01, s_range=(0.79, 1.19), rear_first=False)
    top = r.stations[-1]
    assert top.success and top.s == pytest.approx(1.19)
    solver = get_solver(ROBOT, DOWN)
    e = solver_solve(solver, 1.94, _translated(solver, top, 3, _terrain_period(solver)),
                     allow_fallback=False)
    assert e.success, e.message
    at = _follow(solver, e, None, 1.96, 0.000625, 40)[0]
    assert at is not None and at.audit.success
    return solver, e, at


def test_the_tip_pose_and_the_landing_beyond_the_station_after_a_forward_tip():
    """Past x_A = 1.96 m the branch ends with the robot about to tip forward over the last
    nosing (margin < 1 mm). Rotated rigidly about that nosing, nose down, it first touches the
    terrain again with another part (a wheel's gap 0, to 1e-6 m, just after the rotation that
    leaves it clear), lower in potential energy (the fall releases energy); the equilibrium
    found there is verified, stable (positive margin) and below the tipping state in energy,
    at a station beyond 1.97 m (the robot falls past it): it is kept for the stations it
    reaches (``ahead``), not placed at 1.97 m."""
    solver, _, last = _over_the_last_nosing()
    m = solver.model
    end = _follow(solver, last, None, 1.97, 0.000625, 40)[1]  # the last station of the branch
    assert end.audit.success and 0 <= end.stability.margin < TIP_NEAR
    q, phi = _tip_pose(solver, end, "forward")
    assert phi < 0  # nose down
    pivot = np.asarray(end.stability.front_support)
    assert np.linalg.norm(q[:2] - pivot) == pytest.approx(np.linalg.norm(end.q[:2] - pivot),
                                                          abs=1e-12)
    gap_end = np.min(m.chain_gaps(m.frame(end.q))[0], axis=1)
    gap_tip = np.min(m.chain_gaps(m.frame(q))[0], axis=1)
    gap_before = np.min(m.chain_gaps(m.frame(_rotated(end.q, pivot, 0.999 * phi)))[0], axis=1)
    new = gap_end > 1e-3
    assert np.abs(gap_tip[new]).min() < 1e-6  # touching ...
    assert (gap_before[new] > 0).all()  # ... for the first time
    assert m.energy(m.frame(q), hessian=False)[0] < end.energy
    ahead: list = []
    list(_tip_candidates(solver, end, 1.97, 0.01, ahead))
    assert ahead, "no verified landing beyond the station"
    land = ahead[0]
    assert land.success and land.audit.max_relative_residual < 1e-6
    assert land.stability.margin > 0
    assert land.s > 1.97 and land.energy < end.energy
    assert land.s == pytest.approx(q[0], abs=1e-12)


def test_stations_the_robot_falls_past_are_filled_from_its_landing_with_the_jump():
    """The stations after the tip (failed here) that the landing's branch reaches when followed
    back are filled from it (:func:`_fill_from_landings`): verified, stable equilibria; the
    first one carries the snap-through from the last verified station before the tip (energy
    released positive, saying how it was found), the next none (continuous with it). The
    stations left failed before the landing are named as fallen past (:func:`_annotate_falls`)."""
    solver, before, last = _over_the_last_nosing()
    end = _follow(solver, last, None, 1.97, 0.000625, 40)[1]
    ahead: list = []
    list(_tip_candidates(solver, end, 1.97, 0.01, ahead))
    land = ahead[0]

    def failed(s):
        return dataclasses.replace(last, s=s, success=False, outcome="no_equilibrium",
                                   audit=dataclasses.replace(last.audit, success=False))

    grid = [round(1.97 + 0.01 * k, 2) for k in range(int(round((land.s - 1.97) / 0.01)) + 1)]
    out = [before, last] + [failed(s) for s in grid]
    n = _fill_from_landings(solver, out, [land], 0.01)
    assert n >= 1
    filled = [e for e in out[2:] if e.audit.success]
    assert len(filled) == n and filled[-1] is out[-1]  # from the landing back, no gap
    for e in filled:
        assert e.success and e.stability.margin > 0
        assert e.audit.max_relative_residual < 1e-6
    first = filled[0]
    assert first.jump is not None and first.jump.s_before == pytest.approx(last.s)
    assert first.jump.energy_released > 0
    assert "comes to rest tipping over its support" in first.jump.where
    assert all(e.jump is None for e in filled[1:])
    # the stations still failed are those the robot falls past, and they say so (where it
    # touches the terrain again); the outcome stays a failure, the ok ones are untouched
    n_fall = _annotate_falls(solver, out)
    left = [e for e in out[2:] if not e.success]
    assert n_fall == len(left) >= 1
    for e in left:
        assert not e.success and e.outcome == "no_equilibrium"
        assert "falls past this station" in e.message
        # it touches the terrain again where the landing was found (from the grid station
        # before the tip instead of the branch's last sub-station: within a millimetre)
        x_touch = float(re.search(r"terrain again at x_A = ([0-9.]+) m", e.message).group(1))
        assert x_touch == pytest.approx(land.s, abs=1e-3)
    assert all(e.message == "ok" for e in filled)
