"""Design optimisation: the robot-file fields that maximise (or minimise) a metric over a set of
staircases, under constraints, with :func:`scipy.optimize.differential_evolution` (default) or
bounded Nelder-Mead.

Every design is evaluated by the quasi-static climb of every staircase of the set
(:func:`xxbot.design.envelope.evaluate_staircase`), through the sweep engine: a generation of
differential evolution is one parallel batch (all local cores, or Dask), and every evaluation is
stored, so a rerun of the same optimisation (same seed) replays the evaluations already done and
resumes where it stopped.

Constraints
-----------
``NAME<=VALUE`` or ``NAME>=VALUE`` where NAME is a metric (its worst case over the staircases:
the maximum for ``<=``, the minimum for ``>=``) or a property of the design: ``mass_kg``
(half-vehicle mass), ``overall_length_mm`` (:meth:`~xxbot.description.robot.Robot.overall_length`),
``track_length_mm`` (nominal track length). Unless the objective is ``climbed_fraction``, the
design must also climb every staircase of the set (``climbs``). Constraints are handled with
Deb's feasibility rule (K. Deb, *Comput. Methods Appl. Mech. Engrg.* 186 (2000) 311-338) cast as
one scalar: a feasible design scores ``-objective`` (for a maximised objective), an infeasible one
``PENALTY_BASE + total normalised violation``, so any feasible design beats any infeasible one
and infeasible designs are ranked by how far they are from feasibility.
"""

from __future__ import annotations

import math
import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.description.io import robot_from_dict, robot_to_dict
from xxbot.description.robot import Robot
from xxbot.errors import InputError, SweepInterrupted

from .envelope import COLUMNS, EVALUATION, check_settings
from .evaluate import check_reach, robot_context
from .params import get_value, set_values
from .study import aggregate, metric_info
from .sweep import run_sweep

