"""The sweep on a regular flight repeats itself one step on (statics/climb.py _periodic_copy).

The premise, that an equilibrium moved one step up a regular flight is the same equilibrium, is
tests/test_statics_translation.py. Here: the reach test that keeps the copy to the part of the
flight where the terrain near the robot repeats, and a sweep that uses it, whose copied stations
are audited equilibria, the translations of the stations a step back.
"""

from __future__ import annotations

import numpy as np
import pytest

import xxbot.statics.climb as climb_module
from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.climb import _periodic_reach, _terrain_period, climb
from xxbot.statics.equilibrium import get_solver, solver_solve

RISE, RUN = 0.14, 0.25


def test_the_reach_test_refuses_the_ends_of_the_flight():
    """On the floor before the flight the robot's counterpart one step back would stand where
    there is no step; at the top the riser it would meet one step on is missing."""
    robot = default_robot()
    terrain = Terrain.staircase(RISE, RUN, 6)
    solver = get_solver(robot, terrain)
    period = _terrain_period(solver)
    x_top = float(np.asarray(terrain.polyline)[-2, 0])  # the top nosing
    for s in (0.60, x_top - 0.45):
        eq = solver_solve(solver, s, None)
        assert eq.audit.success, eq.message
        q = eq.q.copy()
        q[:2] += (RUN, RISE)
        assert not _periodic_reach(solver, eq.q, q, 1, period), s
    # in the middle of the flight, with the robot on it, the terrain near it repeats
    eq = solver_solve(solver, 1.55, None)
    assert eq.audit.success, eq.message
    q = eq.q.copy()
    q[:2] += (RUN, RISE)
    assert _periodic_reach(solver, eq.q, q, 1, period)


def test_a_sweep_up_a_long_flight_repeats_itself_and_every_copy_is_audited(monkeypatch):
    """5 mm stations over 0.6 m in the middle of a 6-step flight (measured 23 Dec: 50 of the 121
    stations copied, in 30 s on a 2-core machine; the whole flight took 95 s)."""
    copies = []
    original = climb_module._periodic_copy

    def counting(solver, out, s, period):
        got = original(solver, out, s, period)
        if got is not None:
            copies.append(s)
        return got

    monkeypatch.setattr(climb_module, "_periodic_copy", counting)
    res = climb(default_robot(), Terrain.staircase(RISE, RUN, 6), "ascend", 0.005,
                s_range=(1.30, 1.90))
    assert res.success, res.message
    assert len(copies) >= 40
    by_s = {round(e.s, 6): e for e in res.stations}
    for s in copies:
        e, src = by_s[round(s, 6)], by_s[round(s - RUN, 6)]
        assert e.success and e.audit.success
        assert "translated" in e.solver
        assert e.q[:2] - src.q[:2] == pytest.approx([RUN, RISE], abs=1e-9)
        assert np.abs(e.q[2:] - src.q[2:]).max() < 1e-9
        assert e.friction_required == pytest.approx(src.friction_required, abs=1e-6)
        assert (e.jump is None) == (src.jump is None)
        if e.jump is not None:
            assert e.jump.energy_released == src.jump.energy_released
            assert "one step of the flight back, repeated" in e.jump.where


def test_without_reuse_no_station_is_copied(monkeypatch):
    def never(*args, **kwargs):
        raise AssertionError("a station was copied with reuse_period=False")

    monkeypatch.setattr(climb_module, "_periodic_copy", never)
    res = climb(default_robot(), Terrain.staircase(RISE, RUN, 6), "ascend", 0.05,
                s_range=(1.30, 1.90), reuse_period=False)
    assert len(res.stations) == 13
