"""Sweep execution: map one evaluation over a grid of tasks, on all local cores or on Dask.

A *task* is a small JSON-serialisable mapping (``{"rise_mm": 140.0, "run_mm": 250.0}``); the
*evaluation* is a module-level function ``evaluate(task, context) -> dict`` named by its import
path ``"package.module:function"`` (so it can be shipped to worker processes and Dask workers);
the *context* is a JSON-serialisable mapping shared by every task (the robot file dictionary and
the solver settings) sent once per worker.

Durability
----------
Every finished task is appended, as one JSON line, to a *store* file and forced to disk
(``flush`` + ``os.fsync``) before the next result is taken. The line carries a key: the SHA-256
of the evaluation's path, the task, the context and the code (:func:`code_fingerprint`: every
source file of the package and the evaluation's module), so a changed robot, setting or program
never reuses old rows. When the same sweep is started again it reads the store, keeps the rows
whose keys it needs, and computes only the rest: an interrupted sweep resumes where it stopped.
A line cut short by a kill is detected (no trailing newline / not valid JSON) and dropped. The
final CSV (and every other file written through :func:`atomic_write`) is written to a temporary
file in the same folder, fsynced and renamed over the target, so no result file is ever
half-written.

Rows always pass through the same JSON round trip, fresh or resumed, so a resumed sweep writes a
CSV identical byte for byte to an uninterrupted one. An evaluation whose rows change meaning
sets a ``row_version`` attribute (any JSON value); it is part of the key, so rows stored by an
earlier version are computed again.

BLAS threads
------------
The statics' results are bit-identical only at a fixed BLAS thread count, so every evaluation
runs with the BLAS thread pools (numpy's and scipy's OpenBLAS) limited to :data:`BLAS_THREADS`
(one) by :func:`limit_blas_threads` (threadpoolctl): in each local worker process for its whole
life (set when it starts), in a Dask worker process from its first task on (left so: the worker's
threads share the pools, and a limit undone by one task would apply to another's), and on the
serial path (``jobs=1``) in the caller's process for the sweep's duration only (the caller's
settings are restored when :func:`run_sweep` returns). A row is then the same whatever the
machine's core count, on any backend. The matrices are 9 to 40 wide, too small for threads to pay.
"""

from __future__ import annotations

import csv
import fcntl
import functools
import hashlib
import importlib
import io
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from xxbot.errors import InputError, SweepInterrupted
from xxbot.files import atomic_write

Evaluation = Callable[[Mapping[str, Any], Mapping[str, Any]], dict[str, Any]]

#: Column holding the engine's status of each row ("ok" or "error").
STATUS = "status"

#: BLAS threads of an evaluation (module docstring, "BLAS threads").
BLAS_THREADS = 1