PENALTY_BASE = 1.0e9
DESIGN_PROPERTIES = ("mass_kg", "overall_length_mm", "track_length_mm")
_CONSTRAINT = re.compile(r"^\s*([A-Za-z_][\w.]*)\s*(<=|>=)\s*([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class Constraint:
    """``name <= limit`` or ``name >= limit``."""

    name: str
    op: str
    limit: float

    @classmethod
    def parse(cls, text: str) -> Constraint:
        """Parse ``"overall_length_mm<=1150"``."""
        m = _CONSTRAINT.match(str(text))
        if not m:
            raise InputError("constraint", f"expected NAME<=VALUE or NAME>=VALUE, got {text!r}")
        name, op, val = m.group(1), m.group(2), m.group(3)
        try:
            limit = float(val)
        except ValueError:
            raise InputError("constraint", f"bad number in {text!r}") from None
        if name not in DESIGN_PROPERTIES:
            name, _ = metric_info(name)
        return cls(name, op, limit)

    def violation(self, value: float) -> float:
        """How far ``value`` is beyond the limit, relative to ``max(|limit|, 1)`` (0: met;
        NaN counts as violated by 1)."""
        if not math.isfinite(value):
            return 1.0
        d = value - self.limit if self.op == "<=" else self.limit - value
        return max(0.0, d) / max(abs(self.limit), 1.0)

    def __str__(self) -> str:
        return f"{self.name}{self.op}{self.limit:g}"


def design_properties(robot: Robot) -> dict[str, float]:
    """The design properties constraints may name."""
    return {"mass_kg": robot.mass, "overall_length_mm": robot.overall_length() * 1e3,
            "track_length_mm": robot.track.nominal_length * 1e3}


@dataclass
class DesignEvaluation:
    """One evaluated design: its parameters, objective, constraint values and feasibility."""

    params: dict[str, float]
    objective: float
    feasible: bool
    violation: float
    values: dict[str, float]
    climbs_all: bool
    rows: list[dict[str, Any]] = field(repr=False)
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (without the per-staircase rows)."""
        return {"params": self.params, "objective": self.objective, "feasible": self.feasible,
                "violation": self.violation, "values": self.values,
                "climbs_all": self.climbs_all, "reason": self.reason}


@dataclass
class OptimizeResult:
    """Outcome of :func:`optimize`.

    Attributes
    ----------
    success
        The optimiser finished, and the best design is feasible and at least as good as the
        start.
    message
        One line.
    objective, maximize
        Objective column and its sense.
    start, best
        The starting and the best design found.
    improvement
        ``best - start`` in the objective's units, signed so that positive is better
        (``nan`` when the start is infeasible).
    robot
        The best design as a robot.
    history
        Every design evaluated, in order.
    n_evaluations
        Designs evaluated (each one climb per staircase).
    optimizer
        Name and the scipy result's message.
    """

    success: bool
    message: str
    objective: str
    maximize: bool
    start: DesignEvaluation
    best: DesignEvaluation
    improvement: float
    robot: Robot
    history: list[DesignEvaluation]
    n_evaluations: int
    optimizer: dict[str, Any]
    constraints: list[str]
    stairs: list[tuple[float, float]]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready."""
        return {"success": self.success, "message": self.message, "objective": self.objective,
                "maximize": self.maximize, "constraints": self.constraints,
                "stairs_mm": [list(s) for s in self.stairs], "start": self.start.to_dict(),
                "best": self.best.to_dict(), "improvement": self.improvement,
                "n_evaluations": self.n_evaluations, "optimizer": self.optimizer}

    def to_dataframe(self) -> Any:
        """The history as a pandas DataFrame (pandas is a dependency)."""
        import pandas as pd

        return pd.DataFrame([{**h.params, "objective": h.objective, "feasible": h.feasible,
                              "violation": h.violation} for h in self.history])


class _Problem:
    """Batched evaluation of designs (vectors ``x`` in parameter order) with a cache."""

    def __init__(self, robot: Robot, names: list[str], stairs: list[tuple[float, float]],
                 objective: str, maximize: bool, constraints: list[Constraint],
                 require_climb: bool, settings: dict[str, Any], store: Path | None,
                 jobs: int | None, scheduler: Any, evaluation: str, progress: bool) -> None:
        self.data = robot_to_dict(robot)
        self.context = robot_context(robot, settings)
        self.names, self.stairs = names, stairs
        self.objective, self.maximize = objective, maximize
        self.constraints, self.require_climb = constraints, require_climb
        self.store, self.jobs, self.scheduler = store, jobs, scheduler
        self.evaluation, self.progress = evaluation, progress
        self.cache: dict[tuple[float, ...], DesignEvaluation] = {}
        self.history: list[DesignEvaluation] = []
        self.errors: list[str] = []

    def params_of(self, x: Sequence[float]) -> dict[str, float]:
        return {n: float(f"{float(v):.7g}") for n, v in zip(self.names, x, strict=True)}

    def batch(self, xs: Sequence[Sequence[float]]) -> list[float]:
        keys = [tuple(self.params_of(x).values()) for x in xs]
        new = [k for k in dict.fromkeys(keys) if k not in self.cache]
        if new:
            tasks = [{"rise_mm": r, "run_mm": g, "params": dict(zip(self.names, k, strict=True))}
                     for k in new for r, g in self.stairs]
            try:
                res = run_sweep(self.evaluation, tasks, self.context, store=self.store,
                                jobs=self.jobs, scheduler=self.scheduler,
                                progress=self.progress, description="optimize",
                                columns=COLUMNS)
            except SweepInterrupted as exc:  # say that it is one batch of the search
                raise SweepInterrupted(exc.done, exc.total, exc.store, during=(
                    f"of a batch of the optimiser ({len(self.history)} designs evaluated "
                    "before it)")) from None
            if res.n_errors:
                self.errors.append(res.message)
            n = len(self.stairs)
            for i, k in enumerate(new):
                ev = self._judge(dict(zip(self.names, k, strict=True)),
                                 res.rows[i * n:(i + 1) * n])
                self.cache[k] = ev
                self.history.append(ev)
        return [self.score(self.cache[k]) for k in keys]

    def __call__(self, x: Sequence[float]) -> float:
        return self.batch([x])[0]

    def map(self, func: Any, xs: Any) -> list[float]:
        """``workers=`` of differential_evolution: one generation as one parallel batch."""
        return self.batch([np.asarray(x) for x in xs])

    def _judge(self, params: dict[str, float], rows: list[dict[str, Any]]) -> DesignEvaluation:
        values: dict[str, float] = {}
        climbs_all = bool(rows) and all(bool(r.get("climbs")) for r in rows)
        reason = next((str(r.get("reason") or r.get("error") or "") for r in rows
                       if not r.get("climbs")), "")
        valid = all(r.get("outcome") != "invalid_design" and r.get("status") == "ok"
                    and r.get("design_valid", True) is not False for r in rows)
        if valid:
            robot = robot_from_dict(set_values(self.data, params))
            values.update(design_properties(robot))
        obj = aggregate(rows, self.objective) if valid else math.nan
        violation = 0.0 if valid else 1.0
        for c in self.constraints:
            if c.name in DESIGN_PROPERTIES:
                v = values.get(c.name, math.nan)
            else:
                v = _worst(rows, c.name, "max" if c.op == "<=" else "min")
            values[str(c)] = v
            violation += c.violation(v)
        if self.require_climb and not climbs_all:
            violation += sum(not r.get("climbs") for r in rows) / max(1, len(rows))
        if not math.isfinite(obj):
            violation += 1.0
        return DesignEvaluation(params=params, objective=obj, feasible=violation == 0.0,
                                violation=violation, values=values, climbs_all=climbs_all,
                                rows=rows, reason=reason)

    def score(self, ev: DesignEvaluation) -> float:
        if not ev.feasible:
            return PENALTY_BASE + ev.violation
        return -ev.objective if self.maximize else ev.objective


def _worst(rows: Sequence[Mapping[str, Any]], column: str, how: str) -> float:
    vals = []
    for r in rows:
        v = r.get(column)
        if v is None or isinstance(v, bool | str):
            return math.nan
        vals.append(float(v))
    if not vals:
        return math.nan
    return max(vals) if how == "max" else min(vals)


def optimize(
    robot: Robot,
    bounds: Mapping[str, tuple[float, float]],
    *,
    objective: str = "worst_margin_mm",
    stairs: Sequence[tuple[float, float]] = ((140.0, 250.0),),
    constraints: Sequence[Constraint | str] = (),
    settings: Mapping[str, Any] | None = None,
    method: str = "differential_evolution",
    maxiter: int = 10,
    popsize: int = 6,
    seed: int = 0,
    out: str | Path | None = None,
    jobs: int | None = None,
    scheduler: str | Any | None = None,
    progress: bool = True,
    evaluation: str = EVALUATION,
    require_climb: bool | None = None,
) -> OptimizeResult:
    """Optimise robot-file fields within ``bounds`` for ``objective`` under ``constraints``.

    Parameters
    ----------
    robot
        Starting design (its values must lie within the bounds; they are clipped otherwise).
    bounds
        Robot-file field -> (lo, hi), file units.
    objective
        A metric (:func:`xxbot.design.study.metric_info`): maximised when larger is better.
    stairs
        ``(rise_mm, run_mm)`` staircases the design is judged on (its worst case).
    constraints
        :class:`Constraint` or their text.
    settings
        Climb settings (see :func:`xxbot.design.envelope.envelope`).
    method
        ``"differential_evolution"`` (population seeded with the starting design; one
        generation = one parallel batch) or ``"nelder-mead"`` (bounded, from the start).
    maxiter, popsize, seed
        Optimiser budget (generations / iterations; population size per parameter) and seed.
    out
        Folder of the evaluation store ``.sweep/optimize.jsonl`` (resume).
    jobs, scheduler, progress
        See :func:`xxbot.design.sweep.run_sweep`.
    evaluation
        Per-staircase evaluation (default: the quasi-static climb).
    require_climb
        Whether a feasible design must climb every staircase; default: yes with the climb
        evaluation, unless the objective is ``climbed_fraction``.
    """
    from scipy import optimize as so

    col, (_, _, maximize) = metric_info(objective)
    if not bounds:
        raise InputError("param", "give at least one parameter NAME=LO:HI to optimise")
    names = list(bounds)
    data = robot_to_dict(robot)
    lo = np.array([float(bounds[n][0]) for n in names])
    hi = np.array([float(bounds[n][1]) for n in names])
    for n, a, b in zip(names, lo, hi, strict=True):
        if not (math.isfinite(a) and math.isfinite(b) and b > a):
            raise InputError(f"param {n}", f"needs LO < HI, got {a:g}:{b:g}")
    x0 = np.clip([get_value(data, n) for n in names], lo, hi)
    cons = [c if isinstance(c, Constraint) else Constraint.parse(c) for c in constraints]
    stairs = [(float(r), float(g)) for r, g in stairs]
    if not stairs:
        raise InputError("stairs", "give at least one staircase")
    if maxiter < 1 or popsize < 1:
        raise InputError("maxiter", "maxiter and popsize must be >= 1")
    if (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)
            or not 0 <= seed < 2**32):
        raise InputError("seed", f"must be an integer from 0 to 2**32 - 1 (numpy's random "
                         f"seeds), got {seed!r}")
    st = check_settings(settings or {})
    check_reach(stairs, st["count"])
    store = None if out is None else Path(out) / ".sweep" / "optimize.jsonl"
    if require_climb is None:
        require_climb = evaluation == EVALUATION and col != "climbed_fraction"
    prob = _Problem(robot, names, stairs, col, maximize, cons, require_climb, st,
                    store, jobs, scheduler, evaluation, progress)
    prob([*x0])
    start = prob.cache[tuple(prob.params_of(x0).values())]

    if method == "differential_evolution":
        res = so.differential_evolution(
            prob, list(zip(lo, hi, strict=True)), x0=x0, maxiter=maxiter, popsize=popsize,
            seed=seed, polish=False, updating="deferred", workers=prob.map, tol=1e-6,
            init="latinhypercube")
    elif method in ("nelder-mead", "nelder_mead"):
        res = so.minimize(prob, x0, method="Nelder-Mead", bounds=list(zip(lo, hi, strict=True)),
                          options={"maxiter": maxiter * max(1, popsize) * len(names),
                                   "xatol": 1e-3, "fatol": 1e-6,
                                   "initial_simplex": _simplex(x0, lo, hi)})
    else:
        raise InputError("method", f"expected differential_evolution or nelder-mead, "
                                   f"got {method!r}")
    best = min(prob.history, key=prob.score)
    if prob.score(start) <= prob.score(best):
        best = start
    best_robot = robot_from_dict(set_values(data, best.params))
    if start.feasible and best.feasible:
        improvement = best.objective - start.objective
        if not maximize:
            improvement = -improvement
    else:
        improvement = math.nan
    ok = best.feasible and not prob.errors
    verdict = ("feasible" if best.feasible else "NO feasible design found")
    msg = (f"{method}: {len(prob.history)} designs x {len(stairs)} staircase(s); best {col} = "
           f"{best.objective:.5g} ({verdict}) vs start {start.objective:.5g} "
           f"({'feasible' if start.feasible else 'infeasible'})")
    if math.isfinite(improvement):
        msg += f"; improvement {improvement:+.5g}"
    if prob.errors:
        msg += f"; evaluation errors: {prob.errors[0]}"
    return OptimizeResult(
        success=ok, message=msg, objective=col, maximize=maximize, start=start, best=best,
        improvement=improvement, robot=best_robot, history=prob.history,
        n_evaluations=len(prob.history),
        optimizer={"method": method, "message": str(getattr(res, "message", "")),
                   "nit": int(getattr(res, "nit", 0)), "nfev": int(getattr(res, "nfev", 0))},
        constraints=[str(c) for c in cons], stairs=stairs)


def _simplex(x0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Initial Nelder-Mead simplex: the start and a 10 %-of-range step along each axis (inward
    at an upper bound)."""
    pts = [x0.copy()]
    for i in range(len(x0)):
        p = x0.copy()
        step = 0.1 * (hi[i] - lo[i])
        p[i] = p[i] + step if p[i] + step <= hi[i] else p[i] - step
        pts.append(p)
    return np.array(pts)
