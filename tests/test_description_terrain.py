"""Terrain description: constructors, corners / step edges, wheel contact, files, bad input."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.terrain import DEFAULT_LANDING, Corner, Terrain
from xxbot.errors import InputError

# the paper's steps (Section 4): 140 mm rise, 250 mm run
RISE, RUN = 0.140, 0.250

rises = st.floats(0.02, 0.3)
runs = st.floats(0.1, 0.5)
counts = st.integers(1, 6)
landings = st.one_of(st.just(0.0), st.floats(0.05, 3.0))
tiny_landings = st.one_of(landings, st.floats(0.0, 1e-10))  # below the float resolution of X


# ---------------------------------------------------------------- constructors
def test_paper_staircase_geometry():
    t = Terrain.staircase(RISE, RUN, 4)
    p = t.polyline
    assert p.shape == (2 + 2 * 4, 2)
    assert tuple(p[0]) == (0.0, 0.0)  # the approach starts at X = 0
    for k in range(4):  # riser k from Z = k rise to (k+1) rise at X = 1.5 + k run
        np.testing.assert_allclose(p[1 + 2 * k], (DEFAULT_LANDING + k * RUN, k * RISE))
        np.testing.assert_allclose(p[2 + 2 * k], (DEFAULT_LANDING + k * RUN, (k + 1) * RISE))
    np.testing.assert_allclose(p[-1], (DEFAULT_LANDING + 3 * RUN + DEFAULT_LANDING, 4 * RISE))
    assert t.bounds == pytest.approx((0.0, 3.75, 0.0, 0.56))
    assert [c.name for c in t.corners] == ["C1", "C2", "C3", "C4"]
    assert [c.name for c in t.concave_corners] == ["R1", "R2", "R3", "R4"]
    for c in (*t.corners, *t.concave_corners):
        assert c.angle == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(t.step_edges, [(1.5 + k * RUN, (k + 1) * RISE) for k in range(4)])
    assert t.direction == "up"
    assert t.kind == "staircase"


@settings(max_examples=60, deadline=None)
@given(rise=rises, run=runs, count=counts, before=tiny_landings, after=tiny_landings,
       x_start=st.one_of(st.none(), st.floats(-2, 2)))
def test_staircase_treads_risers_and_heights(rise, run, count, before, after, x_start):
    t = Terrain.staircase(rise, run, count, x_start=x_start, landing_before=before,
                          landing_after=after)
    xs = before if x_start is None else x_start
    assert len(t.corners) == count
    # every step edge at the top of its riser; every riser bottom concave, the step below it
    for k, (c, b) in enumerate(zip(t.corners, t.concave_corners, strict=True)):
        assert c.point == pytest.approx((xs + k * run, (k + 1) * rise))
        assert b.point == pytest.approx((xs + k * run, k * rise))
        assert c.convex and not b.convex
    # height on each tread (mid-tread) and on the landings
    mids = xs + (np.arange(count - 1) + 0.5) * run
    np.testing.assert_allclose(t.height(mids), (np.arange(count - 1) + 1) * rise)
    assert t.height(xs - 0.5 * before - 1.0) == 0.0
    assert t.height(xs + (count - 1) * run + after + 5.0) == pytest.approx(count * rise)
    # a riser's X: the top of the riser
    assert t.height(xs) == pytest.approx(rise)


@settings(max_examples=60, deadline=None)
@given(rise=rises, run=runs, count=counts, before=landings, after=landings,
       r=st.floats(0.0, 0.019))
def test_descent_is_the_mirrored_ascent(rise, run, count, before, after, r):
    up = Terrain.staircase(rise, run, count, landing_before=before, landing_after=after,
                           nosing_radius=r)
    down = Terrain.staircase(rise, run, count, landing_before=after, landing_after=before,
                             nosing_radius=r, direction="down")
    m = up.mirrored()
    np.testing.assert_allclose(m.polyline, down.polyline, atol=1e-12)
    assert m.parameters["direction"] == "down"
    for key in ("landing_before_m", "landing_after_m", "x_start_m"):
        assert m.parameters[key] == pytest.approx(down.parameters[key], abs=1e-12)
    np.testing.assert_allclose(m.mirrored().polyline, up.polyline, atol=1e-12)
    # the robot going down meets the nosings from the top: C1 is the top step's edge
    z = [c.point[1] for c in down.corners]
    assert z == sorted(z, reverse=True)
    assert z[0] == pytest.approx(count * rise)
    # distance is mirror-symmetric
    pts = np.random.default_rng(0).uniform([0, -0.2], [up.bounds[1], count * rise + 0.3],
                                           (20, 2))
    x0, x1 = up.bounds[:2]
    mir = np.column_stack([x0 + x1 - pts[:, 0], pts[:, 1]])
    np.testing.assert_allclose(up.distance(pts).distance, down.distance(mir).distance,
                               atol=1e-12)


def test_single_step_ramp_flat():
    s = Terrain.single_step(RISE, x_step=1.0, landing_after=2.0)
    np.testing.assert_allclose(s.polyline, [(0, 0), (1, 0), (1, RISE), (3, RISE)])
    assert [c.point for c in s.corners] == [(1.0, RISE)]
    d = Terrain.single_step(RISE, x_step=1.0, landing_after=2.0, direction="down")
    np.testing.assert_allclose(d.polyline, [(0, RISE), (1, RISE), (1, 0), (3, 0)])
    np.testing.assert_allclose(s.mirrored().polyline,
                               Terrain.single_step(RISE, x_step=2.0, landing_after=1.0,
                                                   direction="down").polyline)
    a = math.radians(30)
    r = Terrain.ramp(a, 0.5, landing_before=1.0, landing_after=1.0)
    np.testing.assert_allclose(r.polyline[2], (1.0 + 0.5 / math.tan(a), 0.5))
    assert len(r.corners) == 1 and len(r.concave_corners) == 1
    assert r.corners[0].angle == pytest.approx(a)
    # a point above the middle of the slope: perpendicular distance h cos(angle)
    xm = 1.0 + 0.25 / math.tan(a)
    res = r.distance((xm, 0.25 + 0.1))
    assert res.distance == pytest.approx(0.1 * math.cos(a))
    np.testing.assert_allclose(res.normal, (-math.sin(a), math.cos(a)))
    f = Terrain.flat(2.0, z=0.3)
    assert f.corners == () and f.step_edges.shape == (0, 2)
    assert f.distance([[0.0, 1.0], [-10.0, 0.0]]).distance == pytest.approx([0.7, -0.3])


def test_mirroring_terrains_without_constructor_parameters():
    pts = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.2), (2.0, 0.3)]
    for t in (Terrain.from_points(pts), Terrain(pts, kind="staircase"),
              Terrain.from_dict({"polyline_m": pts, "kind": "ramp"})):
        m = t.mirrored()
        np.testing.assert_allclose(m.polyline, [(0, 0.3), (1, 0.2), (1, 0), (2, 0)])
        np.testing.assert_allclose(m.mirrored().polyline, t.polyline)
    assert Terrain.flat(2.0).mirrored() == Terrain.flat(2.0)


def test_rounded_nosings_are_circles_pressing_on_the_track():
    r = 0.015
    t = Terrain.staircase(RISE, RUN, 3, nosing_radius=r)
    for k, c in enumerate(t.corners):
        assert c.radius == r
        assert c.centre == pytest.approx((1.5 + k * RUN + r, (k + 1) * RISE - r))
        assert c.tangent_points[0] == pytest.approx((1.5 + k * RUN, (k + 1) * RISE - r))
        assert c.tangent_points[1] == pytest.approx((1.5 + k * RUN + r, (k + 1) * RISE))
    np.testing.assert_allclose(t.step_edges, [c.centre for c in t.corners])
    assert all(c.radius == 0.0 for c in t.concave_corners)  # riser bottoms stay sharp
    s = t.surface(arc_points=5)
    assert s.shape == (t.polyline.shape[0] + 3 * 4, 2)
    np.testing.assert_allclose(t.distance(s).distance, 0.0, atol=1e-15)


# ---------------------------------------------------------------- wheel contact
@pytest.mark.parametrize("nosing", [0.0, 0.02])
def test_a_wheel_rests_on_a_tread_presses_a_riser_or_sits_on_a_nosing(nosing):
    R = 0.06
    t = Terrain.staircase(RISE, RUN, 3, nosing_radius=nosing)
    xs = 1.5
    # on the second tread
    d = t.distance((xs + 0.5 * RUN, RISE + R))
    assert d.distance == pytest.approx(R) and d.normal == pytest.approx((0, 1))
    # against the second riser, below its nosing
    d = t.distance((xs + RUN - R, RISE + 0.1))
    assert d.distance == pytest.approx(R) and d.normal == pytest.approx((-1, 0))
    assert d.vertex == -1
    # on the first nosing, in any direction of its outward wedge
    c = np.array(t.corners[0].centre)
    for a in np.radians([95.0, 135.0, 175.0]):
        u = np.array([math.cos(a), math.sin(a)])
        d = t.distance(c + (R + nosing) * u)
        assert d.distance == pytest.approx(R, abs=1e-14)
        np.testing.assert_allclose(d.normal, u, atol=1e-13)
        assert d.vertex == t.corners[0].index


def test_distance_and_height_agree_on_the_side_of_the_terrain():
    t = Terrain.staircase(RISE, RUN, 4, nosing_radius=0.01)
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.5, -0.3], [4.5, 0.9], (2000, 2))
    d = t.distance(pts).distance
    h = t.height(pts[:, 0])
    clear = np.abs(d) > 1e-9
    np.testing.assert_array_equal((d > 0)[clear], (pts[:, 1] > h)[clear])
    assert np.all(np.abs(d) <= np.abs(pts[:, 1] - h) + 1e-12)  # the vertical gap bounds it


# ---------------------------------------------------------------- description object
def test_frozen_hashable_replace_revalidates():
    t = Terrain.staircase(RISE, RUN, 2)
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.nosing_radius = 0.1  # type: ignore[misc]
    assert t == Terrain.staircase(RISE, RUN, 2) and hash(t) == hash(Terrain.staircase(RISE, RUN, 2))
    assert not t.polyline.flags.writeable
    r = dataclasses.replace(t, nosing_radius=0.01)
    assert r.corners[0].radius == 0.01
    with pytest.raises(InputError) as e:
        dataclasses.replace(t, nosing_radius=0.2)
    assert e.value.field == "nosing_radius"
    assert isinstance(t.corners[0], Corner)


def test_pickle_and_deepcopy_for_process_pools():
    t = Terrain.staircase(RISE, RUN, 3, nosing_radius=0.01, direction="down")
    for u in (pickle.loads(pickle.dumps(t)), copy.deepcopy(t)):
        assert u == t and dict(u.parameters) == dict(t.parameters)
        np.testing.assert_allclose(u.distance(t.surface()).distance, 0.0, atol=1e-15)


def test_to_dict_round_trip_and_climb_contract():
    t = Terrain.staircase(RISE, RUN, 3, nosing_radius=0.01)
    d = json.loads(json.dumps(t.to_dict()))
    assert d["polyline_m"] == t.polyline.tolist()
    assert d["parameters"]["rise_m"] == RISE and d["parameters"]["count"] == 3
    assert d["nosing_radius_m"] == 0.01
    assert [e["name"] for e in d["step_edges"]] == ["C1", "C2", "C3"]
    assert Terrain.from_dict(d) == t
    schema_path = Path(__file__).resolve().parents[2] / "shared/contracts/climb.schema.json"
    if not schema_path.exists():
        pytest.skip("shared contracts not available")
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(schema_path.read_text())
    sub = {"$defs": schema["$defs"], **schema["properties"]["terrain"]}
    jsonschema.validate(d, sub)


def test_csv_round_trip_in_mm_and_m(tmp_path):
    t = Terrain.staircase(RISE, RUN, 3)
    for unit in ("mm", "m"):
        f = tmp_path / f"stairs_{unit}.csv"
        t.to_csv(f, unit=unit)
        back = Terrain.from_csv(f)
        np.testing.assert_allclose(back.polyline, t.polyline, atol=1e-12)
        assert back.kind == "csv"
    f = tmp_path / "hand.csv"
    f.write_text("# a hand-written step\n\nx_mm, z_mm\n0,0\n1000,0\n1000,140\n\n1500,140\n")
    np.testing.assert_allclose(Terrain.from_csv(f, nosing_radius=0.01).polyline,
                               [(0, 0), (1, 0), (1, 0.14), (1.5, 0.14)])


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("", "header"),
        ("# only a comment\n", "header"),
        ("x,z\n0,0\n1,0\n", "header"),
        ("x_mm,z_m\n0,0\n1,0\n", "header"),
        ("x_mm,z_mm\n0,0\nabc,0\n", "x_mm"),
        ("x_mm,z_mm\n0,0\n1,nan\n", "z_mm"),
        ("x_mm,z_mm\n0,0\n1,2,3\n", "t.csv:3"),
        ("x_mm,z_mm\n0,0\n", "polyline"),
        ("x_mm,z_mm\n0,0\n1000,0\n900,100\n", "t.csv:4"),  # overhang, with its line
        ("x_mm,z_mm\n0,0\n0,0\n", "t.csv:3"),
    ],
)
def test_bad_csv_files_name_the_field(tmp_path, text, field):
    f = tmp_path / "t.csv"
    f.write_text(text)
    with pytest.raises(InputError) as e:
        Terrain.from_csv(f)
    assert e.value.field == field


def test_missing_csv_file(tmp_path):
    with pytest.raises(InputError) as e:
        Terrain.from_csv(tmp_path / "nope.csv")
    assert e.value.field == "path"


# ---------------------------------------------------------------- bad input
BAD_NUMBERS = [0.0, -0.1, float("nan"), float("inf"), -float("inf"), "abc", None, True]


@settings(max_examples=150, deadline=None)
@given(
    case=st.sampled_from([
        ("staircase", "rise"), ("staircase", "run"), ("staircase", "count"),
        ("staircase", "landing_before"), ("staircase", "landing_after"),
        ("staircase", "x_start"), ("staircase", "nosing_radius"), ("staircase", "direction"),
        ("single_step", "rise"), ("single_step", "x_step"), ("single_step", "landing_after"),
        ("ramp", "angle"), ("ramp", "rise"), ("ramp", "landing_before"),
        ("flat", "length"), ("flat", "z"),
    ]),
    bad=st.sampled_from(BAD_NUMBERS + [2.5, -3, 0, "up?", 4.0]),
)
def test_every_bad_parameter_is_an_input_error_naming_it(case, bad):
    ctor, name = case
    base = {"staircase": dict(rise=RISE, run=RUN, count=3), "single_step": dict(rise=RISE),
            "ramp": dict(angle=0.3, rise=0.2), "flat": {}}[ctor]
    kwargs = {**base, name: bad}
    try:
        t = getattr(Terrain, ctor)(**kwargs)
    except InputError as e:
        assert e.field == name
    else:  # some values are valid for some fields (x_start -3, landing 0, count 4.0 ...)
        assert np.isfinite(t.polyline).all()
        assert not isinstance(bad, str) and (bad is not None or name == "x_start")


def test_specific_bad_parameters():
    for kw, field in [
        (dict(count=0), "count"), (dict(count=2.5), "count"), (dict(rise=0.0), "rise"),
        (dict(run=-0.25), "run"), (dict(nosing_radius=0.2), "nosing_radius"),
        (dict(nosing_radius=-0.01), "nosing_radius"), (dict(direction="sideways"), "direction"),
        (dict(landing_before=-1.0), "landing_before"),
    ]:
        with pytest.raises(InputError) as e:
            Terrain.staircase(**{**dict(rise=RISE, run=RUN, count=3), **kw})
        assert e.value.field == field
    with pytest.raises(InputError) as e:
        Terrain.single_step(RISE, x_step=0.0)
    assert e.value.field == "x_step"
    for a in (0.0, math.pi / 2, -0.1, 2.0):
        with pytest.raises(InputError) as e:
            Terrain.ramp(a, 0.2)
        assert e.value.field == "angle"


@settings(max_examples=150, deadline=None)
@given(
    case=st.sampled_from([
        ("staircase", "rise"), ("staircase", "run"), ("staircase", "x_start"),
        ("staircase", "landing_before"), ("staircase", "landing_after"),
        ("ramp", "rise"), ("ramp", "x_start"), ("ramp", "landing_before"),
        ("ramp", "landing_after"), ("ramp", "angle"),
    ]),
    value=st.floats(1e6, 1e300) | st.floats(-1e300, -1e6),
)
def test_a_terrain_beyond_reach_is_an_input_error_naming_its_parameter(case, value):
    # every coordinate of a terrain lies within 1e6 m: a generated staircase or ramp that
    # would reach beyond names the parameter that sends it there, not a vertex of its own
    ctor, name = case
    base = {"staircase": dict(rise=RISE, run=RUN, count=4), "ramp": dict(angle=0.3, rise=0.2)}
    kwargs = {**base[ctor], name: value}
    if name == "angle":  # a slope this flat runs beyond reach before it climbs its rise
        kwargs = {**kwargs, "angle": 1e-9, "rise": 0.01 * min(abs(value), 1e7)}
    # a slope's length in X is its rise over the tangent of its angle: either is named
    names = {"rise", "angle"} if ctor == "ramp" and name in ("rise", "angle") else {name}
    try:
        t = getattr(Terrain, ctor)(**kwargs)
    except InputError as e:
        assert e.field in names, (kwargs, e)
        assert "beyond" in e.reason or "must be" in e.reason
    else:  # within reach after all (a negative value a landing or a start takes back)
        assert np.abs(t.polyline).max() <= 1e6


def test_the_staircase_just_within_reach_is_a_terrain():
    t = Terrain.staircase(1e6 / 4, RUN, 4)
    assert np.abs(t.polyline).max() == pytest.approx(1e6)
    with pytest.raises(InputError) as e:
        Terrain.staircase(1e6 / 4 * (1 + 1e-9), RUN, 4)
    assert e.value.field == "rise"


@settings(max_examples=100, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True),
                           st.floats(allow_nan=True, allow_infinity=True)), max_size=6),
)
def test_arbitrary_point_lists_are_terrains_or_input_errors(pts):
    try:
        t = Terrain.from_points(pts)
    except InputError as e:
        assert e.field.startswith("polyline")
        return
    p = t.polyline
    assert np.isfinite(p).all() and len(p) >= 2 and (np.diff(p[:, 0]) >= 0).all()
    d = t.distance(p).distance
    assert np.isfinite(d).all()
