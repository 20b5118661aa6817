"""The paper's equations A1-A12 and A28-A43, written out literally, against our kinematics.

Every correction of a printed typo is marked ``# CORRECTED`` with its reason; the list and the
derivations are in the docstring of :mod:`xxbot.description.paper`. Coordinates here are the
paper's: X backwards, Z up; our kinematics is compared after mirroring (x = -X).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.description.paper import (
    PaperGeometry,
    paper_dofs_to_q,
    paper_spring_angles,
    q_to_paper_dofs,
    robot_from_paper,
)
from xxbot.errors import InputError
from xxbot.geometry.belt import belt_length
from xxbot.kinematics.forward import Kinematics

sin, cos, atan2, sqrt, pi = math.sin, math.cos, math.atan2, math.sqrt, math.pi


def wheel_centres_A1_A12(d, X_A, Z_A, t):
    """A1-A12 as printed, with the corrections marked. ``d``: d1..d22, alpha1..4; ``t``:
    theta1..theta7 (paper convention)."""
    d1, d2, d3, d4 = d["d1"], d["d2"], d["d3"], d["d4"]
    d6, d9, d11, d13 = d["d6"], d["d9"], d["d11"], d["d13"]
    d14, d15, d16, d17, d18, d19, d20 = (d[f"d{i}"] for i in range(14, 21))
    a1, a3, a4 = d["alpha1"], d["alpha3"], d["alpha4"]
    t1, t2, t3, t4, t5, t6, t7 = (t[f"theta{i}"] for i in range(1, 8))
    out = {}
    # A1: "d_1 3" read as d13  # CORRECTED (typo 1)
    out["P"] = (
        X_A + (d3 + d18 + d19 + d20 + d4) * sin(t1) - (d14 + d15 + d16 + d17 + d1 + d2) * cos(t1)
        - d11 * sin(t5 + a3) + d13 * cos(a4 + pi / 2 - t5 - a3),
        # A2
        Z_A - (d3 + d18 + d19 + d20 + d4) * cos(t1) - (d14 + d15 + d16 + d17 + d1 + d2) * sin(t1)
        - d11 * cos(t5 + a3) + d13 * sin(a4 + pi / 2 - t5 - a3),
    )
    # A3, A4
    out["K"] = (
        X_A + (d3 + d18 + d19) * sin(t1) - (d14 + d15 + d16 + d17) * cos(t1) - d6 * sin(t3 + a1),
        Z_A - (d3 + d18 + d19) * cos(t1) - (d14 + d15 + d16 + d17) * sin(t1) - d6 * cos(t3 + a1),
    )
    # A5, A6: "- d6 sin theta2", "- d6 cos theta2" -> "+"  # CORRECTED (typo 2: with "-" the
    # two arms of the front bogie cannot be mirror images of one part; A9-A10 have "+")
    out["I"] = (
        X_A + (d3 + d18 + d19) * sin(t1) - (d14 + d15 + d16 + d17) * cos(t1) + d6 * sin(t2),
        Z_A - (d3 + d18 + d19) * cos(t1) - (d14 + d15 + d16 + d17) * sin(t1) + d6 * cos(t2),
    )
    # A7, A8
    out["Q"] = (
        X_A + (d3 + d18 + d19) * sin(t1) - (d14 + d15 + d16) * cos(t1) - d6 * sin(t6 + a1),
        Z_A - (d3 + d18 + d19) * cos(t1) - (d14 + d15 + d16) * sin(t1) - d6 * cos(t6 + a1),
    )
    # A9, A10 (as printed)
    out["R"] = (
        X_A + (d3 + d18 + d19) * sin(t1) - (d14 + d15 + d16) * cos(t1) + d6 * sin(t7),
        Z_A - (d3 + d18 + d19) * cos(t1) - (d14 + d15 + d16) * sin(t1) + d6 * cos(t7),
    )
    # A11, A12 (as printed)
    out["M"] = (
        X_A + (d3 + d18 + d19 + d20) * sin(t1) - (d14 + d15) * cos(t1) + d9 * sin(t4),
        Z_A - (d3 + d18 + d19 + d20) * cos(t1) - (d14 + d15) * sin(t1) + d9 * cos(t4),
    )
    return out


def spring_vectors_A32_A39(d, t, *, printed=False):
    """(X, Z) of H-J, U-T, C-L, Z-N (A32-A39), corrected unless ``printed``."""
    d1, d2, d3, d4 = d["d1"], d["d2"], d["d3"], d["d4"]
    d7, d8, d10 = d["d7"], d["d8"], d["d10"]
    d14, d15, d16, d17, d18, d19, d20, d21, d22 = (d[f"d{i}"] for i in range(14, 23))
    a1, a2 = d["alpha1"], d["alpha2"]
    t1, t2, t3, t4, t5, t6, t7 = (t[f"theta{i}"] for i in range(1, 8))
    sx = 1.0 if printed else -1.0  # CORRECTED (typo 3): X sign of the arm terms
    HJ = (sx * (d7 * sin(t2 + a1) + d7 * sin(t3)),  # A32
          -d7 * cos(t2 + a1) - d7 * cos(t3))  # A33
    UT = (sx * (d7 * sin(t7 + a1) + d7 * sin(t6)),  # A34
          -d7 * cos(t7 + a1) - d7 * cos(t6))  # A35
    # A36, A37. CORRECTED (typo 4): the second term is A - E, i.e. (d14 + d15, d3 + d18 +
    # d19 + d20); the paper prints (d15, d18 + d19 + d20).
    if printed:
        h2, v2 = d15, d18 + d19 + d20
    else:
        h2, v2 = d14 + d15, d3 + d18 + d19 + d20
    CL = (-sqrt(d14**2 + d3**2) * cos(t1 + atan2(d3, d14))
          + sqrt(h2**2 + v2**2) * cos(t1 + atan2(v2, h2)) + sx * d8 * sin(t4 + a2),
          -sqrt(d14**2 + d3**2) * sin(t1 + atan2(d3, d14))
          + sqrt(h2**2 + v2**2) * sin(t1 + atan2(v2, h2)) - d8 * cos(t4 + a2))
    # A38, A39. CORRECTED (typo 5): the missing operator before the third term is "+".
    h1, v1 = d1 + d17 + d16 + d15 + d14, d3 + d18
    h3, v3 = d2, d4 + d19 + d20
    ZN = (-sqrt(d22**2 + d21**2) * cos(t1 + atan2(d21, d22))
          + sqrt(h1**2 + v1**2) * cos(t1 + atan2(v1, h1))
          + sqrt(h3**2 + v3**2) * cos(t1 + atan2(v3, h3)) + sx * d10 * sin(t5),
          -sqrt(d22**2 + d21**2) * sin(t1 + atan2(d21, d22))
          + sqrt(h1**2 + v1**2) * sin(t1 + atan2(v1, h1))
          + sqrt(h3**2 + v3**2) * sin(t1 + atan2(v3, h3)) - d10 * cos(t5))
    return HJ, UT, CL, ZN


def lengths_and_betas(d, t, printed=False):
    """A28-A31 (L1, L2, L3, L4) and A40-A43 (beta1..beta4; "atan2 2" of A42 read as atan2)."""
    HJ, UT, CL, ZN = spring_vectors_A32_A39(d, t, printed=printed)
    L = [math.hypot(*HJ), math.hypot(*CL), math.hypot(*ZN), math.hypot(*UT)]  # S1, S2, S3, S4
    beta = [atan2(HJ[1], HJ[0]), atan2(CL[1], CL[0]), atan2(ZN[1], ZN[0]), atan2(UT[1], UT[0])]
    return np.array(L), np.array(beta)


# A plausible geometry (the default design written in the paper's parametrisation; see
# test_default_design_in_paper_form for where these come from), lengths in m, angles in rad.
BASE = {
    "d1": 0.155, "d2": 0.155, "d3": 0.080, "d4": -0.030, "d6": 0.15207, "d7": 0.07810,
    "d8": 0.060, "d9": 0.15232, "d10": 0.070, "d11": 0.070, "d13": 0.10770, "d14": 0.110,
    "d15": 0.060, "d16": 0.110, "d17": 0.280, "d18": 0.0475, "d19": 0.0475, "d20": 0.055,
    "d21": 0.050, "d22": 0.800, "alpha1": math.radians(67.2), "alpha2": math.radians(-23.2),
    "alpha3": math.radians(-180.0), "alpha4": math.radians(-248.2),
}
BASE_ANGLES = {"theta2": math.radians(152.6), "theta3": math.radians(-39.8),
               "theta4": math.radians(113.2), "theta5": math.radians(90.0),
               "theta6": math.radians(-39.8), "theta7": math.radians(152.6)}
RADII = {"W1": 0.06, "W2": 0.06, "W3": 0.03, "W4": 0.03, "W5": 0.03, "W6": 0.03, "W7": 0.03,
         "W8": 0.03}
IDLER = (-0.98, -0.04)
MASSES = {"SF": 99.0, "FSA": 2.5, "BFF": 1.5, "BFR": 1.5, "BRF": 1.5, "BRR": 1.5, "RSA": 2.5}
ARM_OF = {"S1": ("F", "J", "H"), "S2": ("E", "C", "L"), "S3": ("D", "Z", "N"),
          "S4": ("V", "T", "U")}


def build(d, angles, radii=RADII):
    """A valid robot for geometry ``d`` at ``angles``: spring ranges around the design lengths
    (within the anchors' reach), nominal track = the belt at the design configuration."""
    geo = PaperGeometry(**d)
    pts = {**geo.subframe_points(), **geo.arm_points(angles)}
    springs = {}
    for s, (piv, a, b) in ARM_OF.items():
        length = math.dist(pts[a], pts[b])
        ra, rb = math.dist(pts[a], pts[piv]), math.dist(pts[b], pts[piv])
        springs[s] = {"max_length": min(1.05 * length, ra + rb),
                      "min_length": max(0.9 * length, abs(ra - rb)),
                      "preload": 100.0, "stiffness": 1e4}
    letters = ["A", "O", "P", "K", "I", "Q", "R", "M"]
    pts["O"] = IDLER
    centres = np.array([(-pts[k][0], pts[k][1]) for k in letters])
    nominal = belt_length(centres, np.array([radii[f"W{i}"] for i in range(1, 9)]))
    return robot_from_paper(
        geo, angles, idler=IDLER, radii=radii, springs=springs, masses=MASSES,
        cog_sf=(-0.45, -0.06),
        track={"nominal_length": nominal, "width": 0.1, "thickness": 0.008, "mass": 4.0})


@st.composite
def geometries(draw):
    """Random d-parameters (+-10 % lengths, +-0.05 rad angles) and design angles near BASE."""
    d = {}
    for k, v in BASE.items():
        if k.startswith("alpha"):
            d[k] = v + draw(st.floats(-0.05, 0.05))
        else:
            d[k] = v * (1.0 + draw(st.floats(-0.1, 0.1)))
    angles = {k: v + draw(st.floats(-0.05, 0.05)) for k, v in BASE_ANGLES.items()}
    return d, angles


angles_st = st.floats(-2 * pi, 2 * pi, allow_nan=False)
dofs_st = st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-pi, pi),
                    *[angles_st] * 6)


