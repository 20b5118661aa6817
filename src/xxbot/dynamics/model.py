"""MJCF generation: the planar half-vehicle, its segmented track and the terrain, from the same
:class:`~xxbot.description.robot.Robot` and :class:`~xxbot.description.terrain.Terrain` the
quasi-static model uses (paper Section 5: the Adams ATV half-symmetry model).

Model (docs/dynamics.md has the full account):

* **Subframe** SF on ``slide x``, ``slide z`` and a pitch hinge at the sprocket centre A (the
  paper's half-symmetry model: no roll, no yaw). Every hinge axis is ``-Y``, so a positive
  joint angle is counter-clockwise in the X-forward/Z-up plane, as ``theta1..theta7``.
* **Arms**: FSA, BFF, BRR, RSA hinged on SF at D, F, V, E; BFR hinged on BFF and BRF on BRR at
  the common bogie pivot (so the relative angle that sets the bogie spring is one joint).
  The hinge ``range`` of FSA, RSA, BFR, BRF is where the spring reaches its top-out length
  ``max_length`` (the preload stop of eq. 10) and its bump-stop length ``min_length``. The
  arms' hinge stops ``Body.rotation_range`` (rotation relative to SF from the design pose) are
  the ``range`` of the joints on SF (FSA, RSA: narrowed to it; the bogies BFF, BRR: it, or a
  wide +-45 deg safety range without one) and, for the nested BFR and BRF, the ``range`` of a
  fixed tendon ``stop_<arm>`` = bogie joint + arm joint (:func:`joint_ranges`).
* **Springs** S1..S4: spatial tendons between the anchors with ``stiffness = k``, virtual free
  length ``springlength = max_length + preload / k`` and ``damping``: on ``[min, max]`` the
  tendon force is ``preload + k (max_length - L)`` (eq. 10), compression positive.
* **Sprocket** W1: a body on a hinge at A (clockwise positive = driving forward) under an
  ``intvelocity`` actuator: the control is the sprocket speed set-point, integrated into a
  reference angle that a PD servo tracks (a velocity-controlled motor with integral action),
  with a torque limit. Idler W2 and ground wheels W3..W8: spheres fixed
  to their bodies with frictionless (``condim=1``) contact with the track, equivalent to freely
  spinning massless wheels, at a third of the contact rows.
* **Track**: ``n_links`` rigid capsule links joined by hinges, in ``chain_segments`` nested
  sub-chains (each rooted on its own planar joints), consecutive sub-chains and the loop closed
  by ``equality/connect``. Grousers are capsules on the outer face every ``grouser_pitch``.
  Placement: :mod:`xxbot.dynamics.layout`.
* **Terrain**: one box under every horizontal run (its side faces are the risers), an oriented
  slab under any other segment, a Y-axis capsule at every rounded nosing.
* **Contacts** pruned by bitmasks: links touch wheels and terrain, grousers touch only the
  terrain, nothing else touches anything. The terrain's friction (``priority``) governs link and
  grouser contacts; the sprocket's friction governs the sprocket-link contact.
"""

from __future__ import annotations

import math
import numbers
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from xxbot.description.robot import ARM_PIVOT_NAME, BODY_DOF, WHEEL_NAMES, Robot
from xxbot.description.terrain import Terrain
from xxbot.dynamics.layout import ChainLayout, chain_layout
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics

#: Contact bits: links (1) touch wheels and terrain; grousers (2) touch the terrain only; the
#: links' inner drive lugs (4) touch only the sprocket teeth.
BIT_LINK, BIT_GROUSER, BIT_LUG = 1, 2, 4
#: Parent body of each arm in the MJCF tree (the bogie arm carrying spring end b is nested).
ARM_PARENT = {"FSA": "SF", "BFF": "SF", "BFR": "BFF", "BRR": "SF", "BRF": "BRR", "RSA": "SF"}
#: Arm whose hinge range is set by each spring's stops.
SPRING_ARM = {"S1": "BFR", "S2": "RSA", "S3": "FSA", "S4": "BRF"}
#: Safety range of the bogie rocking joints [rad] (not in the paper).
BOGIE_ROCK_RANGE = math.radians(45.0)
SPROCKET_MASS = 0.5
#: Radius of the drive lugs and of the sprocket teeth [m].
LUG_RADIUS = 0.004


def _tooth_angles(points: np.ndarray, centre: np.ndarray, radius: float,
                  half_t: float) -> np.ndarray:
    """Angles (CCW, relative to the sprocket body) of teeth that sit halfway between the drive
    lugs of the links wrapped on the sprocket at spawn, continued all round at the lugs'
    angular pitch (rounded to a whole number of teeth)."""
    mids = 0.5 * (points[:-1] + points[1:])
    rel = mids - centre
    dist = np.hypot(rel[:, 0], rel[:, 1])
    on = np.nonzero(dist < radius + 3 * half_t + 0.01)[0]
    c = float(np.hypot(*(points[1] - points[0])))
    r_c = radius + half_t
    pitch = 2.0 * math.atan(c / (2.0 * r_c))
    n_t = max(3, int(round(2 * math.pi / pitch)))
    pitch = 2 * math.pi / n_t
    lug = math.atan2(rel[on[0], 1], rel[on[0], 0]) if len(on) else 0.0
    start = lug + 0.5 * pitch
    return np.array([start + k * pitch for k in range(n_t)])


