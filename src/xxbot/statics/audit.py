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
import operator

import numpy as np

from xxbot.description.robot import ARM_PIVOT_NAME, BODY_DOF, BODY_NAMES, WHEEL_BODY, Robot
from xxbot.geometry.polyline import PolylineGeometry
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


def _terrain_distance(terrain, pts: np.ndarray) -> np.ndarray:
    if hasattr(terrain, "distance_values"):
        return np.asarray(terrain.distance_values(pts), dtype=float)
    if hasattr(terrain, "distance"):
        return np.asarray(terrain.distance(pts).distance, dtype=float)
    raise TypeError("the audit needs a Terrain with a distance() method")


def _sample_distances(terrain, centers: np.ndarray, starts: np.ndarray,
                      ends: np.ndarray) -> np.ndarray:
    """The terrain's signed distances of the wheel centres, then of the spans' samples: for a
    profile terrain in one compiled call (:func:`xxbot.statics.audit_kernels.sample_distances`,
    the same values as its :meth:`~xxbot.description.terrain.Terrain.distance_values`), else
    (or where a point is not finite) from the terrain's own query."""
    geom = getattr(terrain, "geometry", None)
    if isinstance(geom, PolylineGeometry):
        dist, finite = ak.sample_distances(centers, starts, ends, SPAN_SAMPLES,
                                           *geom.distance_tables)
        if finite:
            return dist
    pts = ak.span_samples(starts, ends, SPAN_SAMPLES)
    return _terrain_distance(terrain, np.concatenate((centers, pts)))


def _finite_points(points: np.ndarray) -> np.ndarray:
    """``points`` with every coordinate that is not finite set to 0 (the same array where
    all are finite)."""
    ok = np.isfinite(points)
    return points if ok.all() else np.where(ok, points, 0.0)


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


class _Tables:
    """What the audit checks a station of one robot on one terrain against, taken once
    (:func:`_tables`): the weight ``W`` and the tolerances made from it, the nominal track
    length, per arm and spring what the audit checks them against, the terrain's corners
    ``(k, 2)`` and its compiled distance tables (None for a terrain that is not a profile), a
    memo of the hinges' and springs' rows, and the rows of the last record's names and the
    element ids of its spans' ends."""

    __slots__ = ("W", "ftol", "mtol", "wtol", "L_nom", "hinges", "springs",
                 "corners", "distance_tables", "rows", "names", "static", "spans", "span_ids")

    def __init__(self, robot: Robot, terrain) -> None:
        W = robot.weight
        self.W = W
        self.ftol = FORCE_REL_TOL * W
        self.mtol = FORCE_REL_TOL * W * 1.0
        self.wtol = 1e-9 * W
        self.L_nom = robot.track.nominal_length
        self.hinges = {b.name: (BODY_DOF[b.name], b.design_angle, b.rotation_range)
                       for b in robot.bodies if b.name in BODY_DOF}
        self.springs = {sp.name: sp for sp in robot.springs}
        corners = np.array([cn.point for cn in getattr(terrain, "corners", ())],
                           dtype=float).reshape(-1, 2)
        corners.flags.writeable = False
        self.corners = corners
        geom = getattr(terrain, "geometry", None)
        self.distance_tables = (geom.distance_tables if isinstance(geom, PolylineGeometry)
                                else None)
        self.rows: dict = {}
        self.names: tuple = ()
        self.static: tuple = ()
        self.spans: tuple = ()
        self.span_ids: tuple = ()


_TABLES: dict[tuple[int, int], tuple[Robot, object, _Tables]] = {}


def _tables(robot: Robot, terrain) -> _Tables:
    """The :class:`_Tables` of ``robot`` on ``terrain``: taken once per robot and terrain
    (the last few pairs are kept, each with its robot and terrain)."""
    key = (id(robot), id(terrain))
    hit = _TABLES.get(key)
    if hit is not None and hit[0] is robot and hit[1] is terrain:
        return hit[2]
    tables = _Tables(robot, terrain)
    if len(_TABLES) >= 8:
        _TABLES.pop(next(iter(_TABLES)))
    _TABLES[key] = (robot, terrain, tables)
    return tables


