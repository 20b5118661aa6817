"""The cheaper failing solves (statics.equilibrium): what they give up on, and what they reuse.

* a smoothed level of the continuation gives up below SMOOTH_LINE_SEARCH_MIN instead of
  LINE_SEARCH_MIN, and when its merit stalls (SMOOTH_STALL_DECREASE): in a few solver-only
  cases of the default ascent (CASES) every Newton solve gives the same answer as with the old
  rules (among them the continuation converging where the damped iteration failed), and so does
  every smoothed level;
* the full-step iteration takes no step at its iteration limit that it would not check;
* a failed Newton solve hands back the evaluation at its iterate without evaluating again: it is
  the evaluation there;
* StationSolver.solve and .fallback remember their last calls by their exact inputs: a repeated
  call gets the same answer (copies), another input (one ulp of the station) is solved;
* build_equilibrium on an unconverged iterate whose traction contacts pull: no overflow warning
  (tests/test_cli_climb.py test_descent_front_first: the same sweep, run by the CLI).
"""

from __future__ import annotations

import numpy as np
import pytest

import xxbot.statics.equilibrium as eqm
from xxbot.description.io import default_robot
from xxbot.statics.climb import default_staircase
from xxbot.statics.equilibrium import StationSolver, solver_solve

#: Solver-only cases (no sweep): a cold start at the first station, then a warm start from it
#: at the second, on the default ascent. Measured 20 Dec: from 1.24 m at 1.25 m and from 1.46 m
#: at 1.54 m the damped iteration fails and the smoothing continuation converges; 1.02 m (cold)
#: and 1.72 -> 1.74 m have convergent smoothed levels that a harsher stall test loses.
CASES = ((1.24, 1.25), (1.46, 1.54), (1.72, 1.74), (1.02, None))
#: Bounds of the smoothed levels' line search, harsher than SMOOTH_LINE_SEARCH_MIN = 2^-8: at
#: least one of them loses a convergent level of the CASES (one level takes a step of 2^-3,
#: measured 20 Dec on one machine; on another, 23 Dec, the smallest step of a convergent level
#: was 2^-1 or 2^-2: the last digits of a solve, and so which steps a line search takes, change
#: with the CPU's BLAS kernels).
LS_TEETH = (2.0 ** -1, 2.0 ** -2, 2.0 ** -3)


@pytest.fixture(scope="module")
def stretch():
    """The CASES solved (solver_solve: cold, then warm-started), with the inputs of every Newton
    solve (quick: full steps only) and of every smoothed level of the continuation."""
    calls: list = []
    levels: list = []
    orig, orig_damped = StationSolver._newton, StationSolver._newton_damped

    # the steps of an overdamped fall (a viscous pull) are not plain solves: not recorded
    def record(self, x0, act, s, max_iter, quick, pull=None):
        if pull is None:
            calls.append((self, x0.copy(), act.copy(), s, max_iter, quick))
        return orig(self, x0, act, s, max_iter, quick, pull)

    def record_level(self, x0, act, s, max_iter=25, smoothing=0.0, ev0=None, pull=None):
        if smoothing > 0 and pull is None:
            levels.append((self, x0.copy(), act.copy(), s, max_iter, smoothing))
        return orig_damped(self, x0, act, s, max_iter, smoothing, ev0, pull)

    robot = default_robot()
    solver = StationSolver(robot, default_staircase("ascend"))
    solved = []
    StationSolver._newton, StationSolver._newton_damped = record, record_level
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            for s0, s1 in CASES:
                e = solver_solve(solver, s0, None)
                solved.append(e)
                if s1 is not None:
                    solved.append(solver_solve(solver, s1, e.extras["warm"],
                                               allow_fallback=False))
    finally:
        StationSolver._newton, StationSolver._newton_damped = orig, orig_damped
    return solved, calls, levels


def _counting(monkeypatch):
    n = [0]
    orig = StationSolver.evaluate

    def evaluate(self, *a, **k):
        n[0] += 1
        return orig(self, *a, **k)

    monkeypatch.setattr(StationSolver, "evaluate", evaluate)
    return n


