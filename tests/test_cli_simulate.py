"""``xxbot simulate`` and ``xxbot export-mjcf``: outputs exist, match the contract, are
consistent; bad input is a one-line error naming the option (exit 2)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import re
from pathlib import Path

import numpy as np
import pytest

from xxbot.cli.main import main
from xxbot.description.io import default_robot

mujoco = pytest.importorskip("mujoco")

SCHEMA = next((p / "shared" / "contracts" / "simulate.schema.json"
               for p in Path(__file__).resolve().parents
               if (p / "shared" / "contracts" / "simulate.schema.json").is_file()), None)


@pytest.fixture(scope="module")
def flat_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = main(["simulate", "--stairs", "140", "250", "0", "--duration", "3", "--links", "30",
                   "--no-statics", "--out", str(out)])
    assert rc == 0
    (out / "stdout.txt").write_text(printed.getvalue())
    return out


def test_outputs_exist(flat_run):
    for name in ("timeseries.csv", "simulate.json", "motor_torque.png", "forces.png",
                 "climb.gif", "comparison.txt", "model.xml"):
        assert (flat_run / name).stat().st_size > 0, name


def test_summary_matches_the_contract(flat_run):
    data = json.loads((flat_run / "simulate.json").read_text())
    if SCHEMA is not None:
        import jsonschema

        jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    assert data["track_links"] == 30
    from xxbot.dynamics.model import SimConfig

    assert data["timestep_s"] == pytest.approx(SimConfig().timestep)
    assert data["sim_time_s"] == pytest.approx(3.0, abs=0.02)
    assert data["real_time_factor"] == pytest.approx(data["sim_time_s"] / data["wall_time_s"])
    assert data["events"]["flat_ground"] is not None
    assert data["events"]["first_step"] is None  # flat: no steps
    snap = data["snapshots"]["flat_ground"]
    total = sum(snap[f"N{i}_N"] for i in range(3, 9)) + snap["N_span_N"]
    assert total == pytest.approx(default_robot().weight, rel=0.05)


def test_summary_line_prints_both_real_time_factors(flat_run):
    """The printed wall and CPU real-time factors are simulate.json's (to the printed digits)."""
    data = json.loads((flat_run / "simulate.json").read_text())
    text = (flat_run / "stdout.txt").read_text()
    m = re.search(r"simulated ([\d.]+) s in ([\d.]+) s wall, ([\d.]+) s CPU "
                  r"\(real-time factor ([\d.]+) wall, ([\d.]+) CPU\)", text)
    assert m is not None, text
    sim, wall, cpu, rtf, rtf_cpu = map(float, m.groups())
    assert sim == pytest.approx(data["sim_time_s"], abs=0.05)
    assert wall == pytest.approx(data["wall_time_s"], abs=0.05)
    assert cpu == pytest.approx(data["cpu_time_s"], abs=0.05)
    assert rtf == pytest.approx(data["real_time_factor"], abs=0.005)
    assert rtf_cpu == pytest.approx(data["real_time_factor_cpu"], abs=0.005)
    assert rtf_cpu == pytest.approx(data["sim_time_s"] / data["cpu_time_s"], abs=0.005)


def test_animation_has_a_frame_per_tenth_of_a_second(flat_run):
    """climb.gif: one frame every 0.1 s simulated (fewer than the 150-frame cap here), 7 in at
    72 dpi wide, and the picture changes over the run (the time label at least)."""
    from PIL import Image

    data = json.loads((flat_run / "simulate.json").read_text())
    im = Image.open(flat_run / "climb.gif")
    assert im.format == "GIF"
    assert abs(im.n_frames - (round(data["sim_time_s"] / 0.1) + 1)) <= 1
    assert im.size[0] == 504
    im.seek(0)
    first = np.asarray(im.convert("RGB"))
    im.seek(im.n_frames - 1)
    assert np.any(np.asarray(im.convert("RGB")) != first)


