"""Figures of a quasi-static climb (``xxbot climb``): angles and forces against the station, and
snapshots of the robot on the stairs at the four configurations of the paper's Tables 5-8
(Figure 6).

Every function reads a ``climb.json`` dictionary (:func:`xxbot.statics.output.climb_dict`),
so figures can be redrawn from a saved file. Stations whose equilibrium failed verification are
left out of the curves and shaded red; snap-throughs (``jump``) are dotted orange lines; the four
configurations of Tables 5-8 (:func:`xxbot.report.paper_compare.find_events`) are grey dashed
lines. matplotlib is imported inside the functions (Agg backend).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.report.drawing import save_figure
from xxbot.report.paper_compare import EVENT_LABELS, EVENTS, find_events
from xxbot.statics.output import climb_columns, terrain_corners

#: Body angles in the DOF vector (Table 2): body -> DOF index.
ARM_DOFS: Mapping[str, int] = {"FSA": 6, "BFF": 4, "BFR": 3, "BRF": 8, "BRR": 7, "RSA": 5}
SPRING_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
WHEEL_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True in ``mask``."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, len(mask)))
    return out


def _decorate(axes: Sequence[Any], data: Mapping[str, Any], cols: Mapping[str, np.ndarray],
              events: Mapping[str, int | None], label_top: bool = True) -> None:
    """Event lines, snap-through lines and failed-station shading on every axis; the event
    names are written on the first axis, the legend entries of the marks on the first axis."""
    s = cols["s_m"]
    ds = float(np.median(np.diff(s))) if len(s) > 1 else 0.0
    failed = _runs(~cols["success"])
    jumps = np.nonzero(cols["snap_through"])[0]
    for k, ax in enumerate(axes):
        first = k == 0 and label_top
        for j, (a, b) in enumerate(failed):
            ax.axvspan(s[a] - ds / 2, s[b - 1] + ds / 2, color="tab:red", alpha=0.15, lw=0,
                       label="not ok" if first and j == 0 else None)
        for j, i in enumerate(jumps):
            ax.axvline(s[i], color="tab:orange", ls=":", lw=1.2,
                       label="snap-through" if first and j == 0 else None)
        for e in EVENTS:
            i = events.get(e)
            if i is None:
                continue
            ax.axvline(s[i], color="0.45", ls="--", lw=0.8)
            if first:
                ax.annotate(EVENT_LABELS[e], (s[i], 0.98), xycoords=("data", "axes fraction"),
                            xytext=(-2, 0), textcoords="offset points", fontsize=7,
                            rotation=90, ha="right", va="top", color="0.3")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(s[0], s[-1])


def _ok(cols: Mapping[str, np.ndarray], key: str) -> np.ndarray:
    """Column ``key`` with the stations that are not ``ok`` (``success``) masked (NaN)."""
    v = np.array(cols[key], dtype=float)
    v[~cols["success"]] = np.nan
    return v


def _line(ax: Any, s: np.ndarray, v: np.ndarray, **kw: Any) -> None:
    """Plot ``v(s)`` as a line; stations with no ``ok`` neighbour get a marker (a line
    through one point is invisible)."""
    (ln,) = ax.plot(s, v, **kw)
    ok = np.isfinite(v)
    prev = np.concatenate([[False], ok[:-1]])
    nxt = np.concatenate([ok[1:], [False]])
    alone = ok & ~prev & ~nxt
    if alone.any():
        ax.plot(s[alone], v[alone], "o", ms=3, color=ln.get_color())


def _title(data: Mapping[str, Any]) -> str:
    corners = terrain_corners(data["terrain"]["polyline_m"])
    direction = data.get("direction", "ascend")
    n = len(data["stations"])
    ok = sum(1 for st in data["stations"] if st["success"])
    rear = " rear first" if data.get("travel") == "rear_first" else ""
    return (f"Quasi-static {'ascent' if direction == 'ascend' else 'descent'}{rear}, "
            f"{len(corners)} step edges, weight {data['weight_N']:.0f} N, "
            f"{ok}/{n} stations ok")


def plot_angles(data: Mapping[str, Any], path: str | Path,
                design_dofs: Sequence[float] | None = None,
                events: Mapping[str, int | None] | None = None) -> Path:
    """Pitch and suspension angles against the station.

    Top: the subframe pitch ``theta1`` (positive nose-up) [deg]. Bottom: each arm's angle
    relative to the subframe, ``theta_b - theta1``, minus its value at the design configuration
    (``design_dofs``; without it, minus its value at the first station) [deg]: positive is the
    arm swung counter-clockwise (X forward, Z up) relative to the subframe.

    Parameters
    ----------
    data
        ``climb.json`` dictionary.
    path
        PNG (or any matplotlib format) to write.
    design_dofs
        The robot's design DOF vector (``robot.design_dofs``).
    events
        :func:`~xxbot.report.paper_compare.find_events` output (computed when ``None``).
    """
    plt = _pyplot()
    cols = climb_columns(data)
    events = find_events(data) if events is None else events
    s = cols["s_m"]
    th = np.column_stack([_ok(cols, f"theta{i}_rad") for i in range(1, 8)])
    if design_dofs is not None:
        ref = np.asarray(design_dofs, dtype=float)
    else:
        ref = np.array([0.0, 0.0] + [cols[f"theta{i}_rad"][0] for i in range(1, 8)])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(8.0, 6.0), sharex=True,
                                   gridspec_kw={"height_ratios": [1, 1.3]})
    _line(ax1, s, np.degrees(th[:, 0]), color="k", lw=1.5, label=r"pitch $\theta_1$")
    ax1.set_ylabel("pitch [deg]\n(nose-up +)")
    for name, color in zip(ARM_DOFS, WHEEL_COLORS, strict=True):
        k = ARM_DOFS[name]
        rel = (th[:, k - 2] - th[:, 0]) - (ref[k] - ref[2])
        _line(ax2, s, np.degrees(rel), color=color, lw=1.3, label=name)
    ax2.set_ylabel("arm angle relative to SF\nfrom design [deg]")
    ax2.set_xlabel("station s [m]")
    _decorate([ax1, ax2], data, cols, events)
    ax1.legend(loc="upper left", fontsize=8)
    ax2.legend(loc="upper left", ncol=4, fontsize=8)
    fig.suptitle(_title(data) + ": pitch and suspension angles", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=150)


def plot_forces(data: Mapping[str, Any], path: str | Path, mu_s: float = 0.9,
                events: Mapping[str, int | None] | None = None) -> Path:
    """Forces against the station, eight panels.

    Spring forces F_el1..4 (compression +, eq. 10); terrain forces on the ground wheels N3..N8
    (magnitude, through the track); step-edge reactions (magnitude, normal to the track); belt
    tensions upstream / downstream of the sprocket; drive torque C (eq. 18); the friction the
    station needs (traction over the normal forces) against ``mu_s``; static stability margin;
    clearance of the subframe over the terrain.
    """
    plt = _pyplot()
    cols = climb_columns(data)
    events = find_events(data) if events is None else events
    s = cols["s_m"]
    fig, axes = plt.subplots(4, 2, figsize=(11.0, 11.0), sharex=True)
    ax = axes.ravel()
    for i, c in zip(range(1, 5), SPRING_COLORS, strict=True):
        _line(ax[0], s, _ok(cols, f"S{i}_force_N"), color=c, label=f"$F_{{el,{i}}}$ (S{i})")
    ax[0].set_ylabel("spring force [N]\n(compression +)")
    for i, c in zip(range(3, 9), WHEEL_COLORS, strict=True):
        _line(ax[1], s, _ok(cols, f"N{i}_N"), color=c, label=f"$N_{i}$ (W{i})")
    for i, c in ((1, "0.2"), (2, "tab:olive")):
        if np.any(cols.get(f"N{i}_N", np.zeros(1)) > 1e-6):
            _line(ax[1], s, _ok(cols, f"N{i}_N"), color=c, ls="--",
                  label=f"W{i} ({'sprocket' if i == 1 else 'idler'})")
    ax[1].set_ylabel("terrain force on wheel [N]")
    n_edges = sum(1 for k in cols if k.startswith("NC") and k.endswith("_N")
                  and not k.endswith("_z_N"))
    for k in range(1, n_edges + 1):
        v = _ok(cols, f"NC{k}_N")
        _line(ax[2], s, v, color=f"C{k - 1}", label=f"$N_{{C{k}}}$ (edge {k})")
    if np.any(cols["edges_other_N"] > 0):
        _line(ax[2], s, _ok(cols, "edges_other_N"), color="0.3", label="other edges")
    ax[2].set_ylabel("step-edge reaction [N]\n(normal to track)")
    _line(ax[3], s, _ok(cols, "T_up_N"), color="tab:blue", label=r"$T_{up}$ (upstream of W1)")
    _line(ax[3], s, _ok(cols, "T_down_N"), color="tab:red", label=r"$T_{down}$ (downstream)")
    ax[3].set_ylabel("belt tension [N]")
    _line(ax[4], s, _ok(cols, "drive_torque_Nm"), color="k", label="drive torque $C$")
    ax[4].axhline(0, color="0.5", lw=0.6)
    ax[4].set_ylabel("drive torque [N m]")
    fr = _ok(cols, "friction_required")
    _line(ax[5], s, fr, color="tab:purple", label="friction required")
    ax[5].axhline(mu_s, color="tab:red", ls="--", lw=1, label=rf"$\mu_s$ = {mu_s:g}")
    over = np.nan_to_num(fr, nan=-np.inf) > mu_s
    if over.any():
        ax[5].plot(s[over], fr[over], "x", color="tab:red", ms=4, label=r"needs > $\mu_s$")
    ax[5].set_ylabel("traction / normal force [-]")
    ax[5].set_ylim(bottom=0)
    _line(ax[6], s, 1e3 * _ok(cols, "stability_margin_m"), color="tab:green",
               label="stability margin")
    ax[6].axhline(0, color="tab:red", lw=0.8)
    ax[6].set_ylabel("stability margin [mm]\n(< 0 tips)")
    _line(ax[7], s, 1e3 * _ok(cols, "clearance_m"), color="tab:brown",
               label="subframe clearance")
    ax[7].axhline(0, color="tab:red", lw=0.8)
    ax[7].set_ylabel("clearance [mm]")
    for a in ax[6:]:
        a.set_xlabel("station s [m]")
    _decorate(ax[:2], data, cols, events)
    _decorate(ax[2:], data, cols, events, label_top=False)
    for a in ax:
        handles, labels = a.get_legend_handles_labels()
        if handles:
            a.legend(loc="best", fontsize=7, ncol=2 if len(handles) > 3 else 1)
    fig.suptitle(_title(data) + ": forces (on the robot)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=150)


def station_forces(station: Mapping[str, Any]) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """The terrain forces on the robot at one station as (point [m], force [N], label) triples:
    every loaded ground wheel (at its contact point), every step edge and the traction."""
    out = []
    for w in station["wheels"]:
        f = np.asarray(w["ground_force_N"], dtype=float)
        if np.hypot(*f) > 1e-6 and w.get("contact_point_m") is not None:
            out.append((np.asarray(w["contact_point_m"], dtype=float), f, f"N{w['name'][1:]}"))
    for k, e in enumerate(station.get("edges", [])):
        f = np.asarray(e["force_N"], dtype=float)
        if np.hypot(*f) > 1e-6:
            out.append((np.asarray(e["point_m"], dtype=float), f, f"E{k}"))
    tr = station.get("traction")
    if tr is not None:
        f = np.asarray(tr["force_N"], dtype=float)
        if np.hypot(*f) > 1e-6:
            out.append((np.asarray(tr["point_m"], dtype=float), f, "traction"))
    return out


def draw_force_arrows(ax: Any, station: Mapping[str, Any], scale: float = 2.5e-4,
                      label: bool = True) -> None:
    """Arrows of the terrain forces on the robot (:func:`station_forces`), ``scale`` [m/N],
    drawn so that each arrow *ends* at its point of application (the terrain pushes)."""
    for p, f, name in station_forces(station):
        tail = p - scale * f
        color = "tab:green" if name == "traction" else ("tab:red" if name.startswith("E")
                                                         else "tab:blue")
        ax.annotate("", xy=p, xytext=tail,
                    arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.4,
                                "shrinkA": 0, "shrinkB": 0}, zorder=20)
        if label:
            ax.annotate(f"{math.hypot(*f):.0f}", tail, fontsize=6, color=color,
                        ha="center", va="top", zorder=21)


def plot_snapshots(robot: Any, terrain: Any | None, data: Mapping[str, Any], path: str | Path,
                   events: Mapping[str, int | None] | None = None,
                   force_scale: float = 2.5e-4) -> Path:
    """The robot on the stairs at the four configurations of Tables 5-8 (like the paper's
    Figures 3 and 6): one panel each, drawn with :func:`xxbot.report.drawing.draw_robot`, with
    the terrain forces on the robot as arrows (length ``force_scale`` m per N, value in N) and
    the spring forces, pitch and tensions in the panel title. ``terrain`` ``None``: the
    terrain of ``data``.
    """
    plt = _pyplot()
    from xxbot.report.drawing import draw_robot

    events = find_events(data) if events is None else events
    stations = data["stations"]
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 7.5))
    if terrain is None:
        from xxbot.description.terrain import Terrain

        terrain = Terrain.from_dict(data["terrain"])
    # One window size for every panel (same scale, like Figure 6), centred on each robot.
    boxes = {}
    for e in EVENTS:
        i = events.get(e)
        if i is None:
            continue
        c = np.array([w["center_m"] for w in stations[i]["wheels"]], dtype=float)
        r = np.array([w["radius_m"] for w in stations[i]["wheels"]], dtype=float)
        boxes[e] = (c[:, 0] - r).min(), (c[:, 0] + r).max(), (c[:, 1] - r).min(), \
            (c[:, 1] + r).max()
    pad = 0.12
    width = max((b[1] - b[0] for b in boxes.values()), default=1.5) + 2 * pad
    height = max((b[3] - b[2] for b in boxes.values()), default=0.6) + 2 * pad
    for ax, e in zip(axes.ravel(), EVENTS, strict=True):
        i = events.get(e)
        if i is None:
            ax.set_title(f"({'abcd'[EVENTS.index(e)]}) {EVENT_LABELS[e]}", fontsize=9)
            ax.text(0.5, 0.5, "not reached in this sweep\n(see docs/climb.md for the "
                    "definition)", ha="center", va="center", transform=ax.transAxes,
                    fontsize=9, color="0.4")
            ax.set_xticks([])
            ax.set_yticks([])
            continue
        st = stations[i]
        q = np.array([st["dofs"][k] for k in (
            "x_A_m", "z_A_m", "theta1_rad", "theta2_rad", "theta3_rad", "theta4_rad",
            "theta5_rad", "theta6_rad", "theta7_rad")])
        draw_robot(ax, robot, q, terrain=terrain)
        draw_force_arrows(ax, st, scale=force_scale)
        x0, x1, z0, z1 = boxes[e]
        xm, zm = 0.5 * (x0 + x1), 0.5 * (z0 + z1)
        ax.set_xlim(xm - width / 2, xm + width / 2)
        ax.set_ylim(zm - height / 2 - 0.08, zm + height / 2 + 0.04)
        ax.set_aspect("equal")
        springs = {sp["name"]: sp["force_N"] for sp in st["springs"]}
        status = "" if st["success"] else "  [NOT VERIFIED]"
        ax.set_title(
            f"({'abcd'[EVENTS.index(e)]}) {EVENT_LABELS[e]}: s = {st['s_m']:.3f} m, "
            f"pitch {math.degrees(st['dofs']['theta1_rad']):.1f} deg{status}\n"
            + ", ".join(f"F_el{n[1]} {springs[n]:.0f}" for n in ("S1", "S2", "S3", "S4"))
            + f" N; T_up {st['track']['tension_up_N']:.0f}, "
            f"T_down {st['track']['tension_down_N']:.0f} N",
            fontsize=8)
        ax.set_xlabel("X [m]")
        ax.set_ylabel("Z [m]")
        ax.grid(True, lw=0.3, alpha=0.4)
    fig.suptitle(_title(data) + "\nthe configurations of the paper's Tables 5-8; arrows: "
                 f"terrain forces on the robot [N] ({force_scale * 1e5:.0f} mm per 100 N)",
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=150)
