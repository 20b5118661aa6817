"""Suite-wide settings.

The quasi-static sweep is bit-for-bit reproducible only at a fixed BLAS thread count (the last
digits of a solve change with it, and where a branch ends that can change the branch a sweep
lands on). The CLI and every sweep worker run BLAS on one thread (cli.common.one_blas_thread,
design.sweep.limit_blas_threads); so does the suite, so that its results do not depend on the
machine's core count and match the CLI's. Tests of the thread limit itself set their own.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    from xxbot.design.sweep import limit_blas_threads

    with limit_blas_threads():
        yield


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
