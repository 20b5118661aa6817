"""The quasi-static climb: a sweep of equilibria from flat ground over the stairs (paper Section 4).

Station coordinate: ``s`` = X of the sprocket centre A (the DOF ``x_A``). It grows steadily while
the robot drives, also where the paper's coordinate (eq. 2: the X of the W3 centre) is held back
by a riser, so the equilibrium branch is continuous in ``s`` wherever the physics is.

Stations are ``s_k = s_0 + k * step`` with ``s_0`` on a 10 mm grid, so sweeps with 1, 2, 5 or
10 mm steps share their stations. Each station is solved by Newton warm-started from the previous
one (pose, active set, multipliers). The branch is followed continuously: when the solve from
the previous station fails or lands far away, the step is halved (down to step / 16) to follow the
branch as far as it goes, each sub-step warm-started from the last one reached (full Newton
steps, :func:`_follow`). If it ends (the front wheel stopped
by a riser, the robot pitching over a nosing, a wheel dropping off a tread), the sweep lands on
the branch the robot falls to (:func:`_land`: the nearest verified equilibrium below the old
branch in potential energy, among those found by Newton from the last pose and from the energy
minima reached from it) and records a snap-through on the first station after it (``jump``:
where it happened, the pitch change and the potential energy released, compared at the same
station; a landing that is not lower says so, :data:`NOT_LOWER`). Where no verified landing is
found the station is a failure that says so, not a snap-through. Nothing is skipped: every
station is reported, with its outcome. After a failed station the sweep follows the branch again
from the last verified one (a bounded continuation, :data:`RETRY_FAILED`), landing from there on
every :data:`RETRY_EVERY`-th failed station and trying the energy-minimisation restart now and
then. Where the robot tips on a verified branch, the sweep looks for the stable equilibrium it
falls to (:func:`_advance`). A station still failed is recovered, where it can be, from the
verified state one step of a regular flight back, moved a step on (the same state one step
further down or up the stairs), or by a cold start (:func:`_recover`); after the sweep, a failed
(or tipping) station just before a verified one is solved by following that one's branch back
(:func:`_fill_back`). Each such station is a verified equilibrium reached by a snap-through from
the last verified station, recorded and compared in energy as a landing. Off the grid, the
sweep adds two kinds of verified station where they fail the verdict while the stations around
them pass: a branch's last state before its snap-through (:func:`_branch_ends`) and a state
between two stations of one branch where the friction required, the subframe clearance or a
spring's distance to its bump stop crosses its limit (:func:`_refine_extremes`).
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from xxbot.description.robot import Robot
from xxbot.errors import InputError
from xxbot.statics.equilibrium import (
    ActiveSet,
    StationSolver,
    WarmStart,
    _safe_solve,
    build_equilibrium,
    get_solver,
    quick_cold_solve,
    quick_solve,
    solve_other_paths,
    solver_solve,
)
from xxbot.statics.heap import fewer_collections
from xxbot.statics.model import N_DOF, taut_topology
from xxbot.statics.result import (
    BETWEEN_BRANCHES,
    ClimbResult,
    ClimbSummary,
    Equilibrium,
    Jump,
    first_extreme,
    station_failure,
)

#: Smallest sub-step used to follow a branch to its end [m] (and at least
#: ``SUBSTEP_FRACTION`` of the sweep step).
MIN_SUBSTEP = 1e-4
SUBSTEP_FRACTION = 1 / 16


def _min_substep(step: float) -> float:
    """The smallest sub-step [m] with which a branch is followed, for a sweep step ``step``."""
    return max(MIN_SUBSTEP, abs(step) * SUBSTEP_FRACTION)

#: After a failed station the branch is followed again from the last verified one (a bounded
#: continuation) for this many failed stations, then on every RETRY_EVERY-th only, with a
#: landing (as where a branch ends) on every RETRY_EVERY-th and the energy-minimisation restart
#: on every (2 RETRY_EVERY)-th: a long failed stretch (stairs too steep) stays cheap.
RETRY_FAILED = 3
RETRY_EVERY = 6
#: Margin before the first / after the last terrain feature [m].
END_MARGIN = 0.05


def default_staircase(direction: str = "ascend"):
    """The paper's staircase: 140 mm rise, 250 mm run, 4 steps (Section 4)."""
    from xxbot.description.terrain import Terrain

    return Terrain.staircase(0.14, 0.25, 4, direction="up" if direction == "ascend" else "down")


def default_rear_first(direction: str) -> bool:
    """Whether a sweep in ``direction`` travels rear first when not told: front first up, rear
    first down, so that the robot faces up the stairs both ways (see :func:`climb`)."""
    return direction == "descend"


def sweep_range(robot: Robot, terrain) -> tuple[float, float]:
    """``(s_start, s_end)``: the whole robot on the flat before the first terrain feature, to
    the whole robot on the flat after the last one (``s_start`` on a 10 mm grid)."""
    v = np.asarray(terrain.polyline, dtype=float)
    dz = np.abs(np.diff(v[:, 1]))
    feat = np.nonzero(dz > 0)[0]
    if len(feat):
        x_lo, x_hi = float(v[feat[0], 0]), float(v[feat[-1] + 1, 0])
    else:
        x_lo = x_hi = float(v[0, 0] + 0.5 * (v[-1, 0] - v[0, 0]))
    xa = robot.wheel("W1").center[0]
    front = max(w.center[0] + w.radius for w in robot.wheels) - xa
    rear = xa - min(w.center[0] - w.radius for w in robot.wheels)
    s0 = math.floor((x_lo - front - END_MARGIN) / 0.01) * 0.01
    s1 = x_hi + rear + END_MARGIN
    return s0, s1


def _continuous(a: Equilibrium | WarmStart, b: Equilibrium, ds: float) -> bool:
    qa = a.q if isinstance(a, WarmStart) else a.q
    dq = np.abs(b.q - qa)
    ang = float(dq[2:].max())
    return ang <= max(0.02, 20.0 * abs(ds)) and float(dq[1]) <= max(0.01, 5.0 * abs(ds))


#: A sub-step's solution lying within this of the branch's secant extrapolation (the line
#: through its two last stations) is on the branch whatever its change (:func:`_on_secant`):
#: angles [rad], and z_A [m].
SECANT_ANGLE_TOL = 0.0125
SECANT_Z_TOL = 0.00625


def _on_secant(a: Equilibrium, b: Equilibrium | None, e: Equilibrium) -> bool:
    """Whether the verified solution ``e`` lies on the secant extrapolation of the branch
    through its two last stations ``b`` and ``a`` (:data:`SECANT_ANGLE_TOL`,
    :data:`SECANT_Z_TOL`): a steep stretch of the branch, where the angles change faster than
    :func:`_continuous` allows at the smallest sub-step, followed on.

    Measured 24 Dec on the default ascent: just past x_A = 0.807 m, where the front wheel W3
    lifts off the first step, an angle changes by 0.0201 rad over the 5 mm sweep's smallest
    sub-step (0.31 mm), 0.009 rad off the secant. The 1 mm sweep's smallest sub-step (0.125 mm)
    stays within 0.02 rad, so that sweep followed the branch on to 0.814 m, while the 5 mm
    sweep reported a snap-through at 0.8069 m: the two disagreed at 0.810 m. With the secant
    rule the 5 mm and the 1 mm ascents agree at all 403 common stations, the rear-first
    descents at 402 of 403 (403 with :func:`_follow`'s extra half sub-step). Tolerances
    from 0.0091 to 0.0175 rad give these numbers; 0.005 leaves 0.810 m, and 0.02 takes in a
    neighbouring branch of the 1 mm descent (383 of 403)."""
    if b is None or not b.audit.success or b.s == a.s:
        return False
    pred = a.q + (a.q - b.q) * ((e.s - a.s) / (a.s - b.s))
    d = np.abs(e.q - pred)
    return float(d[2:].max()) <= SECANT_ANGLE_TOL and float(d[1]) <= SECANT_Z_TOL


def _describe(before: Equilibrium, after: Equilibrium) -> tuple[str, tuple[float, float] | None]:
    a, b = set(before.active), set(after.active)
    gained = sorted(x for x in b - a if "@" in x and not x.startswith("traction"))
    lost = sorted(x for x in a - b if "@" in x and not x.startswith("traction"))
    ea = {e.corner for e in before.edges}
    eb = {e.corner for e in after.edges}
    parts = []
    if gained:
        parts.append("new contacts " + ", ".join(gained))
    if lost:
        parts.append("lost contacts " + ", ".join(lost))
    if eb - ea:
        parts.append("track now wraps terrain corner(s) " + ", ".join(map(str, sorted(eb - ea))))
    if ea - eb:
        parts.append("track left terrain corner(s) " + ", ".join(map(str, sorted(ea - eb))))
    dp = math.degrees(after.pitch - before.pitch)
    text = (f"equilibrium branch ended at s = {before.s:.4f} m; pitch {dp:+.2f} deg"
            + ("; " + "; ".join(parts) if parts else ""))
    point = None
    wheels = {w.name: w for w in after.wheels}
    for g in gained:
        w = wheels.get(g.split("@")[0])
        if w is not None and w.contact_point is not None:
            point = (float(w.contact_point[0]), float(w.contact_point[1]))
            break
    return text, point


def _extrapolated_energy(before: Equilibrium | None, end: Equilibrium, s: float) -> float:
    """The old branch's potential energy extrapolated from its last station ``end`` to ``s``
    along its slope dE/ds from ``before`` and ``end`` (the drive's work per unit advance) [J].
    Without ``before`` the slope is taken as zero."""
    slope = 0.0
    if before is not None and before.audit.success and before.s != end.s:
        slope = (end.energy - before.energy) / (end.s - before.s)
    return float(end.energy + slope * (s - end.s))


def _energy_released(before: Equilibrium | None, end: Equilibrium, after: Equilibrium) -> float:
    """Potential energy released by a snap-through, compared at the same station: the old
    branch's energy extrapolated from its last station ``end`` to ``after.s`` along the branch
    (:func:`_extrapolated_energy`), minus the new branch's energy at ``after.s`` [J]. Not a
    number when ``after`` is not a verified equilibrium (its energy is that of an iterate).
    ``after`` may be the new branch followed back towards ``end.s`` (:func:`_compared`)."""
    if not after.audit.success:
        return math.nan
    return _extrapolated_energy(before, end, after.s) - float(after.energy)


def _predicted(a_eq: Equilibrium, b_eq: Equilibrium | None, t: float) -> WarmStart:
    """Warm start at ``t`` on the branch of ``a_eq``: its active set and multipliers, and the
    secant predictor ``q_a + (q_a - q_b) (t - s_a) / (s_a - s_b)`` through the branch's
    previous station ``b_eq`` (the pose of ``a_eq`` without one)."""
    w = a_eq.extras["warm"]
    if b_eq is None or not b_eq.audit.success or b_eq.s == a_eq.s:
        return w
    q = a_eq.q + (a_eq.q - b_eq.q) * ((t - a_eq.s) / (a_eq.s - b_eq.s))
    return WarmStart(q, w.active, dict(w.lam))


def _on_branch(a_eq: Equilibrium, b_eq: Equilibrium | None, e: Equilibrium | None,
               t: float) -> bool:
    """Whether ``e`` (at ``t``; None: no solution) is verified and on the branch of ``a_eq``
    (continuous with it, or on its secant through ``b_eq``)."""
    return e is not None and e.audit.success and (
        _continuous(a_eq, e, t - a_eq.s) or _on_secant(a_eq, b_eq, e))


