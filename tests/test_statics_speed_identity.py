"""The statics' hot-path shortcuts against the plain formulas they replace.

The residual evaluation (:meth:`xxbot.statics.equilibrium.StationSolver.evaluate`) builds the
index arrays of a loop topology once, keeps the wheels' rows of each frame, and writes a few
numpy expressions out; these tests check each shortcut against the expression it stands for,
exactly (the climb's results must not move by one bit), and that nothing cached is shared
mutably between two loops or frames.
"""

from __future__ import annotations

import math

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
    _point_in_polygon,
    belt_loop,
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


@settings(max_examples=80, deadline=None)
@given(arrays(float, (8, 2), elements=st.floats(-0.5, 1.5)),
       st.lists(st.tuples(st.integers(0, 7), st.integers(0, 10 ** 6)), max_size=12),
       st.booleans())
def test_candidate_gaps_are_the_chain_gaps(offsets, pairs, with_nan):
    """The Newton iterations' gaps of the candidate contacts only
    (``kernels.contact_chain_gaps``) are the frame's chain gaps at those pairs, bit for bit
    (wheels anywhere from inside the steps to well above them, a centre not a number too;
    the chain of a pair taken modulo the terrain's chains)."""
    from xxbot.statics import kernels

    tables = MODEL._frame_tables
    radii, seg_a, seg_u, seg_n, seg_len, band, chain_segments = tables[16:]
    wheel_pos = np.column_stack((0.2 + offsets[:, 0], -0.1 + 0.5 * offsets[:, 1]))
    if with_nan:
        wheel_pos[3, 1] = np.nan
    c_wheel = np.array([w for w, _ in pairs], dtype=np.int64)
    c_chain = np.array([c % len(chain_segments) for _, c in pairs], dtype=np.int64)
    gap, normal, closest, interior = kernels.contact_gaps(wheel_pos, radii, seg_a, seg_u, seg_n,
                                                          seg_len, band)
    cgap, cnormal, _, cinterior = kernels.chain_gaps(gap, normal, closest, interior,
                                                     chain_segments)
    got_gap, got_normal, got_interior = kernels.contact_chain_gaps(
        wheel_pos, radii, seg_a, seg_u, seg_n, seg_len, band, chain_segments, c_wheel, c_chain)
    for w, c in zip(c_wheel.tolist(), c_chain.tolist(), strict=True):
        assert np.array_equal(got_gap[w, c], cgap[w, c], equal_nan=True)
        assert np.array_equal(got_normal[w, c], cnormal[w, c], equal_nan=True)
        assert got_interior[w, c] == cinterior[w, c]
    # every other pair is not a number: nothing there may be read by mistake
    rest = np.ones(cgap.shape, dtype=bool)
    rest[c_wheel, c_chain] = False
    assert np.isnan(got_gap[rest]).all() and np.isnan(got_normal[rest]).all()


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


