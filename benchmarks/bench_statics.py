"""Quasi-static solver speed on the default climb, beside a plain SLSQP formulation.

Run: ``python benchmarks/bench_statics.py [--step-mm 5] [--slsqp-stations 40]
[--slsqp-budget-s 90] [--paper-check-every 10] [--s-range S0 S1]``. Runs on one core (BLAS
threads set to 1 before numpy is imported, the process pinned to one CPU where the OS allows
it). Measures, in this one run:

0. **one-time load**: a process's first solve (a cold start on a one-step staircase) reads the
   compiled kernels from numba's on-disk cache and imports scipy.optimize (about 2 s on the
   shared 2-core machine, 24 Dec); printed, and not counted in the climb (before 24 Dec the
   climb's time included it);
1. **whole climb**: wall time of :func:`xxbot.statics.climb.climb` on the default robot and the
   paper's staircase (140 x 250 mm, 4 steps) at the given step, from a cold solver cache (the
   climb builds its model) -- the production path, with snap-through handling, audits and
   stability; goal < 2 s at 5 mm;
2. **warm-started solves**: every station of that climb solved again by
   :func:`xxbot.statics.equilibrium.solver_solve`, each warm-started from the climb's previous
   station (pose, active set, multipliers), the solver's remembered solves forgotten first
   (the climb made the same solve; before 24 Dec the last 16 re-solves could be answered
   from its memo), audited: solves per second and *verified* solves
   per second (the audit passed: a verified equilibrium, whatever its outcome -- a spring on
   its bump stop or a body touching a nosing is a verified result that is not a ``success``);
   goal >= 1000 verified solves/s, over every station. Printed apart too: the first station
   after each snap-through, started from the last station of the branch that ended (a quarter
   of the re-solves' time on 24 Dec, two of the ten not verified: the climb itself lands
   there by its landing search), and the rate of the others;
3. **baseline**: :class:`xxbot.statics.slsqp_reference.SlsqpReference` -- plain
   ``scipy.optimize.minimize(method="SLSQP")`` on the same energy and constraints -- on an evenly
   spread subset of the same stations, each warm-started from the core's pose at the station
   before it (the same information the core's warm start has); solves per second (SLSQP's own
   convergence flag; it does not verify), and the ratio core / SLSQP; untimed, how many of
   its results pass check (a) at SLSQP's accuracy;
4. **check (a)**: every k-th verified station re-solved by the paper's square system
   (:func:`xxbot.statics.paper_system.check_equilibrium`, with the core's traction model: one
   mobilised ratio mu at every wheel contact under the track and at every step edge it wraps,
   the tension stepping by mu N across each wheel and by the capstan factor across each edge):
   largest DOF and force differences (not timed against the goal).

Every number printed is measured in this run; nothing is read from files.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
           "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _pinning import machine_line, pin_one_core  # noqa: E402

GOAL_RATE = 1000.0  # verified solves per second, one core
GOAL_CLIMB_S = 2.0  # whole default climb at 5 mm
GOAL_NOT_MET = 3  # exit status: ran, but a goal was not met (benchmarks/README.md)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step-mm", type=float, default=5.0, help="sweep step [mm]")
    ap.add_argument("--s-range", type=float, nargs=2, metavar=("S0", "S1"), default=None,
                    help="sweep only s0..s1 [m] (part of the climb; its time is then no "
                         "whole-climb figure)")
    ap.add_argument("--slsqp-stations", type=int, default=40,
                    help="stations of the SLSQP baseline (evenly spread subset)")
    ap.add_argument("--slsqp-budget-s", type=float, default=90.0,
                    help="stop the SLSQP baseline after this many seconds (stations done count)")
    ap.add_argument("--paper-check-every", type=int, default=10,
                    help="check (a) every k-th verified station (0: skip)")
    args = ap.parse_args(argv)

    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.statics.climb import climb, default_staircase
    from xxbot.statics.equilibrium import get_solver, solve_station, solver_solve
    from xxbot.statics.paper_system import check_equilibrium, check_solution, infer_active_set
    from xxbot.statics.slsqp_reference import SlsqpReference

    pin = pin_one_core()
    robot = default_robot()
    terrain = default_staircase("ascend")
    step = args.step_mm * 1e-3
    print(f"bench_statics: {robot.name}, staircase 140 x 250 mm x 4, step {args.step_mm:g} mm; "
          f"python {platform.python_version()}, numpy {np.__version__}, {pin}")
    print(machine_line())

    # 0. the one-time load of a process: the compiled kernels read from numba's on-disk cache
    # (compiled there first when it is empty), scipy.optimize imported; a cold start on a
    # one-step staircase pays it, not part of the climb (its solver is another one)
    t0 = time.perf_counter()
    solve_station(robot, Terrain.staircase(0.14, 0.25, 1), 0.5)
    t_load = time.perf_counter() - t0
    print(f"{'one-time load':<19}: {t_load:8.3f} s (the first solve of this process: the "
          "compiled kernels loaded, scipy.optimize imported; not counted in the climb)")

    # 1. the whole climb (the solver cache is cold: the climb builds its model)
    t0 = time.perf_counter()
    res = climb(robot, terrain, step=step,
                s_range=None if args.s_range is None else tuple(args.s_range))
    t_climb = time.perf_counter() - t0
    st = res.stations
    n_ok = sum(e.audit.success for e in st)
    n_succ = sum(e.success for e in st)
    what = "whole climb" if args.s_range is None else \
        f"climb {args.s_range[0]:g}..{args.s_range[1]:g} m"
    print(f"{what:<19}: {t_climb:8.3f} s for {len(st)} stations "
          f"({n_ok} verified equilibria, {n_succ} successful stations, {len(res.jumps)} "
          f"snap-through(s)); {res.message}")

    # 2. warm-started re-solves of the same stations
    solver = get_solver(robot, terrain)
    times = np.empty(len(st) - 1)
    verified = np.zeros(len(st) - 1, bool)
    for k in range(1, len(st)):
        warm = st[k - 1].extras.get("warm")
        solver.forget_solves()  # the climb solved this one from the same start: solve again
        t0 = time.perf_counter()
        eq = solver_solve(solver, st[k].s, warm)
        times[k - 1] = time.perf_counter() - t0
        verified[k - 1] = eq.audit.success
    t_core = float(times.sum())
    rate = len(times) / t_core
    rate_ok = verified.sum() / t_core
    print(f"core warm solves   : {len(times)} in {t_core:.3f} s -> {rate:8.1f} solves/s, "
          f"{rate_ok:8.1f} verified/s ({verified.sum()} verified); per solve median "
          f"{np.median(times) * 1e3:.2f} ms, max {times.max() * 1e3:.1f} ms")
    # where the time goes: the first station after a snap-through is started from the last
    # one of the branch that ended (the climb itself lands there by its landing search, timed
    # in the whole climb); counted in the rate above, shown apart here
    after = np.array([st[k].jump is not None for k in range(1, len(st))])
    if after.any():
        rest = ~after
        print(f"  of which the {after.sum()} first stations after a snap-through (started from "
              f"the other branch): {times[after].sum():.3f} s, {verified[after].sum()} verified; "
              f"the other {rest.sum()}: {rest.sum() / times[rest].sum():.1f} solves/s, "
              f"{verified[rest].sum() / times[rest].sum():.1f} verified/s")

    # 3. the SLSQP baseline on a subset of the same stations
    ref = SlsqpReference(robot, terrain, station_point="A")
    m = max(1, min(args.slsqp_stations, len(st) - 1))
    idx = np.unique(np.linspace(1, len(st) - 1, m).round().astype(int))
    t_sl = np.empty(len(idx))
    conv = np.zeros(len(idx), bool)
    sl_res = []
    done = 0
    for j, k in enumerate(idx):
        t0 = time.perf_counter()
        try:
            r = ref.solve(st[k].s, st[k - 1].q)
            conv[j] = r.success
        except (ValueError, np.linalg.LinAlgError):
            r = None
        t_sl[j] = time.perf_counter() - t0
        sl_res.append(r)
        done = j + 1
        if t_sl[:done].sum() > args.slsqp_budget_s:
            break
    if done < len(idx):
        print(f"  (SLSQP budget of {args.slsqp_budget_s:g} s reached after {done} of "
              f"{len(idx)} stations)")
    idx, t_sl, conv = idx[:done], t_sl[:done], conv[:done]
    core_sub = float(times[idx - 1].sum())
    rate_sl = len(idx) / float(t_sl.sum())
    print(f"SLSQP warm solves  : {len(idx)} in {t_sl.sum():.3f} s -> {rate_sl:8.1f} solves/s "
          f"({conv.sum()} converged by its own test, unverified); per solve median "
          f"{np.median(t_sl) * 1e3:.1f} ms, max {t_sl.max() * 1e3:.0f} ms")
    # not timed: is what SLSQP returned an equilibrium? (check (a) at SLSQP's accuracy, the
    # station force on SF at A as its x_A = s constraint gives)
    n_sl_ok = 0
    for k, r in zip(idx, sl_res, strict=True):
        if r is None or not r.success:
            continue
        try:
            act = infer_active_set(robot, terrain, r.q, station_point="A", station_value=st[k].s)
            n_sl_ok += check_solution(robot, terrain, act, r.q, dof_tol=1e-6,
                                      residual_tol=1e-7).success
        except (ValueError, np.linalg.LinAlgError):
            pass
    print(f"  SLSQP results that are equilibria (check (a), 1e-7): {n_sl_ok} of {len(idx)}")
    rate_sub = len(idx) / core_sub
    print(f"ratio core / SLSQP : {rate_sub / rate_sl:8.1f} x on the same {len(idx)} stations "
          f"(core {rate_sub:.1f} solves/s there); whole climb by SLSQP would take about "
          f"{len(st) / rate_sl:.1f} s -> {len(st) / rate_sl / t_climb:.1f} x the core's")

    # 4. check (a): the paper's square system from a perturbed neighbourhood
    if args.paper_check_every > 0:
        ok_idx = [k for k, e in enumerate(st) if e.audit.success][::args.paper_check_every]
        dq = df = 0.0
        n_agree = 0
        t0 = time.perf_counter()
        worst = ""
        for k in ok_idx:
            ch = check_equilibrium(st[k], robot, terrain)
            n_agree += ch.success
            if math.isfinite(ch.max_dof_diff):
                dq = max(dq, ch.max_dof_diff)
            if math.isfinite(ch.max_force_diff) and ch.max_force_diff > df:
                df, worst = ch.max_force_diff, f"{ch.worst_force} at s = {st[k].s:.3f} m"
            if not ch.success:
                print(f"  paper system disagrees at s = {st[k].s:.3f} m: {ch.message}")
        print(f"check (a)          : {n_agree}/{len(ok_idx)} verified stations agree; max DOF "
              f"difference {dq:.2e}, max force difference {df:.2e} N ({worst}); "
              f"{time.perf_counter() - t0:.1f} s")

    met_rate = rate_ok >= GOAL_RATE
    whole = args.s_range is None and math.isclose(args.step_mm, 5.0)
    met_climb = t_climb < GOAL_CLIMB_S or not whole
    climb_goal = (f"{t_climb:.3f} s -> {'met' if t_climb < GOAL_CLIMB_S else 'NOT met'}"
                  if whole else "not measured (part of the climb or another step)")
    print(f"goal >= {GOAL_RATE:.0f} verified solves/s: {rate_ok:.1f} -> "
          f"{'met' if met_rate else 'NOT met'}; goal whole climb (5 mm) < {GOAL_CLIMB_S:g} s: "
          f"{climb_goal}")
    return 0 if (met_rate and met_climb) else GOAL_NOT_MET


if __name__ == "__main__":
    sys.exit(main())
