"""The climb sweep: contract, step independence, descent, honest verdicts, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError
from xxbot.statics.climb import climb, sweep_range
from xxbot.statics.result import OUTCOMES

ROBOT = default_robot()
STAIRS = Terrain.staircase(0.14, 0.25, 4)
SCHEMA = Path(__file__).resolve().parents[1] / ".." / "shared" / "contracts" / "climb.schema.json"


@pytest.fixture(scope="module")
def approach():
    """The approach to the first step, flat ground (5 mm steps)."""
    return climb(ROBOT, STAIRS, step=0.005, s_range=(0.38, 0.43))


def test_climb_json_matches_the_contract(approach):
    if not SCHEMA.exists():
        pytest.skip("shared/contracts/climb.schema.json not available")
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    data = json.loads(json.dumps(approach.to_dict()))
    jsonschema.validate(data, schema)
    assert data["weight_N"] == pytest.approx(ROBOT.weight)
    assert len(data["stations"]) == len(approach.stations)


def test_every_station_audited(approach):
    for st in approach.stations:
        assert st.outcome in OUTCOMES
        assert st.audit.success, (st.s, st.audit.message)
        assert st.audit.max_relative_residual < 1e-6


def test_step_independence(approach):
    """1 mm and 5 mm sweeps agree at their common stations."""
    fine = climb(ROBOT, STAIRS, step=0.001, s_range=(0.38, 0.43))
    by_s = {round(st.s, 6): st for st in fine.stations}
    common = 0
    for st in approach.stations:
        other = by_s.get(round(st.s, 6))
        if other is None:
            continue
        common += 1
        np.testing.assert_allclose(st.q, other.q, atol=1e-7)
        assert st.track.tension_up == pytest.approx(other.track.tension_up, abs=1e-4)
    assert common >= 10


def test_sweep_range_covers_the_stairs():
    s0, s1 = sweep_range(ROBOT, STAIRS)
    front = max(w.center[0] + w.radius for w in ROBOT.wheels)
    rear = min(w.center[0] - w.radius for w in ROBOT.wheels)
    assert s0 + front < 1.5  # the whole robot before the first riser
    assert s1 + rear > 2.25  # the whole robot past the last riser
    assert abs(s0 / 0.01 - round(s0 / 0.01)) < 1e-9


def test_descent_runs_with_named_outcomes():
    res = climb(ROBOT, direction="descend", step=0.01, s_range=(0.38, 0.42))
    assert res.direction == "descend"
    assert res.terrain.direction == "down"
    assert all(st.outcome in OUTCOMES for st in res.stations)
    assert res.stations[0].audit.success


def test_too_steep_stairs_give_an_honest_verdict():
    steep = Terrain.staircase(0.30, 0.15, 3)
    res = climb(ROBOT, steep, step=0.05, s_range=(0.45, 0.60))
    assert not res.success
    assert res.summary.n_failed >= 1
    for _s, outcome, message in res.summary.failures:
        assert outcome in OUTCOMES and outcome != "ok"
        assert message
    assert "NOT" in str(res.summary)


@pytest.mark.parametrize("kwargs", [{"step": 0.0}, {"step": -0.005}, {"step": float("nan")},
                                    {"direction": "sideways"}, {"s_range": (1.0, 0.5)}])
def test_bad_climb_arguments(kwargs):
    with pytest.raises(InputError):
        climb(ROBOT, STAIRS, **kwargs)


@pytest.mark.parametrize("args", [(-0.14, 0.25, 4), (0.14, 0.25, 0), (0.14, -0.25, 4)])
def test_nonsense_stairs(args):
    with pytest.raises(InputError):
        Terrain.staircase(*args)


def test_step_independence_as_the_traction_builds_up():
    """Towards the first riser the traction, the tensions and the load split change at every
    station: 1 mm and 5 mm sweeps still agree where both are verified."""
    s_range = (0.55, 0.665)
    coarse = climb(ROBOT, STAIRS, step=0.005, s_range=s_range)
    fine = climb(ROBOT, STAIRS, step=0.001, s_range=s_range)
    by_s = {round(st.s, 6): st for st in fine.stations if st.success}
    common = 0
    for st in coarse.stations:
        other = by_s.get(round(st.s, 6))
        if other is None or not st.success:
            continue
        common += 1
        np.testing.assert_allclose(st.q, other.q, atol=1e-7)
        assert st.friction_required == pytest.approx(other.friction_required, abs=1e-6)
        assert st.track.tension_down == pytest.approx(other.track.tension_down, abs=1e-4)
    assert common >= 15
    # the stretch is not trivial: traction and tension grow along it
    mus = [st.friction_required for st in coarse.stations if st.success]
    assert max(mus) - min(mus) > 0.1