def _plain_spans(c, rho, pinch, lift):
    """The belt's spans (module docstring, A13-A19 generalised) written component by component:
    ``l = sqrt(|D|^2 - drho^2)``, ``d = (l D + drho R D) / |D|^2``, tangent points ``c + rho R d``,
    a pinch's ``d = cos y t + sin y u`` and ``l = |drho| tan y``; the turn at each element.

    The trigonometry is the scalar C library's (``math``), as in the compiled kernel: numpy's
    own loops for ``sin``, ``cos``, ``tan`` and ``arctan2`` are vectorised on machines with
    AVX-512 and may differ from it in the last bit (seen on an AMD EPYC, 24 Dec 2026)."""
    n = len(c)
    d, ell, start, end = np.empty((n, 2)), np.empty(n), np.empty((n, 2)), np.empty((n, 2))
    dist, h = np.empty(n), np.empty(n)
    for j in range(n):
        k = (j + 1) % n
        Dx, Dz = c[k, 0] - c[j, 0], c[k, 1] - c[j, 1]
        dr = rho[k] - rho[j]
        D2 = Dx * Dx + Dz * Dz
        dist[j] = np.sqrt(D2)
        ell[j] = np.sqrt(max(D2 - dr * dr, 1e-24))
        d[j] = ((ell[j] * Dx + dr * -Dz) / D2, (ell[j] * Dz + dr * Dx) / D2)
        if pinch[j]:
            ux, uz = Dx / dist[j], Dz / dist[j]
            sg = np.sign(dr)
            y = lift[j]
            d[j] = (math.cos(y) * (sg * -uz) + math.sin(y) * ux,
                    math.cos(y) * (sg * ux) + math.sin(y) * uz)
            ell[j] = np.abs(dr) * math.tan(y)
        mx, mz = -d[j, 1], d[j, 0]
        start[j] = (c[j, 0] + rho[j] * mx, c[j, 1] + rho[j] * mz)
        end[j] = (c[k, 0] + rho[k] * mx, c[k, 1] + rho[k] * mz)
        h[j] = math.atan2(d[j, 1], d[j, 0])
    wrap = np.array([np.pi - np.mod(np.pi - (h[j - 1] - h[j]), 2 * np.pi) for j in range(n)])
    return d, ell, start, end, wrap, dist


@settings(max_examples=80, deadline=None)
@given(st.integers(3, 10).flatmap(lambda n: st.tuples(
    arrays(float, (n, 2), elements=st.floats(-2.0, 2.0)),
    arrays(float, n, elements=st.sampled_from([0.0, 0.05, 0.08, 0.1])),
    arrays(bool, n), arrays(float, n, elements=st.floats(-1.0, 1.0)))))
def test_spans_are_the_plain_formulas(loop):
    from xxbot.statics.kernels import spans

    c, rho, pinch, lift = loop
    D = np.roll(c, -1, axis=0) - c
    if (np.hypot(D[:, 0], D[:, 1]) < 1e-3).any():
        return  # coincident elements: no span
    got = spans(c, rho, pinch, lift)
    ref = _plain_spans(c, rho, pinch, lift)
    for g, r in zip(got, ref, strict=True):
        assert np.array_equal(g, r)


@settings(max_examples=100, deadline=None)
@given(arrays(float, (7, 2), elements=st.integers(-3, 3).map(float)),
       arrays(float, (9, 2), elements=st.integers(-4, 4).map(lambda v: v / 2)))
def test_point_in_polygon_is_the_crossing_parity(pts, poly):
    """Even-odd rule, on a grid (vertices at the points' heights, horizontal edges): a point is
    inside when an odd number of edges straddle its height (one end strictly above) with the
    crossing strictly to its right."""
    from xxbot.statics.model import _point_in_polygon

    n = len(poly)
    ref = []
    for x, z in pts:
        hits = 0
        for k in range(n):
            (x1, z1), (x2, z2) = poly[k], poly[(k + 1) % n]
            if (z1 > z) != (z2 > z) and x < x1 + (z - z1) * (x2 - x1) / (z2 - z1):
                hits += 1
        ref.append(hits % 2 == 1)
    got = _point_in_polygon(pts, poly)
    assert got.dtype == bool and got.tolist() == ref


def test_belt_loop_is_the_fixed_loop_of_its_topology():
    """The taut loop found at a pose is fixed_loop of its own topology and pinches, exactly (the
    search hands back the loop it last checked when no pinch is near)."""
    for x_a in (0.3, 0.7, 0.9, 1.1, 1.4):
        fr = MODEL.frame(_pose(x_a))
        for keep in (frozenset(), frozenset(range(8))):
            free = belt_loop(fr.wheel_pos, MODEL.radii, MODEL.corners, keep)
            ref = fixed_loop(fr.wheel_pos, MODEL.radii, MODEL.corners, free.signature,
                             free.pinched)
            assert free.kind == ref.kind and free.index == ref.index
            for name in ("centers", "rho", "d", "ell", "start", "end", "wrap", "pinch", "dist",
                         "lift"):
                assert np.array_equal(getattr(free, name), getattr(ref, name))
            assert free.length == ref.length


