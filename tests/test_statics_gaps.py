"""Gaps of the equilibrium set between two branches (statics.climb._bridge_gaps), and the
friction of a wheel pressing the track onto an edge, which made some (kernels.press_share).

* The 1 mm rear-first descent of 3-step 160 x 305 mm stairs has a station (1.279 m) in a gap:
  the branch before it (in the order of travel, 1.280 m), followed on, and the one after it
  (1.278 m), followed back, both end short of it. Checked here independently of the sweep
  (Newton walked in 0.05 mm steps from both sides, and a cold start with its SLSQP fallback at
  the station itself): no equilibrium there. The station is ``between_branches``, not
  verified, and the verdict passes it as it passes a snap-through: the robot descends, as the
  5 mm sweep (whose stations step over the gap) says.
* ``xxbot climb``'s report, built from ``climb.json``, gives the same verdict.
* The rule's limits on stand-in stations: a wider gap, or a branch that reaches the failed
  station, is left a failure.
* Where the rear bogie's W7 comes onto the first nosing of 145 x 270 mm stairs (ascent), the
  track's path changes from W7 pressing the track onto the nosing to W7 wrapped; with the whole
  friction of the pressing wheel stepped after the nosing's capstan factor the two paths
  disagreed there (8 N on the generalised force of z_A) and no equilibrium existed over 0.44
  mm; with press_share's split they agree to a few newtons and the branch is followed in
  0.02 mm steps past where it ended before; the Jacobian has the split's derivatives.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import xxbot.statics.climb as climb_mod
from xxbot.description.io import default_robot
from xxbot.design.envelope import staircase_terrain
from xxbot.report.tables import climb_summary
from xxbot.statics.climb import GAP_MAX, climb, get_solver
from xxbot.statics.equilibrium import solver_solve
from xxbot.statics.result import BETWEEN_BRANCHES, passes_verdict

RISE, RUN, COUNT = 0.160, 0.305, 3
GAP_STATION = 1.279


@pytest.fixture(scope="module")
def gap_climb():
    """The 1 mm rear-first descent of the 160 x 305 mm x 3 stairs, and its solver (of the
    terrain as the robot travels it, mirrored)."""
    robot = default_robot()
    res = climb(robot, staircase_terrain(RISE, RUN, COUNT, "descend"), "descend", 0.001)
    return res, get_solver(robot, res.terrain, 0.9)


def _at(res, s):
    return next(e for e in res.stations if abs(e.s - s) < 1e-9)


def _walk(solver, e, target, h):
    """Newton from verified ``e`` in steps ``h`` towards ``target``: the last verified one."""
    while (target - e.s) * np.sign(h) > 1e-12:
        t = min(e.s + h, target) if h > 0 else max(e.s + h, target)
        nxt = solver_solve(solver, t, e.extras["warm"], allow_fallback=False)
        if not nxt.audit.success:
            return e
        e = nxt
    return e


def test_the_station_in_the_gap_has_no_equilibrium_by_any_start(gap_climb):
    res, solver = gap_climb
    gap = _at(res, GAP_STATION)
    # rear first: the sweep runs towards -X
    before, after = _at(res, GAP_STATION + 0.001), _at(res, GAP_STATION - 0.001)
    assert gap.outcome == BETWEEN_BRANCHES and not gap.success and not gap.audit.success
    assert before.success and after.success
    # both branches end short of the station, closer together than GAP_MAX
    a_end = _walk(solver, before, GAP_STATION, -5e-5)
    b_end = _walk(solver, after, GAP_STATION, 5e-5)
    assert b_end.s < GAP_STATION < a_end.s
    assert 0 < a_end.s - b_end.s <= GAP_MAX
    # ... and a cold start at the station, with SLSQP's minimum, finds nothing either
    cold = solver_solve(solver, GAP_STATION, None, allow_fallback=True)
    assert not cold.audit.success
    assert "between two branches" in gap.message and "ends at s = " in gap.message


def test_the_verdict_moves_across_the_gap_as_across_a_snap_through(gap_climb):
    res, _ = gap_climb
    sm = res.summary
    assert sm.n_between == 1 and sm.n_failed == 0 and sm.first_failure is None
    assert sm.climbed and res.success
    assert "1 station(s) between two branches" in res.message
    # the 5 mm sweep, whose stations step over the gap, gives the same verdict
    coarse = climb(default_robot(), staircase_terrain(RISE, RUN, COUNT, "descend"), "descend",
                   0.005)
    assert coarse.success and coarse.summary.n_between == 0


def test_the_report_from_climb_json_agrees(gap_climb):
    res, _ = gap_climb
    data = res.to_dict()
    assert data["summary"]["n_between_branches"] == 1
    rep = climb_summary(data, 0.9)
    assert rep.climbed and rep.n_between == 1
    assert BETWEEN_BRANCHES in rep.failures  # listed, as a station that is not ok
    assert "in a gap between two branches" in rep.to_text()


def test_passes_verdict_lets_a_station_between_branches_pass():
    """(The elementwise rule: tests/test_statics_verdict.py.) A numpy bool is a bool here."""
    assert passes_verdict(False, -1.0, 5.0, 0.9, True) is True
    assert passes_verdict(False, 0.1, 0.1, 0.9, np.bool_(True)) is True
    assert passes_verdict(False, 0.1, 0.1, 0.9, np.bool_(False)) is False


@dataclasses.dataclass(frozen=True)
class _Station:
    """What _bridge_gaps reads of a station."""

    s: float
    success: bool
    outcome: str
    message: str
    audit: SimpleNamespace
    energy: float = 0.0
    jump: object = None


def _stand_in(s, verified):
    return _Station(s, verified, "ok" if verified else "no_equilibrium",
                    "ok" if verified else "no equilibrium found",
                    SimpleNamespace(success=verified))


@pytest.mark.parametrize(("a_end_s", "b_end_s", "reaches", "bridged"), [
    (1.19075, 1.19119, False, True),
    (1.1901, 1.1919, False, False),  # 1.8 mm: wider than GAP_MAX
    (1.19075, 1.19119, True, False),  # the branch before reaches the station: no gap
])
def test_only_a_narrow_gap_both_branches_end_short_of_is_bridged(monkeypatch, a_end_s, b_end_s,
                                                                 reaches, bridged):
    out = [_stand_in(1.190, True), _stand_in(1.191, False), _stand_in(1.192, True)]

    def follow(solver, a_eq, b_eq, s, min_substep, budget, seen=None):
        if a_eq is out[0]:
            return (_stand_in(s, True) if reaches else None), _stand_in(a_end_s, True), a_eq
        return None, _stand_in(b_end_s, True), a_eq

    monkeypatch.setattr(climb_mod, "_follow", follow)
    monkeypatch.setattr(climb_mod, "_jump", lambda end, new, *a, **k: ("jump", end.s, new.s))
    n = climb_mod._bridge_gaps(None, out, 0.001)
    assert (n == 1) is bridged
    assert (out[1].outcome == BETWEEN_BRANCHES) is bridged
    assert (out[2].jump is not None) is bridged


@pytest.fixture(scope="module")
def w7_climb():
    """The 1 mm ascent of 145 x 270 mm x 3 stairs up to 1.20 m (W7 comes onto the first
    nosing near 1.191 m), and its solver."""
    robot = default_robot()
    terrain = staircase_terrain(0.145, 0.270, 3, "ascend")
    s0, _ = climb_mod.sweep_range(robot, terrain)
    return (climb(robot, terrain, "ascend", 0.001, s_range=(s0, 1.2)),
            get_solver(robot, terrain, 0.9))


def test_the_rear_bogie_comes_onto_the_nosing_without_a_gap(w7_climb):
    res, solver = w7_climb
    pressing = _at(res, 1.190)
    # W7 presses the track onto the nosing from inside the loop, loaded
    w7 = pressing.wheels[6]
    assert not w7.touched and w7.normal_force > 50.0
    assert all(e.success for e in res.stations if 1.185 <= e.s <= 1.2)
    assert res.summary.n_between == 0
    # followed in 0.02 mm steps, the branch goes on to within 0.1 mm of where the track wraps
    # W7 (1.19075 m with the friction stepped after the nosing's factor)
    end = _walk(solver, pressing, 1.192, 2e-5)
    assert end.s > 1.1910
    assert _at(res, 1.192).wheels[6].touched


def test_the_jacobian_of_a_pressing_wheels_friction_split(w7_climb):
    """The derivatives of press_share's share in the pose (through the wheel and both spans'
    directions) are in the Newton Jacobian: central differences agree at a station where W7
    presses the track onto the nosing."""
    res, solver = w7_climb
    e = _at(res, 1.190)
    w = e.extras["warm"]
    x0 = solver.pack(e.q, w.active, w.lam)
    x = x0 + np.r_[np.random.default_rng(3).normal(0.0, 1e-4, 9), np.zeros(len(x0) - 9)]
    J = solver.evaluate(x, w.active, e.s).J
    h = 1e-7
    for i in range(9):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        col = (solver.evaluate(xp, w.active, e.s).F
               - solver.evaluate(xm, w.active, e.s).F) / (2 * h)
        np.testing.assert_allclose(J[:9, i], col[:9], rtol=0, atol=1e-6 * np.abs(J).max())
