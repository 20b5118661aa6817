"""The default scenario on the paper's staircase (140 x 250 mm x 4 at 15 deg/s): whatever its
outcome, it is a named one, the vertical terrain forces carry the weight, and the motor torque
peaks after the front meets the staircase (as in the paper's Figure 7). Marked slow: about
95 s simulated (the default climbs: the landing at 94.48 s with e5568ff, docs/dynamics.md),
10-17 s of wall time.
"""

from __future__ import annotations

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.dynamics.simulate import simulate

pytest.importorskip("mujoco")

OUTCOMES = {"climbed", "tipped_over", "stalled", "derailed", "diverged", "timeout"}


@pytest.mark.slow
def test_default_scenario_on_the_paper_staircase():
    robot = default_robot()
    terrain = Terrain.staircase(0.14, 0.25, 4)
    res = simulate(robot, terrain, speed_deg_s=15.0, frame_dt=0)
    assert res.outcome in OUTCOMES and res.message
    assert res.outcome != "diverged", res.message
    c = res.columns
    after = c["t_s"] > res.drive_start
    assert np.mean(c["Fz_total_N"][after]) == pytest.approx(robot.weight, rel=0.02)
    # the robot drove onto the staircase
    touched = np.nonzero(after & (c["off_floor_N"] > 1.0))[0]
    assert len(touched)
    t_touch = c["t_s"][touched[0]]
    assert res.events["flat_ground"] is not None and res.events["flat_ground"] < t_touch
    # Figure 7: the torque (0.5 s moving mean: the tooth/link ripple averaged out) is largest
    # once the front meets the step, well above its level on the flat
    n = 25
    tau = np.convolve(c["motor_torque_Nm"], np.ones(n) / n, mode="same")
    flat = after & (c["t_s"] < t_touch - 0.5)
    late = after & (c["t_s"] >= t_touch)
    assert tau[late].max() > 2.0 * np.abs(tau[flat]).max()
    assert c["t_s"][np.argmax(np.where(after, tau, -np.inf))] >= t_touch
    assert res.residuals["max_closure_error_m"] < 0.01
    # the loop's CPU time is reported beside its wall time (a process never gets more CPU
    # seconds than wall seconds on one thread)
    d = res.to_dict()
    assert 0 < res.cpu_time <= res.wall_time * 1.05 + 0.05
    assert d["real_time_factor_cpu"] == pytest.approx(res.sim_time / res.cpu_time)
