"""The cheaper failing solves (statics.equilibrium): what they give up on, and what they reuse.

* a smoothed level of the continuation gives up below SMOOTH_LINE_SEARCH_MIN instead of
  LINE_SEARCH_MIN, and when its merit stalls (SMOOTH_STALL_DECREASE): on two short stretches of
  the 10 mm ascent every Newton solve gives the same answer as with the old rules (among them
  the continuation converging at 0.8131 m after the damped iteration failed), and so does every
  smoothed level (among them one that needs a step of 2^-5);
* the full-step iteration gives up beyond FULL_DIVERGED: every full-step run of the stretches
  gives the same answer as without the bound; at its iteration limit it takes no step it would
  not check;
* a failed Newton solve hands back the evaluation at its iterate without evaluating again: it is
  the evaluation there;
* StationSolver.solve and .fallback remember their last calls by their exact inputs: a repeated
  call gets the same answer (copies), another input (one ulp of the station) is solved.
"""

from __future__ import annotations

import numpy as np
import pytest

import xxbot.statics.equilibrium as eqm
from xxbot.description.io import default_robot
from xxbot.statics.climb import climb
from xxbot.statics.equilibrium import StationSolver


@pytest.fixture(scope="module")
def stretch():
    """Two short stretches of the default 10 mm ascent (0.75-0.83 m and 1.48-1.56 m, 9
    stations each), with the inputs of every Newton solve that was not limited to full steps
    (quick: full steps only) and of every smoothed level of the continuation."""
    calls: list = []
    levels: list = []
    orig, orig_damped = StationSolver._newton, StationSolver._newton_damped

    def record(self, x0, act, s, max_iter, quick):
        calls.append((self, x0.copy(), act.copy(), s, max_iter, quick))
        return orig(self, x0, act, s, max_iter, quick)

    def record_level(self, x0, act, s, max_iter=25, smoothing=0.0, ev0=None):
        if smoothing > 0:
            levels.append((self, x0.copy(), act.copy(), s, max_iter, smoothing))
        return orig_damped(self, x0, act, s, max_iter, smoothing, ev0)

    StationSolver._newton, StationSolver._newton_damped = record, record_level
    try:
        runs = [climb(default_robot(), None, "ascend", 0.01, s_range=rng)
                for rng in ((0.75, 0.83), (1.48, 1.56))]
    finally:
        StationSolver._newton, StationSolver._newton_damped = orig, orig_damped
    return runs[0], calls, levels


def _counting(monkeypatch):
    n = [0]
    orig = StationSolver.evaluate

    def evaluate(self, *a, **k):
        n[0] += 1
        return orig(self, *a, **k)

    monkeypatch.setattr(StationSolver, "evaluate", evaluate)
    return n


def test_stretch_is_verified(stretch):
    r, calls, _ = stretch
    assert len(r.stations) == 9
    assert all(e.success for e in r.stations)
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
    # the stretch exercises the continuation: at 0.8131 m it converges where the damped
    # iteration does not (measured 20 Dec)
    assert via_smoothing >= 1


def _old_smoothed_rules(mp):
    """The smoothed levels' stopping rules as before: the line search on to LINE_SEARCH_MIN, no
    stall test."""
    mp.setattr(eqm, "SMOOTH_LINE_SEARCH_MIN", eqm.LINE_SEARCH_MIN)
    mp.setattr(eqm, "SMOOTH_STALL_DECREASE", np.inf)


def test_smoothed_levels_that_converge_still_do(stretch, monkeypatch):
    """Every smoothed level of the two stretches that converges with the old stopping rules
    (line search on to LINE_SEARCH_MIN, no stall test) converges with SMOOTH_LINE_SEARCH_MIN and
    the stall test to the same iterate, and those that fail still fail. The test has teeth:
    with the line search's bound at 2^-4 a convergent level is lost (at 1.53 m a level takes a
    step of 2^-5, measured 20 Dec), and so is one with a stall test that asks for a decrease of
    the merit by half over two iterations."""
    _, _, levels = stretch
    lost = {"line search 2^-4": 0, "stall 0.5 over 2": 0}
    n_converged = 0
    for solver, x0, act, s, max_iter, smoothing in levels:
        with np.errstate(over="ignore", invalid="ignore"):
            x_new, _, ok_new, _ = solver._newton_damped(x0, act, s, max_iter, smoothing)
            with monkeypatch.context() as mp:
                _old_smoothed_rules(mp)
                x_old, _, ok_old, _ = solver._newton_damped(x0, act, s, max_iter, smoothing)
                if ok_old:
                    mp.setattr(eqm, "SMOOTH_LINE_SEARCH_MIN", 2.0 ** -4)
                    lost["line search 2^-4"] += not solver._newton_damped(
                        x0, act, s, max_iter, smoothing)[2]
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


