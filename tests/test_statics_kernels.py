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