# ---------------------------------------------------------------- the SLSQP fallback
def _plain_energy_constraints(solver, q):
    """energy_constraints written as before its shortcuts: a frame of its own, the wheels'
    Jacobians by fancy indexing, the hinge rows taken per call."""
    m = solver.model
    fr = m.frame(q)
    lp = m.loop(fr)
    gap, normal, _, _ = m.chain_gaps(fr)
    finite = np.isfinite(gap)
    gap = np.where(finite, gap, 1.0)
    qs, _ = m.span_pulls(fr, lp, hessian=False)
    g_track = qs.sum(axis=0)
    if lp.pinch is not None:
        for j in np.nonzero(lp.pinch)[0]:
            g_track += m.pinch_terms(fr, lp, int(j))[0] - qs[j]
    g_gap = np.einsum("wci,wik->wck", normal, fr.jac[m.i_wheel]) * finite[..., None]
    L, gL, _ = m.springs(fr, hessian=False)
    rot = m.arm_rotations(q)[m.hinge_arms]
    g_rot = m.rot_grad[m.hinge_arms]
    val = np.concatenate([[1e3 * (m.L_nom - lp.length)], 1e3 * gap.ravel(),
                          1e3 * (m.Lmax - L), 1e3 * (L - m.Lmin),
                          rot - m.rot_lo[m.hinge_arms], m.rot_hi[m.hinge_arms] - rot])
    jac = np.concatenate([1e3 * g_track[None], 1e3 * g_gap.reshape(-1, 9),
                          -1e3 * gL, 1e3 * gL, g_rot, -g_rot])
    return val, jac


@pytest.mark.parametrize("s", [0.3, 0.6, 0.9])
def test_compiled_energy_and_constraints_are_the_plain_ones(s):
    """The fallback's compiled energy and constraints (one kernel for both) are the plain
    formulation's to the bit, on the design pose lowered onto the stairs and on poses
    perturbed around it (other track paths, pinches, wheels off the terrain)."""
    from xxbot.statics.equilibrium import StationSolver

    solver = StationSolver(ROBOT, MODEL.terrain)
    m = solver.model
    rng = np.random.default_rng(int(s * 10))
    q_design = solver.initial_guess(s)
    for q in [q_design] + [q_design + rng.normal(0.0, 0.01, 9) for _ in range(20)]:
        val0, jac0 = _plain_energy_constraints(solver, q)
        E0, g0, _ = m.energy(m.frame(q), hessian=False)
        E, g, val, jac = solver.energy_and_constraints(q)
        assert E == E0 and np.array_equal(g, g0)
        assert np.array_equal(val, val0) and np.array_equal(jac, jac0)
        val, jac = solver.energy_constraints(q)
        assert np.array_equal(val, val0) and np.array_equal(jac, jac0)
    # the hinge rows' constants are not handed out mutably
    jac[-1] += 1.0
    assert np.array_equal(solver.energy_constraints(q)[1], jac0)


def test_fallback_keeps_x_a_at_the_station():
    from xxbot.statics.equilibrium import StationSolver

    solver = StationSolver(ROBOT, MODEL.terrain)
    q0 = solver.initial_guess(0.6)
    x = solver.fallback(q0, 0.6)
    assert x is not None and x[0] == 0.6
    val, _ = solver.energy_constraints(x)
    assert val.min() > -1e-3  # feasible (scaled constraints: 1e3 per metre)


# ---------------------------------------------------------------- the compiled Newton
@pytest.fixture(scope="module")
def one_step_climb():
    from xxbot.statics.climb import climb

    terrain = Terrain.staircase(0.14, 0.25, 1)
    return climb(ROBOT, terrain, "ascend", 0.05)