def _static_rows(tab: _Tables, rep: ReportedArrays) -> tuple:
    """The rows of ``rep``'s bodies, wheels' bodies, springs' bodies, hinges and springs
    (what :func:`xxbot.statics.audit_kernels.checks` takes of them) and which wheels turn
    freely: kept with the name tuples they were taken from, so that a record with the very
    same tuples (the solver's, every station) or equal ones finds them at once."""
    names = (rep.body_name, rep.wheel_name, rep.spring_body_a, rep.spring_body_b,
             rep.hinge_name, rep.spring_name)
    if names == tab.names:  # the same tuples: compared by identity first
        return tab.static
    body_name, wheel_name, body_a, body_b, hinge_name, spring_name = names
    rows = tab.rows
    hinge = rows.get(("hinge", hinge_name))
    if hinge is None:
        hinge = rows["hinge", hinge_name] = _hinge_rows(hinge_name, tab.hinges)
    spring = rows.get(("spring", spring_name))
    if spring is None:
        spring = rows["spring", spring_name] = _spring_rows(spring_name, tab.springs)
    static = (_rows(body_name, BODY_NAMES),
              _rows(tuple(WHEEL_BODY[name] for name in wheel_name), BODY_NAMES),
              _rows(body_a, BODY_NAMES), _rows(body_b, BODY_NAMES), hinge,
              _rows(hinge_name, BODY_NAMES), spring, _free_wheels(wheel_name))
    tab.names, tab.static = names, static
    return static


#: The pivots in the order of :func:`xxbot.statics.audit_kernels.checks`: A (SF's), then
#: each arm's hinge.
_PIVOT_KEYS = operator.itemgetter("A", *(ARM_PIVOT_NAME[arm] for arm in BODY_NAMES[1:]))

#: The force residuals of the bodies other than SF (zero: each arm's hinge reaction is what
#: balances its forces, :mod:`xxbot.statics.audit_kernels`), in BODY_NAMES order.
_ZERO_FORCES = {b: (0.0, 0.0) for b in BODY_NAMES}


