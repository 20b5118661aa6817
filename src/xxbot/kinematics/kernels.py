"""Compiled kernels of the forward kinematics (Appendix A), for one configuration.

The statics evaluate the kinematics tens of thousands of times per climb; these loops, compiled
once by numba and cached on disk (``cache=True``: later processes load the machine code), cost
microseconds where the equivalent small-array numpy calls cost tens of microseconds.
:class:`~xxbot.kinematics.forward.Kinematics` builds the tables they take.
"""

from __future__ import annotations

import math

import numba
import numpy as np

N_DOF = 9


@numba.njit(cache=True)
def points_and_jacobian(q: np.ndarray, dof_of_body: np.ndarray, design_angle: np.ndarray,
                        body: np.ndarray, loc: np.ndarray, piv: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """World positions ``(P, 2)`` and Jacobians ``(P, 2, 9)`` of body-fixed points (A1-A12).

    A point on body ``b`` (``body[p]``) with offset ``loc[p]`` from the body's reference point
    (A for SF, the arm's pivot) at zero relative rotation, and ``piv[p]`` the reference point
    from A at zero pitch (zero for SF), is at ``x_A + R(theta1) piv + R(theta_b - theta_b0)
    loc``, where ``theta_b`` is the body's own angle (``q[dof_of_body[b]]``; ``theta1`` for SF)
    and ``theta_b0`` its design angle. Its Jacobian has the identity on ``(x_A, z_A)``,
    ``perp(R(theta1) piv)`` on ``theta1`` and ``perp(R(theta_b - theta_b0) loc)`` on the body's
    own angle (``perp(v) = (-v_z, v_x)``).
    """
    n_body = dof_of_body.shape[0]
    cs = np.empty(n_body)
    sn = np.empty(n_body)
    for b in range(n_body):
        rel = q[dof_of_body[b]] - design_angle[b]
        cs[b] = math.cos(rel)
        sn[b] = math.sin(rel)
    c1 = math.cos(q[2])
    s1 = math.sin(q[2])
    n = body.shape[0]
    pos = np.empty((n, 2))
    jac = np.zeros((n, 2, N_DOF))
    for p in range(n):
        b = body[p]
        lx, lz = loc[p, 0], loc[p, 1]
        ax = cs[b] * lx - sn[b] * lz
        az = cs[b] * lz + sn[b] * lx
        px, pz = piv[p, 0], piv[p, 1]
        vx = c1 * px - s1 * pz
        vz = c1 * pz + s1 * px
        pos[p, 0] = vx + ax + q[0]
        pos[p, 1] = vz + az + q[1]
        jac[p, 0, 0] = 1.0
        jac[p, 1, 1] = 1.0
        jac[p, 0, 2] = -vz
        jac[p, 1, 2] = vx
        d = dof_of_body[b]
        jac[p, 0, d] += -az
        jac[p, 1, d] += ax
    return pos, jac
