"""Result objects of the quasi-static analysis (frozen dataclasses, SI units).

One :class:`Equilibrium` per station (the 9 DOFs and every force of the paper's Table 3, with the
contact set found by the solver), its :class:`Audit` (body-by-body force and moment balance,
track length, penetration; :mod:`xxbot.statics.audit`), its :class:`Stability`
(:mod:`xxbot.statics.stability`), and a :class:`ClimbResult` for a sweep over the stairs
(:func:`xxbot.statics.climb.climb`).

Conventions (see also ``shared/contracts/climb.schema.json`` and docs/architecture.md):

* X horizontal in the direction of travel, Z up; forces are forces ON the robot (terrain on
  track, ...); spring forces compression positive (eq. 10). A robot travelling rear first
  (:attr:`ClimbResult.rear_first`, the default descent) is described in its own frame, X
  forward of the robot, so against the direction of travel (``climb.json``: ``travel``,
  ``frame``).
* The station ``s`` is the X of the sprocket centre A (the DOF ``x_A``): it grows steadily as the
  robot drives, whereas the paper's eq. 2 coordinate (X of the W3 centre) stops at a riser.
* ``tension_down`` is the tight side when driving up: the span from W8 into the sprocket W1
  (power flows from the sprocket down to the ground, the paper's T_down, the larger on stairs);
  ``tension_up`` is the span W1 -> W2. The drive torque is ``C = r1 (T_down - T_up)`` (eq. 18),
  positive when the sprocket drives the robot forward.
* ``traction`` is the tangential force the terrain must supply to hold the station (contacts are
  frictionless in the model, as in the paper); ``friction_required = |traction| / sum of the
  normal terrain forces`` (wheels and step edges).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: The outcome of a station in a gap of the equilibrium set between the end of one branch and
#: the start of the next, across which the robot snaps (:func:`xxbot.statics.climb._bridge_gaps`):
#: no equilibrium there (not ``success``), but part of a snap-through, which the verdict allows.
BETWEEN_BRANCHES = "between_branches"
#: Named outcomes of a station (``Equilibrium.outcome``).
OUTCOMES: tuple[str, ...] = (
    "ok",
    "tips_backward",
    "tips_forward",
    "spring_bottomed_out",
    "body_strikes_terrain",
    "track_would_stretch",
    "no_equilibrium",
    BETWEEN_BRANCHES,
)

Point = tuple[float, float]


def _pt(p: Any) -> list[float]:
    return [float(p[0]), float(p[1])]


@dataclass(frozen=True)
class WheelState:
    """One wheel at a station.

    Attributes
    ----------
    name, body
        W1..W8 and the body carrying its axle.
    center, radius
        Wheel centre [m] and radius [m].
    ground_force
        Terrain force on the robot through the track at this wheel [N] (normal to the terrain,
        plus the traction when this is the traction contact); ``(0, 0)`` when lifted.
    normal_force
        Magnitude of its normal component [N] (the paper's N_i, eqs. 3-8).
    contact_point
        Where the track touches the terrain under this wheel, ``None`` when lifted.
    touched
        Whether the track wraps this wheel (False: the track runs past it).
    clearance
        Signed distance from the wheel's rim to the terrain [m] (0 in contact).
    """

    name: str
    body: str
    center: Point
    radius: float
    ground_force: Point
    normal_force: float
    contact_point: Point | None
    touched: bool
    clearance: float


@dataclass(frozen=True)
class EdgeState:
    """A step edge (terrain corner) the track wraps (eqs. 19-22).

    Attributes
    ----------
    point
        The corner [m].
    force
        Terrain force on the track at the corner [N] (the paper's N_Ci is its vertical part).
    normal_force
        Its component along the corner's bisector normal [N].
    corner
        Index of the corner vertex in the terrain polyline.
    """

    point: Point
    force: Point
    normal_force: float
    corner: int


@dataclass(frozen=True)
class SpringState:
    """One spring at a station (eq. 10).

    ``state`` is ``"preload stop"`` (at ``max_length``, force between 0 and the preload plus the
    stop's reaction), ``"elastic"`` or ``"bump stop"`` (at ``min_length``). ``force`` is the
    total force across the spring's anchors, compression positive (elastic force plus the stop
    reaction).
    """

    name: str
    length: float
    force: float
    anchor_a: Point
    anchor_b: Point
    body_a: str
    body_b: str
    state: str
    stop_force: float


@dataclass(frozen=True)
class HingeState:
    """One arm's hinge at a station: its rotation and its stop (``Body.rotation_range``).

    ``rotation`` is the arm's rotation relative to the subframe from its design pose [rad]
    (:func:`~xxbot.kinematics.forward.arm_rotations`); ``state`` is ``"free"``, ``"lower stop"``
    (at ``rotation_range[0]``) or ``"upper stop"`` (at ``rotation_range[1]``).
    ``stop_moment`` is the stop's moment on the arm [N m], counter-clockwise positive (the
    subframe takes the opposite moment): >= 0 on the lower stop, <= 0 on the upper;
    ``stop_moment_magnitude`` is the stop's multiplier (>= 0). ``pivot``: the hinge [m].
    """

    name: str
    rotation: float
    rotation_range: tuple[float, float] | None
    state: str
    stop_moment: float
    stop_moment_magnitude: float
    pivot: Point


@dataclass(frozen=True)
class Span:
    """A straight span of the track from element ``start_of`` to ``end_of`` (W1..W8 or E<k>)."""

    start_of: str
    end_of: str
    start: Point
    end: Point
    tension: float


@dataclass(frozen=True)
class TrackState:
    """The track at a station.

    Attributes
    ----------
    length, nominal_length
        Length along the wheels and edges it wraps, and the nominal length (eq. 9) [m].
    tension_up
        Tension of the span W1 -> W2 [N].
    tension_down
        Tension of the span W8 -> W1 (tight side when driving up) [N].
    spans
        The straight spans in loop order W1 -> W2 -> ... -> W8 -> W1.
    taut
        True when the length constraint is active (``length == nominal_length``).
    """

    length: float
    nominal_length: float
    tension_up: float
    tension_down: float
    spans: tuple[Span, ...]
    taut: bool


@dataclass(frozen=True)
class Traction:
    """The tangential force the terrain must supply at the traction contact.

    ``contact`` names the contact (a wheel ``W3..W8`` or an edge ``E<k>``); the force acts on the
    track at ``point`` (``body == "track"``).
    """

    force: Point
    point: Point
    contact: str
    body: str = "track"


@dataclass(frozen=True)
class BodyState:
    """A rigid body: its weight (wheels included) [N] and centre of gravity [m]."""

    name: str
    weight: float
    cog: Point


@dataclass(frozen=True)
class Audit:
    """Independent check of one equilibrium (:func:`xxbot.statics.audit.audit`).

    Attributes
    ----------
    success
        All checks below their tolerances.
    message
        ``"ok"`` or what failed.
    force_residuals
        Per body: the resultant force [N] of everything acting on it (should be zero).
    moment_residuals
        Per body: the resultant moment about its reference point [N m].
    max_relative_residual
        Largest force residual over the weight, or moment residual over (weight x 1 m).
    track_length_error
        ``length - nominal`` [m] (must be ~0 when taut, <= 0 when slack).
    penetration
        Deepest penetration of a wheel or a span into the terrain [m] (>= 0).
    failures
        The names of the failed checks.
    """

    success: bool
    message: str
    force_residuals: Mapping[str, Point]
    moment_residuals: Mapping[str, float]
    max_relative_residual: float
    track_length_error: float
    penetration: float
    failures: tuple[str, ...] = ()

    @classmethod
    def of(cls, **fields: Any) -> Audit:
        """The audit with these fields, every one given (``failures`` too), as the constructor
        makes it but without the frozen dataclass's set of each field in turn (the audit makes
        one per station). A missing or unknown field raises TypeError."""
        return _of(cls, fields)

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {
            "success": self.success,
            "message": self.message,
            "force_residuals_N": {k: _pt(v) for k, v in self.force_residuals.items()},
            "moment_residuals_Nm": {k: float(v) for k, v in self.moment_residuals.items()},
            "max_relative_residual": float(self.max_relative_residual),
            "track_length_error_m": float(self.track_length_error),
            "penetration_m": float(self.penetration),
            "failures": list(self.failures),
        }


@dataclass(frozen=True)
class Stability:
    """Static stability at a station (:func:`xxbot.statics.stability.stability`).

    Attributes
    ----------
    margin
        Horizontal distance from the COG to the support point about which the robot would tip
        [m]; negative when it would tip. The smaller of the backward and forward margins.
    margin_backward, margin_forward
        Horizontal distance from the rearmost support point to the COG, and from the COG to the
        foremost support point [m].
    tipping_angle_margin
        Pitch rotation [rad] about the tipping support point that brings the COG over it
        (smaller of the two directions).
    tipping_angle_backward, tipping_angle_forward
        The same per direction [rad].
    rear_support, front_support
        The rearmost and foremost loaded support points [m] (``None`` when nothing is loaded).
    tipping_direction
        ``"backward"`` or ``"forward"``: the direction of the smaller margin.
    """

    margin: float
    margin_backward: float
    margin_forward: float
    tipping_angle_margin: float
    tipping_angle_backward: float
    tipping_angle_forward: float
    rear_support: Point | None
    front_support: Point | None
    tipping_direction: str

    @classmethod
    def of(cls, **fields: Any) -> Stability:
        """The stability with these fields, every one given, as the constructor makes it but
        without the frozen dataclass's set of each field in turn (one per station). A missing
        or unknown field raises TypeError."""
        return _of(cls, fields)


@dataclass(frozen=True)
class Jump:
    """A snap-through: the equilibrium branch ended between two stations.

    Attributes
    ----------
    s_before, s_after
        The last station on the old branch and the first on the new one [m].
    pitch_change
        ``theta1(after) - theta1(before)`` [rad].
    energy_released
        Potential energy (gravity + springs) released, compared at the same station: at the
        station nearest to ``s_before`` that the new branch, followed back, reaches, the old
        branch's energy (extrapolated along it, the drive's work, unless that station is
        ``s_before`` itself) minus the new one's [J]. A negative value comes with the words
        "no lower-energy equilibrium found" in ``where``: the sweep landed on the nearest
        verified equilibrium, not on one the robot falls to.
    where
        What ended the branch, in words (e.g. "W3 stopped by the riser at x = 1.250 m").
    point
        A representative point of the event (e.g. the contact that appeared) [m], or ``None``.
    """

    s_before: float
    s_after: float
    pitch_change: float
    energy_released: float
    where: str
    point: Point | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        return {
            "s_before_m": float(self.s_before),
            "s_after_m": float(self.s_after),
            "pitch_change_rad": float(self.pitch_change),
            "pitch_change_deg": math.degrees(self.pitch_change),
            "energy_released_J": float(self.energy_released),
            "where": self.where,
            "point_m": None if self.point is None else _pt(self.point),
        }


@dataclass(frozen=True, eq=False)
class ReportedArrays:
    """What an :class:`Equilibrium` reports about its wheels, track spans, step edges, springs,
    hinges and bodies, as flat arrays (the order of :attr:`Equilibrium.wheels` and the other
    tuples; SI units, the fields' meanings those of the component classes).

    The solver fills it in once per station; the audit and the stability margin read it, and
    the component objects (:class:`WheelState`, :class:`Span`, ...) are built from it when they
    are first asked for (a sweep asks for them only at the stations it keeps).
    :func:`reported_arrays` gives the same record from the objects themselves. Its arrays may
    be the solver's own (the model's radii, the loop's span ends): read them, never write them.
    """

    wheel_name: tuple[str, ...]
    wheel_body: tuple[str, ...]
    wheel_center: np.ndarray
    wheel_radius: np.ndarray
    wheel_ground: np.ndarray
    wheel_normal: np.ndarray
    #: Contact points, ``(0, 0)`` where :attr:`wheel_has_contact` is False.
    wheel_contact: np.ndarray
    wheel_has_contact: np.ndarray
    wheel_touched: np.ndarray
    wheel_clearance: np.ndarray
    span_start_of: tuple[str, ...]
    span_end_of: tuple[str, ...]
    span_start: np.ndarray
    span_end: np.ndarray
    span_tension: np.ndarray
    edge_point: np.ndarray
    edge_force: np.ndarray
    edge_normal: np.ndarray
    edge_corner: tuple[int, ...]
    spring_name: tuple[str, ...]
    spring_body_a: tuple[str, ...]
    spring_body_b: tuple[str, ...]
    spring_state: tuple[str, ...]
    spring_length: np.ndarray
    spring_force: np.ndarray
    spring_stop_force: np.ndarray
    spring_anchor_a: np.ndarray
    spring_anchor_b: np.ndarray
    hinge_name: tuple[str, ...]
    hinge_state: tuple[str, ...]
    hinge_range: tuple[tuple[float, float] | None, ...]
    hinge_rotation: np.ndarray
    hinge_stop_moment: np.ndarray
    hinge_pivot: np.ndarray
    body_name: tuple[str, ...]
    body_weight: np.ndarray
    body_cog: np.ndarray
    track_length: float
    track_nominal_length: float
    tension_up: float
    tension_down: float
    taut: bool

    @classmethod
    def of(cls, **fields: Any) -> ReportedArrays:
        """The record with these fields, every one given, as the constructor makes it but
        without the frozen dataclass's set of each of its 43 fields in turn (measured 24 Dec:
        34 us a record on the shared machine, this 2 us; the solver makes one per solve). A
        missing or unknown field raises TypeError, as the constructor does."""
        return _of(cls, fields)

    @classmethod
    def of_fields(cls, fields: dict[str, Any]) -> ReportedArrays:
        """:meth:`of` from a dictionary of every field, unchecked and taken as the record's
        own (the solver's, whose fields are fixed: a test holds them to :meth:`of`'s; about
        half the time of the call with 43 keywords)."""
        return _made(cls, fields)


@functools.cache
def _record_fields(cls) -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(cls))


def _of(cls, fields: dict[str, Any]):
    """An instance of the frozen dataclass ``cls`` (one without ``__post_init__``) with
    ``fields``, every one given: as its constructor makes it, without the set of each field
    in turn. A missing or unknown field raises TypeError, as the constructor does."""
    names = _record_fields(cls)
    if fields.keys() != names:
        missing, unknown = sorted(names - fields.keys()), sorted(fields.keys() - names)
        raise TypeError(f"{cls.__name__}: missing fields {missing}, unknown {unknown}")
    return _made(cls, fields)


def _made(cls, fields: dict[str, Any]):
    """An instance of the frozen dataclass ``cls`` holding ``fields`` as they are, in their
    order, unchecked: its ``__dict__`` filled at once instead of the constructor's set of each
    field in turn."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


