"""The paper's square system (check (a) of issue 3) against closed forms, virtual work, the
SLSQP energy minimum and the core solver (uniform mobilisation of the traction: one ratio mu at
every wheel contact under the track and at every step edge); and it must reject
non-equilibria."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.description.robot import SPRING_NAMES, WHEEL_NAMES
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics
from xxbot.statics.paper_system import (
    ARM_EQUATIONS,
    ActiveSet,
    PaperSystem,
    TerrainFeature,
    Traction,
    check_solution,
    infer_active_set,
    terrain_polyline,
    track_loop,
    track_path,
)
from xxbot.statics.slsqp_reference import SlsqpReference

ROBOT = default_robot()
KIN = Kinematics(ROBOT)
W = ROBOT.weight
STAIRS = Terrain.staircase(0.14, 0.25, 4)
FLAT = Terrain.flat()


# ----------------------------------------------------------------------------- geometry
def test_track_path_two_equal_circles():
    r, d = 0.09, 0.7
    p = track_path(np.array([[0.0, 0.0], [d, 0.0]]), np.array([r, r]))
    assert p.length == pytest.approx(2 * math.pi * r + 2 * d, rel=1e-14)
    np.testing.assert_allclose(p.wrap, [math.pi, math.pi], atol=1e-14)


@given(r1=st.floats(0.01, 0.2), r2=st.floats(0.0, 0.2), d=st.floats(0.45, 2.0),
       ang=st.floats(-math.pi, math.pi))
@settings(max_examples=60, deadline=None)
def test_track_path_two_unequal_circles(r1, r2, d, ang):
    """Crossed-belt-free closed form: 2 sqrt(d^2 - dr^2) + r1 (pi + 2 phi) + r2 (pi - 2 phi),
    sin(phi) = (r1 - r2) / d; invariant under rotation of the pair."""
    c = np.array([[0.3, -0.1], [0.3 + d * math.cos(ang), -0.1 + d * math.sin(ang)]])
    p = track_path(c, np.array([r1, r2]))
    phi = math.asin((r1 - r2) / d)
    exact = 2 * math.sqrt(d * d - (r1 - r2) ** 2) + r1 * (math.pi + 2 * phi) + \
        r2 * (math.pi - 2 * phi)
    assert p.length == pytest.approx(exact, rel=1e-12, abs=1e-13)


@given(r=st.floats(0.02, 0.2), ang=st.floats(-math.pi, math.pi), eps=st.floats(1e-10, 1e-8))
@settings(max_examples=40, deadline=None)
def test_pinned_span_is_the_limit_of_the_tangent(r, ang, eps):
    """An edge reaching a wheel's rim (``pinned``): the zero-length span along the rim's
    tangent is the limit of the outer tangent from the edge to the wheel and back (loop
    wheel -> edge -> far wheel, and edge first), in tangent points, directions and length
    (A13-A19)."""
    c = np.array([[0.0, 0.0], [r * (1 + eps) * math.cos(ang), r * (1 + eps) * math.sin(ang)],
                  [3.0 * math.cos(ang + 2.5), 3.0 * math.sin(ang + 2.5)]])
    radii = np.array([r, 0.0, 0.05])
    c_on = c.copy()
    c_on[1] = c[1] / (1 + eps)  # the edge on the rim
    for order in ([0, 1, 2], [1, 0, 2]):  # wheel -> edge, then edge -> wheel
        ex = track_path(c[order], radii[order])
        lim = track_path(c_on[order], radii[order], pinned=[True, False, False])
        np.testing.assert_allclose(lim.start[0], ex.start[0], atol=1e-3 * r)
        np.testing.assert_allclose(lim.end[0], ex.end[0], atol=1e-3 * r)
        np.testing.assert_allclose(lim.direction[0], ex.direction[0], atol=1e-3)
        assert lim.span_length[0] == 0.0
        assert lim.length == pytest.approx(ex.length, abs=1e-6 * r)


def test_design_track_length_is_nominal():
    q = ROBOT.design_dofs
    pts = KIN.wheel_centers(q)
    p = track_path(pts, KIN.wheel_radii)
    assert p.length == pytest.approx(ROBOT.track.nominal_length, abs=1e-8)


def test_step_corner_inserted_only_inside_the_loop():
    """A corner far ahead of the robot is no edge; one pushed into the lower run is."""
    poly = terrain_polyline(STAIRS)
    q = ROBOT.design_dofs.copy()
    q[1] = 0.36
    c = dict(zip(WHEEL_NAMES, KIN.wheel_centers(q), strict=True))
    r = {w: ROBOT.wheel(w).radius for w in WHEEL_NAMES}
    assert track_loop(poly, c, r) == (WHEEL_NAMES, ())
    bump = np.array([[-5.0, 0.0], [0.40, 0.0], [0.42, 0.02], [0.44, 0.0], [5.0, 0.0]])
    loop, edges = track_loop(terrain_polyline(bump), c, r)
    assert edges == ((0.42, 0.02),)
    assert loop.index("E0") == loop.index("W5") + 1  # between W5 (x 0.49) and W6 (x 0.35)


# ----------------------------------------------------------------------------- virtual work
def _flat_active(q):
    return ActiveSet(WHEEL_NAMES, (), tuple((w, TerrainFeature("segment", 1))
                                            for w in WHEEL_NAMES[2:]),
                     dict.fromkeys(SPRING_NAMES, "free"), True, "A", float(q[0]),
                     Traction("contacts"))


@given(dq=st.lists(st.floats(-0.05, 0.05), min_size=9, max_size=9))
@settings(max_examples=15, deadline=None)
def test_arm_moments_are_virtual_work(dq):
    """Each arm's moment equation (A22-A27) is, force by force, the virtual work of that
    force on a rotation of the arm: tension -dL_track/dtheta, contact d gap/dtheta, spring
    dL_s/dtheta, weight -d(m g z_G)/dtheta (derivatives by finite differences)."""
    q = ROBOT.design_dofs + np.asarray(dq)
    q[1] += 0.37
    system = PaperSystem(ROBOT, FLAT, _flat_active(q))
    A, b = system._force_matrix(q)  # residuals = A forces + b at this q (forces / W)
    sl = {k: slice(v.start - 9, v.stop - 9) for k, v in system.slices.items()}
    h = 1e-6
    poly = system.poly

    def track_len(qq):
        return track_path(KIN.wheel_centers(qq), KIN.wheel_radii).length

    def gaps(qq):
        c = KIN.wheel_centers(qq)
        return np.array([c[i, 1] - poly[1, 1] - KIN.wheel_radii[i] for i in range(2, 8)])

    def energy(qq):
        return ROBOT.gravity * KIN.body_masses @ KIN.body_cogs(qq)[:, 1]

    for row, (arm, _, _, _) in enumerate(ARM_EQUATIONS, start=3):
        k = {"FSA": 6, "BFF": 4, "BFR": 3, "BRR": 7, "BRF": 8, "RSA": 5}[arm]
        e = np.zeros(9)
        e[k] = h

        def d(f, e=e):
            return (f(q + e) - f(q - e)) / (2 * h)

        tension = A[row, sl["T"]].sum()  # unit (x W) tension on every span
        assert tension == pytest.approx(-d(track_len), abs=1e-7)
        np.testing.assert_allclose(A[row, sl["N"]], d(gaps), atol=1e-7)
        np.testing.assert_allclose(A[row, sl["F"]], d(KIN.spring_lengths), atol=1e-7)
        assert b[row] * W == pytest.approx(-d(energy), abs=1e-6)


#: the default robot with a rotation range on BFF and BRR (whatever the default design has)
HINGED = ROBOT.with_values(**{"bodies.BFF.rotation_range": (-0.4, 0.4),
                              "bodies.BRR.rotation_range": (-0.4, 0.4)})


def _stairs_active(traction, taut=True):
    springs = dict.fromkeys(SPRING_NAMES, "free") | {"S1": "max", "S4": "min"}
    contacts = tuple((w, TerrainFeature("segment", 1)) for w in WHEEL_NAMES[1:]) + \
        (("W3", TerrainFeature("vertex", 2)),)
    return ActiveSet(("W1", "W2", "E0", "W3", "W4", "W5", "W6", "W7", "W8"), ((1.5, 0.14),),
                     contacts, springs, taut, "A", 0.6, traction,
                     {"BFF": "min", "BRR": "max"})


def _stairs_q():
    q = ROBOT.design_dofs.copy()
    q[:3] = (0.6, 0.37, 0.01)
    return q


@pytest.mark.parametrize("traction", [Traction("contacts"), Traction("SF", point="A")])
def test_affine_form_is_the_force_equations(traction):
    """The fast path (``A x + b + mu B x_N`` built row by row) equals the equations as
    written, for any forces and mu, with an edge, two contacts on one wheel, W2 in contact, a
    spring on each stop, two hinge stops and a slack track."""
    q = _stairs_q()
    for taut in (True, False):
        system = PaperSystem(HINGED, STAIRS, _stairs_active(traction, taut))
        z = np.concatenate([q, np.random.default_rng(1).uniform(-1, 1, system.n - 9)])
        np.testing.assert_allclose(system.fast_residuals(z), system.residuals(z), atol=1e-14)


def test_jacobian_is_the_derivative_of_the_equations():
    """Force columns exact (bilinear in mu and N), DOF columns by central differences:
    both against central differences of the equations as written."""
    q = _stairs_q()
    system = PaperSystem(HINGED, STAIRS, _stairs_active(Traction("contacts")))
    z = np.concatenate([q, np.random.default_rng(2).uniform(-1, 1, system.n - 9)])
    J = system.jacobian(z)
    h = 1e-6
    for j in range(system.n):
        e = np.zeros(system.n)
        e[j] = h
        col = (system.residuals(z + e) - system.residuals(z - e)) / (2 * h)
        np.testing.assert_allclose(J[:, j], col, atol=1e-7, err_msg=f"column {j}")


def test_traction_is_mu_times_each_normal_force_and_steps_the_tension():
    """Body by body: with only the normal forces, mu and the tensions set, the residual of
    each wheel's tension equation is ``T_out - T_in - mu sum N`` (W2..W8 under the track; W1
    frictionless), the track piece over a step edge is ``T_out d_out - T_in d_in + N_C (nb +
    mu tb)`` (eqs. 19-20 with the edge's friction ``mu N_C`` along ``tb = -perp(nb)``, ``nb``
    the bisector ``d_in - d_out``), and the global Fx balance sees ``sum N (n_x + mu t_x)``
    over the wheel contacts and the edges."""
    q = _stairs_q()
    act = _stairs_active(Traction("contacts"))
    system = PaperSystem(HINGED, STAIRS, act)
    sl, rng = system.slices, np.random.default_rng(3)
    z = np.zeros(system.n)
    z[:9] = q
    z[sl["T"]] = rng.uniform(0.1, 1.0, system.n_span)
    z[sl["N"]] = rng.uniform(0.1, 1.0, len(system.contacts))
    z[sl["NE"]] = rng.uniform(0.1, 1.0, system.n_edge)
    mu = 0.37
    z[sl["S"]] = mu
    r = system.residuals(z)
    geo = system.geometry(q)
    T = z[sl["T"]]
    d = geo["path"].direction
    for k, el in enumerate(act.loop):
        if el.startswith("E"):
            NE = z[sl["NE"]][int(el[1:])]
            nb = (d[k - 1] - d[k]) / np.linalg.norm(d[k - 1] - d[k])
            tb = np.array([nb[1], -nb[0]])
            f = T[k] * d[k] - T[k - 1] * d[k - 1] + NE * (nb + mu * tb)
            rx = system.equation_names.index(f"edge {el} x (eq. 20)")
            assert [r[rx], r[rx + 1]] == pytest.approx(list(f), abs=1e-15)
            continue
        if el == "W1":
            continue
        N = sum(z[sl["N"]][i] for i, (w, _) in enumerate(system.contacts) if w == el)
        row = system.equation_names.index(f"{el} axle moment: tension step (eqs. 11-17)")
        assert r[row] == pytest.approx(T[k] - T[k - 1] - mu * N, abs=1e-15)
    fx = sum(z[sl["N"]][i] * (c[1][0] + mu * c[3][0])
             for i, c in enumerate(geo["contact"]))
    fx += sum(z[sl["NE"]][int(el[1:])] * (nb[0] + mu * tb[0])
              for el, (_, nb, tb) in geo["edges"].items())
    assert r[0] == pytest.approx(fx, abs=1e-14)
    # the forward tangent t = -perp(n): forward on a tread, upward against a riser/nosing
    for (_, f), c in zip(system.contacts, geo["contact"], strict=True):
        n, t = c[1], c[3]
        assert t == pytest.approx(np.array([n[1], -n[0]]))
        if f.kind == "segment":
            assert t == pytest.approx(np.array([1.0, 0.0]))


# ----------------------------------------------------------------------------- vs SLSQP
def test_flat_ground_slsqp_minimum_satisfies_the_paper_system():
    """Energy (SLSQP) and force (paper) methods agree on flat ground; the track tension of
    the paper system is SLSQP's multiplier of the track-length constraint, its wheel loads
    the multipliers of the wheel distances."""
    ref = SlsqpReference(ROBOT, FLAT)
    res = ref.solve(0.5)
    assert res.success
    act = infer_active_set(ROBOT, FLAT, res.q, station_point="A", station_value=0.5)
    assert act.taut and len(act.contacts) >= 3
    forces = None
    mult = res.forces()  # SLSQP's own multipliers (scipy >= 1.16)
    if mult is not None:
        forces = {"T0": mult["T"]} | {f"{w}_fz": mult[f"N_{w}"] for w in WHEEL_NAMES[2:]}
    # SLSQP stops ~1e-7 from the exact minimum: compare at that accuracy
    ch = check_solution(ROBOT, FLAT, act, res.q, forces, dof_tol=1e-6, force_tol=1e-4 * W,
                        residual_tol=1e-7)
    assert ch.success, ch.message
    assert ch.max_dof_diff < 1e-6
    assert ch.residual_at_solution < 1e-7
    nz = sum(ch.paper[f"{w}_fz"] for w in WHEEL_NAMES)
    assert nz == pytest.approx(W, rel=1e-9)  # A20, no traction on flat ground
    assert abs(ch.paper["C"]) < 1e-6 * W


def test_staircase_front_edge_slsqp_minimum_satisfies_the_paper_system():
    """Against the first riser the nosing presses the track between W2 and W3 (eqs. 19-22):
    the SLSQP minimum with the station force at A satisfies the paper system with that edge."""
    ref = SlsqpReference(ROBOT, STAIRS)
    q = None
    for s in (0.5, 0.6):
        res = ref.solve(s, q)
        q = res.q
    act = infer_active_set(ROBOT, STAIRS, q, station_point="A", station_value=0.6)
    assert len(act.edges) == 1 and act.loop.index("E0") == 2
    ch = check_solution(ROBOT, STAIRS, act, q, dof_tol=1e-6, residual_tol=1e-7)
    assert ch.success, ch.message
    assert ch.max_dof_diff < 1e-6
    p = ch.paper
    assert p["E0_fx"] < 0 < p["E0_fz"]  # the nosing pushes the track back and up
    assert max(abs(p[f"T{k}"] - p["T0"]) for k in range(len(act.loop))) < 1e-6 * W


# ----------------------------------------------------------------------------- rejects
def test_rejects_a_configuration_that_is_not_an_equilibrium():
    ref = SlsqpReference(ROBOT, FLAT)
    res = ref.solve(0.5)
    act = infer_active_set(ROBOT, FLAT, res.q, station_point="A", station_value=0.5)
    q_bad = res.q.copy()
    q_bad[2] += 2e-3  # pitched: wheels off the ground, arms out of balance
    ch = check_solution(ROBOT, FLAT, act, q_bad)
    assert not ch.success
    assert ch.residual_at_solution > 1e-6
    assert "does not satisfy" in ch.message


def test_rejects_wrong_forces():
    ref = SlsqpReference(ROBOT, FLAT)
    res = ref.solve(0.5)
    act = infer_active_set(ROBOT, FLAT, res.q, station_point="A", station_value=0.5)
    good = check_solution(ROBOT, FLAT, act, res.q)
    forces = {k: v for k, v in good.paper.items() if not k.startswith("q")}
    forces["F_S2"] += 5.0
    ch = check_solution(ROBOT, FLAT, act, res.q, forces)
    assert not ch.success and ch.worst_force == "F_S2"


# ----------------------------------------------------------------------------- bad input
@given(xs=st.lists(st.floats(-5, 5), min_size=3, max_size=8))
def test_terrain_x_must_not_decrease(xs):
    pts = [(x, 0.0) for x in xs]
    if any(b < a for a, b in zip(xs, xs[1:], strict=False)):
        with pytest.raises(InputError, match="terrain"):
            terrain_polyline(pts)
    else:
        assert len(terrain_polyline(pts)) == len(xs) + 2


@pytest.mark.parametrize("bad", [[1.0, 2.0], [[0.0, np.nan], [1.0, 0.0]], "stairs", [[0, 0]]])
def test_terrain_nonsense(bad):
    with pytest.raises(InputError, match="terrain"):
        terrain_polyline(bad)


def test_active_set_nonsense():
    ok = dict(edges=(), contacts=(), springs=dict.fromkeys(SPRING_NAMES, "free"), taut=True,
              station_point="A", station_value=0.0, traction=Traction("SF"))
    with pytest.raises(InputError, match="loop"):
        ActiveSet(("W2", "W1"), **ok)
    with pytest.raises(InputError, match="loop"):
        ActiveSet(("W1", "E0"), **ok)
    with pytest.raises(InputError, match="springs.S1"):
        ActiveSet(WHEEL_NAMES, **{**ok, "springs": {**ok["springs"], "S1": "stuck"}})
    with pytest.raises(InputError, match="traction"):
        ActiveSet(WHEEL_NAMES, **{**ok, "traction": Traction("track")})
    with pytest.raises(InputError, match="traction.direction"):
        ActiveSet(WHEEL_NAMES, **{**ok, "traction": Traction("SF", direction=(0.0, 0.0))})
    with pytest.raises(InputError, match="hinges"):
        ActiveSet(WHEEL_NAMES, **{**ok, "hinges": {"W3": "min"}})
    with pytest.raises(InputError, match="hinges.BFF"):
        ActiveSet(WHEEL_NAMES, **{**ok, "hinges": {"BFF": "stuck"}})


# ----------------------------------------------------------------------------- vs the core
core = pytest.importorskip("xxbot.statics.equilibrium")
from xxbot.statics.paper_system import check_equilibrium  # noqa: E402

R1 = ROBOT.wheel("W1").radius
TIGHT = dict(dof_tol=1e-9, force_tol=1e-7 * W)


def _assert_agrees(eq, terrain, robot=ROBOT):
    ch = check_equilibrium(eq, robot, terrain, **TIGHT)
    assert ch.success, f"s = {eq.s}: {ch.message}"
    return ch


def _capstan(mu, phi):
    """Tension ratio across a sharp point deflecting a belt by phi with friction ratio mu."""
    c, s = math.cos(phi / 2), math.sin(phi / 2)
    return (c + mu * s) / (c - mu * s)


def _assert_traction_physics(ch, eq):
    """Uniform mobilisation in the paper system's own numbers, going round the loop from W1:
    the tension rises by mu N across every wheel under the track and is multiplied by the
    capstan factor ``(cos(phi/2) + mu sin(phi/2)) / (cos(phi/2) - mu sin(phi/2))`` across a step
    edge deflecting it by phi; C = r1 (T_down - T_up) (eq. 18); the traction resultant is at most
    the sum of the tangential forces (|mu| times all the normal forces, edges included)."""
    p = ch.paper
    loop = ch.active.loop
    n = len(loop)
    assert len(eq.track.spans) >= n  # the result may carry unloaded rim edges as well
    tf = np.array([p["traction_fx"], p["traction_fz"]])
    mu = p["mu_W"] / W
    assert p[f"T{n - 1}"] - p["T0"] >= -1e-9 * W  # tight side into the sprocket when climbing
    assert p["C"] == pytest.approx(R1 * (p[f"T{n - 1}"] - p["T0"]), abs=1e-9 * W)
    normal = {w.name: w.normal_force for w in eq.wheels if w.contact_point is not None}
    d = PaperSystem(ROBOT, STAIRS, ch.active).geometry(eq.q)["path"].direction
    for k, el in enumerate(loop[1:], start=1):
        T_in, T_out = p[f"T{k - 1}"], p[f"T{k}"]
        if el.startswith("E"):
            phi = math.atan2(d[k - 1, 0] * d[k, 1] - d[k - 1, 1] * d[k, 0], d[k - 1] @ d[k])
            assert phi > 0.0  # the track turns counter-clockwise over the edge
            assert T_out == pytest.approx(T_in * _capstan(mu, phi), abs=1e-9 * W)
        else:
            assert T_out - T_in == pytest.approx(mu * normal.get(el, 0.0), abs=1e-9 * W)
    sum_n = sum(normal.get(el, 0.0) for el in loop if el != "W1") + \
        sum(p[f"{el}_N"] for el in loop if el.startswith("E"))
    assert np.linalg.norm(tf) <= mu * sum_n + 1e-7 * W  # tangents of different directions
    assert eq.friction_required == pytest.approx(mu, abs=1e-9)


def test_core_flat_ground_agrees():
    """On flat ground no traction is needed: mu = 0, all tensions equal, C = 0."""
    for s in (0.3, 1.0):
        eq = core.solve_station(ROBOT, STAIRS if s < 0.5 else FLAT, s)
        assert eq.audit.success, eq.message  # a verified equilibrium (whatever its outcome)
        ch = _assert_agrees(eq, STAIRS if s < 0.5 else FLAT)
        p = ch.paper
        assert p["mu_W"] < 1e-9 * W
        assert abs(p["C"]) < 1e-9 * W
        n = len(eq.track.spans)
        assert max(abs(p[f"T{k}"] - p["T0"]) for k in range(n)) < 1e-9 * W
        assert sum(p[f"{w}_fz"] for w in WHEEL_NAMES) == pytest.approx(W, rel=1e-9)  # A20


@pytest.fixture(scope="module")
def nosing_chain():
    """Warm-started core chain from flat ground (s = 0.3 m) to the first nosing of the
    staircase (0.55 .. 0.66 m, 5 mm then 2 mm steps), as a climb would do it."""
    solver = core.get_solver(ROBOT, STAIRS)
    prev = core.solve_station(ROBOT, STAIRS, 0.3)
    out = []
    for s in np.concatenate([np.arange(0.55, 0.60, 0.005), np.arange(0.60, 0.6601, 0.002)]):
        prev = core.solver_solve(solver, float(s), prev.extras["warm"])
        out.append(prev)
    return out


def test_core_chain_onto_the_first_nosing_agrees(nosing_chain):
    """Where the front span meets the first nosing (eqs. 19-22) the traction grows from zero:
    every verified station agrees with the paper system, tensions stepping by mu N across the
    wheels, and mu grows with s once the edge presses."""
    checked = [(eq, _assert_agrees(eq, STAIRS)) for eq in nosing_chain if eq.audit.success]
    assert len(checked) >= 0.8 * len(nosing_chain)
    with_edge = [(eq, ch) for eq, ch in checked if eq.edges]
    assert len(with_edge) >= 10, "no verified stations with a step edge"
    for eq, ch in checked:
        _assert_traction_physics(ch, eq)
    mus = [ch.paper["mu_W"] / W for _, ch in with_edge]
    assert mus[-1] > 0.1 and np.all(np.diff(mus) > 0)
    for _, ch in with_edge:  # the nosing pushes the track back and up
        assert ch.paper["E0_fx"] < 0 < ch.paper["E0_fz"]


def test_core_step_edge_friction_is_mu_times_its_normal_force(nosing_chain):
    """Where the nosing presses on the track with traction (mu > 0), the edge's reaction in
    both models has a tangential part |mu| times its normal part (along the bisector of the
    two spans), pointing forward and up (it holds the robot on the stairs), and the tension
    rises across the edge (eqs. 19-20 with friction)."""
    cases = [(eq, check_equilibrium(eq, ROBOT, STAIRS, **TIGHT)) for eq in nosing_chain
             if eq.audit.success and eq.edges and eq.friction_required > 0.05]
    cases = [(eq, ch) for eq, ch in cases if ch.paper.get("E0_N", 0.0) > 1e-3 * W]
    assert len(cases) >= 5, "no verified stations with a loaded, frictional edge"
    for eq, ch in cases:
        assert ch.success, f"s = {eq.s}: {ch.message}"
        mu = eq.friction_required
        p = ch.paper
        loop = ch.active.loop
        k = loop.index("E0")
        d = PaperSystem(ROBOT, STAIRS, ch.active).geometry(eq.q)["path"].direction
        nb = (d[k - 1] - d[k]) / np.linalg.norm(d[k - 1] - d[k])
        tb = np.array([nb[1], -nb[0]])
        R = np.array([p["E0_fx"], p["E0_fz"]])
        assert R @ nb == pytest.approx(p["E0_N"], rel=1e-12)
        assert R @ tb == pytest.approx(mu * (R @ nb), rel=1e-7)  # the paper system
        assert tb[0] > 0 and tb[1] > 0  # the edge's friction pushes the track forward and up
        assert p[f"T{k}"] > p[f"T{k - 1}"]
        # the core's edge: its reaction has the same tangential / normal ratio
        edge = min(eq.edges, key=lambda e: math.dist(e.point, ch.active.edges[0]))
        Rc = np.asarray(edge.force, float)
        tang = math.sqrt(max(Rc @ Rc - edge.normal_force ** 2, 0.0))
        assert tang / edge.normal_force == pytest.approx(mu, rel=1e-7)
        assert Rc @ tb == pytest.approx(mu * edge.normal_force, rel=1e-7)


def test_core_traction_station_perturbed_is_rejected(nosing_chain):
    """A station with traction: moving a DOF, stepping one tension more than mu N, or
    turning a wheel's terrain force is caught."""
    eq = [e for e in nosing_chain if e.audit.success and e.friction_required > 0.1][0]
    assert check_equilibrium(eq, ROBOT, STAIRS).success
    q = eq.q.copy()
    q[1] += 1e-5  # the robot lifted: contacts open, the track stretches
    ch = check_equilibrium(dataclasses.replace(eq, q=q), ROBOT, STAIRS)
    assert not ch.success
    spans = list(eq.track.spans)
    k = next(i for i, sp in enumerate(spans) if sp.start_of == "W6")
    spans[k] = dataclasses.replace(spans[k], tension=spans[k].tension + 1.0)
    ch = check_equilibrium(dataclasses.replace(
        eq, track=dataclasses.replace(eq.track, spans=tuple(spans))), ROBOT, STAIRS)
    assert not ch.success and ch.worst_force.startswith("T")
    wheels = tuple(dataclasses.replace(w, ground_force=(w.ground_force[0] + 1.0,
                                                        w.ground_force[1]))
                   if w.name == "W5" else w for w in eq.wheels)
    ch = check_equilibrium(dataclasses.replace(eq, wheels=wheels), ROBOT, STAIRS)
    assert not ch.success and ch.worst_force.startswith("W5_")


