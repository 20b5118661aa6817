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

from xxbot.statics.result import Equilibrium, ReportedArrays, Stability, reported_arrays

#: Smallest force [N] for a support to count as loaded.
LOADED_N = 1e-6


def stability(eq: Equilibrium) -> Stability:
    """Stability margin and tipping angle margin of a station (see the module docstring)."""
    return stability_of(eq.reported if eq.reported is not None else reported_arrays(eq), eq.cog)


def stability_of(reported: ReportedArrays, cog) -> Stability:
    """:func:`stability` from a station's :class:`~xxbot.statics.result.ReportedArrays` and its
    centre of gravity ``cog``."""
    normal = reported.wheel_normal.tolist()
    pts = [p for p, has, n in zip(reported.wheel_contact.tolist(),
                                  reported.wheel_has_contact.tolist(), normal, strict=True)
           if has and n > LOADED_N]
    edge_normal = reported.edge_normal.tolist()
    if edge_normal:
        pts += [p for p, n in zip(reported.edge_point.tolist(), edge_normal, strict=True)
                if n > LOADED_N]
    gx, gz = cog
    if not pts:
        # nothing loaded (no equilibrium): the lowest points of the ground wheels stand in
        center, radius = reported.wheel_center.tolist(), reported.wheel_radius.tolist()
        pts = [(c[0], c[1] - r) for c, r in zip(center[2:], radius[2:], strict=True)]
    # the first of equals, as numpy's argmin and argmax (and Python's min and max by X: the
    # first point, then each one below (above) the one kept)
    r = f = pts[0]
    for p in pts:
        if p[0] < r[0]:
            r = p
        if p[0] > f[0]:
            f = p
    rx, rz, fx, fz = float(r[0]), float(r[1]), float(f[0]), float(f[1])
    mb = float(gx - rx)
    mf = float(fx - gx)
    ab = math.atan2(gx - rx, gz - rz)
    af = math.atan2(fx - gx, gz - fz)
    direction = "backward" if mb <= mf else "forward"
    return Stability.of(
        margin=min(mb, mf), margin_backward=mb, margin_forward=mf,
        tipping_angle_margin=min(ab, af), tipping_angle_backward=ab, tipping_angle_forward=af,
        rear_support=(rx, rz), front_support=(fx, fz), tipping_direction=direction,
    )
