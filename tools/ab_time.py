"""Time two source trees of xxbot against each other on the same climbs, interleaved.

Run: ``python tools/ab_time.py OLD_SRC NEW_SRC [FLIGHT ...] [--rounds N]``, each ``*_SRC`` a
folder holding the ``xxbot`` package (``src`` of a checkout, e.g. a ``git worktree`` of an old
commit), each FLIGHT ``DIRECTION:RISE_MM:RUN_MM:COUNT`` (default: the eight 3-step grid climbs
of ``tools/where_time_goes.py``). Two worker interpreters, one per tree (one BLAS thread each),
load the package and climb a short staircase once (the compiled kernels loaded); then, for
each round and each flight, one worker climbs it while the other waits, then the other, the
order swapped every round. It prints each flight's CPU time in both trees (the sum over the
rounds), the ratio new / old, the ratio of the totals and of each round's totals (their spread
is the noise), and whether both trees gave the same stations (every DOF, bit for bit) on each
flight.

Why: whole runs on the shared machines of this project move by tens of per cent over minutes
(docs/climb.md, "Speed (measured)"). Climbs of both trees one after the other, a second or so
apart, see the same phase of the machine, so their ratio measures the change where two
separate runs do not. It measures nothing against a goal and is not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from step_agreement import THREAD_VARS, parse_flight  # the same flights (this folder)
from where_time_goes import DEFAULT_FLIGHTS  # the eight 3-step grid climbs


def worker() -> None:
    """Read flights (JSON lines) from stdin, climb each, answer its CPU and wall time and a
    fingerprint of its stations (JSON lines) on stdout."""
    import hashlib

    import numpy as np

    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.design.envelope import staircase_terrain
    from xxbot.statics.climb import climb

    robot = default_robot()
    climb(robot, Terrain.staircase(0.14, 0.25, 1), "ascend", 0.02)  # load the kernels
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        direction, rise, run, count, step = json.loads(line)
        terrain = staircase_terrain(rise, run, count, direction)
        c0, t0 = time.process_time(), time.perf_counter()
        res = climb(robot, terrain, direction, step)
        cpu, wall = time.process_time() - c0, time.perf_counter() - t0
        q = np.array([np.r_[st.s, st.success, st.q] for st in res.stations])
        print(json.dumps({"cpu": cpu, "wall": wall,
                          "stations": hashlib.sha256(q.tobytes()).hexdigest()}), flush=True)


def start(src: str) -> subprocess.Popen:
    """A worker interpreter with the package of ``src`` first on its path."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(src).resolve()), str(Path(__file__).resolve().parent)]))
    env.update({v: "1" for v in THREAD_VARS})
    proc = subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)
    if not json.loads(proc.stdout.readline()).get("ready"):
        raise RuntimeError(f"the worker of {src} did not start")
    return proc


def ask(proc: subprocess.Popen, job: list) -> dict:
    proc.stdin.write(json.dumps(job) + "\n")
    proc.stdin.flush()
    return json.loads(proc.stdout.readline())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", help="folder holding the old tree's xxbot package")
    ap.add_argument("new", help="folder holding the new tree's xxbot package")
    ap.add_argument("flights", nargs="*", type=parse_flight, default=None,
                    help="DIRECTION:RISE_MM:RUN_MM:COUNT (default: eight 3-step ascents)")
    ap.add_argument("--rounds", type=int, default=3, help="climbs of each flight per tree")
    ap.add_argument("--step-mm", type=float, default=5.0, help="sweep step [mm]")
    args = ap.parse_args(argv)
    for src in (args.old, args.new):
        if not (Path(src) / "xxbot" / "__init__.py").is_file():
            ap.error(f"{src} holds no xxbot package (give the src folder of a checkout)")
    if args.rounds < 1:
        ap.error("--rounds must be at least 1")
    flights = args.flights or [parse_flight(f) for f in DEFAULT_FLIGHTS]
    procs = {"old": start(args.old), "new": start(args.new)}
    cpu = {(k, i): 0.0 for k in procs for i in range(len(flights))}
    rounds: list[float] = []  # new / old of each round's totals
    same = [True] * len(flights)
    try:
        for r in range(args.rounds):
            order = ("old", "new") if r % 2 == 0 else ("new", "old")
            total = {k: 0.0 for k in procs}
            for i, (direction, rise, run, count) in enumerate(flights):
                job = [direction, rise, run, count, args.step_mm * 1e-3]
                got = {k: ask(procs[k], job) for k in order}
                for k in procs:
                    cpu[k, i] += got[k]["cpu"]
                    total[k] += got[k]["cpu"]
                same[i] &= got["old"]["stations"] == got["new"]["stations"]
            rounds.append(total["new"] / total["old"])
    finally:
        for proc in procs.values():
            proc.stdin.close()
            proc.wait()
    print(f"{args.rounds} round(s), CPU seconds summed over the rounds, one BLAS thread")
    for i, (direction, rise, run, count) in enumerate(flights):
        a, b = cpu["old", i], cpu["new", i]
        print(f"  {direction} {rise * 1e3:g} x {run * 1e3:g} mm x {count}: old {a:7.2f} s, "
              f"new {b:7.2f} s, new / old {b / a:.3f}; "
              + ("the same stations" if same[i] else "OTHER stations"))
    ta = sum(cpu["old", i] for i in range(len(flights)))
    tb = sum(cpu["new", i] for i in range(len(flights)))
    print(f"all: old {ta:.2f} s, new {tb:.2f} s, new / old {tb / ta:.3f}; the rounds' ratios "
          + ", ".join(f"{v:.3f}" for v in rounds))
    return 0


if __name__ == "__main__":
    if sys.argv[1:] == ["--worker"]:
        worker()
    else:
        sys.exit(main())
