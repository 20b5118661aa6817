"""Where a quasi-static climb spends its time: landings, their candidates, follows, Newton runs.

Run: ``python tools/where_time_goes.py [FLIGHT ...]``, each FLIGHT
``DIRECTION:RISE_MM:RUN_MM:COUNT`` (default: eight 3-step ascents spread over the envelope's
grid, the benchmark's climbs, ``benchmarks/bench_design.py``). The climbs run one after the
other in this process with counters wrapped round the sweep's own functions (nothing else is
changed: the climbs' results are the same as without them) and it prints

* the wall time of each climb, its snap-throughs and the time of its landings;
* the stations by what their step ran (a landing, sub-steps only, one warm solve): count,
  time and time each;
* every landing candidate of :func:`xxbot.statics.climb._land`: calls, time, and how often
  its result was the landing taken (below the old branch or, where none was, the nearest);
* the landings by what they found (a state below the old branch or the branch going on, only
  states not lower, nothing verified): count and time, and in each the candidates' calls, time
  and verified results;
* the compiled Newton runs (:func:`xxbot.statics.kernels.newton`) by where they ran (the main
  line, a follow of the branch towards its end, a landing and its candidate), full-step and
  damped apart: runs and residual evaluations that converged and that failed.

``--each`` also lists every landing as it happens: where the branch ended and the station it
lands at, what it found, the candidate taken and the energy released, then each candidate it
ran in order with its time and result (nothing, not verified, or its outcome, its energy
against the branch end and its pitch): the table to read before changing the landing's rules.

``--setup FILE`` runs a Python file first (a trial change of the sweep's rules, as
``tools/step_agreement.py --setup`` takes it), so that the counters are those of the changed
sweep.

A tool for whoever works on the speed of the sweep (docs/climb.md, "Speed (measured)"): it
measures nothing against a goal and is not part of the test suite. The wrappers add about 10 %
to the wall time.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
           "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import collections  # noqa: E402
import functools  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from step_agreement import parse_flight, run_setup  # noqa: E402  (the same flights, this folder)

DEFAULT_FLIGHTS = tuple(f"ascend:{r}:{g}:3" for r, g in (
    (100, 250), (150, 260), (195, 290), (120, 300), (170, 220), (130, 340), (180, 240),
    (110, 210)))
#: The landing candidates counted (climb.py's functions that ``_land`` calls, and the cold
#: start of equilibrium.py), with the energy comparisons of its verified candidates
#: (``_compared``: the new branch followed back towards the old one's end). ``solver_solve``
#: called by the landing itself is Newton from the last pose (the first candidate) or, inside
#: the tipping poses' generator (``_tip_candidates``, not timed apart), a solve there.
CANDIDATES = ("solver_solve", "quick_solve", "_follow", "solve_other_paths", "_relaxed",
              "_minimum_from", "_cold_solve", "_compared")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("flights", nargs="*", type=parse_flight, default=None,
                    help="DIRECTION:RISE_MM:RUN_MM:COUNT (default: eight 3-step ascents)")
    ap.add_argument("--step-mm", type=float, default=5.0, help="sweep step [mm]")
    ap.add_argument("--each", action="store_true",
                    help="list every landing and its candidates as it happens")
    ap.add_argument("--setup", metavar="FILE", default=None,
                    help="Python file run before the climbs (a trial change of the sweep's "
                         "rules, as tools/step_agreement.py --setup takes it)")
    args = ap.parse_args(argv)
    flights = args.flights or [parse_flight(f) for f in DEFAULT_FLIGHTS]
    if args.setup is not None:
        if not os.path.isfile(args.setup):
            ap.error(f"--setup: no such file: {args.setup}")
        run_setup(os.path.abspath(args.setup))

    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.design.envelope import staircase_terrain
    from xxbot.statics import climb as climb_mod
    from xxbot.statics import equilibrium, kernels

    stack: list[str] = []  # the counted calls the running code is inside, outermost first
    calls: collections.Counter = collections.Counter()
    spent: collections.Counter = collections.Counter()
    returned: list[tuple[str, object, float]] = []  # (candidate, result, time): the landing's
    taken: collections.Counter = collections.Counter()
    # by what the landing found: landings and their time, its candidates' calls, time, verified
    by_outcome: collections.Counter = collections.Counter()

    def counted(module, name: str, label: str) -> None:
        func = getattr(module, name)

        @functools.wraps(func)
        def wrapper(*a, **k):
            candidate = stack == ["land"]  # called by the landing itself
            if label == "land":
                key = "land"
                returned.clear()
            elif candidate:
                key = f"land>{label}"
            elif label == "follow" and not stack:
                key = "follow"  # the main line following its branch towards the end
            else:
                return func(*a, **k)
            stack.append(label)
            t0 = time.perf_counter()
            try:
                out = func(*a, **k)
            finally:
                stack.pop()
            took = time.perf_counter() - t0
            calls[key] += 1
            spent[key] += took
            result = out[0] if isinstance(out, tuple) else out
            if candidate:
                returned.append((key, result, took))
            elif label == "land":
                landing, note = out[0], out[1]
                kind = "lower" if note == "" else "not lower"
                source = next((c for c, r, _ in returned if r is landing), "land>the old branch")
                taken[(source, kind)] += 1
                found = ("lower" if note == "" else "nothing verified"
                         if note.startswith(climb_mod.NOT_VERIFIED) else "not lower")
                by_outcome[(found, "landings")] += 1
                by_outcome[(found, "time")] += took
                if args.each:
                    end, s_land = a[1], a[3]
                    print(f"  landing at s = {s_land:.4f} m, the branch ended at {end.s:.4f} m: "
                          f"{found}, taken {source[5:]}, released {out[2]:.3g} J")
                    for c, r, dt in returned:
                        print(f"    {c[5:]:>18} {1e3 * dt:7.1f} ms  {_candidate(r, end)}")
                for c, r, dt in returned:
                    by_outcome[(found, c, "calls")] += 1
                    by_outcome[(found, c, "time")] += dt
                    by_outcome[(found, c, "verified")] += bool(
                        r is not None and getattr(r, "audit", None) is not None
                        and r.audit.success)
            return out

        setattr(module, name, wrapper)

    counted(climb_mod, "_land", "land")
    for name in CANDIDATES:
        module = equilibrium if name == "_cold_solve" else climb_mod
        counted(module, name, "follow" if name == "_follow" else name)

    newton = kernels.newton
    runs: collections.Counter = collections.Counter()

    def newton_counted(*a):
        out = newton(*a)
        if a[2] > 0:  # an iteration, not the evaluation of evaluate()
            if not stack:
                where = "main line"
            elif stack[0] == "follow":
                where = "follow"
            else:
                where = "land" if len(stack) == 1 else f"land>{stack[1]}"
            kind = "damped" if a[3] else "full steps"
            ok = "converged" if out[1] else "failed"
            runs[(where, kind, ok, "runs")] += 1
            runs[(where, kind, ok, "evaluations")] += int(out[3])
        return out

    equilibrium.kernels.newton = newton_counted  # the solver calls it through its module

    # each station's step (climb._advance) by what it ran: a landing, sub-steps only, or one
    # warm solve (the recoveries after failed stations, the period's copies and the passes
    # after the sweep are the rest of a climb's time)
    steps: collections.Counter = collections.Counter()
    step_time: collections.Counter = collections.Counter()
    advance = climb_mod._advance

    @functools.wraps(advance)
    def advance_counted(*a, **k):
        n_land, n_follow = calls["land"], calls["follow"]
        t0 = time.perf_counter()
        out = advance(*a, **k)
        kind = ("a landing" if calls["land"] > n_land
                else "sub-steps" if calls["follow"] > n_follow else "one solve")
        steps[kind] += 1
        step_time[kind] += time.perf_counter() - t0
        return out

    climb_mod._advance = advance_counted

    robot = default_robot()
    equilibrium.solve_station(robot, Terrain.staircase(0.14, 0.25, 1), 0.5)  # load kernels
    steps.clear()
    step_time.clear()
    t_all = 0.0
    for direction, rise, run, count in flights:
        if args.each:
            print(f"{direction} {rise * 1e3:g} x {run * 1e3:g} mm x {count}:")
        terrain = staircase_terrain(rise, run, count, direction)
        land_before = spent["land"]
        t0 = time.perf_counter()
        res = climb_mod.climb(robot, terrain, direction, args.step_mm * 1e-3)
        dt = time.perf_counter() - t0
        t_all += dt
        print(f"{direction} {rise * 1e3:g} x {run * 1e3:g} mm x {count}: {dt:6.2f} s, "
              f"{res.summary.n_jumps} snap-throughs, landings {spent['land'] - land_before:.2f}"
              f" s; {res.message.split(';')[0]}")
    print(f"\nall {len(flights)} climbs: {t_all:.2f} s; landings {spent['land']:.2f} s "
          f"({100 * spent['land'] / t_all:.0f} %), follows on the main line "
          f"{spent['follow']:.2f} s ({100 * spent['follow'] / t_all:.0f} %)")
    print("\nstations by what their step ran (a landing: the follow to the branch end, the "
          "landing, the follow on to the station; sub-steps: a follow and no landing; one "
          "solve: neither)")
    for kind in ("a landing", "sub-steps", "one solve"):
        n, t = steps[kind], step_time[kind]
        print(f"  {kind:>18}: {n:5d} stations {t:7.2f} s ({100 * t / t_all:4.1f} %), "
              f"{1e3 * t / max(n, 1):6.2f} ms each")
    rest = t_all - sum(step_time.values())
    print(f"  {'the rest':>18}: {rest:7.2f} s ({100 * rest / t_all:4.1f} %): recoveries after "
          "failed stations, the period's copies, the passes after the sweep")
    print("\nlanding candidates: calls, time, taken as the landing (lower / not lower; "
          "solver_solve: Newton from the last pose, or at a tipping pose; the old branch: "
          "a tipping station kept as it is; _compared: the energy comparisons)")
    keys = sorted({k for k in calls if k.startswith("land>")} | {k for k, _ in taken},
                  key=lambda k: -spent[k])
    for key in keys:
        print(f"  {key[5:]:>18}: {calls[key]:5d} calls {spent[key]:7.2f} s "
              f"({100 * spent[key] / t_all:4.1f} %); taken {taken[(key, 'lower')]} / "
              f"{taken[(key, 'not lower')]}")
    print("\nlandings by what they found (lower: below the old branch, or the branch goes on; "
          "the candidates they ran: calls, time, verified results)")
    for found in ("lower", "not lower", "nothing verified"):
        n, t = by_outcome[(found, "landings")], by_outcome[(found, "time")]
        print(f"  {found:>18}: {n:5d} landings {t:7.2f} s ({100 * t / t_all:4.1f} %)")
        cands = sorted({k[1] for k in by_outcome if len(k) == 3 and k[0] == found},
                       key=lambda c: -by_outcome[(found, c, "time")])
        for c in cands:
            print(f"  {c[5:]:>26}: {by_outcome[(found, c, 'calls')]:5d} calls "
                  f"{by_outcome[(found, c, 'time')]:7.2f} s, "
                  f"{by_outcome[(found, c, 'verified')]} verified")
    print("\ncompiled Newton runs: converged runs (evaluations) | failed runs (evaluations)")
    total = sum(v for k, v in runs.items() if k[3] == "evaluations")
    places = sorted({k[:2] for k in runs},
                    key=lambda p: -sum(runs[(*p, ok, "evaluations")]
                                       for ok in ("converged", "failed")))
    for where, kind in places:
        ev = sum(runs[(where, kind, ok, "evaluations")] for ok in ("converged", "failed"))
        print(f"  {where:>26} {kind:>10}: "
              f"{runs[(where, kind, 'converged', 'runs')]:5d} ({runs[(where, kind, 'converged', 'evaluations')]:6d}) | "  # noqa: E501
              f"{runs[(where, kind, 'failed', 'runs')]:5d} ({runs[(where, kind, 'failed', 'evaluations')]:6d})"  # noqa: E501
              f"  {100 * ev / max(total, 1):4.1f} % of the evaluations")
    return 0


def _candidate(result, end) -> str:
    """What a landing candidate gave: nothing, a state that is not verified, or a verified
    one's outcome, its potential energy against the branch end ``end`` and its pitch."""
    if result is None:
        return "nothing"
    if isinstance(result, float):  # an energy comparison (_compared)
        return f"{result:+.3f} J below the old branch"
    if not result.audit.success:
        return f"not verified ({result.outcome})"
    return (f"{result.outcome}, E {result.energy - end.energy:+.3f} J against the branch end, "
            f"pitch {math.degrees(result.pitch):+.2f} deg")


if __name__ == "__main__":
    sys.exit(main())
