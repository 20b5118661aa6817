"""Step independence of the envelope's verdicts: each staircase of a grid climbed at two steps.

Run: ``python tools/verdict_agreement.py [--rises-mm 100:190:15] [--runs-mm 200:340:35]
[--steps-mm 5 1] [--count 3] [--descend] [--jobs 2] [--setup FILE]``. For every staircase of
the grid it computes the envelope's row (:func:`xxbot.design.envelope.climb_row`, the default
robot, BLAS threads 1) at each sweep step and prints how many staircases get the same verdict
(``climbs``) and the same outcome at both steps, then each staircase where they differ.

Where :mod:`tools.step_agreement` counts the stations that two sweeps share, this counts what
an envelope reports: a change to the sweep's rules should leave these verdicts as they were
(measured 25 Dec, session 25, on the default 7 x 5 grid of 3-step ascents: 31 of 35 the same
verdict and 28 the same outcome at 5 and 1 mm, before and after that session's changes; about
a minute on two cores). ``--setup FILE``: a Python file run in each worker before its first
climb (a trial change of the sweep's rules, as ``tools/step_agreement.py --setup`` takes it).
It measures nothing against a goal and is not part of the test suite.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor

# imported first: it sets the BLAS threads to one before numpy is loaded (this folder)
from step_agreement import run_setup


def _axis(text: str) -> list[float]:
    """An axis as ``xxbot envelope`` takes it (``LO:HI:STEP``, ``LO:HI:xNUM`` or ``A,B,...`` in
    mm: :func:`xxbot.design.sweep.parse_range`), its error as argparse reports one."""
    from xxbot.design.sweep import parse_range
    from xxbot.errors import InputError

    try:
        return parse_range(text, "axis")
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def run_row(job: tuple[float, float, float, int, str, str | None]) -> tuple:
    """One envelope row (``job``: rise and run [mm], step [m], steps, direction, setup file);
    returns the staircase, the step, the verdict and the outcome."""
    rise, run, step, count, direction, setup = job
    run_setup(setup)
    from xxbot.description.io import default_robot
    from xxbot.design.envelope import climb_row

    row = climb_row(default_robot(), rise * 1e-3, run * 1e-3,
                    {"step_m": step, "count": count, "direction": direction})
    return rise, run, step, bool(row["climbs"]), str(row["outcome"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rises-mm", type=_axis, default=_axis("100:190:15"))
    ap.add_argument("--runs-mm", type=_axis, default=_axis("200:340:35"))
    ap.add_argument("--steps-mm", type=float, nargs=2, default=[5.0, 1.0],
                    help="the two sweep steps [mm]")
    ap.add_argument("--count", type=int, default=3, help="steps of each staircase")
    ap.add_argument("--descend", action="store_true", help="go down the staircases")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes")
    ap.add_argument("--setup", metavar="FILE", default=None,
                    help="Python file run in each worker before its first climb")
    args = ap.parse_args(argv)
    setup = None if args.setup is None else os.path.abspath(args.setup)
    if setup is not None and not os.path.isfile(setup):
        ap.error(f"--setup: no such file: {args.setup}")
    direction = "descend" if args.descend else "ascend"
    steps = [v * 1e-3 for v in args.steps_mm]
    jobs = [(rise, run, st, args.count, direction, setup)
            for rise in args.rises_mm for run in args.runs_mm for st in steps]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        rows = list(pool.map(run_row, jobs))
    by: dict[tuple[float, float], dict[float, tuple[bool, str]]] = {}
    for rise, run, st, climbs, outcome in rows:
        by.setdefault((rise, run), {})[st] = (climbs, outcome)
    a, b = steps
    same_verdict = sum(v[a][0] == v[b][0] for v in by.values())
    same_outcome = sum(v[a] == v[b] for v in by.values())
    print(f"{direction}, {args.count} steps, sweeps at {args.steps_mm[0]:g} and "
          f"{args.steps_mm[1]:g} mm" + ("" if setup is None else f"; with --setup {args.setup}"))
    print(f"the same verdict at {same_verdict} of {len(by)} staircases, the same outcome at "
          f"{same_outcome}")
    for (rise, run), v in sorted(by.items()):
        if v[a] != v[b]:
            print(f"  {rise:g} x {run:g} mm: {args.steps_mm[0]:g} mm {v[a][1]}"
                  f"{' (climbs)' if v[a][0] else ''}, {args.steps_mm[1]:g} mm {v[b][1]}"
                  f"{' (climbs)' if v[b][0] else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
