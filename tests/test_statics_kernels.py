"""The compiled linear solve of the Newton steps (:func:`xxbot.statics.kernels.lu_solve`)
against numpy's (LAPACK's ``dgesv``)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.statics.kernels import lu_solve


@settings(max_examples=60, deadline=None)
@given(n=st.integers(1, 40), seed=st.integers(0, 2**32 - 1),
       scale=st.floats(1e-6, 1e6), spread=st.floats(0.0, 8.0))
def test_agrees_with_lapack(n, seed, scale, spread):
    """Random systems with rows scaled over ``spread`` decades (the station equations mix
    newtons, metres and radians): the same solution as numpy's to the conditioning's
    accuracy, and a residual at round-off."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) * scale * 10.0 ** rng.uniform(0, spread, (n, 1))
    b = rng.standard_normal(n) * scale
    x = lu_solve(A, b)
    ref = np.linalg.solve(A, b)
    cond = np.linalg.cond(A)
    tol = 1e-13 * cond * max(1.0, float(np.abs(ref).max()))
    np.testing.assert_allclose(x, ref, rtol=0, atol=tol)
    residual = np.abs(A @ x - b).max() / (np.abs(A).max() * max(np.abs(x).max(), 1e-300) * n)
    assert residual < 1e-13


def test_pivots_on_the_largest_entry():
    """A zero on the diagonal needs the row swap."""
    A = np.array([[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]])
    b = np.array([3.0, 2.0, 4.0])
    np.testing.assert_allclose(lu_solve(A, b), np.linalg.solve(A, b), atol=1e-15)


@pytest.mark.parametrize("A, b, words", [
    (np.array([[1.0, 2.0], [2.0, 4.0]]), np.array([1.0, 2.0]), "singular"),
    (np.array([[1.0, np.nan], [0.0, 1.0]]), np.array([1.0, 2.0]), "matrix is not finite"),
    (np.eye(2), np.array([np.inf, 0.0]), "right-hand side is not finite"),
])
def test_refuses_singular_and_non_finite_systems(A, b, words):
    with pytest.raises(ValueError, match=words):
        lu_solve(A, b)


def test_the_viscous_pull_is_an_implicit_step_of_the_station_forces():
    """``StationSolver.solve(..., pull=(c, q_ref))`` (the overdamped fall of a landing) solves
    the station equations with ``-c (q - q_ref)`` added to the generalised forces of z_A and
    the angles: at its solution the plain residual's rows of those DOFs equal ``c (q - q_ref)``
    and every other row vanishes; pulled to an equilibrium itself, it stays there; the stiffer
    the pull, the shorter the step."""
    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.statics.equilibrium import get_solver, solve_station

    robot, stairs, s = default_robot(), Terrain.staircase(0.14, 0.25, 4), 0.8
    eq = solve_station(robot, stairs, s)
    assert eq.success
    solver = get_solver(robot, stairs)
    W = solver.W
    warm = eq.extras["warm"]
    q = warm.q.copy()
    x, _, _, ok, _, _ = solver.solve(q, solver.start_set(q, warm.active), s, dict(warm.lam),
                                     pull=(10.0 * W, q))
    assert ok
    np.testing.assert_allclose(x[:9], q, atol=1e-9)
    q_ref = q.copy()
    q_ref[1] += 0.005  # 5 mm up: the robot settles back, held back by the pull
    steps = []
    for c in (0.5, 5.0):
        x, act, _, ok, _, _ = solver.solve(q_ref, solver.start_set(q_ref, warm.active), s,
                                           dict(warm.lam), pull=(c * W, q_ref))
        assert ok
        F = solver.evaluate(x, act, s).F
        np.testing.assert_allclose(F[1:9], c * W * (x[1:9] - q_ref[1:9]), rtol=0,
                                   atol=1e-6 * W)
        assert np.abs(F[9:]).max() < 1e-6 * W and abs(F[0]) < 1e-6 * W
        assert x[1] < q_ref[1]  # it moved down, towards the equilibrium
        steps.append(float(np.abs(x[:9] - q_ref).max()))
    assert steps[1] < steps[0]
