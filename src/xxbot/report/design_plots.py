"""Figures of the design stage: envelope heat maps with building-code regions, parameter-study
curves, sensitivity ranking, optimisation before/after.

matplotlib is imported inside the functions (object-oriented API on a bare
:class:`matplotlib.figure.Figure`: no pyplot state, no backend switch); every figure is written
atomically (temporary file + rename).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.design.codes import BLONDEL_STRIDE_MM, BUILDING_CODES
from xxbot.design.envelope import dynamic_outcome_words, verdict_words
from xxbot.files import atomic_savefig

#: The paper's staircase (Section 4): rise, run [mm].
PAPER_STAIRS_MM = (140.0, 250.0)
CODE_STYLES = (("tab:blue", "-"), ("tab:cyan", "--"), ("tab:purple", "-"), ("tab:pink", "--"),
               ("tab:olive", ":"))
OUTCOME_COLORS: dict[str, str] = {
    "ok": "#2ca02c", "tips_backward": "#d62728", "tips_forward": "#ff7f0e",
    "spring_bottomed_out": "#9467bd", "body_strikes_terrain": "#8c564b",
    "track_would_stretch": "#e377c2", "no_equilibrium": "#7f7f7f", "invalid_design": "#bcbd22",
    "slips": "#17becf", "error": "#000000",
}


def _figure(w: float = 7.0, h: float = 6.0) -> Any:
    from matplotlib.figure import Figure

    return Figure(figsize=(w, h), layout="constrained")


def _edges(v: np.ndarray) -> np.ndarray:
    if len(v) == 1:
        return np.array([v[0] - 5.0, v[0] + 5.0])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]])


def _as_float(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _codes_overlay(ax: Any, runs: np.ndarray, rises: np.ndarray) -> list[Any]:
    """Outline of each building-code region and Blondel's line; returns legend handles."""
    from matplotlib.lines import Line2D

    ge, re_ = _edges(runs), _edges(rises)
    g = np.linspace(ge[0], ge[-1], 400)
    r = np.linspace(re_[0], re_[-1], 400)
    G, R = np.meshgrid(g, r)
    handles = []
    for code, (color, ls) in zip(BUILDING_CODES, CODE_STYLES, strict=False):
        mask = code.contains(R, G).astype(float)
        if mask.any() and not mask.all():
            ax.contour(G, R, mask, levels=[0.5], colors=[color], linestyles=[ls], linewidths=2)
        if mask.any():
            handles.append(Line2D([], [], color=color, ls=ls, lw=2, label=code.name))
    rb = (BLONDEL_STRIDE_MM - g) / 2
    inside = (rb >= re_[0]) & (rb <= re_[-1])
    if inside.any():
        ax.plot(g[inside], rb[inside], color="k", ls="-.", lw=1.2)
        handles.append(Line2D([], [], color="k", ls="-.", lw=1.2,
                              label=f"Blondel 2R+G = {BLONDEL_STRIDE_MM:.0f} mm"))
    pr, pg = PAPER_STAIRS_MM
    if re_[0] <= pr <= re_[-1] and ge[0] <= pg <= ge[-1]:
        ax.plot([pg], [pr], marker="*", ms=14, mfc="gold", mec="k", ls="none")
        handles.append(Line2D([], [], marker="*", ms=12, mfc="gold", mec="k", ls="none",
                              label="paper's staircase 140 x 250"))
    ax.set_xlim(ge[0], ge[-1])
    ax.set_ylim(re_[0], re_[-1])
    return handles


def _grid(rows: Sequence[Mapping[str, Any]], rises: Sequence[float], runs: Sequence[float],
          column: str) -> np.ndarray:
    z = np.full((len(rises), len(runs)), np.nan)
    ir = {float(v): i for i, v in enumerate(rises)}
    ig = {float(v): j for j, v in enumerate(runs)}
    for row in rows:
        i, j = ir.get(float(row["rise_mm"])), ig.get(float(row["run_mm"]))
        if i is not None and j is not None:
            z[i, j] = _as_float(row.get(column))
    return z


