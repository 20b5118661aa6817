"""SciPy's SLSQP driven directly: the same iterations as
``scipy.optimize.minimize(method="SLSQP")``, without its per-evaluation wrappers.

The energy minimum that restarts Newton (:meth:`xxbot.statics.equilibrium.StationSolver.fallback`,
the landings of a snap-through) is found by SLSQP on one compiled call a point that gives the
energy, its gradient, the inequality constraints and their Jacobian together
(:func:`xxbot.statics.kernels.energy_and_constraints`). Through ``minimize`` each SLSQP
iteration also goes through scipy's objective wrappers (``ScalarFunction``, ``MemoizeJac``, the
constraint dictionaries): measured 24 Dec on two of the default ascent's fallbacks (433 and
470 evaluations), 161-163 us an evaluation through ``minimize`` against 92-94 us driven
directly, of which the compiled evaluation takes 34 us.

:func:`minimize_slsqp` runs SciPy's SLSQP routine itself (``scipy.optimize._slsqplib.slsqp``,
SciPy >= 1.16) in the loop ``minimize`` runs, with the same state, buffers and reverse
communication: given the same evaluations it takes the same steps and returns the same ``x``,
bit for bit (``tests/test_statics_slsqp_driver.py`` compares it with ``minimize`` on the
sweep's problems). Where that routine is not there or does not take this call (another SciPy),
it calls ``minimize`` instead, with the same options: only the speed differs. The routine is
SciPy's (Kraft's algorithm, re-implemented in SciPy 1.16); only its driving loop is ours.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: SLSQP's exit modes (as SciPy words them).
EXIT_MODES = {
    0: "Optimization terminated successfully",
    2: "More equality constraints than independent variables",
    3: "More than 3*n iterations in LSQ subproblem",
    4: "Inequality constraints incompatible",
    5: "Singular matrix E in LSQ subproblem",
    6: "Singular matrix C in LSQ subproblem",
    7: "Rank-deficient equality constraint subproblem HFTI",
    8: "Positive directional derivative for linesearch",
    9: "Iteration limit reached",
}

Evaluation = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class SlsqpRun:
    """What one SLSQP minimisation ended with.

    Attributes
    ----------
    x
        The last iterate.
    status
        SLSQP's exit mode (0: converged; see :data:`EXIT_MODES`).
    message
        The exit mode in words.
    iterations
        SLSQP's major iterations.
    direct
        Whether SciPy's routine was driven directly (False: through ``minimize``).
    """

    x: np.ndarray
    status: int
    message: str
    iterations: int
    direct: bool

    @property
    def success(self) -> bool:
        """SLSQP's own convergence test passed (not a verified equilibrium)."""
        return self.status == 0


def _routine():
    """SciPy's SLSQP routine with the interface :func:`_direct` drives, or None."""
    try:
        from scipy.optimize._slsqplib import slsqp
    except ImportError:
        return None
    return slsqp


_ROUTINE = _routine()
#: Set False the first time the routine refuses the call (another SciPy): ``minimize`` then.
_DIRECT_OK = [_ROUTINE is not None]


def minimize_slsqp(evaluate: Evaluation, x0: np.ndarray, *, maxiter: int = 100,
                   ftol: float = 1e-6, direct: bool = True) -> SlsqpRun:
    """Minimise ``f(x)`` subject to ``c(x) >= 0`` by SLSQP from ``x0``.

    Parameters
    ----------
    evaluate
        ``x -> (f, grad f, c, dc/dx)``: the objective, its gradient ``(n,)``, the inequality
        constraints ``(m,)`` and their Jacobian ``(m, n)`` at one point. Called with a copy of
        each point asked for (it may keep it).
    x0
        Starting point ``(n,)``.
    maxiter, ftol
        As ``minimize``'s SLSQP options.
    direct
        False: through ``scipy.optimize.minimize`` (the reference this is tested against).

    Returns
    -------
    SlsqpRun
        The last iterate and SLSQP's exit mode. Exceptions raised by ``evaluate`` propagate.
    """
    x0 = np.array(x0, dtype=float).reshape(-1)
    if direct and _DIRECT_OK[0]:
        try:
            return _direct(evaluate, x0, maxiter, ftol)
        except _RefusedError:
            _DIRECT_OK[0] = False
    return _through_minimize(evaluate, x0, maxiter, ftol)


