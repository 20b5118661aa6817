"""The robot drawing (report/drawing.py): draw_robot returns the artists it made, and
move_robot moves them to another configuration exactly as draw_robot would draw it there (the
animation draws the robot once and moves it: one definition of how the robot looks)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from xxbot.description.io import default_robot  # noqa: E402
from xxbot.description.terrain import Terrain  # noqa: E402
from xxbot.kinematics.forward import Kinematics  # noqa: E402
from xxbot.report.drawing import draw_robot, move_robot, track_polyline  # noqa: E402

ROBOT = default_robot()
KIN = Kinematics(ROBOT)
TERRAIN = Terrain.staircase(0.140, 0.250, 4)


def _pose(dx: float, dtheta: float) -> np.ndarray:
    """The design pose moved by dx and with every arm turned by dtheta (a different picture in
    every part: outlines, wheels, springs, pivots, COG)."""
    q = np.asarray(ROBOT.design_dofs, float).copy()
    q[0] += dx
    q[2:] += dtheta * np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    return q


def _render(draw) -> np.ndarray:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.0, 2.0), dpi=60)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_xlim(-0.4, 1.6)
    ax.set_ylim(-0.3, 0.6)
    ax.set_autoscale_on(False)
    draw(ax)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


@pytest.mark.parametrize("labels", [False, True])
def test_moved_robot_is_the_robot_drawn_there(labels):
    q1, q2 = _pose(0.0, 0.0), _pose(0.25, 0.05)
    track2, _ = track_polyline(ROBOT, q2, kin=KIN)

    def drawn_there(ax):
        draw_robot(ax, ROBOT, q2, track_path=track2, kin=KIN, labels=labels)

    def moved_there(ax):
        track1, _ = track_polyline(ROBOT, q1, kin=KIN)
        info = draw_robot(ax, ROBOT, q1, track_path=track1, kin=KIN, labels=labels)
        move_robot(info["artists"], KIN, q2, track2)

    direct, moved = _render(drawn_there), _render(moved_there)
    assert np.any(direct != _render(lambda ax: draw_robot(ax, ROBOT, q1, kin=KIN,
                                                          labels=labels)))
    assert np.array_equal(direct, moved)


def test_artists_are_every_part_the_robot_has():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    art = draw_robot(ax, ROBOT, ROBOT.design_dofs, terrain=TERRAIN, kin=KIN)["artists"]
    assert len(art.wheels) == 8 and len(art.springs) == 4 and len(art.pivots) == 5
    assert art.subframe is not None and art.track is not None and art.cog is not None
    assert {t.get_text() for t in art.wheel_labels + art.spring_labels + art.pivot_labels} == {
        *(f"W{i}" for i in range(1, 9)), "S1", "S2", "S3", "S4", "A", "D", "F", "V", "E"}
    # every artist made is on the axes, none twice; the terrain is not the robot's
    ids = [id(a) for a in art.all()]
    assert len(set(ids)) == len(ids)
    on_axes = {id(a) for a in (*ax.patches, *ax.lines, *ax.texts)}
    assert set(ids) <= on_axes and len(on_axes - set(ids)) == 2  # terrain fill and surface
