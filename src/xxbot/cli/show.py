"""``xxbot show``: draw the robot on a terrain in a simple resting pose (a PNG).

The pose is the robot held rigid at its design arm angles, resting under gravity on the
terrain with the centre of its front ground wheel W3 at the given X (the paper's station,
eq. 2): the lowest centre of gravity over the pitch angles for which the track's lower run
(the convex belt around the wheels) does not cut into the terrain. It is a picture, not an
equilibrium: the suspension's equilibrium pose is computed by ``xxbot climb``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click
import numpy as np

from xxbot.cli.common import (
    Number,
    check_stairs_mm,
    get_robot,
    output_file,
    robot_option,
    stairs_option,
)
from xxbot.description.robot import Robot
from xxbot.errors import InputError
from xxbot.files import atomic_savefig


def _terrain(stairs: tuple[float, float, int] | None, flat: bool) -> Any:
    from xxbot.description.terrain import Terrain

    if flat:
        return Terrain.flat(6.0, x_start=-2.0)
    rise, run, count = check_stairs_mm(stairs if stairs is not None else (140.0, 250.0, 4))
    return Terrain.staircase(rise, run, count)


def rest_on_terrain(robot: Robot, terrain: Any, x_front: float, *,
                    pitch_range_deg: float = 60.0) -> np.ndarray:
    """DOF vector of the rigid robot (design arm angles) resting on ``terrain`` with the
    centre of W3 at X = ``x_front`` [m].

    For each pitch, A is placed so that W3 is at ``x_front`` and lifted until the terrain no
    longer cuts the lower convex hull of the wheels (the track's lower run); the pitch with the
    lowest centre of gravity is kept (coarse grid, then a fine one around the best).
    """
    from xxbot.kinematics.forward import Kinematics

    kin = Kinematics(robot)
    q0 = robot.design_dofs
    verts = np.asarray(terrain.surface(), dtype=float)
    radii = kin.wheel_radii
    ang = np.linspace(0.0, 2 * np.pi, 72, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], -1)

    def poses(pitches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = np.tile(q0, (len(pitches), 1))
        q[:, 2:] += pitches[:, None]  # rigid: the pitch turns every body
        w3 = kin.point(q, "W3")
        q[:, 0] += x_front - w3[:, 0]
        lifts = np.empty(len(pitches))
        for k in range(len(pitches)):
            c = kin.wheel_centers(q[k])
            pts = (c[:, None, :] + radii[:, None, None] * ring[None]).reshape(-1, 2)
            lower = _lower_hull(pts)
            xs = np.linspace(lower[0, 0], lower[-1, 0], 300)
            ground = np.asarray(terrain.height(xs), dtype=float)
            # vertical risers: the top of a riser at its X is in ``verts``
            inside = verts[(verts[:, 0] >= lower[0, 0]) & (verts[:, 0] <= lower[-1, 0])]
            if len(inside):
                xs = np.concatenate([xs, inside[:, 0]])
                ground = np.concatenate([ground, inside[:, 1]])
            lifts[k] = float(np.max(ground - np.interp(xs, lower[:, 0], lower[:, 1])))
        q[:, 1] += lifts
        return q, kin.cog(q)[:, 1]

    coarse = np.radians(np.arange(-pitch_range_deg, pitch_range_deg + 1e-9, 1.0))
    q, h = poses(coarse)
    best = coarse[int(np.argmin(h))]
    fine = best + np.radians(np.linspace(-1.0, 1.0, 41))
    q, h = poses(fine)
    return q[int(np.argmin(h))]


def _lower_hull(points: np.ndarray) -> np.ndarray:
    from xxbot.report.drawing import _lower_hull as lower

    return lower(points)


@click.command()
@robot_option
@stairs_option(None, "Staircase: rise and run of each step [mm] and number of steps "
               "(default: the paper's 140 250 4).")
@click.option("--flat", is_flag=True, help="Flat ground instead of stairs.")
@click.option("--x-mm", "x_mm", type=Number("--x-mm", "X"), default=None,
              help="X of the front ground wheel W3's centre [mm] (default: on the second "
                   "step, as in the paper's Figure 3; 500 on flat ground).")
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="PNG file to write.")
@click.option("--no-labels", is_flag=True, help="Do not write the component names.")
def show(robot_file: Path | None, stairs: tuple[float, float, int] | None, flat: bool,
         x_mm: float | None, out: Path, no_labels: bool) -> None:
    """Draw the robot on a terrain: bodies, wheels, springs, track, labels."""
    if flat and stairs is not None:
        raise InputError("--flat", "give either --flat or --stairs, not both")
    if out.suffix.lower() != ".png":
        raise InputError("--out", f"must be a .png file, got {out.name!r}")
    output_file(out, "--out")
    robot = get_robot(robot_file)
    terrain = _terrain(stairs, flat)
    if x_mm is None:
        if flat:
            x = 0.5
        else:
            p = terrain.parameters
            x = p["x_start_m"] + 1.85 * p["run_m"]
    else:
        if not math.isfinite(x_mm):
            raise InputError("--x-mm", f"must be finite, got {x_mm}")
        x = x_mm * 1e-3
    q = rest_on_terrain(robot, terrain, x)
    from xxbot.kinematics.forward import Kinematics
    from xxbot.report.drawing import robot_figure, track_polyline

    kin = Kinematics(robot)
    line, how = track_polyline(robot, q, terrain, kin)
    length = float(np.sum(np.hypot(*np.diff(np.vstack([line, line[:1]]), axis=0).T)))
    where = "flat ground" if flat else (
        f"stairs {terrain.parameters['rise_m'] * 1e3:g} x {terrain.parameters['run_m'] * 1e3:g}"
        f" mm, {terrain.parameters['count']} steps")
    title = (f"{robot.name} on {where}: W3 at X = {x * 1e3:.0f} mm, rigid at the design arm "
             f"angles, pitch {math.degrees(q[2]):.1f} deg (nose-up +)\n"
             f"track drawn: {how}, {length * 1e3:.0f} mm (nominal "
             f"{robot.track.nominal_length * 1e3:.0f} mm)")
    fig, _, _ = robot_figure(robot, q, terrain, title=title, kin=kin, track_path=line,
                             labels=not no_labels)
    atomic_savefig(fig, out)
    click.echo(f"wrote {out}")