@functools.cache
def _init_fields(cls):
    """The constructor's fields of :class:`Equilibrium` ``cls``: their names, those without a
    default (the component fields apart), the plain defaults and the default factories."""
    init = [f for f in dataclasses.fields(cls) if f.init]
    plain = [f for f in init if f.name not in _REPORTED_FIELDS]
    required = frozenset(f.name for f in plain if f.default is dataclasses.MISSING
                         and f.default_factory is dataclasses.MISSING)
    defaults = {f.name: f.default for f in plain if f.default is not dataclasses.MISSING}
    factories = tuple((f.name, f.default_factory) for f in plain
                      if f.default_factory is not dataclasses.MISSING)
    return frozenset(f.name for f in init), required, defaults, factories


def _points(a: np.ndarray) -> np.ndarray:
    return np.array(a, dtype=float).reshape(-1, 2)


def reported_arrays(eq: Equilibrium) -> ReportedArrays:
    """The :class:`ReportedArrays` of ``eq`` read from its component objects (what
    :func:`xxbot.statics.audit.audit` checks: the objects as they are, changed or not)."""
    wheels, spans, edges, springs, hinges = (eq.wheels, eq.track.spans, eq.edges, eq.springs,
                                             eq.hinges)
    return ReportedArrays(
        wheel_name=tuple(w.name for w in wheels), wheel_body=tuple(w.body for w in wheels),
        wheel_center=_points([w.center for w in wheels]),
        wheel_radius=np.array([w.radius for w in wheels], dtype=float),
        wheel_ground=_points([w.ground_force for w in wheels]),
        wheel_normal=np.array([w.normal_force for w in wheels], dtype=float),
        wheel_contact=_points([w.contact_point if w.contact_point is not None else (0.0, 0.0)
                               for w in wheels]),
        wheel_has_contact=np.array([w.contact_point is not None for w in wheels], dtype=bool),
        wheel_touched=np.array([w.touched for w in wheels], dtype=bool),
        wheel_clearance=np.array([w.clearance for w in wheels], dtype=float),
        span_start_of=tuple(sp.start_of for sp in spans),
        span_end_of=tuple(sp.end_of for sp in spans),
        span_start=_points([sp.start for sp in spans]),
        span_end=_points([sp.end for sp in spans]),
        span_tension=np.array([sp.tension for sp in spans], dtype=float),
        edge_point=_points([e.point for e in edges]),
        edge_force=_points([e.force for e in edges]),
        edge_normal=np.array([e.normal_force for e in edges], dtype=float),
        edge_corner=tuple(int(e.corner) for e in edges),
        spring_name=tuple(s.name for s in springs),
        spring_body_a=tuple(s.body_a for s in springs),
        spring_body_b=tuple(s.body_b for s in springs),
        spring_state=tuple(s.state for s in springs),
        spring_length=np.array([s.length for s in springs], dtype=float),
        spring_force=np.array([s.force for s in springs], dtype=float),
        spring_stop_force=np.array([s.stop_force for s in springs], dtype=float),
        spring_anchor_a=_points([s.anchor_a for s in springs]),
        spring_anchor_b=_points([s.anchor_b for s in springs]),
        hinge_name=tuple(h.name for h in hinges), hinge_state=tuple(h.state for h in hinges),
        hinge_range=tuple(h.rotation_range for h in hinges),
        hinge_rotation=np.array([h.rotation for h in hinges], dtype=float),
        hinge_stop_moment=np.array([h.stop_moment for h in hinges], dtype=float),
        hinge_pivot=_points([h.pivot for h in hinges]),
        body_name=tuple(b.name for b in eq.bodies),
        body_weight=np.array([b.weight for b in eq.bodies], dtype=float),
        body_cog=_points([b.cog for b in eq.bodies]),
        track_length=eq.track.length, track_nominal_length=eq.track.nominal_length,
        tension_up=eq.track.tension_up, tension_down=eq.track.tension_down,
        taut=eq.track.taut,
    )


