"""Signed distance to a terrain profile: closed forms, brute force, and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from xxbot.errors import InputError
from xxbot.geometry import polyline as pl

STAIRS = [(0.0, 0.0), (1.0, 0.0), (1.0, 0.14), (1.25, 0.14), (1.25, 0.28), (3.0, 0.28)]


# ---------------------------------------------------------------- strategies
@st.composite
def profiles(draw, max_steps: int = 7):
    """Random x-monotone profiles mixing sloped segments and vertical risers (up or down)."""
    n = draw(st.integers(1, max_steps))
    x = draw(st.floats(-2.0, 2.0))
    z = draw(st.floats(-1.0, 1.0))
    pts = [(x, z)]
    last_vertical = False
    for _ in range(n):
        vertical = (not last_vertical) and draw(st.booleans())
        if vertical:
            dz = draw(st.floats(0.02, 0.6)) * draw(st.sampled_from([-1.0, 1.0]))
            pts.append((x, z + dz))
        else:
            dx = draw(st.floats(0.02, 1.0))
            dz = draw(st.floats(-0.6, 0.6))
            pts.append((x + dx, z + dz))
        x, z = pts[-1]
        last_vertical = vertical
    return np.array(pts)


@st.composite
def geometries(draw):
    p = draw(profiles())
    r = draw(st.sampled_from([0.0, 0.0, 0.005, 0.02, 0.05]))
    try:
        return pl.prepare(p, r)
    except InputError:
        assume(False)


def points_near(geom_bounds, draw):
    x0, x1, z0, z1 = geom_bounds
    return (draw(st.floats(x0 - 0.5, x1 + 0.5)), draw(st.floats(z0 - 0.5, z1 + 0.5)))


def bounds(g: pl.PolylineGeometry):
    p = g.vertices
    return p[0, 0], p[-1, 0], p[:, 1].min(), p[:, 1].max()


def _dense_surface(g: pl.PolylineGeometry) -> np.ndarray:
    """The surface with arcs finely sampled and long horizontal extensions at both ends."""
    s = pl.surface(g, arc_points=400)
    left = s[0] - (50.0, 0.0)
    right = s[-1] + (50.0, 0.0)
    return np.vstack([left, s, right])


def _brute_unsigned(poly: np.ndarray, p: np.ndarray) -> float:
    """Independent point-to-polyline distance: loop over segments, textbook projection."""
    best = math.inf
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        ab = b - a
        t = min(1.0, max(0.0, float(np.dot(p - a, ab) / np.dot(ab, ab))))
        best = min(best, float(np.linalg.norm(p - (a + t * ab))))
    return best


def _on_surface(g: pl.PolylineGeometry, s: float) -> np.ndarray:
    """Point at fraction ``s`` in [0, 1] of the sampled surface's length."""
    poly = pl.surface(g, arc_points=2000)
    seg = np.diff(poly, axis=0)
    L = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(L)])
    u = s * cum[-1]
    i = min(int(np.searchsorted(cum, u, side="right")) - 1, len(L) - 1)
    return poly[i] + (u - cum[i]) / L[i] * seg[i]


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize(
    ("p", "d", "q", "n"),
    [
        ((0.5, 0.3), 0.3, (0.5, 0.0), (0.0, 1.0)),  # above the bottom tread
        ((0.9, 0.07), 0.07, (0.9, 0.0), (0.0, 1.0)),  # nearer the tread than the riser
        ((0.95, 0.1), 0.05, (1.0, 0.1), (-1.0, 0.0)),  # in front of the riser
        ((1.1, 0.10), -0.04, (1.1, 0.14), (0.0, 1.0)),  # inside, under the first tread
        ((1.02, 0.1), -0.02, (1.0, 0.1), (-1.0, 0.0)),  # inside, just behind the riser
        ((-3.0, 0.2), 0.2, (-3.0, 0.0), (0.0, 1.0)),  # beyond the left end (extension)
        ((-3.0, -0.2), -0.2, (-3.0, 0.0), (0.0, 1.0)),
        ((5.0, 1.0), 0.72, (5.0, 0.28), (0.0, 1.0)),  # beyond the right end
        ((1.0, 0.05), 0.0, (1.0, 0.05), (-1.0, 0.0)),  # on the riser
    ],
)
def test_closed_form_cases_on_a_sharp_staircase(p, d, q, n):
    r = pl.signed_distance(pl.prepare(STAIRS), p)
    assert r.distance == pytest.approx(d, abs=1e-15)
    np.testing.assert_allclose(r.closest, q, atol=1e-15)
    np.testing.assert_allclose(r.normal, n, atol=1e-15)


