"""The pinch: a wheel next to a step edge that the track wraps (statics/model.py, fixed_loop).

The lift angle ``y`` is an unknown of the station solver; with the identity ``|D| = r sec y``
the pinched span is the taut span exactly, and the solver's Jacobian stays exact (finite
differences) with the lift, its identity row and the contact complementary to it.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from xxbot.api import default_robot
from xxbot.description.robot import BODY_DOF
from xxbot.description.terrain import Terrain
from xxbot.statics.audit import audit
from xxbot.statics.equilibrium import StationSolver, solve_station
from xxbot.statics.model import StaticsModel, belt_loop, fixed_loop, wheel_crossings
from xxbot.statics.result import Span, TrackState

ROBOT = default_robot()
Q = ROBOT.design_dofs.copy()
Q[:3] = (0.3, 0.33, 0.0)


def _corner_near(wheel: int, angle_deg: float, gap: float, q: np.ndarray = Q) -> np.ndarray:
    """A profile with one nosing at ``gap`` from a wheel's rim, in direction ``angle_deg``."""
    m = StaticsModel(ROBOT, Terrain.flat(4.0, x_start=-1.0))
    c = m.frame(q).pos[m.i_wheel][wheel]
    r = m.radii[wheel]
    a = math.radians(angle_deg)
    corner = c + (r + gap) * np.array([math.cos(a), math.sin(a)])
    return np.array([(-2.0, -0.2), (corner[0], -0.2), (corner[0], corner[1]), (4.0, corner[1])])


# wheel, direction of the corner from its centre: the track goes wheel -> edge (W5 at -60 deg,
# W7 at -45 deg) or edge -> wheel (W5 at -100 deg)
CASES = [(4, -60.0), (4, -100.0), (6, -45.0)]


@pytest.mark.parametrize(("wheel", "angle"), CASES)
@pytest.mark.parametrize("gap", [0.0, 3e-4])
def test_pinch_with_its_lift_is_the_taut_span(wheel, angle, gap):
    m = StaticsModel(ROBOT, _corner_near(wheel, angle, gap))
    fr = m.frame(Q)
    lp = m.loop(fr)
    assert lp.pinched == {(wheel, 0)}
    r = m.radii[wheel]
    y = math.acos(r / (r + gap))
    sig = lp.signature
    c = fr.pos[m.i_wheel]
    taut = fixed_loop(c, m.radii, m.corners, sig)
    lifted = fixed_loop(c, m.radii, m.corners, sig, lp.pinched, {(wheel, 0): y})
    assert lifted.length == pytest.approx(taut.length, abs=1e-12)
    np.testing.assert_allclose(lifted.d, taut.d, atol=1e-9)
    np.testing.assert_allclose(lifted.start, taut.start, atol=1e-9)
    np.testing.assert_allclose(lifted.end, taut.end, atol=1e-9)
    # without the lift the pinch is shorter by r (tan y - y), O(gap^1.5)
    assert taut.length - lp.length == pytest.approx(r * (math.tan(y) - y), abs=1e-12)


@pytest.mark.parametrize(("wheel", "angle"), CASES)
def test_solver_jacobian_with_a_pinch_matches_finite_differences(wheel, angle):
    sol = StationSolver(ROBOT, _corner_near(wheel, angle, 3e-4))
    m = sol.model
    act = sol.start_set(Q)
    act.topology = m.loop(m.frame(Q)).topology
    assert act.pinches == [(wheel, 0)]
    rng = np.random.default_rng(1)
    lam = {("track",): 500.0, "Ft": 0.4, ("lift", (wheel, 0)): 0.12}
    for k in act.contacts:
        lam[("contact", k)] = float(rng.uniform(10.0, 100.0))
    x = sol.pack(Q, act, lam)
    ev = sol.evaluate(x, act, 0.3)
    h = 1e-7
    fd = np.empty_like(ev.J)
    for i in range(len(x)):
        e = np.zeros(len(x))
        e[i] = h
        fd[:, i] = (sol.evaluate(x + e, act, 0.3, hessian=False).F
                    - sol.evaluate(x - e, act, 0.3, hessian=False).F) / (2 * h)
    scale = np.abs(ev.J).max()
    np.testing.assert_allclose(ev.J, fd, atol=5e-8 * scale)
    assert np.abs(ev.J[:, -1]).max() > 0 and np.abs(ev.J[-1, :9]).max() > 0  # the lift is in


