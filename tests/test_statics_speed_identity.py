"""The statics' hot-path shortcuts against the plain formulas they replace.

The residual evaluation (:meth:`xxbot.statics.equilibrium.StationSolver.evaluate`) builds the
index arrays of a loop topology once, keeps the wheels' rows of each frame, and writes a few
numpy expressions out; these tests check each shortcut against the expression it stands for,
exactly (the climb's results must not move by one bit), and that nothing cached is shared
mutably between two loops or frames.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.kinematics.forward import arm_rotations
from xxbot.statics.model import (
    BAND_DEPTH,
    StaticsModel,
    belt_loop,
    diagonal_view,
    fixed_loop,
    perp,
)

ROBOT = default_robot()
MODEL = StaticsModel(ROBOT, Terrain.staircase(0.14, 0.25, 4))
FINITE = st.floats(-1e3, 1e3, allow_nan=False)


def _pose(x_a: float) -> np.ndarray:
    q = np.zeros(9)
    q[0], q[1] = x_a, 0.3
    return q


@settings(max_examples=60, deadline=None)
@given(arrays(float, 9, elements=st.floats(-4.0, 4.0)))
def test_arm_rotations_are_the_kinematics_own(q):
    """The model's arm rotations (index arrays built once) are forward.arm_rotations'."""
    assert np.array_equal(MODEL.arm_rotations(q), arm_rotations(MODEL.kin, q))


@settings(max_examples=60, deadline=None)
@given(arrays(float, (5, 2), elements=FINITE))
def test_perp_is_the_rotation_by_90_degrees(v):
    """perp(v) = R v with R the rotation by +90 degrees, entry for entry (-v_z, v_x)."""
    p = perp(v)
    assert np.array_equal(p[:, 0], -v[:, 1]) and np.array_equal(p[:, 1], v[:, 0])
    assert np.array_equal(perp(v[0]), np.array([-v[0, 1], v[0, 0]]))


def test_diagonal_view_writes_the_diagonal_only():
    M = np.arange(36.0).reshape(6, 6)
    ref = M.copy()
    diagonal_view(M, 2)[:] += 1.0
    ref[np.arange(2, 6), np.arange(2, 6)] += 1.0
    assert np.array_equal(M, ref)
    with pytest.raises(ValueError):
        diagonal_view(np.zeros((4, 4)).T[:, ::-1])


def test_frame_keeps_the_wheels_rows():
    fr = MODEL.frame(_pose(0.9))
    assert np.array_equal(fr.wheel_pos, fr.pos[MODEL.i_wheel])
    assert np.array_equal(fr.wheel_jac[:8], fr.jac[MODEL.i_wheel])
    assert not fr.wheel_jac[8].any()  # the row of a step edge: no Jacobian
    assert np.array_equal(fr.lever, fr.body_ref - fr.A)


def test_loops_of_one_topology_share_no_mutable_state():
    """Two loops of the same topology (its index arrays cached) are equal and independent."""
    fr = MODEL.frame(_pose(0.9))
    free = belt_loop(fr.wheel_pos, MODEL.radii, MODEL.corners)
    a = fixed_loop(fr.wheel_pos, MODEL.radii, MODEL.corners, free.signature, free.pinched)
    b = fixed_loop(fr.wheel_pos, MODEL.radii, MODEL.corners, free.signature, free.pinched)
    for name in ("centers", "rho", "d", "ell", "start", "end", "wrap", "pinch", "dist", "lift"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert getattr(a, name) is not getattr(b, name)
    a.kind.append("W")
    a.pinch[:] = True
    a.pinch_spans()[0] = (9, 9)
    c = fixed_loop(fr.wheel_pos, MODEL.radii, MODEL.corners, free.signature, free.pinched)
    for lp in (b, c):
        assert lp.kind == [k for k, _ in free.signature]
        assert np.array_equal(lp.pinch, free.pinch)
        assert lp.pinch_spans() == free.pinch_spans()
    # the cached positions: the first occurrence of each element, -1 for one not in the loop
    for el in b.signature:
        assert b.element_position(*el) == b.signature.index(el)
    assert b.element_position("E", 10 ** 6) == -1


def test_contact_gaps_are_the_distances_to_the_segments():
    """Gap = distance from the centre to the segment minus the radius: signed, to the segment's
    line, where the closest point is inside the segment; to the closest end otherwise (a pair
    deeper than the band below the line is +inf)."""
    fr = MODEL.frame(_pose(1.1))
    gap, normal, closest, interior = MODEL.contact_gaps(fr)
    for w in range(8):
        c = fr.pos[MODEL.i_wheel[w]]
        for s in range(len(MODEL.seg_a)):
            a, u, n, L = MODEL.seg_a[s], MODEL.seg_u[s], MODEL.seg_n[s], MODEL.seg_len[s]
            t = float((c - a) @ u)
            p = a + min(max(t, 0.0), L) * u
            assert np.allclose(closest[w, s], p, atol=1e-12)
            assert interior[w, s] == (0.0 < t < L)
            d = float((c - a) @ n) if interior[w, s] else float(np.linalg.norm(c - p))
            if np.isfinite(gap[w, s]):
                assert gap[w, s] == pytest.approx(d - MODEL.radii[w], abs=1e-12)
                assert np.linalg.norm(normal[w, s]) == pytest.approx(1.0)
            else:
                assert interior[w, s] and d < -BAND_DEPTH