def _paper_t(dofs):
    return {f"theta{i}": dofs[i + 1] for i in range(1, 8)}


@settings(max_examples=60, deadline=None)
@given(geometries(), dofs_st)
@example(  # hypothesis found it: S1's anchors 1.45e-6 m apart, its direction to 6.1e-11 rad
    geo=(dict(BASE, alpha1=1.1709081323401895, alpha2=-0.40491638646268446,
              alpha3=-3.141592653589793, alpha4=-4.3319072034499255),
         {"theta2": 2.663372438543347, "theta3": -0.6946410422937431,
          "theta4": 1.9757127132575811, "theta5": 1.5707963267948966,
          "theta6": -0.6946410422937431, "theta7": 2.663372438543347}),
    dofs=(0.0, 0.0, 0.0, 0.82421875, -1.146484375, 0.0, 0.0, 0.0, 0.0))
def test_kinematics_reproduce_A1_A12_A28_A43(geo, dofs):
    d, angles = geo
    robot = build(d, angles)
    kin = Kinematics(robot)
    X_A, Z_A = dofs[0], dofs[1]
    t = _paper_t(dofs)
    q = paper_dofs_to_q(np.array(dofs))
    # wheel centres, mirrored (x = -X)
    expected = wheel_centres_A1_A12(d, X_A, Z_A, t)
    got = kin.wheel_centers(q)
    for w, letter in zip(("W3", "W4", "W5", "W6", "W7", "W8"), "PKIQRM", strict=True):
        i = int(w[1]) - 1
        X, Z = expected[letter]
        assert got[i, 0] == pytest.approx(-X, abs=1e-12)
        assert got[i, 1] == pytest.approx(Z, abs=1e-12)
    # the sprocket centre is A itself
    assert np.allclose(got[0], [-X_A, Z_A], atol=1e-12)
    # spring lengths (A28-A31) and directions (A40-A43)
    L, beta = lengths_and_betas(d, t)
    assert np.allclose(kin.spring_lengths(q), L, atol=1e-12, rtol=0)
    ours = paper_spring_angles(kin.spring_angles(q))
    # a spring's direction is known to the round-off of its anchors' coordinates (about
    # 1e-15 m) over its length: 1e-12 rad, and more for a spring that is almost a point
    tol = 1e-12 + 1e-15 / L
    assert np.all(np.abs(np.angle(np.exp(1j * (ours - beta)))) <= tol)


