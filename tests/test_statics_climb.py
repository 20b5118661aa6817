"""The climb sweep: contract, step independence, descent, honest verdicts, bad input."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as hst

import xxbot.statics.climb as climb_module
from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.errors import InputError
from xxbot.statics.climb import NOT_LOWER, NOT_VERIFIED, _energy_released, climb, sweep_range
from xxbot.statics.equilibrium import ActiveSet, WarmStart
from xxbot.statics.result import EXTREME_TIE, OUTCOMES, first_extreme

ROBOT = default_robot()
STAIRS = Terrain.staircase(0.14, 0.25, 4)
SCHEMA = Path(__file__).resolve().parents[1] / ".." / "shared" / "contracts" / "climb.schema.json"


@pytest.fixture(scope="module")
def approach():
    """The approach to the first step, flat ground (5 mm steps)."""
    return climb(ROBOT, STAIRS, step=0.005, s_range=(0.38, 0.43))


def test_climb_json_matches_the_contract(approach):
    if not SCHEMA.exists():
        pytest.skip("shared/contracts/climb.schema.json not available")
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(SCHEMA.read_text())
    data = json.loads(json.dumps(approach.to_dict()))
    jsonschema.validate(data, schema)
    assert data["weight_N"] == pytest.approx(ROBOT.weight)
    assert len(data["stations"]) == len(approach.stations)


def test_every_station_audited(approach):
    for st in approach.stations:
        assert st.outcome in OUTCOMES
        assert st.audit.success, (st.s, st.audit.message)
        assert st.audit.max_relative_residual < 1e-6


def test_step_independence(approach):
    """1 mm and 5 mm sweeps agree at their common stations."""
    fine = climb(ROBOT, STAIRS, step=0.001, s_range=(0.38, 0.43))
    by_s = {round(st.s, 6): st for st in fine.stations}
    common = 0
    for st in approach.stations:
        other = by_s.get(round(st.s, 6))
        if other is None:
            continue
        common += 1
        np.testing.assert_allclose(st.q, other.q, atol=1e-7)
        assert st.track.tension_up == pytest.approx(other.track.tension_up, abs=1e-4)
    assert common >= 10


def test_sweep_range_covers_the_stairs():
    s0, s1 = sweep_range(ROBOT, STAIRS)
    front = max(w.center[0] + w.radius for w in ROBOT.wheels)
    rear = min(w.center[0] - w.radius for w in ROBOT.wheels)
    assert s0 + front < 1.5  # the whole robot before the first riser
    assert s1 + rear > 2.25  # the whole robot past the last riser
    assert abs(s0 / 0.01 - round(s0 / 0.01)) < 1e-9


def test_descent_runs_with_named_outcomes():
    res = climb(ROBOT, direction="descend", step=0.01, s_range=(0.38, 0.42), rear_first=False)
    assert res.direction == "descend" and not res.rear_first
    assert res.terrain.direction == "down"
    assert [st.s for st in res.stations] == pytest.approx([0.38, 0.39, 0.40, 0.41, 0.42])
    assert all(st.outcome in OUTCOMES for st in res.stations)
    assert res.stations[0].audit.success
    assert res.to_dict()["travel"] == "front_first"


def test_a_rear_first_sweep_runs_from_the_end_of_its_range_in_the_robot_frame():
    """Rear first (the default descent) the travelled terrain is mirrored into the robot's
    frame and the stations run from high s to low s."""
    res = climb(ROBOT, direction="descend", step=0.01, s_range=(2.30, 2.34))
    assert res.direction == "descend" and res.rear_first
    assert res.terrain.direction == "up"
    assert [st.s for st in res.stations] == pytest.approx([2.34, 2.33, 2.32, 2.31, 2.30])
    assert all(st.success for st in res.stations)  # on the top landing
    assert res.to_dict()["travel"] == "rear_first"
    assert res.message.startswith("descended:")
    with pytest.raises(InputError, match="rear_first"):
        climb(ROBOT, direction="descend", step=0.01, s_range=(2.30, 2.34), rear_first="yes")


def test_too_steep_stairs_give_an_honest_verdict():
    """300 mm risers, 150 mm goings (63 deg): the robot rears up the first riser until it
    tips backwards (measured: pitch 87 deg at 1.13 m, then a negative margin). The whole
    flight is swept (a window at the first riser failed only where Newton did, at two BLAS
    threads, not at one). At 20 mm (and at 10 and 5 mm) the sweep follows the robot onto the
    tipping stations; at 50 mm it reached them only by full Newton steps from the last pose
    that wandered for more than 40 iterations (measured 25 Dec, session 25: with
    ``equilibrium.OWN_POSE_FULL_STEPS`` those stations are "no equilibrium found")."""
    steep = Terrain.staircase(0.30, 0.15, 3)
    res = climb(ROBOT, steep, step=0.02)
    assert not res.success
    assert res.summary.n_failed >= 1
    assert "tips_backward" in {outcome for _s, outcome, _m in res.summary.failures}
    for _s, outcome, message in res.summary.failures:
        assert outcome in OUTCOMES and outcome != "ok"
        assert message
    assert "NOT" in str(res.summary)


@pytest.mark.parametrize("kwargs", [{"step": 0.0}, {"step": -0.005}, {"step": float("nan")},
                                    {"direction": "sideways"}, {"s_range": (1.0, 0.5)}])
def test_bad_climb_arguments(kwargs):
    with pytest.raises(InputError):
        climb(ROBOT, STAIRS, **kwargs)


@pytest.mark.parametrize("args", [(-0.14, 0.25, 4), (0.14, 0.25, 0), (0.14, -0.25, 4)])
def test_nonsense_stairs(args):
    with pytest.raises(InputError):
        Terrain.staircase(*args)


def test_step_independence_as_the_traction_builds_up():
    """Towards the first riser the traction, the tensions and the load split change at every
    station: 1 mm and 5 mm sweeps still agree where both are verified."""
    s_range = (0.55, 0.665)
    coarse = climb(ROBOT, STAIRS, step=0.005, s_range=s_range)
    fine = climb(ROBOT, STAIRS, step=0.001, s_range=s_range)
    by_s = {round(st.s, 6): st for st in fine.stations if st.success}
    common = 0
    for st in coarse.stations:
        other = by_s.get(round(st.s, 6))
        if other is None or not st.success:
            continue
        common += 1
        np.testing.assert_allclose(st.q, other.q, atol=1e-7)
        assert st.friction_required == pytest.approx(other.friction_required, abs=1e-6)
        assert st.track.tension_down == pytest.approx(other.track.tension_down, abs=1e-4)
    assert common >= 15
    # the stretch is not trivial: traction and tension grow along it
    mus = [st.friction_required for st in coarse.stations if st.success]
    assert max(mus) - min(mus) > 0.1




@dataclasses.dataclass(frozen=True)
class _Station:
    """The parts of an Equilibrium that the sweep's branch following and landing read."""

    s: float
    q: np.ndarray
    energy: float
    verified: bool = True
    message: str = "ok"
    extras: dict = dataclasses.field(default_factory=dict)
    active: tuple = ()
    edges: tuple = ()
    wheels: tuple = ()
    jump: object = None

    @property
    def audit(self):
        return SimpleNamespace(success=self.verified)

    @property
    def success(self):
        return self.verified

    @property
    def outcome(self):
        return "ok" if self.verified else "no_equilibrium"

    @property
    def pitch(self):
        return float(self.q[2])


