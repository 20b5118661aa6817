"""``xxbot simulate`` (the dynamic climb on MuJoCo) and ``xxbot export-mjcf`` (the generated
model). See docs/dynamics.md.

``simulate`` writes into ``--out DIR``: ``timeseries.csv``, ``simulate.json``
(shared/contracts/simulate.schema.json), ``motor_torque.png`` (Figure 7), ``forces.png``,
``climb.gif`` (the animation), ``comparison.txt`` (the four snapshots beside the paper's Tables
5-8 and the quasi-static solution at the same station; also printed) and ``model.xml``.

Exit status: 0 when the simulation ran, whatever its outcome (printed and saved; with
``--strict`` an outcome other than ``climbed`` exits with 1); 2 for bad input.

``simulate`` runs with BLAS limited to one thread (:func:`xxbot.cli.common.one_blas_thread`),
as the quasi-static comparison solves the statics.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import click

from xxbot.cli.common import (
    check_stairs_mm,
    get_robot,
    one_blas_thread,
    output_folder,
    robot_option,
)
from xxbot.dynamics.model import SimConfig
from xxbot.errors import InputError
from xxbot.files import atomic_write_text

_DEFAULT = SimConfig()
#: Stations tried in turn for the quasi-static column of the comparison, relative to each
#: snapshot's x_A [m]: the first that verifies is shown.
STATICS_OFFSETS_M = (0.0, -0.005, 0.005, -0.01, 0.01)


def _stairs(stairs: tuple[float, float, int] | None):
    from xxbot.description.terrain import Terrain

    if stairs is None:
        return Terrain.staircase(0.140, 0.250, 4)
    rise, run, count = check_stairs_mm(stairs, allow_flat=True, max_count=50)
    if count == 0:
        return Terrain.flat(8.0, x_start=-1.0)
    return Terrain.staircase(rise, run, count)


def _config(links: int | None, timestep_ms: float | None, segments: int | None,
            max_torque: float | None):
    from xxbot.dynamics.model import SimConfig

    kw = {}
    if links is not None:
        kw["n_links"] = links
    if timestep_ms is not None:
        if not (math.isfinite(timestep_ms) and 0.01 <= timestep_ms <= 10):
            raise InputError("--timestep-ms", "must be a number of ms from 0.01 to 10, got "
                             f"{timestep_ms:g}")
        kw["timestep"] = timestep_ms * 1e-3
    if segments is not None:
        kw["chain_segments"] = segments
    if max_torque is not None:
        kw["max_torque"] = max_torque
    try:
        return SimConfig(**kw)
    except InputError as exc:
        opt = {"n_links": "--links", "timestep": "--timestep-ms", "chain_segments":
               "--chain-segments", "max_torque": "--max-torque-nm"}.get(exc.field, exc.field)
        raise InputError(opt, exc.reason) from None


def _check_links(robot, cfg) -> None:
    from xxbot.dynamics.model import check_links

    try:
        check_links(robot, cfg)
    except InputError as exc:
        raise InputError("--links", exc.reason) from None


def time_bar(enabled: bool):
    """A tqdm bar on stderr (shown on a terminal) of the simulated time against the run's
    longest duration, and the callback that drives it: the simulation calls
    ``callback(t, duration)`` at every sample. The duration is known only once the model is
    built (by default it follows the speed: a slow drive is a long run), so the bar learns it
    from the first call."""
    from tqdm import tqdm

    bar = tqdm(total=0, desc="simulate", unit="s", disable=None if enabled else True,
               file=sys.stderr, dynamic_ncols=True, leave=True,
               bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s simulated [{elapsed}<{remaining}]")

    def callback(t: float, duration: float) -> None:
        if bar.total != duration:
            bar.total = float(duration)
        bar.update(float(t) - bar.n)

    return bar, callback


@click.command("simulate")
@robot_option
@click.option("--stairs", nargs=3, type=(float, float, int), default=None,
              metavar="RISE_MM RUN_MM COUNT",
              help="Staircase [mm, mm, steps]; default the paper's 140 250 4; COUNT 0: flat.")
@click.option("--speed-deg-s", type=float, default=15.0, show_default=True,
              help="Sprocket speed set-point [deg/s].")
@click.option("--descend", is_flag=True,
              help="Go down the staircase rear first (in reverse, facing up the stairs, as the "
                   "quasi-static default descent), from the top landing to the floor.")
@click.option("--duration", type=float, default=None,
              help="Longest simulated time [s] (default: settling + 3x the nominal climb time).")
@click.option("--links", type=int, default=None, help=f"Track links (default {_DEFAULT.n_links}).")
@click.option("--chain-segments", type=int, default=None,
              help=f"Nested sub-chains of the track (default {_DEFAULT.chain_segments}).")
@click.option("--timestep-ms", type=float, default=None,
              help=f"Time step [ms] (default {_DEFAULT.timestep * 1e3:.3g}).")
@click.option("--max-torque-nm", type=float, default=None, help="Motor torque limit [N m].")
@click.option("--no-animation", is_flag=True, help="Skip the GIF.")
@click.option("--no-statics", is_flag=True, help="Skip the quasi-static comparison.")
@click.option("--strict", is_flag=True, help="Exit with 1 unless the robot climbed.")
@click.option("--no-progress", is_flag=True, help="No progress bar.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              required=True, help="Output folder.")
@one_blas_thread
def simulate(robot_file: Path | None, stairs: tuple[float, float, int] | None,
             speed_deg_s: float, descend: bool, duration: float | None, links: int | None,
             chain_segments: int | None, timestep_ms: float | None,
             max_torque_nm: float | None, no_animation: bool, no_statics: bool, strict: bool,
             no_progress: bool, out_dir: Path) -> None:
    """Dynamic climb on MuJoCo: settle on flat ground, then drive the sprocket until the robot
    stands on the top landing or a failure (tipped over, stalled, derailed, diverged)."""
    from xxbot.dynamics import output as out
    from xxbot.dynamics.model import build_model
    from xxbot.dynamics.simulate import bump_stop_words
    from xxbot.dynamics.simulate import simulate as run

    robot = get_robot(robot_file)
    terrain = _stairs(stairs)
    if not (math.isfinite(speed_deg_s) and 0 < speed_deg_s <= 360):
        raise InputError("--speed-deg-s", "must be a positive number of deg/s, at most 360 (the "
                         f"climb drives forward), got {speed_deg_s:g}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError("--duration", f"must be a positive number of seconds, got {duration:g}")
    cfg = _config(links, timestep_ms, chain_segments, max_torque_nm)
    _check_links(robot, cfg)
    output_folder(out_dir)
    # model.xml keeps the visual outlines (for MuJoCo's viewer); simulate() builds its own
    # model without them and takes no prebuilt one, so the model is built twice (the second
    # build 0.05 s: most of the first one's 0.47 s is importing scipy.optimize, once)
    q0 = None
    if descend:
        from xxbot.dynamics.simulate import reverse_spawn

        try:
            q0 = reverse_spawn(robot, terrain)
        except InputError:
            raise InputError("--descend", "needs a staircase (--stairs with COUNT >= 1)") from None
    xml, _ = build_model(robot, terrain, cfg, q0=q0)
    atomic_write_text(out_dir / "model.xml", xml)
    click.echo(f"simulating {robot.name} on {terrain.kind} at {speed_deg_s:g} deg/s"
               f"{', down rear first' if descend else ''} "
               f"({cfg.n_links} links, dt {cfg.timestep * 1e3:g} ms) ...")
    bar, callback = time_bar(not no_progress)
    try:
        res = run(robot, terrain, speed_deg_s=speed_deg_s, duration=duration, config=cfg,
                  reverse=descend, progress=callback)
    finally:
        bar.close()
    out.write_timeseries(res, out_dir / "timeseries.csv")
    extra = {}
    statics = None
    if not no_statics and res.snapshots:
        try:
            # the statics can fail at an isolated station: the nearest of +-5, +-10 mm that
            # verifies is used (its x_A is in simulate.json, `_x_m`)
            statics = out.statics_at_snapshots(res, offsets=STATICS_OFFSETS_M)
            extra["statics_at_snapshots"] = statics
        except Exception as exc:  # the comparison is a report extra; say why it is missing
            extra["statics_at_snapshots"] = {"_error": f"{type(exc).__name__}: {exc}"}
            statics = None
    from xxbot.report.paper_compare import default_paper_tables_path, load_paper_tables

    p = default_paper_tables_path(out_dir.resolve()) or default_paper_tables_path()
    # the paper's Tables 5-8 are of its ascent: no paper column for a descent
    paper = load_paper_tables(p) if p is not None and not descend else None
    table = out.comparison_table(res, paper, statics)
    atomic_write_text(out_dir / "comparison.txt", table + "\n")
    out.write_summary(res, out_dir / "simulate.json", extra)
    from xxbot.report.dynamics_plots import plot_forces, plot_motor_torque

    plot_motor_torque(res, out_dir / "motor_torque.png")
    plot_forces(res, out_dir / "forces.png")
    if not no_animation and res.frames:
        from xxbot.report.animation import write_animation

        write_animation(robot, terrain, res.frames, out_dir / "climb.gif")
    click.echo(f"outcome: {res.outcome} - {res.message}")
    click.echo(f"springs on their bump stop: {bump_stop_words(res.springs)}")
    rtf_cpu = res.to_dict()["real_time_factor_cpu"]  # the number simulate.json holds
    click.echo(f"simulated {res.sim_time:.1f} s in {res.wall_time:.1f} s wall, "
               f"{res.cpu_time:.1f} s CPU (real-time factor {res.real_time_factor:.2f} wall, "
               f"{rtf_cpu:.2f} CPU)")
    click.echo(table)
    click.echo(f"results in {out_dir}")
    if strict and res.outcome != "climbed":
        sys.exit(1)


@click.command("export-mjcf")
@robot_option
@click.option("--stairs", nargs=3, type=(float, float, int), default=None,
              metavar="RISE_MM RUN_MM COUNT",
              help="Staircase [mm, mm, steps]; default the paper's 140 250 4; COUNT 0: flat.")
@click.option("--links", type=int, default=None, help=f"Track links (default {_DEFAULT.n_links}).")
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path),
              required=True, help="Output .xml file.")
def export_mjcf(robot_file: Path | None, stairs: tuple[float, float, int] | None,
                links: int | None, out_file: Path) -> None:
    """Write the generated MuJoCo model (MJCF) of the robot on the terrain."""
    from xxbot.dynamics.model import build_model, compile_model

    robot = get_robot(robot_file)
    terrain = _stairs(stairs)
    cfg = _config(links, None, None, None)
    _check_links(robot, cfg)
    output_folder(out_file.parent)
    xml, info = build_model(robot, terrain, cfg)
    compile_model(xml)  # fail here, not in the user's viewer
    atomic_write_text(out_file, xml)
    click.echo(f"wrote {out_file} ({cfg.n_links} links, chain {info.layout.length:.4f} m)")
