"""Equilibrium at one station: active-set Newton on the KKT system (paper eqs. 2-22).

Formulation (see :mod:`xxbot.statics.model`): the stationarity of the potential energy ``E(q)``
(gravity of every body + preloaded springs, eq. 10) under the active constraints ``c_i(q) = 0``
(track length, wheel-terrain gaps, spring stops, arm hinge stops; ``c_i >= 0`` when inactive)
and the station ``x_A = s``, with the forces of the track and of the terrain's friction::

    -grad E(q) + sum_i lambda_i grad c_i(q) + Q_track(q, T_up, N, mu) = 0   (9 equations)
    c_i(q) = 0  (i active),   x_A - s = 0

Unknowns: ``q`` (9), the multipliers ``lambda_i`` (track tension T_up, normal forces N, stop
forces, hinge-stop moments) and the mobilised friction ratio ``mu``; a square system, with the
complementarity of every candidate constraint written with the Fischer-Burmeister function and
solved by semi-smooth Newton with the exact Jacobian.

**Traction and the tension steps (eqs. 11-20 with friction).** The normal forces are those of
frictionless contacts, as in the paper. What holds the robot at its station is the tangential
force of the terrain, the traction; it is statically indeterminate between the contacts, and the
rule here is *uniform mobilisation*: every loaded contact of a wheel W2..W8 the track wraps
supplies ``mu N_k`` along the terrain tangent, and every step edge the track wraps has a
tangential reaction ``mu`` times its normal one; ``mu`` is the smallest friction coefficient with
which every contact holds. Going round the loop from the sprocket, ``T_up`` on the span leaving
W1 steps up by ``mu N_k`` across each wheel with friction (the wheel turns freely: the moment of
its traction about the axle is the tension step times its radius, eq. 18 generalised) and is
multiplied across each step edge by the capstan factor of a point,
``(cos(phi/2) + mu sin(phi/2)) / (cos(phi/2) - mu sin(phi/2))`` for a deflection ``phi``
(:func:`xxbot.statics.kernels.contact_forces`); the span into W1 carries ``T_down`` and the
motor holds ``C = r1 (T_down - T_up)``. Every body then balances with the reported forces
(:mod:`xxbot.statics.audit`), and :mod:`xxbot.statics.paper_system` checks the same equations
written body by body.

**Solving.** Predicted from the previous station (warm start: pose, candidates, multipliers);
the track's loop (which wheels and step edges it wraps) is held fixed within each Newton solve
and checked afterwards; violated constraints are added and the solve repeated until consistent.
Full Newton steps first; if they fail, a damped Newton on ``|F|^2``; if that fails, a smoothing
continuation of the Fischer-Burmeister function (:data:`SMOOTHING_LEVELS`). Where all of that
fails a fallback minimises the energy with SLSQP (station force at A) from the same start and
restarts Newton from there.
"""

from __future__ import annotations

import contextlib
import math
import struct
from collections import OrderedDict
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from xxbot.description.robot import (
    ARM_NAMES,
    ARM_PIVOT_NAME,
    BODY_NAMES,
    SPRING_NAMES,
    WHEEL_BODY,
    WHEEL_NAMES,
    Robot,
)
from xxbot.errors import InputError
from xxbot.statics import kernels
from xxbot.statics.audit import audit_reported
from xxbot.statics.model import (
    CORNER_RIM_TOL,
    CROSS_ACCEPT_TOL,
    CROSS_TOL,
    KEEP_TOL,
    N_DOF,
    ON_CORNER_TOL,
    PINCH_GAP,
    SPAN_CURVATURE_MIN,
    WHEEL_BODY_INDEX,
    Frame,
    Loop,
    StaticsModel,
    loop_topology,
    near_pinches,
    taut_path_rows,
    taut_topology,
)
from xxbot.statics.result import (
    Equilibrium,
    ReportedArrays,
    Traction,
    reported_arrays,
)
from xxbot.statics.stability import stability_of

_WHEEL_BODIES = tuple(WHEEL_BODY[name] for name in WHEEL_NAMES)

#: Relative force tolerance of the Newton solve (x weight).
FORCE_TOL = 1e-10
#: Constraint tolerance of the Newton solve [m].
GEOM_TOL = 1e-12
#: Feasibility tolerance of inactive constraints [m].
FEAS_TOL = 1e-10
#: The compiled test that a solve's round is consistent (:meth:`StationSolver._consistent`)
#: computes a pinch's corner distance its own way: it takes the pinch as on its corner only
#: when that holds by this much more [m] (far above the round-off of a distance of 0.1 m);
#: nearer, the rounds' own test decides.
ON_CORNER_MARGIN = 1e-12
#: Smoothing levels (x weight) of the Fischer-Burmeister continuation, the last one exact.
SMOOTHING_LEVELS = (1e-1, 1e-2, 1e-3, 1e-5, 0.0)
#: Residual (x weight) below which a stalled full Newton step is taken with the mean of the
#: last two Jacobians (a solution on a kink).
KINK_RES = 1e-2
#: A full-step run stops, not converged, when its residuals repeat those of a cycle of 2-12
#: iterations to this relative tolerance (:func:`xxbot.statics.kernels._cycling`; 0: never):
#: it goes round the cycle until its iteration limit. Measured 25 Dec on eight 3-step grid
#: climbs (the benchmark's): 2018 full-step runs failed, 727 of them on such a cycle, and
#: stopping them there saves 13359 of the 148043 full-step evaluations; none of the 7380 runs
#: that converged repeated a cycle on the way. Replayed on the full-step runs of six short climbs
#: (``tests/test_statics_newton_cycles.py``; which runs they make depends on the BLAS's
#: round-off): no convergent run lost, 7105 evaluations saved of 3819 runs with one BLAS
#: thread, 6578 of 3874 with two. With two threads a tolerance of 1e-6 to 1e-2 loses one run
#: there, which repeats a cycle, leaves it and converges 13 iterations later.
CYCLE_RTOL = 1e-8
#: The damped iteration gives up when its line search needs a step shorter than
#: LINE_SEARCH_MIN of the Newton step, or when STALL_ITERATIONS steps in a row were shorter
#: than STALL_STEP: it is creeping along a kink of the merit (a contact switching), where it
#: does not converge. Measured on the default climb at 10 mm (13 Dec): the damped iterations
#: that converged never took a step shorter than 2^-7; those that failed spent ~150 residual
#: evaluations creeping to 1e-8 (most of the sweep's time). Since 25 Dec (session 25) the first
#: such step ends it (STALL_ITERATIONS 1, 3 before): judged on ``tools/step_agreement.py``'s
#: eight flights, 18 grid flights and eight more, the same agreement at every flight (3001,
#: 6121, 2808 stations) with 3.1-3.5 % fewer residual evaluations at 5 mm; the paper's
#: staircase gives the same stations both ways (the descent's reported Newton iterations differ
#: at a few stations), and the verdicts of 35 grid staircases at 5 and 1 mm are the same. The
#: same day STALL_STEP went from 2^-9 to 2^-8, SMOOTH_LINE_SEARCH_MIN from 2^-8 to 2^-6 and
#: SMOOTH_STALL_ITERATIONS from 3 to 2, together: the eight 3-step grid climbs of
#: ``tools/where_time_goes.py`` give the same stations bit for bit with 4.0 % fewer residual
#: evaluations, the three sets of flights the same agreement at every flight with 3.3-4.3 %
#: fewer, the 35 verdicts the same; the paper's ascent byte-identical files, the descent
#: within 1e-7 in ``climb.csv``'s printed digits (two stations, round-off). STALL_STEP 2^-7:
#: the same agreements, other stations in the eight climbs.
LINE_SEARCH_MIN = 2.0 ** -12
STALL_STEP = 2.0 ** -8
STALL_ITERATIONS = 1
#: The line search of a smoothed level of the continuation (smoothing > 0, a smooth merit)
#: gives up below this step. Measured on the default 5 mm ascent, the 10 mm ascent and the
#: 10 mm descent (20 Dec): the 170 levels of the continuation that converged never took a
#: step shorter than 2^-5; those that reached 2^-9 all failed. The failed smoothed levels spent
#: 25-30 % of the three climbs' residual evaluations; the bound saves 7-9 % of all. The damped
#: iteration on the exact merit keeps LINE_SEARCH_MIN: one of its convergent runs (the 10 mm
#: descent at 1.68 m) takes steps of 2^-12 before it converges. 2^-6 since 25 Dec (session 25,
#: with STALL_STEP above).
SMOOTH_LINE_SEARCH_MIN = 2.0 ** -6
#: A smoothed level also gives up when its merit is above SMOOTH_STALL_DECREASE of what it was
#: SMOOTH_STALL_ITERATIONS iterations before (it has stalled on a smooth merit: a local minimum
#: of ``|F|^2`` or a singular Jacobian). Measured on the same three climbs: the convergent
#: smoothed levels decreased their merit by at least 2.5 % over every three iterations; the
#: rule saves about 9800 of the 29100 residual evaluations the failed levels still spent with
#: SMOOTH_LINE_SEARCH_MIN (the three climbs together). (The damped iteration on the exact merit
#: has no such rule: at 1.68 m of the 10 mm descent it converges after three iterations that
#: decreased its merit by 0.14 %.) 2 iterations since 25 Dec (session 25, with STALL_STEP
#: above), and a fall of at least 2 % (1 % before; with climb.NEAR_DAMPED_STEPS at 5: the same
#: agreements or one station better at every flight of the three sets, the same 35 verdicts,
#: 1.0-1.9 % fewer residual evaluations at 5 mm; the paper's files the same but for the
#: descent's reported iterations).
SMOOTH_STALL_ITERATIONS = 2
SMOOTH_STALL_DECREASE = 0.98
#: Identical :meth:`StationSolver.solve` calls remembered (most recent first): the sweep solves
#: the same station from the same start again while it follows a branch and lands (measured 20
#: Dec: 28 of 995 solves of the 5 mm ascent, 60 of 629 of the 10 mm descent, each within 16
#: solves of the first); the answer is the same, so it is handed back again.
SOLVE_MEMO = 16
#: Smallest stability margin of a stable station [m]: a robot balanced on one support point
#: (margin 0) is in unstable equilibrium.
MIN_MARGIN = 1e-4
#: Multiplier sign tolerance (x weight).
SIGN_TOL = 1e-9



@dataclass
class ActiveSet:
    """The candidate constraints of a solve.

    The track is always a candidate. ``contacts`` are (wheel 0..7, terrain chain) pairs,
    ``stops`` (spring 0..3, "max"/"min"), ``hinges`` (arm 0..5 in ARM_NAMES order, "max"/"min":
    the upper / lower end of its rotation range); each is active or not according to its multiplier
    (complementarity is solved, not guessed).
    """

    contacts: list[tuple[int, int]] = field(default_factory=list)
    stops: list[tuple[int, str]] = field(default_factory=list)
    hinges: list[tuple[int, str]] = field(default_factory=list)
    #: The track's loop (a :attr:`~xxbot.statics.model.Loop.topology`: elements and pinches)
    #: held fixed during a Newton solve, None for the taut path of each configuration.
    topology: tuple | None = None

    def copy(self) -> ActiveSet:
        return ActiveSet(list(self.contacts), list(self.stops), list(self.hinges),
                         self.topology)

    @property
    def n(self) -> int:
        return 1 + len(self.contacts) + len(self.stops) + len(self.hinges)

    @property
    def pinches(self) -> list[tuple[int, int]]:
        """The (wheel, corner) pinches of the held topology, in the order of their lift
        unknowns."""
        return sorted(self.topology[1]) if self.topology is not None else []