@pytest.mark.parametrize("deg", [3.0, 10.0])
def test_uniform_slope_closed_form(deg):
    """Analytic case: on a plane slope of angle a, with every ground wheel on it, the
    contacts share one normal n, so the global force balance sum N (n + mu t) = W e_z gives
    mu = tan(a), sum N = W cos(a), sum f = W sin(a) whatever the load distribution, and
    C = r1 W sin(a) (eq. 18). The paper system alone (Newton from the flat-ground pose
    turned onto the slope) and the core (warm-started from flat ground) both find it."""
    a = math.radians(deg)
    slope = Terrain.from_points([(-5.0, -5.0 * math.tan(a)), (5.0, 5.0 * math.tan(a))])
    flat = Terrain.flat(x_start=-5.0, length=10.0)
    e0 = core.solve_station(ROBOT, flat, 0.0)
    assert e0.audit.success and e0.friction_required == 0.0
    q = e0.q.copy()
    c, s = math.cos(a), math.sin(a)
    q[0], q[1] = c * e0.q[0] - s * e0.q[1], s * e0.q[0] + c * e0.q[1]
    q[2:] += a
    from xxbot.statics.paper_system import active_set_from_equilibrium

    act = dataclasses.replace(active_set_from_equilibrium(e0, flat), station_value=float(q[0]))
    system = PaperSystem(ROBOT, slope, act)
    out = system.solve(system.force_guess(q + 1e-4))
    assert out.success, out.message
    u = out.unknowns
    assert u.traction == pytest.approx(math.tan(a), rel=1e-9)
    assert sum(u.normal.values()) == pytest.approx(W * c, rel=1e-9)
    assert u.tensions[-1] - u.tensions[0] == pytest.approx(W * s, rel=1e-9)
    assert u.torque == pytest.approx(R1 * W * s, rel=1e-9)
    # the core, warm-started with the flat-ground multipliers
    w0 = e0.extras["warm"]
    eq = core.solve_station(ROBOT, slope, float(q[0]), core.WarmStart(q, w0.active, w0.lam))
    assert eq.audit.success, eq.message
    ch = _assert_agrees(eq, slope)
    assert eq.friction_required == pytest.approx(math.tan(a), rel=1e-9)
    assert eq.drive_torque == pytest.approx(R1 * W * s, rel=1e-9)
    np.testing.assert_allclose(eq.traction.force, W * s * np.array([c, s]), atol=1e-7 * W)
    _assert_traction_physics(ch, eq)


