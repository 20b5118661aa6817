"""Each check of the audit (:mod:`xxbot.statics.audit`) fails on the result it is there for.

A verified station on the stairs (three wheels loaded, a step edge wrapped, an arm on its
hinge stop, the track taut) is changed in one
reported quantity at a time, by an amount well above the audit's tolerances; the audit must
fail and word that check (the compiled checks of ``audit_kernels.checks`` hand back codes, the
audit words them). The unchanged station passes.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from xxbot.description.io import default_robot
from xxbot.description.terrain import Terrain
from xxbot.statics.audit import audit
from xxbot.statics.equilibrium import solve_station

ROBOT = default_robot()
STAIRS = Terrain.staircase(0.14, 0.25, 4)
R = dataclasses.replace


@pytest.fixture(scope="module")
def eq():
    e = solve_station(ROBOT, STAIRS, 0.8)
    assert e.success and e.edges and e.track.taut
    assert any(h.state != "free" for h in e.hinges)
    assert audit(ROBOT, STAIRS, e).success
    return e


def _wheel(e, loaded: bool) -> int:
    return next(i for i, w in enumerate(e.wheels[1:], 1)
                if (w.contact_point is not None and w.normal_force > 10.0) == loaded)


def _span_into(e, kind: str) -> int:
    """A span that ends on a wheel (``"W"``) or at a step edge (``"E"``)."""
    return next(j for j, sp in enumerate(e.track.spans) if sp.end_of.startswith(kind))


def _with_spans(e, spans):
    return R(e, track=R(e.track, spans=tuple(spans)))


def _negative_tension(e):
    spans = list(e.track.spans)
    spans[0] = R(spans[0], tension=-50.0)
    return _with_spans(e, spans), "negative tension"


def _off_tangent(e):
    spans = list(e.track.spans)
    j = _span_into(e, "W")
    spans[j] = R(spans[j], end=(spans[j].end[0] + 1e-3, spans[j].end[1]))
    return _with_spans(e, spans), f"span not tangent to {spans[j].end_of}"


def _broken_at_edge(e):
    spans = list(e.track.spans)
    j = _span_into(e, "E")
    spans[j] = R(spans[j], end=(spans[j].end[0], spans[j].end[1] + 1e-3))
    return _with_spans(e, spans), f"the track is broken at {spans[j].end_of}"


def _not_chained(e):
    spans = list(e.track.spans)
    spans[1], spans[2] = spans[2], spans[1]
    return _with_spans(e, spans), "spans do not chain at"


def _spring_law(e):
    k = next(i for i, s in enumerate(e.springs) if s.state == "elastic")
    springs = list(e.springs)
    springs[k] = R(springs[k], force=springs[k].force + 5.0)
    return R(e, springs=tuple(springs)), "but eq. 10 gives"


def _spring_length(e):
    springs = list(e.springs)
    springs[0] = R(springs[0], length=springs[0].length + 1e-6)
    return R(e, springs=tuple(springs)), "S1: reported length off its anchors"


def _hinge_rotation(e):
    hinges = list(e.hinges)
    hinges[0] = R(hinges[0], rotation=hinges[0].rotation + 1e-6)
    return R(e, hinges=tuple(hinges)), f"{hinges[0].name}: reported rotation off the DOFs"


def _stop_moment_off_its_stop(e):
    a = next(i for i, h in enumerate(e.hinges)
             if h.state == "free" and h.rotation_range is not None)
    hinges = list(e.hinges)
    hinges[a] = R(hinges[a], stop_moment=-2.0)
    return R(e, hinges=tuple(hinges)), f"{hinges[a].name}: stop moment -2 N m off the upper stop"


def _stop_moment_pulling(e):
    """The stop's moment turned round: it would pull the arm into its stop."""
    a = next(i for i, h in enumerate(e.hinges) if h.state != "free")
    hinges = list(e.hinges)
    upper = hinges[a].state == "upper stop"
    hinges[a] = R(hinges[a], stop_moment=2.0 if upper else -2.0)
    words = f"{hinges[a].name}: stop moment {2 if upper else -2} N m off the " \
        f"{'lower' if upper else 'upper'} stop"
    return R(e, hinges=tuple(hinges)), words


def _force_without_contact(e):
    i = _wheel(e, loaded=False)
    wheels = list(e.wheels)
    wheels[i] = R(wheels[i], ground_force=(0.0, 5.0), contact_point=None)
    return R(e, wheels=tuple(wheels)), f"{wheels[i].name} carries 5 N with no contact"