def _follow(solver: StationSolver, a_eq: Equilibrium, b_eq: Equilibrium | None, s: float,
            min_substep: float, budget: int, seen: list[Equilibrium] | None = None):
    """Follow the branch of ``a_eq`` towards ``s`` with sub-steps, doubled after each
    verified solve continuous with the branch (:func:`_continuous`, or on its secant:
    :func:`_on_secant`) and halved after each other one (down to ``min_substep``, and to half
    of it after a verified solution off the branch there: the 5 mm sweep's smallest sub-step
    is then 0.16 mm, near the 1 mm sweep's 0.125 mm; measured 24 Dec, that makes the 5 mm
    rear-first descent agree with the 1 mm one at 0.765 m, 403 of 403 stations); each
    sub-step tried with full Newton steps from the last station reached
    (:func:`~xxbot.statics.equilibrium.quick_solve`: from its pose moved to ``x_A = t``, then
    from its own pose); without a station before it (no secant), with the whole solve (damped
    and smoothed iterations too) from the last station once; at most ``budget`` solves. Verified
    solutions that are not continuous with the branch (another branch, seen on the way: a
    landing where this one ends) are appended to ``seen``.

    Where a branch ends, its sub-steps fail from both starts: the full-step try costs about a
    third of the whole solve's failure. Measured 24 Dec (against the whole solve from both
    starts): the same stations (within 1e-6) on the paper's staircase, both ways, 5 and 1 mm,
    with 4 % (ascent) and 13 % (rear-first descent) fewer residual evaluations; on the 5 mm
    descent one branch is followed a sub-step further (to 0.7481 m, from 0.7480 m). On 120 x
    300 and 170 x 260 mm (ascents, 5 and 1 mm) the same stations, on 170 x 260 and 190 x
    240 mm (descents) other landings at 7 and 10 stations, with the same agreement between the
    5 and 1 mm sweeps as before (397 of 409 and 375 of 397). Where there is no secant (a
    landing's branch followed back or on, from one station), the full-step try would only
    repeat the whole solve's first part: the whole solve alone is run there (the ascent's
    evaluations 32249 -> 31504; the 170 x 260 mm descent's 5 and 1 mm sweeps then agree at 401
    of 409 stations).

    The try from the secant predictor was the whole solve until 24 Dec (session 19). Where a
    branch ends its damped and smoothed iterations fail too, and the follows that end at a
    branch end took 41 % of the 5 mm ascent's residual evaluations (54 % of the descent's).
    With full steps only: ``xxbot climb`` and ``--descend`` write the same files, byte for
    byte, the 1 mm sweeps give the same stations (within 1e-6), the evaluations fall from
    29128 to 26047 (ascent) and from 39555 to 32171 (descent); on other flights the 5 and 1 mm
    sweeps agree as well as before or better (170 x 260 mm ascent 351 -> 397 of 409 stations,
    180 x 200 mm x 3 ascent 273 -> 297 of 333; docs/climb.md).

    Until 24 Dec (session 22) a sub-step whose try failed was tried once more with full steps
    from the secant predictor (:func:`_predicted`). In eight 3-step grid climbs that second
    try was run 688 times and reached the branch 9 times. Without it (and with a landing's
    SLSQP minima and cold start polished by full Newton steps only, :func:`_land`): the paper's
    staircase both ways the same stations (within 4e-9 in every column of ``climb.csv``), 19 %
    (ascent) and 15 % (descent) fewer residual evaluations; the 5 and 1 mm sweeps of six more
    flights agreeing as well as before or better but at one station of one (120 x 300 mm), and
    of 18 grid flights better on 10, worse on 6, 5958 -> 6076 stations in all (docs/climb.md,
    "On 24 Dec, session 22").

    Returns
    -------
    (Equilibrium | None, Equilibrium, Equilibrium | None)
        The verified equilibrium at ``s`` on the branch (None if not reached), the last station
        reached on the branch and the one before it."""
    h = (s - a_eq.s) / 2
    while budget > 0:
        budget -= 1
        t = a_eq.s + h
        if (h > 0 and t >= s) or (h < 0 and t <= s):
            t = s
        if b_eq is None or not b_eq.audit.success or b_eq.s == a_eq.s:
            # no secant: the whole solve from the last station, once
            e = solver_solve(solver, t, a_eq.extras["warm"], allow_fallback=False)
            good = _on_branch(a_eq, b_eq, e, t)
            verified = e.audit.success
        else:
            e = quick_solve(solver, t, a_eq.extras["warm"])
            good = _on_branch(a_eq, b_eq, e, t)
            verified = e is not None and e.audit.success
        if not good and seen is not None and e is not None and e.audit.success:
            seen.append(e)
        if good:
            if t == s:
                return e, a_eq, b_eq
            a_eq, b_eq = e, a_eq
            h *= 2
            continue
        h /= 2
        # a verified solution off the branch at the smallest sub-step: once more at half of it
        # before the branch is taken to end there
        floor = min_substep / 2 if verified else min_substep
        if abs(h) < floor * (1.0 - 1e-9):
            break
    return None, a_eq, b_eq


#: Energy [J] by which a landing must lie below the old branch (at the same station) to count
#: as lower: the round-off of the potential energy, not a physical margin.
ENERGY_TOL = 1e-9
#: Solves spent following a landing's branch back towards the end of the old one, so that the
#: energies are compared where both branches exist (:func:`_compared`).
BACK_SOLVES = 8
#: Rigid pitch perturbations [rad] of the ended branch's last pose from which the energy is
#: also minimised when no lower landing was found otherwise (the robot may fall either way).
LANDING_PITCH_KICKS = (math.radians(-3.0), math.radians(3.0))
#: The most iterations of a full-step Newton run inside a landing (:func:`_land`; elsewhere
#: 50). A run that wanders for more than 20 iterations before it converges lands on an
#: equilibrium far from the fall. Measured 25 Dec (session 24) against 50: the paper's
#: staircase the same both ways at 5 mm (every DOF within 3.4e-12); the 5 and 1 mm sweeps of
#: ``tools/step_agreement.py``'s eight flights agree at 2985 stations instead of 3026 and
#: those of 18 grid flights at 6080 instead of 6076, with 12 % and 19 % fewer residual
#: evaluations; 35 grid staircases (rises 100-190 mm by 15, runs 200-340 mm by 35) the same
#: verdicts, 20 of them the same rows, the others a snap-through more or fewer, 16 % fewer
#: evaluations and 13 % less CPU time. The flight that loses (180 x 200 mm x 3, 331 -> 281
#: stations) now finds a lower landing at 0.758 m (5.3 J below the old branch, where 50
#: iterations found only one 11 J above) and its two sweeps part at 0.805 m. At 12 the
#: paper's ascent agrees at 400 of 403 stations.
LANDING_FULL_STEPS = 20
#: The most iterations of each damped run (and of each level of its smoothing continuation) of
#: a landing's first candidate, the whole solve from the last pose (:func:`_land`; 25
#: elsewhere, and here until 25 Dec, session 25). Judged against 25 on
#: ``tools/step_agreement.py``'s eight flights, 18 grid flights and eight more (with
#: ``equilibrium.STALL_ITERATIONS`` at 1): the same agreement at every flight (3001, 6121 and
#: 2808 stations), 2.0-2.2 % fewer residual evaluations; the paper's ascent gives
#: byte-identical files, its descent every value within 2e-11; the verdicts of 35 grid
#: staircases at 5 and 1 mm are the same. At 12 the same stations as 25, bit for bit, on eight
#: grid climbs (-0.7 %); 5 since the line-search changes of the same session
#: (``equilibrium.SMOOTH_STALL_DECREASE``: together one station more on two of the three sets).
#: Every damped run of a landing at 8, or every damped run of a follow (towards a branch's end
#: or back for the energy comparison), changes the energy the paper's ascent releases at 1.185
#: and 1.435 m (0.907 -> 0.739 J; "On 25 Dec, session 24" in docs/climb.md).
NEAR_DAMPED_STEPS = 5
#: Said in ``Jump.where`` when no verified landing below the old branch was found.
NOT_LOWER = "no lower-energy equilibrium found"
#: Said in the station's message when no verified landing was found at all.
NOT_VERIFIED = "no verified equilibrium found to land on"


def _not_lower(released: float, s_cmp: float) -> str:
    """Why a landing ``released`` J below the old branch (negative: above it) at ``s_cmp``
    is not a fall to a lower state."""
    return (f"the landing is {-released:.3g} J above the old branch at s = {s_cmp:.4f} m, "
            "not a fall to a lower state")


def _landing_note(how: str, released: float, s_cmp: float) -> str:
    """A snap-through's note: ``how`` the landing was found, and :data:`NOT_LOWER` with
    :func:`_not_lower` when it is not lower."""
    if released > ENERGY_TOL:
        return how
    return f"{how}; {NOT_LOWER}: " + _not_lower(released, s_cmp)


def _compared(solver: StationSolver, before: Equilibrium | None, end: Equilibrium,
              after: Equilibrium, step: float) -> tuple[float, float]:
    """Energy released from the old branch (last station ``end``, the one before it
    ``before``) to the new one (``after``), at the station nearest to ``end.s`` that the new
    branch reaches when followed back from ``after`` (:data:`BACK_SOLVES` solves): there the old
    branch's energy is extrapolated over the shortest distance (none when the new branch reaches
    ``end.s``). Returns ``(energy released [J], station compared at [m])``."""
    if not after.audit.success:
        return math.nan, after.s
    at, reached, _ = _follow(solver, after, None, end.s, _min_substep(step),
                             BACK_SOLVES)
    back = at if at is not None else reached
    return _energy_released(before, end, back), back.s


def _minimum_from(solver: StationSolver, q: np.ndarray, s: float,
                  lam: dict | None) -> Equilibrium | None:
    """Full Newton steps (the rounds of :meth:`~xxbot.statics.equilibrium.StationSolver.solve`
    with ``quick``) restarted from the energy minimum that SLSQP reaches from ``q`` at ``s``
    (``lam``: the multipliers to start Newton with, None for the solver's defaults); None when
    SLSQP or Newton fails. Until 24 Dec (session 22) the whole solve (damped and smoothed
    iterations after a failed full-step run): in eight 3-step grid climbs those iterations ran
    342 times and converged 54 times, 7 % of the climbs' residual evaluations (docs/climb.md,
    "On 24 Dec, session 22")."""
    q0 = q.copy()
    q0[0] = s
    qf = solver.fallback(q0, s)
    if qf is None:
        return None
    act = solver.start_set(qf)
    with np.errstate(over="ignore", invalid="ignore"):
        # a diverging iterate is rejected by _safe_solve; its overflow is not news
        x, act2, ev, ok, it, msg = _safe_solve(solver, qf, act, s,
                                               None if lam is None else dict(lam), quick=True)
    if not ok:
        return None
    return build_equilibrium(solver, s, x, act2, ev, ok, it, msg, "fallback")


#: The overdamped fall of :func:`_relaxed`: the first viscous coefficient (over the weight, per
#: m or rad), the factor it is multiplied by after a step that did not converge and divided
#: by after one that did, the largest and the smallest coefficient, the number of steps.
RELAX_START = 1.0
RELAX_FACTOR = (4.0, 2.0)
RELAX_RANGE = (1e-4, 1e4)
RELAX_STEPS = 200
#: The fall is given up after this many steps that did not converge (a fall that needs the
#: track to change its path through a wheel, which a step cannot do, stalls there).
RELAX_FAILURES = 8
#: The most iterations of a damped Newton run (and of each level of its smoothing
#: continuation) in a step of the fall (25 elsewhere): a step that does not converge is
#: tried again shorter (``RELAX_FACTOR``). Measured 25 Dec (session 24), 8 against 25: the 5
#: and 1 mm sweeps of ``tools/step_agreement.py``'s eight flights and of 18 grid flights agree
#: at the same stations (3002 and 6089), with 5.7 % and 5.2 % fewer residual evaluations
#: (inside the fall's steps 98 damped runs had converged and 374 failed, 22885 evaluations).
RELAX_DAMPED_STEPS = 8
#: A relaxed step whose viscous force (its coefficient times its length, over the weight) is
#: below this, and below half the previous step's (the robot slows down: not the slow start of
#: a fall from where a branch ends, whose force stays small while the robot gathers pace),
#: ends near rest: the plain equilibrium is solved for from there.
RELAX_REST = 1e-3


