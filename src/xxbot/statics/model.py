"""The quasi-static model: potential energy, constraints and their exact derivatives.

Minimum total potential energy (paper Sections 3.2-3.3, with every body's weight)::

    E(q) = sum_b m_b g z_Gb(q) + sum_s [F_pre,s (Lmax,s - L_s) + k_s/2 (Lmax,s - L_s)^2]   (eq. 10)

under

* the track: ``L_track(q) <= L_nom`` (eq. 9, inextensible but may go slack; multiplier = the
  tension); the track is a taut belt around the wheels it touches (untouched wheels are skipped)
  and around every convex terrain corner (step edge) that would otherwise lie inside the loop
  (a zero-radius wrap point: the paper's eqs. 19-20 follow from the belt's equilibrium there);
* each wheel against each terrain segment: ``g = distance(centre, segment) - r >= 0``
  (eqs. 3-8 as inequalities; multiplier = the normal force);
* the spring stops ``Lmin <= L_s <= Lmax`` (eq. 10's preload stop and the bump stop);
* the hinge stops ``lo_a <= rot_a(q) <= hi_a`` of every arm with a ``Body.rotation_range``
  (``rot_a``: the arm's rotation relative to the subframe from its design pose,
  :func:`~xxbot.kinematics.forward.arm_rotations`, linear in ``q``; multiplier = the stop's
  moment between the arm and SF);
* the station ``x_A = s``.

Every function here returns values with analytic gradients and Hessians with respect to the DOF
vector ``q`` (Appendix A's map, :class:`~xxbot.kinematics.forward.Kinematics`). For a point
``p`` on body ``b`` the generalised force of a force ``f`` at ``p`` is ``J_p^T f`` and its
derivative with ``f`` held fixed (the "geometric stiffness") is diagonal in the angles:
``-f . (lever to A)`` on ``theta1`` and ``-f . (p - pivot)`` on the arm's own angle.

The belt (track) model is the thin inextensible track of the paper (Appendix B, A13-A19),
generalised to any ordered loop of circles and points: for a span from element ``i`` (centre
``c_i``, signed radius ``rho_i``: ``+r`` for a wheel wrapped clockwise, 0 for a step edge) to
element ``j``, with ``D = c_j - c_i`` and ``drho = rho_j - rho_i``, the span length is
``l = sqrt(|D|^2 - drho^2)`` and its direction ``d = (l D + drho R D) / |D|^2`` (``R``: +90 deg);
the tangent points are ``c + rho m`` with ``m = R d`` the outward normal. ``dL/dc_i = d_in -
d_out`` and ``dd/dD = m m^T / l``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from xxbot.description.robot import (
    ARM_NAMES,
    ARM_PIVOT_NAME,
    BODY_DOF,
    BODY_NAMES,
    SPRING_NAMES,
    WHEEL_BODY,
    WHEEL_NAMES,
    Robot,
)
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics, arm_rotations
from xxbot.statics import kernels

N_DOF = 9
#: Depth below a segment's line beyond which a wheel is not considered against it [m].
BAND_DEPTH = 0.3
#: Length of the horizontal half-lines that extend the terrain beyond its ends [m].
EXTENSION = 50.0
#: Wrap angle below which (in magnitude, of the wrong sign) a wheel or edge stays in the
#: loop [rad]: wheels in line on a flat run stay in the loop, so that the path (and its
#: Hessian) does not flicker between equivalent topologies; the length differs from the
#: strict taut-string length by O(l tol^2) ~ 1e-13 m.
WRAP_TOL = 1e-6
#: Wrong-sign wrap a loaded wheel may have and stay in the reported loop [rad] (its length error
#: is O(l KEEP_TOL^2)).
KEEP_TOL = 1e-5
#: Shortest span length used in the derivative of a span's direction [m]. A wheel pressing a
#: nosing that the track bends round pinches the track: the span between them has zero length
#: and its direction's derivative (``m m^T / l``) is unbounded there; Newton then takes the
#: derivative of a span of this length (the residual stays exact).
SPAN_CURVATURE_MIN = 2e-3
#: A corner is a wrap point only if it is farther than this from every wheel rim [m].
CORNER_RIM_TOL = 1e-9
#: A wheel outside the loop whose rim crosses a span by more than this goes into the loop [m].
CROSS_TOL = 1e-9
#: A solved loop is still the track's taut path when a wheel outside it touches a span within
#: this depth [m]: the audit's penetration tolerance (``statics.audit.PENETRATION_TOL``, which
#: checks the same cut). A wheel tangent to a span is met where it is about to come onto the
#: track (measured: the 1 mm default ascent at x_A = 1.262 m, W6 8.6e-9 m through the span,
#: was rejected as "no consistent track path" by :data:`CROSS_TOL`).
CROSS_ACCEPT_TOL = 1e-7
#: A pinch's wheel is on its corner when its gap to the corner's chain is at least its gap to
#: the corner less this [m] (:meth:`StaticsModel.on_corner`).
ON_CORNER_TOL = 1e-9
#: A wheel and a step edge next to each other in the loop, closer than this, start a solve as a
#: pinch (:func:`fixed_loop`) [m].
PINCH_GAP = 2e-3
_PERP = np.array([-1.0, 1.0])
_FLOAT = np.dtype(float)
_Q_SHAPE = (N_DOF,)

BODY_INDEX = {b: i for i, b in enumerate(BODY_NAMES)}
WHEEL_BODY_INDEX = np.array([BODY_INDEX[WHEEL_BODY[w]] for w in WHEEL_NAMES], dtype=np.int64)


def perp(v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``(..., 2)`` by +90 degrees: ``(-v_z, v_x)``."""
    return np.asarray(v, dtype=float)[..., ::-1] * _PERP  # exact: a product by -1 or 1


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z-component of the cross product of 2-vectors."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