@dataclass
class _Eval:
    F: np.ndarray
    J: np.ndarray
    fr: Frame
    loop: Loop
    energy: float
    gaps: tuple


@dataclass(frozen=True)
class _LoopNames:
    """What a result calls the elements of one loop topology: each step edge in loop order
    (``E<k>``), each span's first and last element, each edge's terrain vertex and which
    wheels the track wraps (8,) (read-only: results share it)."""

    edge_name: tuple[str, ...]
    span_start_of: tuple[str, ...]
    span_end_of: tuple[str, ...]
    edge_corner: tuple[int, ...]
    touched: np.ndarray


#: Stiffness scale turning a gap [m] into a force in the complementarity function [N/m].
KAPPA = 1e5
#: Gap below which a wheel-chain pair becomes a candidate [m].
WINDOW = 0.03
#: The most other track paths :meth:`StationSolver.solve_alternatives` solves from (fewest
#: wheels put in or out of the loop first). 24 until 25 Dec (session 24); measured then with
#: the landings' limit of full steps (``climb.LANDING_FULL_STEPS``), 12 against 24: the 5 and 1
#: mm sweeps of ``tools/step_agreement.py``'s eight flights agree at 3002 stations instead of
#: 2985 (120 x 300 mm 379 -> 396, the others the same) and those of 18 grid flights at 6089
#: instead of 6080 (three better, none worse), with 3.8 % and 5.9 % fewer residual
#: evaluations. (Session 22 measured the same without the limit: 6076 -> 6074 stations, 4.6 %
#: fewer evaluations.)
OTHER_PATH_TRIES = 12