def test_core_hinge_stop_agrees():
    """An arm held on a hinge stop (a rotation range set, from the robot's own flat-ground
    pose, between the design pose and that pose): the stop moment is one more unknown of the
    arm's moment balance (A22-A27), and the paper system finds the core's."""
    from xxbot.description.robot import ARM_NAMES
    from xxbot.kinematics.forward import arm_rotations

    e0 = core.solve_station(ROBOT, FLAT, 1.0)
    rot = arm_rotations(KIN, e0.q)
    i = int(np.argmax(np.abs(rot)))
    arm, r = ARM_NAMES[i], float(rot[i])
    assert abs(r) > 1e-3
    old = ROBOT.body(arm).rotation_range or (-1.0, 1.0)
    rng = (0.5 * r, old[1]) if r < 0 else (old[0], 0.5 * r)
    robot = ROBOT.with_values(**{f"bodies.{arm}.rotation_range": rng})
    eq = core.solve_station(robot, FLAT, 1.0, e0.extras["warm"])
    assert eq.audit.success, eq.message
    h = {x.name: x for x in eq.hinges}[arm]
    assert h.state == ("lower stop" if r < 0 else "upper stop")
    ch = _assert_agrees(eq, FLAT, robot)
    assert abs(ch.paper[f"M_{arm}"]) > 1e-3 * W  # the stop holds the arm
    assert ch.paper[f"M_{arm}"] == pytest.approx(h.stop_moment, abs=1e-7 * W)
    # without the stop moment the arm does not balance
    hinges = tuple(dataclasses.replace(x, state="free") if x.name == arm else x
                   for x in eq.hinges)
    assert not check_equilibrium(dataclasses.replace(eq, hinges=hinges), robot, FLAT).success


