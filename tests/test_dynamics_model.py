"""The generated MuJoCo model: structure and invariants against the description (no stepping
beyond a few ms), the track layout, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.description.io import default_robot
from xxbot.description.robot import ARM_NAMES, SPRING_NAMES
from xxbot.description.terrain import Terrain
from xxbot.dynamics.layout import chain_layout
from xxbot.dynamics.model import ARM_PARENT, SPRING_ARM, SimConfig, build_model, compile_model
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics, arm_rotations

mujoco = pytest.importorskip("mujoco")

ROBOT = default_robot()
FLAT = Terrain.flat(6.0, x_start=-1.0)
STAIRS = Terrain.staircase(0.14, 0.25, 4)


@pytest.fixture(scope="module")
def flat_model():
    xml, info = build_model(ROBOT, FLAT, SimConfig())
    m = compile_model(xml)
    return m, info


def _seg_dist(p, a, b):
    ab = b - a
    t = np.clip(((p - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    q = a + t[..., None] * ab
    return np.hypot(*(p - q).T)


def test_total_mass_is_the_robot_mass(flat_model):
    m, _ = flat_model
    # body 0 is the world, the terrain body has no mass
    assert m.body_mass.sum() == pytest.approx(ROBOT.mass, rel=1e-9)


def test_no_initial_penetration_and_loop_closed(flat_model):
    m, info = flat_model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    dists = [d.contact[i].dist for i in range(d.ncon)]
    assert min(dists, default=1.0) >= -1e-9
    assert info.layout.closure_error < 1e-6
    # the chain is the nominal track: centreline = nominal + pi * thickness
    tr = ROBOT.track
    assert info.layout.length == pytest.approx(tr.nominal_length + math.pi * tr.thickness,
                                               rel=1e-12)


def test_links_clear_every_wheel_at_spawn(flat_model):
    m, info = flat_model
    kin = Kinematics(ROBOT)
    q = info.spawn_dofs
    centers = kin.wheel_centers(q)
    pts = info.layout.points
    for c, r in zip(centers, kin.wheel_radii, strict=True):
        d = _seg_dist(c[None, :], pts[:-1], pts[1:])
        assert d.min() >= r + 0.5 * ROBOT.track.thickness - 1e-9


def test_contact_pruning_bitmasks(flat_model):
    m, info = flat_model
    names = [m.geom(i).name for i in range(m.ngeom)]

    def can_touch(a, b):
        ga, gb = m.geom(a), m.geom(b)
        return bool((ga.contype & gb.conaffinity) or (gb.contype & ga.conaffinity))

    link = "L0_g"
    lug = "L0_lug"
    grouser = next(n for n in names if n.endswith("_c"))
    ground = info.terrain_geoms[0]
    assert can_touch(link, ground) and can_touch(link, "W3") and can_touch(link, "W1")
    assert not can_touch(link, "L1_g") and not can_touch(link, "L5_g")
    assert can_touch(grouser, ground) and not can_touch(grouser, "W3")
    assert not can_touch("W3", ground) and not can_touch("W1", ground)
    assert can_touch(lug, "W1_tooth0") and not can_touch(lug, ground)
    assert not can_touch(lug, "W3")


def test_spring_tendons_follow_eq10(flat_model):
    """F = preload + k (max_length - L) on the elastic range, compression positive."""
    m, _ = flat_model
    for name in SPRING_NAMES:
        s = ROBOT.spring(name)
        tid = m.tendon(name).id
        k = float(m.tendon_stiffness[tid])
        L0 = float(m.tendon_lengthspring[tid][0])
        assert k == pytest.approx(s.stiffness)
        assert float(m.tendon_damping[tid]) == pytest.approx(s.damping)
        for L in np.linspace(s.min_length, s.max_length, 5):
            mj_force = k * (L0 - L)  # MuJoCo: -k (L - springlength), tension negative
            # the spring length is written to the MJCF text with finite digits: 1e-4 N
            assert mj_force == pytest.approx(s.force(L), rel=1e-9, abs=1e-4)


@pytest.mark.parametrize("spring", SPRING_NAMES)
def test_hinge_stops_are_the_spring_stops(flat_model, spring):
    """At the ends of its arm's hinge range the spring is at max_length / min_length."""
    m, _ = flat_model
    s = ROBOT.spring(spring)
    j = m.joint(f"hinge_{SPRING_ARM[spring]}")
    d = mujoco.MjData(m)
    lengths = []
    for end in j.range:
        d.qpos[:] = m.qpos0
        d.qpos[j.qposadr[0]] = end
        mujoco.mj_forward(m, d)
        lengths.append(float(d.ten_length[m.tendon(spring).id]))
    assert sorted(lengths) == pytest.approx([s.min_length, s.max_length], abs=1e-9)


