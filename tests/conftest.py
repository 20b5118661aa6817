"""Suite-wide settings.

The quasi-static sweep is bit-for-bit reproducible only at a fixed BLAS thread count (the last
digits of a solve change with it, and where a branch ends that can change the branch a sweep
lands on). The CLI and every sweep worker run BLAS on one thread (cli.common.one_blas_thread,
design.sweep.limit_blas_threads); so does the suite, so that its results do not depend on the
machine's core count and match the CLI's. Tests of the thread limit itself set their own.

``XXBOT_TEST_ROUNDOFF=1e-15 pytest`` perturbs every quasi-static residual by that relative
amount (each entry times 1 +- it, the signs a function of the point), in the test processes
(not in the workers a parallel sweep starts): the last digits change as they do on another
machine or BLAS build, or after a compiled port of the residual. The tests that fail then
depend on round-off (a branch choice), not on the physics.
"""

from __future__ import annotations

import os
import zlib

import pytest


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    from xxbot.design.sweep import limit_blas_threads

    with limit_blas_threads():
        yield


@pytest.fixture(scope="session", autouse=True)
def _compiled_kernels():
    """Compile the statics' numba kernels (or load them from their on-disk cache) once per
    test process, before its first test: in a fresh clone the compile takes about a minute and
    a half, which no test's timeout, hypothesis deadline or kill-halfway timing should see."""
    from xxbot.description.io import default_robot
    from xxbot.description.terrain import Terrain
    from xxbot.statics.equilibrium import solve_station

    solve_station(default_robot(), Terrain.staircase(0.14, 0.25, 1), 0.6)
    yield


@pytest.fixture(scope="session", autouse=True)
def _roundoff_perturbation():
    eps = float(os.environ.get("XXBOT_TEST_ROUNDOFF", "0") or 0)
    if eps == 0.0:
        yield
        return
    import numpy as np

    from xxbot.statics.equilibrium import StationSolver

    evaluate = StationSolver.evaluate

    def perturbed(self, x, act, s, *args, **kwargs):
        ev = evaluate(self, x, act, s, *args, **kwargs)
        # the same residual at the same point, as round-off is: signs seeded by the point
        seed = zlib.crc32(np.asarray(x, dtype=float).tobytes() + np.float64(s).tobytes())
        ev.F *= 1.0 + eps * np.random.default_rng(seed).choice((-1.0, 1.0), size=ev.F.shape)
        return ev

    StationSolver.evaluate = perturbed
    try:
        yield
    finally:
        StationSolver.evaluate = evaluate


#: The slowest modules, slowest first (the sums of their slowest tests' seconds, measured 23 Dec
#: evening on a 2-core CI-like machine: about 145, 125, 120, 75, 43, 42, then 5-40 each). The
#: suite runs on two workers, a module's tests on one (``--dist loadscope``) in collection
#: order: started last, a long module leaves the other worker idle at the end (10 min 21 s in
#: collection order against a 9 min 22 s mean of the two workers' loads, measured 23 Dec
#: morning), started first it runs beside the short ones.
SLOWEST_FIRST = (
    "test_statics_rear_first.py", "test_statics_output.py", "test_cli_climb.py",
    "test_cli_design.py", "test_statics_periodic.py", "test_statics_climb.py",
    "test_statics_failing_solves.py", "test_statics_descent.py", "test_dynamics_statics.py",
    "test_dynamics_climb.py",
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: order kept
