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


@pytest.mark.slow
def test_default_descends_the_paper_staircase_rear_first():
    """In reverse (rear first, facing up the stairs: the quasi-static default descent) the
    default goes down the paper's staircase: from the top landing to the floor, the vertical
    terrain forces carrying the weight, lying along the flight on the stairs (the stairs'
    slope, 29.2 deg; the quasi-static descent is at 27-31 deg there), the motor holding the
    robot back (the sprocket turning backwards). About 77 s simulated, 5-9 s wall."""
    robot = default_robot()
    terrain = Terrain.staircase(0.14, 0.25, 4)
    res = simulate(robot, terrain, speed_deg_s=15.0, frame_dt=0, reverse=True)
    assert res.outcome == "climbed" and res.message.startswith("descended 4 steps"), res.message
    assert res.success and res.to_dict()["travel"] == "rear_first"
    assert all(v is None for v in res.events.values()) and not res.snapshots
    c = res.columns
    after = c["t_s"] > res.drive_start
    assert np.mean(c["Fz_total_N"][after]) == pytest.approx(robot.weight, rel=0.02)
    x = c["x_m"]
    assert x[after][0] > x[-1] + 1.0  # it went towards -X, down the flight
    # A down by the flight's height (to the suspension's and pitch's few cm: 581 mm measured)
    assert c["z_m"][after][0] - c["z_m"][-1] == pytest.approx(4 * 0.14, abs=0.04)
    on_stairs = after & (x > 1.2) & (x < 1.6)
    slope = np.degrees(np.arctan2(0.14, 0.25))
    assert np.median(c["pitch_deg"][on_stairs]) == pytest.approx(slope, abs=4.0)
    assert np.median(c["sprocket_speed_deg_s"][after]) < 0


def test_reverse_needs_steps_and_no_stop_after():
    from xxbot.errors import InputError

    with pytest.raises(InputError, match="reverse"):
        simulate(default_robot(), Terrain.flat(), reverse=True, duration=1.0)
    with pytest.raises(InputError, match="stop_after"):
        simulate(default_robot(), Terrain.staircase(0.14, 0.25, 4), reverse=True,
                 stop_after="first_step", duration=1.0)
