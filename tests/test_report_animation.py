"""The climb animation (report/animation.py): the GIF is written with one frame per (sub-sampled)
simulation frame, at the size and rate asked, and its frames follow the robot as it moves;
matplotlib stays unimported until an animation is drawn. No pixel snapshot: the checks read the
GIF back with Pillow and compare frames with each other."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")

from xxbot.description.io import default_robot  # noqa: E402
from xxbot.description.terrain import Terrain  # noqa: E402
from xxbot.errors import InputError  # noqa: E402
from xxbot.report.animation import draw_frame, write_animation  # noqa: E402


@pytest.fixture(scope="module")
def scene():
    """The default robot in its design pose driving 0.6 m forwards in 12 frames (a rigid
    translation: q's x_A and the track's hinge points move together) before the paper's
    staircase."""
    from xxbot.report.drawing import track_polyline

    robot = default_robot()
    terrain = Terrain.staircase(0.140, 0.250, 4)
    q0 = np.asarray(robot.design_dofs, float).copy()
    loop, _ = track_polyline(robot, q0)
    links = np.asarray(loop, float)[:: max(1, len(loop) // 40)]
    frames = []
    for k, dx in enumerate(np.linspace(0.0, 0.6, 12)):
        q = q0.copy()
        q[0] += dx
        frames.append({"t": 0.5 * k, "q": q, "links": links + [dx, 0.0]})
    return robot, terrain, frames


def _read(path):
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB"), dtype=int))
    return im, out


def _expected_size(frames, idx, dpi):
    pts = np.concatenate([frames[i]["links"] for i in idx])
    dx = pts[:, 0].max() - pts[:, 0].min() + 0.4
    dz = pts[:, 1].max() - min(pts[:, 1].min(), 0.0) + 0.3
    return 7.0 * dpi, max(2.5, 7.0 * dz / dx + 0.8) * dpi


def test_gif_frames_size_and_rate(scene, tmp_path):
    robot, terrain, frames = scene
    path = write_animation(robot, terrain, frames, tmp_path / "a" / "climb.gif", fps=5.0,
                           max_frames=6, dpi=40)
    im, imgs = _read(path)
    assert im.format == "GIF"
    assert im.n_frames == 6  # sub-sampled evenly from 12
    assert im.info["duration"] == 200  # ms, 1 / fps
    idx = np.unique(np.linspace(0, 11, 6).round().astype(int))
    w, h = _expected_size(frames, idx, 40)
    assert im.size[0] == pytest.approx(w, abs=1)
    assert im.size[1] == pytest.approx(h, abs=1)


def test_frames_follow_the_robot(scene, tmp_path):
    """Every frame differs from the one before, and the dark pixels (track, tyres, outlines;
    the axes and the terrain do not move) drift right as the robot drives in +X."""
    robot, terrain, frames = scene
    _, imgs = _read(write_animation(robot, terrain, frames, tmp_path / "c.gif", dpi=40))
    assert len(imgs) == len(frames)
    for a, b in zip(imgs, imgs[1:], strict=False):
        assert np.any(a != b)
    cols = np.arange(imgs[0].shape[1])
    centroid = []
    for img in imgs:
        dark = img.sum(axis=-1) < 200
        centroid.append(float((dark.sum(axis=0) * cols).sum() / dark.sum()))
    assert np.all(np.diff(centroid) > 0)
    # nothing of a frame stays behind in the next (robot, time label): frame 9 drawn after
    # frame 0 (the same view) is frame 9 drawn first
    _, after = _read(write_animation(robot, terrain, [frames[0], frames[9]], tmp_path / "d.gif",
                                     dpi=40))
    _, first = _read(write_animation(robot, terrain, [frames[9], frames[0]], tmp_path / "e.gif",
                                     dpi=40))
    assert np.array_equal(after[1], first[0])
    assert not np.array_equal(after[0], after[1])


def test_fewer_frames_than_max_and_no_frames(scene, tmp_path):
    robot, terrain, frames = scene
    im, _ = _read(write_animation(robot, terrain, frames[:3], tmp_path / "f.gif", dpi=30))
    assert im.n_frames == 3
    with pytest.raises(ValueError, match="no frames"):
        write_animation(robot, terrain, [], tmp_path / "g.gif")


def test_draw_frame_png(scene, tmp_path):
    robot, terrain, frames = scene
    path = draw_frame(robot, terrain, frames[0], tmp_path / "p" / "f.png", dpi=50)
    im = Image.open(path)
    assert im.format == "PNG"
    assert im.size == (350, 175)  # 7 x 3.5 in at 50 dpi
    assert len(np.unique(np.asarray(im.convert("RGB")).reshape(-1, 3), axis=0)) > 8


def test_a_frame_in_an_unknown_format_is_refused_and_nothing_is_left(scene, tmp_path):
    """The image is written through a file object (atomically), so its format comes from the
    suffix: one PIL does not know is an error naming the path, and no file (nor temporary)
    is left."""
    robot, terrain, frames = scene
    with pytest.raises(InputError, match="suffix '.xyz'"):
        draw_frame(robot, terrain, frames[0], tmp_path / "f.xyz", dpi=30)
    assert list(tmp_path.iterdir()) == []


def test_import_is_lazy():
    code = ("import sys, xxbot.report.animation; "
            "sys.exit(any(m in sys.modules for m in ('matplotlib', 'PIL')))")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_animation_draws_the_robot_with_draw_robot(scene, tmp_path, monkeypatch):
    """The robot of every frame is drawn by draw_robot (once, without labels, the track given
    as the link hinges) and moved by move_robot: the styles have one definition."""
    import xxbot.report.drawing as drawing

    calls = {"draw": [], "move": 0}
    draw, move = drawing.draw_robot, drawing.move_robot

    def draw_spy(*a, **k):
        calls["draw"].append(k)
        return draw(*a, **k)

    def move_spy(*a, **k):
        calls["move"] += 1
        return move(*a, **k)

    monkeypatch.setattr(drawing, "draw_robot", draw_spy)
    monkeypatch.setattr(drawing, "move_robot", move_spy)
    robot, terrain, frames = scene
    write_animation(robot, terrain, frames[:4], tmp_path / "s.gif", dpi=30)
    assert len(calls["draw"]) == 1 and calls["draw"][0]["labels"] is False
    assert np.array_equal(calls["draw"][0]["track_path"], frames[0]["links"])
    assert calls["move"] == 4
