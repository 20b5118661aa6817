"""The climb writers on a real climb (the solver, the default 5 mm sweep of the paper's staircase):
``climb.json`` against the contract, ``climb.csv`` against ``climb.json``, the physics the files
must carry (every verified station balances the weight), the Tables 5-8 configurations and the
summary."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.report.paper_compare import (
    EVENTS,
    compare_with_paper,
    default_paper_tables_path,
    find_events,
    load_paper_tables,
    treads,
)
from xxbot.report.tables import climb_summary
from xxbot.statics.output import (
    _non_finite,
    climb_dict,
    read_climb_json,
    terrain_corners,
    write_climb_csv,
    write_climb_json,
)

#: The solver goal is a whole 5 mm climb in < 2 s; a sweep that hangs fails, not the suite.
pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO.parent / "shared" / "contracts" / "climb.schema.json"
#: the default sweep step of ``xxbot climb``: these tests check the climb the user gets (a
#: coarser sweep is not verified everywhere: at 25 and 20 mm the station solver loses the
#: branch where W3 meets the first riser, see docs/climb.md "Status of the default ascent")
STEP = 0.005


@pytest.fixture(scope="module")
def climb_data(tmp_path_factory: pytest.TempPathFactory) -> dict:
    from xxbot.statics.climb import climb

    robot = default_robot()
    terrain = Terrain.staircase(0.14, 0.25, 4)
    result = climb(robot, terrain, "ascend", STEP)
    out = tmp_path_factory.mktemp("climb")
    write_climb_json(result, out / "climb.json")
    write_climb_csv(result, out / "climb.csv")
    data = read_climb_json(out / "climb.json")
    data["_dir"] = str(out)
    return data


def _csv(data: dict) -> list[dict[str, str]]:
    with open(Path(data["_dir"]) / "climb.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def test_json_is_valid_against_the_contract(climb_data: dict) -> None:
    if not SCHEMA.is_file():
        pytest.skip("shared/contracts/climb.schema.json not beside the repository")
    import jsonschema

    schema = json.loads(SCHEMA.read_text())
    data = {k: v for k, v in climb_data.items() if k != "_dir"}
    jsonschema.validate(data, schema)
    assert data["direction"] == "ascend"
    lost = [p for p in data.get("non_finite_replaced", []) if p.startswith("/stations")]
    assert not lost, f"non-finite station values: {lost[:5]}"


def test_json_round_trip_is_the_result(climb_data: dict) -> None:
    """What is on disk is the solver's dictionary, number for number."""
    from xxbot.statics.climb import climb

    again = climb_dict(climb(default_robot(), Terrain.staircase(0.14, 0.25, 1), "ascend", 0.1))
    path = Path(climb_data["_dir"]) / "small.json"
    write_climb_json(again, path)
    expected, lost = _non_finite(json.loads(json.dumps(again)))
    if lost:  # written as null and listed (see write_climb_json)
        expected["non_finite_replaced"] = lost
    assert read_climb_json(path) == expected


def test_csv_one_row_a_station_and_same_numbers(climb_data: dict) -> None:
    rows = _csv(climb_data)
    stations = climb_data["stations"]
    assert len(rows) == len(stations)
    for row, st in zip(rows, stations, strict=True):
        assert float(row["s_m"]) == pytest.approx(st["s_m"], abs=1e-12)
        assert row["success"] == ("1" if st["success"] else "0")
        assert float(row["pitch_deg"]) == pytest.approx(math.degrees(st["dofs"]["theta1_rad"]),
                                                        rel=1e-9, abs=1e-9)
        for k, v in st["dofs"].items():
            assert float(row[k]) == pytest.approx(v, rel=1e-9, abs=1e-12)
        for w in st["wheels"]:
            n = w["name"][1:]
            assert float(row[f"N{n}_N"]) == pytest.approx(math.hypot(*w["ground_force_N"]),
                                                          rel=1e-9, abs=1e-9)
        for sp in st["springs"]:
            assert float(row[f"{sp['name']}_force_N"]) == pytest.approx(sp["force_N"], rel=1e-9,
                                                                        abs=1e-9)
        assert float(row["T_down_N"]) == pytest.approx(st["track"]["tension_down_N"], rel=1e-9,
                                                       abs=1e-9)
        assert float(row["drive_torque_Nm"]) == pytest.approx(st["drive_torque_Nm"], rel=1e-9,
                                                              abs=1e-9)


