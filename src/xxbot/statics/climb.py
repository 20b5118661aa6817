"""The quasi-static climb: a sweep of equilibria from flat ground over the stairs (paper Section 4).

Station coordinate: ``s`` = X of the sprocket centre A (the DOF ``x_A``). It grows steadily while
the robot drives, also where the paper's coordinate (eq. 2: the X of the W3 centre) is held back
by a riser, so the equilibrium branch is continuous in ``s`` wherever the physics is.

Stations are ``s_k = s_0 + k * step`` with ``s_0`` on a 10 mm grid, so sweeps with 1, 2, 5 or
10 mm steps share their stations. Each station is solved by Newton warm-started from the previous
one (pose, active set, multipliers). The branch is followed continuously: when the solve from
the previous station fails or lands far away, the step is halved (down to step / 16) to follow the
branch as far as it goes. If it ends (the front wheel stopped by a riser, the robot pitching over
a nosing, a wheel dropping off a tread), the sweep records a snap-through on the first station
after it (``jump``: where it happened, the pitch change and the potential energy released) and
continues on the branch the robot falls to (found by minimising the energy from the last pose
of the old branch). Nothing is skipped: every station is reported, with its outcome. After a
failed station the sweep follows the branch again from the last verified one (a bounded
continuation, :data:`RETRY_FAILED`), trying the energy-minimisation restart now and then.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from xxbot.description.robot import Robot
from xxbot.errors import InputError
from xxbot.statics.equilibrium import (
    StationSolver,
    WarmStart,
    _safe_solve,
    build_equilibrium,
    get_solver,
    solver_solve,
)
from xxbot.statics.result import ClimbResult, ClimbSummary, Equilibrium, Jump

#: Smallest sub-step used to follow a branch to its end [m] (and at least step / 16).
MIN_SUBSTEP = 1e-4
#: After a failed station the branch is followed again from the last verified one (a bounded
#: continuation) for this many failed stations, then on every RETRY_EVERY-th only, with the
#: energy-minimisation restart on every (2 RETRY_EVERY)-th: a long failed stretch (stairs too
#: steep) stays cheap.
RETRY_FAILED = 3
RETRY_EVERY = 6
#: Margin before the first / after the last terrain feature [m].
END_MARGIN = 0.05


def default_staircase(direction: str = "ascend"):
    """The paper's staircase: 140 mm rise, 250 mm run, 4 steps (Section 4)."""
    from xxbot.description.terrain import Terrain

    return Terrain.staircase(0.14, 0.25, 4, direction="up" if direction == "ascend" else "down")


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


def _energy_released(before: Equilibrium | None, end: Equilibrium, after: Equilibrium) -> float:
    """Potential energy released by a snap-through, compared at the same station: the old
    branch's energy extrapolated from its last station ``end`` to ``after.s`` along the branch
    (its slope dE/ds from ``before`` and ``end``: the drive's work per unit advance), minus the
    new branch's energy at ``after.s`` [J]. Without ``before`` the slope is taken as zero."""
    slope = 0.0
    if before is not None and before.audit.success and before.s != end.s:
        slope = (end.energy - before.energy) / (end.s - before.s)
    return float(end.energy + slope * (after.s - end.s) - after.energy)


def _land(solver: StationSolver, warm: WarmStart, s: float) -> Equilibrium:
    """The branch the robot falls to at ``s`` from the last pose of the ended branch.

    Candidates: Newton from the last pose with its multipliers (the nearest equilibrium), and
    Newton from the energy minimum that SLSQP reaches from that pose. The first successful
    (verified and stable) one is taken; a minimum where the robot balances on one support
    (it rolled over) is not a landing."""
    q0 = warm.q.copy()
    q0[0] = s
    near = solver_solve(solver, s, WarmStart(q0, warm.active, dict(warm.lam)),
                        allow_fallback=False)
    if near.success:
        return near
    qf = solver.fallback(q0, s)
    if qf is not None:
        act = solver.start_set(qf)
        x, act2, ev, ok, it, msg = _safe_solve(solver, qf, act, s, None)
        if ok:
            low = build_equilibrium(solver, s, x, act2, ev, ok, it, msg, "fallback")
            if low.success or not near.audit.success:
                return low
    return near


def _advance(solver: StationSolver, prev: Equilibrium, s: float, step: float,
             n_failed: int = 0, before: Equilibrium | None = None):
    """Solve at ``s`` following the branch of ``prev``; returns (eq, jump or None).

    ``n_failed`` consecutive stations before this one failed: the branch is followed again
    from the last verified station with a bounded number of solves (see :data:`RETRY_FAILED`);
    where it gets part of the way, the next station starts from there (``extras["anchor"]``).
    ``before``: the branch's station before ``prev`` (for the energy released by a
    snap-through), if any."""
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
    a_eq, b_eq = prev, before
    h = (s - prev.s) / 2
    while budget > 0:
        budget -= 1
        t = a_eq.s + h
        if (h > 0 and t >= s) or (h < 0 and t <= s):
            t = s
        e = solver_solve(solver, t, a_eq.extras["warm"], allow_fallback=False)
        if e.audit.success and _continuous(a_eq, e, t - a_eq.s):
            if t == s:
                return e, None
            a_eq, b_eq = e, a_eq
            h *= 2
            continue
        h /= 2
        if abs(h) < max(MIN_SUBSTEP, step / 16):
            break
    if n_failed > 0:
        if n_failed % (2 * RETRY_EVERY) == 0:
            eq = solver_solve(solver, s, warm, allow_fallback=True)
        if not eq.audit.success and a_eq is not prev:
            # the branch went on part of the way: the next station starts from there
            eq.extras["anchor"] = a_eq
        return eq, None
    # the branch ends at a_eq.s: land on the new one at s
    new = _land(solver, a_eq.extras["warm"], s)
    if _continuous(a_eq, new, s - a_eq.s):
        return new, None
    where, point = _describe(a_eq, new)
    jump = Jump(s_before=a_eq.s, s_after=s, pitch_change=new.pitch - a_eq.pitch,
                energy_released=_energy_released(b_eq, a_eq, new), where=where, point=point)
    return new, jump