def _relaxed(solver: StationSolver, end: Equilibrium, s: float) -> Equilibrium | None:
    """Where the robot comes to rest falling from the last pose ``end`` of an ended branch at
    ``s``: the overdamped motion ``c dq/dt = F(q)`` under the station's own forces (the
    generalised forces of the station equations, the traction included: not an energy
    descent), in implicit steps (pseudo-transient continuation). Each step solves the station
    equations with the viscous force ``-c W (q - q_k)`` on z_A and the angles
    (:meth:`~xxbot.statics.equilibrium.StationSolver.solve` with ``pull``), the active set and
    the track's path free, from the last step's pose, active set and multipliers (its damped
    runs at most :data:`RELAX_DAMPED_STEPS` iterations). ``c`` starts at
    :data:`RELAX_START`, is divided by ``RELAX_FACTOR[1]`` after each converged step (the
    steps grow as the robot gathers pace) and multiplied by ``RELAX_FACTOR[0]`` after one that
    did not converge; near rest (:data:`RELAX_REST`), and from the pose before a step that did
    not converge, the plain equilibrium is solved for from the step's pose (full Newton steps,
    :func:`~xxbot.statics.equilibrium.quick_solve`) and returned when it is verified.

    Unlike SLSQP's energy minimum (:func:`_minimum_from`), which descends the energy of a
    problem whose minima are not the station's equilibria on the stairs and whose path ends
    where round-off takes it, the fall follows the station's own forces with short steps:
    measured 24 Dec at the 1 mm rear-first descent's branch end (0.9880 m) it lands on the
    same equilibrium with one BLAS thread and with two, where the energy minima land on
    two different ones (docs/climb.md). None when no verified rest is reached."""
    warm = end.extras["warm"]
    q = warm.q.copy()
    q[0] = s
    act = solver.start_set(q, warm.active)
    lam = dict(warm.lam)
    c = RELAX_START
    c_min, c_max = RELAX_RANGE
    grow, shrink = RELAX_FACTOR
    force_prev = math.inf
    failures = 0
    rested: set[bytes] = set()  # the poses the plain equilibrium was solved for from

    def at_rest() -> Equilibrium | None:
        # full Newton steps (quick_solve): measured 24 Dec on the default staircase (both
        # ways, 5 and 1 mm), every rest that verified converged with them in every round;
        # the damped and smoothed iterations only made the failures dearer
        rested.add(q.tobytes())
        with np.errstate(over="ignore", invalid="ignore"):
            e = quick_solve(solver, s, WarmStart(q.copy(), act.copy(), dict(lam)))
        return e if e is not None and e.audit.success else None

    for _ in range(RELAX_STEPS):
        try:
            with (np.errstate(over="ignore", invalid="ignore"),
                  solver.iterations_at_most(damped=RELAX_DAMPED_STEPS)):
                x, act2, _, ok, _, _ = solver.solve(q, act, s, lam, pull=(c * solver.W, q))
        except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
            ok = False
        if not ok or not np.isfinite(x).all():
            # a step that does not converge may stand at a change of the track's path, which
            # the plain solve's rounds can make: solved for once from each such pose
            if q.tobytes() not in rested:
                e = at_rest()
                if e is not None:
                    return e
            c *= grow
            failures += 1
            if c > c_max or failures >= RELAX_FAILURES:
                return None
            continue
        q_new = x[:N_DOF].copy()
        step = float(np.abs(q_new - q).max())
        lam = solver.multipliers(x, act2)
        act = solver.start_set(q_new, act2)
        q = q_new
        force = c * step
        if c <= RELAX_REST or (force < RELAX_REST and force < 0.5 * force_prev):
            e = at_rest()
            if e is not None:
                return e
        force_prev = force
        c = max(c / shrink, c_min)
    return None


#: A branch that ends with a stability margin below this [m] ends where the robot is about to
#: tip: its landing is also looked for where the robot comes to rest tipping over its support
#: (:func:`_tip_candidates`).
TIP_NEAR = 0.01
#: Largest rigid rotation [rad] of the robot about the support it tips over that
#: :func:`_tip_pose` searches for the next contact, and the step of the search (then bisected).
TIP_MAX_ROTATION = math.radians(40.0)
TIP_ROTATION_STEP = math.radians(0.5)
#: A wheel nearer the terrain than this [m] at the start of the rotation is already touching it
#: (it rolls on the support, its gap is not a new contact).
TIP_TOUCHING = 1e-3


def _about_to_tip(e: Equilibrium) -> bool:
    """Whether the robot at ``e`` is about to tip (stability margin below :data:`TIP_NEAR`;
    False where ``e`` carries no stability, as a stand-in station of a test does)."""
    st = getattr(e, "stability", None)
    return st is not None and st.margin < TIP_NEAR


def _rotated(q: np.ndarray, point: np.ndarray, phi: float) -> np.ndarray:
    """The pose ``q`` rotated rigidly by ``phi`` [rad] (counter-clockwise: nose up) about
    ``point``: the sprocket centre A turned about it and every body angle ``theta1..theta7``
    increased by ``phi`` (the DOFs' angles are absolute), so the suspension is unchanged."""
    q = np.array(q, dtype=float)
    c, sn = math.cos(phi), math.sin(phi)
    a = q[:2] - point
    q[:2] = point + np.array([c * a[0] - sn * a[1], sn * a[0] + c * a[1]])
    q[2:] += phi
    return q


def _tip_pose(solver: StationSolver, eq: Equilibrium, direction: str
              ) -> tuple[np.ndarray, float] | None:
    """Where the robot tipping over a support comes to rest against the terrain: the pose of
    ``eq`` rotated rigidly about its front support (``direction`` "forward": nose down) or its
    rear one ("backward": nose up) until another part of it touches the terrain: a wheel that
    did not touch it comes onto a terrain chain (gap 0), the track's taut path wraps a step edge
    it did not wrap, or the subframe's outline meets the terrain. The track is held on the
    support as the robot falls (the fall is fast, the drive does not turn): the sprocket centre
    moves with the rotation, so the pose is at another station ``x_A``. Searched in steps of
    :data:`TIP_ROTATION_STEP` up to :data:`TIP_MAX_ROTATION`, then bisected to 1e-7 rad.

    Returns
    -------
    (np.ndarray, float) | None
        The pose at the first contact and the rotation [rad]; None when the robot touches
        nothing within :data:`TIP_MAX_ROTATION` (or the support is not known)."""
    from xxbot.statics.equilibrium import body_clearance

    st = eq.stability
    point = st.front_support if direction == "forward" else st.rear_support
    if point is None:
        return None
    point = np.asarray(point, dtype=float)
    sign = -1.0 if direction == "forward" else 1.0
    m = solver.model

    def state(q: np.ndarray):
        fr = m.frame(q)
        gap = np.min(m.chain_gaps(fr)[0], axis=1)
        wrapped = {i for k, i in taut_topology(fr.wheel_pos, m.radii, m.corners,
                                                pinches=False)[0] if k == "E"}
        return fr, gap, wrapped

    _, gap0, wrapped0 = state(eq.q)
    free = gap0 > TIP_TOUCHING

    def touches(phi: float) -> bool:
        fr, gap, wrapped = state(_rotated(eq.q, point, phi))
        return bool((gap[free] < 0).any() or (wrapped - wrapped0)
                    or body_clearance(m, fr) < 0)

    lo = 0.0
    for k in range(1, int(round(TIP_MAX_ROTATION / TIP_ROTATION_STEP)) + 1):
        hi = sign * k * TIP_ROTATION_STEP
        if touches(hi):
            while abs(hi - lo) > 1e-7:
                mid = 0.5 * (lo + hi)
                if touches(mid):
                    hi = mid
                else:
                    lo = mid
            return _rotated(eq.q, point, hi), hi
        lo = hi
    return None


def _tip_candidates(solver: StationSolver, end: Equilibrium, s: float, step: float,
                    ahead: list[Equilibrium] | None = None):
    """Landings at ``s`` from the pose the robot reaches tipping over its support
    (:func:`_tip_pose`, the direction it tips in first, then the other): Newton at the
    station of that pose, followed from there to ``s`` (:func:`_follow`), Newton at ``s`` from
    that pose moved to ``x_A = s``, and the energy minimum reached from it at ``s``. A verified
    equilibrium at the pose's station that does not reach ``s`` (the robot falls beyond ``s``)
    is appended to ``ahead``. Yields candidates (None where a solve gives nothing)."""
    st = end.stability
    first = st.tipping_direction
    min_substep = _min_substep(step)
    for direction in (first, "backward" if first == "forward" else "forward"):
        got = _tip_pose(solver, end, direction)
        if got is None:
            continue
        q, _ = got
        x = float(q[0])
        with np.errstate(over="ignore", invalid="ignore"):
            e = solver_solve(solver, x, q, allow_fallback=False)
        if e.audit.success:
            if abs(x - s) < 1e-12:
                yield e
            else:
                at, _, _ = _follow(solver, e, None, s, min_substep, 2 * BACK_SOLVES)
                if at is not None:
                    yield at
                elif ahead is not None and (x - s) * (s - end.s) > 0:
                    ahead.append(e)
        with np.errstate(over="ignore", invalid="ignore"):
            yield solver_solve(solver, s, q, allow_fallback=False)
        yield _minimum_from(solver, q, s, None)


def _land(solver: StationSolver, end: Equilibrium, before: Equilibrium | None,
          s: float, step: float, seen: list[Equilibrium] | tuple = (), *, fall: bool = False,
          ahead: list[Equilibrium] | None = None) -> tuple[Equilibrium, str, float, float]:
    """The equilibrium the robot falls to at ``s`` when the branch of ``end`` has ended.

    Candidates, tried in this order until a verified one below the old branch with an ``ok``
    outcome is found:

    1. Newton from the last pose ``end`` with its multipliers (the nearest equilibrium; its
       damped runs at most :data:`NEAR_DAMPED_STEPS` iterations), and
       full Newton steps from the branch's secant predictor (:func:`_predicted`,
       :func:`~xxbot.statics.equilibrium.quick_solve`; until 24 Dec, session 19, the whole
       solve: the same landings on the paper's staircase both ways at 5 and 1 mm, 4-5 % fewer
       residual evaluations, and the 190 x 220 mm x 3 ascent's 5 and 1 mm sweeps agreeing at
       338 of 341 stations instead of 289): a verified one continuous with ``end`` means the
       branch goes on (taken at once, no snap-through);
    2. the verified solutions off the branch that following it met (``seen``, nearest to
       ``end.s`` first, at most two), followed on to ``s``;
    2a. where the robot tips (``fall``) or was about to (the old branch's stability margin
       below :data:`TIP_NEAR`): the pose it reaches rotating rigidly about the support it tips
       over until it touches the terrain again (:func:`_tip_candidates`; a verified
       equilibrium found there beyond ``s`` is appended to ``ahead``);
    3. the other track paths from the last pose
       (:func:`~xxbot.statics.equilibrium.solve_other_paths`: wheels near the terrain put in or
       out of the loop);
    3a. where the robot comes to rest falling from the last pose under the station's own
       forces (:func:`_relaxed`, an overdamped fall: a landing that round-off does not move,
       where SLSQP's minima below are decided by it);
    4. full Newton steps from the energy minimum SLSQP reaches from the last pose (with the
       solver's starting multipliers, then with the last pose's), and from the last pose
       pitched by :data:`LANDING_PITCH_KICKS` (:func:`_minimum_from`);
    5. a cold start at ``s`` (the energy minimum from the design pose lowered onto the nearest
       terrain, full Newton steps only: :func:`~xxbot.statics.equilibrium.quick_cold_solve`;
       the whole solve until 24 Dec, session 22, and also from the pose lowered straight down
       until 25 Dec, session 26).

    A snap-through falls to a lower state: among the verified candidates whose potential
    energy is below the old branch's at the same station (:func:`_compared`) the first one with
    an ``ok`` outcome (stable, clear, springs free) is taken, else the nearest to the last pose.
    Without one, the nearest verified candidate is taken and the note says that none was lower
    (:data:`NOT_LOWER`; the candidates counted there are the solutions examined, verified or
    not: a quick try that did not converge gives none); without any verified candidate,
    Newton's attempt from the last pose is returned and the note says so
    (:data:`NOT_VERIFIED`): the sweep then reports a failed station, not a snap-through.

    ``fall=True``: ``end`` is a verified equilibrium at ``s`` in which the robot tips (a
    stability margin below zero: the stable branch ended before ``s``); candidates 1 and those
    continuous with ``end`` are not landings (they are ``end`` itself).

    Every full-step Newton run of the landing (its candidates, their follows and the energy
    comparisons) stops after at most :data:`LANDING_FULL_STEPS` iterations (50 elsewhere;
    until 25 Dec, session 24, here too).

    Returns
    -------
    (Equilibrium, str, float, float)
        The landing, a note for the snap-through's description ("" when it is lower), the
        energy released [J] and the station the energies were compared at [m].
    """
    with solver.iterations_at_most(full=LANDING_FULL_STEPS):
        return _search_landing(solver, end, before, s, step, seen, fall=fall, ahead=ahead)


