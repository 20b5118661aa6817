"""The two models' verdicts on staircases far from the envelope's boundary: the quasi-static
climb (``xxbot climb``'s 5 mm sweep) and the dynamic simulation (``xxbot simulate``'s scenario)
say the same, as ``xxbot envelope --validate-dynamics`` compares them (docs/design.md, "The
envelope against the dynamic simulation").

Chosen where neither model is near a limit (measured 25 Dec with the default design, 3 steps):
130 x 270 mm climbs both ways (quasi-static peak friction 0.63; the dynamics climbs with the
terrain's friction at 0.8, 0.9 and 1.0), 190 x 200 mm fails both ways (quasi-static friction
required 1.87 > mu_s; the dynamics stalls at the first riser at 0.9, 1.0 and 1.2). About 10 s
of wall time.
"""

from __future__ import annotations

import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain

pytest.importorskip("mujoco")


@pytest.mark.slow
@pytest.mark.parametrize(("rise", "run", "climbs"), [(0.13, 0.27, True), (0.19, 0.20, False)])
def test_both_models_give_the_same_verdict_away_from_the_boundary(rise, run, climbs):
    from xxbot.dynamics.simulate import simulate
    from xxbot.statics.climb import climb

    robot = default_robot()
    terrain = Terrain.staircase(rise, run, 3)
    statics = climb(robot, terrain, step=0.005)
    assert statics.summary.climbed is climbs, statics.summary.first_failure
    dynamics = simulate(robot, terrain, frame_dt=0.0)
    assert (dynamics.outcome == "climbed") is climbs, dynamics.message
    if not climbs:  # both fail for a reason of their own, not an error
        assert dynamics.outcome == "stalled", dynamics.message
