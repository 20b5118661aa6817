"""Climbability envelope: the quasi-static climb of every staircase of a (rise, run) grid.

For each staircase the full quasi-static sweep of :func:`xxbot.statics.climb.climb` (paper
Sections 3-4, eqs. 2-22) is run and reduced to one row (:func:`climb_metrics`): the verdict
(climbs or not, and why not: the first failed station's named outcome and message), the worst
stability margin, the peak spring force against its bump-stop force (eq. 10 at ``min_length``),
the peak pitch, the peak drive torque (eq. 18), the smallest subframe clearance, the peak
friction required and the snap-throughs. The grid runs on the sweep engine
(:mod:`xxbot.design.sweep`): all local cores by default or a Dask scheduler, resumable, with
atomic outputs.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import signal
import threading
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xxbot.description.robot import Robot
from xxbot.errors import InputError

from .codes import codes_met
from .dynamic import DYNAMIC_COLUMNS, dynamic_row
from .evaluate import MM, _robot, check_reach, robot_context, staircase_geometry
from .sweep import SweepResult, run_sweep

EVALUATION = "xxbot.design.envelope:evaluate_staircase"

#: Default settings of an envelope climb: ``xxbot climb``'s 5 mm sweep (10 mm until 20 Dec: a
#: coarser sweep may land on other branches, docs/design.md) on 3 steps (``xxbot climb``: 4).
DEFAULT_SETTINGS: dict[str, Any] = {"step_m": 0.005, "count": 3, "direction": "ascend"}
#: Every key the settings may have: the defaults', ``rear_first`` and ``dynamics`` (also run
#: the dynamic simulation of each staircase: :func:`xxbot.design.dynamic.dynamic_row`; kept in
#: the settings only when true, so that the rows stored without it keep their key).
SETTING_KEYS = (*DEFAULT_SETTINGS, "rear_first", "dynamics")

#: What the envelope calls a staircase by its verdict, per direction of travel
#: (:func:`verdict_words`).
_VERDICT_WORDS = {
    "ascend": {"passes": "climbs", "passed": "climbed", "failed": "not climbed", "verb": "climb"},
    "descend": {"passes": "descends", "passed": "descended", "failed": "not descended",
                "verb": "descend"},
}


def verdict_words(direction: str) -> dict[str, str]:
    """The words for a row's verdict (its ``climbs`` column, whichever the direction) on an
    envelope of ``direction``: ``passes`` ("climbs" / "descends"), ``passed`` ("climbed" /
    "descended"), ``failed`` ("not climbed" / "not descended") and ``verb`` ("climb" /
    "descend")."""
    return _VERDICT_WORDS["descend" if direction == "descend" else "ascend"]


def dynamic_outcome_words(outcome: str, direction: str) -> str:
    """A dynamic outcome (a row's ``dyn_outcome``) in the envelope's words: the contract's
    ``climbed`` is "descended" on a descent (its message says "descended ... rear first")."""
    return verdict_words(direction)["passed"] if outcome == "climbed" else outcome.replace("_", " ")


#: Wall-time limit of one staircase's climb [s] (a safety net against a solver that hangs);
#: the environment variable ``XXBOT_TASK_TIMEOUT_S`` overrides it (0: no limit). It is not part
#: of the settings, so changing it never invalidates stored rows.
TASK_TIMEOUT_S = 1800.0


def task_timeout() -> float:
    """The per-staircase wall-time limit in force [s] (0: none)."""
    text = os.environ.get("XXBOT_TASK_TIMEOUT_S", "")
    try:
        return float(text) if text.strip() else TASK_TIMEOUT_S
    except ValueError:
        raise InputError("XXBOT_TASK_TIMEOUT_S", f"must be a number of seconds, got {text!r}"
                         ) from None

#: Metrics of a row: column -> (label, unit, True when larger is better).
METRICS: dict[str, tuple[str, str, bool]] = {
    "worst_margin_mm": ("worst stability margin", "mm", True),
    "peak_spring_ratio": ("peak spring force / bump-stop force", "-", False),
    "peak_pitch_deg": ("peak pitch", "deg", False),
    "peak_torque_Nm": ("peak drive torque", "N m", False),
    "min_clearance_mm": ("smallest body clearance", "mm", True),
    "peak_friction": ("peak friction required", "-", False),
}

#: Row columns in CSV order (after the task's columns).
COLUMNS: tuple[str, ...] = (
    "climbs", "outcome", "reason", "first_failure_s_m", "n_stations", "n_failed", "n_verified",
    "worst_margin_mm", "worst_margin_s_m", "peak_spring_N", "peak_spring",
    "peak_spring_limit_N", "peak_spring_ratio", "peak_pitch_deg", "peak_torque_Nm",
    "min_clearance_mm", "peak_friction", "friction_ok", "n_jumps", "n_jumps_not_lower",
    "slope_deg",
    "nosings_spanned", "geometric_ok", "codes",
)


def bump_stop_force(spring: Any) -> float:
    """Elastic force of a spring at its bump stop, ``F0 + k (L_max - L_min)`` (eq. 10) [N]."""
    return float(spring.preload + spring.stiffness * (spring.max_length - spring.min_length))


def _f(v: Any) -> float:
    x = float(v)
    return x if math.isfinite(x) else float("nan")


def climb_metrics(result: Any, robot: Robot) -> dict[str, Any]:
    """Reduce a :class:`~xxbot.statics.result.ClimbResult` to one envelope row.

    The verdict (``climbs``) and the first failure are the climb's own summary
    (``ClimbSummary.climbed`` and ``first_failure``, :func:`xxbot.statics.result.passes_verdict`:
    what ``xxbot climb`` prints): every station ``ok``, with a positive margin and no more
    friction required than the climb's ``mu_static``. The first station that fails it names
    ``outcome``, ``reason`` and ``first_failure_s_m``: a failed station's outcome and message,
    or ``"slips"`` and the friction required where an ``ok`` station needs more than
    ``mu_static`` (the track would slip there) and no earlier station failed. The metrics are
    taken over the *verified* stations only (those whose equilibrium passed the independent
    audit, whatever their margin: a station that would tip is a verified equilibrium with a
    negative margin); a station where no equilibrium was found has no meaningful forces.
    ``n_verified`` says how many there were; with none, the metrics are NaN. ``peak_friction``
    and ``friction_ok`` are over the verified stations too, so ``climbs`` implies
    ``friction_ok``. ``n_jumps_not_lower``: the snap-throughs onto a state not below the old
    branch in energy (:attr:`~xxbot.statics.result.Jump.energy_released` not above
    :data:`~xxbot.statics.climb.ENERGY_TOL`): no lower equilibrium was found where the branch
    ended, so the drive lifts the robot onto the new branch (or a lower state was missed), a
    transition the quasi-static model does not resolve.
    """
    from xxbot.statics.climb import ENERGY_TOL

    sm = result.summary
    verified = [st for st in result.stations if st.audit.success]
    limits = {s.name: bump_stop_force(s) for s in robot.springs}
    nan = math.nan
    ratio, peak_name, peak_force = nan, "", nan
    pitch = margin = margin_s = torque = clearance = friction = nan
    for st in verified:
        for sp in st.springs:
            r = sp.force / limits[sp.name]
            if not r <= ratio:  # also replaces the initial NaN
                ratio, peak_name, peak_force = r, sp.name, sp.force
        if not abs(st.pitch) <= abs(pitch):
            pitch = st.pitch
        if not st.stability_margin >= margin:
            margin, margin_s = st.stability_margin, st.s
        if not abs(st.drive_torque) <= torque:
            torque = abs(st.drive_torque)
        if not st.clearance >= clearance:
            clearance = st.clearance
        if not st.friction_required <= friction:
            friction = st.friction_required
    if sm.first_failure is not None:
        s_fail, outcome, message = sm.first_failure
        reason = f"{outcome} at s = {s_fail:.3f} m: {message}"
    else:
        s_fail, outcome, reason = nan, "ok", ""
    mu = float(result.mu_static)
    return {
        "climbs": bool(sm.climbed),
        "outcome": outcome,
        "reason": reason,
        "first_failure_s_m": _f(s_fail),
        "n_stations": len(result.stations),
        "n_failed": int(sm.n_failed),
        "n_verified": len(verified),
        "worst_margin_mm": _f(margin) / MM,
        "worst_margin_s_m": _f(margin_s),
        "peak_spring_N": _f(peak_force),
        "peak_spring": peak_name,
        "peak_spring_limit_N": limits.get(peak_name, nan),
        "peak_spring_ratio": _f(ratio),
        "peak_pitch_deg": math.degrees(pitch),
        "peak_torque_Nm": _f(torque),
        "min_clearance_mm": _f(clearance) / MM,
        "peak_friction": _f(friction),
        "friction_ok": bool(friction <= mu),
        "n_jumps": int(sm.n_jumps),
        "n_jumps_not_lower": sum(not j.energy_released > ENERGY_TOL for j in result.jumps),
    }


def staircase_terrain(rise: float, run: float, count: int, direction: str) -> Any:
    """The staircase terrain of the envelope (the climb's own convention for a descent)."""
    from xxbot.description.terrain import Terrain

    return Terrain.staircase(rise, run, count, direction="down" if direction == "descend" else "up")


def climb_row(robot: Robot, rise: float, run: float, settings: Mapping[str, Any]) -> dict[str, Any]:
    """The quasi-static climb of one staircase reduced to an envelope row (see
    :func:`climb_metrics`), with the geometric pre-check and the building codes it meets."""
    from xxbot.statics.climb import climb

    direction = str(settings.get("direction", "ascend"))
    count = int(settings.get("count", DEFAULT_SETTINGS["count"]))
    terrain = staircase_terrain(rise, run, count, direction)
    result = climb(robot, terrain, direction=direction,
                   step=float(settings.get("step_m", DEFAULT_SETTINGS["step_m"])),
                   rear_first=settings.get("rear_first"))
    geo = staircase_geometry(robot, rise, run)
    row = climb_metrics(result, robot)
    row.update(slope_deg=geo["slope_deg"], nosings_spanned=geo["nosings_spanned"],
               geometric_ok=geo["geometric_ok"],
               codes=";".join(codes_met(rise / MM, run / MM)))
    if settings.get("dynamics"):
        row.update(dynamic_row(robot, rise, run, settings, bool(row["climbs"])))
    return row


class _Alarm(BaseException):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float) -> Iterator[None]:
    """Raise TimeoutError after ``seconds`` (SIGALRM; only in a process's main thread, i.e. in
    the local pool's workers and the serial path, not in Dask's worker threads)."""
    if (seconds <= 0 or threading.current_thread() is not threading.main_thread()
            or not hasattr(signal, "SIGALRM")):
        yield
        return

    def _raise(signum: int, frame: Any) -> None:
        raise _Alarm  # a BaseException: a solver's `except Exception` cannot swallow it

    old = signal.signal(signal.SIGALRM, _raise)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    except _Alarm:
        raise TimeoutError(f"the climb took longer than {seconds:g} s") from None
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def evaluate_staircase(task: Mapping[str, Any], context: Mapping[str, Any]) -> dict[str, Any]:
    """Sweep evaluation: the climb row of ``task`` (``rise_mm``, ``run_mm``, optional ``params``:
    robot-file changes). An invalid design variant is a row (``outcome = "invalid_design"``).

    A climb that runs longer than :func:`task_timeout` raises TimeoutError: the sweep records
    an ``error`` row, which is not stored and so is retried when the sweep is run again.
    """
    settings = context.get("settings", {})
    try:
        robot = _robot(context["robot"], task.get("params"))
    except InputError as exc:
        return {"climbs": False, "outcome": "invalid_design", "reason": f"invalid design: {exc}"}
    with _time_limit(task_timeout()):
        return climb_row(robot, float(task["rise_mm"]) * MM, float(task["run_mm"]) * MM,
                         settings)


#: The rows' version (part of their key in a sweep's store, :mod:`xxbot.design.sweep`): 2 since
#: ``climbs`` folds the friction in (a station that needs more than mu_s: ``slips``), 3 since
#: the rows count the snap-throughs onto a state not below the old branch
#: (``n_jumps_not_lower``), so rows stored before are computed again.
evaluate_staircase.row_version = 3


@dataclass
class EnvelopeResult:
    """A climbability envelope.

    Attributes
    ----------
    success, message
        The sweep's (every staircase evaluated) and a one-line summary.
    rises_mm, runs_mm
        The grid axes.
    rows
        One row per staircase, rise-major order (see :data:`COLUMNS`).
    settings
        Climb settings (``step_m``, ``count``, ``direction``, optionally ``rear_first``).
    sweep
        The :class:`~xxbot.design.sweep.SweepResult`.
    """

    success: bool
    message: str
    rises_mm: list[float]
    runs_mm: list[float]
    rows: list[dict[str, Any]]
    settings: dict[str, Any]
    sweep: SweepResult

    def grid(self, column: str) -> list[list[Any]]:
        """``column`` as a ``[rise][run]`` nested list."""
        nr = len(self.runs_mm)
        vals = [r.get(column) for r in self.rows]
        return [vals[i * nr:(i + 1) * nr] for i in range(len(self.rises_mm))]

    def row(self, rise_mm: float, run_mm: float) -> dict[str, Any]:
        """The row of one staircase of the grid."""
        for r in self.rows:
            if math.isclose(r["rise_mm"], rise_mm) and math.isclose(r["run_mm"], run_mm):
                return r
        raise KeyError((rise_mm, run_mm))

    @property
    def climbable_fraction(self) -> float:
        """Fraction of the grid's staircases that are climbed."""
        return sum(bool(r.get("climbs")) for r in self.rows) / max(1, len(self.rows))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary and rows."""
        return {"success": self.success, "message": self.message, "rises_mm": self.rises_mm,
                "runs_mm": self.runs_mm, "settings": self.settings,
                "climbable_fraction": self.climbable_fraction, "rows": self.rows}

    def to_dataframe(self) -> Any:
        """The rows as a pandas DataFrame (pandas is a dependency)."""
        import pandas as pd

        return pd.DataFrame(self.rows)


def check_settings(settings: Mapping[str, Any]) -> dict[str, Any]:
    """Validate envelope/study climb settings (InputError naming the field): only the keys of
    :data:`SETTING_KEYS` (a misspelt one would otherwise be ignored and the climb run with the
    default), each of its type and range."""
    unknown = sorted(str(k) for k in settings if k not in SETTING_KEYS)
    if unknown:
        raise InputError("settings", f"unknown key(s) {', '.join(map(repr, unknown))}; "
                         f"expected {', '.join(SETTING_KEYS)}")
    out = {**DEFAULT_SETTINGS, **dict(settings)}
    step = out["step_m"]
    if isinstance(step, bool) or not isinstance(step, numbers.Real):
        raise InputError("step_m", f"must be a number of m, got {step!r}")
    step = float(step)
    if not (math.isfinite(step) and 1e-4 <= step <= 0.1):
        raise InputError("step_mm", f"must be between 0.1 and 100 mm, got {step / MM:g}")
    count = out["count"]
    if (isinstance(count, bool) or not isinstance(count, numbers.Real)
            or not math.isfinite(count) or int(count) != count or not 1 <= int(count) <= 50):
        raise InputError("steps", f"must be an integer from 1 to 50, got {count!r}")
    if out["direction"] not in ("ascend", "descend"):
        raise InputError("direction", f"must be 'ascend' or 'descend', got {out['direction']!r}")
    if out.get("rear_first") not in (None, True, False):
        raise InputError("rear_first", f"must be true, false or absent (the climb's default: "
                         f"rear first down), got {out['rear_first']!r}")
    if not isinstance(out.get("dynamics", False), bool):
        raise InputError("dynamics", f"must be true or false, got {out['dynamics']!r}")
    if out.pop("dynamics", False):
        out["dynamics"] = True
    if out.get("rear_first") is None:  # the climb's default, written out in the results
        from xxbot.statics.climb import default_rear_first

        out["rear_first"] = default_rear_first(out["direction"])
    out["step_m"], out["count"] = step, int(count)
    return out


def envelope(
    robot: Robot,
    rises_mm: Sequence[float],
    runs_mm: Sequence[float],
    *,
    settings: Mapping[str, Any] | None = None,
    out: str | Path | None = None,
    jobs: int | None = None,
    scheduler: str | Any | None = None,
    progress: bool = True,
) -> EnvelopeResult:
    """Run the climb of every staircase of the ``rises_mm x runs_mm`` grid.

    Parameters
    ----------
    robot
        The design.
    rises_mm, runs_mm
        Grid axes [mm] (positive).
    settings
        ``step_m`` (sweep step, default 5 mm, as ``xxbot climb``), ``count`` (steps of each
        staircase, default 3), ``direction`` (``"ascend"`` / ``"descend"``), ``rear_first``,
        ``dynamics`` (true: each staircase also in the dynamic simulation, the rows' ``dyn_*``
        columns, :func:`xxbot.design.dynamic.dynamic_row`).
    out
        Folder: ``envelope.csv`` and the resume store ``.sweep/envelope.jsonl``.
    jobs, scheduler, progress
        See :func:`xxbot.design.sweep.run_sweep`.
    """
    rises = [float(r) for r in rises_mm]
    runs = [float(g) for g in runs_mm]
    for name, vals in (("rise_mm", rises), ("run_mm", runs)):
        if not vals:
            raise InputError(name, "no values")
        bad = [v for v in vals if not (v > 0 and math.isfinite(v))]
        if bad:
            raise InputError(name, f"must be positive, got {bad[0]:g}")
    st = check_settings(settings or {})
    # the extent grows with the rise and the run: the grid's largest corner is the farthest
    check_reach([(max(rises), max(runs))], st["count"], ("rise_mm", "run_mm"))
    tasks = [{"rise_mm": r, "run_mm": g} for r in rises for g in runs]
    ctx = robot_context(robot, st)
    out_dir = Path(out) if out is not None else None
    sweep = run_sweep(
        EVALUATION, tasks, ctx,
        store=None if out_dir is None else out_dir / ".sweep" / "envelope.jsonl",
        csv_path=None if out_dir is None else out_dir / "envelope.csv",
        jobs=jobs, scheduler=scheduler, progress=progress, description="envelope",
        columns=COLUMNS + (DYNAMIC_COLUMNS if st.get("dynamics") else ()),
    )
    n_ok = sum(bool(r.get("climbs")) for r in sweep.rows)
    travel = "rear first" if st["rear_first"] else "front first"
    done = verdict_words(st["direction"])["passed"]
    msg = f"{n_ok}/{len(tasks)} staircases {done} ({st['direction']}, {travel}); {sweep.message}"
    if st.get("dynamics"):
        ran = [r for r in sweep.rows if r.get("dyn_climbs") is not None]
        n_dyn = sum(bool(r["dyn_climbs"]) for r in ran)
        n_agree = sum(bool(r["dyn_agrees"]) for r in ran)
        if ran:
            msg += (f"; dynamic simulation: {n_dyn}/{len(ran)} {done}, the verdicts agree at "
                    f"{n_agree}/{len(ran)}")
        else:
            why = next((r.get("dyn_reason") for r in sweep.rows if r.get("dyn_reason")), "")
            msg += f"; dynamic simulation not run{': ' + why if why else ''}"
    return EnvelopeResult(success=sweep.success, message=msg, rises_mm=rises, runs_mm=runs,
                          rows=sweep.rows, settings=st, sweep=sweep)