def _search_landing(solver: StationSolver, end: Equilibrium, before: Equilibrium | None,
                    s: float, step: float, seen: list[Equilibrium] | tuple = (), *,
                    fall: bool = False, ahead: list[Equilibrium] | None = None
                    ) -> tuple[Equilibrium, str, float, float]:
    """:func:`_land`'s search through its candidates (under its limit of full steps)."""
    warm = end.extras["warm"]
    min_substep = _min_substep(step)

    def distance(e: Equilibrium) -> float:
        return float(np.abs(e.q[1:] - end.q[1:]).max())

    released: dict[int, tuple[float, float]] = {}

    def lower(e: Equilibrium) -> bool:
        if not e.audit.success:
            return False
        if id(e) not in released:
            released[id(e)] = _compared(solver, before, end, e, step)
        return released[id(e)][0] > ENERGY_TOL

    q0 = warm.q.copy()
    q0[0] = s
    if fall:
        near = end
    else:
        with solver.iterations_at_most(damped=NEAR_DAMPED_STEPS):
            near = solver_solve(solver, s, WarmStart(q0, warm.active, dict(warm.lam)),
                                allow_fallback=False)

    def candidates():
        if not fall:
            yield near
            if before is not None and before.audit.success and before.s != end.s:
                yield quick_solve(solver, s, _predicted(end, before, s))
        for e in sorted(seen, key=lambda e: abs(e.s - end.s))[:2]:
            if e.s == s:
                yield e
            else:
                at, _, _ = _follow(solver, e, None, s, min_substep, BACK_SOLVES)
                if at is not None:
                    yield at
        if fall or _about_to_tip(end):
            yield from _tip_candidates(solver, end, s, step, ahead)
        yield solve_other_paths(solver, s, warm)
        yield _relaxed(solver, end, s)
        yield _minimum_from(solver, end.q, s, None)
        yield _minimum_from(solver, end.q, s, warm.lam)
        for k in LANDING_PITCH_KICKS:
            yield _minimum_from(solver, end.q + np.r_[0.0, 0.0, np.full(7, k)], s, warm.lam)
        with np.errstate(over="ignore", invalid="ignore"):
            yield quick_cold_solve(solver, s)

    tried: list[Equilibrium] = []
    for e in candidates():
        if e is None:
            continue
        if e.audit.success and _continuous(end, e, s - end.s):
            if fall:
                continue  # the tipping pose itself
            return e, "", 0.0, s  # the branch goes on
        tried.append(e)
        if e.success and lower(e):
            return (e, "", *released[id(e)])
    verified = [e for e in tried if e.audit.success]
    low = [e for e in verified if lower(e)]
    if low:
        best = min(low, key=distance)
        return (best, "", *released[id(best)])
    if verified:
        best = min(verified, key=lambda e: (not e.success, distance(e)))
        de, sc = released[id(best)]
        return best, (f"{NOT_LOWER} ({len(tried)} candidates tried): "
                      + _not_lower(de, sc)), de, sc
    return near, f"{NOT_VERIFIED} ({len(tried)} candidates tried)", math.nan, s


def _terrain_period(solver: StationSolver) -> tuple[np.ndarray, int] | None:
    """The translation that maps the terrain's step edges onto the next ones (one step of a
    staircase: ``(run, +-rise)``) and the shift of the terrain-chain index that goes with it,
    or None when the edges are not evenly spaced (fewer than two, or not a regular flight)."""
    m = solver.model
    c = np.asarray(m.corners, dtype=float)
    if len(c) < 2:
        return None
    d = np.diff(c, axis=0)
    dc = np.diff(np.asarray(m.corner_chains, dtype=int))
    if not (np.abs(d - d[0]).max() < 1e-9 and (dc == dc[0]).all() and dc[0] != 0):
        return None
    return d[0].copy(), int(dc[0])


def _translated(solver: StationSolver, eq: Equilibrium, k: int,
                period: tuple[np.ndarray, int]) -> WarmStart:
    """The warm start of ``eq`` moved ``k`` steps along a regular flight (:func:`_terrain_period`):
    the pose translated by ``k`` times the period (the same angles), and the multipliers of
    its contacts, step edges and pinches moved to the edges and terrain chains ``k`` steps on
    (those beyond the flight dropped). Where the terrain under the robot repeats, this is the
    same equilibrium again, exactly; near a landing it is a warm start."""
    d, dchain = period
    m = solver.model
    w = eq.extras["warm"]
    q = _translated_pose(w.q, k, period)
    n_ch, n_e = int(m.n_chains), len(m.corners)
    lam: dict = {}
    for key, v in w.lam.items():
        if isinstance(key, tuple) and key[0] == "contact":
            (wh, ch) = key[1]
            ch2 = ch + k * dchain
            if 0 <= ch2 < n_ch:
                lam[("contact", (wh, ch2))] = v
        elif isinstance(key, tuple) and key[0] == "lift":
            (wh, e) = key[1]
            if 0 <= e + k < n_e:
                lam[("lift", (wh, e + k))] = v
        else:
            lam[key] = v
    contacts = [c for c in ((wh, ch + k * dchain) for wh, ch in w.active.contacts)
                if 0 <= c[1] < n_ch]
    act = ActiveSet(contacts, list(w.active.stops), list(w.active.hinges))
    return WarmStart(q, act, lam)


def _translated_pose(q: np.ndarray, k: int, period: tuple[np.ndarray, int]) -> np.ndarray:
    """The pose ``q`` moved ``k`` steps along a regular flight (the same angles)."""
    d = period[0]
    out = q.copy()
    out[0] += k * d[0]
    out[1] += k * d[1]
    return out


TIPS = ("tips_forward", "tips_backward")

#: Where the sweep repeats itself one step of a regular flight on (:func:`_periodic_copy`), the
#: DOFs [m, rad] of the previous station and of its counterpart one step back must agree to
#: this, and the contact forces of the two warm starts to :data:`COPY_FORCE_TOL` of the weight.
COPY_DOF_TOL = 1e-9
COPY_FORCE_TOL = 1e-6


def _periodic_source(out: list[Equilibrium], s: float, period: tuple[np.ndarray, int] | None
                     ) -> tuple[int, int] | None:
    """The index in ``out`` of the station one step of the flight behind ``s`` in the sweep's
    order (``s - k run`` with ``k`` = +1 or -1, whichever lies behind), and ``k``; None when the
    flight is not regular or that station is not in ``out``."""
    if period is None or len(out) < 3:
        return None
    dx = float(period[0][0])
    if abs(dx) < 1e-9:
        return None
    sign = 1.0 if out[-1].s > out[0].s else -1.0
    k = 1 if sign * dx > 0 else -1
    target = s - k * dx
    # the stations go one way in the sweep's order, so their signed offsets from the target
    # grow with the index: the last one short of 1e-9 past it is the only one that can match
    i = bisect.bisect_left(out, 1e-9, key=lambda e: sign * (e.s - target)) - 1
    if i >= 0 and abs(sign * (out[i].s - target)) < 1e-9:
        return i, k
    return None


#: The terrain within this distance [m] of the robot (its wheels, its track, its subframe) must
#: repeat one step of the flight on for a station to be taken as a translated copy
#: (:func:`_periodic_reach`): the landing after a snap-through is searched for this far.
COPY_REACH = 0.1
#: Gaps and clearances that agree to this [m] are the same.
COPY_GAP_TOL = 1e-7


def _periodic_reach(solver: StationSolver, q_src: np.ndarray, q_dst: np.ndarray, k: int,
                    period: tuple[np.ndarray, int]) -> bool:
    """Whether the terrain near the robot at ``q_dst`` is that near it at ``q_src`` moved ``k``
    steps of the flight on (``q_dst`` the translation of ``q_src``): every wheel's gap to every
    terrain chain within :data:`COPY_REACH` agrees with its gap to the corresponding chain
    (both ways: a chain near the robot without a counterpart, the floor or the top landing,
    fails), no step edge without a counterpart lies within :data:`COPY_REACH` of the track's
    path, and the subframe's clearance is the same (or beyond :data:`COPY_REACH` in both)."""
    from xxbot.statics.equilibrium import body_clearance

    m = solver.model
    dchain = k * period[1]
    fr_s, fr_d = m.frame(q_src), m.frame(q_dst)
    g_s, g_d = m.chain_gaps(fr_s)[0], m.chain_gaps(fr_d)[0]
    n_ch = g_s.shape[1]
    for c in range(n_ch):
        c2 = c + dchain
        near_s = g_s[:, c] < COPY_REACH
        if 0 <= c2 < n_ch:
            near = near_s | (g_d[:, c2] < COPY_REACH)
            if (np.abs(g_s[near, c] - g_d[near, c2]) > COPY_GAP_TOL).any():
                return False
        elif near_s.any():
            return False
        if not 0 <= c - dchain < n_ch and (g_d[:, c] < COPY_REACH).any():
            return False
    n_e = len(m.corners)
    for fr, lone in ((fr_s, [e for e in range(n_e) if not 0 <= e + k < n_e]),
                     (fr_d, [e for e in range(n_e) if not 0 <= e - k < n_e])):
        if lone and _track_distance(m, fr, m.corners[lone]) < COPY_REACH:
            return False
    c_s, c_d = body_clearance(m, fr_s), body_clearance(m, fr_d)
    return abs(c_s - c_d) <= COPY_GAP_TOL or min(c_s, c_d) >= COPY_REACH


def _track_distance(m, fr, points: np.ndarray) -> float:
    """Smallest distance [m] from ``points`` (P, 2) to the track's taut path at ``fr``: its
    spans (segments) and the wheels it wraps (circles)."""
    lp = m.loop(fr)
    a, b = lp.start, lp.end
    ab = b - a
    ll = np.maximum(np.einsum("si,si->s", ab, ab), 1e-300)
    rel = points[:, None, :] - a[None]
    t = np.clip(np.einsum("psi,si->ps", rel, ab) / ll[None], 0.0, 1.0)
    d_span = np.linalg.norm(rel - t[..., None] * ab[None], axis=-1).min()
    d_wheel = (np.linalg.norm(points[:, None, :] - lp.centers[None], axis=-1)
               - lp.rho[None]).min()
    return float(min(d_span, d_wheel))


def _same_pose(qa: np.ndarray, qb: np.ndarray) -> bool:
    """Whether two poses agree to :data:`COPY_DOF_TOL` in every DOF (a NaN difference does not
    tell them apart)."""
    return not float(np.abs(qa - qb).max()) > COPY_DOF_TOL


def _same_warm(a: WarmStart, b: WarmStart, weight: float) -> bool:
    """Whether two warm starts (pose, active set, multipliers) are the same state."""
    if not _same_pose(a.q, b.q):
        return False
    if (sorted(a.active.contacts) != sorted(b.active.contacts)
            or sorted(a.active.stops) != sorted(b.active.stops)
            or sorted(a.active.hinges) != sorted(b.active.hinges)):
        return False
    keys = set(a.lam)
    if keys != set(b.lam):
        return False
    return all(abs(float(a.lam[k]) - float(b.lam[k])) <= COPY_FORCE_TOL * weight for k in keys)


