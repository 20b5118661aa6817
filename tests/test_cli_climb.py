"""``xxbot climb`` end to end: bad input is a one-line error (exit 2), the default climb writes
every file, a staircase the robot cannot climb gets a verdict, not a crash."""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import pytest

from xxbot.cli.main import main

#: The solver goal is a whole 5 mm climb in < 2 s; a sweep that hangs fails, not the suite.
pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[1]
SCHEMA = REPO.parent / "shared" / "contracts" / "climb.schema.json"


@pytest.mark.parametrize("stairs", [
    ["-140", "250", "4"],
    ["140", "0", "4"],
    ["140", "250", "0"],
    ["nan", "250", "4"],
    ["abc", "250", "4"],
    ["140", "250", "2.5"],
    ["1e9", "250", "4"],  # beyond the reach of a terrain (1e6 m)
    ["140", "1e9", "4"],
])
def test_bad_stairs_exit_2_naming_the_option(stairs: list[str], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["climb", "--stairs", *stairs, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert "--stairs" in err
    assert len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, option", [
    (["--step-mm", "0"], "--step-mm"),
    (["--step-mm", "-5"], "--step-mm"),
    (["--mu-s", "-1"], "--mu-s"),
])
def test_bad_options_exit_2(args: list[str], option: str, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["climb", *args, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and option in err and len(err.splitlines()) == 1


def test_bad_robot_file_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "r.toml"
    bad.write_text("name = 3\n")
    rc = main(["climb", "--robot", str(bad), "--out", str(tmp_path / "o")])
    assert rc == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_climb_writes_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A 1-step staircase, 50 mm sweep (fast: 26 stations): every file, the table and the
    summary; exit 0 whatever the verdict (no --strict)."""
    out = tmp_path / "climb"
    rc = main(["climb", "--stairs", "140", "250", "1", "--step-mm", "50", "--no-progress",
               "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    for name in ("climb.json", "climb.csv", "angles.png", "forces.png", "snapshots.png",
                 "paper_comparison.csv", "paper_comparison.md", "summary.txt", "summary.json"):
        p = out / name
        assert p.is_file() and p.stat().st_size > 0, name
    assert not [p for p in out.iterdir() if p.name.startswith(".")], "temporary files left"
    for name in ("angles.png", "forces.png", "snapshots.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((out / "climb.json").read_text())
    if SCHEMA.is_file():
        import jsonschema

        jsonschema.validate(data, json.loads(SCHEMA.read_text()))
    # Printed: the comparison table (every quantity of Tables 5-8) and the summary.
    for q in ("F_el1", "F_el4", "N3", "N8", "N_C1", "N_C3", "T_up", "T_down"):
        assert q in text
    assert "Verdict:" in text and "Peak spring force" in text and "Peak drive torque" in text
    assert "Worst stability margin" in text and "Snap-throughs" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_stations"] == len(data["stations"])
    rows = (out / "climb.csv").read_text().splitlines()
    assert len(rows) == len(data["stations"]) + 1


def test_descent_front_first(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Front first down one step (140 x 250 mm, 50 mm steps). On this sweep Newton fails at
    iterates whose traction contacts' normal forces sum to less than zero (measured 20 Dec:
    -3074 N and -291183 N): their traction point is infinite, built without a RuntimeWarning,
    and such a station is no success. The verdict is the physics' (measured 23 Dec: NOT
    DESCENDED, the robot tips forwards as its front wheel leaves the nosing)."""
    out = tmp_path / "down"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        rc = main(["climb", "--descend", "--front-first", "--stairs", "140", "250", "1",
                   "--step-mm", "50", "--no-figures", "--no-progress", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    data = json.loads((out / "climb.json").read_text())
    assert (data["direction"], data["travel"]) == ("descend", "front_first")
    poly = data["terrain"]["polyline_m"]
    assert poly[0][1] > poly[-1][1]  # the travelled staircase: starts on the top landing
    assert re.search(r"Verdict: (NOT )?DESCENDED", text) and "rear first" not in text
    assert data["stations"]
    for st in data["stations"]:
        point = st["traction"]["point_m"]
        if point is None or not all(v is not None and math.isfinite(v) for v in point):
            assert not st["success"]


def test_descent(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "down"
    rc = main(["climb", "--descend", "--stairs", "140", "250", "1", "--step-mm", "50",
               "--no-figures", "--no-progress", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    data = json.loads((out / "climb.json").read_text())
    assert data["direction"] == "descend"
    # rear first by default, in the robot's frame: the staircase goes up in +X and the
    # stations run down it from the top landing
    assert data["travel"] == "rear_first"
    poly = data["terrain"]["polyline_m"]
    assert poly[0][1] < poly[-1][1]
    z = [st["dofs"]["z_A_m"] for st in data["stations"]]
    assert z[0] > z[-1]  # starts on the top landing
    assert "Verdict:" in text and "DESCENDED (rear first)" in text
    # the Stations line says what it counts: ok stations and, apart, the verified equilibria
    # (audit passed), which include stations that would tip or have a spring on its bump stop
    st = data["stations"]
    n_ok = sum(s["success"] for s in st)
    n_verified = sum(s["audit"]["success"] for s in st)
    assert f"Stations: {n_ok}/{len(st)} ok ({n_verified} verified equilibria)." in text
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["n_ok"], summary["n_verified"]) == (n_ok, n_verified)
    if n_ok < len(st):
        assert f"{len(st) - n_ok} station(s) not ok" in text


def test_too_steep_is_a_verdict_not_a_crash(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """A 450 mm riser is higher than the robot can climb: the sweep runs, writes its files,
    says where it fails and why, and (with --strict) exits 1; without --strict it would be 0
    (see test_climb_writes_everything for a 0)."""
    out = tmp_path / "steep"
    with pytest.raises(SystemExit) as exc:
        main(["climb", "--stairs", "450", "250", "1", "--step-mm", "100", "--no-figures",
              "--no-progress", "--strict", "--out", str(out)])
    assert exc.value.code == 1
    text = capsys.readouterr().out
    assert "Verdict: NOT CLIMBED" in text
    data = json.loads((out / "climb.json").read_text())
    failed = [s for s in data["stations"] if not s["success"]]
    assert failed
    assert all(s["message"] and s["message"] != "ok" for s in failed)
    # the summary names the failure kinds it found, with where
    for s in failed:
        assert (s.get("outcome") or s["message"]) in text
    assert (out / "summary.txt").read_text().startswith("Verdict: NOT CLIMBED")


def test_summary_line_counts_ok_and_verified_apart() -> None:
    """A verified equilibrium that is not ok (tips, spring on its bump stop) counts as verified
    but not as ok; a station without a passed audit counts as neither."""
    from xxbot.report.tables import ClimbSummary

    text = ClimbSummary(direction="descend", n_stations=202, n_ok=135, n_verified=181,
                        climbed=False, mu_s=0.9).to_text()
    assert "Stations: 135/202 ok (181 verified equilibria)." in text.splitlines()
    assert "67 station(s) not ok" in text


@pytest.mark.parametrize("argv", [
    ["climb"],
    ["envelope", "--rise-mm", "140", "--run-mm", "250"],
    ["study", "--param", "springs.S2.preload_N=100:200:50"],
    ["optimize", "--param", "springs.S2.preload_N=100:200"],
    ["simulate"],
    ["export-mjcf"],
])
def test_an_output_folder_that_cannot_be_written_is_named(
        argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``--out`` under a plain file: the folder cannot be made, and the command says so in one
    line naming ``--out`` before it computes anything (it raised ``NotADirectoryError`` from
    ``mkdir`` until 25 Dec, session 28)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    out = blocker / ("model.xml" if argv[0] == "export-mjcf" else "out")
    rc = main([*argv, "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.startswith("Error: --out: cannot write in the folder") and "Traceback" not in err
    assert len(err.splitlines()) == 1, err


@pytest.mark.parametrize("argv", [["show", "--out"], ["robot", "--save"]])
def test_an_output_file_whose_folder_is_a_file_is_named(
        argv: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``xxbot show --out`` and ``xxbot robot --save`` under a plain file: one line naming the
    option (a traceback from the temporary file's creation until 25 Dec, session 28)."""
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    rc = main([*argv, str(blocker / ("x.png" if argv[0] == "show" else "x.toml"))])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err == f"Error: {argv[1]}: not a folder: {blocker}"