def _station(s, energy, pitch=0.0, verified=True):
    q = np.zeros(9)
    q[0], q[2] = s, pitch
    st = _Station(s, q, energy, verified, "ok" if verified else "Newton did not converge")
    st.extras["warm"] = WarmStart(q, ActiveSet(), {})
    return st


def _quick(fake_solve):
    """A sub-step's first, full-step try (:func:`xxbot.statics.equilibrium.quick_solve`) by
    ``fake_solve``: its solution, or None where that is not verified."""
    def quick(solver, t, warm):
        e = fake_solve(solver, t, warm, allow_fallback=False)
        return e if e.audit.success else None
    return quick


# an old branch E = E0 + K s that ends at S_END; the next station is S_NEXT
E0, K, S_END, S_NEXT = 100.0, 500.0, 0.50, 0.51


def _advance_past_the_end(monkeypatch, fake_solve, minimum):
    """The sweep's step from S_END (the old branch E0 + K s, its last station) to S_NEXT with
    ``fake_solve`` for every Newton solve, ``minimum`` for every energy minimisation, no
    other track path and no overdamped fall (``_relaxed``)."""
    monkeypatch.setattr(climb_module, "solver_solve", fake_solve)
    monkeypatch.setattr(climb_module, "quick_solve", _quick(fake_solve))
    monkeypatch.setattr(climb_module, "quick_cold_solve",
                        lambda solver, s: fake_solve(solver, s, None, allow_fallback=False))
    monkeypatch.setattr(climb_module, "_minimum_from", lambda *a: minimum)
    monkeypatch.setattr(climb_module, "solve_other_paths", lambda *a, **k: None)
    monkeypatch.setattr(climb_module, "_relaxed", lambda *a: None)
    prev, before = _station(S_END, E0 + K * S_END), _station(S_END - 0.01, E0 + K * (S_END - 0.01))
    # every solve is faked: the solver only holds the landing's limit of full Newton steps
    solver = SimpleNamespace(iterations_at_most=lambda **limits: contextlib.nullcontext())
    return climb_module._advance(solver, prev, S_NEXT, 0.01, 0, before)