def _periodic_copy(solver: StationSolver, out: list[Equilibrium], s: float,
                   period: tuple[np.ndarray, int] | None) -> tuple[Equilibrium, Jump | None] | None:
    """The station at ``s`` as the translation of the one a step of the flight back, where the
    sweep repeats itself.

    On a regular flight (:func:`_terrain_period`) the robot one step further up (or down) the
    stairs, moved by one step ``(run, rise)`` with its contacts on the corresponding terrain
    chains and step edges, is in the same equilibrium again, exactly (gravity is uniform): the
    physics is periodic. Where the previous station is such a copy of its counterpart one step
    back (the same DOFs translated to :data:`COPY_DOF_TOL`, the same active set moved along the
    flight, the same forces to :data:`COPY_FORCE_TOL` of the weight), the sweep has reached the
    part of the flight where it repeats itself: its station at ``s`` is the counterpart of ``s``
    translated (:func:`_translated`), what happened between the two included (a snap-through
    there happens here again, with the same energy released). That pose is not taken on trust:
    Newton is run at ``s`` from it (without the SLSQP fallback) and the result is built and
    audited as every station is; it is used only when it verifies, with the counterpart's
    outcome, at the translated pose (to :data:`COPY_DOF_TOL`). Near the ends of the flight (the
    floor, the top landing) the translated state is not an equilibrium, or the previous station
    is no copy, and the station is solved as usual.

    Returns
    -------
    (Equilibrium, Jump | None) | None
        The station and its snap-through (the counterpart's, translated, its ``where`` saying
        so), or None where the sweep does not repeat itself here."""
    got = _periodic_source(out, s, period)
    if got is None:
        return None
    i, k = got
    src, prev = out[i], out[-1]
    if i < 1 or not (src.success and prev.success and out[i - 1].success):
        return None
    if abs(out[i - 1].s - (prev.s - k * float(period[0][0]))) > 1e-9:
        return None  # the previous station's counterpart one step back is not before src
    W = solver.W
    # the poses first (what _same_warm compares first), before the multipliers are moved
    q_back = _translated_pose(out[i - 1].extras["warm"].q, k, period)
    if not _same_pose(prev.extras["warm"].q, q_back):
        return None
    if not _same_warm(prev.extras["warm"], _translated(solver, out[i - 1], k, period), W):
        return None
    warm = _translated(solver, src, k, period)
    if not (_periodic_reach(solver, out[i - 1].q, prev.q, k, period)
            and _periodic_reach(solver, src.q, warm.q, k, period)):
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        e = solver_solve(solver, s, warm, allow_fallback=False)
    if not (e.success and e.outcome == src.outcome
            and float(np.abs(e.q - warm.q).max()) <= COPY_DOF_TOL):
        return None
    e = dataclasses.replace(e, solver=f"{e.solver} from the station one step of the flight "
                            f"back (s = {src.s:.4f} m), translated")
    jump = None
    if src.jump is not None:
        d = period[0] * k
        j = src.jump
        point = None if j.point is None else (float(j.point[0] + d[0]), float(j.point[1] + d[1]))
        jump = Jump(s_before=j.s_before + float(d[0]), s_after=s, pitch_change=j.pitch_change,
                    energy_released=j.energy_released, point=point,
                    where=(f"the snap-through of s = {src.s:.4f} m one step of the flight "
                           f"back, repeated (robot and terrain translated by "
                           f"({d[0]:.4f}, {d[1]:.4f}) m): {j.where}"))
    return e, jump


def _advance(solver: StationSolver, prev: Equilibrium, s: float, step: float,
             n_failed: int = 0, before: Equilibrium | None = None,
             ahead: list[Equilibrium] | None = None):
    """Solve at ``s`` following the branch of ``prev``; returns (eq, jump or None).

    Where the branch goes on, verified, but the robot tips on it (its stability margin below
    zero: it balances on one support or leans over it), the stable branch has ended: the robot
    falls, and the sweep lands on a stable equilibrium below it at ``s`` if one is found
    (:func:`_land` with ``fall=True``; a snap-through "the robot tips ..."); otherwise the
    tipping station is reported as it is. See :func:`_advance_branch` for the rest.
    ``ahead``: where a landing is found only beyond ``s`` (the robot falls further than the
    station), it is appended there (:func:`_land`)."""
    eq, jump = _advance_branch(solver, prev, s, step, n_failed, before, ahead)
    if jump is not None or not eq.audit.success or eq.outcome not in TIPS:
        return eq, jump
    new, note, released, _ = _land(solver, eq, prev, s, step, fall=True, ahead=ahead)
    if new is eq or not (new.success and released > ENERGY_TOL):
        return eq, None
    text, point = _describe(eq, new)
    where = (f"the robot tips {eq.outcome.split('_')[1]} after s = {prev.s:.4f} m ({eq.message} "
             f"at s = {s:.4f} m on the old branch) and falls to a stable equilibrium; "
             + text.split("; ", 1)[-1])
    return new, Jump(s_before=prev.s, s_after=s, pitch_change=new.pitch - eq.pitch,
                     energy_released=released, where=where, point=point)


def _advance_branch(solver: StationSolver, prev: Equilibrium, s: float, step: float,
                    n_failed: int = 0, before: Equilibrium | None = None,
                    ahead: list[Equilibrium] | None = None):
    """Solve at ``s`` following the branch of ``prev``; returns (eq, jump or None).

    ``n_failed`` consecutive stations before this one failed: the branch is followed again
    from the last verified station with a bounded number of solves (see :data:`RETRY_FAILED`);
    where it gets part of the way, the next station starts from there (``extras["anchor"]``).
    ``before``: the branch's station before ``prev`` (for the secant predictor and the energy
    released by a snap-through), if any."""
    warm = prev.extras["warm"]
    eq = solver_solve(solver, s, warm, allow_fallback=False)
    if eq.audit.success and _continuous(prev, eq, s - prev.s):
        return eq, None
    # follow the branch with smaller steps (after failed stations: from the last verified one,
    # with a bounded number of solves)
    if n_failed == 0:
        budget = 10**6
    elif n_failed <= RETRY_FAILED or n_failed % RETRY_EVERY == 0:
        budget = 6
    else:
        budget = 0
    seen = [eq] if eq.audit.success else []  # verified at s, but off the branch
    at, a_eq, b_eq = _follow(solver, prev, before, s, _min_substep(step), budget,
                             seen)
    if at is not None:
        return at, None
    if n_failed > 0:
        if n_failed % RETRY_EVERY == 0:
            # a long failed stretch: land from the last verified station, as where a branch ends
            new, note, released, s_cmp = _land(solver, a_eq, b_eq, s, step, seen,
                                               ahead=ahead)
            if new.audit.success:
                return new, _jump(a_eq, new, s, note, released, s_cmp, n_failed)
        if n_failed % (2 * RETRY_EVERY) == 0:
            eq = solver_solve(solver, s, warm, allow_fallback=True)
        if not eq.audit.success:
            if a_eq is not prev:
                # the branch went on part of the way: the next station starts from there
                eq.extras["anchor"] = a_eq
            return eq, None
        # verified, off the branch of the last verified station: a snap-through after the
        # failed stations (None where it is continuous with where that branch got to)
        released, s_cmp = _compared(solver, b_eq, a_eq, eq, step)
        how = f"found by Newton from the last verified state (s = {prev.s:.4f} m)"
        return eq, _jump(a_eq, eq, s, _landing_note(how, released, s_cmp), released, s_cmp,
                         n_failed)
    # the branch ends at a_eq.s: the robot falls there; land just past the end and follow
    # the new branch to s (where that fails, land at s itself)
    new, note, released, s_cmp = _land_at_end(solver, a_eq, b_eq, s, step, seen, ahead)
    if not new.audit.success:
        # no verified landing: a failed station, not a snap-through (the branch may go on
        # where the solver could not follow it)
        new = dataclasses.replace(new, message=(
            f"{new.message}; the branch of s = {a_eq.s:.4f} m could not be followed further "
            f"and {note}"))
        if a_eq is not prev:
            new.extras["anchor"] = a_eq  # the next station starts where the branch got to
        return new, None
    jump = _jump(a_eq, new, s, note, released, s_cmp)
    if jump is not None and a_eq is not prev:
        new.extras["branch_end"] = a_eq  # passed before the snap-through (_branch_ends)
    return new, jump


#: Where a branch ends, the robot lands this far [m] past the last station reached on it
#: (at least the sweep's smallest sub-step, :func:`_min_substep`), and the new branch is
#: followed from there to the station (:func:`_land_at_end`).
LANDING_OFFSET = 1e-4


def _land_at_end(solver: StationSolver, end: Equilibrium, before: Equilibrium | None,
                 s: float, step: float, seen: list[Equilibrium], ahead: list[Equilibrium] | None,
                 depth: int = 0) -> tuple[Equilibrium, str, float, float]:
    """The landing at ``s`` after the branch of ``end`` ended between ``end.s`` and ``s``.

    The robot falls where the branch ends, at ``end.s`` (the fall is fast, the drive holds
    ``x_A``), not at the sweep's next station: it lands (:func:`_land`) at ``end.s`` plus
    :data:`LANDING_OFFSET` (at least one smallest sub-step), and the landing's branch is
    followed from there to ``s`` (:func:`_follow`). So the state reached at ``s`` does not
    depend on how far past the end the sweep's station lies, that is on the sweep step. Where
    the landing's branch ends again before ``s``, the robot falls again from where it ended
    (the same rule, at most :data:`CHAINED_LANDINGS` times; the energies released add up).
    Where the landing is not verified, or no landing's branch reaches ``s``, the robot lands
    at ``s`` from ``end`` instead. Returns what :func:`_land` returns."""
    sign = 1.0 if s >= end.s else -1.0
    s_land = end.s + sign * max(LANDING_OFFSET, _min_substep(step))
    if sign * (s - s_land) > 1e-12:
        got = _land(solver, end, before, s_land, step, seen, ahead=ahead)
        new = got[0]
        if new.audit.success:
            seen_new: list[Equilibrium] = []
            at, reached, prior = _follow(solver, new, None, s, _min_substep(step),
                                         2 * BACK_SOLVES, seen_new)
            if at is not None:
                return (at, *got[1:])
            if depth < CHAINED_LANDINGS and not got[1] and new.success:
                # the landing's branch ended too: the robot falls on from its end
                again = _land_at_end(solver, reached, prior, s, step, seen_new, ahead,
                                     depth + 1)
                if again[0].audit.success and not again[1]:
                    return again[0], "", got[2] + again[2], got[3]
    return _land(solver, end, before, s, step, seen, ahead=ahead)


#: How many times in a row the robot may land on a branch that ends again before the sweep's
#: next station and fall on from there (:func:`_land_at_end`).
CHAINED_LANDINGS = 3


def _jump(end: Equilibrium, new: Equilibrium, s: float, note: str, released: float,
          s_cmp: float, n_failed: int = 0, always: bool = False) -> Jump | None:
    """The snap-through from the branch of ``end`` to ``new`` at ``s`` (None if ``new`` is
    continuous with ``end``: the branch went on; ``always``: ``new`` is known to be another
    branch, a fall, however near it is)."""
    if not always and _continuous(end, new, s - end.s):
        return None
    where, point = _describe(end, new)
    if n_failed:
        where += f" (after {n_failed} failed station(s))"
    where += f"; energies compared at s = {s_cmp:.4f} m"
    if note:
        where += "; " + note
    return Jump(s_before=end.s, s_after=s, pitch_change=new.pitch - end.pitch,
                energy_released=released, where=where, point=point)


#: A landing found beyond its station (:func:`_tip_candidates`) is tried at this many failed
#: stations at or after it (:func:`_recover`).
AHEAD_TRIES = 3
#: In a failed stretch, the cold start (:func:`_recover`) is tried on every
#: RECOVER_COLD_EVERY-th failed station.
RECOVER_COLD_EVERY = 1