@settings(max_examples=40, deadline=None)
@given(geometries(), dofs_st, st.floats(-pi, pi))
def test_corrected_springs_are_rigid_and_printed_are_not(geo, dofs, delta):
    """A rigid rotation of the whole vehicle (paper frame: SF by +delta, every absolute arm
    angle by -delta, see the module docstring of paper.py) leaves every spring length
    unchanged with the corrections. As printed, A36-A39 are not invariant (their lengths
    change), A32-A35 keep the lengths but their beta do not turn with the vehicle."""
    d, _ = geo
    t = _paper_t(dofs)
    t_rot = {k: (v + delta if k == "theta1" else v - delta) for k, v in t.items()}
    L0, b0 = lengths_and_betas(d, t)
    L1, b1 = lengths_and_betas(d, t_rot)
    assert np.allclose(L0, L1, atol=1e-12)
    # every spring direction turns with the vehicle
    assert np.allclose(np.angle(np.exp(1j * (b1 - b0 - delta))), 0.0, atol=1e-9)


def test_printed_equations_are_not_rigid():
    d, t = BASE, {**BASE_ANGLES, "theta1": 0.0}
    delta = 0.3
    t_rot = {k: (v + delta if k == "theta1" else v - delta) for k, v in t.items()}
    L0, b0 = lengths_and_betas(d, t, printed=True)
    L1, b1 = lengths_and_betas(d, t_rot, printed=True)
    turn = np.angle(np.exp(1j * (b1 - b0)))
    # S2, S3 change length under a rigid motion: impossible for a real spring.
    assert abs(L1[1] - L0[1]) > 1e-3 and abs(L1[2] - L0[2]) > 1e-3
    # S1, S4: the length survives (flipping X does not change a norm) but beta turns the
    # wrong way.
    assert np.allclose(L0[[0, 3]], L1[[0, 3]], atol=1e-12)
    assert np.allclose(turn[[0, 3]], -delta, atol=1e-9)