def climb(robot: Robot, terrain=None, direction: str = "ascend", step: float = 0.005,
          progress: Callable[[int, int, Equilibrium], None] | None = None, *,
          mu_static: float = 0.9, s_range: tuple[float, float] | None = None) -> ClimbResult:
    """Sweep the quasi-static equilibrium over a terrain.

    Parameters
    ----------
    robot
        The half-vehicle.
    terrain
        A :class:`~xxbot.description.terrain.Terrain` (sharp nosings); default the paper's
        staircase (140 mm x 250 mm, 4 steps), up or down with ``direction``. A staircase built
        going up is mirrored for ``direction="descend"``.
    direction
        ``"ascend"`` or ``"descend"`` (the robot always travels towards +X).
    step
        Sweep step in ``s`` [m] (0.005 by default).
    progress
        Called as ``progress(k, n, station)`` after each station.
    mu_static
        Static friction coefficient for the ``friction_exceeded`` flag (Table 4: 0.9).
    s_range
        ``(s_start, s_end)`` [m] instead of :func:`sweep_range`.

    Returns
    -------
    ClimbResult
        Every station, in order, with its outcome, and a summary.

    Raises
    ------
    InputError
        Unknown direction, non-positive or non-finite step, bad range.
    """
    if direction not in ("ascend", "descend"):
        raise InputError("direction", f"must be 'ascend' or 'descend', got {direction!r}")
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
    if s_range is None:
        s0, s1 = sweep_range(robot, terrain)
    else:
        s0, s1 = (float(v) for v in s_range)
        if not (math.isfinite(s0) and math.isfinite(s1) and s1 > s0):
            raise InputError("s_range", f"must be two finite numbers, start < end, got {s_range}")
    n = int(math.floor((s1 - s0) / step + 1e-9)) + 1
    stations_s = s0 + step * np.arange(n)
    solver = get_solver(robot, terrain, mu_static)
    t0 = time.perf_counter()
    out: list[Equilibrium] = []
    prev: Equilibrium | None = None
    n_failed = 0
    for k, s in enumerate(stations_s):
        s = float(s)
        if prev is None:
            eq = solver_solve(solver, s, None)
            jump = None
        else:
            before = (out[-2] if len(out) >= 2 and out[-1] is prev and prev.jump is None
                      else None)
            eq, jump = _advance(solver, prev, s, step, n_failed, before)
        if jump is not None:
            import dataclasses

            eq = dataclasses.replace(eq, jump=jump)
        out.append(eq)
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
    wall = time.perf_counter() - t0
    summary = summarize(out)
    msg = str(summary)
    return ClimbResult(robot=robot, terrain=terrain, direction=direction, step=step,
                       stations=tuple(out), success=summary.climbed, message=msg,
                       summary=summary, terrain_polyline=np.asarray(terrain.polyline).copy(),
                       wall_time=wall, mu_static=mu_static)


def summarize(stations: list[Equilibrium] | tuple[Equilibrium, ...]) -> ClimbSummary:
    """Verdict and extremes of a sweep (extremes over the audited equilibria only; the margin
    over every station, as a failed station has no equilibrium to be stable in)."""
    allst = list(stations)
    failed = [e for e in allst if not e.success]
    st = [e for e in allst if e.audit.success] or allst
    margins = np.array([e.stability.margin for e in st])
    k = int(np.argmin(margins))
    spring = [(max(s.force for s in e.springs), max(e.springs, key=lambda s: s.force).name, e.s)
              for e in st]
    ks = int(np.argmax([x[0] for x in spring]))
    torque = np.array([abs(e.drive_torque) for e in st])
    kt = int(np.argmax(torque))
    fr = np.array([e.friction_required for e in st])
    kf = int(np.argmax(fr))
    cl = np.array([e.clearance for e in st])
    kc = int(np.argmin(cl))
    return ClimbSummary(
        climbed=not failed, n_stations=len(allst), n_failed=len(failed),
        worst_margin=float(margins[k]), worst_margin_s=float(st[k].s),
        peak_spring_force=float(spring[ks][0]), peak_spring_name=spring[ks][1],
        peak_spring_s=float(spring[ks][2]), peak_torque=float(torque[kt]),
        peak_torque_s=float(st[kt].s), peak_friction=float(fr[kf]),
        peak_friction_s=float(st[kf].s), min_clearance=float(cl[kc]),
        min_clearance_s=float(st[kc].s), n_jumps=sum(e.jump is not None for e in allst),
        failures=tuple((float(e.s), e.outcome, e.message) for e in failed),
    )