# ------------------------------------------------------------------------------------- helpers
def _json_default(obj: Any) -> Any:
    # numpy scalars and arrays, without importing numpy here.
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "shape", None) == ():
        return obj.item()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def canonical_json(obj: Any) -> str:
    """Compact JSON with sorted keys (the form that is hashed and stored)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default)


def fingerprint(obj: Any) -> str:
    """SHA-256 hex digest of :func:`canonical_json` of ``obj``."""
    return hashlib.sha256(canonical_json(obj).encode()).hexdigest()


def task_key(evaluation: str, task: Mapping[str, Any], context_fp: str,
             version: Any = None, code: str | None = None) -> str:
    """Key of one task's row in the store: hash of the evaluation path, the task, the context,
    the evaluation's ``row_version`` and the :func:`code_fingerprint` (each of the last two
    left out when None)."""
    key = {"evaluation": evaluation, "task": task, "context": context_fp}
    if version is not None:
        key["row_version"] = version
    if code is not None:
        key["code"] = code
    return fingerprint(key)


@functools.cache
def _source_digest(files: tuple[tuple[str, str], ...]) -> str:
    """SHA-256 of ``(name, path)`` files: each name and the bytes of its file."""
    h = hashlib.sha256()
    for name, path in files:
        h.update(name.encode() + b"\0")
        h.update(Path(path).read_bytes() + b"\0")
    return h.hexdigest()


def code_fingerprint(evaluation: str) -> str:
    """SHA-256 of the code that computes the rows: every ``.py`` file of the installed
    ``xxbot`` package (by its name inside the package, so not by where it is installed) and
    the evaluation's own module file when it lies outside the package (by its base name).

    Part of every row's key (:func:`task_key`): a sweep resumed after the code changed (an
    upgrade, or an edit of a working tree) computes its rows again instead of mixing rows of
    two versions in one CSV (a change of a landing rule may change a climb's rows without its
    evaluation's ``row_version`` changing). The files are read once per process."""
    import xxbot

    root = Path(xxbot.__file__).resolve().parent
    files = [(str(p.relative_to(root)), str(p)) for p in sorted(root.rglob("*.py"))]
    mod = sys.modules.get(evaluation.partition(":")[0])
    own = getattr(mod, "__file__", None)
    if own is not None and not Path(own).resolve().is_relative_to(root):
        files.append((Path(own).name, str(Path(own).resolve())))
    return _source_digest(tuple(files))


def limit_blas_threads(limits: int = BLAS_THREADS) -> Any:
    """Limit the BLAS thread pools of this process to ``limits`` threads (threadpoolctl).

    numpy's and scipy's BLAS libraries are loaded first (threadpoolctl acts on the libraries
    loaded when it is called). The limit holds until undone: the returned
    ``threadpoolctl.threadpool_limits`` object is also a context manager that restores the
    previous settings on exit (``with limit_blas_threads(): ...``), or call its
    ``restore_original_limits()``.

    Parameters
    ----------
    limits
        Threads per BLAS pool.

    Returns
    -------
    threadpoolctl.threadpool_limits
    """
    import numpy  # noqa: F401 - loads numpy's BLAS
    import scipy.linalg  # noqa: F401 - loads scipy's BLAS
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=int(limits), user_api="blas")


def resolve(path: str) -> Evaluation:
    """Import ``"package.module:function"``."""
    module, sep, attr = path.partition(":")
    if not sep or not module or not attr:
        raise InputError("evaluation", f"expected 'module:function', got {path!r}")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise InputError("evaluation", f"cannot import {path!r}: {exc}") from None


def _csv_cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                          ("inf" if value > 0 else "-inf"))
    if isinstance(value, dict | list):
        return canonical_json(value)
    return str(value)


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]],
              columns: Sequence[str] | None = None) -> Path:
    """Write ``rows`` atomically as CSV; floats with ``repr`` (exact round trip).

    The columns are ``columns`` followed by every other key in order of first appearance.
    """
    cols: list[str] = list(columns or [])
    for row in rows:
        for k in row:
            if k not in cols:
                cols.append(k)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in rows:
        w.writerow([_csv_cell(row.get(c)) for c in cols])
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())
    return Path(path)


# --------------------------------------------------------------------------------- the store
class ResultStore:
    """Append-only JSON-lines store of finished tasks, keyed by :func:`task_key`.

    Each :meth:`append` is flushed and fsynced before it returns. An exclusive ``flock`` is held
    while the store is open, so two sweeps cannot write the same store at once.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = open(self.path, "a+b")  # noqa: SIM115 - closed in close()
        try:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._fh.close()
            raise InputError("out", f"another sweep is writing {self.path}") from None
        self.rows: dict[str, dict[str, Any]] = {}
        self.dropped = 0
        self._load()

    def _load(self) -> None:
        self._fh.seek(0)
        data = self._fh.read()
        good_end = data.rfind(b"\n") + 1
        if good_end < len(data):
            # A kill in the middle of a write: drop the cut line so the next append starts clean.
            self.dropped += 1
            self._fh.truncate(good_end)
            self._fh.flush()
            os.fsync(self._fh.fileno())
        for line in data[:good_end].splitlines():
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
                self.rows[rec["key"]] = rec
            except (ValueError, KeyError, TypeError):
                self.dropped += 1

    def append(self, key: str, task: Mapping[str, Any], row: Mapping[str, Any],
               elapsed_s: float) -> dict[str, Any]:
        """Store one finished task durably; returns the record as it will be read back."""
        line = canonical_json({"key": key, "task": task, "row": row,
                               "elapsed_s": round(elapsed_s, 6)})
        self._fh.seek(0, os.SEEK_END)
        self._fh.write(line.encode() + b"\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        rec = json.loads(line)
        self.rows[key] = rec
        return rec

    def close(self) -> None:
        if not self._fh.closed:
            fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            self._fh.close()

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------------------- workers
_CONTEXT_CACHE: dict[str, Any] = {}


def _run_task(evaluation: str, task: Mapping[str, Any], context: Mapping[str, Any],
              index: int) -> tuple[int, dict[str, Any], float]:
    """Run one task (in a worker). Exceptions become an ``error`` row, never a lost worker."""
    t0 = time.perf_counter()
    try:
        fn = resolve(evaluation)
        row = dict(fn(task, context))
        row.setdefault(STATUS, "ok")
    except Exception as exc:  # noqa: BLE001 - reported in the row and the sweep's message
        row = {STATUS: "error", "error": f"{type(exc).__name__}: {exc}"}
    return index, row, time.perf_counter() - t0


_WORKER_CONTEXT: dict[str, Any] = {}


def _init_worker(context: Mapping[str, Any]) -> None:
    """Initialiser of a local worker process: the context, and BLAS limited for its life."""
    limit_blas_threads()
    _WORKER_CONTEXT.clear()
    _WORKER_CONTEXT.update({"context": context})


def _run_task_dask(evaluation: str, task: Mapping[str, Any], context: Mapping[str, Any],
                   index: int) -> tuple[int, dict[str, Any], float]:
    """:func:`_run_task` in a Dask worker, BLAS limited in its process from then on."""
    limit_blas_threads()
    return _run_task(evaluation, task, context, index)


def _run_task_local(evaluation: str, task: Mapping[str, Any],
                    index: int) -> tuple[int, dict[str, Any], float]:
    return _run_task(evaluation, task, _WORKER_CONTEXT["context"], index)


def default_jobs() -> int:
    """Number of local cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


