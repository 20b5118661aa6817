"""Forward kinematics: the drawing at the design configuration, rigid-body invariants,
Jacobians against finite differences, vectorisation; the named Configuration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.description.robot import BODY_DOF, BODY_NAMES, DOF_NAMES
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics, rotation
from xxbot.kinematics.state import DOF_FIELDS, Configuration

ROBOT = default_robot()
KIN = Kinematics(ROBOT)
Q0 = ROBOT.design_dofs

dq_st = st.lists(st.floats(-1.0, 1.0), min_size=9, max_size=9).map(np.array)


def test_design_configuration_is_the_drawing():
    p = KIN.points(Q0)
    for w in ROBOT.wheels:
        assert np.allclose(p[KIN.index(w.name)], w.center, atol=1e-15)
    for s in ROBOT.springs:
        assert np.allclose(p[KIN.index(f"{s.name}a")], s.anchor_a, atol=1e-15)
        assert np.allclose(p[KIN.index(f"{s.name}b")], s.anchor_b, atol=1e-15)
    for name, xy in ROBOT.pivots().items():
        assert np.allclose(p[KIN.index(name)], xy, atol=1e-15)
    for b in ROBOT.bodies:
        assert np.allclose(p[KIN.index(f"G_{b.name}")], b.cog, atol=1e-15)
        assert np.allclose(KIN.outline(Q0, b.name), np.array(b.outline).reshape(-1, 2))
    assert np.allclose(KIN.spring_lengths(Q0), [s.design_length for s in ROBOT.springs])
    total = sum(b.mass * np.asarray(b.cog) for b in ROBOT.bodies) / ROBOT.mass
    assert np.allclose(KIN.cog(Q0), total)


@settings(max_examples=50, deadline=None)
@given(dq_st, st.floats(-3.0, 3.0), st.floats(-2.0, 2.0), st.floats(-2.0, 2.0))
def test_rigid_motion_of_the_whole_vehicle(dq, delta, tx, tz):
    """Turning every body by delta (pitch and all absolute arm angles) and translating A moves
    every point rigidly: spring lengths unchanged, every point rotated about A."""
    q = Q0 + 0.3 * dq
    q2 = q.copy()
    q2[0] += tx
    q2[1] += tz
    q2[2:] += delta
    p, p2 = KIN.points(q), KIN.points(q2)
    a, a2 = q[:2], q2[:2]
    expect = (p - a) @ rotation(np.array(delta)).T + a2
    assert np.allclose(p2, expect, atol=1e-12)
    assert np.allclose(KIN.spring_lengths(q), KIN.spring_lengths(q2), atol=1e-12)
    dbeta = np.angle(np.exp(1j * (KIN.spring_angles(q2) - KIN.spring_angles(q) - delta)))
    assert np.allclose(dbeta, 0.0, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.sampled_from([b for b in BODY_NAMES if b != "SF"]), st.floats(-3.0, 3.0))
def test_an_arm_turns_about_its_pivot_and_moves_nothing_else(body, delta):
    q = Q0.copy()
    q[BODY_DOF[body]] += delta
    p0, p1 = KIN.points(Q0), KIN.points(q)
    k = BODY_NAMES.index(body)
    on_arm = KIN._points.body_index == k  # noqa: SLF001 (test of the compiled point table)
    assert np.allclose(p0[~on_arm], p1[~on_arm], atol=1e-15)
    pivot = np.asarray(ROBOT.body(body).pivot)
    r0 = np.linalg.norm(p0[on_arm] - pivot, axis=1)
    r1 = np.linalg.norm(p1[on_arm] - pivot, axis=1)
    assert np.allclose(r0, r1, atol=1e-12)
    # and it turns counter-clockwise by delta (X forward, Z up)
    expect = (p0[on_arm] - pivot) @ rotation(np.array(delta)).T + pivot
    assert np.allclose(p1[on_arm], expect, atol=1e-12)


def _fd(f, q, h=1e-6):
    cols = []
    for k in range(len(q)):
        e = np.zeros_like(q)
        e[k] = h
        cols.append((f(q + e) - f(q - e)) / (2 * h))
    return np.stack(cols, axis=-1)


@settings(max_examples=30, deadline=None)
@given(dq_st)
def test_point_jacobians_match_finite_differences(dq):
    q = Q0 + dq
    _, J = KIN.points_and_jacobian(q)
    assert np.allclose(J, _fd(KIN.points, q), atol=1e-8)


@settings(max_examples=30, deadline=None)
@given(dq_st)
def test_spring_length_jacobians_match_finite_differences(dq):
    q = Q0 + 0.5 * dq
    L, J = KIN.spring_lengths_and_jacobian(q)
    assert np.allclose(L, KIN.spring_lengths(q))
    assert np.allclose(J, _fd(KIN.spring_lengths, q), atol=1e-8)


def test_jacobian_structure():
    """x_A and z_A translate every point; an arm angle moves only its own points."""
    _, J = KIN.points_and_jacobian(Q0)
    assert np.all(J[:, 0, 0] == 1.0) and np.all(J[:, 1, 1] == 1.0)
    assert np.all(J[:, 0, 1] == 0.0) and np.all(J[:, 1, 0] == 0.0)
    for body, k in BODY_DOF.items():
        if body == "SF":
            continue
        on = KIN._points.body_index == BODY_NAMES.index(body)  # noqa: SLF001
        assert np.all(J[~on, :, k] == 0.0)
        assert np.any(J[on, :, k] != 0.0)


def test_vectorised_over_leading_axes():
    rng = np.random.default_rng(3)
    qs = Q0 + rng.normal(scale=0.3, size=(4, 5, 9))
    p, J = KIN.points_and_jacobian(qs)
    n = len(KIN.point_names)
    assert p.shape == (4, 5, n, 2) and J.shape == (4, 5, n, 2, 9)
    for i in range(4):
        for j in range(5):
            # one configuration takes a faster path: the same numbers to round-off
            pi, Ji = KIN.points_and_jacobian(qs[i, j])
            assert np.allclose(p[i, j], pi, rtol=0, atol=1e-15)
            assert np.allclose(J[i, j], Ji, rtol=0, atol=1e-15)
    assert KIN.spring_lengths(qs).shape == (4, 5, 4)
    L, JL = KIN.spring_lengths_and_jacobian(qs)
    assert L.shape == (4, 5, 4) and JL.shape == (4, 5, 4, 9)
    assert KIN.cog(qs).shape == (4, 5, 2)
    assert KIN.wheel_centers(qs).shape == (4, 5, 8, 2)
    assert KIN.outline(qs, "SF").shape == (4, 5, len(ROBOT.body("SF").outline), 2)
    for b in BODY_NAMES:
        # the batch (numpy) and the one-configuration (compiled) outlines
        assert np.allclose(KIN.outline(qs, b)[2, 3], KIN.outline(qs[2, 3], b), rtol=0, atol=1e-15)


def test_cog_is_the_mass_weighted_mean():
    rng = np.random.default_rng(4)
    q = Q0 + rng.normal(scale=0.3, size=9)
    g = KIN.body_cogs(q)
    m = np.array([ROBOT.body(b).mass for b in BODY_NAMES])
    assert np.allclose(KIN.cog(q), (m[:, None] * g).sum(0) / m.sum())


# ---------------------------------------------------------------------------- Configuration
def test_configuration_round_trips():
    rng = np.random.default_rng(5)
    q = rng.normal(size=9)
    c = Configuration.from_q(q)
    assert np.array_equal(c.q, q)
    d = c.to_dict()
    assert list(d) == list(DOF_FIELDS) == ["x_A_m", "z_A_m"] + [f"theta{i}_rad"
                                                                for i in range(1, 8)]
    assert Configuration.from_dict(d) == c
    assert Configuration.from_dict(dict(zip(DOF_NAMES, q, strict=True))) == c
    assert c.replace(theta1=0.5).theta1 == 0.5


def test_configuration_design_and_deflections():
    c = Configuration.design(ROBOT)
    assert np.array_equal(c.q, Q0)
    assert all(v == 0.0 for v in c.arm_deflections(ROBOT).values())
    # pitching the whole vehicle rigidly leaves the deflections at zero
    q = Q0.copy()
    q[2:] += 0.2
    assert all(abs(v) < 1e-15 for v in Configuration.from_q(q).arm_deflections(ROBOT).values())


@pytest.mark.parametrize(
    "data, field",
    [({"x_A_m": 0.0}, "dofs.z_A_m"), ({**dict.fromkeys(DOF_FIELDS, 0.0), "theta8_rad": 1.0},
                                      "dofs.theta8_rad"),
     ({**dict.fromkeys(DOF_FIELDS, 0.0), "theta3_rad": "x"}, "dofs.theta3_rad"),
     ({**dict.fromkeys(DOF_FIELDS, 0.0), "theta3_rad": math.inf}, "dofs.theta3_rad"),
     ({**dict.fromkeys(DOF_FIELDS, 0.0), "theta3": 1.0}, "dofs.theta3")],
)
def test_configuration_bad_input(data, field):
    with pytest.raises(InputError) as exc:
        Configuration.from_dict(data)
    assert exc.value.field == field


def test_configuration_bad_vector():
    with pytest.raises(InputError, match="9 numbers"):
        Configuration.from_q([1.0, 2.0])
    with pytest.raises(InputError, match="unknown DOF"):
        Configuration.design(ROBOT).replace(theta9=1.0)


@settings(max_examples=30, deadline=None)
@given(dq_st)
def test_fast_wheel_path_equals_the_general_one(dq):
    q = Q0 + dq
    c, J = KIN.wheel_centers_and_jacobian(q)
    p, Jp = KIN.points_and_jacobian(q)
    assert np.allclose(c, p[KIN.wheel_index], atol=1e-15, rtol=0)
    assert np.allclose(J, Jp[KIN.wheel_index], atol=1e-15, rtol=0)
    cb, Jb = KIN.wheel_centers_and_jacobian(np.stack([q, q]))
    assert np.allclose(cb[1], c) and np.allclose(Jb[0], J)