def _from_ahead(solver: StationSolver, ahead: list[Equilibrium] | None, prev: Equilibrium,
                s: float, step: float) -> list[tuple[Equilibrium, str]]:
    """The verified landings at ``s`` from those found beyond an earlier station where the
    robot tipped (``ahead``, :func:`_tip_candidates`) at or before ``s`` in the direction of
    the sweep (from ``prev``), nearest first, each followed on to ``s``; an ``ok`` one ends the
    search. Each is tried at :data:`AHEAD_TRIES` stations, then dropped from ``ahead`` (as is
    one that gave an ``ok`` station: the sweep follows that branch from there). Returns
    ``(equilibrium, how it was found)`` pairs."""
    found: list[tuple[Equilibrium, str]] = []
    if not ahead:
        return found
    sign = 1.0 if s >= prev.s else -1.0
    due = sorted((e for e in ahead if sign * (s - e.s) >= -1e-12), key=lambda e: abs(s - e.s))
    for e in due:
        e.extras["ahead_tries"] = e.extras.get("ahead_tries", 0) + 1
        at = e if abs(e.s - s) < 1e-12 else _follow(
            solver, e, None, s, _min_substep(step), 2 * BACK_SOLVES)[0]
        ok = at is not None and at.success
        if ok or e.extras["ahead_tries"] >= AHEAD_TRIES:
            ahead.remove(e)
        if at is not None and at.audit.success:
            found.append((at, "found where the robot comes to rest tipping over its support "
                          f"(verified at s = {e.s:.4f} m, followed to s)"))
            if ok:
                break
    return found


def _recover(solver: StationSolver, out: list[Equilibrium], prev: Equilibrium, s: float,
             step: float, n_failed: int, period: tuple[np.ndarray, int] | None,
             ahead: list[Equilibrium] | None = None):
    """A verified equilibrium at ``s`` for a station the branch could not reach (``prev``: the
    last verified station, ``n_failed`` failed stations in a row before this one): candidates

    0. the verified landings found beyond an earlier station where the robot tipped
       (``ahead``, see :func:`_tip_candidates`) at or before ``s`` (nearest first), followed
       on to ``s``; each is tried at :data:`AHEAD_TRIES` stations, then dropped;
    1. the verified stations of the sweep ``k`` steps of a regular flight back (``s - k run``,
       nearest first; ``s + k run`` on a sweep towards -X), moved ``k`` steps on
       (:func:`_translated`): the robot in the same state one step further down (or up) the
       stairs;
    2. a cold start at ``s`` (on every :data:`RECOVER_COLD_EVERY`-th failed station).

    The first with an ``ok`` outcome is taken, else the first verified one. Returns ``(eq,
    jump)`` (the jump from the branch of ``prev``, its energy compared as for a landing, saying
    how the state was found and whether it is lower), or None when no candidate is verified."""
    found: list[tuple[Equilibrium, str]] = _from_ahead(solver, ahead, prev, s, step)
    if period is not None and abs(period[0][0]) > 0 and not any(e.success for e, _ in found):
        by_s = {round(e.s, 6): e for e in out if e.audit.success}
        d = float(period[0][0])
        sign = 1 if s >= prev.s else -1  # the sweep's direction: the stations done lie behind
        for k in range(1, 1 + len(solver.model.corners)):
            src = by_s.get(round(s - sign * k * d, 6))
            if src is None:
                continue
            e = solver_solve(solver, s, _translated(solver, src, sign * k, period),
                             allow_fallback=False)
            if e.audit.success:
                found.append((e, f"found from the verified state at s = {src.s:.4f} m moved "
                              f"{k} step(s) along the flight"))
                if e.success:
                    break
    if not any(e.success for e, _ in found) and (n_failed + 1) % RECOVER_COLD_EVERY == 0:
        with np.errstate(over="ignore", invalid="ignore"):
            e = solver_solve(solver, s, None)
        if e.audit.success:
            found.append((e, "found by a cold start at s"))
    if not found:
        return None
    new, how = next(((e, h) for e, h in found if e.success), found[0])
    if not prev.audit.success:
        return new, None
    released, s_cmp = _compared(solver, None, prev, new, step)
    return new, _jump(prev, new, s, _landing_note(how, released, s_cmp), released, s_cmp,
                      n_failed)


def _sweep_sign(out: list[Equilibrium]) -> float:
    """+1 for a sweep towards +X (``s`` increasing), -1 for one towards -X (rear first)."""
    return -1.0 if len(out) >= 2 and out[-1].s < out[0].s else 1.0


#: Solves spent following a verified station's branch back to the failed station before it
#: (:func:`_fill_back`).
FILL_SOLVES = 12


def _replaces(cur: Equilibrium, new: Equilibrium | None) -> bool:
    """Whether ``new`` (at the same station) may replace ``cur`` after the sweep: ``cur``
    failed and ``new`` is verified, or ``cur`` is a verified station where the robot tips
    (balanced on one support: unstable) and ``new`` is a stable one (``ok``) lower in
    potential energy (the robot falls to it)."""
    if new is None or not new.audit.success:
        return False
    if not cur.audit.success:
        return True
    return cur.outcome in TIPS and new.success and new.energy < cur.energy - ENERGY_TOL


def _fillable(e: Equilibrium) -> bool:
    return not e.audit.success or e.outcome in TIPS


def _place(solver: StationSolver, out: list[Equilibrium], i: int, new: Equilibrium,
           how: str, step: float, fall: bool = False) -> None:
    """Put ``new`` at ``out[i]`` with the snap-through onto it from the last verified station
    before it (its energy compared as for a landing; saying ``how`` it was found and whether
    it is lower; ``fall``: ``new`` is the state the robot falls to, a snap-through even when
    it lies near the old branch across a long failed stretch); a snap-through the next
    station carried from the same old branch is dropped when that station is continuous with
    ``new`` (it now happens at ``i``)."""
    j = next((k for k in range(i - 1, -1, -1) if out[k].audit.success), None)
    jump = None
    if j is not None:
        end = out[j]
        before = out[j - 1] if j >= 1 and out[j - 1].audit.success and end.jump is None else None
        released, s_cmp = _compared(solver, before, end, new, step)
        jump = _jump(end, new, new.s, _landing_note(how, released, s_cmp), released, s_cmp,
                     sum(not out[k].audit.success for k in range(j + 1, i)), always=fall)
    out[i] = dataclasses.replace(new, jump=jump)
    if i + 1 < len(out):
        nxt = out[i + 1]
        if nxt.jump is not None and nxt.audit.success and _continuous(new, nxt, nxt.s - new.s):
            out[i + 1] = dataclasses.replace(nxt, jump=None)


def _fill_back(solver: StationSolver, out: list[Equilibrium], step: float) -> int:
    """After the sweep: a failed station (or one where the robot tips, :func:`_replaces`)
    just before a verified one is solved again by following the later station's branch back
    (:func:`_follow`, :data:`FILL_SOLVES` solves), and so on backwards while that succeeds. A
    station filled so is a verified equilibrium on the branch the sweep reached after the
    failed stretch: the snap-through onto it is recorded there (:func:`_place`). In place;
    returns the number of stations filled."""
    min_substep = _min_substep(step)
    n = 0
    for i in range(len(out) - 2, -1, -1):
        cur, nxt = out[i], out[i + 1]
        if not _fillable(cur) or not nxt.audit.success or not any(
                out[k].audit.success for k in range(i)):
            continue
        at, _, _ = _follow(solver, nxt, None, cur.s, min_substep, FILL_SOLVES)
        if not _replaces(cur, at):
            continue
        _place(solver, out, i, at, f"found by following the branch of s = {nxt.s:.4f} m back",
               step)
        n += 1
    return n


def _fill_from_landings(solver: StationSolver, out: list[Equilibrium],
                        landings: list[Equilibrium], step: float) -> int:
    """After the sweep: the stations next to each landing found beyond the station where the
    robot tipped (:func:`_tip_candidates`: a verified equilibrium at the station of the pose
    where it comes to rest, off the grid) that failed, or where the robot tips
    (:func:`_replaces`), are solved by following the landing's branch to them, back and on
    (:func:`_follow`, :data:`FILL_SOLVES` solves each), station after station while that
    succeeds; each is placed with the snap-through onto it (:func:`_place`). In place; returns
    the number of stations filled."""
    min_substep = _min_substep(step)
    sign = _sweep_sign(out)
    grid = sign * np.array([e.s for e in out])  # increasing in the sweep's order
    n = 0
    mine: list[Equilibrium] = []  # the stations filled here
    for land in sorted(landings, key=lambda e: sign * e.s):
        how = ("found by following the stable state where the robot comes to rest tipping "
               f"over its support (verified at s = {land.s:.4f} m)")
        below = int(np.searchsorted(grid, sign * land.s - 1e-12)) - 1
        above = int(np.searchsorted(grid, sign * land.s + 1e-12))
        for idx in (range(below, -1, -1), range(above, len(out))):
            cur = land
            for i in idx:
                if not _fillable(out[i]) or not any(out[k].audit.success for k in range(i)):
                    break
                at, _, _ = _follow(solver, cur, None, out[i].s, min_substep, FILL_SOLVES)
                if not _replaces(out[i], at):
                    break
                j = next((k for k in range(i - 1, -1, -1) if out[k].audit.success), None)
                # a snap-through from the old branch (before the tip), not between two
                # stations of the landing's branch
                _place(solver, out, i, at, how, step,
                       fall=j is not None and all(out[j] is not x for x in mine))
                mine.append(out[i])
                cur = at
                n += 1
    return n


#: The widest gap [m] between the end of one verified branch and the start of the next (each
#: followed to where it ends) across which the robot is taken to move, its stations
#: :data:`~xxbot.statics.result.BETWEEN_BRANCHES` (:func:`_bridge_gaps`).
GAP_MAX = 1e-3


#: The equal steps of :func:`_between_ends` (following a branch end on to a station between
#: two branch ends) as a fraction of the sweep's smallest sub-step, and the most of them.
BETWEEN_SUBSTEP_FRACTION = 1 / 8
BETWEEN_SOLVES = 24


def _between_ends(solver: StationSolver, a_end: Equilibrium, b_end: Equilibrium, s: float,
                  min_substep: float) -> Equilibrium | None:
    """A verified equilibrium at ``s``, between the ends ``a_end`` (the branch before it, in
    the order of travel) and ``b_end`` (the one after it) of two branches: each end followed on
    to ``s`` in equal steps of at most :data:`BETWEEN_SUBSTEP_FRACTION` of ``min_substep``
    with the whole solve (at most :data:`BETWEEN_SOLVES` of them, each continuous with the one
    before), then Newton from their poses interpolated to ``s``, with the active set and
    multipliers of each; None when none verifies. Measured 25 Dec on the 1
    mm rear-first descent of 3-step 160 x 305 mm stairs (the robot on the track over three
    nosings and no wheel, W3 grazing a tread): the sweep's follows ended short of its station
    1.279 m from both sides (at 1.27912 and 1.27850 m), Newton from the poses interpolated
    between them does not converge there, nor :func:`_follow` with sub-steps down to 3e-6 m
    (it halves and doubles them: 1.279008 m), and equal steps of 7.8e-6 m from 1.27912 m reach
    it."""
    fine = min_substep * BETWEEN_SUBSTEP_FRACTION
    for end in (a_end, b_end):
        # the whole solve (damped and smoothed iterations too) at every step, in equal steps
        n_steps = math.ceil(abs(s - end.s) / fine - 1e-9)
        e = end
        for k in range(1, min(n_steps, BETWEEN_SOLVES) + 1):
            t = s if k == n_steps else end.s + (s - end.s) * k / n_steps
            nxt = solver_solve(solver, t, e.extras["warm"], allow_fallback=False)
            if not (nxt.audit.success and _continuous(e, nxt, t - e.s)):
                break
            e = nxt
            if t == s:
                return e
    if b_end.s == a_end.s:
        return None
    q = a_end.q + (b_end.q - a_end.q) * ((s - a_end.s) / (b_end.s - a_end.s))
    for src in (b_end, a_end):
        w = src.extras["warm"]
        with np.errstate(over="ignore", invalid="ignore"):
            e = solver_solve(solver, s, WarmStart(q.copy(), w.active, dict(w.lam)),
                             allow_fallback=False)
        if e.audit.success:
            return e
    return None


