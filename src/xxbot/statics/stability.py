"""Static stability of a station: stability margin and tipping angle margin.

The robot can only tip about its outermost loaded supports (a wheel's contact point or a step
edge carrying the track). With ``x_r``/``x_f`` the rearmost/foremost loaded support points and
``G`` the centre of gravity:

* margin backward ``= X_G - x_r`` (tipping over the rear support, the danger when climbing),
  margin forward ``= x_f - X_G`` (the danger when descending); the reported margin is the smaller
  of the two, negative when the robot would tip;
* tipping angle backward ``= atan2(X_G - x_r, Z_G - z_r)``: the pitch rotation about the rear
  support that brings G vertically over it (likewise forward); positive while stable.

Where nothing is loaded (a failed station), the lowest points of the ground wheels stand in for
the supports, so that the numbers stay finite.
"""

from __future__ import annotations

import math

from xxbot.statics.result import Equilibrium, Stability

#: Smallest force [N] for a support to count as loaded.
LOADED_N = 1e-6


def stability(eq: Equilibrium) -> Stability:
    """Stability margin and tipping angle margin of a station (see the module docstring)."""
    pts = [w.contact_point for w in eq.wheels
           if w.contact_point is not None and w.normal_force > LOADED_N]
    pts += [e.point for e in eq.edges if e.normal_force > LOADED_N]
    gx, gz = eq.cog
    if not pts:
        # nothing loaded (no equilibrium): the lowest points of the ground wheels stand in
        pts = [(w.center[0], w.center[1] - w.radius) for w in eq.wheels[2:]]
    # the first of equals, as numpy's argmin and argmax
    r = min(pts, key=lambda p: p[0])
    f = max(pts, key=lambda p: p[0])
    rx, rz, fx, fz = float(r[0]), float(r[1]), float(f[0]), float(f[1])
    mb = float(gx - rx)
    mf = float(fx - gx)
    ab = math.atan2(gx - rx, gz - rz)
    af = math.atan2(fx - gx, gz - fz)
    direction = "backward" if mb <= mf else "forward"
    return Stability(
        margin=min(mb, mf), margin_backward=mb, margin_forward=mf,
        tipping_angle_margin=min(ab, af), tipping_angle_backward=ab, tipping_angle_forward=af,
        rear_support=(rx, rz), front_support=(fx, fz), tipping_direction=direction,
    )
