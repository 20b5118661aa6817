"""The sweep engine runs every evaluation with BLAS limited to one thread: in the local pool's
worker processes, in Dask workers, and on the serial path in the caller's process (whose own
setting is restored when the sweep returns).

The sweeps run in a fresh interpreter with ``OPENBLAS_NUM_THREADS=2``, so that every process
starts with two BLAS threads (OpenBLAS caps that at the core count: on one core there is
nothing to limit) and the limit has something to change; the evaluation below reports the BLAS
threads it runs with.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


def blas_threads(task, context):
    """Sweep evaluation: the largest BLAS thread count of the process it runs in."""
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return {"threads": max(i["num_threads"] for i in threadpool_info()
                           if i["user_api"] == "blas"), "pid": os.getpid()}


SCRIPT = r"""
import json, sys
from threadpoolctl import threadpool_info
from xxbot.design.sweep import run_sweep

def threads():
    return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

import numpy, scipy.linalg
EVAL = "test_design_sweep_blas:blas_threads"
tasks = [{"k": k} for k in range(4)]
out = {"before": threads()}
pool = run_sweep(EVAL, tasks, {"x": 1}, jobs=2, progress=False)
out["pool"] = [r["threads"] for r in pool.rows]
out["pool_backend"] = pool.backend
serial = run_sweep(EVAL, tasks, {"x": 1}, jobs=1, progress=False)
out["serial"] = [r["threads"] for r in serial.rows]
out["after"] = threads()
if sys.argv[1] == "dask":
    import distributed
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        res = run_sweep(EVAL, tasks, {"x": 1}, scheduler=cluster.scheduler_address, progress=False)
    out["dask"] = [r["threads"] for r in res.rows]
    out["dask_backend"] = res.backend
print("RESULT " + json.dumps(out))
"""


@pytest.mark.timeout(180)
def test_sweep_workers_run_blas_on_one_thread():
    dask = "dask" if _has_distributed() else "no-dask"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "2",
           "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.run([sys.executable, "-c", SCRIPT, dask], env=env, capture_output=True,
                          text=True, timeout=170)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(s for s in proc.stdout.splitlines() if s.startswith("RESULT "))
    out = json.loads(line[len("RESULT "):])
    # the interpreter's own setting (2, or the core count where it is 1: OpenBLAS caps it)
    assert out["before"] >= 1
    assert out["pool_backend"] == "processes[2]" and out["pool"] == [1, 1, 1, 1]
    assert out["serial"] == [1, 1, 1, 1]
    assert out["after"] == out["before"]  # the serial sweep gave the caller its setting back
    if dask == "dask":
        assert out["dask_backend"] == "dask" and out["dask"] == [1, 1, 1, 1]


def _has_distributed() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def test_limit_blas_threads_is_undone_by_its_context():
    from threadpoolctl import threadpool_info, threadpool_limits

    from xxbot.design.sweep import limit_blas_threads

    def threads():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info()
                if i["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):
        before = threads()
        with limit_blas_threads():
            inside = threads()
        assert threads() == before
    assert inside and set(inside.values()) == {1}
    assert len(inside) >= 2  # numpy's and scipy's BLAS both loaded and limited