class Frame:
    """Everything that depends on ``q`` alone, computed by the compiled
    :func:`xxbot.statics.kernels.frame_terms`: named points, the wheel centres, the energy,
    the spring lengths and the wheel-terrain gaps, and (when first asked for: the compiled
    solve takes them itself, every one of them boxed for Python at about 2 us, 24 Dec) the
    points' Jacobians, the bodies' reference points and levers and the energy's and springs'
    derivatives, from a second call of the same kernel at the same ``q`` (the same values)."""

    __slots__ = ("q", "pos", "A", "wheel_pos", "energy_value", "spring_lengths", "chain_gaps",
                 "_tables", "_terms", "_taut_topologies")

    def __init__(self, q: np.ndarray, pos: np.ndarray, A: np.ndarray, wheel_pos: np.ndarray,
                 energy_value: float, spring_lengths: np.ndarray, chain_gaps: tuple,
                 tables: tuple) -> None:
        self.q = q
        self.pos = pos  # (P, 2)
        self.A = A  # (2,)
        #: (8, 2) the wheel centres (rows ``i_wheel`` of ``pos``)
        self.wheel_pos = wheel_pos
        #: the potential energy (eq. 10) [J]
        self.energy_value = energy_value
        #: the spring lengths (4,) [m]
        self.spring_lengths = spring_lengths
        #: gap, normal, closest point, interior of every wheel to every chain (8, C)
        self.chain_gaps = chain_gaps
        self._tables = tables
        self._terms = None
        #: the taut paths' topologies found at this configuration, by the wheels kept and
        #: whether the pinches were asked for (:meth:`StaticsModel.taut_topology`)
        self._taut_topologies: dict = {}

    def _all(self) -> tuple:
        if self._terms is None:
            self._terms = kernels.frame_terms(self.q, *self._tables)
        return self._terms

    @property
    def jac(self) -> np.ndarray:
        """(P, 2, 9) the points' Jacobians."""
        return self._all()[1]

    @property
    def body_ref(self) -> np.ndarray:
        """(7, 2): A for SF, the pivot for an arm."""
        return self._all()[2]

    @property
    def lever(self) -> np.ndarray:
        """(7, 2) ``body_ref - A``: each body's reference point from A."""
        return self._all()[3]

    @property
    def wheel_jac(self) -> np.ndarray:
        """(9, 2, 9) the wheel centres' Jacobians and a zero row (a step edge)."""
        return self._all()[5]

    @property
    def energy(self) -> tuple:
        """The potential energy (eq. 10), its gradient (9,) and Hessian (9, 9)."""
        t = self._all()
        return t[6], t[7], t[8]

    @property
    def springs(self) -> tuple:
        """The spring lengths (4,), gradients (4, 9) and Hessians (4, 9, 9)."""
        t = self._all()
        return t[9], t[10], t[11]


@dataclass
class Loop:
    """The track path at one configuration.

    ``kind[i]`` is ``"W"`` (wheel ``index[i]`` 0..7) or ``"E"`` (terrain corner ``index[i]``,
    an index into the model's convex corners); spans go from element ``i`` to ``i+1`` (cyclic).
    A loop with its ``topo`` (every loop :func:`fixed_loop` builds) answers its signature,
    names, pinches and element positions from that shared topology, built once.
    """

    kind: list[str]
    index: list[int]
    centers: np.ndarray  # (n, 2)
    rho: np.ndarray  # (n,)
    d: np.ndarray  # (n, 2) span directions
    ell: np.ndarray  # (n,)
    start: np.ndarray  # (n, 2) tangent point on element i
    end: np.ndarray  # (n, 2) tangent point on element i+1
    wrap: np.ndarray  # (n,) clockwise wrap angle at element i
    length: float
    #: (n,) span ``i`` is a pinch: a wheel and a step edge next to each other, parametrised by
    #: the lift angle ``y`` (:func:`fixed_loop`).
    pinch: np.ndarray | None = None
    #: (n,) ``|c_{i+1} - c_i|`` of each span.
    dist: np.ndarray | None = None
    #: (n,) lift angle ``y`` of each pinch [rad] (0 elsewhere).
    lift: np.ndarray | None = None
    #: The index arrays of this topology (:class:`_Topology`, shared by every loop of it).
    topo: _Topology | None = field(default=None, repr=False, compare=False)

    def pinch_spans(self) -> dict[int, tuple[int, int]]:
        """Span index -> its (wheel 0..7, corner) pinch (a new dict)."""
        if self.pinch is None:
            return {}
        if self.topo is not None:
            return dict(self.topo.pinch_spans)
        return {int(j): wheel_edge_pair(self.signature, int(j))
                for j in np.nonzero(self.pinch)[0]}

    @property
    def pinched(self) -> frozenset[tuple[int, int]]:
        """The pinches as (wheel 0..7, corner) pairs."""
        if self.pinch is None:
            return frozenset()
        if self.topo is not None:
            return self.topo.pinched
        return frozenset(self.pinch_spans().values())

    @property
    def topology(self) -> tuple[tuple[tuple[str, int], ...], frozenset[tuple[int, int]]]:
        """Hashable topology with its pinches: what :func:`fixed_loop` takes."""
        if self.topo is not None and self.pinch is not None:
            return self.topo.topology
        return self.signature, self.pinched

    @property
    def names(self) -> list[str]:
        """Element names: ``W1..W8`` or ``E<k>`` (k = convex corner index)."""
        if self.topo is not None:
            return list(self.topo.names)
        return [f"W{i + 1}" if k == "W" else f"E{i}" for k, i in zip(self.kind, self.index,
                                                                    strict=True)]

    @property
    def signature(self) -> tuple[tuple[str, int], ...]:
        """Hashable topology."""
        if self.topo is not None:
            return self.topo.signature
        return tuple(zip(self.kind, self.index, strict=True))

    def element_position(self, kind: str, index: int) -> int:
        """Position of an element in the loop, -1 if absent."""
        if self.topo is not None:
            return self.topo.position.get((kind, index), -1)
        for k, (a, b) in enumerate(zip(self.kind, self.index, strict=True)):
            if a == kind and b == index:
                return k
        return -1


