"""A full-step Newton run that goes round a cycle stops there (statics.kernels._cycling).

* the test itself: residuals that repeat with a period of 2-12 iterations, over one period and
  one iterate more, are a cycle; a residual that moves by more than the tolerance, a sequence
  that keeps falling, or too short a repetition is not;
* on the full-step runs of six short climbs, the rule at :data:`CYCLE_RTOL` loses no run that
  converges without it (the same iterate, bit for bit), every run it stops fails without it
  too, and it saves evaluations.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import xxbot.statics.equilibrium as eqm
from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics import kernels
from xxbot.statics.climb import climb
from xxbot.statics.equilibrium import CYCLE_RTOL

#: Short climbs (rise, run [m], steps, sweep step [m]) whose full-step runs are replayed.
CLIMBS = ((0.19, 0.22, 1, 0.01), (0.17, 0.22, 1, 0.02), (0.14, 0.25, 1, 0.02),
          (0.12, 0.30, 1, 0.01), (0.19, 0.20, 1, 0.005), (0.10, 0.25, 1, 0.005))

periods = st.integers(kernels.CYCLE_PERIOD_MIN, kernels.CYCLE_PERIOD_MAX)
values = st.floats(1e-9, 1e6, allow_nan=False, allow_infinity=False)
#: Residuals of a cycle that differ from each other by far more than the tolerance.
distinct = st.tuples(st.permutations(range(12)), st.floats(1e-6, 1e3)).map(
    lambda t: [t[1] * (1.0 + 0.37 * k) for k in t[0]])


def _cycling(res: list[float], rtol: float = CYCLE_RTOL) -> bool:
    return bool(kernels._cycling(np.asarray(res, dtype=float), len(res), rtol))


@settings(max_examples=60, deadline=None)
@given(p=periods, cycle=st.lists(values, min_size=12, max_size=12),
       lead=st.lists(values, max_size=6))
def test_a_repeated_cycle_is_found(p, cycle, lead):
    assert _cycling(lead + [cycle[k % p] for k in range(2 * p + 1)])


@settings(max_examples=60, deadline=None)
@given(p=periods, cycle=distinct)
def test_a_cycle_repeats_over_a_period_and_one_iterate(p, cycle):
    assert not _cycling([cycle[k % p] for k in range(2 * p)])


@settings(max_examples=60, deadline=None)
@given(p=periods, cycle=distinct)
def test_a_residual_off_the_cycle_is_not_a_cycle(p, cycle):
    res = [cycle[k % p] for k in range(2 * p + 1)]
    res[-1] *= 1.0 + 10 * CYCLE_RTOL  # the last iterate leaves the cycle
    assert not _cycling(res)


@settings(max_examples=40, deadline=None)
@given(start=st.floats(1e-3, 1e3), n=st.integers(1, 50))
def test_a_falling_residual_is_not_a_cycle(start, n):
    assert not _cycling([start * 0.9 ** k for k in range(n)])


@pytest.fixture(scope="module")
def full_step_runs():
    """The arguments of every full-step run (kernels.newton, damped False) of CLIMBS swept
    without the cycle rule."""
    calls: list = []
    orig, rtol = kernels.newton, eqm.CYCLE_RTOL

    def record(*args):
        if not args[3] and args[2] > 0:
            calls.append(args)
        return orig(*args)

    kernels.newton, eqm.CYCLE_RTOL = record, 0.0
    try:
        for rise, run, count, step in CLIMBS:
            climb(default_robot(), Terrain.staircase(rise, run, count), "ascend", step)
    finally:
        kernels.newton, eqm.CYCLE_RTOL = orig, rtol
    return calls


def _run(args: tuple, rtol: float):
    """kernels.newton with the cycle tolerance ``rtol`` (None where it raised)."""
    try:
        return kernels.newton(*args[:12], rtol, *args[13:])
    except ValueError:  # a singular Newton matrix
        return None


def test_the_cycle_rule_loses_no_convergent_run(full_step_runs):
    assert len(full_step_runs) > 1000
    stopped = saved = 0
    for args in full_step_runs:
        off = _run(args, 0.0)
        on = _run(args, CYCLE_RTOL)
        if off is None:  # raised later than the rule may stop it
            assert on is None or not on[1]
            continue
        assert on is not None
        assert on[1] == off[1]
        np.testing.assert_array_equal(on[0], off[0])
        if on[3] < off[3]:
            stopped += 1
            saved += off[3] - on[3]
            assert not off[1]
    assert stopped >= 20
    assert saved >= 1000
