"""Figures of a dynamic run: motor torque against time with the event lines (the paper's
Figure 7) and the paper's force channels against time. matplotlib is imported lazily."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from xxbot.report.drawing import save_figure
from xxbot.report.paper_compare import EVENT_LABELS


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _events(ax: Any, events: dict[str, float | None], label: bool = True) -> None:
    ymax = ax.get_ylim()[1]
    for name, t in events.items():
        if t is None:
            continue
        ax.axvline(t, color="#868e96", ls="--", lw=0.8)
        if label:
            ax.text(t, ymax, " " + EVENT_LABELS.get(name, name), rotation=90, va="top",
                    ha="left", fontsize=7, color="#495057")


def _drive_line(ax: Any, t0: float) -> None:
    ax.axvspan(ax.get_xlim()[0], t0, color="#f1f3f5", zorder=0)


def plot_motor_torque(result: Any, path: str | Path) -> Path:
    """Motor (sprocket) torque against time, with the four configurations of Figure 6 as
    vertical lines (the paper's Figure 7), and the sprocket speed."""
    plt = _pyplot()
    c = result.columns
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7.5, 5.0), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(c["t_s"], c["motor_torque_Nm"], lw=0.8, color="#c92a2a", label="motor torque")
    ax.set_ylabel("torque [N m]")
    ax.grid(alpha=0.3)
    _events(ax, result.events)
    _drive_line(ax, result.drive_start)
    ax.set_title(f"Motor torque ({result.outcome}; sprocket {result.speed_deg_s:g} deg/s)",
                 fontsize=10)
    ax2.plot(c["t_s"], c["sprocket_speed_deg_s"], lw=0.8, color="#1971c2")
    ax2.set_ylabel("sprocket [deg/s]")
    ax2.set_xlabel("t [s]")
    ax2.grid(alpha=0.3)
    _events(ax2, result.events, label=False)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def plot_forces(result: Any, path: str | Path) -> Path:
    """Spring forces F_el1..4, vertical terrain forces under the wheels and at the step edges
    (with their sum against the weight), and the belt tensions, against time."""
    plt = _pyplot()
    c = result.columns
    t = c["t_s"]
    fig, axes = plt.subplots(4, 1, figsize=(9.0, 9.0), sharex=True)
    for i in range(1, 5):
        axes[0].plot(t, c[f"F_el{i}_N"], lw=0.8, label=f"F_el{i} (S{i})")
    axes[0].set_ylabel("spring [N]")
    for i in range(3, 9):
        axes[1].plot(t, _smooth(c[f"N{i}_N"]), lw=0.8, label=f"N{i}")
    axes[1].set_ylabel("wheels [N]")
    k = 1
    while f"N_C{k}_N" in c:
        axes[2].plot(t, _smooth(c[f"N_C{k}_N"]), lw=0.8, label=f"N_C{k}")
        k += 1
    axes[2].plot(t, _smooth(c["N_span_N"]), lw=0.8, color="#adb5bd", label="spans")
    axes[2].plot(t, _smooth(c["Fz_total_N"]), lw=1.0, color="k", label="sum of vertical")
    axes[2].axhline(result.info.robot.weight, color="k", ls=":", lw=0.8, label="weight")
    axes[2].set_ylabel("edges, total [N]")
    axes[3].plot(t, _smooth(c["T_up_N"]), lw=0.8, label="T_up (W1->W2)")
    axes[3].plot(t, _smooth(c["T_down_N"]), lw=0.8, label="T_down (W8->W1)")
    axes[3].set_ylabel("tension [N]")
    axes[3].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        # beside the panel, not in it: inside, it hid the event labels and the curves
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
        _events(ax, result.events, label=ax is axes[0])
    axes[0].set_title("Forces (vertical terrain forces: 0.2 s moving average)", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def _smooth(y: np.ndarray, n: int = 10) -> np.ndarray:
    if len(y) < n:
        return y
    k = np.ones(n)
    return np.convolve(y, k, mode="same") / np.convolve(np.ones_like(y), k, mode="same")


