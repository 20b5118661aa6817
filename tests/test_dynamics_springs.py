"""The springs' bump-stop summary of a dynamic run
(:func:`xxbot.dynamics.simulate.spring_extremes`): what it says is what the time series holds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.description.robot import SPRING_NAMES

pytest.importorskip("mujoco")

from xxbot.dynamics.simulate import BUMP_STOP_TOL, bump_stop_words, spring_extremes  # noqa: E402

ROBOT = default_robot()
DT = 0.02


def _columns(lengths: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    n = len(next(iter(lengths.values())))
    cols = {"t_s": DT * np.arange(1, n + 1)}
    for i, name in enumerate(SPRING_NAMES, start=1):
        sp = ROBOT.spring(name)
        length = lengths.get(name, np.full(n, sp.max_length))
        cols[f"L{i}_m"] = length
        cols[f"F_el{i}_N"] = sp.preload + sp.stiffness * (sp.max_length - length)
    return cols


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 1.0), min_size=2, max_size=60), st.sampled_from(SPRING_NAMES))
def test_time_on_the_stop_is_the_samples_within_the_tolerance(fractions, name):
    """A spring's travel as fractions of its stroke (0: the bump stop, 1: the preload stop):
    the samples within BUMP_STOP_TOL of the bump stop are counted, each for one sample
    interval, from the first of them; the other springs stay at their preload stop."""
    sp = ROBOT.spring(name)
    stroke = sp.max_length - sp.min_length
    length = sp.min_length + stroke * np.asarray(fractions)
    cols = _columns({name: length})
    got = spring_extremes(cols, ROBOT)
    on = np.nonzero(length <= sp.min_length + BUMP_STOP_TOL)[0]
    rec = got[name]
    assert rec["on_bump_stop_s"] == pytest.approx(len(on) * DT)
    assert rec["first_on_bump_stop_t_s"] == (pytest.approx(DT * (on[0] + 1)) if len(on)
                                             else None)
    assert rec["min_length_m"] == pytest.approx(length.min())
    assert rec["peak_force_N"] == pytest.approx(cols[f"F_el{SPRING_NAMES.index(name) + 1}_N"]
                                                .max())
    assert rec["bump_stop_force_N"] == pytest.approx(sp.preload + sp.stiffness * stroke)
    # a spring at its bump stop has the force the quasi-static envelope takes as its limit
    assert (rec["peak_force_N"] >= rec["bump_stop_force_N"] - sp.stiffness * BUMP_STOP_TOL
            - 1e-9) == bool(len(on))
    for other in SPRING_NAMES:
        if other != name:
            assert got[other]["first_on_bump_stop_t_s"] is None
            assert got[other]["on_bump_stop_s"] == 0.0
    words = bump_stop_words(got)
    assert (words == "none") == (not len(on))
    if len(on):
        assert words.startswith(f"{name} {len(on) * DT:.2f} s from t = ")


def test_beyond_the_stop_counts_too():
    """MuJoCo's stop is soft: a length past it (shorter than min_length) is on it."""
    sp = ROBOT.spring("S1")
    length = np.array([sp.max_length, sp.min_length - 2e-4, sp.min_length + 2 * BUMP_STOP_TOL])
    rec = spring_extremes(_columns({"S1": length}), ROBOT)["S1"]
    assert rec["on_bump_stop_s"] == pytest.approx(DT)
    assert rec["first_on_bump_stop_t_s"] == pytest.approx(2 * DT)
    assert rec["min_length_m"] < rec["bump_stop_length_m"]