@pytest.mark.parametrize("minimum, lower", [
    (None, False),                                     # only a higher equilibrium nearby
    (_station(S_NEXT, E0 + K * S_NEXT - 7.0, -0.3), True),  # a lower one from the minimum
    (_station(S_NEXT, E0 + K * S_NEXT - 7.0, -0.3, verified=False), False),
])
def test_a_snap_through_that_does_not_fall_to_a_lower_state_says_so(monkeypatch, minimum,
                                                                     lower):
    """The branch ends; the nearest equilibrium at the next station is 5 J above the old branch
    (extrapolated along dE/ds = K): the landing prefers a verified lower one where the energy
    minimisation finds it (energy released 7 J), and otherwise reports the jump with its
    negative energy released and says that no lower equilibrium was found."""
    higher = _station(S_NEXT, E0 + K * S_NEXT + 5.0, 0.3)

    def fake_solve(solver, t, warm, allow_fallback=True):
        if t <= S_END + 1e-12:
            return _station(t, E0 + K * t)
        return higher if t == S_NEXT else _station(t, 0.0, verified=False)

    eq, jump = _advance_past_the_end(monkeypatch, fake_solve, minimum)
    assert jump is not None and jump.s_before == S_END and jump.s_after == S_NEXT
    if lower:
        assert eq is minimum
        assert jump.energy_released == pytest.approx(7.0)
        assert NOT_LOWER not in jump.where
    else:
        assert eq is higher
        assert jump.energy_released == pytest.approx(-5.0)
        assert NOT_LOWER in jump.where


def test_no_snap_through_without_a_verified_landing(monkeypatch):
    """Where no verified equilibrium is found past the end of the branch, the station is a
    failure that says so, not a snap-through."""
    def fake_solve(solver, t, warm, allow_fallback=True):
        if t <= S_END + 1e-12:
            return _station(t, E0 + K * t)
        return _station(t, 0.0, 0.2, verified=False)

    eq, jump = _advance_past_the_end(monkeypatch, fake_solve, None)
    assert jump is None
    assert not eq.audit.success
    assert NOT_VERIFIED in eq.message