# ----------------------------------------------------------------------------------- result
@dataclass
class SweepResult:
    """Outcome of :func:`run_sweep`.

    Attributes
    ----------
    success
        True when every task produced an ``ok`` row.
    message
        One line: counts, and the first error if any.
    tasks, rows
        The tasks and their rows, in task order (each row holds its task's columns first).
    n_computed, n_resumed, n_errors
        Rows computed in this run, taken from the store, and rows with ``status == "error"``.
    wall_time_s
        Wall time of this run [s].
    csv_path, store_path
        Where the CSV and the store were written (``None`` when not asked).
    """

    success: bool
    message: str
    tasks: list[dict[str, Any]]
    rows: list[dict[str, Any]]
    n_computed: int
    n_resumed: int
    n_errors: int
    wall_time_s: float
    backend: str
    csv_path: Path | None = None
    store_path: Path | None = None
    elapsed_s: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """Summary and rows as plain data."""
        return {"success": self.success, "message": self.message, "backend": self.backend,
                "n_tasks": len(self.tasks), "n_computed": self.n_computed,
                "n_resumed": self.n_resumed, "n_errors": self.n_errors,
                "wall_time_s": self.wall_time_s, "rows": self.rows}

    def column(self, name: str) -> list[Any]:
        """One column of :attr:`rows` (``None`` where a row lacks it)."""
        return [r.get(name) for r in self.rows]

    def to_dataframe(self) -> Any:
        """The rows as a pandas DataFrame (pandas is a dependency)."""
        import pandas as pd

        return pd.DataFrame(self.rows)