def audit_reported(robot: Robot, terrain, q, pivots, rep: ReportedArrays) -> Audit:
    """:func:`audit` of the station with DOFs ``q``, pivots ``pivots`` (A, D, F, V, E) and
    the wheels, spans, edges, springs, hinges and bodies of ``rep``: the per-element checks
    compiled (:func:`xxbot.statics.audit_kernels.checks`; on a profile terrain with the
    terrain distances and the penetration in the same call,
    :func:`~xxbot.statics.audit_kernels.checks_on_profile`), their failures worded here."""
    tab = _tables(robot, terrain)
    W, ftol, mtol = tab.W, tab.ftol, tab.mtol
    failures: list[str] = []
    wheel_names = rep.wheel_name
    weights = np.ascontiguousarray(rep.body_weight, float)
    wsum = sum(weights.tolist())
    if abs(wsum - W) > tab.wtol:
        failures.append(f"body weights add up to {wsum:.6f} N, not {W:.6f} N")
    c = np.ascontiguousarray
    centers = c(rep.wheel_center, float)
    radii = c(rep.wheel_radius, float)
    starts = c(rep.span_start, float)
    ends = c(rep.span_end, float)
    spans = (rep.span_start_of, rep.span_end_of, wheel_names)
    if spans == tab.spans:  # the same loop as the last station's (its tuples: by identity)
        start_of, end_of = tab.span_ids
    else:
        start_of = _element_ids(spans[0], wheel_names)
        end_of = _element_ids(spans[1], wheel_names)
        tab.spans, tab.span_ids = spans, (start_of, end_of)
    (body_rows, wheel_body_rows, body_a_rows, body_b_rows, hinge, hinge_body_rows, spring,
     free) = _static_rows(tab, rep)
    pivot_arr = np.array(_PIVOT_KEYS(pivots), dtype=float)
    common = (weights, c(rep.body_cog, float), body_rows, centers, radii, wheel_body_rows,
              c(rep.wheel_ground, float), c(rep.wheel_contact, float),
              c(rep.wheel_has_contact, bool), starts, ends,
              c(rep.span_tension, float), start_of, end_of,
              c(rep.spring_anchor_a, float), c(rep.spring_anchor_b, float),
              c(rep.spring_force, float), body_a_rows, body_b_rows, pivot_arr,
              c(rep.edge_force, float).reshape(-1, 2), c(q, float), *hinge,
              c(rep.hinge_rotation, float), c(rep.hinge_stop_moment, float),
              hinge_body_rows, c(rep.spring_length, float), *spring, free,
              c(rep.wheel_normal, float))
    tail = (tab.corners, c(rep.edge_point, float).reshape(-1, 2), ftol, mtol, ANGLE_TOL,
            LENGTH_TOL, 1e-7, PENETRATION_TOL, WRAP_TOL, PINCH_LENGTH)
    # on a profile, the distances of the wheel centres and the span samples, the checks and
    # the penetration in one compiled call
    finite = False
    if tab.distance_tables is not None:
        mres_arr, fres_sf, length, pen, codes, index, v1, v2, finite = ak.checks_on_profile(
            *common, *tail, SPAN_SAMPLES, *tab.distance_tables)
    if not finite:
        # a point that is not a number fails the compiled checks (NOT_FINITE); the terrain's
        # own query refuses one, so its distance is taken at a stand-in (the origin)
        dist = _sample_distances(terrain, *map(_finite_points, (centers, starts, ends)))
        mres_arr, fres_sf, length, deepest, codes, index, v1, v2 = ak.checks(
            *common, c(dist[:len(centers)]), *tail)
        pen = ak.penetration(radii, dist, float(deepest))
    pen = float(pen)
    if len(codes):
        found = list(zip(codes.tolist(), index.tolist(), v1.tolist(), v2.tolist(),
                         strict=True))
        words = _Words(rep, tab.hinges)
        failures += [words(*f) for f in found if f[0] < ak.FIRST_AFTER_BODIES]
    else:
        found = words = None
    fx, fz = fres_sf.tolist()
    fres = dict(_ZERO_FORCES)
    fres["SF"] = (fx, fz)
    m_list = mres_arr.tolist()
    mres = dict(zip(BODY_NAMES, m_list, strict=True))
    # the largest force residual is SF's: the others are hypot(0, 0) = 0, never above it (and
    # after a NaN, Python's max keeps the NaN)
    worst_f = math.hypot(fx, fz)
    worst_m = max(map(abs, m_list))
    # (the weight is positive, so the other bodies' zero force residuals never fail)
    if worst_f > ftol:
        failures.append(f"SF: force residual {worst_f:.3g} N")
    if not worst_m <= mtol:  # (every |m| is at most worst_m unless a NaN came first)
        failures += [f"{b}: moment residual {m:.3g} N m"
                     for b, m in zip(BODY_NAMES, m_list, strict=True) if abs(m) > mtol]
    rel = max(worst_f / W, worst_m / (W * 1.0))
    if found:
        failures += [words(*f) for f in found
                     if ak.FIRST_AFTER_BODIES <= f[0] < ak.FIRST_AFTER_PENETRATION]
    # track length
    err = float(length - tab.L_nom)
    # (the arrays the compiled checks take are tested there, NOT_FINITE; these are not)
    scalars = (rep.track_length, rep.tension_up, rep.tension_down)
    if not all(map(math.isfinite, scalars)):
        failures.append("reported track length or tensions not finite")
    if err > LENGTH_TOL:
        failures.append(f"track stretched by {err:.3g} m")
    if rep.taut and abs(err) > LENGTH_TOL:
        failures.append(f"taut track length off nominal by {err:.3g} m")
    if not rep.taut and abs(rep.tension_up) > ftol:
        failures.append("slack track reported with tension")
    if abs(length - rep.track_length) > LENGTH_TOL:
        failures.append("reported track length differs from its spans")
    # penetration: wheels, sampled spans, terrain corners inside the track loop
    if pen > PENETRATION_TOL:
        failures.append(f"penetration {pen:.3g} m")
    # wheels through the track (a wheel the track does not wrap lies inside the loop), loaded
    # wheels off the terrain
    if found:
        failures += [words(*f) for f in found if f[0] >= ak.FIRST_AFTER_PENETRATION]
    ok = not failures
    msg = "ok" if ok else "; ".join(failures[:6]) + (" ..." if len(failures) > 6 else "")
    return Audit.of(success=ok, message=msg, force_residuals=fres, moment_residuals=mres,
                    max_relative_residual=float(rel), track_length_error=err, penetration=pen,
                    failures=tuple(failures))


@functools.lru_cache(maxsize=64)
def _free_wheels(wheel_names: tuple[str, ...]) -> np.ndarray:
    """Which wheels turn freely (no moment about the axle): all but the sprocket W1."""
    out = np.array([name != "W1" for name in wheel_names], dtype=bool)
    out.flags.writeable = False
    return out