class _Topology:
    """Index arrays of one loop topology (signature and pinches), built once and shared by
    every :class:`Loop` of it: the evaluation of a Newton iterate holds its topology fixed.
    A loop of it answers its signature, names, pinches and element positions from here (its
    ``kind`` and ``index`` lists are its own copies)."""

    def __init__(self, signature: tuple[tuple[str, int], ...],
                 pinch: frozenset[tuple[int, int]]) -> None:
        n = len(signature)
        self.signature = signature
        self.kind = [k for k, _ in signature]
        self.index = [i for _, i in signature]
        self.n = n
        #: the element names (:attr:`Loop.names`) and the wheels in the loop
        self.names = tuple(f"W{i + 1}" if k == "W" else f"E{i}" for k, i in signature)
        self.wheels = frozenset(i for k, i in signature if k == "W")
        is_w = np.array([k == "W" for k in self.kind], dtype=bool)
        idx = np.asarray(self.index, dtype=np.int64)
        #: first position of each element
        self.position: dict[tuple[str, int], int] = {}
        for k, el in enumerate(signature):
            self.position.setdefault(el, k)
        #: the spans that are pinches, with their (wheel, corner) pair
        self.pin = np.zeros(n, dtype=bool)
        self.pin_pairs: list[tuple[int, tuple[int, int]]] = []
        if pinch:
            for j in range(n):
                pair = wheel_edge_pair(signature, j)
                if pair is not None and pair in pinch:
                    self.pin[j] = True
                    self.pin_pairs.append((j, pair))
        self.pinch_spans = {int(j): wheel_edge_pair(signature, int(j))
                            for j in np.nonzero(self.pin)[0]}
        #: :attr:`Loop.pinched` and :attr:`Loop.topology` of its loops
        self.pinched = frozenset(self.pinch_spans.values())
        self.topology = (signature, self.pinched)
        #: the pinches' wheels and corners, as arrays (the pairs sorted)
        pairs = sorted(set(self.pinch_spans.values()))
        self.pinch_rows = (np.array([w for w, _ in pairs], dtype=np.int64),
                           np.array([e for _, e in pairs], dtype=np.int64))
        #: what the compiled kernels take (int64 / bool): each element's row in
        #: Frame.wheel_jac (a step edge: the zero row 8), whether it is a wheel, its index
        #: and its body (-1: a step edge)
        self.kernel_rows = (np.where(is_w, idx, 8), is_w, idx,
                            np.where(is_w, WHEEL_BODY_INDEX[idx * is_w], -1))


#: Topologies met so far (a climb meets a few hundred).
_TOPOLOGIES: dict = {}


def loop_topology(signature: tuple[tuple[str, int], ...],
                  pinch: frozenset[tuple[int, int]]) -> _Topology:
    """The index arrays of a loop topology (its elements and pinches), built once and shared
    by every loop and solve of it."""
    if type(signature) is tuple and type(pinch) is frozenset:
        key = (signature, pinch)
    else:
        key = (tuple(signature), frozenset(pinch))
    topo = _TOPOLOGIES.get(key)
    if topo is None:
        if len(_TOPOLOGIES) > 100000:
            _TOPOLOGIES.clear()
        topo = _TOPOLOGIES[key] = _Topology(*key)
    return topo


def wheel_edge_pair(signature: tuple[tuple[str, int], ...], j: int) -> tuple[int, int] | None:
    """``(wheel, corner)`` of span ``j`` of a loop (wheel -> edge or edge -> wheel), None when
    the span joins two wheels or two edges."""
    (ka, ia), (kb, ib) = signature[j], signature[(j + 1) % len(signature)]
    if ka == "W" and kb == "E":
        return ia, ib
    if ka == "E" and kb == "W":
        return ib, ia
    return None


def _point_in_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Whether each point ``pts`` (m, 2) lies inside the closed polygon ``poly`` (P, 2) (the
    even-odd rule: an odd number of its edges cross the horizontal ray to +x), ``(m,)``:
    :func:`xxbot.statics.kernels.point_in_polygon`."""
    return kernels.point_in_polygon(np.ascontiguousarray(pts, dtype=float).reshape(-1, 2),
                                    np.ascontiguousarray(poly, dtype=float).reshape(-1, 2))


def taut_path_rows(keep: frozenset[int] = frozenset(), force: frozenset[int] = frozenset(),
                   exclude: frozenset[int] = frozenset()
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_taut_path_rows` of the three sets (any iterables of wheel numbers)."""
    if type(keep) is frozenset and type(force) is frozenset and type(exclude) is frozenset:
        if not (keep or force or exclude):
            return _NO_ROWS
        return _taut_path_rows(keep, force, exclude)
    return _taut_path_rows(frozenset(keep), frozenset(force), frozenset(exclude))


