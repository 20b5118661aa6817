"""The default descent: the default robot down the paper's staircase rear first (in reverse,
facing up the stairs as it climbs them), the issue's "descent of the default staircase
succeeds everywhere" (issue 3, "How we will check it"), through the files a user gets, and
the physics cross-check that the direction of travel does not change a quasi-static
equilibrium (no losses in the model): where both sweeps are on the same branch, the descent's
stations are the ascent's."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from test_statics_output import _terrain_forces
from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.report.paper_compare import EVENTS, find_events
from xxbot.report.tables import climb_summary
from xxbot.statics.output import read_climb_json, write_climb_json

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO.parent / "shared" / "contracts" / "climb.schema.json"
#: 10 mm: every station ok at 10 and 5 mm (docs/climb.md, "The descent"); 10 mm keeps the
#: suite short
STEP = 0.01
RISE, RUN, COUNT = 0.14, 0.25, 4


@pytest.fixture(scope="module")
def descent(tmp_path_factory: pytest.TempPathFactory):
    from xxbot.statics.climb import climb

    result = climb(default_robot(), Terrain.staircase(RISE, RUN, COUNT, direction="down"),
                   "descend", STEP)
    path = tmp_path_factory.mktemp("descent") / "climb.json"
    write_climb_json(result, path)
    return result, read_climb_json(path)


def test_the_descent_is_rear_first_by_default_in_the_robot_frame(descent) -> None:
    result, data = descent
    assert result.rear_first and data["travel"] == "rear_first"
    assert data["direction"] == "descend"
    # the stations in the order of travel: from the top landing down, s decreasing
    s = np.array([st["s_m"] for st in data["stations"]])
    assert (np.diff(s) < 0).all()
    assert np.diff(s) == pytest.approx(-STEP, abs=1e-9)
    # in the robot's frame the travelled staircase (down) is mirrored: it goes up in +X
    up = Terrain.staircase(RISE, RUN, COUNT)
    assert np.asarray(data["terrain"]["polyline_m"]) == pytest.approx(
        np.asarray(up.polyline), abs=1e-12)
    z = [st["dofs"]["z_A_m"] for st in data["stations"]]
    assert z[0] - z[-1] == pytest.approx(COUNT * RISE, abs=1e-6)  # top landing to the floor


def test_json_is_valid_against_the_contract(descent) -> None:
    if not SCHEMA.is_file():
        pytest.skip("shared/contracts/climb.schema.json not beside the repository")
    import jsonschema

    _, data = descent
    jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    assert not [p for p in data.get("non_finite_replaced", []) if p.startswith("/stations")]


def test_every_station_of_the_default_descent_succeeds(descent) -> None:
    """Verified, stable and within mu_s = 0.9 everywhere: the verdict says DESCENDED."""
    result, data = descent
    failed = [(st["s_m"], st["message"]) for st in data["stations"] if not st["success"]]
    assert not failed, f"{len(failed)} stations fail, first {failed[:3]}"
    assert min(st["stability_margin_m"] for st in data["stations"]) > 0
    assert max(st["friction_required"] for st in data["stations"]) <= 0.9
    assert result.success
    text = climb_summary(data, 0.9).to_text()
    assert "Verdict: DESCENDED (rear first)" in text


def test_verified_stations_balance_the_weight(descent) -> None:
    """The terrain forces written for every station carry the weight with no moment about the
    centre of gravity (one of the two bookkeepings of the traction, as for the ascent)."""
    _, data = descent
    W = data["weight_N"]
    for st in data["stations"]:
        forces = _terrain_forces(st)
        total = sum(f for _, f in forces)
        tr = np.asarray(st["traction"]["force_N"])
        g = np.asarray(st["cog_m"])
        best = math.inf
        for with_tr in (False, True):
            f_sum = total + (tr if with_tr else 0.0)
            m = sum((p - g)[0] * f[1] - (p - g)[1] * f[0] for p, f in forces)
            if with_tr:
                p = np.asarray(st["traction"]["point_m"]) - g
                m += p[0] * tr[1] - p[1] * tr[0]
            best = min(best, max(math.hypot(f_sum[0], f_sum[1] - W), abs(m)))
        assert best <= 1e-6 * W, f"s={st['s_m']}: unbalanced by {best} N (N m)"


def test_the_four_configurations_are_met_in_the_order_of_travel(descent) -> None:
    """Flat ground is the last station on the top landing (where the descent starts); the k-th
    step has W3 over the k-th tread met going down."""
    _, data = descent
    ev = find_events(data)
    assert all(ev[e] is not None for e in EVENTS)
    idx = [ev[e] for e in EVENTS]
    assert idx == sorted(idx)
    top = COUNT * RISE
    flat = data["stations"][ev["flat_ground"]]
    for w in flat["wheels"]:
        if w["contact_point_m"] is not None and math.hypot(*w["ground_force_N"]) > 1e-6:
            assert w["contact_point_m"][1] == pytest.approx(top, abs=1e-3)


def test_the_direction_of_travel_does_not_change_an_equilibrium(descent) -> None:
    """Quasi-statics without losses: the equilibrium at a station is the same whichever way
    the robot drives through it; only the branch taken after a snap-through can differ. The
    10 mm rear-first descent and a 20 mm ascent of the same staircase agree (DOFs to 1e-6,
    terrain forces to 1e-3 N) at most of their common stations (measured: 85 of 101; the
    others lie in the stretches after a snap-through, where the two sweeps are on different
    branches), and at every one with the whole robot on the floor or the top landing."""
    from xxbot.statics.climb import climb

    result, _ = descent
    up = climb(default_robot(), Terrain.staircase(RISE, RUN, COUNT), "ascend", 2 * STEP)
    # every station a verified, ok equilibrium (its verdict is not the point: at 20 mm the
    # branches after a snap-through can need friction above mu_s, as at 10 mm)
    assert all(e.success for e in up.stations)
    down = {round(e.s, 6): e for e in result.stations}
    common = [(e, down[round(e.s, 6)]) for e in up.stations if round(e.s, 6) in down]
    assert len(common) == len(up.stations)
    same = [abs(a.q - b.q).max() < 1e-6 for a, b in common]
    assert sum(same) >= 0.75 * len(common), f"{sum(same)}/{len(common)} agree"
    on_flat = [i for i, (a, _) in enumerate(common)
               if a.s < 0.45 or a.s > 2.30]  # the whole robot on the floor / the top landing
    assert on_flat and all(same[i] for i in on_flat)
    for (a, b), ok in zip(common, same, strict=True):
        if ok:
            na = np.array([w.normal_force for w in a.wheels])
            nb = np.array([w.normal_force for w in b.wheels])
            assert na == pytest.approx(nb, abs=1e-3)
            assert a.track.tension_down == pytest.approx(b.track.tension_down, abs=1e-3)


def test_the_dynamic_descent_follows_the_quasi_static_one(descent) -> None:
    """Two models, one answer: MuJoCo driving the robot down in reverse at 15 deg/s (slow: the
    inertial forces are small) lies at the quasi-static descent's pitch, station by station
    (the dynamic samples within 5 mm of each station, after the first 2 s of driving).
    Measured: 178 stations, 1.64 deg apart on average, 90 % within 3.7 deg (the ascent's
    average, against the 5 mm climb, is 1.9 deg: docs/dynamics.md "The descent, rear first")."""
    pytest.importorskip("mujoco")
    from xxbot.dynamics.simulate import simulate

    result, _ = descent
    res = simulate(default_robot(), Terrain.staircase(RISE, RUN, COUNT), reverse=True,
                   speed_deg_s=15.0, frame_dt=0)
    assert res.outcome == "climbed", res.message
    c = res.columns
    keep = c["t_s"] > res.drive_start + 2.0
    x, pitch = c["x_m"][keep], c["pitch_deg"][keep]
    diffs = []
    for st in result.stations:
        near = np.abs(x - st.s) < 0.005
        if near.any():
            diffs.append(float(pitch[near].mean()) - math.degrees(st.pitch))
    diffs = np.abs(diffs)
    assert len(diffs) >= 150
    assert diffs.mean() < 2.5, f"mean {diffs.mean():.2f} deg"
    assert np.percentile(diffs, 90) < 5.0