def test_the_robot_lands_where_the_branch_ends_not_at_the_next_station(monkeypatch):
    """The branch ends at S_END. Just past it the robot lands on a branch pitched +0.3 rad (10 J
    lower), which goes on to S_NEXT; Newton at S_NEXT itself from the old branch's last pose
    would reach another equilibrium (pitched -0.3 rad, also lower). The robot falls where the
    branch ends: the sweep lands just past S_END and follows that landing to S_NEXT."""
    def landed(t):
        st = _station(t, E0 + K * t - 10.0, 0.3)
        st.extras["warm"].lam["branch"] = "landed"
        return st

    far = _station(S_NEXT, E0 + K * S_NEXT - 8.0, -0.3)
    calls = []

    def fake_solve(solver, t, warm, allow_fallback=True):
        calls.append(t)
        if warm is not None and warm.lam.get("branch") == "landed":
            return landed(t)  # the landing's branch goes on
        if t <= S_END + 1e-12:
            return _station(t, E0 + K * t)
        if t <= S_END + 2 * climb_module._min_substep(0.01):
            return landed(t)
        return far if t == S_NEXT else _station(t, 0.0, verified=False)

    eq, jump = _advance_past_the_end(monkeypatch, fake_solve, None)
    assert eq.s == S_NEXT and eq.pitch == pytest.approx(0.3)
    assert jump is not None and jump.s_before == S_END and jump.s_after == S_NEXT
    # the energies are compared just past the end, where both branches exist
    assert jump.energy_released == pytest.approx(10.0)
    assert any(S_END < t < S_END + 0.002 for t in calls)


def test_a_landing_whose_branch_ends_too_falls_on_from_its_end(monkeypatch):
    """The branch ends at S_END; the robot lands just past it on a branch pitched +0.3 rad
    (10 J lower) that itself ends 3 mm further on; from there it falls again, onto a branch
    pitched +0.5 rad (20 J below the old one) that goes on to S_NEXT. The sweep follows the
    falls where they happen (as a finer sweep would) and reports one snap-through releasing
    both drops, not the other equilibrium Newton reaches at S_NEXT from the old branch."""
    first_end = S_END + 0.003

    def on(t, pitch, drop, branch):
        st = _station(t, E0 + K * t - drop, pitch)
        st.extras["warm"].lam["branch"] = branch
        return st

    far = _station(S_NEXT, E0 + K * S_NEXT - 8.0, -0.3)

    def fake_solve(solver, t, warm, allow_fallback=True):
        branch = None if warm is None else warm.lam.get("branch")
        if branch == "second" or (branch == "first" and t > first_end + 1e-12):
            return on(t, 0.5, 20.0, "second")
        if branch == "first" or S_END + 1e-12 < t <= S_END + 2 * climb_module._min_substep(0.01):
            return on(t, 0.3, 10.0, "first")
        if t <= S_END + 1e-12:
            return _station(t, E0 + K * t)
        return far if t == S_NEXT else _station(t, 0.0, verified=False)

    eq, jump = _advance_past_the_end(monkeypatch, fake_solve, None)
    assert eq.s == S_NEXT and eq.pitch == pytest.approx(0.5)
    assert jump is not None and jump.s_before == S_END and jump.s_after == S_NEXT
    assert jump.energy_released == pytest.approx(20.0)