def _residual_from_python(solver, x, act, s, smoothing):
    """The residual and Jacobian with every input built in Python from the frame and the
    loop objects, then :func:`xxbot.statics.kernels.residual` (how ``evaluate`` computed them
    until 24 Dec 2026): the reference for the compiled chain inside the Newton kernel."""
    from xxbot.statics import kernels
    from xxbot.statics.equilibrium import (
        CAPSTAN_DEN_MIN,
        KAPPA,
        N_DOF,
        SPAN_CURVATURE_MIN,
        WHEEL_BODY_INDEX,
    )

    m = solver.model
    q = x[:N_DOF]
    fr = m.frame(q)
    pinches = act.pinches
    ys = x[N_DOF + act.n + 1:N_DOF + act.n + 1 + len(pinches)]
    lp = m.loop(fr, topology=act.topology, lift=dict(zip(pinches, ys, strict=True)))
    jac_rows, el_is_w, el_idx, el_body = lp.topo.kernel_rows
    c_wheel, c_chain = solver._contact_arrays(act.contacts)
    c_pos, c_on = solver._contact_positions(fr, lp, c_wheel, c_chain)
    pin_span, pin_wheel, pin_corner, pin_contact = solver._topology_pinch_arrays(
        lp.topo, act, pinches)
    sps, st_signs, st_bounds = solver._stop_arrays(act.stops)
    arms, hi_signs, hi_bounds, hi_grads = solver._hinge_arrays(act.hinges)
    arm_rot = m.arm_rotations(q)
    _, gE, HE = fr.energy
    L, gL, HL = fr.springs
    cgap, cnormal, _, cinterior = fr.chain_gaps
    F, J, _, _ = kernels.residual(
        x, float(s), True, float(smoothing), KAPPA, solver.W, fr.wheel_pos, fr.wheel_jac,
        fr.body_ref, fr.lever, gE, HE, L, gL, HL, cgap, cnormal, cinterior, m.body_dof,
        m.radii, WHEEL_BODY_INDEX, m.corners, m.L_nom, float(m.radii[0]), SPAN_CURVATURE_MIN,
        CAPSTAN_DEN_MIN, jac_rows, el_is_w, el_idx, el_body, lp.centers, lp.rho, lp.d, lp.ell,
        lp.wrap, lp.pinch, lp.dist, lp.lift, lp.length, solver._sprocket_position(lp),
        c_wheel, c_chain, c_pos, c_on, sps, st_signs, st_bounds, arms, hi_signs, hi_bounds,
        hi_grads, arm_rot, pin_span, pin_wheel, pin_corner, pin_contact)
    return F, J


def test_compiled_newton_evaluates_as_the_python_assembled_residual(one_step_climb):
    """The residual the compiled Newton iterations evaluate, which ``evaluate`` returns
    (kernels.station_residual inside kernels.newton: the frame, the loop of the held topology
    with the pinches' lifts from the unknowns, the contacts' loop positions, the arm rotations,
    then the residual, all from the solve's tables), is the residual assembled from the
    Python frame and loop objects to the bit, plain and smoothed, at the climb's solutions
    (among them pinched ones, at 1.13 and 1.28 m) and at points around them."""
    from xxbot.statics.equilibrium import StationSolver

    res = one_step_climb
    solver = StationSolver(ROBOT, Terrain.staircase(0.14, 0.25, 1))
    rng = np.random.default_rng(7)
    pinched = 0
    for st_ in res.stations:
        w = st_.extras["warm"]
        act = w.active
        pinched += bool(act.pinches)
        x = solver.pack(w.q, act, w.lam)
        for k in range(4):
            xk = x if k == 0 else x + rng.normal(0.0, 1e-3, len(x)) * np.r_[
                np.ones(9), np.full(len(x) - 9, solver.W * 1e-2)]
            for smoothing in (0.0, 0.1 * solver.W):
                ev = solver.evaluate(xk, act, st_.s, smoothing=smoothing)
                F, J = _residual_from_python(solver, xk, act, st_.s, smoothing)
                assert np.array_equal(F, ev.F)
                assert np.array_equal(J, ev.J)
    assert pinched >= 2


