"""Probe: what a compiled residual kernel would give (not a goal benchmark; run.py skips it).

The quasi-static residual (``StationSolver.evaluate``) costs about 1.5 ms on the 23 Dec machine,
spread over some 400 small-array numpy calls (docs/climb.md, "Speed (measured)"). The lever
for the speed goals of issues 3 and 5 is compiling it. This probe measures, on one kernel, the
three numbers that decide such a port: the speed-up of a compiled kernel over the numpy one
(measured in the same run), its compile time (paid once per process without a cache: the CLI,
every sweep worker, every test worker) and whether its results are bit-identical (the sweep's
branch choices move with the last digits: docs/climb.md, "Status of the default ascent").
Measured 23 Dec: about 17-19x, 3-7 s of compile, and not bit-identical: last-digit differences
at a few Hessian entries, from the small matrix products ``P dJ`` and ``dJ^T (P dJ)``, which
numpy's matmul (OpenBLAS) rounds otherwise than a plain multiply and add (checked on random
2 x 2 by 2 x 9 products: they differ by up to 9e-16). docs/climb.md, "Speed (measured)".

The kernel is the spring lengths, gradients and Hessians of eq. 10's spring energy
(``StaticsModel.springs``), written out loop by loop in the numpy version's operation order.

Usage: ``python benchmarks/probe_compiled_kernel.py`` (needs ``numba``, which is not a
dependency: ``pip install numba`` in a scratch environment). Exit 0 after printing, 2 when
numba is missing.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _kernel(nb):
    @nb.njit(cache=False)
    def springs_kernel(pos, jac, ends, end_bodies, end_sign, body_ref, lever, body_dof):
        n_dof = jac.shape[2]
        L = np.empty(4)
        gL = np.zeros((4, n_dof))
        H = np.zeros((4, n_dof, n_dof))
        for s in range(4):
            b, a = ends[s], ends[4 + s]
            vx, vy = pos[b, 0] - pos[a, 0], pos[b, 1] - pos[a, 1]
            length = math.sqrt(vx * vx + vy * vy)
            ux, uy = vx / length, vy / length
            L[s] = length
            dJ = jac[b] - jac[a]
            for k in range(n_dof):
                gL[s, k] = ux * dJ[0, k] + uy * dJ[1, k]
            p00 = (1.0 - ux * ux) / length
            p01 = (0.0 - ux * uy) / length
            p11 = (1.0 - uy * uy) / length
            for j in range(n_dof):
                a0 = p00 * dJ[0, j] + p01 * dJ[1, j]
                a1 = p01 * dJ[0, j] + p11 * dJ[1, j]
                for i in range(n_dof):
                    H[s, i, j] = dJ[0, i] * a0 + dJ[1, i] * a1
            # the geometric terms of the pull at end b and end a, on each body's own angle,
            # then on theta1 (the numpy version's order of the additions)
            for e in range(2):
                row = s + 4 * e
                fx, fy = ux * end_sign[row], uy * end_sign[row]
                bd, p = end_bodies[row], pos[ends[row]]
                d = body_dof[bd]
                H[s, d, d] += -(fx * (p[0] - body_ref[bd, 0]) + fy * (p[1] - body_ref[bd, 1]))
            for e in range(2):
                row = s + 4 * e
                fx, fy = ux * end_sign[row], uy * end_sign[row]
                bd = end_bodies[row]
                H[s, 2, 2] += -(fx * lever[bd, 0]) + -(fy * lever[bd, 1])
        return L, gL, H

    return springs_kernel


def main() -> int:
    try:
        t0 = time.perf_counter()
        import numba as nb
    except ImportError:
        print("numba is not installed (it is not a dependency): pip install numba")
        return 2
    t_import = time.perf_counter() - t0
    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.statics.equilibrium import StationSolver
    from xxbot.statics.model import N_DOF

    solver = StationSolver(default_robot(), Terrain.staircase(0.14, 0.25, 1))
    m = solver.model
    kernel = _kernel(nb)
    rng = np.random.default_rng(0)
    frames = [m.frame(solver.initial_guess(s)[:N_DOF] + np.r_[0.0, 0.0, rng.normal(0, 0.02, 7)])
              for s in np.linspace(0.4, 1.2, 20)]

    def args(fr):
        return (fr.pos, fr.jac, m._spring_ends, m._spring_end_bodies,
                np.ascontiguousarray(m._end_sign[:, 0]), fr.body_ref, fr.lever, m.body_dof)

    t0 = time.perf_counter()
    kernel(*args(frames[0]))
    t_compile = time.perf_counter() - t0
    identical, worst = 0, 0.0
    for fr in frames:
        fr.cache.clear()
        ref = m.springs(fr, True)
        got = kernel(*args(fr))
        identical += all(bool((a == b).all()) for a, b in zip(got, ref, strict=True))
        worst = max(worst, *(float(np.abs(a - b).max()) for a, b in zip(got, ref, strict=True)))
    n = 3000
    fr = frames[0]
    t0 = time.perf_counter()
    for _ in range(n):
        fr.cache.clear()
        m.springs(fr, True)
    t_numpy = (time.perf_counter() - t0) / n
    a = args(fr)
    t0 = time.perf_counter()
    for _ in range(n):
        kernel(*a)
    t_numba = (time.perf_counter() - t0) / n
    print(f"numpy {np.__version__}, numba {nb.__version__}; default robot, 20 frames "
          f"(x_A 0.4-1.2 m, the seven angles perturbed by 0.02 rad), BLAS threads 1")
    print(f"numba import {t_import:.2f} s; compile of the kernel {t_compile:.2f} s")
    print(f"springs, numpy (StaticsModel.springs): {t_numpy * 1e6:.1f} us a call ({n} calls)")
    print(f"springs, compiled                    : {t_numba * 1e6:.2f} us a call ({n} calls)")
    print(f"ratio numpy / compiled               : {t_numpy / t_numba:.1f} x")
    print(f"bit-identical at {identical} of {len(frames)} frames "
          f"(largest difference {worst:.3g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
