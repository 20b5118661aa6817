"""Read-outs of the paper's channels from a MuJoCo state (Section 5, Tables 5-8, Figure 7).

* Pose and suspension: the DOF vector ``q = (x_A, z_A, theta1..theta7)`` of Table 2 from the
  joint positions (absolute arm angles: design angle + pitch + the hinge angles on the path
  from SF).
* Spring length ``L`` from the tendon and elastic force ``F_el = preload + k (max_length - L)``
  (eq. 10; compression positive; the damping force is reported apart).
* Terrain forces: every contact between a track link (or grouser) and the terrain, as the
  force *on the track* (``mj_contactForce``, rotated to the world), is assigned to one
  channel by this rule (docs/dynamics.md):

  1. to step edge ``C_k`` if the contact point lies within ``EDGE_RADIUS`` of that nosing
     (its corner vertex, or its rounding circle);
  2. otherwise to the ground wheel W3..W8 whose rim is nearest to the contact point, if that
     rim is within ``track thickness + grouser height + WHEEL_MARGIN`` of it (the link is
     pressed by that wheel);
  3. otherwise to ``N_span`` (a free span of track resting on the terrain).

  ``N3..N8``, ``N_C1..`` are the vertical components (the paper's vertical forces).
* Track tension at a hinge: the force the neighbouring link transmits through it, projected on
  the link (``cfrc_int`` after ``mj_rnePostConstraint``, or the loop-closure ``efc_force``
  where the hinge is a sub-chain junction). ``T_up`` is read at the hinge nearest to the middle
  of the span W1 -> W2 (leaving the sprocket on top), ``T_down`` at the span W8 -> W1 (into the
  sprocket; the tight side when driving forward, as the statics defines it).
* Motor torque ``actuator_force`` (positive driving forward), sprocket speed, and the track
  slip ``1 - v / (omega R)``: ``v`` the speed of A along the subframe's X, ``omega R`` the
  track speed the sprocket imposes (``R`` = the teeth's pitch radius ``n_teeth c / 2 pi``:
  one link per tooth; without teeth the sprocket radius + half the track thickness).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from xxbot.description.robot import BODY_DOF, GROUND_WHEEL_NAMES, SPRING_NAMES, WHEEL_NAMES
from xxbot.dynamics.model import ModelInfo

#: A terrain contact this close to a nosing belongs to that step edge [m].
EDGE_RADIUS = 0.03
#: Extra reach of a wheel beyond track thickness + grouser height [m].
WHEEL_MARGIN = 0.05
#: Arms and the chain of hinges from SF to each (MJCF joint names).
ARM_JOINTS = {"FSA": ("hinge_FSA",), "BFF": ("hinge_BFF",), "BFR": ("hinge_BFF", "hinge_BFR"),
              "BRR": ("hinge_BRR",), "BRF": ("hinge_BRR", "hinge_BRF"), "RSA": ("hinge_RSA",)}


class Reader:
    """Compiled index of a model's joints, geoms, tendons, for fast read-outs."""

    def __init__(self, model: Any, info: ModelInfo) -> None:
        import mujoco

        self.m = model
        self.info = info
        self.robot = info.robot
        self._mj = mujoco
        jq = lambda n: int(model.joint(n).qposadr[0])  # noqa: E731
        jv = lambda n: int(model.joint(n).dofadr[0])  # noqa: E731
        self.q_x, self.q_z, self.q_pitch = jq("x"), jq("z"), jq("pitch")
        self.v_x, self.v_z, self.v_pitch = jv("x"), jv("z"), jv("pitch")
        self.q_arm = {a: [jq(j) for j in js] for a, js in ARM_JOINTS.items()}
        self.q_sprocket, self.v_sprocket = jq("sprocket"), jv("sprocket")
        self.A0 = np.asarray(info.spawn_dofs[:2], float)
        self.design = {b.name: b.design_angle + info.arm_offset.get(b.name, 0.0)
                       for b in self.robot.bodies}
        self.springs = [self.robot.spring(s) for s in SPRING_NAMES]
        self.ten = [int(model.tendon(s).id) for s in SPRING_NAMES]
        self._ten = np.array(self.ten)
        self._preload = np.array([s.preload for s in self.springs])
        self._stiffness = np.array([s.stiffness for s in self.springs])
        self._max_length = np.array([s.max_length for s in self.springs])
        self._neg_damping = -np.array([s.damping for s in self.springs])
        self._arm_index = [(BODY_DOF[arm], self.design[arm], tuple(adr))
                           for arm, adr in self.q_arm.items()]
        self.terrain_ids = {int(model.geom(g).id) for g in info.terrain_geoms}
        self.link_body = np.array([int(model.body(n).id) for n in info.link_names])
        link_geom = {}
        for i, n in enumerate(info.link_names):
            link_geom[int(model.geom(f"{n}_g").id)] = i
            if info.link_has_grouser[i]:
                link_geom[int(model.geom(f"{n}_c").id)] = i
        self.link_geom = link_geom
        self._is_terrain = np.zeros(model.ngeom, bool)
        self._is_terrain[list(self.terrain_ids)] = True
        self._is_link = np.zeros(model.ngeom, bool)
        self._is_link[list(link_geom)] = True
        self.wheel_geom = np.array([int(model.geom(w).id) for w in WHEEL_NAMES])
        self.ground_idx = np.array([WHEEL_NAMES.index(w) for w in GROUND_WHEEL_NAMES])
        self.radii = np.array([self.robot.wheel(w).radius for w in WHEEL_NAMES])
        tr = self.robot.track
        self.reach = tr.thickness + tr.grouser_height + WHEEL_MARGIN
        self.half_t = 0.5 * tr.thickness
        self.edges = np.asarray(info.terrain.step_edges, float).reshape(-1, 2)
        self.edge_r = float(info.terrain.nosing_radius)
        poly = np.asarray(info.terrain.polyline, float)
        self.floor_z = float(poly[0, 1])
        off = np.nonzero(np.abs(poly[:, 1] - self.floor_z) > 1e-6)[0]
        self.x_leave_floor = float(poly[off[0] - 1, 0]) if len(off) else math.inf
        self.roots = set(info.chain_roots)
        self.n_links = len(info.link_names)
        # loop-closure equality feeding each root link: eq k closes into root bounds[k+1]
        roots = sorted(info.chain_roots)
        self.root_eq = {roots[(k + 1) % len(roots)]: k for k in range(len(roots))}
        # track advanced per radian of sprocket: the teeth's pitch radius (one link per tooth)
        if info.n_teeth:
            self.sprocket_R = info.n_teeth * info.layout.chord / (2 * math.pi)
        else:
            self.sprocket_R = self.robot.wheel("W1").radius + self.half_t
        self._force6 = np.zeros(6)
        self._elliptic = bool(model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC)
        self.ground_geom = self.wheel_geom[self.ground_idx]
        self.ground_r = self.radii[self.ground_idx]
        self.weight = self.robot.weight

    # ------------------------------------------------------------------ pose
    def dofs(self, d: Any) -> np.ndarray:
        """The DOF vector (Table 2) of the current state."""
        q = np.zeros(9)
        q[0] = self.A0[0] + d.qpos[self.q_x]
        q[1] = self.A0[1] + d.qpos[self.q_z]
        pitch = float(d.qpos[self.q_pitch])
        q[2] = pitch
        qp = d.qpos
        for i, base, adr in self._arm_index:
            q[i] = base + pitch + float(qp[adr[0]] if len(adr) == 1 else qp[adr[0]] + qp[adr[1]])
        return q

    def wheel_centers(self, d: Any) -> np.ndarray:
        """World X-Z centres of W1..W8 ``(8, 2)`` from MuJoCo."""
        p = d.geom_xpos[self.wheel_geom]
        return np.stack([p[:, 0], p[:, 2]], axis=1)

    def link_points(self, d: Any) -> np.ndarray:
        """Hinge points of the links ``(n, 2)`` (each link's start)."""
        p = d.xpos[self.link_body]
        return np.stack([p[:, 0], p[:, 2]], axis=1)

    # ------------------------------------------------------------------ springs
    def springs_state(self, d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lengths [m], elastic forces (eq. 10) [N] and damping forces [N] of S1..S4."""
        L = d.ten_length[self._ten]
        F = self._preload + self._stiffness * (self._max_length - L)
        Fd = self._neg_damping * d.ten_velocity[self._ten]
        return L, F, Fd

    # ------------------------------------------------------------------ contacts
    def terrain_forces(self, d: Any) -> dict[str, Any]:
        """Terrain forces on the track, assigned to wheels / edges / spans (module docstring).

        Returns
        -------
        dict
            ``wheel`` (6,) vertical force under W3..W8, ``edge`` (k,) vertical force at each
            step edge, ``span`` vertical force elsewhere, ``fx``/``fz`` totals [N],
            ``max_penetration`` [m], ``n`` contacts, ``off_floor`` the force magnitude at
            contacts off the starting floor (the staircase touched).
        """
        n_w, n_e = len(self.ground_idx), len(self.edges)
        out = {"wheel": np.zeros(n_w), "edge": np.zeros(n_e), "span": 0.0, "fx": 0.0,
               "fz": 0.0, "max_penetration": 0.0, "n": 0, "off_floor": 0.0}
        nc = d.ncon
        if nc == 0:
            return out
        # (vectorised over the contacts with as few numpy calls as possible: this runs at
        # every output sample and was the largest part of the read-out cost)
        con = d.contact
        g = con.geom
        is_t1 = self._is_terrain[g[:, 0]] & self._is_link[g[:, 1]]
        is_t2 = self._is_terrain[g[:, 1]] & self._is_link[g[:, 0]]
        idx = np.flatnonzero(is_t1 | is_t2)
        if not len(idx):
            return out
        sign = np.where(is_t1[idx], 1.0, -1.0)  # force on geom2 is +frame^T f
        fr = con.frame[idx]  # rows: normal, tangent 1, tangent 2 (world X, Y, Z each)
        if self._elliptic:
            adr = con.efc_address[idx]
            ef = d.efc_force
            f0, f1, f2 = ef[adr], ef[adr + 1], ef[adr + 2]
        else:
            f = np.zeros((len(idx), 3))
            f6 = self._force6
            for k, i in enumerate(idx):
                self._mj.mj_contactForce(self.m, d, int(i), f6)
                f[k] = f6[:3]
            f0, f1, f2 = f[:, 0], f[:, 1], f[:, 2]
        fx = sign * (f0 * fr[:, 0] + f1 * fr[:, 3] + f2 * fr[:, 6])
        fz = sign * (f0 * fr[:, 2] + f1 * fr[:, 5] + f2 * fr[:, 8])
        pos = con.pos[idx]
        px, pz = pos[:, 0], pos[:, 2]
        out["n"] = len(idx)
        out["fx"] = float(fx.sum())
        out["fz"] = float(fz.sum())
        out["max_penetration"] = max(0.0, -float(con.dist[idx].min()))
        off = (pz > self.floor_z + 0.01) | (px > self.x_leave_floor - 0.01)
        if off.any():
            out["off_floor"] = float(np.hypot(fx[off], fz[off]).sum())
        left = np.ones(len(idx), bool)
        if n_e:
            de = np.hypot(px[:, None] - self.edges[:, 0], pz[:, None] - self.edges[:, 1])
            k = de.argmin(axis=1)
            at = de.min(axis=1) - self.edge_r <= EDGE_RADIUS
            if at.any():
                out["edge"] = np.bincount(k[at], weights=fz[at], minlength=n_e)
                left = ~at
        gc = d.geom_xpos[self.ground_geom]
        dw = np.hypot(px[:, None] - gc[:, 0], pz[:, None] - gc[:, 2]) - self.ground_r
        k = dw.argmin(axis=1)
        near = left & (dw.min(axis=1) <= self.reach)
        if near.any():
            out["wheel"] = np.bincount(k[near], weights=fz[near], minlength=n_w)
        out["span"] = float(fz[left & ~near].sum())
        return out

    # ------------------------------------------------------------------ tension
    def hinge_tension(self, d: Any, i: int) -> float:
        """Tension [N] transmitted through the hinge at the start of link ``i`` (needs
        ``mj_rnePostConstraint``)."""
        i = int(i) % self.n_links
        b = self.link_body[i]
        xm = d.xmat[b].reshape(3, 3)
        u = xm[:, 0]  # link direction (its local X) in the world
        if i in self.roots:
            # MuJoCo puts the equality rows first (d.ne of them); every equality is a connect
            # (3 rows), in the order of the model's equalities
            k = self.root_eq[i]
            ne = int(d.ne)
            if ne != 3 * self.m.neq or int(d.efc_id[3 * k]) != k:
                return math.nan
            f = d.efc_force[3 * k: 3 * k + 3]
            return float(f @ u)
        f = d.cfrc_int[b, 3:]
        return float(-(f @ u))

    def span_tensions(self, d: Any) -> tuple[float, float]:
        """``(T_up, T_down)``: tension in the span W1 -> W2 and in the span W8 -> W1 [N]."""
        p = d.geom_xpos
        pts = self.link_points(d)
        out = []
        for a, b in ((0, 1), (7, 0)):
            ga, gb = self.wheel_geom[a], self.wheel_geom[b]
            mid = _span_middle(p[ga, 0], p[ga, 2], self.radii[a] + self.half_t,
                               p[gb, 0], p[gb, 2], self.radii[b] + self.half_t)
            k = int(np.argmin((pts[:, 0] - mid[0]) ** 2 + (pts[:, 1] - mid[1]) ** 2))
            out.append(self.hinge_tension(d, k))
        return out[0], out[1]

    def closure_error(self, d: Any) -> float:
        """Largest loop-closure (connect) violation [m]."""
        ne = int(d.ne)  # the equality rows come first; all of them are connects (3 rows)
        if ne == 0:
            return 0.0
        pos = d.efc_pos[:ne].reshape(-1, 3)
        return float(np.sqrt((pos * pos).sum(axis=1)).max())

    # ------------------------------------------------------------------ drive
    def drive(self, d: Any) -> dict[str, float]:
        """Motor torque [N m], sprocket speed [deg/s], speed of A along SF [m/s], slip [-]."""
        omega = float(d.qvel[self.v_sprocket])
        pitch = float(d.qpos[self.q_pitch])
        v = float(d.qvel[self.v_x] * math.cos(pitch) + d.qvel[self.v_z] * math.sin(pitch))
        track_speed = omega * self.sprocket_R
        slip = 1.0 - v / track_speed if abs(track_speed) > 1e-4 else 0.0
        return {"motor_torque_Nm": float(d.actuator_force[0]),
                "sprocket_speed_deg_s": math.degrees(omega), "speed_m_s": v, "slip": slip}


def _span_middle(x1: float, z1: float, r1: float, x2: float, z2: float,
                 r2: float) -> tuple[float, float]:
    """Middle of the straight belt span leaving circle 1 for circle 2 (clockwise loop; the
    two-circle case of :func:`xxbot.geometry.belt.belt_path`, scalar for the per-sample
    read-out)."""
    dx, dz = x2 - x1, z2 - z1
    L = math.hypot(dx, dz)
    dr = r1 - r2
    ell = math.sqrt(max(L * L - dr * dr, 0.0))
    hx, hz = dx / L, dz / L
    nx, nz = (ell * -hz + dr * hx) / L, (ell * hx + dr * hz) / L
    return (0.5 * (x1 + x2 + (r1 + r2) * nx), 0.5 * (z1 + z2 + (r1 + r2) * nz))