def _terrain_pulls(e):
    i = _wheel(e, loaded=True)
    wheels = list(e.wheels)
    gx, gz = wheels[i].ground_force
    wheels[i] = R(wheels[i], ground_force=(-gx, -gz))
    return R(e, wheels=tuple(wheels)), f"{wheels[i].name}: the terrain pulls the wheel"


def _force_off_contact(e):
    i = _wheel(e, loaded=True)
    wheels = list(e.wheels)
    cx, cz = wheels[i].contact_point
    wheels[i] = R(wheels[i], contact_point=(cx, cz - 1e-3))
    return (R(e, wheels=tuple(wheels)),
            f"{wheels[i].name} carries a force 0.001 m away from its contact point")


def _edge_pulls(e):
    edges = list(e.edges)
    fx, fz = edges[0].force
    edges[0] = R(edges[0], force=(-fx, -fz))
    return R(e, edges=tuple(edges)), "edge E0: the terrain pulls the track"


def _edge_not_wrapped(e):
    extra = R(e.edges[0], point=(e.edges[0].point[0] + 0.5, e.edges[0].point[1]))
    return R(e, edges=(*e.edges, extra)), f"edge E{len(e.edges)} is not a wrap point"


def _robot_lowered(e):
    wheels = tuple(R(w, center=(w.center[0], w.center[1] - 2e-3)) for w in e.wheels)
    return R(e, wheels=wheels), "is loaded but -0.002 m off the terrain"


def _track_length(e):
    return R(e, track=R(e.track, length=e.track.length + 1e-6)), \
        "reported track length differs from its spans"


CHANGES = [_negative_tension, _off_tangent, _broken_at_edge, _not_chained, _spring_law,
           _spring_length, _hinge_rotation, _stop_moment_off_its_stop, _stop_moment_pulling,
           _force_without_contact,
           _terrain_pulls, _force_off_contact, _edge_pulls, _edge_not_wrapped, _robot_lowered,
           _track_length]


@pytest.mark.parametrize("change", CHANGES, ids=[c.__name__.strip("_") for c in CHANGES])
def test_each_check_fails_on_what_it_checks(eq, change):
    bad, words = change(eq)
    au = audit(ROBOT, STAIRS, bad)
    assert not au.success
    assert any(words in f for f in au.failures), au.failures
    assert au.message != "ok"


def test_the_failures_keep_the_audits_order(eq):
    """Several changes at once are reported in the audit's order: hinges, tensions, ground
    forces, springs, free wheels, edges, bodies, spans, track length, penetration, wheels."""
    bad = eq
    for change in (_robot_lowered, _spring_law, _negative_tension, _hinge_rotation):
        bad, _ = change(bad)
    fails = audit(ROBOT, STAIRS, bad).failures
    first = [next(k for k, f in enumerate(fails) if words in f) for words in (
        "reported rotation off", "negative tension", "eq. 10 gives", "penetration",
        "off the terrain")]
    assert first == sorted(first), fails
    assert np.isfinite(audit(ROBOT, STAIRS, bad).max_relative_residual)


NAN_FIELDS = ("wheel_center", "span_start", "span_end", "span_tension", "spring_force",
              "wheel_ground", "wheel_normal", "edge_force",
              "edge_point", "spring_length", "hinge_rotation", "hinge_stop_moment",
              "body_cog", "tension_up", "tension_down", "track_length")


@pytest.mark.parametrize("field", NAN_FIELDS)
def test_a_reported_value_that_is_not_a_number_fails(eq, field):
    """A NaN passes every comparison with a tolerance: the audit looks for it on its own.
    (Until 25 Dec, session 30, a NaN tension, spring force, ground force or centre of gravity
    passed the audit: it reached the residuals, which no check then flagged; until session 31
    a NaN wheel centre or span end raised ``InputError("points")`` from the terrain's distance
    query instead of failing the audit.)"""
    from xxbot.statics.audit import audit_reported

    rep = eq.reported
    value = np.array(getattr(rep, field), dtype=float)
    for at in sorted({0, value.size - 1}):
        bad = value.copy()
        bad.flat[at] = np.nan
        au = audit_reported(ROBOT, STAIRS, eq.q, eq.pivots,
                            R(rep, **{field: float(bad) if value.ndim == 0 else bad}))
        assert not au.success
        assert any("not finite" in f for f in au.failures), au.failures
