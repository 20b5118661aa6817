"""``xxbot robot`` and ``xxbot show``; the drawing helpers; the resting pose of ``show``."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from xxbot.cli.main import main
from xxbot.cli.show import rest_on_terrain
from xxbot.description.io import default_robot, load_robot
from xxbot.description.terrain import Terrain
from xxbot.kinematics.forward import Kinematics
from xxbot.report.drawing import convex_belt, zigzag

ROBOT = default_robot()


def test_robot_prints_the_design(capsys):
    assert main(["robot"]) == 0
    out = capsys.readouterr().out
    assert f"total mass        {ROBOT.mass:.2f} kg" in out
    assert "nominal length 2845.000 mm" in out
    assert "at the design configuration 2845.000 mm" in out
    for name in ("W1", "W8", "SF", "BRR", "RSA", "S1", "S4"):
        assert f"  {name} " in out
    for s in ROBOT.springs:  # preload, stiffness, range of every spring
        assert f"[{s.min_length * 1e3:5.1f}, {s.max_length * 1e3:5.1f}] mm" in out
        assert f"{s.stiffness * 1e-3:6.2f} N/mm" in out
    assert f"{ROBOT.overall_length() * 1e3:.1f} mm" in out


def test_robot_save_round_trips(tmp_path, capsys):
    f = tmp_path / "mine.toml"
    assert main(["robot", "--save", str(f)]) == 0
    assert load_robot(f) == ROBOT
    assert main(["robot", "--robot", str(f)]) == 0
    assert "XXbot" in capsys.readouterr().out


def test_bad_robot_file_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    main(["robot", "--save", str(f)])
    capsys.readouterr()
    # the first spring in the file is S1: make its stiffness negative, whatever it is
    f.write_text(re.sub(r"stiffness_N_per_mm = [0-9.eE+-]+", "stiffness_N_per_mm = -8.0",
                        f.read_text(), count=1))
    assert main(["robot", "--robot", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "Error: springs.S1.stiffness_N_per_mm: must be > 0, got -8"
    assert main(["show", "--robot", str(tmp_path / "none.toml"), "--out",
                 str(tmp_path / "x.png")]) == 2
    assert "no such robot file" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["--flat"], ["--stairs", "140", "250", "3", "--x-mm", "2100"]])
def test_show_writes_a_png(tmp_path, args, capsys):
    out = tmp_path / "robot.png"
    assert main(["show", *args, "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000
    assert f"wrote {out}" in capsys.readouterr().out


@pytest.mark.parametrize(
    "args, words",
    [(["--flat", "--stairs", "140", "250", "3"], "--flat: give either"),
     (["--stairs", "140", "-250", "3"], "--stairs: RUN_MM must be a positive"),
     (["--stairs", "140", "x", "3"], "--stairs: RUN_MM must be a number"),
     (["--stairs", "140", "250", "0"], "--stairs: COUNT"),
     (["--x-mm", "abc"], "--x-mm: X must be a number"),
     (["--flat", "--out-of-range"], "No such option")],
)
def test_show_bad_input(tmp_path, args, words, capsys):
    rc = main(["show", *args, "--out", str(tmp_path / "a.png")])
    assert rc == 2
    err = capsys.readouterr().err
    assert words in err


def test_show_needs_a_png_path(tmp_path, capsys):
    assert main(["show", "--flat", "--out", str(tmp_path / "a.jpg")]) == 2
    assert "--out: must be a .png" in capsys.readouterr().err


def test_resting_pose_on_flat_ground():
    """Rigid at the design angles on flat ground: level, the lowest wheel on the ground, W3
    at the requested X."""
    kin = Kinematics(ROBOT)
    q = rest_on_terrain(ROBOT, Terrain.flat(6.0, x_start=-2.0), 0.5)
    assert q[2] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(q[3:] - q[2], ROBOT.design_dofs[3:])  # arms at their design angles
    c, r = kin.wheel_centers(q), kin.wheel_radii
    assert float(np.min(c[:, 1] - r)) == pytest.approx(0.0, abs=2e-3)  # polygonal circles
    assert kin.point(q, "W3")[0] == pytest.approx(0.5, abs=1e-12)


def test_resting_pose_on_stairs_does_not_cut_the_terrain():
    terrain = Terrain.staircase(0.14, 0.25, 4)
    kin = Kinematics(ROBOT)
    q = rest_on_terrain(ROBOT, terrain, terrain.parameters["x_start_m"] + 0.45)
    c, r = kin.wheel_centers(q), kin.wheel_radii
    belt = convex_belt(c, r, n=360)
    # no terrain vertex strictly inside the belt (1 mm tolerance for the polygonal circles)
    from matplotlib.path import Path

    inside = Path(belt).contains_points(np.asarray(terrain.surface()), radius=-1e-3)
    assert not inside.any()
    # and it rests: the belt touches the terrain (within the sampling)
    gap = min(float(np.min(np.hypot(*(belt - p).T))) for p in terrain.surface())
    assert gap < 5e-3
    assert 0.0 < q[2] < math.radians(45)  # nose-up on an ascending staircase


def test_zigzag_and_convex_belt():
    z = zigzag((0.0, 0.0), (0.1, 0.0), turns=5, width=0.01)
    assert np.allclose(z[0], (0.0, 0.0)) and np.allclose(z[-1], (0.1, 0.0))
    assert np.max(np.abs(z[:, 1])) == pytest.approx(0.01)
    # the convex belt of two equal circles has the closed-form length 2 pi r + 2 d
    belt = convex_belt(np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.1, 0.1]), n=2000)
    closed = np.vstack([belt, belt[:1]])
    length = float(np.sum(np.hypot(*np.diff(closed, axis=0).T)))
    assert length == pytest.approx(2 * math.pi * 0.1 + 2.0, rel=1e-5)


def test_draw_robot_on_an_axes():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from xxbot.report.drawing import draw_robot

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    q = ROBOT.design_dofs
    info = draw_robot(ax, ROBOT, q, terrain=Terrain.flat(), forces={"N3": ((0.76, -0.36),
                                                                            (0.0, 100.0))})
    assert info["track"]
    labels = {t.get_text() for t in ax.texts}
    assert {"W1", "W8", "S1", "S4", "A", "D", "F", "V", "E"} <= labels
    assert any(t.startswith("N3") for t in labels)
    fig.canvas.draw()