def test_cases_are_verified(stretch):
    """The cold starts verify; a warm start (no fallback) may fail on a machine whose BLAS
    rounds otherwise (1.46 -> 1.54 m failed on one, 23 Dec, verified on another, 20 Dec), but
    then it says so: nothing unverified is reported as a solution, and most cases verify."""
    solved, calls, _ = stretch
    cold, k = [], 0  # solved holds each case's cold start, then its warm start if any
    for _, s1 in CASES:
        cold.append(solved[k])
        k += 1 if s1 is None else 2
    assert all(e.audit.success and e.success for e in cold)
    for e in solved:
        assert not e.success or e.audit.success, e.message
        assert e.success or e.message != "ok", e.message
    assert sum(e.success for e in solved) >= len(solved) - 1
    assert calls


def test_smoothed_levels_keep_every_convergent_solve(stretch, monkeypatch):
    """The continuation's convergent solves (damped iteration failed, continuation converged)
    converge as before: the same converged flag and, where converged, the same iterate as with
    the smoothed levels' old stopping rules."""
    _, calls, _ = stretch
    seen: set = set()
    via_smoothing = 0
    for solver, x0, act, s, max_iter, quick in calls:
        if quick:
            continue
        key = (x0.tobytes(), repr(act), s)
        if key in seen:
            continue
        seen.add(key)
        with np.errstate(over="ignore", invalid="ignore"):
            if solver._newton_full(x0, act, s, 2 * max_iter)[2]:
                continue  # full steps converge: the rule is not reached
            x_new, _, ok_new, _ = solver.newton(x0, act, s, max_iter)
            with monkeypatch.context() as mp:
                _old_smoothed_rules(mp)
                x_old, _, ok_old, _ = solver.newton(x0, act, s, max_iter)
            damped_ok = solver._newton_damped(x0, act, s, max_iter)[2]
        assert ok_new == ok_old
        if ok_old:
            np.testing.assert_array_equal(x_new, x_old)
            if not damped_ok:
                via_smoothing += 1
    # the cases exercise the continuation: it converges where the damped iteration does not
    assert via_smoothing >= 1


def _old_smoothed_rules(mp):
    """The smoothed levels' stopping rules as before: the line search on to LINE_SEARCH_MIN, no
    stall test."""
    mp.setattr(eqm, "SMOOTH_LINE_SEARCH_MIN", eqm.LINE_SEARCH_MIN)
    mp.setattr(eqm, "SMOOTH_STALL_DECREASE", np.inf)


def test_smoothed_levels_that_converge_still_do(stretch, monkeypatch):
    """Every smoothed level of the cases that converges with the old stopping rules (line
    search on to LINE_SEARCH_MIN, no stall test) converges with SMOOTH_LINE_SEARCH_MIN and the
    stall test to the same iterate, and those that fail still fail. The test has teeth: a
    harsher rule loses a convergent level (LS_TEETH, and a stall test that asks for a decrease
    of the merit by half over two iterations)."""
    _, _, levels = stretch
    lost = {"line search": 0, "stall 0.5 over 2": 0}
    n_converged = 0
    for solver, x0, act, s, max_iter, smoothing in levels:
        with np.errstate(over="ignore", invalid="ignore"):
            x_new, _, ok_new, _ = solver._newton_damped(x0, act, s, max_iter, smoothing)
            with monkeypatch.context() as mp:
                _old_smoothed_rules(mp)
                x_old, _, ok_old, _ = solver._newton_damped(x0, act, s, max_iter, smoothing)
                if ok_old:
                    for bound in LS_TEETH:
                        mp.setattr(eqm, "SMOOTH_LINE_SEARCH_MIN", bound)
                        if not solver._newton_damped(x0, act, s, max_iter, smoothing)[2]:
                            lost["line search"] += 1
                            break
                    _old_smoothed_rules(mp)
                    mp.setattr(eqm, "SMOOTH_STALL_DECREASE", 0.5)
                    mp.setattr(eqm, "SMOOTH_STALL_ITERATIONS", 2)
                    lost["stall 0.5 over 2"] += not solver._newton_damped(
                        x0, act, s, max_iter, smoothing)[2]
        assert ok_new == ok_old
        if ok_old:
            n_converged += 1
            np.testing.assert_array_equal(x_new, x_old)
    assert n_converged >= 5
    assert all(n >= 1 for n in lost.values()), lost