# The wheels, springs and hinges (nine, nine and seven fields) are made by :func:`_of`, each
# field given, without the frozen dataclass's set of each field in turn; the smaller objects
# by their constructors (positional: faster for them than a dictionary of their fields).


def _wheels_of(r: ReportedArrays) -> tuple[WheelState, ...]:
    c, g, cp = r.wheel_center.tolist(), r.wheel_ground.tolist(), r.wheel_contact.tolist()
    has, touched = r.wheel_has_contact.tolist(), r.wheel_touched.tolist()
    radius, normal, clear = (r.wheel_radius.tolist(), r.wheel_normal.tolist(),
                             r.wheel_clearance.tolist())
    body = r.wheel_body
    return tuple(
        _of(WheelState, {"name": name, "body": body[i], "center": tuple(c[i]),
                         "radius": radius[i], "ground_force": tuple(g[i]),
                         "normal_force": normal[i],
                         "contact_point": tuple(cp[i]) if has[i] else None,
                         "touched": touched[i], "clearance": clear[i]})
        for i, name in enumerate(r.wheel_name))


def _edges_of(r: ReportedArrays) -> tuple[EdgeState, ...]:
    return tuple(
        EdgeState(point=tuple(r.edge_point[k]), force=tuple(r.edge_force[k]),
                  normal_force=float(r.edge_normal[k]), corner=corner)
        for k, corner in enumerate(r.edge_corner))


