"""Assembly checks of a robot description that need geometry.

Called by :class:`~xxbot.description.robot.Robot` on construction (after each component has
checked its own fields). Every failure is an :class:`~xxbot.errors.InputError` naming the field
of the robot file to correct. The checks, in order:

1. **Arms.** Each arm's wheel is away from its pivot (a wheel on its own hinge carries no
   moment and has no travel).
2. **Spring reach.** A spring's anchors turn on circles about the hinge they share (arm
   anchor about the arm's pivot, the other anchor fixed on the subframe, or on the other arm of
   the X-bogie about the same pivot), so their distance can only lie in
   ``[| r_a - r_b |, r_a + r_b]`` with ``r_a``, ``r_b`` the anchors' distances from that pivot.
   The spring's whole range ``[min_length, max_length]`` must lie inside: otherwise the
   suspension can never reach its stops.
3. **Wheels do not overlap** at the design configuration (centres at least the sum of the
   radii apart: every wheel carries the same belt in the plane of the model).
4. **Track length within the suspension's reach** (the rule of :func:`track_length_range`):
   the nominal length must lie between the shortest and the longest belt around the wheels
   over the 16 *corner configurations* of the suspension, every spring at its bump stop
   (``min_length``) or at its top-out stop (``max_length``). The belt length is continuous in
   the spring lengths, so a nominal length inside that interval is the belt length of some
   configuration within the springs' ranges (eq. 9 can be met); a shorter track cannot be
   fitted around the wheels however far the springs compress ("too short to wrap the
   wheels"), a longer one stays slack with every spring at its stop.

The corner configurations are built with :func:`spring_rotations`: a spring length gives the
arm angle by the intersection of two circles (law of cosines), on the branch of the design
configuration. A swing-arm spring (S2, S3) turns its arm; an X-bogie spring (S1, S4) turns
both arms of the bogie by opposite halves of the angle (the bogie deflects without rocking;
rocking at constant spring length moves the wheels along the terrain but changes the belt
length much less). This module stays in the description stage: it rotates the drawn points
itself and uses only :mod:`xxbot.geometry`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from xxbot.errors import InputError
from xxbot.geometry.belt import belt_length

if TYPE_CHECKING:
    from xxbot.description.robot import Robot, Spring

#: Length tolerance of the assembly checks [m].
TOL = 1e-9


def _pivot_of(robot: Robot, spring: Spring) -> tuple[float, float]:
    """The hinge about which the spring's anchors turn relative to each other."""
    body = spring.body_b  # the arm (S2, S3: body_a is SF; S1, S4: both arms share the pivot)
    return robot.body(body).pivot


def _reach(robot: Robot, spring: Spring) -> tuple[float, float, float, float]:
    """(r_a, r_b, shortest, longest) distance between the anchors as the arms turn [m]."""
    p = _pivot_of(robot, spring)
    ra = math.dist(spring.anchor_a, p)
    rb = math.dist(spring.anchor_b, p)
    return ra, rb, abs(ra - rb), ra + rb


def spring_rotations(robot: Robot, spring_name: str, length: float) -> dict[str, float]:
    """Rotations of the arms [rad] from the design configuration that give a spring ``length``.

    Circle intersection: with ``u = anchor_b - pivot`` and ``v = anchor_a - pivot`` and the
    angle ``phi`` from ``v`` to ``u``, ``length^2 = |u|^2 + |v|^2 - 2 |u||v| cos(phi)``. The
    new ``phi`` keeps the sign of the design one (same assembly branch). For S2 / S3 the arm
    (body_b) turns by ``phi - phi0``; for S1 / S4 body_b turns by ``+(phi - phi0)/2`` and
    body_a by ``-(phi - phi0)/2``.

    Raises
    ------
    InputError
        If the anchors cannot be ``length`` apart.
    """
    s = robot.spring(spring_name)
    p = np.asarray(_pivot_of(robot, s))
    u = np.asarray(s.anchor_b) - p
    v = np.asarray(s.anchor_a) - p
    nu, nv = float(np.hypot(*u)), float(np.hypot(*v))
    if nu * nv == 0.0:
        raise InputError(f"springs.{s.name}", "an anchor lies on the pivot: the spring "
                         "cannot turn the arm")
    if not (math.isfinite(nu) and math.isfinite(nv) and math.isfinite(nu * nu + nv * nv)):
        raise InputError(f"springs.{s.name}", "the anchors are too far from the pivot")
    un, vn = u / nu, v / nv
    phi0 = math.atan2(vn[0] * un[1] - vn[1] * un[0], float(vn @ un))
    c = (nu * nu + nv * nv - length * length) / (2.0 * nu * nv)
    if c > 1.0 + 1e-12 or c < -1.0 - 1e-12:
        raise InputError(f"springs.{s.name}", f"the anchors cannot be {length * 1e3:.3f} mm "
                         f"apart (reach {abs(nu - nv) * 1e3:.3f}..{(nu + nv) * 1e3:.3f} mm)")
    phi = math.copysign(math.acos(min(1.0, max(-1.0, c))), phi0 if phi0 != 0.0 else 1.0)
    d = phi - phi0
    if s.body_a == "SF":
        return {s.body_b: d}
    return {s.body_b: 0.5 * d, s.body_a: -0.5 * d}