def _bridge_gaps(solver: StationSolver, out: list[Equilibrium], step: float) -> int:
    """After the sweep: a failed stretch between two verified stations where the branch of the
    one before it, followed on (:func:`_follow`, :data:`FILL_SOLVES` solves), ends before the
    stretch, and the branch of the one after it, followed back, ends before it too, at most
    :data:`GAP_MAX` from the first end, is solved again from the poses between the two ends
    (:func:`_between_ends`), and each station found so is placed with its snap-through
    (:func:`_place`); where none is found, the stretch is a gap of the equilibrium set: neither
    branch exists over it, and the robot moves from the end of the one onto the other.

    Found 25 Dec at the first nosing of 3-step 145 x 270 mm stairs (1 mm sweep), where the rear
    bogie's W7 came onto the nosing: 0.44 mm without an equilibrium between the path on which
    W7 presses the track onto the nosing and the one on which the track wraps it, because the
    two stepped the tension by W7's friction on different sides of the nosing's capstan factor
    (since then split, :func:`xxbot.statics.kernels.press_share`, which closed that gap and
    three more). The 5 mm sweep steps over such a gap (its stations lie outside it); a 1 mm
    sweep's station may fall in it. Measured after the split, of 70 sweeps at 1 mm (35
    staircases both ways) one had such a stretch (the 160 x 305 mm descent's 1.279 m), and
    there the branch followed on in the finer equal steps reaches the station: it is filled
    (docs/climb.md, "Verdict").

    The stretch's stations stay unverified (``success`` False), with the outcome
    :data:`~xxbot.statics.result.BETWEEN_BRANCHES`, which the verdict allows
    (:func:`~xxbot.statics.result.passes_verdict`), and a message naming both ends; the station
    after the gap gets the snap-through from the old branch's end (its energy compared at the
    new branch's end) when it has none and is not continuous with that end. In place; returns
    the number of stations so marked."""
    min_substep = _min_substep(step)
    sign = _sweep_sign(out)
    n = 0
    i = 1
    while i < len(out):
        if out[i].audit.success or not out[i - 1].audit.success:
            i += 1
            continue
        j = i
        while j < len(out) and not out[j].audit.success:
            j += 1
        if j == len(out):
            break
        first, after = out[i - 1], out[j]
        before = (out[i - 2] if i >= 2 and out[i - 2].audit.success and first.jump is None
                  else None)
        reach, a_end, a_before = _follow(solver, first, before, out[i].s, min_substep,
                                         FILL_SOLVES)
        back, b_end, _ = _follow(solver, after, None, out[j - 1].s, min_substep, FILL_SOLVES)
        gap = sign * (b_end.s - a_end.s)
        if reach is not None or back is not None or not 0 < gap <= GAP_MAX:
            i = j
            continue
        filled = 0
        for k in range(i, j):
            e = _between_ends(solver, a_end, b_end, out[k].s, min_substep)
            if e is not None:
                _place(solver, out, k, e, "found again between the ends of the branches of "
                       f"s = {first.s:.4f} and {after.s:.4f} m", step)
                filled += 1
        if filled:
            i = j
            continue
        note = (f"between two branches: the branch of s = {first.s:.4f} m ends at "
                f"s = {a_end.s:.5f} m and the one of s = {after.s:.4f} m, followed back, at "
                f"s = {b_end.s:.5f} m; no equilibrium over these {gap * 1e3:.2f} mm: the robot "
                "moves across")
        for k in range(i, j):
            out[k] = dataclasses.replace(out[k], outcome=BETWEEN_BRANCHES,
                                         message=f"{out[k].message}; {note}")
            n += 1
        if after.jump is None:
            released = _energy_released(a_before, a_end, b_end)
            how = f"found at s = {after.s:.4f} m after {j - i} station(s) between the branches"
            jump = _jump(a_end, after, after.s, _landing_note(how, released, b_end.s),
                         released, b_end.s)
            if jump is not None:
                out[j] = dataclasses.replace(after, jump=jump)
        i = j
    return n


def _branch_ends(out: list[Equilibrium], mu_static: float) -> int:
    """After the sweep: the last state of a branch before its snap-through, a verified
    equilibrium the robot passes between two of the sweep's stations (found by following the
    branch to its end, :func:`_follow`), is added as a station of its own where it fails the
    verdict (:func:`~xxbot.statics.result.station_failure`: the track slips, the robot tips)
    while the station before it passes: the verdict, taken at the stations, then sees it. Its
    ``solver`` says so. Measured 25 Dec on 3-step descents: at 175 x 235 mm the friction
    required rises along a branch to 0.964 just before it ends at 1.2167 m; the 1 mm sweep's
    stations see it (1.217 m), the 5 mm sweep's (1.220, 1.215 m) did not (0.864 and, after the
    snap-through, 0.813), so that the 5 mm sweep said the robot descends and the 1 mm one that
    the track slips (docs/design.md, "Limitations"). In place (the marks of
    :func:`_advance_branch` removed); returns the number of stations added."""
    added = 0
    i = 1
    while i < len(out):
        end = out[i].extras.pop("branch_end", None)
        prev = out[i - 1]
        if (end is not None and end.success and end.s != prev.s
                and station_failure(end, mu_static) is not None
                and station_failure(prev, mu_static) is None):
            out.insert(i, dataclasses.replace(end, solver=(
                f"{end.solver}: the end of the branch of s = {prev.s:.4f} m, passed before the "
                f"snap-through at s = {out[i].s:.4f} m")))
            added += 1
            i += 1
        i += 1
    return added


#: The verdict's continuous limits searched between stations (:func:`_refine_extremes`): a name,
#: the band [the quantity's unit] within which a station's value, at a sampled extreme, is
#: near enough to its limit to be searched around, and what the added station's ``solver``
#: says of the extreme. Measured 25 Dec (session 30) on 35 grid
#: staircases both ways, 5 mm against 1 mm sweeps, on 22747 intervals of one branch between
#: two 5 mm stations: the 1 mm stations inside exceed the larger of the two ends' friction
#: required by up to 0.021 (0.0028 where the ends need 0.85-0.9) and fall below the smaller
#: subframe clearance by up to 1.4 mm; the bands are about 2.5 times those. The stability
#: margin is not searched: where it reaches zero the robot tips over a support, which the
#: sweep meets as the end of a branch (a fall or a snap-through, whose landing is searched for
#: at a station: :func:`_advance`, :func:`_land`), not as a failure in itself. Searched too
#: (the same day, in a trial), the 5 mm rear-first descent of 3-step 175 x 305 mm stairs
#: found the robot balanced on a nosing alone at 1.5725 m (margin 0, W4 just off), where the
#: 1 mm sweep's branch ends and snaps through (pitch +0.86 deg) onto the next nosing.
REFINE_BANDS = (("friction", 0.05, "the friction required peaks"),
                ("clearance", 0.005, "the subframe clearance is smallest"),
                ("bump", 0.005, "a spring comes nearest its bump stop"))


def _excess(e: Equilibrium, name: str, mu_static: float, min_length: np.ndarray) -> float:
    """How far the station ``e`` lies beyond one of the verdict's limits (negative: inside
    it): the friction required over ``mu_static``, the subframe clearance below zero [m], a
    spring's length below its bump stop ``min_length`` [m]."""
    if name == "friction":
        return float(e.friction_required) - mu_static
    if name == "clearance":
        return -float(e.clearance)
    r = e.reported
    lengths = (r.spring_length if r is not None
               else np.array([sp.length for sp in e.springs], dtype=float))
    return float(np.max(min_length - lengths))


def _peak_between(solver: StationSolver, trio: list[Equilibrium], name: str,
                  mu_static: float, min_length: np.ndarray, step: float
                  ) -> Equilibrium | None:
    """A verified state between the outer two of ``trio`` (three stations of one branch, the
    middle one the sampled extreme of ``name``) that fails the verdict, searched for by
    halving: full Newton steps (:func:`~xxbot.statics.equilibrium.quick_solve`) from the
    branch's secant predictor at the midpoints either side of the extreme, the new extreme and
    its neighbours kept, down to the sweep's smallest sub-step (:func:`_min_substep`). A
    solution not continuous with the extreme (another branch) ends the search on that side.
    None when no such state is found, or where the state found is one in which the robot tips
    (not a failure between stations: :data:`REFINE_BANDS`). ``step``: the sweep's step."""
    min_substep = _min_substep(step)
    failed: set[float] = set()  # the sub-steps that gave no state on the branch
    while True:
        left, mid, right = trio
        points = [left]
        for outer in (left, right):
            t = 0.5 * (outer.s + mid.s)
            e = None
            if abs(t - mid.s) >= min_substep * (1.0 - 1e-9) and t not in failed:
                with np.errstate(over="ignore", invalid="ignore"):
                    e = quick_solve(solver, t, _predicted(mid, outer, t))
                if e is None or not (e.audit.success and _continuous(mid, e, t - mid.s)):
                    failed.add(t)
                    e = None
            if e is not None:
                why = station_failure(e, mu_static)
                if why is not None:
                    # a state in which the robot tips ends the branch there (see REFINE_BANDS)
                    return None if why[0] in TIPS else e
                points.append(e)
            if outer is left:
                points.append(mid)
        points.append(right)
        values = [_excess(e, name, mu_static, min_length) for e in points[1:-1]]
        k = int(np.argmax(values)) + 1
        new = points[k - 1:k + 2]
        if all(a is b for a, b in zip(new, trio, strict=True)):
            return None  # no sub-step left on either side
        trio = new


def _refine_extremes(solver: StationSolver, out: list[Equilibrium], step: float,
                     mu_static: float) -> int:
    """After the sweep: where a station passes the verdict at a sampled extreme of one of its
    continuous limits (:data:`REFINE_BANDS`: the friction required, the subframe clearance, a
    spring's distance to its bump stop) within the limit's band, with both neighbours passing
    too and no snap-through between them, the branch between the neighbours is searched for
    a state that fails (:func:`_peak_between`); one found is added as a station
    of its own, in the order of travel, its ``solver`` saying so: the verdict taken at the
    stations then sees a peak that fell between them (docs/design.md, "Limitations"). In
    place; returns the number of stations added."""
    min_length = np.asarray(solver.model.Lmin, dtype=float)
    added = 0
    i = 1
    while i < len(out) - 1:
        trio = out[i - 1:i + 2]
        left, mid, right = trio
        if (mid.jump is None and right.jump is None
                and all(e.success and station_failure(e, mu_static) is None for e in trio)
                and abs(mid.s - left.s) <= step * (1 + 1e-9)
                and abs(right.s - mid.s) <= step * (1 + 1e-9)):
            for name, band, extreme in REFINE_BANDS:
                v = [_excess(e, name, mu_static, min_length) for e in trio]
                if not (v[1] > -band and v[1] >= v[0] and v[1] >= v[2]):
                    continue
                found = _peak_between(solver, list(trio), name, mu_static, min_length,
                                      step)
                if found is None:
                    continue
                found = dataclasses.replace(found, solver=(
                    f"{found.solver}: between the stations s = {left.s:.4f} and "
                    f"{right.s:.4f} m, where {extreme}"))
                j = i if (found.s - mid.s) * (mid.s - left.s) < 0 else i + 1
                out.insert(j, found)
                added += 1
                i += 1
                break
        i += 1
    return added


