"""Time the climbability envelope of a 20 x 15 staircase grid: 2 worker processes vs serial.

Run: ``python benchmarks/bench_design.py [--jobs 2] [--steps 3] [--step-mm 5] [--grid 20x15]
[--budget-s 300]`` (``--grid 4x3`` for a quick look: the first rises and runs of the same axes).
Prints the wall time of the envelope (rises 100..195 mm by 5, runs 200..340 mm by 10: 300
quasi-static climbs with the default robot) run on ``--jobs`` worker processes and serially in
this process, the speed-up, and whether both runs gave the same rows. Goal: the parallel run
under 60 s on a 2-core machine. No result store is used, so nothing is resumed: every climb is
computed in both runs.

The serial run goes a rise (a row of runs) at a time, in this process; once it has taken
``--budget-s`` (0: no limit) it stops after the row it is on. The parallel run then computes
the same rows in one envelope call (one pool of workers for all of them, as ``xxbot envelope``
runs a grid; until 24 Dec it was a pool a row, about 10 % slower: each new pool's workers load
the compiled kernels again and wait for the row's last climb). Where the budget stopped the
serial run, the whole grid's time is projected from the rows done (printed as a projection:
the goal is then not met in any case). ``--skip-serial``: the parallel run over the whole
grid. The whole 20 x 15 grid takes about 3 minutes on 2 cores and 5-6 serially at about 1 s a
climb (25 Dec, docs/design.md, "Benchmark").

The serial run also counts the compiled residual evaluations of its climbs (each Newton run of
:func:`xxbot.statics.kernels.newton` reports them; counted in this process by
:func:`xxbot.statics.diagnostics.counted_evaluations`, about a microsecond a run). At a fixed
BLAS thread count (``benchmarks/run.py`` sets one) the count is the same on every run of the
same code: on this shared machine, whose whole runs move by tens of per cent, it is the number
to compare across commits, beside the times.
"""

from __future__ import annotations

import argparse
import sys
import time

from _pinning import machine_line
from xxbot.description.io import default_robot
from xxbot.design.envelope import envelope
from xxbot.statics.diagnostics import counted_evaluations

RISES_MM = [100.0 + 5.0 * i for i in range(20)]
RUNS_MM = [200.0 + 10.0 * j for j in range(15)]
GOAL_S = 60.0
GOAL_NOT_MET = 3  # exit status: ran, but the goal was not met (benchmarks/README.md)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of the parallel run")
    ap.add_argument("--steps", type=int, default=3, help="steps of each staircase")
    ap.add_argument("--step-mm", type=float, default=5.0, help="sweep step [mm]")
    ap.add_argument("--skip-serial", action="store_true", help="time the parallel run only")
    ap.add_argument("--grid", default="20x15", help="RISESxRUNS taken from the axes (20x15)")
    ap.add_argument("--budget-s", type=float, default=300.0,
                    help="stop the serial run after the row on which it passes this many "
                         "seconds; the parallel run does the same rows (0: the whole grid)")
    args = ap.parse_args()
    nr, ng = (int(v) for v in args.grid.lower().split("x"))
    rises, runs = RISES_MM[:nr], RUNS_MM[:ng]
    robot = default_robot()
    settings = {"step_m": args.step_mm * 1e-3, "count": args.steps, "direction": "ascend"}
    n = len(rises) * len(runs)
    print(f"envelope of {len(rises)} x {len(runs)} = {n} staircases, {args.steps} steps, "
          f"step {args.step_mm:g} mm, robot {robot.name}")
    print(machine_line())

    done, ser_rows, t_ser = list(rises), None, None
    if not args.skip_serial:
        done, ser_rows, t_ser = [], [], 0.0
        with counted_evaluations() as evaluations:
            for rise in rises:
                t0 = time.perf_counter()
                ser = envelope(robot, [rise], runs, settings=settings, jobs=1, progress=False)
                t_ser += time.perf_counter() - t0
                ser_rows += ser.rows
                done.append(rise)
                if args.budget_s > 0 and t_ser > args.budget_s:
                    break
    m = len(done) * len(runs)
    whole = len(done) == len(rises)
    t0 = time.perf_counter()
    par = envelope(robot, done, runs, settings=settings, jobs=args.jobs, progress=False)
    t_par = time.perf_counter() - t0
    print(f"parallel ({par.sweep.backend}): {t_par:7.2f} s for {m} of {n} staircases "
          f"({m / t_par:.3f} staircases/s) in one envelope call" + ("" if whole else
          f"; the rows the serial run did in its budget ({len(done)} of {len(rises)} rises, "
          f"--budget-s {args.budget_s:g}), the whole grid projected at {t_par * n / m:.0f} s"))
    if t_ser is not None:
        print(f"serial             : {t_ser:7.2f} s for the same {m} staircases "
              f"({m / t_ser:.3f} staircases/s, {t_ser / m:.2f} s a climb)")
        print(f"residual evaluations of the serial run: {evaluations[0]} "
              f"({evaluations[0] / m:.0f} a climb)")
        print(f"speed-up {t_ser / t_par:.2f} x on {args.jobs} processes; "
              f"same rows: {ser_rows == par.rows}")
    if (nr, ng) == (20, 15):
        met = whole and t_par < GOAL_S
        print(f"goal: parallel under {GOAL_S:.0f} s -> {'met' if met else 'NOT met'}"
              + ("" if whole else f" (projected {t_par * n / m:.0f} s)"))
        return 0 if met else GOAL_NOT_MET
    print(f"(the {GOAL_S:.0f} s goal is for the 20 x 15 grid)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
