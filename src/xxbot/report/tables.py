"""The end-of-climb summary (``xxbot climb``): the verdict and the extremes of a climb, read from
a ``climb.json`` dictionary.

Verdict: the robot **climbs** (or descends) the staircase when every station is ``ok``
(``success``: a verified equilibrium with every body clear of the terrain and no spring on its
bump stop), with a positive static stability margin, and needs no more friction than ``mu_s``
(the static friction coefficient, 0.9 in the paper's Table 4). That is the statics' own
verdict, :func:`xxbot.statics.result.passes_verdict`, applied here to the stations of the
``climb.json`` (so the report, ``ClimbResult.summary.climbed`` and the envelope's ``climbs``
agree for the same ``mu_s``). Otherwise the summary names the stations that fail and why.
The line ``Stations: N/M ok (K verified equilibria)`` counts both: a verified equilibrium (its
audit passed) in which the robot would tip or a spring sits on its bump stop is not ``ok``.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from xxbot.statics.output import climb_columns
from xxbot.statics.result import BETWEEN_BRANCHES, first_extreme, passes_verdict


def _ranges(s: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of stations where ``mask`` holds, as (s_first, s_last) [m]."""
    out: list[tuple[float, float]] = []
    start = None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if not m and start is not None:
            out.append((float(s[start]), float(s[i - 1])))
            start = None
    if start is not None:
        out.append((float(s[start]), float(s[len(mask) - 1])))
    return out


def format_ranges(ranges: Sequence[tuple[float, float]], limit: int = 6) -> str:
    """``"0.350-0.420 m, 1.105 m"`` (at most ``limit`` runs, then a count of the rest)."""
    parts = [f"{a:.3f}" if a == b else f"{a:.3f}-{b:.3f}" for a, b in ranges[:limit]]
    if len(ranges) > limit:
        parts.append(f"... {len(ranges) - limit} more")
    return (", ".join(parts) + " m") if parts else "none"


