"""Drawing of the half-vehicle in a configuration (the paper's Figure 2 / Figure 3 view).

:func:`draw_robot` draws, on a matplotlib ``Axes``, the terrain, the track, the bodies (outline
polygons), the wheels, the springs (zig-zags), the pivots and the labels W1..W8, S1..S4,
A, D, F, V, E, and optionally force arrows. It is the one drawing used by ``xxbot show``, the
statics snapshots and the dynamics animation: it returns the artists it made
(:class:`RobotArtists`), and :func:`move_robot` moves them to another configuration (the
animation draws the robot once and moves it per frame), so how the robot looks is defined here
only. matplotlib is imported inside the functions (no import cost for the other stages); use
the Agg backend for files.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from xxbot.description.robot import ARM_NAMES, SPRING_NAMES, WHEEL_NAMES, Robot
from xxbot.files import atomic_savefig

if TYPE_CHECKING:
    from xxbot.description.terrain import Terrain
    from xxbot.kinematics.forward import Kinematics

#: Colour of each body (subframe, the two swing arms, the two bogies).
BODY_COLORS: Mapping[str, str] = {
    "SF": "#8fa9c7", "FSA": "#d9822b", "RSA": "#d9822b", "BFF": "#2b8a3e", "BFR": "#5c940d",
    "BRF": "#5c940d", "BRR": "#2b8a3e",
}
SPRING_COLOR = "#c92a2a"
TRACK_COLOR = "#212529"
TERRAIN_COLOR = "#ced4da"


def zigzag(p0: Sequence[float], p1: Sequence[float], *, turns: int = 6, width: float = 0.012,
           end: float = 0.15) -> np.ndarray:
    """Polyline ``(n, 2)`` of a coil spring from ``p0`` to ``p1``: straight ends (fraction
    ``end`` of the length each) and ``turns`` zig-zags of half-width ``width`` [m]."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    d = b - a
    length = float(np.hypot(*d))
    if length == 0.0:
        return np.array([a, b])
    u = d / length
    n = np.array([-u[1], u[0]])
    t = np.linspace(end, 1.0 - end, 2 * turns + 1)
    side = np.where(np.arange(len(t)) % 2 == 0, 0.0, 1.0) * np.where(
        (np.arange(len(t)) // 2) % 2 == 0, 1.0, -1.0)
    mid = a + t[:, None] * d + side[:, None] * width * n
    return np.vstack([a, a + end * d, mid[1:-1], a + (1.0 - end) * d, b])


def _lower_hull(points: np.ndarray) -> np.ndarray:
    """Lower convex hull (sorted by x) of 2-D points."""
    pts = points[np.lexsort((points[:, 1], points[:, 0]))]
    hull: list[np.ndarray] = []
    for p in pts:
        while len(hull) >= 2:
            o, a = hull[-2], hull[-1]
            if (a[0] - o[0]) * (p[1] - o[1]) - (a[1] - o[1]) * (p[0] - o[0]) <= 0:
                hull.pop()
            else:
                break
        hull.append(p)
    return np.array(hull)


def convex_belt(centers: np.ndarray, radii: np.ndarray, n: int = 90) -> np.ndarray:
    """Closed polyline of the convex belt (convex hull) around circles, counter-clockwise."""
    ang = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.concatenate([c + r * np.stack([np.cos(ang), np.sin(ang)], -1)
                           for c, r in zip(np.asarray(centers), np.asarray(radii), strict=True)])
    lower = _lower_hull(ring)
    upper = _lower_hull(ring * np.array([-1.0, -1.0])) * np.array([-1.0, -1.0])
    loop = np.vstack([lower, upper[1:]])
    return loop


def track_polyline(robot: Robot, q: np.ndarray, terrain: Terrain | None = None,
                   kin: Kinematics | None = None) -> tuple[np.ndarray, str]:
    """The track to draw: ``(closed polyline (N, 2), how it was made)``.

    With :mod:`xxbot.kinematics.track` available, the taut track around the wheels with the
    terrain's step edges that would cut into its lower run inserted as wrap points (paper
    Section 4); otherwise (or if that geometry has no track path) the convex belt around the
    wheels.
    """
    from xxbot.errors import InputError
    from xxbot.kinematics.forward import Kinematics

    kin = kin or Kinematics(robot)
    q = np.asarray(q, dtype=float)
    try:
        from xxbot.kinematics import track as tk
    except ImportError:  # the track module is not there (yet)
        tk = None
    if tk is not None:
        try:
            path = tk.track_path(kin, q)
            how = "taut track around the wheels"
            if terrain is not None and len(terrain.step_edges):
                edges = np.asarray(terrain.step_edges, dtype=float)
                radius = float(terrain.nosing_radius)
                chosen: list[int] = []
                for _ in range(4):  # add the corners that cut into a span, until none does
                    cut = tk.track_intrusions(path, edges, radius)
                    new = sorted({c.corner for c in cut} - set(chosen))
                    if not new:
                        break
                    chosen = sorted(set(chosen) | set(new))
                    path = tk.track_path(kin, q, edges[chosen], radius)
                    how = f"taut track with step edge(s) C{', C'.join(str(i + 1) for i in chosen)}"
            return np.asarray(path.sample(0.005)), how
        except (InputError, AttributeError, TypeError, ValueError):
            pass
    c = kin.wheel_centers(q)
    return convex_belt(c, kin.wheel_radii), "convex belt around the wheels"


def draw_terrain(ax: Any, terrain: Terrain, *, x_range: tuple[float, float] | None = None,
                 depth: float = 0.3) -> None:
    """Fill the ground below the terrain surface (and extend it flat over ``x_range``)."""
    s = np.asarray(terrain.surface(), dtype=float)
    if x_range is not None:
        x0, x1 = x_range
        if x0 < s[0, 0]:
            s = np.vstack([[x0, s[0, 1]], s])
        if x1 > s[-1, 0]:
            s = np.vstack([s, [x1, s[-1, 1]]])
    bottom = float(s[:, 1].min()) - depth
    poly = np.vstack([s, [s[-1, 0], bottom], [s[0, 0], bottom]])
    ax.fill(poly[:, 0], poly[:, 1], color=TERRAIN_COLOR, zorder=0, lw=0)
    ax.plot(s[:, 0], s[:, 1], color="#495057", lw=1.2, zorder=1)


PIVOT_NAMES = ("A", "D", "F", "V", "E")


@dataclass
class RobotArtists:
    """The matplotlib artists :func:`draw_robot` made, by part, in drawing order;
    :func:`move_robot` moves them to another configuration (the animation draws the robot once
    and moves it frame by frame). Parts not drawn are ``None`` or empty.

    Attributes
    ----------
    subframe
        The subframe outline (``Polygon``).
    track
        The closed track polyline (``Line2D``).
    wheels
        ``(rim, hub)`` circles per wheel, W1..W8.
    arms
        ``(body, fill, edge)`` per arm outline (``Polygon``, ``Line2D``), ARM_NAMES order.
    springs
        ``(coil, ends)`` per spring (zig-zag and end points, ``Line2D``), S1..S4.
    pivots
        One marker (``Line2D``) per pivot A, D, F, V, E.
    cog
        ``(ring, cross)`` markers of the centre of gravity.
    wheel_labels, spring_labels, pivot_labels, cog_label
        The label texts (``labels=True``).
    """

    subframe: Any = None
    track: Any = None
    wheels: list[tuple[Any, Any]] = field(default_factory=list)
    arms: list[tuple[str, Any, Any]] = field(default_factory=list)
    springs: list[tuple[Any, Any]] = field(default_factory=list)
    pivots: list[Any] = field(default_factory=list)
    cog: tuple[Any, Any] | None = None
    wheel_labels: list[Any] = field(default_factory=list)
    spring_labels: list[Any] = field(default_factory=list)
    pivot_labels: list[Any] = field(default_factory=list)
    cog_label: Any = None

    def all(self) -> list[Any]:
        """Every artist (labels last)."""
        out = [a for a in (self.subframe, self.track) if a is not None]
        out += [a for pair in self.wheels for a in pair]
        out += [a for _, fill, edge in self.arms for a in (fill, edge)]
        out += [a for pair in self.springs for a in pair]
        out += self.pivots + list(self.cog or ())
        out += self.wheel_labels + self.spring_labels + self.pivot_labels
        return out + ([self.cog_label] if self.cog_label is not None else [])


def _geometry(kin: Kinematics, q: np.ndarray, labels: bool) -> dict[str, Any]:
    """What :func:`draw_robot` draws of the robot in ``q``, as coordinates [m] (the one place
    both :func:`draw_robot` and :func:`move_robot` take them from)."""
    pts = kin.points(q)
    centers = kin.wheel_centers(q)
    radii = kin.wheel_radii
    springs = []
    for i, j in kin.spring_index:
        a, b = pts[i], pts[j]
        springs.append((zigzag(a, b, width=0.01), np.array([a, b])))
    g = {"points": pts, "sf": kin.outline(q, "SF"), "centers": centers, "radii": radii,
         "arms": {arm: kin.outline(q, arm) for arm in ARM_NAMES}, "springs": springs,
         "pivots": pts[[kin.index(n) for n in PIVOT_NAMES]], "cog": kin.cog(q)}
    if labels:
        g["wheel_labels"] = [(c[0], c[1] - 0.55 * r) for c, r in zip(centers, radii,
                                                                        strict=True)]
        spring_at = []
        for _, (a, b) in springs:
            d = b - a
            n = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-12)
            spring_at.append(tuple(0.5 * (a + b) + 0.028 * (-n if n[1] < 0 else n)))
        g["spring_labels"] = spring_at
        g["pivot_labels"] = [(p[0] + 0.014, p[1] + 0.016) for p in g["pivots"]]
        g["cog_label"] = (g["cog"][0] + 0.014, g["cog"][1] - 0.02)
    return g


def _closed(line: np.ndarray) -> np.ndarray:
    return np.vstack([line, line[:1]])


def move_robot(artists: RobotArtists, kin: Kinematics, q: Any,
               track: Any = None) -> None:
    """Move the artists of :func:`draw_robot` to configuration ``q``.

    Parameters
    ----------
    artists
        ``draw_robot(...)["artists"]``.
    kin
        Compiled kinematics of the robot drawn.
    q
        DOF vector ``(9,)``.
    track
        The track as an ``(N, 2)`` polyline [m] (closed here); ``None`` leaves it where it is.
    """
    g = _geometry(kin, np.asarray(q, dtype=float), bool(artists.wheel_labels))
    if artists.subframe is not None:
        artists.subframe.set_xy(g["sf"])
    if artists.track is not None and track is not None:
        artists.track.set_data(_closed(np.asarray(track, dtype=float)).T)
    for (rim, hub), c in zip(artists.wheels, g["centers"], strict=True):
        rim.set_center(c)
        hub.set_center(c)
    for arm, fill, edge in artists.arms:
        out = g["arms"][arm]
        fill.set_xy(out)
        edge.set_data(_closed(out).T)
    for (coil, ends), (z, ab) in zip(artists.springs, g["springs"], strict=True):
        coil.set_data(z.T)
        ends.set_data(ab.T)
    for marker, p in zip(artists.pivots, g["pivots"], strict=True):
        marker.set_data([p[0]], [p[1]])
    if artists.cog is not None:
        for marker in artists.cog:
            marker.set_data([g["cog"][0]], [g["cog"][1]])
    for key in ("wheel_labels", "spring_labels", "pivot_labels"):
        for text, xy in zip(getattr(artists, key), g.get(key, ()), strict=True):
            text.set_position(xy)
    if artists.cog_label is not None:
        artists.cog_label.set_position(g["cog_label"])


def draw_robot(
    ax: Any,
    robot: Robot,
    q: Any,
    terrain: Terrain | None = None,
    track_path: Any = None,
    forces: Iterable[tuple[Sequence[float], Sequence[float]]] | Mapping[str, Any] | None = None,
    *,
    kin: Kinematics | None = None,
    labels: bool = True,
    draw_track: bool = True,
    force_scale: float = 2e-4,
    alpha: float = 1.0,
) -> dict[str, Any]:
    """Draw ``robot`` in configuration ``q`` on the matplotlib axes ``ax``.

    Parameters
    ----------
    ax
        A matplotlib ``Axes`` (equal aspect is set).
    robot, q
        The robot and a DOF vector ``(9,)`` (Table 2 order).
    terrain
        Terrain to draw under the robot (optional).
    track_path
        The track to draw: a :class:`xxbot.kinematics.track.TrackPath` (its ``sample()``), or
        an ``(N, 2)`` closed polyline [m]; default: :func:`track_polyline`.
    forces
        Arrows to draw: ``(point, force)`` pairs [m, N], or a mapping ``name -> (point,
        force)`` (the name is written at the arrow). Length ``force_scale`` m per N.
    kin
        Compiled kinematics of ``robot`` (built if not given).
    labels
        Write W1..W8, S1..S4 and the pivot letters.
    draw_track
        Draw the track.
    alpha
        Opacity of the robot (e.g. for ghost poses of an animation).

    Returns
    -------
    dict
        ``{"track": how the track was drawn, "points": the (P, 2) named points, "artists":
        the robot's artists (:class:`RobotArtists`; :func:`move_robot` moves them)}``.
    """
    from matplotlib.patches import Circle, Polygon

    from xxbot.kinematics.forward import Kinematics

    kin = kin or Kinematics(robot)
    q = np.asarray(q, dtype=float)
    g = _geometry(kin, q, labels)
    centers, radii = g["centers"], g["radii"]
    art = RobotArtists()
    info: dict[str, Any] = {"points": g["points"], "track": None, "artists": art}
    if terrain is not None:
        x0 = float((centers[:, 0] - radii).min()) - 0.5
        x1 = float((centers[:, 0] + radii).max()) + 0.5
        draw_terrain(ax, terrain, x_range=(x0, x1))
    # subframe first (behind), then the arms
    if len(g["sf"]):
        art.subframe = ax.add_patch(Polygon(g["sf"], closed=True, fc=BODY_COLORS["SF"],
                                            ec="#34495e", lw=1.2, alpha=0.85 * alpha, zorder=2))
    if draw_track:
        if track_path is None:
            line, how = track_polyline(robot, q, terrain, kin)
        elif hasattr(track_path, "sample"):
            line, how = np.asarray(track_path.sample(0.005)), "given track path"
        else:
            line, how = np.asarray(track_path, dtype=float), "given track polyline"
        closed = _closed(line)
        (art.track,) = ax.plot(closed[:, 0], closed[:, 1], color=TRACK_COLOR, lw=2.6,
                               alpha=alpha, zorder=3, solid_joinstyle="round")
        info["track"] = how
    for k, (w, c, r) in enumerate(zip(WHEEL_NAMES, centers, radii, strict=True)):
        drive = w == "W1"
        rim = ax.add_patch(Circle(c, r, fc="#495057" if drive else "#f1f3f5", ec="#212529",
                                  lw=1.2, alpha=alpha, zorder=4))
        hub = ax.add_patch(Circle(c, 0.18 * r, fc="#adb5bd" if drive else "#868e96",
                                  ec="none", alpha=alpha, zorder=5))
        art.wheels.append((rim, hub))
        if labels:
            art.wheel_labels.append(ax.text(*g["wheel_labels"][k], w, fontsize=7,
                                            ha="center", va="center",
                                            color="white" if drive else "#212529", zorder=9))
    for arm in ARM_NAMES:
        out = g["arms"][arm]
        if len(out) == 0:
            continue
        color = BODY_COLORS[arm]
        fill = ax.add_patch(Polygon(out, closed=True, fc=color, ec=color, lw=1.0,
                                    alpha=0.35 * alpha, zorder=6))
        ring = _closed(out)
        (edge,) = ax.plot(ring[:, 0], ring[:, 1], color=color, lw=2.2, alpha=alpha, zorder=6,
                          solid_capstyle="round")
        art.arms.append((arm, fill, edge))
    for k, (s, (z, ab)) in enumerate(zip(SPRING_NAMES, g["springs"], strict=True)):
        (coil,) = ax.plot(z[:, 0], z[:, 1], color=SPRING_COLOR, lw=1.4, alpha=alpha, zorder=7)
        (ends,) = ax.plot(*ab.T, "o", color=SPRING_COLOR, ms=2.5, alpha=alpha, zorder=7)
        art.springs.append((coil, ends))
        if labels:
            art.spring_labels.append(ax.text(*g["spring_labels"][k], s, fontsize=7,
                                             color=SPRING_COLOR, ha="center", va="center",
                                             zorder=9, fontweight="bold"))
    for k, (name, p) in enumerate(zip(PIVOT_NAMES, g["pivots"], strict=True)):
        (marker,) = ax.plot(*p, "o", ms=4.5, mfc="white", mec="#212529", mew=1.2, alpha=alpha,
                            zorder=8)
        art.pivots.append(marker)
        if labels:
            art.pivot_labels.append(ax.text(
                *g["pivot_labels"][k], name, fontsize=7, color="#1c7ed6", zorder=9,
                fontweight="bold", bbox={"boxstyle": "round,pad=0.1", "fc": "white",
                                         "ec": "none", "alpha": 0.75}))
    cog = g["cog"]
    (ring,) = ax.plot(*cog, marker="o", ms=7, mfc="white", mec="black", zorder=8, alpha=alpha)
    (cross,) = ax.plot(*cog, marker="+", ms=7, color="black", zorder=8, alpha=alpha)
    art.cog = (ring, cross)
    if labels:
        art.cog_label = ax.text(*g["cog_label"], "G", fontsize=7, zorder=9)
    if forces is not None:
        items = forces.items() if isinstance(forces, Mapping) else ((None, f) for f in forces)
        for name, (p, f) in items:
            p, f = np.asarray(p, float), np.asarray(f, float)
            if not np.all(np.isfinite(f)) or float(np.hypot(*f)) == 0.0:
                continue
            ax.annotate("", xy=p, xytext=p - force_scale * f, zorder=10,
                        arrowprops={"arrowstyle": "-|>", "color": "#1971c2", "lw": 1.5})
            if name is not None:
                tail = p - force_scale * f
                ax.text(*tail, f"{name} {float(np.hypot(*f)):.0f} N", fontsize=6,
                        color="#1971c2", zorder=10)
    ax.set_aspect("equal")
    return info


def robot_figure(robot: Robot, q: Any, terrain: Terrain | None = None, *,
                 title: str | None = None, size: tuple[float, float] = (11.0, 6.0),
                 margin: float = 0.25, **kwargs: Any) -> tuple[Any, Any, dict[str, Any]]:
    """A new figure with :func:`draw_robot`, framed on the robot. Returns ``(fig, ax, info)``.

    Uses the non-interactive Agg canvas (no display needed).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    info = draw_robot(ax, robot, q, terrain, **kwargs)
    from xxbot.kinematics.forward import Kinematics

    kin = kwargs.get("kin") or Kinematics(robot)
    c, r = kin.wheel_centers(np.asarray(q, float)), kin.wheel_radii
    ax.set_xlim(float((c[:, 0] - r).min()) - margin, float((c[:, 0] + r).max()) + margin)
    ax.set_ylim(float((c[:, 1] - r).min()) - margin, float((c[:, 1] + r).max()) + margin)
    ax.set_xlabel("X [m] (direction of travel)")
    ax.set_ylabel("Z [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig, ax, info


def save_figure(fig: Any, path: str | Path, dpi: int) -> Path:
    """Write a pyplot figure through :func:`xxbot.files.atomic_savefig` and close it (pyplot
    holds every figure it made until it is closed); returns the path."""
    import matplotlib.pyplot as plt

    try:
        return atomic_savefig(fig, path, dpi=dpi)
    finally:
        plt.close(fig)


__all__ = ["RobotArtists", "convex_belt", "draw_robot", "draw_terrain", "move_robot",
           "robot_figure", "save_figure", "track_polyline", "zigzag"]
