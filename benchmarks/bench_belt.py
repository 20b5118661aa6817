"""Time the belt length + gradient: plain-Python ``math`` loops vs numpy vectorisation.

Run: ``python benchmarks/bench_belt.py``. Prints microseconds per call for n = 4, 8, 10, 12, 16
circles on a convex loop (every circle touched, the common case of the statics), then for the
default robot (belt, lifted wheels, the whole ``track_path``).

* ``belt_path``: the package function (math core + validation + numpy result arrays).
* ``math core``: the package's plain-Python core only (spans, wraps, touched set).
* ``numpy core``: the same equations (A13-A19, gradient) vectorised with numpy, for comparison
  (no touch/lift iteration: it would only add cost).
"""

from __future__ import annotations

import math
import timeit

import numpy as np

from _pinning import machine_line
from xxbot.geometry.belt import _solve, belt_path


def numpy_length_gradient(c: np.ndarray, r: np.ndarray, s: np.ndarray):
    """Vectorised A13-A19 and the envelope gradient (all circles assumed touched)."""
    rho = s * r
    d = np.roll(c, -1, axis=0) - c
    d2 = np.einsum("ij,ij->i", d, d)
    rho_n = np.roll(rho, -1)
    dp = rho_n - rho
    ell = np.sqrt(d2 - dp * dp)
    u = (ell[:, None] * d + dp[:, None] * np.stack([-d[:, 1], d[:, 0]], axis=1)) / d2[:, None]
    g_from = np.arctan2(ell, r - s * rho_n)
    g_to = np.arctan2(ell, np.roll(r, -1) - np.roll(s, -1) * rho)
    f = d
    p = -np.roll(d, 1, axis=0)
    a = np.arctan2(s * (f[:, 0] * p[:, 1] - f[:, 1] * p[:, 0]), np.einsum("ij,ij->i", f, p))
    a = np.where(a <= 0, a + 2 * math.pi, a)
    wrap = a - np.roll(g_to, 1) - g_from
    length = ell.sum() + (r * wrap).sum()
    grad_c = np.roll(u, 1, axis=0) - u
    return length, grad_c, wrap


def loop(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ang = -np.linspace(0.0, 2 * math.pi, n, endpoint=False)  # clockwise
    c = np.stack([0.6 * np.cos(ang), 0.2 * np.sin(ang)], axis=1)
    r = np.full(n, 0.03)
    return c, r, np.ones(n)


def main() -> None:
    reps = 5000
    print(machine_line())
    print(f"{'n':>3} {'belt_path':>12} {'math core':>12} {'numpy core':>12}   (us per call)")
    for n in (4, 8, 10, 12, 16):
        c, r, s = loop(n)
        L_np, g_np, _ = numpy_length_gradient(c, r, s)
        path = belt_path(c, r, s)
        assert abs(L_np - path.length) < 1e-12 and np.allclose(g_np, path.grad_centers)
        X, Z, R, S = c[:, 0].tolist(), c[:, 1].tolist(), r.tolist(), s.tolist()
        t_full = min(timeit.repeat(lambda c=c, r=r, s=s: belt_path(c, r, s), number=reps,
                                   repeat=3)) / reps
        t_core = min(timeit.repeat(lambda X=X, Z=Z, R=R, S=S: _solve(X, Z, R, S), number=reps,
                                   repeat=3)) / reps
        t_np = min(timeit.repeat(lambda c=c, r=r, s=s: numpy_length_gradient(c, r, s),
                                 number=reps, repeat=3)) / reps
        print(f"{n:>3} {t_full * 1e6:12.1f} {t_core * 1e6:12.1f} {t_np * 1e6:12.1f}")

    # the default robot: belt alone, with lifted wheels, and the whole track path
    from xxbot.description.io import default_robot
    from xxbot.kinematics.forward import Kinematics
    from xxbot.kinematics.track import track_path

    robot = default_robot()
    kin = Kinematics(robot)
    q = robot.design_dofs
    c, r = kin.wheel_centers(q), kin.wheel_radii
    lifted = c.copy()
    lifted[[4, 6], 1] += 0.02  # W5 and W7 lifted off the lower run
    assert belt_path(lifted, r).touched.sum() == 6
    pj = kin.points_and_jacobian(q)
    base = track_path(kin, q)
    s = base.spans[4]  # W5-W6
    edge = [np.add(s.start, s.end) / 2 + [0.0, 0.01]]
    slots = track_path(kin, q, edges=edge).edge_slots
    cases = {
        "belt_path, 8 wheels (design)": lambda: belt_path(c, r),
        "belt_path, 8 wheels, 2 lifted": lambda: belt_path(lifted, r),
        "kin.points_and_jacobian": lambda: kin.points_and_jacobian(q),
        "track_path": lambda: track_path(kin, q),
        "track_path, points given": lambda: track_path(kin, q, points=pj),
        "track_path, 1 edge": lambda: track_path(kin, q, edges=edge),
        "track_path, 1 edge, points+slots": lambda: track_path(kin, q, edges=edge, points=pj,
                                                               slots=slots),
    }
    reps = max(1, reps // 4)
    for name, f in cases.items():
        t = min(timeit.repeat(f, number=reps, repeat=3)) / reps
        print(f"{name:36s} {t * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