@functools.lru_cache(maxsize=4096)
def _taut_path_rows(keep: frozenset[int], force: frozenset[int], exclude: frozenset[int]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What :func:`xxbot.statics.kernels.taut_loop` takes to find the taut path with the wheels
    ``keep``, ``force`` and ``exclude`` of :func:`belt_loop`: per element row (a wheel's
    number, 8 for a step edge; ``_Topology.kernel_rows``) the wrap below which the element is
    dropped (a wheel: -KEEP_TOL if kept, -WRAP_TOL otherwise; never the sprocket W1, always at
    position 0, nor a forced wheel) and the wrap above which it is dropped (a step edge the
    belt turns clockwise around no longer presses on it), and the excluded wheels. Built once
    per set of wheels (read-only arrays)."""
    lo_row = np.full(9, -WRAP_TOL)
    lo_row[[w for w in keep if 0 <= w < 8]] = -KEEP_TOL
    lo_row[[w for w in force if 0 <= w < 8]] = -np.inf
    lo_row[0] = lo_row[8] = -np.inf
    hi_row = np.full(9, np.inf)
    hi_row[8] = WRAP_TOL
    excluded = np.zeros(8, dtype=bool)
    excluded[[w for w in exclude if 0 < w < 8]] = True
    for a in (lo_row, hi_row, excluded):
        a.flags.writeable = False
    return lo_row, hi_row, excluded


#: The rows of the taut path with no wheel kept, forced or excluded (:func:`taut_path_rows`).
_NO_ROWS = _taut_path_rows(frozenset(), frozenset(), frozenset())

#: The loop signatures met so far, by the bytes of the taut path's element arrays.
_SIGNATURES: dict[bytes, tuple[tuple[str, int], ...]] = {}
#: What :func:`taut_topology` returned, by the bytes of the taut path's element arrays and of
#: its pinched spans (None: without pinches).
_TAUT_TOPOLOGIES: dict[tuple[bytes, bytes | None], tuple] = {}


def taut_topology(wheel_centers: np.ndarray, wheel_radii: np.ndarray, corners: np.ndarray,
                  keep: frozenset[int] = frozenset(), force: frozenset[int] = frozenset(),
                  exclude: frozenset[int] = frozenset(), pinches: bool = True
                  ) -> tuple[tuple[tuple[str, int], ...], frozenset[tuple[int, int]] | None]:
    """The topology of :func:`belt_loop`'s path (its :attr:`Loop.topology`: the elements in
    order and the pinches), without its geometry; ``pinches`` False: the elements only (None
    for the pinches)."""
    return _taut_topology(np.ascontiguousarray(wheel_centers, dtype=float),
                          np.ascontiguousarray(wheel_radii, dtype=float),
                          np.ascontiguousarray(corners, dtype=float).reshape(-1, 2),
                          taut_path_rows(keep, force, exclude), pinches)


def _taut_topology(centers: np.ndarray, radii: np.ndarray, corners: np.ndarray, rows: tuple,
                   pinches: bool) -> tuple:
    """:func:`taut_topology` of C-contiguous float arrays (``corners`` (m, 2)) and the
    :func:`taut_path_rows` of its wheels (an immutable tuple, met before or built once)."""
    is_w, idx, pinched = kernels.taut_path(centers, radii, corners, *rows, CORNER_RIM_TOL,
                                           CROSS_TOL, PINCH_GAP, pinches)
    sig_key = is_w.tobytes() + idx.tobytes()
    key = (sig_key, pinched.tobytes() if pinches else None)
    out = _TAUT_TOPOLOGIES.get(key)
    if out is None:
        sig = _SIGNATURES.get(sig_key)
        if sig is None:
            if len(_SIGNATURES) > 100000:
                _SIGNATURES.clear()
            sig = _SIGNATURES[sig_key] = tuple(
                ("W" if w else "E", i) for w, i in zip(is_w.tolist(), idx.tolist(), strict=True))
        if len(_TAUT_TOPOLOGIES) > 100000:
            _TAUT_TOPOLOGIES.clear()
        out = _TAUT_TOPOLOGIES[key] = (sig, _pinch_pairs(sig, pinched) if pinches else None)
    return out


def belt_loop(wheel_centers: np.ndarray, wheel_radii: np.ndarray,
              corners: np.ndarray, keep: frozenset[int] = frozenset(),
              force: frozenset[int] = frozenset(), exclude: frozenset[int] = frozenset()) -> Loop:
    """The taut track around the wheels (clockwise, W1..W8) and the step edges it must wrap.

    Wheels the belt does not reach (a negative wrap: the wheel lies inside the loop) are
    skipped; a convex terrain corner that lies inside the loop, outside every wheel, becomes a
    zero-radius wrap point of the span it cuts (deepest first, repeated until none is inside).
    Wheels in ``keep`` (loaded ground wheels of a solution, which touch the track's line) stay in
    the loop unless their wrap is below ``-KEEP_TOL``; wheels in ``force`` stay whatever their
    wrap, wheels in ``exclude`` are left out (candidate topologies for a solve that failed).
    The elements and pinches: :func:`taut_topology`.
    """
    sig, pinch = taut_topology(wheel_centers, wheel_radii, corners, keep, force, exclude)
    return fixed_loop(wheel_centers, wheel_radii, corners, sig, pinch)


#: The element arrays of the signatures :func:`near_pinches` met (whether each element is a
#: wheel, its index), handed to no one but the compiled kernel, which only reads them.
_SIGNATURE_ROWS: dict[tuple[tuple[str, int], ...], tuple[np.ndarray, np.ndarray]] = {}


def near_pinches(signature: tuple[tuple[str, int], ...], wheel_centers: np.ndarray,
                 wheel_radii: np.ndarray, corners: np.ndarray,
                 gap: float = None) -> frozenset[tuple[int, int]]:
    """(wheel, corner) pairs next to each other in the loop with the corner within ``gap``
    (default :data:`PINCH_GAP`) of the wheel's rim: the pinches a solve starts with
    (:func:`xxbot.statics.kernels.near_pinch_spans`)."""
    gap = PINCH_GAP if gap is None else gap
    n = len(signature)
    if n < 2 or len(corners) == 0:
        return frozenset()
    key = tuple(signature)
    rows = _SIGNATURE_ROWS.get(key)
    if rows is None:
        is_w = np.array([k == "W" for k, _ in key], dtype=bool)
        idx = np.array([i for _, i in key], dtype=np.int64)
        if len(_SIGNATURE_ROWS) > 100000:
            _SIGNATURE_ROWS.clear()
        rows = _SIGNATURE_ROWS[key] = (is_w, idx)
    is_w, idx = rows
    pin = kernels.near_pinch_spans(is_w, idx, np.ascontiguousarray(wheel_centers, dtype=float),
                                   np.ascontiguousarray(wheel_radii, dtype=float),
                                   np.ascontiguousarray(corners, dtype=float).reshape(-1, 2),
                                   float(gap))
    return _pinch_pairs(signature, np.flatnonzero(pin))


def _pinch_pairs(signature: tuple[tuple[str, int], ...],
                 spans: np.ndarray) -> frozenset[tuple[int, int]]:
    """The (wheel, corner) pairs of the spans ``spans`` (their indices in the loop)."""
    if len(spans) == 0:
        return frozenset()
    return frozenset(wheel_edge_pair(signature, j) for j in spans.tolist())


def wheel_crossings(lp: Loop, wheel_centers: np.ndarray, wheel_radii: np.ndarray,
                    tol: float = CROSS_TOL) -> list[tuple[int, int, float]]:
    """Wheels outside the loop whose rim crosses one of its spans by more than ``tol``.

    A wheel the track does not wrap must lie inside the loop (the track passes round it); one
    that pokes through a span would stretch the track. Returns ``(wheel, span, depth)`` for each
    such wheel (its deepest crossing; depth in m)."""
    present = (lp.topo.wheels if lp.topo is not None
               else {i for k, i in zip(lp.kind, lp.index, strict=True) if k == "W"})
    out = []
    centers = np.asarray(wheel_centers, dtype=float).tolist()
    radii = np.asarray(wheel_radii, dtype=float).tolist()
    for w, (cx, cz) in enumerate(centers):
        if w in present:
            continue
        j, depth = kernels.deepest_crossing(cx, cz, radii[w], lp.start, lp.d, lp.ell)
        if depth > tol:
            out.append((w, j, float(depth)))
    return out


def fixed_loop(wheel_centers: np.ndarray, wheel_radii: np.ndarray, corners: np.ndarray,
               topology: tuple[tuple[str, int], ...],
               pinch: frozenset[tuple[int, int]] = frozenset(),
               lift: dict | None = None) -> Loop:
    """The belt round exactly the elements of ``topology`` (in that order), whatever their wrap:
    a smooth path in the configuration, used inside one Newton solve (the taut path switches
    topology where its second derivative jumps, which makes Newton cycle).

    ``pinch``: (wheel, corner) pairs, next to each other in ``topology``, that are
    parametrised by a lift angle ``y`` (``lift[(wheel, corner)]``, default 0): the span leaves
    the wheel ``y`` short of the corner's direction, so its length is ``r tan y`` and the wheel's
    wrap ``y`` less than up to the corner. With the identity ``|D| = r sec y`` (a row of the
    station solver) this is the taut span exactly; as an unknown, ``y`` keeps the equations
    smooth where the wheel touches the edge (the taut span's length ``sqrt(|D|^2 - r^2)`` has
    an unbounded curvature there, on which Newton stalls: a wheel pressing a nosing that the
    track wraps). ``y = 0`` is the wheel pressing the edge through the track.
    """
    return _fixed_loop(np.ascontiguousarray(wheel_centers, dtype=float),
                       np.ascontiguousarray(wheel_radii, dtype=float),
                       np.ascontiguousarray(corners, dtype=float).reshape(-1, 2),
                       loop_topology(topology, pinch), lift)


def _fixed_loop(centers: np.ndarray, radii: np.ndarray, corners: np.ndarray, tp: _Topology,
                lift: dict | None) -> Loop:
    """:func:`fixed_loop` of C-contiguous float arrays (``corners`` (m, 2)) and the loop's
    :func:`loop_topology`."""
    pin = tp.pin.copy()
    y = np.zeros(tp.n)
    if lift:
        for j, pair in tp.pin_pairs:
            y[j] = float(lift.get(pair, 0.0))
    _, is_w, idx, _ = tp.kernel_rows
    c, rho, d, ell, start, end, wrap, dist, length = kernels.loop_geometry(
        centers, radii, corners, is_w, idx, pin, y)
    return Loop(list(tp.kind), list(tp.index), c, rho, d, ell, start, end, wrap, length, pin,
                dist, y, tp)


#: Frames a :class:`StaticsModel` remembers (:meth:`StaticsModel.frame`). Measured in the
#: eight 3-step grid climbs of ``tools/where_time_goes.py``: of 13060 frames built with 4
#: remembered, 533 were of a pose met before, 453 of them within the last 16 frames built;
#: with 16, 12628 frames are built.
FRAME_MEMO = 16


class StaticsModel:
    """Energy and constraints of one robot on one terrain (compiled once, evaluated often).

    Parameters
    ----------
    robot
        The half-vehicle.
    terrain
        A :class:`~xxbot.description.terrain.Terrain` (sharp nosings) or an ``(n, 2)`` array of
        profile vertices [m] (X non-decreasing).
    """

    def __init__(self, robot: Robot, terrain) -> None:
        self.robot = robot
        self.terrain = terrain
        if hasattr(terrain, "polyline"):
            if float(getattr(terrain, "nosing_radius", 0.0)) > 0:
                raise InputError("terrain.nosing_radius",
                                 "the quasi-static model supports sharp nosings only (0)")
            verts = np.asarray(terrain.polyline, dtype=float)
        else:
            verts = np.asarray(terrain, dtype=float)
        if verts.ndim != 2 or verts.shape[1] != 2 or len(verts) < 2:
            raise InputError("terrain", "needs at least two (x, z) vertices")
        self.vertices = verts
        ext = np.concatenate([[verts[0] - (EXTENSION, 0.0)], verts, [verts[-1] + (EXTENSION, 0.0)]])
        seg_a, seg_b = ext[:-1], ext[1:]
        keep = np.linalg.norm(seg_b - seg_a, axis=1) > 1e-12
        self.seg_a, self.seg_b = seg_a[keep], seg_b[keep]
        v = self.seg_b - self.seg_a
        self.seg_len = np.linalg.norm(v, axis=1)
        self.seg_u = v / self.seg_len[:, None]
        self.seg_n = perp(self.seg_u)  # outward (left of travel, solid on the right)
        # chains: runs of segments joined by convex corners (the distance to a chain is C1
        # outside the solid); chains meet at concave corners, where a wheel may touch two
        turn_seg = cross(self.seg_u[:-1], self.seg_u[1:])
        chain = np.zeros(len(self.seg_u), dtype=int)
        for i in range(1, len(chain)):
            chain[i] = chain[i - 1] + (0 if turn_seg[i - 1] < -1e-12 else 1)
        self.seg_chain = chain
        self.n_chains = int(chain[-1]) + 1
        # segment indices of each chain (C, M), padded with len(seg) (an extra column)
        width = int(np.bincount(chain).max())
        self.chain_segments = np.full((self.n_chains, width), len(chain), dtype=int)
        for c in range(self.n_chains):
            sel = np.nonzero(chain == c)[0]
            self.chain_segments[c, :len(sel)] = sel
        # convex corners: clockwise turn of the profile
        if len(verts) >= 3:
            din = verts[1:-1] - verts[:-2]
            dout = verts[2:] - verts[1:-1]
            turn = cross(din, dout)
            idx = np.nonzero(turn < -1e-12)[0] + 1
        else:
            idx = np.zeros(0, dtype=int)
        self.corner_vertex = idx  # vertex index of each convex corner
        self.corners = verts[idx] if len(idx) else np.zeros((0, 2))
        self.corner_chains = np.array(
            [int(self.seg_chain[np.nonzero(np.linalg.norm(self.seg_b - c, axis=1) < 1e-12)[0][0]])
             for c in self.corners], dtype=int)

        self.kin = Kinematics(robot)
        k = self.kin
        self.i_wheel = np.array([k.index(w) for w in WHEEL_NAMES])
        self.i_cog = np.array([k.index(f"G_{b}") for b in BODY_NAMES])
        self.i_spring = np.array([[k.index(f"{s}a"), k.index(f"{s}b")] for s in SPRING_NAMES])
        self.i_ref = np.array([k.index("A")] + [k.index(ARM_PIVOT_NAME[b])
                                                for b in BODY_NAMES[1:]])
        self.masses = np.array([robot.body(b).mass for b in BODY_NAMES])
        self.g = robot.gravity
        self.weight = float(self.masses.sum() * self.g)
        self.radii = np.array([robot.wheel(w).radius for w in WHEEL_NAMES])
        sp = [robot.spring(s) for s in SPRING_NAMES]
        self.spring_bodies = np.array([[BODY_INDEX[s.body_a], BODY_INDEX[s.body_b]] for s in sp])
        self.Lmax = np.array([s.max_length for s in sp])
        self.Lmin = np.array([s.min_length for s in sp])
        self.Fpre = np.array([s.preload for s in sp])
        self.kspring = np.array([s.stiffness for s in sp])
        self.L_nom = robot.track.nominal_length
        self.body_dof = np.array([BODY_DOF[b] for b in BODY_NAMES])
        # hinge stops: arms (index into ARM_NAMES) with a rotation range, and the constant
        # gradient of every arm rotation (+1 on the arm's DOF, -1 on theta1)
        ranges = [robot.body(a).rotation_range for a in ARM_NAMES]
        self.hinge_arms = [i for i, r in enumerate(ranges) if r is not None]
        self.rot_lo = np.array([r[0] if r is not None else -np.inf for r in ranges])
        self.rot_hi = np.array([r[1] if r is not None else np.inf for r in ranges])
        self.rot_grad = np.zeros((len(ARM_NAMES), N_DOF))
        for i, a in enumerate(ARM_NAMES):
            self.rot_grad[i, BODY_DOF[a]] = 1.0
            self.rot_grad[i, 2] = -1.0
        # constants of the hot path: the weights of the bodies (a force (0, m g) at each CoG)
        # and the index arrays of each contact list
        self._w_grav = self.masses * self.g
        self._contact_rows: dict = {}
        self._arm_dof = np.array([BODY_DOF[a] for a in ARM_NAMES])
        self._arm_design = np.array([robot.body(a).design_angle for a in ARM_NAMES])
        # the tables of the compiled frame (kernels.frame_terms), contiguous and of one dtype
        # each: the kinematics' (all points); the bodies' reference points, the wheels and the
        # CoGs; the weights; the springs' ends (end b of each spring, then end a), their bodies
        # and signs; the springs' constants; the wheels' radii; the segments and the chains
        ints = np.int64

        def c(a, dtype=float):
            return np.ascontiguousarray(a, dtype=dtype)

        #: what kernels.contact_gaps takes besides the wheel centres
        self._gap_tables = (c(self.radii), c(self.seg_a), c(self.seg_u), c(self.seg_n),
                            c(self.seg_len), float(BAND_DEPTH))
        self._frame_memo: dict[bytes, Frame] = {}
        #: the wheels' radii and the convex corners as the belt's functions take them
        #: (:func:`_taut_topology`, :func:`_fixed_loop`)
        self._belt_tables = (c(self.radii), c(self.corners).reshape(-1, 2))
        self._i_A = int(self.i_ref[0])  # A's row in Frame.pos
        #: the terrain's segments and vertices as the subframe's clearance takes them
        #: (:func:`xxbot.statics.kernels.clearance_at`)
        self.clearance_tables = (c(self.seg_a), c(self.seg_b), c(self.seg_u), c(self.seg_n),
                                 c(self.seg_len), c(self.vertices))
        self._frame_tables = (
            *self.kin._all_tables, c(self.i_ref, ints), c(self.i_wheel, ints),
            c(self.i_cog, ints), c(self._w_grav), c(self.body_dof, ints),
            c(np.concatenate((self.i_spring[:, 1], self.i_spring[:, 0])), ints),
            c(np.concatenate((self.spring_bodies[:, 1], self.spring_bodies[:, 0])), ints),
            c(np.repeat([1.0, -1.0], 4)), c(self.Lmax), c(self.Fpre), c(self.kspring),
            *self._gap_tables, c(self.chain_segments, ints))

    # ------------------------------------------------------------------ kinematics
    def frame(self, q: np.ndarray) -> Frame:
        """Points, Jacobians, energy, springs and gaps at ``q`` (one compiled call).

        The last :data:`FRAME_MEMO` frames are remembered by the bits of ``q`` (a solve asks
        for its start pose's frame twice: for its candidate set and for its first loop); a
        frame is not modified by its users."""
        if not (type(q) is np.ndarray and q.dtype == _FLOAT and q.shape == _Q_SHAPE):
            q = np.asarray(q, dtype=float)
            if q.shape != _Q_SHAPE:
                raise ValueError(f"q must have shape ({N_DOF},), not {q.shape}")
        # looked up by its bits, copied only on a miss (the frame keeps a C-contiguous copy)
        key = q.tobytes()
        memo = self._frame_memo
        fr = memo.get(key)
        if fr is None:
            fr = memo[key] = self._frame(q.copy())
            if len(memo) > FRAME_MEMO:
                del memo[next(iter(memo))]
        return fr

    def _frame(self, q: np.ndarray) -> Frame:
        """:meth:`frame` without the memo (``q``: a C-contiguous float array of its own)."""
        # (pos, wheel_pos, E, L, then the chain gaps: gap, normal, closest, interior)
        t = kernels.frame_values(q, *self._frame_tables)
        pos = t[0]
        return Frame(q, pos, pos[self._i_A], t[1], t[2], t[3], t[4:], self._frame_tables)

    def arm_rotations(self, q: np.ndarray) -> np.ndarray:
        """Arm rotations relative to SF from the design pose (6,) [rad], ARM_NAMES order;
        their gradients are the constant rows of ``rot_grad`` (Hessian zero)."""
        if not (type(q) is np.ndarray and q.dtype == _FLOAT):
            q = np.asarray(q, dtype=float)
        if q.ndim != 1:
            return arm_rotations(self.kin, q)
        # forward.arm_rotations (q[arm dof] - theta1 - design angle), its index arrays built once
        return q[self._arm_dof] - q[2:3] - self._arm_design

    # ------------------------------------------------------------------ energy
    def energy(self, fr: Frame, hessian: bool = True):
        """Gravity plus spring energy (eq. 10), gradient (9,), Hessian (9, 9)
        (:func:`xxbot.statics.kernels.energy`, computed with the frame's derivatives; ``hessian``
        is kept for the callers that do not need it; the energy alone is
        :attr:`Frame.energy_value`).

        The spring energy is the elastic branch extended beyond ``Lmax`` (the stop is a
        constraint)."""
        return fr.energy

    def springs(self, fr: Frame, hessian: bool = True):
        """Spring lengths (4,), gradients (4, 9), Hessians (4, 9, 9)
        (:func:`xxbot.statics.kernels.springs`, computed with the frame)."""
        return fr.springs

    # ------------------------------------------------------------------ track
    def loop(self, fr: Frame, keep: frozenset[int] = frozenset(), topology=None,
             lift: dict | None = None) -> Loop:
        """The track path at this configuration (``keep``: see :func:`belt_loop`); with a
        ``topology`` (a :attr:`Loop.topology`: signature and pinches) the path goes round
        exactly those elements, the pinches at their ``lift`` angles. Without one, the path
        is :func:`belt_loop`'s, its elements and pinches those :meth:`taut_topology` found
        at this frame (traced once per frame and ``keep``)."""
        if topology is None:
            topology, lift = self.taut_topology(fr, keep), None
        sig, pinch = topology
        return _fixed_loop(fr.wheel_pos, *self._belt_tables, loop_topology(sig, pinch), lift)

    def taut_topology(self, fr: Frame, keep: frozenset[int] = frozenset(), pinches: bool = True
                      ) -> tuple[tuple[tuple[str, int], ...], frozenset[tuple[int, int]] | None]:
        """The :attr:`Loop.topology` of :meth:`loop` ``(fr, keep)`` (:func:`taut_topology`),
        without the path's geometry; ``pinches`` False: the elements only (None for the
        pinches). Found once per frame and set of wheels (a solve asks again at a pose it has
        met: its start pose when a quick try failed, a round's solution in the next)."""
        if type(keep) is not frozenset:
            keep = frozenset(keep)
        key = (keep, pinches)
        out = fr._taut_topologies.get(key)
        if out is None:
            out = fr._taut_topologies[key] = _taut_topology(
                fr.wheel_pos, *self._belt_tables, taut_path_rows(keep), pinches)
        return out

    def topology_defects(self, fr: Frame, lp: Loop, tol: float = KEEP_TOL) -> list[str]:
        """Why a given loop is not the track's taut path at ``fr`` (empty when it is, within
        ``tol`` of wrap): a wheel wrapped the wrong way, an edge the track no longer presses,
        a terrain corner inside the loop, a wheel outside it."""
        out = []
        for kind, i, wrap in zip(lp.kind, lp.index, lp.wrap.tolist(), strict=True):
            if kind == "W" and i != 0 and wrap < -tol:
                out.append(f"W{i + 1} wrapped the wrong way")
            if kind == "E" and wrap > tol:
                out.append(f"edge {i} released")
        # the deepest cut of every wheel outside the loop into one of its spans
        depth = {w: d for w, _, d in wheel_crossings(lp, fr.wheel_pos, self.radii, -1.0)}
        for w, d in depth.items():
            if d > CROSS_ACCEPT_TOL:
                out.append(f"W{w + 1} crosses the track by {d:.3g} m")
        for w, e in self.pinches_off_corner(fr, lp):
            out.append(f"pinch W{w + 1}-E{e} off its corner")
        free, _ = self.taut_topology(fr, pinches=False)
        present = lp.topo.position if lp.topo is not None else set(lp.signature)
        for kind, i in free:
            # a wheel that only touches a span (within CROSS_ACCEPT_TOL) may be left out
            if (kind, i) not in present and not (kind == "W" and depth.get(i, 1.0)
                                                 <= CROSS_ACCEPT_TOL):
                out.append(f"W{i + 1} missing" if kind == "W" else f"edge {i} missing")
        return out

    def corner_chain(self, e: int) -> int:
        """The terrain chain that convex corner ``e`` belongs to."""
        return int(self.corner_chains[e])

    def edge_under(self, lp: Loop, w: int, chain: int, center: np.ndarray) -> int:
        """Loop position of the step edge through which wheel ``w``, outside the loop, presses
        terrain chain ``chain`` (the nearest wrapped corner of that chain), -1 if none.

        A wheel the track does not wrap can touch the terrain only where the track does, at a
        wrapped corner: it presses the track onto the edge there."""
        _, is_w, idx, _ = lp.topo.kernel_rows
        return kernels.nearest_wrapped_corner(is_w, idx, self.corner_chains, self.corners,
                                              int(chain), float(center[0]), float(center[1]))

    def corner_gap(self, fr: Frame, w: int, e: int) -> float:
        """Gap between wheel ``w`` and convex corner ``e`` [m]."""
        v = self.corners[e] - fr.wheel_pos[w]
        # np.linalg.norm of a vector: the square root of its dot product with itself
        return float(math.sqrt(v.dot(v)) - self.radii[w])

    def on_corner(self, fr: Frame, gap: np.ndarray, w: int, e: int,
                  tol: float = ON_CORNER_TOL) -> bool:
        """Corner ``e`` is wheel ``w``'s nearest point of its chain (``gap``: the chain gaps at
        ``fr``), so the pinch's lift measures the wheel's gap to the terrain."""
        return bool(gap[w, self.corner_chains[e]] >= self.corner_gap(fr, w, e) - tol)

    def pinches_off_corner(self, fr: Frame, lp: Loop) -> list[tuple[int, int]]:
        """Pinches whose wheel is nearer another point of the corner's chain than the corner
        (the wheel moved onto a tread or riser: the lift no longer measures its gap)."""
        pinched = lp.pinched
        if not pinched:
            return []
        gap = self.chain_gaps(fr)[0]
        return [(w, e) for w, e in sorted(pinched) if not self.on_corner(fr, gap, w, e)]

    def pinch_terms(self, fr: Frame, lp: Loop, j: int):
        """For the pinch on span ``j``: ``-grad_q`` of the loop length at fixed lift (9,), its
        derivative in the lift ``dL/dy`` (scalar), and the derivative of the span's pull
        ``-(J_b - J_a)^T d`` in the lift (9,) (:func:`xxbot.statics.kernels.pinch_terms`)."""
        return kernels.pinch_terms(fr.wheel_jac, lp.topo.kernel_rows[0], lp.centers, lp.rho,
                                   lp.dist, lp.lift, int(j))

    def span_terms(self, fr: Frame, lp: Loop, spans, hessian: bool = True):
        """Sum over ``spans`` (indices) of ``-(J_b - J_a)^T d`` and its derivative.

        With unit tension on the given spans this is their pull on the wheels (generalised
        force), i.e. ``-grad`` of their lengths (plus the wheels' wraps): used for the whole
        belt and for its tight part (traction). Returns (Q (9,), dQ (9, 9))."""
        qs, dqs = self.span_pulls(fr, lp, hessian)
        sel = np.asarray(list(spans), dtype=int)
        return qs[sel].sum(axis=0), dqs[sel].sum(axis=0)

    def span_pulls(self, fr: Frame, lp: Loop, hessian: bool = True):
        """Per span ``j`` (from element ``a = j`` to ``b = j + 1``): ``-(J_b - J_a)^T d_j``
        (its pull at unit tension) and its derivative (:func:`xxbot.statics.kernels.span_pulls`).

        The derivative is ``-(J_b - J_a)^T P (J_b - J_a)`` with ``P = dd/dD`` (``m m^T / l``
        for a free span, ``l`` at least :data:`SPAN_CURVATURE_MIN`; at fixed lift for a pinch:
        ``d = cos y t + sin y u``), plus the geometric stiffness of ``d`` at ``c_a`` and ``-d``
        at ``c_b``. Returns (q (n, 9), dq (n, 9, 9)); :meth:`span_terms` sums them."""
        jac_rows, _, _, el_body = lp.topo.kernel_rows
        return kernels.span_pulls(fr.wheel_jac, jac_rows, el_body, lp.centers, lp.rho, lp.d,
                                  lp.ell, lp.pinch, lp.dist, lp.lift, fr.body_ref, fr.lever,
                                  self.body_dof, SPAN_CURVATURE_MIN, bool(hessian))

    # ------------------------------------------------------------------ contacts
    def contact_gaps(self, fr: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gap ``distance - r`` of every wheel to every terrain segment
        (:func:`xxbot.statics.kernels.contact_gaps`; the frame keeps only the chain gaps).

        Returns gap (8, S), normal (8, S, 2) (unit, from the closest point to the centre),
        closest (8, S, 2), interior (8, S) bool (closest point inside the segment, not at an
        end). Pairs deeper than :data:`BAND_DEPTH` below a segment's line are given +inf."""
        return kernels.contact_gaps(fr.wheel_pos, *self._gap_tables)

    def chain_gaps(self, fr: Frame):
        """Gap of every wheel to every chain (min over the chain's segments, C1 outside)
        (:func:`xxbot.statics.kernels.chain_gaps`, computed with the frame).

        Returns gap (8, C), normal (8, C, 2), closest (8, C, 2), interior (8, C)."""
        return fr.chain_gaps