def test_front_wheel_W5_as_printed_breaks_the_mirror_symmetry():
    """With A5-A6 as printed, W5 of the default design's front bogie would not be the mirror
    image of W4 (which the corrected version is, like the rear bogie's W6/W7)."""
    d, t = BASE, {**BASE_ANGLES, "theta1": 0.0}
    c = wheel_centres_A1_A12(d, 0.0, 0.0, t)
    F = (-(d["d14"] + d["d15"] + d["d16"] + d["d17"]), -(d["d3"] + d["d18"] + d["d19"]))
    V = (-(d["d14"] + d["d15"] + d["d16"]), F[1])
    for (a, b, p) in (("K", "I", F), ("Q", "R", V)):
        ka = (c[a][0] - p[0], c[a][1] - p[1])
        kb = (c[b][0] - p[0], c[b][1] - p[1])
        assert kb[0] == pytest.approx(-ka[0], abs=2e-4)  # mirrored about the pivot's vertical
        assert kb[1] == pytest.approx(ka[1], abs=2e-4)
    printed_I = (F[0] - d["d6"] * sin(t["theta2"]), F[1] - d["d6"] * cos(t["theta2"]))
    assert printed_I[1] > F[1]  # as printed W5 would sit above its pivot


def _paper_form_of(robot):
    """The paper's d-parameters of a robot whose geometry fits them (the default design)."""
    W = {w.name: np.array([-w.center[0], w.center[1]]) for w in robot.wheels}
    B = {b.name: b for b in robot.bodies}
    S = {s.name: s for s in robot.springs}

    def P(p):
        return np.array([-p[0], p[1]])

    E, V, F, D = (P(B[n].pivot) for n in ("RSA", "BRR", "BFF", "FSA"))
    C, Zp = P(S["S2"].anchor_a), P(S["S3"].anchor_a)
    d = {"d14": -C[0], "d3": -C[1]}
    d["d15"] = -E[0] - d["d14"]
    d["d16"] = E[0] - V[0]
    d["d17"] = -F[0] + V[0]
    d["d18"] = d["d19"] = (-V[1] - d["d3"]) / 2
    d["d20"] = -E[1] + V[1]
    d["d1"] = d["d2"] = (-D[0] + F[0]) / 2
    d["d4"] = -D[1] + E[1]
    d["d22"], d["d21"] = -Zp[0], -Zp[1]
    K, J = W["W4"] - F, P(S["S1"].anchor_a) - F
    d["d6"], d["d7"] = float(np.hypot(*K)), float(np.hypot(*J))
    t3 = atan2(J[0], J[1])
    d["alpha1"] = atan2(-K[0], -K[1]) - t3
    t2 = atan2(*(W["W5"] - F))
    t6 = atan2(*(P(S["S4"].anchor_a) - V))
    t7 = atan2(*(W["W7"] - V))
    M, Lr = W["W8"] - E, P(S["S2"].anchor_b) - E
    d["d9"], d["d8"] = float(np.hypot(*M)), float(np.hypot(*Lr))
    t4 = atan2(*M)
    d["alpha2"] = atan2(*Lr) - t4
    N = P(S["S3"].anchor_b) - D
    d["d10"] = d["d11"] = float(np.hypot(*N))
    t5 = atan2(*N)
    psi = atan2(-N[0], -N[1])  # the FSA's first leg runs from D to the anchor N
    d["alpha3"] = psi - t5
    leg2 = W["W3"] - D - N
    d["d13"] = float(np.hypot(*leg2))
    d["alpha4"] = psi - atan2(*leg2)
    angles = {"theta2": t2, "theta3": t3, "theta4": t4, "theta5": t5, "theta6": t6,
              "theta7": t7}
    return {k: float(v) for k, v in d.items()}, angles