def _springs_of(r: ReportedArrays) -> tuple[SpringState, ...]:
    a, b = r.spring_anchor_a.tolist(), r.spring_anchor_b.tolist()
    length, force, stop = (r.spring_length.tolist(), r.spring_force.tolist(),
                           r.spring_stop_force.tolist())
    body_a, body_b, state = r.spring_body_a, r.spring_body_b, r.spring_state
    return tuple(
        _of(SpringState, {"name": name, "length": length[k], "force": force[k],
                          "anchor_a": tuple(a[k]), "anchor_b": tuple(b[k]),
                          "body_a": body_a[k], "body_b": body_b[k], "state": state[k],
                          "stop_force": stop[k]})
        for k, name in enumerate(r.spring_name))


def _hinges_of(r: ReportedArrays) -> tuple[HingeState, ...]:
    rot, moment, pivot = (r.hinge_rotation.tolist(), r.hinge_stop_moment.tolist(),
                          r.hinge_pivot.tolist())
    ranges, state = r.hinge_range, r.hinge_state
    return tuple(
        _of(HingeState, {"name": name, "rotation": rot[a], "rotation_range": ranges[a],
                         "state": state[a], "stop_moment": moment[a],
                         "stop_moment_magnitude": abs(moment[a]), "pivot": tuple(pivot[a])})
        for a, name in enumerate(r.hinge_name))


def _bodies_of(r: ReportedArrays) -> tuple[BodyState, ...]:
    weight, cog = r.body_weight.tolist(), r.body_cog.tolist()
    return tuple(BodyState(name, weight[i], tuple(cog[i])) for i, name in enumerate(r.body_name))


def _track_of(r: ReportedArrays) -> TrackState:
    start, end, tension = r.span_start.tolist(), r.span_end.tolist(), r.span_tension.tolist()
    spans = tuple(Span(a, b, tuple(start[j]), tuple(end[j]), tension[j])
                  for j, (a, b) in enumerate(zip(r.span_start_of, r.span_end_of, strict=True)))
    return TrackState(length=r.track_length, nominal_length=r.track_nominal_length,
                      tension_up=r.tension_up, tension_down=r.tension_down, spans=spans,
                      taut=r.taut)


class _Reported:
    """A field of :class:`Equilibrium` that, given as :data:`FROM_REPORTED`, is built from the
    instance's :class:`ReportedArrays` on first access (then kept); given as a value, it is
    that value (as :func:`dataclasses.replace` gives it). No default: the field stays
    required (a dataclass descriptor field whose class access raises AttributeError)."""

    def __init__(self, build, default: Any = dataclasses.MISSING) -> None:
        self.build = build
        self.default = default

    def __set_name__(self, owner, name: str) -> None:
        self.name = name
        self.slot = "_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            if self.default is dataclasses.MISSING:
                raise AttributeError(self.name)
            return self.default
        d = obj.__dict__
        value = d.get(self.slot)
        if value is None:
            value = d[self.slot] = self.build(d["reported"])
        return value

    def __set__(self, obj, value) -> None:
        if value is not FROM_REPORTED:
            obj.__dict__[self.slot] = value


_REPORTED_FIELDS = ("bodies", "wheels", "edges", "springs", "track", "hinges")

#: Passed for a component field of :class:`Equilibrium` built from its record
#: (:meth:`Equilibrium.from_reported`).
FROM_REPORTED = object()