def test_compiled_newton_converges_to_the_climbs_solutions(one_step_climb):
    """Started from each station's own warm start moved by a tenth of a millimetre and of a
    milliradian, the solver's Newton iteration (full steps, then damped, then smoothed)
    converges; at every station at least one of the compiled full-step and damped iterations
    converges alone (near a kink of the semi-smooth system, a hinge or spring stop or a contact
    switching, one of them may stall: measured 24 Dec, the damped one at 0.83 m, 5.9e-9 x
    weight, and the full-step one at 0.98 m for other random starts; that is why the solver has
    both). Whenever one reports convergence, its pose's residual is below the tolerance
    (checked by evaluate, not by the kernel)."""
    from xxbot.statics.equilibrium import FORCE_TOL, StationSolver

    solver = StationSolver(ROBOT, Terrain.staircase(0.14, 0.25, 1))
    rng = np.random.default_rng(3)
    for st_ in one_step_climb.stations[::3]:
        w = st_.extras["warm"]
        x0 = solver.pack(w.q + np.r_[0.0, rng.normal(0.0, 1e-4, 8)], w.active, w.lam)
        x, ev, ok, it = solver.newton(x0, w.active, st_.s, 25)
        assert ok and it > 0, st_.s
        assert np.abs(solver.evaluate(x, w.active, st_.s).F / solver.W).max() < FORCE_TOL
        converged = 0
        for method in (solver._newton_full, solver._newton_damped):
            x, ev, ok, it = method(x0, w.active, st_.s, 50)
            if not ok:
                continue
            converged += 1
            assert it > 0
            check = solver.evaluate(x, w.active, st_.s)
            assert np.abs(check.F / solver.W).max() < FORCE_TOL
            assert np.array_equal(check.F, ev.F)
        assert converged >= 1, st_.s


def test_the_records_compiled_arrays_are_the_numpy_expressions(one_step_climb):
    """What ``build_equilibrium`` takes of ``kernels.station_record`` besides the forces (the
    wheel centres, spring anchors and forces, arm rotations, hinges, centres of gravity, the
    subframe's clearance) is, bit for bit, the numpy expressions and ``body_clearance``."""
    from xxbot.statics.equilibrium import body_clearance, get_solver

    solver = get_solver(ROBOT, one_step_climb.terrain)
    m = solver.model
    recorded = [st_ for st_ in one_step_climb.stations if st_.reported is not None]
    assert len(recorded) > 10
    for st_ in recorded:
        rep, fr = st_.reported, m.frame(st_.q)
        anchors = fr.pos[m.i_spring]
        stop_force = rep.spring_stop_force
        expected = {
            "wheel_center": fr.pos[m.i_wheel], "spring_anchor_a": anchors[:, 0],
            "spring_anchor_b": anchors[:, 1], "hinge_rotation": m.arm_rotations(st_.q),
            "spring_force": (m.Fpre + m.kspring * (m.Lmax - fr.spring_lengths)) + stop_force,
            "hinge_pivot": fr.pos[solver.hinge_rows[1]], "body_cog": fr.pos[m.i_cog]}
        for name, value in expected.items():
            got = getattr(rep, name)
            assert got.dtype == value.dtype and got.tobytes() == np.ascontiguousarray(
                value).tobytes(), (st_.s, name)
        assert st_.clearance == body_clearance(m, fr)
        assert type(st_.clearance) is float


def test_the_multipliers_hold_the_sets_keys_first_in_order(one_step_climb):
    """``build_equilibrium`` reads the multipliers of a set with distinct keys in the order of
    the solver's keys (``StationSolver._keys``: the track's, the contacts', the stops', the
    hinges'): the multipliers' dictionary holds them first, in that order."""
    from xxbot.statics.equilibrium import get_solver

    solver = get_solver(ROBOT, one_step_climb.terrain)
    for st_ in one_step_climb.stations[::5]:
        act = st_.extras["warm"].active
        keys = solver._keys(act)
        x = solver.pack(st_.q, act, st_.extras["warm"].lam)
        for zero_below in (None, 1e-9 * solver.W):
            lam = solver.multipliers(x, act, zero_below=zero_below)
            assert tuple(lam)[:len(keys)] == keys


