"""The dynamic climb scenario (paper Section 5): settle on flat ground, then drive the sprocket at
a constant speed until the robot stands on the top landing or a failure is detected.

Outcomes (``SimulationResult.outcome``, the ``simulate.schema.json`` enum):

* ``climbed``: every ground wheel centre is beyond the last step edge (by ``CLIMB_MARGIN``)
  and above the top landing's level;
* ``tipped_over``: ``|pitch| > TIP_PITCH``;
* ``stalled``: the robot's centre of gravity advanced (in X, the direction of the drive) less
  than ``STALL_FRACTION``
  of the track travel the sprocket imposed over the last ``STALL_WINDOW`` seconds (longer below
  ``STALL_REFERENCE_SPEED``: the same imposed travel), both taken
  as the difference of their means over the first and the last ``STALL_SMOOTH`` seconds of
  the window (:func:`stall_check`): a robot rocking on a bogie moves A back and forth by
  centimetres, its centre of gravity much less, and the means average the rocking out;
* ``derailed``: a track hinge lies more than ``DERAIL_DISTANCE`` outside the hull of the
  wheels (the track came off), or the loop closure opened by more than 1 cm;
* ``diverged``: non-finite state or MuJoCo's bad-acceleration, -position or -velocity warning;
* ``timeout``: the duration ran out first (on flat ground: the run simply ended).

The four configurations of the paper's Figure 6 are found with the quasi-static climb's
definitions (docs/climb.md; the treads from :func:`xxbot.description.terrain.treads`, as
:mod:`xxbot.report.paper_compare` uses them): *flat ground* is the last output sample,
after settling, before the track first touches the staircase; the *k-th step* is the sample at
which the front wheel W3's centre is nearest in X to the middle of the k-th tread. The snapshot
at each is the mean over ``SNAPSHOT_WINDOW`` around it (the link-passing ripple averaged out;
for flat ground the window ends at the event, before the staircase is touched).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from xxbot.description.robot import BODY_DOF, GROUND_WHEEL_NAMES, SPRING_NAMES, Robot
from xxbot.description.terrain import Terrain, tread_middles
from xxbot.dynamics.model import ModelInfo, SimConfig, build_model
from xxbot.errors import InputError

TIP_PITCH = math.radians(75.0)
#: Stall window [s]: the default climb pauses up to about 6 s at a riser (the track slipping)
#: and then climbs on (measured: 6 s windows read it as stalled, 10 s windows kept at least
#: 0.18 of the imposed travel in the climbs, and caught the real stall at the top riser 8 s
#: after it began).
STALL_WINDOW = 10.0
#: Sprocket speed [deg/s] at which ``STALL_WINDOW`` was measured; slower drives judge a window
#: of the same imposed track travel (``STALL_WINDOW * STALL_REFERENCE_SPEED / speed``): the
#: pause at a riser is a length of track slipping, not a time (at 3 deg/s a 10 s window read
#: the pause at the second riser as a stall).
STALL_REFERENCE_SPEED = 15.0
STALL_FRACTION = 0.1
STALL_SMOOTH = 1.0
DERAIL_DISTANCE = 0.08
CLIMB_MARGIN = 0.05
SNAPSHOT_WINDOW = 0.4
EVENTS = ("flat_ground", "first_step", "second_step", "third_step")
#: A spring is counted on its bump stop within this distance [m] of its bump-stop length
#: (``min_length``): the stop is MuJoCo's soft hinge range, which yields a few tenths of a
#: millimetre under a climb's loads (S1 measured 0.2 mm past it on 100 x 340 mm stairs), and
#: 0.1 mm short of it the elastic force is within ``k * 0.1 mm`` (at most 8 N for the default
#: springs) of the force at the stop.
BUMP_STOP_TOL = 1e-4
ARM_COLUMNS = ("BFR", "BFF", "RSA", "FSA", "BRR", "BRF")  # theta2..theta7


@dataclass
class SimulationResult:
    """Result of :func:`simulate`.

    Attributes
    ----------
    success
        True when the robot climbed (or went down, ``reverse``; or, on a terrain without steps,
        drove to the end).
    outcome, message
        Named outcome and a sentence on it.
    sim_time, wall_time, real_time_factor
        Simulated seconds, wall seconds of the stepping loop (read-outs included), their ratio.
    cpu_time
        CPU seconds of this process over the same loop (``time.process_time``): on a shared
        machine ``sim_time / cpu_time`` is what the loop gives on a core of its own, where
        the wall time also counts the time other jobs held the core.
    columns
        The time series (``timeseries.csv``), one array per column, SI units in the names.
    events, snapshots
        Time of each configuration of Figure 6 (``None`` if not reached) and the Table 5-8
        quantities there.
    frames
        Animation frames: dicts ``t``, ``q`` (9 DOFs), ``links`` (hinge points ``(n, 2)``).
    springs
        Per spring (S1..S4) over the whole run: :func:`spring_extremes` (the peak elastic force
        against the force at the bump stop, the shortest length, the time on the bump stop).
    residuals
        Worst loop-closure error [m], worst penetration [m], mean relative error of the
        vertical terrain force against the weight (after settling).
    reverse
        The robot drove in reverse, rear first, down the staircase (``simulate(reverse=True)``).
    """

    success: bool
    outcome: str
    message: str
    sim_time: float
    wall_time: float
    real_time_factor: float
    speed_deg_s: float
    config: SimConfig
    info: ModelInfo
    columns: dict[str, np.ndarray]
    events: dict[str, float | None]
    snapshots: dict[str, dict[str, float]]
    frames: list[dict[str, Any]] = field(default_factory=list)
    residuals: dict[str, float] = field(default_factory=dict)
    springs: dict[str, dict[str, float | None]] = field(default_factory=dict)
    drive_start: float = 0.0
    cpu_time: float = math.nan
    reverse: bool = False

    def to_dataframe(self) -> Any:
        """The time series as a pandas DataFrame (pandas imported lazily)."""
        import pandas as pd

        return pd.DataFrame(self.columns)

    def to_dict(self) -> dict[str, Any]:
        """The ``simulate.json`` content (``shared/contracts/simulate.schema.json``)."""
        return {
            "outcome": self.outcome,
            "message": self.message,
            "success": self.success,
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "cpu_time_s": self.cpu_time,
            "real_time_factor_cpu": (self.sim_time / self.cpu_time if self.cpu_time > 0
                                     else math.nan),
            "timestep_s": self.config.timestep,
            "track_links": int(self.config.n_links),
            "sprocket_speed_deg_s": self.speed_deg_s,
            "travel": "rear_first" if self.reverse else "front_first",
            "drive_start_s": self.drive_start,
            "events": dict(self.events),
            "snapshots": {k: dict(v) for k, v in self.snapshots.items()},
            "residuals": dict(self.residuals),
            "springs": {k: dict(v) for k, v in self.springs.items()},
            "config": self.config.to_dict(),
            "track_chain_length_m": self.info.layout.length,
            "track_nominal_length_m": self.info.robot.track.nominal_length,
            "weight_N": self.info.robot.weight,
            "terrain": self.info.terrain.to_dict(),
        }


@dataclass(frozen=True)
class StallCheck:
    """Outcome of :func:`stall_check` over one window.

    Attributes
    ----------
    stalled
        True when ``moved < fraction * imposed`` (and the sprocket imposed some travel), or
        when neither the sprocket nor the robot moved at all.
    moved, imposed
        Advance of the centre of gravity [m] (X of its mean positions, positive in the direction
        of the drive; negative when it rolled back) and
        track travel imposed by the sprocket [m] (difference of the means), over the window.
    """

    stalled: bool
    moved: float
    imposed: float


def stall_check(t: np.ndarray, cog: np.ndarray, travel: np.ndarray, *, direction: float = 1.0,
                window: float = STALL_WINDOW, smooth: float = STALL_SMOOTH,
                fraction: float = STALL_FRACTION) -> StallCheck | None:
    """Did the robot stop advancing while the sprocket drove the track (the ``stalled``
    outcome)? Judged on the last ``window`` seconds of the series.

    Parameters
    ----------
    t
        Sample times [s], increasing, ``(n,)``.
    cog
        Centre of gravity of the robot ``(n, 2)`` (X, Z) [m].
    travel
        Track length the sprocket has driven since the start of driving [m], ``(n,)``
        (``|sprocket angle| * pitch radius``).
    direction
        +1 driving forward (+X), -1 in reverse.
    window, smooth, fraction
        Window [s]; the positions compared are the means over its first and last ``smooth``
        seconds (the rocking of a landing averaged out); stalled below ``fraction`` of the
        imposed travel. A rocking of amplitude ``a`` and period ``P`` leaves at most
        ``a |sin(pi smooth / P) / (pi smooth / P)|`` in each mean (0.27 a at 1.3 s, 0.83 a at
        3 s), where the end point of A kept all of it.

    Returns
    -------
    StallCheck or None
        ``None`` while the series is shorter than ``window``.
    """
    t = np.asarray(t, float)
    if len(t) < 2 or t[-1] - t[0] < window:
        return None
    j0 = int(np.searchsorted(t, t[-1] - window))
    j1 = int(np.searchsorted(t, t[j0] + smooth, side="right"))
    j2 = int(np.searchsorted(t, t[-1] - smooth))
    j1, j2 = max(j1, j0 + 1), min(j2, len(t) - 1)
    cog = np.asarray(cog, float)
    travel = np.asarray(travel, float)
    d = cog[j2:].mean(axis=0) - cog[j0:j1].mean(axis=0)
    moved = float(math.copysign(1.0, direction) * d[0])
    imposed = float(travel[j2:].mean() - travel[j0:j1].mean())
    if imposed > 1e-3:
        return StallCheck(moved < fraction * imposed, moved, imposed)
    return StallCheck(moved < 1e-3, moved, imposed)


def _hull(points: np.ndarray) -> np.ndarray:
    from scipy.spatial import ConvexHull

    return ConvexHull(points).equations


def simulate(
    robot: Robot,
    terrain: Terrain,
    *,
    speed_deg_s: float = 15.0,
    duration: float | None = None,
    config: SimConfig | None = None,
    settle_time: float = 1.0,
    sample_dt: float = 0.02,
    frame_dt: float = 0.1,
    stop_when_climbed: float = 1.0,
    x_front: float | None = None,
    progress: Callable[[float, float], None] | None = None,
    stop_after: str | None = None,
    snapshot_window: float = SNAPSHOT_WINDOW,
    reverse: bool = False,
) -> SimulationResult:
    """Settle the robot on the terrain, then drive until it climbs or fails.

    Parameters
    ----------
    robot, terrain
        The descriptions (the robot spawns on the floor before the first step edge).
    speed_deg_s
        Sprocket speed set-point [deg/s] (the paper: 15), in 0..360: the drive is forward
        (+X, towards the staircase); 0 holds the motor (a parked robot).
    duration
        Longest simulated time [s], settling included; default: settling plus three times the
        time to travel the staircase at the set speed (at least 20 s).
    config
        Model and solver settings.
    settle_time
        Time with the motor holding before driving [s].
    sample_dt, frame_dt
        Output sampling and animation frame intervals [s].
    stop_when_climbed
        Time kept simulating on the landing after the climb is detected [s].
    x_front
        X of the robot's front at spawn [m] (default: 0.15 m before the first step edge).
    progress
        Called as ``progress(t, duration)`` at every sample.
    stop_after
        One of the step configurations (``"first_step"``, ``"second_step"``,
        ``"third_step"``): end the run (outcome ``timeout``) once the front wheel W3's centre
        has passed the middle of that tread and half a snapshot window more has been
        simulated, so that the snapshot there is complete (the statics comparison needs the
        climb only up to it).
    snapshot_window
        Time [s] each snapshot averages over (default ``SNAPSHOT_WINDOW``; a slow run compared
        with the statics takes one link-passing period, ``2 pi / (n_teeth omega)``).
    reverse
        Drive in reverse (rear first, towards -X): the robot spawns on the top landing with its
        rear 0.15 m short of the last step edge (unless ``x_front`` is given) and goes down the
        staircase as it climbs it, facing up (the quasi-static default descent,
        ``climb(..., rear_first=True)``). It has made it (outcome ``climbed``, the contract's
        word) when every ground wheel is on the floor before the first riser. The Tables 5-8
        configurations are the ascent's: not looked for (``events`` all null, no snapshots).

    Returns
    -------
    SimulationResult
    """
    import mujoco
    import scipy.spatial  # noqa: F401  (used by the derailment check: imported before timing)

    cfg = config or SimConfig()
    # the scenario drives forward (+X, towards the staircase); 0 holds the motor (parked)
    if not (math.isfinite(speed_deg_s) and 0 <= speed_deg_s <= 360):
        raise InputError("speed_deg_s", "must be a number of deg/s in 0..360 (the climb drives "
                         f"forward, +X; 0 holds the motor), got {speed_deg_s!r}")
    for name, v in (("settle_time", settle_time), ("sample_dt", sample_dt),
                    ("frame_dt", frame_dt), ("stop_when_climbed", stop_when_climbed)):
        if not (math.isfinite(v) and v >= 0):
            raise InputError(name, f"must be >= 0, got {v!r}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError("duration", f"must be a positive number of seconds, got {duration!r}")
    if x_front is not None and not math.isfinite(x_front):
        raise InputError("x_front", f"must be a finite X [m], got {x_front!r}")
    if sample_dt < cfg.timestep:
        raise InputError("sample_dt", "must be at least one time step")
    if not (math.isfinite(snapshot_window) and snapshot_window >= 0):
        raise InputError("snapshot_window", f"must be >= 0, got {snapshot_window!r}")
    if stop_after is not None and stop_after not in EVENTS[1:]:
        raise InputError("stop_after", f"must be one of {EVENTS[1:]}, got {stop_after!r}")
    if not isinstance(reverse, (bool, np.bool_)):
        raise InputError("reverse", f"must be True or False, got {reverse!r}")
    if reverse and stop_after is not None:
        raise InputError("stop_after", "the step configurations are the ascent's: not with "
                         "reverse")
    q0 = None
    if x_front is not None:
        from xxbot.dynamics.model import spawn_dofs

        q0 = spawn_dofs(robot, terrain, x_front=x_front)
    elif reverse:
        q0 = reverse_spawn(robot, terrain)
    # stepped without the visual outlines (no mass, no contact: the same physics, cheaper)
    xml, info = build_model(robot, terrain, replace(cfg, visual_outlines=False), q0=q0)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    from xxbot.dynamics.readout import Reader

    rd = Reader(model, info)
    edges = rd.edges
    n_edges = len(edges)
    omega = -math.radians(speed_deg_s) if reverse else math.radians(speed_deg_s)
    v_nom = abs(omega) * rd.sprocket_R
    poly = np.asarray(terrain.polyline, float)
    top_z = float(poly[-1, 1])
    floor_z = float(poly[0, 1])
    if duration is None:
        if n_edges:
            travel = (float(info.spawn_dofs[0] - edges[0][0]) if reverse
                      else float(edges[-1][0] - info.spawn_dofs[0])) + 1.2
            duration = settle_time + max(20.0, 3.0 * travel / max(v_nom, 1e-3))
        else:
            duration = settle_time + 20.0
    if not (math.isfinite(duration) and duration > 0):
        raise InputError("duration", f"must be a positive number of seconds, got {duration!r}")
    nstep = max(1, int(round(sample_dt / cfg.timestep)))
    frame_every = max(1, int(round(frame_dt / (nstep * cfg.timestep)))) if frame_dt else 0
    rows: list[list[float]] = []
    contacts: list[Any] = []
    tensions: list[Any] = []
    frames: list[dict[str, Any]] = []
    x_first = float(edges[0][0]) if n_edges else math.inf
    x_stop = math.inf
    if stop_after is not None:
        mids = tread_middles(terrain.polyline)
        k_stop = EVENTS.index(stop_after) - 1
        if k_stop < len(mids):
            x_stop = float(mids[k_stop])
    passed_at: float | None = None
    stall_window = STALL_WINDOW
    if speed_deg_s != 0:
        stall_window *= max(1.0, STALL_REFERENCE_SPEED / abs(speed_deg_s))
    outcome, message = "timeout", ""
    climbed_at: float | None = None
    hist_t: list[float] = []
    hist_cx: list[float] = []
    hist_cz: list[float] = []
    hist_s: list[float] = []
    sprocket_angle0 = None
    wheel_names = list(GROUND_WHEEL_NAMES)
    col_names = _column_names(n_edges)
    # MuJoCo's divergence warnings (it resets the state after any of them)
    mj_bad = [int(w) for w in (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS,
                               mujoco.mjtWarning.mjWARN_BADQVEL)]
    max_closure = 0.0
    t_wall0 = time.perf_counter()
    t_cpu0 = time.process_time()
    k = 0
    while data.time < duration - 1e-9:
        driving = data.time >= settle_time - 1e-9
        data.ctrl[0] = omega if driving else 0.0
        mujoco.mj_step(model, data, nstep=nstep)
        k += 1
        if (not math.isfinite(float(data.qpos.sum()))
                or any(data.warning[w].number for w in mj_bad)):
            outcome = "diverged"
            message = (f"numerical divergence at t = {data.time:.3f} s (non-finite state or "
                       "MuJoCo's bad acceleration, position or velocity warning)")
            break
        mujoco.mj_rnePostConstraint(model, data)
        q = rd.dofs(data)
        L, F, Fd = rd.springs_state(data)
        contacts.append(rd.terrain_contacts(data))  # assigned to channels after the loop
        tensions.append(rd.tension_sample(data))  # the span tensions after the loop
        dr = rd.drive(data)
        closure = rd.closure_error(data)
        max_closure = max(max_closure, closure)
        centers = rd.wheel_centers(data)
        cog = _cog(rd, data)
        row = [data.time, q[0], q[1], math.degrees(q[2])]
        row += [math.degrees(q[BODY_DOF[a]]) for a in ARM_COLUMNS]
        row += L.tolist() + F.tolist() + Fd.tolist()
        row += [dr["motor_torque_Nm"], dr["sprocket_speed_deg_s"],
                dr["speed_m_s"], dr["slip"], closure, cog[0], cog[1],
                float(centers[2, 0]), float(centers[7, 0])]
        rows.append(row)
        if frame_every and (k - 1) % frame_every == 0:
            frames.append({"t": float(data.time), "q": q.copy(),
                           "links": rd.link_points(data)})
        if progress is not None:
            progress(float(data.time), float(duration))
        # ---- failure / success detection (after settling)
        if not driving:
            continue
        if sprocket_angle0 is None:
            sprocket_angle0 = float(data.qpos[rd.q_sprocket])
        hist_t.append(float(data.time))
        hist_cx.append(cog[0])
        hist_cz.append(cog[1])
        hist_s.append(abs(float(data.qpos[rd.q_sprocket]) - sprocket_angle0) * rd.sprocket_R)
        if abs(q[2]) > TIP_PITCH:
            outcome = "tipped_over"
            message = (f"tipped over at t = {data.time:.2f} s: pitch "
                       f"{math.degrees(q[2]):.1f} deg")
            break
        if closure > 0.01:
            outcome = "derailed"
            message = f"the track loop opened by {closure * 1e3:.1f} mm at t = {data.time:.2f} s"
            break
        if k % 25 == 0:
            ring = _wheel_ring(centers, rd.radii)
            eqs = _hull(ring)
            pts = rd.link_points(data)
            outside = (pts @ eqs[:, :2].T + eqs[:, 2]).max(axis=1)
            worst = float(outside.max())
            if worst > DERAIL_DISTANCE:
                outcome = "derailed"
                message = (f"the track came off the wheels at t = {data.time:.2f} s (a hinge "
                           f"{worst * 1e3:.0f} mm outside the wheels)")
                break
        if k % 25 == 0 and hist_t[-1] - hist_t[0] > stall_window:
            n_w = int(stall_window / (nstep * cfg.timestep)) + 2
            sc = stall_check(np.asarray(hist_t[-n_w:]),
                             np.column_stack((hist_cx[-n_w:], hist_cz[-n_w:])),
                             np.asarray(hist_s[-n_w:]), direction=1.0 if omega >= 0 else -1.0,
                             window=stall_window)
            if sc is not None and sc.stalled and sc.imposed > 1e-3:
                outcome = "stalled"
                message = (f"stalled at t = {data.time:.2f} s: the centre of gravity moved "
                           f"{sc.moved * 1e3:.0f} mm while the sprocket drove "
                           f"{sc.imposed * 1e3:.0f} mm of track in the last {stall_window:g} s")
                break
            if sc is not None and sc.stalled and omega != 0:
                outcome = "stalled"
                message = (f"stalled at t = {data.time:.2f} s: the motor cannot turn the "
                           f"sprocket (torque limit {cfg.max_torque:g} N m)")
                break
        if n_edges and climbed_at is None:
            gw = centers[2:8]
            if reverse:
                there = ((gw[:, 0] < edges[0][0] - CLIMB_MARGIN).all()
                         and (gw[:, 1] < edges[0][1]).all())
            else:
                there = (gw[:, 0] > edges[-1][0] + CLIMB_MARGIN).all() and (gw[:, 1] > top_z).all()
            if there:
                climbed_at = float(data.time)
        if climbed_at is not None and data.time >= climbed_at + stop_when_climbed:
            break
        if passed_at is None and centers[2, 0] >= x_stop:
            passed_at = float(data.time)
        if passed_at is not None and data.time >= passed_at + 0.5 * snapshot_window + sample_dt:
            message = f"stopped after the {stop_after.replace('_', ' ')} configuration"
            break
    cols = _columns(rows, rd.terrain_forces_batch(contacts), rd.span_tensions_batch(tensions),
                    col_names, n_edges)
    wall = time.perf_counter() - t_wall0  # the read-outs of the samples included
    cpu = time.process_time() - t_cpu0
    sim_time = float(data.time)
    if climbed_at is not None and outcome == "timeout":
        outcome = "climbed"
        steps = f"{n_edges} step{'' if n_edges == 1 else 's'}"
        message = (f"descended {steps} rear first: all ground wheels on the floor at "
                   f"t = {climbed_at:.2f} s" if reverse else
                   f"climbed {steps}: all ground wheels on the top landing at "
                   f"t = {climbed_at:.2f} s")
    elif outcome == "timeout" and passed_at is not None:
        pass
    elif outcome == "timeout":
        dist = float(cols["x_m"][-1] - cols["x_m"][0]) if rows else 0.0
        message = (f"duration {duration:g} s reached; A travelled {dist:.3f} m in X"
                   + ("" if n_edges == 0 else " without reaching the "
                      + ("floor" if reverse else "top landing")))
    success = outcome == "climbed" or (outcome == "timeout" and n_edges == 0)
    events = (dict.fromkeys(EVENTS) if reverse
              else _find_events(cols, terrain, settle_time, x_first, floor_z))
    snapshots = _snapshots(cols, events, n_edges, snapshot_window)
    after = cols["t_s"] >= settle_time if rows else np.zeros(0, bool)
    w = robot.weight
    resid = {
        "max_closure_error_m": max_closure,
        "max_penetration_m": float(cols["max_penetration_m"].max()) if rows else 0.0,
        "mean_vertical_force_over_weight": (float(np.mean(cols["Fz_total_N"][after]) / w)
                                            if after.any() else math.nan),
    }
    _ = wheel_names
    springs = spring_extremes(cols, robot) if rows else {}
    return SimulationResult(
        success=success, outcome=outcome, message=message, sim_time=sim_time, wall_time=wall,
        real_time_factor=sim_time / wall if wall > 0 else math.inf, speed_deg_s=speed_deg_s,
        config=cfg, info=info, columns=cols, events=events, snapshots=snapshots,
        frames=frames, residuals=resid, drive_start=settle_time, cpu_time=cpu,
        reverse=bool(reverse), springs=springs)


def spring_extremes(columns: dict[str, np.ndarray], robot: Robot, *,
                    tol: float = BUMP_STOP_TOL) -> dict[str, dict[str, float | None]]:
    """Per spring of ``robot``, from the time series ``columns`` (``t_s``, ``L<i>_m``,
    ``F_el<i>_N`` of spring ``S<i>``): the peak elastic force
    ``peak_force_N`` (eq. 10 at the shortest sampled length; the bump stop's own reaction is
    not in it), the force at the bump stop ``bump_stop_force_N`` (``F0 + k (L_max - L_min)``,
    the quasi-static envelope's limit), the shortest length ``min_length_m`` against
    ``bump_stop_length_m``, and the time on the bump stop ``on_bump_stop_s`` (samples within
    ``tol`` of it, each counted for the median sample interval) with the first such sample's
    time ``first_on_bump_stop_t_s`` (None if never).

    The quasi-static climb fails a station with a spring on its bump stop
    (``spring_bottomed_out``); the dynamic outcome (``climbed`` or not) does not look at the
    springs, so this is what says whether a dynamic climb bottomed the suspension."""
    t = np.asarray(columns["t_s"], dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    out: dict[str, dict[str, float | None]] = {}
    for i, name in enumerate(SPRING_NAMES, start=1):
        sp = robot.spring(name)
        length = np.asarray(columns[f"L{i}_m"], dtype=float)
        force = np.asarray(columns[f"F_el{i}_N"], dtype=float)
        on = np.nonzero(length <= sp.min_length + tol)[0]
        out[sp.name] = {
            "peak_force_N": float(force.max()),
            "bump_stop_force_N": float(sp.preload
                                       + sp.stiffness * (sp.max_length - sp.min_length)),
            "min_length_m": float(length.min()),
            "bump_stop_length_m": float(sp.min_length),
            "on_bump_stop_s": float(len(on) * dt),
            "first_on_bump_stop_t_s": float(t[on[0]]) if len(on) else None,
        }
    return out


def springs_on_bump_stop(springs: dict[str, dict[str, Any]]) -> list[str]:
    """The springs of a run's :func:`spring_extremes` (or of ``simulate.json``'s ``springs``)
    that reached their bump stop, in its order."""
    return [name for name, v in springs.items() if v.get("first_on_bump_stop_t_s") is not None]


def bump_stop_words(springs: dict[str, dict[str, float | None]]) -> str:
    """One line on the springs that reached their bump stop in a run (:func:`spring_extremes`):
    ``"S1 0.42 s from t = 42.62 s, S4 0.10 s from t = 50.86 s"``, or ``"none"``."""
    hit = springs_on_bump_stop(springs)
    if not hit:
        return "none"
    return ", ".join(f"{name} {springs[name]['on_bump_stop_s']:.2f} s from t = "
                     f"{springs[name]['first_on_bump_stop_t_s']:.2f} s" for name in hit)


def reverse_spawn(robot: Robot, terrain: Terrain) -> np.ndarray:
    """The spawn DOFs of a descent in reverse (:func:`simulate` with ``reverse``): on the top
    landing, facing up the stairs (+X), the robot's rear 0.15 m short of the last step edge."""
    from xxbot.dynamics.model import SPAWN_GAP, spawn_dofs

    step_edges = terrain.step_edges
    if not len(step_edges):
        raise InputError("reverse", "needs a terrain with step edges to go down")
    xa = robot.wheel("W1").center[0]
    rear = xa - min(w.center[0] - w.radius for w in robot.wheels)
    return spawn_dofs(robot, terrain, x_A=float(step_edges[-1][0]) + SPAWN_GAP + rear)