def test_a_branch_is_followed_down_to_the_smallest_sub_step(monkeypatch):
    """The halved sub-steps reach step / 16 itself: between the 5 mm sweep's stations 1.180
    and 1.185 m (0.38 m + k 5 mm), half the gap halved three times is a hair below 0.005 / 16
    in floating point, and that last sub-step used to be skipped."""
    step = 0.005
    s0, s1 = 0.38 + step * 160, 0.38 + step * 161
    assert (s1 - s0) / 16 < climb_module._min_substep(step)
    last = s0 + climb_module._min_substep(step)

    def fake_solve(solver, t, warm, allow_fallback=True):
        return _station(t, E0 + K * t, verified=t <= last + 1e-12)

    monkeypatch.setattr(climb_module, "solver_solve", fake_solve)
    monkeypatch.setattr(climb_module, "quick_solve", _quick(fake_solve))
    at, reached, _ = climb_module._follow(None, _station(s0, E0 + K * s0), None, s1,
                                          climb_module._min_substep(step), 100)
    assert at is None
    assert reached.s == pytest.approx(last, abs=1e-6)


def test_energy_released_is_compared_at_the_same_station():
    """Closed form: on an old branch E = E0 + k s (the drive's work k per metre), the energy
    released at a later station is E0 + k s_after - E_after; a landing that is not a verified
    equilibrium has no energy released."""
    def station(s, energy, ok=True):
        return SimpleNamespace(s=s, energy=energy, audit=SimpleNamespace(success=ok))

    e0, k = 200.0, 300.0
    before, end = station(0.5, e0 + k * 0.5), station(0.6, e0 + k * 0.6)
    after = station(0.61, 380.0)
    assert _energy_released(before, end, after) == pytest.approx(e0 + k * 0.61 - 380.0)
    # without the station before, the old branch is taken as flat
    assert _energy_released(None, end, after) == pytest.approx(e0 + k * 0.6 - 380.0)
    assert math.isnan(_energy_released(before, end, station(0.61, 380.0, ok=False)))


@pytest.fixture(scope="module")
def two_steps():
    terrain = Terrain.staircase(0.14, 0.25, 2)
    return terrain, climb(ROBOT, terrain, "ascend", 0.005)


@pytest.mark.parametrize("s", [1.05, 1.2])
def test_a_station_the_robot_is_driven_to_is_the_climbs_station(two_steps, s):
    """Where putting the robot down at a station fails (measured 24 Dec at 1.05 and 1.2 m of
    two 140 x 250 mm steps: Newton did not converge from the energy minimum), solve_station
    drives it there (climb.settle: the ascent from the flat ground before the stairs); that
    state is the 5 mm climb's at the same station, and a verified, standing equilibrium."""
    from xxbot.statics.climb import settle
    from xxbot.statics.equilibrium import solve_station

    terrain, full = two_steps
    at = next(e for e in full.stations if abs(e.s - s) < 1e-9)
    driven = settle(ROBOT, terrain, s)
    assert driven is not None and driven.success and driven.s == s
    assert "reached by the ascent from s = " in driven.solver
    np.testing.assert_allclose(driven.q, at.q, atol=1e-12)
    eq = solve_station(ROBOT, terrain, s)
    assert eq.success and eq.audit.success
    if "reached by the ascent" in eq.solver:  # the robot put down at s did not stand
        np.testing.assert_array_equal(eq.q, driven.q)
    assert not solve_station(ROBOT, terrain, s, settle=False).success or "ascent" not in eq.solver


def test_settle_needs_room_before_the_station():
    from xxbot.statics.climb import settle, sweep_range

    s0, _ = sweep_range(ROBOT, STAIRS)
    assert settle(ROBOT, STAIRS, s0) is None