def _hinge_rows(names: tuple[str, ...], hinges: dict) -> tuple[np.ndarray, ...]:
    """Per hinge of ``names``: its DOF, design angle, whether it has a rotation range, and
    the range's ends (0 without one)."""
    rows = [hinges[name] for name in names]
    return (np.array([r[0] for r in rows], dtype=np.int64),
            np.array([r[1] for r in rows], dtype=float),
            np.array([r[2] is not None for r in rows], dtype=bool),
            np.array([r[2][0] if r[2] is not None else 0.0 for r in rows], dtype=float),
            np.array([r[2][1] if r[2] is not None else 0.0 for r in rows], dtype=float))


def _spring_rows(names: tuple[str, ...], springs: dict) -> tuple[np.ndarray, ...]:
    """Per spring of ``names``: its stops (min and max length), preload and stiffness."""
    rows = [springs[name] for name in names]
    return tuple(np.array([getattr(sp, f) for sp in rows], dtype=float)
                 for f in ("min_length", "max_length", "preload", "stiffness"))


class _Words:
    """The words of a failure that :func:`xxbot.statics.audit_kernels.checks` found."""

    def __init__(self, rep: ReportedArrays, hinges: dict) -> None:
        self.rep = rep
        self.hinges = hinges

    def __call__(self, code: int, i: int, v1: float, v2: float) -> str:
        rep = self.rep
        if code <= ak.HINGE_UPPER:
            name = rep.hinge_name[i]
            if code == ak.HINGE_ROTATION:
                return f"{name}: reported rotation off the DOFs by {v1:.3g} rad"
            if code == ak.HINGE_NO_STOP:
                return f"{name}: hinge-stop moment {v1:.3g} N m without a stop"
            if code == ak.HINGE_RANGE:
                lo, hi = self.hinges[name][2]
                return (f"{name}: rotation {math.degrees(v1):.4f} deg outside its range "
                        f"[{math.degrees(lo):.4f}, {math.degrees(hi):.4f}] deg")
            side = "lower" if code == ak.HINGE_LOWER else "upper"
            return f"{name}: stop moment {v1:.3g} N m off the {side} stop"
        if code == ak.NEGATIVE_TENSION:
            return (f"negative tension {v1:.3g} N on span {rep.span_start_of[i]}->"
                    f"{rep.span_end_of[i]}")
        if code <= ak.FORCE_OFF_CONTACT:
            name = rep.wheel_name[i]
            if code == ak.FORCE_NO_CONTACT:
                return f"{name} carries {v1:.3g} N with no contact"
            if code == ak.TERRAIN_PULLS_WHEEL:
                return f"{name}: the terrain pulls the wheel ({v1:.3g} N)"
            return f"{name} carries a force {v1:.3g} m away from its contact point"
        if code <= ak.SPRING_BUMP:
            name = rep.spring_name[i]
            if code == ak.SPRING_LENGTH:
                return f"{name}: reported length off its anchors by {v1:.3g} m"
            if code == ak.SPRING_RANGE:
                return f"{name}: length {v1 * 1e3:.4f} mm outside its stops"
            if code == ak.SPRING_LAW:
                return f"{name}: force {v1:.6g} N but eq. 10 gives {v2:.6g} N"
            if code == ak.SPRING_PRELOAD:
                return f"{name}: force above the preload on the top-out stop"
            return f"{name}: force below eq. 10 on the bump stop"
        if code == ak.WHEEL_MOMENT:
            return (f"{rep.wheel_name[i]}: moment {v1:.3g} N m about its axle (tension jump "
                    "without traction)")
        if code <= ak.EDGE_PULLS:
            if code == ak.EDGE_NOT_WRAPPED:
                return f"edge E{i} is not a wrap point of the track"
            if code == ak.EDGE_BALANCE:
                return f"edge E{i}: the track piece is out of balance by {v1:.3g} N"
            return f"edge E{i}: the terrain pulls the track"
        if code <= ak.SPAN_BROKEN:
            end = rep.span_end_of[i]
            if code == ak.SPAN_CHAIN:
                return f"spans do not chain at {end}"
            if code == ak.SPAN_TANGENT:
                return f"span not tangent to {end}"
            if code == ak.SPAN_WRAP:
                return f"the track wraps {end} the wrong way ({v1:.3g} rad)"
            return f"the track is broken at {end}"
        if code == ak.WHEEL_CUT:
            return f"{rep.wheel_name[i]} cuts through the track by {v1:.3g} m"
        if code == ak.NOT_FINITE:
            return f"reported {ak.CHECKED_VALUES[i]} not finite"
        return f"{rep.wheel_name[i]} is loaded but {v1:.3g} m off the terrain"
