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
from xxbot.statics import audit_kernels as ak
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
#: Points along each span at which the track's penetration into the terrain is measured.
SPAN_SAMPLES = 65


def _terrain_distance(terrain, pts: np.ndarray) -> np.ndarray:
    if hasattr(terrain, "distance"):
        return np.asarray(terrain.distance(pts).distance, dtype=float)
    raise TypeError("the audit needs a Terrain with a distance() method")


def _element_id(name: str, wheel_index: dict[str, int]) -> int:
    """A span end's element id for :mod:`xxbot.statics.audit_kernels` (wheels 0..7, step edge
    ``E<k>`` at ``EDGE_ID + k``, -1 anything else)."""
    w = wheel_index.get(name)
    if w is not None:
        return w
    if name.startswith("E") and name[1:].isdigit():
        return ak.EDGE_ID + int(name[1:])
    return -1


def audit(robot: Robot, terrain, eq: Equilibrium) -> Audit:
    """Check one equilibrium (see the module docstring). Never raises for a physical failure.

    The reported quantities are flattened into arrays and balanced by the audit's own
    compiled kernels (:mod:`xxbot.statics.audit_kernels`); the terrain's distances are its
    own (:meth:`~xxbot.description.terrain.Terrain.distance`)."""
    W = robot.weight
    ftol = FORCE_REL_TOL * W
    mtol = FORCE_REL_TOL * W * 1.0
    failures: list[str] = []
    body_index = {b: i for i, b in enumerate(BODY_NAMES)}
    wheels = eq.wheels
    wheel_index = {w.name: i for i, w in enumerate(wheels)}
    spans = eq.track.spans
    weights = np.array([b.weight for b in eq.bodies], dtype=float)
    wsum = sum(b.weight for b in eq.bodies)
    if abs(wsum - W) > 1e-9 * W:
        failures.append(f"body weights add up to {wsum:.6f} N, not {W:.6f} N")
    centers = np.array([w.center for w in wheels], dtype=float).reshape(-1, 2)
    radii = np.array([w.radius for w in wheels], dtype=float)
    ground = np.array([w.ground_force for w in wheels], dtype=float).reshape(-1, 2)
    has_contact = np.array([w.contact_point is not None for w in wheels], dtype=bool)
    contact = np.array([w.contact_point if w.contact_point is not None else (0.0, 0.0)
                        for w in wheels], dtype=float).reshape(-1, 2)
    starts = np.array([sp.start for sp in spans], dtype=float).reshape(-1, 2)
    ends = np.array([sp.end for sp in spans], dtype=float).reshape(-1, 2)
    tensions = np.array([sp.tension for sp in spans], dtype=float)
    start_of = np.array([_element_id(sp.start_of, wheel_index) for sp in spans],
                        dtype=np.int64)
    end_of = np.array([_element_id(sp.end_of, wheel_index) for sp in spans], dtype=np.int64)
    springs = eq.springs
    # hinge stops: internal couples between each arm and SF
    couple = np.zeros(len(BODY_NAMES))
    q = np.asarray(eq.q, float)
    for h in eq.hinges:
        body = robot.body(h.name)
        rot = float(q[BODY_DOF[h.name]] - q[2] - body.design_angle)
        if abs(rot - h.rotation) > ANGLE_TOL:
            failures.append(f"{h.name}: reported rotation off the DOFs by {h.rotation - rot:.3g}"
                            " rad")
        rng = body.rotation_range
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
        couple[body_index[h.name]] += M
        couple[0] -= M
    pivots = np.array([eq.pivots["A"]] + [eq.pivots[ARM_PIVOT_NAME[arm]]
                                          for arm in BODY_NAMES[1:]], dtype=float)
    edge_force = np.array([e.force for e in eq.edges], dtype=float).reshape(-1, 2)
    (d, ln, wheel_moment, mres_arr, fres_sf, push, gap, spring_len, n_in, n_out, edge_res,
     edge_push) = ak.balances(
        weights, np.array([b.cog for b in eq.bodies], dtype=float).reshape(-1, 2),
        np.array([body_index[b.name] for b in eq.bodies], dtype=np.int64), centers, radii,
        np.array([body_index[WHEEL_BODY[w.name]] for w in wheels], dtype=np.int64), ground,
        contact, has_contact, starts, ends, tensions, start_of, end_of,
        np.array([s.anchor_a for s in springs], dtype=float).reshape(-1, 2),
        np.array([s.anchor_b for s in springs], dtype=float).reshape(-1, 2),
        np.array([s.force for s in springs], dtype=float),
        np.array([body_index[s.body_a] for s in springs], dtype=np.int64),
        np.array([body_index[s.body_b] for s in springs], dtype=np.int64), couple, pivots,
        edge_force, PINCH_LENGTH)
    # track spans: tensions >= 0
    for sp, tens in zip(spans, tensions, strict=True):
        if tens < -ftol:
            failures.append(f"negative tension {tens:.3g} N on span {sp.start_of}->{sp.end_of}")
    # ground forces under the wheels
    for i, (w, (gx, gz)) in enumerate(zip(wheels, ground.tolist(), strict=True)):
        fn = math.hypot(gx, gz)
        if not has_contact[i]:
            if fn > ftol:
                failures.append(f"{w.name} carries {fn:.3g} N with no contact")
            continue
        if push[i] < -ftol:
            failures.append(f"{w.name}: the terrain pulls the wheel ({push[i]:.3g} N)")
        if abs(gap[i]) > PENETRATION_TOL and fn > ftol:
            failures.append(f"{w.name} carries a force {gap[i]:.3g} m away from its contact "
                            "point")
    # springs (compression positive pushes the anchors apart)
    for s, ls in zip(springs, spring_len.tolist(), strict=True):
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
    fres = {b: (0.0, 0.0) for b in BODY_NAMES}
    fres["SF"] = (float(fres_sf[0]), float(fres_sf[1]))
    mres = {b: float(v) for b, v in zip(BODY_NAMES, mres_arr.tolist(), strict=True)}
    # free wheels: no moment about the axle
    for w, mw in zip(wheels, wheel_moment.tolist(), strict=True):
        if w.name != "W1" and abs(mw) > mtol:
            failures.append(f"{w.name}: moment {mw:.3g} N m about its axle (tension jump "
                            "without traction)")
    # edge pieces of track
    for k in range(len(eq.edges)):
        name = f"E{k}"
        if n_in[k] != 1 or n_out[k] != 1:
            failures.append(f"edge {name} is not a wrap point of the track")
            continue
        if edge_res[k] > ftol:
            failures.append(f"edge {name}: the track piece is out of balance by "
                            f"{edge_res[k]:.3g} N")
        if edge_push[k] < -ftol:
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
    chains, tangent, wrap, broken, length = ak.track_path(
        centers, radii, starts, ends, start_of, end_of, d, ln, LENGTH_TOL, 1e-7)
    for j, sp in enumerate(spans):
        if not chains[j]:
            failures.append(f"spans do not chain at {sp.end_of}")
            continue
        if sp.end_of in wheel_index:
            if not tangent[j]:
                failures.append(f"span not tangent to {sp.end_of}")
            if wrap[j] < -WRAP_TOL:
                failures.append(f"the track wraps {sp.end_of} the wrong way ({wrap[j]:.3g} rad)")
        elif broken[j]:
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
    pts = ak.span_samples(starts, ends, SPAN_SAMPLES)
    # one distance query for the wheel centres and the span samples
    dist = _terrain_distance(terrain, np.concatenate((centers, pts)))
    center_dist = dist[:len(centers)]
    pen = max(0.0, float(np.max(radii - center_dist)))
    pen = max(pen, float(np.max(-dist[len(centers):])))
    corners = np.array([cn.point for cn in getattr(terrain, "corners", ())],
                       dtype=float).reshape(-1, 2)
    edge_pts = np.array([e.point for e in eq.edges], dtype=float).reshape(-1, 2)
    pen = max(pen, float(ak.corner_depths(corners, edge_pts, centers, radii, starts, ends)))
    if pen > PENETRATION_TOL:
        failures.append(f"penetration {pen:.3g} m")
    # no wheel cuts through the track (a wheel the track does not wrap lies inside the loop)
    cuts = ak.wheel_cuts(centers, radii, starts, ends)
    for w, cut in zip(wheels, cuts.tolist(), strict=True):
        if cut > PENETRATION_TOL:
            failures.append(f"{w.name} cuts through the track by {cut:.3g} m")
    for w, dist in zip(wheels, center_dist.tolist(), strict=True):
        if w.normal_force > ftol and abs(dist - w.radius) > PENETRATION_TOL:
            failures.append(f"{w.name} is loaded but {dist - w.radius:.3g} m off the terrain")
    ok = not failures
    msg = "ok" if ok else "; ".join(failures[:6]) + (" ..." if len(failures) > 6 else "")
    return Audit(success=ok, message=msg, force_residuals=fres, moment_residuals=mres,
                 max_relative_residual=float(rel), track_length_error=err, penetration=pen,
                 failures=tuple(failures))