class StationSolver:
    """Reusable solver of one robot on one terrain (keeps the compiled model).

    The complementarity conditions ``c_i >= 0, lambda_i >= 0, c_i lambda_i = 0`` of every
    candidate constraint are written with the Fischer-Burmeister function
    ``phi(a, b) = a + b - sqrt(a^2 + b^2)`` (``a = KAPPA c_i``, ``b = lambda_i``), so that one
    semi-smooth Newton solve finds the pose, the forces and which constraints are active.
    """

    def __init__(self, robot: Robot, terrain, *, mu_static: float = 0.9) -> None:
        self.model = StaticsModel(robot, terrain)
        self.robot = robot
        self.terrain = terrain
        self.mu_static = float(mu_static)
        self.W = self.model.weight
        #: per list of stop (hinge) candidates: their springs (arms), signs and bounds
        self._stop_rows: dict = {}
        self._hinge_rows: dict = {}
        self._contact_rows: dict = {}
        self._pinch_rows: dict = {}
        self._no_pinches = tuple(np.zeros(0, dtype=np.int64) for _ in range(4))
        self._tables_memo: dict = {}
        self._round_rows_memo: dict = {}
        self._unknown_rows_memo: dict = {}
        self._all_stops = (tuple((k, side) for k in range(4) for side in ("max", "min")),
                           tuple((a, side) for a in self.model.hinge_arms
                                 for side in ("max", "min")))
        self._names_memo: dict = {}
        m = self.model
        #: the terrain's rows :func:`xxbot.statics.kernels.round_clean` takes
        self._terrain_rows = (m.radii, m.corners, m.corner_chains)
        #: the last SOLVE_MEMO solves (and the last few fallbacks) by their exact inputs
        self._solve_memo: OrderedDict = OrderedDict()
        self._fallback_memo: OrderedDict = OrderedDict()
        #: ``(full, damped)``: the most iterations of a full-step and of a damped Newton run
        #: while :meth:`iterations_at_most` holds (None: the run's own limit)
        self.iteration_limits: tuple[int | None, int | None] = (None, None)

    @contextlib.contextmanager
    def iterations_at_most(self, full: int | None = None,
                           damped: int | None = None) -> Iterator[None]:
        """Within the block every full-step Newton run of this solver stops, not converged,
        after at most ``full`` iterations, and every damped run (each level of the smoothing
        continuation too) after ``damped`` (None: no limit of its own; a run's own limit if
        smaller). A landing's candidates (:func:`xxbot.statics.climb._land`,
        :data:`~xxbot.statics.climb.LANDING_FULL_STEPS`), the tries from a warm start's own
        pose (:func:`_from_warm_pose`, :data:`OWN_POSE_FULL_STEPS`), a landing's first try
        (:data:`~xxbot.statics.climb.NEAR_DAMPED_STEPS`) and the steps of the overdamped fall
        (:func:`xxbot.statics.climb._relaxed`, :data:`~xxbot.statics.climb.RELAX_DAMPED_STEPS`).
        Nested blocks keep the smaller limits; the previous ones are restored on exit."""
        def tighter(old: int | None, new: int | None) -> int | None:
            if new is None:
                return old
            return int(new) if old is None else min(old, int(new))

        previous = self.iteration_limits
        self.iteration_limits = (tighter(previous[0], full), tighter(previous[1], damped))
        try:
            yield
        finally:
            self.iteration_limits = previous

    def forget_solves(self) -> None:
        """Forget the remembered solves and fallbacks (:meth:`solve`, :meth:`fallback`): the
        next call solves again (a benchmark timing a solve it has seen before)."""
        self._solve_memo.clear()
        self._fallback_memo.clear()

    @property
    def hinge_rows(self) -> tuple[tuple, np.ndarray]:
        """Each arm's rotation range (ARM_NAMES order) and the kinematics' index of its hinge
        (taken once)."""
        rows = getattr(self, "_hinge_rows_cache", None)
        if rows is None:
            m = self.model
            rows = self._hinge_rows_cache = (
                tuple(self.robot.body(name).rotation_range for name in ARM_NAMES),
                np.array([m.kin.index(ARM_PIVOT_NAME[name]) for name in ARM_NAMES]))
        return rows

    @property
    def spring_bodies(self) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The bodies the springs' anchors a are on, and those their anchors b are on
        (SPRING_NAMES order; taken once)."""
        rows = getattr(self, "_spring_bodies_cache", None)
        if rows is None:
            springs = [self.robot.spring(name) for name in SPRING_NAMES]
            rows = self._spring_bodies_cache = (tuple(sp.body_a for sp in springs),
                                                tuple(sp.body_b for sp in springs))
        return rows

    def _stop_arrays(self, stops: list[tuple[int, str]]):
        """Springs, signs (-1 on the upper stop) and bounds of the stop candidates ``stops``
        (``c = sign (L - bound)``)."""
        key = tuple(stops)
        rows = self._stop_rows.get(key)
        if rows is None:
            m = self.model
            rows = self._stop_rows[key] = (
                np.array([sp for sp, _ in stops], dtype=int),
                np.array([-1.0 if side == "max" else 1.0 for _, side in stops]),
                np.array([m.Lmax[sp] if side == "max" else m.Lmin[sp] for sp, side in stops]))
        return rows

    def _hinge_arrays(self, hinges: list[tuple[int, str]]):
        """Arms, signs, bounds and constraint gradients (constant) of the hinge-stop candidates
        ``hinges`` (``c = sign (rot - bound)``)."""
        key = tuple(hinges)
        rows = self._hinge_rows.get(key)
        if rows is None:
            m = self.model
            arms = np.array([a for a, _ in hinges], dtype=int)
            signs = np.array([-1.0 if side == "max" else 1.0 for _, side in hinges])
            bounds = np.array([m.rot_hi[a] if side == "max" else m.rot_lo[a]
                               for a, side in hinges])
            grads = np.array([sg * m.rot_grad[a] for a, sg in zip(arms, signs, strict=True)])
            rows = self._hinge_rows[key] = (arms, signs, bounds, grads.reshape(-1, N_DOF))
        return rows

    # ------------------------------------------------------------------ residual
    def evaluate(self, x: np.ndarray, act: ActiveSet, s: float, hessian: bool = True,
                 smoothing: float = 0.0, residual: tuple | None = None,
                 pull: tuple | None = None) -> _Eval:
        """The residual ``F`` and its Jacobian ``J`` at ``x`` (the 9 DOFs, the candidates'
        multipliers in the order track, contacts, stops, hinges, the traction coefficient
        ``mu`` and the pinches' lifts) for the active set ``act`` at station ``s``: the
        generalised forces (9), the Fischer-Burmeister function of each candidate, the station
        and each pinch's identity ``|D| = r sec y``. ``F`` and ``J`` come from the compiled
        Newton iteration's own evaluation (:func:`xxbot.statics.kernels.newton` with no
        iteration: one compiled chain for both); the frame and the loop are built here for the
        checks that follow a solve. Without a held topology the loop is the taut path at ``x``
        (the loaded wheels kept), its pinches at zero lift without lift unknowns.
        ``hessian`` is kept for the callers: the Jacobian is always computed (the residual
        does not depend on it). ``residual``: ``(F, J)`` at ``x`` when the caller has them
        from that kernel (a converged full-step iteration), not evaluated again (nor its
        tables looked up). ``pull``: ``(c, q_ref)``, the viscous force ``-c (q - q_ref)``
        added to the generalised forces of z_A and the angles
        (:func:`xxbot.statics.kernels.newton`), None for none."""
        m = self.model
        x = np.ascontiguousarray(x, dtype=float)
        fr = m.frame(x[:N_DOF])
        nc = act.n
        if act.topology is not None:
            pinches = act.pinches
            lift = (dict(zip(pinches, x[N_DOF + nc + 1:N_DOF + nc + 1 + len(pinches)].tolist(),
                             strict=True)) if pinches else None)
            lp = m.loop(fr, topology=act.topology, lift=lift)
        else:
            # loaded wheels touch the track's line: keep them in the loop (no flicker of the
            # tension steps between equivalent topologies)
            lam = x[N_DOF:N_DOF + nc]
            lp = m.loop(fr, keep=frozenset(w for (w, _), v in zip(act.contacts, lam[1:],
                                                                  strict=False) if v > 0))
        if residual is not None:
            F, J = residual
        else:
            if act.topology is not None:
                tables = self._solve_tables(act)
            else:
                tables = self._solve_tables(act, lp.topology, lifts=False)
            *_, F, J = kernels.newton(
                x, float(s), 0, False, float(smoothing), FORCE_TOL, KINK_RES, LINE_SEARCH_MIN,
                STALL_STEP, STALL_ITERATIONS, SMOOTH_STALL_ITERATIONS, SMOOTH_STALL_DECREASE,
                CYCLE_RTOL, *tables, *_pull_args(pull))
        return _Eval(F, J, fr, lp, fr.energy_value, fr.chain_gaps)

    @staticmethod
    def _sprocket_position(lp: Loop) -> int:
        p1 = lp.element_position("W", 0)
        if p1 < 0:
            raise RuntimeError("the track does not wrap the sprocket")
        return p1

    def _contact_arrays(self, contacts: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray]:
        """The wheels and chains of a contact list, as arrays (built once per list)."""
        key = tuple(contacts)
        rows = self._contact_rows.get(key)
        if rows is None:
            rows = self._contact_rows[key] = (
                np.array([w for w, _ in contacts], dtype=np.int64),
                np.array([ch for _, ch in contacts], dtype=np.int64))
        return rows

    def _contact_positions(self, fr: Frame, lp: Loop, c_wheel: np.ndarray,
                           c_chain: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per contact, the loop position where its traction steps the track's tension (-1:
        none) and whether it loads its wheel's axle. The traction at a contact of a wheel in
        the loop loads the wheel at the axle (it turns freely); a wheel outside the loop
        presses the track onto a wrapped edge (:meth:`StaticsModel.edge_under`): the friction
        of that extra normal force steps the tension there (:meth:`track_forces`), the wheel
        gets none. The sprocket's
        own contacts step nothing."""
        m = self.model
        _, el_is_w, el_idx, _ = lp.topo.kernel_rows
        return kernels.contact_positions(c_wheel, c_chain, el_is_w, el_idx, m.corner_chains,
                                         m.corners, fr.wheel_pos)

    def _topology_pinch_arrays(self, topo, act: ActiveSet, pinches: list[tuple[int, int]]):
        """Per pinch of the held topology ``topo`` (a loop's ``topo``): its span in the loop,
        wheel, corner and the index of its wheel-chain contact in ``act.contacts`` (built once
        per topology and list)."""
        if not pinches:
            return self._no_pinches
        key = (topo, tuple(pinches), tuple(act.contacts))
        rows = self._pinch_rows.get(key)
        if rows is None:
            m = self.model
            span_of = {pair: j for j, pair in topo.pinch_spans.items()}
            rows = self._pinch_rows[key] = (
                np.array([span_of[pair] for pair in pinches], dtype=np.int64),
                np.array([w for w, _ in pinches], dtype=np.int64),
                np.array([e for _, e in pinches], dtype=np.int64),
                np.array([act.contacts.index((w, m.corner_chain(e))) for w, e in pinches],
                         dtype=np.int64))
        return rows

    def track_forces(self, fr: Frame, lp: Loop, act: ActiveSet, lam: np.ndarray, mu: float,
                     gaps, qs: np.ndarray, dqs: np.ndarray, hessian: bool = True,
                     pull_dy: list | None = None) -> dict:
        """Generalised force of the track and the traction on the robot, and its derivatives
        (the compiled :func:`xxbot.statics.kernels.track_forces`).

        Going round the loop from the sprocket, the span leaving W1 carries ``T_up = tau`` (the
        track's multiplier); across a wheel with terrain contacts the tension steps up by the
        traction ``mu N_k`` there (the wheel turns freely, eq. 18 generalised); across a step
        edge that deflects the track by ``phi`` it is multiplied by the capstan factor of a point
        with friction ``mu``, ``(cos(phi/2) + mu sin(phi/2)) / (cos(phi/2) - mu sin(phi/2))``, so
        that the edge's tangential reaction is ``mu`` times its normal one (eqs. 19-20 with
        friction). A wheel outside the loop that presses the track onto a step edge steps the
        tension there by its ``mu N``, the share :func:`xxbot.statics.kernels.press_share` of
        it before the edge's factor and the rest after it (so that the tension is the same on
        the two track paths where the wheel comes into the loop, on either side of the edge).
        The last span, into W1, carries ``T_down``; the motor holds
        ``C = r1 (T_down - T_up)`` and puts ``-C`` on SF (through the couple of the two spans on
        the sprocket). Returns ``r`` (9,), ``dq`` (9, 9), ``dtau`` (9,), ``dmu`` (9,),
        ``dlam`` (K, 9) (contacts), ``dy`` (9, P) (the lifts of the pinches, ``pull_dy``:
        their span and the derivative of its pull) and the span tensions ``T`` (n,) in loop
        order."""
        m = self.model
        K = len(act.contacts)
        pull_dy = pull_dy or []
        pin_span = np.array([j for j, _ in pull_dy], dtype=np.int64)
        dpull = np.array([v for _, v in pull_dy], dtype=float).reshape(len(pull_dy), N_DOF)
        _, el_is_w, el_idx, _ = lp.topo.kernel_rows
        c_wheel, c_chain = self._contact_arrays(act.contacts)
        c_pos, c_on = self._contact_positions(fr, lp, c_wheel, c_chain)
        gap, normal, _, interior = gaps
        lam = np.asarray(lam, dtype=float)
        r, dq, dtau, dmu, dlam, dy, T = kernels.track_forces(
            float(lam[0]), np.ascontiguousarray(lam[1:1 + K]), float(mu), bool(hessian),
            fr.wheel_pos, fr.wheel_jac, fr.body_ref, fr.lever, m.body_dof, m.radii,
            WHEEL_BODY_INDEX, gap, normal, interior, float(m.radii[0]), SPAN_CURVATURE_MIN,
            CAPSTAN_DEN_MIN, el_is_w, el_idx, lp.centers, lp.d, lp.ell, lp.wrap, lp.pinch,
            lp.dist, self._sprocket_position(lp), np.ascontiguousarray(qs),
            np.ascontiguousarray(dqs), c_wheel, c_chain, c_pos, c_on, pin_span, dpull)
        return {"r": r, "dq": dq, "dtau": dtau, "dmu": dmu, "dlam": dlam, "dy": dy, "T": T}

    # ------------------------------------------------------------------ Newton
    def newton(self, x0: np.ndarray, act: ActiveSet, s: float, max_iter: int = 25,
               quick: bool = False, pull: tuple | None = None):
        """Semi-smooth Newton: full steps first (limited in size), then, if that fails, from the
        start again with backtracking on ``|F / W|^2``.

        The merit ``|F|^2`` of the Fischer-Burmeister system has local minima where contacts
        switch; full steps cross them and converge in most cases the damped iteration stalls
        in. Returns (x, eval, converged, iterations). A diverging iterate overflows (it is
        rejected by the finiteness checks, not reported as a floating-point warning).
        ``pull``: a viscous pull, as :meth:`evaluate` takes it. At most ``2 max_iter`` full
        steps and ``max_iter`` damped iterations (each level of the smoothing continuation
        too), fewer under :meth:`iterations_at_most`."""
        with np.errstate(over="ignore", invalid="ignore"):
            return self._newton(x0, act, s, max_iter, quick, pull)

    def _newton(self, x0: np.ndarray, act: ActiveSet, s: float, max_iter: int, quick: bool,
                pull: tuple | None = None):
        full, damped = self.iteration_limits
        n_full = 2 * max_iter if full is None else min(2 * max_iter, full)
        n_damped = max_iter if damped is None else min(max_iter, damped)
        x, ev, ok, it_full = self._newton_full(x0, act, s, n_full, pull, quick=quick)
        if ok:
            return x, ev, ok, it_full
        # a failed full-step iteration hands back its evaluation at x0 (None if it raised): the
        # same as evaluating there again, which the damped iteration starts with
        ev0 = ev
        if quick:  # full steps only (a candidate among many); no evaluation, see _newton_full
            return x0, ev0, False, it_full
        x, ev_damped, ok, it = self._newton_damped(x0, act, s, n_damped, ev0=ev0, pull=pull)
        if ok:
            return x, ev_damped, ok, it + it_full
        # smoothing continuation: phi_eps(a, b) = a + b - sqrt(a^2 + b^2 + 2 eps^2) is smooth,
        # its solution moves continuously to the complementarity one as eps -> 0
        xs = x0.copy()
        n_it = it + it_full
        for eps in SMOOTHING_LEVELS:
            xs, ev, ok_eps, k = self._newton_damped(xs, act, s, n_damped, eps * self.W,
                                                    pull=pull)
            n_it += k
            if not ok_eps:
                break
        else:
            return xs, ev, True, n_it
        # the damped iteration's evaluation is the one at its last iterate x
        return x, ev_damped, False, n_it

    def _newton_full(self, x0: np.ndarray, act: ActiveSet, s: float, max_iter: int,
                     pull: tuple | None = None, quick: bool = False):
        """Full Newton steps (limited in size), at most ``max_iter``; compiled
        (:func:`xxbot.statics.kernels.newton`, full steps), the loop's topology held fixed. Returns
        (x, eval, converged, iterations); when it does not converge, ``x0`` and the evaluation
        at ``x0`` (None if that raised). ``quick`` (a quick solve's try, whose failure nobody
        evaluates: :meth:`solve`): a run that failed without raising gives None for the
        evaluation, none is made; where the compiled iteration raised, ``x0`` is evaluated and
        an error there raised, as before. No bound on the residual: a convergent run of the
        front-first 10 mm descent (1.52 m) passes 1e18 x weight and converges a few steps later
        (its multipliers enter linearly: one step puts them back). Close to a solution on a
        kink of the problem (a wheel on the edge of a nosing, where the gap's curvature jumps)
        Newton alternates between the two sides: the mean of their Jacobians then points at
        the kink (below :data:`KINK_RES`, where the residual fell by less than half)."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        raised = False
        try:
            tables = self._solve_tables(act)
            x, ok, it, _, F, J = kernels.newton(
                x0, float(s), int(max_iter), False, 0.0, FORCE_TOL, KINK_RES, LINE_SEARCH_MIN,
                STALL_STEP, STALL_ITERATIONS, SMOOTH_STALL_ITERATIONS, SMOOTH_STALL_DECREASE,
                CYCLE_RTOL, *tables, *_pull_args(pull))
            if ok:
                # a converged full-step run returns its evaluation at x
                return x, self.evaluate(x, act, s, residual=(F, J), pull=pull), True, it
        except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
            raised = True
        if quick:
            return (x0.copy(), self.evaluate(x0, act, s, pull=pull) if raised else None, False,
                    max_iter)
        try:
            ev0 = self.evaluate(x0, act, s, pull=pull)
        except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
            ev0 = None
        return x0.copy(), ev0, False, max_iter

    def _solve_tables(self, act: ActiveSet, topology: tuple | None = None,
                      lifts: bool = True) -> tuple:
        """What :func:`xxbot.statics.kernels.station_residual` takes besides the unknowns for
        the active set ``act`` and its held topology (built once per set): the frame's tables,
        the model's constants, the loop's rows and the active set's arrays. ``topology``: the
        loop's topology instead of ``act``'s; ``lifts`` False: its pinches at zero lift, with
        no lift unknowns (:meth:`evaluate` without a held topology). Raises RuntimeError when
        the topology does not wrap the sprocket."""
        topology = act.topology if topology is None else topology
        key = (topology, lifts, tuple(act.contacts), tuple(act.stops), tuple(act.hinges))
        tables = self._tables_memo.get(key)
        if tables is not None:
            return tables
        if topology is None:
            raise ValueError("a compiled solve needs the loop's topology held fixed")
        m = self.model
        topo = loop_topology(*topology)
        pinches = sorted(topology[1]) if lifts else []
        pin_src = np.full(topo.n, -1, dtype=np.int64)
        for j, pair in topo.pin_pairs:
            if pair in pinches:
                pin_src[j] = pinches.index(pair)
        p1 = topo.position.get(("W", 0), -1)
        if p1 < 0:
            raise RuntimeError("the track does not wrap the sprocket")
        jac_rows, el_is_w, el_idx, el_body = topo.kernel_rows
        c_wheel, c_chain = self._contact_arrays(act.contacts)
        model = (KAPPA, float(self.W), m.body_dof, m.radii, WHEEL_BODY_INDEX, m.corners,
                 float(m.L_nom), float(m.radii[0]), SPAN_CURVATURE_MIN, CAPSTAN_DEN_MIN,
                 m.corner_chains, m._arm_dof, m._arm_design)
        loop_rows = (jac_rows, el_is_w, el_idx, el_body, topo.pin, pin_src, int(p1))
        active = (c_wheel, c_chain, *self._stop_arrays(act.stops),
                  *self._hinge_arrays(act.hinges),
                  *self._topology_pinch_arrays(topo, act, pinches), int(act.n))
        tables = (m._frame_tables, model, loop_rows, active)
        if len(self._tables_memo) > 4096:
            self._tables_memo.clear()
        self._tables_memo[key] = tables
        return tables

    def _newton_damped(self, x0: np.ndarray, act: ActiveSet, s: float, max_iter: int = 25,
                       smoothing: float = 0.0, ev0: _Eval | None = None,
                       pull: tuple | None = None):
        """Newton with backtracking on ``|F / W|^2`` (``smoothing``: of the Fischer-Burmeister
        function, see :meth:`evaluate`); compiled (:func:`xxbot.statics.kernels.newton`, damped),
        the loop's topology held fixed. A step is taken at the first of ``1, 1/2, 1/4, ...``
        that decreases the merit (Armijo, 1e-4), down to :data:`LINE_SEARCH_MIN`
        (:data:`SMOOTH_LINE_SEARCH_MIN` when smoothed); the iteration stops after
        :data:`STALL_ITERATIONS` steps in a row shorter than :data:`STALL_STEP` (one), and a
        smoothed one when the merit fell by less than :data:`SMOOTH_STALL_DECREASE` over
        :data:`SMOOTH_STALL_ITERATIONS` steps. ``ev0``: the evaluation at ``x0`` when the
        caller has it (returned as it is when the iteration stops at ``x0``). Returns (x, eval
        at x, converged, iterations)."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        alpha_min = SMOOTH_LINE_SEARCH_MIN if smoothing > 0 else LINE_SEARCH_MIN
        x, ok, it, _, _, _ = kernels.newton(
            x0, float(s), int(max_iter), True, float(smoothing), FORCE_TOL, KINK_RES, alpha_min,
            STALL_STEP, STALL_ITERATIONS, SMOOTH_STALL_ITERATIONS, SMOOTH_STALL_DECREASE,
            CYCLE_RTOL, *self._solve_tables(act), *_pull_args(pull))
        if ev0 is not None and np.array_equal(x, x0):
            return x, ev0, ok, it
        return x, self.evaluate(x, act, s, smoothing=smoothing, pull=pull), ok, it

    # ------------------------------------------------------------------ candidates
    def multipliers(self, x: np.ndarray, act: ActiveSet, zero_below: float | None = None
                    ) -> dict:
        """Multipliers by key: ("track",), ("contact", (w, chain)), ("stop", (k, side)),
        ("hinge", (arm, side)), "Ft" and ("lift", (w, corner)). ``zero_below``: the track's,
        contacts', stops' and hinges' multipliers below it are given as 0.0 (a result's
        round-off of an inactive constraint)."""
        n = act.n
        keys = self._keys(act)
        # Python floats (the same values): iterating the array itself would box each entry
        values = x[N_DOF:].tolist()
        if zero_below is None:
            out = dict(zip(keys, values[:n], strict=True))
        else:
            out = {key: 0.0 if v < zero_below else v
                   for key, v in zip(keys, values[:n], strict=True)}
        out["Ft"] = values[n]
        if act.topology is not None:
            for i, pair in enumerate(act.pinches):
                out[("lift", pair)] = values[n + 1 + i]
        return out

    def _keys(self, act: ActiveSet) -> tuple:
        """The keys of :meth:`multipliers`' first ``act.n`` entries, in the order of the
        unknowns (the track's, the contacts', the stops', the hinges'; built once per set)."""
        return self._unknown_rows(act)[0]

    def _unknown_rows(self, act: ActiveSet) -> tuple[tuple, tuple]:
        """:meth:`_keys` and the start value of each of those unknowns when no multiplier is
        given (:meth:`pack`), built once per set."""
        set_key = (tuple(act.contacts), tuple(act.stops), tuple(act.hinges))
        rows = self._unknown_rows_memo.get(set_key)
        if rows is None:
            keys = ((("track",),) + tuple(("contact", ws) for ws in act.contacts)
                    + tuple(("stop", st) for st in act.stops)
                    + tuple(("hinge", hs) for hs in act.hinges))
            nc = len(act.contacts)
            # a contact without a multiplier starts carrying a share of the weight: with all of
            # them at zero the traction's column of the Jacobian (sum of N_k G_k) would vanish
            share = self.W / max(1, nc)
            starts = (0.4 * self.W,) + (share,) * nc + (0.0,) * (len(keys) - 1 - nc)
            if len(self._unknown_rows_memo) > 4096:
                self._unknown_rows_memo.clear()
            rows = self._unknown_rows_memo[set_key] = (keys, starts)
        return rows

    def pack(self, q: np.ndarray, act: ActiveSet, lam: dict | None = None) -> np.ndarray:
        """Unknown vector from a pose, candidates and (partial) multipliers: the track's
        tension starts at 0.4 weights, a contact at its share of the weight, the stops,
        hinges, the traction coefficient and the lifts at 0, where ``lam`` has no value."""
        keys, starts = self._unknown_rows(act)
        pinches = act.pinches
        if not lam:
            return np.concatenate([q, starts, np.zeros(1 + len(pinches))])
        get = lam.get
        vals = [get(key, start) for key, start in zip(keys, starts, strict=True)]
        vals.append(get("Ft", 0.0))
        if pinches:
            vals += [get(("lift", p), 0.0) for p in pinches]
        return np.concatenate([q, vals])

    def candidates(self, fr: Frame, act: ActiveSet | None, window: float = WINDOW) -> ActiveSet:
        """Candidates near ``fr`` (plus those of ``act`` still within 3 windows)."""
        gap = self.model.chain_gaps(fr)[0]
        wheels, chains = np.nonzero(gap < window)
        near = set(zip(wheels.tolist(), chains.tolist(), strict=True))
        if act is not None:
            near.update(ws for ws in act.contacts if gap[ws[0], ws[1]] < 3 * window)
        # every spring stop is a candidate (a spring may travel to its stop during the solve),
        # and likewise every hinge stop of an arm with a rotation range
        stops, hinges = self._all_stops
        return ActiveSet(sorted(near), list(stops), list(hinges))

    def violations(self, ev: _Eval, act: ActiveSet) -> list:
        """Constraints violated at the solution that are not candidates."""
        m = self.model
        gap = ev.gaps[0]
        out = []
        have = set(act.contacts)
        ws, cs = np.nonzero(gap < -FEAS_TOL)
        for wc in zip(ws.tolist(), cs.tolist(), strict=True):
            if wc not in have:
                out.append(("contact", wc))
        L = ev.fr.spring_lengths
        st = set(act.stops)
        for k in range(4):
            if L[k] > m.Lmax[k] + FEAS_TOL and (k, "max") not in st:
                out.append(("stop", (k, "max")))
            if L[k] < m.Lmin[k] - FEAS_TOL and (k, "min") not in st:
                out.append(("stop", (k, "min")))
        rot = m.arm_rotations(ev.fr.q)
        hs = set(act.hinges)
        for a in m.hinge_arms:
            if rot[a] > m.rot_hi[a] + FEAS_TOL and (a, "max") not in hs:
                out.append(("hinge", (a, "max")))
            if rot[a] < m.rot_lo[a] - FEAS_TOL and (a, "min") not in hs:
                out.append(("hinge", (a, "min")))
        return out

    def solve(self, q0: np.ndarray, act: ActiveSet, s: float, lam0: dict | None = None,
              max_rounds: int = 8, signature0: tuple | None = None, quick: bool = False,
              pull: tuple | None = None):
        """Newton with the track's loop held fixed, then check the loop and add violated
        constraints, until consistent. Returns (x, act, ev, ok, iterations, message); ``ev``
        is None where a ``quick`` solve's Newton run failed (nothing is evaluated for it).

        The solve depends on its arguments only; the last :data:`SOLVE_MEMO` ones are
        remembered by their exact values (bits) and a repeated call gets the same answer (``x``
        and ``act`` as copies) without solving again.

        A wheel and a step edge next to each other in the loop, the wheel within
        :data:`~xxbot.statics.model.PINCH_GAP` of the corner and the corner its nearest point of
        that terrain chain, are solved as a pinch (:func:`~xxbot.statics.model.fixed_loop`):
        the lift angle is an unknown, complementary to the wheel's contact force there.
        ``signature0``: the loop (a :attr:`~xxbot.statics.model.Loop.signature`) of the first
        Newton solve instead of the taut path at ``q0``; ``quick``: full Newton steps only, no
        damped or smoothed iteration (for one candidate among many); ``pull``: ``(c, q_ref)``,
        a viscous force ``-c (q - q_ref)`` on the generalised forces of z_A and the angles (a
        step of the overdamped fall, :func:`xxbot.statics.climb._relaxed`), None for none.
        The Newton runs keep the solver's :attr:`iteration_limits` (part of the memo's key)."""
        key = _solve_key(q0, act, s, lam0, max_rounds, signature0, quick, pull,
                         self.iteration_limits)
        memo = self._solve_memo
        out = memo.get(key)
        if out is None:
            out = self._solve(q0, act, s, lam0, max_rounds, signature0, quick, pull)
            memo[key] = (out[0].copy(), out[1].copy()) + tuple(out[2:])
            if len(memo) > SOLVE_MEMO:
                memo.popitem(last=False)
            return out
        memo.move_to_end(key)
        return (out[0].copy(), out[1].copy()) + tuple(out[2:])

    def _solve(self, q0: np.ndarray, act: ActiveSet, s: float, lam0: dict | None,
               max_rounds: int, signature0: tuple | None, quick: bool,
               pull: tuple | None = None):
        """:meth:`solve` without the memo."""
        total = 0
        m = self.model
        tried: set = set()
        dropped: set = set()  # pinches that left their corner: not tried again
        q = np.asarray(q0, dtype=float).copy()
        lam = dict(lam0 or {})

        def free_topology(aa, signature=None):
            # the taut path at q with the loaded wheels kept (as evaluate builds it for a free
            # topology: a contact without a multiplier starts loaded, see pack)
            fr0 = m.frame(q)
            share = self.W / max(1, len(aa.contacts))
            loaded = frozenset(w for w, ch in aa.contacts
                               if lam.get(("contact", (w, ch)), share) > 0)
            sig, pinch = m.taut_topology(fr0, keep=loaded)
            if signature is not None:
                sig = signature
                pinch = near_pinches(sig, fr0.pos[m.i_wheel], m.radii, m.corners)
            keep = set()
            gap0 = fr0.chain_gaps[0]
            for w, e in pinch - dropped:
                if (w, m.corner_chain(e)) in aa.contacts and m.on_corner(fr0, gap0, w, e):
                    keep.add((w, e))
                    if ("lift", (w, e)) not in lam:
                        g = max(m.corner_gap(fr0, w, e), 0.0)
                        lam[("lift", (w, e))] = math.acos(m.radii[w] / (m.radii[w] + g))
            return sig, frozenset(keep)

        ev = None
        next_signature = signature0
        for _ in range(max_rounds):
            # the track's topology is held fixed in each Newton solve, then checked
            act = act.copy()
            act.topology = free_topology(act, next_signature)
            next_signature = None
            x = self.pack(q, act, lam)
            x, ev, ok, it = self.newton(x, act, s, quick=quick, pull=pull)
            total += it
            if not ok:
                return x, act, ev, False, total, "Newton did not converge"
            if self._consistent(x, act, ev):
                return x, act, ev, True, total, "ok"
            lam = self.multipliers(x, act)
            q = x[:N_DOF].copy()
            defects = m.topology_defects(ev.fr, ev.loop)
            # a loaded wheel outside the loop may touch the terrain only at a wrapped corner;
            # one on a tread or riser stands on a span lying there: it belongs in the loop
            interior = ev.gaps[3]
            outside = {w for w, ch in act.contacts
                       if lam[("contact", (w, ch))] > 0 and interior[w, ch]
                       and ev.loop.element_position("W", w) < 0}
            defects += [f"W{w + 1} loaded on the track outside the loop" for w in sorted(outside)]
            if defects:
                dropped |= set(m.pinches_off_corner(ev.fr, ev.loop))
                if outside:
                    loaded = {w for w, ch in act.contacts if lam[("contact", (w, ch))] > 0}
                    next_signature, _ = taut_topology(
                        ev.fr.pos[m.i_wheel], m.radii, m.corners, keep=frozenset(loaded),
                        force=frozenset(outside), pinches=False)
                top = free_topology(act, next_signature)
                if top in tried or top == act.topology:
                    return x, act, ev, False, total, ("no consistent track path ("
                                                      + ", ".join(defects) + ")")
                tried.add(act.topology)
                continue
            viol = self.violations(ev, act)
            if viol:
                act = act.copy()
                for kind, key in viol:
                    {"contact": act.contacts, "stop": act.stops,
                     "hinge": act.hinges}[kind].append(key)
                    lam[(kind, key)] = 0.0
                continue
            return x, act, ev, True, total, "ok"
        return x, act, ev, False, total, "no consistent contact set"

    def _loop_names(self, lp: Loop) -> _LoopNames:
        """The names a result gives the elements of ``lp``'s topology (built once per
        topology, :class:`_LoopNames`)."""
        topo = lp.topo
        hit = self._names_memo.get(id(topo)) if topo is not None else None
        if hit is not None and hit[0] is topo:
            return hit[1]
        # the k-th step edge round the loop is "E<k>" (named by its corner: a corner met twice
        # takes the later name at both places)
        edge_names: dict[int, str] = {}
        k_edge = 0
        for kind, i in zip(lp.kind, lp.index, strict=True):
            if kind == "E":
                edge_names[i] = f"E{k_edge}"
                k_edge += 1
        elems = [nm if kind == "W" else edge_names[i]
                 for nm, kind, i in zip(lp.names, lp.kind, lp.index, strict=True)]
        edges = [i for kind, i in zip(lp.kind, lp.index, strict=True) if kind == "E"]
        wheels = {i for kind, i in zip(lp.kind, lp.index, strict=True) if kind == "W"}
        touched = np.array([w in wheels for w in range(8)])
        touched.flags.writeable = False
        names = _LoopNames(
            edge_name=tuple(edge_names[i] for i in edges), span_start_of=tuple(elems),
            span_end_of=tuple(elems[1:] + elems[:1]),
            edge_corner=tuple(int(self.model.corner_vertex[i]) for i in edges),
            touched=touched)
        if topo is not None:
            if len(self._names_memo) > 4096:
                self._names_memo.clear()
            self._names_memo[id(topo)] = (topo, names)
        return names

    def _consistent(self, x: np.ndarray, act: ActiveSet, ev: _Eval) -> bool:
        """Whether the converged round at ``x`` ends the solve (:meth:`solve`): the held
        loop has no defect (:meth:`~xxbot.statics.model.StaticsModel.topology_defects`), no
        loaded wheel outside it stands on a tread or riser and nothing but candidates is
        violated (:meth:`violations`); one compiled test
        (:func:`xxbot.statics.kernels.round_clean`). False also where it cannot tell (a loop
        without its topology's arrays): the rounds then look for themselves, and say why."""
        lp, fr = ev.loop, ev.fr
        if lp.topo is None:
            return False
        key = (tuple(act.contacts), tuple(act.stops), tuple(act.hinges))
        rows = self._round_rows_memo.get(key)
        if rows is None:
            rows = self._round_rows(act, ev.gaps[0].shape)
            if len(self._round_rows_memo) > 4096:
                self._round_rows_memo.clear()
            self._round_rows_memo[key] = rows
        contact_rows, contact, stop_rows, hinge_rows = rows
        _, el_is_w, el_idx, _ = lp.topo.kernel_rows
        gap, _, _, interior = ev.gaps
        return bool(kernels.round_clean(
            el_is_w, el_idx, lp.wrap, lp.start, lp.d, lp.ell, *lp.topo.pinch_rows,
            fr.wheel_pos, *self._terrain_rows, gap, interior, *contact_rows,
            x[N_DOF + 1:N_DOF + 1 + len(act.contacts)], contact, fr.spring_lengths,
            *stop_rows, fr.q, *hinge_rows))

    def _round_rows(self, act: ActiveSet, gap_shape: tuple) -> tuple:
        """What :func:`xxbot.statics.kernels.round_clean` takes for the candidates of ``act``
        besides the round's own arrays, grouped as :meth:`_consistent` hands them on: the
        contacts' wheels and chains, their mask (``gap_shape``), the springs' bounds with the
        stops' mask, then the arms' tables with the hinges' mask and the rest of the kernel's
        constants (built once per set)."""
        m = self.model
        contact = np.zeros(gap_shape, dtype=bool)
        for w, ch in act.contacts:
            contact[w, ch] = True
        stop = np.zeros((4, 2), dtype=bool)
        for k, side in act.stops:
            stop[k, 0 if side == "max" else 1] = True
        hinge = np.zeros((len(m.rot_hi), 2), dtype=bool)
        for a, side in act.hinges:
            hinge[a, 0 if side == "max" else 1] = True
        return (self._contact_arrays(act.contacts), contact, (m.Lmax, m.Lmin, stop),
                (m._arm_dof, m._arm_design, np.array(m.hinge_arms, dtype=np.int64), m.rot_lo,
                 m.rot_hi, hinge, *taut_path_rows(), KEEP_TOL, CROSS_ACCEPT_TOL, FEAS_TOL,
                 CORNER_RIM_TOL, CROSS_TOL, ON_CORNER_TOL, ON_CORNER_MARGIN))

    def solve_alternatives(self, q0: np.ndarray, act: ActiveSet, s: float,
                           lam0: dict | None = None, max_tries: int = OTHER_PATH_TRIES):
        """:meth:`solve` from other track paths: where a branch has ended, the robot lands
        with a different set of wheels on the track (a wheel that pressed the track onto a
        nosing from inside the loop comes onto it, one that was on it lifts). The wheels
        within :data:`WINDOW` of the terrain are put in or out of the loop, fewest changes
        first, up to ``max_tries`` solves. Returns the first consistent solution as
        :meth:`solve` does, or None."""
        from itertools import combinations

        m = self.model
        fr = m.frame(q0)
        c = fr.pos[m.i_wheel]
        base = m.loop(fr)
        inside = {i for k, i in base.signature if k == "W"}
        gap = m.chain_gaps(fr)[0]
        near = [w for w in range(1, 8) if float(np.min(gap[w])) < WINDOW]
        seen = {base.signature}
        tries = 0
        for n_flip in range(1, len(near) + 1):
            for flip in combinations(near, n_flip):
                want_in = (inside ^ set(flip)) & set(near)
                signature, _ = taut_topology(c, m.radii, m.corners, force=frozenset(want_in),
                                             exclude=frozenset(set(near) - want_in),
                                             pinches=False)
                if signature in seen:
                    continue
                seen.add(signature)
                tries += 1
                out = self.solve(q0, act, s, lam0, signature0=signature, quick=True)
                if out[3]:
                    return out
                if tries >= max_tries:
                    return None
        return None

    # ------------------------------------------------------------------ start & fallback
    def initial_guess(self, s: float, vertical: bool = False) -> np.ndarray:
        """The design pose at ``x_A = s``, lowered onto the terrain until the first ground wheel
        W3..W8 touches it (``vertical``: touches the profile straight below it; otherwise its
        nearest point, which may be a nosing beside it)."""
        m = self.model
        q = self.robot.design_dofs.copy()
        q[0] = s
        q[1] = float(m.vertices[:, 1].max()) + 1.0  # above everything, then lowered
        fr = m.frame(q)
        if not vertical:
            q[1] -= float(np.min(m.chain_gaps(fr)[0][2:]))
            return q
        c = fr.pos[m.i_wheel]
        a, b = m.seg_a, m.seg_b
        lo, hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
        sloped = (hi - lo) > 1e-12  # vertical risers are covered by the treads they join
        dx = np.where(sloped, b[:, 0] - a[:, 0], 1.0)
        u = np.linspace(-1.0, 1.0, 41)
        drop = np.inf
        for w in range(2, 8):
            r = m.radii[w]
            x = c[w, 0] + r * u
            # height of the profile under each sample: the highest non-vertical segment there
            over = (x[:, None] >= lo[None]) & (x[:, None] <= hi[None]) & sloped[None]
            z = a[None, :, 1] + (x[:, None] - a[None, :, 0]) / dx[None] * (b - a)[None, :, 1]
            h = np.where(over, z, -np.inf).max(axis=1)
            bottom = c[w, 1] - r * np.sqrt(np.clip(1.0 - u * u, 0.0, 1.0))
            drop = min(drop, float(np.min(bottom - h)))
        q[1] -= drop
        return q

    def start_set(self, q: np.ndarray, act: ActiveSet | None = None) -> ActiveSet:
        """Candidates at ``q`` (plus those of ``act`` still near)."""
        return self.candidates(self.model.frame(q), act)

    def energy_constraints(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inequality constraints ``g(q) >= 0`` of the minimum-energy problem (track length,
        every wheel-chain gap, both spring stops, both hinge stops; scaled) and their Jacobian
        ``(n, 9)``: the track through the spans' pulls (a pinch's at its lift), each gap along
        its normal, the spring lengths' gradients, the hinges' constant rows. Used by
        :meth:`fallback` (SLSQP)."""
        return self.energy_and_constraints(q)[2:]

    def energy_and_constraints(self, q: np.ndarray):
        """The energy of eq. 10 with its gradient and :meth:`energy_constraints` at ``q``, in
        one compiled call (:func:`xxbot.statics.kernels.energy_and_constraints`). Returns
        ``(E, gE, val, jac)``."""
        tables = getattr(self, "_energy_tables", None)
        if tables is None:
            m = self.model
            arms = np.asarray(m.hinge_arms, dtype=np.int64)
            tables = self._energy_tables = (
                m._frame_tables, m.radii, np.ascontiguousarray(m.corners).reshape(-1, 2),
                *taut_path_rows(), CORNER_RIM_TOL, CROSS_TOL,
                PINCH_GAP, WHEEL_BODY_INDEX, float(m.L_nom), m.Lmax, m.Lmin, m._arm_dof,
                m._arm_design, arms, m.rot_lo, m.rot_hi,
                np.ascontiguousarray(m.rot_grad[arms]).reshape(-1, N_DOF), m.body_dof,
                SPAN_CURVATURE_MIN)
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (N_DOF,):
            raise ValueError(f"q must have shape ({N_DOF},), not {q.shape}")
        return kernels.energy_and_constraints(q, *tables)

    def fallback(self, q0: np.ndarray, s: float) -> np.ndarray | None:
        """Minimum energy by SLSQP with ``x_A = s`` (a pose to restart Newton from).

        Deterministic: the last few (q0, s) are remembered by their bits and a repeated call
        (the sweep's landings ask again from the same pose, measured 20 Dec: 7 of the 46 calls
        of the 5 mm ascent, each right after the first) gets a copy of the same pose."""
        key = (np.asarray(q0, dtype=float).tobytes(), _bits(s))
        memo = self._fallback_memo
        if key in memo:
            memo.move_to_end(key)
            out = memo[key]
            return None if out is None else out.copy()
        out = self._fallback(q0, s)
        memo[key] = None if out is None else out.copy()
        if len(memo) > 4:
            memo.popitem(last=False)
        return out

    def _fallback(self, q0: np.ndarray, s: float) -> np.ndarray | None:
        """:meth:`fallback` without the memo: SLSQP (``maxiter`` :data:`FALLBACK_MAXITER`,
        ``ftol`` 1e-12) on the
        energy and the constraints of one compiled call per point
        (:meth:`energy_and_constraints`), driven directly
        (:func:`xxbot.statics.slsqp_driver.minimize_slsqp`: the same steps as
        ``scipy.optimize.minimize``, without its wrappers)."""
        from xxbot.statics.slsqp_driver import minimize_slsqp

        def evaluate(z):
            E, g, val, jac = self.energy_and_constraints(np.concatenate([[s], z]))
            return E, g[1:], val, jac[:, 1:]

        try:
            run = minimize_slsqp(evaluate, q0[1:], maxiter=FALLBACK_MAXITER, ftol=1e-12)
        except (ValueError, RuntimeError, FloatingPointError):
            return None
        if not np.isfinite(run.x).all() or np.abs(run.x - q0[1:]).max() > 1.0:
            return None
        return np.concatenate([[s], run.x])


#: The most SLSQP iterations of the energy minimum that restarts Newton
#: (:meth:`StationSolver.fallback`; 80 until 25 Dec, session 25). SLSQP ends by its line search
#: (exit mode 8) after a median of 19 iterations; the runs that go on past 40 wander (one of the
#: grid's went to z_A = -4.6e7 m, rejected by the 1 m bound below). Measured 25 Dec against 80:
#: the eight 3-step grid climbs of ``tools/where_time_goes.py`` the same stations bit for bit
#: with 13 % fewer energy evaluations (15044 -> 13023); ``tools/step_agreement.py`` on its eight
#: flights the same agreements (3002 stations) and on 18 grid flights 6108 instead of 6089
#: (better on four, worse on none). At 30 the paper's descent agrees at 399 of 403 stations.
FALLBACK_MAXITER = 40


#: Smallest denominator ``cos - mu sin`` (over ``cos``) of the capstan ratio: beyond it
#: (``mu tan(phi/2) >= 1``, a self-locking edge, met only by Newton iterates) the ratio is
#: clamped.
CAPSTAN_DEN_MIN = 1e-3


# ---------------------------------------------------------------------- public API
_SOLVERS: dict[tuple[int, int, float], StationSolver] = {}


def get_solver(robot: Robot, terrain, mu_static: float = 0.9) -> StationSolver:
    """A cached :class:`StationSolver` for this robot and terrain."""
    key = (id(robot), id(terrain), float(mu_static))
    sol = _SOLVERS.get(key)
    if sol is None or sol.robot is not robot or sol.terrain is not terrain:
        if len(_SOLVERS) > 16:
            _SOLVERS.clear()
        sol = StationSolver(robot, terrain, mu_static=mu_static)
        _SOLVERS[key] = sol
    return sol


@dataclass
class WarmStart:
    """What a sweep carries from one station to the next."""

    q: np.ndarray
    active: ActiveSet
    lam: dict


def solve_station(robot: Robot, terrain, s: float, guess: np.ndarray | WarmStart | None = None,
                  *, mu_static: float = 0.9, allow_fallback: bool = True,
                  audit: bool = True, settle: bool = True) -> Equilibrium:
    """Quasi-static equilibrium of ``robot`` on ``terrain`` with the sprocket centre at ``x = s``.

    Without a guess the robot is first put down at ``s`` (the design pose lowered onto the
    terrain, its energy minimum polished by Newton: :func:`_cold_solve`). Where that finds no
    verified equilibrium that stands (an ``ok`` outcome), and ``settle`` is on, the robot is
    driven there instead: the quasi-static ascent (:func:`xxbot.statics.climb.settle`) from the
    flat ground before the terrain to ``s``, which costs a sweep (seconds) but follows the state
    the robot reaches climbing, snap-throughs included. Measured (24 Dec, the paper's
    staircase, stations 0.2 to 2.0 m every 0.1 m): putting the robot down finds 14 of 19, the
    five others (0.7, 0.9, 1.2, 1.6, 1.7 m) ended on a pose where Newton did not converge.

    Parameters
    ----------
    robot, terrain
        The half-vehicle and a :class:`~xxbot.description.terrain.Terrain` (sharp nosings).
    s
        Station: X of the sprocket centre A [m] (the DOF ``x_A``).
    guess
        Start: a DOF vector, or the :class:`WarmStart` of the previous station (its pose,
        active set and multipliers), or None (the design pose lowered onto the terrain).
    mu_static
        Static friction coefficient for the ``friction_exceeded`` flag (0.9, Table 4).
    allow_fallback
        Try the SLSQP restart when Newton fails.
    audit
        Run :func:`xxbot.statics.audit.audit` (``success`` requires it).
    settle
        Without a guess, drive the robot to ``s`` where putting it down there fails (above);
        the result found so is returned when it succeeds, else the first attempt's.

    Returns
    -------
    Equilibrium
        With ``success``, ``outcome`` and ``message``; the warm start for the next station is
        in ``extras["warm"]``. ``solver`` says how it was found.

    Raises
    ------
    InputError
        Non-finite station or guess of the wrong shape.
    """
    s = float(s)
    if not math.isfinite(s):
        raise InputError("s", f"must be finite, got {s!r}")
    solver = get_solver(robot, terrain, mu_static)
    eq = solver_solve(solver, s, guess, allow_fallback=allow_fallback, audit=audit)
    if guess is None and settle and audit and not eq.success:
        from xxbot.statics.climb import settle as drive_to  # the sweep builds on this module

        reached = drive_to(robot, terrain, s, mu_static=mu_static)
        if reached is not None and reached.success:
            return reached
    return eq


def solver_solve(solver: StationSolver, s: float, guess=None, *, allow_fallback: bool = True,
                 audit: bool = True) -> Equilibrium:
    """:func:`solve_station` with an explicit solver (used by the sweep)."""
    if isinstance(guess, WarmStart):
        q0, (x, act2, ev, ok, iters, msg) = _warm_solve(solver, s, guess)
    elif guess is None:
        return _cold_solve(solver, s, allow_fallback, audit)
    else:
        q0 = np.asarray(guess, dtype=float).copy()
        if q0.shape != (N_DOF,) or not np.isfinite(q0).all():
            raise InputError("guess", "must be 9 finite DOFs (x_A, z_A, theta1..theta7)")
        q0[0] = s
        x, act2, ev, ok, iters, msg = _safe_solve(solver, q0, solver.start_set(q0), s, None)
    used = "newton"
    if not ok and allow_fallback:
        qf = solver.fallback(q0, s)
        if qf is not None:
            act = solver.start_set(qf)
            xf, actf, evf, okf, it3, msgf = _safe_solve(solver, qf, act, s, None)
            iters += it3
            if okf or np.abs(evf.F).max() < np.abs(ev.F).max():
                x, act2, ev, ok, msg = xf, actf, evf, okf, msgf
                used = "fallback"
    return build_equilibrium(solver, s, x, act2, ev, ok, iters, msg, used, audit=audit)


def quick_solve(solver: StationSolver, s: float, warm: WarmStart) -> Equilibrium | None:
    """Full Newton steps only at ``s`` (:meth:`StationSolver.solve` with ``quick``: no damped
    or smoothed iteration, no fallback) from the warm start moved to ``x_A = s``, then from its
    own pose (:func:`_from_warm_pose`): the cheap first try of a sweep's sub-step
    (:func:`xxbot.statics.climb._follow`), whose failure costs a fraction of a
    :func:`solver_solve` that fails. Returns the equilibrium, built and audited as every
    other, when one of the two converged to a sane pose, else None (nothing is built)."""
    _, (x, act2, ev, ok, iters, msg) = _warm_solve(solver, s, warm, quick=True)
    if not ok:
        return None
    return build_equilibrium(solver, s, x, act2, ev, ok, iters, msg, "newton")


def _warm_solve(solver: StationSolver, s: float, warm: WarmStart, quick: bool = False):
    """Newton at ``s`` from the warm start moved to ``x_A = s`` (:func:`_safe_solve`), then,
    where that fails and the warm start is not at ``s``, from its own pose
    (:func:`_from_warm_pose`). ``quick``: full steps only, and a failure is not evaluated.
    Returns the moved start and :meth:`StationSolver.solve`'s tuple (its evaluation None for
    a quick failure)."""
    q0 = warm.q.copy()
    q0[0] = s
    act = solver.start_set(q0, warm.active)
    x, act2, ev, ok, iters, msg = _safe_solve(solver, q0, act, s, dict(warm.lam), quick=quick)
    if not ok and warm.q[0] != s:
        out = _from_warm_pose(solver, warm, s)
        if out is not None:
            x, act2, ev, ok, it2, msg = out
            iters += it2
    return q0, (x, act2, ev, ok, iters, msg)


#: The most iterations of a full-step Newton run from the warm start's own pose
#: (:func:`_from_warm_pose`, the second try of a warm solve whose moved start failed; 50 until
#: 25 Dec, session 25, as elsewhere). Measured in the eight 3-step grid climbs of
#: ``tools/where_time_goes.py``: 695 such runs, 325 converged (31 after more than 20
#: iterations, the slowest after 49), the 370 that failed took 14912 residual evaluations (11 %
#: of the climbs'). Judged against 50: ``xxbot climb`` and ``--descend`` write byte-identical
#: files; ``tools/step_agreement.py`` agrees at 3001 stations of its eight flights (3002: the
#: 120 x 300 mm ascent 395 instead of 396), 6121 of 18 grid flights (6108: 110 x 320 mm +19,
#: 140 x 320 mm -6) and 2808 of eight more (2791), with 5.6-5.8 % fewer evaluations at 5 mm;
#: the verdicts of 35 grid staircases at 5 and 1 mm are those of 50, one by one. At 25 the
#: same agreements as 50 on the first two sets and 2803 on the third, -4.4 % evaluations; at
#: 12 the paper's descent agrees at 395 of 403 stations. The 50 mm sweep of 300 x 150 mm stairs
#: no longer reaches the stations where the robot tips backwards (Newton got there after more
#: than 40 iterations; they are "no equilibrium found"); at 20, 10 and 5 mm it does.
OWN_POSE_FULL_STEPS = 20


def _from_warm_pose(solver: StationSolver, warm: WarmStart, s: float):
    """Full Newton steps (:meth:`StationSolver.solve` with ``quick``) at ``s`` from the warm
    start's own pose, not moved to ``x_A = s``: there every residual but the station's
    (``x_A - s``) vanishes, so the first step is the branch's tangent predictor, where the
    rigid move of the pose to ``s`` may push a wheel into a riser or off a nosing. Tried when
    the moved start fails (measured, 13 Dec: it verifies x_A = 1.678 m of the 1 mm default
    ascent, where the moved start did not converge, and the 25 mm sweep's 0.68 m; the 5 mm
    ascent never needs it). Its full-step runs stop after at most :data:`OWN_POSE_FULL_STEPS`
    iterations. Returns :meth:`~StationSolver.solve`'s tuple when it converged to a sane pose,
    else None."""
    q = warm.q.copy()
    act = solver.start_set(q, warm.active)
    with (np.errstate(over="ignore", invalid="ignore"),
          solver.iterations_at_most(full=OWN_POSE_FULL_STEPS)):
        out = _safe_solve(solver, q, act, s, dict(warm.lam), quick=True)
    return out if out[3] else None


def solve_other_paths(solver: StationSolver, s: float, warm: WarmStart,
                      max_tries: int = OTHER_PATH_TRIES) -> Equilibrium | None:
    """A verified equilibrium at ``s`` on another track path than the warm start's
    (:meth:`StationSolver.solve_alternatives`): for landing where a branch has ended. None when
    no other path gives one."""
    q0 = warm.q.copy()
    q0[0] = s
    act = solver.start_set(q0, warm.active)
    try:
        out = solver.solve_alternatives(q0, act, s, dict(warm.lam), max_tries)
    except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError):
        return None
    if out is None or not _sane(solver, out[0], q0):
        return None
    x, act2, ev, ok, it, msg = out
    eq = build_equilibrium(solver, s, x, act2, ev, ok, it, msg, "other track path")
    return eq if eq.audit.success else None


def quick_cold_solve(solver: StationSolver, s: float) -> Equilibrium | None:
    """:func:`_cold_solve` with full Newton steps only from each start (no damped or smoothed
    iteration after a failed full-step run) and from the design pose lowered onto the nearest
    terrain only (its energy minimum and itself, then the other track paths; not lowered
    straight down): a landing's last candidate (:func:`xxbot.statics.climb._land`), one
    among many. None when no start converges. Measured 24 Dec (session 22) in eight 3-step grid
    climbs: the whole solve's damped and smoothed iterations ran 194 times there and converged
    5 times. Measured 25 Dec (session 26) in the eight 3-step grid climbs of
    ``tools/where_time_goes.py``: of 44 such cold starts 20 verified from the pose lowered onto
    the nearest terrain, 1 from the pose lowered straight down and 23 from neither (12.5 ms
    each, 5 % of the climbs' time). Without the straight-down pose (against it):
    ``tools/step_agreement.py`` agrees at the same stations of its eight flights (3002) and of
    eight more (2809), at 6122 instead of 6121 of 18 grid flights; 1.7 % fewer residual and
    11 % fewer energy evaluations in the eight grid climbs; the verdicts of 35 grid staircases
    at 5 and 1 mm the same; ``xxbot climb`` and ``--descend`` byte-identical files."""
    return _cold_solve(solver, s, allow_fallback=True, audit=True, quick=True,
                       straight_down=False)


def _cold_solve(solver: StationSolver, s: float, allow_fallback: bool,
                audit: bool, quick: bool = False, straight_down: bool = True
                ) -> Equilibrium | None:
    """A station without a warm start: the energy minimum (SLSQP) reached from the design pose
    lowered onto the terrain, so that the branch is the one the robot settles on naturally,
    polished by Newton; then Newton from the lowered pose itself. The design pose is lowered
    until a ground wheel touches the nearest terrain; where neither start converges to a
    solution, the other track paths from the first start (:func:`solve_other_paths`); then
    the design pose lowered straight down onto the profile below (with the front wheel beside
    a riser the first leaves the robot in the air on the nosing), the same two starts. The
    first verified solution is taken. ``quick``: each start with full Newton steps only, and
    None (not the first failed attempt) when none converges; ``straight_down`` False: not the
    pose lowered straight down."""
    converged = None  # the first converged but not verified solution
    first = None  # the first attempt, reported when nothing converges
    iters = 0
    cold_starts: list[np.ndarray] = []
    for vertical in (False, True) if straight_down else (False,):
        lowered = solver.initial_guess(s, vertical=vertical)
        starts = []
        if allow_fallback:
            qf = solver.fallback(lowered, s)
            if qf is not None:
                starts.append((qf, "fallback"))
        starts.append((lowered, "newton"))
        cold_starts += [q for q, _ in starts]
        for q0, used in starts:
            x, act2, ev, ok, it, msg = _safe_solve(solver, q0, solver.start_set(q0), s, None,
                                                   quick=quick)
            iters += it
            first = first or (x, act2, ev, ok, msg, used)
            if ok:
                eq = build_equilibrium(solver, s, x, act2, ev, ok, iters, msg, used, audit=audit)
                if eq.success or not audit:
                    return eq
                converged = converged or eq
        if audit and not vertical and converged is None:
            # the starts converged to a pose on which the taut track's path is inconsistent (a
            # wheel wrapped the wrong way, another crossing it): the other track paths from
            # the first start (the energy minimum when there is one), before lowering the
            # robot straight down
            for q0 in cold_starts[:1]:
                other = solve_other_paths(solver, s, WarmStart(q0, solver.start_set(q0), {}))
                if other is not None and other.success:
                    return other
    if converged is not None:
        return converged
    if quick:  # a failed full-step run is not evaluated: nothing to report
        return None
    x, act2, ev, ok, msg, used = first
    return build_equilibrium(solver, s, x, act2, ev, ok, iters, msg, used, audit=audit)


def _bits(v) -> bytes:
    """The exact value of a float, as its bits (-0.0 and 0.0 differ)."""
    return _DOUBLE.pack(v)


_DOUBLE = struct.Struct("=d")


def _solve_key(q0, act: ActiveSet, s: float, lam0: dict | None, max_rounds: int,
               signature0, quick: bool, pull: tuple | None = None,
               limits: tuple | None = None) -> tuple:
    """The exact inputs of a :meth:`StationSolver.solve` call (with the solver's
    :attr:`~StationSolver.iteration_limits`), hashable."""
    # the keys in order and the values' bits (-0.0 and 0.0 differ), as one string
    lam = None if lam0 is None else (tuple(lam0), struct.pack(f"={len(lam0)}d", *lam0.values()))
    pulled = None if pull is None else (_bits(pull[0]),
                                        np.asarray(pull[1], dtype=float).tobytes())
    return (np.asarray(q0, dtype=float).tobytes(), tuple(act.contacts), tuple(act.stops),
            tuple(act.hinges), act.topology, _bits(s), lam, int(max_rounds), signature0,
            bool(quick), pulled, limits)


_NO_PULL = (0.0, np.zeros(N_DOF))


def _pull_args(pull: tuple | None) -> tuple[float, np.ndarray]:
    """The kernel's ``pull, q_pull`` for a viscous pull ``(c, q_ref)`` (None: none)."""
    if pull is None:
        return _NO_PULL
    return float(pull[0]), np.ascontiguousarray(pull[1], dtype=float)


def _sane(solver: StationSolver, x: np.ndarray, q0: np.ndarray) -> bool:
    """Whether a solve's ``x`` is finite, within 2 m and 2 rad of its start ``q0`` and its
    forces below 1000 weights (compiled: :func:`xxbot.statics.kernels.sane_iterate`)."""
    return bool(kernels.sane_iterate(np.ascontiguousarray(x, dtype=float),
                                     np.ascontiguousarray(q0, dtype=float), 1e3 * solver.W))


def _safe_solve(solver: StationSolver, q0: np.ndarray, act: ActiveSet, s: float, lam0,
                quick: bool = False):
    """:meth:`StationSolver.solve` (``quick``: full steps only) that never raises and never
    returns a diverged iterate (a failed solve is reported at its start pose; a quick one
    that failed with no evaluation, None)."""
    try:
        x, act2, ev, ok, iters, msg = solver.solve(q0, act, s, lam0, quick=quick)
        if _sane(solver, x, q0):
            return x, act2, ev, ok, iters, msg
        msg = "Newton diverged"
    except (RuntimeError, FloatingPointError, ValueError, np.linalg.LinAlgError) as exc:
        msg, iters = f"solver error: {exc}", 0
    if quick:
        return q0, act, None, False, iters, msg
    x = solver.pack(q0, act)
    ev = solver.evaluate(x, act, s)
    return x, act, ev, False, iters, msg


def build_equilibrium(solver: StationSolver, s: float, x: np.ndarray, act: ActiveSet,
                      ev: _Eval, converged: bool, iters: int, msg: str, used: str,
                      audit: bool = True) -> Equilibrium:
    """Assemble the result object (forces on the robot, spans, tensions) and audit it."""
    m = solver.model
    robot = solver.robot
    q = x[:N_DOF].copy()
    fr = m.frame(q)  # the model's memo: the evaluation at x asked for it
    # an evaluation at x (its frame) has, for a held topology, the loop (its lifts are x's)
    at_x = ev is not None and ev.fr is fr
    thr = 1e-9 * solver.W
    lam = solver.multipliers(x, act, zero_below=thr)
    lift = {p: lam[("lift", p)] for p in act.pinches}
    # the multipliers of the solver's keys of the set (the track's, the contacts', the stops',
    # the hinges'), in that order, and the constraints' names
    keys = solver._keys(act)
    key_names, distinct = _key_names(keys)
    # (lam holds distinct keys in their order first: StationSolver.multipliers)
    values = list(lam.values()) if distinct else [lam[key] for key in keys]
    n_c, n_s = len(act.contacts), len(act.stops)
    if act.topology is None:
        loaded = frozenset(w for i, (w, _) in enumerate(act.contacts) if x[N_DOF + 1 + i] > 0)
        lp = m.loop(fr, keep=loaded)
    elif (at_x and ev.loop is not None and ev.loop.topology == act.topology
          and _same_lifts(ev.loop, lift)):
        lp = ev.loop
    else:
        lp = m.loop(fr, topology=act.topology, lift=lift)
    T_up = float(lam[("track",)])
    mu = float(lam["Ft"])
    names = solver._loop_names(lp)
    p1 = lp.element_position("W", 0)
    n = len(lp.kind)
    gap, normal, closest, interior = m.chain_gaps(fr)
    # traction mu N_k at every loaded contact of a wrapped wheel other than the sprocket; the
    # tension steps up by it across the wheel, going round the loop from W1 (eq. 18)
    c_wheel, c_chain = solver._contact_arrays(act.contacts)
    N_c = np.array(values[1:1 + n_c], dtype=float)
    _, el_is_w, el_idx, _ = lp.topo.kernel_rows
    # with each wheel's force point (the rim point where its terrain force acts), then the
    # step edges' reactions (their friction joins the traction) and the traction's point
    # (kernels.station_forces: contact_forces, edge_reactions); on an iterate that did not
    # converge the normal forces weighting that point may sum to zero or less (a step edge
    # pulling the track: measured on the front-first descent of one 140 x 250 mm step at
    # 50 mm, -3074 N and -291183 N), the sum is clamped to 1e-300 and the point overflows to
    # infinity: reported as such (the station has no equilibrium). In the same compiled call
    # (kernels.station_record) the record's positions, the springs' forces, the arms'
    # rotations and the subframe's clearance (body_clearance)
    stop_force, state = _stop_reactions(values[1 + n_c:1 + n_c + n_s], act.stops, 4, "elastic",
                                        ("preload stop", "bump stop"))
    (ground, normal_mag, tension, carries, cpoint, has_cpoint, edge_at, edge_force, edge_normal,
     edge_carries, traction_vec, has_point, traction_pt, wheel_center, edge_point, anchor_a,
     anchor_b, spring_force, rotation, pivot_pos, cogs, clearance) = kernels.station_record(
        c_wheel, c_chain, N_c, mu, T_up, normal, closest, m.radii, el_is_w, el_idx, lp.wrap,
        int(p1), m.corner_chains, m.corners, fr.wheel_pos, CAPSTAN_DEN_MIN, lp.d, lp.centers,
        thr, fr.pos, fr.q, fr.spring_lengths, stop_force, *_record_tables(solver))
    traction_contacts = [WHEEL_NAMES[w] for (w, _), c in zip(act.contacts, carries.tolist(),
                                                            strict=True) if c]
    traction_contacts += [name for name, c in zip(names.edge_name, edge_carries.tolist(),
                                                  strict=True) if c]
    T_down = float(tension[(p1 - 1) % n])
    T_upspan = float(tension[p1])
    if has_point:
        contact_name = "+".join(dict.fromkeys(traction_contacts))
    else:
        traction_pt = fr.A.copy()
        contact_name = "none"
    # hinge stops: moment on the arm (counter-clockwise positive), -moment on SF
    h_moment, h_state = _stop_reactions(values[1 + n_c + n_s:len(keys)], act.hinges,
                                        len(ARM_NAMES), "free", ("upper stop", "lower stop"))
    ranges = solver.hinge_rows[0]
    # (every field: a test holds the solver's records to ReportedArrays.of's)
    reported = ReportedArrays.of_fields({
        "wheel_name": WHEEL_NAMES, "wheel_body": _WHEEL_BODIES, "wheel_center": wheel_center,
        "wheel_radius": m.radii, "wheel_ground": ground, "wheel_normal": normal_mag,
        "wheel_contact": cpoint, "wheel_has_contact": has_cpoint,
        "wheel_touched": names.touched, "wheel_clearance": gap.min(axis=1),
        "span_start_of": names.span_start_of, "span_end_of": names.span_end_of,
        "span_start": lp.start, "span_end": lp.end, "span_tension": tension,
        "edge_point": edge_point, "edge_force": edge_force, "edge_normal": edge_normal,
        "edge_corner": names.edge_corner, "spring_name": SPRING_NAMES,
        "spring_body_a": solver.spring_bodies[0], "spring_body_b": solver.spring_bodies[1],
        "spring_state": tuple(state), "spring_length": fr.spring_lengths,
        "spring_force": spring_force, "spring_stop_force": stop_force,
        "spring_anchor_a": anchor_a, "spring_anchor_b": anchor_b, "hinge_name": ARM_NAMES,
        "hinge_state": tuple(h_state), "hinge_range": ranges, "hinge_rotation": rotation,
        "hinge_stop_moment": h_moment, "hinge_pivot": pivot_pos, "body_name": BODY_NAMES,
        "body_weight": m._w_grav, "body_cog": cogs, "track_length": lp.length,
        "track_nominal_length": m.L_nom, "tension_up": T_upspan, "tension_down": T_down,
        "taut": T_up > 0})
    traction = Traction(force=tuple(traction_vec), point=tuple(traction_pt), contact=contact_name)
    cog = tuple((m.masses @ cogs / _total_mass(solver)).tolist())
    pivot_l = pivot_pos.tolist()
    pivots = {"A": tuple(fr.A.tolist())}
    for arm in ("FSA", "BFF", "BRR", "RSA"):  # the hinges D, F, V, E
        pivots[ARM_PIVOT_NAME[arm]] = tuple(pivot_l[ARM_NAMES.index(arm)])
    # every loaded wheel contact supplies the same fraction |mu| of its normal force
    fric = abs(mu) if traction_contacts else 0.0
    E = fr.energy_value
    drive_torque = float(m.radii[0] * (T_down - T_upspan))
    residual_norm = float(kernels.scaled_max(ev.F, solver.W))  # max |F / W|, as numpy's
    stab = stability_of(reported, cog)
    au = audit_reported(robot, solver.terrain, q, pivots, reported) if audit else None
    outcome, message, success = _outcome(solver, reported, clearance, residual_norm, au, stab,
                                         converged, msg)
    # (every field but the components, the defaults too, in the order from_reported leaves
    # them: a test holds them to its)
    return Equilibrium.from_fields(reported, {
        "iterations": iters, "solver": used, "active": _names(key_names, values),
        "jump": None, "residual_norm": residual_norm, "s": s, "success": success,
        "outcome": outcome, "message": message, "q": q, "pivots": pivots, "cog": cog,
        "traction": traction, "drive_torque": drive_torque,
        "friction_required": float(fric) if math.isfinite(fric) else 1e9,
        "friction_exceeded": bool(fric > solver.mu_static), "clearance": clearance,
        "energy": E, "audit": au if au is not None else _no_audit(), "stability": stab,
        "extras": {"warm": WarmStart(q.copy(), act.copy(), dict(lam))}})


def _record_tables(solver: StationSolver) -> tuple:
    """What :func:`xxbot.statics.kernels.station_record` takes of ``solver``'s model after the
    station's own arrays (taken once per solver): the rows of the wheel centres, the springs'
    anchors, the hinges and the centres of gravity, the arms' DOFs and design angles, the
    spring laws and the subframe outline's tables (whether it has one, its points', the
    terrain's; :func:`body_clearance`)."""
    tables = getattr(solver, "_record_tables_cache", None)
    if tables is None:
        m = solver.model
        rows = [np.ascontiguousarray(a, dtype=np.int64)
                for a in (m.i_wheel, m.i_spring[:, 0], m.i_spring[:, 1], solver.hinge_rows[1],
                          m.i_cog, m._arm_dof)]
        laws = [np.ascontiguousarray(a, dtype=float)
                for a in (m._arm_design, m.Fpre, m.kspring, m.Lmax)]
        tables = solver._record_tables_cache = (
            *rows, *laws, len(m.kin.outlines["SF"][1]) >= 2, *m.kin._outline_tables["SF"],
            *m.clearance_tables)
    return tables


def _same_lifts(lp, lift: dict) -> bool:
    """Whether the pinches of loop ``lp`` sit at the lift angles ``lift`` (bit for bit)."""
    return all(float(lp.lift[j]) == float(lift.get(pair, 0.0)) for j, pair in lp.topo.pin_pairs)


def _stop_reactions(values: list, keys, n: int, free: str,
                    labels: tuple[str, str]) -> tuple[np.ndarray, list[str]]:
    """Signed reaction of each of ``n`` stops (springs or hinges) from the multipliers
    ``values`` of its ``(index, "max"/"min")`` candidates ``keys``: ``-lambda`` on the upper
    end, ``+lambda`` on the lower, and its state (``free`` or ``labels[0]`` / ``labels[1]`` for
    the upper / lower end)."""
    value = np.zeros(n)
    state = [free] * n
    for (i, side), v in zip(keys, values, strict=True):
        v = float(v)
        if v == 0.0:
            continue
        value[i] += -v if side == "max" else v
        state[i] = labels[0] if side == "max" else labels[1]
    return value, state


def _names(names: tuple[str, ...], values: list) -> tuple[str, ...]:
    """The names of the active constraints (multiplier above 0) among ``names`` (the track,
    then the contacts, the spring stops and the hinge stops of a set, :func:`_key_names`),
    their multipliers ``values`` in the same order (going on past them: the traction's, the
    lifts')."""
    return tuple(name for name, v in zip(names, values, strict=False) if v > 0)


def _key_name(key: tuple) -> str:
    """The name :func:`_names` gives the constraint of a multiplier's key."""
    if key == ("track",):
        return "track"
    kind, (i, j) = key
    if kind == "contact":
        return f"{WHEEL_NAMES[i]}@chain{j}"
    if kind == "stop":
        return f"{SPRING_NAMES[i]}:{j}"
    return f"{ARM_NAMES[i]}:hinge-{j}"


_KEY_NAMES: dict[int, tuple[tuple, tuple[tuple[str, ...], bool]]] = {}


def _key_names(keys: tuple) -> tuple[tuple[str, ...], bool]:
    """:func:`_key_name` of each of ``keys`` (a solver's keys of one candidate set: the same
    tuple every time, so kept by its identity, with the tuple itself), and whether the keys
    are distinct."""
    hit = _KEY_NAMES.get(id(keys))
    if hit is not None and hit[0] is keys:
        return hit[1]
    names = (tuple(_key_name(key) for key in keys), len(set(keys)) == len(keys))
    if len(_KEY_NAMES) > 4096:
        _KEY_NAMES.clear()
    _KEY_NAMES[id(keys)] = (keys, names)
    return names


def _total_mass(solver: StationSolver) -> float:
    """The sum of ``solver``'s model's body masses (numpy's, taken once)."""
    total = getattr(solver, "_total_mass_cache", None)
    if total is None:
        total = solver._total_mass_cache = solver.model.masses.sum()
    return total


def _no_audit():
    from xxbot.statics.result import Audit

    return Audit(False, "not audited", {}, {}, math.nan, math.nan, math.nan, ("not audited",))


#: Largest residual (x weight) at which a Newton iteration that stalled short of
#: :data:`FORCE_TOL` still gives a station its outcome, when the audit passes its iterate (a
#: verified equilibrium, balanced to the audit's 1e-6 of the weight): measured on the 1 mm
#: rear-first descent at x_A 1.236 and 1.486 m, where the front bogie's arm leaves its hinge
#: stop and the iterations stall at 1.9e-7.
STALL_ACCEPT = 1e-6


def classify(solver: StationSolver, eq: Equilibrium, au, stab, converged: bool, msg: str):
    """Named outcome, message and success of a station.

    A Newton iteration that stalled (``converged`` False) at an iterate the audit verifies,
    its residual below :data:`STALL_ACCEPT`, is classified as a converged one, its message
    saying so; any other unconverged iterate is no equilibrium."""
    reported = eq.reported if eq.reported is not None else reported_arrays(eq)
    return _outcome(solver, reported, eq.clearance, eq.residual_norm, au, stab, converged, msg)


def _outcome(solver: StationSolver, reported: ReportedArrays, clearance: float,
             residual_norm: float, au, stab, converged: bool, msg: str):
    """:func:`classify` from the station's record, body clearance and residual."""
    note = ""
    if not converged and au is not None and au.success and residual_norm < STALL_ACCEPT:
        converged = True
        note = (f" (Newton stalled at a residual of {residual_norm:.2g} x weight: {msg}; "
                "the audit verifies the equilibrium)")
    outcome, message, success = _classify(solver, reported, clearance, au, stab, converged,
                                          msg)
    return outcome, message + note, success


def _classify(solver: StationSolver, reported: ReportedArrays, clearance: float, au, stab,
              converged: bool, msg: str):
    """:func:`classify` without the stalled iterations."""
    if not converged:
        if stab.margin_backward < 0:
            return "tips_backward", f"no equilibrium ({msg}); the robot tips backwards", False
        if stab.margin_forward < 0:
            return "tips_forward", f"no equilibrium ({msg}); the robot tips forwards", False
        if reported.taut and reported.tension_up > 50 * solver.W:
            return "track_would_stretch", f"no equilibrium ({msg}); the track would stretch", False
        return "no_equilibrium", f"no equilibrium found ({msg})", False
    if reported.tension_down < -SIGN_TOL * solver.W:
        return ("no_equilibrium", "the braking traction exceeds the track pretension: the tight "
                f"side would need compression (T_down = {reported.tension_down:.1f} N)", False)
    if au is not None and not au.success:
        return "no_equilibrium", f"audit failed: {au.message}", False
    if stab.margin < MIN_MARGIN:
        d = stab.tipping_direction
        if stab.margin >= 0:
            return (f"tips_{d}", f"balanced on a single support (stability margin "
                    f"{stab.margin * 1e3:.2f} mm): unstable ({d})", False)
        return f"tips_{d}", f"stability margin {stab.margin * 1e3:.1f} mm < 0 ({d})", False
    bottomed = [name for name, state in zip(reported.spring_name, reported.spring_state,
                                            strict=True) if state == "bump stop"]
    if bottomed:
        return "spring_bottomed_out", f"spring(s) on the bump stop: {', '.join(bottomed)}", False
    if clearance < 0:
        return ("body_strikes_terrain",
                f"the subframe outline cuts the terrain by {-clearance * 1e3:.1f} mm", False)
    return "ok", "ok", au is not None and au.success


def body_clearance(m: StaticsModel, fr: Frame) -> float:
    """Smallest signed distance between the subframe outline (closed polygon) and the terrain
    (:func:`xxbot.statics.kernels.outline_clearance`).

    Negative when a terrain vertex lies inside the outline or an outline vertex below the
    terrain."""
    if len(m.kin.outlines["SF"][1]) < 2:
        return math.inf
    # the outline's world points (Kinematics.outline) and their clearance, in one call
    return float(kernels.clearance_at(np.ascontiguousarray(fr.q, dtype=float),
                                      *m.kin._outline_tables["SF"], *m.clearance_tables))
