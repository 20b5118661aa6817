"""Station solver: physics invariants that fail for a non-equilibrium (issue 3, items 1-2b)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError
from xxbot.statics.audit import audit
from xxbot.statics.equilibrium import N_DOF, get_solver, solve_station
from xxbot.statics.model import StaticsModel, belt_loop
from xxbot.statics.result import OUTCOMES

ROBOT = default_robot()
W = ROBOT.weight
FLAT = Terrain.flat(4.0)
STAIRS = Terrain.staircase(0.14, 0.25, 4)


@pytest.fixture(scope="module")
def flat_eq():
    return solve_station(ROBOT, FLAT, 1.0)


def test_flat_ground_is_a_verified_equilibrium(flat_eq):
    eq = flat_eq
    assert eq.audit.success, eq.audit.message
    assert eq.audit.max_relative_residual < 1e-9
    assert eq.outcome in OUTCOMES
    assert eq.q[0] == pytest.approx(1.0, abs=1e-12)


def test_flat_ground_vertical_and_moment_balance(flat_eq):
    """Sum of the normal forces = weight; moment balance about any point (eqs. A20-A21)."""
    eq = flat_eq
    fz = sum(w.ground_force[1] for w in eq.wheels) + sum(e.force[1] for e in eq.edges)
    assert fz == pytest.approx(W, rel=1e-9)
    fx = sum(w.ground_force[0] for w in eq.wheels)
    assert abs(fx) < 1e-7 * W  # nothing to push against on flat ground
    for xp in (-3.0, 0.0, 1.7):
        m = sum(w.ground_force[1] * (w.contact_point[0] - xp) for w in eq.wheels
                if w.contact_point is not None)
        assert m == pytest.approx(W * (eq.cog[0] - xp), rel=1e-9, abs=1e-9 * W)
    # no traction needed: both sides of the sprocket carry the same tension, no torque
    assert eq.track.tension_up == pytest.approx(eq.track.tension_down, abs=1e-7 * W)
    assert abs(eq.drive_torque) < 1e-6 * W
    assert eq.friction_required < 1e-9


def test_flat_ground_load_spread_and_track_taut(flat_eq):
    eq = flat_eq
    loaded = [w.name for w in eq.wheels if w.normal_force > 0.02 * W]
    assert len(loaded) >= 3, loaded
    assert eq.track.taut
    assert eq.track.length == pytest.approx(ROBOT.track.nominal_length, abs=1e-9)
    assert eq.track.tension_up > 0


def test_contacts_complementary(flat_eq):
    for w in flat_eq.wheels:
        assert w.clearance > -1e-9
        if w.normal_force > 1e-6:
            assert abs(w.clearance) < 1e-9
    for s in flat_eq.springs:
        spr = ROBOT.spring(s.name)
        assert spr.min_length - 1e-12 <= s.length <= spr.max_length + 1e-12
        if s.state == "elastic":
            assert s.force == pytest.approx(float(spr.force(s.length)), rel=1e-9)


def _constraint_values(model: StaticsModel, q, active_contacts, stops):
    fr = model.frame(q)
    gap = model.chain_gaps(fr)[0]
    L, _, _ = model.springs(fr, hessian=False)
    vals = [model.L_nom - model.loop(fr).length, q[0]]
    vals += [gap[w, c] for w, c in active_contacts]
    vals += [(model.Lmax[k] - L[k]) if side == "max" else (L[k] - model.Lmin[k])
             for k, side in stops]
    return np.array(vals)


def test_energy_is_a_local_minimum_on_flat_ground(flat_eq):
    """Perturbations that keep the active constraints raise the potential energy."""
    sol = get_solver(ROBOT, FLAT)
    m = sol.model
    warm = flat_eq.extras["warm"]
    lam = warm.lam
    contacts = [ws for ws in warm.active.contacts if lam[("contact", ws)] > 1e-9 * W]
    stops = [st for st in warm.active.stops if lam[("stop", st)] > 1e-9 * W]
    q0 = flat_eq.q
    E0 = m.energy(m.frame(q0), hessian=False)[0]
    target = _constraint_values(m, q0, contacts, stops)

    def project(q):
        for _ in range(30):
            c = _constraint_values(m, q, contacts, stops) - target
            if np.abs(c).max() < 1e-13:
                break
            J = np.array([(_constraint_values(m, q + h, contacts, stops) - target - c) / 1e-7
                          for h in np.eye(N_DOF) * 1e-7]).T
            q = q - np.linalg.lstsq(J, c, rcond=None)[0]
        return q

    rng = np.random.default_rng(3)
    raised = 0
    for _ in range(40):
        d = rng.normal(size=N_DOF)
        d[0] = 0.0
        q = project(q0 + 2e-3 * d / np.linalg.norm(d))
        fr = m.frame(q)
        gap = m.chain_gaps(fr)[0]
        if gap.min() < -1e-9:
            continue
        E = m.energy(fr, hessian=False)[0]
        assert E > E0 - 1e-9
        raised += E > E0
    assert raised >= 5


def test_audit_catches_perturbed_solutions(flat_eq):
    eq = flat_eq
    assert audit(ROBOT, FLAT, eq).success
    # one normal force 1 N too large
    k = next(i for i, w in enumerate(eq.wheels) if w.normal_force > 1.0)
    w = eq.wheels[k]
    bad_w = dataclasses.replace(w, ground_force=(w.ground_force[0], w.ground_force[1] + 1.0))
    bad = dataclasses.replace(eq, wheels=eq.wheels[:k] + (bad_w,) + eq.wheels[k + 1:])
    res = audit(ROBOT, FLAT, bad)
    assert not res.success and res.max_relative_residual > 1e-4
    # a spring force off eq. 10
    s = eq.springs[1]
    bad = dataclasses.replace(eq, springs=(eq.springs[0], dataclasses.replace(s, force=s.force
                                                                              + 5.0))
                              + eq.springs[2:])
    assert not audit(ROBOT, FLAT, bad).success
    # the tension of one span changed
    sp = eq.track.spans[3]
    spans = eq.track.spans[:3] + (dataclasses.replace(sp, tension=sp.tension + 10.0),) \
        + eq.track.spans[4:]
    bad = dataclasses.replace(eq, track=dataclasses.replace(eq.track, spans=spans))
    assert not audit(ROBOT, FLAT, bad).success
    # the whole robot 1 mm lower: the wheels penetrate
    wheels = tuple(dataclasses.replace(w, center=(w.center[0], w.center[1] - 1e-3))
                   for w in eq.wheels)
    bad = dataclasses.replace(eq, wheels=wheels)
    res = audit(ROBOT, FLAT, bad)
    assert not res.success and res.penetration > 5e-4


def test_audit_residuals_respond_to_a_force_as_statics_says(flat_eq):
    """An extra force dF at a wheel's contact point shows up in the audit's residuals exactly
    as statics says: the arm carrying the wheel passes it to SF through its hinge, so SF's
    force residual is dF; the arm's moment residual about its hinge is (p - P) x dF and SF's
    about A is (P - A) x dF; the wheel's moment about its axle is (p - c) x dF."""
    eq = flat_eq
    base = audit(ROBOT, FLAT, eq)
    from xxbot.description.robot import ARM_PIVOT_NAME, WHEEL_BODY

    checked = 0
    for k, w in enumerate(eq.wheels):
        body = WHEEL_BODY[w.name]
        if w.contact_point is None or body == "SF":
            continue
        dF = np.array([3.0, -2.0])
        bad_w = dataclasses.replace(w, ground_force=tuple(np.asarray(w.ground_force) + dF))
        res = audit(ROBOT, FLAT, dataclasses.replace(
            eq, wheels=eq.wheels[:k] + (bad_w,) + eq.wheels[k + 1:]))
        p, c = np.asarray(w.contact_point), np.asarray(w.center)
        P, A = np.asarray(eq.pivots[ARM_PIVOT_NAME[body]]), np.asarray(eq.pivots["A"])

        def cross(a, b):
            return float(a[0] * b[1] - a[1] * b[0])

        f0, f1 = np.asarray(base.force_residuals["SF"]), np.asarray(res.force_residuals["SF"])
        np.testing.assert_allclose(f1 - f0, dF, atol=1e-9)
        assert res.moment_residuals[body] - base.moment_residuals[body] == pytest.approx(
            cross(p - P, dF), abs=1e-9)
        assert res.moment_residuals["SF"] - base.moment_residuals["SF"] == pytest.approx(
            cross(P - A, dF), abs=1e-9)
        assert any(f"{w.name}: moment {cross(p - c, dF):.3g} N m about its axle" in f
                   for f in res.failures)
        checked += 1
    assert checked >= 4