def plot_envelope_metric(rows: Sequence[Mapping[str, Any]], rises: Sequence[float],
                         runs: Sequence[float], column: str, label: str, unit: str,
                         path: str | Path, title: str = "", direction: str = "ascend") -> Path:
    """Heat map of one envelope metric over (run, rise); staircases not climbed (``direction``
    "descend": not descended) are crossed; the building-code regions are outlined."""
    fig = _figure()
    ax = fig.add_subplot()
    rises_a, runs_a = np.asarray(rises, float), np.asarray(runs, float)
    z = _grid(rows, rises, runs, column)
    finite = z[np.isfinite(z)]
    kw: dict[str, Any] = {"cmap": "viridis", "shading": "flat"}
    if column == "worst_margin_mm" and finite.size and finite.min() < 0 < finite.max():
        from matplotlib.colors import TwoSlopeNorm

        kw.update(cmap="RdYlGn", norm=TwoSlopeNorm(0.0, finite.min(), finite.max()))
    mesh = ax.pcolormesh(_edges(runs_a), _edges(rises_a), np.ma.masked_invalid(z), **kw)
    fig.colorbar(mesh, ax=ax, label=f"{label} [{unit}]")
    climbs = _grid(rows, rises, runs, "climbs")
    G, R = np.meshgrid(runs_a, rises_a)
    bad = ~(climbs > 0.5)
    failed = verdict_words(direction)["failed"]
    if bad.any():
        ax.plot(G[bad], R[bad], "kx", ms=5, ls="none", label=failed)
    handles: list[Any] = []
    if bad.any():
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], color="k", marker="x", ls="none", label=failed))
    return _finish_grid_map(fig, ax, handles, rises, runs, title or label, path)


def _finish_grid_map(fig: Any, ax: Any, handles: list[Any], rises: Sequence[float],
                     runs: Sequence[float], title: str, path: str | Path) -> Path:
    """The building codes outlined over a (run, rise) map, the legend of ``handles`` and
    theirs below it, the axes labelled, the figure written to ``path``."""
    handles = handles + _codes_overlay(ax, np.asarray(runs, float), np.asarray(rises, float))
    fig.legend(handles=handles, fontsize=7, loc="outside lower center", ncols=3)
    ax.set_xlabel("run (going) [mm]")
    ax.set_ylabel("rise [mm]")
    ax.set_title(title)
    return atomic_savefig(fig, path, dpi=130)


def _draw_categories(ax: Any, rows: Sequence[Mapping[str, Any]], rises: Sequence[float],
                     runs: Sequence[float], colors: Mapping[str, str],
                     category: Any) -> list[str]:
    """Colour each cell of the ``rises x runs`` grid by ``category(row)``, a key of ``colors``
    (an unknown one drawn as the last key); returns the categories drawn, in ``colors``'
    order."""
    from matplotlib.colors import ListedColormap

    names = list(colors)
    z = np.full((len(rises), len(runs)), np.nan)
    ir = {float(v): i for i, v in enumerate(rises)}
    ig = {float(v): j for j, v in enumerate(runs)}
    for row in rows:
        name = category(row)
        z[ir[float(row["rise_mm"])], ig[float(row["run_mm"])]] = names.index(
            name if name in names else names[-1])
    cmap = ListedColormap([colors[n] for n in names])
    ax.pcolormesh(_edges(np.asarray(runs, float)), _edges(np.asarray(rises, float)),
                  np.ma.masked_invalid(z), cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5,
                  shading="flat")
    return [names[k] for k in sorted({int(v) for v in z[np.isfinite(z)]})]


def _verdict_category(row: Mapping[str, Any]) -> str:
    if row.get("climbs"):
        return "ok"
    return "error" if row.get("status") == "error" else str(row.get("outcome", "error"))


def plot_envelope_verdict(rows: Sequence[Mapping[str, Any]], rises: Sequence[float],
                          runs: Sequence[float], path: str | Path, title: str = "",
                          direction: str = "ascend") -> Path:
    """Map of the verdict: climbed (``direction`` "descend": descended), or the named outcome
    of the first failed station."""
    from matplotlib.patches import Patch

    fig = _figure()
    ax = fig.add_subplot()
    present = _draw_categories(ax, rows, rises, runs, OUTCOME_COLORS, _verdict_category)
    handles = [Patch(color=OUTCOME_COLORS[name],
                     label=(verdict_words(direction)["passes"] if name == "ok"
                            else name.replace("_", " ")))
               for name in present]
    return _finish_grid_map(fig, ax, handles, rises, runs, title or "climbability verdict",
                            path)