@dataclass(frozen=True)
class Equilibrium:
    """The quasi-static equilibrium at one station (see ``solve_station``).

    Attributes
    ----------
    s
        Station: X of the sprocket centre A [m].
    success
        True only for a verified equilibrium (the :attr:`audit` passed) with every body clear of
        the terrain and a non-negative stability margin.
    outcome
        One of :data:`OUTCOMES`.
    message
        ``"ok"`` or what failed and why.
    q
        The 9 DOFs ``x_A, z_A, theta1..theta7`` (docs/architecture.md).
    pivots
        World positions of A, D, F, V, E [m].
    cog
        Centre of gravity of the half-vehicle [m].
    bodies, wheels, edges, springs, track, traction
        See the component classes.
    drive_torque
        Sprocket torque ``C = r1 (T_down - T_up)`` [N m] (eq. 18).
    friction_required
        ``|traction| / sum of normal terrain forces``.
    friction_exceeded
        ``friction_required > mu_static`` (0.9 by default, Table 4).
    clearance
        Smallest distance between the subframe outline and the terrain [m] (negative: strikes).
    energy
        Potential energy, gravity plus springs [J].
    audit, stability
        The independent checks.
    iterations, solver
        Newton iterations and which path found it (``"newton"``, ``"fallback"``).
    active
        The active constraints (names) of the solution.
    jump
        Set on the first station after a snap-through.
    hinges
        The arms' hinges (rotation, stop state, stop moment), ARM_NAMES order.
    """

    s: float
    success: bool
    outcome: str
    message: str
    q: np.ndarray
    pivots: Mapping[str, Point]
    cog: Point
    bodies: tuple[BodyState, ...] = _Reported(_bodies_of)
    wheels: tuple[WheelState, ...] = _Reported(_wheels_of)
    edges: tuple[EdgeState, ...] = _Reported(_edges_of)
    springs: tuple[SpringState, ...] = _Reported(_springs_of)
    track: TrackState = _Reported(_track_of)
    traction: Traction
    drive_torque: float
    friction_required: float
    friction_exceeded: bool
    clearance: float
    energy: float
    audit: Audit
    stability: Stability
    iterations: int = 0
    solver: str = "newton"
    active: tuple[str, ...] = ()
    jump: Jump | None = None
    residual_norm: float = float("nan")
    extras: Mapping[str, Any] = field(default_factory=dict)
    hinges: tuple[HingeState, ...] = _Reported(_hinges_of, default=())
    #: The flat record the component fields above were built from (None when they were given
    #: as objects, e.g. by :func:`dataclasses.replace`).
    reported: ReportedArrays | None = field(default=None, init=False, repr=False,
                                            compare=False)

    @classmethod
    def from_reported(cls, reported: ReportedArrays, **fields: Any) -> Equilibrium:
        """An equilibrium whose component fields (bodies, wheels, edges, springs, track,
        hinges) are built from ``reported`` when first asked for.

        Made as the constructor makes it (every field given or its default, a component field
        given as an object kept as that object), without the frozen dataclass's set of each of
        its fields in turn (measured 24 Dec: 25 us an equilibrium on the shared machine, this
        about 8 us; the solver makes one per solve). A missing or unknown field raises
        TypeError, as the constructor does."""
        names, required, defaults, factories = _init_fields(cls)
        if not fields.keys() <= names or not required <= fields.keys():
            raise TypeError(f"{cls.__name__}: unknown fields {sorted(fields.keys() - names)}, "
                            f"missing {sorted(required - fields.keys())}")
        eq = object.__new__(cls)
        d = eq.__dict__
        d.update(defaults)
        for name, factory in factories:
            if name not in fields:
                d[name] = factory()
        if not fields.keys().isdisjoint(_REPORTED_FIELDS):  # the solver gives none of them
            for name in _REPORTED_FIELDS:  # as the fields' descriptors store them
                value = fields.pop(name, FROM_REPORTED)
                if value is not FROM_REPORTED:
                    d["_" + name] = value
        d.update(fields)
        d["reported"] = reported
        return eq

    @classmethod
    def from_fields(cls, reported: ReportedArrays, fields: dict[str, Any]) -> Equilibrium:
        """:meth:`from_reported` from a dictionary of every field but the component ones,
        defaults included, unchecked (the solver's, whose fields are fixed: a test holds them
        to :meth:`from_reported`'s)."""
        eq = _made(cls, fields)
        eq.__dict__["reported"] = reported
        return eq

    # -- convenience ----------------------------------------------------------------------
    @property
    def pitch(self) -> float:
        """SF pitch theta1 [rad], positive nose-up."""
        return float(self.q[2])

    @property
    def stability_margin(self) -> float:
        """Static stability margin [m] (negative: it would tip)."""
        return self.stability.margin

    def normal_forces(self) -> dict[str, float]:
        """Normal terrain force magnitude per ground wheel W3..W8 [N]."""
        return {w.name: w.normal_force for w in self.wheels if w.name not in ("W1", "W2")}

    def spring_forces(self) -> dict[str, float]:
        """Spring force per spring (compression positive) [N]."""
        return {s.name: s.force for s in self.springs}

    # -- export ---------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """One station of ``climb.json`` (shared/contracts/climb.schema.json), plus extras."""
        dofs = dict(zip(
            ("x_A_m", "z_A_m", "theta1_rad", "theta2_rad", "theta3_rad", "theta4_rad",
             "theta5_rad", "theta6_rad", "theta7_rad"),
            (float(v) for v in self.q),
            strict=True,
        ))
        return {
            "s_m": float(self.s),
            "success": bool(self.success),
            "outcome": self.outcome,
            "message": self.message,
            "dofs": dofs,
            "cog_m": _pt(self.cog),
            "pivots_m": {k: _pt(v) for k, v in self.pivots.items()},
            "wheels": [
                {
                    "name": w.name,
                    "body": w.body,
                    "center_m": _pt(w.center),
                    "radius_m": float(w.radius),
                    "ground_force_N": _pt(w.ground_force),
                    "normal_force_N": float(w.normal_force),
                    "contact_point_m": None if w.contact_point is None else _pt(w.contact_point),
                    "touched_by_track": bool(w.touched),
                    "clearance_m": float(w.clearance),
                }
                for w in self.wheels
            ],
            "edges": [
                {
                    "point_m": _pt(e.point),
                    "force_N": _pt(e.force),
                    "normal_force_N": float(e.normal_force),
                    "corner_index": int(e.corner),
                }
                for e in self.edges
            ],
            "springs": [
                {
                    "name": s.name,
                    "length_m": float(s.length),
                    "force_N": float(s.force),
                    "anchor_a_m": _pt(s.anchor_a),
                    "anchor_b_m": _pt(s.anchor_b),
                    "body_a": s.body_a,
                    "body_b": s.body_b,
                    "state": s.state,
                    "stop_force_N": float(s.stop_force),
                }
                for s in self.springs
            ],
            "track": {
                "length_m": float(self.track.length),
                "nominal_length_m": float(self.track.nominal_length),
                "tension_up_N": float(self.track.tension_up),
                "tension_down_N": float(self.track.tension_down),
                "taut": bool(self.track.taut),
                "spans": [
                    {
                        "from": sp.start_of,
                        "to": sp.end_of,
                        "start_m": _pt(sp.start),
                        "end_m": _pt(sp.end),
                        "tension_N": float(sp.tension),
                    }
                    for sp in self.track.spans
                ],
            },
            "traction": {
                "force_N": _pt(self.traction.force),
                "point_m": _pt(self.traction.point),
                "body": self.traction.body,
                "contact": self.traction.contact,
            },
            "drive_torque_Nm": float(self.drive_torque),
            "stability_margin_m": float(self.stability.margin),
            "stability_margin_backward_m": float(self.stability.margin_backward),
            "stability_margin_forward_m": float(self.stability.margin_forward),
            "tipping_angle_margin_rad": float(self.stability.tipping_angle_margin),
            "clearance_m": float(self.clearance),
            "friction_required": float(self.friction_required),
            "friction_exceeded": bool(self.friction_exceeded),
            "energy_J": float(self.energy),
            "jump": None if self.jump is None else self.jump.to_dict(),
            "bodies": [
                {"name": b.name, "weight_N": float(b.weight), "cog_m": _pt(b.cog)}
                for b in self.bodies
            ],
            "audit": self.audit.to_dict(),
            "solver": self.solver,
            "iterations": int(self.iterations),
            "active": list(self.active),
            "hinges": [
                {
                    "name": h.name,
                    "rotation_rad": float(h.rotation),
                    "rotation_range_rad": (None if h.rotation_range is None
                                           else [float(v) for v in h.rotation_range]),
                    "state": h.state,
                    "stop_moment_Nm": float(h.stop_moment),
                }
                for h in self.hinges
            ],
        }

    def to_row(self) -> dict[str, Any]:
        """One flat row (the columns of :meth:`to_dataframe`)."""
        row: dict[str, Any] = {
            "s_m": float(self.s),
            "success": bool(self.success),
            "outcome": self.outcome,
            "message": self.message,
            "pitch_deg": math.degrees(self.pitch),
        }
        for name, v in zip(("x_A_m", "z_A_m", "theta1_rad", "theta2_rad", "theta3_rad",
                            "theta4_rad", "theta5_rad", "theta6_rad", "theta7_rad"), self.q,
                           strict=True):
            row[name] = float(v)
        row["cog_x_m"], row["cog_z_m"] = (float(v) for v in self.cog)
        for w in self.wheels:
            if w.name in ("W1", "W2"):
                continue
            row[f"N{w.name[1:]}_N"] = float(w.normal_force)
        for k, e in enumerate(self.edges):
            row[f"E{k}_N"] = float(e.normal_force)
        row["edges_total_N"] = float(sum(e.normal_force for e in self.edges))
        for s in self.springs:
            row[f"{s.name}_length_m"] = float(s.length)
            row[f"{s.name}_force_N"] = float(s.force)
        row["T_up_N"] = float(self.track.tension_up)
        row["T_down_N"] = float(self.track.tension_down)
        row["track_length_m"] = float(self.track.length)
        row["drive_torque_Nm"] = float(self.drive_torque)
        row["traction_x_N"], row["traction_z_N"] = (float(v) for v in self.traction.force)
        row["friction_required"] = float(self.friction_required)
        row["stability_margin_m"] = float(self.stability.margin)
        row["tipping_angle_margin_deg"] = math.degrees(self.stability.tipping_angle_margin)
        row["clearance_m"] = float(self.clearance)
        row["energy_J"] = float(self.energy)
        row["audit_residual"] = float(self.audit.max_relative_residual)
        row["jump"] = self.jump is not None
        row["solver"] = self.solver
        row["iterations"] = int(self.iterations)
        return row

    def to_dataframe(self) -> Any:
        """A one-row :class:`pandas.DataFrame` (see :meth:`to_row`)."""
        import pandas as pd

        return pd.DataFrame([self.to_row()])


