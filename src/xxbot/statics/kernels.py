"""Compiled kernels of the quasi-static model: everything that depends on ``q`` alone.

One call of :func:`frame_terms` per configuration computes the kinematics (Appendix A), the
potential energy of eq. 10 with its gradient and Hessian, the spring lengths (A28-A31) with
theirs, and the gap of every wheel to every terrain segment and chain (eqs. 3-8 as
inequalities), the quantities :class:`~xxbot.statics.model.StaticsModel` documents. numba
compiles them once and caches the machine code on disk (``cache=True``), so that later
processes (the CLI, sweep workers, test workers) load it instead of compiling.

The loops follow the order of the operations of the numpy formulation they replaced (sums over
bodies, springs and components in index order), so the results agree with it to the last digit
or two, not bit for bit (docs/climb.md, "Speed (measured)").
"""

from __future__ import annotations

import math

import numba
import numpy as np

from xxbot.kinematics.kernels import points_and_jacobian

N_DOF = 9


@numba.njit(cache=True)
def springs(pos: np.ndarray, jac: np.ndarray, ends: np.ndarray, end_bodies: np.ndarray,
            end_sign: np.ndarray, body_ref: np.ndarray, lever: np.ndarray,
            body_dof: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spring lengths (4,), gradients (4, 9) and Hessians (4, 9, 9) (A28-A31, eq. 10).

    ``ends`` (8,): the point of end b of each spring, then of end a; ``end_bodies`` their
    bodies, ``end_sign`` +1 for end b and -1 for end a. The Hessian of ``L = |p_b - p_a|`` is
    ``dJ^T (I - u u^T) dJ / L`` plus the geometric stiffness of the pull ``u`` at end b and
    ``-u`` at end a (on each body's own angle and, through its pivot, on ``theta1``)."""
    n_sp = ends.shape[0] // 2
    L = np.empty(n_sp)
    gL = np.zeros((n_sp, N_DOF))
    H = np.zeros((n_sp, N_DOF, N_DOF))
    dJ = np.empty((2, N_DOF))
    for s in range(n_sp):
        b, a = ends[s], ends[n_sp + s]
        vx, vz = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1]
        length = math.sqrt(vx * vx + vz * vz)
        ux, uz = vx / length, vz / length
        L[s] = length
        for r in range(2):
            for k in range(N_DOF):
                dJ[r, k] = jac[b, r, k] - jac[a, r, k]
        for k in range(N_DOF):
            gL[s, k] = ux * dJ[0, k] + uz * dJ[1, k]
        p00 = (1.0 - ux * ux) / length
        p01 = (0.0 - ux * uz) / length
        p11 = (1.0 - uz * uz) / length
        for j in range(N_DOF):
            a0 = p00 * dJ[0, j] + p01 * dJ[1, j]
            a1 = p01 * dJ[0, j] + p11 * dJ[1, j]
            for i in range(N_DOF):
                H[s, i, j] = dJ[0, i] * a0 + dJ[1, i] * a1
        for e in range(2):
            row = s + n_sp * e
            fx, fz = ux * end_sign[row], uz * end_sign[row]
            bd, pt = end_bodies[row], ends[row]
            d = body_dof[bd]
            H[s, d, d] += -(fx * (pos[pt, 0] - body_ref[bd, 0])
                            + fz * (pos[pt, 1] - body_ref[bd, 1]))
        for e in range(2):
            row = s + n_sp * e
            fx, fz = ux * end_sign[row], uz * end_sign[row]
            bd = end_bodies[row]
            H[s, 2, 2] += -(fx * lever[bd, 0]) + -(fz * lever[bd, 1])
    return L, gL, H


@numba.njit(cache=True)
def energy(pos: np.ndarray, jac: np.ndarray, i_cog: np.ndarray, weights: np.ndarray,
           body_ref: np.ndarray, lever: np.ndarray, body_dof: np.ndarray, L: np.ndarray,
           gL: np.ndarray, HL: np.ndarray, Lmax: np.ndarray, Fpre: np.ndarray,
           kspring: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Potential energy (eq. 10: the bodies' weights and the preloaded springs, the elastic
    branch extended beyond ``Lmax``), its gradient (9,) and Hessian (9, 9).

    The weights' Hessian is their geometric stiffness: ``-w_b (p - ref)_z`` on each body's own
    angle and ``-w_b lever_z`` on ``theta1``."""
    E = 0.0
    gE = np.zeros(N_DOF)
    H = np.zeros((N_DOF, N_DOF))
    pitch = 0.0
    for b in range(i_cog.shape[0]):
        p = i_cog[b]
        w = weights[b]
        E += w * pos[p, 1]
        for k in range(N_DOF):
            gE[k] += w * jac[p, 1, k]
        d = body_dof[b]
        H[d, d] += -(0.0 * (pos[p, 0] - body_ref[b, 0]) + w * (pos[p, 1] - body_ref[b, 1]))
        pitch += -(0.0 * lever[b, 0]) + -(w * lever[b, 1])
    H[2, 2] += pitch
    n_sp = L.shape[0]
    spring_energy = 0.0
    # sum_s dE_s HL_s and sum_s k_s gL_s gL_s^T, each over the springs in turn, then both
    curv = np.zeros((N_DOF, N_DOF))
    stiff = np.zeros((N_DOF, N_DOF))
    for s in range(n_sp):
        c = Lmax[s] - L[s]
        spring_energy += Fpre[s] * c + 0.5 * kspring[s] * c * c
        dE = -(Fpre[s] + kspring[s] * c)  # dE/dL
        for k in range(N_DOF):
            gE[k] += dE * gL[s, k]
        for i in range(N_DOF):
            kg = kspring[s] * gL[s, i]
            for j in range(N_DOF):
                curv[i, j] += dE * HL[s, i, j]
                stiff[i, j] += kg * gL[s, j]
    for i in range(N_DOF):
        for j in range(N_DOF):
            H[i, j] += curv[i, j] + stiff[i, j]
    return E + spring_energy, gE, H


@numba.njit(cache=True)
def _segment_gap(cx: float, cz: float, radius: float, seg_a: np.ndarray, seg_u: np.ndarray,
                 seg_n: np.ndarray, seg_len: np.ndarray, j: int, band_depth: float):
    """:func:`contact_gaps` of one wheel (centre ``cx, cz``) and one segment ``j``: the gap,
    the normal's two components, the closest point's and whether it lies inside the
    segment."""
    rx, rz = cx - seg_a[j, 0], cz - seg_a[j, 1]
    t = rx * seg_u[j, 0] + rz * seg_u[j, 1]
    inside = t > 0.0 and t < seg_len[j]
    tc = min(max(t, 0.0), seg_len[j])
    px = seg_a[j, 0] + tc * seg_u[j, 0]
    pz = seg_a[j, 1] + tc * seg_u[j, 1]
    dist_line = rx * seg_n[j, 0] + rz * seg_n[j, 1]
    if inside:
        nx, nz = seg_n[j, 0], seg_n[j, 1]
        dist = dist_line
    else:
        dx, dz = cx - px, cz - pz
        dist = math.sqrt(dx * dx + dz * dz)
        if dist > 0.0:
            nx, nz = dx / dist, dz / dist
        else:
            nx, nz = np.nan, np.nan
    gap = np.inf if inside and dist_line < -band_depth else dist - radius
    return gap, nx, nz, px, pz, inside


@numba.njit(cache=True)
def _chain_segment(gap_row: np.ndarray, segments: np.ndarray, n_s: int) -> int:
    """The segment of a chain (``segments``, padded with ``n_s``: no segment) whose gap in
    ``gap_row`` (one wheel's gaps by segment) is the smallest: the first of equal ones, a NaN
    winning as in ``numpy.argmin``; the chain's first segment when none is below infinity
    (:func:`chain_gaps`, :func:`contact_chain_gaps`)."""
    best = segments[0]
    best_v = np.inf
    for m in range(segments.shape[0]):
        j = segments[m]
        v = gap_row[j] if j < n_s else np.inf
        if np.isnan(v):
            return j
        if v < best_v:
            best, best_v = j, v
    return best


@numba.njit(cache=True)
def contact_gaps(wheel_pos: np.ndarray, radii: np.ndarray, seg_a: np.ndarray,
                 seg_u: np.ndarray, seg_n: np.ndarray, seg_len: np.ndarray,
                 band_depth: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Gap ``distance - r`` of every wheel to every terrain segment (eqs. 3-8), the unit normal
    from the closest point to the centre, the closest point and whether it lies inside the
    segment; pairs deeper than ``band_depth`` below a segment's line get ``+inf``."""
    n_w, n_s = wheel_pos.shape[0], seg_len.shape[0]
    gap = np.empty((n_w, n_s))
    normal = np.empty((n_w, n_s, 2))
    closest = np.empty((n_w, n_s, 2))
    interior = np.empty((n_w, n_s), dtype=np.bool_)
    for w in range(n_w):
        cx, cz = wheel_pos[w, 0], wheel_pos[w, 1]
        for j in range(n_s):
            g, nx, nz, px, pz, inside = _segment_gap(cx, cz, radii[w], seg_a, seg_u, seg_n,
                                                     seg_len, j, band_depth)
            gap[w, j] = g
            normal[w, j, 0] = nx
            normal[w, j, 1] = nz
            closest[w, j, 0] = px
            closest[w, j, 1] = pz
            interior[w, j] = inside
    return gap, normal, closest, interior


@numba.njit(cache=True)
def contact_chain_gaps(wheel_pos: np.ndarray, radii: np.ndarray, seg_a: np.ndarray,
                       seg_u: np.ndarray, seg_n: np.ndarray, seg_len: np.ndarray,
                       band_depth: float, chain_segments: np.ndarray, c_wheel: np.ndarray,
                       c_chain: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`chain_gaps` of :func:`contact_gaps` for the candidate contacts ``(c_wheel[k],
    c_chain[k])`` only, the same values (the gap, normal and interior flag of each; every other
    wheel-chain pair not a number): all that the Newton iterations read of the gaps, whose
    frame would otherwise measure every wheel against every segment."""
    n_w, n_s = wheel_pos.shape[0], seg_len.shape[0]
    n_c = chain_segments.shape[0]
    cgap = np.full((n_w, n_c), np.nan)
    cnormal = np.full((n_w, n_c, 2), np.nan)
    cinterior = np.zeros((n_w, n_c), dtype=np.bool_)
    gap_row = np.empty(n_s)  # one wheel's gaps, at the segments of the chain in hand only
    for k in range(c_wheel.shape[0]):
        w, c = c_wheel[k], c_chain[k]
        cx, cz = wheel_pos[w, 0], wheel_pos[w, 1]
        segments = chain_segments[c]
        for j in segments:
            if j < n_s:
                gap_row[j] = _segment_gap(cx, cz, radii[w], seg_a, seg_u, seg_n, seg_len, j,
                                          band_depth)[0]
        best = _chain_segment(gap_row, segments, n_s)
        g, nx, nz, _, _, inside = _segment_gap(cx, cz, radii[w], seg_a, seg_u, seg_n, seg_len,
                                               best, band_depth)
        cgap[w, c] = g
        cnormal[w, c, 0] = nx
        cnormal[w, c, 1] = nz
        cinterior[w, c] = inside
    return cgap, cnormal, cinterior


@numba.njit(cache=True)
def chain_gaps(gap: np.ndarray, normal: np.ndarray, closest: np.ndarray, interior: np.ndarray,
               chain_segments: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The gap of every wheel to every chain (runs of segments joined by convex corners): the
    smallest over the chain's segments (the first of equal ones; a NaN wins, as in
    ``numpy.argmin``), with that segment's normal, closest point and interior flag.
    ``chain_segments`` (C, M) lists each chain's segments, padded with ``S`` (no segment)."""
    n_w, n_s = gap.shape
    n_c = chain_segments.shape[0]
    cgap = np.empty((n_w, n_c))
    cnormal = np.empty((n_w, n_c, 2))
    cclosest = np.empty((n_w, n_c, 2))
    cinterior = np.empty((n_w, n_c), dtype=np.bool_)
    for w in range(n_w):
        for c in range(n_c):
            best = _chain_segment(gap[w], chain_segments[c], n_s)
            cgap[w, c] = gap[w, best]
            cnormal[w, c, 0] = normal[w, best, 0]
            cnormal[w, c, 1] = normal[w, best, 1]
            cclosest[w, c, 0] = closest[w, best, 0]
            cclosest[w, c, 1] = closest[w, best, 1]
            cinterior[w, c] = interior[w, best]
    return cgap, cnormal, cclosest, cinterior


@numba.njit(cache=True)
def frame_core(q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel,
               i_cog, weights, body_dof, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre,
               kspring):
    """:func:`frame_terms` without the gaps: the points and their Jacobians, the bodies'
    reference points and levers from A, the wheel centres and Jacobians (with a zero row for a
    step edge), the energy with its derivatives and the springs with theirs."""
    pos, jac = points_and_jacobian(q, dof_of_body, design_angle, point_body, point_loc,
                                   point_piv)
    a = i_ref[0]
    n_b = i_ref.shape[0]
    body_ref = np.empty((n_b, 2))
    lever = np.empty((n_b, 2))
    for b in range(n_b):
        for k in range(2):
            body_ref[b, k] = pos[i_ref[b], k]
            lever[b, k] = pos[i_ref[b], k] - pos[a, k]
    n_w = i_wheel.shape[0]
    wheel_pos = np.empty((n_w, 2))
    wheel_jac = np.zeros((n_w + 1, 2, N_DOF))
    for w in range(n_w):
        wheel_pos[w, 0] = pos[i_wheel[w], 0]
        wheel_pos[w, 1] = pos[i_wheel[w], 1]
        wheel_jac[w] = jac[i_wheel[w]]
    L, gL, HL = springs(pos, jac, spring_ends, spring_end_bodies, end_sign, body_ref, lever,
                        body_dof)
    E, gE, HE = energy(pos, jac, i_cog, weights, body_ref, lever, body_dof, L, gL, HL, Lmax,
                       Fpre, kspring)
    return pos, jac, body_ref, lever, wheel_pos, wheel_jac, E, gE, HE, L, gL, HL


@numba.njit(cache=True)
def frame_terms(q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel,
                i_cog, weights, body_dof, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre,
                kspring, radii, seg_a, seg_u, seg_n, seg_len, band_depth, chain_segments):
    """Everything :class:`~xxbot.statics.model.Frame` holds at ``q``: :func:`frame_core`
    and the chain gaps (gap, normal, closest point, interior)."""
    (pos, jac, body_ref, lever, wheel_pos, wheel_jac, E, gE, HE, L, gL, HL) = frame_core(
        q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel, i_cog,
        weights, body_dof, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre, kspring)
    gap, normal, closest, interior = contact_gaps(wheel_pos, radii, seg_a, seg_u, seg_n,
                                                  seg_len, band_depth)
    cgap, cnormal, cclosest, cinterior = chain_gaps(gap, normal, closest, interior,
                                                    chain_segments)
    # the segment gaps are not returned: every array handed back to Python costs its boxing
    return (pos, jac, body_ref, lever, wheel_pos, wheel_jac, E, gE, HE, L, gL, HL, cgap,
            cnormal, cclosest, cinterior)


@numba.njit(cache=True)
def frame_values(q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel,
                 i_cog, weights, body_dof, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre,
                 kspring, radii, seg_a, seg_u, seg_n, seg_len, band_depth, chain_segments):
    """What Python reads of :func:`frame_terms` at every frame: the points, the wheel centres,
    the energy, the spring lengths and the chain gaps (normals, closest points, interior
    flags), the same values; without the derivatives, which the compiled solve computes for
    itself (each array handed back to Python costs its boxing, about 2 us on the shared 2-core
    machine, 24 Dec: eight arrays fewer)."""
    (pos, _, _, _, wheel_pos, _, E, _, _, L, _, _, cgap, cnormal, cclosest,
     cinterior) = frame_terms(
        q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel, i_cog,
        weights, body_dof, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre, kspring, radii,
        seg_a, seg_u, seg_n, seg_len, band_depth, chain_segments)
    return pos, wheel_pos, E, L, cgap, cnormal, cclosest, cinterior


@numba.njit(cache=True)
def _geometric(H: np.ndarray, fx: float, fz: float, px: float, pz: float, bd: int,
               body_ref: np.ndarray, lever: np.ndarray, body_dof: np.ndarray) -> None:
    """Add the geometric stiffness of a force ``(fx, fz)`` held fixed at ``(px, pz)`` on body
    ``bd`` to ``H`` (9, 9): ``-f . (p - ref)`` on the body's own angle, then ``-f . lever`` on
    ``theta1`` (the arm's pivot swings with SF)."""
    d = body_dof[bd]
    H[d, d] += -(fx * (px - body_ref[bd, 0]) + fz * (pz - body_ref[bd, 1]))
    H[2, 2] += -(fx * lever[bd, 0]) + -(fz * lever[bd, 1])


@numba.njit(cache=True)
def span_pulls(wheel_jac: np.ndarray, jac_rows: np.ndarray, el_body: np.ndarray,
               centers: np.ndarray, rho: np.ndarray, d: np.ndarray, ell: np.ndarray,
               pinch: np.ndarray, dist: np.ndarray, lift: np.ndarray, body_ref: np.ndarray,
               lever: np.ndarray, body_dof: np.ndarray, span_curvature_min: float,
               hessian: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per span ``j`` of the loop (element ``j`` to ``j + 1``): its pull at unit tension
    ``-(J_b - J_a)^T d_j`` (9,) and its derivative (9, 9) (A13-A19 generalised: see
    :meth:`xxbot.statics.model.StaticsModel.span_pulls`). ``jac_rows``: each element's row of
    ``wheel_jac`` (a step edge: the zero row), ``el_body`` its body (-1 for a step edge)."""
    n = jac_rows.shape[0]
    qs = np.zeros((n, N_DOF))
    dqs = np.zeros((n, N_DOF, N_DOF))
    Delta = np.empty((2, N_DOF))
    P = np.empty((2, 2))
    PD = np.empty((2, N_DOF))
    for j in range(n):
        b = (j + 1) % n
        for r in range(2):
            for k in range(N_DOF):
                Delta[r, k] = wheel_jac[jac_rows[b], r, k] - wheel_jac[jac_rows[j], r, k]
        dx, dz = d[j, 0], d[j, 1]
        for k in range(N_DOF):
            qs[j, k] = -(Delta[0, k] * dx + Delta[1, k] * dz)
        if not hessian:
            continue
        if pinch[j]:
            ux = (centers[b, 0] - centers[j, 0]) / dist[j]
            uz = (centers[b, 1] - centers[j, 1]) / dist[j]
            p00 = (1.0 - ux * ux) / dist[j]
            p01 = (0.0 - ux * uz) / dist[j]
            p11 = (1.0 - uz * uz) / dist[j]
            y = lift[j]
            dr = rho[b] - rho[j]
            sg = 1.0 if dr > 0 else (-1.0 if dr < 0 else 0.0)
            cy, sy = math.cos(y) * sg, math.sin(y)
            # cos y sg R90 Pu + sin y Pu (R90 Pu: rows (-Pu_1, Pu_0))
            P[0, 0] = cy * -p01 + sy * p00
            P[0, 1] = cy * -p11 + sy * p01
            P[1, 0] = cy * p00 + sy * p01
            P[1, 1] = cy * p01 + sy * p11
        else:
            mx, mz = -dz, dx
            den = max(ell[j], span_curvature_min)
            P[0, 0] = mx * mx / den
            P[0, 1] = mx * mz / den
            P[1, 0] = mz * mx / den
            P[1, 1] = mz * mz / den
        for k in range(N_DOF):
            PD[0, k] = P[0, 0] * Delta[0, k] + P[0, 1] * Delta[1, k]
            PD[1, k] = P[1, 0] * Delta[0, k] + P[1, 1] * Delta[1, k]
        for i in range(N_DOF):
            for k in range(N_DOF):
                dqs[j, i, k] = -(Delta[0, i] * PD[0, k] + Delta[1, i] * PD[1, k])
        # geometric stiffness: d at the wheel starting the span, -d at the one ending it
        if el_body[j] >= 0:
            _geometric(dqs[j], dx, dz, centers[j, 0], centers[j, 1], el_body[j], body_ref,
                       lever, body_dof)
        if el_body[b] >= 0:
            _geometric(dqs[j], -dx, -dz, centers[b, 0], centers[b, 1], el_body[b], body_ref,
                       lever, body_dof)
    return qs, dqs


@numba.njit(cache=True)
def pinch_terms(wheel_jac: np.ndarray, jac_rows: np.ndarray, centers: np.ndarray,
                rho: np.ndarray, dist: np.ndarray, lift: np.ndarray, j: int
                ) -> tuple[np.ndarray, float, np.ndarray]:
    """For the pinch on span ``j`` (a wheel and a step edge next to each other, parametrised
    by the lift angle ``y``: :func:`xxbot.statics.model.fixed_loop`): ``-grad_q`` of the loop
    length at fixed lift (9,), its derivative in the lift ``dL/dy`` and the derivative of the
    span's pull ``-(J_b - J_a)^T d`` in the lift (9,)."""
    n = jac_rows.shape[0]
    b = (j + 1) % n
    dr = rho[b] - rho[j]
    ux = (centers[b, 0] - centers[j, 0]) / dist[j]
    uz = (centers[b, 1] - centers[j, 1]) / dist[j]
    sg = 1.0 if dr > 0 else (-1.0 if dr < 0 else 0.0)
    tx, tz = sg * -uz, sg * ux  # the wheel's tangent towards the edge
    y = lift[j]
    f = abs(dr) / dist[j]
    ddx = -math.sin(y) * tx + math.cos(y) * ux
    ddz = -math.sin(y) * tz + math.cos(y) * uz
    q_len = np.empty(N_DOF)
    dpull = np.empty(N_DOF)
    for k in range(N_DOF):
        D0 = wheel_jac[jac_rows[b], 0, k] - wheel_jac[jac_rows[j], 0, k]
        D1 = wheel_jac[jac_rows[b], 1, k] - wheel_jac[jac_rows[j], 1, k]
        q_len[k] = -(D0 * (f * tx) + D1 * (f * tz))
        dpull[k] = -(D0 * ddx + D1 * ddz)
    return q_len, abs(dr) * math.tan(y) ** 2, dpull


@numba.njit(cache=True)
def _capstan(mu: float, u: float, den_min: float) -> float:
    """Tension ratio across a sharp step edge that deflects the track by ``phi`` with the
    edge's tangential reaction ``mu`` times its normal one (eqs. 19-20 with friction), from
    ``u = tan(phi / 2)``: ``(cos(phi/2) + mu sin(phi/2)) / (cos(phi/2) - mu sin(phi/2))``,
    its denominator (over ``cos``) at least ``den_min`` (a self-locking edge, met only by
    Newton iterates)."""
    return (1.0 + mu * u) / max(1.0 - mu * u, den_min)


@numba.njit(cache=True)
def press_share(vx: float, vz: float, din_x: float, din_z: float, dout_x: float,
                dout_z: float) -> tuple[float, float, float]:
    """The share ``alpha`` of the friction ``mu N`` of a wheel outside the loop, pressing the
    track onto a step edge, that steps the tension before the edge's capstan factor (the rest
    after it), from ``v`` (the wheel's centre minus the edge), the direction ``d_in`` of the
    span coming into the edge and ``d_out`` of the one leaving it: with ``a = -v . d_in`` and
    ``b = v . d_out`` (both at most 0 where neither span crosses the wheel; 0 where one is
    tangent to it at the edge, where the wheel comes into the loop on that span),
    ``alpha = b / (a + b)``: 1 where the wheel comes into the loop before the edge (its
    friction then steps the tension across it, before the edge's factor), 0 where it comes in
    after the edge, continuous between. So the tension does not jump where the track's path
    changes (measured 25 Dec: with the whole friction stepped after the factor, the tension
    leaving the edge differed by ``mu N (f - 1)`` between the two paths; where the rear
    bogie's W7 comes onto the first nosing of 145 x 270 mm stairs, the unwrapped path's
    equations at the end of the wrapped path's branch were off by 8.3 N on x_A and 7.2 N on
    z_A, and no equilibrium existed over 0.44 mm of the sweep).
    ``a`` and ``b`` are clamped at 0 (an iterate's wheel across a span); where
    both vanish, ``alpha`` is 1/2. Returns ``(alpha, dalpha/da, dalpha/db)``."""
    a_raw = -(vx * din_x + vz * din_z)
    b_raw = vx * dout_x + vz * dout_z
    a, b = min(a_raw, 0.0), min(b_raw, 0.0)
    den = a + b
    if den > -1e-15:
        return 0.5, 0.0, 0.0
    return (b / den, -b / (den * den) if a_raw < 0.0 else 0.0,
            a / (den * den) if b_raw < 0.0 else 0.0)


@numba.njit(cache=True)
def _span_turn(sp, el, el_is_w, el_idx, centers, d, ell, dist, pinch, span_curvature_min):
    """``(g0, g1, row)``: the gradient ``g`` of the direction angle of span ``sp`` in the centre
    of the wheel (``row``) at its end ``el``, ``dh = +-g . dc`` (a pinch's span with its centre
    line); ``row`` -1 where ``el`` is a step edge (fixed)."""
    if not el_is_w[el]:
        return 0.0, 0.0, -1
    if pinch[sp]:
        spb = (sp + 1) % el_is_w.shape[0]
        ux = (centers[spb, 0] - centers[sp, 0]) / dist[sp]
        uz = (centers[spb, 1] - centers[sp, 1]) / dist[sp]
        return -uz / dist[sp], ux / dist[sp], el_idx[el]
    den2 = max(ell[sp], span_curvature_min)
    return -d[sp, 1] / den2, d[sp, 0] / den2, el_idx[el]


@numba.njit(cache=True)
def _press_share_dq(out, vx, vz, w, j, n, dal_da, dal_db, d, ell, centers, dist, pinch, el_is_w,
                    el_idx, wheel_jac, span_curvature_min):
    """``out`` (9,): the derivative in q of :func:`press_share`'s ``alpha`` for wheel ``w`` at
    the edge at loop position ``j``: through the wheel's centre (``v``) and the two spans'
    directions, each turning with the wheel at its far end (``dh = g . dc``, as the edge's
    deflection in :func:`track_forces`; a pinch's span with its centre line, its lift held)."""
    jin, jout = (j - 1) % n, j
    for i in range(N_DOF):
        # da = -(dv . d_in) - (v . perp(d_in)) dh_in, db = dv . d_out + (v . perp(d_out)) dh_out
        dvx, dvz = wheel_jac[w, 0, i], wheel_jac[w, 1, i]
        out[i] = (dal_da * -(dvx * d[jin, 0] + dvz * d[jin, 1])
                  + dal_db * (dvx * d[jout, 0] + dvz * d[jout, 1]))
    for side in range(2):
        sp = jin if side == 0 else jout
        g0, g1, row = _span_turn(sp, jin if side == 0 else (j + 1) % n, el_is_w, el_idx,
                                 centers, d, ell, dist, pinch, span_curvature_min)
        if row < 0:
            continue
        # v . perp(d), perp(d) = (-d_z, d_x): a's term is -(v . perp(d_in)) dh_in with
        # dh_in = -g . dc of the span's start, b's (v . perp(d_out)) dh_out, dh_out = g . dc
        vp = vx * -d[sp, 1] + vz * d[sp, 0]
        coef = dal_da * vp if side == 0 else dal_db * vp
        for i in range(N_DOF):
            dh = g0 * wheel_jac[row, 0, i] + g1 * wheel_jac[row, 1, i]
            out[i] += coef * dh
    return out


@numba.njit(cache=True)
def track_forces(tau, lam_c, mu, hessian, wheel_pos, wheel_jac, body_ref, lever, body_dof,
                 radii, wheel_body, cgap, cnormal, cinterior, r1, span_curvature_min,
                 capstan_den_min, el_is_w, el_idx, centers, d, ell, wrap, pinch, dist, p1, qs,
                 dqs, c_wheel, c_chain, c_pos, c_on, pin_span, pull_dy):
    """Generalised force of the track and the traction on the robot (eqs. 11-20 with
    friction), and its derivatives: ``r`` (9,), ``dq`` (9, 9), ``dtau`` (9,), ``dmu`` (9,),
    ``dlam`` (K, 9), ``dy`` (9, P) and the span tensions ``T`` (n,) in loop order
    (:meth:`xxbot.statics.equilibrium.StationSolver.track_forces` documents the model).

    ``tau``: the tension of the span leaving the sprocket (the track's multiplier); ``lam_c``
    the contacts' normal forces; ``mu`` the traction coefficient; ``qs``, ``dqs`` the spans'
    pulls (:func:`span_pulls`); ``pull_dy`` (P, 9) the derivative of each pinch's span pull
    in its lift (:func:`pinch_terms`)."""
    K = c_wheel.shape[0]
    n = el_is_w.shape[0]
    n_pin = pin_span.shape[0]
    r = np.zeros(N_DOF)
    dq = np.zeros((N_DOF, N_DOF))
    dmu = np.zeros(N_DOF)
    dlam = np.zeros((K, N_DOF))
    dgt = np.zeros((N_DOF, N_DOF))
    gt = np.empty(N_DOF)
    for k in range(K):
        if not c_on[k]:
            continue
        w, ch = c_wheel[k], c_chain[k]
        nx, nz = cnormal[w, ch, 0], cnormal[w, ch, 1]
        tx, tz = nz, -nx  # the terrain's tangent
        for i in range(N_DOF):
            gt[i] = wheel_jac[w, 0, i] * tx + wheel_jac[w, 1, i] * tz
        lk = lam_c[k]
        coef = mu * lk
        for i in range(N_DOF):
            r[i] += coef * gt[i]
            dmu[i] += lk * gt[i]
            dlam[k, i] += mu * gt[i]
        if hessian and coef != 0.0:
            dgt[:, :] = 0.0
            _geometric(dgt, tx, tz, wheel_pos[w, 0], wheel_pos[w, 1], wheel_body[w], body_ref,
                       lever, body_dof)
            if not cinterior[w, ch]:
                # the tangent turns with the normal at a corner: -J^T R dn J, dn = (I - n n^T)/dist
                inv = 1.0 / (cgap[w, ch] + radii[w])
                n00, n01, n11 = (1.0 - nx * nx) * inv, (0.0 - nx * nz) * inv, (1.0 - nz * nz) * inv
                # -(R dn) with R = [[0, -1], [1, 0]]: rows (n01, n11), (-n00, -n01)
                m00, m01, m10, m11 = n01, n11, -n00, -n01
                for i in range(N_DOF):
                    a0 = m00 * wheel_jac[w, 0, i] + m10 * wheel_jac[w, 1, i]
                    a1 = m01 * wheel_jac[w, 0, i] + m11 * wheel_jac[w, 1, i]
                    for jj in range(N_DOF):
                        dgt[i, jj] += a0 * wheel_jac[w, 0, jj] + a1 * wheel_jac[w, 1, jj]
            for i in range(N_DOF):
                for jj in range(N_DOF):
                    dq[i, jj] += coef * dgt[i, jj]
    # the walk round the loop from the sprocket: the span tensions and their derivatives in
    # tau, mu, the contacts' multipliers, the lifts and q
    pin_at = np.full(n, -1)
    for i in range(n_pin):
        pin_at[pin_span[i]] = i
    T_rows = np.zeros((n, 3 + K + n_pin))
    T_q = np.zeros((n, N_DOF))
    T = tau
    dT_tau, dT_mu = 1.0, 0.0
    dT_lam = np.zeros(K)
    dT_y = np.zeros(n_pin)
    dT_q = np.zeros(N_DOF)
    dphi = np.zeros(N_DOF)
    share = np.zeros(K)
    dal_k = np.zeros((K, N_DOF))
    dal_q = np.zeros(N_DOF)
    for i in range(n):
        j = (p1 + i) % n
        if i > 0:
            if el_is_w[j]:
                for k in range(K):
                    if c_pos[k] == j:
                        T += mu * lam_c[k]
                        dT_mu += lam_c[k]
                        dT_lam[k] += mu
            else:
                # the wheels outside the loop that press the track onto this edge: the share
                # alpha of their friction before its capstan factor, the rest after it
                # (press_share), with alpha's derivative in q
                jin, jout = (j - 1) % n, j
                for k in range(K):
                    if c_pos[k] != j:
                        continue
                    w = c_wheel[k]
                    vx, vz = wheel_pos[w, 0] - centers[j, 0], wheel_pos[w, 1] - centers[j, 1]
                    al, dal_da, dal_db = press_share(vx, vz, d[jin, 0], d[jin, 1],
                                                     d[jout, 0], d[jout, 1])
                    share[k] = al
                    fk = mu * lam_c[k]
                    T += al * fk
                    dT_mu += al * lam_c[k]
                    dT_lam[k] += al * mu
                    if hessian and (dal_da != 0.0 or dal_db != 0.0):
                        _press_share_dq(dal_q, vx, vz, w, j, n, dal_da, dal_db, d, ell, centers,
                                        dist, pinch, el_is_w, el_idx, wheel_jac,
                                        span_curvature_min)
                        for i2 in range(N_DOF):
                            dal_k[k, i2] = dal_q[i2]
                            dT_q[i2] += fk * dal_q[i2]
                phi = max(-wrap[j], 0.0)
                u = math.tan(0.5 * phi)
                kap = _capstan(mu, u, capstan_den_min)
                if 1.0 - mu * u > capstan_den_min:
                    den = 1.0 - mu * u
                    dk_dmu = 2.0 * u / den ** 2
                    dk_du = 2.0 * mu / den ** 2
                else:  # the self-locking range of an iterate: the clamped ratio's own
                    dk_dmu = u / capstan_den_min
                    dk_du = mu / capstan_den_min
                # an edge the track turns the other way passes the tension on unchanged
                dk_dphi = 0.5 * (1.0 + u * u) * dk_du if wrap[j] < 0 else 0.0
                Tp = T
                if hessian:
                    # d(phi) = d(h_out) - d(h_in), dh = g . (dc_b - dc_a) per span
                    dphi[:] = 0.0
                    for side in range(2):
                        g0, g1, row = _span_turn(
                            jin if side == 0 else jout, jin if side == 0 else (j + 1) % n,
                            el_is_w, el_idx, centers, d, ell, dist, pinch, span_curvature_min)
                        if row < 0:
                            continue
                        for k in range(N_DOF):
                            dphi[k] += g0 * wheel_jac[row, 0, k] + g1 * wheel_jac[row, 1, k]
                    for k in range(N_DOF):
                        dT_q[k] = kap * dT_q[k] + Tp * dk_dphi * dphi[k]
                T = kap * Tp
                dT_tau *= kap
                dT_mu = kap * dT_mu + Tp * dk_dmu
                for k in range(K):
                    dT_lam[k] = kap * dT_lam[k]
                for k in range(n_pin):
                    dT_y[k] = kap * dT_y[k]
                # a pinch next to the edge turns the track y less round it
                if pin_at[jin] >= 0:
                    dT_y[pin_at[jin]] -= Tp * dk_dphi
                if pin_at[jout] >= 0:
                    dT_y[pin_at[jout]] -= Tp * dk_dphi
                for k in range(K):
                    if c_pos[k] == j:
                        fk = mu * lam_c[k]
                        T += (1.0 - share[k]) * fk
                        dT_mu += (1.0 - share[k]) * lam_c[k]
                        dT_lam[k] += (1.0 - share[k]) * mu
                        if hessian:
                            for i2 in range(N_DOF):
                                dT_q[i2] -= fk * dal_k[k, i2]
        T_rows[j, 0] = T
        T_rows[j, 1] = dT_tau
        T_rows[j, 2] = dT_mu
        for k in range(K):
            T_rows[j, 3 + k] = dT_lam[k]
        for k in range(n_pin):
            T_rows[j, 3 + K + k] = dT_y[k]
        for k in range(N_DOF):
            T_q[j, k] = dT_q[k]
    dtau = np.zeros(N_DOF)
    dy = np.zeros((N_DOF, n_pin))
    for j in range(n):
        Tj = T_rows[j, 0]
        for k in range(N_DOF):
            r[k] += Tj * qs[j, k]
            dmu[k] += T_rows[j, 2] * qs[j, k]
            dtau[k] += T_rows[j, 1] * qs[j, k]
            for kc in range(K):
                dlam[kc, k] += T_rows[j, 3 + kc] * qs[j, k]
            for p in range(n_pin):
                dy[k, p] += qs[j, k] * T_rows[j, 3 + K + p]
    for p in range(n_pin):
        j = pin_span[p]
        for k in range(N_DOF):
            dy[k, p] += T_rows[j, 0] * pull_dy[p, k]
    if hessian:
        for j in range(n):
            Tj = T_rows[j, 0]
            for i in range(N_DOF):
                for k in range(N_DOF):
                    dq[i, k] += Tj * dqs[j, i, k] + qs[j, i] * T_q[j, k]
    # the motor couple on SF: r1 (T_down - T_up) on theta1
    r[2] += (T - tau) * r1
    dtau[2] += (dT_tau - 1.0) * r1
    dmu[2] += dT_mu * r1
    for kc in range(K):
        dlam[kc, 2] += dT_lam[kc] * r1
    for p in range(n_pin):
        dy[2, p] += r1 * dT_y[p]
    if hessian:
        for k in range(N_DOF):
            dq[2, k] += r1 * dT_q[k]
    return r, dq, dtau, dmu, dlam, dy, T_rows[:, 0].copy()



@numba.njit(cache=True)
def residual(x, s, hessian, smoothing, kappa, weight,
             # the frame
             wheel_pos, wheel_jac, body_ref, lever, gE, HE, L, gL, HL, cgap, cnormal,
             cinterior,
             # the model
             body_dof, radii, wheel_body, corners, L_nom, r1, span_curvature_min,
             capstan_den_min,
             # the loop (loop order; p1: the sprocket's position)
             jac_rows, el_is_w, el_idx, el_body, centers, rho, d, ell, wrap, pinch, dist,
             lift, length, p1,
             # the active set: contacts (wheel, chain), the loop position where each steps
             # the tension (-1: none) and whether its traction loads its wheel's axle
             c_wheel, c_chain, c_pos, c_on,
             # spring stops, hinge stops
             st_spring, st_sign, st_bound, hi_arm, hi_sign, hi_bound, hi_grad, arm_rot,
             # pinches: span, wheel, corner, contact index
             pin_span, pin_wheel, pin_corner, pin_contact):
    """The residual ``F`` and its Jacobian ``J`` of the station equations of one active set
    (:meth:`xxbot.statics.equilibrium.StationSolver.evaluate`, which documents the unknowns
    and rows), with the constraint values ``c`` and the derivative ``G`` of the generalised
    force in the traction coefficient.

    The rows: the equilibrium of the 9 generalised forces (eqs. 11-22 through the energy's
    gradient, the constraints' forces and the track's tensions, stepped by the traction at each
    contact and by the capstan factor at each step edge); the Fischer-Burmeister function of
    each candidate constraint; the station ``x_A = s`` (eq. 2); the identity
    ``|D| = r sec y`` of each pinch."""
    K = c_wheel.shape[0]
    n_st = st_spring.shape[0]
    n_hi = hi_arm.shape[0]
    n_pin = pin_span.shape[0]
    nc = 1 + K + n_st + n_hi
    n = jac_rows.shape[0]
    y0 = N_DOF + nc + 1
    n_unk = y0 + n_pin
    lam = x[N_DOF:N_DOF + nc]
    mu = x[N_DOF + nc]
    hess_tol = 1e-14 * weight
    c = np.zeros(nc)
    gc = np.zeros((nc, N_DOF))
    Jq = np.empty((N_DOF, N_DOF))
    for i in range(N_DOF):
        for k in range(N_DOF):
            Jq[i, k] = -HE[i, k]
    qs, dqs = span_pulls(wheel_jac, jac_rows, el_body, centers, rho, d, ell, pinch, dist,
                         lift, body_ref, lever, body_dof, span_curvature_min, hessian)
    c[0] = L_nom - length
    for j in range(n):
        for k in range(N_DOF):
            gc[0, k] += qs[j, k]
    # pinches: the length's gradient at fixed lift, its derivative in the lift, the derivative
    # of the span's pull in the lift, and the identity |D| = r sec y
    dc0_dy = np.zeros(n_pin)
    pull_dy = np.zeros((n_pin, N_DOF))
    ident = np.zeros(n_pin)
    ident_q = np.zeros((n_pin, N_DOF))
    ident_y = np.zeros(n_pin)
    for i in range(n_pin):
        j = pin_span[i]
        q_len, dL_dy, dpull = pinch_terms(wheel_jac, jac_rows, centers, rho, dist, lift, j)
        for k in range(N_DOF):
            gc[0, k] += q_len[k] - qs[j, k]
            pull_dy[i, k] = dpull[k]
        dc0_dy[i] = -dL_dy
        w, e = pin_wheel[i], pin_corner[i]
        vx = wheel_pos[w, 0] - corners[e, 0]
        vz = wheel_pos[w, 1] - corners[e, 1]
        dd = math.sqrt(vx * vx + vz * vz)
        y = x[y0 + i]
        ident[i] = dd - radii[w] / math.cos(y)
        for k in range(N_DOF):
            ident_q[i, k] = wheel_jac[w, 0, k] * (vx / dd) + wheel_jac[w, 1, k] * (vz / dd)
        ident_y[i] = -radii[w] * math.tan(y) / math.cos(y)
    # contacts: the gaps, their gradients J^T n and the Hessian of sum_k lam_k g_k
    diag = np.zeros((N_DOF, N_DOF))
    Hc = np.zeros((N_DOF, N_DOF))
    for k in range(K):
        w, ch = c_wheel[k], c_chain[k]
        nx, nz = cnormal[w, ch, 0], cnormal[w, ch, 1]
        c[1 + k] = cgap[w, ch]
        for i in range(N_DOF):
            gc[1 + k, i] = wheel_jac[w, 0, i] * nx + wheel_jac[w, 1, i] * nz
        if hessian:
            lk = lam[1 + k] if abs(lam[1 + k]) > hess_tol else 0.0
            _geometric(diag, lk * nx, lk * nz, wheel_pos[w, 0], wheel_pos[w, 1], wheel_body[w],
                       body_ref, lever, body_dof)
            if not cinterior[w, ch] and lk != 0.0:
                # the normal's turning at a corner: J^T (I - n n^T) J lam / distance
                sc = lk / (cgap[w, ch] + radii[w])
                p00, p01, p11 = (1.0 - nx * nx) * sc, (0.0 - nx * nz) * sc, (1.0 - nz * nz) * sc
                for i in range(N_DOF):
                    a0 = p00 * wheel_jac[w, 0, i] + p01 * wheel_jac[w, 1, i]
                    a1 = p01 * wheel_jac[w, 0, i] + p11 * wheel_jac[w, 1, i]
                    for jj in range(N_DOF):
                        Hc[i, jj] += a0 * wheel_jac[w, 0, jj] + a1 * wheel_jac[w, 1, jj]
    if hessian:
        for i in range(N_DOF):
            Jq[i, i] += diag[i, i]
        for i in range(N_DOF):
            for k in range(N_DOF):
                Jq[i, k] += Hc[i, k]
    kk = 1 + K
    # spring stops: c = Lmax - L (max) or L - Lmin (min)
    for t in range(n_st):
        sp, sgn = st_spring[t], st_sign[t]
        c[kk + t] = sgn * (L[sp] - st_bound[t])
        for i in range(N_DOF):
            gc[kk + t, i] = sgn * gL[sp, i]
        if hessian:
            wgt = lam[kk + t] * sgn
            for i in range(N_DOF):
                for k in range(N_DOF):
                    Jq[i, k] += wgt * HL[sp, i, k]
    kk += n_st
    # hinge stops: c = hi - rot (max) or rot - lo (min), linear in q
    for t in range(n_hi):
        c[kk + t] = hi_sign[t] * (arm_rot[hi_arm[t]] - hi_bound[t])
        for i in range(N_DOF):
            gc[kk + t, i] = hi_grad[t, i]
    tau = lam[0]
    r, dq, dtau, dmu, dlam, dy, _ = track_forces(
        tau, lam[1:1 + K], mu, hessian, wheel_pos, wheel_jac, body_ref, lever, body_dof, radii,
        wheel_body, cgap, cnormal, cinterior, r1, span_curvature_min, capstan_den_min,
        el_is_w, el_idx, centers, d, ell, wrap, pinch, dist, p1, qs, dqs, c_wheel, c_chain,
        c_pos, c_on, pin_span, pull_dy)
    # ---- assembly
    F = np.empty(n_unk)
    for i in range(N_DOF):
        acc = -gE[i]
        for kc in range(1, nc):
            acc += gc[kc, i] * lam[kc]
        F[i] = acc + r[i]
    cfb = c.copy()
    for p in range(n_pin):
        if pin_contact[p] >= 0:
            cfb[1 + pin_contact[p]] = radii[pin_wheel[p]] * x[y0 + p]
    da = np.empty(nc)
    db = np.empty(nc)
    for i in range(nc):
        a = kappa * min(cfb[i], 1.0)  # a gap beyond 1 m is as open as an infinite one
        b = lam[i]
        rr = math.hypot(a, b)
        if smoothing != 0.0:
            rr = math.hypot(rr, math.sqrt(2.0) * smoothing)
        F[N_DOF + i] = a + b - rr
        if rr > 1e-300:
            da[i] = 1.0 - a / rr
            db[i] = 1.0 - b / rr
        else:
            da[i] = 1.0 - 1.0 / math.sqrt(2.0)
            db[i] = 1.0 - 1.0 / math.sqrt(2.0)
    F[N_DOF + nc] = kappa * (x[0] - s)
    for p in range(n_pin):
        F[y0 + p] = kappa * ident[p]
    J = np.zeros((n_unk, n_unk))
    if hessian:
        for i in range(N_DOF):
            for k in range(N_DOF):
                J[i, k] = Jq[i, k] + dq[i, k]
            for kc in range(nc):
                J[i, N_DOF + kc] = gc[kc, i]
            J[i, N_DOF] = dtau[i]
            for kc in range(K):
                J[i, N_DOF + 1 + kc] += dlam[kc, i]
            J[i, N_DOF + nc] = dmu[i]
        for kc in range(nc):
            for k in range(N_DOF):
                J[N_DOF + kc, k] = da[kc] * kappa * gc[kc, k]
            J[N_DOF + kc, N_DOF + kc] = db[kc]
        J[N_DOF + nc, 0] = kappa
        for p in range(n_pin):
            for i in range(N_DOF):
                J[i, y0 + p] = dy[i, p]
            J[N_DOF, y0 + p] = da[0] * kappa * dc0_dy[p]
        for p in range(n_pin):
            if pin_contact[p] >= 0:
                row = N_DOF + 1 + pin_contact[p]
                for k in range(N_DOF):
                    J[row, k] = 0.0
                J[row, y0 + p] = da[1 + pin_contact[p]] * kappa * radii[pin_wheel[p]]
        for p in range(n_pin):
            for k in range(N_DOF):
                J[y0 + p, k] = kappa * ident_q[p, k]
            J[y0 + p, y0 + p] = kappa * ident_y[p]
    return F, J, c, dmu


@numba.njit(cache=True)
def spans(c: np.ndarray, rho: np.ndarray, pinch: np.ndarray, lift: np.ndarray):
    """The spans of a closed loop of elements (centres ``c`` (n, 2), signed radii ``rho``
    (n,)), span ``j`` from element ``j`` to ``j + 1`` (cyclic; A13-A19 generalised:
    :mod:`xxbot.statics.model`): direction ``d`` (n, 2), length ``ell``, tangent points
    ``start`` and ``end`` (n, 2), the clockwise turn ``wrap`` at each element (in (-pi, pi])
    and the centres' distance ``dist``. A span with ``pinch[j]`` leaves its wheel at the lift
    angle ``lift[j]`` short of the edge's direction ``u``: ``d = cos y t + sin y u`` with ``t``
    the wheel's tangent towards the edge, length ``|drho| tan y``."""
    n = c.shape[0]
    d = np.empty((n, 2))
    ell = np.empty(n)
    start = np.empty((n, 2))
    end = np.empty((n, 2))
    dist = np.empty(n)
    h = np.empty(n)
    for j in range(n):
        k = (j + 1) % n
        Dx, Dz = c[k, 0] - c[j, 0], c[k, 1] - c[j, 1]
        dr = rho[k] - rho[j]
        D2 = Dx * Dx + Dz * Dz
        dist[j] = math.sqrt(D2)
        ell[j] = math.sqrt(max(D2 - dr * dr, 1e-24))
        dx = (ell[j] * Dx + dr * -Dz) / D2
        dz = (ell[j] * Dz + dr * Dx) / D2
        if pinch[j]:
            ux, uz = Dx / dist[j], Dz / dist[j]
            sg = 1.0 if dr > 0 else (-1.0 if dr < 0 else 0.0)
            y = lift[j]
            dx = math.cos(y) * (sg * -uz) + math.sin(y) * ux
            dz = math.cos(y) * (sg * ux) + math.sin(y) * uz
            ell[j] = abs(dr) * math.tan(y)
        d[j, 0] = dx
        d[j, 1] = dz
        mx, mz = -dz, dx  # perp(d), the outward normal
        start[j, 0] = c[j, 0] + rho[j] * mx
        start[j, 1] = c[j, 1] + rho[j] * mz
        end[j, 0] = c[k, 0] + rho[k] * mx
        end[j, 1] = c[k, 1] + rho[k] * mz
        h[j] = math.atan2(dz, dx)
    wrap = np.empty(n)
    two_pi = 2.0 * math.pi
    for j in range(n):
        # a wheel wrapped by the belt turns it clockwise (> 0); a step edge pushing the belt
        # inwards turns it counter-clockwise (< 0)
        wrap[j] = math.pi - (math.pi - (h[j - 1] - h[j])) % two_pi
    return d, ell, start, end, wrap, dist


@numba.njit(cache=True)
def elements(wheel_centers: np.ndarray, wheel_radii: np.ndarray, corners: np.ndarray,
             is_w: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centres (n, 2) and signed radii (n,) of a loop's elements: wheel ``idx[j]`` where
    ``is_w[j]``, else convex corner ``idx[j]`` (radius 0)."""
    n = is_w.shape[0]
    c = np.empty((n, 2))
    rho = np.zeros(n)
    for j in range(n):
        i = idx[j]
        if is_w[j]:
            c[j, 0], c[j, 1] = wheel_centers[i, 0], wheel_centers[i, 1]
            rho[j] = wheel_radii[i]
        else:
            c[j, 0], c[j, 1] = corners[i, 0], corners[i, 1]
    return c, rho


@numba.njit(cache=True)
def point_in_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether each point ``pts`` (m, 2) lies inside the closed polygon ``poly`` (P, 2): the
    even-odd rule (an odd number of its edges cross the horizontal ray to +x)."""
    m, n = pts.shape[0], poly.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    for i in range(m):
        x, z = pts[i, 0], pts[i, 1]
        inside = False
        for k in range(n):
            x1, z1 = poly[k, 0], poly[k, 1]
            k2 = k + 1 if k + 1 < n else 0
            x2, z2 = poly[k2, 0], poly[k2, 1]
            if (z1 > z) != (z2 > z) and x < x1 + (z - z1) * (x2 - x1) / (z2 - z1):
                inside = not inside
        out[i] = inside
    return out


@numba.njit(cache=True)
def deepest_crossing(cx: float, cz: float, radius: float, start: np.ndarray, d: np.ndarray,
                     ell: np.ndarray) -> tuple[int, float]:
    """The span (its index, the first of equal ones) that the rim of a wheel centred at
    ``(cx, cz)`` crosses most, and by how much [m]: the radius minus the centre's inward
    distance from the span's line, for a centre beside the span (``-inf`` for the others)."""
    jmax, dmax = -1, -np.inf
    for j in range(start.shape[0]):
        rx, rz = cx - start[j, 0], cz - start[j, 1]
        t = rx * d[j, 0] + rz * d[j, 1]
        inward = -(rx * -d[j, 1] + rz * d[j, 0])  # rel . perp(d)
        depth = radius - inward if (t > 0 and t < ell[j]) else -np.inf
        if jmax < 0 or depth > dmax:
            jmax, dmax = j, depth
    return jmax, dmax


@numba.njit(cache=True)
def _in_loop(is_w: np.ndarray, idx: np.ndarray, n: int, wheel: bool, i: int) -> bool:
    """Element ``i`` (a wheel if ``wheel``, else a corner) is among the first ``n``."""
    for j in range(n):  # noqa: SIM110 (a loop: numba compiles no any() of a generator)
        if is_w[j] == wheel and idx[j] == i:
            return True
    return False


@numba.njit(cache=True)
def _insert(is_w: np.ndarray, idx: np.ndarray, n: int, at: int, wheel: bool, i: int) -> int:
    """Insert element ``i`` (a wheel if ``wheel``) at position ``at`` of the first ``n``;
    returns the new count."""
    for j in range(n, at, -1):
        is_w[j] = is_w[j - 1]
        idx[j] = idx[j - 1]
    is_w[at] = wheel
    idx[at] = i
    return n + 1


@numba.njit(cache=True)
def taut_loop(wheel_centers: np.ndarray, wheel_radii: np.ndarray, corners: np.ndarray,
              lo_row: np.ndarray, hi_row: np.ndarray, excluded: np.ndarray,
              corner_rim_tol: float, cross_tol: float) -> tuple[np.ndarray, np.ndarray]:
    """The elements of the taut track round the wheels (clockwise, W1..W8) and the step edges
    it must wrap (:func:`xxbot.statics.model.belt_loop` documents the rules), as ``is_w``
    (n,) and ``idx`` (n,) in loop order.

    Per element row (a wheel's number, 8 for a step edge), an element is dropped when its wrap
    is below ``lo_row`` or above ``hi_row`` (worst first); a convex corner inside the loop and
    outside every wheel's rim (by ``corner_rim_tol``) goes into the span it cuts (the deepest
    first); then a wheel outside the loop whose rim crosses a span by more than ``cross_tol``
    goes back in, into the span it crosses most. Twelve rounds at most."""
    n_corner = corners.shape[0]
    cap = 8 + 2 * n_corner + 16
    is_w = np.zeros(cap, dtype=np.bool_)
    idx = np.zeros(cap, dtype=np.int64)
    n = 0
    for w in range(8):
        if w == 0 or not excluded[w]:
            is_w[n] = True
            idx[n] = w
            n += 1
    for _ in range(12):
        changed = False
        while True:
            c, rho = elements(wheel_centers, wheel_radii, corners, is_w[:n], idx[:n])
            d, ell, start, end, wrap, _ = spans(c, rho, np.zeros(n, dtype=np.bool_),
                                                np.zeros(n))
            worst, k = -1.0, -1
            for j in range(n):
                row = idx[j] if is_w[j] else 8
                bad = wrap[j] < lo_row[row] or wrap[j] > hi_row[row]
                if bad and abs(wrap[j]) > worst:
                    worst, k = abs(wrap[j]), j
            if k < 0 or n <= 3:
                break
            for j in range(k, n - 1):
                is_w[j] = is_w[j + 1]
                idx[j] = idx[j + 1]
            n -= 1
            changed = True
        if n_corner and n + 1 < cap:
            poly = np.empty((2 * n, 2))
            for j in range(n):
                poly[2 * j, 0], poly[2 * j, 1] = start[j, 0], start[j, 1]
                poly[2 * j + 1, 0], poly[2 * j + 1, 1] = end[j, 0], end[j, 1]
            best_dep, best_span, best_corner = 0.0, -1, -1
            for e in range(n_corner):
                if _in_loop(is_w, idx, n, False, e):
                    continue
                pc = corners[e:e + 1]
                if not point_in_polygon(pc, poly)[0]:
                    continue
                clear = True
                for j in range(n):
                    if is_w[j]:
                        dx = pc[0, 0] - c[j, 0]
                        dz = pc[0, 1] - c[j, 1]
                        if not math.sqrt(dx * dx + dz * dz) - rho[j] > -corner_rim_tol:
                            clear = False
                if not clear:
                    continue
                span, dep = -1, np.inf
                for j in range(n):
                    rx, rz = pc[0, 0] - start[j, 0], pc[0, 1] - start[j, 1]
                    t = rx * d[j, 0] + rz * d[j, 1]
                    depth = -(rx * -d[j, 1] + rz * d[j, 0])
                    if t > 0 and t < ell[j] and depth > 0 and depth < dep:
                        span, dep = j, depth
                if span < 0:
                    continue
                if best_span < 0 or dep > best_dep:
                    best_dep, best_span, best_corner = dep, span, e
            if best_span >= 0:
                n = _insert(is_w, idx, n, best_span + 1, False, best_corner)
                changed = True
        if not changed:
            # a wheel dropped earlier may cross the path that the corners made: it goes back
            # in, into the span it crosses most (the spans above are this loop's)
            best_w, best_span, best_depth = -1, -1, 0.0
            for w in range(8):
                if excluded[w] or _in_loop(is_w, idx, n, True, w):
                    continue
                jmax, dmax = deepest_crossing(wheel_centers[w, 0], wheel_centers[w, 1],
                                              wheel_radii[w], start[:n], d[:n], ell[:n])
                if dmax > cross_tol and (best_w < 0 or dmax > best_depth):
                    best_w, best_span, best_depth = w, jmax, dmax
            if best_w < 0 or n + 1 >= cap:
                break
            n = _insert(is_w, idx, n, best_span + 1, True, best_w)
    return is_w[:n].copy(), idx[:n].copy()


@numba.njit(cache=True)
def contact_positions(c_wheel: np.ndarray, c_chain: np.ndarray, el_is_w: np.ndarray,
                      el_idx: np.ndarray, corner_chains: np.ndarray, corners: np.ndarray,
                      wheel_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per wheel-chain contact, the loop position where its traction steps the track's
    tension (-1: none) and whether the wheel is in the loop (then the traction loads its
    axle). A wheel outside the loop presses the track onto the nearest wrapped corner of the
    chain it touches (:meth:`xxbot.statics.model.StaticsModel.edge_under`); the sprocket's
    contacts step nothing."""
    K, n = c_wheel.shape[0], el_is_w.shape[0]
    pos = np.full(K, -1, dtype=np.int64)
    on = np.zeros(K, dtype=np.bool_)
    for k in range(K):
        w = c_wheel[k]
        if w == 0:
            continue
        for j in range(n):
            if el_is_w[j] and el_idx[j] == w:
                pos[k] = j
                on[k] = True
                break
        if not on[k]:
            pos[k] = nearest_wrapped_corner(el_is_w, el_idx, corner_chains, corners, c_chain[k],
                                            wheel_pos[w, 0], wheel_pos[w, 1])
    return pos, on


@numba.njit(cache=True)
def nearest_wrapped_corner(el_is_w: np.ndarray, el_idx: np.ndarray, corner_chains: np.ndarray,
                           corners: np.ndarray, chain: int, cx: float, cz: float) -> int:
    """Loop position of the wrapped corner of terrain chain ``chain`` nearest to the point
    ``(cx, cz)`` (the first of equal ones), -1 if the loop wraps none of that chain's corners."""
    best, best_d = -1, np.inf
    for j in range(el_is_w.shape[0]):
        if not el_is_w[j] and corner_chains[el_idx[j]] == chain:
            dx = corners[el_idx[j], 0] - cx
            dz = corners[el_idx[j], 1] - cz
            dist = math.sqrt(dx * dx + dz * dz)
            if dist < best_d:
                best, best_d = j, dist
    return best


@numba.njit(cache=True)
def _numpy_sum(a: np.ndarray) -> float:
    """``numpy.add.reduce`` of a short contiguous float array, in numpy's order (sequential
    below 8 entries; eight running sums combined pairwise up to 128), so that a loop's length
    is the same to the bit as numpy's."""
    n = a.shape[0]
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i]
        return res
    if n > 128:
        half = n // 2
        half -= half % 8
        return _numpy_sum(a[:half]) + _numpy_sum(a[half:])
    r = np.empty(8)
    for j in range(8):
        r[j] = a[j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[i + j]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True)
def loop_geometry(wheel_centers: np.ndarray, wheel_radii: np.ndarray, corners: np.ndarray,
                  is_w: np.ndarray, idx: np.ndarray, pinch: np.ndarray, lift: np.ndarray):
    """The belt round the elements ``is_w``, ``idx`` of a loop (:func:`elements`, then
    :func:`spans`), with its length: the spans' lengths plus each element's signed radius times
    its wrap (A19 generalised). Returns centres, signed radii, the spans' directions, lengths,
    tangent points, the wraps, the centres' distances and the length."""
    c, rho = elements(wheel_centers, wheel_radii, corners, is_w, idx)
    d, ell, start, end, wrap, dist = spans(c, rho, pinch, lift)
    arc = np.empty(rho.shape[0])
    for j in range(rho.shape[0]):
        arc[j] = rho[j] * wrap[j]
    return c, rho, d, ell, start, end, wrap, dist, _numpy_sum(ell) + _numpy_sum(arc)


@numba.njit(cache=True)
def station_residual(x, s, hessian, smoothing, frame_tables, model, loop_rows, active):
    """:func:`residual` at ``x`` with everything that does not depend on ``x`` held in four
    tuples, as :meth:`xxbot.statics.equilibrium.StationSolver.evaluate` computes it for a
    loop of fixed topology: the frame at ``q = x[:9]`` (:func:`frame_core`, ``frame_tables``
    the tables of :func:`frame_terms`) with the gaps of the candidate contacts
    (:func:`contact_chain_gaps`), the loop round the topology's elements with the pinches'
    lifts taken from ``x`` (:func:`loop_geometry`), the contacts' loop positions
    (:func:`contact_positions`), the arms' rotations, then :func:`residual`.

    ``model``: kappa, weight, body_dof, radii, wheel_body, corners, L_nom, r1,
    span_curvature_min, capstan_den_min, corner_chains, arm_dof, arm_design. ``loop_rows``:
    jac_rows, el_is_w, el_idx, el_body, pin (the spans that are pinches), pin_src (the lift
    unknown of each span, -1: none), p1 (the sprocket's position). ``active``: c_wheel,
    c_chain, st_spring, st_sign, st_bound, hi_arm, hi_sign, hi_bound, hi_grad, pin_span,
    pin_wheel, pin_corner, pin_contact, nc (the number of candidates, track included).
    Returns ``F`` and ``J``."""
    (kappa, weight, body_dof, radii, wheel_body, corners, L_nom, r1, span_curvature_min,
     capstan_den_min, corner_chains, arm_dof, arm_design) = model
    jac_rows, el_is_w, el_idx, el_body, pin, pin_src, p1 = loop_rows
    (c_wheel, c_chain, st_spring, st_sign, st_bound, hi_arm, hi_sign, hi_bound, hi_grad,
     pin_span, pin_wheel, pin_corner, pin_contact, nc) = active
    q = x[:N_DOF]
    (dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel, i_cog,
     weights, body_dof_f, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre, kspring, radii_f,
     seg_a, seg_u, seg_n, seg_len, band_depth, chain_segments) = frame_tables
    (pos, jac, body_ref, lever, wheel_pos, wheel_jac, E, gE, HE, L, gL, HL) = frame_core(
        q, dof_of_body, design_angle, point_body, point_loc, point_piv, i_ref, i_wheel, i_cog,
        weights, body_dof_f, spring_ends, spring_end_bodies, end_sign, Lmax, Fpre, kspring)
    # the gaps of the candidate contacts only: the residual reads no others
    cgap, cnormal, cinterior = contact_chain_gaps(wheel_pos, radii_f, seg_a, seg_u, seg_n,
                                                  seg_len, band_depth, chain_segments,
                                                  c_wheel, c_chain)
    y0 = N_DOF + nc + 1
    n = el_is_w.shape[0]
    y = np.zeros(n)
    for j in range(n):
        if pin_src[j] >= 0:
            y[j] = x[y0 + pin_src[j]]
    c, rho, d, ell, start, end, wrap, dist, length = loop_geometry(
        wheel_pos, radii, corners, el_is_w, el_idx, pin, y)
    c_pos, c_on = contact_positions(c_wheel, c_chain, el_is_w, el_idx, corner_chains, corners,
                                    wheel_pos)
    arm_rot = np.zeros(arm_dof.shape[0])
    if hi_arm.shape[0] > 0:
        for a in range(arm_dof.shape[0]):
            arm_rot[a] = q[arm_dof[a]] - q[2] - arm_design[a]
    F, J, _, _ = residual(
        x, s, hessian, smoothing, kappa, weight, wheel_pos, wheel_jac, body_ref, lever, gE, HE,
        L, gL, HL, cgap, cnormal, cinterior, body_dof, radii, wheel_body, corners, L_nom, r1,
        span_curvature_min, capstan_den_min, jac_rows, el_is_w, el_idx, el_body, c, rho, d,
        ell, wrap, pin, dist, y, length, p1, c_wheel, c_chain, c_pos, c_on, st_spring,
        st_sign, st_bound, hi_arm, hi_sign, hi_bound, hi_grad, arm_rot, pin_span, pin_wheel,
        pin_corner, pin_contact)
    return F, J


@numba.njit(cache=True)
def sane_iterate(x: np.ndarray, q0: np.ndarray, force_limit: float) -> bool:
    """Whether a solve's unknowns ``x`` are finite, its DOFs within 2 (m or rad) of the start
    pose ``q0`` each and its multipliers below ``force_limit`` [N] in size
    (:func:`xxbot.statics.equilibrium._sane`; a NaN in ``q0`` fails, as numpy's maxima do)."""
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return False
    for k in range(N_DOF):
        if not abs(x[k] - q0[k]) < 2.0:
            return False
    bounded = True
    for k in range(N_DOF, x.shape[0]):
        if not abs(x[k]) < force_limit:
            bounded = False
            break
    return bounded


@numba.njit(cache=True)
def scaled_max(F: np.ndarray, weight: float) -> float:
    """``max |F / weight|`` as numpy computes it (not a number when one entry is not)."""
    res = 0.0
    for i in range(F.shape[0]):
        v = abs(F[i] / weight)
        if v != v:
            return v
        if v > res:
            res = v
    return res


@numba.njit(cache=True)
def _step_scale(dx: np.ndarray, y0: int, angle: float, position: float, lift: float) -> float:
    """The factor a Newton step ``dx`` is divided by so that no angle moves more than
    ``angle`` [rad], neither coordinate of A more than ``position`` [m] and no pinch's lift
    more than ``lift`` [rad] (1 when the step is within all three)."""
    a = 0.0
    for k in range(2, N_DOF):
        a = max(a, abs(dx[k]))
    p = max(abs(dx[0]), abs(dx[1]))
    t = 0.0
    for k in range(y0, dx.shape[0]):
        t = max(t, abs(dx[k]))
    big = a / angle
    if p / position > big:
        big = p / position
    if t / lift > big:
        big = t / lift
    if big < 1.0:
        big = 1.0
    return big


@numba.njit(cache=True)
def _merit(F: np.ndarray, weight: float) -> float:
    """``sum((F / weight) ** 2)`` in numpy's order of summation (:func:`_numpy_sum`)."""
    v = np.empty(F.shape[0])
    for i in range(F.shape[0]):
        u = F[i] / weight
        v[i] = u * u
    return _numpy_sum(v)


@numba.njit(cache=True)
def lu_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``A x = b`` by Gaussian elimination with partial pivoting (row swaps on the largest
    entry of each column), written out for the Newton steps' systems of 20-40 unknowns:
    measured 24 Dec, 9.6 against 16.3 us for 32 x 32 through LAPACK's ``dgesv`` (numpy's solve
    in numba, whose call costs more than the elimination at this size). It rounds otherwise
    than LAPACK (tests/test_statics_kernels.py compares the two). Raises ValueError on a
    matrix or right-hand side that is not finite, or on an exactly singular pivot (as numpy's
    solve raises on a singular matrix)."""
    n = A.shape[0]
    for i in range(n):
        if not math.isfinite(b[i]):
            raise ValueError("lu_solve: the right-hand side is not finite")
        for j in range(n):
            if not math.isfinite(A[i, j]):
                raise ValueError("lu_solve: the matrix is not finite")
    M = A.copy()
    x = b.copy()
    row = np.empty(n)
    for k in range(n):
        p = k
        v = abs(M[k, k])
        for i in range(k + 1, n):
            a = abs(M[i, k])
            if a > v:
                v = a
                p = i
        if v == 0.0:
            raise ValueError("lu_solve: the matrix is singular")
        if p != k:
            for j in range(k, n):
                t = M[k, j]
                M[k, j] = M[p, j]
                M[p, j] = t
            t = x[k]
            x[k] = x[p]
            x[p] = t
        inv = 1.0 / M[k, k]
        m = n - k - 1
        for j in range(m):
            row[j] = M[k, k + 1 + j]
        xk = x[k]
        for i in range(k + 1, n):
            f = M[i, k] * inv
            if f != 0.0:
                Mi = M[i, k + 1:]
                for j in range(m):
                    Mi[j] -= f * row[j]
                x[i] -= f * xk
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= M[i, j] * x[j]
        x[i] = acc / M[i, i]
    return x


#: The periods (in iterations) of the cycles :func:`_cycling` looks for.
CYCLE_PERIOD_MIN = 2
CYCLE_PERIOD_MAX = 12


@numba.njit(cache=True)
def _cycling(res: np.ndarray, n: int, rtol: float) -> bool:
    """Whether the last ``p + 1`` of the ``n`` residuals ``res`` each repeat the one ``p``
    iterations before it to ``rtol`` (relative) for a period ``p`` in
    :data:`CYCLE_PERIOD_MIN`..:data:`CYCLE_PERIOD_MAX`: the full steps go round a cycle and
    do not converge (:func:`newton`)."""
    k = n - 1
    for p in range(CYCLE_PERIOD_MIN, CYCLE_PERIOD_MAX + 1):
        if k - 2 * p < 0:
            break
        repeats = True
        for j in range(p + 1):
            a = res[k - j]
            if not abs(a - res[k - j - p]) <= rtol * abs(a):
                repeats = False
                break
        if repeats:
            return True
    return False


@numba.njit(cache=True)
def newton(x0, s, max_iter, damped, smoothing, force_tol, kink_res, alpha_min, stall_step,
           stall_iterations, smooth_stall_iterations, smooth_stall_decrease, cycle_rtol,
           frame_tables, model, loop_rows, active, pull, q_pull):
    """The compiled Newton iterations on :func:`station_residual` from ``x0``, the loop's
    topology held fixed (:meth:`xxbot.statics.equilibrium.StationSolver._newton_full` and
    ``_newton_damped`` document them).

    * ``damped`` False: full steps, each limited to 0.3 rad, 0.1 m and 0.2 rad of lift, at
      most ``max_iter`` evaluations; near a solution on a kink of the problem, where the
      iterates alternate between its two sides, the mean of the last two Jacobians is used
      (below ``kink_res``, where the residual fell by less than half). ``x0`` is handed back
      when it does not converge. ``cycle_rtol`` > 0: a run whose residuals go round a cycle
      (:func:`_cycling`) stops there, not converged, as it would at ``max_iter``.
    * ``damped`` True: steps limited to 0.1 rad, 0.03 m and 0.05 rad, backtracked on
      ``|F / W|^2`` (Armijo 1e-4, halving down to ``alpha_min``; ``smoothing``: of the
      Fischer-Burmeister function), with the stall tests of ``stall_step`` /
      ``stall_iterations`` and, smoothed, ``smooth_stall_iterations`` /
      ``smooth_stall_decrease``; the last iterate is handed back.

    The residual is evaluated at one place only (each call site would compile its whole chain
    again), always with its Jacobian: the residual does not depend on whether the Jacobian is
    taken, so an accepted trial point's evaluation is the next iterate's. ``max_iter`` 0: the
    evaluation at ``x0`` only (:meth:`xxbot.statics.equilibrium.StationSolver.evaluate`, which
    so shares this compiled chain). ``pull`` > 0 [N per m or rad]: a viscous force
    ``-pull (q - q_pull)`` added to the generalised forces of z_A and the seven angles (the
    rows are the forces on the robot, ``-grad E`` plus the constraints' and the track's), the
    implicit step of an overdamped motion from ``q_pull`` (:func:`xxbot.statics.climb._relaxed`);
    0: none. Returns ``(x, converged, iterations, evaluations, F, J)``, ``F`` and ``J`` at the
    last point evaluated."""
    weight = model[1]
    y0 = N_DOF + active[13] + 1
    n_unknown = x0.shape[0]
    x = x0.copy()
    xe = x
    n_eval = 0
    it = 0
    F = np.empty(0)
    J = np.empty((0, 0))
    dx = np.empty(0)
    # full steps
    res_prev = math.inf
    history = np.empty(max(max_iter, 1))
    J_prev = np.empty((0, 0))
    have_prev = False
    # damped
    trial = False  # xe is a trial point of the line search (else the start)
    phi = 0.0
    alpha = 1.0
    short = 0
    merits = [0.0]
    while True:
        Fe, Je = station_residual(xe, s, True, smoothing, frame_tables, model, loop_rows,
                                  active)
        if pull > 0.0:
            for k in range(1, N_DOF):
                Fe[k] -= pull * (xe[k] - q_pull[k])
                Je[k, k] -= pull
        n_eval += 1
        if max_iter == 0:
            return x0.copy(), False, 0, n_eval, Fe, Je
        if not damped:
            if n_eval > 1 and not np.isfinite(Fe).all():
                return x0.copy(), False, max_iter, n_eval, Fe, Je
            x, F, J = xe, Fe, Je
            it += 1
            res = scaled_max(F, weight)
            if res < force_tol:
                return x, True, it - 1, n_eval, Fe, Je
            history[it - 1] = res
            if it == max_iter or (cycle_rtol > 0.0 and _cycling(history, it, cycle_rtol)):
                return x0.copy(), False, max_iter, n_eval, Fe, Je
            if have_prev and res < kink_res and res > 0.5 * res_prev:
                dx = lu_solve(0.5 * (J + J_prev), -F)
            else:
                dx = lu_solve(J, -F)
            J_prev, res_prev, have_prev = J, res, True
            if not np.isfinite(dx).all():
                return x0.copy(), False, max_iter, n_eval, Fe, Je
            xe = x + dx / _step_scale(dx, y0, 0.3, 0.1, 0.2)
            continue
        if not trial:
            F, J = Fe, Je
            phi = _merit(F, weight)
            merits[0] = phi
            it = 1
        else:
            phin = _merit(Fe, weight)
            if not (math.isfinite(phin) and phin <= (1 - 1e-4 * alpha) * phi):
                alpha *= 0.5
                if alpha < alpha_min:
                    return x, False, it, n_eval, Fe, Je
                xe = x + alpha * dx
                continue
            short = short + 1 if alpha < stall_step else 0
            x, phi, F, J = xe, phin, Fe, Je
            merits.append(phi)
            it += 1
            if it > max_iter:
                return x, scaled_max(F, weight) < force_tol, max_iter, n_eval, Fe, Je
        # damped iteration `it` from x
        if scaled_max(F, weight) < force_tol:
            return x, True, it - 1, n_eval, Fe, Je
        if short >= stall_iterations:
            return x, False, it, n_eval, Fe, Je
        if (smoothing > 0 and len(merits) > smooth_stall_iterations
                and phi > smooth_stall_decrease * merits[-1 - smooth_stall_iterations]):
            return x, False, it, n_eval, Fe, Je
        try:
            dx = lu_solve(J, -F)
        except Exception:  # singular: numpy's least-squares step (its default rcond)
            dx = np.linalg.lstsq(J, -F, rcond=np.finfo(np.float64).eps * n_unknown)[0]
        if not np.isfinite(dx).all():
            return x, False, it, n_eval, Fe, Je
        dx = dx / _step_scale(dx, y0, 0.1, 0.03, 0.05)
        alpha = 1.0
        xe = x + alpha * dx
        trial = True


@numba.njit(cache=True)
def energy_and_constraints(q, frame_tables, radii, corners, lo_row, hi_row, excluded,
                           rim_tol, cross_tol, pinch_gap, wheel_body, L_nom, Lmax, Lmin,
                           arm_dof, arm_design, hinge_arms, rot_lo, rot_hi, g_rot, body_dof,
                           span_curvature_min):
    """The minimum-energy problem at ``q`` (:meth:`xxbot.statics.equilibrium.StationSolver.
    energy_constraints`, which documents it): the energy of eq. 10 with its gradient, and the
    inequality constraints ``g(q) >= 0`` with their Jacobian, scaled: the track on its taut
    path (:func:`taut_loop`, the near pinches at zero lift) no longer than nominal, every
    wheel-chain gap, both spring stops and both stops of each hinge with a range
    (``hinge_arms``, ``g_rot`` their constant rotation gradients). Returns ``(E, gE, val,
    jac)``."""
    (pos, jac_all, body_ref, lever, wheel_pos, wheel_jac, E, gE, HE, L, gL, HL, cgap,
     cnormal, cclosest, cinterior) = frame_terms(q, *frame_tables)
    is_w, idx = taut_loop(wheel_pos, radii, corners, lo_row, hi_row, excluded, rim_tol,
                          cross_tol)
    n = is_w.shape[0]
    # the pinches a solve would start with (model.near_pinches), at zero lift
    pin = near_pinch_spans(is_w, idx, wheel_pos, radii, corners, pinch_gap)
    lift = np.zeros(n)
    c, rho, d, ell, start, end, wrap, dist, length = loop_geometry(
        wheel_pos, radii, corners, is_w, idx, pin, lift)
    jac_rows = np.empty(n, dtype=np.int64)
    el_body = np.empty(n, dtype=np.int64)
    for j in range(n):
        jac_rows[j] = idx[j] if is_w[j] else 8
        el_body[j] = wheel_body[idx[j]] if is_w[j] else -1
    qs, _ = span_pulls(wheel_jac, jac_rows, el_body, c, rho, d, ell, pin, dist, lift,
                       body_ref, lever, body_dof, span_curvature_min, False)
    g_track = qs[0].copy()
    for j in range(1, n):
        for k in range(N_DOF):
            g_track[k] += qs[j, k]
    for j in range(n):
        if pin[j]:
            q_len, _, _ = pinch_terms(wheel_jac, jac_rows, c, rho, dist, lift, j)
            for k in range(N_DOF):
                g_track[k] += q_len[k] - qs[j, k]
    n_w, n_c = cgap.shape
    n_sp, n_h = L.shape[0], hinge_arms.shape[0]
    m = 1 + n_w * n_c + 2 * n_sp + 2 * n_h
    val = np.empty(m)
    jac = np.empty((m, N_DOF))
    val[0] = 1e3 * (L_nom - length)
    for k in range(N_DOF):
        jac[0, k] = 1e3 * g_track[k]
    r = 1
    for w in range(n_w):
        for ch in range(n_c):
            finite = math.isfinite(cgap[w, ch])
            val[r] = 1e3 * (cgap[w, ch] if finite else 1.0)
            f = 1.0 if finite else 0.0
            for k in range(N_DOF):
                jac[r, k] = 1e3 * ((cnormal[w, ch, 0] * wheel_jac[w, 0, k]
                                    + cnormal[w, ch, 1] * wheel_jac[w, 1, k]) * f)
            r += 1
    for i in range(n_sp):
        val[r + i] = 1e3 * (Lmax[i] - L[i])
        val[r + n_sp + i] = 1e3 * (L[i] - Lmin[i])
        for k in range(N_DOF):
            jac[r + i, k] = -1e3 * gL[i, k]
            jac[r + n_sp + i, k] = 1e3 * gL[i, k]
    r += 2 * n_sp
    for i in range(n_h):
        a = hinge_arms[i]
        rot = q[arm_dof[a]] - q[2] - arm_design[a]
        val[r + i] = rot - rot_lo[a]
        val[r + n_h + i] = rot_hi[a] - rot
        for k in range(N_DOF):
            jac[r + i, k] = g_rot[i, k]
            jac[r + n_h + i, k] = -g_rot[i, k]
    return E, gE, val, jac


@numba.njit(cache=True)
def outline_clearance(poly, seg_a, seg_b, seg_u, seg_n, seg_len, verts):
    """Smallest signed distance between a closed outline ``poly`` (P, 2) and the terrain
    (its segments ``seg_*`` and vertices ``verts``): the nearest pair of an outline vertex and
    a terrain segment or of a terrain vertex and an outline edge, negative when an outline
    vertex lies below a terrain segment that spans its X (left to right) and projects onto it,
    or a terrain vertex lies inside the outline
    (:func:`xxbot.statics.equilibrium.body_clearance`)."""
    n_p, n_s = poly.shape[0], seg_a.shape[0]
    best = math.inf
    below = False
    for p in range(n_p):
        on_some = False
        under_some = False
        for s in range(n_s):
            rx, rz = poly[p, 0] - seg_a[s, 0], poly[p, 1] - seg_a[s, 1]
            t_raw = rx * seg_u[s, 0] + rz * seg_u[s, 1]
            t = min(max(t_raw, 0.0), seg_len[s])
            ex, ez = rx - t * seg_u[s, 0], rz - t * seg_u[s, 1]
            best = min(best, math.sqrt(ex * ex + ez * ez))
            if 0.0 <= t_raw <= seg_len[s]:
                on_some = True
            if (seg_a[s, 0] <= poly[p, 0] and seg_b[s, 0] >= poly[p, 0] and seg_u[s, 0] > 0
                    and rx * seg_n[s, 0] + rz * seg_n[s, 1] < 0):
                under_some = True
        if on_some and under_some:
            below = True
    for e in range(n_p):
        ax, az = poly[e, 0], poly[e, 1]
        bx, bz = poly[(e + 1) % n_p, 0] - ax, poly[(e + 1) % n_p, 1] - az
        lab = math.sqrt(bx * bx + bz * bz)
        ux, uz = bx / lab, bz / lab
        for v in range(verts.shape[0]):
            rx, rz = verts[v, 0] - ax, verts[v, 1] - az
            t = min(max(rx * ux + rz * uz, 0.0), lab)
            ex, ez = rx - t * ux, rz - t * uz
            best = min(best, math.sqrt(ex * ex + ez * ez))
    if not below:
        inside = point_in_polygon(verts, poly)
        for v in range(inside.shape[0]):
            if inside[v]:
                below = True
    return -best if below else best


@numba.njit(cache=True)
def near_pinch_spans(is_w: np.ndarray, idx: np.ndarray, wheel_pos: np.ndarray,
                     radii: np.ndarray, corners: np.ndarray, pinch_gap: float) -> np.ndarray:
    """Per span of a loop (elements ``is_w``, ``idx``): whether it joins a wheel other than
    the sprocket and a step edge within ``pinch_gap`` of the wheel's rim (a pinch a solve
    starts with: :func:`xxbot.statics.model.near_pinches`)."""
    n = is_w.shape[0]
    pin = np.zeros(n, dtype=np.bool_)
    for j in range(n):
        b = (j + 1) % n
        if is_w[j] == is_w[b]:
            continue
        w, e = (idx[j], idx[b]) if is_w[j] else (idx[b], idx[j])
        if w == 0:
            continue
        dx = corners[e, 0] - wheel_pos[w, 0]
        dz = corners[e, 1] - wheel_pos[w, 1]
        if math.sqrt(dx * dx + dz * dz) - radii[w] < pinch_gap:
            pin[j] = True
    return pin


@numba.njit(cache=True)
def contact_forces(c_wheel, c_chain, N, mu, T_up, normal, closest, radii, el_is_w, el_idx,
                   wrap, p1, corner_chains, corners, wheel_pos, capstan_den_min, d, centers):
    """The terrain's forces of a solution and the track's tensions
    (:func:`xxbot.statics.equilibrium.build_equilibrium`, which documents them): per contact
    ``k`` (wheel, chain, normal force ``N[k]``, zero: not loaded) its normal force along the
    chain's normal and, on a wheel the track wraps (not the sprocket), the traction
    ``mu N`` along the terrain, which steps the track's tension up across the wheel (eq. 18);
    a wheel outside the loop presses the track onto the nearest wrapped corner of its chain,
    whose tension the friction ``mu N`` steps there, the share :func:`press_share` of it before
    the edge's capstan factor and the rest after it. Going round the loop from the sprocket
    (``p1``) the tension starts at ``T_up``, is multiplied at each step edge by the capstan
    factor of its deflection (eqs. 19-20 with friction) and stepped at each wheel. ``d``,
    ``centers``: the loop's span directions and element centres.

    Returns
    -------
    tuple
        Per wheel the terrain force ``(8, 2)``, the sum of its normal forces ``(8,)`` and the
        moment of its tractions about the axle ``(8,)``; the span tensions in loop order
        ``(n,)``; the traction (force ``(2,)`` and moment about the origin), the sum of the
        tractions' contact points weighted by their normal forces ``(2,)``; per contact
        whether it carries traction ``(K,)``; and per wheel the point of its rim where its
        terrain force acts (the one that gives the moment of its tractions; of the two, the
        nearer to the mean normal of its contacts) ``(8, 2)`` and whether it has one (a
        loaded wheel) ``(8,)``.
    """
    n_w = wheel_pos.shape[0]
    n = el_is_w.shape[0]
    K = c_wheel.shape[0]
    step = np.zeros(n)
    step_before = np.zeros(n)  # at an edge, before its capstan factor
    ground = np.zeros((n_w, 2))
    normal_mag = np.zeros(n_w)
    moment = np.zeros(n_w)
    traction = np.zeros(2)
    traction_moment = 0.0
    cp_sum = np.zeros(2)
    carries = np.zeros(K, dtype=np.bool_)
    for k in range(K):
        w, sg = c_wheel[k], c_chain[k]
        Nk = N[k]
        if Nk == 0.0:
            continue
        n0, n1 = normal[w, sg, 0], normal[w, sg, 1]
        pos = -1
        for j in range(n):
            if el_is_w[j] and el_idx[j] == w:
                pos = j
                break
        if w != 0 and pos < 0:
            pe = nearest_wrapped_corner(el_is_w, el_idx, corner_chains, corners, sg,
                                        wheel_pos[w, 0], wheel_pos[w, 1])
            if pe >= 0:
                jin = (pe - 1) % n
                al = press_share(wheel_pos[w, 0] - centers[pe, 0],
                                 wheel_pos[w, 1] - centers[pe, 1], d[jin, 0], d[jin, 1],
                                 d[pe, 0], d[pe, 1])[0]
                step_before[pe] += al * (mu * Nk)
                step[pe] += (1.0 - al) * (mu * Nk)
        f_t = mu * Nk if (w != 0 and pos >= 0) else 0.0
        t0, t1 = n1, -n0  # the terrain's direction: minus the normal turned by +90 degrees
        ground[w, 0] += Nk * n0 + f_t * t0
        ground[w, 1] += Nk * n1 + f_t * t1
        normal_mag[w] += Nk
        moment[w] += radii[w] * f_t
        if f_t != 0.0:
            step[pos] += f_t
            traction[0] += f_t * t0
            traction[1] += f_t * t1
            traction_moment += (closest[w, sg, 0] * f_t * t1 - closest[w, sg, 1] * f_t * t0)
            cp_sum[0] += Nk * closest[w, sg, 0]
            cp_sum[1] += Nk * closest[w, sg, 1]
            carries[k] = True
    tension = np.zeros(n)
    T = T_up
    for i in range(n):
        j = (p1 + i) % n
        if i > 0:
            if not el_is_w[j]:
                T = (T + step_before[j]) * _capstan(mu, math.tan(0.5 * max(-wrap[j], 0.0)),
                                                    capstan_den_min)
            T += step[j]
        tension[j] = T
    # each wheel's terrain force acts at the point of its rim that gives the moment of its
    # contact forces (the contact point itself when there is one contact)
    point = np.zeros((n_w, 2))
    has_point = np.zeros(n_w, dtype=np.bool_)
    for w in range(n_w):
        Fx, Fy = ground[w, 0], ground[w, 1]
        Fn = math.sqrt(Fx * Fx + Fy * Fy)
        if normal_mag[w] == 0.0 or Fn == 0.0:
            continue
        nx = ny = 0.0
        for k in range(K):
            if c_wheel[k] == w and N[k] > 0:
                nx += N[k] * normal[w, c_chain[k], 0]
                ny += N[k] * normal[w, c_chain[k], 1]
        nn = max(math.sqrt(nx * nx + ny * ny), 1e-300)
        nx, ny = nx / nn, ny / nn
        r = radii[w]
        # rim point c - r u with cross(-r u, F) = moment: cross(u, F) = -moment / r
        sin_a = min(max(-moment[w] / (r * Fn), -1.0), 1.0)
        cos_a = math.sqrt(max(0.0, 1.0 - sin_a * sin_a))
        fx, fy = Fx / Fn, Fy / Fn
        # u = cos_a fh + sin_a * (fh turned by -90 deg): of the two roots, the one nearest the
        # mean contact normal (the first of equals)
        ux, uy = cos_a * fx + sin_a * fy, cos_a * fy - sin_a * fx
        vx, vy = -cos_a * fx + sin_a * fy, -cos_a * fy - sin_a * fx
        if vx * nx + vy * ny > ux * nx + uy * ny:
            ux, uy = vx, vy
        point[w, 0] = wheel_pos[w, 0] - r * ux
        point[w, 1] = wheel_pos[w, 1] - r * uy
        has_point[w] = True
    return (ground, normal_mag, moment, tension, traction, traction_moment, cp_sum, carries,
            point, has_point)


@numba.njit(cache=True)
def round_clean(el_is_w, el_idx, wrap, start, d, ell, pin_w, pin_e, wheel_pos, radii, corners,
                corner_chains, gap, interior, c_wheel, c_chain, lam_c, contact_mask, L, L_max,
                L_min, stop_mask, q, arm_dof, arm_design, hinge_arms, rot_lo, rot_hi,
                hinge_mask, lo_row, hi_row, excluded, keep_tol, cross_accept_tol, feas_tol,
                corner_rim_tol, cross_tol, on_corner_tol, margin):
    """Whether a converged Newton round of :meth:`xxbot.statics.equilibrium.StationSolver.solve`
    is consistent, so that the solve ends there: no defect of the held loop
    (:meth:`xxbot.statics.model.StaticsModel.topology_defects`: no wheel wrapped the wrong way
    beyond ``keep_tol``, no edge released, no wheel outside the loop crossing a span by more
    than ``cross_accept_tol``, no pinch off its corner, nothing of the taut path at the pose
    missing from the loop but a wheel that only touches a span), no loaded contact of a wheel
    outside the loop on a tread or riser, and no violated constraint that is not a candidate
    (:meth:`~xxbot.statics.equilibrium.StationSolver.violations`: a wheel-chain gap below
    ``-feas_tol``, a spring or hinge beyond a stop).

    The same tests on the same numbers, with one exception: a pinch's "on its corner" test,
    whose corner distance is computed here and not by numpy's norm, must pass by ``margin``
    more. False is only ever a reason to run those functions (which say why); True means they
    would find nothing."""
    n = el_is_w.shape[0]
    for k in range(n):
        if el_is_w[k] and el_idx[k] != 0 and wrap[k] < -keep_tol:
            return False
        if not el_is_w[k] and wrap[k] > keep_tol:
            return False
    n_w = wheel_pos.shape[0]
    # the deepest crossing of each wheel outside the loop (1.0: none recorded, as the dict's
    # default in topology_defects)
    depth = np.ones(n_w)
    in_loop = np.zeros(n_w, dtype=np.bool_)
    for k in range(n):
        if el_is_w[k]:
            in_loop[el_idx[k]] = True
    for w in range(n_w):
        if in_loop[w]:
            continue
        _, dw = deepest_crossing(float(wheel_pos[w, 0]), float(wheel_pos[w, 1]),
                                 float(radii[w]), start, d, ell)
        if dw > -1.0:
            depth[w] = dw
            if dw > cross_accept_tol:
                return False
    for p in range(pin_w.shape[0]):
        w, e = pin_w[p], pin_e[p]
        dx = corners[e, 0] - wheel_pos[w, 0]
        dz = corners[e, 1] - wheel_pos[w, 1]
        corner_gap = math.sqrt(dx * dx + dz * dz) - radii[w]
        if not gap[w, corner_chains[e]] >= corner_gap - on_corner_tol + margin:
            return False
    f_is_w, f_idx = taut_loop(wheel_pos, radii, corners, lo_row, hi_row, excluded,
                              corner_rim_tol, cross_tol)
    for k in range(f_is_w.shape[0]):
        if _in_loop(el_is_w, el_idx, n, f_is_w[k], f_idx[k]):
            continue
        if not (f_is_w[k] and depth[f_idx[k]] <= cross_accept_tol):
            return False
    for k in range(c_wheel.shape[0]):
        w = c_wheel[k]
        if lam_c[k] > 0 and interior[w, c_chain[k]] and not in_loop[w]:
            return False
    for w in range(gap.shape[0]):
        for c in range(gap.shape[1]):
            if gap[w, c] < -feas_tol and not contact_mask[w, c]:
                return False
    for k in range(L.shape[0]):
        if L[k] > L_max[k] + feas_tol and not stop_mask[k, 0]:
            return False
        if L[k] < L_min[k] - feas_tol and not stop_mask[k, 1]:
            return False
    for a in hinge_arms:
        rot = q[arm_dof[a]] - q[2] - arm_design[a]
        if rot > rot_hi[a] + feas_tol and not hinge_mask[a, 0]:
            return False
        if rot < rot_lo[a] - feas_tol and not hinge_mask[a, 1]:
            return False
    return True


@numba.njit(cache=True)
def edge_reactions(el_is_w, d, centers, tension, traction, traction_moment, cp_sum, thr,
                   c_wheel, carries, normal_mag):
    """The step edges' reactions and the traction's point of application, after
    :func:`contact_forces` (:func:`xxbot.statics.equilibrium.build_equilibrium`).

    At each step edge the track wraps (element ``j``, spans ``j - 1`` in and ``j`` out, eqs.
    19-22) the reaction is ``R = T_in d_in - T_out d_out``; its normal part is along the
    bisector ``d_in - d_out``, and its tangential part (the edge's friction, above ``thr``)
    joins the ``traction`` with its moment about the origin and, weighted by the normal force,
    its point. The traction acts on the line through the normal-force-weighted centre of its
    contacts (the loaded wheels that carry it, ``carries``, each once, and those edges) that
    gives its moment. Every product and sum is written out in the order of the numpy
    expressions it replaced (2-vector dot products and norms included), so the numbers are
    the same to the last bit.

    Returns ``(edge_at, edge_force (k, 2), edge_normal (k,), edge_carries (k,), traction (2,),
    traction_moment, has_point, point (2,))``: ``edge_at`` the edges' loop positions,
    ``has_point`` False when nothing carries the traction or it vanishes (the caller then
    puts it at A)."""
    n = el_is_w.shape[0]
    k_edge = 0
    for j in range(n):
        if not el_is_w[j]:
            k_edge += 1
    edge_at = np.empty(k_edge, dtype=np.int64)
    force = np.empty((k_edge, 2))
    normal = np.empty(k_edge)
    edge_carries = np.zeros(k_edge, dtype=np.bool_)
    tx, tz = traction[0], traction[1]
    cx, cz = cp_sum[0], cp_sum[1]
    n_edge_sum = 0.0
    k = 0
    for j in range(n):
        if el_is_w[j]:
            continue
        jm = (j - 1) % n
        t_in, t_out = tension[jm], tension[j]
        rx = t_in * d[jm, 0] - t_out * d[j, 0]
        rz = t_in * d[jm, 1] - t_out * d[j, 1]
        bx, bz = d[jm, 0] - d[j, 0], d[jm, 1] - d[j, 1]
        nrm = max(math.sqrt(bx * bx + bz * bz), 1e-300)
        nbx, nbz = bx / nrm, bz / nrm
        rn = rx * nbx + rz * nbz
        edge_at[k] = j
        force[k, 0], force[k, 1] = rx, rz
        normal[k] = rn
        fx, fz = rx - rn * nbx, rz - rn * nbz
        if math.sqrt(fx * fx + fz * fz) > thr:
            edge_carries[k] = True
            tx, tz = tx + fx, tz + fz
            px, pz = centers[j, 0], centers[j, 1]
            traction_moment += px * fz - pz * fx
            cx, cz = cx + rn * px, cz + rn * pz
            n_edge_sum += rn
        k += 1
    any_wheel = False
    for i in range(carries.shape[0]):
        if carries[i]:
            any_wheel = True
    has_point = False
    point = np.zeros(2)
    t_norm = math.sqrt(tx * tx + tz * tz)
    if (any_wheel or edge_carries.any()) and t_norm > 0:
        has_point = True
        seen = np.zeros(normal_mag.shape[0], dtype=np.bool_)
        wheels_n = 0.0
        for i in range(carries.shape[0]):
            w = c_wheel[i]
            if carries[i] and not seen[w]:
                seen[w] = True
                wheels_n += normal_mag[w]
        den = max(wheels_n + n_edge_sum, 1e-300)
        c0x, c0z = cx / den, cz / den
        nhx, nhz = -tz / t_norm, tx / t_norm
        beta = ((c0x * tz - c0z * tx) - traction_moment) / t_norm
        point[0], point[1] = c0x + beta * nhx, c0z + beta * nhz
    return (edge_at, force, normal, edge_carries, np.array([tx, tz]), traction_moment,
            has_point, point)


@numba.njit(cache=True)
def station_forces(c_wheel, c_chain, N, mu, T_up, normal, closest, radii, el_is_w, el_idx, wrap,
                   p1, corner_chains, corners, wheel_pos, den_min, d, centers, thr):
    """:func:`contact_forces` then :func:`edge_reactions`, in one call, returning what the
    result reports (:func:`xxbot.statics.equilibrium.build_equilibrium`): the wheels' ground
    forces, normal forces, the span tensions, which contacts carry traction, the wheels' force
    points (and whether each has one), the step edges' loop positions, forces, normal forces
    and which carry traction, the traction, whether it has a point, and that point. The
    intermediate arrays stay compiled (each array handed back to Python costs its boxing)."""
    (ground, normal_mag, _, tension, traction, traction_moment, cp_sum, carries, cpoint,
     has_cpoint) = contact_forces(c_wheel, c_chain, N, mu, T_up, normal, closest, radii,
                                  el_is_w, el_idx, wrap, p1, corner_chains, corners, wheel_pos,
                                  den_min, d, centers)
    (edge_at, edge_force, edge_normal, edge_carries, traction, _, has_point,
     traction_pt) = edge_reactions(el_is_w, d, centers, tension, traction, traction_moment,
                                   cp_sum, thr, c_wheel, carries, normal_mag)
    return (ground, normal_mag, tension, carries, cpoint, has_cpoint, edge_at, edge_force,
            edge_normal, edge_carries, traction, has_point, traction_pt)


@numba.njit(cache=True)
def taut_path(wheel_centers, wheel_radii, corners, lo_row, hi_row, excluded, rim_tol, cross_tol,
              pinch_gap, pinches):
    """:func:`taut_loop`'s elements and, with ``pinches``, the spans that
    :func:`near_pinch_spans` marks (their indices in loop order; none without), in one call
    (:func:`xxbot.statics.model.taut_topology`)."""
    is_w, idx = taut_loop(wheel_centers, wheel_radii, corners, lo_row, hi_row, excluded,
                          rim_tol, cross_tol)
    if not pinches:
        return is_w, idx, np.empty(0, dtype=np.int64)
    return is_w, idx, np.flatnonzero(near_pinch_spans(is_w, idx, wheel_centers, wheel_radii,
                                                      corners, pinch_gap))


@numba.njit(cache=True)
def clearance_at(q, dof_of_body, design_angle, point_body, point_loc, point_piv, seg_a, seg_b,
                 seg_u, seg_n, seg_len, verts):
    """:func:`outline_clearance` of the outline polygon whose points' tables follow ``q``
    (:func:`~xxbot.kinematics.kernels.points_and_jacobian`, the positions only), in one call
    (:func:`xxbot.statics.equilibrium.body_clearance`)."""
    poly, _ = points_and_jacobian(q, dof_of_body, design_angle, point_body, point_loc,
                                  point_piv)
    return outline_clearance(poly, seg_a, seg_b, seg_u, seg_n, seg_len, verts)


@numba.njit(cache=True)
def station_record(c_wheel, c_chain, N, mu, T_up, normal, closest, radii, el_is_w, el_idx, wrap,
                   p1, corner_chains, corners, wheel_pos, den_min, d, centers, thr, pos, q,
                   spring_length, stop_force, i_wheel, i_anchor_a, i_anchor_b, i_pivot, i_cog,
                   arm_dof, arm_design, preload, stiffness, max_length, has_outline,
                   dof_of_body, design_angle, point_body, point_loc, point_piv, seg_a, seg_b,
                   seg_u, seg_n, seg_len, verts):
    """:func:`station_forces`, then what else the result records of the station
    (:func:`xxbot.statics.equilibrium.build_equilibrium`), in one call: the rows ``i_wheel``
    of the points ``pos`` (the wheel centres), the step edges' points (rows of the loop's
    ``centers``), the springs' anchors (rows ``i_anchor_a``, ``i_anchor_b``), their forces
    (eq. 10 at ``spring_length`` plus the stops' ``stop_force``), the arms' rotations from
    ``q`` (:meth:`~xxbot.statics.model.StaticsModel.arm_rotations`), the hinges (rows
    ``i_pivot``), the centres of gravity (rows ``i_cog``) and, with ``has_outline``, the
    subframe's clearance (:func:`clearance_at`; inf without). The same values as numpy's."""
    forces = station_forces(c_wheel, c_chain, N, mu, T_up, normal, closest, radii, el_is_w,
                            el_idx, wrap, p1, corner_chains, corners, wheel_pos, den_min, d,
                            centers, thr)
    edge_at = forces[6]
    edge_point = np.empty((edge_at.shape[0], 2))
    for e in range(edge_at.shape[0]):
        edge_point[e, 0], edge_point[e, 1] = centers[edge_at[e], 0], centers[edge_at[e], 1]
    n_s = spring_length.shape[0]
    spring_force = np.empty(n_s)
    for s in range(n_s):
        spring_force[s] = (preload[s] + stiffness[s] * (max_length[s] - spring_length[s])
                           + stop_force[s])
    rotation = np.empty(arm_dof.shape[0])
    for a in range(arm_dof.shape[0]):
        rotation[a] = q[arm_dof[a]] - q[2] - arm_design[a]
    clearance = math.inf
    if has_outline:
        clearance = clearance_at(q, dof_of_body, design_angle, point_body, point_loc,
                                 point_piv, seg_a, seg_b, seg_u, seg_n, seg_len, verts)
    return forces + (_rows_of(pos, i_wheel), edge_point, _rows_of(pos, i_anchor_a),
                     _rows_of(pos, i_anchor_b), spring_force, rotation, _rows_of(pos, i_pivot),
                     _rows_of(pos, i_cog), clearance)


@numba.njit(cache=True)
def _rows_of(a, rows):
    """``a[rows]`` of a ``(n, 2)`` array."""
    out = np.empty((rows.shape[0], 2))
    for i in range(rows.shape[0]):
        out[i, 0], out[i, 1] = a[rows[i], 0], a[rows[i], 1]
    return out