# ---------------------------------------------------------------- the body's clearance
def _plain_body_clearance(m, fr) -> float:
    """body_clearance written with numpy, as before its kernel."""
    idx, local = m.kin.outlines["SF"]
    if len(local) < 2:
        return np.inf
    poly = m.kin.transform(fr.q, idx, local)
    # outline vertices (P) against terrain segments (S)
    rel = poly[:, None, :] - m.seg_a[None]  # (P, S, 2)
    t_raw = np.einsum("psi,si->ps", rel, m.seg_u)
    t = np.clip(t_raw, 0, m.seg_len[None])
    best = float(np.linalg.norm(rel - t[..., None] * m.seg_u[None], axis=-1).min())
    # terrain vertices (V) to outline edges (E)
    verts = m.vertices
    a = poly
    ab = poly[(np.arange(len(poly)) + 1) % len(poly)] - a
    lab = np.linalg.norm(ab, axis=1)
    u = ab / lab[:, None]
    rv = verts[:, None, :] - a[None]  # (V, E, 2)
    tv = np.clip(np.einsum("vei,ei->ve", rv, u), 0, lab[None])
    best = min(best, float(np.linalg.norm(rv - tv[..., None] * u[None], axis=-1).min()))
    # sign: outline vertex below the terrain segment whose X-range holds it, or terrain vertex
    # inside the outline
    dl = np.einsum("psi,si->ps", rel, m.seg_n)
    over = (t_raw >= 0) & (t_raw <= m.seg_len[None])
    xs = ((m.seg_a[None, :, 0] <= poly[:, None, 0]) & (m.seg_b[None, :, 0] >= poly[:, None, 0])
          & (m.seg_u[None, :, 0] > 0))
    below = bool((over.any(axis=1) & (xs & (dl < 0)).any(axis=1)).any())
    if _point_in_polygon(verts, poly).any():
        below = True
    return -best if below else best


@settings(max_examples=80, deadline=None)
@given(st.floats(0.2, 1.9), st.floats(0.0, 0.45), st.floats(-0.6, 0.6))
def test_compiled_body_clearance_is_the_plain_one(x_a, z_a, pitch):
    """The subframe's clearance (compiled) against the numpy formulation it replaced, on poses
    above, touching and cutting into the stairs (negative clearances included)."""
    from xxbot.statics.equilibrium import body_clearance

    q = ROBOT.design_dofs.copy()
    q[0], q[1], q[2] = x_a, z_a, pitch
    fr = MODEL.frame(q)
    assert body_clearance(MODEL, fr) == pytest.approx(_plain_body_clearance(MODEL, fr),
                                                      abs=1e-12)


def _edge_reactions_numpy(is_w, d, centers, tension, traction, moment, cp_sum, thr, c_wheel,
                          carries, normal_mag):
    """The step edges' reactions and the traction's point as numpy expressions (what
    :func:`xxbot.statics.kernels.edge_reactions` replaced in ``build_equilibrium``)."""
    n = len(is_w)
    at, forces, normals, carried = [], [], [], []
    n_edge_sum = 0.0
    contacts = [int(w) for w, c in zip(c_wheel, carries, strict=True) if c]
    for j in range(n):
        if is_w[j]:
            continue
        d_in, d_out = d[(j - 1) % n], d[j]
        R = tension[(j - 1) % n] * d_in - tension[j] * d_out
        bis = d_in - d_out
        nb = bis / max(np.linalg.norm(bis), 1e-300)
        at.append(j)
        forces.append(R)
        normals.append(float(R @ nb))
        ft = R - (R @ nb) * nb
        carried.append(bool(float(np.linalg.norm(ft)) > thr))
        if carried[-1]:
            traction = traction + ft
            pe = centers[j]
            moment += float(pe[0] * ft[1] - pe[1] * ft[0])
            cp_sum = cp_sum + float(R @ nb) * pe
            n_edge_sum += float(R @ nb)
    point = None
    if (contacts or any(carried)) and float(np.linalg.norm(traction)) > 0:
        wheels_n = sum(normal_mag[w] for w in dict.fromkeys(contacts))
        c0 = cp_sum / max(wheels_n + n_edge_sum, 1e-300)
        nh = perp(traction) / np.linalg.norm(traction)
        beta = ((float(c0[0] * traction[1] - c0[1] * traction[0]) - moment)
                / np.linalg.norm(traction))
        point = c0 + beta * nh
    return (np.array(at, dtype=np.int64), np.array(forces, dtype=float).reshape(-1, 2),
            np.array(normals, dtype=float), np.array(carried, dtype=bool), traction, moment,
            point)


