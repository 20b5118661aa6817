"""Real-time factor of the MuJoCo climb (simulated seconds per wall second, one core) for the
default scenario and for other model/solver settings, with the accuracy each keeps or loses.

Run: ``python benchmarks/bench_dynamics.py [--drive-s 20] [--quick] [--rounds N] [--only A,B]``
(``--rounds``: the settings run N times interleaved, each keeping its fastest round, since
the load of a shared machine drifts between settings; ``--only``: a subset by name).
One core (BLAS threads 1 before numpy, the process pinned to one CPU). Every setting runs the
same scenario: the default robot spawned before the paper's staircase (140 x 250 mm x 4), 1 s of
settling with the motor holding, then ``--drive-s`` seconds at 15 deg/s (the approach on flat
ground and the first riser), through :func:`xxbot.dynamics.simulate.simulate` with its read-outs
at 50 Hz -- the production path of ``xxbot simulate``; the real-time factor is that call's
simulated time over the wall time of its stepping loop (model compilation excluded). A second
number, ``step-only``, times bare ``mj_step`` over the same span (no read-outs; best of
``--repeats`` runs, since a shared machine's other load only ever slows a run down). Both are
also given per CPU second of this process over the same loop (``time.process_time``;
``SimulationResult.cpu_time``): on a shared, oversubscribed machine that is what a core of its
own would give; the goal is judged on wall time.

Accuracy, measured in the same run for each setting:

* on flat ground (driving, before the staircase is touched): mean speed of A over the speed the
  sprocket teeth impose (1 = no slip), mean vertical terrain force over the weight, mean S2
  force and belt tensions, against the **reference** setting (the default at half the time
  step);
* on the staircase: how far A got by the end (X at the last sample) against the reference;
* the parked-on-25-degree slope creep (6 s settle, then 4 s measured) of A.

The **baseline** (same run) is the prototype's setting: 60 links in one nested chain, pyramidal
cone with noslip (10 iterations), 1 ms. Goal: the default setting at >= 10x real time.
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

GOAL_RTF = 10.0
GOAL_NOT_MET = 3

#: name -> SimConfig overrides (the first is the default, "reference" the accuracy reference).
SETTINGS: dict[str, dict] = {
    "default": {},
    "reference (dt 0.5 ms)": {"timestep": 0.0005, "noslip_iterations": 10},
    "baseline: prototype (60 links nested, pyramidal+noslip)": {
        "n_links": 60, "chain_segments": 1, "cone": "pyramidal", "timestep": 0.001,
        "noslip_iterations": 10},
    "previous default (dt 1 ms, noslip 10)": {"timestep": 0.001, "noslip_iterations": 10},
    "dt 1 ms": {"timestep": 0.001},
    "noslip 10 iterations": {"noslip_iterations": 10},
    "dt 2 ms": {"timestep": 0.002},
    "30 links": {"n_links": 30},
    "60 links": {"n_links": 60, "chain_segments": 6},
    "nested chain (1 segment)": {"chain_segments": 1},
    "separate link bodies": {"chain_segments": 42},
    "pyramidal + noslip": {"cone": "pyramidal"},
    "elliptic impratio 10, no noslip": {"impratio": 10.0, "noslip_iterations": 0},
    "noslip 3 iterations": {"noslip_iterations": 3},
    "friction drive (no teeth)": {"sprocket_teeth": False, "sprocket_friction": 1.5},
    "dt 1.5 ms": {"timestep": 0.0015},
    "30 links, dt 2 ms": {"n_links": 30, "timestep": 0.002},
    "sparse Jacobian (MuJoCo's auto at 60 DOFs)": {"jacobian": "sparse"},
    "dt 1.5 ms, refsafe off (closures stay 2 ms)": {"timestep": 0.0015, "refsafe": False},
    "dt 1.25 ms": {"timestep": 0.00125},
    "dt 1.25 ms, refsafe off": {"timestep": 0.00125, "refsafe": False},
    "2 sub-chains": {"chain_segments": 2},
    "3 sub-chains": {"chain_segments": 3},
    "6 sub-chains": {"chain_segments": 6},
    "37 links (8 teeth, rim 89.6 mm)": {"n_links": 37},
    "solver iterations 10": {"iterations": 10},
    "midphase on (MuJoCo's default)": {"midphase": True},
    "islands off": {"island": False},
    "dt 20/17 ms (1.18 ms)": {"timestep": 0.02 / 17},
    "no noslip, elliptic impratio 300": {"noslip_iterations": 0, "impratio": 300.0},
}
QUICK = ("default", "reference (dt 0.5 ms)", "previous default (dt 1 ms, noslip 10)",
         "baseline: prototype (60 links nested, pyramidal+noslip)", "dt 2 ms", "30 links",
         "elliptic impratio 10, no noslip", "noslip 3 iterations", "dt 1.5 ms",
         "sparse Jacobian (MuJoCo's auto at 60 DOFs)",
         "dt 1.5 ms, refsafe off (closures stay 2 ms)", "midphase on (MuJoCo's default)",
         "islands off", "dt 20/17 ms (1.18 ms)", "no noslip, elliptic impratio 300")


def _run(robot, terrain, cfg, drive_s: float, repeats: int = 2) -> dict:
    from dataclasses import replace

    import mujoco

    from xxbot.dynamics.model import build_model
    from xxbot.dynamics.simulate import simulate

    res = simulate(robot, terrain, speed_deg_s=15.0, duration=1.0 + drive_s, config=cfg,
                   settle_time=1.0, frame_dt=0)
    c = res.columns
    info = res.info
    # flat-ground window: driving, before anything off the floor is touched
    t = c["t_s"]
    touched = np.nonzero((t > 1.0) & (c["off_floor_N"] > 1.0))[0]
    t_touch = float(t[touched[0]]) if len(touched) else float(t[-1])
    sel = (t > 2.0) & (t < t_touch - 0.5)
    pitch_r = (info.n_teeth * info.layout.chord / (2 * math.pi) if info.n_teeth
               else robot.wheel("W1").radius + 0.5 * robot.track.thickness)
    v_nom = math.radians(15.0) * pitch_r
    if sel.sum() > 10:
        ts, xs = t[sel], c["x_m"][sel]
        speed = (xs[-1] - xs[0]) / (ts[-1] - ts[0]) / v_nom
    else:
        speed = math.nan
    flat = {k: float(np.mean(c[k][sel])) if sel.any() else math.nan
            for k in ("Fz_total_N", "F_el2_N", "T_up_N", "T_down_N", "pitch_deg")}
    # bare stepping over the same span, of the model simulate steps (no visual outlines)
    xml, _ = build_model(robot, terrain, replace(cfg, visual_outlines=False))
    m = mujoco.MjModel.from_xml_string(xml)
    nsteps = int(round((1.0 + drive_s) / cfg.timestep))
    n_settle = int(round(1.0 / cfg.timestep))
    step_wall = step_cpu = math.inf
    for _ in range(repeats):  # best of: the machine may be shared
        d = mujoco.MjData(m)
        t0, c0 = time.perf_counter(), time.process_time()
        mujoco.mj_step(m, d, nstep=n_settle)
        d.ctrl[0] = math.radians(15.0)
        mujoco.mj_step(m, d, nstep=nsteps - n_settle)
        step_wall = min(step_wall, time.perf_counter() - t0)
        step_cpu = min(step_cpu, time.process_time() - c0)
    return {"rtf": res.real_time_factor, "wall": res.wall_time, "sim": res.sim_time,
            "cpu_rtf": res.sim_time / res.cpu_time,
            "step_cpu_rtf": (nsteps * cfg.timestep) / step_cpu,
            "step_rtf": (nsteps * cfg.timestep) / step_wall,
            "us_per_step": step_wall / nsteps * 1e6, "speed": speed, "flat": flat,
            "x_end": float(c["x_m"][-1]), "outcome": res.outcome,
            "closure": res.residuals["max_closure_error_m"],
            "penetration": res.residuals["max_penetration_m"], "nv": m.nv}


def _creep(robot, cfg) -> float:
    from dataclasses import replace

    from xxbot.description.terrain import Terrain
    from xxbot.dynamics.simulate import simulate

    res = simulate(robot, Terrain.flat(8.0, x_start=-1.0), speed_deg_s=0.0, duration=10.0,
                   settle_time=1.0, frame_dt=0, config=replace(cfg, slope=math.radians(25)))
    c = res.columns
    i0 = int(np.searchsorted(c["t_s"], 6.0))
    return math.hypot(c["x_m"][-1] - c["x_m"][i0], c["z_m"][-1] - c["z_m"][i0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drive-s", type=float, default=20.0, help="driving time [s]")
    ap.add_argument("--quick", action="store_true", help="only the main settings")
    ap.add_argument("--no-creep", action="store_true", help="skip the slope creep runs")
    ap.add_argument("--repeats", type=int, default=2,
                    help="step-only timing: best of this many (shared machines)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="run the selected settings this many times, interleaved, and keep "
                         "each one's fastest round (a shared machine's load drifts)")
    ap.add_argument("--only", default="",
                    help="comma-separated substrings: only the settings whose name contains "
                         "one (the default and the reference always run)")
    args = ap.parse_args(argv)
    pin = pin_one_core()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    from dataclasses import replace

    import mujoco

    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.dynamics.model import SimConfig

    robot = default_robot()
    terrain = Terrain.staircase(0.14, 0.25, 4)
    base_cfg = SimConfig()
    print(f"bench_dynamics: {robot.name} before the staircase 140 x 250 mm x 4; settle 1 s + "
          f"drive {args.drive_s:g} s at 15 deg/s; mujoco {mujoco.__version__}, python "
          f"{platform.python_version()}, {platform.machine()}, {pin}, "
          f"{os.cpu_count()} CPUs, load average {load:.1f} at start")
    print(machine_line())
    print(f"default settings: {base_cfg.n_links} links in {base_cfg.chain_segments} nested "
          f"sub-chains, dt {base_cfg.timestep * 1e3:g} ms, {base_cfg.solver}/"
          f"{base_cfg.integrator}, cone {base_cfg.cone}, impratio {base_cfg.impratio:g}, "
          f"noslip {base_cfg.noslip_iterations}, {base_cfg.jacobian} Jacobian, refsafe "
          f"{base_cfg.refsafe}, islands {base_cfg.island}, midphase {base_cfg.midphase}, "
          f"sprocket teeth {base_cfg.sprocket_teeth}")
    names = [n for n in SETTINGS if not args.quick or n in QUICK]
    if args.only:
        keys = [k.strip() for k in args.only.split(",") if k.strip()]
        names = [n for n in names if n in ("default", "reference (dt 0.5 ms)")
                 or any(k in n for k in keys)]
    rows: dict[str, dict] = {}
    for rnd in range(max(1, args.rounds)):
        for name in names:
            cfg = replace(base_cfg, **SETTINGS[name])
            r = _run(robot, terrain, cfg, args.drive_s, args.repeats)
            if name in rows:  # a later round: keep the fastest timings, the first accuracy
                best = rows[name]
                best["rounds"].append(r["rtf"])
                best["cpu_rounds"].append(r["cpu_rtf"])
                for k in ("rtf", "cpu_rtf", "step_rtf", "step_cpu_rtf"):
                    best[k] = max(best[k], r[k])
                best["us_per_step"] = min(best["us_per_step"], r["us_per_step"])
                best["wall"] = min(best["wall"], r["wall"])
            else:
                r["creep"] = math.nan if args.no_creep else _creep(robot, cfg)
                r["rounds"], r["cpu_rounds"] = [r["rtf"]], [r["cpu_rtf"]]
                rows[name] = r
            r = rows[name]
            print(f"  {name:58s} rtf {r['rtf']:6.2f} x wall, {r['cpu_rtf']:6.2f} x CPU  "
                  f"(step-only {r['step_rtf']:6.2f} x wall, {r['step_cpu_rtf']:6.2f} x CPU, "
                  f"{r['us_per_step']:5.0f} us/step, nv {r['nv']}) sim {r['sim']:.1f} s in "
                  f"{r['wall']:.1f} s" + (f"  [best of {rnd + 1} rounds]" if rnd else ""),
                  flush=True)
    ref = rows.get("reference (dt 0.5 ms)")
    print("\naccuracy (flat ground while driving; staircase progress; 25 deg slope creep):")
    print(f"  {'setting':58s} {'v/v_teeth':>9s} {'Fz/W':>6s} {'F_el2':>6s} {'T_up':>6s} "
          f"{'T_down':>6s} {'pitch':>6s} {'x_end':>6s} {'dx_ref':>7s} {'creep':>7s} outcome")
    for name, r in rows.items():
        f = r["flat"]
        dx = (r["x_end"] - ref["x_end"]) * 1e3 if ref else math.nan
        print(f"  {name:58s} {r['speed']:9.3f} {f['Fz_total_N'] / robot.weight:6.3f} "
              f"{f['F_el2_N']:6.0f} {f['T_up_N']:6.0f} {f['T_down_N']:6.0f} "
              f"{f['pitch_deg']:6.2f} {r['x_end']:6.3f} {dx:5.0f}mm "
              f"{r['creep'] * 1e3:5.1f}mm {r['outcome']}")
    d = rows["default"]
    b = rows.get("baseline: prototype (60 links nested, pyramidal+noslip)")
    if b:
        print(f"\nratio default / baseline : {d['rtf'] / b['rtf']:.2f} x "
              f"(default {d['rtf']:.2f} x real time, baseline {b['rtf']:.2f} x)")
    print("\nreal-time factor of each round (production path, wall / CPU):")
    for name, r in rows.items():
        print(f"  {name:58s} " + "  ".join(f"{w:5.2f}/{c:5.2f}" for w, c in
                                           zip(r["rounds"], r["cpu_rounds"], strict=True))
              + f"   median {float(np.median(r['rounds'])):.2f} / "
                f"{float(np.median(r['cpu_rounds'])):.2f}")
    met = d["rtf"] >= GOAL_RTF
    med = float(np.median(d["rounds"]))
    print(f"goal: default >= {GOAL_RTF:g} x real time: {'met' if met else 'NOT met'} "
          f"({d['rtf']:.2f} x wall; {d['cpu_rtf']:.2f} x per CPU second of this process, what "
          f"an idle core would give if the machine is shared); median of {len(d['rounds'])} "
          f"rounds {med:.2f} x wall ({'met' if med >= GOAL_RTF else 'NOT met'} in the median)")
    return 0 if met else GOAL_NOT_MET


if __name__ == "__main__":
    sys.exit(main())
