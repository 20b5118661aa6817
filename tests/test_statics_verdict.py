"""One verdict of "the robot climbs" (statics.result.passes_verdict): the statics' summary,
``xxbot climb``'s report and the envelope's row agree, and a station that needs more friction
than mu_s (the track slips there) makes the climb fail, named ``slips`` in the envelope row
unless an earlier station already failed.

The climbs are one-step staircases at a 100 mm sweep step (13 stations, a few seconds); the
friction coefficient is chosen between the frictions the stations need, so the tests follow the
solver's numbers rather than a snapshot of them (mu_s only flags stations: the solver does not
use it).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.design.envelope import climb_metrics, staircase_terrain
from xxbot.report.tables import climb_summary
from xxbot.statics.climb import climb
from xxbot.statics.output import climb_dict
from xxbot.statics.result import SLIPS, passes_verdict


@pytest.fixture(scope="module")
def robot():
    return default_robot()


@pytest.fixture(scope="module")
def base(robot):
    """The default design up two 140 x 250 mm steps at 100 mm: every station ok (measured;
    one step bottoms S1 out on the top landing, which the search between stations finds)."""
    res = climb(robot, staircase_terrain(0.14, 0.25, 2, "ascend"), "ascend", 0.1)
    assert all(e.success for e in res.stations), res.message
    fr = sorted({e.friction_required for e in res.stations})
    assert fr[-1] > 0.05  # some station needs traction
    return res


def _at(res, mu):
    """The same stations judged with the friction coefficient ``mu``."""
    return dataclasses.replace(res, mu_static=mu)


def _mu_between(res):
    """A friction coefficient below the peak friction required but above some station's."""
    fr = np.array([e.friction_required for e in res.stations])
    lo = fr[fr < fr.max()].max()
    return 0.5 * (lo + fr.max())


def test_friction_above_mu_s_is_not_climbed(robot, base):
    """Every station ok, but one needs more friction than mu_s: not climbed, in the summary,
    the result, the report and the envelope row alike; the first such station names it."""
    mu = _mu_between(base)
    res = _at(base, mu)
    slipping = [e for e in res.stations if e.friction_required > mu]
    assert slipping and all(e.success for e in res.stations)
    sm = res.summary
    assert sm.climbed is False and res.success is False and sm.n_failed == 0
    assert [s for s, _ in sm.slips] == [e.s for e in slipping]
    first = slipping[0]
    assert sm.first_failure[:2] == (first.s, SLIPS)
    assert f"{first.friction_required:.3f}" in sm.first_failure[2]
    assert "NOT climb" in res.message and "friction > mu_s" in res.message

    row = climb_metrics(res, robot)
    assert row["climbs"] is False and row["outcome"] == SLIPS
    assert row["first_failure_s_m"] == first.s
    assert f"s = {first.s:.3f} m" in row["reason"]
    assert f"friction required {first.friction_required:.3f} > mu_s = {mu:g}" in row["reason"]
    assert row["friction_ok"] is False
    assert row["peak_friction"] == pytest.approx(max(e.friction_required for e in res.stations))

    report = climb_summary(climb_dict(res), mu)
    assert report.climbed is False
    assert "Verdict: NOT CLIMBED" in report.to_text()


def test_within_mu_s_climbs(robot, base):
    mu = max(e.friction_required for e in base.stations) + 0.01
    res = _at(base, mu)
    assert res.summary.climbed and res.success and res.summary.first_failure is None
    assert res.summary.slips == ()
    row = climb_metrics(res, robot)
    assert row["climbs"] is True and row["outcome"] == "ok" and row["friction_ok"] is True
    assert climb_summary(climb_dict(res), mu).climbed is True


def test_an_earlier_failure_explains_it(robot, base):
    """A failed station before the first slipping one is the reason; a slipping station before
    a failed one is."""
    mu = _mu_between(base)
    stations = list(base.stations)
    k = next(i for i, e in enumerate(stations) if e.friction_required > mu)
    assert k > 0
    failed = dataclasses.replace(stations[k - 1], success=False, outcome="no_equilibrium",
                                 message="made to fail by the test")
    res = dataclasses.replace(base, mu_static=mu,
                              stations=(*stations[:k - 1], failed, *stations[k:]))
    assert res.summary.first_failure == (failed.s, "no_equilibrium", "made to fail by the test")
    assert climb_metrics(res, robot)["outcome"] == "no_equilibrium"
    # the other way round: the slip comes first
    later = dataclasses.replace(stations[-1], success=False, outcome="no_equilibrium",
                                message="x")
    res = dataclasses.replace(base, mu_static=mu, stations=(*stations[:-1], later))
    assert res.summary.first_failure[1] == SLIPS and res.summary.n_failed == 1
    assert not res.summary.climbed


