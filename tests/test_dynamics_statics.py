"""Two models, one answer (issue 4 item 6): the dynamic climb of the paper's staircase at a slow
sprocket speed (5 deg/s, a third of the paper's) agrees with the quasi-static solution at the
same station at the configurations of Figure 6 where the statics verifies, within the measured
tolerances of :class:`xxbot.dynamics.compare.Tolerances` (docs/dynamics.md "Two models, one
answer"); and the comparison itself fails where it should (synthetic snapshots).

One simulation (settle, then 5 deg/s up to the third-step configuration: about 175 s
simulated, 20-30 s of wall time) shared by the module.
"""

from __future__ import annotations

import math
import types

import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.dynamics.compare import (
    MIN_CONFIGURATIONS,
    SLOW_SPEED_DEG_S,
    Tolerances,
    compare_with_statics,
    link_period,
    slow_comparison,
)
from xxbot.dynamics.simulate import EVENTS
from xxbot.errors import InputError

ROBOT = default_robot()
STAIRS = Terrain.staircase(0.14, 0.25, 4)


@pytest.fixture(scope="module")
def slow():
    pytest.importorskip("mujoco")
    return slow_comparison(ROBOT, STAIRS)


@pytest.mark.slow
def test_slow_climb_reaches_the_four_configurations(slow):
    res = slow.simulation
    assert res.outcome == "timeout" and "third step" in res.message, res.message
    assert all(res.events[e] is not None for e in EVENTS), res.events
    # each snapshot averages one link-passing period (the chain's polygon ripple)
    assert link_period(res.info.n_teeth, SLOW_SPEED_DEG_S) == pytest.approx(
        2 * math.pi / (res.info.n_teeth * math.radians(5.0)))


@pytest.mark.slow
def test_vertical_terrain_forces_carry_the_weight(slow):
    res = slow.simulation
    W = ROBOT.weight
    assert res.residuals["mean_vertical_force_over_weight"] == pytest.approx(1.0, abs=0.02)
    for e in EVENTS:
        assert res.snapshots[e]["Fz_total_N"] == pytest.approx(W, rel=0.02), e


@pytest.mark.slow
def test_dynamics_agrees_with_statics_at_the_configurations(slow):
    """Pitch, springs, the wheels' and the edges' shares of the load and the tensions within the
    stated tolerances wherever the statics verifies, and at least MIN_CONFIGURATIONS (3 of 4)
    configurations compared (measured: all four in this run; with the spawn moved by 1 mm, or
    at 3 or 7.5 deg/s, the statics finds no consistent track path near the first step)."""
    assert len(slow.compared) >= MIN_CONFIGURATIONS, slow.message
    assert "flat_ground" in slow.compared
    assert slow.success, slow.message
    quantities = {r.quantity for r in slow.rows}
    assert {"pitch_deg", "wheel_share", "edge_share", "T_up_N", "T_down_N"} <= quantities
    # every spring compared at every compared configuration (by force or, on a stop, length)
    for e in slow.compared:
        springs = {r.quantity[-3] for r in slow.rows if r.event == e
                   and (r.quantity.startswith("F_el") or r.quantity.startswith("L"))}
        assert springs == {"1", "2", "3", "4"}, (e, springs)
    df = slow.to_dataframe()
    assert df["ok"].all() and len(df) == len(slow.rows)


# ----------------------------------------------------------------- the comparison's own logic
def _fake(statics_ok=(True, True, True, True), pitch_off=0.0, t_down_off=0.0):
    """A dynamic result whose snapshots equal a hand-made statics (springs on the elastic
    range, the load on two wheels and one edge), and that statics."""
    W = ROBOT.weight
    snaps, stat = {}, {}
    for e, ok in zip(EVENTS, statics_ok, strict=True):
        s = {"pitch_deg": 10.0 + pitch_off, "Fz_total_N": W, "N3_N": 0.3 * W, "N4_N": 0.0,
             "N5_N": 0.0, "N6_N": 0.0, "N7_N": 0.0, "N8_N": 0.3 * W, "N_C1_N": 0.4 * W,
             "N_C2_N": 0.0, "T_up_N": 500.0, "T_down_N": 900.0 + t_down_off}
        st = {"_success": ok, "_message": "ok" if ok else "no equilibrium", "_pitch_deg": 10.0,
              "_N_wheels_N": 0.6 * W, "_N_edges_N": 0.4 * W, "_Fz_N": W, "T_up": 500.0,
              "T_down": 900.0}
        for i in range(1, 5):
            sp = ROBOT.spring(f"S{i}")
            L = 0.5 * (sp.max_length + sp.min_length)
            F = sp.preload + sp.stiffness * (sp.max_length - L)
            s[f"L{i}_m"], s[f"F_el{i}_N"] = L, F
            st[f"_L{i}_m"], st[f"F_el{i}"], st[f"_stop_force{i}_N"] = L, F, 0.0
        snaps[e], stat[e] = s, st
    res = types.SimpleNamespace(snapshots=snaps, info=types.SimpleNamespace(robot=ROBOT),
                                residuals={"mean_vertical_force_over_weight": 1.0})
    return res, stat


def test_identical_snapshots_agree():
    res, stat = _fake()
    a = compare_with_statics(res, stat)
    assert a.success and a.compared == list(EVENTS), a.message
    assert all(abs(r.difference) < 1e-9 for r in a.rows)


def test_a_difference_beyond_its_tolerance_is_named():
    tol = Tolerances()
    res, stat = _fake(pitch_off=1.1 * tol.pitch_deg)
    a = compare_with_statics(res, stat)
    assert not a.success and "pitch_deg" in a.message
    res, stat = _fake(t_down_off=0.9 * tol.tension_W * ROBOT.weight)
    assert compare_with_statics(res, stat).success


def test_too_few_verified_configurations_fail():
    res, stat = _fake(statics_ok=(True, False, False, True))
    a = compare_with_statics(res, stat)
    assert not a.success and "only 2 of 4" in a.message
    assert set(a.not_compared) == {"first_step", "second_step"}
    assert compare_with_statics(res, stat, min_configurations=2).success


def test_a_spring_on_its_stop_is_compared_by_length():
    res, stat = _fake()
    sp = ROBOT.spring("S4")
    for e in EVENTS:  # statics on the top-out stop, the dynamics 3 mm below it
        stat[e]["_L4_m"], stat[e]["_stop_force4_N"] = sp.max_length, -40.0
        res.snapshots[e]["L4_m"] = sp.max_length - 0.003
    a = compare_with_statics(res, stat)
    assert a.success, a.message
    assert {r.quantity for r in a.rows if r.quantity.endswith("4_m") or "el4" in r.quantity} \
        == {"L4_m"}


@pytest.mark.parametrize("field", ["pitch_deg", "share", "vertical_sum"])
def test_bad_tolerance_names_the_field(field):
    with pytest.raises(InputError) as exc:
        Tolerances(**{field: -1.0})
    assert exc.value.field == field


def test_stop_after_must_be_a_step_configuration():
    pytest.importorskip("mujoco")
    from xxbot.dynamics.simulate import simulate

    with pytest.raises(InputError) as exc:
        simulate(ROBOT, STAIRS, stop_after="flat_ground")
    assert exc.value.field == "stop_after"
