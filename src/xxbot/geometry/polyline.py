"""Signed distance from points to an x-monotone terrain profile (numpy, one compiled kernel).

The profile is a polyline ``P_0 .. P_{n-1}`` in the X-Z plane with X non-decreasing (vertical
segments allowed, overhangs not), extended beyond its ends by two horizontal half-lines
(``z = z_0`` for ``x < x_0`` and ``z = z_{n-1}`` for ``x > x_{n-1}``), so that it splits the
plane into the *solid* below and the free space above. Convex corners (step edges, nosings) may
be rounded with a radius ``r``: the corner vertex is replaced by a circular arc tangent to both
adjacent segments (the track then wraps a circle of radius ``r`` centred at the arc's centre).

Conventions
-----------
* Traversal is from the left end to the right end (increasing X); the solid is on the right of
  the direction of travel, the outward unit normal of a segment with unit direction ``u`` is
  ``n = (-u_z, u_x)`` (a tread's normal is ``(0, 1)``, the normal of a riser going up is
  ``(-1, 0)``).
* The signed turn angle at a vertex is ``atan2(d_in x d_out, d_in . d_out)``; a corner is
  *convex* (a step edge) when it turns clockwise (angle < 0) and *concave* (a riser bottom)
  when it turns counter-clockwise.
* The signed distance ``phi(p)`` is positive above the terrain (outside the solid), negative
  inside, zero on it. Where it is differentiable, ``grad phi = n(p)``, the outward unit normal:
  ``(p - q) / |p - q|`` outside and ``(q - p) / |p - q|`` inside, with ``q`` the closest point.
  At a sharp convex corner the normal is therefore along ``p - corner``. On the terrain itself
  (``phi == 0``) the normal returned is the surface normal, or at a sharp vertex the angle
  bisector of the two adjacent normals (the 2-D angle-weighted pseudonormal).
* The sign of the distance is decided with that pseudonormal, which is exact for the closest
  feature (Baerentzen & Aanaes, "Signed distance computation using the angle weighted
  pseudonormal", IEEE TVCG 2005).

A wheel of radius ``R`` centred at ``c`` touches the terrain exactly when ``phi(c) == R``,
whether it rests on a tread, presses a riser or sits on a (possibly rounded) nosing; the contact
force on the wheel is along ``n(c)`` (frictionless contact, thin track, paper Section 3.1).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from xxbot.errors import InputError

#: Turn angles smaller than this [rad] are not corners (collinear points).
CORNER_ANGLE_TOL = 1e-9
#: Below this distance [m] the normal is taken from the surface, not from ``p - q``.
NORMAL_EPS = 1e-12
#: A coordinate beyond which the squared distances could overflow [m]: such points (a diverged
#: solver's) are measured with ``hypot`` instead.
FAR_POINT = 1e150
#: Largest profile coordinate accepted [m] (keeps every square and difference far from
#: overflow; query points may be anywhere finite).
COORD_LIMIT = 1e6


def validate_profile(points: Any, field: str = "polyline") -> np.ndarray:
    """Check a terrain profile and return it as a float array of shape ``(n, 2)``.

    Parameters
    ----------
    points
        ``(n, 2)`` array-like of ``(x, z)`` vertices [m].
    field
        Field name used in the error.

    Returns
    -------
    numpy.ndarray
        A new ``(n, 2)`` float array.

    Raises
    ------
    InputError
        Not an ``(n, 2)`` array of numbers, fewer than 2 points, NaN/inf or a coordinate beyond
        :data:`COORD_LIMIT`, X decreasing (an
        overhang), two consecutive equal points, or a vertical run folding back on itself.
        The field is ``field`` or ``field[i]`` for the offending point.
    """
    try:
        p = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, "must be a list of [x, z] points (numbers)") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(field, f"must have shape (n, 2) ([x, z] points), got {p.shape}")
    if p.shape[0] < 2:
        raise InputError(field, f"needs at least 2 points, got {p.shape[0]}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{field}[{i}]", f"must be finite, got {p[i].tolist()}")
    bad = (np.abs(p) > COORD_LIMIT).any(axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"{field}[{i}]",
                         f"coordinates beyond {COORD_LIMIT:g} m are not a terrain: {p[i].tolist()}")
    dx = np.diff(p[:, 0])
    dz = np.diff(p[:, 1])
    if (dx < 0).any():
        i = int(np.argmax(dx < 0)) + 1
        raise InputError(
            f"{field}[{i}]",
            f"X decreases from {p[i - 1, 0]:g} to {p[i, 0]:g} m (an overhang); the profile "
            "must be Z = f(X) with X non-decreasing (vertical risers allowed)",
        )
    same = (dx == 0) & (dz == 0)
    if same.any():
        i = int(np.argmax(same)) + 1
        raise InputError(f"{field}[{i}]", f"repeats the previous point {p[i].tolist()}")
    vert = dx == 0
    fold = vert[:-1] & vert[1:] & (np.sign(dz[:-1]) != np.sign(dz[1:]))
    if fold.any():
        i = int(np.argmax(fold)) + 1
        raise InputError(
            f"{field}[{i}]",
            "the vertical run folds back on itself (goes up and down at the same X)",
        )
    return p


def turn_angles(points: np.ndarray) -> np.ndarray:
    """Signed turn angle at each vertex [rad], the ends measured against the horizontal rays.

    Negative (clockwise) at convex corners, positive at concave ones; ``(n,)``.
    """
    d = _directions(points)
    d_in, d_out = d[:-1], d[1:]
    cross = d_in[:, 0] * d_out[:, 1] - d_in[:, 1] * d_out[:, 0]
    dot = (d_in * d_out).sum(axis=1)
    return np.arctan2(cross, dot)


def _directions(p: np.ndarray) -> np.ndarray:
    """Unit traversal directions: left ray, the n-1 segments, right ray; ``(n+1, 2)``."""
    seg = np.diff(p, axis=0)
    seg = seg / np.hypot(seg[:, 0], seg[:, 1])[:, None]
    ray = np.array([[1.0, 0.0]])
    return np.concatenate([ray, seg, ray])


def _c(v: np.ndarray) -> np.ndarray:
    """``(n, 2)`` real -> ``(n,)`` complex ``x + i z``."""
    return v[:, 0] + 1j * v[:, 1]


def _left_normal(u: np.ndarray) -> np.ndarray:
    return np.stack([-u[..., 1], u[..., 0]], axis=-1)


@dataclass(frozen=True, eq=False)
class PolylineGeometry:
    """A validated profile prepared for fast distance queries (build with :func:`prepare`).

    Features: ``k`` straight pieces (the left ray, the polyline segments trimmed by any rounding,
    the right ray) and ``a`` arcs (rounded convex corners). Arrays are read-only.

    Attributes
    ----------
    vertices
        ``(n, 2)`` the polyline [m].
    turn
        ``(n,)`` signed turn angle at each vertex [rad] (negative = convex).
    radius
        ``(n,)`` rounding radius at each vertex [m] (0 where sharp or concave).
    seg_a, seg_u, seg_len, seg_n
        Start point, unit direction, length (``inf`` for the rays) and outward normal of each
        straight piece; the left ray starts at ``P_0`` and points to ``-X``.
    seg_pn0, seg_pn1
        Outward pseudonormal at the start / end of each piece (the surface normal where the end
        is a tangent point of an arc, the bisector of the adjacent normals at a sharp vertex).
    seg_index
        Polyline segment index of each piece (``-1`` left ray, ``n-1`` right ray).
    seg_v0, seg_v1
        Vertex index at the start / end of each piece if that end is a sharp corner, else -1.
    arc_c, arc_r, arc_n1, arc_n2, arc_vertex, arc_t1, arc_t2
        Centre, radius, outward normals at the start and end of the arc, vertex index, and the
        two tangent points of each arc.
    z_a, z_u, z_uconj, z_pn, z_vertex, z_c, z_bisconj
        The same as complex numbers ``x + i z`` for :func:`signed_distance`; ``z_pn[:, 0:3]``
        are the pseudonormals at the start, interior and end of each piece, ``z_vertex`` the
        matching corner vertex index (-1 in the interior), ``z_bisconj`` the conjugate of the
        unit bisector of each arc's normals.
    arc_cos_half
        Cosine of half of each arc's angle.
    seg_box
        ``(k, 4)`` the bounding box ``x_lo, x_hi, z_lo, z_hi`` of each straight piece (the rays
        unbounded along their direction), padded by ``1e-9 (1 + max |vertex coordinate|)``:
        :func:`signed_distance` skips a piece whose box is farther than a piece already
        measured.
    """

    vertices: np.ndarray
    turn: np.ndarray
    radius: np.ndarray
    seg_a: np.ndarray
    seg_u: np.ndarray
    seg_len: np.ndarray
    seg_n: np.ndarray
    seg_pn0: np.ndarray
    seg_pn1: np.ndarray
    seg_index: np.ndarray
    seg_v0: np.ndarray
    seg_v1: np.ndarray
    arc_c: np.ndarray
    arc_r: np.ndarray
    arc_n1: np.ndarray
    arc_n2: np.ndarray
    arc_vertex: np.ndarray
    arc_t1: np.ndarray
    arc_t2: np.ndarray
    z_a: np.ndarray
    z_u: np.ndarray
    z_uconj: np.ndarray
    z_pn: np.ndarray
    z_vertex: np.ndarray
    z_c: np.ndarray
    z_bisconj: np.ndarray
    arc_cos_half: np.ndarray
    seg_box: np.ndarray

    @functools.cached_property
    def distance_tables(self) -> tuple:
        """What the compiled distance query takes besides the points (:func:`distances_xy`,
        ``distances_xy(points, *geom.distance_tables)`` in compiled code)."""
        return (self.z_a, self.z_u, self.z_uconj, self.seg_len, self.z_pn, self.seg_index,
                self.z_vertex, self.z_c, self.z_bisconj, self.arc_cos_half, self.arc_r,
                self.arc_vertex, NORMAL_EPS, self.seg_box)

    @property
    def convex(self) -> np.ndarray:
        """Indices of the convex corners (step edges), in polyline order."""
        return np.flatnonzero(self.turn < -CORNER_ANGLE_TOL)

    @property
    def concave(self) -> np.ndarray:
        """Indices of the concave corners (riser bottoms), in polyline order."""
        return np.flatnonzero(self.turn > CORNER_ANGLE_TOL)


def prepare(points: Any, corner_radius: float = 0.0, *, field: str = "polyline",
            radius_field: str = "nosing_radius") -> PolylineGeometry:
    """Validate a profile and precompute the features for :func:`signed_distance`.

    Parameters
    ----------
    points
        ``(n, 2)`` profile vertices [m] (see :func:`validate_profile`).
    corner_radius
        Radius [m] of the arc replacing every convex corner (0: sharp corners). Concave corners
        stay sharp.
    field, radius_field
        Field names used in errors.

    Raises
    ------
    InputError
        Bad profile, or a radius that is negative, non-finite, or so large that the roundings
        would use up a whole segment.
    """
    p = validate_profile(points, field)
    try:
        r = float(corner_radius)
    except (TypeError, ValueError):
        raise InputError(radius_field, f"must be a number, got {corner_radius!r}") from None
    if not math.isfinite(r) or r < 0:
        raise InputError(radius_field, f"must be finite and >= 0, got {corner_radius!r}")
    n = p.shape[0]
    d = _directions(p)  # (n+1, 2): d[j] is the piece before vertex j, d[j+1] after it
    nrm = _left_normal(d)
    turn = turn_angles(p)
    convex = turn < -CORNER_ANGLE_TOL
    corner = np.abs(turn) > CORNER_ANGLE_TOL
    radius = np.where(convex, r, 0.0)
    tlen = radius * np.tan(0.5 * np.abs(turn))  # tangent length of each rounding
    seglen = np.hypot(*np.diff(p, axis=0).T)
    used = tlen[:-1] + tlen[1:]
    too_big = used >= seglen * (1.0 - 1e-9)
    if r > 0 and too_big.any():
        i = int(np.argmax(too_big))
        raise InputError(
            radius_field,
            f"{r:g} m is too large: the roundings of the corners at points {i} and {i + 1} "
            f"need {used[i]:.6g} m of a {seglen[i]:.6g} m segment (the radius must leave a "
            "straight part on every segment)",
        )
    pn = nrm[:-1] + nrm[1:]
    pn /= np.hypot(pn[:, 0], pn[:, 1])[:, None]  # vertex pseudonormals (n, 2)
    rounded = radius > 0

    # straight pieces: left ray, n-1 segments, right ray
    k = n + 1
    a = np.empty((k, 2))
    u = np.empty((k, 2))
    ln = np.empty(k)
    a[0], u[0], ln[0] = p[0] - tlen[0] * d[0], (-1.0, 0.0), np.inf
    a[1:n] = p[:-1] + tlen[:-1, None] * d[1:n]
    u[1:n] = d[1:n]
    ln[1:n] = seglen - used
    a[n], u[n], ln[n] = p[-1] + tlen[-1] * d[n], (1.0, 0.0), np.inf
    seg_n = nrm.copy()
    # pseudonormal at each piece's start / end (in traversal order: start = left end)
    pn0 = np.empty((k, 2))
    pn1 = np.empty((k, 2))
    pn0[1:] = np.where(rounded[:, None], seg_n[1:], pn)  # start of piece j+1 is vertex j
    pn1[:-1] = np.where(rounded[:, None], seg_n[:-1], pn)  # end of piece j is vertex j
    # the left ray runs to -X: its "start" (t = 0) is P_0, its far end is never reached
    pn0[0] = np.where(rounded[0], seg_n[0], pn[0])
    pn1[0] = seg_n[0]
    pn1[n] = seg_n[n]
    vidx = np.where(corner & ~rounded, np.arange(n), -1)
    v0 = np.full(k, -1)
    v1 = np.full(k, -1)
    v0[1:] = vidx
    v1[:-1] = vidx
    v0[0] = vidx[0]
    v1[0] = -1
    seg_index = np.arange(-1, n)

    ai = np.flatnonzero(rounded)
    t1 = p[ai] - tlen[ai, None] * d[ai]
    t2 = p[ai] + tlen[ai, None] * d[ai + 1]
    arc_c = t1 - radius[ai, None] * nrm[ai]
    finite = np.isfinite(ln)
    b = np.where(finite[:, None], a + np.where(finite, ln, 0.0)[:, None] * u,
                 np.where(u > 0, np.inf, np.where(u < 0, -np.inf, a)))
    # padded far beyond the round-off of the pieces' ends (the distance of a point on a
    # vertex to the piece ending there may be exactly 0 where its box says 1e-17)
    pad = 1e-9 * (1.0 + float(np.abs(p).max()))
    seg_box = np.stack([np.minimum(a[:, 0], b[:, 0]) - pad, np.maximum(a[:, 0], b[:, 0]) + pad,
                        np.minimum(a[:, 1], b[:, 1]) - pad, np.maximum(a[:, 1], b[:, 1]) + pad],
                       axis=1)
    geom = PolylineGeometry(
        vertices=p, turn=turn, radius=radius, seg_a=a, seg_u=u, seg_len=ln, seg_n=seg_n,
        seg_pn0=pn0, seg_pn1=pn1, seg_index=seg_index, seg_v0=v0, seg_v1=v1,
        arc_c=arc_c, arc_r=radius[ai], arc_n1=nrm[ai], arc_n2=nrm[ai + 1], arc_vertex=ai,
        arc_t1=t1, arc_t2=t2, z_a=_c(a), z_u=_c(u), z_uconj=_c(u).conj(),
        z_pn=np.stack([_c(pn0), _c(seg_n), _c(pn1)], axis=1),
        z_vertex=np.stack([v0, np.full(k, -1), v1], axis=1),
        z_c=_c(arc_c), z_bisconj=_c(pn[ai]).conj(), arc_cos_half=np.cos(0.5 * np.abs(turn[ai])),
        seg_box=np.ascontiguousarray(seg_box),
    )
    for f in geom.__dataclass_fields__:
        getattr(geom, f).flags.writeable = False
    return geom


@dataclass(frozen=True, eq=False)
class PolylineDistance:
    """Result of :func:`signed_distance` for points of shape ``(..., 2)``.

    Attributes
    ----------
    distance
        ``(...)`` signed distance [m], positive above the terrain (outside the solid).
    closest
        ``(..., 2)`` closest point on the terrain surface [m].
    normal
        ``(..., 2)`` outward unit normal: the gradient of ``distance`` with respect to the
        point where it is differentiable (see the module docstring).
    segment
        ``(...)`` polyline segment index of the closest feature (``-1``: the left extension,
        ``n-1``: the right one); for a corner, one of its two segments.
    vertex
        ``(...)`` index of the corner vertex whose sharp point or rounding arc holds the closest
        point, else -1 (closest point on a flat part).
    """

    distance: np.ndarray
    closest: np.ndarray
    normal: np.ndarray
    segment: np.ndarray
    vertex: np.ndarray

    @property
    def gradient(self) -> np.ndarray:
        """Gradient of the signed distance with respect to the point (= :attr:`normal`)."""
        return self.normal

    def to_dict(self) -> dict[str, Any]:
        """Plain lists, SI units."""
        return {
            "distance_m": self.distance.tolist(),
            "closest_m": self.closest.tolist(),
            "normal": self.normal.tolist(),
            "segment": self.segment.tolist(),
            "vertex": self.vertex.tolist(),
        }


def as_points(points: Any, field: str = "points") -> np.ndarray:
    """``points`` as a float array of shape ``(..., 2)``, finite, else :class:`InputError`."""
    try:
        q = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, "must be [x, z] points (numbers)") from None
    if q.ndim == 0 or q.shape[-1] != 2:
        raise InputError(field, f"must have shape (..., 2), got {q.shape}")
    if not np.isfinite(q).all():  # any finite point has a distance (a diverged solver's too)
        raise InputError(field, "must be finite (NaN or inf found)")
    return q


def signed_distance(geom: PolylineGeometry, points: Any) -> PolylineDistance:
    """Signed distance, closest point and outward normal of points to a prepared profile.

    Parameters
    ----------
    geom
        From :func:`prepare`.
    points
        ``(..., 2)`` points [m].

    Returns
    -------
    PolylineDistance

    Notes
    -----
    For each straight piece ``a + t u`` (``0 <= t <= L``) the closest point is at
    ``t = clip((p - a) . u, 0, L)``; for each arc of centre ``c`` and radius ``r`` it is
    ``c + r (p - c)/|p - c|`` when that direction lies within the arc's angular range (else an
    end of the arc, which is also an end of the adjacent straight piece). The smallest over all
    features wins; the sign is that of ``(p - q) . m`` with ``m`` the feature's pseudonormal at
    ``q`` (``|p - c| - r`` for an arc). Cost: O(points x features), compiled
    (:func:`_signed_distance`; points as complex numbers ``x + i z``); a piece whose bounding
    box lies farther than the piece nearest to the point before is not measured (the same
    answer, bit for bit: such a piece can be neither the nearest nor tie with it).
    """
    q = as_points(points)
    shape = q.shape[:-1]
    P = np.ascontiguousarray(q.reshape(-1, 2)).view(np.complex128)[:, 0]  # x + i z
    dist, closest, normal, segment, vertex = _signed_distance(
        P, geom.z_a, geom.z_u, geom.z_uconj, geom.seg_len, geom.z_pn, geom.seg_index,
        geom.z_vertex, geom.z_c, geom.z_bisconj, geom.arc_cos_half, geom.arc_r,
        geom.arc_vertex, NORMAL_EPS, geom.seg_box, True)
    return PolylineDistance(
        distance=dist.reshape(shape),
        closest=closest.view(np.float64).reshape(*shape, 2),
        normal=normal.view(np.float64).reshape(*shape, 2),
        segment=segment.reshape(shape),
        vertex=vertex.reshape(shape),
    )


def signed_distance_values(geom: PolylineGeometry, points: Any) -> np.ndarray:
    """The signed distances of :func:`signed_distance` alone, ``(...)`` [m] (the same values,
    bit for bit; the closest points, normals and features are not computed: a sampled check
    such as the statics audit's penetration needs only the distances)."""
    q = as_points(points)
    dist = distances_xy(np.ascontiguousarray(q.reshape(-1, 2)), *geom.distance_tables)
    return dist.reshape(q.shape[:-1])


@numba.njit(cache=True)
def distances_xy(points, z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex, z_c, z_bisconj,
                 arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box):
    """:func:`signed_distance_values` of finite ``(m, 2)`` float points, for compiled callers
    (the tables: :attr:`PolylineGeometry.distance_tables`); the same values bit for bit."""
    P = np.empty(points.shape[0], dtype=np.complex128)
    for i in range(points.shape[0]):
        P[i] = complex(points[i, 0], points[i, 1])
    return _signed_distance(P, z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex, z_c,
                            z_bisconj, arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box,
                            False)[0]


@numba.njit(cache=True)
def _piece_offset(p: complex, a: complex, u: complex, length: float
                  ) -> tuple[float, float, float]:
    """From the point of the straight piece ``a + t u`` (``0 <= t <= length``) nearest to
    ``p`` to ``p``: its components and that point's ``t``."""
    Dx, Dz = p.real - a.real, p.imag - a.imag
    ux, uz = u.real, u.imag
    t = min(max(Dx * ux + Dz * uz, 0.0), length)
    return Dx - t * ux, Dz - t * uz, t


@numba.njit(cache=True)
def _signed_distance(P, z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex, z_c, z_bisconj,
                     arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box, full):
    """:func:`signed_distance` of the points ``P`` (complex ``x + i z``, (m,)): per point the
    nearest straight piece (the first of equals; at a vertex, where two pieces are equally
    near, either may be named), signed by its pseudonormal, then the nearest rounding arc
    whose angular range holds the point, when nearer. Returns the distances, the closest
    points and normals (complex), the segment and vertex indices; ``full`` False: the
    distances only (the other arrays empty), the same values.

    The piece nearest to the point before (``hint``; points along a track span are near each
    other) bounds the squared distance first: a piece whose bounding box ``seg_box`` lies
    farther than that (by a margin far above round-off) is skipped. It could only have been
    farther than the nearest, so the nearest and the first of equal ones are those of the
    full search. A NaN bound or box skips nothing, and neither does a far point."""
    m, k, n_arc = P.shape[0], z_a.shape[0], z_c.shape[0]
    dist = np.empty(m)
    m_out = m if full else 0
    closest = np.empty(m_out, dtype=np.complex128)
    normal = np.empty(m_out, dtype=np.complex128)
    segment = np.empty(m_out, dtype=np.int64)
    vertex = np.empty(m_out, dtype=np.int64)
    hint = 0
    for i in range(m):
        p = P[i]
        # compared squared, unless squares could overflow (a far point: a diverged iterate)
        far = max(abs(p.real), abs(p.imag)) > FAR_POINT
        bound = math.inf
        if not far:
            Ex, Ez, _ = _piece_offset(p, z_a[hint], z_u[hint], seg_len[hint])
            bound = (Ex * Ex + Ez * Ez) * (1.0 + 1e-9) + 1e-300
        best, t_best, j = math.inf, 0.0, 0
        for s in range(k):
            gx = max(seg_box[s, 0] - p.real, p.real - seg_box[s, 1], 0.0)
            gz = max(seg_box[s, 2] - p.imag, p.imag - seg_box[s, 3], 0.0)
            if gx * gx + gz * gz > bound:
                continue
            Ex, Ez, t = _piece_offset(p, z_a[s], z_u[s], seg_len[s])
            d = math.hypot(Ex, Ez) if far else Ex * Ex + Ez * Ez
            if d < best:
                best, t_best, j = d, t, s
        hint = j
        e_best = (p - z_a[j]) - t_best * z_u[j]
        if not far:
            best = math.sqrt(best)
        code = 1 + (1 if t_best >= seg_len[j] else 0) - (1 if t_best <= 0.0 else 0)
        pn = z_pn[j, code]
        di = -best if (e_best * pn.conjugate()).real < 0.0 else best
        if full:
            normal[i] = e_best / di if abs(di) > normal_eps else pn
            closest[i] = p - e_best
            segment[i] = seg_index[j]
            vertex[i] = z_vertex[j, code]
        if n_arc:
            da_best, ja = math.inf, 0
            for a in range(n_arc):
                V = p - z_c[a]
                rv = abs(V)
                if (V * z_bisconj[a]).real > rv * arc_cos_half[a]:
                    da = abs(rv - arc_r[a])
                    if da < da_best:
                        da_best, ja = da, a
            if da_best < abs(di):
                V = p - z_c[ja]
                rv = abs(V)
                di = rv - arc_r[ja]
                if full:
                    nw = V / rv
                    normal[i] = nw
                    closest[i] = z_c[ja] + arc_r[ja] * nw
                    vertex[i] = arc_vertex[ja]
                    segment[i] = arc_vertex[ja] - 1
        dist[i] = di
    return dist, closest, normal, segment, vertex


def height(geom: PolylineGeometry, x: Any) -> np.ndarray:
    """Terrain height ``Z = f(X)`` of the (rounded) surface at abscissae ``x`` [m].

    At the X of a vertical riser the profile holds a whole vertical segment; the height there is
    its top (the upper envelope: the right-hand limit of a riser going up, the left-hand limit
    of a riser going down), so ``z > height(x)`` always means "above the terrain". Beyond the
    ends the height is constant (the horizontal extensions).
    """
    try:
        xs = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError("x", "must be a number or an array of numbers") from None
    if not np.isfinite(xs).all():
        raise InputError("x", "must be finite (NaN or inf found)")
    xc = xs.reshape(-1, 1)
    a = geom.seg_a
    b = a + np.where(np.isfinite(geom.seg_len), geom.seg_len, 0.0)[:, None] * geom.seg_u
    lo = np.minimum(a[:, 0], b[:, 0])
    hi = np.maximum(a[:, 0], b[:, 0])
    lo[0] = -np.inf
    hi[-1] = np.inf
    cover = (xc >= lo) & (xc <= hi)
    vert = hi - lo == 0.0
    dxab = b[:, 0] - a[:, 0]
    slope = np.divide(b[:, 1] - a[:, 1], dxab, out=np.zeros_like(lo), where=dxab != 0.0)
    z = np.where(vert, np.maximum(a[:, 1], b[:, 1]), a[:, 1] + (xc - a[:, 0]) * slope)
    z = np.where(cover, z, -np.inf).max(axis=1)
    if geom.arc_r.size:
        c = geom.arc_c
        inarc = (xc >= geom.arc_t1[:, 0]) & (xc <= geom.arc_t2[:, 0])
        h = geom.arc_r**2 - (xc - c[:, 0]) ** 2
        za = c[:, 1] + np.sqrt(np.maximum(h, 0.0))
        z = np.maximum(z, np.where(inarc, za, -np.inf).max(axis=1))
    return z.reshape(xs.shape)


def surface(geom: PolylineGeometry, arc_points: int = 9) -> np.ndarray:
    """The surface as a polyline with each rounding arc sampled at ``arc_points`` points.

    Returns ``(N, 2)`` [m]; equal to the vertices when no corner is rounded. For drawing and for
    exporting to engines that only take polylines/boxes.
    """
    if arc_points < 2:
        raise InputError("arc_points", f"must be >= 2, got {arc_points}")
    p = geom.vertices
    out: list[np.ndarray] = []
    arcs = {int(v): i for i, v in enumerate(geom.arc_vertex)}
    for i in range(p.shape[0]):
        if i in arcs:
            j = arcs[i]
            a1 = math.atan2(geom.arc_n1[j, 1], geom.arc_n1[j, 0])
            a2 = math.atan2(geom.arc_n2[j, 1], geom.arc_n2[j, 0])
            if a2 > a1:
                a2 -= 2 * math.pi  # convex: the normal turns clockwise
            ang = np.linspace(a1, a2, arc_points)
            out.append(geom.arc_c[j] + geom.arc_r[j] * np.stack([np.cos(ang), np.sin(ang)], 1))
        else:
            out.append(p[i : i + 1])
    return np.concatenate(out)
