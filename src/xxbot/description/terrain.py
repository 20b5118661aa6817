"""Terrain: a planar profile Z = f(X) as a polyline, with step edges and distance queries.

The terrain is the region below a polyline ``P_0 .. P_{n-1}`` [m] in the world X-Z plane (X in
the direction of travel, Z up), with X non-decreasing: vertical risers (two consecutive points
with the same X) are allowed, overhangs are not. Beyond its ends the profile continues
horizontally (so a robot may stand partly beyond the drawn profile). Convex corners (step edges,
the nosings of a staircase; the paper's C1, C2, C3 ... of Section 4, eqs. 19-22) may be rounded
with a common ``nosing_radius``; concave corners (riser bottoms) stay sharp.

Constructors: :meth:`Terrain.flat`, :meth:`Terrain.single_step`, :meth:`Terrain.staircase`,
:meth:`Terrain.ramp`, :meth:`Terrain.from_points`, :meth:`Terrain.from_csv`,
:meth:`Terrain.from_dict`; a descent is ``direction="down"`` or :meth:`Terrain.mirrored`.
Ground level (the bottom of a staircase, up or down) is ``Z = 0``.

CSV format (:meth:`Terrain.from_csv`, :meth:`Terrain.to_csv`)::

    # comment lines start with '#'; blank lines are ignored
    x_mm,z_mm
    0,0
    1500,0
    1500,140
    1750,140

The header names the two columns and their unit: ``x_mm,z_mm`` (millimetres) or ``x_m,z_m``
(metres). One vertex per line, comma separated, in order of increasing X.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from xxbot.errors import InputError
from xxbot.files import atomic_write_text
from xxbot.geometry import polyline as pl

#: Default length of the flat approach before and the landing after a staircase [m]: longer
#: than the robot (about 1.2 m overall, paper Section 2).
DEFAULT_LANDING = 1.5

Point = tuple[float, float]


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool):
        raise InputError(where, f"must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(where, f"must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(where, f"must be finite, got {value!r}")
    return v


def _positive(value: Any, where: str, *, allow_zero: bool = False) -> float:
    v = _number(value, where)
    if v < 0 or (v == 0 and not allow_zero):
        raise InputError(where, f"must be {'>= 0' if allow_zero else '> 0'}, got {v:g}")
    return v


def _count(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        if isinstance(value, float | np.floating) and float(value).is_integer():
            value = int(value)
        else:
            raise InputError(where, f"must be a positive integer, got {value!r}")
    if value < 1:
        raise InputError(where, f"must be a positive integer, got {value!r}")
    return int(value)


def _within_reach(value: float, parts: dict[str, float], what: str) -> None:
    """An :class:`InputError` when a coordinate ``value`` [m] of a generated profile lies
    beyond :data:`xxbot.geometry.polyline.COORD_LIMIT` (the profile's own check would name a
    vertex index that the caller never gave), naming the parameter of ``parts`` (parameter:
    how far it carries the coordinate [m]) that carries it farthest."""
    if not abs(value) <= pl.COORD_LIMIT:
        where = max(parts, key=lambda k: parts[k])
        raise InputError(where, f"{what} {value:g} m, beyond the {pl.COORD_LIMIT:g} m a "
                         "terrain may reach")


def _dedupe(pts: list[Point]) -> tuple[Point, ...]:
    """Drop points equal to their predecessor (a landing shorter than the float resolution)."""
    out = [pts[0]]
    for p in pts[1:]:
        if p != out[-1]:
            out.append(p)
    return tuple(out)


def _direction(value: Any) -> str:
    if value not in ("up", "down"):
        raise InputError("direction", f"must be 'up' or 'down', got {value!r}")
    return value


@dataclass(frozen=True)
class Corner:
    """A corner of the terrain profile.

    Attributes
    ----------
    name
        ``"C1"``, ``"C2"`` ... for convex corners (step edges, in the order the robot meets
        them travelling to +X, as the paper's N_C1, N_C2 ...), ``"R1"``, ``"R2"`` ... for
        concave ones (re-entrant corners: riser bottoms, the foot of a ramp).
    index
        Index of the corner's vertex in :attr:`Terrain.polyline`.
    point
        The vertex [m].
    centre
        Centre of the rounding circle [m]; equal to ``point`` for a sharp corner. A step edge
        pressing on the track acts as a circle of radius ``radius`` centred here.
    radius
        Rounding radius [m] (0: sharp).
    angle
        Magnitude of the turn of the profile at the corner [rad] (pi/2 for a riser).
    convex
        True for a step edge / nosing.
    tangent_points
        Where the rounding arc meets the incoming and outgoing segments [m] (both ``point``
        when sharp).
    """

    name: str
    index: int
    point: Point
    centre: Point
    radius: float
    angle: float
    convex: bool
    tangent_points: tuple[Point, Point]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict, SI units."""
        return {
            "name": self.name,
            "index": self.index,
            "point_m": list(self.point),
            "centre_m": list(self.centre),
            "radius_m": self.radius,
            "angle_rad": self.angle,
            "convex": self.convex,
            "tangent_points_m": [list(t) for t in self.tangent_points],
        }


@dataclass(frozen=True)
class Terrain:
    """A terrain profile Z = f(X) (immutable; variants with :func:`dataclasses.replace`).

    Parameters
    ----------
    vertices
        ``(n, 2)`` array-like of ``(x, z)`` profile vertices [m], X non-decreasing, n >= 2.
        Stored as a tuple of float pairs.
    nosing_radius
        Radius [m] of the rounding of every convex corner (0: sharp step edges).
    kind
        How it was made: ``"flat"``, ``"single_step"``, ``"staircase"``, ``"ramp"``, ``"csv"``
        or ``"custom"``.
    parameters
        The constructor's parameters (SI, unit in the key), for :meth:`to_dict`; not compared.

    Raises
    ------
    InputError
        Fewer than 2 points, NaN/inf, X decreasing (overhang), repeated points, a vertical run
        folding back, or a nosing radius that is negative or too large for the segments; the
        field is ``polyline[i]`` or ``nosing_radius``.
    """

    vertices: tuple[Point, ...]
    nosing_radius: float = 0.0
    kind: str = "custom"
    parameters: Mapping[str, Any] = field(default_factory=dict, compare=False, hash=False)
    _geom: pl.PolylineGeometry = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        r = _positive(self.nosing_radius, "nosing_radius", allow_zero=True)
        geom = pl.prepare(self.vertices, r, field="polyline", radius_field="nosing_radius")
        object.__setattr__(self, "vertices", tuple((float(x), float(z)) for x, z in geom.vertices))
        object.__setattr__(self, "nosing_radius", r)
        object.__setattr__(self, "parameters", MappingProxyType(dict(self.parameters)))
        object.__setattr__(self, "_geom", geom)

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        # pickle / deepcopy (process pools, Dask): rebuild through the validating constructor
        return (Terrain, (self.vertices, self.nosing_radius, self.kind, dict(self.parameters)))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_points(cls, points: Any, *, nosing_radius: float = 0.0) -> Terrain:
        """A terrain through the given ``(x, z)`` vertices [m] (see the class docstring)."""
        return cls(vertices=points, nosing_radius=nosing_radius, kind="custom")

    @classmethod
    def flat(cls, length: float = 4.0, *, x_start: float = 0.0, z: float = 0.0) -> Terrain:
        """Flat ground at height ``z`` [m], drawn from ``x_start`` over ``length`` [m].

        (The profile continues horizontally beyond its ends anyway; ``length`` only sets the
        drawn extent and :attr:`bounds`.)
        """
        length = _positive(length, "length")
        x0 = _number(x_start, "x_start")
        z = _number(z, "z")
        return cls(
            vertices=((x0, z), (x0 + length, z)),
            kind="flat",
            parameters={"length_m": length, "x_start_m": x0, "z_m": z},
        )

    @classmethod
    def staircase(
        cls,
        rise: float,
        run: float,
        count: int,
        *,
        x_start: float | None = None,
        landing_before: float = DEFAULT_LANDING,
        landing_after: float = DEFAULT_LANDING,
        nosing_radius: float = 0.0,
        direction: str = "up",
    ) -> Terrain:
        """A straight flight of ``count`` identical steps with vertical risers.

        Parameters
        ----------
        rise, run
            Height of each riser and depth of each tread [m] (the paper: 0.140 and 0.250).
        count
            Number of risers (so ``count - 1`` treads between the first and last riser).
        x_start
            X of the first riser [m]; default ``landing_before`` (the profile starts at X = 0).
        landing_before, landing_after
            Length of the flat ground before the first riser and after the last [m]; the
            default 1.5 m holds the whole robot.
        nosing_radius
            Rounding radius of every nosing [m]; must be smaller than ``rise`` and ``run``.
        direction
            ``"up"``: ground Z = 0 before, top Z = count * rise after. ``"down"``: starts on the
            top landing at Z = count * rise and goes down to Z = 0 (the wheelchair descent);
            the same profile as the ascent's :meth:`mirrored`.

        Notes
        -----
        Riser k (k = 0 .. count-1) is at X = x_start + k * run. Step edges C1..C_count are the
        tops of the risers going up, the outer tread edges going down.
        """
        rise = _positive(rise, "rise")
        run = _positive(run, "run")
        count = _count(count, "count")
        before = _positive(landing_before, "landing_before", allow_zero=True)
        after = _positive(landing_after, "landing_after", allow_zero=True)
        xs = before if x_start is None else _number(x_start, "x_start")
        direction = _direction(direction)
        start = "landing_before" if x_start is None else "x_start"
        flight = (count - 1) * run
        _within_reach(count * rise, {"rise": 1.0}, f"{count} risers of {rise:g} m climb")
        _within_reach(xs - before, {start: abs(xs), "landing_before": before},
                      "the flat ground before starts at X =")
        _within_reach(xs + flight + after, {start: abs(xs), "run": flight, "landing_after": after},
                      "the top landing ends at X =")
        levels = [k * rise for k in range(count + 1)]
        if direction == "down":
            levels.reverse()
        pts: list[Point] = []
        if before > 0:
            pts.append((xs - before, levels[0]))
        for k in range(count):
            xk = xs + k * run
            pts += [(xk, levels[k]), (xk, levels[k + 1])]
        if after > 0:
            pts.append((xs + (count - 1) * run + after, levels[-1]))
        return cls(
            vertices=_dedupe(pts),
            nosing_radius=nosing_radius,
            kind="staircase",
            parameters={
                "rise_m": rise, "run_m": run, "count": count, "x_start_m": xs,
                "landing_before_m": before, "landing_after_m": after, "direction": direction,
            },
        )

    @classmethod
    def single_step(
        cls,
        rise: float,
        *,
        x_step: float = DEFAULT_LANDING,
        x_start: float = 0.0,
        landing_after: float = DEFAULT_LANDING,
        nosing_radius: float = 0.0,
        direction: str = "up",
    ) -> Terrain:
        """One vertical step of height ``rise`` [m] at X = ``x_step``.

        The profile runs from ``x_start`` (< ``x_step``) to ``x_step + landing_after``; going
        ``"up"`` it rises from Z = 0 to ``rise``, going ``"down"`` it drops from ``rise`` to 0.
        """
        rise = _positive(rise, "rise")
        x0 = _number(x_start, "x_start")
        xs = _number(x_step, "x_step")
        if xs <= x0:
            raise InputError("x_step", f"must be greater than x_start ({x0:g} m), got {xs:g}")
        after = _positive(landing_after, "landing_after")
        t = cls.staircase(rise, 1.0, 1, x_start=xs, landing_before=xs - x0, landing_after=after,
                          nosing_radius=nosing_radius, direction=direction)
        return cls(
            vertices=t.vertices,
            nosing_radius=t.nosing_radius,
            kind="single_step",
            parameters={"rise_m": rise, "x_step_m": xs, "x_start_m": x0,
                        "landing_after_m": after, "direction": t.parameters["direction"]},
        )

    @classmethod
    def ramp(
        cls,
        angle: float,
        rise: float,
        *,
        x_start: float | None = None,
        landing_before: float = DEFAULT_LANDING,
        landing_after: float = DEFAULT_LANDING,
        nosing_radius: float = 0.0,
        direction: str = "up",
    ) -> Terrain:
        """A plane slope of ``angle`` [rad] (0 < angle < pi/2) climbing ``rise`` [m].

        Flat before (from ``x_start - landing_before``) and after; the slope starts at
        ``x_start`` (default ``landing_before``) and is ``rise / tan(angle)`` long in X.
        ``direction="down"`` starts at the top. ``nosing_radius`` rounds the convex corner at
        the top of the slope.
        """
        angle = _number(angle, "angle")
        if not 0.0 < angle < 0.5 * math.pi:
            raise InputError("angle", f"must be in (0, pi/2) rad, got {angle:g}")
        rise = _positive(rise, "rise")
        before = _positive(landing_before, "landing_before", allow_zero=True)
        after = _positive(landing_after, "landing_after", allow_zero=True)
        xs = before if x_start is None else _number(x_start, "x_start")
        direction = _direction(direction)
        z0, z1 = (0.0, rise) if direction == "up" else (rise, 0.0)
        x1 = xs + rise / math.tan(angle)
        start = "landing_before" if x_start is None else "x_start"
        _within_reach(rise, {"rise": 1.0}, "the slope climbs to Z =")
        _within_reach(xs - before, {start: abs(xs), "landing_before": before},
                      "the flat ground before starts at X =")
        _within_reach(x1 + after, {start: abs(xs), "angle": x1 - xs, "landing_after": after},
                      "the top landing ends at X =")
        pts: list[Point] = []
        if before > 0:
            pts.append((xs - before, z0))
        pts += [(xs, z0), (x1, z1)]
        if after > 0:
            pts.append((x1 + after, z1))
        return cls(
            vertices=_dedupe(pts),
            nosing_radius=nosing_radius,
            kind="ramp",
            parameters={"angle_rad": angle, "rise_m": rise, "x_start_m": xs,
                        "landing_before_m": before, "landing_after_m": after,
                        "direction": direction},
        )

    @classmethod
    def from_csv(cls, path: str | Path, *, nosing_radius: float = 0.0) -> Terrain:
        """Read a profile from a CSV file (format in the module docstring).

        Raises
        ------
        InputError
            Missing/unreadable file (field ``path``), a header other than ``x_mm,z_mm`` or
            ``x_m,z_m`` (field ``header``), a cell that is not a number (field ``x_mm`` etc.,
            with the line), or a bad profile (field ``<file>:<line>``).
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError("path", f"cannot read terrain file {str(path)!r}: {exc}") from None
        rows: list[tuple[int, list[str]]] = []
        for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            rows.append((lineno, [c.strip() for c in row]))
        if not rows:
            raise InputError("header", f"{path.name} is empty; expected a header x_mm,z_mm")
        hline, header = rows[0]
        names = [h.lower() for h in header]
        units = {("x_mm", "z_mm"): 1e-3, ("x_m", "z_m"): 1.0}
        if tuple(names) not in units:
            raise InputError(
                "header",
                f"{path.name} line {hline}: expected the columns 'x_mm,z_mm' or 'x_m,z_m', "
                f"got {','.join(header)!r}",
            )
        scale = units[tuple(names)]
        pts: list[Point] = []
        lines: list[int] = []
        for lineno, row in rows[1:]:
            if len(row) != 2:
                raise InputError(
                    f"{path.name}:{lineno}", f"expected 2 values ({','.join(names)}), got {row}"
                )
            vals = []
            for name, cell in zip(names, row, strict=True):
                try:
                    v = float(cell)
                except ValueError:
                    raise InputError(
                        name, f"line {lineno} of {path.name}: {cell!r} is not a number"
                    ) from None
                if not math.isfinite(v):
                    raise InputError(name, f"line {lineno} of {path.name}: must be finite")
                vals.append(v * scale)
            pts.append((vals[0], vals[1]))
            lines.append(lineno)
        try:
            pl.validate_profile(pts, "polyline")
        except InputError as exc:
            where = "polyline"
            if exc.field.startswith("polyline["):
                where = f"{path.name}:{lines[int(exc.field[9:-1])]}"
            raise InputError(where, exc.reason) from None
        return cls(vertices=tuple(pts), nosing_radius=nosing_radius, kind="csv",
                   parameters={"file": path.name})

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Terrain:
        """Inverse of :meth:`to_dict` (only ``polyline_m`` is required)."""
        if not isinstance(data, Mapping) or "polyline_m" not in data:
            raise InputError("terrain.polyline_m", "missing")
        params = data.get("parameters", {})
        if not isinstance(params, Mapping):
            raise InputError("terrain.parameters", "must be a mapping")
        return cls(
            vertices=data["polyline_m"],
            nosing_radius=data.get("nosing_radius_m", 0.0),
            kind=str(data.get("kind", "custom")),
            parameters=params,
        )

    def mirrored(self) -> Terrain:
        """The same terrain travelled the other way: X reflected about the middle of its bounds.

        A staircase up becomes the staircase down starting on its top landing (its landings
        swapped); ``direction`` in :attr:`parameters` is flipped. Z is unchanged.
        """
        x0, x1 = self.bounds[0], self.bounds[1]
        pts = tuple((x0 + x1 - x, z) for x, z in reversed(self.vertices))
        p = dict(self.parameters)
        if "direction" in p:
            p["direction"] = "down" if p["direction"] == "up" else "up"
        kind = self.kind
        keys = {"staircase": ("landing_before_m", "landing_after_m"), "ramp":
                ("landing_before_m", "landing_after_m"), "single_step": ("x_step_m",)}
        if kind in keys and not all(k in p for k in keys[kind]):
            kind = "custom"  # parameters not those of its constructor (hand-made, from_dict)
        if kind in ("staircase", "ramp"):
            before, after = p["landing_before_m"], p["landing_after_m"]
            p["landing_before_m"], p["landing_after_m"] = after, before
            p["x_start_m"] = x0 + after  # the first riser / slope of the mirrored profile
        elif kind == "single_step":
            old_step = p["x_step_m"]
            p["x_step_m"] = x0 + x1 - old_step
            p["landing_after_m"] = old_step - x0
        elif kind != "flat":
            p["mirrored"] = not p.get("mirrored", False)
        if kind == "custom" and self.kind != "custom":
            p["mirrored_from"] = self.kind
        return Terrain(vertices=pts, nosing_radius=self.nosing_radius, kind=kind, parameters=p)

    # ------------------------------------------------------------------ properties
    @property
    def polyline(self) -> np.ndarray:
        """``(n, 2)`` read-only array of the profile vertices [m]."""
        return self._geom.vertices

    @property
    def geometry(self) -> pl.PolylineGeometry:
        """The prepared features used by the distance queries (:mod:`xxbot.geometry.polyline`)."""
        return self._geom

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, z_min, z_max)`` of the drawn profile [m]."""
        p = self._geom.vertices
        return (float(p[0, 0]), float(p[-1, 0]), float(p[:, 1].min()), float(p[:, 1].max()))

    @property
    def direction(self) -> str | None:
        """``"up"`` / ``"down"`` for a staircase, step or ramp made by a constructor, else None."""
        return self.parameters.get("direction")

    def _corners(self, idx: np.ndarray, convex: bool) -> tuple[Corner, ...]:
        g = self._geom
        p = g.vertices
        arcs = {int(v): k for k, v in enumerate(g.arc_vertex)}
        out = []
        for k, i in enumerate(idx, start=1):
            i = int(i)
            pt = (float(p[i, 0]), float(p[i, 1]))
            if i in arcs:
                a = arcs[i]
                centre = (float(g.arc_c[a, 0]), float(g.arc_c[a, 1]))
                tp = ((float(g.arc_t1[a, 0]), float(g.arc_t1[a, 1])),
                      (float(g.arc_t2[a, 0]), float(g.arc_t2[a, 1])))
                r = float(g.arc_r[a])
            else:
                centre, tp, r = pt, (pt, pt), 0.0
            out.append(Corner(name=f"{'C' if convex else 'R'}{k}", index=i, point=pt,
                              centre=centre, radius=r, angle=float(abs(g.turn[i])),
                              convex=convex, tangent_points=tp))
        return tuple(out)

    @cached_property
    def corners(self) -> tuple[Corner, ...]:
        """Convex corners (step edges, nosings) C1, C2 ... in order of increasing X (computed
        once: the audit asks for them at every station).

        With a ``nosing_radius`` each carries the centre of its rounding circle, so it can be
        treated as a circle of that radius pressing on the track.
        """
        return self._corners(self._geom.convex, True)

    @property
    def concave_corners(self) -> tuple[Corner, ...]:
        """Concave corners (riser bottoms, foot of a ramp) R1, R2 ... in order of X."""
        return self._corners(self._geom.concave, False)

    @property
    def step_edges(self) -> np.ndarray:
        """``(k, 2)`` step-edge circle centres [m]: row ``i`` is the paper's C_(i+1).

        The k-th nosing met by the robot travelling to +X (sharp: the vertex itself; rounded:
        the centre of the nosing circle of radius :attr:`nosing_radius`).
        """
        c = self.corners
        if not c:
            return np.zeros((0, 2))
        return np.array([k.centre for k in c])

    # ------------------------------------------------------------------ queries
    def distance(self, points: Any) -> pl.PolylineDistance:
        """Signed distance of points ``(..., 2)`` [m] to the terrain surface.

        Positive above the terrain; with the closest point, the outward unit normal (= the
        gradient of the distance with respect to the point) and the feature hit. A wheel of
        radius R centred at ``c`` is in contact when ``distance(c).distance == R``. See
        :func:`xxbot.geometry.polyline.signed_distance`.
        """
        return pl.signed_distance(self._geom, points)

    def distance_values(self, points: Any) -> np.ndarray:
        """The signed distances of :meth:`distance` alone, ``(...)`` [m], the same values (for
        checks that need nothing else: :func:`xxbot.geometry.polyline.signed_distance_values`)."""
        return pl.signed_distance_values(self._geom, points)

    def height(self, x: Any) -> np.ndarray:
        """Surface height Z at X [m] (the top of a vertical riser at its X; constant beyond the
        ends); see :func:`xxbot.geometry.polyline.height`."""
        return pl.height(self._geom, x)

    def surface(self, arc_points: int = 9) -> np.ndarray:
        """The surface as an ``(N, 2)`` polyline with each nosing arc sampled (for drawing)."""
        return pl.surface(self._geom, arc_points)

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict: ``polyline_m`` (as the ``terrain`` of ``climb.schema.json``), the
        kind, parameters, nosing radius, bounds and the step edges C1.. / riser bottoms."""
        return {
            "kind": self.kind,
            "parameters": dict(self.parameters),
            "polyline_m": self._geom.vertices.tolist(),
            "nosing_radius_m": self.nosing_radius,
            "bounds_m": list(self.bounds),
            "step_edges": [c.to_dict() for c in self.corners],
            "concave_corners": [c.to_dict() for c in self.concave_corners],
        }

    def to_csv(self, path: str | Path, *, unit: str = "mm") -> None:
        """Write the vertices in the :meth:`from_csv` format (``unit`` ``"mm"`` or ``"m"``)."""
        if unit not in ("mm", "m"):
            raise InputError("unit", f"must be 'mm' or 'm', got {unit!r}")
        scale = 1e3 if unit == "mm" else 1.0
        lines = [f"# xxbot terrain ({self.kind}), nosing radius {self.nosing_radius * scale:g} "
                 f"{unit}", f"x_{unit},z_{unit}"]
        lines += [f"{x * scale!r},{z * scale!r}" for x, z in self.vertices]
        atomic_write_text(path, "\n".join(lines) + "\n")


# ---------------------------------------------------------------------- treads (Figure 6)
def treads(polyline: Any) -> list[tuple[float, float, float]]:
    """Horizontal runs of a terrain profile after the starting level, in X order.

    The k-th of these is where the quasi-static climb and the dynamics place the paper's
    "k-th step" configuration (Figure 6, Tables 6-8; docs/climb.md).

    Parameters
    ----------
    polyline
        ``(n, 2)`` profile vertices [m] (``Terrain.polyline``).

    Returns
    -------
    list of (x_start, x_end, z) [m]
        Every horizontal segment except the first one (the starting floor), consecutive
        collinear segments merged. For a staircase climbed in +X these are the treads of
        steps 1..n (the last one is the top landing).
    """
    p = np.asarray(polyline, dtype=float).reshape(-1, 2)
    out = []
    for a, b in zip(p[:-1], p[1:], strict=True):
        dx, dz = b - a
        if dx > 0 and abs(dz) <= 1e-9 * max(1.0, abs(dx)):
            out.append((float(a[0]), float(b[0]), float(a[1])))
    # Merge collinear consecutive horizontal segments (a polyline may split a tread).
    merged: list[tuple[float, float, float]] = []
    for t in out:
        if merged and abs(merged[-1][1] - t[0]) < 1e-12 and abs(merged[-1][2] - t[2]) < 1e-12:
            merged[-1] = (merged[-1][0], t[1], t[2])
        else:
            merged.append(t)
    return merged[1:]


def tread_middle(tr: Any, k: int) -> float | None:
    """X [m] of the middle of tread ``k`` (0-based) of :func:`treads`; a longer last tread
    (the landing) uses half the typical (median) run. ``None`` if there is no tread ``k``."""
    if k >= len(tr):
        return None
    runs = [b - a for a, b, _ in tr[:-1]]
    typical = float(np.median(runs)) if runs else tr[-1][1] - tr[-1][0]
    a, b, _ = tr[k]
    return a + 0.5 * min(b - a, typical)


def tread_middles(polyline: Any) -> list[float]:
    """X [m] of the middle of every tread of :func:`treads` (:func:`tread_middle`), in order."""
    tr = treads(polyline)
    return [m for m in (tread_middle(tr, k) for k in range(len(tr))) if m is not None]