# ---------------------------------------------------------------------------------- engine
def run_sweep(
    evaluation: str,
    tasks: Sequence[Mapping[str, Any]],
    context: Mapping[str, Any] | None = None,
    *,
    store: str | Path | None = None,
    csv_path: str | Path | None = None,
    jobs: int | None = None,
    scheduler: str | Any | None = None,
    progress: bool = True,
    description: str = "sweep",
    columns: Sequence[str] | None = None,
    max_new: int | None = None,
) -> SweepResult:
    """Evaluate ``evaluation`` on every task; resumable, parallel, atomic output.

    Parameters
    ----------
    evaluation
        ``"module:function"`` of ``f(task, context) -> dict`` (must not depend on the order in
        which tasks run: the result of a task is a function of the task and the context).
    tasks
        JSON-serialisable mappings; duplicates are evaluated once.
    context
        JSON-serialisable mapping shared by all tasks (part of each row's key).
    store
        JSON-lines store of finished rows (resume); ``None``: in memory only.
    csv_path
        Where to write the CSV of all rows (atomically), in task order.
    jobs
        Local worker processes; ``None``: every core this process may use; ``1``: in this
        process, no pool.
    scheduler
        Address of a running Dask distributed scheduler (``"tcp://host:8786"``) or a
        ``distributed.Client``; overrides ``jobs``.
    progress
        Show a tqdm progress bar on stderr.
    max_new
        Stop (as an interruption would) after this many newly computed rows; for tests and
        for splitting a long sweep into sessions. The CSV is then not written.

    Returns
    -------
    SweepResult
    """
    context = dict(context or {})
    tasks = [json.loads(canonical_json(dict(t))) for t in tasks]
    if not tasks:
        raise InputError("tasks", "the sweep has no tasks")
    if jobs is not None and int(jobs) < 1:
        raise InputError("jobs", f"must be >= 1, got {jobs}")
    if scheduler is not None:
        _check_scheduler_address(scheduler)
    fn = resolve(evaluation)  # fail early, in this process, on a bad path
    version = getattr(fn, "row_version", None)
    t0 = time.perf_counter()
    ctx_fp = fingerprint(context)
    code = code_fingerprint(evaluation)
    keys = [task_key(evaluation, t, ctx_fp, version, code) for t in tasks]
    n_unique = len(set(keys))  # a task given twice is computed once

    store_obj = ResultStore(store) if store is not None else None
    done: dict[str, dict[str, Any]] = {}
    bar = None
    try:
        if store_obj is not None:
            done = {k: store_obj.rows[k] for k in keys if k in store_obj.rows}
        n_resumed = len(done)
        todo: list[int] = []
        seen: set[str] = set(done)
        for i, k in enumerate(keys):
            if k not in seen:
                seen.add(k)
                todo.append(i)
        if max_new is not None:
            todo = todo[: max(0, int(max_new))]

        bar = _progress_bar(n_unique, n_resumed, description, progress)

        def accept(i: int, row: dict[str, Any], dt: float) -> None:
            row = json.loads(canonical_json(row))
            if store_obj is not None and row.get(STATUS) == "ok":
                rec = store_obj.append(keys[i], tasks[i], row, dt)
            else:
                rec = {"key": keys[i], "task": tasks[i], "row": row, "elapsed_s": dt}
            done[keys[i]] = rec
            bar.update(1)

        if scheduler is not None:
            backend = "dask"
            _run_dask(evaluation, tasks, context, todo, scheduler, accept)
        else:
            n = default_jobs() if jobs is None else int(jobs)
            n = max(1, min(n, len(todo))) if todo else 1
            backend = "serial" if n == 1 else f"processes[{n}]"
            if n == 1:
                with limit_blas_threads():  # the caller's settings back on return
                    for i in todo:
                        accept(*_run_task(evaluation, tasks[i], context, i))
            else:
                _run_pool(evaluation, tasks, context, todo, n, accept)
    except KeyboardInterrupt as exc:
        if isinstance(exc, SweepInterrupted):  # an inner sweep's (an optimiser's batch)
            raise
        raise SweepInterrupted(len(done), n_unique,
                               None if store is None else str(store)) from None
    finally:
        if bar is not None:  # before an error is reported, not at exit
            bar.close()
        if store_obj is not None:
            store_obj.close()

    rows: list[dict[str, Any]] = []
    elapsed: list[float] = []
    missing = 0
    for t, k in zip(tasks, keys, strict=True):
        rec = done.get(k)
        if rec is None:
            missing += 1
            continue
        rows.append({**t, **rec["row"]})
        elapsed.append(float(rec.get("elapsed_s", 0.0)))
    errors = [r for r in rows if r.get(STATUS) != "ok"]
    n_new = len(done) - n_resumed
    wrote = None
    if missing == 0 and csv_path is not None:
        wrote = write_csv(csv_path, rows, columns=[*tasks[0].keys(), *(columns or [])])
    msg = (f"{len(rows)}/{len(tasks)} tasks ({n_new} computed, {n_resumed} resumed"
           f"{', ' + str(len(errors)) + ' errors' if errors else ''}) on {backend}")
    if missing:
        msg += f"; stopped with {missing} tasks left (run again to resume)"
    if errors:
        msg += f"; first error: {errors[0].get('error')}"
    return SweepResult(success=not errors and not missing, message=msg, tasks=tasks, rows=rows,
                       n_computed=n_new, n_resumed=n_resumed, n_errors=len(errors),
                       wall_time_s=time.perf_counter() - t0, backend=backend, csv_path=wrote,
                       store_path=Path(store) if store is not None else None, elapsed_s=elapsed)