@settings(max_examples=80, deadline=None)
@given(st.integers(3, 9), st.integers(0, 2**32 - 1), st.floats(0.0, 50.0))
def test_edge_reactions_are_the_numpy_expressions(n, seed, thr):
    """The compiled step-edge reactions and traction point are the numpy expressions' to the
    last bit (random loops: wheels and edges, unit span directions, tensions of either sign,
    a wheel carrying the traction through two contacts or none)."""
    from xxbot.statics.kernels import edge_reactions

    rng = np.random.default_rng(seed)
    is_w = rng.random(n) < 0.6
    is_w[0] = True
    ang = rng.uniform(-np.pi, np.pi, n)
    d = np.stack((np.cos(ang), np.sin(ang)), axis=1)
    centers = rng.normal(size=(n, 2))
    tension = rng.normal(500.0, 400.0, n)
    traction = rng.normal(size=2) * 100.0
    moment, cp_sum = float(rng.normal() * 10.0), rng.normal(size=2) * 50.0
    c_wheel = np.sort(rng.integers(0, 8, rng.integers(0, 5)))
    carries = rng.random(len(c_wheel)) < 0.7
    normal_mag = rng.uniform(0.0, 800.0, 8)
    want = _edge_reactions_numpy(is_w, d, centers, tension, traction, moment, cp_sum, thr,
                                 c_wheel, carries, normal_mag)
    got = edge_reactions(is_w, d, centers, tension, traction, moment, cp_sum, thr,
                         c_wheel.astype(np.int64), carries, normal_mag)
    for a, b in zip(want[:5], got[:5], strict=True):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert want[5] == got[5]
    assert got[6] == (want[6] is not None)
    if want[6] is not None:
        assert np.array_equal(want[6], got[7])


@settings(max_examples=150, deadline=None)
@given(arrays(float, 8, elements=st.floats(0.0, 0.1) | st.just(np.nan)),
       arrays(float, st.integers(9, 40), elements=st.floats(-0.2, 0.5) | st.just(np.nan)
              | st.just(-0.0)),
       st.floats(-0.01, 0.01))
def test_the_compiled_penetration_is_numpys_maxima_then_pythons(radii, dist, deepest):
    from xxbot.statics.audit_kernels import penetration

    # numpy's maxima propagate a NaN; Python's max then keeps the value before it
    expected = max(0.0, float(np.max(radii - dist[:8])))
    expected = max(expected, float(np.max(-dist[8:])))
    expected = max(expected, deepest)
    got = penetration(radii, dist, deepest)
    assert np.float64(got).tobytes() == np.float64(expected).tobytes()


@settings(max_examples=200, deadline=None)
@given(arrays(float, st.integers(10, 36), elements=st.floats(-3.0, 3.0) | st.just(np.nan)
              | st.just(np.inf) | st.floats(-5e3, 5e3)),
       arrays(float, 9, elements=st.floats(-3.0, 3.0) | st.just(np.nan)))
def test_the_compiled_sanity_test_is_the_numpy_one(x, q0):
    from xxbot.statics.kernels import sane_iterate

    q = x[:9]
    expected = bool(np.isfinite(x).all() and np.abs(q[:2] - q0[:2]).max() < 2.0
                    and np.abs(q[2:] - q0[2:]).max() < 2.0 and np.abs(x[9:]).max() < 1e3)
    assert sane_iterate(x, q0, 1e3) == expected
