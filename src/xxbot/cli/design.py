"""``xxbot envelope``, ``xxbot study``, ``xxbot optimize``: design exploration on the quasi-static
climb, on all local cores (``--jobs``) or a Dask scheduler (``--scheduler``); every sweep resumes
where it stopped when run again with the same ``--out``. Each climb runs with BLAS limited to one
thread (in the command's process and in every worker; :mod:`xxbot.design.sweep`), so the rows
do not depend on the machine's core count.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click

from xxbot.cli.common import get_robot, one_blas_thread, output_folder, robot_option
from xxbot.errors import InputError

MM = 1e-3


def _common(f: Any) -> Any:
    """Options shared by the three commands (applied bottom-up)."""
    opts = [
        click.option("--steps", "count", type=int, default=3, show_default=True,
                     help="Number of steps of each staircase."),
        click.option("--step-mm", type=float, default=5.0, show_default=True,
                     help="Sweep step of the station s (X of the sprocket centre) [mm]."),
        click.option("--descend", is_flag=True, help="Go down the staircases."),
        click.option("--rear-first/--front-first", "rear_first", default=None,
                     help="Travel rear first (in reverse) or front first. Default: front "
                          "first up, rear first down (facing up the stairs both ways)."),
        click.option("--jobs", type=int, default=None,
                     help="Local worker processes (default: every core)."),
        click.option("--scheduler", default=None, metavar="ADDRESS",
                     help="Run on this Dask distributed scheduler (tcp://host:8786)."),
        click.option("--no-progress", is_flag=True, help="No progress bar."),
        click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
                     required=True, help="Output folder (created; rerun it to resume)."),
    ]
    for o in reversed(opts):
        f = o(f)
    return f


def _settings(count: int, step_mm: float, descend: bool,
              rear_first: bool | None = None) -> dict[str, Any]:
    from xxbot.design.envelope import check_settings

    if not math.isfinite(step_mm) or step_mm <= 0:
        raise InputError("--step-mm", f"must be a positive number of mm, got {step_mm:g}")
    settings: dict[str, Any] = {"step_m": step_mm * MM, "count": count,
                                "direction": "descend" if descend else "ascend"}
    if rear_first is not None:
        settings["rear_first"] = rear_first
    return check_settings(settings)


def _write_json(path: Path, data: Any) -> None:
    from xxbot.files import atomic_write

    with atomic_write(path) as fh:
        json.dump(data, fh, indent=1, allow_nan=True, default=str)
        fh.write("\n")


def _stairs(stairs: tuple[tuple[float, float], ...]) -> list[tuple[float, float]]:
    out = list(stairs) or [(140.0, 250.0)]
    for r, g in out:
        if not (math.isfinite(r) and math.isfinite(g) and r > 0 and g > 0):
            raise InputError("--stairs", f"RISE_MM and RUN_MM must be positive, got {r:g} {g:g}")
    return out


stairs_multi = click.option(
    "--stairs", "stairs", nargs=2, type=(float, float), multiple=True,
    metavar="RISE_MM RUN_MM",
    help="A staircase to judge the design on (repeat for several; default 140 250).")


# ---------------------------------------------------------------------------- envelope
@click.command("envelope")
@robot_option
@click.option("--rise-mm", default="100:200:10", show_default=True,
              help="Rises: LO:HI:STEP, LO:HI:xNUM or A,B,... [mm].")
@click.option("--run-mm", default="200:350:10", show_default=True,
              help="Runs (goings): LO:HI:STEP, LO:HI:xNUM or A,B,... [mm].")
@_common
@click.option("--no-figures", is_flag=True, help="Skip the heat maps.")
@click.option("--validate-dynamics", is_flag=True,
              help="Also run each staircase in the dynamic simulation (xxbot simulate's "
                   "scenario, MuJoCo): its outcome beside the quasi-static verdict "
                   "(the dyn_* columns; a few seconds a staircase).")
@one_blas_thread
def envelope(robot_file: Path | None, rise_mm: str, run_mm: str, count: int, step_mm: float,
             descend: bool, rear_first: bool | None,
             jobs: int | None, scheduler: str | None, no_progress: bool,
             out_dir: Path, no_figures: bool, validate_dynamics: bool) -> None:
    """Climbability envelope: the quasi-static climb of every staircase of a rise x run grid.

    Writes envelope.csv (one row a staircase: verdict and why not, worst stability margin, peak
    spring force against its bump-stop force, peak pitch, peak torque, smallest clearance, ...),
    envelope.json, and heat maps per metric with building-code regions marked.
    """
    from xxbot.design.envelope import METRICS
    from xxbot.design.envelope import envelope as run_envelope
    from xxbot.design.sweep import parse_range

    robot = get_robot(robot_file)
    rises = parse_range(rise_mm, "--rise-mm")
    runs = parse_range(run_mm, "--run-mm")
    settings = _settings(count, step_mm, descend, rear_first)
    if validate_dynamics:
        settings["dynamics"] = True
    output_folder(out_dir)
    click.echo(f"xxbot envelope: {robot.name}, {len(rises)} rises x {len(runs)} runs, "
               f"{settings['count']} steps each, {settings['direction']} "
               f"{'rear' if settings['rear_first'] else 'front'} first, step "
               f"{step_mm:g} mm -> {out_dir}")
    res = run_envelope(robot, rises, runs, settings=settings, out=out_dir, jobs=jobs,
                       scheduler=scheduler, progress=not no_progress)
    data = res.to_dict()
    data["robot"] = robot.name
    _write_json(out_dir / "envelope.json", data)
    _check_sweep(res)
    figures = []
    if not no_figures:
        from xxbot.report.design_plots import plot_envelope_metric, plot_envelope_verdict

        title = (f"{robot.name}: {settings['direction']} "
                 f"{'rear' if settings['rear_first'] else 'front'} first, "
                 f"{settings['count']} steps")
        figures.append(plot_envelope_verdict(res.rows, rises, runs,
                                             out_dir / "envelope_verdict.png", title=title,
                                             direction=settings["direction"]))
        for col, (label, unit, _) in METRICS.items():
            figures.append(plot_envelope_metric(res.rows, rises, runs, col, label, unit,
                                                out_dir / f"envelope_{col}.png",
                                                title=f"{label} ({title})",
                                                direction=settings["direction"]))
        if validate_dynamics:
            from xxbot.report.design_plots import plot_envelope_dynamics

            figures.append(plot_envelope_dynamics(res.rows, rises, runs,
                                                  out_dir / "envelope_dynamics.png",
                                                  title=f"dynamic simulation ({title})",
                                                  direction=settings["direction"]))
    _print_envelope(res)
    click.echo(f"wrote {out_dir / 'envelope.csv'}, envelope.json"
               + (f" and {len(figures)} figures" if figures else ""))


def _check_sweep(res: Any) -> None:
    """Stop with exit status 1 when the sweep has unfinished tasks or tasks that raised."""
    sw = res.sweep
    if sw.success:
        return
    click.echo(res.message)
    if len(sw.rows) < len(sw.tasks):
        raise click.ClickException("the sweep did not finish; run the same command again to "
                                   "resume")
    raise click.ClickException(f"{sw.n_errors} task(s) raised an error (the 'error' column of "
                               "the CSV); run the same command again to retry them")


#: Staircases whose quasi-static and dynamic verdicts differ that are printed (all in the CSV).
DIFFER_SHOWN = 12


def _print_envelope(res: Any) -> None:
    from xxbot.design.envelope import dynamic_outcome_words, verdict_words

    direction = res.settings.get("direction", "ascend")
    words = verdict_words(direction)
    passed, verb = words["passes"], words["verb"]
    counts: dict[str, int] = {}
    for r in res.rows:
        key = passed if r.get("climbs") else str(r.get("outcome"))
        counts[key] = counts.get(key, 0) + 1
    click.echo(res.message)
    click.echo("verdicts: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    differ = [r for r in res.rows if r.get("dyn_agrees") is False]
    for r in differ[:DIFFER_SHOWN]:
        statics = passed if r.get("climbs") else str(r.get("outcome"))
        click.echo(f"  {r['rise_mm']:g} x {r['run_mm']:g} mm: quasi-static {statics}, dynamics "
                   f"{dynamic_outcome_words(str(r.get('dyn_outcome')), direction)} "
                   f"({r.get('dyn_reason')})")
    if len(differ) > DIFFER_SHOWN:
        click.echo(f"  ... {len(differ) - DIFFER_SHOWN} more (envelope.csv, dyn_agrees)")
    try:
        p = res.row(140.0, 250.0)
    except KeyError:
        return
    v = passed if p.get("climbs") else f"does NOT {verb}: {p.get('reason')}"
    click.echo(f"paper's staircase 140 x 250 mm: {v}; worst margin "
               f"{p.get('worst_margin_mm', math.nan):.1f} mm, peak spring "
               f"{p.get('peak_spring', '')} {p.get('peak_spring_N', math.nan):.0f} N "
               f"({p.get('peak_spring_ratio', math.nan):.2f} of its bump-stop force), peak "
               f"torque {p.get('peak_torque_Nm', math.nan):.1f} N m"
               + (f"; dynamics {dynamic_outcome_words(p['dyn_outcome'], direction)}"
                  if p.get("dyn_outcome") else ""))



# ------------------------------------------------------------------------------- study
@click.command("study")
@robot_option
@click.option("--param", "params", multiple=True, required=True, metavar="NAME=SPEC",
              help="Robot-file field and its values, e.g. springs.S2.stiffness_N_per_mm=10:30:5 "
                   "(SPEC: LO:HI:STEP, LO:HI:xNUM or A,B,...); repeat for several.")
@stairs_multi
@click.option("--metric", default="worst_margin", show_default=True,
              help="Metric to rank the parameters by.")
@click.option("--rel-step", type=float, default=0.05, show_default=True,
              help="Relative step of the central difference for the sensitivity.")
@_common
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
@one_blas_thread
def study(robot_file: Path | None, params: tuple[str, ...],
          stairs: tuple[tuple[float, float], ...], metric: str, rel_step: float, count: int,
          step_mm: float, descend: bool, rear_first: bool | None,
          jobs: int | None, scheduler: str | None,
          no_progress: bool, out_dir: Path, no_figures: bool) -> None:
    """Parameter study: the metrics against each parameter (one at a time, the others at the
    base design) and a sensitivity ranking of which parameters matter most for --metric."""
    from xxbot.design.envelope import METRICS
    from xxbot.design.params import check_names, parse_assignment
    from xxbot.design.study import metric_info
    from xxbot.design.study import study as run_study
    from xxbot.design.sweep import parse_range

    robot = get_robot(robot_file)
    values: dict[str, list[float]] = {}
    for p in params:
        name, spec = parse_assignment(p)
        values[name] = parse_range(spec, f"--param {name}")
    check_names(robot, list(values))
    col, _ = metric_info(metric)
    settings = _settings(count, step_mm, descend, rear_first)
    st = _stairs(stairs)
    output_folder(out_dir)
    click.echo(f"xxbot study: {robot.name}, {len(values)} parameter(s), {len(st)} staircase(s), "
               f"metric {col} -> {out_dir}")
    res = run_study(robot, values, st, metric=col, settings=settings, rel_step=rel_step,
                    out=out_dir, jobs=jobs, scheduler=scheduler, progress=not no_progress)
    _write_json(out_dir / "study.json", res.to_dict())
    _check_sweep(res)
    if not no_figures:
        from xxbot.report.design_plots import plot_sensitivity, plot_study

        labels = {c: f"{lab} [{unit}]" for c, (lab, unit, _) in METRICS.items()}
        shown = list(dict.fromkeys([col, "worst_margin_mm", "peak_spring_ratio",
                                    "peak_torque_Nm"]))
        shown = [m for m in shown if m in METRICS]
        for k, name in enumerate(values):
            rows = [{**r, "params": {name: r["params"].get(name, res.base[name])}}
                    for r in res.rows if set(r["params"]) <= {name}]
            plot_study(rows, name, shown, labels, out_dir / f"study_{k + 1}.png")
        plot_sensitivity(res.ranking, col, out_dir / "sensitivity.png")
    click.echo(res.message)
    click.echo(f"{'rank':>4}  {'parameter':<34} {'base':>10} {'effect':>11} {'elasticity':>11} "
               f"{'range of ' + col:>24}")
    for r in res.ranking:
        click.echo(f"{r['rank']:>4}  {r['param']:<34} {r['base']:>10.4g} {r['effect']:>11.4g} "
                   f"{r['elasticity']:>11.4g} {r['metric_min']:>11.4g} .. {r['metric_max']:<10.4g}")
    click.echo(f"wrote {out_dir / 'study.csv'}, sensitivity.csv, study.json")


# ---------------------------------------------------------------------------- optimize
@click.command("optimize")
@robot_option
@click.option("--objective", default="worst_margin", show_default=True,
              help="Metric to optimise (worst case over the staircases).")
@click.option("--param", "params", multiple=True, required=True, metavar="NAME=LO:HI",
              help="Robot-file field to optimise and its bounds; repeat for several.")
@click.option("--constraint", "constraints", multiple=True, metavar="NAME<=VALUE",
              help="e.g. overall_length_mm<=1150, mass_kg<=120, track_length_mm<=2900, "
                   "peak_spring_ratio<=0.9; repeat for several.")
@stairs_multi
@click.option("--method", type=click.Choice(["differential_evolution", "nelder-mead"]),
              default="differential_evolution", show_default=True)
@click.option("--maxiter", type=int, default=8, show_default=True,
              help="Generations (differential evolution) or iterations per parameter.")
@click.option("--popsize", type=int, default=5, show_default=True,
              help="Population size per parameter (differential evolution).")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--validate-dynamics", is_flag=True,
              help="Also run the optimised design in the dynamic simulation (xxbot.dynamics).")
@_common
@click.option("--no-figures", is_flag=True, help="Skip the figures.")
@one_blas_thread
def optimize(robot_file: Path | None, objective: str, params: tuple[str, ...],
             constraints: tuple[str, ...], stairs: tuple[tuple[float, float], ...], method: str,
             maxiter: int, popsize: int, seed: int, validate_dynamics: bool, count: int,
             step_mm: float, descend: bool, rear_first: bool | None,
             jobs: int | None, scheduler: str | None,
             no_progress: bool, out_dir: Path, no_figures: bool) -> None:
    """Optimise robot-file fields for an objective under constraints (scipy differential
    evolution or Nelder-Mead); writes the optimised robot file and before/after figures."""
    from xxbot.design.optimize import Constraint
    from xxbot.design.optimize import optimize as run_optimize
    from xxbot.design.params import check_names, parse_assignment
    from xxbot.design.study import metric_info

    robot = get_robot(robot_file)
    bounds: dict[str, tuple[float, float]] = {}
    for p in params:
        name, spec = parse_assignment(p)
        parts = spec.split(":")
        try:
            lo, hi = float(parts[0]), float(parts[1])
            if len(parts) != 2:
                raise ValueError
        except (ValueError, IndexError):
            raise InputError(f"--param {name}", f"expected LO:HI, got {spec!r}") from None
        bounds[name] = (lo, hi)
    check_names(robot, list(bounds))
    col, _ = metric_info(objective)
    cons = [Constraint.parse(c) for c in constraints]
    settings = _settings(count, step_mm, descend, rear_first)
    st = _stairs(stairs)
    output_folder(out_dir)
    click.echo(f"xxbot optimize: {robot.name}, {col} over {len(st)} staircase(s), "
               f"{len(bounds)} parameter(s), {method} -> {out_dir}")
    res = run_optimize(robot, bounds, objective=col, stairs=st, constraints=cons,
                       settings=settings, method=method, maxiter=maxiter, popsize=popsize,
                       seed=seed, out=out_dir, jobs=jobs, scheduler=scheduler,
                       progress=not no_progress)
    data = res.to_dict()
    data["robot_file"] = "optimized.toml"
    _save_robot(res.robot, out_dir / "optimized.toml", res)
    from xxbot.design.sweep import write_csv

    write_csv(out_dir / "history.csv",
              [{**h.params, "objective": h.objective, "feasible": h.feasible,
                "violation": h.violation, "climbs_all": h.climbs_all} for h in res.history],
              columns=list(bounds))
    if not no_figures:
        from xxbot.report.design_plots import plot_before_after, plot_history

        plot_history([h.to_dict() for h in res.history], col, out_dir / "history.png",
                     maximize=res.maximize)
        before, after = _climbs(robot, res.robot, st, settings)
        plot_before_after(before, after, [f"{r:g} x {g:g} mm" for r, g in st],
                          out_dir / "before_after.png")
    if validate_dynamics:
        data["dynamics"] = _validate_dynamics(res.robot, st, settings, out_dir / "dynamics")
        click.echo(f"dynamic validation: {data['dynamics']['message']}")
    _write_json(out_dir / "optimize.json", data)
    click.echo(res.message)
    for name in bounds:
        click.echo(f"  {name:<36} {res.start.params[name]:>12.6g} -> "
                   f"{res.best.params[name]:<12.6g}")
    click.echo(f"wrote {out_dir / 'optimized.toml'}, optimize.json, history.csv")
    if not res.best.feasible:
        raise click.ClickException(f"no feasible design found: {res.best.reason}")


def _save_robot(robot: Any, path: Path, res: Any) -> None:
    import tomli_w

    from xxbot.description.io import robot_to_dict
    from xxbot.files import atomic_write

    header = ("# xxbot robot file written by `xxbot optimize`: the starting design with\n"
              + "".join(f"#   {k} = {v:g}\n" for k, v in res.best.params.items())
              + f"# objective {res.objective}: {res.start.objective:.6g} -> "
              f"{res.best.objective:.6g}\n")
    with atomic_write(path) as fh:
        fh.write(header + tomli_w.dumps(robot_to_dict(robot)))


def _climbs(start: Any, best: Any, stairs: list[tuple[float, float]],
            settings: dict[str, Any]) -> tuple[list[Any], list[Any]]:
    from xxbot.design.envelope import staircase_terrain
    from xxbot.statics.climb import climb

    out: tuple[list[Any], list[Any]] = ([], [])
    for r, g in stairs:
        terrain = staircase_terrain(r * MM, g * MM, settings["count"], settings["direction"])
        for k, robot in enumerate((start, best)):
            out[k].append(climb(robot, terrain, settings["direction"], settings["step_m"]))
    return out


def _validate_dynamics(robot: Any, stairs: list[tuple[float, float]],
                       settings: dict[str, Any], out_dir: Path) -> dict[str, Any]:
    from xxbot.design.dynamic import validate

    return validate(robot, stairs, settings, out_dir)
