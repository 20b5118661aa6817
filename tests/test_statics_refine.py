"""A limit crossed between two stations of one branch is found (statics.climb._refine_extremes).

On the ascent of 3-step 130 x 320 mm stairs a spring reaches its bump stop between x_A = 0.885
and 0.895 m and leaves it again: the 1 mm sweep's station at 0.891 m is ``spring_bottomed_out``,
while the 5 mm sweep's stations either side have the spring just off its stop, and until 25 Dec
(session 30) the 5 mm sweep, the envelope's, said the robot climbs. Now the branch between the
stations around the spring's shortest length is searched and the state on the stop is a station.
"""

from __future__ import annotations

import pytest

from xxbot.description.io import default_robot
from xxbot.design.envelope import staircase_terrain
from xxbot.statics import climb as climb_module
from xxbot.statics.climb import _continuous, climb
from xxbot.statics.result import station_failure

RISE, RUN, COUNT = 0.13, 0.32, 3


def _off_grid(result):
    """The stations that are not on the sweep's grid of steps."""
    step = result.step
    s0 = result.stations[0].s
    return [e for e in result.stations if abs((e.s - s0) / step - round((e.s - s0) / step)) > 1e-6]


@pytest.fixture(scope="module")
def sweeps():
    robot = default_robot()
    terrain = staircase_terrain(RISE, RUN, COUNT, "ascend")
    out = {step: climb(robot, terrain, "ascend", step) for step in (0.005, 0.001)}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(climb_module, "REFINE_BANDS", ())
        out["unrefined"] = climb(robot, terrain, "ascend", 0.005)
    return out


def test_the_spring_on_its_stop_between_two_stations_is_a_station(sweeps):
    coarse = sweeps[0.005]
    added = [e for e in _off_grid(coarse) if "peaks" in e.solver]
    assert len(added) == 1
    e = added[0]
    assert "bump" in e.solver
    assert e.audit.success  # a verified equilibrium ...
    assert e.outcome == "spring_bottomed_out"  # ... with a spring on its bump stop
    k = coarse.stations.index(e)
    before, after = coarse.stations[k - 1], coarse.stations[k + 1]
    assert before.s < e.s < after.s  # in the order of travel
    assert after.s - before.s == pytest.approx(coarse.step)
    for st in (before, after):  # both neighbours pass, on the same branch
        assert station_failure(st, coarse.mu_static) is None
        assert _continuous(st, e, e.s - st.s)


def test_the_coarse_verdict_now_agrees_with_the_fine_one(sweeps):
    coarse, fine, unrefined = sweeps[0.005], sweeps[0.001], sweeps["unrefined"]
    assert unrefined.success  # the peak fell between the stations
    assert not coarse.success and not fine.success
    assert coarse.summary.first_failure[1] == fine.summary.first_failure[1]
    assert coarse.summary.first_failure[1] == "spring_bottomed_out"
    assert coarse.summary.first_failure[0] == pytest.approx(fine.summary.first_failure[0],
                                                            abs=0.002)
    # nothing else changed: the refinement only adds stations
    assert len(coarse.stations) == len(unrefined.stations) + 1
    grid = [e for e in coarse.stations if "peaks" not in e.solver]
    assert all((a.q == b.q).all() and a.outcome == b.outcome
               for a, b in zip(grid, unrefined.stations, strict=True))


def test_every_station_the_refinement_adds_is_verified_and_fails(sweeps):
    for result in (sweeps[0.005], sweeps[0.001]):
        for e in result.stations:
            if "peaks" in e.solver:
                assert e.audit.success
                assert station_failure(e, result.mu_static) is not None