def _annotate_falls(solver: StationSolver, out: list[Equilibrium]) -> int:
    """After the sweep: in each stretch of stations that are not ``ok`` after the robot was
    about to tip (the last verified station before the stretch, or its first verified ones,
    with a stability margin in [0, :data:`TIP_NEAR`)), the stations it falls past are named
    in their message: those before the station of the pose where, rotating rigidly about the
    support it tips over, it first touches the terrain again (:func:`_tip_pose`). Outcomes are
    not changed. In place; returns the number of stations annotated."""
    n = 0
    i = 0
    sign = _sweep_sign(out)
    while i < len(out):
        if out[i].success:
            i += 1
            continue
        j = i
        while j < len(out) and not out[j].success:
            j += 1
        # the stretch out[i:j]; the state the robot tips from
        src = None
        for k in [i - 1] + list(range(i, j)):
            if k < 0:
                continue
            e = out[k]
            if not e.audit.success:
                if k >= i:
                    break
                continue
            if 0 <= e.stability.margin < TIP_NEAR:
                src = e
        if src is not None:
            got = _tip_pose(solver, src, src.stability.tipping_direction)
            if got is not None:
                q, phi = got
                x = float(q[0])
                sup = (src.stability.front_support
                       if src.stability.tipping_direction == "forward"
                       else src.stability.rear_support)
                note = (f"the robot falls past this station: from s = {src.s:.4f} m it tips "
                        f"{src.stability.tipping_direction} over the support at "
                        f"({sup[0]:.3f}, {sup[1]:.3f}) m and first touches the terrain again "
                        f"at x_A = {x:.4f} m, rotated {math.degrees(phi):+.1f} deg")
                for k in range(i, j):
                    e = out[k]
                    if sign * src.s < sign * e.s < sign * x:
                        out[k] = dataclasses.replace(e, message=f"{e.message}; {note}")
                        n += 1
        i = j
    return n


def climb(robot: Robot, terrain=None, direction: str = "ascend", step: float = 0.005,
          progress: Callable[[int, int, Equilibrium], None] | None = None, *,
          mu_static: float = 0.9, s_range: tuple[float, float] | None = None,
          rear_first: bool | None = None, reuse_period: bool = True) -> ClimbResult:
    """Sweep the quasi-static equilibrium over a terrain.

    Parameters
    ----------
    robot
        The half-vehicle.
    terrain
        A :class:`~xxbot.description.terrain.Terrain` (sharp nosings) as it is travelled (X in
        the direction of travel); default the paper's staircase (140 mm x 250 mm, 4 steps), up
        or down with ``direction``. A staircase built going up is mirrored for
        ``direction="descend"``.
    direction
        ``"ascend"`` or ``"descend"``.
    rear_first
        Whether the robot travels rear first (in reverse: its sprocket end leading). Default:
        front first on an ascent, rear first on a descent, so that the robot keeps the same
        orientation on the stairs both ways (facing up them), as stair-climbing wheelchairs
        do; the default XXbot, with its centre of gravity over the front bogie, tips forward
        over every nosing descending front first (docs/climb.md, "The descent"). Rear first,
        the equilibria are computed in the robot's frame (X forward of the robot): the terrain
        is mirrored (:attr:`ClimbResult.terrain` is the mirrored one, ``terrain_polyline`` its
        vertices) and the stations run from high ``s`` to low ``s``, in the order the robot
        meets them.
    step
        Sweep step in ``s`` [m] (0.005 by default).
    progress
        Called as ``progress(k, n, station)`` after each station.
    mu_static
        Static friction coefficient for the ``friction_exceeded`` flag (Table 4: 0.9).
    s_range
        ``(s_start, s_end)`` [m], ``s_start < s_end``, instead of :func:`sweep_range` (in the
        robot's frame; a rear-first sweep runs it from ``s_end`` down to ``s_start``).
    reuse_period
        On a regular flight, where the sweep repeats itself one step on, take each station as
        the translation of the one a step back, verified by Newton and the audit at its own
        station (:func:`_periodic_copy`); False solves every station from the previous one.

    Returns
    -------
    ClimbResult
        Every station, in order, with its outcome, and a summary.

    Raises
    ------
    InputError
        Unknown direction, non-positive or non-finite step, bad range, ``rear_first`` not a
        bool.
    """
    if direction not in ("ascend", "descend"):
        raise InputError("direction", f"must be 'ascend' or 'descend', got {direction!r}")
    if rear_first is None:
        rear_first = default_rear_first(direction)
    if not isinstance(rear_first, (bool, np.bool_)):
        raise InputError("rear_first", f"must be True, False or None, got {rear_first!r}")
    rear_first = bool(rear_first)
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise InputError("step", f"must be a number, got {step!r}") from None
    if not math.isfinite(step) or step <= 0 or step > 0.1:
        raise InputError("step", f"must be in (0, 0.1] m, got {step!r}")
    if terrain is None:
        terrain = default_staircase(direction)
    elif direction == "descend" and getattr(terrain, "direction", None) == "up":
        terrain = terrain.mirrored()
    if rear_first:
        terrain = terrain.mirrored()  # into the robot's frame: it travels towards -X
    if s_range is None:
        s0, s1 = sweep_range(robot, terrain)
    else:
        s0, s1 = (float(v) for v in s_range)
        if not (math.isfinite(s0) and math.isfinite(s1) and s1 > s0):
            raise InputError("s_range", f"must be two finite numbers, start < end, got {s_range}")
    n = int(math.floor((s1 - s0) / step + 1e-9)) + 1
    stations_s = s1 - step * np.arange(n) if rear_first else s0 + step * np.arange(n)
    t0 = time.perf_counter()
    with fewer_collections():  # statics.heap: no result depends on it
        out = _sweep(robot, terrain, mu_static, stations_s, step, reuse_period, progress)
    wall = time.perf_counter() - t0
    summary = summarize(out, direction)
    msg = str(summary)
    return ClimbResult(robot=robot, terrain=terrain, direction=direction, step=step,
                       stations=tuple(out), success=summary.climbed, message=msg,
                       summary=summary, terrain_polyline=np.asarray(terrain.polyline).copy(),
                       wall_time=wall, mu_static=mu_static, rear_first=rear_first)


def _sweep(robot: Robot, terrain, mu_static: float, stations_s: np.ndarray, step: float,
           reuse_period: bool, progress: Callable[[int, int, Equilibrium], None] | None
           ) -> list[Equilibrium]:
    """:func:`climb`'s stations: the sweep over ``stations_s`` and its passes after it."""
    n = len(stations_s)
    solver = get_solver(robot, terrain, mu_static)
    period = _terrain_period(solver)
    out: list[Equilibrium] = []
    prev: Equilibrium | None = None
    n_failed = 0
    ahead: list[Equilibrium] = []  # landings found beyond the station a robot tipped at
    landings: list[Equilibrium] = []  # all of them, for the fill after the sweep
    for k, s in enumerate(stations_s):
        s = float(s)
        if prev is None:
            eq = solver_solve(solver, s, None)
            jump = None
        else:
            before = (out[-2] if len(out) >= 2 and out[-1] is prev and prev.jump is None
                      else None)
            copied = (_periodic_copy(solver, out, s, period)
                      if reuse_period and n_failed == 0 and prev is out[-1] and not ahead
                      else None)
            if copied is not None:
                eq, jump = copied
            else:
                eq, jump = _advance(solver, prev, s, step, n_failed, before, ahead)
            if not eq.audit.success:
                got = _recover(solver, out, prev, s, step, n_failed, period, ahead)
                if got is not None:
                    eq, jump = got
            elif eq.outcome in TIPS and jump is None and ahead:
                # the robot tips here: the stable state it falls to, found beyond an earlier
                # station where it tipped, followed on to here, if lower
                new, how = next(((e, h) for e, h in _from_ahead(solver, ahead, prev, s, step)
                                 if _replaces(eq, e)), (None, ""))
                if new is not None:
                    released, s_cmp = _compared(solver, None, prev, new, step)
                    eq, jump = new, _jump(prev, new, s, _landing_note(how, released, s_cmp),
                                          released, s_cmp)
        if jump is not None:
            eq = dataclasses.replace(eq, jump=jump)
        out.append(eq)
        landings += [e for e in ahead if all(e is not x for x in landings)]
        if eq.audit.success or prev is None:
            prev = eq
            n_failed = 0
        else:
            n_failed += 1
            anchor = eq.extras.pop("anchor", None)
            if anchor is not None:
                prev = anchor
        if progress is not None:
            progress(k, n, eq)
    _fill_from_landings(solver, out, landings, step)
    _fill_back(solver, out, step)
    _bridge_gaps(solver, out, step)
    _annotate_falls(solver, out)
    _branch_ends(out, mu_static)
    _refine_extremes(solver, out, step, mu_static)
    return out


#: The sweep step [m] of :func:`settle`.
SETTLE_STEP = 0.005


def settle(robot: Robot, terrain, s: float, *, mu_static: float = 0.9,
           step: float = SETTLE_STEP) -> Equilibrium | None:
    """The equilibrium at ``s`` the robot reaches driving forward (+X) from the flat ground
    before the terrain: the quasi-static sweep (:func:`climb`, landings after snap-throughs
    included) from the start of its range (:func:`sweep_range`) to ``s``, its stations on the
    grid ``s - k step``, then one warm-started solve at ``s`` itself. For a station without a
    guess where putting the robot down finds no equilibrium
    (:func:`xxbot.statics.equilibrium.solve_station`). None when ``s`` is not beyond the start
    of the range by a step, or when the sweep does not reach ``s`` verified (its last station
    is then a failure, which the caller already has)."""
    s = float(s)
    s_start, _ = sweep_range(robot, terrain)
    n = math.ceil((s - s_start) / step - 1e-9)
    if n < 1:
        return None
    res = climb(robot, terrain, "ascend", step, mu_static=mu_static,
                s_range=(s - n * step, s + 0.5 * step), rear_first=False)
    last = res.stations[-1]
    if not last.audit.success:
        return None
    solver = get_solver(robot, terrain, mu_static)
    eq, jump = _advance(solver, last, s, step) if last.s != s else (last, None)
    if not eq.audit.success:
        return None
    how = (f"{eq.solver}; reached by the ascent from s = {res.stations[0].s:.4f} m "
           f"({len(res.stations)} stations of {step * 1e3:g} mm"
           f"{', the last a snap-through' if jump is not None else ''})")
    return dataclasses.replace(eq, solver=how, jump=None)


def _peak_spring(e: Equilibrium) -> tuple[float, str]:
    """The largest spring force of ``e`` and its spring (the first of equal ones), from its
    reported record when it has one (without building the spring objects)."""
    r = e.reported
    if r is not None:
        forces = r.spring_force.tolist()
        k = max(range(len(forces)), key=forces.__getitem__)
        return forces[k], r.spring_name[k]
    peak = max(e.springs, key=lambda sp: sp.force)
    return peak.force, peak.name


def summarize(stations: list[Equilibrium] | tuple[Equilibrium, ...],
              direction: str = "ascend") -> ClimbSummary:
    """Verdict and extremes of a sweep (extremes over the audited equilibria only; the margin
    over every station, as a failed station has no equilibrium to be stable in). Each extreme
    is reported at the first station that reaches it
    (:data:`~xxbot.statics.result.EXTREME_TIE`), with that station's value."""
    allst = list(stations)
    failed = [e for e in allst if not e.success and e.outcome != BETWEEN_BRANCHES]
    st = [e for e in allst if e.audit.success] or allst
    margins = np.array([e.stability.margin for e in st])
    k = first_extreme(margins, largest=False)
    spring = [(*_peak_spring(e), e.s) for e in st]
    ks = first_extreme([x[0] for x in spring], largest=True)
    torque = np.array([abs(e.drive_torque) for e in st])
    kt = first_extreme(torque, largest=True)
    fr = np.array([e.friction_required for e in st])
    kf = first_extreme(fr, largest=True)
    cl = np.array([e.clearance for e in st])
    kc = first_extreme(cl, largest=False)
    return ClimbSummary(
        climbed=not failed, n_stations=len(allst), n_failed=len(failed),
        worst_margin=float(margins[k]), worst_margin_s=float(st[k].s),
        peak_spring_force=float(spring[ks][0]), peak_spring_name=spring[ks][1],
        peak_spring_s=float(spring[ks][2]), peak_torque=float(torque[kt]),
        peak_torque_s=float(st[kt].s), peak_friction=float(fr[kf]),
        peak_friction_s=float(st[kf].s), min_clearance=float(cl[kc]),
        min_clearance_s=float(st[kc].s), n_jumps=sum(e.jump is not None for e in allst),
        failures=tuple((float(e.s), e.outcome, e.message) for e in failed),
        direction=direction,
    )
