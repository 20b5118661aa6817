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
