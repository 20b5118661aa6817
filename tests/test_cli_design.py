"""``xxbot envelope | study | optimize``: bad input is a one-line error naming the option or the
field (exit 2); the commands on tiny grids with the real quasi-static climb."""

from __future__ import annotations

import csv
import json
import math

import pytest

from xxbot.cli.main import main


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["envelope", "--rise-mm", "200:100:10"], "--rise-mm"),
        (["envelope", "--run-mm", "a:b:c"], "--run-mm"),
        (["envelope", "--steps", "0"], "steps"),
        (["envelope", "--step-mm", "-5"], "--step-mm"),
        (["envelope", "--jobs", "0", "--rise-mm", "140", "--run-mm", "250"], "jobs"),
        # a grid corner beyond a terrain's reach is named before any climb starts
        (["envelope", "--rise-mm", "140,1e9", "--run-mm", "250"], "rise_mm"),
        (["envelope", "--rise-mm", "140", "--run-mm", "250,1e9"], "run_mm"),
        (["study", "--param", "springs.S2.preload_N=100:200:50", "--stairs", "1e9", "250"],
         "stairs"),
        (["optimize", "--param", "springs.S2.stiffness_N_per_mm=10:20", "--stairs", "140",
          "1e9"], "stairs"),
        (["study", "--param", "springs.S9.preload_N=1:2:1"], "springs.S9"),
        (["study", "--param", "springs.S2.preload_N"], "NAME=LO:HI"),
        (["study", "--param", "springs.S2.preload_N=100:200:50", "--metric", "beauty"],
         "metric"),
        (["optimize", "--param", "springs.S2.stiffness_N_per_mm=10"], "LO:HI"),
        (["optimize", "--param", "springs.S2.stiffness_N_per_mm=10:20",
          "--constraint", "mass_kg=<3"], "constraint"),
        # a malformed scheduler address: named before any client starts (a client made from
        # it raised a traceback from its thread and left the process hanging)
        (["envelope", "--rise-mm", "140", "--run-mm", "250", "--scheduler", "notanaddress"],
         "scheduler"),
        (["study", "--param", "springs.S2.preload_N=100:200:50", "--scheduler", "foo://x:1"],
         "scheduler"),
    ],
)
def test_bad_input_is_one_line_error(capsys, tmp_path, argv, needle):
    code, _, err = _run(capsys, *argv, "--out", str(tmp_path / "o"), "--no-progress")
    assert code == 2, err
    assert needle in err and "Traceback" not in err


