"""A limit crossed between two stations of one branch is found (statics.climb._refine_extremes).

On the ascent of 3-step 130 x 320 mm stairs a spring reaches its bump stop between x_A = 0.885
and 0.895 m and leaves it again: the 1 mm sweep's station at 0.891 m is ``spring_bottomed_out``,
while the 5 mm sweep's stations either side have the spring just off its stop, and until 25 Dec
(session 30) the 5 mm sweep, the envelope's, said the robot climbs. Now the branch between the
stations around the spring's shortest length is searched and the state on the stop is a station.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.design.envelope import staircase_terrain
from xxbot.statics import climb as climb_module
from xxbot.statics.climb import _continuous, climb
from xxbot.statics.equilibrium import WarmStart
from xxbot.statics.result import station_failure

RISE, RUN, COUNT = 0.13, 0.32, 3
ADDED = "between the stations s ="  # what an added station's solver says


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
    added = [e for e in _off_grid(coarse) if ADDED in e.solver]
    assert len(added) == 1
    e = added[0]
    assert "bump stop" in e.solver
    assert e.audit.success  # a verified equilibrium ...
    assert e.outcome == "spring_bottomed_out"  # ... with a spring on its bump stop
    k = coarse.stations.index(e)
    before, after = coarse.stations[k - 1], coarse.stations[k + 1]
    assert before.s < e.s < after.s  # in the order of travel
    assert after.s - before.s == pytest.approx(coarse.step)
    for near in (before, after):  # both neighbours pass, on the same branch
        assert station_failure(near, coarse.mu_static) is None
        assert _continuous(near, e, e.s - near.s)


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
    grid = [e for e in coarse.stations if ADDED not in e.solver]
    assert all((a.q == b.q).all() and a.outcome == b.outcome
               for a, b in zip(grid, unrefined.stations, strict=True))


def test_every_station_the_refinement_adds_is_verified_and_fails(sweeps):
    for result in (sweeps[0.005], sweeps[0.001]):
        for e in result.stations:
            if ADDED in e.solver:
                assert e.audit.success
                assert station_failure(e, result.mu_static) is not None


# -- the search on stand-in stations: a friction profile with one peak between stations ------

STEP = 0.005


@dataclasses.dataclass(frozen=True)
class _Station:
    """What the search reads of a station (a stand-in for a solved Equilibrium)."""

    s: float
    friction_required: float
    q: np.ndarray
    extras: dict
    success: bool = True
    outcome: str = "ok"
    jump: None = None
    clearance: float = 0.1
    solver: str = "newton"
    stability: SimpleNamespace = dataclasses.field(
        default_factory=lambda: SimpleNamespace(margin=0.1, tipping_direction="forward"))
    audit: SimpleNamespace = dataclasses.field(
        default_factory=lambda: SimpleNamespace(success=True))
    reported: SimpleNamespace = dataclasses.field(
        default_factory=lambda: SimpleNamespace(spring_length=np.full(4, 1.0)))


def _profile(centre: float, width: float, height: float):
    """A triangular peak of the friction required over 0.8, ``width`` either side."""
    def friction(s: float) -> float:
        return 0.8 + height * max(0.0, 1.0 - abs(s - centre) / width)

    def station(s: float) -> _Station:
        q = np.zeros(9)
        q[0] = s
        return _Station(s=s, friction_required=friction(s), q=q,
                        extras={"warm": WarmStart(q, None, {})})

    return friction, station


def _refine(out: list, station) -> int:
    """:func:`climb._refine_extremes` on stand-in stations, each solve giving ``station(t)``."""
    solver = SimpleNamespace(model=SimpleNamespace(Lmin=np.zeros(4)))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(climb_module, "quick_solve", lambda solver, t, warm: station(t))
        return climb_module._refine_extremes(solver, out, STEP, 0.9)


@settings(max_examples=40, deadline=None)
@given(u=st.floats(0.2, 0.8), width=st.floats(STEP, 3 * STEP), r=st.floats(0.01, 1.0),
       rear_first=st.booleans())
def test_a_peak_between_stations_is_found_and_put_in_order(u, width, r, rear_first):
    # the peak between the stations 0.050 and 0.055 m, its height such that every station
    # passes (0.9 at most) while the halving's last points (STEP / 32 from it at worst, the
    # smallest sub-step being STEP / 16) see more than 0.9
    centre = 0.05 + u * STEP
    d = min(u, 1.0 - u) * STEP  # to the nearest station
    lo, hi = 0.1 / (1.0 - STEP / 32 / width), 0.1 / (1.0 - d / width)
    height = lo + r * (hi - lo)
    friction, station = _profile(centre, width, height)
    grid = np.arange(0.0, 0.1 + 1e-12, STEP)
    if rear_first:
        grid = grid[::-1]
    assert max(friction(float(s)) for s in grid) <= 0.9 + 1e-12
    out = [station(float(s)) for s in grid]
    before = list(out)
    added = _refine(out, station)
    assert added == 1
    new = [e for e in out if all(e is not b for b in before)]
    assert len(new) == 1 and new[0].friction_required > 0.9
    assert ADDED in new[0].solver and "the friction required peaks" in new[0].solver
    assert [e for e in out if e is not new[0]] == before  # nothing else changed
    s = np.array([e.s for e in out])
    assert (np.diff(s) < 0).all() if rear_first else (np.diff(s) > 0).all()  # order of travel
    assert abs(new[0].s - centre) <= width  # on the peak


@settings(max_examples=20, deadline=None)
@given(centre=st.floats(0.02, 0.08), width=st.floats(STEP / 8, 3 * STEP),
       height=st.floats(0.0, 0.1))
def test_a_peak_within_the_limit_adds_nothing(centre, width, height):
    _, station = _profile(centre, width, height)
    out = [station(float(s)) for s in np.arange(0.0, 0.1 + 1e-12, STEP)]
    before = list(out)
    assert _refine(out, station) == 0
    assert out == before
