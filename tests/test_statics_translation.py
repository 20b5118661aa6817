"""Translation invariance: an invariant of the statics that no code of ours states directly.

Gravity is uniform, so the robot moved by one step of a regular flight, with its contacts on
the corresponding terrain chains and step edges (statics/climb.py ``_translated``), is in the
same equilibrium again wherever the terrain near it repeats: the same angles and forces, the
potential energy higher by the weight times the rise. The solver and the audit see the moved
pose with other absolute coordinates, other terrain segments and other corner indices.
"""

from __future__ import annotations

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.climb import _terrain_period, _translated
from xxbot.statics.equilibrium import get_solver, solver_solve

RISE, RUN = 0.14, 0.25


def test_an_equilibrium_one_step_up_a_flight_is_the_same_equilibrium():
    robot = default_robot()
    terrain = Terrain.staircase(RISE, RUN, 7)  # long enough for the robot to be on the flight
    solver = get_solver(robot, terrain)
    period = _terrain_period(solver)
    assert period[0] == pytest.approx([RUN, RISE], abs=1e-12) and period[1] == 1
    s = 1.80
    eq = solver_solve(solver, s, None)
    assert eq.success, eq.message
    warm = _translated(solver, eq, 1, period)
    moved = solver_solve(solver, s + RUN, warm, allow_fallback=False)
    assert moved.success, moved.message
    assert moved.iterations == 0  # Newton starts on a solution
    assert moved.q[0] - eq.q[0] == pytest.approx(RUN, abs=1e-12)
    assert moved.q[1] - eq.q[1] == pytest.approx(RISE, abs=1e-12)
    assert np.abs(moved.q[2:] - eq.q[2:]).max() < 1e-12
    assert moved.energy - eq.energy == pytest.approx(solver.W * RISE, rel=1e-9)
    assert moved.drive_torque == pytest.approx(eq.drive_torque, rel=1e-7, abs=1e-9)
    assert [sp.force for sp in moved.springs] == pytest.approx(
        [sp.force for sp in eq.springs], rel=1e-7, abs=1e-6)
    assert [w.normal_force for w in moved.wheels] == pytest.approx(
        [w.normal_force for w in eq.wheels], rel=1e-7, abs=1e-6)
    # each step edge's reaction on the nosing one step up (``corner``: a vertex of the terrain
    # polyline, two a step), the same force at a point moved by the step
    edges = sorted(eq.edges, key=lambda e: e.corner)
    moved_edges = sorted(moved.edges, key=lambda e: e.corner)
    assert edges and [e.corner + 2 for e in edges] == [e.corner for e in moved_edges]
    for a, b in zip(edges, moved_edges, strict=True):
        assert np.asarray(b.force) == pytest.approx(np.asarray(a.force), rel=1e-7, abs=1e-6)
        assert np.asarray(b.point) - np.asarray(a.point) == pytest.approx([RUN, RISE], abs=1e-9)
    assert moved.stability_margin == pytest.approx(eq.stability_margin, abs=1e-9)
