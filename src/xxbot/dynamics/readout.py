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
        # terrain_forces: geom kind (terrain 1, link 2); a pair's code is kind1 + 3 kind2
        self._kind = np.zeros(model.ngeom, int)
        self._kind[self._is_terrain] = 1
        self._kind[self._is_link] = 2
        self._code_w = np.array([1, 3])
        self._rows3 = np.arange(3)
        # span tensions: W1, W2, W8 (the spans W1 -> W2, W8 -> W1); roots and their closures
        self._span_geoms = self.wheel_geom[[0, 1, 7]]
        self._eq_ids = np.arange(model.neq)
        self._is_root = np.zeros(self.n_links, bool)
        self._is_root[list(self.roots)] = True
        self._root_eq_of = np.zeros(self.n_links, int)
        for i, e in self.root_eq.items():
            self._root_eq_of[i] = e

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
        return d.geom_xpos[self.wheel_geom][:, ::2]  # (a copy: fancy indexing)

    def link_points(self, d: Any) -> np.ndarray:
        """Hinge points of the links ``(n, 2)`` (each link's start)."""
        return d.xpos[self.link_body][:, ::2]  # (a copy: fancy indexing)

    # ------------------------------------------------------------------ springs
    def springs_state(self, d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lengths [m], elastic forces (eq. 10) [N] and damping forces [N] of S1..S4."""
        L = d.ten_length[self._ten]
        F = self._preload + self._stiffness * (self._max_length - L)
        Fd = self._neg_damping * d.ten_velocity[self._ten]
        return L, F, Fd

    # ------------------------------------------------------------------ contacts
    def terrain_forces(self, d: Any) -> dict[str, Any]:
        """Terrain forces on the track, assigned to wheels / edges / spans (module docstring),
        of the current state (:meth:`terrain_contacts` and :meth:`terrain_forces_batch` of
        one sample).

        Returns
        -------
        dict
            ``wheel`` (6,) vertical force under W3..W8, ``edge`` (k,) vertical force at each
            step edge, ``span`` vertical force elsewhere, ``fx``/``fz`` totals [N],
            ``max_penetration`` [m], ``n`` contacts, ``off_floor`` the force magnitude at
            contacts off the starting floor (the staircase touched).
        """
        b = self.terrain_forces_batch([self.terrain_contacts(d)])
        return {"wheel": b["wheel"][0], "edge": b["edge"][0], "span": float(b["span"][0]),
                "fx": float(b["fx"][0]), "fz": float(b["fz"][0]),
                "max_penetration": float(b["max_penetration"][0]), "n": int(b["n"][0]),
                "off_floor": float(b["off_floor"][0])}

    def terrain_contacts(self, d: Any) -> tuple[np.ndarray, ...] | None:
        """The track-terrain contacts of the current state, as raw arrays for
        :meth:`terrain_forces_batch` (the part of the terrain read-out that needs the state;
        the assignment to channels runs once over all samples).

        Returns
        -------
        tuple or None
            ``(geom1_is_terrain (k,), frame (k, 9), force (k, 3) in the contact frame,
            pos (k, 3), dist (k,), ground wheel centres (6, 3))``; ``None`` without such
            contacts.
        """
        if d.ncon == 0:
            return None
        con = d.contact
        # pair code kind1 + 3 kind2 (terrain 1, link 2): terrain-link 7, link-terrain 5
        code = self._kind[con.geom] @ self._code_w
        idx = np.flatnonzero((code == 7) | (code == 5))
        if not len(idx):
            return None
        if self._elliptic:
            f = d.efc_force[con.efc_address[idx][:, None] + self._rows3]
        else:
            f = np.zeros((len(idx), 3))
            f6 = self._force6
            for k, i in enumerate(idx):
                self._mj.mj_contactForce(self.m, d, int(i), f6)
                f[k] = f6[:3]
        return (code[idx] == 7, con.frame[idx], f, con.pos[idx], con.dist[idx],
                d.geom_xpos[self.ground_geom])

    def terrain_forces_batch(self, samples: list[tuple[np.ndarray, ...] | None]
                             ) -> dict[str, np.ndarray]:
        """:meth:`terrain_forces` of many samples at once (vectorised over all their contacts).

        Parameters
        ----------
        samples
            :meth:`terrain_contacts` of each sample.

        Returns
        -------
        dict
            As :meth:`terrain_forces`, one row per sample: ``wheel`` (n, 6), ``edge``
            (n, k), ``span``, ``fx``, ``fz``, ``max_penetration``, ``off_floor`` (n,), ``n``
            (n,) int.
        """
        n, n_w, n_e = len(samples), len(self.ground_idx), len(self.edges)
        out = {"wheel": np.zeros((n, n_w)), "edge": np.zeros((n, n_e)), "span": np.zeros(n),
               "fx": np.zeros(n), "fz": np.zeros(n), "max_penetration": np.zeros(n),
               "n": np.zeros(n, int), "off_floor": np.zeros(n)}
        keep = [i for i, c in enumerate(samples) if c is not None]
        if not keep:
            return out
        got = [samples[i] for i in keep]
        cnt = np.array([len(c[0]) for c in got])
        sid = np.repeat(np.array(keep), cnt)  # sample of each contact
        t1, fr, f, pos, dist = (np.concatenate([c[j] for c in got]) for j in range(5))
        gc = np.repeat(np.stack([c[5] for c in got]), cnt, axis=0)  # (K, 6, 3)
        # the force on geom2 is +frame^T f: + where geom1 is the terrain
        sign = np.where(t1, 1.0, -1.0)
        # world X and Z of sum_j f_j frame_j (rows: normal, tangent 1, tangent 2)
        fx = sign * (f * fr[:, 0::3]).sum(axis=1)
        fz = sign * (f * fr[:, 2::3]).sum(axis=1)
        px, pz = pos[:, 0], pos[:, 2]
        out["n"][keep] = cnt
        out["fx"] = np.bincount(sid, weights=fx, minlength=n)
        out["fz"] = np.bincount(sid, weights=fz, minlength=n)
        starts = np.concatenate(([0], np.cumsum(cnt)[:-1]))
        out["max_penetration"][keep] = np.maximum(0.0, -np.minimum.reduceat(dist, starts))
        off = (pz > self.floor_z + 0.01) | (px > self.x_leave_floor - 0.01)
        if off.any():
            out["off_floor"] = np.bincount(sid[off], weights=np.hypot(fx[off], fz[off]),
                                           minlength=n)
        left = np.ones(len(sid), bool)
        if n_e:
            de = np.hypot(px[:, None] - self.edges[:, 0], pz[:, None] - self.edges[:, 1])
            k = de.argmin(axis=1)
            at = de.min(axis=1) - self.edge_r <= EDGE_RADIUS
            if at.any():
                out["edge"] = np.bincount(sid[at] * n_e + k[at], weights=fz[at],
                                          minlength=n * n_e).reshape(n, n_e)
                left = ~at
        dw = np.hypot(px[:, None] - gc[:, :, 0], pz[:, None] - gc[:, :, 2]) - self.ground_r
        k = dw.argmin(axis=1)
        near = left & (dw.min(axis=1) <= self.reach)
        if near.any():
            out["wheel"] = np.bincount(sid[near] * n_w + k[near], weights=fz[near],
                                       minlength=n * n_w).reshape(n, n_w)
        rest = left & ~near
        out["span"] = np.bincount(sid[rest], weights=fz[rest], minlength=n)
        return out

    # ------------------------------------------------------------------ tension
    def span_tensions(self, d: Any) -> tuple[float, float]:
        """``(T_up, T_down)``: tension in the span W1 -> W2 and in the span W8 -> W1 [N] (needs
        ``mj_rnePostConstraint``; :meth:`tension_sample` and :meth:`span_tensions_batch` of
        one sample)."""
        t_up, t_down = self.span_tensions_batch([self.tension_sample(d)])
        return float(t_up[0]), float(t_down[0])

    def tension_sample(self, d: Any) -> tuple[Any, ...]:
        """What :meth:`span_tensions_batch` needs of the current state (after
        ``mj_rnePostConstraint``): the centres of W1, W2, W8, the links' hinge points, their
        directions (local X in the world), the force each link receives from its parent
        (``cfrc_int``) and the loop closures' forces (``None`` unless the equality rows are
        the model's connects in order)."""
        nq = 3 * self.m.neq
        ok = int(d.ne) == nq and bool((d.efc_id[0:nq:3] == self._eq_ids).all())
        lb = self.link_body
        return (d.geom_xpos[self._span_geoms], d.xpos[lb], d.xmat[lb][:, 0::3],
                d.cfrc_int[lb, 3:], d.efc_force[:nq].copy() if ok else None)

    def span_tensions_batch(self, samples: list[tuple[Any, ...]]
                            ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`span_tensions` of many :meth:`tension_sample` records: ``(T_up, T_down)``,
        each ``(n,)``.

        At each sample the hinge nearest the middle of the span (the straight belt between
        the two wheels' belt circles) carries the span's tension: the force the neighbouring
        link transmits, projected on the link; at a sub-chain root, the loop closure's force.
        """
        n = len(samples)
        out = np.full((n, 2), np.nan)
        if not n:
            return out[:, 0], out[:, 1]
        r = self.radii + self.half_t
        w = np.stack([smp[0] for smp in samples])  # (n, 3, 3): W1, W2, W8
        x1, z1, x2, z2, x8, z8 = (w[:, 0, 0], w[:, 0, 2], w[:, 1, 0], w[:, 1, 2], w[:, 2, 0],
                                  w[:, 2, 2])
        mids = np.empty((n, 2, 2))
        mids[:, 0, 0], mids[:, 0, 1] = _span_middle(x1, z1, r[0], x2, z2, r[1])
        mids[:, 1, 0], mids[:, 1, 1] = _span_middle(x8, z8, r[7], x1, z1, r[0])
        pts = np.stack([smp[1] for smp in samples])  # (n, links, 3)
        d2 = ((pts[:, None, :, 0] - mids[:, :, 0:1]) ** 2
              + (pts[:, None, :, 2] - mids[:, :, 1:2]) ** 2)
        k = d2.argmin(axis=2)  # (n, 2): the hinge nearest each span's middle
        u = np.stack([smp[2] for smp in samples])
        f = np.stack([smp[3] for smp in samples])
        rows = np.arange(n)[:, None]
        uk = u[rows, k]
        out = -(f[rows, k] * uk).sum(axis=2)
        for col in range(2):
            for j in np.flatnonzero(self._is_root[k[:, col]]):
                rf = samples[j][4]
                e = self._root_eq_of[k[j, col]]
                out[j, col] = (float(rf[3 * e: 3 * e + 3] @ uk[j, col]) if rf is not None
                               else math.nan)
        return out[:, 0], out[:, 1]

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


def _span_middle(x1: Any, z1: Any, r1: Any, x2: Any, z2: Any, r2: Any) -> tuple[Any, Any]:
    """Middle of the straight belt span leaving circle 1 for circle 2 (clockwise loop; the
    two-circle case of :func:`xxbot.geometry.belt.belt_path`), element-wise over arrays of
    circles."""
    dx, dz = x2 - x1, z2 - z1
    L = np.hypot(dx, dz)
    dr = r1 - r2
    ell = np.sqrt(np.maximum(L * L - dr * dr, 0.0))
    hx, hz = dx / L, dz / L
    nx, nz = (ell * -hz + dr * hx) / L, (ell * hx + dr * hz) / L
    return (0.5 * (x1 + x2 + (r1 + r2) * nx), 0.5 * (z1 + z2 + (r1 + r2) * nz))
