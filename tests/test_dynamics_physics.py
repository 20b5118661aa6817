"""Physics of the dynamic model on flat ground and on a slope: the terrain carries the weight,
the track drives at the sprocket speed, the friction holds on 25 degrees without creep, and the
quasi-static solution agrees in the thin-belt limit (docs/dynamics.md, "Two models")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.dynamics.model import SimConfig
from xxbot.dynamics.simulate import simulate

pytest.importorskip("mujoco")

ROBOT = default_robot()
FLAT = Terrain.flat(8.0, x_start=-1.0)


@pytest.fixture(scope="module")
def flat_drive():
    return simulate(ROBOT, FLAT, speed_deg_s=15.0, duration=11.0, settle_time=1.5, frame_dt=0)


def test_terrain_carries_the_weight(flat_drive):
    c = flat_drive.columns
    after = c["t_s"] > 1.0
    mean = float(np.mean(c["Fz_total_N"][after]))
    assert mean == pytest.approx(ROBOT.weight, rel=0.02)
    # the channels add up to the total (every contact is assigned to exactly one channel)
    parts = sum(c[f"N{i}_N"] for i in range(3, 9)) + c["N_span_N"]
    assert np.allclose(parts, c["Fz_total_N"], atol=1e-6)


def test_drives_at_the_sprocket_speed(flat_drive):
    """Positive drive: the track advances one link per tooth, so A's average speed is
    omega * n_teeth * chord / (2 pi), within 10 % over two whole link periods (the motion
    ripples at the link period: the polygon effect at the small wheels). Measured from t = 5 s:
    the tuned default (front-heavy) needs a few seconds after the drive starts to reach speed
    (20.8, 24.2, 25.2 mm/s over two periods from t = 3, 5, 7 s; target 25.6 mm/s)."""
    c = flat_drive.columns
    info = flat_drive.info
    period = 2 * math.pi / (info.n_teeth * math.radians(15.0))
    sel = (c["t_s"] >= 5.0) & (c["t_s"] <= 5.0 + 2 * period)
    t, x = c["t_s"][sel], c["x_m"][sel]
    v = (x[-1] - x[0]) / (t[-1] - t[0])
    pitch_radius = info.n_teeth * info.layout.chord / (2 * math.pi)
    assert v == pytest.approx(math.radians(15.0) * pitch_radius, rel=0.10)
    assert np.mean(c["sprocket_speed_deg_s"][sel]) == pytest.approx(15.0, rel=0.02)


def test_track_stays_closed_and_on_the_ground(flat_drive):
    # the loop closure is a soft constraint (solref 0.002 s): its error grows with the tension
    # (measured 1.9 mm and 5.3 mm on flat ground for two versions of the default design)
    assert flat_drive.residuals["max_closure_error_m"] < 8e-3
    # soft contacts sink in proportion to the load: 4.58 mm measured with the tuned default,
    # whose front bogie carries 818 of the 1079 N on the flat (docs/dynamics.md)
    assert flat_drive.residuals["max_penetration_m"] < 5e-3
    assert flat_drive.outcome == "timeout" and flat_drive.success  # flat: ran to the end


def test_motor_torque_is_the_tension_difference(flat_drive):
    """Sprocket balance: C = r1 (T_down - T_up) (eq. 18), on average while driving."""
    c = flat_drive.columns
    sel = c["t_s"] > 2.5
    r1 = flat_drive.info.sprocket_rim_radius
    lhs = float(np.mean(c["motor_torque_Nm"][sel]))
    rhs = float(np.mean(c["T_down_N"][sel] - c["T_up_N"][sel])) * r1
    assert abs(lhs - rhs) < 0.02 * ROBOT.weight * r1


def test_parked_on_25_degree_slope_does_not_creep():
    """Table 4 friction approximated by a hard Coulomb cone (elliptic + noslip): parked on a
    25 degree slope with the motor holding, after the suspension has settled (6 s: the load
    shifts to the rear arm), A and the track links on the ground creep less than 3 mm in the
    next 10 s (measured: about 1.5 mm and 0.3 mm)."""
    cfg = SimConfig(slope=math.radians(25.0))
    res = simulate(ROBOT, FLAT, speed_deg_s=0.0, duration=16.0, settle_time=1.0, frame_dt=1.0,
                   config=cfg)
    c = res.columns
    i0 = int(np.searchsorted(c["t_s"], 6.0))
    assert c["t_s"][-1] - c["t_s"][i0] >= 9.9
    creep = math.hypot(c["x_m"][-1] - c["x_m"][i0], c["z_m"][-1] - c["z_m"][i0])
    assert creep < 3e-3, f"A crept {creep * 1e3:.2f} mm"
    f0 = next(f for f in res.frames if f["t"] >= 6.0)
    f1 = res.frames[-1]
    on_ground = f0["links"][:, 1] < f0["links"][:, 1].min() + 0.02
    slide = np.mean(f1["links"][on_ground, 0] - f0["links"][on_ground, 0])
    assert abs(slide) < 3e-3, f"track slid {slide * 1e3:.2f} mm"


def test_agrees_with_statics_in_the_thin_belt_limit():
    """Slow drive (3 deg/s) on flat ground with 90 links and no grousers (the statics' thin belt)
    against :func:`solve_station` at the same x_A: pitch within 1 deg, spring forces within
    0.15 W (a spring on a stop: its length within 2 mm), wheel loads within 0.06 W, tensions
    within 0.1 W (measured: docs/dynamics.md)."""
    from xxbot.statics.equilibrium import solve_station
    from xxbot.statics.output import station_quantities, terrain_corners

    robot = ROBOT.with_values(**{"track.grouser_height": 0.0})
    # stiff loop closures (2 sub-chains, solimp 0.999): the soft connects otherwise stretch the
    # loop by millimetres under tension, which the tensioner turns into tension differences
    cfg = SimConfig(n_links=90, chain_segments=2, connect_solimp=(0.999, 0.9999, 0.001))
    res = simulate(robot, FLAT, speed_deg_s=3.0, duration=5.0, settle_time=2.0, frame_dt=0,
                   config=cfg)
    c = res.columns
    sel = c["t_s"] > 3.0
    mean = {k: float(np.mean(v[sel])) for k, v in c.items()}
    eq = solve_station(robot, FLAT, mean["x_m"])
    # a verified equilibrium; a spring resting on its bump stop is a state, not a failure here
    assert eq.audit.success and eq.outcome in ("ok", "spring_bottomed_out"), eq.message
    st = station_quantities(eq.to_dict(), terrain_corners(FLAT.polyline))
    W = robot.weight
    assert abs(mean["pitch_deg"] - math.degrees(eq.q[2])) < 1.0
    springs = {sp["name"]: sp for sp in eq.to_dict()["springs"]}
    for i in range(1, 5):
        sp = springs[f"S{i}"]
        if sp.get("stop_force_N"):  # on a stop: the statics adds the stop's reaction;
            # compare the state instead (the dynamic spring rests on the same stop)
            assert abs(mean[f"L{i}_m"] - sp["length_m"]) < 2e-3, i
        else:
            assert abs(mean[f"F_el{i}_N"] - st[f"F_el{i}"]) < 0.15 * W, i
    for i in range(3, 9):
        assert abs(mean[f"N{i}_N"] - st[f"N{i}"]) < 0.06 * W, i
    assert abs(mean["T_up_N"] - st["T_up"]) < 0.10 * W
    assert abs(mean["T_down_N"] - st["T_down"]) < 0.10 * W
    assert mean["Fz_total_N"] == pytest.approx(W, rel=0.02)