def test_full_steps_stop_at_their_limit_without_an_unchecked_step(stretch):
    """A full-step run that converges in k steps converges with max_iter = k + 1 (the k-th
    iterate is checked at iteration k + 1) and fails with max_iter = k, after k evaluations
    (counted by the compiled iteration): the step it would take at its last iteration would
    not be checked, so it is not taken."""
    from xxbot.statics import kernels
    from xxbot.statics.equilibrium import FORCE_TOL, KINK_RES

    def full_steps(x0, s, max_iter, tables):
        return kernels.newton(x0, float(s), max_iter, False, 0.0, FORCE_TOL, KINK_RES, 0.0,
                              0.0, 0, 0, 0.0, 0.0, *tables, 0.0, np.zeros(9))

    _, calls, _ = stretch
    for solver, x0, act, s, max_iter, _quick in calls:
        x, _, ok, k = solver._newton_full(x0, act, s, 2 * max_iter)
        if ok and k >= 3:
            break
    else:
        pytest.fail("no full-step run of 3 steps or more")
    x2, _, ok2, _ = solver._newton_full(x0, act, s, k + 1)
    assert ok2
    np.testing.assert_array_equal(x2, x)
    x3, ev3, ok3, _ = solver._newton_full(x0, act, s, k)
    assert not ok3
    np.testing.assert_array_equal(x3, x0)
    np.testing.assert_array_equal(ev3.F, solver.evaluate(x0, act, s).F)
    tables = solver._solve_tables(act)
    x4, ok4, _, n_eval, *_ = full_steps(x0, s, k, tables)
    assert not ok4 and n_eval == k
    np.testing.assert_array_equal(x4, x0)
    _, ok5, k5, n_eval5, *_ = full_steps(x0, s, k + 1, tables)
    assert ok5 and k5 == k and n_eval5 == k + 1


def test_failed_newton_hands_back_the_evaluation_at_its_iterate(stretch):
    _, calls, _ = stretch
    checked = 0
    for solver, x0, act, s, max_iter, quick in calls:
        if quick:
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            x, ev, ok, _ = solver.newton(x0, act, s, max_iter)
            if ok:
                continue
            fresh = solver.evaluate(x, act, s)
            np.testing.assert_array_equal(ev.F, fresh.F)
            np.testing.assert_array_equal(ev.J, fresh.J)
            # quick (full steps only): x0 and no evaluation (a quick failure's is never read)
            xq, evq, okq, _ = solver.newton(x0, act, s, max_iter, quick=True)
        assert not okq
        np.testing.assert_array_equal(xq, x0)
        assert evq is None
        checked += 1
        if checked >= 2:
            break
    assert checked >= 1


def test_solve_memo_hands_back_the_same_answer(stretch, monkeypatch):
    solved, calls, _ = stretch
    solver = calls[0][0]
    n = _counting(monkeypatch)
    for e in solved:  # a step of 2 mm from a solved station, not solved before
        s = e.s + 0.002
        q0 = e.q.copy()
        q0[0] = s
        act = solver.start_set(q0, e.extras["warm"].active)
        lam = dict(e.extras["warm"].lam)
        n[0] = 0
        first = solver.solve(q0, act, s, lam)
        n_first = n[0]
        assert n_first > 0
        if first[3]:
            break
    else:
        pytest.fail("no convergent solve 2 mm on from the cases")
    first[0][:] = np.nan  # the caller's copy: the memo's stays
    again = solver.solve(q0.copy(), act.copy(), s, dict(lam))
    assert n[0] == n_first  # not solved again
    assert again[3] and np.isfinite(again[0]).all()
    assert again[0] is not first[0] and again[1] is not first[1]
    plain = solver._solve(q0, act, s, lam, 8, None, False)
    np.testing.assert_array_equal(again[0], plain[0])
    assert again[1] == plain[1] and again[4:] == plain[4:]
    # one ulp further on is another station: solved
    n_before = n[0]
    solver.solve(q0, act, np.nextafter(s, np.inf), lam)
    assert n[0] > n_before