def _wheel_ring(centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = centers[:, None, :] + radii[:, None, None] * np.stack([np.cos(a), np.sin(a)], 1)
    return ring.reshape(-1, 2)


def _cog(rd: Any, data: Any) -> tuple[float, float]:
    c = data.subtree_com[0]  # world body: the whole model incl. the track
    return float(c[0]), float(c[2])


def _columns(rows: list[list[float]], tf: dict[str, np.ndarray],
             tensions: tuple[np.ndarray, np.ndarray], names: list[str],
             n_edges: int) -> dict[str, np.ndarray]:
    """The time series in the order of ``names``: the per-sample rows, the terrain channels
    of :meth:`~xxbot.dynamics.readout.Reader.terrain_forces_batch` and the span tensions of
    :meth:`~xxbot.dynamics.readout.Reader.span_tensions_batch`."""
    arr = np.array(rows, float).reshape(len(rows), len(_ROW_COLUMNS))
    got = {n: arr[:, i] for i, n in enumerate(_ROW_COLUMNS)}
    for i in range(6):
        got[f"N{i + 3}_N"] = tf["wheel"][:, i]
    for i in range(n_edges):
        got[f"N_C{i + 1}_N"] = tf["edge"][:, i]
    got.update({"N_span_N": tf["span"], "Fz_total_N": tf["fz"], "Fx_total_N": tf["fx"],
                "max_penetration_m": tf["max_penetration"], "off_floor_N": tf["off_floor"],
                "T_up_N": tensions[0], "T_down_N": tensions[1]})
    return {n: np.ascontiguousarray(got[n]) for n in names}


def _column_names(n_edges: int) -> list[str]:
    names = ["t_s", "x_m", "z_m", "pitch_deg"]
    names += [f"theta{i + 2}_{a}_deg" for i, a in enumerate(ARM_COLUMNS)]
    names += [f"L{i}_m" for i in range(1, 5)]
    names += [f"F_el{i}_N" for i in range(1, 5)]
    names += [f"F_damp{i}_N" for i in range(1, 5)]
    names += [f"N{i}_N" for i in range(3, 9)]
    names += [f"N_C{i}_N" for i in range(1, n_edges + 1)]
    names += ["N_span_N", "Fz_total_N", "Fx_total_N", "T_up_N", "T_down_N",
              "motor_torque_Nm", "sprocket_speed_deg_s", "speed_m_s", "track_slip",
              "closure_error_m", "max_penetration_m", "cog_x_m", "cog_z_m", "off_floor_N",
              "W3_x_m", "W8_x_m"]
    return names


#: Columns the batch read-outs fill after the loop (the terrain channels, the span tensions;
#: the step edges' ``N_C..`` too): the others are the per-sample rows, in the same order.
_BATCH_COLUMNS = frozenset(["N3_N", "N4_N", "N5_N", "N6_N", "N7_N", "N8_N", "N_span_N",
                            "Fz_total_N", "Fx_total_N", "T_up_N", "T_down_N",
                            "max_penetration_m", "off_floor_N"])
_ROW_COLUMNS = tuple(n for n in _column_names(0) if n not in _BATCH_COLUMNS)


def _find_events(cols: dict[str, np.ndarray], terrain: Terrain, settle: float,
                 x_first: float, floor_z: float) -> dict[str, float | None]:
    out: dict[str, float | None] = dict.fromkeys(EVENTS)
    if not len(cols.get("t_s", [])):
        return out
    t = cols["t_s"]
    after = t >= settle
    touched = cols["off_floor_N"] > 1.0
    idx = np.nonzero(after)[0]
    if len(idx):
        first_touch = np.nonzero(after & touched)[0]
        if len(first_touch):
            j = first_touch[0] - 1
            out["flat_ground"] = float(t[j]) if j >= idx[0] else None
        else:
            out["flat_ground"] = float(t[idx[len(idx) // 2]])
    if not np.isfinite(x_first):
        return out
    mids = tread_middles(terrain.polyline)
    xw3 = cols["W3_x_m"]
    for k, name in enumerate(EVENTS[1:]):
        if k >= len(mids):
            break
        xm = mids[k]
        sel = np.nonzero(after)[0]
        if not len(sel) or xw3[sel].max() < xm:
            continue
        j = sel[int(np.argmin(np.abs(xw3[sel] - xm)))]
        out[name] = float(t[j])
    return out


def _snapshots(cols: dict[str, np.ndarray], events: dict[str, float | None],
               n_edges: int, window: float = SNAPSHOT_WINDOW) -> dict[str, dict[str, float]]:
    keys = [f"F_el{i}_N" for i in range(1, 5)] + [f"N{i}_N" for i in range(3, 9)]
    keys += [f"N_C{i}_N" for i in range(1, n_edges + 1)]
    keys += ["N_span_N", "T_up_N", "T_down_N", "Fz_total_N", "motor_torque_Nm", "pitch_deg",
             "x_m", "z_m"] + [f"L{i}_m" for i in range(1, 5)]
    keys += [f"theta{i + 2}_{a}_deg" for i, a in enumerate(ARM_COLUMNS)]
    out = {}
    t = cols["t_s"]
    for name, te in events.items():
        if te is None:
            continue
        if name == "flat_ground":  # before the first touch: a window ending at the event
            sel = (t <= te + 1e-9) & (t >= te - window - 1e-9)
        else:
            sel = np.abs(t - te) <= 0.5 * window + 1e-9
        snap = {"t_s": float(te), "x_event_m": float(np.interp(te, t, cols["x_m"]))}
        for kk in keys:
            snap[kk] = float(np.mean(cols[kk][sel]))
        out[name] = snap
    return out