def test_bad_robot_file(capsys, tmp_path):
    bad = tmp_path / "r.toml"
    bad.write_text("name = 3\n")
    code, _, err = _run(capsys, "envelope", "--robot", str(bad), "--rise-mm", "140",
                        "--run-mm", "250", "--out", str(tmp_path / "o"))
    assert code == 2 and "Error" in err


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_envelope_small_grid(capsys, tmp_path):
    """Two staircases: the paper's, whose verdict must be the climb's own (and inside the
    envelope when the default design climbs it), and a 300 mm rise, outside with a reason; a
    rerun resumes everything and rewrites the same CSV."""
    pytest.importorskip("xxbot.statics.climb", reason="the quasi-static solver")
    from xxbot.description.io import default_robot
    from xxbot.design.envelope import climb_metrics, staircase_terrain
    from xxbot.statics.climb import climb

    out = tmp_path / "env"
    argv = ["envelope", "--rise-mm", "140,300", "--run-mm", "250", "--steps", "1",
            "--step-mm", "50", "--out", str(out), "--no-progress"]
    code, stdout, err = _run(capsys, *argv, "--jobs", "2")
    assert code == 0, err
    rows = list(csv.DictReader((out / "envelope.csv").open()))
    assert [float(r["rise_mm"]) for r in rows] == [140.0, 300.0]
    paper, steep = rows
    robot = default_robot()
    direct = climb_metrics(climb(robot, staircase_terrain(0.14, 0.25, 1, "ascend"), "ascend",
                                 0.05), robot)
    assert (paper["climbs"] == "true") == direct["climbs"]
    assert paper["outcome"] == direct["outcome"]
    assert float(paper["worst_margin_mm"]) == pytest.approx(direct["worst_margin_mm"])
    if direct["climbs"]:
        assert float(paper["worst_margin_mm"]) > 0
        assert "paper's staircase 140 x 250 mm: climbs" in stdout
    else:
        assert paper["reason"]
    assert steep["climbs"] == "false" and steep["reason"] and steep["outcome"] != "ok"
    data = json.loads((out / "envelope.json").read_text())
    assert data["success"] and len(data["rows"]) == 2
    for name in ("envelope_verdict.png", "envelope_worst_margin_mm.png",
                 "envelope_peak_spring_ratio.png"):
        assert (out / name).stat().st_size > 1000
    # physics of the row: the spring ratio is the peak force over F0 + k (Lmax - Lmin)
    s = robot.spring(paper["peak_spring"])
    assert float(paper["peak_spring_limit_N"]) == pytest.approx(
        s.preload + s.stiffness * (s.max_length - s.min_length))
    assert float(paper["peak_spring_ratio"]) == pytest.approx(
        float(paper["peak_spring_N"]) / float(paper["peak_spring_limit_N"]))
    assert math.isclose(float(paper["slope_deg"]), math.degrees(math.atan(140 / 250)))
    before = (out / "envelope.csv").read_bytes()
    code, stdout, _ = _run(capsys, *argv, "--no-figures")
    assert code == 0 and "2 resumed" in stdout
    assert (out / "envelope.csv").read_bytes() == before


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_study_and_optimize_on_the_real_climb(capsys, tmp_path):
    """A one-parameter study and a short optimisation on the quasi-static climb of two
    120 x 250 mm steps at 10 mm: the files are written, the optimised robot file loads, and the
    optimum beats the start. There the worst margin is on the second tread and rises a little
    with the S2 preload up to about 440 N (measured 25 Dec, session 30: 23.748, 23.766 and
    23.768 mm at 320, 400 and 440 N, 23.766 mm at 480 N), so that the sensitivity is positive
    and two Nelder-Mead iterations find a higher preload that is better. Until session 30 the
    test climbed one step at 100 mm, whose stations straddled the stretch where S1 bottoms out
    (0.89-0.925 m at 5 mm): the search between stations (``climb._refine_extremes``) finds it
    now, and the default design no longer climbs there."""
    pytest.importorskip("xxbot.statics.climb", reason="the quasi-static solver")
    from xxbot.description.io import default_robot, load_robot

    p0 = default_robot().spring("S2").preload
    name = "springs.S2.preload_N"
    common = ["--stairs", "120", "250", "--steps", "2", "--step-mm", "10", "--no-progress",
              "--jobs", "2"]
    code, stdout, err = _run(capsys, "study", "--param", f"{name}={p0 * 0.8:g},{p0 * 1.2:g}",
                             "--metric", "worst_margin", *common, "--out", str(tmp_path / "s"))
    assert code == 0, err
    ranking = list(csv.DictReader((tmp_path / "s" / "sensitivity.csv").open()))
    assert [r["param"] for r in ranking] == [name]
    assert float(ranking[0]["base"]) == pytest.approx(p0)
    assert float(ranking[0]["dM_dp"]) > 0
    assert (tmp_path / "s" / "sensitivity.png").is_file()

    code, stdout, err = _run(capsys, "optimize", "--param", f"{name}={p0 * 0.8:g}:{p0 * 1.2:g}",
                             "--objective", "worst_margin", "--method", "nelder-mead",
                             "--maxiter", "2", "--popsize", "1", *common,
                             "--out", str(tmp_path / "o"))
    assert code == 0, err
    data = json.loads((tmp_path / "o" / "optimize.json").read_text())
    robot = load_robot(tmp_path / "o" / "optimized.toml")
    assert robot.spring("S2").preload == pytest.approx(data["best"]["params"][name])
    assert data["start"]["feasible"] and data["best"]["feasible"]
    assert data["best"]["objective"] > data["start"]["objective"]
    assert data["best"]["params"][name] > p0
    assert data["improvement"] == pytest.approx(
        data["best"]["objective"] - data["start"]["objective"])
    assert (tmp_path / "o" / "before_after.png").is_file()