def test_default_design_in_paper_form():
    """The default design is an instance of the paper's parametrisation: rebuilt from its
    d-parameters it has the same points and the same kinematics."""
    robot = default_robot()
    d, angles = _paper_form_of(robot)
    # its X-bogies are two mirror-image arms of one part (theta2 = -theta3 - alpha1 - pi)
    assert np.angle(np.exp(1j * (angles["theta2"] + angles["theta3"] + d["alpha1"] + pi))) \
        == pytest.approx(0.0, abs=1e-12)
    assert np.angle(np.exp(1j * (angles["theta7"] + angles["theta6"] + d["alpha1"] + pi))) \
        == pytest.approx(0.0, abs=1e-12)
    rp = robot_from_paper(
        d, angles, idler=(-robot.wheel("W2").center[0], robot.wheel("W2").center[1]),
        radii={w.name: w.radius for w in robot.wheels},
        springs={s.name: {"max_length": s.max_length, "min_length": s.min_length,
                          "preload": s.preload, "stiffness": s.stiffness,
                          "damping": s.damping} for s in robot.springs},
        masses={b.name: b.mass for b in robot.bodies},
        cog_sf=(-robot.body("SF").cog[0], robot.body("SF").cog[1]),
        track={"nominal_length": robot.track.nominal_length, "width": robot.track.width,
               "thickness": robot.track.thickness, "mass": robot.track.mass})
    for w in robot.wheels:
        assert np.allclose(rp.wheel(w.name).center, w.center, atol=1e-12)
    for s in robot.springs:
        assert np.allclose(rp.spring(s.name).anchor_a, s.anchor_a, atol=1e-12)
        assert np.allclose(rp.spring(s.name).anchor_b, s.anchor_b, atol=1e-12)
    ka, kb = Kinematics(robot), Kinematics(rp)
    rng = np.random.default_rng(1)
    dq = rng.normal(scale=0.2, size=(50, 9))
    qa, qb = robot.design_dofs + dq, rp.design_dofs + dq
    assert np.allclose(ka.wheel_centers(qa), kb.wheel_centers(qb), atol=1e-12)
    assert np.allclose(ka.spring_lengths(qa), kb.spring_lengths(qb), atol=1e-12)


def test_dof_conversion_is_an_involution():
    rng = np.random.default_rng(2)
    p = rng.normal(size=(5, 9))
    assert np.array_equal(q_to_paper_dofs(paper_dofs_to_q(p)), p)
    q = paper_dofs_to_q({"X_A": 1.0, "Z_A": 2.0, **{f"theta{i}": float(i) for i in range(1, 8)}})
    assert q[0] == -1.0 and q[1] == 2.0 and q[2] == -1.0 and q[3] == 2.0


@pytest.mark.parametrize(
    "change, field",
    [({"d6": -0.1}, "paper.d6"), ({"d99": 1.0}, "paper.d99"), ({"alpha1": float("nan")},
                                                               "paper.alpha1"),
     ({"d3": "x"}, "paper.d3")],
)
def test_bad_paper_dimensions(change, field):
    d = {**BASE, **change}
    with pytest.raises(InputError) as exc:
        PaperGeometry.from_mapping(d)
    assert exc.value.field == field


def test_missing_paper_dimension():
    d = dict(BASE)
    d.pop("d17")
    with pytest.raises(InputError, match="paper.d17"):
        PaperGeometry.from_mapping(d)
