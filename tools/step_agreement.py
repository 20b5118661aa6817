"""Step independence of the quasi-static climb on several flights: the sweep at two steps.

Run: ``python tools/step_agreement.py [--steps-mm 5 1] [--jobs 2] [FLIGHT ...]``, each FLIGHT
``DIRECTION:RISE_MM:RUN_MM:COUNT`` (default: the paper's staircase both ways and the four
harder flights that the sweep's heuristics were tuned on, docs/climb.md). For every flight it
runs :func:`xxbot.statics.climb.climb` with the default robot at each step (one process a
climb, BLAS threads 1, as ``xxbot climb``) and prints, per flight and step, the stations that
succeed, the snap-throughs and the Newton iterations' residual evaluations, then how many of
the stations the sweeps have in common agree (every DOF within ``--tol``, 1e-6 by default).

This is the check that a change to the sweep's following or landing rules has to pass (the
results must not depend on the step): run it before and after the change and compare. It
measures nothing against a goal and is not part of the test suite (a 1 mm sweep takes 10-30 s).

``--setup FILE``: a Python file run once in each worker process before its first climb, to
judge a change to the sweep's rules before making it (it may replace functions or constants of
:mod:`xxbot.statics.climb` or :mod:`xxbot.statics.equilibrium`, e.g.
``climb.LANDING_PITCH_KICKS = ()``); the printed numbers are then those of the changed sweep.
"""

from __future__ import annotations

import os

#: The environment variables of the BLAS and OpenMP thread pools, all set to one here (before
#: numpy is imported), as ``xxbot climb`` runs.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
for _v in THREAD_VARS:
    os.environ[_v] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402

import numpy as np  # noqa: E402

DEFAULT_FLIGHTS = ("ascend:140:250:4", "descend:140:250:4", "ascend:120:300:4",
                   "ascend:170:260:4", "descend:170:260:4", "descend:190:240:4")


def parse_flight(text: str) -> tuple[str, float, float, int]:
    """``DIRECTION:RISE_MM:RUN_MM:COUNT`` -> (direction, rise [m], run [m], count)."""
    parts = text.split(":")
    if len(parts) != 4 or parts[0] not in ("ascend", "descend"):
        raise argparse.ArgumentTypeError(
            f"a flight is DIRECTION:RISE_MM:RUN_MM:COUNT (ascend or descend), got {text!r}")
    try:
        rise, run, count = float(parts[1]), float(parts[2]), int(parts[3])
    except ValueError:
        raise argparse.ArgumentTypeError(f"RISE_MM, RUN_MM and COUNT must be numbers in "
                                         f"{text!r}") from None
    return parts[0], rise * 1e-3, run * 1e-3, count


_SETUP_DONE: set[str] = set()


def run_setup(path: str | None) -> None:
    """Run the ``--setup`` file ``path`` once in this process (None: nothing)."""
    if path is None or path in _SETUP_DONE:
        return
    _SETUP_DONE.add(path)
    with open(path, encoding="utf-8") as fh:
        code = compile(fh.read(), path, "exec")
    exec(code, {"__name__": "step_agreement_setup", "__file__": path})


def run_climb(job: tuple[str, float, float, int, float, str | None]) -> dict:
    """One sweep (``job``: direction, rise, run, count, step and the ``--setup`` file or
    None); returns its stations (s, success, DOFs), snap-throughs, residual evaluations and
    wall time."""
    direction, rise, run, count, step, setup = job
    run_setup(setup)
    from xxbot.description.io import default_robot
    from xxbot.design.envelope import staircase_terrain
    from xxbot.statics import climb as climb_module
    from xxbot.statics.diagnostics import counted_evaluations

    terrain = staircase_terrain(rise, run, count, direction)
    with counted_evaluations() as evaluations:
        t0 = time.perf_counter()
        res = climb_module.climb(default_robot(), terrain, direction, step)
        wall = time.perf_counter() - t0
    return {"s": np.array([st.s for st in res.stations]),
            "ok": np.array([st.success for st in res.stations]),
            "q": np.array([st.q for st in res.stations]),
            "jumps": res.summary.n_jumps, "evaluations": evaluations[0], "wall": wall}


def agreement(a: dict, b: dict, tol: float) -> tuple[int, int, list[float]]:
    """Stations the two sweeps share (their ``s`` equal to 1e-9 m) and how many of those agree
    (every DOF within ``tol``); returns (agreeing, common, the stations that do not)."""
    key_b = {round(float(s), 9): i for i, s in enumerate(b["s"])}
    common = agree = 0
    differ: list[float] = []
    for i, s in enumerate(a["s"]):
        j = key_b.get(round(float(s), 9))
        if j is None:
            continue
        common += 1
        if float(np.abs(a["q"][i] - b["q"][j]).max()) <= tol:
            agree += 1
        else:
            differ.append(float(s))
    return agree, common, differ


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("flights", nargs="*", type=parse_flight,
                    help="DIRECTION:RISE_MM:RUN_MM:COUNT (default: " + " ".join(DEFAULT_FLIGHTS)
                    + ")")
    ap.add_argument("--steps-mm", nargs=2, type=float, default=(5.0, 1.0),
                    help="the two sweep steps [mm] (default 5 1)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    ap.add_argument("--tol", type=float, default=1e-6, help="DOF agreement [m, rad]")
    ap.add_argument("--setup", metavar="FILE", default=None,
                    help="Python file run in each worker before its climbs (a trial change "
                         "of the sweep's rules)")
    args = ap.parse_args(argv)
    flights = args.flights or [parse_flight(f) for f in DEFAULT_FLIGHTS]
    steps = [v * 1e-3 for v in args.steps_mm]
    setup = None if args.setup is None else os.path.abspath(args.setup)
    if setup is not None and not os.path.isfile(setup):
        ap.error(f"--setup: no such file: {args.setup}")
    jobs = [(*f, st, setup) for f in flights for st in steps]
    with ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(run_climb, jobs))
    by_job = dict(zip(jobs, results, strict=True))
    print(f"steps {args.steps_mm[0]:g} and {args.steps_mm[1]:g} mm, DOFs within {args.tol:g}"
          + ("" if setup is None else f"; with --setup {args.setup}"))
    for direction, rise, run, count in flights:
        a, b = (by_job[(direction, rise, run, count, st, setup)] for st in steps)
        agree, common, differ = agreement(a, b, args.tol)
        name = f"{direction} {rise * 1e3:g} x {run * 1e3:g} mm x {count}"
        for st, r in zip(args.steps_mm, (a, b), strict=True):
            print(f"  {name}, {st:g} mm: {int(r['ok'].sum())}/{len(r['ok'])} ok, "
                  f"{r['jumps']} snap-throughs, {r['evaluations']} residual evaluations, "
                  f"{r['wall']:.1f} s")
        where = "" if not differ else (f"; differ at {len(differ)} from s = {differ[0]:.3f} to "
                                       f"{differ[-1]:.3f} m")
        print(f"{name}: agree at {agree} of {common} common stations{where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