def test_step_independence_where_the_branch_is_steep():
    """Issue 3 item 5, where the front wheel W3 lifts off the first step (x_A 0.807-0.814 m):
    an angle changes there by 0.02 rad over the 5 mm sweep's smallest sub-step, faster than
    the sub-step continuity test allows. The secant rule (``_on_secant``) follows the branch on,
    as the 1 mm sweep's finer sub-steps do; without it the 5 mm sweep reports a snap-through
    at 0.8069 m and stands 0.76 rad away from the 1 mm sweep at 0.810 m (measured 24 Dec)."""
    s_range = (0.72, 0.82)  # both land at 0.774-0.775 m as the whole sweeps do
    coarse = climb(ROBOT, STAIRS, step=0.005, s_range=s_range)
    fine = climb(ROBOT, STAIRS, step=0.001, s_range=s_range)
    by_s = {round(st.s, 6): st for st in fine.stations}
    for st in coarse.stations:
        other = by_s[round(st.s, 6)]
        assert st.success and other.success, st.s
        np.testing.assert_allclose(st.q, other.q, atol=1e-6, err_msg=f"s = {st.s:.3f} m")
    at = {round(st.s, 6): st for st in coarse.stations}[0.81]
    # on the steep branch (W3 off the step), not yet fallen onto W3 and W4
    assert "W3@chain2" not in at.active
    assert not any(0.805 < j.s_after <= 0.81 for j in coarse.jumps)


def test_the_secant_rule_reads_the_branch_through_its_two_last_stations():
    """``_on_secant``: a solution on the line through the branch's two last stations is on the
    branch however far it moved; one off that line by more than the tolerance (an angle or
    z_A) is not; without a verified station before the last one there is no secant."""
    on = climb_module._on_secant
    tol = climb_module.SECANT_ANGLE_TOL

    def station(s, q, verified=True):
        return SimpleNamespace(s=s, q=np.asarray(q, dtype=float),
                               audit=SimpleNamespace(success=verified))

    slope = np.array([1.0, 0.5, 80.0, -60.0, 0.0, 10.0, 0.0, 0.0, 0.0])  # steep: 80 rad/m
    q_b = np.zeros(9)
    b, a = station(0.800, q_b), station(0.801, q_b + 0.001 * slope)
    e = station(0.802, q_b + 0.002 * slope)
    assert on(a, b, e)  # 0.08 rad moved in 1 mm, on the line
    off = e.q.copy()
    off[3] += 1.1 * tol
    assert not on(a, b, station(0.802, off))
    off = e.q.copy()
    off[1] += 1.1 * climb_module.SECANT_Z_TOL
    assert not on(a, b, station(0.802, off))
    off = e.q.copy()
    off[3] += 0.9 * tol
    assert on(a, b, station(0.802, off))
    assert not on(a, None, e)
    assert not on(a, station(0.800, q_b, verified=False), e)
    assert not on(a, station(0.801, q_b), e)  # no secant through one station


def test_descent_step_independence_past_a_kink():
    """Issue 3 item 5 on the rear-first descent: past a kink of the branch at x_A = 0.7669 m
    the 5 mm sweep's smallest sub-step (0.31 mm) lies 0.02 rad off the last station and off the
    secant, which spans the kink. Looking once more at half that sub-step, as ``_follow`` does
    after a verified solution off the branch, follows the branch on as the 1 mm sweep does;
    without it the 5 mm sweep lands at 0.765 m on another state, 0.47 J lower (measured 24 Dec,
    also on the whole descent)."""
    stairs = climb_module.default_staircase("descend")
    s_range = (0.75, 0.78)
    coarse = climb(ROBOT, stairs, "descend", 0.005, s_range=s_range)
    fine = climb(ROBOT, stairs, "descend", 0.001, s_range=s_range)
    by_s = {round(st.s, 6): st for st in fine.stations}
    assert len(coarse.stations) == 7
    for st in coarse.stations:
        other = by_s[round(st.s, 6)]
        assert st.success and other.success, st.s
        np.testing.assert_allclose(st.q, other.q, atol=1e-6, err_msg=f"s = {st.s:.3f} m")