def _progress_bar(total: int, initial: int, description: str, enabled: bool) -> Any:
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=description, unit="task",
                disable=not enabled, file=sys.stderr, dynamic_ncols=True)


def _run_pool(evaluation: str, tasks: list[dict[str, Any]], context: dict[str, Any],
              todo: list[int], n: int,
              accept: Callable[[int, dict[str, Any], float], None]) -> None:
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # forkserver: workers start from a clean, single-threaded server process (a plain fork of a
    # process running threads, e.g. tqdm's monitor, can deadlock).
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    with ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context(method),
                             initializer=_init_worker, initargs=(context,)) as pool:
        pending = {pool.submit(_run_task_local, evaluation, tasks[i], i) for i in todo}
        try:
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    accept(*fut.result())
        except BaseException:
            for fut in pending:
                fut.cancel()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _check_scheduler_address(scheduler: Any) -> None:
    """Raise :class:`~xxbot.errors.InputError` where ``scheduler`` (an address, or a
    ``distributed.Client``) is not an address a Dask client can connect to (checked before
    anything starts: a client made from a malformed address raises from its background
    thread and leaves the process hanging)."""
    from distributed import Client
    from distributed.comm import resolve_address

    if isinstance(scheduler, Client):
        return
    if not isinstance(scheduler, str):
        raise InputError("scheduler", "expected an address such as tcp://host:8786 or a "
                         f"distributed.Client, got {type(scheduler).__name__}")
    try:
        resolve_address(scheduler)
    except ValueError as exc:
        raise InputError("scheduler", f"not a scheduler address ({exc}); expected "
                         f"tcp://HOST:PORT or HOST:PORT, got {scheduler!r}") from None
    except OSError as exc:  # the host name does not resolve
        raise InputError("scheduler", f"cannot find the host of {scheduler!r} ({exc})") from None


def _run_dask(evaluation: str, tasks: list[dict[str, Any]], context: dict[str, Any],
              todo: list[int], scheduler: Any,
              accept: Callable[[int, dict[str, Any], float], None]) -> None:
    from distributed import Client, as_completed

    own = not isinstance(scheduler, Client)
    if own:
        try:
            client = Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError("scheduler", f"no Dask scheduler answers at {scheduler!r} "
                             f"({exc})") from None
    else:
        client = scheduler
    try:
        ctx = client.scatter(context, broadcast=True, hash=False)
        futs = [client.submit(_run_task_dask, evaluation, tasks[i], ctx, i, pure=False)
                for i in todo]
        try:
            for fut in as_completed(futs, loop=client.loop):
                accept(*fut.result())
        except BaseException:
            client.cancel(futs)
            raise
    finally:
        if own:
            client.close()


def parse_range(text: str, field_name: str) -> list[float]:
    """Parse ``LO:HI:STEP`` (inclusive of HI when on the grid), ``LO:HI:NUM`` with ``xNUM``
    (``100:200:x5``: 5 evenly spaced values), ``A,B,C`` or a single number."""
    s = str(text).strip()
    try:
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise ValueError
            lo, hi = float(parts[0]), float(parts[1])
            if parts[2].strip().lower().startswith("x"):
                num = int(parts[2].strip()[1:])
                if num < 1:
                    raise InputError(field_name, f"the number of values must be >= 1 in {s!r}")
                if num == 1:
                    return [lo]
                return [float(f"{lo + (hi - lo) * i / (num - 1):.12g}") for i in range(num)]
            step = float(parts[2])
            if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(step)):
                raise ValueError
            if step <= 0:
                raise InputError(field_name, f"the step must be > 0 in {s!r}")
            if hi < lo:
                raise InputError(field_name, f"HI must be >= LO in {s!r}")
            n = int(math.floor((hi - lo) / step + 1e-9)) + 1
            if n > 100_000:
                raise InputError(field_name, f"{n} values in {s!r} is too many")
            return [float(f"{lo + i * step:.12g}") for i in range(n)]
        values = [float(v) for v in s.split(",") if v.strip()]
        if not values or not all(math.isfinite(v) for v in values):
            raise ValueError
        return values
    except InputError:
        raise
    except ValueError:
        raise InputError(field_name, f"expected LO:HI:STEP, LO:HI:xNUM or A,B,..., got {s!r}"
                         ) from None