@pytest.mark.timeout(2400)
def test_a_descent_envelope_says_descended(capsys, tmp_path):
    """The console and the figures of a descent's envelope name its direction of travel."""
    pytest.importorskip("xxbot.statics.climb", reason="the quasi-static solver")
    out = tmp_path / "env"
    code, stdout, err = _run(capsys, "envelope", "--rise-mm", "140", "--run-mm", "250",
                             "--steps", "1", "--step-mm", "50", "--descend", "--out", str(out),
                             "--no-progress", "--no-figures", "--jobs", "1")
    assert code == 0, err
    row = next(csv.DictReader((out / "envelope.csv").open()))
    assert "staircases descended (descend, rear first)" in stdout
    assert "climb" not in stdout.split("verdicts:")[1].split("\n")[0]
    passed = "descends" if row["climbs"] == "true" else "does NOT descend"
    assert f"paper's staircase 140 x 250 mm: {passed}" in stdout


def test_ctrl_c_in_a_sweep_says_how_to_go_on(capsys, tmp_path, monkeypatch):
    """Ctrl-C during ``xxbot envelope``: one line saying how far it got and that the same
    command goes on from there, exit 130 (it printed "Aborted." before)."""
    from xxbot.design import envelope as envelope_module
    from xxbot.errors import SweepInterrupted

    def interrupted(*args, **kwargs):
        raise SweepInterrupted(3, 10, str(tmp_path / "o" / ".sweep" / "envelope.jsonl"))

    monkeypatch.setattr(envelope_module, "envelope", interrupted)
    code, _, err = _run(capsys, "envelope", "--rise-mm", "140", "--run-mm", "250", "--out",
                        str(tmp_path / "o"), "--no-progress")
    assert code == 130, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("Interrupted with 3 of 10 tasks done") and "run the same command" \
        in last and "Traceback" not in err


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_envelope_validates_in_the_dynamic_simulation(capsys, tmp_path):
    """``--validate-dynamics``: each row's dyn_* columns are the dynamic simulation of that
    staircase (the same outcome and simulated time as ``simulate`` run here on its own), the
    agreement is the comparison of the two verdicts, the figure is written; a rerun resumes
    the rows with their dynamic columns. One 1-step staircase, the quasi-static sweep at 50 mm
    (a few seconds of simulation)."""
    pytest.importorskip("mujoco")
    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.dynamics.simulate import simulate

    out = tmp_path / "env"
    argv = ["envelope", "--rise-mm", "140", "--run-mm", "250", "--steps", "1", "--step-mm",
            "50", "--validate-dynamics", "--out", str(out), "--no-progress", "--jobs", "1"]
    code, stdout, err = _run(capsys, *argv)
    assert code == 0, err
    row = next(csv.DictReader((out / "envelope.csv").open()))
    direct = simulate(default_robot(), Terrain.staircase(0.14, 0.25, 1), frame_dt=0.0)
    assert row["dyn_outcome"] == direct.outcome
    assert row["dyn_reason"] == direct.message
    assert float(row["dyn_time_s"]) == pytest.approx(direct.sim_time, abs=1e-9)
    assert (row["dyn_climbs"] == "true") == (direct.outcome == "climbed")
    assert (row["dyn_agrees"] == "true") == (row["dyn_climbs"] == row["climbs"])
    hit = sorted(n for n, v in direct.springs.items() if v["first_on_bump_stop_t_s"] is not None)
    assert row["dyn_springs_on_bump_stop"] == ";".join(hit)
    assert float(row["dyn_peak_spring_ratio"]) == pytest.approx(max(
        v["peak_force_N"] / v["bump_stop_force_N"] for v in direct.springs.values()))
    assert (out / "envelope_dynamics.png").stat().st_size > 1000
    assert "dynamic simulation: " in stdout and "the verdicts agree at " in stdout
    assert f"dynamics {direct.outcome}" in stdout  # on the paper's staircase line
    before = (out / "envelope.csv").read_bytes()
    code, stdout, _ = _run(capsys, *argv, "--no-figures")
    assert code == 0 and "1 resumed" in stdout
    assert (out / "envelope.csv").read_bytes() == before