def wheel_centers_rotated(robot: Robot, rotations: dict[str, float]) -> np.ndarray:
    """Wheel centres W1..W8 ``(8, 2)`` in the SF frame with arms turned by ``rotations``."""
    out = []
    for w in robot.wheels:
        d = rotations.get(w.body, 0.0)
        if w.body == "SF" or d == 0.0:
            out.append(w.center)
            continue
        px, pz = robot.body(w.body).pivot
        x, z = w.center[0] - px, w.center[1] - pz
        c, s = math.cos(d), math.sin(d)
        out.append((px + c * x - s * z, pz + s * x + c * z))
    return np.array(out)


@dataclass(frozen=True)
class TrackLengthRange:
    """The belt lengths the suspension can reach (rule 4 of this module).

    Attributes
    ----------
    shortest, longest
        Shortest and longest belt around the wheels over the corner configurations [m].
    design
        Belt length at the design configuration [m].
    shortest_corner, longest_corner
        The corner configurations (spring name -> "min" / "max") where they occur.
    """

    shortest: float
    longest: float
    design: float
    shortest_corner: dict[str, str]
    longest_corner: dict[str, str]

    def contains(self, length: float, tol: float = TOL) -> bool:
        """Whether ``length`` [m] lies within the reachable range."""
        return self.shortest - tol <= length <= self.longest + tol


def belt_at(robot: Robot, rotations: dict[str, float] | None = None) -> float:
    """Belt length around the wheels [m] with the arms turned by ``rotations`` (default: design
    configuration)."""
    radii = np.array([w.radius for w in robot.wheels])
    return belt_length(wheel_centers_rotated(robot, rotations or {}), radii)


def track_length_range(robot: Robot) -> TrackLengthRange:
    """Shortest and longest belt over the 16 corner configurations of the spring ranges."""
    names = [s.name for s in robot.springs]
    ends = {s.name: {"min": s.min_length, "max": s.max_length} for s in robot.springs}
    rot = {n: {e: spring_rotations(robot, n, ends[n][e]) for e in ("min", "max")} for n in names}
    best_lo: tuple[float, dict[str, str]] | None = None
    best_hi: tuple[float, dict[str, str]] | None = None
    for combo in itertools.product(("min", "max"), repeat=len(names)):
        rotations: dict[str, float] = {}
        for n, e in zip(names, combo, strict=True):
            rotations.update(rot[n][e])
        try:
            length = belt_at(robot, rotations)
        except InputError:  # wheels overlap in this extreme corner: not a valid belt
            continue
        corner = dict(zip(names, combo, strict=True))
        if best_lo is None or length < best_lo[0]:
            best_lo = (length, corner)
        if best_hi is None or length > best_hi[0]:
            best_hi = (length, corner)
    design = belt_at(robot)
    if best_lo is None or best_hi is None:
        return TrackLengthRange(design, design, design, {}, {})
    return TrackLengthRange(min(best_lo[0], design), max(best_hi[0], design), design,
                            best_lo[1], best_hi[1])


def check_arms(robot: Robot) -> None:
    """Each arm's wheel is away from its pivot."""
    for w in robot.wheels:
        if w.body == "SF":
            continue
        pivot = robot.body(w.body).pivot
        if math.dist(w.center, pivot) < 1e-6:
            raise InputError(f"wheels.{w.name}.center_mm",
                             f"lies on the pivot of {w.body}: the arm needs a length")


def check_spring_reach(robot: Robot) -> None:
    """Every spring's range is reachable by its anchors (rule 2)."""
    for s in robot.springs:
        ra, rb, lo, hi = _reach(robot, s)
        where = f"springs.{s.name}"
        if ra < 1e-6 or rb < 1e-6:
            which = "anchor_a_mm" if ra < 1e-6 else "anchor_b_mm"
            raise InputError(f"{where}.{which}", "lies on the pivot: the spring cannot act")
        if s.max_length > hi + TOL:
            raise InputError(
                f"{where}.max_length_mm",
                f"{s.max_length * 1e3:g} mm cannot be reached: the anchors, {ra * 1e3:.1f} and "
                f"{rb * 1e3:.1f} mm from the pivot, are at most {hi * 1e3:.1f} mm apart")
        if s.min_length < lo - TOL:
            raise InputError(
                f"{where}.min_length_mm",
                f"{s.min_length * 1e3:g} mm cannot be reached: the anchors, {ra * 1e3:.1f} and "
                f"{rb * 1e3:.1f} mm from the pivot, are at least {lo * 1e3:.1f} mm apart")