def test_slsqp_reference_is_the_core_problem_on_flat_ground():
    """Where the traction is zero (flat ground) the SLSQP baseline solves the core's problem:
    the same pose from a start 5 mm and a few mrad away."""
    eq = core.solve_station(ROBOT, FLAT, 1.0)
    ref = SlsqpReference(ROBOT, FLAT)
    start = eq.q + np.array([0.0, 0.005, 0.003, -0.003, 0.003, 0.003, -0.003, 0.003, -0.003])
    res = ref.solve(1.0, start)
    assert res.success
    assert np.max(np.abs(res.q - eq.q)) < 1e-6
    assert res.forces() is None or res.forces()["T"] == pytest.approx(
        eq.track.tension_up, rel=1e-4)


def test_core_non_equilibrium_is_rejected():
    """The check fails if the core returned positions or forces that do not balance."""
    eq = core.solve_station(ROBOT, FLAT, 1.0)
    assert eq.audit.success and check_equilibrium(eq, ROBOT, FLAT).success
    q = eq.q.copy()
    q[3] += 1e-4  # BFR turned a little: its moment no longer balances
    ch = check_equilibrium(dataclasses.replace(eq, q=q), ROBOT, FLAT)
    assert not ch.success
    springs = tuple(dataclasses.replace(s, force=s.force + 1.0) if s.name == "S3" else s
                    for s in eq.springs)
    ch = check_equilibrium(dataclasses.replace(eq, springs=springs), ROBOT, FLAT)
    assert not ch.success and ch.worst_force == "F_S3"