def test_readout_dofs_match_forward_kinematics(flat_model):
    """Reader.dofs + Kinematics.wheel_centers reproduce MuJoCo's wheel positions."""
    from xxbot.dynamics.readout import Reader

    m, info = flat_model
    d = mujoco.MjData(m)
    rd = Reader(m, info)
    rng = np.random.default_rng(1)
    kin = Kinematics(ROBOT)
    for _ in range(5):
        d.qpos[:] = m.qpos0
        for j in range(m.njnt):
            nm = m.joint(j).name
            if nm in ("x", "z", "pitch") or nm.startswith("hinge_"):
                lo, hi = (m.jnt_range[j] if m.jnt_limited[j] else (-0.3, 0.3))
                d.qpos[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
        mujoco.mj_kinematics(m, d)
        q = rd.dofs(d)
        assert np.abs(kin.wheel_centers(q) - rd.wheel_centers(d)).max() < 1e-9


def test_staircase_terrain_boxes_match_profile():
    xml, info = build_model(ROBOT, STAIRS, SimConfig())
    m = compile_model(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    # top face of every tread box at the tread's height
    for name in info.terrain_geoms:
        g = m.geom(name)
        top = d.geom_xpos[g.id][2] + g.size[2]
        assert any(abs(top - z) < 1e-9 for z in STAIRS.polyline[:, 1])
    # the robot spawns before the first riser
    front = max(info.layout.points[:, 0])
    assert front < STAIRS.step_edges[0][0]


@settings(max_examples=15, deadline=None)
@given(n=st.integers(min_value=20, max_value=90))
def test_chain_layout_closes_and_clears(n):
    kin = Kinematics(ROBOT)
    q = ROBOT.design_dofs
    c, r = kin.wheel_centers(q), kin.wheel_radii
    lay = chain_layout(c, r, n, 0.004)
    assert lay.n_links == n
    assert lay.closure_error < 1e-6
    chords = np.hypot(*np.diff(lay.points, axis=0).T)
    assert np.allclose(chords, lay.chord, rtol=0, atol=1e-6)  # sub-micron placement
    for ci, ri in zip(c, r, strict=True):
        assert _seg_dist(ci[None, :], lay.points[:-1], lay.points[1:]).min() >= ri + 0.004


@pytest.mark.parametrize(("kw", "field"), [
    ({"n_links": 3}, "n_links"),
    ({"timestep": -1e-3}, "timestep"),
    ({"timestep": 0.05}, "timestep"),
    ({"cone": "round"}, "cone"),
    ({"friction": float("nan")}, "friction"),
    ({"chain_segments": 0}, "chain_segments"),
    ({"slope": 2.0}, "slope"),
    ({"jacobian": "band"}, "jacobian"),
])
def test_bad_config_names_the_field(kw, field):
    with pytest.raises(InputError) as exc:
        SimConfig(**kw)
    assert exc.value.field == field


def test_export_loads_from_file(tmp_path):
    xml, _ = build_model(ROBOT, STAIRS, SimConfig(n_links=30))
    p = tmp_path / "m.xml"
    p.write_text(xml)
    m = mujoco.MjModel.from_xml_path(str(p))
    assert m.nu == 1
    assert [m.tendon(i).name for i in range(m.ntendon)] == [*SPRING_NAMES, "stop_BFR",
                                                             "stop_BRF"]


@pytest.mark.parametrize("h", [0.0, 0.002, 0.008, 0.015, 0.03])
def test_any_grouser_height_compiles_and_clears(h):
    robot = ROBOT.with_values(**{"track.grouser_height": h})
    xml, info = build_model(robot, FLAT, SimConfig(n_links=30))
    m = compile_model(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert min((d.contact[i].dist for i in range(d.ncon)), default=1.0) >= -1e-9
    assert any(info.link_has_grouser) == (h > 0)


# ------------------------------------------------------------------ hinge stops (rotation_range)
BOGIE_ARMS = ("BFF", "BFR", "BRR", "BRF")


def _rotations(m, info, d) -> dict[str, float]:
    """Each arm's rotation relative to SF from its design pose, the statics' definition
    (``arm_rotations``) on the DOFs read from the MuJoCo state."""
    from xxbot.dynamics.readout import Reader

    mujoco.mj_kinematics(m, d)
    rot = arm_rotations(Kinematics(info.robot), Reader(m, info).dofs(d))
    return dict(zip(ARM_NAMES, rot, strict=True))


def _chain(arm: str) -> list[str]:
    """The arm and the arms between it and SF in the MJCF tree."""
    out = [arm]
    while ARM_PARENT[out[0]] != "SF":
        out.insert(0, ARM_PARENT[out[0]])
    return out


def test_model_has_the_hinge_stops_of_the_description():
    """Every ``rotation_range`` is a stop in the model: a joint ``range`` for an arm on SF, a
    fixed tendon (bogie joint + arm joint) for the nested BFR, BRF; set to the ends of that
    range, the arm's rotation relative to SF (``arm_rotations``) is the description's stop.
    FSA and RSA get one here too (the default has none): their range is the spring's, narrowed
    to the hinge stop, and for RSA shifted by the tensioner's spawn offset."""
    lo_deg = {"FSA": -20.0, "RSA": -30.0}
    robot = ROBOT.with_values(**{"bodies.FSA.rotation_range": (math.radians(-20), math.radians(5)),
                                 "bodies.RSA.rotation_range": (math.radians(-30), math.radians(5))})
    xml, info = build_model(robot, FLAT, SimConfig())
    m = compile_model(xml)
    d = mujoco.MjData(m)
    assert info.arm_offset["RSA"] != 0.0
    for arm in ARM_NAMES:
        rr = robot.body(arm).rotation_range
        assert rr is not None
        if arm in lo_deg:
            assert rr[0] == pytest.approx(math.radians(lo_deg[arm]))
        if ARM_PARENT[arm] == "SF":
            j = m.joint(f"hinge_{arm}")
            assert m.jnt_limited[j.id]
            ends = [(j.qposadr[0], v) for v in j.range]
            settings_ = [[e] for e in ends]
        else:
            t = m.tendon(f"stop_{arm}")
            assert m.tendon_limited[t.id]
            rng = m.tendon_range[t.id]
            assert tuple(rng) == pytest.approx(rr, abs=1e-8)  # MJCF: 9 digits
            ja, jb = (m.joint(f"hinge_{a}").qposadr[0] for a in _chain(arm))
            # the bogie joint inside its own range, the arm's joint makes up the rest
            settings_ = [[(ja, 0.1 * v), (jb, 0.9 * v)] for v in rng]
        got = []
        for setting in settings_:
            d.qpos[:] = m.qpos0
            for adr, v in setting:
                d.qpos[adr] = v
            got.append(_rotations(m, info, d)[arm])
        assert got == pytest.approx(list(rr), abs=1e-8), arm


@pytest.fixture(scope="module")
def weightless_models():
    """The default model and the same robot without bogie hinge stops, without gravity or
    contacts (only joints, springs and stops act on the arms)."""
    free = ROBOT.with_values(**{f"bodies.{a}.rotation_range": None for a in BOGIE_ARMS})
    out = {}
    for key, robot in (("stops", ROBOT), ("free", free)):
        xml, info = build_model(robot, FLAT, SimConfig())
        m = compile_model(xml)
        m.opt.gravity[:] = 0.0
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        out[key] = (m, info)
    return out


def _push(m, info, arm: str, sign: float, torque: float = 30.0, duration: float = 0.5) -> float:
    """Rotation [rad] of ``arm`` relative to SF after ``duration`` of a torque on it relative
    to SF (on every joint between SF and the arm)."""
    d = mujoco.MjData(m)
    for a in _chain(arm):
        d.qfrc_applied[m.joint(f"hinge_{a}").dofadr[0]] = sign * torque
    mujoco.mj_step(m, d, nstep=int(round(duration / m.opt.timestep)))
    return _rotations(m, info, d)[arm]


@pytest.mark.parametrize("arm", BOGIE_ARMS)
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_arm_pushed_beyond_its_stop_stops_there(weightless_models, arm, sign):
    """30 N m on a bogie arm relative to SF for 0.5 s: it comes to rest on its hinge stop
    (the soft stop lets it in by a fraction of a degree: measured 0.05-0.12 deg), where the
    same robot without the stop swings 20-34 deg further (to the bogie's 45 deg safety range
    plus the scissor spring's range)."""
    lo, hi = ROBOT.body(arm).rotation_range
    stop = hi if sign > 0 else lo
    rot = _push(*weightless_models["stops"], arm, sign)
    assert abs(rot - stop) < math.radians(0.3)
    free = _push(*weightless_models["free"], arm, sign)
    assert sign * (free - stop) > math.radians(15.0)


@pytest.mark.parametrize(("kw", "field"), [
    ({"n_links": float("nan")}, "n_links"),
    ({"n_links": float("inf")}, "n_links"),
    ({"n_links": 42.5}, "n_links"),
    ({"chain_segments": float("nan")}, "chain_segments"),
    ({"noslip_iterations": float("nan")}, "noslip_iterations"),
    ({"noslip_iterations": -1}, "noslip_iterations"),
    ({"iterations": 0}, "iterations"),
    ({"max_torque": -1.0}, "max_torque"),
    ({"joint_damping": -0.5}, "joint_damping"),
    ({"armature": float("nan")}, "armature"),
    ({"link_damping": float("inf")}, "link_damping"),
    ({"spawn_clearance": -0.002}, "spawn_clearance"),
    ({"lug_height": float("nan")}, "lug_height"),
    ({"back_bend": -0.1}, "back_bend"),
    ({"back_bend": float("nan")}, "back_bend"),
    ({"slope": float("nan")}, "slope"),
    ({"contact_solref": (0.0, 1.0)}, "contact_solref"),
    ({"limit_solref": (0.005, float("nan"))}, "limit_solref"),
    ({"connect_solref": (0.002, -1.0)}, "connect_solref"),
    ({"connect_solimp": (0.9, 0.95, 0.0)}, "connect_solimp"),
    ({"connect_solimp": (0.9, 1.5, 0.001)}, "connect_solimp"),
])
def test_nonsense_numbers_name_the_field(kw, field):
    """Zero, negative, NaN and infinite settings are an InputError naming the field (not a
    bare ValueError from int(nan), nor a model MuJoCo steps with nonsense)."""
    with pytest.raises(InputError) as exc:
        SimConfig(**kw)
    assert exc.value.field == field


def test_mujoco_direct_solref_is_accepted():
    """MuJoCo's direct form (-stiffness, -damping) of a solref is a setting, not nonsense."""
    assert SimConfig(contact_solref=(-2e4, -100.0)).contact_solref == (-2e4, -100.0)


@pytest.mark.parametrize(("kw", "field"), [
    ({"speed_deg_s": -5.0}, "speed_deg_s"),
    ({"speed_deg_s": float("nan")}, "speed_deg_s"),
    ({"duration": 0.0}, "duration"),
    ({"duration": float("nan")}, "duration"),
    ({"stop_when_climbed": -1.0}, "stop_when_climbed"),
    ({"stop_when_climbed": float("nan")}, "stop_when_climbed"),
    ({"x_front": float("nan")}, "x_front"),
    ({"settle_time": float("inf")}, "settle_time"),
])
def test_simulate_refuses_nonsense_before_building(monkeypatch, kw, field):
    """simulate() itself refuses a backwards drive and non-finite settings, before any model is
    built (speed 0, the motor holding, is a valid run: tests/test_dynamics_physics.py)."""
    import xxbot.dynamics.simulate as sim_mod

    def refuse(*a, **k):
        raise AssertionError("a model was built for bad input")

    monkeypatch.setattr(sim_mod, "build_model", refuse)
    with pytest.raises(InputError) as exc:
        sim_mod.simulate(ROBOT, STAIRS, **kw)
    assert exc.value.field == field
