"""The paper's own square system (Sections 3-4, Appendix C), written as force equations.

This is the independent check (a) of a quasi-static equilibrium (issue 3): given a solution --
positions, forces and the active set -- found by any method (the core solver of
:mod:`xxbot.statics.equilibrium`, or :mod:`xxbot.statics.slsqp_reference`), the paper's force
and moment balances, with that active set fixed, are solved by Newton's method from a perturbed
neighbourhood of the solution; the two must agree. Nothing here calls the energy model or the
core solver: the equations are derived body by body, as in the paper.

Traction model (what holds the robot at its station)
----------------------------------------------------
The paper has no tangential terrain force (its C is then undetermined, see below). Two models
of it are available (:class:`Traction`):

* ``on="contacts"`` -- the core's model, *uniform mobilisation*: every loaded contact k (wheel,
  terrain feature) of a wheel W2..W8 that the track wraps supplies a tangential force
  ``f_k = mu N_k`` along ``t_k = -perp(n_k) = (n_z, -n_x)`` (``n_k`` the unit contact normal
  from the terrain to the wheel centre: ``t`` points forward under a ground wheel, upward
  against a riser), with ONE unknown ratio ``mu`` for the whole station (it may be negative).
  The force acts on the track at the contact point ``c - r n``. Every step edge in the loop
  has the same friction: its reaction on the track is ``N_Ci (nb + mu tb)``, ``nb`` the
  bisector of the two spans (along ``d_in - d_out``), ``tb = -perp(nb)``, so that the tension
  is multiplied across it by the capstan factor of a point (eqs. 19-20 below). Contacts of the
  sprocket W1 and of wheels the track does not wrap are frictionless.
* ``on=<body>`` (e.g. ``"SF"`` at point ``"A"``) -- a station force of unknown magnitude along a
  fixed direction: the multiplier of a plain ``x_A = s`` constraint (a plain energy
  minimisation, the SLSQP reference). All contacts and edges are then frictionless.

Unknowns (generalising Table 3)
-------------------------------
* the 9 DOFs ``q`` (Table 2);
* one tension per straight span of the track, in loop order W1 -> W2 -> ... -> W8 -> W1 with the
  step edges that press on the track inserted between the wheels (the paper's T1..T8 and the
  T_Ci of eq. 19-20); span 0 leaves the sprocket (T1 = T_up), the last span enters it
  (T8 = T_down);
* the drive torque C on the sprocket W1;
* the normal force N_i of every wheel-terrain contact (eqs. 3-8; a lifted wheel has N = 0 and no
  equation; a wheel in the foot of a riser has two);
* the normal reaction N_Ci (along the bisector) of every step edge pressing on the track
  (its friction ``mu N_Ci`` follows from it and ``mu``);
* the four spring forces F_el (compression positive);
* the stop moment of every arm on a hinge stop (``Body.rotation_range``);
* the traction unknown: ``mu`` (``on="contacts"``) or the station force's magnitude.

Equations
---------
* **Equilibrium** (Appendix C): horizontal and vertical force balance and moment balance about
  the W3 centre P of the whole robot, track included (A20, A21, eq. 21-22, plus the horizontal
  balance that the paper does not need because its forces are all vertical); moment balance of
  each arm about its pivot: FSA about D (A22), BFF and BFR about F (A23, A24), BRR and BRF about
  V (A25, A26), RSA about E (A27). Each arm is taken with its wheel and the piece of track
  wrapped on the wheel: the track acts through its two tangent points Q (Appendix B) with the
  span tensions, the terrain through the wheel's contacts (``N n + f t`` at the contact point),
  a hinge stop through its moment. The subframe's balance is the global balance minus the six
  arms; its pin reactions and the stop moments (internal couples) never appear.
* **Track branches** (eqs. 11-18), one per element of the loop: across a wheel W2..W8 the
  wheel's moment balance about its free axle, divided by its radius: ``T_out - T_in = sum_k f_k
  = mu sum_k N_k`` over its contacts (eqs. 11-17 when it has none, or with ``on=<body>``);
  across the sprocket ``C = r1 (T_in - T_out)`` (eq. 18: ``T8 = T1 + C / r1``). Going round the
  loop from W1 the tension steps up by each wheel's traction and is multiplied at each edge
  (below), so ``C = r1 (T_down - T_up)`` is the moment of all the terrain's tangential forces
  carried round the loop.
* **Step edges** (eqs. 19-20): the little piece of track over an edge is in equilibrium under
  the two span tensions and the edge reaction, two component equations
  ``T_in d_in - T_out d_out = N_Ci nb + mu N_Ci tb`` (``d`` the unit span directions in loop
  order). With ``phi`` the counter-clockwise turn of the track over the edge, ``nb`` and
  ``tb`` components give ``(T_in + T_out) sin(phi/2) = N_Ci`` and ``(T_in - T_out)
  cos(phi/2) = -mu N_Ci``, i.e. ``T_out = T_in (cos(phi/2) + mu sin(phi/2)) / (cos(phi/2) -
  mu sin(phi/2))``, the core's capstan factor; frictionless (``on=<body>``) ``T_out = T_in``.
* **Contacts** (eqs. 3-8): the centre of each wheel in contact is at its radius from the terrain
  feature it touches (tread, riser, or nosing corner).
* **Track length** (eq. 9, A19) when taut; ``T1 = 0`` when the solution says it is slack.
* **Springs** (eq. 10): ``F = F_pre + k (L_max - L)`` in the elastic range; on the preload
  stop ``L = L_max`` (and the force is free, below the preload); on the bump stop ``L = L_min``.
* **Hinge stops**: an arm on a stop has its rotation relative to SF at that end of its range.
* **Station** (eq. 2, generalised): the X of the station point equals the station value.

Where the paper simplifies or has typos (what is generalised here)
-----------------------------------------------------------------
* The paper's X points backwards (Figure 2); ours points in the direction of travel, so every X
  lever arm and every horizontal component changes sign, and the paper's theta1 is minus ours.
  Moments here are the counter-clockwise cross product ``(p - o) x F`` in our X-Z frame.
* Eqs. 11-17 make all eight tensions equal, and eq. 18 then forces C = 0; the paper has no
  tangential terrain force and no horizontal balance, so its C is undetermined by statics. Here
  the terrain's tangential forces ``f_k`` step the tension across the wheels (11-17 become the
  wheels' moment balances), C follows from eq. 18 (``C = r1 sum f``), and the horizontal
  balance is added.
* The edge reaction N_Ci is "considered vertical" (Section 4) and eq. 20 then makes the two
  tensions around an edge differ (a hidden friction, whatever the geometry). Here the
  reaction has its normal part N_Ci along the bisector of the two spans and, with the core's
  traction, the explicit friction ``mu N_Ci`` along the edge's tangent (so T_Ci differs from
  T_prev by the capstan factor; with a station force the edge is frictionless and T_Ci =
  T_prev); eqs. 19-20 become the two components of the track piece's balance. The reaction
  enters all three global balances (eq. 21-22 generalised), not only the vertical one.
* Wheel forces are taken vertical (eqs. 3-8: contact at the lowest point). Here each normal
  force acts along the terrain normal at the contact (vertical on a tread, horizontal on a
  riser, radial on a nosing), through the wheel centre, and the traction along the tangent at
  the contact point, one radius from the centre.
* A22 (FSA) takes the span W2 -> W3 as ``T1`` at ``Q21`` with ``eps21`` (a point on W2, the
  branch of the sprocket) and the span W3 -> W4 as ``T2`` with ``eps34``: they are ``T2`` at
  ``Q32`` (on W3) with ``eps32`` and ``T3`` at ``Q34``. A25's last lever arm
  ``X_Q56 - X_F`` is ``X_Q67 - X_V`` (a point of the front bogie and its pivot in the rear
  bogie's equation). The signs of the lever-arm terms change from one equation to the next
  (A23 ``X_F - X_Q43``, A24 ``X_Q54 - X_F``; A22's spring term ``+ F sin(beta3) (X_N - X_D)``
  where a cross product subtracts) and A21's moment omits every horizontal force. With all
  tensions equal the tension typos are harmless; with tensions stepping across the wheels they
  are not: here every moment is the cross product, with each span's own tension.
* The paper neglects the weight of the arms, wheels and track; each body here has its weight at
  its centre of gravity (with massless arms a slack track leaves a bogie's pose undetermined).

Entry points
------------
* :func:`check_equilibrium` ``(eq, robot, terrain)`` -> :class:`PaperCheck`: check (a) of a
  core :class:`~xxbot.statics.result.Equilibrium` (its active set read by
  :func:`active_set_from_equilibrium`, its values by :func:`quantities_from_equilibrium`);
* :func:`check_solution` ``(robot, terrain, active, q, forces)``: the same for any solution;
  :func:`infer_active_set` reads an active set off a bare configuration (SLSQP's);
* :class:`PaperSystem`: the equations (:meth:`~PaperSystem.residuals`, as written;
  :meth:`~PaperSystem.linear`, their form ``A x + b + mu B N`` at fixed DOFs),
  :meth:`~PaperSystem.solve` (Newton), :meth:`~PaperSystem.quantities` (comparable physical
  values).

Compared quantities are the DOFs, the span tensions, C, the terrain force vector on each wheel
(normals plus tractions) and its moment about the axle, each edge's force (normal plus
friction) and its normal part, the spring forces,
the hinge stop moments, the traction resultant (force and moment about the origin) and
``|mu|`` (times the weight, so that one force tolerance applies).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xxbot.description.robot import ARM_NAMES, BODY_NAMES, SPRING_NAMES, WHEEL_NAMES, Robot
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics, arm_rotations

#: Arms, their pivot point and wheel (Appendix C: A22-A27).
ARM_EQUATIONS: tuple[tuple[str, str, str, str], ...] = (
    ("FSA", "D", "W3", "A22"),
    ("BFF", "F", "W4", "A23"),
    ("BFR", "F", "W5", "A24"),
    ("BRR", "V", "W6", "A25"),
    ("BRF", "V", "W7", "A26"),
    ("RSA", "E", "W8", "A27"),
)
WHEEL_ARM = {w: arm for arm, _, w, _ in ARM_EQUATIONS}
SPRING_STATES = ("free", "max", "min")
HINGE_STATES = ("free", "min", "max")


# ----------------------------------------------------------------------------- terrain
def terrain_polyline(terrain: Any) -> np.ndarray:
    """The terrain profile as an ``(n, 2)`` array of vertices with increasing X [m].

    Accepts a :class:`~xxbot.description.terrain.Terrain`-like object (attribute ``polyline``,
    ``points`` or ``vertices``) or an array-like of points. The profile is extended
    horizontally by 1 km at both ends (the terrain continues flat beyond its ends), so vertex
    indices are shifted by one from the terrain's own.
    """
    terrain_obj = terrain
    for attr in ("polyline", "points", "vertices"):
        if hasattr(terrain, attr):
            terrain = getattr(terrain, attr)
            break
    try:
        poly = np.asarray(terrain, dtype=float)
    except (TypeError, ValueError):
        raise InputError("terrain", "must be a polyline of [x, z] points") from None
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 2:
        raise InputError("terrain", f"must be an (n >= 2, 2) polyline, got shape {poly.shape}")
    if not np.all(np.isfinite(poly)):
        raise InputError("terrain", "polyline points must be finite")
    if np.any(np.diff(poly[:, 0]) < 0):
        raise InputError("terrain", "polyline X must not decrease")
    if float(getattr(terrain_obj, "nosing_radius", 0.0) or 0.0) > 0.0:
        raise InputError("terrain.nosing_radius",
                         "the paper system treats step edges as sharp corners (eqs. 19-20)")
    # beyond its ends the profile continues horizontally (description.terrain)
    far = 1.0e3
    return np.vstack([[poly[0, 0] - far, poly[0, 1]], poly, [poly[-1, 0] + far, poly[-1, 1]]])


@dataclass(frozen=True)
class TerrainFeature:
    """A terrain feature a wheel can touch: ``("segment", k)`` from vertex k to k+1, or
    ``("vertex", k)``, a corner (nosing)."""

    kind: str
    index: int


def closest_feature(poly: np.ndarray, point: np.ndarray) -> tuple[TerrainFeature, float]:
    """Closest terrain feature to ``point`` and the (unsigned) distance to it."""
    p0, p1 = poly[:-1], poly[1:]
    d = p1 - p0
    L2 = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", point - p0, d) / np.where(L2 > 0, L2, 1.0)
    inside = (t > 0.0) & (t < 1.0) & (L2 > 0)
    foot = p0 + np.clip(t, 0.0, 1.0)[:, None] * d
    dist = np.hypot(*(point - foot).T)
    seg_d = np.where(inside, dist, np.inf)
    vtx_d = np.hypot(*(point - poly).T)
    ks, kv = int(np.argmin(seg_d)), int(np.argmin(vtx_d))
    if seg_d[ks] <= vtx_d[kv]:
        return TerrainFeature("segment", ks), float(seg_d[ks])
    return TerrainFeature("vertex", kv), float(vtx_d[kv])


def feature_gap_and_normal(
    poly: np.ndarray, feature: TerrainFeature, center: np.ndarray, radius: float
) -> tuple[float, np.ndarray]:
    """Gap ``distance - radius`` of a wheel to one feature and the unit normal (terrain ->
    wheel centre). For a segment the distance is signed (negative below the tread line)."""
    if feature.kind == "segment":
        a, b = poly[feature.index], poly[feature.index + 1]
        d = (b - a) / math.hypot(*(b - a))
        n = np.array([-d[1], d[0]])  # left of the segment direction (+X): out of the ground
        return float((center - a) @ n) - radius, n
    v = poly[feature.index]
    r = center - v
    dist = math.hypot(*r)
    return dist - radius, r / dist


# ----------------------------------------------------------------------------- track path
def _tangent(c0, r0, c1, r1, strict=True):
    """Outer tangent of a clockwise belt from circle 0 to circle 1 (X forward, Z up): the
    belt runs on the left of its direction of travel, the circles on its right. Where one
    circle contains the other there is none: an error if ``strict``, else the limit case."""
    d = c1 - c0
    D = max(math.hypot(*d), 1e-12)
    s = (r0 - r1) / D
    if not -1.0 < s < 1.0:
        if strict:
            raise ValueError("circles overlap: no outer tangent")
        s = math.copysign(1.0 - 1e-12, s)
    ch = math.sqrt(1.0 - s * s)
    dh = d / D
    left = np.array([-dh[1], dh[0]])
    m = ch * left + s * dh  # outward normal at both tangent points
    p0 = c0 + r0 * m
    p1 = c1 + r1 * m
    ell = D * ch
    return p0, p1, (p1 - p0) / ell, ell, m


@dataclass(frozen=True)
class TrackPath:
    """Straight spans and wraps of the thin track around an ordered loop (A13-A19).

    Attributes
    ----------
    start, end
        Tangent points of each span ``k`` (from element k to element k+1) [m], ``(n, 2)``.
    direction
        Unit direction of each span in loop order, ``(n, 2)``.
    span_length
        ``(n,)`` [m].
    wrap
        Wrap angle on each element, clockwise from arrival to departure [rad], ``(n,)``.
    length
        Total length: spans plus ``r * wrap`` (A19) [m].
    """

    start: np.ndarray
    end: np.ndarray
    direction: np.ndarray
    span_length: np.ndarray
    wrap: np.ndarray
    length: float


def track_path(centers: np.ndarray, radii: np.ndarray, strict: bool = True,
               pinned: Sequence[bool] | None = None) -> TrackPath:
    """Track path around circles in clockwise loop order (zero radius: a step edge).
    ``strict=False`` tolerates a circle containing its neighbour (optimisers' trial points).

    ``pinned[k]`` marks a span between a step edge and a wheel whose rim passes through the
    edge (a wheel held on the nosing through the track): the span has zero length and leaves
    or reaches the wheel at the rim point on the line from its centre to the edge, along the
    rim's tangent there -- the limit of the outer tangent as the edge reaches the rim, extended
    smoothly to nearby poses (the wheel's contact with the corner keeps it on the rim)."""
    n = len(centers)
    start = np.empty((n, 2))
    end = np.empty((n, 2))
    u = np.empty((n, 2))
    ell = np.empty(n)
    m = np.empty((n, 2))
    for k in range(n):
        j = (k + 1) % n
        if pinned is not None and pinned[k]:
            w, e = (k, j) if radii[k] > 0.0 else (j, k)
            v = centers[e] - centers[w]
            mk = v / math.hypot(*v)
            rim = centers[w] + radii[w] * mk
            start[k], end[k] = (rim, centers[e]) if w == k else (centers[e], rim)
            u[k] = (mk[1], -mk[0])
            ell[k] = 0.0
            m[k] = mk
            continue
        start[k], end[k], u[k], ell[k], m[k] = _tangent(centers[k], radii[k], centers[j],
                                                         radii[j], strict)
    ang = np.arctan2(m[:, 1], m[:, 0])
    # clockwise from arrival to departure, in (-pi/2, 3pi/2]: a wheel the straight track
    # would just pass has a small negative wrap (it is not touched; see ``track_loop``)
    wrap = np.mod(np.roll(ang, 1) - ang + 0.5 * np.pi, 2.0 * np.pi) - 0.5 * np.pi
    return TrackPath(start, end, u, ell, wrap, float(ell.sum() + (radii * wrap).sum()))


# ----------------------------------------------------------------------------- active set
def contact_features(poly: np.ndarray, center: np.ndarray, radius: float,
                     tol: float = 1e-6) -> list[TerrainFeature]:
    """Every terrain feature within ``tol`` of a wheel's rim: tread or riser segments whose
    closest point is inside them, corners (a nosing) otherwise. A wheel in the foot of a riser
    touches two segments."""
    p0, p1 = poly[:-1], poly[1:]
    d = p1 - p0
    L2 = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", center - p0, d) / np.where(L2 > 0, L2, 1.0)
    out = []
    for k in np.flatnonzero((t > 0.0) & (t < 1.0) & (L2 > 0)):
        if abs(feature_gap_and_normal(poly, TerrainFeature("segment", int(k)), center,
                                      radius)[0]) < tol:
            out.append(TerrainFeature("segment", int(k)))
    for k in range(len(poly)):
        if math.hypot(*(center - poly[k])) - radius < tol and not any(
                f.index in (k - 1, k) for f in out):
            out.append(TerrainFeature("vertex", k))
    return out


def contact_label(wheel: str, feature: TerrainFeature) -> str:
    """Name of a wheel-terrain contact, e.g. ``"W3:segment2"``, ``"W4:vertex3"``."""
    return f"{wheel}:{feature.kind}{feature.index}"


@dataclass(frozen=True)
class Traction:
    """How the terrain holds the robot at its station: the traction unknown that eq. 2 closes.

    ``on="contacts"`` (the core's model): uniform mobilisation -- every contact of a wheel
    W2..W8 that the track wraps supplies ``mu N`` along its forward tangent ``t = -perp(n)``,
    one unknown ``mu`` per station; the tension steps by it across the wheel. Each step edge
    supplies ``mu N_Ci`` along its tangent ``tb = -perp(nb)`` (the capstan factor of a point).
    ``on=<body name>``: a station force of unknown magnitude at the named kinematic point
    ``point`` of that body (e.g. ``"A"`` on ``"SF"``) along the fixed unit vector
    ``direction`` (the multiplier of a plain ``x_A = s``); the contacts and edges are
    frictionless.
    """

    on: str = "contacts"
    point: str = "A"
    direction: tuple[float, float] = (1.0, 0.0)

    @property
    def mobilised(self) -> bool:
        """True for the uniform-mobilisation model (unknown ``mu``)."""
        return self.on == "contacts"


@dataclass(frozen=True)
class ActiveSet:
    """The active set of a solution, fixed while the square system is solved.

    Attributes
    ----------
    loop
        Track elements in loop order, starting at ``"W1"``: wheel names and ``"E<k>"`` for the
        k-th entry of ``edges``. Wheels the track does not touch are left out.
    edges
        World points of the step edges pressing on the track [m].
    contacts
        ``(wheel, feature)`` pairs: each wheel in contact and the terrain feature it touches
        (a wheel may touch two, e.g. tread and riser; W1 and W2, on the subframe, enter the
        global balance only). A wheel in contact need not be in ``loop``: with a wrap angle
        of zero (a straight run of wheels on a tread) the track exerts nothing on it, and it
        carries no traction.
    springs
        Spring name -> ``"free"`` (elastic, eq. 10), ``"max"`` (on the preload stop) or
        ``"min"`` (on the bump stop).
    taut
        Track length at nominal (eq. 9) if true; zero tension if false.
    station_point, station_value
        The station: X of this kinematic point equals this value [m] (eq. 2 generalised).
    traction
        The traction model (:class:`Traction`).
    hinges
        Arm name -> ``"free"``, ``"min"`` (on the lower end of its ``rotation_range``) or
        ``"max"`` (upper end); arms not named are free.
    pinned
        ``(edge, wheel)`` pairs, next to each other in ``loop``: the edge lies on the wheel's
        rim (the wheel sits on that nosing, through the track; the wheel must have a contact
        with that corner). Their span has zero length (:func:`track_path`).
    """

    loop: tuple[str, ...]
    edges: tuple[tuple[float, float], ...]
    contacts: tuple[tuple[str, TerrainFeature], ...]
    springs: Mapping[str, str]
    taut: bool
    station_point: str
    station_value: float
    traction: Traction = field(default_factory=Traction)
    hinges: Mapping[str, str] = field(default_factory=dict)
    pinned: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if not self.loop or self.loop[0] != "W1":
            raise InputError("active_set.loop", "must start at the sprocket W1")
        for el in self.loop:
            if el.startswith("E"):
                if not (el[1:].isdigit() and 0 <= int(el[1:]) < len(self.edges)):
                    raise InputError("active_set.loop", f"{el}: no such edge")
            elif el not in WHEEL_NAMES:
                raise InputError("active_set.loop", f"unknown element {el!r}")
        if len(set(self.loop)) != len(self.loop):
            raise InputError("active_set.loop", "an element appears twice")
        edge_loop = sorted(int(el[1:]) for el in self.loop if el.startswith("E"))
        if edge_loop != list(range(len(self.edges))):
            raise InputError("active_set.edges", "every edge must appear once in the loop")
        for w, f in self.contacts:
            if w not in WHEEL_NAMES:
                raise InputError("active_set.contacts", f"{w} is not a wheel")
            if not isinstance(f, TerrainFeature):
                raise InputError("active_set.contacts", f"{w}: not a terrain feature: {f!r}")
        if len(set(self.contacts)) != len(self.contacts):
            raise InputError("active_set.contacts", "a contact appears twice")
        for s in SPRING_NAMES:
            if self.springs.get(s) not in SPRING_STATES:
                raise InputError(f"active_set.springs.{s}",
                                 f"must be one of {SPRING_STATES}, got {self.springs.get(s)!r}")
        for a, state in self.hinges.items():
            if a not in ARM_NAMES:
                raise InputError("active_set.hinges", f"{a!r} is not an arm ({ARM_NAMES})")
            if state not in HINGE_STATES:
                raise InputError(f"active_set.hinges.{a}",
                                 f"must be one of {HINGE_STATES}, got {state!r}")
        n = len(self.loop)
        for e, w in self.pinned:
            if e not in self.loop or w not in self.loop or not e.startswith("E"):
                raise InputError("active_set.pinned", f"({e}, {w}): not an edge and a wheel "
                                 "of the loop")
            i, j = self.loop.index(e), self.loop.index(w)
            if (i - j) % n not in (1, n - 1):
                raise InputError("active_set.pinned", f"{e} and {w} are not neighbours")
        tr = self.traction
        if not isinstance(tr, Traction) or not (tr.mobilised or tr.on in BODY_NAMES):
            raise InputError("active_set.traction.on",
                             f"must be 'contacts' or a body name {BODY_NAMES}, got {tr!r}")
        if not tr.mobilised:
            d = np.asarray(tr.direction, float)
            if d.shape != (2,) or not np.all(np.isfinite(d)) or math.hypot(*d) == 0.0:
                raise InputError("active_set.traction.direction",
                                 f"must be a finite non-zero 2-vector, got {tr.direction!r}")

    def arms_on_stop(self) -> tuple[tuple[str, str], ...]:
        """``(arm, "min" | "max")`` of every arm on a hinge stop, in ARM_NAMES order."""
        return tuple((a, self.hinges[a]) for a in ARM_NAMES
                     if self.hinges.get(a, "free") != "free")


@dataclass
class PaperUnknowns:
    """Values of all unknowns of the square system (SI, forces on the robot).

    ``tensions`` has one entry per span of ``ActiveSet.loop`` (span k leaves element k);
    ``normal`` maps each contact label (:func:`contact_label`) to its N; ``edge`` has N_Ci per
    edge (the normal part of its reaction, along the bisector of its spans); ``springs`` the
    four F_el (S1..S4); ``hinge`` the stop moment [N m] (counter-clockwise on the arm) of
    each arm of :meth:`ActiveSet.arms_on_stop`; ``traction`` is ``mu``
    (dimensionless, ``Traction.on == "contacts"``) or the station force's magnitude [N];
    ``torque`` C.
    """

    q: np.ndarray
    tensions: np.ndarray
    torque: float
    normal: dict[str, float]
    edge: np.ndarray
    springs: np.ndarray
    traction: float
    hinge: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def forces(self) -> dict[str, float]:
        """Every force unknown by name [N or N m; ``mu`` dimensionless]."""
        out = {f"T{k}": float(t) for k, t in enumerate(self.tensions)}
        out["C"] = float(self.torque)
        out.update({f"N_{w}": float(v) for w, v in self.normal.items()})
        out.update({f"N_E{k}": float(v) for k, v in enumerate(self.edge)})
        out.update({f"F_{s}": float(v) for s, v in zip(SPRING_NAMES, self.springs, strict=True)})
        out["traction"] = float(self.traction)
        return out


# ----------------------------------------------------------------------------- the system
class PaperSystem:
    """The square system of eqs. 2-22 / A20-A27 for one robot, terrain and active set.

    Parameters
    ----------
    robot
        The robot description.
    terrain
        Terrain (object with a ``polyline``) or an ``(n, 2)`` polyline [m].
    active
        The active set (fixed).
    kinematics
        Optional precompiled :class:`~xxbot.kinematics.forward.Kinematics` of ``robot``.

    Notes
    -----
    The scaled unknown vector ``z`` holds ``q`` (m, rad), the forces over the weight ``W``,
    the torque and stop moments over ``W x 1 m``, and ``mu`` as it is (``on="contacts"``) or
    the station force over ``W``.
    """

    def __init__(self, robot: Robot, terrain: Any, active: ActiveSet,
                 kinematics: Kinematics | None = None) -> None:
        self.robot = robot
        self.poly = terrain if _is_extended(terrain) else terrain_polyline(terrain)
        self.active = active
        self.kin = kinematics if kinematics is not None else Kinematics(robot)
        self.W = robot.weight
        self.g = robot.gravity
        self.loop = active.loop
        self.n_span = len(self.loop)
        order = {w: i for i, w in enumerate(WHEEL_NAMES)}
        self.contacts = tuple(sorted(active.contacts, key=lambda c: (order[c[0]], c[1].kind,
                                                                      c[1].index)))
        self.labels = tuple(contact_label(w, f) for w, f in self.contacts)
        self.n_edge = len(active.edges)
        self.mobilised = active.traction.mobilised
        # contacts that carry traction mu N: wheels W2..W8 the track wraps
        self.frictional = np.array([self.mobilised and w != "W1" and w in self.loop
                                    for w, _ in self.contacts], dtype=bool)
        # and every step edge in the loop (the capstan factor of a point with friction mu)
        self.frictional_edges = self.mobilised
        # a wheel outside the loop touches the terrain only where the track does, at a wrapped
        # edge: its friction mu N there steps the tensions coming in and leaving the edge
        # (_press_direction, the core's rule)
        self.pressed_edge: dict[int, str] = {}
        for i, (w, f) in enumerate(self.contacts):
            if not self.mobilised or w == "W1" or w in self.loop or f.kind != "vertex":
                continue
            for el in self.loop:
                corner = np.asarray(active.edges[int(el[1:])], float) if el[0] == "E" else None
                if corner is not None and math.hypot(*(corner - self.poly[f.index])) < 1e-12:
                    self.pressed_edge[i] = el
        self.stops = active.arms_on_stop()
        self._arm_index = {a: i for i, a in enumerate(ARM_NAMES)}
        self._limits = {}
        for a, side in self.stops:
            rng = robot.body(a).rotation_range
            if rng is None:
                raise InputError(f"active_set.hinges.{a}", "the arm has no rotation_range")
            self._limits[a] = float(rng[0] if side == "min" else rng[1])
        self._pinned = np.zeros(self.n_span, dtype=bool)
        for e, w in active.pinned:
            i, j = self.loop.index(e), self.loop.index(w)
            self._pinned[i if (j - i) % self.n_span == 1 else j] = True
            corner = np.asarray(active.edges[int(e[1:])], float)
            if not any(c == w and f.kind == "vertex" and
                       math.hypot(*(self.poly[f.index] - corner)) < 1e-12
                       for c, f in self.contacts):
                raise InputError("active_set.pinned",
                                 f"{w} sits on edge {e} but has no contact with that corner")
        self._pidx = {n: self.kin.index(n) for n in self.kin.point_names}
        self._masses = {b.name: b.mass for b in robot.bodies}
        tr = active.traction
        if not self.mobilised and tr.point not in self._pidx:
            raise InputError("active_set.traction.point", f"no kinematic point {tr.point!r}")
        if active.station_point not in self._pidx:
            raise InputError("active_set.station_point",
                             f"no kinematic point {active.station_point!r}")
        sizes = [("q", 9), ("T", self.n_span), ("C", 1), ("N", len(self.contacts)),
                 ("NE", self.n_edge), ("F", 4), ("S", 1), ("H", len(self.stops))]
        self.slices: dict[str, slice] = {}
        i = 0
        for name, n in sizes:
            self.slices[name] = slice(i, i + n)
            i += n
        self.n = i
        self.equation_names = self._equation_names()
        if len(self.equation_names) != self.n:  # pragma: no cover - a derivation error
            raise AssertionError(f"{len(self.equation_names)} equations for {self.n} unknowns")

    # -- packing ------------------------------------------------------------------------
    def pack(self, u: PaperUnknowns) -> np.ndarray:
        """Unknowns -> scaled vector (forces over the weight, torques over weight x 1 m,
        ``mu`` unscaled)."""
        z = np.empty(self.n)
        s = self.slices
        z[s["q"]] = u.q
        z[s["T"]] = np.asarray(u.tensions, float) / self.W
        z[s["C"]] = u.torque / self.W
        z[s["N"]] = [u.normal[lb] / self.W for lb in self.labels]
        z[s["NE"]] = np.asarray(u.edge, float) / self.W
        z[s["F"]] = np.asarray(u.springs, float) / self.W
        z[s["S"]] = u.traction if self.mobilised else u.traction / self.W
        z[s["H"]] = np.asarray(u.hinge, float).reshape(len(self.stops)) / self.W
        return z

    def unpack(self, z: np.ndarray) -> PaperUnknowns:
        """Scaled vector -> unknowns (SI)."""
        s, W = self.slices, self.W
        S = float(z[s["S"]][0])
        return PaperUnknowns(
            q=z[s["q"]].copy(),
            tensions=z[s["T"]] * W,
            torque=float(z[s["C"]][0] * W),
            normal={lb: float(v * W) for lb, v in zip(self.labels, z[s["N"]], strict=True)},
            edge=z[s["NE"]] * W,
            springs=z[s["F"]] * W,
            traction=S if self.mobilised else S * W,
            hinge=z[s["H"]] * W,
        )

    def _equation_names(self) -> list[str]:
        names = ["global Fx", "global Fz (A20, eq. 21)", "global M about P (A21, eq. 22)"]
        names += [f"{arm} moment about {piv} ({eq})" for arm, piv, _, eq in ARM_EQUATIONS]
        for el in self.loop:
            if el == "W1":
                names.append("sprocket torque (eq. 18)")
            elif el.startswith("E"):
                names += [f"edge {el} x (eq. 20)", f"edge {el} z (eq. 19)"]
            else:
                names.append(f"{el} axle moment: tension step (eqs. 11-17)")
        names += [f"contact {lb} (eqs. 3-8)" for lb in self.labels]
        names.append("track length (eq. 9)" if self.active.taut else "slack track T1 = 0")
        names += [f"spring {s} (eq. 10, {self.active.springs[s]})" for s in SPRING_NAMES]
        names.append("station (eq. 2)")
        names += [f"hinge stop {a} ({side})" for a, side in self.stops]
        return names

    # -- geometry at q ------------------------------------------------------------------
    def geometry(self, q: np.ndarray) -> dict[str, Any]:
        """Points, track path, contacts (gap, unit normal n, contact point ``c - r n`` and
        forward tangent ``t = (n_z, -n_x)``), step-edge frames (point, bisector normal,
        tangent), spring lengths and directions, and arm rotations at ``q``."""
        pts = self.kin.points(q)
        P = {n: pts[i] for n, i in self._pidx.items()}
        centers, radii = [], []
        for el in self.loop:
            if el.startswith("E"):
                centers.append(np.asarray(self.active.edges[int(el[1:])], float))
                radii.append(0.0)
            else:
                centers.append(P[el])
                radii.append(self.robot.wheel(el).radius)
        path = track_path(np.array(centers), np.array(radii), pinned=self._pinned)
        contact = []
        for w, f in self.contacts:
            r = self.robot.wheel(w).radius
            gap, n = feature_gap_and_normal(self.poly, f, P[w], r)
            contact.append((gap, n, P[w] - r * n, np.array([n[1], -n[0]])))
        edge_frame = {}
        for k, el in enumerate(self.loop):
            if el.startswith("E"):
                b = path.direction[(k - 1) % self.n_span] - path.direction[k]
                nb = b / math.hypot(*b)
                edge_frame[el] = (np.asarray(self.active.edges[int(el[1:])], float), nb,
                                  np.array([nb[1], -nb[0]]))
        spr = {}
        for s in SPRING_NAMES:
            v = P[f"{s}b"] - P[f"{s}a"]
            L = math.hypot(*v)
            spr[s] = (L, v / L)
        rot = arm_rotations(self.kin, q) if self.stops else None
        return {"P": P, "path": path, "contact": contact, "edges": edge_frame, "springs": spr,
                "rotation": rot}

    def _station_force_frame(self, geo: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        tr = self.active.traction
        d = np.asarray(tr.direction, float)
        return geo["P"][tr.point], d / math.hypot(*d)

    def _pressed_friction(self, u: PaperUnknowns, mu: float,
                          geo: dict[str, Any]) -> dict[str, np.ndarray]:
        """Per step edge, the force on its piece of track [N] of the friction ``mu N`` of the
        wheels outside the loop that press the track onto it, along
        :meth:`_press_direction`."""
        pressed = {el: np.zeros(2) for el in geo["edges"]}
        for i, el in self.pressed_edge.items():
            pressed[el] = pressed[el] + (mu * u.normal[self.labels[i]]
                                         * self._press_direction(i, el, geo))
        return pressed

    def _press_direction(self, i: int, el: str, geo: dict[str, Any]) -> np.ndarray:
        """Along which the friction of contact ``i`` (a wheel outside the loop pressing the
        track onto edge ``el``) acts on the edge's piece of track: ``alpha d_in + (1 - alpha)
        d_out``, ``d_in`` and ``d_out`` the directions of the spans coming in and leaving,
        ``alpha = b / (a + b)`` with ``a = -v . d_in``, ``b = v . d_out`` (each at most 0),
        ``v`` the wheel's centre minus the edge (1/2 where both vanish). So the tension coming
        in is stepped by ``alpha mu N`` before the edge and the one leaving by the rest after
        it, the core's rule (:func:`xxbot.statics.kernels.press_share`): the whole friction
        steps the span coming in where the wheel comes into the loop on it, the one leaving
        where it comes in on that one."""
        path = geo["path"]
        k = self.loop.index(el)
        d_in, d_out = path.direction[(k - 1) % len(self.loop)], path.direction[k]
        v = np.asarray(geo["P"][self.contacts[i][0]], float) - np.asarray(geo["edges"][el][0],
                                                                         float)
        a, b = min(-float(v @ d_in), 0.0), min(float(v @ d_out), 0.0)
        alpha = 0.5 if a + b > -1e-15 else b / (a + b)
        return alpha * d_in + (1.0 - alpha) * d_out

    # -- residuals ----------------------------------------------------------------------
    def residuals(self, z: np.ndarray) -> np.ndarray:
        """Scaled residuals of all equations (forces / W, moments / (W x 1 m), lengths in m,
        angles in rad), written body by body."""
        u = self.unpack(z)
        return self._residuals(u, self.geometry(u.q))

    def _residuals(self, u: PaperUnknowns, geo: dict[str, Any]) -> np.ndarray:
        P, path, contact, spr = geo["P"], geo["path"], geo["contact"], geo["springs"]
        W, g, act = self.W, self.g, self.active
        loop, n = self.loop, self.n_span
        T = u.tensions
        tr = act.traction
        mu = u.traction if self.mobilised else 0.0
        # external forces on the whole robot (track included): (point, force)
        ext: list[tuple[np.ndarray, np.ndarray]] = []
        # forces on each arm's free body (arm + its wheel + the track wrapped on the wheel)
        arm_f: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {a: [] for a in WHEEL_ARM.values()}
        arm_m: dict[str, float] = dict.fromkeys(WHEEL_ARM.values(), 0.0)  # pure couples
        for b, m in self._masses.items():
            f = np.array([0.0, -m * g])
            ext.append((P[f"G_{b}"], f))
            if b in arm_f:
                arm_f[b].append((P[f"G_{b}"], f))
        # springs: compression pushes the anchors apart, +F e on body_b, -F e on body_a
        for k, s in enumerate(SPRING_NAMES):
            spring = self.robot.spring(s)
            _, e = spr[s]
            for body, anchor, sign in ((spring.body_a, f"{s}a", -1.0),
                                       (spring.body_b, f"{s}b", 1.0)):
                if body in arm_f:
                    arm_f[body].append((P[anchor], sign * u.springs[k] * e))
        # hinge stops: a couple on the arm (and the opposite one on SF, internal to the whole)
        for j, (a, _) in enumerate(self.stops):
            arm_m[a] += u.hinge[j]
        # track tensions at the two tangent points Q of each ground wheel's wrap (A22-A27)
        for k, el in enumerate(loop):
            if el in WHEEL_ARM:
                k_in = (k - 1) % n
                arm = WHEEL_ARM[el]
                arm_f[arm].append((path.end[k_in], -T[k_in] * path.direction[k_in]))
                arm_f[arm].append((path.start[k], T[k] * path.direction[k]))
        # wheel contacts (eqs. 3-8): N along the terrain normal and the traction mu N along
        # the tangent, at the contact point c - r n (the normal's line passes the centre)
        traction_at: dict[str, float] = {}
        for i, (w, _) in enumerate(self.contacts):
            N = u.normal[self.labels[i]]
            _, nrm, cp, t = contact[i]
            f_t = mu * N if self.frictional[i] else 0.0
            traction_at[w] = traction_at.get(w, 0.0) + f_t
            f = N * nrm + f_t * t
            ext.append((cp, f))
            if w in WHEEL_ARM:  # W1, W2 are on the subframe: global balance only
                arm_f[WHEEL_ARM[w]].append((cp, f))
        # step edges: reaction N_Ci along the bisector nb of the two spans and, with the
        # core's traction, its friction mu N_Ci along tb = -perp(nb) (eqs. 19-22)
        mu_e = mu if self.frictional_edges else 0.0
        edge_force = {el: u.edge[int(el[1:])] * (nb + mu_e * tb)
                      for el, (_, nb, tb) in geo["edges"].items()}
        # a wheel pressing the track onto an edge adds its friction along the track
        pressed = self._pressed_friction(u, mu, geo)
        for el, (pt, _, _) in geo["edges"].items():
            ext.append((pt, edge_force[el] - pressed[el]))
        # station force of a plain x = s constraint
        if not self.mobilised:
            pt, d = self._station_force_frame(geo)
            f = u.traction * d
            ext.append((pt, f))
            if tr.on in arm_f:
                arm_f[tr.on].append((pt, f))

        res: list[float] = []
        F = np.sum([f for _, f in ext], axis=0)
        o = P["W3"]
        M = sum(_cross(p - o, f) for p, f in ext)
        res += [F[0] / W, F[1] / W, M / W]
        for arm, piv, _, _ in ARM_EQUATIONS:
            o = P[piv]
            res.append((sum(_cross(p - o, f) for p, f in arm_f[arm]) + arm_m[arm]) / W)
        for k, el in enumerate(loop):
            k_in = (k - 1) % n
            if el == "W1":
                r1 = self.robot.wheel("W1").radius
                res.append((u.torque - r1 * (T[k_in] - T[k])) / W)
            elif el.startswith("E"):
                # the piece of track over the edge: T_in d_in - T_out d_out = N (nb + mu tb)
                f = -T[k_in] * path.direction[k_in] + T[k] * path.direction[k]
                f = f + edge_force[el] - pressed[el]
                res += [f[0] / W, f[1] / W]
            else:
                # the wheel's moment about its axle / r: r T_out - r T_in - r sum f = 0
                res.append((T[k] - T[k_in] - traction_at.get(el, 0.0)) / W)
        res += [c[0] for c in contact]
        if act.taut:
            res.append(path.length - self.robot.track.nominal_length)
        else:
            res.append(T[0] / W)
        for k, s in enumerate(SPRING_NAMES):
            spring = self.robot.spring(s)
            L, _ = spr[s]
            state = act.springs[s]
            if state == "free":
                res.append((u.springs[k] - spring.preload
                            - spring.stiffness * (spring.max_length - L)) / W)
            elif state == "max":
                res.append(L - spring.max_length)
            else:
                res.append(L - spring.min_length)
        res.append(P[act.station_point][0] - act.station_value)
        for a, _ in self.stops:
            res.append(geo["rotation"][self._arm_index[a]] - self._limits[a])
        return np.asarray(res)

    def linear(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The same equations as :meth:`residuals` at fixed ``q``, in the form
        ``residuals = A @ x + b + mu * (B @ x_N)``, with ``x`` the scaled forces (``z[9:]``),
        ``x_N`` its normal forces (the wheel contacts', then the edges') and ``mu`` the
        traction ratio (``B`` is zero unless ``Traction.on == "contacts"``; column k of ``B``
        is a unit tangential force at contact k, column ``n_contacts + k`` one along ``tb`` at
        edge k). Built directly, row by row from the geometry (the fast path of the Newton solve;
        the tests check it against :meth:`residuals`)."""
        geo = self.geometry(q)
        P, path, contact, spr = geo["P"], geo["path"], geo["contact"], geo["springs"]
        act, W, n = self.active, self.W, self.n_span
        sl = {k: v.start - 9 for k, v in self.slices.items()}
        A = np.zeros((self.n, self.n - 9))
        nc = len(self.contacts)
        B = np.zeros((self.n, nc + self.n_edge))
        b = np.zeros(self.n)
        o = P["W3"]
        arm_row = {arm: 3 + i for i, (arm, _, _, _) in enumerate(ARM_EQUATIONS)}
        pivot = {arm: P[piv] for arm, piv, _, _ in ARM_EQUATIONS}

        def external(M, col, pt, f, arm=None):
            M[0, col] += f[0]
            M[1, col] += f[1]
            M[2, col] += _cross(pt - o, f)
            if arm is not None:
                M[arm_row[arm], col] += _cross(pt - pivot[arm], f)

        for bname, m in self._masses.items():  # weights: the constant part
            G = P[f"G_{bname}"]
            f = np.array([0.0, -m * self.g]) / W
            b[1] += f[1]
            b[2] += _cross(G - o, f)
            if bname in arm_row:
                b[arm_row[bname]] += _cross(G - pivot[bname], f)
        for k, sname in enumerate(SPRING_NAMES):  # unit compression on each arm
            spring = self.robot.spring(sname)
            _, e = spr[sname]
            for body, anchor, sign in ((spring.body_a, f"{sname}a", -1.0),
                                       (spring.body_b, f"{sname}b", 1.0)):
                if body in arm_row:
                    A[arm_row[body], sl["F"] + k] += _cross(P[anchor] - pivot[body], sign * e)
        for j, (a, _) in enumerate(self.stops):  # unit stop moment on the arm
            A[arm_row[a], sl["H"] + j] += 1.0
        for k, el in enumerate(self.loop):  # tensions at the tangent points
            k_in = (k - 1) % n
            if el in WHEEL_ARM:
                arm = WHEEL_ARM[el]
                A[arm_row[arm], sl["T"] + k_in] += _cross(path.end[k_in] - pivot[arm],
                                                          -path.direction[k_in])
                A[arm_row[arm], sl["T"] + k] += _cross(path.start[k] - pivot[arm],
                                                       path.direction[k])
        for i, (w, _) in enumerate(self.contacts):
            _, nrm, cp, t = contact[i]
            external(A, sl["N"] + i, cp, nrm, WHEEL_ARM.get(w))
            if self.frictional[i]:
                external(B, i, cp, t, WHEEL_ARM.get(w))
        for el, (pt, nb, tb) in geo["edges"].items():
            external(A, sl["NE"] + int(el[1:]), pt, nb)
            if self.frictional_edges:
                external(B, nc + int(el[1:]), pt, tb)
        press = {i: self._press_direction(i, el, geo) for i, el in self.pressed_edge.items()}
        for i, el in self.pressed_edge.items():
            external(B, i, geo["edges"][el][0], -press[i])
        tr = act.traction
        if not self.mobilised:
            pt, d = self._station_force_frame(geo)
            external(A, sl["S"], pt, d, tr.on if tr.on in arm_row else None)
        row = 9
        for k, el in enumerate(self.loop):
            k_in = (k - 1) % n
            if el == "W1":
                r1 = self.robot.wheel("W1").radius
                A[row, sl["C"]] = 1.0
                A[row, sl["T"] + k_in] -= r1
                A[row, sl["T"] + k] += r1
                row += 1
            elif el.startswith("E"):
                _, nb, tb = geo["edges"][el]
                for c in (0, 1):
                    A[row + c, sl["T"] + k_in] -= path.direction[k_in, c]
                    A[row + c, sl["T"] + k] += path.direction[k, c]
                    A[row + c, sl["NE"] + int(el[1:])] += nb[c]
                    if self.frictional_edges:
                        B[row + c, nc + int(el[1:])] += tb[c]
                    for i, e_i in self.pressed_edge.items():
                        if e_i == el:
                            B[row + c, i] -= press[i][c]
                row += 2
            else:
                A[row, sl["T"] + k] += 1.0
                A[row, sl["T"] + k_in] -= 1.0
                for i, (w, _) in enumerate(self.contacts):
                    if w == el and self.frictional[i]:
                        B[row, i] -= 1.0
                row += 1
        for c in contact:
            b[row] = c[0]
            row += 1
        if act.taut:
            b[row] = path.length - self.robot.track.nominal_length
        else:
            A[row, sl["T"]] = 1.0
        row += 1
        for k, sname in enumerate(SPRING_NAMES):
            spring = self.robot.spring(sname)
            L, _ = spr[sname]
            state = act.springs[sname]
            if state == "free":
                A[row, sl["F"] + k] = 1.0
                b[row] = -(spring.preload + spring.stiffness * (spring.max_length - L)) / W
            else:
                b[row] = L - (spring.max_length if state == "max" else spring.min_length)
            row += 1
        b[row] = P[act.station_point][0] - act.station_value
        row += 1
        for a, _ in self.stops:
            b[row] = geo["rotation"][self._arm_index[a]] - self._limits[a]
            row += 1
        return A, b, B

    def _normal_range(self) -> slice:
        """The normal forces in ``x = z[9:]``: the wheel contacts' N, then the edges' N_Ci
        (adjacent slices)."""
        s = self.slices
        return slice(s["N"].start - 9, s["NE"].stop - 9)

    def _mu_N(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        s = self.slices
        mu = float(x[s["S"].start - 9]) if self.mobilised else 0.0
        return mu, x[self._normal_range()]

    def _force_jacobian(self, A: np.ndarray, B: np.ndarray, x: np.ndarray) -> np.ndarray:
        """d residuals / d x of ``A x + b + mu B x_N``."""
        mu, xN = self._mu_N(x)
        J = A.copy()
        if self.mobilised and B.shape[1]:
            s = self.slices
            J[:, self._normal_range()] += mu * B
            J[:, s["S"].start - 9] += B @ xN
        return J

    def fast_residuals(self, z: np.ndarray) -> np.ndarray:
        """:meth:`residuals` through :meth:`linear` (same values, a few times faster)."""
        A, b, B = self.linear(z[:9])
        x = z[9:]
        mu, xN = self._mu_N(x)
        return A @ x + b + mu * (B @ xN)

    def jacobian(self, z: np.ndarray, h: float = 1e-7) -> np.ndarray:
        """Jacobian of the residuals: central differences in the DOFs, exact in the forces
        (the equations are affine in them at fixed DOFs and ``mu``, bilinear in ``mu`` and
        the normal forces)."""
        J = np.empty((self.n, self.n))
        x = z[9:]
        mu, xN = self._mu_N(x)
        for i in range(9):
            hi = h
            for _ in range(6):
                # a wheel a hair's breadth off an edge: a smaller step keeps the geometry valid
                dq = np.zeros(9)
                dq[i] = hi
                try:
                    Ap, bp, Bp = self.linear(z[:9] + dq)
                    Am, bm, Bm = self.linear(z[:9] - dq)
                    break
                except ValueError:
                    hi *= 0.1
            else:
                raise ValueError("no finite-difference step keeps the track geometry valid")
            J[:, i] = ((Ap - Am) @ x + (bp - bm) + mu * ((Bp - Bm) @ xN)) / (2 * hi)
        A, _, B = self.linear(z[:9])
        J[:, 9:] = self._force_jacobian(A, B, x)
        return J

    def _force_matrix(self, q: np.ndarray, mu: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``A + mu B``, ``b`` of :meth:`linear` obtained from :meth:`residuals` itself (unit
        forces at a fixed ``mu``; the traction unknown's own column is left zero when it is
        ``mu``)."""
        geo = self.geometry(q)
        iS = self.slices["S"].start
        z0 = np.zeros(self.n)
        z0[:9] = q
        if self.mobilised:
            z0[iS] = mu
        b = self._residuals(self.unpack(z0), geo)
        A = np.zeros((self.n, self.n - 9))
        for j in range(9, self.n):
            if j == iS and self.mobilised:
                continue
            z1 = z0.copy()
            z1[j] += 1.0
            A[:, j - 9] = self._residuals(self.unpack(z1), geo) - b
        return A, b

    def force_guess(self, q: np.ndarray, max_iter: int = 30) -> np.ndarray:
        """Scaled unknowns with the given ``q`` and the forces that best satisfy the
        equations at that ``q``: least squares (Gauss-Newton from ``mu = 0``; with a station
        force the equations are affine in the forces and one step solves them)."""
        A, b, B = self.linear(q)
        x, *_ = np.linalg.lstsq(A, -b, rcond=None)
        if self.mobilised and B.shape[1]:
            for _ in range(max_iter):
                mu, xN = self._mu_N(x)
                r = A @ x + b + mu * (B @ xN)
                dx, *_ = np.linalg.lstsq(self._force_jacobian(A, B, x), -r, rcond=None)
                x = x + dx
                if np.max(np.abs(dx)) < 1e-15:
                    break
        z = np.zeros(self.n)
        z[:9] = q
        z[9:] = x
        return z

    def solve(self, z0: np.ndarray, tol: float = 1e-12, max_iter: int = 50) -> PaperSolve:
        """Newton's method with backtracking from the scaled start ``z0``; converged when the
        largest scaled residual is below ``tol``."""
        z = np.asarray(z0, float).copy()
        r = self.fast_residuals(z)
        nr = float(np.max(np.abs(r)))
        it = 0
        msg = "converged"
        while nr > tol:
            if it >= max_iter:
                msg = f"no convergence in {max_iter} Newton iterations"
                break
            J = self.jacobian(z)
            try:
                dz = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                msg = "singular Jacobian: the active set does not determine the solution"
                break
            alpha, n_new, r_new = 1.0, np.inf, r
            while alpha >= 1e-4:
                try:
                    r_new = self.fast_residuals(z + alpha * dz)
                    n_new = float(np.max(np.abs(r_new)))
                except ValueError:  # the geometry broke (a circle inside its neighbour)
                    n_new = np.inf
                if n_new < nr:
                    break
                alpha *= 0.5
            if not np.isfinite(n_new) or n_new >= nr:
                msg = "Newton stalled (no step reduces the residual)"
                break
            z, r, nr = z + alpha * dz, r_new, n_new
            it += 1
        cond = float(np.linalg.cond(self.jacobian(z)))
        ok = nr <= tol
        return PaperSolve(success=ok, message=msg if ok else f"{msg}; residual {nr:.2e}", z=z,
                          iterations=it, residual=nr, condition=cond, system=self)

    # -- physical quantities ----------------------------------------------------------------
    def quantities(self, z: np.ndarray) -> dict[str, float]:
        """The solution in comparable physical terms: DOFs ``q0..q8``; span tensions
        ``T0..`` (span 0 leaves W1); the torque ``C``; the terrain force on each wheel
        ``W3_fx, W3_fz, ..`` (normals plus tractions of all its contacts, zero when lifted)
        and its moment about the axle ``W3_m``; the force of each edge on the track ``E0_fx,
        E0_fz`` (``N_Ci (nb + mu tb)``) and its normal part ``E0_N``; the spring forces
        ``F_S1..F_S4``; each arm's hinge stop moment ``M_FSA..`` (0 when free); the traction
        resultant ``traction_fx, traction_fz`` (the tangential forces of the wheel contacts
        and the edges, or the station force) and its moment about the world origin
        ``traction_m``; with ``on="contacts"``, ``mu_W = |mu| W`` [N]."""
        u = self.unpack(z)
        geo = self.geometry(u.q)
        P = geo["P"]
        out = {f"q{k}": float(v) for k, v in enumerate(u.q)}
        out.update({f"T{k}": float(t) for k, t in enumerate(u.tensions)})
        out["C"] = u.torque
        mu = u.traction if self.mobilised else 0.0
        gf = {w: np.zeros(2) for w in WHEEL_NAMES}
        gm = dict.fromkeys(WHEEL_NAMES, 0.0)
        tf, tm = np.zeros(2), 0.0
        for i, (w, _) in enumerate(self.contacts):
            N = u.normal[self.labels[i]]
            _, nrm, cp, t = geo["contact"][i]
            ft = (mu * N if self.frictional[i] else 0.0) * t
            f = N * nrm + ft
            gf[w] += f
            gm[w] += _cross(cp - P[w], f)
            tf += ft
            tm += _cross(cp, ft)
        if not self.mobilised:
            pt, d = self._station_force_frame(geo)
            tf = u.traction * d
            tm = _cross(pt, tf)
        for w in WHEEL_NAMES:
            out[f"{w}_fx"], out[f"{w}_fz"] = (float(v) for v in gf[w])
            out[f"{w}_m"] = float(gm[w])
        mu_e = mu if self.frictional_edges else 0.0
        pressed = self._pressed_friction(u, mu, geo)
        for el, (pt, nb, tb) in geo["edges"].items():
            N = u.edge[int(el[1:])]
            # the friction of a wheel pressing the track onto the edge acts along the track
            f = N * (nb + mu_e * tb) - pressed[el]
            out[f"{el}_fx"], out[f"{el}_fz"] = (float(v) for v in f)
            out[f"{el}_N"] = float(f @ nb)
            if self.mobilised:
                ft = f - (f @ nb) * nb
                tf += ft
                tm += _cross(pt, ft)
        out.update({f"F_{s}": float(v) for s, v in zip(SPRING_NAMES, u.springs, strict=True)})
        hm = dict.fromkeys(ARM_NAMES, 0.0)
        for j, (a, _) in enumerate(self.stops):
            hm[a] = float(u.hinge[j])
        out.update({f"M_{a}": v for a, v in hm.items()})
        out["traction_fx"], out["traction_fz"] = float(tf[0]), float(tf[1])
        out["traction_m"] = float(tm)
        if self.mobilised:
            out["mu_W"] = abs(mu) * self.W
        return out


def _is_extended(poly: Any) -> bool:
    return isinstance(poly, np.ndarray) and poly.ndim == 2 and len(poly) >= 2 and \
        poly[0, 0] < -500.0 and poly[-1, 0] > 500.0


def _cross(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass
class PaperSolve:
    """Outcome of a Newton solve of the square system."""

    success: bool
    message: str
    z: np.ndarray
    iterations: int
    residual: float
    condition: float
    system: PaperSystem

    @property
    def unknowns(self) -> PaperUnknowns:
        """The unknowns at the end of the solve."""
        return self.system.unpack(self.z)

    @property
    def residuals(self) -> dict[str, float]:
        """Scaled residual of each equation at the end of the solve."""
        r = self.system.residuals(self.z)
        return dict(zip(self.system.equation_names, map(float, r), strict=True))


# ----------------------------------------------------------------------------- the check
#: Perturbed starts tried by :func:`check_solution` (each with half the previous size).
_START_TRIES = 12

@dataclass
class PaperCheck:
    """Agreement between a solution and the paper's square system solved from near it.

    Attributes
    ----------
    success
        Newton converged and agrees with the solution within ``dof_tol`` / ``force_tol``,
        and the solution itself satisfies the paper system (residual below ``residual_tol``).
    message
        What failed, or ``"agrees"``.
    max_dof_diff
        Largest |q_paper - q_solution| over the 9 DOFs [m or rad].
    max_force_diff
        Largest difference over the compared forces [N] (torque in N m); NaN when the
        solution carries no forces.
    worst_force
        The name of that force.
    residual_at_solution
        Largest scaled residual of the paper equations at the solution's DOFs with the forces
        that best fit them (least squares): zero for an equilibrium whatever its forces.
    residuals
        Those residuals by equation.
    iterations, condition, newton_residual
        Newton iterations from the perturbed start, the Jacobian's condition number and the
        final residual.
    solution, paper
        The solution's and the paper system's quantities (:meth:`PaperSystem.quantities`).
    """

    success: bool
    message: str
    max_dof_diff: float
    max_force_diff: float
    worst_force: str
    residual_at_solution: float
    residuals: dict[str, float]
    iterations: int
    condition: float
    newton_residual: float
    solution: dict[str, float]
    paper: dict[str, float]
    active: ActiveSet | None

    def to_dict(self) -> dict[str, Any]:
        """Plain-data summary."""
        return {
            "success": self.success,
            "message": self.message,
            "max_dof_diff": self.max_dof_diff,
            "max_force_diff_N": self.max_force_diff,
            "worst_force": self.worst_force,
            "residual_at_solution": self.residual_at_solution,
            "newton_residual": self.newton_residual,
            "iterations": self.iterations,
            "condition": self.condition,
            "residuals": dict(self.residuals),
            "solution": dict(self.solution),
            "paper": dict(self.paper),
        }

    def to_dataframe(self):
        """One row per compared quantity: the solution's, the paper system's, the
        difference."""
        import pandas as pd

        keys = [k for k in self.paper if k in self.solution]
        df = pd.DataFrame({"quantity": keys,
                           "solution": [self.solution[k] for k in keys],
                           "paper": [self.paper[k] for k in keys]})
        df["difference"] = df["paper"] - df["solution"]
        return df


def check_solution(
    robot: Robot,
    terrain: Any,
    active: ActiveSet,
    q: np.ndarray,
    forces: Mapping[str, float] | None = None,
    *,
    perturbation: float = 1e-3,
    seed: int = 0,
    dof_tol: float = 1e-7,
    force_tol: float | None = None,
    residual_tol: float = 1e-8,
    kinematics: Kinematics | None = None,
) -> PaperCheck:
    """Check (a) of issue 3: solve the paper's square system from a perturbed neighbourhood
    of a solution and compare.

    Parameters
    ----------
    robot, terrain, active
        The problem and the solution's active set.
    q
        The solution's DOFs.
    forces
        The solution's forces in the names of :meth:`PaperSystem.quantities` (any subset);
        None compares the DOFs only.
    perturbation
        Size of the random start perturbation of the DOFs [m, rad] (each uniform in
        ``+-perturbation``); the start forces are the least-squares fit at the perturbed DOFs
        (:meth:`PaperSystem.force_guess`). A start whose track has no geometry (a step edge
        moved inside a neighbouring wheel: no outer tangent) is drawn again with half the
        perturbation, up to eleven times.
    dof_tol, force_tol, residual_tol
        Agreement tolerances [m or rad], [N] (default ``1e-6 x W``), and on the residual of
        the paper equations at the solution (scaled: /W, /(W m), m).
    """
    sys_ = PaperSystem(robot, terrain, active, kinematics)
    if force_tol is None:
        force_tol = 1e-6 * sys_.W
    q = np.asarray(q, float)
    try:
        z_at = sys_.force_guess(q)
        r_at = sys_.residuals(z_at)
    except ValueError as exc:  # the solution's own track geometry is degenerate
        return PaperCheck(False, f"the solution's geometry is invalid for the paper system: "
                          f"{exc}", math.nan, math.nan, "", math.nan, {}, 0, math.nan,
                          math.nan, {f"q{k}": float(v) for k, v in enumerate(q)}, {}, active)
    rng = np.random.default_rng(seed)
    # a wheel a hair's breadth off an edge next to it in the loop: perturb less than that gap
    # (a larger move puts the edge inside the wheel, where the span has no tangent)
    P = sys_.geometry(q)["P"]
    for k, el in enumerate(active.loop):
        nxt = active.loop[(k + 1) % len(active.loop)]
        for w, e in ((el, nxt), (nxt, el)):
            if e.startswith("E") and not w.startswith("E"):
                gap = math.hypot(*(P[w] - np.asarray(active.edges[int(e[1:])], float))) \
                    - robot.wheel(w).radius
                if gap > 0:
                    perturbation = min(perturbation, 0.1 * gap)
    out = None
    for attempt in range(_START_TRIES):
        q0 = q + perturbation * 0.5 ** attempt * rng.uniform(-1.0, 1.0, 9)
        try:
            out = sys_.solve(sys_.force_guess(q0))
            break
        except ValueError as exc:  # the perturbed track geometry is invalid: draw again
            out = PaperSolve(False, f"start invalid: {exc}", z_at, 0, math.inf, math.nan,
                             sys_)
    if out.success:  # judge the end point by the equations as written, not the fast path
        out.residual = float(np.max(np.abs(sys_.residuals(out.z))))
        out.success = out.residual <= 10 * 1e-12
    paper = sys_.quantities(out.z)
    sol = {f"q{k}": float(v) for k, v in enumerate(q)}
    if forces:
        sol.update({k: float(v) for k, v in forces.items()})
    dq = float(np.max(np.abs(out.z[:9] - q)))
    common = [k for k in sol if k in paper and not k.startswith("q")]
    if common:
        worst = max(common, key=lambda k: abs(paper[k] - sol[k]))
        df = abs(paper[worst] - sol[worst])
    else:
        worst, df = "", math.nan
    res_at = float(np.max(np.abs(r_at)))
    agrees = dq <= dof_tol and (not common or df <= force_tol)
    ok = out.success and agrees and res_at <= residual_tol
    if res_at > residual_tol:
        worst_eq = sys_.equation_names[int(np.argmax(np.abs(r_at)))]
        msg = (f"the solution does not satisfy the paper system: residual {res_at:.3g} "
               f"({worst_eq})")
    elif not out.success:
        msg = f"paper system: {out.message}"
    elif not agrees:
        msg = (f"paper system converged elsewhere: max DOF difference {dq:.3g}, max force "
               f"difference {df:.3g} N ({worst})")
    else:
        msg = "agrees"
    return PaperCheck(
        success=ok, message=msg, max_dof_diff=dq, max_force_diff=df, worst_force=worst,
        residual_at_solution=res_at,
        residuals=dict(zip(sys_.equation_names, map(float, r_at), strict=True)),
        iterations=out.iterations, condition=out.condition, newton_residual=out.residual,
        solution=sol, paper=paper, active=active,
    )


# ----------------------------------------------------------------------------- from q alone
def track_loop(
    poly: np.ndarray, centers: Mapping[str, np.ndarray], radii: Mapping[str, float],
    tol: float = 1e-9, max_edges: int = 16, wrap_tol: float = 1e-7, strict: bool = True,
) -> tuple[tuple[str, ...], tuple[tuple[float, float], ...]]:
    """Which wheels the taut track touches and which terrain corners it wraps.

    Starting from W1..W8, a wheel the track would wrap by a negative angle (below
    ``-wrap_tol``: it lies inside the loop, the straight span passes it) is dropped; then,
    repeatedly, of the convex terrain corners inside the loop, the one deepest behind the span
    it cuts is inserted as a zero-radius element; dropping is repeated after each
    insertion. Returns the loop (wheel names and ``"E<k>"``) and the edge points in loop
    order.
    """
    elems: list[tuple[str, np.ndarray, float]] = [(w, np.asarray(centers[w], float), radii[w])
                                                  for w in WHEEL_NAMES]

    def path_of(el):
        return track_path(np.array([e[1] for e in el]), np.array([e[2] for e in el]), strict)

    d = np.diff(poly, axis=0)
    turn = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    corners = poly[1:-1][turn < 0.0]  # convex corners: the profile turns clockwise there
    used: set[int] = set()
    for _ in range(max_edges + 1):
        while True:  # drop untouched wheels (never the sprocket or an edge)
            path = path_of(elems)
            cand = [(path.wrap[k], k) for k, e in enumerate(elems)
                    if e[0] not in ("W1", "E") and path.wrap[k] < -wrap_tol]
            if not cand:
                break
            elems.pop(min(cand)[1])
        best = (tol, -1, -1)
        poly_loop = np.vstack([np.stack([path.start, path.end], 1).reshape(-1, 2)])
        inside = _inside(poly_loop, corners)
        inside[list(used)] = False
        for i in np.flatnonzero(inside):
            rel = corners[i] - path.start
            along = np.einsum("kj,kj->k", rel, path.direction)
            depth = rel[:, 0] * path.direction[:, 1] - rel[:, 1] * path.direction[:, 0]
            ok = (along > 0) & (along < path.span_length) & (depth > 0)
            if np.any(ok):
                k = int(np.argmin(np.where(ok, depth, np.inf)))  # the span it cuts
                if depth[k] > best[0]:
                    best = (float(depth[k]), k, int(i))
        if best[1] < 0:
            break
        _, k, i = best
        elems.insert(k + 1, ("E", corners[i].copy(), 0.0))
        used.add(i)
    names, edges = [], []
    for name, cpt, _ in elems:
        if name == "E":
            names.append(f"E{len(edges)}")
            edges.append((float(cpt[0]), float(cpt[1])))
        else:
            names.append(name)
    return tuple(names), tuple(edges)


def _inside(polygon: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Crossing-number point-in-polygon test, ``(m,)`` booleans."""
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    x, z = pts[:, 0][:, None], pts[:, 1][:, None]
    cond = (a[:, 1] > z) != (b[:, 1] > z)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = a[:, 0] + (z - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (np.sum(cond & (x < xc), axis=1) % 2) == 1


def loop_length(loop: Sequence[str], edges: Sequence[tuple[float, float]],
                centers: Mapping[str, np.ndarray], radii: Mapping[str, float],
                strict: bool = True) -> float:
    """Length (A19) of the track along ``loop`` (as returned by :func:`track_loop`)."""
    c = np.array([edges[int(e[1:])] if e.startswith("E") else centers[e] for e in loop],
                 dtype=float)
    r = np.array([0.0 if e.startswith("E") else radii[e] for e in loop])
    return track_path(c, r, strict).length


def infer_active_set(
    robot: Robot,
    terrain: Any,
    q: np.ndarray,
    *,
    station_point: str,
    station_value: float,
    traction: Traction | None = None,
    contact_tol: float = 1e-6,
    spring_tol: float = 1e-7,
    length_tol: float = 1e-6,
    hinge_tol: float = 1e-7,
    kinematics: Kinematics | None = None,
) -> ActiveSet:
    """The active set read off a configuration ``q`` (for solutions that carry none, e.g. the
    SLSQP reference): wheels within ``contact_tol`` of the terrain are in contact, springs
    within ``spring_tol`` of a stop are on it, arms within ``hinge_tol`` [rad] of an end of
    their ``rotation_range`` (or beyond it: the stop's equation then reports the violation)
    are on that hinge stop, the track is taut within ``length_tol``,
    and the corners that would cut a span are edges. The traction defaults to what the station
    constraint of a plain energy minimisation gives: a horizontal force on SF at the station
    point (the multiplier of ``x = s``); pass ``Traction("contacts")`` for the core's
    uniform mobilisation."""
    kin = kinematics if kinematics is not None else Kinematics(robot)
    poly = terrain_polyline(terrain)
    pts = kin.points(q)
    centers = {w: pts[kin.index(w)] for w in WHEEL_NAMES}
    radii = {w: robot.wheel(w).radius for w in WHEEL_NAMES}
    loop, edges = track_loop(poly, centers, radii)
    contacts = tuple((w, f) for w in WHEEL_NAMES if w in loop
                     for f in contact_features(poly, centers[w], radii[w], contact_tol))
    springs = {}
    for s, L in zip(SPRING_NAMES, kin.spring_lengths(q), strict=True):
        sp = robot.spring(s)
        at_max, at_min = L - sp.max_length > -spring_tol, L - sp.min_length < spring_tol
        springs[s] = "max" if at_max else "min" if at_min else "free"
    hinges = {}
    for a, rot in zip(ARM_NAMES, arm_rotations(kin, q), strict=True):
        rng = robot.body(a).rotation_range
        if rng is not None:
            hinges[a] = ("min" if rot - rng[0] < hinge_tol else
                         "max" if rot - rng[1] > -hinge_tol else "free")
    taut = loop_length(loop, edges, centers, radii) > robot.track.nominal_length - length_tol
    if traction is None:
        traction = Traction("SF", point=station_point, direction=(1.0, 0.0))
    return ActiveSet(loop, edges, contacts, springs, taut, station_point, float(station_value),
                     traction, hinges)


# ----------------------------------------------------------------------------- core results
_SPRING_STATE = {"elastic": "free", "preload stop": "max", "bump stop": "min"}
_HINGE_STATE = {"free": "free", "lower stop": "min", "upper stop": "max"}


def _spans_from_w1(eq: Any) -> list[Any]:
    spans = list(eq.track.spans)
    starts = [sp.start_of for sp in spans]
    if "W1" not in starts:
        raise InputError("equilibrium.track.spans", "no span leaves the sprocket W1")
    k1 = starts.index("W1")
    return spans[k1:] + spans[:k1]


def _loop_of_result(eq: Any, tol: float = 1e-9):
    """The result's spans from W1 and its edges in the terms of the paper's loop.

    Returns the spans (from W1) of the paper's loop, the indices into ``eq.edges`` of its
    edges (``E0, E1, ..`` in that order), the renaming of the result's edge names in the loop
    and the ``(edge, wheel)`` pairs of :attr:`ActiveSet.pinned`. An edge on the rim of a
    wheel next to it in the loop (within ``tol``) has a span of zero length to that wheel: if
    the edge carries no force it is that wheel's own nosing contact and is left out, with the
    span leaving it (the tension is the same on both sides); if it does, the pair is pinned."""
    wheels = {w.name: w for w in eq.wheels}
    spans = _spans_from_w1(eq)
    names = [sp.start_of for sp in spans]
    points = [np.asarray(e.point, float) for e in eq.edges]
    keep_spans, kept, rename, seen, rim_of = [], [], {}, set(), {}
    for j, sp in enumerate(spans):
        if not sp.start_of.startswith("E"):
            keep_spans.append(sp)
            continue
        d = [math.hypot(*(np.asarray(sp.start, float) - p)) for p in points]
        if not d or min(d) > tol:
            raise InputError("equilibrium.track.spans",
                             f"span from {sp.start_of} does not start at any edge")
        k = int(np.argmin(d))
        seen.add(k)
        e = eq.edges[k]
        near = [names[(j - 1) % len(names)], names[(j + 1) % len(names)]]
        on_rim = [n for n in near if n in wheels and abs(
            math.hypot(*(np.asarray(wheels[n].center, float) - points[k]))
            - wheels[n].radius) < tol]
        if on_rim and math.hypot(*e.force) <= 1e-9 * max(1.0, abs(sp.tension)):
            continue
        rename[sp.start_of] = f"E{len(kept)}"
        if on_rim:
            rim_of[rename[sp.start_of]] = on_rim[0]
        kept.append(k)
        keep_spans.append(sp)
    missing = sorted(set(range(len(points))) - seen)
    if missing:
        raise InputError("equilibrium.edges", f"edges {missing} are not in the track's loop")
    return keep_spans, kept, rename, tuple(rim_of.items())


def active_set_from_equilibrium(eq: Any, terrain: Any, contact_tol: float = 1e-7) -> ActiveSet:
    """The active set of an :class:`~xxbot.statics.result.Equilibrium` (the core solver's
    result), in the terms of the paper system. The loop, edges, spring and hinge states and
    track state are the result's, the traction model the core's (uniform mobilisation,
    ``Traction("contacts")``); which terrain features each wheel in contact touches is found
    here from its centre (within ``contact_tol`` of its rim)."""
    poly = terrain_polyline(terrain)
    spans, kept, rename, pinned = _loop_of_result(eq)
    points = [np.asarray(eq.edges[k].point, float) for k in kept]
    loop = tuple(rename.get(sp.start_of, sp.start_of) for sp in spans)
    edges = tuple((float(p[0]), float(p[1])) for p in points)
    contacts = []
    for w in eq.wheels:
        if w.contact_point is not None:
            feats = contact_features(poly, np.asarray(w.center, float), w.radius, contact_tol)
            if not feats:
                raise InputError(f"equilibrium.wheels.{w.name}",
                                 "reported in contact but not within tolerance of the terrain")
            contacts += [(w.name, f) for f in feats]
    for e, w in pinned:  # a wheel on an edge touches that corner (eqs. 3-8), loaded or not
        corner = np.asarray(edges[int(e[1:])], float)
        k = int(np.argmin(np.hypot(*(poly - corner).T)))
        if (w, TerrainFeature("vertex", k)) not in contacts:
            contacts.append((w, TerrainFeature("vertex", k)))
    springs = {}
    for sp in eq.springs:
        if sp.state not in _SPRING_STATE:
            raise InputError(f"equilibrium.springs.{sp.name}.state", f"unknown {sp.state!r}")
        springs[sp.name] = _SPRING_STATE[sp.state]
    hinges = {}
    for h in getattr(eq, "hinges", ()):
        if h.state not in _HINGE_STATE:
            raise InputError(f"equilibrium.hinges.{h.name}.state", f"unknown {h.state!r}")
        hinges[h.name] = _HINGE_STATE[h.state]
    return ActiveSet(loop, edges, tuple(contacts), springs, bool(eq.track.taut), "A",
                     float(eq.s), Traction("contacts"), hinges, pinned)


def quantities_from_equilibrium(eq: Any) -> dict[str, float]:
    """A core result's positions and forces in the names of :meth:`PaperSystem.quantities`
    (spans from W1 and edges in the order of the loop, as :func:`active_set_from_equilibrium`
    has them): each wheel's moment about its axle
    from its ``ground_force`` at its ``contact_point``, each edge's ``force`` (its reaction on
    the track, friction included) and ``normal_force``, the traction resultant and its moment
    from ``eq.traction`` (force at ``point``), ``mu_W`` from ``friction_required``."""
    out = {f"q{k}": float(v) for k, v in enumerate(eq.q)}
    spans, kept, _, _ = _loop_of_result(eq)
    out.update({f"T{k}": float(sp.tension) for k, sp in enumerate(spans)})
    out["C"] = float(eq.drive_torque)
    for w in eq.wheels:
        f = np.asarray(w.ground_force, float)
        out[f"{w.name}_fx"], out[f"{w.name}_fz"] = float(f[0]), float(f[1])
        out[f"{w.name}_m"] = 0.0 if w.contact_point is None else \
            _cross(np.asarray(w.contact_point, float) - np.asarray(w.center, float), f)
    for k, i in enumerate(kept):
        out[f"E{k}_fx"], out[f"E{k}_fz"] = (float(v) for v in eq.edges[i].force)
        out[f"E{k}_N"] = float(eq.edges[i].normal_force)
    for s in eq.springs:
        out[f"F_{s.name}"] = float(s.force)
    for h in getattr(eq, "hinges", ()):
        out[f"M_{h.name}"] = float(h.stop_moment)
    tf = np.asarray(eq.traction.force, float)
    out["traction_fx"], out["traction_fz"] = float(tf[0]), float(tf[1])
    out["traction_m"] = _cross(np.asarray(eq.traction.point, float), tf)
    W = float(sum(b.weight for b in eq.bodies))
    out["mu_W"] = float(eq.friction_required) * W
    return out


def check_equilibrium(eq: Any, robot: Robot, terrain: Any, **kwargs: Any) -> PaperCheck:
    """Check (a) of issue 3 on a core :class:`~xxbot.statics.result.Equilibrium`: the paper's
    square system with the result's active set and the core's traction model (one ratio
    ``mu`` at every wheel contact under the track and every step edge), solved by Newton
    from a perturbed neighbourhood of the result, must land on the result's DOFs and
    forces. ``kwargs`` go to :func:`check_solution` (``perturbation``, ``dof_tol``,
    ``force_tol``, ...)."""
    try:
        active = active_set_from_equilibrium(eq, terrain)
        q = quantities_from_equilibrium(eq)
    except InputError as exc:
        return PaperCheck(False, f"the result's active set is inconsistent: {exc}", math.nan,
                          math.nan, "", math.nan, {}, 0, math.nan, math.nan,
                          {f"q{k}": float(v) for k, v in enumerate(eq.q)}, {}, None)
    forces = {k: v for k, v in q.items() if not k.startswith("q")}
    return check_solution(robot, terrain, active, np.asarray(eq.q, float), forces, **kwargs)
