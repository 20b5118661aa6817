"""Stretches without an equilibrium between two branch ends (statics.climb._bridge_gaps),
and the friction of a wheel pressing the track onto an edge, which made some
(kernels.press_share).

* Between two branch ends at most GAP_MAX apart, a failed station is solved again from both
  ends in finer equal steps and from the poses between them (climb._between_ends): on the 1 mm
  rear-first descent of 3-step 160 x 305 mm stairs the sweep's follows end short of 1.279 m
  from both sides, and the station is filled, a verified equilibrium on the same branch; the
  descent then passes as the 5 mm one does.
* Where nothing is found there, the stretch is a gap of the equilibrium set: its stations are
  ``between_branches``, not verified, and the verdict passes them as it passes a snap-through
  (the rule on stand-in stations; the summary, the one-line message and ``xxbot climb``'s
  report from ``climb.json``, on a climb with one station so marked).
* Where the rear bogie's W7 comes onto the first nosing of 145 x 270 mm stairs (ascent), the
  track's path changes from W7 pressing the track onto the nosing to W7 wrapped; with the whole
  friction of the pressing wheel stepped after the nosing's capstan factor the two paths
  disagreed there (8 N on the generalised force of z_A) and no equilibrium existed over 0.44
  mm (no solve found one: Newton from either end with either path, from the poses between, the
  whole solve with SLSQP's minimum, a cold start); with press_share's split the branch is
  followed in 0.02 mm steps past where it ended before; the Jacobian has the split's
  derivatives.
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
from xxbot.statics.climb import climb, get_solver, summarize
from xxbot.statics.equilibrium import solver_solve
from xxbot.statics.result import BETWEEN_BRANCHES, ClimbResult, passes_verdict

RISE, RUN, COUNT = 0.160, 0.305, 3
STATION = 1.279


@pytest.fixture(scope="module")
def descent():
    """The 1 mm rear-first descent of the 160 x 305 mm x 3 stairs."""
    return climb(default_robot(), staircase_terrain(RISE, RUN, COUNT, "descend"), "descend",
                 0.001)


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


def test_a_station_between_two_follows_ends_is_filled(descent):
    res = descent
    solver = get_solver(res.robot, res.terrain, 0.9)
    ms = climb_mod._min_substep(0.001)
    # the sweep's follows towards the station from both sides (rear first: the sweep runs
    # towards -X); measured here, both end short of it (at 1.27912 and 1.27850 m), and the
    # finer equal steps of _between_ends reach it, on the branch of the station before
    reach, a_end, _ = climb_mod._follow(solver, _at(res, STATION + 0.001),
                                        _at(res, STATION + 0.002), STATION, ms,
                                        climb_mod.FILL_SOLVES)
    back, b_end, _ = climb_mod._follow(solver, _at(res, STATION - 0.001), None, STATION, ms,
                                       climb_mod.FILL_SOLVES)
    e = _at(res, STATION)
    assert e.success and e.audit.success
    if reach is None and back is None:
        again = climb_mod._between_ends(solver, a_end, b_end, STATION, ms)
        assert again is not None and again.audit.success
        assert np.abs(again.q - e.q).max() < 1e-6
        assert np.abs(e.q - a_end.q).max() < 0.01
    assert all(x.success for x in res.stations)
    assert res.summary.n_between == 0 and res.success
    coarse = climb(default_robot(), staircase_terrain(RISE, RUN, COUNT, "descend"), "descend",
                   0.005)
    assert coarse.success


def _with_one_between(res):
    """``res`` with one station marked between two branches, as _bridge_gaps marks one."""
    stations = list(res.stations)
    k = len(stations) // 2
    stations[k] = dataclasses.replace(stations[k], success=False, outcome=BETWEEN_BRANCHES,
                                      message="no equilibrium found; between two branches")
    summary = summarize(stations, res.direction)
    return dataclasses.replace(res, stations=tuple(stations), summary=summary,
                               success=summary.climbed, message=str(summary)), stations[k]


def test_the_verdict_passes_a_station_between_branches(descent):
    res, marked = _with_one_between(descent)
    assert isinstance(res, ClimbResult)
    sm = res.summary
    assert sm.n_between == 1 and sm.n_failed == 0 and sm.first_failure is None
    assert sm.climbed and res.success
    assert "1 station(s) between two branches" in res.message
    # a station that failed otherwise fails the verdict
    other = dataclasses.replace(marked, outcome="no_equilibrium")
    stations = [other if x is marked else x for x in res.stations]
    assert not summarize(stations, res.direction).with_verdict(stations, 0.9).climbed


def test_the_report_from_climb_json_agrees(descent):
    res, _ = _with_one_between(descent)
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
    q: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(9))


def _stand_in(s, verified):
    return _Station(s, verified, "ok" if verified else "no_equilibrium",
                    "ok" if verified else "no equilibrium found",
                    SimpleNamespace(success=verified))


@pytest.mark.parametrize(("a_end_s", "b_end_s", "reaches", "found", "marked", "filled"), [
    (1.19075, 1.19119, False, False, True, False),
    (1.19075, 1.19119, False, True, False, True),  # found between the ends: filled
    (1.1901, 1.1919, False, False, False, False),  # 1.8 mm: wider than GAP_MAX
    (1.19075, 1.19119, True, False, False, False),  # the branch before reaches the station
])
def test_only_a_narrow_stretch_both_branches_end_short_of_is_filled_or_marked(
        monkeypatch, a_end_s, b_end_s, reaches, found, marked, filled):
    out = [_stand_in(1.190, True), _stand_in(1.191, False), _stand_in(1.192, True)]

    def follow(solver, a_eq, b_eq, s, min_substep, budget, seen=None):
        if a_eq is out[0]:
            return (_stand_in(s, True) if reaches else None), _stand_in(a_end_s, True), a_eq
        return None, _stand_in(b_end_s, True), a_eq

    tried = []

    def between_ends(solver, a_end, b_end, s, min_substep):
        tried.append((a_end.s, b_end.s, s))
        return _stand_in(s, True) if found else None

    monkeypatch.setattr(climb_mod, "_follow", follow)
    monkeypatch.setattr(climb_mod, "_between_ends", between_ends)
    monkeypatch.setattr(climb_mod, "_jump", lambda end, new, *a, **k: ("jump", end.s, new.s))
    n = climb_mod._bridge_gaps(None, out, 0.001)
    assert (n == 1) is marked
    assert (out[1].outcome == BETWEEN_BRANCHES) is marked
    assert out[1].audit.success is filled
    assert (out[2].jump is not None) is marked
    # the stations between the ends are solved again only where the ends are near
    assert bool(tried) is (marked or filled)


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
