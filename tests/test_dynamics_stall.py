"""The stall detector (:func:`xxbot.dynamics.simulate.stall_check`) on synthetic series: a robot
that advances while rocking on a landing is not stalled, one that rocks in place is; the
sprocket-centre endpoint rule it replaced reads the first as stalled."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from xxbot.dynamics.simulate import STALL_FRACTION, STALL_WINDOW, stall_check

DT = 0.02
#: Track speed of the default drive (15 deg/s on a 97.8 mm pitch radius) [m/s].
V = math.radians(15.0) * 0.0978


def _series(advance: float, rock_a: float, rock_cog: float, period: float = 1.3,
            duration: float = 20.0):
    """t, centre of gravity (X, Z), sprocket-centre X and imposed travel: the robot advances
    at ``advance * V`` and rocks (pitching about its front bogie) with amplitudes ``rock_a``
    at A and ``rock_cog`` at the centre of gravity."""
    t = np.arange(0.0, duration, DT)
    w = 2 * math.pi / period
    x = advance * V * t
    cog = np.stack([x + rock_cog * np.sin(w * t), 0.5 + 0.2 * rock_cog * np.cos(w * t)], 1)
    a_x = x - rock_a * np.sin(w * t)
    return t, cog, a_x, V * t


def _scan(t, cog, travel):
    """stall_check at every window end (as the simulation calls it)."""
    out = []
    for n in range(len(t)):
        sc = stall_check(t[: n + 1], cog[: n + 1], travel[: n + 1])
        if sc is not None:
            out.append(sc)
    return out


def _endpoint_rule(t, a_x, travel):
    """The former rule: A's displacement between the ends of a 6 s window."""
    n = int(round(6.0 / DT))
    return [(a_x[i] - a_x[i - n]) < STALL_FRACTION * (travel[i] - travel[i - n])
            for i in range(n, len(t))]


def test_advancing_while_rocking_is_not_a_stall():
    """Half the track speed (the slip of a landing) with A rocking +-60 mm at 1.3 s and the
    centre of gravity +-15 mm: never stalled; the endpoint rule on A says stalled."""
    t, cog, a_x, travel = _series(0.5, 0.06, 0.015)
    checks = _scan(t, cog, travel)
    assert checks and not any(c.stalled for c in checks)
    # the window means: advance ~ 0.5 * imposed
    assert all(0.3 < c.moved / c.imposed < 0.7 for c in checks)
    assert any(_endpoint_rule(t, a_x, travel))


@pytest.mark.parametrize("advance", [0.0, 0.05])
def test_rocking_in_place_is_a_stall(advance):
    t, cog, _, travel = _series(advance, 0.06, 0.015)
    checks = _scan(t, cog, travel)
    assert checks and all(c.stalled for c in checks)


def test_rolling_back_is_a_stall():
    t, cog, _, travel = _series(-0.3, 0.0, 0.0)
    sc = stall_check(t, cog, travel)
    assert sc is not None and sc.stalled and sc.moved < 0
    # the same motion driving in reverse is progress
    assert not stall_check(t, cog, travel, direction=-1.0).stalled


def test_no_verdict_before_a_full_window_and_motor_blocked():
    t, cog, _, travel = _series(0.0, 0.0, 0.0, duration=STALL_WINDOW - 0.5)
    assert stall_check(t, cog, travel) is None
    t, cog, _, _ = _series(0.0, 0.0, 0.0)
    sc = stall_check(t, cog, np.zeros_like(t))  # the sprocket does not turn, nothing moves
    assert sc is not None and sc.stalled and sc.imposed == 0.0


@settings(max_examples=30, deadline=None)
@given(advance=st.floats(0.35, 1.0), rock=st.floats(0.0, 0.015),
       period=st.floats(0.5, 3.0), phase_end=st.floats(STALL_WINDOW + 0.5, 19.9))
def test_any_steady_advance_is_not_a_stall(advance, rock, period, phase_end):
    """A centre of gravity rocking up to +-15 mm at any period from 0.5 to 3 s while it
    advances at 35 % of the track speed or more is never stalled. Bound: the two means
    (``STALL_WINDOW - 1`` s apart) keep at most 2 x 0.83 x 15 = 25 mm of the rocking; 35 % of
    the track travel between them is far more than 25 mm plus the 10 % threshold."""
    t, cog, _, travel = _series(advance, 0.0, rock, period=period)
    n = int(phase_end / DT)
    sc = stall_check(t[:n], cog[:n], travel[:n])
    assert sc is not None and not sc.stalled