def test_full_steps_that_converge_still_do(stretch, monkeypatch):
    """Every full-step run of the two stretches gives the same answer with the divergence bound
    FULL_DIVERGED as without it. The test has teeth: some convergent runs pass a residual of
    1e3 on the way (2.6e4 at 1.525 m, measured 20 Dec), and a bound there loses them."""
    _, calls, _ = stretch
    seen: set = set()
    lost_at_1e3 = 0
    n_converged = 0
    for solver, x0, act, s, max_iter, _quick in calls:
        key = (x0.tobytes(), repr(act), s)
        if key in seen:
            continue
        seen.add(key)
        with np.errstate(over="ignore", invalid="ignore"):
            x_new, _, ok_new, _ = solver._newton_full(x0, act, s, 2 * max_iter)
            with monkeypatch.context() as mp:
                mp.setattr(eqm, "FULL_DIVERGED", np.inf)
                x_old, _, ok_old, _ = solver._newton_full(x0, act, s, 2 * max_iter)
                if ok_old:
                    mp.setattr(eqm, "FULL_DIVERGED", 1e3)
                    lost_at_1e3 += not solver._newton_full(x0, act, s, 2 * max_iter)[2]
        assert ok_new == ok_old
        np.testing.assert_array_equal(x_new, x_old)
        n_converged += ok_old
    assert n_converged >= 50
    assert lost_at_1e3 >= 1


def test_full_steps_stop_at_their_limit_without_an_unchecked_step(stretch, monkeypatch):
    """A full-step run that converges in k steps converges with max_iter = k + 1 (the k-th
    iterate is checked at iteration k + 1) and fails with max_iter = k, after k evaluations:
    the step it would take at its last iteration would not be checked, so it is not taken."""
    _, calls, _ = stretch
    n = _counting(monkeypatch)
    for solver, x0, act, s, max_iter, _quick in calls:
        x, _, ok, k = solver._newton_full(x0, act, s, 2 * max_iter)
        if ok and k >= 3:
            break
    else:
        pytest.fail("no full-step run of 3 steps or more")
    x2, _, ok2, _ = solver._newton_full(x0, act, s, k + 1)
    assert ok2
    np.testing.assert_array_equal(x2, x)
    n[0] = 0
    x3, ev3, ok3, _ = solver._newton_full(x0, act, s, k)
    assert not ok3 and n[0] == k
    np.testing.assert_array_equal(x3, x0)
    np.testing.assert_array_equal(ev3.F, solver.evaluate(x0, act, s).F)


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
            # quick (full steps only): x0 and the evaluation there
            xq, evq, okq, _ = solver.newton(x0, act, s, max_iter, quick=True)
        assert not okq
        np.testing.assert_array_equal(xq, x0)
        np.testing.assert_array_equal(evq.F, solver.evaluate(x0, act, s).F)
        checked += 1
        if checked >= 2:
            break
    assert checked >= 1


def test_solve_memo_hands_back_the_same_answer(stretch, monkeypatch):
    r, calls, _ = stretch
    solver = calls[0][0]
    e = r.stations[3]
    s = r.stations[4].s
    q0 = e.q.copy()
    q0[0] = s
    act = solver.start_set(q0, e.extras["warm"].active)
    lam = dict(e.extras["warm"].lam)
    n = _counting(monkeypatch)
    first = solver.solve(q0, act, s, lam)
    n_first = n[0]
    assert first[3] and n_first > 0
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
    r, calls, _ = stretch
    solver = calls[0][0]
    e = r.stations[2]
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
