"""Parameter studies and sensitivity ranking.

A study varies robot-file fields (:mod:`xxbot.design.params`, file units) one at a time around
the base design (the others at their base value), on one or more staircases, and evaluates each
variant with the quasi-static climb (:func:`xxbot.design.envelope.evaluate_staircase`). A metric
of a design over several staircases is the worst case: the minimum over the staircases of a
metric where larger is better (stability margin, clearance), the maximum of one where smaller is
better (torque, spring force ratio, pitch, friction).

Sensitivity (central finite difference at the base value ``p0`` with relative step ``h``)::

    dM/dp        = (M(p0 (1 + h)) - M(p0 (1 - h))) / (2 h p0)
    effect       = p0 dM/dp            metric change per unit relative change of p (x 0.01: a 1 %
                                       change); comparable across parameters, in metric units
    elasticity   = effect / M(p0)      (dM/M) / (dp/p), dimensionless (undefined when M0 = 0)

Parameters are ranked by ``|effect|``, which stays finite when the metric at the base design is
near zero (a margin about to change sign), unlike the elasticity. A parameter whose base value
is 0 uses the absolute step ``h * (HI - LO)`` of its study range and reports ``effect`` as the
change per 1 % of that range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from xxbot.description.io import robot_to_dict
from xxbot.description.robot import Robot
from xxbot.errors import InputError

from .envelope import COLUMNS, EVALUATION, METRICS, check_settings
from .evaluate import check_reach, robot_context
from .params import get_value
from .sweep import SweepResult, run_sweep, write_csv

#: Geometric metrics (:func:`xxbot.design.evaluate.staircase_geometry`): column -> (label, unit,
#: larger is better).
GEOMETRIC_METRICS: dict[str, tuple[str, str, bool]] = {
    "nosings_spanned": ("nosings under the track", "-", True),
    "ground_span_mm": ("track ground span", "mm", True),
}
#: Objectives over a set of staircases that are not a per-staircase column.
AGGREGATES: dict[str, tuple[str, str, bool]] = {
    "climbed_fraction": ("fraction of the staircases climbed", "-", True),
}


def metric_info(name: str) -> tuple[str, tuple[str, str, bool]]:
    """Resolve a metric name (``worst_margin`` or ``worst_margin_mm``) to its column and
    (label, unit, larger-is-better)."""
    table = {**METRICS, **GEOMETRIC_METRICS, **AGGREGATES}
    if name in table:
        return name, table[name]
    for col, info in table.items():
        base = col.rsplit("_", 1)[0] if col.rsplit("_", 1)[-1] in ("mm", "deg", "Nm", "N") else col
        if name == base:
            return col, info
    names = sorted({c.rsplit("_", 1)[0] if c.rsplit("_", 1)[-1] in ("mm", "deg", "Nm", "N")
                    else c for c in table})
    raise InputError("metric", f"unknown metric {name!r}; expected one of {', '.join(names)}")


def aggregate(rows: Sequence[Mapping[str, Any]], column: str) -> float:
    """The worst case of ``column`` over the staircases of one design (see module docstring);
    NaN when a row lacks it (invalid design, error)."""
    col, (_, _, larger_better) = metric_info(column)
    if col == "climbed_fraction":
        return sum(bool(r.get("climbs")) for r in rows) / max(1, len(rows))
    vals = []
    for r in rows:
        v = r.get(col)
        if v is None or isinstance(v, bool | str):
            return math.nan
        vals.append(float(v))
    if not vals or any(math.isnan(v) for v in vals):
        return math.nan
    return min(vals) if larger_better else max(vals)


def _design_key(params: Mapping[str, float]) -> tuple[tuple[str, float], ...]:
    return tuple(sorted((k, float(v)) for k, v in params.items()))


@dataclass
class StudyResult:
    """A parameter study.

    Attributes
    ----------
    success, message
        Every task evaluated; one line.
    metric
        The column ranked.
    base
        Base value of each parameter (robot file units).
    rows
        Every evaluated (design, staircase) row; ``params`` holds the changed fields.
    curves
        Per parameter: list of ``{"value", "metric", "climbs_all"}`` (worst case over the
        staircases) in increasing value.
    ranking
        Per parameter, sorted by ``|effect|``: ``param, base, step, dM_dp, effect, elasticity,
        metric_base, range_lo, range_hi, metric_min, metric_max``.
    sweep
        The :class:`~xxbot.design.sweep.SweepResult`.
    """

    success: bool
    message: str
    metric: str
    base: dict[str, float]
    rows: list[dict[str, Any]]
    curves: dict[str, list[dict[str, Any]]]
    ranking: list[dict[str, Any]]
    sweep: SweepResult

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"success": self.success, "message": self.message, "metric": self.metric,
                "base": self.base, "curves": self.curves, "ranking": self.ranking}

    def to_dataframe(self) -> Any:
        """The ranking as a pandas DataFrame (pandas is a dependency)."""
        import pandas as pd

        return pd.DataFrame(self.ranking)


def study(
    robot: Robot,
    params: Mapping[str, Sequence[float]],
    stairs: Sequence[tuple[float, float]] = ((140.0, 250.0),),
    *,
    metric: str = "worst_margin_mm",
    settings: Mapping[str, Any] | None = None,
    rel_step: float = 0.05,
    out: str | Path | None = None,
    jobs: int | None = None,
    scheduler: str | Any | None = None,
    progress: bool = True,
    evaluation: str = EVALUATION,
) -> StudyResult:
    """One-at-a-time parameter study with a finite-difference sensitivity ranking.

    Parameters
    ----------
    robot
        Base design.
    params
        Robot-file field (``springs.S2.stiffness_N_per_mm``) -> values to try (file units).
    stairs
        ``(rise_mm, run_mm)`` staircases; the number of steps and the sweep step come from
        ``settings`` (see :func:`xxbot.design.envelope.envelope`).
    metric
        Metric to rank (see :data:`xxbot.design.envelope.METRICS`).
    rel_step
        Relative step ``h`` of the central difference.
    out
        Folder: ``study.csv`` (every row), ``sensitivity.csv`` and the store
        ``.sweep/study.jsonl``.
    jobs, scheduler, progress
        See :func:`xxbot.design.sweep.run_sweep`.
    evaluation
        The per-staircase evaluation (default: the quasi-static climb).
    """
    col, _ = metric_info(metric)
    if not params:
        raise InputError("param", "give at least one parameter to vary")
    if not (0 < rel_step < 0.5):
        raise InputError("rel_step", f"must be in (0, 0.5), got {rel_step!r}")
    stairs = [(float(r), float(g)) for r, g in stairs]
    if not stairs:
        raise InputError("stairs", "give at least one staircase")
    for r, g in stairs:
        if not (r > 0 and g > 0):
            raise InputError("stairs", f"rise and run must be positive, got {r:g} x {g:g}")
    st = check_settings(settings or {})
    check_reach(stairs, st["count"])
    data = robot_to_dict(robot)
    base = {name: get_value(data, name) for name in params}
    values = {name: sorted({float(v) for v in vals}) for name, vals in params.items()}
    for name, vals in values.items():
        if not vals:
            raise InputError(f"param {name}", "no values")

    fd_step: dict[str, float] = {}
    designs: list[dict[str, float]] = [{}]
    for name, vals in values.items():
        p0 = base[name]
        span = (max(vals) - min(vals)) or abs(p0) or 1.0
        dp = rel_step * abs(p0) if p0 != 0 else rel_step * span
        fd_step[name] = dp
        designs += [{name: float(f"{v:.12g}")} for v in vals]
        designs += [{name: float(f"{p0 - dp:.12g}")}, {name: float(f"{p0 + dp:.12g}")}]
    tasks = []
    seen: set[Any] = set()
    for d in designs:
        k = _design_key(d)
        if k in seen:
            continue
        seen.add(k)
        tasks += [{"rise_mm": r, "run_mm": g, "params": d} for r, g in stairs]

    out_dir = Path(out) if out is not None else None
    sweep = run_sweep(evaluation, tasks, robot_context(robot, st),
                      store=None if out_dir is None else out_dir / ".sweep" / "study.jsonl",
                      csv_path=None, jobs=jobs, scheduler=scheduler, progress=progress,
                      description="study", columns=COLUMNS)
    by_design: dict[Any, list[dict[str, Any]]] = {}
    for row in sweep.rows:
        by_design.setdefault(_design_key(row["params"]), []).append(row)

    def m_of(d: Mapping[str, float]) -> tuple[float, bool]:
        rows = by_design.get(_design_key(d), [])
        if len(rows) != len(stairs):
            return math.nan, False
        return aggregate(rows, col), all(bool(r.get("climbs")) for r in rows)

    m0, _ = m_of({})
    curves: dict[str, list[dict[str, Any]]] = {}
    ranking: list[dict[str, Any]] = []
    for name, vals in values.items():
        pts = []
        for v in vals:
            m, ok = m_of({name: float(f"{v:.12g}")})
            pts.append({"value": v, "metric": m, "climbs_all": ok})
        curves[name] = pts
        p0, dp = base[name], fd_step[name]
        mm, _ = m_of({name: float(f"{p0 - dp:.12g}")})
        mp, _ = m_of({name: float(f"{p0 + dp:.12g}")})
        deriv = (mp - mm) / (2 * dp)
        effect = deriv * (p0 if p0 != 0 else (max(vals) - min(vals)) or 1.0)
        finite = [p["metric"] for p in pts if math.isfinite(p["metric"])]
        ranking.append({
            "param": name, "base": p0, "step": dp, "dM_dp": deriv, "effect": effect,
            "elasticity": effect / m0 if (math.isfinite(m0) and m0 != 0) else math.nan,
            "metric_base": m0, "metric_minus": mm, "metric_plus": mp,
            "range_lo": min(vals), "range_hi": max(vals),
            "metric_min": min(finite) if finite else math.nan,
            "metric_max": max(finite) if finite else math.nan,
        })
    ranking.sort(key=lambda r: (not math.isfinite(r["effect"]),
                                -abs(r["effect"]) if math.isfinite(r["effect"]) else 0.0))
    for k, r in enumerate(ranking, 1):
        r["rank"] = k
    if out_dir is not None and sweep.success:
        flat = [{**{k: v for k, v in r.items() if k != "params"},
                 **{f"param:{k}": v for k, v in r["params"].items()}} for r in sweep.rows]
        write_csv(out_dir / "study.csv", flat,
                  columns=["rise_mm", "run_mm", *[f"param:{n}" for n in values], *COLUMNS])
        write_csv(out_dir / "sensitivity.csv", ranking, columns=["rank", "param"])
    top = ranking[0]
    msg = (f"{len(values)} parameter(s) x {len(stairs)} staircase(s): {sweep.message}; "
           f"{col} at the base design {m0:.4g}; most influential: {top['param']} "
           f"(effect {top['effect']:.4g} per unit relative change)")
    return StudyResult(success=sweep.success, message=msg, metric=col, base=base,
                       rows=sweep.rows, curves=curves, ranking=ranking, sweep=sweep)
