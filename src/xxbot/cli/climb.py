"""``xxbot climb``: the quasi-static climb (or descent) of a staircase, station by station.

Writes into ``--out DIR``: ``climb.json`` (shared/contracts/climb.schema.json), ``climb.csv``
(one row a station), ``angles.png``, ``forces.png``, ``snapshots.png`` (the configurations of
the paper's Tables 5-8), ``paper_comparison.csv`` / ``.md`` (those configurations beside the
paper's values; ascent only) and ``summary.txt`` / ``summary.json``. See docs/climb.md.

Exit status: 0 when the analysis ran, whatever its verdict (the verdict is printed and saved;
with ``--strict`` a climb that fails exits with 1); 2 for bad input (a one-line error naming the
option).

The verdict is the statics' own (:func:`xxbot.statics.result.passes_verdict`), the one
``ClimbResult.summary.climbed`` and ``xxbot envelope`` give. The command runs with BLAS limited
to one thread (:func:`xxbot.cli.common.one_blas_thread`), so its numbers do not depend on the
machine's core count.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from xxbot.cli.common import (
    Number,
    check_stairs_mm,
    get_robot,
    one_blas_thread,
    output_folder,
    robot_option,
    stairs_option,
)
from xxbot.errors import InputError

#: Smallest and largest sweep step accepted by ``--step-mm`` [mm].
STEP_MM_RANGE = (0.1, 100.0)


def check_stairs(stairs: tuple[float, float, int]) -> tuple[float, float, int]:
    """Validate ``--stairs RISE_MM RUN_MM COUNT``; returns (rise [m], run [m], count)
    (:func:`xxbot.cli.common.check_stairs_mm`: 1..100 steps)."""
    return check_stairs_mm(stairs)


def check_step(step_mm: float) -> float:
    """Validate ``--step-mm``; returns the step [m]."""
    lo, hi = STEP_MM_RANGE
    if not math.isfinite(step_mm) or not lo <= step_mm <= hi:
        raise InputError("--step-mm", f"must be between {lo:g} and {hi:g} mm, got {step_mm:g}")
    return step_mm * 1e-3


def check_mu(mu: float) -> float:
    """Validate ``--mu-s``."""
    if not math.isfinite(mu) or mu <= 0:
        raise InputError("--mu-s", f"must be a positive friction coefficient, got {mu:g}")
    return mu


def _progress_bar(enabled: bool):
    """A tqdm bar on stderr (shown on a terminal) and the callback that drives it: the solver
    calls ``callback(k, n, station)`` after station ``k`` (0-based) of ``n``."""
    from tqdm import tqdm

    bar = tqdm(total=0, desc="climb", unit="station", disable=None if enabled else True,
               file=sys.stderr, dynamic_ncols=True, leave=True)
    failed = [0]

    def callback(k: int, n: int | None = None, station: object = None) -> None:
        if n is not None and bar.total != n:
            bar.total = int(n)
        if station is not None and not getattr(station, "success", True):
            failed[0] += 1
        if station is not None and hasattr(station, "s"):
            bar.set_postfix_str(f"s={station.s:.3f} m, {failed[0]} failed", refresh=False)
        bar.update(max(0, int(k) + 1 - bar.n))

    return bar, callback


@click.command("climb")
@robot_option
@stairs_option((140.0, 250.0, 4), "Staircase: rise and run of each step [mm] and number of "
               "steps (the paper's 140 x 250 mm, 4 steps).")
@click.option("--descend", is_flag=True, help="Go down the staircase (start on the top landing).")
@click.option("--rear-first/--front-first", "rear_first", default=None,
              help="Travel rear first (in reverse) or front first. Default: front first up, "
                   "rear first down (the robot faces up the stairs both ways).")
@click.option("--step-mm", type=Number("--step-mm", "the step"), default=5.0,
              show_default=True,
              help="Sweep step of the station s (X of the sprocket centre) [mm].")
@click.option("--mu-s", "mu_s", type=Number("--mu-s", "the friction coefficient"),
              default=0.9, show_default=True,
              help="Static friction coefficient to compare the friction required with "
                   "(paper Table 4).")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              required=True, help="Output folder (created if needed).")
@click.option("--no-figures", is_flag=True, help="Skip the PNG figures.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--paper-tables", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="paper_tables.csv (Tables 5-8); default: shared/reference beside the repo.")
@click.option("--strict", is_flag=True,
              help="Exit with status 1 when the robot does not climb (default: 0).")
@one_blas_thread
def climb(robot_file: Path | None, stairs: tuple[float, float, int], descend: bool,
          rear_first: bool | None, step_mm: float, mu_s: float, out_dir: Path,
          no_figures: bool, no_progress: bool, paper_tables: Path | None,
          strict: bool) -> None:
    """Quasi-static climb (or descent) of a staircase: every station's equilibrium, the
    figures, the comparison with the paper's Tables 5-8 and a verdict."""
    rise, run, count = check_stairs(stairs)
    step = check_step(step_mm)
    mu_s = check_mu(mu_s)
    robot = get_robot(robot_file)

    from xxbot.description.terrain import Terrain
    from xxbot.files import atomic_write_text
    from xxbot.report.paper_compare import (
        compare_with_paper,
        default_paper_tables_path,
        load_paper_tables,
    )
    from xxbot.report.tables import climb_summary
    from xxbot.statics.climb import climb as run_climb
    from xxbot.statics.climb import default_rear_first
    from xxbot.statics.output import (
        climb_dict,
        write_climb_csv,
        write_climb_json,
    )

    direction = "descend" if descend else "ascend"
    if rear_first is None:
        rear_first = default_rear_first(direction)
    terrain = Terrain.staircase(rise, run, count, direction="down" if descend else "up")
    output_folder(out_dir)
    click.echo(f"xxbot climb: {robot.name} {'down' if descend else 'up'} {count} step(s) of "
               f"{rise * 1e3:g} mm rise x {run * 1e3:g} mm run, "
               f"{'rear' if rear_first else 'front'} first, step {step_mm:g} mm", err=True)

    bar, callback = _progress_bar(not no_progress)
    try:
        result = run_climb(robot, terrain, direction, step, progress=callback, mu_static=mu_s,
                           rear_first=rear_first)
    finally:
        bar.close()
    terrain = result.terrain  # rear first: mirrored into the robot's frame, as the stations
    data = climb_dict(result)

    written = [write_climb_json(data, out_dir / "climb.json"),
               write_climb_csv(data, out_dir / "climb.csv")]

    paper_path = paper_tables or default_paper_tables_path(Path.cwd())
    if paper_path is None:
        paper_path = default_paper_tables_path()
    paper = load_paper_tables(paper_path) if (paper_path and not descend) else None
    comparison = compare_with_paper(data, paper)
    written += comparison.write(out_dir)

    if not no_figures:
        from xxbot.report.climb_plots import plot_angles, plot_forces, plot_snapshots

        written.append(plot_angles(data, out_dir / "angles.png", robot.design_dofs,
                                   comparison.events))
        written.append(plot_forces(data, out_dir / "forces.png", mu_s, comparison.events))
        written.append(plot_snapshots(robot, terrain, data, out_dir / "snapshots.png",
                                      comparison.events))

    summary = climb_summary(data, mu_s)
    text = summary.to_text()
    written.append(atomic_write_text(out_dir / "summary.txt", text + "\n"))
    written.append(atomic_write_text(out_dir / "summary.json",
                                     json.dumps(summary.to_dict(), indent=1) + "\n"))

    title = ("Configurations of the paper's Tables 5-8 (ours: quasi-static; paper: MSC Adams, "
             "dynamic; vertical components) [N]")
    if descend:
        title = "Configurations of Tables 5-8 met on the descent (the paper has no descent) [N]"
    elif paper is None:
        title += " -- paper_tables.csv not found, paper columns empty"
    click.echo("")
    click.echo(title)
    click.echo(comparison.to_text())
    click.echo("")
    click.echo(text)
    click.echo("")
    click.echo(f"Wrote {len(written)} files to {out_dir}: "
               + ", ".join(p.name for p in written))
    if strict and not summary.climbed:
        sys.exit(1)
