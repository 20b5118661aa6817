"""Two models, one answer: the dynamic climb at a slow sprocket speed against the quasi-static
solution at the same station, at the four configurations of the paper's Figure 6 (issue 4,
docs/dynamics.md "Two models, one answer").

The dynamic snapshot at each configuration (:mod:`xxbot.dynamics.simulate`: W3's centre nearest
the middle of the k-th tread) is the mean over one link-passing period ``2 pi / (n_teeth
omega)`` (the polygon ripple of the chain on the sprocket averaged out); the statics is
:func:`xxbot.statics.equilibrium.solve_station` at that snapshot's mean ``x_A``
(:func:`xxbot.dynamics.output.statics_at_snapshots`; the first of :data:`STATION_OFFSETS`
around it that verifies). Compared, where the statics verifies:

* pitch ``theta1`` [deg];
* each spring S1..S4 (eq. 10): its elastic force when it is on its elastic range in both models;
  its length when it rests on a stop in either (the statics then reports the spring's force
  less the stop's reaction, the dynamics the elastic force of the tendon: the forces are not the
  same quantity, the state is);
* the split of the load: the ground wheels' share (N3..N8) and the step edges' share (every
  nosing touching the track) of the total vertical terrain force;
* the belt tensions ``T_up``, ``T_down``;
* the sum of the vertical terrain forces against the weight (at each snapshot, and on average
  over the whole run after settling).

The tolerances (:class:`Tolerances`) are set from measurements with the default design
(docs/dynamics.md gives the numbers and why the models differ).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from xxbot.description.robot import Robot
from xxbot.description.terrain import Terrain
from xxbot.dynamics.model import SimConfig
from xxbot.dynamics.simulate import EVENTS, SimulationResult
from xxbot.errors import InputError

#: Sprocket speed of the comparison [deg/s]: a third of the paper's 15 deg/s. Measured (default
#: design, paper staircase): from 15 to 7.5 deg/s the snapshots change by up to 0.17 W
#: (F_el2 at the third step), from 7.5 to 5 deg/s by 0.02 W at flat ground and the first and
#: third steps (docs/dynamics.md).
SLOW_SPEED_DEG_S = 5.0
#: Fewest configurations that must compare (the statics verifying there) for a pass.
MIN_CONFIGURATIONS = 3
#: Stations tried for the statics, relative to x_A at the event [m] (well inside the dynamic
#: snapshot's window: one link period is 68 mm of travel): flat ground the first that
#: verifies; a step configuration the verified one whose W3 is nearest the tread middle.
STATION_OFFSETS = (0.0, -0.005, 0.005, -0.01, 0.01)
#: A dynamic spring this close to ``max_length`` or ``min_length`` [m] rests on its stop.
STOP_BAND = 0.001


@dataclass(frozen=True)
class Tolerances:
    """Largest dynamic - static difference accepted at a configuration (SI; ``*_W`` as a
    fraction of the weight ``W``). The defaults hold at flat ground and the second and third
    steps; "measured" is the largest difference there in five runs of the default design
    (5 deg/s, the spawn moved by +-1 mm, 3 and 7.5 deg/s; the statics of 8ff3358;
    docs/dynamics.md).

    Attributes
    ----------
    pitch_deg
        Pitch theta1 [deg] (measured up to 3.8 deg).
    spring_W
        Force of S1, S3, S4 on their elastic range in both models (measured up to 0.12 W).
    tensioner_W
        Force of S2, the rear swing arm's spring that tensions the track (measured up to
        0.51 W: the chain of the nominal length is tighter than the thin belt).
    stop_length_m
        Length of a spring resting on a stop in either model [m] (measured up to 8.8 mm).
    share
        Ground wheels' and step edges' shares of the vertical terrain force [-] (measured up
        to 0.01 at flat ground and the third step, 0.10 with the statics before 8ff3358; the
        second step: :data:`TOLERANCES`).
    tension_W
        ``T_up`` and ``T_down`` (measured up to 0.14 W).
    vertical_sum
        Relative error of the sum of the vertical terrain forces against the weight, at each
        snapshot and on average over the run (the issue's 2 %).
    """

    pitch_deg: float = 6.0
    spring_W: float = 0.15
    tensioner_W: float = 0.7
    stop_length_m: float = 0.012
    share: float = 0.25
    tension_W: float = 0.2
    vertical_sum: float = 0.02

    def __post_init__(self) -> None:
        for k, v in asdict(self).items():
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(k, f"must be a positive number, got {v!r}")


#: The tolerances at each configuration. The first step's are wider: the models differ most
#: there (docs/dynamics.md: the track resting on the first nosing carries more of the load than
#: the thin belt, the sprocket pulls harder; measured S2 0.52 W, shares 0.23, T_down 0.26 W,
#: S1's length 9.9 mm, in the one run of five where the statics verified near that station).
#: At the second step the shares are wider: the robot surges forward there and the dynamic
#: wheels' share alone ranges from 0.00 to 0.27 between runs (measured against the statics up
#: to 0.26).
TOLERANCES: dict[str, Tolerances] = {
    "flat_ground": Tolerances(),
    "first_step": Tolerances(tensioner_W=0.9, share=0.35, tension_W=0.45),
    "second_step": Tolerances(share=0.35),
    "third_step": Tolerances(),
}


@dataclass(frozen=True)
class Row:
    """One compared quantity at one configuration."""

    event: str
    quantity: str
    dynamic: float
    static: float
    tolerance: float

    @property
    def difference(self) -> float:
        return self.dynamic - self.static

    @property
    def ok(self) -> bool:
        return math.isfinite(self.difference) and abs(self.difference) <= self.tolerance


@dataclass
class StaticsAgreement:
    """Result of :func:`compare_with_statics`.

    Attributes
    ----------
    success
        Every compared quantity within its tolerance, at least ``min_configurations``
        configurations compared, and the run's mean vertical force within ``vertical_sum``
        of the weight.
    message
        A sentence on it (the failing quantities named).
    rows
        The comparisons (:class:`Row`).
    compared, not_compared
        Configurations compared; configurations not compared ``{event: reason}`` (not
        reached by the dynamics, or the statics did not verify there).
    residuals
        ``mean_vertical_force_over_weight`` of the run and, per quantity, the largest
        ``|difference| / tolerance``.
    simulation
        The dynamic run (:class:`~xxbot.dynamics.simulate.SimulationResult`) when
        :func:`slow_comparison` made it.
    """

    success: bool
    message: str
    rows: list[Row]
    compared: list[str]
    not_compared: dict[str, str]
    residuals: dict[str, float]
    tolerances: dict[str, Tolerances]
    simulation: SimulationResult | None = field(default=None, repr=False)

    def failures(self) -> list[Row]:
        return [r for r in self.rows if not r.ok]

    def to_dataframe(self) -> Any:
        """One row per compared quantity (pandas imported lazily)."""
        import pandas as pd

        return pd.DataFrame([{"event": r.event, "quantity": r.quantity, "dynamic": r.dynamic,
                              "static": r.static, "difference": r.difference,
                              "tolerance": r.tolerance, "ok": r.ok} for r in self.rows])

    def to_dict(self) -> dict[str, Any]:
        return {"success": self.success, "message": self.message,
                "compared": list(self.compared), "not_compared": dict(self.not_compared),
                "residuals": dict(self.residuals),
                "tolerances": {k: asdict(v) for k, v in self.tolerances.items()},
                "rows": [{"event": r.event, "quantity": r.quantity, "dynamic": r.dynamic,
                          "static": r.static, "difference": r.difference,
                          "tolerance": r.tolerance, "ok": r.ok} for r in self.rows]}


def link_period(n_teeth: int, speed_deg_s: float) -> float:
    """Time [s] for one link to pass the sprocket: ``2 pi / (n_teeth omega)``."""
    if n_teeth < 1 or not math.isfinite(speed_deg_s) or speed_deg_s == 0:
        raise InputError("speed_deg_s", f"must be finite and non-zero, got {speed_deg_s!r}")
    return 2.0 * math.pi / (n_teeth * math.radians(abs(speed_deg_s)))


def _on_stop(robot: Robot, spring: str, length: float) -> bool:
    s = robot.spring(spring)
    return length >= s.max_length - STOP_BAND or length <= s.min_length + STOP_BAND


def compare_with_statics(result: SimulationResult,
                         statics: Mapping[str, Mapping[str, Any]] | None = None, *,
                         tolerances: Tolerances | Mapping[str, Tolerances] | None = None,
                         min_configurations: int = MIN_CONFIGURATIONS) -> StaticsAgreement:
    """Compare the snapshots of a dynamic run with the quasi-static solution at the same
    stations (module docstring).

    Parameters
    ----------
    result
        A dynamic run (slow: :func:`slow_comparison`).
    statics
        :func:`xxbot.dynamics.output.statics_at_snapshots` of ``result`` (computed when None).
    tolerances
        :class:`Tolerances` for every configuration, or one per configuration (default
        :data:`TOLERANCES`, the measured ones).
    min_configurations
        Fewest configurations that must compare.

    Returns
    -------
    StaticsAgreement
    """
    from xxbot.dynamics.output import statics_at_snapshots

    if tolerances is None:
        tols = dict(TOLERANCES)
    elif isinstance(tolerances, Tolerances):
        tols = dict.fromkeys(EVENTS, tolerances)
    else:
        tols = {e: tolerances.get(e, TOLERANCES[e]) for e in EVENTS}
    if statics is None:
        statics = statics_at_snapshots(result, STATION_OFFSETS, by_configuration=True)
    robot = result.info.robot
    W = robot.weight
    rows: list[Row] = []
    compared: list[str] = []
    skipped: dict[str, str] = {}
    for ev in EVENTS:
        snap = result.snapshots.get(ev)
        st = statics.get(ev)
        if snap is None:
            skipped[ev] = "not reached by the dynamic run"
            continue
        if st is None or not st.get("_success"):
            skipped[ev] = f"statics not verified: {(st or {}).get('_message', 'not solved')}"
            continue
        compared.append(ev)
        tol = tols[ev]
        rows.append(Row(ev, "pitch_deg", snap["pitch_deg"], st["_pitch_deg"], tol.pitch_deg))
        for i in range(1, 5):
            name = f"S{i}"
            L_dyn, L_st = snap[f"L{i}_m"], st[f"_L{i}_m"]
            stat_on_stop = abs(st.get(f"_stop_force{i}_N") or 0.0) > 1e-6
            if stat_on_stop or _on_stop(robot, name, L_dyn):
                rows.append(Row(ev, f"L{i}_m", L_dyn, L_st, tol.stop_length_m))
            else:
                t = (tol.tensioner_W if name == "S2" else tol.spring_W) * W
                rows.append(Row(ev, f"F_el{i}_N", snap[f"F_el{i}_N"], st[f"F_el{i}"], t))
        fz = snap["Fz_total_N"]
        wheels = sum(snap[f"N{i}_N"] for i in range(3, 9))
        edges = sum(v for k, v in snap.items() if k.startswith("N_C"))
        st_fz = st["_Fz_N"]
        rows.append(Row(ev, "wheel_share", wheels / fz, st["_N_wheels_N"] / st_fz, tol.share))
        rows.append(Row(ev, "edge_share", edges / fz, st["_N_edges_N"] / st_fz, tol.share))
        rows.append(Row(ev, "T_up_N", snap["T_up_N"], st["T_up"], tol.tension_W * W))
        rows.append(Row(ev, "T_down_N", snap["T_down_N"], st["T_down"], tol.tension_W * W))
        rows.append(Row(ev, "Fz_over_W", fz / W, 1.0, tol.vertical_sum))
    mean_fz = float(result.residuals.get("mean_vertical_force_over_weight", math.nan))
    worst: dict[str, float] = {}
    for r in rows:
        key = r.quantity
        worst[key] = max(worst.get(key, 0.0), abs(r.difference) / r.tolerance)
    resid = {"mean_vertical_force_over_weight": mean_fz,
             **{f"worst_{k}": v for k, v in worst.items()}}
    bad = [r for r in rows if not r.ok]
    problems = []
    if len(compared) < min_configurations:
        problems.append(f"only {len(compared)} of {len(EVENTS)} configurations compared "
                        f"(at least {min_configurations} needed)")
    if not (abs(mean_fz - 1.0) <= min(t.vertical_sum for t in tols.values())):
        problems.append(f"mean vertical terrain force {mean_fz:.4f} W")
    if bad:
        problems.append("outside tolerance: " + ", ".join(
            f"{r.event} {r.quantity} {r.dynamic:.4g} vs {r.static:.4g} (tol {r.tolerance:.3g})"
            for r in bad))
    success = not problems
    msg = (f"agree at {', '.join(compared)}" if success else "; ".join(problems))
    if skipped:
        msg += "; not compared: " + "; ".join(f"{k} ({v})" for k, v in skipped.items())
    return StaticsAgreement(success=success, message=msg, rows=rows, compared=compared,
                            not_compared=skipped, residuals=resid, tolerances=tols)


def slow_comparison(robot: Robot, terrain: Terrain, *,
                    speed_deg_s: float = SLOW_SPEED_DEG_S, config: SimConfig | None = None,
                    tolerances: Tolerances | Mapping[str, Tolerances] | None = None,
                    min_configurations: int = MIN_CONFIGURATIONS) -> StaticsAgreement:
    """Run the climb at ``speed_deg_s`` up to the third-step configuration (snapshots over one
    link-passing period) and compare it with the statics (:func:`compare_with_statics`).

    Parameters
    ----------
    robot, terrain
        The descriptions (a staircase of at least three steps for all four configurations).
    speed_deg_s
        Sprocket speed [deg/s] (default :data:`SLOW_SPEED_DEG_S`).
    config
        Model settings (default :class:`~xxbot.dynamics.model.SimConfig`).

    Returns
    -------
    StaticsAgreement
        With the run in ``simulation``.
    """
    from xxbot.dynamics.model import build_model
    from xxbot.dynamics.simulate import simulate

    cfg = config or SimConfig()
    _, info = build_model(robot, terrain, cfg)
    period = link_period(max(info.n_teeth, 1), speed_deg_s)
    res = simulate(robot, terrain, speed_deg_s=speed_deg_s, config=cfg, frame_dt=0,
                   stop_after="third_step", snapshot_window=period)
    agreement = compare_with_statics(res, tolerances=tolerances,
                                     min_configurations=min_configurations)
    agreement.simulation = res
    return agreement