@pytest.mark.parametrize("scale", [0.3, 0.7, 0.95, 1.05, 2.0])
def test_the_three_verdicts_agree(robot, base, scale):
    """For the same stations and mu_s: ClimbResult.success == summary.climbed == the report's
    climbed == the envelope's climbs == every station passes passes_verdict."""
    mu = scale * max(e.friction_required for e in base.stations)
    res = _at(base, mu)
    expect = all(e.success and e.stability.margin > 0 and e.friction_required <= mu
                 for e in res.stations)
    assert res.success == res.summary.climbed == expect
    assert climb_summary(climb_dict(res), mu).climbed == expect
    assert climb_metrics(res, robot)["climbs"] == expect
    assert res.to_dict()["summary"]["climbed"] == expect


def test_summary_of_a_failed_climb_is_consistent(robot, base):
    """A station made to tip: its outcome is the first failure; the report agrees."""
    stations = list(base.stations)
    tip = dataclasses.replace(stations[3], success=False, outcome="tips_backward",
                              message="stability margin -1.0 mm < 0 (backward)")
    mu = max(e.friction_required for e in base.stations) + 0.01
    res = dataclasses.replace(base, mu_static=mu, stations=(*stations[:3], tip, *stations[4:]))
    assert not res.success
    assert res.summary.first_failure[1] == "tips_backward"
    assert climb_summary(climb_dict(res), mu).climbed is False
    row = climb_metrics(res, robot)
    assert row["climbs"] is False and row["outcome"] == "tips_backward"


@given(st.lists(st.tuples(st.booleans(), st.floats(-0.05, 0.2), st.floats(0, 2),
                          st.booleans()),
                min_size=1, max_size=20),
       st.floats(0.05, 1.5))
def test_passes_verdict_is_the_elementwise_rule(rows, mu):
    """Elementwise, and one station alone the same: ok, a positive margin and friction within
    mu_s, or a station between two branches (which passes whatever else it says)."""
    ok = np.array([r[0] for r in rows])
    margin = np.array([r[1] for r in rows])
    fr = np.array([r[2] for r in rows])
    between = np.array([r[3] for r in rows])
    got = passes_verdict(ok, margin, fr, mu, between)
    assert got.tolist() == [bool((o and m > 0 and f <= mu) or b) for o, m, f, b in rows]
    assert passes_verdict(*rows[0][:3], mu, rows[0][3]) == got[0]
    assert passes_verdict(ok, margin, fr, mu).tolist() == [
        bool(o and m > 0 and f <= mu) for o, m, f, _ in rows]


def test_the_row_counts_the_landings_not_below_the_old_branch(robot, base):
    """``n_jumps_not_lower``: the snap-throughs whose energy released is not above the
    sweep's ENERGY_TOL, counted from the stations' jumps (synthetic ones on real stations)."""
    from xxbot.statics.climb import ENERGY_TOL
    from xxbot.statics.result import Jump

    released = (2.5, -0.3, 0.0, 0.5 * ENERGY_TOL, 40.0)
    stations = [dataclasses.replace(e, jump=None) for e in base.stations]
    for k, energy in enumerate(released):
        i = 2 + 2 * k
        stations[i] = dataclasses.replace(stations[i], jump=Jump(
            stations[i - 1].s, stations[i].s, 0.01, energy, "a test"))
    row = climb_metrics(dataclasses.replace(base, stations=tuple(stations)), robot)
    assert row["n_jumps_not_lower"] == 3


def test_landings_not_below_the_old_branch_are_the_sweeps_own(robot):
    """On a real climb the count is that of the snap-throughs whose note says no lower state
    was found (the sweep's words, statics.climb.NOT_LOWER), the robot lifted onto the first
    step among them (measured 25 Dec: two of four, 63 J above the old branch at 0.664 m)."""
    from xxbot.statics.climb import NOT_LOWER

    res = climb(robot, staircase_terrain(0.15, 0.26, 1, "ascend"), "ascend", 0.01)
    row = climb_metrics(res, robot)
    words = sum(NOT_LOWER in j.where for j in res.jumps)
    assert words >= 1
    assert row["n_jumps_not_lower"] == words
    assert all(j.energy_released < 0 for j in res.jumps if NOT_LOWER in j.where)
