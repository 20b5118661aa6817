"""Climb writers and the Tables 5-8 helpers: geometry of the terrain corners and treads, atomic
writes, the paper tables, the bad-input checks of ``xxbot climb`` (no solver needed)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.cli.climb import check_stairs, check_step
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError
from xxbot.files import atomic_write_text
from xxbot.report.paper_compare import (
    EVENTS,
    QUANTITIES,
    default_paper_tables_path,
    load_paper_tables,
    treads,
)
from xxbot.statics.output import (
    edge_names,
    rows_to_csv,
    terrain_corners,
    write_climb_json,
)

REPO = Path(__file__).resolve().parents[1]


@settings(max_examples=40, deadline=None)
@given(rise=st.floats(0.02, 0.4), run=st.floats(0.1, 0.6), count=st.integers(1, 8),
       down=st.booleans())
def test_corners_are_the_terrain_step_edges(rise: float, run: float, count: int,
                                            down: bool) -> None:
    """Our convex-corner finder agrees with the terrain's own C1..Cn, up and down."""
    t = Terrain.staircase(rise, run, count, direction="down" if down else "up")
    ours = np.array(terrain_corners(t.polyline))
    theirs = np.array([c.point for c in t.corners])
    assert ours.shape == (count, 2)
    np.testing.assert_allclose(ours, theirs, atol=1e-12)
    # Going up, nosing k is at height k * rise; going down at (count - k + 1) * rise.
    k = np.arange(1, count + 1)
    expect = (count - k + 1) * rise if down else k * rise
    np.testing.assert_allclose(ours[:, 1], expect, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(rise=st.floats(0.02, 0.4), run=st.floats(0.1, 0.6), count=st.integers(1, 8))
def test_treads_of_a_staircase(rise: float, run: float, count: int) -> None:
    """count - 1 treads of depth ``run`` then the landing, each one rise above the previous."""
    t = Terrain.staircase(rise, run, count)
    tr = treads(t.polyline)
    assert len(tr) == count
    for k, (a, b, z) in enumerate(tr, start=1):
        assert z == pytest.approx(k * rise)
        if k < count:
            assert b - a == pytest.approx(run)


def test_edge_names_by_index_and_by_position() -> None:
    t = Terrain.staircase(0.14, 0.25, 3)
    poly = t.polyline
    c = t.corners
    edges = [{"point_m": list(c[1].point), "force_N": [0, 1]},
             {"point_m": [0.0, 5.0], "force_N": [0, 1]},
             {"point_m": [9.0, 9.0], "force_N": [0, 1], "corner_index": c[2].index}]
    assert edge_names(edges, poly) == ["C2", None, "C3"]


def test_atomic_write_replaces_and_leaves_no_temp(tmp_path: Path) -> None:
    p = tmp_path / "sub" / "x.txt"
    atomic_write_text(p, "one\n")
    atomic_write_text(p, "two\n")
    assert p.read_text() == "two\n"
    assert sorted(q.name for q in p.parent.iterdir()) == ["x.txt"]
    mask = os.umask(0)
    os.umask(mask)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask


def test_json_writer_nan_is_null_and_listed_or_refused(tmp_path: Path) -> None:
    p = tmp_path / "climb.json"
    write_climb_json({"a": 1.0}, p)
    with pytest.raises(ValueError, match="non-finite"):
        write_climb_json({"a": math.nan}, p, strict=True)
    assert json.loads(p.read_text()) == {"a": 1.0}  # the old file is intact
    assert [q.name for q in tmp_path.iterdir()] == ["climb.json"]
    write_climb_json({"a": [1.0, -math.inf], "b": {"c": math.nan}}, p)
    got = json.loads(p.read_text())
    assert got["a"] == [1.0, None] and got["b"] == {"c": None}
    assert got["non_finite_replaced"] == ["/a/1", "/b/c"]


def test_json_writer_rejects_non_results(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="result"):
        write_climb_json(42, tmp_path / "x.json")


def test_rows_to_csv_formats() -> None:
    text = rows_to_csv([{"a": True, "b": 0.1 + 0.2, "c": "x"}])
    assert text.splitlines() == ["a,b,c", "1,0.3,x"]


def test_paper_tables_parse() -> None:
    path = default_paper_tables_path(REPO)
    if path is None:
        pytest.skip("shared/reference/paper_tables.csv not beside the repository")
    tab = load_paper_tables(path)
    assert set(QUANTITIES) <= set(tab)
    # Table 5: flat ground, no step edge; the paper's wheel loads add up to its
    # half-vehicle weight within a few percent (110 kg, dynamic run).
    assert tab["N_C1"]["flat_ground"] is None
    total = sum(tab[f"N{i}"]["flat_ground"] for i in range(3, 9))
    assert total == pytest.approx(110 * 9.81, rel=0.05)
    for e in EVENTS:
        assert tab["T_up"][e] is not None and tab["T_down"][e] is not None


def test_paper_tables_bad_file(tmp_path: Path) -> None:
    bad = tmp_path / "t.csv"
    bad.write_text("quantity,flat_ground\nF_el1,1\n")
    with pytest.raises(InputError, match="missing columns"):
        load_paper_tables(bad)
    with pytest.raises(InputError, match="cannot read"):
        load_paper_tables(tmp_path / "absent.csv")
    bad.write_text("quantity,flat_ground,first_step,second_step,third_step\nF_el1,1,x,2,3\n")
    with pytest.raises(InputError, match="F_el1 in first_step: not a number: 'x'"):
        load_paper_tables(bad)  # a ValueError from float() before
    bad.write_bytes(bytes(range(256)))
    with pytest.raises(InputError, match="not a UTF-8 text file"):
        load_paper_tables(bad)


@pytest.mark.parametrize("stairs, what", [
    ((-140.0, 250.0, 4), "RISE_MM"),
    ((0.0, 250.0, 4), "RISE_MM"),
    ((140.0, -1.0, 4), "RUN_MM"),
    ((140.0, math.nan, 4), "RUN_MM"),
    ((140.0, 250.0, 0), "COUNT"),
    ((140.0, 250.0, -3), "COUNT"),
])
def test_bad_stairs_name_the_option(stairs: tuple[float, float, int], what: str) -> None:
    with pytest.raises(InputError) as exc:
        check_stairs(stairs)
    assert exc.value.field == "--stairs"
    assert what in exc.value.reason


@given(step=st.one_of(st.floats(max_value=0.0999), st.floats(min_value=100.01),
                      st.just(math.nan), st.just(math.inf)))
def test_bad_step(step: float) -> None:
    with pytest.raises(InputError) as exc:
        check_step(step)
    assert exc.value.field == "--step-mm"


def test_good_input_in_si() -> None:
    assert check_stairs((140.0, 250.0, 4)) == pytest.approx((0.14, 0.25, 4))
    assert check_step(5.0) == pytest.approx(0.005)