def test_a_wheel_dropped_before_a_corner_was_added_goes_back_in():
    """The rear bogie arm raised: W4..W6 lie inside the path W3 -> W7 and are dropped; then the
    nosing under W7 enters the loop, and the span from W3 to it crosses W4..W6: the wheel it
    crosses most (W6) comes back, and no wheel cuts the final path."""
    q = Q.copy()
    q[BODY_DOF["BRF"]] += 0.02
    m = StaticsModel(ROBOT, _corner_near(6, -60.0, 0.002, q))
    c = m.frame(q).pos[m.i_wheel]
    lp = belt_loop(c, m.radii, m.corners)
    assert lp.names == ["W1", "W2", "W3", "W6", "E0", "W7", "W8"]
    assert not wheel_crossings(lp, c, m.radii)
    for w in range(8):
        for j in range(len(lp.kind)):
            a, b = lp.start[j], lp.end[j]
            t = np.clip((c[w] - a) @ (b - a) / max((b - a) @ (b - a), 1e-300), 0.0, 1.0)
            assert np.linalg.norm(c[w] - (a + t * (b - a))) >= m.radii[w] - 1e-9


def test_audit_catches_a_wheel_cutting_through_the_track():
    eq = solve_station(ROBOT, Terrain.flat(4.0, x_start=-1.0), 0.3)
    assert eq.success
    # the track's bottom span (W7 -> W8) moved 1 mm up, into W8... and W7
    spans = list(eq.track.spans)
    k = next(i for i, sp in enumerate(spans) if sp.start_of == "W7")
    sp = spans[k]
    spans[k] = Span(sp.start_of, sp.end_of, (sp.start[0], sp.start[1] + 0.001),
                    (sp.end[0], sp.end[1] + 0.001), sp.tension)
    bad = dataclasses.replace(eq, track=dataclasses.replace(eq.track, spans=tuple(spans)))
    assert isinstance(bad.track, TrackState)
    au = audit(ROBOT, Terrain.flat(4.0, x_start=-1.0), bad)
    assert not au.success
    assert any("cuts through the track" in f for f in au.failures)


def test_a_wheel_pressing_the_track_onto_a_wrapped_edge_agrees_with_the_paper_system():
    """On the second nosing of the paper's staircase the front bogie's rear wheel W5 sits on
    the nosing from inside the loop (the track is not wrapped round it, it bends at the edge):
    its friction steps the tension there. The paper's square system (check (a), its own
    formulation of that rule) agrees with the solution, which also passes the audit."""
    from xxbot.statics.climb import climb, default_staircase
    from xxbot.statics.paper_system import check_equilibrium

    terrain = default_staircase()
    res = climb(ROBOT, terrain, "ascend", 0.01, s_range=(1.12, 1.175))
    pressed = [e for e in res.stations if e.audit.success
               and any(w.normal_force > 0 and not w.touched and w.name != "W1"
                       for w in e.wheels)]
    assert pressed, [(e.s, e.outcome) for e in res.stations]
    for e in pressed:
        chk = check_equilibrium(e, ROBOT, terrain)
        assert chk.success, (e.s, chk.message)


def test_sweep_step_does_not_change_the_results_over_the_nosings():
    """Issue 3 item 5: a 1 mm and a 5 mm sweep agree at their common stations, here where the
    bogies ride the second and third nosings (pinches, a wheel pressing the track onto an
    edge). Both start cold at the same station."""
    from xxbot.statics.climb import climb, default_staircase

    terrain = default_staircase()
    fine = climb(ROBOT, terrain, "ascend", 0.001, s_range=(1.10, 1.17))
    coarse = climb(ROBOT, terrain, "ascend", 0.005, s_range=(1.10, 1.17))
    by_s = {round(e.s, 6): e for e in fine.stations}
    compared = 0
    for e in coarse.stations:
        f = by_s[round(e.s, 6)]
        assert f.audit.success and e.audit.success, (e.s, f.message, e.message)
        np.testing.assert_allclose(f.q, e.q, atol=1e-8)
        assert f.track.tension_up == pytest.approx(e.track.tension_up, abs=1e-5)
        assert f.friction_required == pytest.approx(e.friction_required, abs=1e-8)
        compared += 1
    assert compared == len(coarse.stations) == 15