def check_wheel_overlap(robot: Robot) -> None:
    """No two wheels overlap at the design configuration (rule 3)."""
    ws = robot.wheels
    for i, j in itertools.combinations(range(len(ws)), 2):
        a, b = ws[i], ws[j]
        d = math.dist(a.center, b.center)
        if d < a.radius + b.radius - TOL:
            raise InputError(
                f"wheels.{b.name}.center_mm",
                f"{b.name} overlaps {a.name}: centres {d * 1e3:.1f} mm apart, radii "
                f"{a.radius * 1e3:g} + {b.radius * 1e3:g} mm")


def check_track_length(robot: Robot) -> TrackLengthRange:
    """The nominal track length is within the suspension's reach (rule 4)."""
    rng = track_length_range(robot)
    nominal = robot.track.nominal_length
    if nominal < rng.shortest - TOL:
        raise InputError(
            "track.nominal_length_mm",
            f"{nominal * 1e3:.3f} mm is too short to wrap the wheels: the belt around them is at "
            f"least {rng.shortest * 1e3:.3f} mm with the springs at their stops "
            f"({rng.design * 1e3:.3f} mm at the design configuration)")
    if nominal > rng.longest + TOL:
        raise InputError(
            "track.nominal_length_mm",
            f"{nominal * 1e3:.3f} mm is too long: the suspension can stretch the belt to at most "
            f"{rng.longest * 1e3:.3f} mm with the springs at their stops, so the track would "
            f"hang slack ({rng.design * 1e3:.3f} mm at the design configuration)")
    return rng


def check_assembly(robot: Robot) -> None:
    """All the assembly checks of this module, in order."""
    check_arms(robot)
    check_spring_reach(robot)
    check_wheel_overlap(robot)
    check_track_length(robot)



def solve_idler_x(robot: Robot, length: float | None = None) -> float:
    """X of the idler W2 [m] (SF frame) that makes the belt around the wheels at the design
    configuration exactly ``length`` (default: the nominal track length), W2's Z unchanged.

    This is how the default design meets the paper's 2845 mm (eq. 9): after moving any wheel,
    re-solve W2 and write the result with enough digits (``docs/default-design.md``). Brent's
    method on ``belt(x) - length`` (monotone in x for an idler in front of every other wheel),
    to the last bit of x.

    Raises
    ------
    InputError
        If no idler position in front of W3 gives that length.
    """
    from scipy.optimize import brentq

    target = robot.track.nominal_length if length is None else float(length)
    c = np.array([w.center for w in robot.wheels])
    r = np.array([w.radius for w in robot.wheels])

    def excess(x: float) -> float:
        cc = c.copy()
        cc[1, 0] = x
        return belt_length(cc, r) - target

    others = np.delete(c[:, 0] + r, 1)
    lo = float(others.max())  # idler just in front of the foremost wheel edge
    hi = lo + max(target, 1.0)
    try:
        if excess(lo) > 0 or excess(hi) < 0:
            raise ValueError
        return float(brentq(excess, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps,
                            maxiter=200))
    except (ValueError, InputError):
        raise InputError("wheels.W2.center_mm", f"no idler position in front of the other "
                         f"wheels gives a {target * 1e3:.3f} mm belt") from None


@dataclass(frozen=True)
class WheelClearance:
    """Closest approach of two wheels over the corner configurations (rule 4's corners).

    Attributes
    ----------
    gap
        Smallest distance between two wheel rims [m] (negative: they would overlap).
    wheels
        The two wheels, e.g. ``("W5", "W6")``.
    corner
        Spring name -> "min" / "max" of that configuration ("design" if at the design).
    """

    gap: float
    wheels: tuple[str, str]
    corner: dict[str, str]


def wheel_clearance(robot: Robot) -> WheelClearance:
    """The closest two wheels come over the design and the 16 corner configurations. Not an
    error (the description only forbids overlap at the design configuration), but a design
    whose wheels touch before the bump stops is worth knowing about (``xxbot robot`` prints
    it)."""
    names = [s.name for s in robot.springs]
    radii = np.array([w.radius for w in robot.wheels])
    wnames = [w.name for w in robot.wheels]
    best: WheelClearance | None = None
    corners: list[dict[str, str]] = [{n: "design" for n in names}]
    corners += [dict(zip(names, c, strict=True)) for c in itertools.product(("min", "max"),
                                                                          repeat=len(names))]
    for corner in corners:
        rot: dict[str, float] = {}
        for n, e in corner.items():
            if e != "design":
                sp = robot.spring(n)
                rot.update(spring_rotations(robot, n, sp.min_length if e == "min"
                                            else sp.max_length))
        c = wheel_centers_rotated(robot, rot)
        for i, j in itertools.combinations(range(len(c)), 2):
            gap = float(np.hypot(*(c[i] - c[j]))) - radii[i] - radii[j]
            if best is None or gap < best.gap:
                best = WheelClearance(gap, (wnames[i], wnames[j]), corner)
    assert best is not None
    return best