def test_a_landing_does_not_depend_on_round_off(monkeypatch):
    """Issue 3 item 5 on the rear-first descent: where its branch ends at x_A = 0.9880 m (the
    1 mm sweep from 1.17 m), the landing from the last pose and from that pose with every DOF
    and multiplier changed by 1e-13 (relative, as another BLAS or thread count changes them)
    is the same equilibrium, 1.13 J below the old branch: the robot's overdamped fall under
    the station's own forces (``_relaxed``). Measured 24 Dec: before the fall was a landing
    candidate, SLSQP's energy minimum from the last pose pitched by -3 deg was taken there,
    and the same six perturbations landed 1.13, 2.92 or 5.25 J below the old branch, up to
    0.40 rad apart (docs/climb.md)."""
    landings = []
    land = climb_module._land

    def spy(solver, end, before, s, step, seen=(), **kwargs):
        out = land(solver, end, before, s, step, seen, **kwargs)
        landings.append((solver, end, before, s, step, out))
        return out

    monkeypatch.setattr(climb_module, "_land", spy)
    stairs = climb_module.default_staircase("descend")
    climb(ROBOT, stairs, "descend", 0.001, s_range=(0.975, 1.17))
    solver, end, before, s, step, out = next(c for c in landings if abs(c[1].s - 0.988) < 1e-3)
    assert out[0].success and out[2] == pytest.approx(1.132, abs=0.005)
    warm = end.extras["warm"]
    for seed in range(3):
        rng = np.random.default_rng(seed)
        q = warm.q * (1.0 + 1e-13 * rng.choice((-1.0, 1.0), 9))
        lam = {k: v * (1.0 + 1e-13 * rng.choice((-1.0, 1.0))) for k, v in warm.lam.items()}
        shaken = dataclasses.replace(end, q=q.copy(),
                                     extras={"warm": WarmStart(q, warm.active.copy(), lam)})
        solver.forget_solves()
        again = land(solver, shaken, before, s, step)
        assert again[0].success, again[0].message
        np.testing.assert_allclose(again[0].q, out[0].q, atol=1e-9, err_msg=f"seed {seed}")
        assert again[2] == pytest.approx(out[2], abs=1e-9)


def test_the_summary_reads_the_records_as_the_objects_say():
    """summarize takes the peak spring force from each station's reported record where it has
    one: the same summary as from the spring objects (copies made with dataclasses.replace
    carry the objects and no record)."""
    from xxbot.statics.climb import climb, summarize

    res = climb(default_robot(), Terrain.staircase(0.14, 0.25, 4), "ascend", 0.005,
                s_range=(0.75, 0.86))
    assert sum(e.reported is not None for e in res.stations) > len(res.stations) // 2
    copies = [dataclasses.replace(e) for e in res.stations]
    assert all(e.reported is None for e in copies)
    assert summarize(res.stations) == summarize(copies)


@given(hst.lists(hst.floats(-1e6, 1e6), min_size=1, max_size=30), hst.booleans())
@example([-2.349e-275, 1e-09], True)
def test_an_extreme_is_reported_at_its_first_station(values, largest):
    """A sweep's extremes (statics.result.first_extreme): the first value within EXTREME_TIE
    of the largest (smallest), so that copies of one state one step of a regular flight apart, equal
    to round-off, give one station whatever their last digits."""
    k = first_extreme(values, largest)
    best = max(values) if largest else min(values)
    tie = EXTREME_TIE * max(1.0, abs(best))
    # a value on the edge of the tie may fall either side by the rounding of ``best - tie``
    # against that of ``v - best`` (hypothesis found [-2.349e-275, 1e-09]: |v - best| rounds
    # to the tie, v lies below best - tie = 0): the edge is a few ulps of best wide
    edge = 1e-6 * tie
    assert abs(values[k] - best) <= tie + edge
    assert all(abs(v - best) > tie - edge for v in values[:k])
    # a later copy of the extreme, beyond it by round-off, does not move it (unless a value
    # lies on the edge of the tie, which the copy's last digits then decide)
    bumped = [*values, best + (1e-15 * max(1.0, abs(best)) if largest
                              else -1e-15 * max(1.0, abs(best)))]
    if all(abs(abs(v - best) - tie) > 1e-3 * tie for v in values):
        assert first_extreme(bumped, largest) == k
