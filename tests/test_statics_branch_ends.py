"""The end of a branch before its snap-through, where it fails the verdict, is a station
(statics.climb._branch_ends).

On the rear-first descent of 3-step 175 x 235 mm stairs the friction required rises along a
branch to about 0.96 just before the branch ends near 1.217 m. The 1 mm sweep's stations see
it; the 5 mm sweep's (1.220 and 1.215 m, the snap-through between them) did not, and said the
robot descends. Now the branch's last state, which the sweep's follow verified, is added to the
5 mm sweep as a station: the two sweeps give the same verdict, for the same reason, at the same
place.
"""

from __future__ import annotations

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.design.envelope import staircase_terrain
from xxbot.statics.climb import climb
from xxbot.statics.result import SLIPS

RISE, RUN, COUNT = 0.175, 0.235, 3


@pytest.fixture(scope="module")
def sweeps():
    terrain = staircase_terrain(RISE, RUN, COUNT, "descend")
    return {step: climb(default_robot(), terrain, "descend", step) for step in (0.005, 0.001)}


def test_the_branch_end_that_slips_is_a_station_of_the_coarse_sweep(sweeps):
    coarse = sweeps[0.005]
    grid = {round(e.s, 6) for e in coarse.stations if abs(e.s * 200 - round(e.s * 200)) < 1e-6}
    added = [e for e in coarse.stations if round(e.s, 6) not in grid]
    assert len(added) == 1
    end = added[0]
    assert "the end of the branch" in end.solver
    assert end.success and end.audit.success  # a verified, ok equilibrium
    assert end.friction_required > coarse.mu_static
    # between the two stations of the sweep it was found between, in the order of travel
    k = coarse.stations.index(end)
    before, after = coarse.stations[k - 1], coarse.stations[k + 1]
    assert after.s < end.s < before.s  # rear first: towards -X
    assert after.jump is not None  # the snap-through that ends the branch
    assert before.friction_required <= coarse.mu_static


def test_both_sweeps_give_the_same_verdict_at_the_same_place(sweeps):
    coarse, fine = sweeps[0.005], sweeps[0.001]
    assert not coarse.success and not fine.success
    assert coarse.summary.first_failure[1] == fine.summary.first_failure[1] == SLIPS
    assert coarse.summary.first_failure[0] == pytest.approx(fine.summary.first_failure[0],
                                                            abs=0.003)
    # the state added lies on the fine sweep's branch: its friction between the fine stations'
    end = coarse.summary.first_failure[0]
    near = [e for e in fine.stations if abs(e.s - end) <= 0.0011 and e.jump is None]
    assert near
    assert np.max([e.friction_required for e in near]) == pytest.approx(
        coarse.summary.peak_friction, abs=0.03)
