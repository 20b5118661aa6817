"""The shared error types survive pickling with their fields: raised in a worker process (a
pool of the caller's own, Dask), one reaches the caller as itself instead of breaking the pool
(until 25 Dec, session 31, unpickling an InputError failed: its message alone was passed
back to an ``__init__`` that takes the field and the reason)."""

from __future__ import annotations

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest
from hypothesis import given
from hypothesis import strategies as st

from xxbot.errors import InputError, SweepInterrupted


@given(st.text(), st.text())
def test_an_input_error_pickles_with_its_field_and_reason(field, reason):
    exc = pickle.loads(pickle.dumps(InputError(field, reason)))
    assert type(exc) is InputError
    assert (exc.field, exc.reason, str(exc)) == (field, reason, f"{field}: {reason}")


@given(st.integers(0, 10**6), st.integers(0, 10**6), st.one_of(st.none(), st.text()),
       st.text())
def test_an_interrupted_sweep_pickles_with_its_counts(done, total, store, during):
    exc = SweepInterrupted(done, total, store, during)
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is SweepInterrupted
    assert (back.done, back.total, back.store, back.during) == (done, total, store, during)
    assert str(back) == str(exc)


def _refuse(field: str) -> None:
    raise InputError(field, "refused in a worker")


def test_an_input_error_raised_in_a_worker_process_reaches_the_caller():
    with (ProcessPoolExecutor(1) as pool,
          pytest.raises(InputError, match="nosing_radius: refused in a worker") as info):
        pool.submit(_refuse, "nosing_radius").result(timeout=60)
    assert info.value.field == "nosing_radius"