#: Outcome the verdict names for an ``ok`` station that needs more friction than ``mu_s``.
SLIPS = "slips"


#: Values of a sweep's extreme within this (relative, and absolute in the value's unit) of
#: the extreme are ties: :func:`xxbot.statics.climb.summarize` and
#: :func:`xxbot.report.tables.climb_summary` report the first of them. On a regular flight a
#: state repeats one step further on (docs/climb.md, "A regular flight repeats itself") with
#: the same forces to round-off, and which copy round-off makes the larger one moves with the
#: last digits (the paper's ascent: its peak friction 0.718 at 1.240 and at 1.490 m, equal to
#: 3e-15).
EXTREME_TIE = 1e-9


def first_extreme(values: Any, largest: bool) -> int:
    """Index of the first of ``values`` within :data:`EXTREME_TIE` of their largest
    (``largest``) or smallest value."""
    v = np.asarray(values, dtype=float)
    k = int(np.argmax(v) if largest else np.argmin(v))  # numpy's: the first NaN, if any
    best = float(v[k])
    if not math.isfinite(best):
        return k
    tie = EXTREME_TIE * max(1.0, abs(best))
    near = v >= best - tie if largest else v <= best + tie
    return int(np.flatnonzero(near)[0])


def passes_verdict(success: Any, margin: Any, friction: Any, mu_static: float,
                   between: Any = False) -> Any:
    """The climb verdict of one station (or of arrays of them, elementwise).

    A station passes when it is ``ok`` (``success``: a verified equilibrium, every body clear
    of the terrain, no spring on its bump stop, a stability margin of at least
    ``MIN_MARGIN``), its static stability margin is positive, and the friction it requires
    (traction over the sum of the normal terrain forces) is at most the static friction
    coefficient ``mu_static`` (0.9, the paper's Table 4): where it needs more, the track slips.
    A station :data:`BETWEEN_BRANCHES` (``between``: no equilibrium, in the gap a snap-through
    crosses) passes too, as the snap-through does. The robot climbs when every station passes
    (:attr:`ClimbSummary.climbed`). This is the one definition: the statics' summary,
    ``xxbot climb``'s report (:mod:`xxbot.report.tables`) and the design rows
    (:mod:`xxbot.design.envelope`) all use it.

    Parameters
    ----------
    success, margin, friction
        ``Equilibrium.success``, ``stability.margin`` [m] and ``friction_required`` (scalars or
        arrays of the same shape).
    mu_static
        The static friction coefficient.
    between
        Whether the station's outcome is :data:`BETWEEN_BRANCHES` (scalar or the same shape).

    Returns
    -------
    bool or numpy.ndarray of bool
    """
    if (type(success) is bool and type(margin) is float and type(friction) is float
            and type(mu_static) is float and type(between) is bool):  # one station, unwrapped
        return (success and margin > 0 and not friction > mu_static) or between
    ok = ((np.asarray(success, dtype=bool) & (np.asarray(margin, dtype=float) > 0)
           & ~(np.asarray(friction, dtype=float) > mu_static)) | np.asarray(between, dtype=bool))
    return bool(ok) if ok.ndim == 0 else ok


