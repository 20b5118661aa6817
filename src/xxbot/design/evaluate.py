"""Evaluations that the sweep engine maps over grids (``"xxbot.design.evaluate:NAME"``).

Each is ``f(task, context) -> row``: ``context["robot"]`` is a robot-file dictionary (so it
travels to worker processes and Dask workers as plain data and is rebuilt, once per worker, into
a validated :class:`~xxbot.description.robot.Robot`), ``context["settings"]`` the solver
settings; ``task`` holds the staircase (``rise_mm``, ``run_mm``, ``count``) and, for parameter
studies, ``params`` (robot-file field -> value). A physical outcome (does not climb, design
invalid) is a row, never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from xxbot.description.io import robot_from_dict, robot_to_dict
from xxbot.description.robot import GROUND_WHEEL_NAMES, Robot
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError

from .params import set_values
from .sweep import fingerprint

MM = 1e-3
#: Smallest number of step nosings the track's ground run should span (geometric rule of thumb
#: for a tracked vehicle: with two nosings always under the track it never rests on one edge).
MIN_NOSINGS_SPANNED = 2.0

_ROBOTS: dict[str, Robot] = {}


def robot_context(robot: Robot, settings: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The sweep context of a robot: its robot-file dictionary and the settings."""
    return {"robot": robot_to_dict(robot), "settings": dict(settings or {})}


def _robot(data: Mapping[str, Any], params: Mapping[str, float] | None = None) -> Robot:
    """Build (and cache, per process) the robot of a file dictionary, with ``params`` set."""
    key = fingerprint({"robot": data, "params": params or {}})
    robot = _ROBOTS.get(key)
    if robot is None:
        robot = robot_from_dict(set_values(data, params) if params else dict(data))
        if len(_ROBOTS) > 64:
            _ROBOTS.clear()
        _ROBOTS[key] = robot
    return robot


def check_reach(stairs_mm: Sequence[tuple[float, float]], count: int,
                fields: tuple[str, str] = ("stairs", "stairs")) -> None:
    """Raise an :class:`InputError` naming ``fields[0]`` (a rise) or ``fields[1]`` (a run)
    when a staircase of ``stairs_mm`` (rise and run [mm]) with ``count`` steps cannot be a
    terrain (:meth:`~xxbot.description.terrain.Terrain.staircase`: not a finite positive
    number, or reaching beyond its coordinate limit), before any climb is started."""
    for rise_mm, run_mm in stairs_mm:
        try:
            Terrain.staircase(float(rise_mm) * MM, float(run_mm) * MM, count)
        except InputError as exc:
            field = {"rise": fields[0], "run": fields[1]}.get(exc.field, exc.field)
            raise InputError(field, f"{rise_mm:g} x {run_mm:g} mm, {count} steps: "
                             f"{exc.field} {exc.reason}") from None


def staircase_geometry(robot: Robot, rise: float, run: float) -> dict[str, Any]:
    """Geometric pre-check of a staircase for a robot at its design configuration.

    Parameters
    ----------
    robot
        The design.
    rise, run
        Step rise and run (going) [m].

    Returns
    -------
    dict
        ``slope_deg`` (stair pitch, atan(rise/run)); ``nosing_pitch_mm`` (distance between
        consecutive nosings, sqrt(rise^2 + run^2)); ``ground_span_mm`` (distance between the
        centres of the foremost and rearmost ground wheels, W3 and W8: the straight run of
        track that lies on the nosings); ``nosings_spanned`` (ground span / nosing pitch);
        ``approach_height_mm`` (height of the idler centre W2 above the lowest ground-wheel
        tangent: a nosing higher than this meets the body, not the track's approach run);
        ``geometric_ok`` (rise below the approach height and at least
        :data:`MIN_NOSINGS_SPANNED` nosings under the track).
    """
    if not (rise > 0 and run > 0 and math.isfinite(rise) and math.isfinite(run)):
        raise InputError("stairs", f"rise and run must be positive, got {rise!r}, {run!r}")
    w3, w8, w2 = robot.wheel("W3"), robot.wheel("W8"), robot.wheel("W2")
    ground = min(robot.wheel(n).center[1] - robot.wheel(n).radius for n in GROUND_WHEEL_NAMES)
    span = math.dist(w3.center, w8.center)
    pitch = math.hypot(rise, run)
    approach = w2.center[1] - ground
    spanned = span / pitch
    return {
        "slope_deg": math.degrees(math.atan2(rise, run)),
        "nosing_pitch_mm": pitch / MM,
        "ground_span_mm": span / MM,
        "nosings_spanned": spanned,
        "approach_height_mm": approach / MM,
        "geometric_ok": bool(rise < approach and spanned >= MIN_NOSINGS_SPANNED),
    }


def geometry(task: Mapping[str, Any], context: Mapping[str, Any]) -> dict[str, Any]:
    """Sweep evaluation: :func:`staircase_geometry` of ``task["rise_mm"], task["run_mm"]``
    (``task["params"]`` optional robot-file changes)."""
    try:
        robot = _robot(context["robot"], task.get("params"))
    except InputError as exc:
        return {"design_valid": False, "reason": f"invalid design: {exc}"}
    row = staircase_geometry(robot, float(task["rise_mm"]) * MM, float(task["run_mm"]) * MM)
    return {"design_valid": True, **row}