def _terrain_forces(st: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """(point, force) of every terrain force on the robot, the traction included once."""
    out = [(np.asarray(w["contact_point_m"]), np.asarray(w["ground_force_N"]))
           for w in st["wheels"] if w["contact_point_m"] is not None]
    out += [(np.asarray(e["point_m"]), np.asarray(e["force_N"])) for e in st["edges"]]
    return out


def test_verified_stations_balance_the_weight(climb_data: dict) -> None:
    """Whole robot: the terrain forces in climb.json (wheels + step edges + traction) carry the
    weight and have no moment about the centre of gravity; the CSV's vertical columns add up
    to the weight. A non-equilibrium written to the files fails here."""
    W = climb_data["weight_N"]
    rows = _csv(climb_data)
    n_checked = 0
    for st, row in zip(climb_data["stations"], rows, strict=True):
        if not st["success"]:
            continue
        forces = _terrain_forces(st)
        total = sum(f for _, f in forces)
        tr = np.asarray(st["traction"]["force_N"])
        # The traction acts at one of the contacts; it is either inside that contact's force or
        # separate: exactly one of the two bookkeepings balances the weight.
        cands = [total, total + tr]
        err = min(np.hypot(c[0], c[1] - W) for c in cands)
        assert err <= 1e-6 * W, f"s={st['s_m']}: terrain forces {cands} vs weight {W}"
        with_tr = np.hypot(cands[1][0], cands[1][1] - W) < np.hypot(cands[0][0], cands[0][1] - W)
        g = np.asarray(st["cog_m"])
        m = sum((p - g)[0] * f[1] - (p - g)[1] * f[0] for p, f in forces)
        if with_tr:
            p = np.asarray(st["traction"]["point_m"]) - g
            m += p[0] * tr[1] - p[1] * tr[0]
        assert abs(m) <= 1e-6 * W * 1.0, f"s={st['s_m']}: moment {m} N m about the COG"
        vertical = sum(float(row[f"N{i}_z_N"]) for i in range(1, 9))
        vertical += sum(float(v) for k, v in row.items() if k.startswith("NC") and
                        k.endswith("_z_N"))
        if with_tr:
            vertical += float(row["traction_z_N"])
        assert vertical == pytest.approx(W, rel=1e-6)
        n_checked += 1
    # How many stations verify is the solver's test (issue 3, item 5); this one needs some.
    assert n_checked >= 1


def test_every_station_of_the_default_ascent_succeeds(climb_data: dict) -> None:
    """Issue 3 item 5: the default design climbs the paper's staircase, every station verified,
    with a positive stability margin."""
    failed = [(st["s_m"], st["message"]) for st in climb_data["stations"] if not st["success"]]
    assert not failed, f"{len(failed)} stations fail, first {failed[:3]}"
    assert min(st["stability_margin_m"] for st in climb_data["stations"]) > 0


def test_the_four_configurations(climb_data: dict) -> None:
    """flat ground: last station touching only the floor; k-th step: W3 over tread k."""
    ev = find_events(climb_data)
    st = climb_data["stations"]
    assert all(ev[e] is not None for e in EVENTS)
    i = ev["flat_ground"]
    assert st[i]["success"]
    first_riser = terrain_corners(climb_data["terrain"]["polyline_m"])[0][0]
    for s in (st[i],):
        for w in s["wheels"]:
            if w["contact_point_m"] is not None and math.hypot(*w["ground_force_N"]) > 1e-6:
                assert abs(w["contact_point_m"][1]) < 1e-3
                assert w["contact_point_m"][0] < first_riser
        assert not [e for e in s["edges"] if math.hypot(*e["force_N"]) > 1e-6]
    nxt = st[i + 1]
    touches = [e for e in nxt["edges"] if math.hypot(*e["force_N"]) > 1e-6] or [
        w for w in nxt["wheels"] if w["contact_point_m"] is not None
        and math.hypot(*w["ground_force_N"]) > 1e-6
        and (w["contact_point_m"][1] > 1e-3 or w["contact_point_m"][0] >= first_riser - 1e-3)]
    assert touches, "the station after 'flat ground' must touch the stairs"
    tr = treads(climb_data["terrain"]["polyline_m"])
    x3 = np.array([[w["center_m"][0] for w in s["wheels"] if w["name"] == "W3"][0] for s in st])
    for k, e in enumerate(EVENTS[1:]):
        middle = tr[k][0] + 0.5 * (tr[k][1] - tr[k][0]) if k < len(tr) - 1 else None
        assert middle is not None
        j = ev[e]
        assert st[j]["success"]
        ok = np.array([s["success"] for s in st]) & (x3 > tr[k][0]) & (x3 < tr[k][1])
        assert abs(x3[j] - middle) == pytest.approx(np.min(np.abs(x3[ok] - middle)))
        assert tr[k][0] < x3[j] < tr[k][1]
        # W3 over tread k: within half the sweep's W3 spacing of the middle
        assert abs(x3[j] - middle) <= 0.5 * np.max(np.abs(np.diff(x3))) + 1e-9
    assert ev["flat_ground"] < ev["first_step"] < ev["second_step"] < ev["third_step"]


def test_comparison_reads_the_stations(climb_data: dict) -> None:
    path = default_paper_tables_path(REPO)
    paper = load_paper_tables(path) if path else None
    cmp = compare_with_paper(climb_data, paper)
    for e in EVENTS:
        if cmp.events[e] is None:  # test_the_four_configurations says so
            assert all(cmp.ours[q][e] is None for q in cmp.ours)
            continue
        st = climb_data["stations"][cmp.events[e]]
        springs = {s["name"]: s["force_N"] for s in st["springs"]}
        for i in range(1, 5):
            assert cmp.ours[f"F_el{i}"][e] == pytest.approx(springs[f"S{i}"])
        wheels = {w["name"]: w for w in st["wheels"]}
        for i in range(3, 9):
            assert cmp.ours[f"N{i}"][e] == pytest.approx(wheels[f"W{i}"]["ground_force_N"][1])
        assert cmp.ours["T_down"][e] == pytest.approx(st["track"]["tension_down_N"])
        edge_z = sum(v for q in ("N_C1", "N_C2", "N_C3") if (v := cmp.ours[q][e]) is not None)
        all_edges_z = sum(ed["force_N"][1] for ed in st["edges"])
        corners = terrain_corners(climb_data["terrain"]["polyline_m"])
        if len(corners) <= 3:
            assert edge_z == pytest.approx(all_edges_z)
        if paper is not None:
            d = cmp.diff("F_el2", e)
            assert d == pytest.approx(springs["S2"] - paper["F_el2"][e])
    md = cmp.to_markdown()
    assert md.count("\n| F_el") == 4 and "N_C3" in md


def test_summary_agrees_with_the_stations(climb_data: dict) -> None:
    summ = climb_summary(climb_data, mu_s=0.9)
    st = climb_data["stations"]
    ok = [s for s in st if s["success"]]
    assert summ.n_stations == len(st) and summ.n_ok == len(ok)
    assert summ.n_verified == sum(1 for s in st if s["audit"]["success"])
    assert summ.worst_margin_m == pytest.approx(min(s["stability_margin_m"] for s in ok))
    peak = max(sp["force_N"] for s in ok for sp in s["springs"])
    assert summ.peak_spring_N == pytest.approx(peak)
    slips = [s for s in ok if s["friction_required"] > 0.9]
    assert bool(summ.slip_ranges) == bool(slips)
    expect = (len(ok) == len(st) and all(s["stability_margin_m"] > 0 for s in ok)
              and not slips)
    assert summ.climbed == expect
    assert len(summ.snap_throughs) == sum(1 for s in st if s.get("jump"))
    assert ("Verdict: CLIMBED" in summ.to_text()) == expect
