"""Robot-file parameters, building codes, parameter study / sensitivity and the optimiser,
checked against closed forms with the geometric evaluation (independent of the climb solver)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot, robot_to_dict
from xxbot.design.codes import BUILDING_CODES, codes_met
from xxbot.design.optimize import Constraint, optimize
from xxbot.design.params import get_value, numeric_fields, set_values, variant
from xxbot.design.study import aggregate, metric_info, study
from xxbot.errors import InputError

GEOM = "xxbot.design.evaluate:geometry"
W8Z = "wheels.W8.center_mm.1"


def _z8(robot) -> float:
    """W8's Z in the file [mm] (derived: the default design's numbers may move)."""
    return round(robot.wheel("W8").center[1] * 1e3, 6)


@pytest.fixture(scope="module")
def robot():
    return default_robot()


# ----------------------------------------------------------------------------- parameters
def test_variant_sets_file_fields_in_file_units(robot):
    r2 = variant(robot, {"springs.S2.stiffness_N_per_mm": 20.0, "bodies.SF.cog_mm.0": 460.0})
    assert r2.spring("S2").stiffness == pytest.approx(20.0e3)
    assert r2.body("SF").cog[0] == pytest.approx(0.460)
    k0 = robot.spring("S2").stiffness
    assert default_robot().spring("S2").stiffness == k0  # the base is untouched
    data = robot_to_dict(robot)
    assert get_value(data, "bodies.SF.cog_mm[0]") == get_value(data, "bodies.SF.cog_mm.0")
    names = dict(numeric_fields(data))
    assert names["springs.S2.stiffness_N_per_mm"] == pytest.approx(k0 * 1e-3)
    assert "wheels.W3.center_mm.1" in names and "bodies.SF.outline_mm.0.1" in names


def test_bad_parameters_name_the_field(robot):
    data = robot_to_dict(robot)
    with pytest.raises(InputError, match="springs.S9"):
        get_value(data, "springs.S9.stiffness_N_per_mm")
    with pytest.raises(InputError, match="not a numeric field"):
        get_value(data, "name")
    with pytest.raises(InputError, match="out of range"):
        get_value(data, "bodies.SF.cog_mm.2")
    with pytest.raises(InputError, match="finite"):
        set_values(data, {"springs.S2.preload_N": math.nan})
    with pytest.raises(InputError, match="springs.S2"):
        variant(robot, {"springs.S2.min_length_mm": 500.0})  # not a valid robot


@settings(max_examples=25, deadline=None)
@given(v=st.floats(5.0, 40.0))
def test_set_then_get_round_trips(v):
    data = robot_to_dict(default_robot())
    assert get_value(set_values(data, {"springs.S1.stiffness_N_per_mm": v}),
                     "springs.S1.stiffness_N_per_mm") == v


# ---------------------------------------------------------------------------------- codes
def test_building_codes():
    assert "UK private stair" in codes_met(200.0, 250.0)  # 2R+G = 650, pitch 38.7 deg
    assert "UK private stair" not in codes_met(220.0, 230.0)  # pitch 43.7 > 42 deg
    assert "IBC commercial" in codes_met(178.0, 279.0)
    assert "IBC commercial" not in codes_met(180.0, 300.0)
    assert codes_met(140.0, 260.0) == ["IBC residential (R-3)"]  # 2R+G = 540 < 550 (ADK)
    assert codes_met(140.0, 250.0) == []  # the paper's staircase: going < 254 mm (IBC R-3)
    assert codes_met(260.0, 200.0) == []
    for c in BUILDING_CODES:
        assert c.rise[0] < c.rise[1] and c.going[0] < c.going[1] and c.source


# ---------------------------------------------------------------------------------- study
def test_metric_names():
    assert metric_info("worst_margin")[0] == "worst_margin_mm"
    assert metric_info("peak_torque")[0] == "peak_torque_Nm"
    assert metric_info("worst_margin")[1][2] is True
    with pytest.raises(InputError, match="metric"):
        metric_info("beauty")
    rows = [{"worst_margin_mm": 3.0, "climbs": True}, {"worst_margin_mm": -1.0, "climbs": False}]
    assert aggregate(rows, "worst_margin") == -1.0
    assert aggregate(rows, "climbed_fraction") == 0.5


def test_sensitivity_matches_the_closed_form(robot, tmp_path):
    """Ground span of the track = |W3 - W8|: its derivative in W8's Z is (z8 - z3) / span, so
    effect = z8 (z8 - z3) / span / pitch for nosings_spanned, and a spring has no effect."""
    stairs = [(140.0, 250.0), (170.0, 280.0)]
    z0 = _z8(robot)
    zs = [z0 - 10.0, z0, z0 + 10.0]
    res = study(robot, {W8Z: zs,
                        "springs.S2.stiffness_N_per_mm": [10.0, 20.0]}, stairs,
                metric="nosings_spanned", evaluation=GEOM, jobs=1, progress=False,
                out=tmp_path, rel_step=0.01)
    assert res.success, res.message
    (x3, z3), (x8, z8) = robot.wheel("W3").center, robot.wheel("W8").center
    span = math.hypot(x3 - x8, z3 - z8) * 1e3
    pitch = max(math.hypot(r, g) for r, g in stairs)  # worst case: the largest nosing pitch
    expected = (z8 * 1e3) * ((z8 - z3) * 1e3) / span / pitch
    top = res.ranking[0]
    assert top["param"] == W8Z
    assert top["effect"] == pytest.approx(expected, rel=1e-3)
    assert top["elasticity"] == pytest.approx(expected / (span / pitch), rel=1e-3)
    spring = res.ranking[1]
    assert spring["param"] == "springs.S2.stiffness_N_per_mm" and spring["effect"] == 0.0
    curve = res.curves[W8Z]
    assert [p["value"] for p in curve] == zs
    for p in curve:
        assert p["metric"] == pytest.approx(
            math.hypot(x3 * 1e3 - x8 * 1e3, z3 * 1e3 - p["value"]) / pitch)
    assert (tmp_path / "study.csv").is_file() and (tmp_path / "sensitivity.csv").is_file()
    again = study(robot, {W8Z: zs,
                          "springs.S2.stiffness_N_per_mm": [10.0, 20.0]}, stairs,
                  metric="nosings_spanned", evaluation=GEOM, jobs=1, progress=False,
                  out=tmp_path, rel_step=0.01)
    assert again.sweep.n_computed == 0  # resumed from the store


def test_study_bad_input(robot):
    with pytest.raises(InputError, match="param"):
        study(robot, {}, evaluation=GEOM)
    with pytest.raises(InputError, match="springs.S7"):
        study(robot, {"springs.S7.preload_N": [1.0]}, evaluation=GEOM)
    with pytest.raises(InputError, match="stairs"):
        study(robot, {W8Z: [_z8(robot)]}, [(-1.0, 250.0)], evaluation=GEOM)


# ------------------------------------------------------------------------------- optimise
@pytest.mark.parametrize(("settings", "field"), [
    ({"stepz": 0.005}, "settings"),  # misspelt: was ignored, the default step used
    ({"step_mm": 5}, "settings"),
    ({"step_m": "abc"}, "step_m"),  # was a ValueError from float()
    ({"step_m": 0.5}, "step_mm"),
    ({"count": "3"}, "steps"),  # was accepted through int()
    ({"count": float("nan")}, "steps"),
    ({"count": 2.5}, "steps"),
    ({"count": True}, "steps"),
    ({"direction": "up"}, "direction"),
    ({"rear_first": "yes"}, "rear_first"),
])
def test_climb_settings_are_checked_by_key_and_type(settings, field):
    from xxbot.design.envelope import check_settings

    with pytest.raises(InputError) as exc:
        check_settings(settings)
    assert exc.value.field == field


def test_climb_settings_take_numpy_numbers():
    import numpy as np

    from xxbot.design.envelope import check_settings

    st = check_settings({"count": np.int64(2), "step_m": np.float64(0.01)})
    assert st["count"] == 2 and type(st["count"]) is int and st["step_m"] == 0.01


def test_constraint_parse():
    c = Constraint.parse("overall_length_mm<=1150")
    assert (c.name, c.op, c.limit) == ("overall_length_mm", "<=", 1150.0)
    assert c.violation(1100.0) == 0.0 and c.violation(1265.0) == pytest.approx(0.1)
    assert Constraint.parse("worst_margin >= 20").name == "worst_margin_mm"
    for bad in ("mass_kg<", "mass_kg==3", "beauty<=3"):
        with pytest.raises(InputError):
            Constraint.parse(bad)


@pytest.mark.parametrize("method", ["differential_evolution", "nelder-mead"])
def test_optimiser_finds_the_constrained_optimum(robot, method):
    """Maximise the nosings under the track over W8's Z (+-10 mm) with the ground span limited
    to its value at |z8 - z3| = |dz0| + 5 mm: the optimum is on the constraint,
    |z8 - z3| = sqrt(limit^2 - dx^2) (closed form)."""
    (x3, z3), (x8, z8) = robot.wheel("W3").center, robot.wheel("W8").center
    dx, dz0 = (x3 - x8) * 1e3, abs(z8 - z3) * 1e3
    limit = round(math.hypot(dx, dz0 + 5.0), 6)
    z0 = _z8(robot)
    res = optimize(robot, {W8Z: (z0 - 10.0, z0 + 10.0)}, objective="nosings_spanned",
                   stairs=[(140.0, 250.0)], constraints=[f"ground_span_mm<={limit}"],
                   evaluation=GEOM, method=method, maxiter=30, popsize=8, jobs=1,
                   progress=False)
    assert res.best.feasible and res.start.feasible
    assert res.improvement > 0
    assert abs(res.best.params[W8Z] - z3 * 1e3) == pytest.approx(
        math.sqrt(limit**2 - dx**2), abs=0.3)
    assert res.robot.wheel("W8").center[1] == pytest.approx(res.best.params[W8Z] * 1e-3)
    # every feasible design in the history meets the constraint
    assert all(h.values[f"ground_span_mm<={limit:g}"] <= limit + 1e-9
               for h in res.history if h.feasible)


def test_optimiser_resumes_from_its_store(robot, tmp_path):
    z0 = _z8(robot)
    span0 = math.dist(robot.wheel("W3").center, robot.wheel("W8").center) * 1e3
    kw = dict(objective="nosings_spanned", stairs=[(140.0, 250.0)],
              constraints=[f"ground_span_mm<={span0 + 0.1:.6f}"], evaluation=GEOM, maxiter=5,
              popsize=4, jobs=1, progress=False, out=tmp_path)
    a = optimize(robot, {W8Z: (z0 - 10.0, z0 + 10.0)}, **kw)
    b = optimize(robot, {W8Z: (z0 - 10.0, z0 + 10.0)}, **kw)
    assert a.best.params == b.best.params and a.best.objective == b.best.objective
    lines = (tmp_path / ".sweep" / "optimize.jsonl").read_text().splitlines()
    assert len(lines) == a.n_evaluations  # the second run computed nothing new


def test_optimiser_bad_input(robot):
    with pytest.raises(InputError, match="param"):
        optimize(robot, {}, evaluation=GEOM)
    with pytest.raises(InputError, match="LO < HI"):
        optimize(robot, {W8Z: (_z8(robot) + 10.0, _z8(robot) - 10.0)}, evaluation=GEOM)
    with pytest.raises(InputError, match="method"):
        optimize(robot, {W8Z: (_z8(robot) - 10.0, _z8(robot) + 10.0)}, evaluation=GEOM,
                 method="magic",
                 objective="nosings_spanned", progress=False, jobs=1)
    for seed in (-1, 2**32, 1.5, True):  # -1 was a ValueError from numpy's seeding
        with pytest.raises(InputError, match="seed"):
            optimize(robot, {W8Z: (_z8(robot) - 10.0, _z8(robot) + 10.0)}, evaluation=GEOM,
                     seed=seed, objective="nosings_spanned", progress=False, jobs=1)


def test_ctrl_c_in_the_optimiser_says_it_was_a_batch(robot, tmp_path, monkeypatch):
    """Ctrl-C while the optimiser evaluates a batch: the interruption names the batch and how
    many designs were evaluated before it."""
    from xxbot.design import optimize as optimize_module
    from xxbot.errors import SweepInterrupted

    def interrupted(*args, **kwargs):
        raise SweepInterrupted(2, 6, str(tmp_path / "s.jsonl"))

    monkeypatch.setattr(optimize_module, "run_sweep", interrupted)
    with pytest.raises(SweepInterrupted, match="of a batch of the optimiser") as exc:
        optimize(robot, {W8Z: (_z8(robot) - 5.0, _z8(robot) + 5.0)}, objective="worst_margin",
                 stairs=[(140.0, 250.0)], evaluation=GEOM, method="nelder-mead", maxiter=2,
                 progress=False)
    assert (exc.value.done, exc.value.total) == (2, 6)
    assert "0 designs evaluated before it" in str(exc.value)


def test_dynamic_validation_says_when_it_cannot_run(robot, tmp_path):
    from xxbot.design import dynamic

    if dynamic.available():
        res = dynamic.validate(robot, [(140.0, 250.0)],
                               {"direction": "descend", "rear_first": False}, tmp_path)
        assert res["ran"] is False and "rear first only" in res["message"]
    else:
        res = dynamic.validate(robot, [(140.0, 250.0)], {"count": 3}, tmp_path)
        assert res["ran"] is False and "not installed" in res["message"]


def test_design_figures_are_written(robot, tmp_path):
    from xxbot.design.evaluate import robot_context
    from xxbot.design.sweep import run_sweep
    from xxbot.report.design_plots import (
        plot_envelope_metric,
        plot_envelope_verdict,
        plot_history,
        plot_sensitivity,
        plot_study,
    )

    rises, runs = [120.0, 160.0, 200.0], [220.0, 260.0, 300.0]
    tasks = [{"rise_mm": r, "run_mm": g} for r in rises for g in runs]
    rows = run_sweep(GEOM, tasks, robot_context(robot), jobs=1, progress=False).rows
    for row in rows:  # a verdict to draw: the geometric pre-check
        row["climbs"], row["outcome"] = row["geometric_ok"], "ok"
    paths = [plot_envelope_metric(rows, rises, runs, "slope_deg", "slope", "deg",
                                  tmp_path / "m.png"),
             plot_envelope_verdict(rows, rises, runs, tmp_path / "v.png")]
    z0 = _z8(robot)
    res = study(robot, {W8Z: [z0 - 5.0, z0 + 5.0]}, [(140.0, 250.0)], metric="nosings_spanned",
                evaluation=GEOM, jobs=1, progress=False)
    paths.append(plot_study([r for r in res.rows if r["params"]], W8Z, ["nosings_spanned"],
                            {}, tmp_path / "s.png"))
    paths.append(plot_sensitivity(res.ranking, "nosings_spanned", tmp_path / "k.png"))
    hist = [{"objective": 1.0, "feasible": True}, {"objective": 2.0, "feasible": False},
            {"objective": 1.5, "feasible": True}]
    paths.append(plot_history(hist, "x", tmp_path / "h.png"))
    for p in paths:
        assert p.stat().st_size > 1000
    assert sorted(q.name for q in tmp_path.iterdir()) == ["h.png", "k.png", "m.png", "s.png",
                                                         "v.png"]  # no temporary file left


@pytest.mark.slow
def test_dynamic_validation_of_a_descent_goes_down_rear_first(robot, tmp_path):
    """A descent is validated by the dynamic descent in reverse (xxbot simulate --descend):
    the default goes down a 1-step staircase (a few seconds of simulation)."""
    from xxbot.design import dynamic

    if not dynamic.available():
        pytest.skip("xxbot simulate not installed")
    res = dynamic.validate(robot, [(140.0, 250.0)], {"direction": "descend", "count": 1},
                           tmp_path)
    assert res["ran"] and res["climbed"], res["message"]
    assert res["runs"][0]["message"].startswith("descended 1 step rear first")
    # the springs' bump stops, from the run's simulate.json
    run = res["runs"][0]
    assert sorted(run["springs"]) == ["S1", "S2", "S3", "S4"]
    assert run["springs_on_bump_stop"] == sorted(
        n for n, v in run["springs"].items() if v["first_on_bump_stop_t_s"] is not None)
    assert res["springs_free"] == (not run["springs_on_bump_stop"])
    assert ("on the bump stop" in res["message"]) == (not res["springs_free"])


def test_every_verdict_an_envelope_row_can_carry_has_its_own_colour():
    """A row's outcome is a station outcome that fails the verdict (every one but
    "between_branches", which passes it), "slips" (friction above mu_s), "invalid_design" or
    "error" (design/envelope.py); the verdict map draws an unknown one as "error"."""
    from xxbot.report.design_plots import OUTCOME_COLORS
    from xxbot.statics.result import BETWEEN_BRANCHES, OUTCOMES, SLIPS

    possible = (set(OUTCOMES) - {BETWEEN_BRANCHES}) | {SLIPS, "invalid_design", "error"}
    assert possible <= set(OUTCOME_COLORS)
    colours = [OUTCOME_COLORS[k] for k in possible]
    assert len(set(colours)) == len(colours)


@pytest.mark.parametrize("direction, passed, failed", [("ascend", "climbs", "not climbed"),
                                                       ("descend", "descends", "not descended")])
def test_envelope_figures_name_the_direction_of_travel(tmp_path, monkeypatch, direction, passed,
                                                       failed):
    from xxbot.report import design_plots

    figures = []

    def keep(fig, path, **kwargs):
        figures.append(fig)
        return path

    monkeypatch.setattr(design_plots, "atomic_savefig", keep)
    rises, runs = [120.0, 200.0], [250.0, 300.0]
    rows = [{"rise_mm": r, "run_mm": g, "climbs": r < 150, "outcome": "ok" if r < 150 else
             "tips_backward", "worst_margin_mm": 10.0} for r in rises for g in runs]
    design_plots.plot_envelope_verdict(rows, rises, runs, tmp_path / "v.png", direction=direction)
    design_plots.plot_envelope_metric(rows, rises, runs, "worst_margin_mm", "margin", "mm",
                                      tmp_path / "m.png", direction=direction)
    verdict, metric = ([t.get_text() for t in fig.legends[0].get_texts()] for fig in figures)
    assert passed in verdict and "tips backward" in verdict
    assert failed in metric


def test_the_dynamics_setting_is_a_flag_kept_only_when_set():
    """``dynamics`` in the envelope's settings: true or false (anything else names the
    field); false is dropped, so that rows stored without it keep their key."""
    from xxbot.design.envelope import check_settings
    from xxbot.errors import InputError

    assert check_settings({"dynamics": True})["dynamics"] is True
    assert "dynamics" not in check_settings({"dynamics": False})
    assert check_settings({"dynamics": False}) == check_settings({})
    with pytest.raises(InputError, match="dynamics"):
        check_settings({"dynamics": "yes"})


def test_a_dynamic_row_says_why_it_was_not_run(robot, monkeypatch):
    """No dynamic simulation installed, or a front-first descent (the dynamics goes down rear
    first only): the row says ``not_run`` and why, and compares nothing; a design the
    simulation refuses (an InputError) is ``error`` with its message, not a failed sweep."""
    import sys

    from xxbot.design.dynamic import DYNAMIC_COLUMNS, dynamic_row

    row = dynamic_row(robot, 0.14, 0.25, {"direction": "descend", "rear_first": False,
                                          "count": 1}, True)
    assert row["dyn_outcome"] == "not_run" and "rear first only" in row["dyn_reason"]
    assert row["dyn_agrees"] is None and row["dyn_climbs"] is None
    assert set(row) == set(DYNAMIC_COLUMNS)
    import xxbot.dynamics.simulate as dyn
    from xxbot.errors import InputError

    def refuses(*args, **kwargs):
        raise InputError("links", "too few for this track")

    monkeypatch.setattr(dyn, "simulate", refuses)
    row = dynamic_row(robot, 0.14, 0.25, {"direction": "ascend", "count": 1}, True)
    assert row["dyn_outcome"] == "error" and "links: too few" in row["dyn_reason"]
    assert row["dyn_agrees"] is None and set(row) == set(DYNAMIC_COLUMNS)
    monkeypatch.setitem(sys.modules, "xxbot.dynamics.simulate", None)  # import fails
    row = dynamic_row(robot, 0.14, 0.25, {"direction": "ascend", "count": 1}, True)
    assert row["dyn_outcome"] == "not_run" and "not installed" in row["dyn_reason"]
    assert set(row) == set(DYNAMIC_COLUMNS)


@pytest.mark.slow
def test_an_envelope_whose_dynamics_cannot_run_says_so(robot):
    """A front-first descent with ``dynamics``: the quasi-static rows as without it, the
    dynamic columns ``not_run`` and the message says why (no 0/0 counts)."""
    from xxbot.design.envelope import envelope

    settings = {"count": 1, "step_m": 0.05, "direction": "descend", "rear_first": False}
    res = envelope(robot, [140], [250], settings={**settings, "dynamics": True}, jobs=1,
                   progress=False)
    assert "dynamic simulation not run: the dynamics goes down rear first only" in res.message
    row = res.rows[0]
    assert row["dyn_outcome"] == "not_run" and row["dyn_agrees"] is None
    plain = envelope(robot, [140], [250], settings=settings, jobs=1, progress=False).rows[0]
    assert {k: v for k, v in row.items() if not k.startswith("dyn_")} == plain


def test_every_dynamic_outcome_has_its_own_colour(tmp_path):
    """The dynamic envelope map: a colour for each outcome of the contract
    (shared/contracts/simulate.schema.json) and for the rows not simulated or refused, all
    different; a map of stand-in rows, one per outcome, with crosses and dots, is written."""
    import json
    from pathlib import Path

    from xxbot.report.design_plots import DYNAMIC_OUTCOME_COLORS, plot_envelope_dynamics

    schema = next((p / "shared" / "contracts" / "simulate.schema.json"
                   for p in Path(__file__).resolve().parents
                   if (p / "shared" / "contracts" / "simulate.schema.json").is_file()), None)
    if schema is not None:
        enum = json.loads(schema.read_text())["properties"]["outcome"]["enum"]
        assert set(enum) <= set(DYNAMIC_OUTCOME_COLORS)
    assert {"not_run", "error"} <= set(DYNAMIC_OUTCOME_COLORS)
    assert len(set(DYNAMIC_OUTCOME_COLORS.values())) == len(DYNAMIC_OUTCOME_COLORS)
    names = list(DYNAMIC_OUTCOME_COLORS)
    rises, runs = [120.0, 160.0], [200.0 + 20.0 * k for k in range(4)]
    rows = [{"rise_mm": r, "run_mm": g, "dyn_outcome": names[(i * 4 + j) % len(names)],
             "dyn_agrees": (i + j) % 2 == 0, "dyn_springs_on_bump_stop": "S1" if j else ""}
            for i, r in enumerate(rises) for j, g in enumerate(runs)]
    path = plot_envelope_dynamics(rows, rises, runs, tmp_path / "d.png")
    assert path.stat().st_size > 1000