def station_failure(st: Equilibrium, mu_static: float) -> tuple[str, str] | None:
    """Why a station fails the verdict (:func:`passes_verdict`): ``None`` when it passes, else
    ``(outcome, reason)``: the station's own outcome and message when it is not ``ok``;
    ``tips_backward`` / ``tips_forward`` for an ``ok`` station with a margin that is not
    positive; :data:`SLIPS` with the friction required for one that needs more than
    ``mu_static``."""
    margin, friction = st.stability.margin, st.friction_required
    if passes_verdict(st.success, margin, friction, mu_static,
                      st.outcome == BETWEEN_BRANCHES):
        return None
    if not st.success:
        return st.outcome, st.message
    if not margin > 0:
        return (f"tips_{st.stability.tipping_direction}",
                f"stability margin {margin * 1e3:.2f} mm, not positive")
    return SLIPS, (f"friction required {friction:.3f} > mu_s = {mu_static:g} "
                   f"(the track slips)")


@dataclass(frozen=True)
class ClimbSummary:
    """Summary of a climb.

    Attributes
    ----------
    climbed
        The verdict: every station passes :func:`passes_verdict` (``ok``, a positive stability
        margin, and no more friction required than ``mu_static``). Set from the stations by
        :meth:`with_verdict` (a :class:`ClimbResult` applies it when it is built).
    n_stations, n_failed
        Station counts (``n_failed``: stations that are not ``ok``).
    worst_margin, worst_margin_s
        Smallest stability margin [m] and its station [m].
    peak_spring_force, peak_spring_name, peak_spring_s
        Largest spring force [N], which spring, where.
    peak_torque, peak_torque_s
        Largest |drive torque| [N m] and where.
    peak_friction, peak_friction_s
        Largest friction required and where.
    min_clearance, min_clearance_s
        Smallest subframe clearance [m] and where.
    n_jumps
        Snap-throughs.
    n_between
        Stations :data:`BETWEEN_BRANCHES` (no equilibrium, in the gap a snap-through crosses;
        not failures of the verdict). Set by :meth:`with_verdict`.
    failures
        ``(s, outcome, message)`` of each failed station (not ``ok``).
    direction
        ``"ascend"`` or ``"descend"`` (the verb of the one-line summary).
    mu_static
        The static friction coefficient of the verdict (NaN until :meth:`with_verdict`).
    slips
        ``(s, friction_required)`` of each ``ok`` station that needs more friction than
        ``mu_static``, in sweep order.
    first_failure
        ``(s, outcome, reason)`` of the first station, in sweep order, that fails the verdict
        (:func:`station_failure`: a failed station's outcome and message, or
        :data:`SLIPS` and the friction it needs); ``None`` when it climbs.
    """

    climbed: bool
    n_stations: int
    n_failed: int
    worst_margin: float
    worst_margin_s: float
    peak_spring_force: float
    peak_spring_name: str
    peak_spring_s: float
    peak_torque: float
    peak_torque_s: float
    peak_friction: float
    peak_friction_s: float
    min_clearance: float
    min_clearance_s: float
    n_jumps: int
    failures: tuple[tuple[float, str, str], ...] = ()
    direction: str = "ascend"
    mu_static: float = float("nan")
    slips: tuple[tuple[float, float], ...] = ()
    first_failure: tuple[float, str, str] | None = None
    n_between: int = 0

    def with_verdict(self, stations: tuple[Equilibrium, ...] | list[Equilibrium],
                     mu_static: float) -> ClimbSummary:
        """This summary with the verdict (:attr:`climbed`, :attr:`n_failed`,
        :attr:`failures`, :attr:`slips`, :attr:`first_failure`, :attr:`mu_static`) taken from
        ``stations`` (sweep order) by :func:`passes_verdict`, and :attr:`n_between`; the
        extremes are kept."""
        mu = float(mu_static)
        first = None
        slips = []
        failures = []
        for st in stations:
            why = station_failure(st, mu)
            if why is None:
                continue
            if first is None:
                first = (float(st.s), why[0], why[1])
            if why[0] == SLIPS:
                slips.append((float(st.s), float(st.friction_required)))
            if not st.success:
                failures.append((float(st.s), st.outcome, st.message))
        return dataclasses.replace(self, climbed=first is None and bool(stations),
                                   n_failed=len(failures), failures=tuple(failures),
                                   mu_static=mu, slips=tuple(slips), first_failure=first,
                                   n_between=sum(st.outcome == BETWEEN_BRANCHES
                                                 for st in stations))

    def to_dict(self) -> dict[str, Any]:
        """Plain dictionary (JSON-ready)."""
        first = self.first_failure
        return {
            "climbed": self.climbed,
            "n_stations": self.n_stations,
            "n_failed": self.n_failed,
            "worst_margin_m": self.worst_margin,
            "worst_margin_s_m": self.worst_margin_s,
            "peak_spring_force_N": self.peak_spring_force,
            "peak_spring": self.peak_spring_name,
            "peak_spring_s_m": self.peak_spring_s,
            "peak_torque_Nm": self.peak_torque,
            "peak_torque_s_m": self.peak_torque_s,
            "peak_friction_required": self.peak_friction,
            "peak_friction_s_m": self.peak_friction_s,
            "min_clearance_m": self.min_clearance,
            "min_clearance_s_m": self.min_clearance_s,
            "n_jumps": self.n_jumps,
            "n_between_branches": self.n_between,
            "failures": [{"s_m": s, "outcome": o, "message": m} for s, o, m in self.failures],
            "mu_static": None if math.isnan(self.mu_static) else self.mu_static,
            "slips": [{"s_m": s, "friction_required": f} for s, f in self.slips],
            "first_failure": (None if first is None else
                              {"s_m": first[0], "outcome": first[1], "reason": first[2]}),
        }

    def __str__(self) -> str:
        verb = "descend" if self.direction == "descend" else "climb"
        why = []
        if self.n_failed:
            why.append(f"{self.n_failed} stations failed")
        if self.slips:
            why.append(f"{len(self.slips)} need friction > mu_s = {self.mu_static:g}")
        if not why and self.first_failure is not None:
            s, _, reason = self.first_failure
            why.append(f"{reason} at s = {s:.3f} m")
        verdict = (f"{verb}ed" if self.climbed
                   else f"did NOT {verb} ({'; '.join(why) or 'no stations'})")
        return (
            f"{verdict}: {self.n_stations} stations, {self.n_jumps} snap-through(s)"
            + (f" ({self.n_between} station(s) between two branches, snapped across)"
               if self.n_between else "")
            + f"; worst margin {self.worst_margin * 1e3:.1f} mm at "
            f"s = {self.worst_margin_s:.3f} m; peak spring force {self.peak_spring_force:.0f} N "
            f"({self.peak_spring_name}) at "
            f"s = {self.peak_spring_s:.3f} m; peak torque {self.peak_torque:.1f} N m at "
            f"s = {self.peak_torque_s:.3f} m; peak friction required {self.peak_friction:.2f} "
            f"at s = {self.peak_friction_s:.3f} m; min clearance {self.min_clearance * 1e3:.1f} mm"
        )