@dataclass
class ClimbSummary:
    """What a person wants to know at the end of a climb.

    Attributes
    ----------
    direction
        ``"ascend"`` or ``"descend"``.
    travel
        ``"front_first"`` or ``"rear_first"`` (``climb.json``'s ``travel``).
    n_stations, n_ok, n_verified
        Stations swept; stations that are ``ok`` (``success``: a verified equilibrium with
        every body clear of the terrain, no spring on its bump stop and a positive stability
        margin); verified equilibria (the independent audit passed, ``audit.success``,
        whatever the outcome: a station that would tip or has a spring on its bump stop is a
        verified equilibrium that is not ``ok``).
    climbed
        The verdict (module docstring).
    failures
        ``{outcome: [(s_first, s_last), ...]}`` of the stations that are not ``ok`` (the
        station's ``outcome``, or its message where the station has none).
    failure_examples
        ``{outcome: message of its first station}``.
    worst_margin_m, worst_margin_s
        Smallest stability margin over the ``ok`` stations and where (the peaks below are
        taken over the ``ok`` stations too).
    peak_spring_N, peak_spring_name, peak_spring_s
        Largest spring force and where.
    peak_torque_Nm, peak_torque_s
        Largest drive torque magnitude and where.
    friction_peak, friction_peak_s
        Largest friction required and where.
    slip_ranges
        Runs of stations needing friction above ``mu_s``.
    tip_ranges
        Runs of ``ok`` stations with a non-positive margin.
    snap_throughs
        ``[(s, jump dict), ...]``.
    n_between
        Stations in a gap between two branches of equilibria, which the robot moves across
        (outcome :data:`~xxbot.statics.result.BETWEEN_BRANCHES`: not verified equilibria, but
        no failure of the verdict).
    """

    direction: str
    n_stations: int
    n_ok: int
    n_verified: int
    climbed: bool
    mu_s: float
    failures: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    failure_examples: dict[str, str] = field(default_factory=dict)
    worst_margin_m: float = math.nan
    worst_margin_s: float = math.nan
    peak_spring_N: float = math.nan
    peak_spring_name: str = ""
    peak_spring_s: float = math.nan
    peak_torque_Nm: float = math.nan
    peak_torque_s: float = math.nan
    friction_peak: float = math.nan
    friction_peak_s: float = math.nan
    slip_ranges: list[tuple[float, float]] = field(default_factory=list)
    tip_ranges: list[tuple[float, float]] = field(default_factory=list)
    snap_throughs: list[tuple[float, dict[str, Any]]] = field(default_factory=list)
    travel: str = "front_first"
    n_between: int = 0

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (NaN as ``None``)."""
        out: dict[str, Any] = {}
        for k, v in self.__dict__.items():
            out[k] = None if isinstance(v, float) and not math.isfinite(v) else v
        return out

    def to_text(self) -> str:
        """The summary as printed at the end of ``xxbot climb``."""
        what = "ascent" if self.direction == "ascend" else "descent"
        verb = "CLIMBED" if self.direction == "ascend" else "DESCENDED"
        if self.travel == "rear_first":
            verb += " (rear first)"
        lines = []
        if self.climbed:
            but = (f", but {self.n_between} in a gap between two branches of equilibria, "
                   "which the robot moves across" if self.n_between else "")
            lines.append(f"Verdict: {verb} - every station of the {what} is a verified "
                         f"equilibrium with a positive stability margin and friction "
                         f"<= {self.mu_s:g}{but}.")
        else:
            why = []
            if self.n_ok < self.n_stations:
                why.append(f"{self.n_stations - self.n_ok} station(s) not ok")
            if self.tip_ranges:
                why.append("non-positive stability margin")
            if self.slip_ranges:
                why.append(f"friction needed above mu_s = {self.mu_s:g}")
            lines.append(f"Verdict: NOT {verb} ({'; '.join(why) or 'no verified station'}).")
        lines.append(f"Stations: {self.n_ok}/{self.n_stations} ok "
                     f"({self.n_verified} verified equilibria).")
        for outcome, rng in self.failures.items():
            example = self.failure_examples.get(outcome, "")
            lines.append(f"  {outcome} at s = {format_ranges(rng)}"
                         + (f" (first: {example})" if example and example != outcome else ""))
        if math.isfinite(self.worst_margin_m):
            lines.append(f"Worst stability margin: {self.worst_margin_m * 1e3:.1f} mm at "
                         f"s = {self.worst_margin_s:.3f} m")
        if self.tip_ranges:
            lines.append(f"  would tip at s = {format_ranges(self.tip_ranges)}")
        if math.isfinite(self.peak_spring_N):
            lines.append(f"Peak spring force: {self.peak_spring_N:.0f} N in "
                         f"{self.peak_spring_name} at s = {self.peak_spring_s:.3f} m")
        if math.isfinite(self.peak_torque_Nm):
            lines.append(f"Peak drive torque: {self.peak_torque_Nm:.1f} N m at "
                         f"s = {self.peak_torque_s:.3f} m")
        if math.isfinite(self.friction_peak):
            lines.append(f"Peak friction required: {self.friction_peak:.3f} at "
                         f"s = {self.friction_peak_s:.3f} m (mu_s = {self.mu_s:g})")
        lines.append(f"Stations needing friction > mu_s: "
                     f"{format_ranges(self.slip_ranges)}")
        if self.snap_throughs:
            lines.append(f"Snap-throughs: {len(self.snap_throughs)}")
            for s, jump in self.snap_throughs:
                lines.append(f"  at s = {s:.3f} m: {_jump_text(jump)}")
        else:
            lines.append("Snap-throughs: none")
        return "\n".join(lines)


def _jump_text(jump: Mapping[str, Any]) -> str:
    """One line for a ``jump`` record: pitch change, energy released, where."""
    parts = []
    if isinstance(jump.get("pitch_change_rad"), (int, float)):
        parts.append(f"pitch change {math.degrees(jump['pitch_change_rad']):+.1f} deg")
    if isinstance(jump.get("energy_released_J"), (int, float)):
        parts.append(f"energy released {jump['energy_released_J']:.1f} J")
    if jump.get("where"):
        parts.append(str(jump["where"]))
    if not parts:
        parts = [f"{k} {_num(v)}" for k, v in jump.items() if not isinstance(v, (dict, list))]
    return "; ".join(parts)


def _num(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def climb_summary(data: Mapping[str, Any], mu_s: float = 0.9) -> ClimbSummary:
    """Summarise a ``climb.json`` dictionary (verdict in the module docstring).

    Parameters
    ----------
    data
        ``climb.json`` dictionary.
    mu_s
        Static friction coefficient the friction required is compared with (Table 4: 0.9).
    """
    cols = climb_columns(data)
    direction = str(data.get("direction", "ascend"))
    travel = str(data.get("travel", "front_first"))
    n = len(data["stations"])
    if n == 0:
        return ClimbSummary(direction=direction, n_stations=0, n_ok=0, n_verified=0,
                            climbed=False, mu_s=mu_s, travel=travel)
    s = cols["s_m"]
    ok = cols["success"]
    msgs = cols["message"]
    kinds = np.array([str(st.get("outcome") or st.get("message", "failed"))
                      for st in data["stations"]], dtype=object)
    failures: dict[str, list[tuple[float, float]]] = {}
    examples: dict[str, str] = {}
    for kind, _count in Counter(kinds[~ok]).most_common():
        sel = (~ok) & (kinds == kind)
        failures[str(kind)] = _ranges(s, sel)
        examples[str(kind)] = str(msgs[np.nonzero(sel)[0][0]])
    # an ok station (success) is a verified equilibrium; any other is verified where its audit
    # passed (a station without an audit record counts as unverified)
    verified = [bool(st.get("success")) or bool((st.get("audit") or {}).get("success"))
                for st in data["stations"]]
    out = ClimbSummary(direction=direction, n_stations=n, n_ok=int(ok.sum()),
                       n_verified=int(sum(verified)), climbed=False, mu_s=mu_s,
                       failures=failures, failure_examples=examples, travel=travel)
    if ok.any():
        idx = np.nonzero(ok)[0]
        m = cols["stability_margin_m"]
        # each extreme at the first station that reaches it (ties to round-off: the copies
        # of a state one step of a regular flight apart), as the sweep's own summary
        i = idx[first_extreme(m[idx], largest=False)]
        out.worst_margin_m, out.worst_margin_s = float(m[i]), float(s[i])
        best = (-math.inf, "", math.nan)
        for name in ("S1", "S2", "S3", "S4"):
            f = cols[f"{name}_force_N"]
            j = idx[first_extreme(f[idx], largest=True)]
            if f[j] > best[0]:
                best = (float(f[j]), name, float(s[j]))
        out.peak_spring_N, out.peak_spring_name, out.peak_spring_s = best
        c = np.abs(cols["drive_torque_Nm"])
        j = idx[first_extreme(c[idx], largest=True)]
        out.peak_torque_Nm, out.peak_torque_s = float(cols["drive_torque_Nm"][j]), float(s[j])
        fr = cols["friction_required"]
        j = idx[first_extreme(fr[idx], largest=True)]
        out.friction_peak, out.friction_peak_s = float(fr[j]), float(s[j])
        out.slip_ranges = _ranges(s, ok & (fr > mu_s))
        out.tip_ranges = _ranges(s, ok & (m <= 0))
    out.snap_throughs = [(float(st["s_m"]), dict(st["jump"])) for st in data["stations"]
                         if st.get("jump")]
    between = kinds == BETWEEN_BRANCHES
    out.n_between = int(between.sum())
    out.climbed = bool(passes_verdict(ok, cols["stability_margin_m"], cols["friction_required"],
                                      mu_s, between).all())
    return out