def test_sharp_convex_corner_normal_is_along_point_minus_corner():
    g = pl.prepare(STAIRS)
    corner = np.array([1.0, 0.14])
    for a in np.radians([91.0, 120.0, 135.0, 170.0, 179.0]):
        u = np.array([math.cos(a), math.sin(a)])
        r = pl.signed_distance(g, corner + 0.07 * u)
        assert r.distance == pytest.approx(0.07, rel=1e-13)
        np.testing.assert_allclose(r.closest, corner, atol=1e-15)
        np.testing.assert_allclose(r.normal, u, atol=1e-13)
        assert r.vertex == 2
    # exactly on the corner: the bisector of the tread and riser normals
    r = pl.signed_distance(g, corner)
    assert r.distance == 0.0
    np.testing.assert_allclose(r.normal, [-math.sqrt(0.5), math.sqrt(0.5)], atol=1e-15)


def test_concave_corner_inside_region_and_outside_bisector():
    g = pl.prepare(STAIRS)
    # outside, on the bisector of the riser bottom: equidistant to tread and riser
    r = pl.signed_distance(g, (0.95, 0.05))
    assert r.distance == pytest.approx(0.05, abs=1e-15)
    # inside, in the wedge below the riser bottom: the corner itself is closest
    r = pl.signed_distance(g, (1.03, -0.04))
    assert r.distance == pytest.approx(-0.05, abs=1e-15)
    np.testing.assert_allclose(r.closest, (1.0, 0.0), atol=1e-15)
    np.testing.assert_allclose(r.normal, (-0.6, 0.8), atol=1e-15)
    assert r.vertex == 1
    r = pl.signed_distance(g, (0.97, -0.04))
    assert r.distance == pytest.approx(-0.04, abs=1e-15)  # under the bottom tread
    r = pl.signed_distance(g, (1.03, 0.02))
    assert r.distance == pytest.approx(-0.03, abs=1e-15)  # behind the riser


def test_rounded_nosing_is_the_distance_to_the_arc():
    rad = 0.02
    g = pl.prepare(STAIRS, rad)
    centre = np.array([1.0 + rad, 0.14 - rad])
    np.testing.assert_allclose(g.arc_c[0], centre, atol=1e-15)
    np.testing.assert_allclose(g.arc_t1[0], (1.0, 0.14 - rad), atol=1e-15)
    np.testing.assert_allclose(g.arc_t2[0], (1.0 + rad, 0.14), atol=1e-15)
    for a in np.radians([90.0, 100.0, 135.0, 160.0, 180.0]):
        u = np.array([math.cos(a), math.sin(a)])
        for rho in (1e-3, 0.01, 0.05, 0.1):
            r = pl.signed_distance(g, centre + rho * u)
            assert r.distance == pytest.approx(rho - rad, abs=1e-14)
            np.testing.assert_allclose(r.normal, u, atol=1e-12)
            np.testing.assert_allclose(r.closest, centre + rad * u, atol=1e-14)
            if 90.0 < math.degrees(a) < 180.0:  # at the ends the tread / riser tie with the arc
                assert r.vertex == 2


def test_rounding_of_a_general_angle_is_tangent_to_both_segments():
    p = [(0.0, 0.0), (1.0, 0.0), (2.0, 0.6), (3.0, 0.8), (4.0, 0.8)]
    rad = 0.15
    g = pl.prepare(p, rad)
    assert list(g.arc_vertex) == [2, 3]  # two convex bends; the ramp's foot is concave
    for c, t1, t2, v in zip(g.arc_c, g.arc_t1, g.arc_t2, g.arc_vertex, strict=True):
        for a, b, t in ((p[v - 1], p[v], t1), (p[v], p[v + 1], t2)):
            a, b = np.array(a), np.array(b)
            u = (b - a) / np.linalg.norm(b - a)
            # centre at distance rad from the segment's line, foot of the perpendicular = t
            np.testing.assert_allclose(a + np.dot(c - a, u) * u, t, atol=1e-14)
            assert np.linalg.norm(c - t) == pytest.approx(rad, rel=1e-13)
        assert pl.signed_distance(g, c).distance == pytest.approx(-rad, rel=1e-12)