#: Colours of the dynamic simulation's outcomes (``xxbot simulate``; ``not_run``: not simulated;
#: ``error``: the simulation refused the design, :func:`xxbot.design.dynamic.dynamic_row`).
DYNAMIC_OUTCOME_COLORS: dict[str, str] = {
    "climbed": "#2ca02c", "stalled": "#17becf", "tipped_over": "#d62728",
    "derailed": "#e377c2", "diverged": "#000000", "timeout": "#bcbd22", "not_run": "#c7c7c7",
    "error": "#8c564b",
}


def plot_envelope_dynamics(rows: Sequence[Mapping[str, Any]], rises: Sequence[float],
                           runs: Sequence[float], path: str | Path, title: str = "",
                           direction: str = "ascend") -> Path:
    """Map of the dynamic simulation's outcome of each staircase (the rows' ``dyn_outcome``,
    ``xxbot envelope --validate-dynamics``), a cross where the quasi-static verdict differs
    (``dyn_agrees`` false) and a dot where a spring reached its bump stop in the run."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig = _figure()
    ax = fig.add_subplot()
    present = _draw_categories(ax, rows, rises, runs, DYNAMIC_OUTCOME_COLORS,
                               lambda row: str(row.get("dyn_outcome") or "not_run"))
    handles: list[Any] = [Patch(color=DYNAMIC_OUTCOME_COLORS[name],
                                label="dynamics: " + dynamic_outcome_words(name, direction))
                          for name in present]
    differ = [(float(r["run_mm"]), float(r["rise_mm"])) for r in rows
              if r.get("dyn_agrees") is False]
    bottomed = [(float(r["run_mm"]), float(r["rise_mm"])) for r in rows
                if r.get("dyn_springs_on_bump_stop")]
    if differ:
        x, y = zip(*differ, strict=True)
        ax.plot(x, y, "x", color="k", ms=9, mew=2, ls="none")
        handles.append(Line2D([], [], marker="x", color="k", ms=8, mew=2, ls="none",
                              label="quasi-static verdict differs"))
    if bottomed:  # in the cell's lower right corner (the paper's star is at its centre)
        ge, re_ = _edges(np.asarray(runs, float)), _edges(np.asarray(rises, float))
        ig = {float(v): j for j, v in enumerate(runs)}
        ir = {float(v): i for i, v in enumerate(rises)}
        x = [g + 0.3 * (ge[ig[g] + 1] - ge[ig[g]]) for g, _ in bottomed]
        y = [r - 0.3 * (re_[ir[r] + 1] - re_[ir[r]]) for _, r in bottomed]
        ax.plot(x, y, "o", mfc="w", mec="k", ms=5, ls="none")
        handles.append(Line2D([], [], marker="o", mfc="w", mec="k", ms=4, ls="none",
                              label="a spring on its bump stop"))
    return _finish_grid_map(fig, ax, handles, rises, runs, title or "dynamic simulation", path)


def plot_study(rows: Sequence[Mapping[str, Any]], param: str, metrics: Sequence[str],
               labels: Mapping[str, str], path: str | Path) -> Path:
    """Metrics against one parameter (other parameters at their base value), one line per
    staircase; designs that do not climb are open markers."""
    fig = _figure(7.0, 2.4 * len(metrics) + 0.6)
    axes = [fig.add_subplot(len(metrics), 1, k + 1) for k in range(len(metrics))]
    stairs = sorted({(float(r["rise_mm"]), float(r["run_mm"])) for r in rows})
    for (rise, run) in stairs:
        sel = sorted((r for r in rows if float(r["rise_mm"]) == rise
                      and float(r["run_mm"]) == run), key=lambda r: float(r["params"][param]))
        x = np.array([float(r["params"][param]) for r in sel])
        ok = np.array([bool(r.get("climbs")) for r in sel])
        for ax, m in zip(axes, metrics, strict=True):
            y = np.array([_as_float(r.get(m)) for r in sel])
            line, = ax.plot(x, y, "-", label=f"{rise:g} x {run:g} mm")
            ax.plot(x[ok], y[ok], "o", color=line.get_color())
            ax.plot(x[~ok], y[~ok], "o", mfc="none", color=line.get_color())
    for ax, m in zip(axes, metrics, strict=True):
        ax.set_ylabel(labels.get(m, m), fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, title="staircase (open: not climbed)", title_fontsize=7)
    axes[-1].set_xlabel(param)
    return atomic_savefig(fig, path, dpi=130)


def plot_sensitivity(ranking: Sequence[Mapping[str, Any]], metric: str,
                     path: str | Path) -> Path:
    """Horizontal bars of the elasticity of ``metric`` to each parameter, largest on top."""
    fig = _figure(7.0, 0.5 * len(ranking) + 1.5)
    ax = fig.add_subplot()
    names = [r["param"] for r in ranking][::-1]
    vals = [_as_float(r["elasticity"]) for r in ranking][::-1]
    colors = ["tab:green" if v >= 0 else "tab:red" for v in vals]
    ax.barh(names, [0.0 if math.isnan(v) else v for v in vals], color=colors)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel(f"elasticity of {metric}: (dM/M) / (dp/p)")
    ax.set_title("sensitivity ranking (central difference at the base design)")
    ax.tick_params(axis="y", labelsize=8)
    return atomic_savefig(fig, path, dpi=130)


def plot_before_after(before: Sequence[Any], after: Sequence[Any], labels: Sequence[str],
                      path: str | Path) -> Path:
    """Stability margin, pitch and spring force / bump-stop force against the station for the
    starting and the optimised design, one column per staircase (ClimbResults)."""
    from xxbot.design.envelope import bump_stop_force

    n = len(before)
    fig = _figure(4.2 * n + 0.5, 7.5)
    for k, (b, a, lab) in enumerate(zip(before, after, labels, strict=True)):
        axs = [fig.add_subplot(3, n, k + 1 + i * n) for i in range(3)]
        for res, style, name in ((b, "--", "start"), (a, "-", "optimised")):
            s = np.array([st.s for st in res.stations])
            ok = np.array([st.audit.success for st in res.stations], dtype=bool)
            margin = np.where(ok, [st.stability_margin * 1e3 for st in res.stations], np.nan)
            pitch = np.where(ok, [math.degrees(st.pitch) for st in res.stations], np.nan)
            axs[0].plot(s, margin, style, label=name)
            axs[1].plot(s, pitch, style, label=name)
            limits = {sp.name: bump_stop_force(sp) for sp in res.robot.springs}
            for j, sname in enumerate(limits):
                f = np.array([next(x.force for x in st.springs if x.name == sname)
                              for st in res.stations]) / limits[sname]
                axs[2].plot(s, np.where(ok, f, np.nan), style, color=f"C{j}",
                            label=f"{sname} ({name})")
        axs[0].axhline(0, color="r", lw=0.8)
        axs[2].axhline(1, color="r", lw=0.8)
        axs[0].set_title(lab, fontsize=9)
        axs[0].set_ylabel("stability margin [mm]")
        axs[1].set_ylabel("pitch [deg]")
        axs[2].set_ylabel("spring force / bump stop")
        axs[2].set_xlabel("s (X of sprocket centre A) [m]")
        for ax in axs:
            ax.grid(alpha=0.3)
        axs[0].legend(fontsize=7)
        axs[2].legend(fontsize=6, ncol=2)
    return atomic_savefig(fig, path, dpi=120)


def plot_history(history: Sequence[Mapping[str, Any]], objective: str, path: str | Path,
                 maximize: bool = True) -> Path:
    """Objective of every evaluated design (feasible dots, infeasible crosses) and the best
    feasible so far, against the evaluation number."""
    fig = _figure(7.0, 4.0)
    ax = fig.add_subplot()
    k = np.arange(len(history))
    val = np.array([_as_float(h["objective"]) for h in history])
    feas = np.array([bool(h["feasible"]) for h in history])
    ax.plot(k[feas], val[feas], ".", color="tab:blue", label="feasible")
    ax.plot(k[~feas], val[~feas], "x", color="tab:red", ms=4, label="infeasible")
    best = np.full(len(history), np.nan)
    sign = 1.0 if maximize else -1.0
    cur = -np.inf
    for i in range(len(history)):
        if feas[i] and np.isfinite(val[i]):
            cur = max(cur, sign * val[i])
        best[i] = sign * cur if np.isfinite(cur) else np.nan
    ax.plot(k, best, "-", color="k", label="best feasible")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"{objective} ({'maximised' if maximize else 'minimised'})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return atomic_savefig(fig, path, dpi=130)
