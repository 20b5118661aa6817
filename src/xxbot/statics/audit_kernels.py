"""Compiled arithmetic of the independent audit (:mod:`xxbot.statics.audit`).

The audit's own kernels, not the solver's: they take what an
:class:`~xxbot.statics.result.Equilibrium` reports (wheel centres, spans with their tensions and
ends, ground and edge forces, spring anchors and forces, weights at the centres of gravity, the
hinge-stop couples), flattened into arrays by :func:`xxbot.statics.audit.audit`, and compute the
force and moment balances of the seven bodies (Appendix C, A20-A27: each arm about its hinge,
the subframe taking the hinge reactions), each free wheel's moment about its axle (eq. 18),
each step edge's piece of track (eqs. 19-20), the track's length along its spans and wraps
(A13-A19) with the spans' tangency, and the distances the penetration checks need. Nothing
here is shared with :mod:`xxbot.statics.kernels`. :func:`checks` compares the values with
the audit's tolerances, element by element, and hands back what failed as codes; the audit
words them (and checks the bodies' residuals, the track's length and the penetration
itself).

Element ids of a span's ends: ``0..7`` the wheels W1..W8, ``8 + k`` the step edge ``E<k>``,
``-1`` anything else.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from xxbot.geometry.polyline import distances_xy

#: First element id of a step edge (``8 + k`` is ``E<k>``).
EDGE_ID = 8


@numba.njit(cache=True)
def _cross(ax: float, az: float, bx: float, bz: float) -> float:
    return ax * bz - az * bx


@numba.njit(cache=True)
def _segment_distance(px: float, pz: float, ax: float, az: float, bx: float,
                      bz: float) -> float:
    """Distance from the point ``p`` to the segment ``a -> b``."""
    ux, uz = bx - ax, bz - az
    L2 = ux * ux + uz * uz
    rx, rz = px - ax, pz - az
    t = (rx * ux + rz * uz) / L2 if L2 > 0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex, ez = rx - t * ux, rz - t * uz
    return math.sqrt(ex * ex + ez * ez)


@numba.njit(cache=True)
def _inside(px: float, pz: float, poly: np.ndarray) -> bool:
    """Whether ``p`` lies inside the closed polygon ``poly`` (even-odd rule)."""
    inside = False
    n = poly.shape[0]
    for i in range(n):
        x1, z1 = poly[i, 0], poly[i, 1]
        x2, z2 = poly[(i + 1) % n, 0], poly[(i + 1) % n, 1]
        if (z1 > pz) != (z2 > pz):
            xi = x1 + (pz - z1) * (x2 - x1) / (z2 - z1)
            if px < xi:
                inside = not inside
    return inside


@numba.njit(cache=True)
def balances(weights, cogs, cog_body, centers, radii, wheel_body, ground, contact, has_contact,
             starts, ends, tensions, start_of, end_of, anchor_a, anchor_b, spring_force,
             spring_body_a, spring_body_b, couple, pivots, edge_force, pinch_length):
    """The balances of one reported equilibrium.

    Forces on each body, in the order of the audit's description: the weights at the
    centres of gravity (``cog_body``: each one's body), the spans pulling the wheels at their
    tangent points (each span's direction, or for a span shorter than ``pinch_length`` the
    clockwise tangent of the wheel at its end: a wheel pressing a step edge through the track),
    the ground forces at the contact points (``has_contact``), the springs at their anchors
    (compression positive pushes them apart); ``couple``: the hinge stops' couples per body;
    ``pivots``: the arms' hinges (rows 1..6, the bodies' order) and A (row 0).

    Returns
    -------
    tuple
        Span directions ``(n, 2)`` and lengths ``(n,)``; each wheel's moment about its axle
        ``(8,)``; the moment residual of each body ``(7,)`` (arms about their hinges, SF about
        A) and SF's force residual ``(2,)`` (each arm's force balance gives its hinge reaction);
        per ground contact the force along the normal from the contact point to the centre and
        the distance centre-contact minus the radius ``(8,)``; the spring lengths ``(4,)``;
        per step edge the number of spans ending and starting there, the norm of its track
        piece's residual and its push on the track ``force . (d_in - d_out)`` ``(k,)``.
    """
    n_b = weights.shape[0]
    n = starts.shape[0]
    n_w = centers.shape[0]
    # every force with its point and body, in order
    m_max = n_b + 2 * n + n_w + 2 * anchor_a.shape[0]
    f_all = np.zeros((m_max, 2))
    p_all = np.zeros((m_max, 2))
    b_all = np.zeros(m_max, dtype=np.int64)
    k = 0
    for b in range(n_b):
        f_all[k, 1] = -weights[b]
        p_all[k] = cogs[b]
        b_all[k] = cog_body[b]
        k += 1
    d = np.zeros((n, 2))
    ln = np.zeros(n)
    wheel_moment = np.zeros(n_w)
    for j in range(n):
        vx, vz = ends[j, 0] - starts[j, 0], ends[j, 1] - starts[j, 1]
        ln[j] = math.sqrt(vx * vx + vz * vz)
        if ln[j] > pinch_length:
            d[j, 0], d[j, 1] = vx / ln[j], vz / ln[j]
        else:
            for el, px, pz in ((start_of[j], starts[j, 0], starts[j, 1]),
                               (end_of[j], ends[j, 0], ends[j, 1])):
                if 0 <= el < n_w:
                    rx, rz = px - centers[el, 0], pz - centers[el, 1]
                    rn = math.sqrt(rx * rx + rz * rz)
                    if rn > 0:
                        d[j, 0], d[j, 1] = rz / rn, -rx / rn
                        break
        for el, sign, px, pz in ((start_of[j], 1.0, starts[j, 0], starts[j, 1]),
                                 (end_of[j], -1.0, ends[j, 0], ends[j, 1])):
            if 0 <= el < n_w:
                fx, fz = sign * tensions[j] * d[j, 0], sign * tensions[j] * d[j, 1]
                f_all[k, 0], f_all[k, 1] = fx, fz
                p_all[k, 0], p_all[k, 1] = px, pz
                b_all[k] = wheel_body[el]
                k += 1
                wheel_moment[el] += _cross(px - centers[el, 0], pz - centers[el, 1], fx, fz)
    push = np.zeros(n_w)
    gap = np.zeros(n_w)
    for w in range(n_w):
        if not has_contact[w]:
            continue
        fx, fz = ground[w, 0], ground[w, 1]
        px, pz = contact[w, 0], contact[w, 1]
        f_all[k, 0], f_all[k, 1] = fx, fz
        p_all[k, 0], p_all[k, 1] = px, pz
        b_all[k] = wheel_body[w]
        k += 1
        wheel_moment[w] += _cross(px - centers[w, 0], pz - centers[w, 1], fx, fz)
        nx, nz = centers[w, 0] - px, centers[w, 1] - pz
        nn = math.sqrt(nx * nx + nz * nz)
        push[w] = (fx * nx + fz * nz) / max(nn, 1e-300)
        gap[w] = nn - radii[w]
    n_s = anchor_a.shape[0]
    spring_len = np.zeros(n_s)
    for i in range(n_s):
        vx, vz = anchor_b[i, 0] - anchor_a[i, 0], anchor_b[i, 1] - anchor_a[i, 1]
        ls = math.sqrt(vx * vx + vz * vz)
        spring_len[i] = ls
        ux, uz = vx / ls, vz / ls
        f_all[k, 0], f_all[k, 1] = -spring_force[i] * ux, -spring_force[i] * uz
        p_all[k] = anchor_a[i]
        b_all[k] = spring_body_a[i]
        k += 1
        f_all[k, 0], f_all[k, 1] = spring_force[i] * ux, spring_force[i] * uz
        p_all[k] = anchor_b[i]
        b_all[k] = spring_body_b[i]
        k += 1
    # the arms about their hinges; each one's hinge reaction then loads SF at the hinge
    mres = np.zeros(n_b)
    arm_force = np.zeros((n_b, 2))
    for b in range(1, n_b):
        Px, Pz = pivots[b, 0], pivots[b, 1]
        msum = 0.0
        for i in range(k):
            if b_all[i] == b:
                arm_force[b, 0] += f_all[i, 0]
                arm_force[b, 1] += f_all[i, 1]
                msum += _cross(p_all[i, 0] - Px, p_all[i, 1] - Pz, f_all[i, 0], f_all[i, 1])
        mres[b] = msum + couple[b]
    Ax, Az = pivots[0, 0], pivots[0, 1]
    fres = np.zeros(2)
    msf = 0.0
    for i in range(k):
        if b_all[i] == 0:
            fres[0] += f_all[i, 0]
            fres[1] += f_all[i, 1]
            msf += _cross(p_all[i, 0] - Ax, p_all[i, 1] - Az, f_all[i, 0], f_all[i, 1])
    for b in range(1, n_b):
        fres[0] += arm_force[b, 0]
        fres[1] += arm_force[b, 1]
        msf += _cross(pivots[b, 0] - Ax, pivots[b, 1] - Az, arm_force[b, 0], arm_force[b, 1])
    mres[0] = msf + couple[0]
    # the step edges' pieces of track
    n_e = edge_force.shape[0]
    n_in = np.zeros(n_e, dtype=np.int64)
    n_out = np.zeros(n_e, dtype=np.int64)
    j_in = np.zeros(n_e, dtype=np.int64)
    j_out = np.zeros(n_e, dtype=np.int64)
    for j in range(n):
        if end_of[j] >= EDGE_ID and end_of[j] - EDGE_ID < n_e:
            n_in[end_of[j] - EDGE_ID] += 1
            j_in[end_of[j] - EDGE_ID] = j
        if start_of[j] >= EDGE_ID and start_of[j] - EDGE_ID < n_e:
            n_out[start_of[j] - EDGE_ID] += 1
            j_out[start_of[j] - EDGE_ID] = j
    edge_res = np.zeros(n_e)
    edge_push = np.zeros(n_e)
    for e in range(n_e):
        if n_in[e] != 1 or n_out[e] != 1:
            continue
        a, b = j_in[e], j_out[e]
        rx = edge_force[e, 0] - tensions[a] * d[a, 0] + tensions[b] * d[b, 0]
        rz = edge_force[e, 1] - tensions[a] * d[a, 1] + tensions[b] * d[b, 1]
        edge_res[e] = math.sqrt(rx * rx + rz * rz)
        edge_push[e] = (edge_force[e, 0] * (d[a, 0] - d[b, 0])
                        + edge_force[e, 1] * (d[a, 1] - d[b, 1]))
    return (d, ln, wheel_moment, mres, fres, push, gap, spring_len, n_in, n_out, edge_res,
            edge_push)


@numba.njit(cache=True)
def track_path(centers, radii, starts, ends, start_of, end_of, d, ln, length_tol,
               tangent_tol):
    """The track's path through its spans: per span ``j``, whether it chains to the next
    (``end_of[j] == start_of[j + 1]``); where it ends on a wheel, whether both spans meeting
    there are tangent to the wheel (the tangent points within ``length_tol`` of the rim, the
    directions within ``tangent_tol`` times the radius of the tangent) and the clockwise wrap
    [rad] in (-pi, pi]; elsewhere, whether the path is broken there (the next span starts more
    than ``length_tol`` away). Returns ``(chains, tangent, wrap, broken, length)``, the length
    being the spans' lengths plus each wheel's radius times its wrap."""
    n = starts.shape[0]
    n_w = centers.shape[0]
    chains = np.zeros(n, dtype=np.bool_)
    tangent = np.ones(n, dtype=np.bool_)
    wrap = np.zeros(n)
    broken = np.zeros(n, dtype=np.bool_)
    length = 0.0
    for j in range(n):
        length += ln[j]
    for j in range(n):
        i = (j + 1) % n
        if end_of[j] != start_of[i]:
            continue
        chains[j] = True
        el = end_of[j]
        if 0 <= el < n_w:
            cx, cz = centers[el, 0], centers[el, 1]
            r = radii[el]
            ix, iz = ends[j, 0] - cx, ends[j, 1] - cz
            ox, oz = starts[i, 0] - cx, starts[i, 1] - cz
            for px, pz, dx, dz in ((ix, iz, d[j, 0], d[j, 1]), (ox, oz, d[i, 0], d[i, 1])):
                if (abs(math.sqrt(px * px + pz * pz) - r) > length_tol
                        or abs(px * dx + pz * dz) > tangent_tol * r):
                    tangent[j] = False
                    break
            ang = math.atan2(iz, ix) - math.atan2(oz, ox)
            ang = math.pi - (math.pi - ang) % (2 * math.pi)
            wrap[j] = ang
            length += r * ang
        else:
            bx, bz = ends[j, 0] - starts[i, 0], ends[j, 1] - starts[i, 1]
            broken[j] = math.sqrt(bx * bx + bz * bz) > length_tol
    return chains, tangent, wrap, broken, length


@numba.njit(cache=True)
def span_samples(starts: np.ndarray, ends: np.ndarray, n_samples: int) -> np.ndarray:
    """``n_samples`` evenly spaced points along each span, ends included ``(n * n_samples, 2)``
    (where the penetration of the track into the terrain is measured)."""
    n = starts.shape[0]
    out = np.empty((n * n_samples, 2))
    for j in range(n):
        _put_samples(starts, ends, j, n_samples, n_samples, out, j * n_samples)
    return out


@numba.njit(cache=True)
def _put_samples(starts: np.ndarray, ends: np.ndarray, j: int, n_samples: int, count: int,
                 out: np.ndarray, at: int) -> bool:
    """The first ``count`` of span ``j``'s :func:`span_samples` into ``out[at:at + count]``;
    whether they are all finite."""
    finite = True
    for i in range(count):
        t = i / (n_samples - 1)
        for c in range(2):
            v = starts[j, c] + t * (ends[j, c] - starts[j, c])
            out[at + i, c] = v
            finite = finite and math.isfinite(v)
    return finite


@numba.njit(cache=True)
def sample_distances(centers, starts, ends, n_samples, z_a, z_u, z_uconj, seg_len, z_pn,
                     seg_index, z_vertex, z_c, z_bisconj, arc_cos_half, arc_r, arc_vertex,
                     normal_eps, seg_box):
    """The terrain's signed distances of the wheel centres and of :func:`span_samples` (in that
    order), in one compiled call (:func:`xxbot.geometry.polyline.distances_xy`, the profile's
    tables after ``n_samples``: :attr:`~xxbot.geometry.polyline.PolylineGeometry.
    distance_tables`); False and no distances where a point is not finite (the terrain's own
    query then says so)."""
    samples = span_samples(starts, ends, n_samples)
    n_w = centers.shape[0]
    pts = np.empty((n_w + samples.shape[0], 2))
    pts[:n_w] = centers
    pts[n_w:] = samples
    for i in range(pts.shape[0]):
        if not (math.isfinite(pts[i, 0]) and math.isfinite(pts[i, 1])):
            return np.empty(0), False
    return distances_xy(pts, z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex, z_c,
                        z_bisconj, arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box), True


#: A span whose every point lies farther than the square root of this [m^2] from every piece
#: of a profile without rounding arcs is clear of the terrain: its signed distance keeps one
#: sign along it (far above the round-off of the distances' signs).
CLEAR_SQUARED = 1e-18
#: Spans with a coordinate beyond this [m] (a diverged iterate) are measured all along.
CLEAR_WITHIN = 1e100


@numba.njit(cache=True)
def _span_clear(sx: float, sz: float, ex: float, ez: float, seg_box: np.ndarray) -> bool:
    """Whether the span ``s -> e`` (its box, padded for the samples' round-off) is farther
    than ``sqrt(CLEAR_SQUARED)`` from the bounding box ``seg_box`` of every piece."""
    size = max(abs(sx), abs(sz), abs(ex), abs(ez))
    if not size <= CLEAR_WITHIN:
        return False
    pad = 1e-9 * (1.0 + size)
    x0, x1 = min(sx, ex) - pad, max(sx, ex) + pad
    z0, z1 = min(sz, ez) - pad, max(sz, ez) + pad
    for s in range(seg_box.shape[0]):
        gx = max(seg_box[s, 0] - x1, x0 - seg_box[s, 1], 0.0)
        gz = max(seg_box[s, 2] - z1, z0 - seg_box[s, 3], 0.0)
        if not gx * gx + gz * gz > CLEAR_SQUARED:
            return False
    return True


@numba.njit(cache=True)
def sample_depth(centers, starts, ends, n_samples, z_a, z_u, z_uconj, seg_len, z_pn,
                 seg_index, z_vertex, z_c, z_bisconj, arc_cos_half, arc_r, arc_vertex,
                 normal_eps, seg_box):
    """The terrain's signed distances of the wheel centres ``(8,)``, and the deepest
    penetration of the track's :func:`span_samples` into the terrain, for a profile (its
    :attr:`~xxbot.geometry.polyline.PolylineGeometry.distance_tables` after ``n_samples``):
    what :func:`penetration` takes of :func:`sample_distances`, in one compiled call.

    The depth is ``max(-distance)`` over the samples, NaN where a distance is, bit for bit
    wherever it is positive (a sample below the terrain); where none is, any value not above
    0. On a profile without rounding arcs, a span clear of every piece (:func:`_span_clear`)
    whose first sample lies above the terrain lies above it all along (its signed distance
    keeps its sign), so its other samples are not measured. False and nothing else where a
    point is not finite (the terrain's own query then says so)."""
    n_w, n = centers.shape[0], starts.shape[0]
    for i in range(n_w):
        if not (math.isfinite(centers[i, 0]) and math.isfinite(centers[i, 1])):
            return np.empty(0), 0.0, False
    for j in range(n):
        for c in range(2):
            if not (math.isfinite(starts[j, c]) and math.isfinite(ends[j, c])):
                return np.empty(0), 0.0, False
    # the wheel centres, then the first sample of each clear span (a clear span's ends are
    # within CLEAR_WITHIN: its samples are finite)
    clear = np.zeros(n, dtype=np.bool_)
    first = np.empty((n_w + n, 2))
    first[:n_w] = centers
    m = n_w
    for j in range(n):
        if z_c.shape[0] == 0 and _span_clear(starts[j, 0], starts[j, 1], ends[j, 0],
                                             ends[j, 1], seg_box):
            clear[j] = True
            _put_samples(starts, ends, j, n_samples, 1, first, m)
            m += 1
    # the other spans all along
    rest = np.empty((n * n_samples, 2))
    k = 0
    for j in range(n):
        if not clear[j]:
            if not _put_samples(starts, ends, j, n_samples, n_samples, rest, k):
                return np.empty(0), 0.0, False
            k += n_samples
    dist = distances_xy(first[:m], z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex,
                        z_c, z_bisconj, arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box)
    i = n_w
    for j in range(n):
        if clear[j]:
            i += 1
            if not dist[i - 1] > 0.0:  # measured all along after all
                _put_samples(starts, ends, j, n_samples, n_samples, rest, k)
                k += n_samples
    m = k
    depth = -math.inf
    for v in distances_xy(rest[:m], z_a, z_u, z_uconj, seg_len, z_pn, seg_index, z_vertex,
                          z_c, z_bisconj, arc_cos_half, arc_r, arc_vertex, normal_eps, seg_box):
        if math.isnan(v):
            return dist[:n_w], v, True
        if -v > depth:
            depth = -v
    return dist[:n_w], depth, True


@numba.njit(cache=True)
def penetration(radii: np.ndarray, dist: np.ndarray, deepest: float) -> float:
    """The deepest penetration into the terrain [m], 0 for none: of a wheel (its radius
    minus its centre's distance, the first ``len(radii)`` of ``dist``), of a span sample
    (minus its distance, the rest of ``dist``) and ``deepest`` (a terrain corner inside the
    loop). As ``max(0, max(radii - d_wheels), max(-d_samples), deepest)`` taken with numpy's
    maxima and then Python's ``max``: a NaN maximum leaves the value before it."""
    n_w = radii.shape[0]
    top = -math.inf
    for k in range(n_w, dist.shape[0]):
        v = -dist[k]
        if math.isnan(v) or v > top:
            top = v
            if math.isnan(v):
                break
    return _penetration(radii, dist[:n_w], top, deepest)


@numba.njit(cache=True)
def _penetration(radii: np.ndarray, center_dist: np.ndarray, depth: float,
                 deepest: float) -> float:
    """:func:`penetration` from the wheel centres' distances, the samples' maximum
    ``depth`` of ``-distance`` (NaN where one is NaN) and ``deepest``."""
    top = -math.inf
    for w in range(radii.shape[0]):
        v = radii[w] - center_dist[w]
        if math.isnan(v) or v > top:
            top = v
            if math.isnan(v):
                break
    pen = top if top > 0.0 else 0.0
    if depth > pen:
        pen = depth
    if deepest > pen:
        pen = deepest
    return pen


@numba.njit(cache=True)
def wheel_cuts(centers: np.ndarray, radii: np.ndarray, starts: np.ndarray,
               ends: np.ndarray) -> np.ndarray:
    """How far each wheel's rim crosses the nearest span: its radius minus the distance of
    its centre to the spans ``(8,)`` (positive: it cuts through the track)."""
    n_w, n = centers.shape[0], starts.shape[0]
    out = np.empty(n_w)
    for w in range(n_w):
        best = math.inf
        for j in range(n):
            best = min(best, _segment_distance(centers[w, 0], centers[w, 1], starts[j, 0],
                                               starts[j, 1], ends[j, 0], ends[j, 1]))
        out[w] = radii[w] - best
    return out


@numba.njit(cache=True)
def corner_depths(corners: np.ndarray, edge_points: np.ndarray, centers: np.ndarray,
                  radii: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> float:
    """The deepest terrain corner inside the track's loop (the polygon of the spans' ends),
    outside every wheel and not a wrapped edge (``edge_points``): its distance to the nearest
    span [m], 0 when none is inside."""
    n = starts.shape[0]
    poly = np.empty((2 * n, 2))
    for j in range(n):
        poly[2 * j] = starts[j]
        poly[2 * j + 1] = ends[j]
    deepest = 0.0
    for c in range(corners.shape[0]):
        cx, cz = corners[c, 0], corners[c, 1]
        wrapped = False
        for e in range(edge_points.shape[0]):
            ex, ez = cx - edge_points[e, 0], cz - edge_points[e, 1]
            if math.sqrt(ex * ex + ez * ez) < 1e-12:
                wrapped = True
        if wrapped or not _inside(cx, cz, poly):
            continue
        outside = True
        for w in range(centers.shape[0]):
            wx, wz = centers[w, 0] - cx, centers[w, 1] - cz
            if not math.sqrt(wx * wx + wz * wz) > radii[w]:
                outside = False
        if not outside:
            continue
        depth = math.inf
        for j in range(n):
            depth = min(depth, _segment_distance(cx, cz, starts[j, 0], starts[j, 1],
                                                 ends[j, 0], ends[j, 1]))
        deepest = max(deepest, depth)
    return deepest


#: Codes of the failures :func:`checks` finds (:mod:`xxbot.statics.audit` words them), in
#: the order the audit reports them.
(HINGE_ROTATION, HINGE_NO_STOP, HINGE_RANGE, HINGE_LOWER, HINGE_UPPER, NEGATIVE_TENSION,
 FORCE_NO_CONTACT, TERRAIN_PULLS_WHEEL, FORCE_OFF_CONTACT, SPRING_LENGTH, SPRING_RANGE,
 SPRING_LAW, SPRING_PRELOAD, SPRING_BUMP, WHEEL_MOMENT, EDGE_NOT_WRAPPED, EDGE_BALANCE,
 EDGE_PULLS, SPAN_CHAIN, SPAN_TANGENT, SPAN_WRAP, SPAN_BROKEN, WHEEL_CUT,
 WHEEL_OFF_TERRAIN, NOT_FINITE) = range(25)
#: The reported values :func:`checks` finds not finite (``NOT_FINITE``'s index), in its order:
#: a NaN fails no comparison with a tolerance, so it is looked for on its own.
CHECKED_VALUES = ("body weights", "centres of gravity", "wheel centres", "wheel radii",
                  "ground forces", "contact points", "span starts", "span ends",
                  "span tensions", "spring anchors", "spring anchors", "spring forces",
                  "hinge pivots", "edge forces", "DOFs", "hinge rotations",
                  "hinge-stop moments", "spring lengths", "wheel normal forces",
                  "edge points")
#: The first code found after the bodies' residuals, and the first after the penetration
#: (where the audit puts its own checks of those in the list).
FIRST_AFTER_BODIES = SPAN_CHAIN
FIRST_AFTER_PENETRATION = WHEEL_CUT


@numba.njit(cache=True)
def _finite(a: np.ndarray) -> bool:
    """Whether every value of ``a`` is finite."""
    for v in a.flat:  # noqa: SIM110 (a loop: numba compiles no all() of a generator)
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def checks(weights, cogs, cog_body, centers, radii, wheel_body, ground, contact, has_contact,
           starts, ends, tensions, start_of, end_of, anchor_a, anchor_b, spring_force,
           spring_body_a, spring_body_b, pivots, edge_force, q, hinge_dof, hinge_design,
           hinge_has_range, hinge_lo, hinge_hi, hinge_rotation, hinge_moment, hinge_body,
           spring_length, spring_min, spring_max, spring_preload, spring_stiffness, wheel_free,
           wheel_normal, center_dist, corners, edge_points, ftol, mtol, angle_tol, length_tol,
           tangent_tol, penetration_tol, wrap_tol, pinch_length):
    """Every per-element check of the audit (:func:`xxbot.statics.audit.audit` lists them)
    on one reported equilibrium, in its order: the hinges (rotation from the DOFs ``q``
    within ``angle_tol`` of the reported one; a stop moment only on a stop, pushing the arm
    back into its range), whose couples then load the bodies (:func:`balances`); the spans'
    tensions; the ground forces; the springs (eq. 10 within the stops); the free wheels'
    moments (``wheel_free``); the step edges' pieces of track; the spans' chain, tangency and
    wrap (:func:`track_path`); each wheel's cut through the track (:func:`wheel_cuts`) and, a
    loaded one (``wheel_normal``), its centre's distance to the terrain (``center_dist``)
    against its radius.

    Returns
    -------
    tuple
        The body balances' moment residuals ``(7,)`` and SF's force residual ``(2,)``; the
        track's length along its spans and wraps; the deepest terrain corner inside the loop
        (:func:`corner_depths`); and the failures found: codes (the constants above),
        element indices and two values each, as arrays, with their count.
    """
    n_h = hinge_dof.shape[0]
    n_b = weights.shape[0]
    cap = 8 * (n_h + starts.shape[0] + centers.shape[0] + spring_length.shape[0]
               + edge_force.shape[0]) + 8
    code = np.empty(cap, dtype=np.int64)
    index = np.empty(cap, dtype=np.int64)
    v1 = np.empty(cap)
    v2 = np.empty(cap)
    k = 0
    couple = np.zeros(n_b)
    for h in range(n_h):
        M = hinge_moment[h]
        rot = q[hinge_dof[h]] - q[2] - hinge_design[h]
        if abs(rot - hinge_rotation[h]) > angle_tol:
            code[k], index[k], v1[k], v2[k] = HINGE_ROTATION, h, hinge_rotation[h] - rot, 0.0
            k += 1
        if not hinge_has_range[h]:
            if abs(M) > mtol:
                code[k], index[k], v1[k], v2[k] = HINGE_NO_STOP, h, M, 0.0
                k += 1
        else:
            lo, hi = hinge_lo[h], hinge_hi[h]
            if rot < lo - angle_tol or rot > hi + angle_tol:
                code[k], index[k], v1[k], v2[k] = HINGE_RANGE, h, rot, 0.0
                k += 1
            if mtol < M and rot > lo + angle_tol:
                code[k], index[k], v1[k], v2[k] = HINGE_LOWER, h, M, 0.0
                k += 1
            if -mtol > M and rot < hi - angle_tol:
                code[k], index[k], v1[k], v2[k] = HINGE_UPPER, h, M, 0.0
                k += 1
        couple[hinge_body[h]] += M
        couple[0] -= M
    (d, ln, wheel_moment, mres, fres, push, gap, spring_len, n_in, n_out, edge_res,
     edge_push) = balances(weights, cogs, cog_body, centers, radii, wheel_body, ground, contact,
                           has_contact, starts, ends, tensions, start_of, end_of, anchor_a,
                           anchor_b, spring_force, spring_body_a, spring_body_b, couple,
                           pivots, edge_force, pinch_length)
    for j in range(tensions.shape[0]):
        if tensions[j] < -ftol:
            code[k], index[k], v1[k], v2[k] = NEGATIVE_TENSION, j, tensions[j], 0.0
            k += 1
    for i in range(centers.shape[0]):
        fn = math.hypot(ground[i, 0], ground[i, 1])
        if not has_contact[i]:
            if fn > ftol:
                code[k], index[k], v1[k], v2[k] = FORCE_NO_CONTACT, i, fn, 0.0
                k += 1
            continue
        if push[i] < -ftol:
            code[k], index[k], v1[k], v2[k] = TERRAIN_PULLS_WHEEL, i, push[i], 0.0
            k += 1
        if abs(gap[i]) > penetration_tol and fn > ftol:
            code[k], index[k], v1[k], v2[k] = FORCE_OFF_CONTACT, i, gap[i], 0.0
            k += 1
    for s in range(spring_length.shape[0]):
        ls, force = spring_len[s], spring_force[s]
        lo, hi = spring_min[s], spring_max[s]
        if abs(ls - spring_length[s]) > length_tol:
            code[k], index[k], v1[k], v2[k] = SPRING_LENGTH, s, ls - spring_length[s], 0.0
            k += 1
        if ls > hi + length_tol or ls < lo - length_tol:
            code[k], index[k], v1[k], v2[k] = SPRING_RANGE, s, ls, 0.0
            k += 1
        law = spring_preload[s] + spring_stiffness[s] * (hi - ls)
        if lo + length_tol < ls < hi - length_tol:
            if abs(force - law) > ftol:
                code[k], index[k], v1[k], v2[k] = SPRING_LAW, s, force, law
                k += 1
        elif ls >= hi - length_tol and force > spring_preload[s] + ftol:
            code[k], index[k], v1[k], v2[k] = SPRING_PRELOAD, s, force, law
            k += 1
        elif ls <= lo + length_tol and force < law - ftol:
            code[k], index[k], v1[k], v2[k] = SPRING_BUMP, s, force, law
            k += 1
    for i in range(centers.shape[0]):
        if wheel_free[i] and abs(wheel_moment[i]) > mtol:
            code[k], index[k], v1[k], v2[k] = WHEEL_MOMENT, i, wheel_moment[i], 0.0
            k += 1
    for e in range(edge_force.shape[0]):
        if n_in[e] != 1 or n_out[e] != 1:
            code[k], index[k], v1[k], v2[k] = EDGE_NOT_WRAPPED, e, 0.0, 0.0
            k += 1
            continue
        if edge_res[e] > ftol:
            code[k], index[k], v1[k], v2[k] = EDGE_BALANCE, e, edge_res[e], 0.0
            k += 1
        if edge_push[e] < -ftol:
            code[k], index[k], v1[k], v2[k] = EDGE_PULLS, e, edge_push[e], 0.0
            k += 1
    chains, tangent, wrap, broken, length = track_path(centers, radii, starts, ends, start_of,
                                                       end_of, d, ln, length_tol, tangent_tol)
    n_w = centers.shape[0]
    for j in range(starts.shape[0]):
        if not chains[j]:
            code[k], index[k], v1[k], v2[k] = SPAN_CHAIN, j, 0.0, 0.0
            k += 1
            continue
        if 0 <= end_of[j] < n_w:
            if not tangent[j]:
                code[k], index[k], v1[k], v2[k] = SPAN_TANGENT, j, 0.0, 0.0
                k += 1
            if wrap[j] < -wrap_tol:
                code[k], index[k], v1[k], v2[k] = SPAN_WRAP, j, wrap[j], 0.0
                k += 1
        elif broken[j]:
            code[k], index[k], v1[k], v2[k] = SPAN_BROKEN, j, 0.0, 0.0
            k += 1
    deepest = corner_depths(corners, edge_points, centers, radii, starts, ends)
    cuts = wheel_cuts(centers, radii, starts, ends)
    for i in range(n_w):
        if cuts[i] > penetration_tol:
            code[k], index[k], v1[k], v2[k] = WHEEL_CUT, i, cuts[i], 0.0
            k += 1
    for i in range(n_w):
        off = center_dist[i] - radii[i]
        if wheel_normal[i] > ftol and abs(off) > penetration_tol:
            code[k], index[k], v1[k], v2[k] = WHEEL_OFF_TERRAIN, i, off, 0.0
            k += 1
    finite = (_finite(weights), _finite(cogs), _finite(centers), _finite(radii),
              _finite(ground), _finite(contact), _finite(starts), _finite(ends),
              _finite(tensions), _finite(anchor_a), _finite(anchor_b), _finite(spring_force),
              _finite(pivots), _finite(edge_force), _finite(q), _finite(hinge_rotation),
              _finite(hinge_moment), _finite(spring_length), _finite(wheel_normal),
              _finite(edge_points))
    for i, ok in enumerate(finite):
        if not ok:  # the first only (the arrays' room for codes has a few to spare)
            code[k], index[k], v1[k], v2[k] = NOT_FINITE, i, 0.0, 0.0
            k += 1
            break
    return mres, fres, length, deepest, code[:k], index[:k], v1[:k], v2[:k]


@numba.njit(cache=True)
def checks_on_profile(weights, cogs, cog_body, centers, radii, wheel_body, ground, contact,
                      has_contact, starts, ends, tensions, start_of, end_of, anchor_a,
                      anchor_b, spring_force, spring_body_a, spring_body_b, pivots, edge_force,
                      q, hinge_dof, hinge_design, hinge_has_range, hinge_lo, hinge_hi,
                      hinge_rotation, hinge_moment, hinge_body, spring_length, spring_min,
                      spring_max, spring_preload, spring_stiffness, wheel_free, wheel_normal,
                      corners, edge_points, ftol, mtol, angle_tol, length_tol, tangent_tol,
                      penetration_tol, wrap_tol, pinch_length, n_samples, z_a, z_u, z_uconj,
                      seg_len, z_pn, seg_index, z_vertex, z_c, z_bisconj, arc_cos_half, arc_r,
                      arc_vertex, normal_eps, seg_box):
    """:func:`checks` on a profile terrain (its distance tables after ``n_samples``) with the
    wheel centres' distances and the spans' samples measured here (:func:`sample_depth`), and
    the :func:`penetration`: ``checks``' results with the penetration in place of the
    deepest corner, and True; False (and empty results) where a point is not finite."""
    center_dist, depth, finite = sample_depth(centers, starts, ends, n_samples, z_a, z_u,
                                              z_uconj, seg_len, z_pn, seg_index, z_vertex, z_c,
                                              z_bisconj, arc_cos_half, arc_r, arc_vertex,
                                              normal_eps, seg_box)
    if not finite:
        none = np.empty(0, dtype=np.int64)
        return (np.empty(0), np.empty(0), 0.0, 0.0, none, none, np.empty(0), np.empty(0),
                False)
    mres, fres, length, deepest, code, index, v1, v2 = checks(
        weights, cogs, cog_body, centers, radii, wheel_body, ground, contact, has_contact,
        starts, ends, tensions, start_of, end_of, anchor_a, anchor_b, spring_force,
        spring_body_a, spring_body_b, pivots, edge_force, q, hinge_dof, hinge_design,
        hinge_has_range, hinge_lo, hinge_hi, hinge_rotation, hinge_moment, hinge_body,
        spring_length, spring_min, spring_max, spring_preload, spring_stiffness, wheel_free,
        wheel_normal, center_dist, corners, edge_points, ftol, mtol, angle_tol, length_tol,
        tangent_tol, penetration_tol, wrap_tol, pinch_length)
    return (mres, fres, length, _penetration(radii, center_dist, depth, deepest), code, index,
            v1, v2, True)