def test_shapes_broadcast_over_leading_dimensions():
    g = pl.prepare(STAIRS, 0.01)
    pts = np.random.default_rng(1).uniform(-1, 4, size=(3, 4, 2))
    r = pl.signed_distance(g, pts)
    assert r.distance.shape == (3, 4)
    assert r.closest.shape == r.normal.shape == (3, 4, 2)
    flat = pl.signed_distance(g, pts.reshape(-1, 2))
    np.testing.assert_array_equal(r.distance.ravel(), flat.distance)
    one = pl.signed_distance(g, pts[1, 2])
    assert one.distance.shape == ()
    assert float(one.distance) == flat.distance[6]


def test_height_and_riser_convention():
    g = pl.prepare(STAIRS)
    np.testing.assert_allclose(pl.height(g, [-5.0, 0.5, 1.0, 1.1, 1.25, 2.0, 9.0]),
                               [0.0, 0.0, 0.14, 0.14, 0.28, 0.28, 0.28])
    down = pl.prepare([(0.0, 0.3), (1.0, 0.3), (1.0, 0.0), (2.0, 0.0)])
    assert pl.height(down, 1.0) == 0.3  # top of the riser, from either side
    ramp = pl.prepare([(0.0, 0.0), (1.0, 0.0), (3.0, 1.0)])
    assert pl.height(ramp, 2.0) == pytest.approx(0.5)
    rounded = pl.prepare(STAIRS, 0.02)
    x = 1.0 + 0.02 - 0.02 * math.cos(math.radians(30))
    assert pl.height(rounded, x) == pytest.approx(0.12 + 0.02 * math.sin(math.radians(30)))


def test_bad_query_points_are_input_errors():
    g = pl.prepare(STAIRS)
    for bad in ([1.0, float("nan")], [[0, 0], [np.inf, 1]], [1.0, 2.0, 3.0], "ab", 3.0):
        with pytest.raises(InputError) as e:
            pl.signed_distance(g, bad)
        assert e.value.field == "points"
    # far but finite points are not bad input (a diverged solver must get a distance back)
    r = pl.signed_distance(g, [[0.8, -6.7e6], [1e200, 1e200]])
    np.testing.assert_allclose(r.distance, [-6.7e6, 1e200 - 0.28])
    with pytest.raises(InputError) as e:
        pl.height(g, [0.0, float("nan")])
    assert e.value.field == "x"