def test_result_objects_are_views_of_the_reported_record():
    """The wheels, spans, edges, springs, hinges and bodies an equilibrium reports are built
    (on first access) from the record the solver filled in and the audit read: flattened
    back they give that record bit for bit; a copy made by dataclasses.replace carries the
    objects and no record, and audits and pickles the same."""
    import pickle

    from xxbot.statics.result import reported_arrays

    eq = solve_station(ROBOT, STAIRS, 1.2, guess=solve_station(ROBOT, STAIRS, 1.2).extras["warm"])
    assert eq.reported is not None
    assert eq.success and len(eq.edges) >= 2 and any(w.contact_point is None for w in eq.wheels)
    rec = eq.reported
    again = reported_arrays(eq)
    for f in dataclasses.fields(rec):
        a, b = getattr(rec, f.name), getattr(again, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(np.asarray(a, float), b), f.name
        else:
            assert tuple(a) == tuple(b) if isinstance(a, tuple) else a == b, f.name
    copy = dataclasses.replace(eq, message="copy")
    assert copy.reported is None and copy.wheels == eq.wheels and copy.track == eq.track
    assert audit(ROBOT, STAIRS, copy) == audit(ROBOT, STAIRS, eq) == eq.audit
    fresh = solve_station(ROBOT, STAIRS, 1.2, guess=eq.extras["warm"])
    assert "_wheels" not in fresh.__dict__  # nothing built yet
    back = pickle.loads(pickle.dumps(fresh))
    assert back.wheels == eq.wheels and back.springs == eq.springs and back.hinges == eq.hinges


def test_the_solver_s_records_are_what_the_constructors_make(flat_eq):
    """``ReportedArrays.of`` and ``Equilibrium.from_reported`` (the solver's constructors,
    without the frozen dataclasses' per-field sets) give what the dataclass constructors
    give: the same fields, equal results, the defaults and a fresh ``extras``; a missing or
    unknown field is a TypeError, as it is for the constructor."""
    from xxbot.statics.result import Equilibrium, ReportedArrays

    rec = flat_eq.reported
    values = {f.name: getattr(rec, f.name) for f in dataclasses.fields(rec)}
    made = ReportedArrays(**values)
    fast = ReportedArrays.of(**values)
    assert type(fast) is ReportedArrays and vars(fast).keys() == vars(made).keys()
    assert all(vars(fast)[k] is vars(made)[k] for k in values)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.taut = False
    with pytest.raises(TypeError, match="missing"):
        ReportedArrays.of(**{k: v for k, v in values.items() if k != "taut"})
    with pytest.raises(TypeError, match="unknown"):
        ReportedArrays.of(**values, colour="red")
    plain = [f.name for f in dataclasses.fields(Equilibrium)
             if f.init and f.name not in ("bodies", "wheels", "edges", "springs", "track",
                                          "hinges", "iterations", "jump", "extras")]
    given = {name: getattr(flat_eq, name) for name in plain}
    eq = Equilibrium.from_reported(rec, **given)
    assert eq.reported is rec and "_wheels" not in eq.__dict__  # built when asked for
    assert eq == flat_eq.__class__(**given, bodies=flat_eq.bodies, wheels=flat_eq.wheels,
                                   edges=flat_eq.edges, springs=flat_eq.springs,
                                   track=flat_eq.track, hinges=flat_eq.hinges)
    assert eq.iterations == 0 and eq.jump is None and eq.extras == {}
    assert eq.extras is not Equilibrium.from_reported(rec, **given).extras
    kept = Equilibrium.from_reported(rec, **given, wheels=())  # an object given is kept
    assert kept.wheels == () and kept.springs == flat_eq.springs
    with pytest.raises(TypeError, match="missing"):
        Equilibrium.from_reported(rec, **{k: v for k, v in given.items() if k != "s"})
    with pytest.raises(TypeError, match="unknown"):
        Equilibrium.from_reported(rec, **given, colour="red")


def test_the_solver_s_records_hold_what_the_checked_constructors_hold():
    """The solver's unchecked constructors (``ReportedArrays.of_fields``,
    ``Equilibrium.from_fields``) leave the fields that ``ReportedArrays.of`` and
    ``Equilibrium.from_reported`` leave, in the same order."""
    from xxbot.statics.result import Equilibrium, ReportedArrays

    eq = solve_station(ROBOT, STAIRS, 1.1)  # its components not built yet
    rec = eq.reported
    assert list(vars(ReportedArrays.of(**vars(rec)))) == list(vars(rec))
    given = {k: v for k, v in vars(eq).items() if k != "reported"}
    assert list(vars(Equilibrium.from_reported(rec, **given))) == list(vars(eq))


def test_result_exports(flat_eq):
    d = flat_eq.to_dict()
    assert d["s_m"] == pytest.approx(1.0)
    assert len(d["wheels"]) == 8 and len(d["springs"]) == 4 and len(d["bodies"]) == 7
    assert sum(b["weight_N"] for b in d["bodies"]) == pytest.approx(W)
    pytest.importorskip("pandas")
    df = flat_eq.to_dataframe()
    assert len(df) == 1 and "T_up_N" in df.columns


def test_model_derivatives_match_finite_differences():
    """Exact gradients and Hessians (energy, belt with a step edge inserted, contacts)."""
    terrain = Terrain.single_step(0.14, x_step=1.18)
    m = StaticsModel(ROBOT, terrain)
    q = ROBOT.design_dofs.copy()
    q[:3] = (0.3, 0.33, 0.08)
    q[3:] += np.array([0.02, -0.03, 0.01, 0.02, -0.01, 0.03])
    fr = m.frame(q)
    lp = m.loop(fr)
    assert "E" in lp.kind  # the nosing cuts the front span and is wrapped
    h = 1e-6
    E, g, H = m.energy(fr)

    def grad_belt(qq):
        f = m.frame(qq)
        return m.span_terms(f, m.loop(f), range(len(m.loop(f).kind)))

    Q, dQ = grad_belt(q)
    for i in range(N_DOF):
        e = np.zeros(N_DOF)
        e[i] = h
        Ep, gp, _ = m.energy(m.frame(q + e))
        Em, gm, _ = m.energy(m.frame(q - e))
        assert (Ep - Em) / (2 * h) == pytest.approx(g[i], rel=1e-6, abs=1e-6)
        np.testing.assert_allclose((gp - gm) / (2 * h), H[:, i], rtol=1e-5, atol=1e-4)
        Lp = m.loop(m.frame(q + e)).length
        Lm = m.loop(m.frame(q - e)).length
        assert -(Lp - Lm) / (2 * h) == pytest.approx(Q[i], rel=1e-6, abs=1e-8)
        Qp, _ = grad_belt(q + e)
        Qm, _ = grad_belt(q - e)
        np.testing.assert_allclose((Qp - Qm) / (2 * h), dQ[:, i], rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("s", [0.45, 0.66, 0.81, 1.07, 1.33])
def test_energy_constraint_jacobian_matches_finite_differences(s):
    """The SLSQP fallback's constraint Jacobian (track length, gaps, stops) is exact."""
    solver = get_solver(ROBOT, STAIRS)
    q = solver.initial_guess(s)
    q[1] += 0.003
    q[2:] += np.array([0.01, -0.02, 0.015, 0.01, -0.01, 0.02, -0.015])
    val, jac = solver.energy_constraints(q)
    assert jac.shape == (len(val), N_DOF)
    h = 1e-7
    for k in range(N_DOF):
        e = np.zeros(N_DOF)
        e[k] = h
        fd = (solver.energy_constraints(q + e)[0] - solver.energy_constraints(q - e)[0]) / (2 * h)
        np.testing.assert_allclose(jac[:, k], fd, rtol=1e-5, atol=1e-4)


def test_belt_length_matches_the_geometry_module():
    from xxbot.geometry.belt import belt_length

    m = StaticsModel(ROBOT, FLAT)
    fr = m.frame(ROBOT.design_dofs)
    c = fr.pos[m.i_wheel]
    lp = belt_loop(c, m.radii, np.zeros((0, 2)))
    assert lp.length == pytest.approx(belt_length(c, m.radii), abs=1e-12)
    assert lp.length == pytest.approx(ROBOT.track.nominal_length, abs=1e-6)


@pytest.mark.parametrize("s", [math.nan, math.inf])
def test_bad_station(s):
    with pytest.raises(InputError):
        solve_station(ROBOT, FLAT, s)


def test_bad_guess():
    with pytest.raises(InputError):
        solve_station(ROBOT, FLAT, 1.0, guess=np.zeros(3))


def test_rounded_nosings_are_refused():
    with pytest.raises(InputError):
        solve_station(ROBOT, Terrain.staircase(0.14, 0.25, 2, nosing_radius=0.01), 0.5)


@pytest.mark.parametrize("steps", [3, 4])
def test_cold_start_with_the_front_wheel_near_the_first_riser(steps):
    """The first station of a sweep: the robot on the floor, its front wheel 6 cm from the first
    riser. The start is the design pose lowered vertically onto the floor (lowering it until a
    wheel touched the nosing left it 10 cm in the air, and the energy minimisation from there
    rolled it over with a 3-step staircase)."""
    terrain = Terrain.staircase(0.14, 0.25, steps)
    eq = solve_station(ROBOT, terrain, 0.38)
    assert eq.success, eq.message
    assert abs(math.degrees(eq.q[2])) < 5.0
    assert all(w.contact_point is None or abs(w.contact_point[1]) < 1e-6 for w in eq.wheels)


@pytest.mark.parametrize("s", [0.78, 0.80])
def test_cold_start_where_the_first_taut_path_is_inconsistent(s):
    """W3 on the first tread, the rear on the floor (the first-step configuration of Table 6):
    the cold starts converge to poses on which the taut track would wrap W7 the wrong way while
    W6 crosses it; the other track paths from the energy minimum give a verified equilibrium,
    leaning onto the stairs as the sweep's branch does there (pitch about 10 deg)."""
    eq = solve_station(ROBOT, STAIRS, s)
    assert eq.success, eq.message
    assert eq.audit.success and eq.audit.max_relative_residual < 1e-6
    assert 5.0 < math.degrees(eq.q[2]) < 15.0


def test_track_force_derivative_with_capstan_edges_matches_finite_differences():
    """The track's generalised force with friction at the step edges it wraps (the capstan
    factor of each edge) has the exact derivative in q, also where, inside a Newton solve with
    the track path held fixed, an edge is turned the other way (its wrap angle clamped at 0:
    that edge passes the tension on unchanged and has no derivative)."""
    from xxbot.statics.equilibrium import solver_solve

    solver = get_solver(ROBOT, STAIRS)
    m = solver.model
    eq = solver_solve(solver, 1.27, None)
    assert eq.success, eq.message
    topology = m.loop(m.frame(eq.q)).topology
    q = eq.q.copy()
    q[1] += 0.005  # lifted: the last edge of the path turns the track the other way
    act = eq.extras["warm"].active.copy()
    lam = np.zeros(act.n)
    lam[0] = 500.0  # track tension T_up [N]

    def forces(qq, mu):
        fr = m.frame(qq)
        lp = m.loop(fr, topology=topology, lift={})
        qs, dqs = m.span_pulls(fr, lp, True)
        return lp, solver.track_forces(fr, lp, act, lam, mu, m.chain_gaps(fr), qs, dqs, True, [])

    lp, _ = forces(q, 0.8)
    wraps = [lp.wrap[j] for j in range(len(lp.kind)) if lp.kind[j] == "E"]
    assert min(wraps) < 0 < max(wraps)
    # mu 3.5: an edge in the self-locking range of an iterate (mu tan(phi/2) > 1, the ratio
    # clamped), with the clamped ratio's own derivative
    assert 3.5 * math.tan(-0.5 * min(wraps)) > 1.0
    for mu in (0.0, 0.8, 3.5):
        dq = forces(q, mu)[1]["dq"]
        h = 1e-7
        fd = np.column_stack([(forces(q + h * e, mu)[1]["r"] - forces(q - h * e, mu)[1]["r"])
                              / (2 * h) for e in np.eye(N_DOF)])
        np.testing.assert_allclose(dq, fd, rtol=1e-6, atol=1e-3)


def test_the_loop_check_accepts_what_the_audit_accepts():
    """A wheel outside the loop that touches a span within the audit's penetration tolerance
    does not make the loop inconsistent (both check the same cut of a wheel through the
    track)."""
    from xxbot.statics import audit as audit_module
    from xxbot.statics import model as model_module

    assert model_module.CROSS_ACCEPT_TOL == audit_module.PENETRATION_TOL


@pytest.mark.parametrize("s_range", [(1.20, 1.27), (1.64, 1.69)])
def test_a_1_mm_sweep_verifies_where_a_wheel_meets_the_track(s_range):
    """Two stretches of the default ascent where the 1 mm sweep used to fail (13 Dec): at
    x_A = 1.262 m W6 touches the track's span 8.6e-9 m deep, which the loop check rejected
    although the audit accepts it; at 1.678 m W7 leaves the terrain and Newton from the pose
    moved rigidly to the station does not converge, from the previous pose itself it does.
    Every station after the cold start is a verified, stable equilibrium."""
    from xxbot.statics.climb import climb

    res = climb(ROBOT, STAIRS, step=0.001, s_range=s_range)
    for st in res.stations[1:]:
        assert st.success, (st.s, st.outcome, st.message)
        assert st.audit.success and st.audit.max_relative_residual < 1e-6


def test_the_quick_solve_is_the_whole_solve_where_full_steps_converge():
    """quick_solve (a sweep's first try of a sub-step: full Newton steps only) gives the whole
    solve's equilibrium, bit for bit, where full steps converge, and None (nothing built)
    where they do not (the whole solve then went on past their 50 iterations): warm starts
    2.5 and 5 mm on along the default ascent over the first nosing, where the branch ends at
    0.6641 m (from 0.6600 m to 0.6650 m neither converges)."""
    from xxbot.statics.climb import climb
    from xxbot.statics.equilibrium import quick_solve, solver_solve

    robot, terrain = default_robot(), Terrain.staircase(0.14, 0.25, 4)
    res = climb(robot, terrain, "ascend", 0.005, s_range=(0.60, 0.70))
    solver = get_solver(robot, terrain)
    n_quick = n_none = 0
    for e in res.stations:
        for ds in (0.0025, 0.005):
            t = e.s + ds
            solver.forget_solves()
            quick = quick_solve(solver, t, e.extras["warm"])
            whole = solver_solve(solver, t, e.extras["warm"], allow_fallback=False)
            if quick is None:
                n_none += 1
                assert whole.iterations >= 50
                continue
            n_quick += 1
            assert np.array_equal(quick.q, whole.q) and quick.success == whole.success
            assert quick.audit.message == whole.audit.message
    assert n_quick > 20 and n_none >= 1