class _RefusedError(Exception):
    """SciPy's routine did not take the call (its interface differs)."""


def _remembered(evaluate: Evaluation) -> Evaluation:
    """``evaluate`` remembering its last point (SLSQP asks for the objective and the constraints
    at the same point in separate calls), called with a copy of it."""
    cache: list = [None, None]

    def at(z: np.ndarray):
        key = z.tobytes()
        if cache[0] != key:
            cache[1] = evaluate(z.copy())
            cache[0] = key
        return cache[1]

    return at


def _direct(evaluate: Evaluation, x: np.ndarray, maxiter: int, ftol: float) -> SlsqpRun:
    """The loop of SciPy's ``_minimize_slsqp`` (no bounds, inequality constraints only)."""
    at = _remembered(evaluate)
    n = len(x)
    fx, g, c, jac = at(x)
    m = len(np.atleast_1d(c))
    state = {"acc": ftol, "alpha": 0.0, "f0": 0.0, "gs": 0.0, "h1": 0.0, "h2": 0.0,
             "h3": 0.0, "h4": 0.0, "t": 0.0, "t0": 0.0, "tol": 10.0 * ftol, "exact": 0,
             "inconsistent": 0, "reset": 0, "iter": 0, "itermax": int(maxiter), "line": 0,
             "m": m, "meq": 0, "mode": 0, "n": n}
    indices = np.zeros(max(m + 2 * n + 2, 1), dtype=np.int32)
    # SciPy's buffer size with no equality constraints (meq = 0)
    size = n * (n + 1) // 2 + 3 * m * n + 9 * m + 8 * n * n + 35 * n + 28
    buffer = np.zeros(max(size, 1), dtype=np.float64)
    xl = np.full(n, np.nan)
    xu = np.full(n, np.nan)
    mult = np.zeros(max(1, m + 2 * n + 2), dtype=np.float64)
    C = np.zeros((max(1, m), n), dtype=np.float64, order="F")
    d = np.zeros(max(1, m), dtype=np.float64)
    fx = float(fx)
    g = np.array(g, dtype=float)
    C[:m, :] = np.atleast_2d(jac)
    d[:m] = np.atleast_1d(c)
    first = True
    while True:
        try:
            _ROUTINE(state, fx, g, C, d, x, mult, xl, xu, buffer, indices)
        except (TypeError, KeyError) as err:
            if first:
                raise _RefusedError from err
            raise
        first = False
        mode = state["mode"]
        if mode == 1:
            fx_, _, c, _ = at(x)
            fx = float(fx_)
            d[:m] = np.atleast_1d(c)
        elif mode == -1:
            _, g_, _, jac = at(x)
            g = np.array(g_, dtype=float)
            C[:m, :] = np.atleast_2d(jac)
        if abs(mode) != 1:
            break
    mode = int(state["mode"])
    return SlsqpRun(x=x, status=mode, message=EXIT_MODES.get(mode, f"exit mode {mode}"),
                    iterations=int(state["iter"]), direct=True)


def _through_minimize(evaluate: Evaluation, x0: np.ndarray, maxiter: int,
                      ftol: float) -> SlsqpRun:
    """The same problem through ``scipy.optimize.minimize(method="SLSQP")``."""
    from scipy.optimize import minimize

    at = _remembered(evaluate)
    res = minimize(lambda z: (at(z)[0], at(z)[1]), x0, jac=True, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda z: at(z)[2],
                                 "jac": lambda z: at(z)[3]}],
                   options={"maxiter": maxiter, "ftol": ftol})
    return SlsqpRun(x=np.asarray(res.x, dtype=float), status=int(res.status),
                    message=str(res.message), iterations=int(res.nit), direct=False)