def test_timeseries_columns(flat_run):
    with open(flat_run / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    need = ["t_s", "x_m", "z_m", "pitch_deg", "F_el1_N", "F_el4_N", "N3_N", "N8_N", "T_up_N",
            "T_down_N", "motor_torque_Nm", "sprocket_speed_deg_s", "track_slip"]
    assert all(c in rows[0] for c in need)
    t = np.array([float(r["t_s"]) for r in rows])
    assert np.all(np.diff(t) > 0)
    fz = np.array([float(r["Fz_total_N"]) for r in rows])
    assert np.mean(fz[t > 1.0]) == pytest.approx(default_robot().weight, rel=0.02)


def test_springs_summary_is_the_time_series(flat_run):
    """simulate.json's ``springs`` (the bump-stop summary) holds each spring's shortest length
    and peak force of timeseries.csv (to its printed digits), and the printed line says which
    reached the bump stop: on flat ground none does."""
    data = json.loads((flat_run / "simulate.json").read_text())
    with open(flat_run / "timeseries.csv") as fh:
        rows = list(csv.DictReader(fh))
    robot = default_robot()
    assert sorted(data["springs"]) == ["S1", "S2", "S3", "S4"]
    for i, name in enumerate(("S1", "S2", "S3", "S4"), start=1):
        rec, sp = data["springs"][name], robot.spring(name)
        length = np.array([float(r[f"L{i}_m"]) for r in rows])
        force = np.array([float(r[f"F_el{i}_N"]) for r in rows])
        assert rec["min_length_m"] == pytest.approx(length.min(), rel=1e-5)
        assert rec["peak_force_N"] == pytest.approx(force.max(), rel=1e-5)
        assert rec["bump_stop_length_m"] == sp.min_length
        assert rec["min_length_m"] > sp.min_length
        assert rec["first_on_bump_stop_t_s"] is None and rec["on_bump_stop_s"] == 0.0
    assert "springs on their bump stop: none" in (flat_run / "stdout.txt").read_text()


def test_export_mjcf_loads(tmp_path):
    out = tmp_path / "xxbot.xml"
    assert main(["export-mjcf", "--out", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    # the four spring-dampers, plus one stop tendon per arm hinged on another arm
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TENDON, i) for i in range(m.ntendon)}
    assert {"S1", "S2", "S3", "S4"} <= names
    assert all(n.startswith("stop_") for n in names - {"S1", "S2", "S3", "S4"})
    assert m.nu == 1
    assert m.body_mass.sum() == pytest.approx(default_robot().mass, rel=1e-9)


@pytest.mark.parametrize(("args", "option"), [
    (["--stairs", "-140", "250", "4"], "--stairs"),
    (["--speed-deg-s", "0"], "--speed-deg-s"),
    (["--duration", "-1"], "--duration"),
    (["--links", "3"], "--links"),
    (["--timestep-ms", "50"], "--timestep-ms"),
    (["--descend", "--stairs", "140", "250", "0"], "--descend"),
])
def test_bad_input_names_the_option(tmp_path, capsys, args, option):
    rc = main(["simulate", *args, "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err
    assert option in err and len(err.strip().splitlines()) == 1


def test_comparison_table_hides_unverified_statics():
    """The side-by-side table prints a statics number only for a verified equilibrium, and says
    why otherwise; missing configurations print as '-'."""
    from types import SimpleNamespace

    from xxbot.dynamics.output import comparison_table

    snap = {"t_s": 5.0, "F_el1_N": 111.0, "F_el2_N": 222.0, "F_el3_N": 0.0, "F_el4_N": 0.0,
            "N3_N": 0.0, "N4_N": 0.0, "N5_N": 0.0, "N6_N": 0.0, "N7_N": 0.0, "N8_N": 0.0,
            "T_up_N": 0.0, "T_down_N": 0.0, "pitch_deg": 1.0}
    res = SimpleNamespace(snapshots={"flat_ground": snap},
                          events={"flat_ground": 5.0, "first_step": None, "second_step": None,
                                  "third_step": None})
    paper = {"F_el1": {"flat_ground": 265.0}}
    statics = {"flat_ground": {"F_el1": 98765.0, "_success": False, "_message": "tips"}}
    text = comparison_table(res, paper, statics)
    line = next(ln for ln in text.splitlines() if ln.startswith("F_el1"))
    assert "111" in line and "265" in line and "98765" not in line
    assert "not verified (tips)" in text
    # a verified equilibrium that is not ok (the robot tips there) is not called unverified
    statics["flat_ground"]["_verified"] = True
    assert "verified, but not ok (tips)" in comparison_table(res, paper, statics)
    del statics["flat_ground"]["_verified"]
    statics["flat_ground"]["_success"] = True
    assert "98765" in comparison_table(res, paper, statics)
    # a statics station other than the snapshot's (the nearest that verified) is said
    snap["x_m"] = 0.80
    statics["flat_ground"]["_x_m"] = 0.805
    assert "at x_A = 0.805 m, the nearest station that verifies" in comparison_table(
        res, paper, statics)


@pytest.fixture
def no_model(monkeypatch):
    """Building a model fails the test: bad input must be refused before any model is built."""
    import xxbot.dynamics.model as model_mod
    import xxbot.dynamics.simulate as sim_mod

    def refuse(*a, **k):
        raise AssertionError("a model was built for bad input")

    monkeypatch.setattr(model_mod, "build_model", refuse)
    monkeypatch.setattr(sim_mod, "build_model", refuse)


@pytest.mark.parametrize(("option", "value"), [
    ("--speed-deg-s", v) for v in ("-5", "0", "-0", "nan", "inf", "-inf", "361")
] + [
    ("--duration", v) for v in ("0", "-1", "nan", "inf")
] + [
    ("--timestep-ms", v) for v in ("0", "-1", "nan", "inf", "50", "1e-9")
] + [
    ("--max-torque-nm", v) for v in ("0", "-1", "nan", "inf")
] + [
    ("--links", v) for v in ("0", "-5", "7", "1000000")
] + [
    ("--chain-segments", v) for v in ("0", "-1")
])
def test_every_numeric_option_refuses_nonsense(tmp_path, no_model, option, value):
    """Zero, negative, NaN and infinite values of each numeric option are an InputError naming
    the option (raised before any model is built or the output folder is made)."""
    from click.testing import CliRunner

    from xxbot.cli.main import cli
    from xxbot.errors import InputError

    out = tmp_path / "x"
    res = CliRunner().invoke(cli, ["simulate", option, value, "--out", str(out)])
    assert isinstance(res.exception, InputError), res.output
    assert res.exception.field == option
    assert value.lstrip("-") in str(res.exception) or "got" in str(res.exception)
    assert not out.exists()


def test_negative_speed_says_why(capsys, tmp_path, no_model):
    """The one-line message names the option and the reason (the climb drives forward)."""
    rc = main(["simulate", "--speed-deg-s", "-5", "--out", str(tmp_path / "x")])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("Error: --speed-deg-s: ") and "positive" in err and "-5" in err
    assert len(err.splitlines()) == 1


def test_descend_starts_on_the_top_landing_and_drives_in_reverse(tmp_path, capsys):
    """--descend: the model (model.xml) spawns the robot on the top landing, and the run drives
    the sprocket backwards (a short run: 2 s of driving after settling)."""
    import xml.etree.ElementTree as ET

    out = tmp_path / "down"
    rc = main(["simulate", "--descend", "--stairs", "140", "250", "1", "--duration", "3",
               "--links", "30", "--no-animation", "--no-statics", "--out", str(out)])
    assert rc == 0
    data = json.loads((out / "simulate.json").read_text())
    assert data["travel"] == "rear_first" and data["outcome"] == "timeout"
    assert "without reaching the floor" in data["message"]
    root = ET.parse(out / "model.xml").getroot()
    sf = next(b for b in root.iter("body") if b.get("name") == "SF")
    assert float(sf.get("pos").split()[2]) > 0.14  # above the one step's top landing
    rows = (out / "timeseries.csv").read_text().splitlines()
    head = rows[0].split(",")
    speed = [float(r.split(",")[head.index("sprocket_speed_deg_s")]) for r in rows[-20:]]
    assert np.median(speed) < 0


def test_the_progress_bar_follows_the_simulated_time(monkeypatch):
    """On a terminal the bar shows the simulated time against the run's longest duration,
    which it learns from the simulation's first call; ``--no-progress`` turns it off."""
    import sys

    from xxbot.cli.simulate import time_bar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    err = Terminal()
    monkeypatch.setattr(sys, "stderr", err)
    bar, callback = time_bar(True)
    for t in (0.002, 0.5, 2.0):
        callback(t, 40.0)
    bar.close()
    assert bar.total == 40.0 and bar.n == pytest.approx(2.0)
    assert "2.0/40.0 s simulated" in err.getvalue()
    bar, callback = time_bar(False)
    callback(1.0, 10.0)
    bar.close()
    assert bar.disable
