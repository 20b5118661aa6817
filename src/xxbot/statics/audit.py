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

import functools
import math

import numpy as np

from xxbot.description.robot import ARM_PIVOT_NAME, BODY_DOF, BODY_NAMES, WHEEL_BODY, Robot
from xxbot.statics import audit_kernels as ak
from xxbot.statics.result import Audit, Equilibrium, ReportedArrays, reported_arrays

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

_BODY_INDEX = {b: i for i, b in enumerate(BODY_NAMES)}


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

    The reported quantities (:func:`~xxbot.statics.result.reported_arrays`, the record the
    result's objects were built from when it has one) are balanced by the audit's own
    compiled kernels (:mod:`xxbot.statics.audit_kernels`); the terrain's distances are its
    own (:meth:`~xxbot.description.terrain.Terrain.distance`)."""
    reported = eq.reported if eq.reported is not None else reported_arrays(eq)
    return audit_reported(robot, terrain, eq.q, eq.pivots, reported)


@functools.lru_cache(maxsize=256)
def _rows(names: tuple[str, ...], table: tuple[str, ...]) -> np.ndarray:
    """The position of each of ``names`` in ``table`` (int64, read-only)."""
    index = {b: i for i, b in enumerate(table)}
    out = np.array([index[b] for b in names], dtype=np.int64)
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=1024)
def _element_ids(names: tuple[str, ...], wheel_names: tuple[str, ...]) -> np.ndarray:
    """:func:`_element_id` of each of ``names`` (int64, read-only)."""
    wheel_index = {name: i for i, name in enumerate(wheel_names)}
    out = np.array([_element_id(name, wheel_index) for name in names], dtype=np.int64)
    out.flags.writeable = False
    return out


_TABLES: dict[tuple[int, int], tuple[Robot, object, tuple]] = {}


def _tables(robot: Robot, terrain) -> tuple:
    """The robot's weight, per arm and spring what the audit checks them against, and the
    terrain's corners ``(k, 2)``: taken once per robot and terrain (the last few pairs are
    kept, each with its robot and terrain)."""
    key = (id(robot), id(terrain))
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is robot and hit[1] is terrain:
        return hit[2]
    hinges = {b.name: (BODY_DOF[b.name], b.design_angle, b.rotation_range)
              for b in robot.bodies if b.name in BODY_DOF}
    springs = {sp.name: sp for sp in robot.springs}
    corners = np.array([cn.point for cn in getattr(terrain, "corners", ())],
                       dtype=float).reshape(-1, 2)
    corners.flags.writeable = False
    tables = (robot.weight, hinges, springs, corners)
    if len(_TABLES) >= 8:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = (robot, terrain, tables)
    return tables


def audit_reported(robot: Robot, terrain, q, pivots, rep: ReportedArrays) -> Audit:
    """:func:`audit` of the station with DOFs ``q``, pivots ``pivots`` (A, D, F, V, E) and
    the wheels, spans, edges, springs, hinges and bodies of ``rep``."""
    W, hinge_rows, spring_of, corners = _tables(robot, terrain)
    ftol = FORCE_REL_TOL * W
    mtol = FORCE_REL_TOL * W * 1.0
    failures: list[str] = []
    body_index = _BODY_INDEX
    wheel_names = rep.wheel_name
    wheel_index = {name: i for i, name in enumerate(wheel_names)}
    weights = rep.body_weight
    wsum = sum(weights.tolist())
    if abs(wsum - W) > 1e-9 * W:
        failures.append(f"body weights add up to {wsum:.6f} N, not {W:.6f} N")
    centers, radii, ground, contact, starts, ends, tensions = (
        np.ascontiguousarray(a, dtype=float) for a in (
            rep.wheel_center, rep.wheel_radius, rep.wheel_ground, rep.wheel_contact,
            rep.span_start, rep.span_end, rep.span_tension))
    has_contact = np.ascontiguousarray(rep.wheel_has_contact, dtype=bool)
    start_of = _element_ids(rep.span_start_of, wheel_names)
    end_of = _element_ids(rep.span_end_of, wheel_names)
    # hinge stops: internal couples between each arm and SF
    couple = np.zeros(len(BODY_NAMES))
    q = np.asarray(q, float)
    for name, rot_reported, M in zip(rep.hinge_name, rep.hinge_rotation.tolist(),
                                     rep.hinge_stop_moment.tolist(), strict=True):
        dof, design_angle, rng = hinge_rows[name]
        rot = float(q[dof] - q[2] - design_angle)
        if abs(rot - rot_reported) > ANGLE_TOL:
            failures.append(f"{name}: reported rotation off the DOFs by {rot_reported - rot:.3g}"
                            " rad")
        if rng is None:
            if abs(M) > mtol:
                failures.append(f"{name}: hinge-stop moment {M:.3g} N m without a stop")
        else:
            lo, hi = rng
            if rot < lo - ANGLE_TOL or rot > hi + ANGLE_TOL:
                failures.append(f"{name}: rotation {math.degrees(rot):.4f} deg outside its "
                                f"range [{math.degrees(lo):.4f}, {math.degrees(hi):.4f}] deg")
            if mtol < M and rot > lo + ANGLE_TOL:
                failures.append(f"{name}: stop moment {M:.3g} N m off the lower stop")
            if -mtol > M and rot < hi - ANGLE_TOL:
                failures.append(f"{name}: stop moment {M:.3g} N m off the upper stop")
        couple[body_index[name]] += M
        couple[0] -= M
    pivot_arr = np.array([pivots["A"]] + [pivots[ARM_PIVOT_NAME[arm]]
                                          for arm in BODY_NAMES[1:]], dtype=float)
    (d, ln, wheel_moment, mres_arr, fres_sf, push, gap, spring_len, n_in, n_out, edge_res,
     edge_push) = ak.balances(
        np.ascontiguousarray(weights, dtype=float), np.ascontiguousarray(rep.body_cog),
        _rows(rep.body_name, BODY_NAMES), centers, radii,
        _rows(tuple(WHEEL_BODY[name] for name in wheel_names), BODY_NAMES),
        ground, contact, has_contact, starts, ends, tensions, start_of, end_of,
        np.ascontiguousarray(rep.spring_anchor_a),
        np.ascontiguousarray(rep.spring_anchor_b),
        np.ascontiguousarray(rep.spring_force, dtype=float),
        _rows(rep.spring_body_a, BODY_NAMES), _rows(rep.spring_body_b, BODY_NAMES), couple,
        pivot_arr, np.ascontiguousarray(rep.edge_force), PINCH_LENGTH)
    # track spans: tensions >= 0
    for a, b, tens in zip(rep.span_start_of, rep.span_end_of, tensions.tolist(), strict=True):
        if tens < -ftol:
            failures.append(f"negative tension {tens:.3g} N on span {a}->{b}")
    # ground forces under the wheels
    for i, (name, (gx, gz)) in enumerate(zip(wheel_names, ground.tolist(), strict=True)):
        fn = math.hypot(gx, gz)
        if not has_contact[i]:
            if fn > ftol:
                failures.append(f"{name} carries {fn:.3g} N with no contact")
            continue
        if push[i] < -ftol:
            failures.append(f"{name}: the terrain pulls the wheel ({push[i]:.3g} N)")
        if abs(gap[i]) > PENETRATION_TOL and fn > ftol:
            failures.append(f"{name} carries a force {gap[i]:.3g} m away from its contact "
                            "point")
    # springs (compression positive pushes the anchors apart)
    for name, length, force, ls in zip(rep.spring_name, rep.spring_length.tolist(),
                                       rep.spring_force.tolist(), spring_len.tolist(),
                                       strict=True):
        spr = spring_of[name]
        if abs(ls - length) > LENGTH_TOL:
            failures.append(f"{name}: reported length off its anchors by {ls - length:.3g} m")
        if ls > spr.max_length + LENGTH_TOL or ls < spr.min_length - LENGTH_TOL:
            failures.append(f"{name}: length {ls * 1e3:.4f} mm outside its stops")
        Fel = float(spr.force(ls))
        if spr.min_length + LENGTH_TOL < ls < spr.max_length - LENGTH_TOL:
            if abs(force - Fel) > ftol:
                failures.append(f"{name}: force {force:.6g} N but eq. 10 gives {Fel:.6g} N")
        elif ls >= spr.max_length - LENGTH_TOL and force > spr.preload + ftol:
            failures.append(f"{name}: force above the preload on the top-out stop")
        elif ls <= spr.min_length + LENGTH_TOL and force < Fel - ftol:
            failures.append(f"{name}: force below eq. 10 on the bump stop")
    fres = {b: (0.0, 0.0) for b in BODY_NAMES}
    fres["SF"] = (float(fres_sf[0]), float(fres_sf[1]))
    mres = {b: float(v) for b, v in zip(BODY_NAMES, mres_arr.tolist(), strict=True)}
    # free wheels: no moment about the axle
    for name, mw in zip(wheel_names, wheel_moment.tolist(), strict=True):
        if name != "W1" and abs(mw) > mtol:
            failures.append(f"{name}: moment {mw:.3g} N m about its axle (tension jump "
                            "without traction)")
    # edge pieces of track
    for k in range(len(rep.edge_corner)):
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
    for j, end_name in enumerate(rep.span_end_of):
        if not chains[j]:
            failures.append(f"spans do not chain at {end_name}")
            continue
        if end_name in wheel_index:
            if not tangent[j]:
                failures.append(f"span not tangent to {end_name}")
            if wrap[j] < -WRAP_TOL:
                failures.append(f"the track wraps {end_name} the wrong way ({wrap[j]:.3g} rad)")
        elif broken[j]:
            failures.append(f"the track is broken at {end_name}")
    L_nom = robot.track.nominal_length
    err = float(length - L_nom)
    if err > LENGTH_TOL:
        failures.append(f"track stretched by {err:.3g} m")
    if rep.taut and abs(err) > LENGTH_TOL:
        failures.append(f"taut track length off nominal by {err:.3g} m")
    if not rep.taut and abs(rep.tension_up) > ftol:
        failures.append("slack track reported with tension")
    if abs(length - rep.track_length) > LENGTH_TOL:
        failures.append("reported track length differs from its spans")
    # penetration: wheels, sampled spans, terrain corners inside the track loop
    pts = ak.span_samples(starts, ends, SPAN_SAMPLES)
    # one distance query for the wheel centres and the span samples
    dist = _terrain_distance(terrain, np.concatenate((centers, pts)))
    center_dist = dist[:len(centers)]
    pen = max(0.0, float(np.max(radii - center_dist)))
    pen = max(pen, float(np.max(-dist[len(centers):])))
    edge_pts = np.ascontiguousarray(rep.edge_point, dtype=float).reshape(-1, 2)
    pen = max(pen, float(ak.corner_depths(corners, edge_pts, centers, radii, starts, ends)))
    if pen > PENETRATION_TOL:
        failures.append(f"penetration {pen:.3g} m")
    # no wheel cuts through the track (a wheel the track does not wrap lies inside the loop)
    cuts = ak.wheel_cuts(centers, radii, starts, ends)
    for name, cut in zip(wheel_names, cuts.tolist(), strict=True):
        if cut > PENETRATION_TOL:
            failures.append(f"{name} cuts through the track by {cut:.3g} m")
    for name, normal, radius, dist in zip(wheel_names, rep.wheel_normal.tolist(),
                                          radii.tolist(), center_dist.tolist(), strict=True):
        if normal > ftol and abs(dist - radius) > PENETRATION_TOL:
            failures.append(f"{name} is loaded but {dist - radius:.3g} m off the terrain")
    ok = not failures
    msg = "ok" if ok else "; ".join(failures[:6]) + (" ..." if len(failures) > 6 else "")
    return Audit(success=ok, message=msg, force_residuals=fres, moment_residuals=mres,
                 max_relative_residual=float(rel), track_length_error=err, penetration=pen,
                 failures=tuple(failures))