# ---------------------------------------------------------------- properties
@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_matches_a_brute_force_distance(data):
    g = data.draw(geometries())
    poly = _dense_surface(g)
    for _ in range(4):
        p = np.array(points_near(bounds(g), data.draw))
        r = pl.signed_distance(g, p)
        ref = _brute_unsigned(poly, p)
        # arcs sampled at 400 points: chord error r (1 - cos(dtheta/2)) < 1e-6 m
        assert abs(abs(float(r.distance)) - ref) < 2e-6
        if abs(ref) > 1e-5:  # sign: above or below the (independently interpolated) surface
            zs = np.interp(p[0], poly[:, 0], poly[:, 1])
            top = poly[np.abs(poly[:, 0] - p[0]) < 1e-12, 1]
            if top.size == 0:
                assert (float(r.distance) > 0) == (p[1] > zs)


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_skipping_far_pieces_gives_the_full_search_bit_for_bit(data):
    """The pieces skipped by their bounding boxes change nothing: the same distances, closest
    points, normals, segments and vertices as a search that measures every piece (boxes
    covering the plane skip none), for points in a chain (each bounded by the nearest piece of
    the one before), near the profile, on its vertices and far from it."""
    g = data.draw(geometries())
    pts = [points_near(bounds(g), data.draw) for _ in range(6)]
    p0, p1 = np.array(pts[0]), np.array(pts[1])
    chain = p0 + np.linspace(0.0, 1.0, 25)[:, None] * (p1 - p0)
    # the vertices themselves: two pieces equally near, the first of them named
    far = np.array([[1e3, -1e3], [-40.0, 25.0], [1e200, 0.0]])
    P = np.concatenate([np.array(pts), chain, g.vertices, far])
    P = np.ascontiguousarray(P).view(np.complex128)[:, 0]
    everywhere = np.tile([-np.inf, np.inf, -np.inf, np.inf], (len(g.seg_box), 1))
    args = (g.z_a, g.z_u, g.z_uconj, g.seg_len, g.z_pn, g.seg_index, g.z_vertex, g.z_c,
            g.z_bisconj, g.arc_cos_half, g.arc_r, g.arc_vertex, pl.NORMAL_EPS)
    pruned = pl._signed_distance(P, *args, g.seg_box, True)
    full = pl._signed_distance(P, *args, everywhere, True)
    for a, b in zip(pruned, full, strict=True):
        assert a.tobytes() == b.tobytes()


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_the_audit_s_sample_distances_are_the_terrain_s_bit_for_bit(data):
    """The statics audit's one compiled call for the wheel centres and the spans' samples
    (``audit_kernels.sample_distances``) gives the profile's own distances of those points bit
    for bit, rounded nosings included; a point that is not finite is left to the terrain's own
    query (which names it)."""
    from xxbot.statics import audit_kernels as ak

    g = data.draw(geometries())
    pts = np.array([points_near(bounds(g), data.draw) for _ in range(9)])
    centers, starts, ends = pts[:3], pts[3:6], pts[6:]
    dist, finite = ak.sample_distances(centers, starts, ends, 65, *g.distance_tables)
    samples = ak.span_samples(starts, ends, 65)
    expected = pl.signed_distance_values(g, np.concatenate((centers, samples)))
    assert finite and dist.tobytes() == expected.tobytes()
    ends[1, 0] = np.nan
    assert not ak.sample_distances(centers, starts, ends, 65, *g.distance_tables)[1]


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_the_audit_s_sample_depth_is_the_full_samples_penetration(data):
    """The audit's compiled depth of the spans' samples (``audit_kernels.sample_depth``, a
    span clear of the terrain measured at its first sample only) gives the wheel centres'
    distances and the penetration of the full samples (``sample_distances``, then
    ``penetration``) bit for bit: for spans crossing the profile, lying on it (from vertex to
    vertex), clear above it or below it, rounded nosings included."""
    from xxbot.statics import audit_kernels as ak

    g = data.draw(geometries())
    pts = np.array([points_near(bounds(g), data.draw) for _ in range(12)])
    v = g.vertices
    i = data.draw(st.integers(0, len(v) - 2))
    lift = data.draw(st.sampled_from([0.0, 1e-12, -1e-12, 0.3, -0.3]))
    on = np.array([v[i], v[i + 1]]) + (0.0, lift)
    centers = pts[:4]
    starts = np.concatenate((pts[4:8], on[:1], pts[8:9] + (0.0, 2.0)))
    ends = np.concatenate((pts[8:12], on[1:], pts[9:10] + (0.0, 2.0)))
    dist, finite = ak.sample_distances(centers, starts, ends, 65, *g.distance_tables)
    center_dist, depth, finite_too = ak.sample_depth(centers, starts, ends, 65,
                                                     *g.distance_tables)
    assert finite and finite_too and center_dist.tobytes() == dist[:4].tobytes()
    samples_depth = float(np.max(-dist[4:]))
    assert (np.float64(depth).tobytes() == np.float64(samples_depth).tobytes()
            if samples_depth > 0.0 else depth <= 0.0)
    radii = np.array([data.draw(st.floats(0.0, 0.2)) for _ in range(4)])
    deepest = data.draw(st.floats(0.0, 0.01))
    assert (np.float64(ak._penetration(radii, center_dist, depth, deepest)).tobytes()
            == np.float64(ak.penetration(radii, dist, deepest)).tobytes())
    ends[1, 0] = np.nan
    assert not ak.sample_depth(centers, starts, ends, 65, *g.distance_tables)[2]


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_distance_values_are_the_full_query_s_distances_bit_for_bit(data):
    """``signed_distance_values`` (the distances alone, what the statics audit samples) gives
    the distances of the full query bit for bit, rounded nosings included, for points near the
    profile, on its vertices and far from it, in the points' own shape."""
    g = data.draw(geometries())
    pts = [points_near(bounds(g), data.draw) for _ in range(6)]
    far = np.array([[1e3, -1e3], [-40.0, 25.0], [1e200, 0.0]])
    P = np.concatenate([np.array(pts), g.vertices, far]).reshape(-1, 1, 2)
    values = pl.signed_distance_values(g, P)
    assert values.shape == P.shape[:-1]
    assert values.tobytes() == pl.signed_distance(g, P).distance.tobytes()


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_invariants_lipschitz_closest_normal(data):
    g = data.draw(geometries())
    pts = np.array([points_near(bounds(g), data.draw) for _ in range(6)])
    r = pl.signed_distance(g, pts)
    # normal is a unit vector
    np.testing.assert_allclose(np.hypot(r.normal[:, 0], r.normal[:, 1]), 1.0, atol=1e-12)
    # |p - closest| = |d| and p = closest + d * normal
    np.testing.assert_allclose(np.linalg.norm(pts - r.closest, axis=1), np.abs(r.distance),
                               atol=1e-12)
    np.testing.assert_allclose(r.closest + r.distance[:, None] * r.normal, pts, atol=1e-12)
    # the closest point lies on the terrain
    on = pl.signed_distance(g, r.closest)
    np.testing.assert_allclose(on.distance, 0.0, atol=1e-12)
    # 1-Lipschitz between every pair
    dd = np.abs(r.distance[:, None] - r.distance[None, :])
    dp = np.linalg.norm(pts[:, None] - pts[None, :], axis=2)
    assert (dd <= dp + 1e-12).all()
    # walking from p towards its closest point lowers |d| linearly (q stays the closest point)
    mid = pts - 0.5 * r.distance[:, None] * r.normal
    np.testing.assert_allclose(pl.signed_distance(g, mid).distance, 0.5 * r.distance,
                               atol=1e-12)


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_gradient_is_the_normal_by_finite_differences(data):
    g = data.draw(geometries())
    p = np.array(points_near(bounds(g), data.draw))
    h = 1e-6
    r = pl.signed_distance(g, p)
    assume(abs(float(r.distance)) > 1e-4)
    stencil = p + h * np.array([[1, 0], [-1, 0], [0, 1], [0, -1]])
    s = pl.signed_distance(g, stencil)
    # skip points on the medial axis, where the closest feature changes within the stencil
    assume(np.all(s.segment == r.segment) and np.all(s.vertex == r.vertex))
    grad = np.array([s.distance[0] - s.distance[1], s.distance[2] - s.distance[3]]) / (2 * h)
    np.testing.assert_allclose(grad, r.gradient, atol=1e-6)


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_points_on_the_terrain_have_zero_distance(data):
    g = data.draw(geometries())
    for _ in range(4):
        s = data.draw(st.floats(0.0, 1.0))
        q = _on_surface(g, s)
        r = pl.signed_distance(g, q)
        # a chord of the sampled arcs (2000 points, turn < pi) is within its sagitta of the arc
        tol = 1e-12 + (g.arc_r.max() * (1 - math.cos(0.5 * math.pi / 1999)) if g.arc_r.size
                       else 0.0)
        assert abs(float(r.distance)) < tol
    for v in g.vertices:
        if not any(np.allclose(v, g.vertices[i]) for i in g.arc_vertex):
            assert pl.signed_distance(g, v).distance == 0.0


