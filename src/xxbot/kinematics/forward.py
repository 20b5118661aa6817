"""Forward kinematics: from the 9 DOFs to every point of the robot (paper Appendix A, D).

Every point of the description is attached to one body. For a point ``p`` (drawn in the SF frame
at the design configuration) the world position for the DOF vector
``q = (x_A, z_A, theta1, ..., theta7)`` is

* on SF:  ``A + R(theta1) (p - A0)``
* on an arm b hinged at pivot P0:  ``A + R(theta1) (P0 - A0) + R(theta_b - theta_b0) (p - P0)``

where ``R`` is the counter-clockwise rotation in the X-forward/Z-up plane, ``A0`` the drawn
sprocket centre and ``theta_b0`` the arm's design angle. The arm angles are absolute, as in the
paper (A1-A12); this is the same map with the paper's X mirrored (see ``tests/test_paper_
equations.py`` for the literal equations). All functions are vectorised over leading axes of
``q`` and return analytic Jacobians with respect to ``q``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from xxbot.description.robot import (
    ARM_NAMES,
    ARM_PIVOT_NAME,
    BODY_DOF,
    BODY_NAMES,
    DOF_NAMES,
    GROUND_WHEEL_NAMES,
    SPRING_NAMES,
    WHEEL_NAMES,
    Robot,
)
from xxbot.kinematics import kernels

N_DOF = len(DOF_NAMES)


def rotation(angle: np.ndarray) -> np.ndarray:
    """Counter-clockwise rotation matrices ``(..., 2, 2)`` for angles ``(...)`` [rad]."""
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@dataclass(frozen=True)
class _PointSet:
    names: tuple[str, ...]
    body_index: np.ndarray  # (P,) index into BODY_NAMES
    local: np.ndarray  # (P, 2) offset from the body's reference point, at zero relative angle


class Kinematics:
    """Compiled forward kinematics of a :class:`~xxbot.description.robot.Robot`.

    Point names: ``W1..W8`` (wheel centres), ``A, D, F, V, E`` (pivots), ``S1a, S1b, ..`` (spring
    anchors on body_a / body_b), ``G_SF, G_FSA, ..`` (body centres of gravity). The paper's
    letters for the anchors: S1 a=J (BFF) b=H (BFR); S4 a=T (BRR) b=U (BRF); S2 a=C (SF)
    b=L (RSA); S3 a=Z (SF) b=N (FSA).
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        a0 = np.asarray(robot.wheel("W1").center)
        self._a0 = a0
        body_ref = {"SF": a0}
        for arm in ARM_NAMES:
            body_ref[arm] = np.asarray(robot.body(arm).pivot)
        self._pivot_local = np.array(
            [(body_ref[b] - a0) if b != "SF" else np.zeros(2) for b in BODY_NAMES]
        )
        self._design_angle = np.array(
            [0.0 if b == "SF" else robot.body(b).design_angle for b in BODY_NAMES]
        )
        self._dof_of_body = np.array([BODY_DOF[b] for b in BODY_NAMES])

        names: list[str] = []
        bodies: list[int] = []
        local: list[np.ndarray] = []

        def add(name: str, body: str, p: tuple[float, float]) -> None:
            names.append(name)
            bodies.append(BODY_NAMES.index(body))
            local.append(np.asarray(p) - body_ref[body])

        for w in robot.wheels:
            add(w.name, w.body, w.center)
        add("A", "SF", tuple(a0))
        for arm in ("FSA", "BFF", "BRR", "RSA"):
            add(ARM_PIVOT_NAME[arm], "SF", robot.body(arm).pivot)
        for s in robot.springs:
            add(f"{s.name}a", s.body_a, s.anchor_a)
            add(f"{s.name}b", s.body_b, s.anchor_b)
        for b in robot.bodies:
            add(f"G_{b.name}", b.name, b.cog)
        self._points = _PointSet(tuple(names), np.array(bodies), np.array(local))
        self._index = {n: i for i, n in enumerate(names)}
        self.wheel_index = np.array([self._index[w] for w in WHEEL_NAMES])
        self.ground_wheel_index = np.array([self._index[w] for w in GROUND_WHEEL_NAMES])
        self.wheel_radii = np.array([robot.wheel(w).radius for w in WHEEL_NAMES])
        self.spring_index = np.array(
            [[self._index[f"{s}a"], self._index[f"{s}b"]] for s in SPRING_NAMES]
        )
        self.cog_index = np.array([self._index[f"G_{b}"] for b in BODY_NAMES])
        self.body_masses = np.array([robot.body(b).mass for b in BODY_NAMES])

    # -- points ---------------------------------------------------------------------------
    @property
    def point_names(self) -> tuple[str, ...]:
        """Names of the points, in the order of :meth:`points`."""
        return self._points.names

    def index(self, name: str) -> int:
        """Row of point ``name`` in :meth:`points`."""
        return self._index[name]

    def transform(
        self, q: np.ndarray, body_index: np.ndarray, local: np.ndarray, jacobian: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """World positions ``(..., P, 2)`` of body-local offsets (optionally with Jacobians
        ``(..., P, 2, 9)``). ``local`` is the offset from the body's reference point (A for SF,
        the pivot for an arm) at zero relative rotation."""
        q = np.asarray(q, dtype=float)
        rel = q[..., self._dof_of_body] - self._design_angle  # (..., 7)
        rot = rotation(rel)  # (..., 7, 2, 2)
        rot_p = rot[..., body_index, :, :]  # (..., P, 2, 2)
        arm_term = np.einsum("...ij,...j->...i", rot_p, local)  # (..., P, 2)
        rot_sf = rot[..., 0, :, :]
        pivot = np.einsum("...ij,pj->...pi", rot_sf, self._pivot_local[body_index])
        pos = q[..., None, 0:2] + pivot + arm_term
        if not jacobian:
            return pos
        J = np.zeros(pos.shape + (N_DOF,))
        J[..., 0, 0] = 1.0
        J[..., 1, 1] = 1.0
        perp = np.array([[0.0, -1.0], [1.0, 0.0]])
        # d/dtheta R(theta) v = perp @ R v
        d_pivot = pivot @ perp.T
        d_arm = arm_term @ perp.T
        is_sf = body_index == 0
        # Index the DOF axis first (a view), then the points: mixing an integer index and a
        # boolean one across a slice would move the advanced axes to the front for
        # multi-dimensional batches.
        J_pitch = J[..., 2]
        J_pitch += d_pivot
        sf_idx = np.flatnonzero(is_sf)
        J_pitch[..., sf_idx, :] += d_arm[..., sf_idx, :]
        for k in np.unique(body_index[~is_sf]):
            sel = np.flatnonzero(body_index == k)
            J_arm = J[..., self._dof_of_body[k]]
            J_arm[..., sel, :] += d_arm[..., sel, :]
        return pos, J

    def points(self, q: np.ndarray) -> np.ndarray:
        """World positions of all named points, ``(..., P, 2)`` [m]."""
        return self.transform(q, self._points.body_index, self._points.local)

    def points_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(..., P, 2)`` and Jacobians ``(..., P, 2, 9)`` of all named points."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return self._single(q, self._all_tables)
        return self.transform(q, self._points.body_index, self._points.local, jacobian=True)

    def point(self, q: np.ndarray, name: str) -> np.ndarray:
        """World position of one named point, ``(..., 2)``."""
        return self.points(q)[..., self._index[name], :]

    def _tables(self, idx: np.ndarray) -> tuple[np.ndarray, ...]:
        """What :meth:`_single` needs of the points ``idx``, built once (contiguous, for the
        compiled kernel): the body angles' DOF indices and design angles, the points' body
        indices, local offsets and pivots (from A)."""
        return self._body_point_tables(self._points.body_index[idx], self._points.local[idx])

    def _body_point_tables(self, body_index: np.ndarray, local: np.ndarray
                           ) -> tuple[np.ndarray, ...]:
        """:meth:`_tables` of body-fixed points given by their bodies and local offsets."""
        return (np.ascontiguousarray(self._dof_of_body, dtype=np.int64),
                np.ascontiguousarray(self._design_angle, dtype=float),
                np.ascontiguousarray(body_index, dtype=np.int64),
                np.ascontiguousarray(local, dtype=float),
                np.ascontiguousarray(self._pivot_local[body_index], dtype=float))

    @cached_property
    def _wheel_tables(self) -> tuple[np.ndarray, ...]:
        return self._tables(self.wheel_index)

    @cached_property
    def _all_tables(self) -> tuple[np.ndarray, ...]:
        return self._tables(np.arange(len(self._points.names)))

    def _single(self, q: np.ndarray,
                tables: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`transform` with its Jacobian for one configuration ``q`` (9,) and the points of
        ``tables`` (:meth:`_tables`), compiled (the statics' hot path):
        :func:`xxbot.kinematics.kernels.points_and_jacobian`."""
        return kernels.points_and_jacobian(np.ascontiguousarray(q, dtype=float), *tables)

    def wheel_centers_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres of W1..W8 ``(8, 2)`` and their Jacobians ``(8, 2, 9)`` for one
        configuration ``q`` ``(9,)``: the same numbers as :meth:`points_and_jacobian`
        restricted to the wheels, without the batch machinery (the track path's hot path).
        Batches ``(..., 9)`` go through :meth:`points_and_jacobian`."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 1:
            p, J = self.points_and_jacobian(q)
            return p[..., self.wheel_index, :], J[..., self.wheel_index, :, :]
        return self._single(q, self._wheel_tables)

    # -- derived quantities -------------------------------------------------------------
    def wheel_centers(self, q: np.ndarray) -> np.ndarray:
        """Centres of W1..W8, ``(..., 8, 2)``."""
        return self.points(q)[..., self.wheel_index, :]

    def spring_vectors(self, q: np.ndarray) -> np.ndarray:
        """Anchor b minus anchor a for S1..S4, ``(..., 4, 2)``."""
        p = self.points(q)
        return p[..., self.spring_index[:, 1], :] - p[..., self.spring_index[:, 0], :]

    def spring_lengths(self, q: np.ndarray) -> np.ndarray:
        """Lengths of S1..S4 (A28-A31), ``(..., 4)`` [m]."""
        return np.linalg.norm(self.spring_vectors(q), axis=-1)

    def spring_angles(self, q: np.ndarray) -> np.ndarray:
        """Directions of S1..S4 from anchor a to anchor b in our frame, ``(..., 4)`` [rad].

        The paper's beta (A40-A43) are angles in its mirrored frame and point b -> a for S2, S3:
        ``beta_paper = pi - beta`` for S1, S4 and ``-beta`` for S2, S3
        (:func:`xxbot.description.paper.paper_spring_angles`).
        """
        v = self.spring_vectors(q)
        return np.arctan2(v[..., 1], v[..., 0])

    def spring_lengths_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Spring lengths ``(..., 4)`` and their Jacobians ``(..., 4, 9)``."""
        p, J = self.points_and_jacobian(q)
        a, b = self.spring_index[:, 0], self.spring_index[:, 1]
        v = p[..., b, :] - p[..., a, :]
        L = np.linalg.norm(v, axis=-1)
        e = v / L[..., None]
        dv = J[..., b, :, :] - J[..., a, :, :]
        return L, np.einsum("...si,...sik->...sk", e, dv)

    def body_cogs(self, q: np.ndarray) -> np.ndarray:
        """Centres of gravity of SF, FSA, BFF, BFR, BRF, BRR, RSA, ``(..., 7, 2)``."""
        return self.points(q)[..., self.cog_index, :]

    def cog(self, q: np.ndarray) -> np.ndarray:
        """Centre of gravity of the whole half-vehicle, ``(..., 2)``."""
        g = self.body_cogs(q)
        return np.einsum("b,...bi->...i", self.body_masses, g) / self.body_masses.sum()

    @cached_property
    def arm_dof_design(self) -> tuple[np.ndarray, np.ndarray]:
        """The DOF index of each arm's angle and its design angle [rad] (ARM_NAMES order), for
        :func:`arm_rotations`."""
        return (np.array([BODY_DOF[a] for a in ARM_NAMES]),
                np.array([self.robot.body(a).design_angle for a in ARM_NAMES]))

    @cached_property
    def outlines(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per body: (body_index array, local offsets) of its outline polygon."""
        out = {}
        for b in self.robot.bodies:
            k = BODY_NAMES.index(b.name)
            ref = self._a0 if b.name == "SF" else np.asarray(b.pivot)
            pts = np.asarray(b.outline, dtype=float).reshape(-1, 2) - ref
            out[b.name] = (np.full(len(pts), k), pts)
        return out

    @cached_property
    def _outline_tables(self) -> dict[str, tuple[np.ndarray, ...]]:
        """:meth:`_tables` of each body's outline polygon."""
        return {name: self._body_point_tables(idx, local)
                for name, (idx, local) in self.outlines.items()}

    def outline(self, q: np.ndarray, body: str) -> np.ndarray:
        """World outline polygon of ``body``, ``(..., n, 2)``; for one configuration ``q``
        ``(9,)`` compiled (:meth:`_single`, the same numbers as :meth:`transform`)."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 1:
            return self._single(q, self._outline_tables[body])[0]
        idx, local = self.outlines[body]
        return self.transform(q, idx, local)


def arm_rotations(kin: Kinematics, q: np.ndarray) -> np.ndarray:
    """Rotation of each arm (FSA, BFF, BFR, BRF, BRR, RSA order) relative to the subframe,
    measured from its design pose [rad], ``(..., 6)``; compare with ``Body.rotation_range``.

    Linear in ``q``: d/dq is +1 on the arm's angle and -1 on theta1.
    """
    q = np.asarray(q, dtype=float)
    idx, design = kin.arm_dof_design
    return q[..., idx] - q[..., 2:3] - design
