"""Animation of a dynamic run: bodies, springs, the link track and the stairs, one frame per
``SimulationResult.frames`` entry, written as a GIF with Pillow (matplotlib and Pillow are
imported inside the functions).

All frames are drawn into one figure: the terrain, the axes and their labels are drawn once
(the background, kept as a pixel buffer); per frame only the moving artists (subframe and arm
outlines, wheels, springs, pivots, centre of gravity, the track and its link hinges, the time
label) get their new coordinates and are drawn over a copy of that background (matplotlib's
"blitting"). The robot is drawn by :func:`xxbot.report.drawing.draw_robot` (without labels,
the track given as the closed polyline of the link hinges) and moved by
:func:`xxbot.report.drawing.move_robot`: the styles are defined there only.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.errors import InputError
from xxbot.files import atomic_write


class _Scene:
    """One figure with the artists of a frame, created once and moved by :meth:`update`.

    Parameters
    ----------
    robot, terrain
        The descriptions of the run.
    kin
        :class:`xxbot.kinematics.forward.Kinematics` of ``robot``.
    xlim, zlim
        Fixed view [m].
    size, dpi
        Figure size [in] and resolution: the frames are ``size * dpi`` pixels.
    frame
        A frame to create the artists at (``q``, ``links``); :meth:`update` moves them.
    """

    def __init__(self, robot: Any, terrain: Any, kin: Any, xlim: tuple[float, float],
                 zlim: tuple[float, float], size: tuple[float, float], dpi: int,
                 frame: dict[str, Any]) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        from xxbot.report.drawing import TRACK_COLOR, draw_robot, draw_terrain

        self.kin = kin
        self.fig = Figure(figsize=size, dpi=dpi)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.fig.add_subplot(1, 1, 1)
        self.ax = ax
        # static: the ground over the whole view (draw_robot: around the robot), axes, labels
        draw_terrain(ax, terrain, x_range=(xlim[0] - 0.5, xlim[1] + 0.5))
        ax.set_xlim(*xlim)
        ax.set_ylim(*zlim)
        ax.set_autoscale_on(False)
        ax.set_aspect("equal")
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Z [m]")
        self.title = ax.set_title("t = 0.0 s", fontsize=9)
        # moving: the robot as draw_robot draws it (no labels; the track is the frame's link
        # hinges), and the hinges as dots over the arms
        self.robot = draw_robot(ax, robot, frame["q"], track_path=frame["links"], kin=kin,
                                labels=False)["artists"]
        (self.hinges,) = ax.plot([], [], "o", ms=1.5, color=TRACK_COLOR, zorder=6)
        self.moving = [*self.robot.all(), self.hinges, self.title]
        self.moving.sort(key=lambda a: a.get_zorder())  # stable: draw_robot's order per level
        for a in self.moving:
            a.set_animated(True)  # left out of the background, drawn per frame
        self.fig.tight_layout()
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def update(self, frame: dict[str, Any], title: str) -> None:
        """Move the artists to ``frame`` (``q``: 9 DOFs, ``links``: hinge points (n, 2))."""
        from xxbot.report.drawing import move_robot

        links = np.asarray(frame["links"], dtype=float)
        move_robot(self.robot, self.kin, frame["q"], links)
        self.hinges.set_data(np.vstack([links, links[:1]]).T)
        self.title.set_text(title)

    def render(self) -> np.ndarray:
        """The current frame as an RGB array ``(height, width, 3)`` (a copy)."""
        self.canvas.restore_region(self.background)
        for a in self.moving:
            self.fig.draw_artist(a)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        self.fig.clear()


def draw_frame(robot: Any, terrain: Any, frame: dict[str, Any], path: str | Path, *,
               title: str = "", dpi: int = 110) -> Path:
    """One frame as a PNG (for reports and debugging)."""
    from PIL import Image

    from xxbot.kinematics.forward import Kinematics

    links = np.asarray(frame["links"], float)
    xlim = (float(links[:, 0].min()) - 0.3, float(links[:, 0].max()) + 0.3)
    zlim = (float(min(links[:, 1].min(), 0.0)) - 0.1, float(links[:, 1].max()) + 0.3)
    scene = _Scene(robot, terrain, Kinematics(robot), xlim, zlim, (7.0, 3.5), dpi, frame)
    scene.update(frame, title or f"t = {frame['t']:.2f} s")
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        Image.fromarray(scene.render()).save(fh, format=_image_format(path))
    scene.close()
    return path


def write_animation(robot: Any, terrain: Any, frames: Sequence[dict[str, Any]],
                    path: str | Path, *, fps: float = 10.0, max_frames: int = 150,
                    dpi: int = 72, labels: Sequence[str] | None = None) -> Path:
    """Write the frames as an animated GIF (one figure, its artists moved per frame).

    Parameters
    ----------
    robot, terrain
        The descriptions the run used.
    frames
        ``SimulationResult.frames``: dicts with ``t``, ``q`` (9 DOFs), ``links`` (n, 2).
    path
        Output ``.gif``.
    fps
        Playback frame rate.
    max_frames
        Frames are sub-sampled evenly down to at most this many.
    dpi
        Resolution: the frames are 7 in wide, so ``7 * dpi`` pixels.
    labels
        Optional per-frame title suffix (e.g. the event name), indexed like ``frames``.

    Returns
    -------
    Path
        ``path``.
    """
    from PIL import Image

    from xxbot.kinematics.forward import Kinematics

    if not frames:
        raise ValueError("no frames to animate")
    idx = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), max_frames)).round()
                    .astype(int))
    allpts = np.concatenate([np.asarray(frames[i]["links"]) for i in idx])
    xlim = (float(allpts[:, 0].min()) - 0.2, float(allpts[:, 0].max()) + 0.2)
    zlim = (float(min(allpts[:, 1].min(), 0.0)) - 0.1, float(allpts[:, 1].max()) + 0.2)
    width = 7.0
    height = max(2.5, width * (zlim[1] - zlim[0]) / (xlim[1] - xlim[0]) + 0.8)
    scene = _Scene(robot, terrain, Kinematics(robot), xlim, zlim, (width, height), dpi,
                   frames[idx[0]])
    images = []
    for i in idx:
        fr = frames[i]
        title = f"t = {fr['t']:.1f} s"
        if labels is not None and labels[i]:
            title += f"  ({labels[i]})"
        scene.update(fr, title)
        images.append(Image.fromarray(scene.render()).convert("P", palette=Image.ADAPTIVE))
    scene.close()
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        images[0].save(fh, format=_image_format(path), save_all=True,
                       append_images=images[1:], loop=0, duration=int(round(1000.0 / fps)))
    return path


def _image_format(path: Path) -> str:
    """PIL's name of the image format of ``path``'s suffix (a file object carries no name)."""
    from PIL import Image

    fmt = Image.registered_extensions().get(path.suffix.lower())
    if fmt is None:
        raise InputError("path", f"no image format for the suffix {path.suffix!r} of {path}")
    return fmt
