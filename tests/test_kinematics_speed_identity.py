"""The forward kinematics' single-pose path against the plain formulas it stands for.

:meth:`~xxbot.kinematics.forward.Kinematics.points_and_jacobian` of one configuration (the
statics' hot path) takes one cosine and sine per body and precomputed tables; these tests check
it against the map of the module's docstring written point by point, exactly (the climb's
results must not move by one bit), and that a result shares nothing mutable with the next.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from xxbot.description.io import default_robot
from xxbot.description.robot import ARM_NAMES, BODY_DOF
from xxbot.kinematics.forward import Kinematics, arm_rotations

KIN = Kinematics(default_robot())
POSE = arrays(float, 9, elements=st.floats(-4.0, 4.0))


def _plain(kin: Kinematics, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every point's position ``A + R(theta1) (P0 - A0) + R(theta_b - theta_b0) loc`` and its
    Jacobian, point by point and component by component."""
    ps = kin._points
    n = len(ps.names)
    pos = np.empty((n, 2))
    J = np.zeros((n, 2, 9))
    c1, s1 = np.cos(q[2]), np.sin(q[2])
    for k in range(n):
        b = ps.body_index[k]
        dof = kin._dof_of_body[b]
        rel = q[dof] - kin._design_angle[b]
        c, s = np.cos(rel), np.sin(rel)
        lx, ly = ps.local[k]
        px, py = kin._pivot_local[b]
        arm = (c * lx - s * ly, s * lx + c * ly)
        pv = (c1 * px - s1 * py, s1 * px + c1 * py)
        pos[k] = (pv[0] + arm[0] + q[0], pv[1] + arm[1] + q[1])
        J[k, 0, 0] = J[k, 1, 1] = 1.0
        J[k, 0, 2], J[k, 1, 2] = -pv[1], pv[0]
        J[k, 0, dof] += -arm[1]  # on theta1 for a point of SF (dof == 2)
        J[k, 1, dof] += arm[0]
    return pos, J


@settings(max_examples=80, deadline=None)
@given(POSE)
def test_single_pose_is_the_plain_map(q):
    pos, J = KIN.points_and_jacobian(q)
    ref_pos, ref_J = _plain(KIN, q)
    assert np.array_equal(pos, ref_pos) and np.array_equal(J, ref_J)
    w, Jw = KIN.wheel_centers_and_jacobian(q)
    assert np.array_equal(w, ref_pos[KIN.wheel_index])
    assert np.array_equal(Jw, ref_J[KIN.wheel_index])


@settings(max_examples=40, deadline=None)
@given(POSE)
def test_single_pose_agrees_with_the_batch_path(q):
    """The batch path (einsum over rotation matrices) is the same map: equal to rounding."""
    pos, J = KIN.points_and_jacobian(q)
    bpos, bJ = KIN.points_and_jacobian(q[None, :])
    np.testing.assert_allclose(pos, bpos[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(J, bJ[0], rtol=0, atol=1e-12)


def test_jacobian_is_the_derivative_of_the_positions():
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, 9)
        _, J = KIN.points_and_jacobian(q)
        h = 1e-6
        for k in range(9):
            dq = np.zeros(9)
            dq[k] = h
            fd = (KIN.points_and_jacobian(q + dq)[0] - KIN.points_and_jacobian(q - dq)[0]) / (2 * h)
            np.testing.assert_allclose(J[:, :, k], fd, atol=1e-8)


def test_results_share_nothing_mutable():
    q = np.linspace(-0.5, 0.5, 9)
    pos, J = KIN.points_and_jacobian(q)
    ref_pos, ref_J = pos.copy(), J.copy()
    pos[:] = np.nan
    J[:] = np.nan
    w, Jw = KIN.wheel_centers_and_jacobian(q)
    w[:] = np.nan
    Jw[:] = np.nan
    again = KIN.points_and_jacobian(q)
    assert np.array_equal(again[0], ref_pos) and np.array_equal(again[1], ref_J)
    assert np.array_equal(KIN.wheel_centers_and_jacobian(q)[0], ref_pos[KIN.wheel_index])


@settings(max_examples=60, deadline=None)
@given(arrays(float, (3, 9), elements=st.floats(-4.0, 4.0)))
def test_arm_rotations_are_the_plain_formula(q):
    """rot_a = theta_a - theta1 - theta_a0 (the arm's rotation relative to SF), per pose."""
    design = np.array([KIN.robot.body(a).design_angle for a in ARM_NAMES])
    ref = q[:, [BODY_DOF[a] for a in ARM_NAMES]] - q[:, 2:3] - design
    assert np.array_equal(arm_rotations(KIN, q), ref)
    assert np.array_equal(arm_rotations(KIN, q[0]), ref[0])
