"""Independent audit of an equilibrium: from the reported positions and forces only.

Nothing of the solver is reused: the audit takes the :class:`~xxbot.statics.result.Equilibrium`
(wheel centres, track spans with their tensions, ground forces at the contact points, edge
forces, spring anchors and forces, body weights and centres of gravity), the robot description
(radii, spring laws, masses) and the terrain's own distance function, and checks

* the force and moment balance of each of the seven bodies (SF, FSA, BFF, BFR, BRF, BRR, RSA;
  wheels with the body that carries them; the sprocket's couple on SF is there through the two
  spans pulling W1 at their tangent points). The hinge reactions at D, F, V, E are unknowns:
  each arm's force balance gives its hinge reaction, which then loads SF; so the arm moment
  balances about the hinges and SF's three equations are the nine checks (Appendix C, A20-A27);
* each free-running wheel's moment about its axle (W2..W8: a tension jump must be matched by
  the traction there, eq. 18) and each step edge's piece of track (eqs. 19-20);
* the track length (spans plus arcs, A13-A19) against the nominal length (eq. 9), the tangency
  of the spans, tensions >= 0;
* penetration of the wheels and of the track into the terrain, and of the wheels through the
  track (a wheel the track does not wrap must lie inside its loop); contact forces only where the
  wheel touches, pointing out of the terrain; spring forces obeying eq. 10 within the stops;
* the hinge stops: each arm's rotation (from the DOFs and its design angle) within its
  ``rotation_range``, a stop moment only on a stop and pushing the arm back into the range; the
  stop moment is an internal couple, on the arm and (opposite) on SF, in the body balances.

Tolerances: force residuals below ``1e-6`` of the weight, moments below ``1e-6`` of the weight
times 1 m, track length within ``1e-9`` m of nominal when taut, penetration below ``1e-7`` m.
"""

from __future__ import annotations

import math

import numpy as np

from xxbot.description.robot import ARM_PIVOT_NAME, BODY_DOF, BODY_NAMES, WHEEL_BODY, Robot
from xxbot.statics.result import Audit, Equilibrium

FORCE_REL_TOL = 1e-6
LENGTH_TOL = 1e-9
#: Hinge rotation tolerance [rad].
ANGLE_TOL = 1e-9
PENETRATION_TOL = 1e-7
#: A span shorter than this is a pinch (wheel pressing an edge through the track) [m]: its
#: direction is the wheel's tangent, not the difference of its end points.
PINCH_LENGTH = 1e-9
#: A wheel the track passes tangentially may show a wrap of this order of the wrong sign [rad].
WRAP_TOL = 1e-5


def _pinched_direction(sp, wheel: dict) -> np.ndarray:
    """Direction of a span of (almost) zero length: a wheel pressing a step edge through the
    track, which leaves the wheel at the edge. It is the wheel's clockwise tangent there."""
    for name, p in ((sp.start_of, sp.start), (sp.end_of, sp.end)):
        if name in wheel:
            r = np.asarray(p, float) - np.asarray(wheel[name].center, float)
            n = float(np.linalg.norm(r))
            if n > 0:
                return np.array([r[1], -r[0]]) / n
    return np.zeros(2)


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _terrain_distance(terrain, pts: np.ndarray) -> np.ndarray:
    if hasattr(terrain, "distance"):
        return np.asarray(terrain.distance(pts).distance, dtype=float)
    raise TypeError("the audit needs a Terrain with a distance() method")


