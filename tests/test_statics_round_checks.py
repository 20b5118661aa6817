"""The compiled test that ends a solve's rounds against the rounds' own tests.

:meth:`xxbot.statics.equilibrium.StationSolver.solve` ends when a converged Newton round is
consistent: its held loop has no defect (:meth:`~xxbot.statics.model.StaticsModel.
topology_defects`), no loaded wheel outside the loop stands on a tread or riser, and nothing
but candidates is violated (:meth:`~xxbot.statics.equilibrium.StationSolver.violations`). One
compiled test (:func:`xxbot.statics.kernels.round_clean`, through ``_consistent``) decides the
common case; it must never call a round consistent that those tests would reject. Checked on
the rounds of a climb over the first step (wheels lifting, the track wrapping nosings, pinches)
and on variants of them made inconsistent on purpose (the pose lowered into the terrain, the
contact, stop or hinge candidates taken away, an element dropped from the loop).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.climb import climb
from xxbot.statics.equilibrium import StationSolver
from xxbot.statics.model import N_DOF


def _rounds_clean(solver, x, act, ev) -> bool:
    """The rounds' own verdict, as :meth:`StationSolver._solve` reaches it."""
    m = solver.model
    lam = solver.multipliers(x, act)
    defects = m.topology_defects(ev.fr, ev.loop)
    interior = ev.gaps[3]
    outside = [w for w, ch in act.contacts
               if lam[("contact", (w, ch))] > 0 and interior[w, ch]
               and ev.loop.element_position("W", w) < 0]
    return not defects and not outside and not solver.violations(ev, act)


@pytest.fixture(scope="module")
def rounds():
    """(solver, x, act, eval) of every converged round of the 5 mm ascent over the first
    step's nosing (0.60-0.84 m: W3 lifting off, snap-throughs, pinches)."""
    seen = []
    original = StationSolver._consistent

    def record(self, x, act, ev):
        seen.append((self, x.copy(), act.copy(), ev))
        return original(self, x, act, ev)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(StationSolver, "_consistent", record)
        climb(default_robot(), Terrain.staircase(0.14, 0.25, 4), "ascend", 0.005,
              s_range=(0.60, 0.84))
    assert len(seen) > 50
    return seen


def test_the_compiled_test_agrees_with_the_rounds_on_a_climb(rounds):
    verdicts = [(solver._consistent(x, act, ev), _rounds_clean(solver, x, act, ev))
                for solver, x, act, ev in rounds]
    assert [k for k, _ in verdicts] == [p for _, p in verdicts]
    # both verdicts occur: the rounds there do change loops and active sets
    assert any(k for k, _ in verdicts) and not all(k for k, _ in verdicts)
    assert any(ev.loop.topo.pin.any() for _, _, _, ev in rounds)  # pinches among them


def _variants(x, act):
    """The round made inconsistent (or not) in ways the rounds' tests look for."""
    lowered = x.copy()
    lowered[1] -= 2e-3  # into the terrain: gaps below -FEAS_TOL
    yield lowered, act
    for field in ("contacts", "stops", "hinges"):
        fewer = dataclasses.replace(act.copy(), **{field: []})
        n_old, n_new = act.n, fewer.n
        # the unknowns of the candidates kept: track, then (contacts | stops | hinges), then
        # mu and the lifts
        lam = x[N_DOF:N_DOF + n_old]
        parts = {"contacts": len(act.contacts), "stops": len(act.stops),
                 "hinges": len(act.hinges)}
        keep = [lam[:1]]
        k = 1
        for name in ("contacts", "stops", "hinges"):
            if name != field:
                keep.append(lam[k:k + parts[name]])
            k += parts[name]
        x2 = np.concatenate([x[:N_DOF], *keep, x[N_DOF + n_old:]])
        assert len(x2) == len(x) - (n_old - n_new)
        yield x2, fewer
        yield np.concatenate([lowered[:N_DOF], x2[N_DOF:]]), fewer
    signature, pinch = act.topology
    for k, (kind, i) in enumerate(signature):
        if kind == "W" and i != 0 and not any(i == w for w, _ in pinch):
            dropped = dataclasses.replace(act.copy(), topology=(
                signature[:k] + signature[k + 1:], pinch))
            yield x, dropped


def test_the_compiled_test_never_passes_what_the_rounds_reject(rounds):
    """On every variant of every tenth round: the same verdict as the rounds' own tests,
    which reject most of them."""
    n = rejected = 0
    for solver, x, act, _ in rounds[::10]:
        s = float(x[0])
        for x2, act2 in _variants(x, act):
            try:
                ev2 = solver.evaluate(x2, act2, s)
            except (RuntimeError, ValueError):  # the loop no longer wraps the sprocket, or a
                continue  # pinch lost its contact candidate: no evaluation to test
            python = _rounds_clean(solver, x2, act2, ev2)
            assert solver._consistent(x2, act2, ev2) == python
            n += 1
            rejected += not python
    assert n > 40 and rejected > n // 2