@dataclass(frozen=True)
class ClimbResult:
    """A quasi-static sweep over a terrain (:func:`xxbot.statics.climb.climb`).

    Attributes
    ----------
    robot, terrain
        The descriptions analysed.
    direction
        ``"ascend"`` or ``"descend"``.
    step
        Sweep step in ``s`` [m].
    stations
        One :class:`Equilibrium` per station, in sweep order.
    success
        Same as ``summary.climbed``: the verdict (:func:`passes_verdict`).
    message
        One line.
    summary
        :class:`ClimbSummary`. Its verdict is (re)taken from :attr:`stations` and
        :attr:`mu_static` when the result is built (:meth:`ClimbSummary.with_verdict`), and
        ``success`` (and a ``message`` that was the summary's line) follow it, so a result
        never carries another definition of "climbs".
    terrain_polyline
        The terrain vertices [m], ``(n, 2)``.
    wall_time
        Seconds the sweep took.
    mu_static
        Static friction coefficient used for ``friction_exceeded``.
    rear_first
        The robot travelled rear first (towards -X of ``terrain``, which is then the travelled
        terrain mirrored into the robot's frame; the stations in the order it met them, ``s``
        decreasing).
    """

    robot: Any
    terrain: Any
    direction: str
    step: float
    stations: tuple[Equilibrium, ...]
    success: bool
    message: str
    summary: ClimbSummary
    terrain_polyline: np.ndarray
    wall_time: float = float("nan")
    mu_static: float = 0.9
    rear_first: bool = False

    def __post_init__(self) -> None:
        summary = self.summary.with_verdict(self.stations, self.mu_static)
        if self.message == str(self.summary):
            object.__setattr__(self, "message", str(summary))
        object.__setattr__(self, "summary", summary)
        object.__setattr__(self, "success", summary.climbed)

    @property
    def s(self) -> np.ndarray:
        """Stations [m]."""
        return np.array([st.s for st in self.stations])

    @property
    def jumps(self) -> tuple[Jump, ...]:
        """All snap-throughs, in sweep order."""
        return tuple(st.jump for st in self.stations if st.jump is not None)

    def to_dict(self) -> dict[str, Any]:
        """``climb.json`` as a dictionary (shared/contracts/climb.schema.json)."""
        r = self.robot
        return {
            "weight_N": float(r.weight),
            "track_length_nominal_m": float(r.track.nominal_length),
            "direction": self.direction,
            "step_m": float(self.step),
            "mu_static": float(self.mu_static),
            "station_coordinate": "s_m is the X of the sprocket centre A (the DOF x_A)",
            "travel": "rear_first" if self.rear_first else "front_first",
            "frame": ("the robot's: X forward of the robot, against the direction of travel "
                      "(the robot travels rear first, towards -X; the terrain is the travelled "
                      "one mirrored; the stations in the order of travel, s_m decreasing)"
                      if self.rear_first else "X horizontal in the direction of travel, Z up"),
            "robot": {
                "name": r.name,
                "mass_kg": float(r.mass),
                "springs": [
                    {
                        "name": s.name,
                        "body_a": s.body_a,
                        "body_b": s.body_b,
                        "max_length_m": float(s.max_length),
                        "min_length_m": float(s.min_length),
                        "preload_N": float(s.preload),
                        "stiffness_N_per_m": float(s.stiffness),
                    }
                    for s in r.springs
                ],
                "wheels": [
                    {"name": w.name, "body": w.body, "radius_m": float(w.radius)}
                    for w in r.wheels
                ],
            },
            "terrain": {"polyline_m": [_pt(p) for p in np.asarray(self.terrain_polyline)]},
            "summary": self.summary.to_dict(),
            "stations": [st.to_dict() for st in self.stations],
        }

    def to_dataframe(self) -> Any:
        """A :class:`pandas.DataFrame`, one row per station (see :meth:`Equilibrium.to_row`)."""
        import pandas as pd

        return pd.DataFrame([st.to_row() for st in self.stations])