def audit(robot: Robot, terrain, eq: Equilibrium) -> Audit:
    """Check one equilibrium (see the module docstring). Never raises for a physical failure."""
    W = robot.weight
    ftol = FORCE_REL_TOL * W
    mtol = FORCE_REL_TOL * W * 1.0
    failures: list[str] = []
    forces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {b: [] for b in BODY_NAMES}
    wheel = {w.name: w for w in eq.wheels}
    # gravity
    for b in eq.bodies:
        forces[b.name].append((np.array([0.0, -b.weight]), np.asarray(b.cog, float)))
    wsum = sum(b.weight for b in eq.bodies)
    if abs(wsum - W) > 1e-9 * W:
        failures.append(f"body weights add up to {wsum:.6f} N, not {W:.6f} N")
    # track spans pulling the wheels at their tangent points
    wheel_moment: dict[str, float] = {w.name: 0.0 for w in eq.wheels}
    span_dirs = []
    for sp in eq.track.spans:
        a, b = np.asarray(sp.start, float), np.asarray(sp.end, float)
        v = b - a
        ln = float(np.linalg.norm(v))
        d = v / ln if ln > PINCH_LENGTH else _pinched_direction(sp, wheel)
        span_dirs.append((d, ln))
        tens = sp.tension
        if tens < -ftol:
            failures.append(f"negative tension {tens:.3g} N on span {sp.start_of}->{sp.end_of}")
        for name, f, p in ((sp.start_of, tens * d, a), (sp.end_of, -tens * d, b)):
            if name in wheel:
                forces[WHEEL_BODY[name]].append((f, p))
                wheel_moment[name] += _cross(p - np.asarray(wheel[name].center), f)
    # ground forces under the wheels
    for w in eq.wheels:
        f = np.asarray(w.ground_force, float)
        if w.contact_point is None:
            if np.linalg.norm(f) > ftol:
                failures.append(f"{w.name} carries {np.linalg.norm(f):.3g} N with no contact")
            continue
        p = np.asarray(w.contact_point, float)
        forces[WHEEL_BODY[w.name]].append((f, p))
        wheel_moment[w.name] += _cross(p - np.asarray(w.center), f)
        n = np.asarray(w.center, float) - p
        n /= max(np.linalg.norm(n), 1e-300)
        if f @ n < -ftol:
            failures.append(f"{w.name}: the terrain pulls the wheel ({f @ n:.3g} N)")
        gap = float(np.linalg.norm(np.asarray(w.center) - p) - w.radius)
        if abs(gap) > PENETRATION_TOL and np.linalg.norm(f) > ftol:
            failures.append(f"{w.name} carries a force {gap:.3g} m away from its contact point")
    # springs (compression positive pushes the anchors apart)
    for s in eq.springs:
        a, b = np.asarray(s.anchor_a, float), np.asarray(s.anchor_b, float)
        ls = float(np.linalg.norm(b - a))
        u = (b - a) / ls
        forces[s.body_a].append((-s.force * u, a))
        forces[s.body_b].append((s.force * u, b))
        spr = robot.spring(s.name)
        if abs(ls - s.length) > LENGTH_TOL:
            failures.append(f"{s.name}: reported length off its anchors by {ls - s.length:.3g} m")
        if ls > spr.max_length + LENGTH_TOL or ls < spr.min_length - LENGTH_TOL:
            failures.append(f"{s.name}: length {ls * 1e3:.4f} mm outside its stops")
        Fel = float(spr.force(ls))
        if spr.min_length + LENGTH_TOL < ls < spr.max_length - LENGTH_TOL:
            if abs(s.force - Fel) > ftol:
                failures.append(f"{s.name}: force {s.force:.6g} N but eq. 10 gives {Fel:.6g} N")
        elif ls >= spr.max_length - LENGTH_TOL and s.force > spr.preload + ftol:
            failures.append(f"{s.name}: force above the preload on the top-out stop")
        elif ls <= spr.min_length + LENGTH_TOL and s.force < Fel - ftol:
            failures.append(f"{s.name}: force below eq. 10 on the bump stop")
    # hinge stops: internal couples between each arm and SF
    couple: dict[str, float] = {b: 0.0 for b in BODY_NAMES}
    q = np.asarray(eq.q, float)
    for h in eq.hinges:
        rot = float(q[BODY_DOF[h.name]] - q[2] - robot.body(h.name).design_angle)
        if abs(rot - h.rotation) > ANGLE_TOL:
            failures.append(f"{h.name}: reported rotation off the DOFs by {h.rotation - rot:.3g}"
                            " rad")
        rng = robot.body(h.name).rotation_range
        M = float(h.stop_moment)
        if rng is None:
            if abs(M) > mtol:
                failures.append(f"{h.name}: hinge-stop moment {M:.3g} N m without a stop")
        else:
            lo, hi = rng
            if rot < lo - ANGLE_TOL or rot > hi + ANGLE_TOL:
                failures.append(f"{h.name}: rotation {math.degrees(rot):.4f} deg outside its "
                                f"range [{math.degrees(lo):.4f}, {math.degrees(hi):.4f}] deg")
            if mtol < M and rot > lo + ANGLE_TOL:
                failures.append(f"{h.name}: stop moment {M:.3g} N m off the lower stop")
            if -mtol > M and rot < hi - ANGLE_TOL:
                failures.append(f"{h.name}: stop moment {M:.3g} N m off the upper stop")
        couple[h.name] += M
        couple["SF"] -= M
    # bodies: arms balance about their hinges, SF takes the hinge reactions
    fres: dict[str, tuple[float, float]] = {}
    mres: dict[str, float] = {}
    sf_extra: list[tuple[np.ndarray, np.ndarray]] = []
    for arm in BODY_NAMES[1:]:
        P = np.asarray(eq.pivots[ARM_PIVOT_NAME[arm]], float)
        fsum = np.sum([f for f, _ in forces[arm]], axis=0) if forces[arm] else np.zeros(2)
        msum = sum(_cross(p - P, f) for f, p in forces[arm]) + couple[arm]
        R = -fsum  # hinge reaction on the arm
        sf_extra.append((-R, P))
        fres[arm] = (0.0, 0.0)
        mres[arm] = float(msum)
    A = np.asarray(eq.pivots["A"], float)
    allf = forces["SF"] + sf_extra
    fsum = np.sum([f for f, _ in allf], axis=0)
    fres["SF"] = (float(fsum[0]), float(fsum[1]))
    mres["SF"] = float(sum(_cross(p - A, f) for f, p in allf) + couple["SF"])
    # free wheels: no moment about the axle
    for name, mw in wheel_moment.items():
        if name != "W1" and abs(mw) > mtol:
            failures.append(f"{name}: moment {mw:.3g} N m about its axle (tension jump without "
                            "traction)")
    # edge pieces of track
    spans = eq.track.spans
    for k, e in enumerate(eq.edges):
        name = f"E{k}"
        jin = [i for i, sp in enumerate(spans) if sp.end_of == name]
        jout = [i for i, sp in enumerate(spans) if sp.start_of == name]
        if len(jin) != 1 or len(jout) != 1:
            failures.append(f"edge {name} is not a wrap point of the track")
            continue
        (din, _), (dout, _) = span_dirs[jin[0]], span_dirs[jout[0]]
        res = np.asarray(e.force) - spans[jin[0]].tension * din + spans[jout[0]].tension * dout
        if np.linalg.norm(res) > ftol:
            failures.append(f"edge {name}: the track piece is out of balance by "
                            f"{np.linalg.norm(res):.3g} N")
        if np.asarray(e.force) @ (din - dout) < -ftol:
            failures.append(f"edge {name}: the terrain pulls the track")
    worst_f = max(math.hypot(*v) for v in fres.values())
    worst_m = max(abs(v) for v in mres.values())
    for b in BODY_NAMES:
        if math.hypot(*fres[b]) > ftol:
            failures.append(f"{b}: force residual {math.hypot(*fres[b]):.3g} N")
        if abs(mres[b]) > mtol:
            failures.append(f"{b}: moment residual {mres[b]:.3g} N m")
    rel = max(worst_f / W, worst_m / (W * 1.0))
    # track length and tangency
    length = sum(ln for _, ln in span_dirs)
    byname = {w.name: w for w in eq.wheels}
    for i, sp in enumerate(spans):
        nxt = spans[(i + 1) % len(spans)]
        if sp.end_of != nxt.start_of:
            failures.append(f"spans do not chain at {sp.end_of}")
            continue
        if sp.end_of in byname:
            w = byname[sp.end_of]
            c = np.asarray(w.center, float)
            pin, pout = np.asarray(sp.end, float) - c, np.asarray(nxt.start, float) - c
            for p, d in ((pin, span_dirs[i][0]), (pout, span_dirs[(i + 1) % len(spans)][0])):
                if abs(np.linalg.norm(p) - w.radius) > LENGTH_TOL or abs(p @ d) > 1e-7 * w.radius:
                    failures.append(f"span not tangent to {w.name}")
                    break
            ang = math.atan2(pin[1], pin[0]) - math.atan2(pout[1], pout[0])
            ang = math.pi - (math.pi - ang) % (2 * math.pi)  # clockwise wrap in (-pi, pi]
            if ang < -WRAP_TOL:
                failures.append(f"the track wraps {w.name} the wrong way ({ang:.3g} rad)")
            length += w.radius * ang
        elif np.linalg.norm(np.asarray(sp.end) - np.asarray(nxt.start)) > LENGTH_TOL:
            failures.append(f"the track is broken at {sp.end_of}")
    L_nom = robot.track.nominal_length
    err = float(length - L_nom)
    if err > LENGTH_TOL:
        failures.append(f"track stretched by {err:.3g} m")
    if eq.track.taut and abs(err) > LENGTH_TOL:
        failures.append(f"taut track length off nominal by {err:.3g} m")
    if not eq.track.taut and abs(eq.track.tension_up) > ftol:
        failures.append("slack track reported with tension")
    if abs(length - eq.track.length) > LENGTH_TOL:
        failures.append("reported track length differs from its spans")
    # penetration: wheels, sampled spans, terrain corners inside the track loop
    centers = np.array([w.center for w in eq.wheels], float)
    radii = np.array([w.radius for w in eq.wheels], float)
    center_dist = _terrain_distance(terrain, centers)
    pen = max(0.0, float(np.max(radii - center_dist)))
    starts = np.array([sp.start for sp in spans], float)
    ends = np.array([sp.end for sp in spans], float)
    t = np.linspace(0.0, 1.0, 65)[:, None]
    pts = np.concatenate([np.asarray(sp.start) + t * (np.asarray(sp.end) - np.asarray(sp.start))
                          for sp in spans])
    pen = max(pen, float(np.max(-_terrain_distance(terrain, pts))))
    poly = np.concatenate([np.stack([sp.start, sp.end]) for sp in spans]).astype(float)
    corners = getattr(terrain, "corners", ())
    edge_pts = [np.asarray(e.point, float) for e in eq.edges]
    for cn in corners:
        c = np.asarray(cn.point, float)
        if any(np.linalg.norm(c - e) < 1e-12 for e in edge_pts):
            continue
        if _inside(c, poly) and (np.linalg.norm(centers - c, axis=1) > radii).all():
            depth = float(_seg_dists(c[None], starts, ends).min())
            pen = max(pen, depth)
    if pen > PENETRATION_TOL:
        failures.append(f"penetration {pen:.3g} m")
    # no wheel cuts through the track (a wheel the track does not wrap lies inside the loop)
    cuts = radii - _seg_dists(centers, starts, ends).min(axis=1)
    for w, cut in zip(eq.wheels, cuts, strict=True):
        if cut > PENETRATION_TOL:
            failures.append(f"{w.name} cuts through the track by {cut:.3g} m")
    for w, dist in zip(eq.wheels, center_dist, strict=True):
        if w.normal_force > ftol and abs(dist - w.radius) > PENETRATION_TOL:
            failures.append(f"{w.name} is loaded but {dist - w.radius:.3g} m off the terrain")
    ok = not failures
    msg = "ok" if ok else "; ".join(failures[:6]) + (" ..." if len(failures) > 6 else "")
    return Audit(success=ok, message=msg, force_residuals=fres, moment_residuals=mres,
                 max_relative_residual=float(rel), track_length_error=err, penetration=pen,
                 failures=tuple(failures))


def _inside(p: np.ndarray, poly: np.ndarray) -> bool:
    x, z = p
    inside = False
    n = len(poly)
    for i in range(n):
        x1, z1 = poly[i]
        x2, z2 = poly[(i + 1) % n]
        if (z1 > z) != (z2 > z):
            xi = x1 + (z - z1) * (x2 - x1) / (z2 - z1)
            if x < xi:
                inside = not inside
    return inside


def _seg_dists(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances ``(n, m)`` from points ``p`` (n, 2) to the segments ``a -> b`` (m, 2)."""
    ab = b - a
    L2 = np.einsum("mi,mi->m", ab, ab)
    rel = p[:, None, :] - a[None, :, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(L2 > 0, np.einsum("nmi,mi->nm", rel, ab) / np.where(L2 > 0, L2, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(rel - t[..., None] * ab[None], axis=-1)