def test_fallback_memo_hands_back_the_same_pose(stretch, monkeypatch):
    solved, calls, _ = stretch
    solver = calls[0][0]
    e = solved[1]
    ran = [0]
    orig = StationSolver._fallback

    def count(self, q0, s):
        ran[0] += 1
        return orig(self, q0, s)

    monkeypatch.setattr(StationSolver, "_fallback", count)
    a = solver.fallback(e.q, e.s)
    b = solver.fallback(e.q.copy(), e.s)
    assert ran[0] == 1
    assert a is not None and b is not a
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, orig(solver, e.q, e.s))


def test_a_cold_start_tries_the_other_track_paths_before_lowering_the_robot_straight_down(
        monkeypatch):
    """Where Newton from the first lowered pose (and from its energy minimum) fails, the other
    track paths from the first start are tried before the robot is lowered straight down and
    solved again (measured on the four default sweeps: the straight-down starts never gave a
    verified station there, the other paths did)."""
    from types import SimpleNamespace

    calls = []
    winner = SimpleNamespace(success=True)

    class FakeSolver:
        def initial_guess(self, s, vertical=False):
            calls.append(("lowered", vertical))
            return np.zeros(9)

        def fallback(self, q0, s):
            return q0 + 1.0

        def start_set(self, q0, act=None):
            return None

    def failing(solver, q0, act, s, lam0, quick=False):
        calls.append("quick newton" if quick else "newton")
        return q0, act, None, False, 3, "no consistent track path"

    def other_paths(solver, s, warm, max_tries=24):
        calls.append("other paths")
        return winner

    monkeypatch.setattr(eqm, "_safe_solve", failing)
    monkeypatch.setattr(eqm, "solve_other_paths", other_paths)
    assert eqm._cold_solve(FakeSolver(), 1.0, True, True) is winner
    assert calls == [("lowered", False), "newton", "newton", "other paths"]

    # the whole cold start goes on to the robot lowered straight down where nothing verified
    calls.clear()
    monkeypatch.setattr(eqm, "solve_other_paths", lambda *a, **k: calls.append("other paths"))
    monkeypatch.setattr(eqm, "build_equilibrium", lambda *a, **k: ("built", a[-1]))
    assert eqm._cold_solve(FakeSolver(), 1.0, True, True) == ("built", "fallback")
    assert calls == [("lowered", False), "newton", "newton", "other paths",
                     ("lowered", True), "newton", "newton"]

    # a landing's cold start: full Newton steps only, from the pose lowered onto the nearest
    # terrain only (since 25 Dec, session 26), and nothing (not the first failed attempt,
    # which a quick run does not evaluate) where none converges
    calls.clear()
    assert eqm.quick_cold_solve(FakeSolver(), 1.0) is None
    assert calls == [("lowered", False), "quick newton", "quick newton", "other paths"]


def test_a_stalled_newton_iterate_that_the_audit_verifies_is_an_equilibrium():
    """Newton that stalls short of its tolerance at an iterate balanced to the audit's 1e-6
    of the weight (the 1 mm rear-first descent at 1.236 and 1.486 m, 1.9e-7) gives the station
    its outcome, saying that it stalled; with a larger residual, or an audit that fails, it is
    no equilibrium."""
    import dataclasses

    robot = default_robot()
    terrain = default_staircase("ascend")
    solver = StationSolver(robot, terrain)
    eq = eqm.solve_station(robot, terrain, 0.5)
    assert eq.success and eq.outcome == "ok"
    stalled = dataclasses.replace(eq, residual_norm=1.9e-7)
    outcome, message, success = eqm.classify(solver, stalled, eq.audit, eq.stability, False,
                                             "Newton did not converge")
    assert (outcome, success) == ("ok", True)
    assert message.startswith("ok (Newton stalled at a residual of 1.9e-07 x weight")
    far = dataclasses.replace(eq, residual_norm=1e-5)
    assert eqm.classify(solver, far, eq.audit, eq.stability, False, "Newton did not converge"
                        )[::2] == ("no_equilibrium", False)
    failed_audit = dataclasses.replace(eq.audit, success=False)
    assert eqm.classify(solver, stalled, failed_audit, eq.stability, False,
                        "Newton did not converge")[::2] == ("no_equilibrium", False)
