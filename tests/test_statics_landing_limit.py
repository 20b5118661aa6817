"""The limits of Newton iterations in a landing (climb.LANDING_FULL_STEPS: every full-step run
of a landing stops after that many iterations, the runs elsewhere keep their own limit, and a
solve remembered under one limit is not handed out under another), in the tries from a warm
start's own pose (equilibrium.OWN_POSE_FULL_STEPS) and in the steps of the overdamped fall
(climb.RELAX_DAMPED_STEPS: their damped runs) and in a landing's first candidate
(climb.NEAR_DAMPED_STEPS)."""

from __future__ import annotations

import sys

import numpy as np

import xxbot.statics.climb as climb_module
import xxbot.statics.equilibrium as equilibrium_module
from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.equilibrium import StationSolver, get_solver, solve_station


def _inside(monkeypatch, name: str, module=climb_module) -> list[int]:
    """Wrap ``module.<name>`` (of :mod:`xxbot.statics.climb` by default) so that the returned
    one-element list counts the calls of it running (its depth)."""
    depth = [0]
    func = getattr(module, name)

    def counted(*a, **k):
        depth[0] += 1
        try:
            return func(*a, **k)
        finally:
            depth[0] -= 1

    monkeypatch.setattr(module, name, counted)
    return depth


def _assert_limits(runs: list[tuple[bool, bool, int]], default: int,
                   limits: tuple[int, int]) -> None:
    """``runs``: (inside the first context, inside the second, the run's iteration limit) of
    every Newton run of a climb. Runs of each kind are there (in either context, in neither),
    and each run's limit is the smallest of ``default`` and the limits of its contexts."""
    assert {(a, b) for a, b, _ in runs} >= {(True, False), (False, True), (False, False)}
    for a, b, n in runs:
        expected = default
        if a:
            expected = min(expected, limits[0])
        if b:
            expected = min(expected, limits[1])
        assert n == expected


def test_the_limit_holds_inside_a_landing_only(monkeypatch):
    limits: list[tuple[bool, bool, int]] = []
    in_landing = _inside(monkeypatch, "_land")
    own_pose = _inside(monkeypatch, "_from_warm_pose", equilibrium_module)
    full = StationSolver._newton_full

    def spy(self, x0, act, s, max_iter, pull=None, quick=False):
        limits.append((in_landing[0] > 0, own_pose[0] > 0, max_iter))
        return full(self, x0, act, s, max_iter, pull, quick=quick)

    monkeypatch.setattr(StationSolver, "_newton_full", spy)
    res = climb_module.climb(default_robot(), Terrain.staircase(0.14, 0.25, 1), "ascend", 0.01)
    assert res.summary.n_jumps > 0  # the climb has landings
    _assert_limits(limits, 50, (climb_module.LANDING_FULL_STEPS,
                                equilibrium_module.OWN_POSE_FULL_STEPS))


def test_limits_nest_and_restore():
    solver = get_solver(default_robot(), Terrain.staircase(0.14, 0.25, 1))
    assert solver.iteration_limits == (None, None)
    with solver.iterations_at_most(full=20):
        assert solver.iteration_limits == (20, None)
        with solver.iterations_at_most(full=30, damped=8):
            assert solver.iteration_limits == (20, 8)  # the smaller one holds
        with solver.iterations_at_most(full=5):
            assert solver.iteration_limits == (5, None)
        assert solver.iteration_limits == (20, None)
    assert solver.iteration_limits == (None, None)


def test_a_remembered_solve_is_not_handed_out_under_another_limit(monkeypatch):
    robot, terrain = default_robot(), Terrain.staircase(0.14, 0.25, 1)
    eq = solve_station(robot, terrain, 0.5)
    assert eq.audit.success
    solver = get_solver(robot, terrain)
    warm = eq.extras["warm"]
    q0 = warm.q.copy()
    q0[1] += 0.01  # a start of its own, not remembered from the station's solve
    calls = []
    inner = StationSolver._solve

    def counted(self, *a, **k):
        calls.append(self.iteration_limits)
        return inner(self, *a, **k)

    monkeypatch.setattr(StationSolver, "_solve", counted)
    plain = solver.solve(q0, warm.active, 0.5, dict(warm.lam))
    again = solver.solve(q0, warm.active, 0.5, dict(warm.lam))
    with solver.iterations_at_most(full=20):
        limited = solver.solve(q0, warm.active, 0.5, dict(warm.lam))
    # the repeat came from the memo, the limited call did not
    assert calls == [(None, None), (20, None)]
    assert plain[3] and again[3] and limited[3]
    assert np.array_equal(plain[0], again[0])



def test_the_damped_limits_of_the_fall_and_of_a_landings_first_try(monkeypatch):
    """The steps of the overdamped fall (climb._relaxed) run their damped iterations at most
    RELAX_DAMPED_STEPS times (each level of the smoothing continuation too), the first
    candidate of a landing (the whole solve from the last pose, made by climb._search_landing
    itself) at most NEAR_DAMPED_STEPS; the damped runs elsewhere keep 25."""
    limits: list[tuple[bool, bool, int]] = []
    in_fall = _inside(monkeypatch, "_relaxed")
    in_first_try = [0]
    solve = climb_module.solver_solve

    def first_try(*a, **k):
        mine = sys._getframe(1).f_code.co_name == "_search_landing"
        in_first_try[0] += mine
        try:
            return solve(*a, **k)
        finally:
            in_first_try[0] -= mine

    monkeypatch.setattr(climb_module, "solver_solve", first_try)
    damped = StationSolver._newton_damped

    def spy(self, x0, act, s, max_iter=25, smoothing=0.0, ev0=None, pull=None):
        limits.append((in_fall[0] > 0, in_first_try[0] > 0, max_iter))
        return damped(self, x0, act, s, max_iter, smoothing, ev0=ev0, pull=pull)

    monkeypatch.setattr(StationSolver, "_newton_damped", spy)
    climb_module.climb(default_robot(), Terrain.staircase(0.14, 0.25, 2), "ascend", 0.01)
    _assert_limits(limits, 25, (climb_module.RELAX_DAMPED_STEPS, climb_module.NEAR_DAMPED_STEPS))
