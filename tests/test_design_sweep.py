"""Sweep engine: parallel = serial, resume after an interruption or a kill gives the same CSV,
atomic outputs, Dask distributed on a local cluster the test starts."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.design.evaluate import geometry, robot_context, staircase_geometry
from xxbot.design.sweep import ResultStore, parse_range, run_sweep
from xxbot.errors import InputError, SweepInterrupted
from xxbot.files import atomic_write

TESTS = Path(__file__).resolve().parent
GEOM = "xxbot.design.evaluate:geometry"
SLOW = "test_design_sweep:slow_geometry"


def slow_geometry(task, context):
    """The geometric evaluation, slowed down so that a sweep can be killed in the middle."""
    time.sleep(float(context["settings"]["delay_s"]))
    return geometry(task, context)


def failing(task, context):
    if task["rise_mm"] > 150:
        raise RuntimeError("boom")
    return geometry(task, context)


def interrupted_at(task, context):
    """The geometric evaluation, with Ctrl-C pressed (a KeyboardInterrupt) at the first task
    whose rise reaches ``XXBOT_TEST_INTERRUPT_MM`` when that is set."""
    at = os.environ.get("XXBOT_TEST_INTERRUPT_MM")
    if at is not None and task["rise_mm"] >= float(at):
        raise KeyboardInterrupt
    return geometry(task, context)


def _grid(rises=(100.0, 140.0, 180.0), runs=(200.0, 250.0, 300.0, 350.0)):
    return [{"rise_mm": r, "run_mm": g} for r in rises for g in runs]


@pytest.fixture(scope="module")
def ctx():
    return robot_context(default_robot(), {"delay_s": 0.05})


@pytest.fixture
def tests_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS))


def test_geometry_is_the_closed_form(ctx):
    robot = default_robot()
    g = staircase_geometry(robot, 0.140, 0.250)
    assert g["slope_deg"] == pytest.approx(math.degrees(math.atan(140 / 250)))
    assert g["nosing_pitch_mm"] == pytest.approx(math.hypot(140, 250))
    span = math.dist(robot.wheel("W3").center, robot.wheel("W8").center) * 1e3
    assert g["nosings_spanned"] == pytest.approx(span / math.hypot(140, 250))
    with pytest.raises(InputError, match="stairs"):
        staircase_geometry(robot, -0.1, 0.25)


def test_parallel_equals_serial(tmp_path, ctx):
    tasks = _grid()
    a = run_sweep(GEOM, tasks, ctx, jobs=1, csv_path=tmp_path / "a.csv", progress=False)
    b = run_sweep(GEOM, tasks, ctx, jobs=2, csv_path=tmp_path / "b.csv", progress=False)
    assert a.success and b.success, (a.message, b.message)
    assert b.backend == "processes[2]"
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    # rows are in task order whatever the completion order
    assert [(r["rise_mm"], r["run_mm"]) for r in b.rows] == [(t["rise_mm"], t["run_mm"])
                                                            for t in tasks]


def test_simulated_interruption_resumes_to_the_same_csv(tmp_path, ctx):
    tasks = _grid()
    run_sweep(GEOM, tasks, ctx, jobs=1, csv_path=tmp_path / "full.csv", progress=False)
    store = tmp_path / "store.jsonl"
    part = run_sweep(GEOM, tasks, ctx, jobs=1, store=store, csv_path=tmp_path / "r.csv",
                     progress=False, max_new=5)
    assert not part.success and "run again" in part.message
    assert not (tmp_path / "r.csv").exists()  # no partial result file
    assert len(store.read_text().splitlines()) == 5
    again = run_sweep(GEOM, tasks, ctx, jobs=2, store=store, csv_path=tmp_path / "r.csv",
                      progress=False)
    assert again.success and again.n_resumed == 5 and again.n_computed == len(tasks) - 5
    assert (tmp_path / "r.csv").read_bytes() == (tmp_path / "full.csv").read_bytes()
    # a third run computes nothing
    third = run_sweep(GEOM, tasks, ctx, store=store, csv_path=tmp_path / "r.csv", progress=False)
    assert third.n_computed == 0 and third.n_resumed == len(tasks)


def test_killed_sweep_resumes_to_the_same_csv(tmp_path, ctx, tests_on_path):
    tasks = _grid()
    store = tmp_path / "store.jsonl"
    (tmp_path / "tasks.json").write_text(json.dumps({"tasks": tasks, "ctx": ctx}))
    code = (
        "import json, sys; sys.path.insert(0, sys.argv[1]);"
        "from xxbot.design.sweep import run_sweep;"
        "d = json.load(open(sys.argv[2]));"
        f"run_sweep({SLOW!r}, d['tasks'], d['ctx'], jobs=1, store=sys.argv[3],"
        " csv_path=sys.argv[4], progress=False)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(TESTS), str(tmp_path / "tasks.json"),
                             str(store), str(tmp_path / "killed.csv")], start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if store.exists() and len(store.read_bytes().splitlines()) >= 4:
            break
        if proc.poll() is not None:
            pytest.fail("the sweep finished before it could be killed")
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_done = len(store.read_bytes().splitlines())
    assert 4 <= n_done < len(tasks)
    assert not (tmp_path / "killed.csv").exists()
    # and a write cut in the middle by the kill: a partial last line is dropped on resume
    with open(store, "ab") as fh:
        fh.write(b'{"key": "abc", "row": {"slo')
    resumed = run_sweep(SLOW, tasks, ctx, jobs=1, store=store, csv_path=tmp_path / "killed.csv",
                        progress=False)
    assert resumed.success, resumed.message
    assert resumed.n_resumed == n_done and resumed.n_computed == len(tasks) - n_done
    ref = run_sweep(GEOM, tasks, ctx, jobs=1, csv_path=tmp_path / "ref.csv", progress=False)
    assert ref.success
    assert (tmp_path / "killed.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
    assert all(line.endswith(b"}") for line in store.read_bytes().splitlines())


def test_changed_robot_is_not_reused(tmp_path, ctx):
    tasks = _grid(rises=(140.0,), runs=(250.0,))
    store = tmp_path / "s.jsonl"
    run_sweep(GEOM, tasks, ctx, store=store, progress=False)
    data = json.loads(json.dumps(ctx))
    data["robot"]["wheels"]["W3"]["center_mm"][0] = 800.0
    again = run_sweep(GEOM, tasks, data, store=store, progress=False)
    assert again.n_computed == 1 and again.n_resumed == 0


def test_changed_code_is_not_reused(tmp_path, ctx, monkeypatch):
    """Rows stored by other code (here the evaluation's own module, edited) are computed
    again; the same code resumes them."""
    from xxbot.design import sweep as sweep_mod

    module = tmp_path / "edited_evaluation.py"
    module.write_text("from xxbot.design.evaluate import geometry as evaluate\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    name = "edited_evaluation:evaluate"
    tasks = _grid(rises=(140.0,), runs=(250.0, 300.0))
    store = tmp_path / "s.jsonl"
    first = run_sweep(name, tasks, ctx, store=store, jobs=1, progress=False)
    assert first.success and first.n_computed == 2
    same = run_sweep(name, tasks, ctx, store=store, jobs=1, progress=False)
    assert same.n_computed == 0 and same.n_resumed == 2
    module.write_text("# edited\nfrom xxbot.design.evaluate import geometry as evaluate\n")
    sweep_mod._source_digest.cache_clear()  # a new process reads the files again
    edited = run_sweep(name, tasks, ctx, store=store, jobs=1, progress=False)
    assert edited.n_computed == 2 and edited.n_resumed == 0
    assert [r["slope_deg"] for r in edited.rows] == [r["slope_deg"] for r in first.rows]


def test_errors_are_rows_and_not_stored(tmp_path, ctx, tests_on_path):
    tasks = _grid(rises=(140.0, 160.0), runs=(250.0,))
    res = run_sweep("test_design_sweep:failing", tasks, ctx, store=tmp_path / "s.jsonl",
                    csv_path=tmp_path / "e.csv", progress=False, jobs=1)
    assert not res.success and res.n_errors == 1 and "boom" in res.message
    assert [r["status"] for r in res.rows] == ["ok", "error"]
    assert len((tmp_path / "s.jsonl").read_text().splitlines()) == 1  # retried next time


def test_ctrl_c_says_how_far_the_sweep_got_and_it_resumes(tmp_path, ctx, tests_on_path,
                                                          monkeypatch):
    """Ctrl-C in the middle of a sweep: a SweepInterrupted (a KeyboardInterrupt) that says
    how many tasks were done and where they are stored; the same call then goes on from
    there."""
    tasks = _grid()
    store = tmp_path / "s.jsonl"
    monkeypatch.setenv("XXBOT_TEST_INTERRUPT_MM", "180")
    with pytest.raises(SweepInterrupted) as exc:
        run_sweep("test_design_sweep:interrupted_at", tasks, ctx, store=store, jobs=1,
                  csv_path=tmp_path / "x.csv", progress=False)
    assert isinstance(exc.value, KeyboardInterrupt)
    assert (exc.value.done, exc.value.total, exc.value.store) == (8, 12, str(store))
    assert "8 of 12 tasks done" in str(exc.value) and str(store) in str(exc.value)
    assert not (tmp_path / "x.csv").exists()
    monkeypatch.delenv("XXBOT_TEST_INTERRUPT_MM")
    res = run_sweep("test_design_sweep:interrupted_at", tasks, ctx, store=store, jobs=1,
                    progress=False)
    assert res.success and (res.n_resumed, res.n_computed) == (8, 4)


def test_bad_input(tmp_path, ctx):
    with pytest.raises(InputError, match="tasks"):
        run_sweep(GEOM, [], ctx)
    with pytest.raises(InputError, match="jobs"):
        run_sweep(GEOM, _grid(), ctx, jobs=0)
    with pytest.raises(InputError, match="evaluation"):
        run_sweep("xxbot.design.evaluate:nope", _grid(), ctx)
    with ResultStore(tmp_path / "s.jsonl"), pytest.raises(InputError, match="another sweep"):
        ResultStore(tmp_path / "s.jsonl")
    for address in ("notanaddress", "tcp://:", "foo://x:1", 8786, "tcp://no-such-host.invalid:1"):
        with pytest.raises(InputError, match="scheduler"):
            run_sweep(GEOM, _grid(), ctx, scheduler=address, progress=False)


def test_no_scheduler_at_the_address_is_an_input_error(ctx):
    """A well-formed address where no scheduler answers: an error naming ``scheduler`` once
    the client gives up connecting (dask's connect timeout, shortened here), not a traceback."""
    dask = pytest.importorskip("dask")
    import socket

    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with (dask.config.set({"distributed.comm.timeouts.connect": "1s"}),
          pytest.raises(InputError, match="no Dask scheduler answers")):
        run_sweep(GEOM, _grid(), ctx, scheduler=f"tcp://127.0.0.1:{port}", progress=False)


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    target = tmp_path / "x.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.csv"]


@pytest.mark.parametrize("mode", ["w", "wb"])
def test_atomic_write_gives_an_ordinary_new_file(tmp_path, mode):
    """The CSV, JSON and figures of a sweep get the permissions of any new file (0666 less the
    umask): until 25 Dec (session 28) they kept mkstemp's owner-only 0600, where the climb's
    files (written by another copy of this function) did not."""
    target = tmp_path / "sub" / "x.out"
    with atomic_write(target, mode) as fh:
        fh.write("é\n" if mode == "w" else b"\x00\x01")
    mask = os.umask(0)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask
    assert target.read_bytes() == ("é\n".encode() if mode == "w" else b"\x00\x01")
    with pytest.raises(ValueError, match="mode"), atomic_write(target, "a"):
        pass


def test_parse_range():
    assert parse_range("100:200:50", "rise") == [100.0, 150.0, 200.0]
    assert parse_range("100:190:50", "rise") == [100.0, 150.0]
    assert parse_range("0.1:0.3:0.1", "x") == [0.1, 0.2, 0.3]
    assert parse_range("10:20:x3", "x") == [10.0, 15.0, 20.0]
    assert parse_range("120,140", "x") == [120.0, 140.0]
    for bad in ("100:200", "100:200:0", "200:100:10", "a:b:c", "", "10:20:x0"):
        with pytest.raises(InputError, match="rise"):
            parse_range(bad, "rise")


@given(lo=st.floats(-1e3, 1e3), span=st.floats(0, 1e3), step=st.floats(0.5, 100))
def test_parse_range_properties(lo, span, step):
    hi = lo + span
    values = parse_range(f"{lo!r}:{hi!r}:{step!r}", "p")
    assert values[0] == pytest.approx(lo)
    assert all(lo - 1e-6 <= v <= hi + 1e-6 for v in values)
    assert len(values) == math.floor(span / step + 1e-9) + 1
    assert all(b > a for a, b in zip(values, values[1:], strict=False))


@pytest.mark.timeout(120)
def test_dask_local_cluster_gives_the_same_csv(tmp_path, ctx):
    distributed = pytest.importorskip("distributed")
    tasks = _grid()
    run_sweep(GEOM, tasks, ctx, jobs=1, csv_path=tmp_path / "ref.csv", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        store = tmp_path / "s.jsonl"
        part = run_sweep(GEOM, tasks, ctx, scheduler=cluster.scheduler_address, store=store,
                         progress=False, max_new=4)
        assert part.backend == "dask" and part.n_computed == 4
        res = run_sweep(GEOM, tasks, ctx, scheduler=cluster.scheduler_address, store=store,
                        csv_path=tmp_path / "dask.csv", progress=False)
    assert res.success and res.backend == "dask", res.message
    assert res.n_resumed == 4
    assert (tmp_path / "dask.csv").read_bytes() == (tmp_path / "ref.csv").read_bytes()