@settings(max_examples=100, deadline=None)
@given(p=profiles())
def test_vertices_of_the_polyline_and_corner_classification(p):
    g = pl.prepare(p)
    turn = pl.turn_angles(p)
    assert np.all(np.abs(turn) < math.pi)
    for i in g.convex:  # convex: the profile turns clockwise (right, towards the solid)
        assert turn[i] < 0
    for i in g.concave:
        assert turn[i] > 0
    d = pl.signed_distance(g, p)
    np.testing.assert_array_equal(d.distance, 0.0)


@settings(max_examples=100, deadline=None)
@given(p=profiles(), i=st.integers(0, 100), kind=st.sampled_from(["nan", "inf", "overhang",
                                                                    "dup", "fold", "short"]))
def test_every_bad_profile_is_an_input_error_naming_the_point(p, i, kind):
    p = p.copy()
    i = i % len(p)
    if kind == "nan":
        p[i, i % 2] = np.nan
    elif kind == "inf":
        p[i, 1] = -np.inf
    elif kind == "overhang":
        p = np.vstack([p, p[-1] + (-0.01, 0.1)])
    elif kind == "dup":
        p = np.insert(p, i, p[i], axis=0)
    elif kind == "fold":
        p = np.vstack([p, p[-1] + (0.1, 0.0), p[-1] + (0.1, 0.3), p[-1] + (0.1, 0.1)])
    else:
        p = p[:1]
    with pytest.raises(InputError) as e:
        pl.prepare(p)
    assert e.value.field.startswith("polyline")


def test_bad_profile_shapes_and_radii():
    for bad in ([1, 2, 3], [[1, 2, 3], [4, 5, 6]], [["a", "b"], ["c", "d"]], None, [[0, 0]]):
        with pytest.raises(InputError) as e:
            pl.prepare(bad)
        assert e.value.field == "polyline"
    for r in (-0.01, float("nan"), float("inf"), "x"):
        with pytest.raises(InputError) as e:
            pl.prepare(STAIRS, r)
        assert e.value.field == "nosing_radius"
    with pytest.raises(InputError, match="too large") as e:
        pl.prepare(STAIRS, 0.14)  # would use up the whole 140 mm riser
    assert e.value.field == "nosing_radius"
