"""Validate a design in the dynamic simulation (``xxbot simulate``, MuJoCo) when it is installed.

:func:`validate` (``xxbot optimize --validate-dynamics``) runs the ``xxbot simulate`` command
in a child process for each staircase, on the design saved as a robot file, and reads the
outcome from its ``simulate.json`` (``shared/contracts/simulate.schema.json``: ``outcome`` is
``"climbed"`` when the robot reached the top landing; its ``springs`` read with
:func:`xxbot.dynamics.simulate.springs_on_bump_stop`). Going through the command, a crash or a
hang of the simulation cannot take the optimiser down.

:func:`dynamic_row` (``xxbot envelope --validate-dynamics``) runs the simulation in the sweep's
own worker, next to the quasi-static climb of the same staircase (one process per staircase
would load MuJoCo and the compiled kernels again each time), and reduces it to the envelope
row's ``dyn_*`` columns (:data:`DYNAMIC_COLUMNS`).
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from xxbot.description.robot import Robot
from xxbot.errors import InputError


def available() -> bool:
    """Whether the ``xxbot simulate`` command is installed."""
    try:
        return importlib.util.find_spec("xxbot.cli.simulate") is not None
    except ModuleNotFoundError:  # pragma: no cover - parent package missing
        return False


def validate(robot: Robot, stairs: Sequence[tuple[float, float]], settings: Mapping[str, Any],
             out_dir: str | Path, timeout_s: float = 1800.0) -> dict[str, Any]:
    """Simulate ``robot`` climbing each ``(rise_mm, run_mm)`` staircase of ``settings["count"]``
    steps (``settings["direction"] == "descend"``: going down it rear first, ``xxbot simulate
    --descend``); returns ``{"ran", "climbed", "springs_free", "message", "runs": [...]}``:
    ``climbed`` every run's outcome ``climbed``, ``springs_free`` no spring on its bump stop in
    any run (``simulate.json``'s ``springs``, :func:`xxbot.dynamics.simulate.spring_extremes`:
    the dynamic outcome itself does not look at the springs, the quasi-static verdict does).
    A front-first descent (``rear_first`` false) is not simulated: the dynamics go down in
    reverse only."""
    if not available():
        return {"ran": False, "climbed": None,
                "message": "not run: the dynamic simulation (xxbot simulate) is not installed"}
    from xxbot.dynamics.simulate import springs_on_bump_stop
    descend = settings.get("direction") == "descend"
    if descend and settings.get("rear_first") is False:
        return {"ran": False, "climbed": None,
                "message": "not run: the dynamic check goes down rear first only (xxbot "
                           "simulate --descend)"}
    import tomli_w

    from xxbot.description.io import robot_to_dict
    from xxbot.files import atomic_write

    base = Path(out_dir)
    base.mkdir(parents=True, exist_ok=True)
    robot_file = base / "robot.toml"
    with atomic_write(robot_file) as fh:
        fh.write(tomli_w.dumps(robot_to_dict(robot)))
    runs = []
    for rise, run in stairs:
        d = base / f"simulate_{rise:g}x{run:g}"
        cmd = [sys.executable, "-m", "xxbot.cli.main", "simulate", "--robot", str(robot_file),
               "--stairs", f"{rise:g}", f"{run:g}", str(int(settings.get("count", 3))),
               "--no-animation", "--no-statics", "--out", str(d)]
        if descend:
            cmd.insert(-2, "--descend")
        springs: dict[str, Any] = {}
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                                  check=False)
            summary = d / "simulate.json"
            if summary.is_file():
                data = json.loads(summary.read_text())
                outcome, message = str(data.get("outcome")), str(data.get("message", ""))
                springs = data.get("springs") or {}
            else:
                tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or [""]
                outcome, message = "error", f"exit {proc.returncode}: {tail[0]}"
        except subprocess.TimeoutExpired:
            outcome, message = "timeout", f"no result within {timeout_s:g} s"
        bottomed = sorted(springs_on_bump_stop(springs))
        runs.append({"rise_mm": rise, "run_mm": run, "outcome": outcome, "message": message,
                     "springs_on_bump_stop": bottomed, "springs": springs, "out": d.name})
    climbed = all(r["outcome"] == "climbed" for r in runs)
    msg = "; ".join(f"{r['rise_mm']:g} x {r['run_mm']:g} mm: {r['outcome']}"
                    + (f" ({', '.join(r['springs_on_bump_stop'])} on the bump stop)"
                       if r["springs_on_bump_stop"] else "") for r in runs)
    return {"ran": True, "climbed": climbed,
            "springs_free": not any(r["springs_on_bump_stop"] for r in runs),
            "message": msg, "runs": runs}


#: The columns :func:`dynamic_row` adds to an envelope row, in CSV order.
DYNAMIC_COLUMNS: tuple[str, ...] = (
    "dyn_climbs", "dyn_outcome", "dyn_reason", "dyn_time_s", "dyn_springs_on_bump_stop",
    "dyn_peak_spring_ratio", "dyn_agrees",
)


def dynamic_row(robot: Robot, rise: float, run: float, settings: Mapping[str, Any],
                quasi_static_climbs: bool) -> dict[str, Any]:
    """The dynamic simulation of one staircase (``rise``, ``run`` [m], ``settings["count"]``
    steps) at the default scenario of ``xxbot simulate`` (settle, then the sprocket at 15 deg/s;
    a descent rear first, in reverse from the top landing, ``xxbot simulate --descend``),
    reduced to the ``dyn_*`` columns of an envelope row:

    * ``dyn_climbs``: the outcome is ``climbed`` (for a descent: went down); None where the
      simulation was not run;
    * ``dyn_outcome``, ``dyn_reason``: the outcome and its message, or ``not_run`` and why (no
      MuJoCo; a front-first descent, which the dynamics does not drive), or ``error`` where the
      simulation refuses the design or the staircase (its :class:`~xxbot.errors.InputError`);
    * ``dyn_time_s``: the simulated time;
    * ``dyn_springs_on_bump_stop``: the springs that reached their bump stop
      (:func:`xxbot.dynamics.simulate.spring_extremes`), ``;``-separated;
    * ``dyn_peak_spring_ratio``: the largest of the springs' peak elastic force over the force at
      their bump stop (the quasi-static row's ``peak_spring_ratio``, here over the run);
    * ``dyn_agrees``: ``dyn_climbs == quasi_static_climbs`` (None where not run).

    The dynamic outcome does not look at the springs (the quasi-static verdict does: a station
    with a spring on its bump stop fails), so ``dyn_agrees`` compares the outcomes only and the
    springs are given beside it (docs/design.md, "The envelope against the dynamic
    simulation")."""
    descend = settings.get("direction") == "descend"
    not_run = {"dyn_climbs": None, "dyn_outcome": "not_run", "dyn_time_s": float("nan"),
               "dyn_springs_on_bump_stop": "", "dyn_peak_spring_ratio": float("nan"),
               "dyn_agrees": None}
    if descend and not settings.get("rear_first"):
        return {**not_run, "dyn_reason": "the dynamics goes down rear first only"}
    try:
        from xxbot.dynamics.simulate import simulate, springs_on_bump_stop
    except ImportError as exc:
        return {**not_run, "dyn_reason": f"the dynamic simulation is not installed ({exc})"}
    from xxbot.description.terrain import Terrain

    # the dynamics goes down the ascent's staircase in reverse, from its top landing
    terrain = Terrain.staircase(rise, run, int(settings.get("count", 3)))
    try:
        res = simulate(robot, terrain, frame_dt=0.0, reverse=descend)
    except InputError as exc:  # a design the dynamic model cannot be built for: the row keeps
        # its quasi-static verdict and says why there is no dynamic one
        return {**not_run, "dyn_outcome": "error", "dyn_reason": f"not simulated: {exc}"}
    ratio = max((v["peak_force_N"] / v["bump_stop_force_N"] for v in res.springs.values()),
                default=float("nan"))
    climbed = res.outcome == "climbed"
    return {"dyn_climbs": climbed, "dyn_outcome": res.outcome, "dyn_reason": res.message,
            "dyn_time_s": float(res.sim_time),
            "dyn_springs_on_bump_stop": ";".join(springs_on_bump_stop(res.springs)),
            "dyn_peak_spring_ratio": float(ratio),
            "dyn_agrees": climbed == bool(quasi_static_climbs)}