#: The smallest time step SimConfig accepts [s].
MIN_TIMESTEP = 1e-5
#: Gap [m] between the robot and the first step edge it drives to at spawn (its front before
#: the first edge on an ascent; its rear past the last edge on a descent in reverse).
SPAWN_GAP = 0.15


def check_links(robot: Robot, cfg: SimConfig) -> None:
    """Refuse more track links than the track has room for: a link must be at least as long
    as the track is thick (a shorter capsule is a bead, not a link; a million of them is a
    model MuJoCo cannot step). Raises InputError(``track_links``)."""
    tr = robot.track
    max_links = int((tr.nominal_length + math.pi * tr.thickness) / tr.thickness)
    if cfg.n_links > max_links:
        raise InputError("track_links", f"must be at most {max_links} for this track (a link "
                         f"at least as long as the track is thick, {tr.thickness * 1e3:g} mm), "
                         f"got {cfg.n_links}")


@dataclass(frozen=True)
class SimConfig:
    """Numerical and modelling settings of the dynamic model (SI units).

    Attributes
    ----------
    timestep
        Integration step [s]: 1/18 of the 20 ms output sample, 1.11 ms (measured in
        ``benchmarks/bench_dynamics.py``: 10 % faster than 1 ms, flat-ground forces within 2 %
        of the 0.5 ms reference, the default climb still climbs; 1.25 ms and 1.5 ms lose
        traction or open the loop on the stairs; the prototype: 2 ms lost traction).
    n_links, chain_segments
        Track links and the number of nested sub-chains they form (1: one nested chain; equal
        to ``n_links``: separate bodies).
    friction
        Coulomb coefficient of the track on the terrain (Table 4: mu_s 0.9 governs sticking
        contacts; see docs/dynamics.md).
    sprocket_friction
        Coefficient of the sprocket-link (rim) contact.
    sprocket_teeth, lug_height
        Positive drive: teeth on the sprocket engaging an inner drive lug of ``lug_height`` on
        every link (a rubber track's drive lugs); without them the sprocket drives by friction
        only and slips once the slack side goes slack.
    cone, impratio, noslip_iterations
        Friction cone, elliptic cone impedance ratio and noslip iterations (the creep remedy;
        5: the slope creep and the forces as with 10, 3-4 % faster, measured).
    solver, iterations, tolerance, integrator
        MuJoCo solver settings.
    jacobian
        MuJoCo's constraint Jacobian storage (``"dense"``, ``"sparse"``, ``"auto"``: sparse
        from 60 DOFs, which the default model has). Dense is faster here (measured in
        ``benchmarks/bench_dynamics.py``; the same equations, so the same results to round-off).
    island, midphase
        MuJoCo's constraint islands (each disjoint group of constraints solved apart) and its
        bounding-volume midphase (the geom pairs of a body pair): both on by default in
        MuJoCo. The midphase is off here: the same contacts, so the same trajectory
        (measured: 70 s of the default climb bit-identical, the events of the 5 deg/s climb
        of ``tests/test_dynamics_statics.py`` the same), a step 2-5 % faster. Islands stay
        on: off, a step is 3-4 % faster too, but the solver's round-off changes, and that
        alone turns the 5 deg/s climb of the statics comparison into a stall at the first
        riser (measured; docs/dynamics.md, "Speed").
    refsafe
        MuJoCo's ``refsafe`` flag: True clamps every ``solref`` time constant to at least two
        time steps (above 1 ms that softens the 2 ms loop closures and the tension drops).
    contact_solref, limit_solref, connect_solref
        ``(timeconst, dampratio)`` of contacts, joint stops, track closure.
    connect_solimp
        Impedance of the track closures (MuJoCo ``solimp``); closer to 1 is stiffer (less
        stretch of the loop under tension).
    motor_kp, motor_kv, max_torque
        Sprocket servo gains [N m/rad, N m s/rad] and torque limit [N m].
    joint_damping, armature
        Small damping [N m s/rad] and armature [kg m^2] on the arm and link hinges.
    spawn_clearance
        Height of the lowest track point above the terrain at spawn [m].
    back_bend
        Largest back-bend of the track at a link hinge [rad] (bending against the wrap, as a
        nosing pressing into a span does); ``None``: free hinges.
    slope
        Tilt of gravity [rad]: the terrain behaves as if it rose at this angle in +X (the
        parked-on-a-slope test without re-meshing the terrain).
    visual_outlines
        Draw each body's outline (capsules without mass or contact, for MuJoCo's viewer) and
        the sprocket's mark. :func:`~xxbot.dynamics.simulate.simulate` steps the model without
        them (the same physics; their poses cost 3 % of a step, measured).
    nominal_length
        True: the chain's centreline is ``nominal_length + pi * thickness`` long (a belt of
        the nominal length on its inner face), closed at spawn by turning the rear swing arm
        (the tensioner) in. False: the chain just fits the design configuration (longer, by
        the polygon effect of the links on the wheels: less pretension).

    Raises
    ------
    InputError
        Naming the field: a number that is not finite or out of its range (gains, friction,
        torque limit, time step, tolerance positive; dampings, armature, clearance, lug height
        and back-bend >= 0; counts whole numbers; a ``solref`` either ``(timeconst > 0,
        dampratio > 0)`` or MuJoCo's direct ``(-stiffness, -damping)``), or an unknown name.
    """

    timestep: float = 0.02 / 18
    n_links: int = 42
    chain_segments: int = 4
    friction: float = 0.9
    sprocket_friction: float = 1.5
    cone: str = "elliptic"
    impratio: float = 1.0
    noslip_iterations: int = 5
    solver: str = "Newton"
    iterations: int = 50
    tolerance: float = 1e-8
    integrator: str = "implicitfast"
    jacobian: str = "dense"
    island: bool = True
    midphase: bool = False
    refsafe: bool = True
    contact_solref: tuple[float, float] = (0.005, 1.0)
    limit_solref: tuple[float, float] = (0.005, 1.0)
    connect_solref: tuple[float, float] = (0.002, 1.0)
    connect_solimp: tuple[float, float, float] = (0.9, 0.95, 0.001)
    motor_kp: float = 3000.0
    motor_kv: float = 300.0
    max_torque: float = 300.0
    joint_damping: float = 0.5
    armature: float = 0.01
    link_damping: float = 0.05
    spawn_clearance: float = 0.002
    sprocket_teeth: bool = True
    lug_height: float = 0.02
    nominal_length: bool = True
    slope: float = 0.0
    back_bend: float | None = None
    visual_outlines: bool = True

    def __post_init__(self) -> None:
        def number(v: Any) -> bool:
            return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)

        def pos(name: str) -> None:
            v = getattr(self, name)
            if not (number(v) and v > 0):
                raise InputError(name, f"must be a positive number, got {v!r}")

        def nonneg(name: str) -> None:
            v = getattr(self, name)
            if not (number(v) and v >= 0):
                raise InputError(name, f"must be a finite number >= 0, got {v!r}")

        def whole(name: str, lo: int, hi: float = math.inf) -> None:
            v = getattr(self, name)
            if not (number(v) and v == int(v) and lo <= v <= hi):
                top = "" if hi == math.inf else f" and <= {hi:g}"
                raise InputError(name, f"must be an integer >= {lo}{top}, got {v!r}")

        for n in ("timestep", "sprocket_friction", "friction", "motor_kp", "motor_kv",
                  "max_torque", "impratio", "tolerance"):
            pos(n)
        if self.timestep > 0.01:
            raise InputError("timestep", f"must be at most 0.01 s, got {self.timestep:g} s")
        if self.timestep < MIN_TIMESTEP:
            raise InputError("timestep", f"must be at least {MIN_TIMESTEP:g} s (a climb of "
                             f"90 s would take {90 / MIN_TIMESTEP:.0e} steps), got "
                             f"{self.timestep:g} s")
        whole("n_links", 8)
        whole("chain_segments", 1, self.n_links)
        whole("iterations", 1)
        whole("noslip_iterations", 0)
        for n in ("joint_damping", "armature", "link_damping", "spawn_clearance", "lug_height"):
            nonneg(n)
        if self.back_bend is not None and not (number(self.back_bend)
                                               and self.back_bend >= 0):
            raise InputError("back_bend", f"must be None or an angle >= 0 [rad], got "
                             f"{self.back_bend!r}")
        for n in ("contact_solref", "limit_solref", "connect_solref"):
            # MuJoCo's two forms: (timeconst > 0, dampratio > 0) or (-stiffness, -damping)
            ref = tuple(getattr(self, n))
            if not (len(ref) == 2 and all(number(v) for v in ref)
                    and ((ref[0] > 0 and ref[1] > 0) or (ref[0] < 0 and ref[1] <= 0))):
                raise InputError(n, "must be (timeconst > 0, dampratio > 0) or (-stiffness, "
                                 f"-damping), got {ref!r}")
        imp = tuple(self.connect_solimp)
        if not (len(imp) == 3 and all(number(v) for v in imp)
                and 0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] > 0):
            raise InputError("connect_solimp", "must be (dmin, dmax, width) with dmin and dmax "
                             f"in (0, 1) and width > 0, got {imp!r}")
        if self.cone not in ("pyramidal", "elliptic"):
            raise InputError("cone", f"must be 'pyramidal' or 'elliptic', got {self.cone!r}")
        if self.solver not in ("Newton", "CG", "PGS"):
            raise InputError("solver", f"must be Newton, CG or PGS, got {self.solver!r}")
        if self.jacobian not in ("dense", "sparse", "auto"):
            raise InputError("jacobian", f"must be dense, sparse or auto, got {self.jacobian!r}")
        if self.integrator not in ("implicitfast", "implicit", "Euler", "RK4"):
            raise InputError("integrator", f"unknown integrator {self.integrator!r}")
        if not (number(self.slope) and abs(self.slope) < math.pi / 2):
            raise InputError("slope", f"must be within +-90 deg, got {self.slope!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (for simulate.json)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass
class ModelInfo:
    """What the read-outs need to know about a generated model (names -> ids after compile)."""

    robot: Robot
    terrain: Terrain
    config: SimConfig
    layout: ChainLayout
    spawn_dofs: np.ndarray
    link_names: list[str]
    link_has_grouser: list[bool]
    terrain_geoms: list[str]
    wheel_geoms: dict[str, str]
    body_mass: dict[str, float]
    chain_roots: list[int] = field(default_factory=list)
    arm_offset: dict[str, float] = field(default_factory=dict)
    n_teeth: int = 0
    sprocket_rim_radius: float = 0.0


# ------------------------------------------------------------------------------ helpers
def _f(*v: float) -> str:
    return " ".join(f"{x:.9g}" for x in v)


def _xz(p: Any) -> str:
    return _f(float(p[0]), 0.0, float(p[1]))


def _polygon_inertia(poly: np.ndarray, mass: float, cog: np.ndarray) -> float:
    """Moment of inertia about Y through ``cog`` of a uniform plate with outline ``poly``
    (falls back to a 5 cm radius of gyration)."""
    floor = mass * 0.05**2
    if len(poly) < 3:
        return floor
    x, z = poly[:, 0], poly[:, 1]
    x1, z1 = np.roll(x, -1), np.roll(z, -1)
    cr = x * z1 - x1 * z
    a = 0.5 * cr.sum()
    if abs(a) < 1e-9:
        return floor
    cx = ((x + x1) * cr).sum() / (6 * a)
    cz = ((z + z1) * cr).sum() / (6 * a)
    ixx = ((z * z + z * z1 + z1 * z1) * cr).sum() / 12.0
    iyy = ((x * x + x * x1 + x1 * x1) * cr).sum() / 12.0
    j0 = abs(ixx + iyy) - abs(a) * (cx * cx + cz * cz)  # polar moment about centroid (area)
    j = mass * j0 / abs(a) + mass * ((cx - cog[0]) ** 2 + (cz - cog[1]) ** 2)
    return max(j, floor)


def _spring_range(robot: Robot, spring: str) -> tuple[float, float]:
    """Hinge range (relative angle of the spring's arm) between the bump stop and the top-out
    stop of ``spring`` (eq. 10: the preload holds the arm at ``max_length``)."""
    from scipy.optimize import brentq

    s = robot.spring(spring)
    arm = SPRING_ARM[spring]
    pivot = np.asarray(robot.body(arm).pivot)
    moving = np.asarray(s.anchor_b)  # body_b is the spring's arm in every case
    fixed = np.asarray(s.anchor_a)

    def length(phi: float) -> float:
        c, sn = math.cos(phi), math.sin(phi)
        v = moving - pivot
        p = pivot + np.array([c * v[0] - sn * v[1], sn * v[0] + c * v[1]])
        return float(np.hypot(*(p - fixed)))

    h = 1e-6
    grow = 1.0 if length(h) > length(-h) else -1.0
    lim = math.radians(120.0)

    def solve(target: float, direction: float) -> float:
        g = lambda u: length(direction * u) - target  # noqa: E731
        us = np.linspace(0.0, lim, 241)
        vals = [g(u) for u in us]
        for i in range(len(us) - 1):
            if vals[i] == 0.0:
                return direction * us[i]
            if vals[i] * vals[i + 1] < 0:
                return direction * brentq(g, us[i], us[i + 1], xtol=1e-12)
        return direction * lim

    top = solve(s.max_length, grow)
    bump = solve(s.min_length, -grow)
    return (min(top, bump), max(top, bump))


def joint_ranges(robot: Robot) -> dict[str, tuple[float, float]]:
    """``range`` [rad] of each arm's MJCF hinge, measured from the design pose (before the
    spawn offset of the tensioner), counter-clockwise positive (axis ``-Y``).

    * FSA, RSA (on SF) and BFR, BRF (on their bogie's other arm): between the spring's bump
      stop and its top-out stop (eq. 10), narrowed to the arm's hinge stop
      ``Body.rotation_range`` for FSA and RSA (their joint angle is their rotation relative to
      SF, the quantity ``rotation_range`` bounds; :func:`~xxbot.kinematics.forward.arm_rotations`);
    * BFF, BRR (the bogies, on SF): ``rotation_range``, or the +-45 deg safety range without one.

    The hinge stops of BFR and BRF are relative to SF, i.e. on the sum of two joint angles:
    :func:`hinge_stop_tendons`.
    """
    out: dict[str, tuple[float, float]] = {}
    for sp, arm in SPRING_ARM.items():
        out[arm] = _spring_range(robot, sp)
    for arm in ("BFF", "BRR"):
        out[arm] = (-BOGIE_ROCK_RANGE, BOGIE_ROCK_RANGE)
    for arm in ("FSA", "RSA", "BFF", "BRR"):
        rr = robot.body(arm).rotation_range
        if rr is None:
            continue
        lo, hi = out[arm] if arm in ("FSA", "RSA") else rr
        lo, hi = max(lo, rr[0]), min(hi, rr[1])
        if lo >= hi:
            raise InputError(f"bodies.{arm}.rotation_range_deg",
                             "leaves no motion inside the spring's stops")
        out[arm] = (lo, hi)
    return out


def hinge_stop_tendons(robot: Robot) -> dict[str, tuple[float, float]]:
    """Hinge stops of the nested arms (BFR on BFF, BRF on BRR) with a ``rotation_range``:
    ``{arm: (lo, hi)}`` [rad], the range of a fixed tendon ``stop_<arm>`` =
    ``hinge_<parent> + hinge_<arm>``, the arm's rotation relative to SF from its design pose."""
    return {arm: tuple(robot.body(arm).rotation_range)  # type: ignore[misc]
            for arm in ("BFR", "BRF") if robot.body(arm).rotation_range is not None}


def _close_with_tensioner(robot: Robot, kin: Kinematics, q: np.ndarray, chord: float, n: int,
                          half_t: float, radii: np.ndarray) -> tuple[float, ChainLayout]:
    """Angle [rad] to turn the rear swing arm (the tensioner, S2) from ``q`` so that ``n`` links
    of length ``chord`` close round the wheels, and that layout. If no angle in the spring's
    range closes the loop, the nearest end of the range is used (the layout's ``residual``
    says by how much it is open)."""
    lo, hi = joint_ranges(robot)["RSA"]
    k = BODY_DOF["RSA"]

    def lay(phi: float) -> ChainLayout:
        qq = q.copy()
        qq[k] += phi
        return chain_layout(kin.wheel_centers(qq), radii, n, half_t, chord=chord)

    a, b = lo + 1e-4, hi - 1e-4
    ra, rb = lay(a).residual, lay(b).residual
    if ra * rb > 0:
        phi = a if abs(ra) < abs(rb) else b
        return phi, lay(phi)
    for _ in range(50):
        m = 0.5 * (a + b)
        rm = lay(m).residual
        if rm * ra > 0:
            a, ra = m, rm
        else:
            b = m
        if b - a < 1e-7:
            break
    phi = 0.5 * (a + b)
    return phi, lay(phi)


def spawn_dofs(robot: Robot, terrain: Terrain, x_front: float | None = None,
               x_A: float | None = None) -> np.ndarray:
    """Design configuration placed on the terrain: A at ``x_A`` (or the robot's front at
    ``x_front``), pitch 0, height set later by the track layout."""
    q = robot.design_dofs.copy()
    if x_A is None:
        front = max(w.center[0] + w.radius for w in robot.wheels)
        x_A = (x_front if x_front is not None else 0.0) - front
    q[0] = x_A
    q[1] = 0.0
    return q


def _terrain_geoms(root: ET.Element, terrain: Terrain, friction: float, solref: str,
                   x_lo: float, x_hi: float) -> list[str]:
    p = np.asarray(terrain.polyline, float)
    z_base = float(p[:, 1].min()) - 0.3
    names: list[str] = []
    # one static body per terrain geom: MuJoCo's broad phase then bounds each tread and nosing
    # apart (one body for all of them overlaps every link; measured 2.5 % of a step)
    def wb_for(name: str) -> ET.Element:
        return ET.SubElement(root, "body", name=f"terrain_{name}")

    common = {"contype": "0", "conaffinity": str(BIT_LINK | BIT_GROUSER), "condim": "3",
              "priority": "1", "friction": _f(friction, 0.005, 0.0001), "solref": solref,
              "rgba": "0.6 0.6 0.55 1", "mass": "0"}
    half_w = 0.3
    rounded = {c.index: c for c in terrain.corners if c.radius > 0}
    pts = terrain.surface(9) if rounded else p
    n = len(pts)
    for i in range(n - 1):
        a, b = pts[i].copy(), pts[i + 1].copy()
        if i == 0:
            a[0] = min(a[0], x_lo)
        if i == n - 2:
            b[0] = max(b[0], x_hi)
        d = b - a
        L = float(np.hypot(*d))
        if L < 1e-9:
            continue
        name = f"ground{i}"
        if abs(d[1]) <= 1e-9 * max(1.0, L) and not rounded:
            hx, hz = 0.5 * d[0], 0.5 * (a[1] - z_base)
            ET.SubElement(wb_for(name), "geom", name=name, type="box", size=_f(hx, half_w, hz),
                          pos=_f(a[0] + hx, 0.0, z_base + hz), **common)
        elif abs(d[0]) <= 1e-9 * max(1.0, L) and not rounded:
            continue  # a riser: the side face of the neighbouring tread's box
        else:
            t = 0.05
            u = d / L
            nrm = np.array([-u[1], u[0]])
            c = 0.5 * (a + b) - 0.5 * t * nrm
            ang = math.atan2(u[1], u[0])
            ET.SubElement(wb_for(name), "geom", name=name, type="box",
                          size=_f(0.5 * L, half_w, 0.5 * t),
                          pos=_xz(c), axisangle=_f(0, -1, 0, ang), **common)
        names.append(name)
    for k, c in rounded.items():
        name = f"nosing{k}"
        ET.SubElement(wb_for(name), "geom", name=name, type="capsule", size=_f(c.radius, half_w),
                      pos=_xz(c.centre), axisangle=_f(1, 0, 0, math.pi / 2), **common)
        names.append(name)
    # Extra floor under the whole scene at the lowest level (catches a robot run off the end).
    return names


# ------------------------------------------------------------------------------ builder
def build_model(robot: Robot, terrain: Terrain, config: SimConfig | None = None,
                q0: np.ndarray | None = None) -> tuple[str, ModelInfo]:
    """Generate the MJCF of ``robot`` on ``terrain``.

    Parameters
    ----------
    robot, terrain
        The descriptions.
    config
        Numerical settings (default :class:`SimConfig`).
    q0
        Spawn DOFs (x_A used; the height is chosen so that the lowest track point is
        ``config.spawn_clearance`` above the terrain; the arms at their design angles).
        Default: the robot's front 0.15 m before the first step edge, or at X = 0.5 m.

    Returns
    -------
    xml, info
        The MJCF text and the :class:`ModelInfo` the read-outs use.
    """
    cfg = config or SimConfig()
    kin = Kinematics(robot)
    if q0 is None:
        edges = terrain.step_edges
        if len(edges):
            q0 = spawn_dofs(robot, terrain, x_front=float(edges[0][0]) - SPAWN_GAP)
        else:
            q0 = spawn_dofs(robot, terrain, x_A=float(terrain.polyline[0, 0]) + 0.5)
    q0 = np.asarray(q0, float).copy()
    check_links(robot, cfg)
    tr = robot.track
    half_t = 0.5 * tr.thickness
    # Track at the design pose relative to A, then lifted to clear the terrain.
    q_rel = q0.copy()
    q_rel[1] = 0.0
    centers = kin.wheel_centers(q_rel)
    radii = kin.wheel_radii
    rsa_offset = 0.0
    # Sprocket pitch: with teeth, the rim radius is set so that a whole number of links wraps
    # it exactly (one link per tooth); 42 links of the default track need 0.1 mm.
    rim = robot.wheel("W1").radius
    if cfg.sprocket_teeth:
        chord_t = ((tr.nominal_length + math.pi * tr.thickness) / cfg.n_links
                   if cfg.nominal_length else None)
        if chord_t is not None:
            r_c = rim + half_t
            n_t = max(3, int(round(math.pi / math.atan(chord_t / (2.0 * r_c)))))
            rim = chord_t / (2.0 * math.tan(math.pi / n_t)) - half_t
            if rim <= 0.5 * robot.wheel("W1").radius:
                raise InputError("track_links", "too few links for a toothed sprocket")
    radii = radii.copy()
    radii[0] = rim
    if cfg.nominal_length:
        chord = (tr.nominal_length + math.pi * tr.thickness) / cfg.n_links
        rsa_offset, layout0 = _close_with_tensioner(robot, kin, q_rel, chord, cfg.n_links,
                                                    half_t, radii)
        q0[BODY_DOF["RSA"]] += rsa_offset
        q_rel[BODY_DOF["RSA"]] += rsa_offset
        centers = kin.wheel_centers(q_rel)
    else:
        layout0 = chain_layout(centers, radii, cfg.n_links, half_t)
    pts = layout0.points
    pts0 = pts.copy()
    # grouser assignment and outward normals
    n = cfg.n_links
    has_g = []
    for i in range(n):
        s0, s1 = i * layout0.chord, (i + 1) * layout0.chord
        has_g.append(tr.grouser_height > 0
                     and math.floor(s1 / tr.grouser_pitch) > math.floor(s0 / tr.grouser_pitch))
    d = np.diff(pts, axis=0)
    u = d / np.hypot(d[:, 0], d[:, 1])[:, None]
    nrm = np.stack([-u[:, 1], u[:, 0]], axis=1)
    mids = 0.5 * (pts[:-1] + pts[1:])
    low = np.concatenate([pts[:, 1] - half_t,
                          (mids + nrm * (half_t + tr.grouser_height))[:, 1]])
    lowx = np.concatenate([pts[:, 0], mids[:, 0]])
    gap = low - terrain.height(lowx)
    dz = cfg.spawn_clearance - float(gap.min())
    q0[1] += dz
    pts = pts + np.array([0.0, dz])
    layout = ChainLayout(points=pts, chord=layout0.chord, closure_error=layout0.closure_error)

    solref_c = _f(*cfg.contact_solref)
    root = ET.Element("mujoco", model=f"xxbot_{robot.name}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    g = robot.gravity
    opt = ET.SubElement(root, "option", timestep=_f(cfg.timestep),
                        gravity=_f(-g * math.sin(cfg.slope), 0, -g * math.cos(cfg.slope)),
                        integrator=cfg.integrator, solver=cfg.solver,
                        iterations=str(cfg.iterations), tolerance=_f(cfg.tolerance),
                        cone=cfg.cone, impratio=_f(cfg.impratio),
                        noslip_iterations=str(int(cfg.noslip_iterations)),
                        jacobian=cfg.jacobian)
    onoff = lambda v: "enable" if v else "disable"  # noqa: E731
    ET.SubElement(opt, "flag", energy="disable", refsafe=onoff(cfg.refsafe),
                  island=onoff(cfg.island), midphase=onoff(cfg.midphase))
    ET.SubElement(root, "size", memory="64M")
    vis = ET.SubElement(root, "visual")
    ET.SubElement(vis, "global", offwidth="1280", offheight="720")
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", solref=solref_c)
    ET.SubElement(default, "joint", damping=_f(cfg.joint_damping), armature=_f(cfg.armature),
                  solreflimit=_f(*cfg.limit_solref))
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", pos="0.5 -3 3", dir="0 1 -1")
    x_lo = float(q0[0]) - 5.0
    x_hi = float(terrain.polyline[-1, 0]) + 5.0
    tgeoms = _terrain_geoms(world, terrain, cfg.friction, solref_c, x_lo, x_hi)

    # ---- robot bodies
    a0 = np.asarray(robot.wheel("W1").center)
    body_ref = {"SF": a0}
    for arm in ARM_PARENT:
        body_ref[arm] = np.asarray(robot.body(arm).pivot)
    masses = {b.name: b.mass for b in robot.bodies}
    masses["SF"] -= tr.mass + SPROCKET_MASS
    if masses["SF"] <= 0:
        raise InputError("bodies.SF.mass_kg", "must exceed the track mass plus the sprocket")
    elems: dict[str, ET.Element] = {}
    A_world = kin.point(q0, "A")
    sf = ET.SubElement(world, "body", name="SF", pos=_xz(A_world))
    ET.SubElement(sf, "joint", name="x", type="slide", axis="1 0 0", damping="0", armature="0")
    ET.SubElement(sf, "joint", name="z", type="slide", axis="0 0 1", damping="0", armature="0")
    ET.SubElement(sf, "joint", name="pitch", type="hinge", axis="0 -1 0", damping="0",
                  armature="0")
    elems["SF"] = sf
    ranges = joint_ranges(robot)
    order = ["SF", "FSA", "BFF", "BFR", "BRR", "BRF", "RSA"]
    for name in order:
        b = robot.body(name)
        if name != "SF":
            parent = ARM_PARENT[name]
            rel = body_ref[name] - body_ref[parent]
            off = rsa_offset if name == "RSA" else 0.0
            el = ET.SubElement(elems[parent], "body", name=name, pos=_xz(rel),
                               axisangle=_f(0, -1, 0, off))
            lo, hi = ranges[name]
            lo, hi = lo - off, hi - off  # the joint's zero is the spawn pose (RSA turned in)
            ET.SubElement(el, "joint", name=f"hinge_{name}", type="hinge", axis="0 -1 0",
                          range=_f(lo, hi))
            elems[name] = el
        el = elems[name]
        cog = np.asarray(b.cog) - body_ref[name]
        poly = np.asarray(b.outline, float).reshape(-1, 2)
        iyy = _polygon_inertia(poly, masses[name], np.asarray(b.cog))
        ET.SubElement(el, "inertial", pos=_xz(cog), mass=_f(masses[name]),
                      diaginertia=_f(iyy, iyy, iyy))
        if cfg.visual_outlines and len(poly) >= 3:  # visual outline (no contact, no mass)
            loc = poly - body_ref[name]
            for k in range(len(loc)):
                p1, p2 = loc[k], loc[(k + 1) % len(loc)]
                ET.SubElement(el, "geom", name=f"{name}_outline{k}", type="capsule",
                              fromto=_xz(p1) + " " + _xz(p2), size="0.004", mass="0",
                              group="2", rgba="0.3 0.3 0.8 0.5")
    # wheels
    wheel_geoms = {}
    n_teeth = 0
    for w in robot.wheels:
        wname = w.name
        if wname == "W1":
            spb = ET.SubElement(sf, "body", name="sprocket", pos="0 0 0")
            ET.SubElement(spb, "joint", name="sprocket", type="hinge", axis="0 1 0",
                          damping="0", armature=_f(cfg.armature))
            ET.SubElement(spb, "inertial", pos="0 0 0", mass=_f(SPROCKET_MASS),
                          diaginertia=_f(*(0.5 * SPROCKET_MASS * w.radius**2,) * 3))
            ET.SubElement(spb, "geom", name="W1", type="sphere", size=_f(rim), mass="0",
                          contype="0", conaffinity=str(BIT_LINK), condim="3", priority="2",
                          friction=_f(cfg.sprocket_friction, 0.005, 0.0001),
                          rgba="0.8 0.3 0.2 0.6")
            if cfg.visual_outlines:
                ET.SubElement(spb, "geom", name="W1_mark", type="capsule", size="0.005",
                              fromto=_f(0, 0, 0, w.radius * 0.9, 0, 0), mass="0", group="2")
            if cfg.sprocket_teeth:
                teeth = _tooth_angles(pts0, centers[0], rim, half_t)
                n_teeth = len(teeth)
                for k, phi in enumerate(teeth):
                    # the sprocket joint is clockwise-positive; tooth angle phi is CCW in X-Z
                    r_in, r_out = rim - cfg.lug_height - 0.004, rim - 0.001
                    cs, sn = math.cos(phi), math.sin(phi)
                    ET.SubElement(spb, "geom", name=f"W1_tooth{k}", type="capsule",
                                  fromto=_f(r_in * cs, 0, r_in * sn, r_out * cs, 0, r_out * sn),
                                  size=_f(LUG_RADIUS), mass="0", contype="0",
                                  conaffinity=str(BIT_LUG), condim="1", priority="2",
                                  rgba="0.8 0.3 0.2 1")
        else:
            body = w.body
            loc = np.asarray(w.center) - body_ref[body]
            ET.SubElement(elems[body], "geom", name=wname, type="sphere", size=_f(w.radius),
                          pos=_xz(loc), mass="0", contype="0", conaffinity=str(BIT_LINK),
                          condim="1", priority="2", rgba="0.2 0.2 0.2 0.6")
        wheel_geoms[wname] = wname
    # springs: sites + tendons
    tendon = ET.SubElement(root, "tendon")
    for s in robot.springs:
        for end, bname, p in (("a", s.body_a, s.anchor_a), ("b", s.body_b, s.anchor_b)):
            ET.SubElement(elems[bname], "site", name=f"{s.name}{end}", size="0.006",
                          pos=_xz(np.asarray(p) - body_ref[bname]))
        free_len = s.max_length + s.preload / s.stiffness
        sp = ET.SubElement(tendon, "spatial", name=s.name, stiffness=_f(s.stiffness),
                           springlength=_f(free_len), damping=_f(s.damping), width="0.006",
                           rgba="0.1 0.7 0.1 1")
        ET.SubElement(sp, "site", site=f"{s.name}a")
        ET.SubElement(sp, "site", site=f"{s.name}b")
    # hinge stops of the nested bogie arms: their rotation relative to SF is the sum of the
    # bogie's and their own joint angle (a fixed tendon with the stop as its range)
    for arm, (lo, hi) in hinge_stop_tendons(robot).items():
        ft = ET.SubElement(tendon, "fixed", name=f"stop_{arm}", range=_f(lo, hi),
                           solreflimit=_f(*cfg.limit_solref))
        for jn in (ARM_PARENT[arm], arm):
            ET.SubElement(ft, "joint", joint=f"hinge_{jn}", coef="1")

    # ---- track links
    link_mass = max(tr.mass, 1e-3) / n
    c = layout.chord
    seg = int(cfg.chain_segments)
    bounds = np.linspace(0, n, seg + 1).round().astype(int)
    roots = [int(k) for k in bounds[:-1]]
    link_names = [f"L{i}" for i in range(n)]
    ang = np.arctan2(u[:, 1], u[:, 0])
    grouser_r = min(0.004, 0.5 * tr.grouser_height) if tr.grouser_height > 0 else 0.0
    ilink = link_mass * c * c / 12.0
    for k in range(seg):
        parent = world
        prev_ang = 0.0
        for i in range(bounds[k], bounds[k + 1]):
            if i == bounds[k]:
                el = ET.SubElement(parent, "body", name=link_names[i], pos=_xz(pts[i]),
                                   axisangle=_f(0, -1, 0, ang[i]))
                ET.SubElement(el, "joint", name=f"{link_names[i]}_x", type="slide",
                              axis="1 0 0", damping="0", armature="0")
                ET.SubElement(el, "joint", name=f"{link_names[i]}_z", type="slide",
                              axis="0 0 1", damping="0", armature="0")
                ET.SubElement(el, "joint", name=f"{link_names[i]}_r", type="hinge",
                              axis="0 -1 0", damping="0", armature="0")
            else:
                el = ET.SubElement(parent, "body", name=link_names[i], pos=_f(c, 0, 0),
                                   axisangle=_f(0, -1, 0, ang[i] - prev_ang))
                jattr = {}
                if cfg.back_bend is not None:
                    b0 = math.remainder(ang[i] - prev_ang, 2 * math.pi)
                    jattr["range"] = _f(-math.pi / 2 - b0, max(cfg.back_bend - b0, 1e-6))
                ET.SubElement(el, "joint", name=f"{link_names[i]}_h", type="hinge",
                              axis="0 -1 0", damping=_f(cfg.link_damping), armature="0",
                              **jattr)
            ET.SubElement(el, "inertial", pos=_f(0.5 * c, 0, 0), mass=_f(link_mass),
                          diaginertia=_f(ilink, ilink, ilink))
            ET.SubElement(el, "geom", name=f"{link_names[i]}_g", type="capsule",
                          fromto=_f(0, 0, 0, c, 0, 0), size=_f(half_t), mass="0",
                          contype=str(BIT_LINK), conaffinity="0", condim="3",
                          friction=_f(cfg.friction, 0.005, 0.0001), rgba="0.1 0.1 0.1 1")
            if cfg.sprocket_teeth:
                ET.SubElement(el, "geom", name=f"{link_names[i]}_lug", type="capsule",
                              fromto=_f(0.5 * c, 0, -half_t, 0.5 * c, 0,
                                        -half_t - cfg.lug_height + LUG_RADIUS),
                              size=_f(LUG_RADIUS), mass="0", contype=str(BIT_LUG),
                              conaffinity="0", condim="1", rgba="0.3 0.3 0.3 1")
            if has_g[i]:
                h = tr.grouser_height
                shape = ({"type": "capsule", "size": _f(grouser_r),
                          "fromto": _f(0.5 * c, 0, half_t + grouser_r, 0.5 * c, 0,
                                       half_t + h - grouser_r)}
                         if h > 2 * grouser_r + 1e-4 else
                         {"type": "sphere", "size": _f(0.5 * h),
                          "pos": _f(0.5 * c, 0, half_t + 0.5 * h)})
                ET.SubElement(el, "geom", name=f"{link_names[i]}_c", **shape,
                              mass="0", contype=str(BIT_GROUSER),
                              conaffinity="0", condim="3",
                              friction=_f(cfg.friction, 0.005, 0.0001), rgba="0.1 0.1 0.1 1")
            parent = el
            prev_ang = ang[i]
    eq = ET.SubElement(root, "equality")
    for k in range(seg):
        last = bounds[k + 1] - 1
        nxt = bounds[(k + 1) % seg]
        ET.SubElement(eq, "connect", name=f"close{k}", body1=link_names[last],
                      body2=link_names[nxt], anchor=_f(c, 0, 0),
                      solref=_f(*cfg.connect_solref), solimp=_f(*cfg.connect_solimp))
    # motor
    act = ET.SubElement(root, "actuator")
    ET.SubElement(act, "intvelocity", name="motor", joint="sprocket", kp=_f(cfg.motor_kp),
                  kv=_f(cfg.motor_kv), forcerange=_f(-cfg.max_torque, cfg.max_torque),
                  actrange="-1e9 1e9")
    ET.indent(root)
    xml = ET.tostring(root, encoding="unicode")
    info = ModelInfo(robot=robot, terrain=terrain, config=cfg, layout=layout, spawn_dofs=q0,
                     link_names=link_names, link_has_grouser=has_g, terrain_geoms=tgeoms,
                     wheel_geoms=wheel_geoms, body_mass=masses, chain_roots=roots,
                     arm_offset={"RSA": rsa_offset}, n_teeth=n_teeth,
                     sprocket_rim_radius=rim)
    return xml, info


def compile_model(xml: str) -> Any:
    """Compile MJCF text with MuJoCo (imported lazily)."""
    import mujoco

    return mujoco.MjModel.from_xml_string(xml)


__all__ = ["SimConfig", "ModelInfo", "build_model", "compile_model", "spawn_dofs",
           "ARM_PIVOT_NAME", "WHEEL_NAMES"]
