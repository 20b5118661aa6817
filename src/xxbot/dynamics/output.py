"""Files of a dynamic run: ``timeseries.csv``, ``simulate.json`` and the side-by-side tables of
the four snapshots against the paper (Tables 5-8) and the quasi-static solution at the same
station (``x_A`` of the snapshot)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.dynamics.simulate import EVENTS, SimulationResult
from xxbot.files import atomic_write_text

#: Quantities of Tables 5-8 and their snapshot keys.
TABLE_ROWS: tuple[tuple[str, str], ...] = (
    ("F_el1", "F_el1_N"), ("F_el2", "F_el2_N"), ("F_el3", "F_el3_N"), ("F_el4", "F_el4_N"),
    ("N3", "N3_N"), ("N4", "N4_N"), ("N5", "N5_N"), ("N6", "N6_N"), ("N7", "N7_N"),
    ("N8", "N8_N"), ("N_C1", "N_C1_N"), ("N_C2", "N_C2_N"), ("N_C3", "N_C3_N"),
    ("T_up", "T_up_N"), ("T_down", "T_down_N"),
)


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_timeseries(result: SimulationResult, path: str | Path) -> Path:
    """``timeseries.csv``: one row per output sample, the columns of
    :attr:`SimulationResult.columns` (SI units in the names)."""
    cols = result.columns
    names = list(cols)
    n = len(cols[names[0]]) if names else 0
    lines = [",".join(names)]
    data = np.column_stack([cols[c] for c in names]) if n else np.zeros((0, len(names)))
    for row in data:
        lines.append(",".join(f"{v:.6g}" for v in row))
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")


def write_summary(result: SimulationResult, path: str | Path,
                  extra: Mapping[str, Any] | None = None) -> Path:
    """``simulate.json`` (``shared/contracts/simulate.schema.json``)."""
    d = result.to_dict()
    if extra:
        d.update(extra)
    return atomic_write_text(Path(path), json.dumps(_clean(d), indent=1) + "\n")


def statics_at_snapshots(result: SimulationResult, offsets: Sequence[float] = (0.0,), *,
                         by_configuration: bool = False) -> dict[str, dict[str, float | None]]:
    """The quasi-static solution at each snapshot's station (``x_A`` of the snapshot), in the
    quantities of Tables 5-8: ``{event: {quantity: value}}`` (``station_quantities``), plus
    ``_success`` (an ``ok`` equilibrium, or a verified one with a spring on its bump stop:
    comparable), ``_verified`` (the audit passed), ``_message``, ``_pitch_deg``, the spring lengths
    ``_L1_m..`` and stop reactions ``_stop_force1_N..`` (0 off the stops), the vertical terrain
    force on the ground wheels ``_N_wheels_N``, at every step edge ``_N_edges_N`` (the top
    nosing too) and in all ``_Fz_N``.

    Each station is solved from the statics' own start (the design pose lowered onto the
    terrain, then its energy minimum): started from the dynamic pose (a thicker chain with
    grousers) Newton lands on other equilibria (measured at the first step: the track slack,
    W3 on the tread).

    Parameters
    ----------
    result
        The dynamic run.
    offsets
        Stations tried in turn, relative to the snapshot's ``x_A`` [m]: the first that verifies
        is used (but see ``by_configuration``; ``_x_m`` says which; the statics can fail at
        isolated stations: with the statics of 3782db7, x_A = 0.532 m on the paper's
        staircase, where 0.527 and 0.537 m verified). Default: the snapshot's station only.
    by_configuration
        At the step configurations, centre the stations on ``x_A`` at the event instant
        (``x_event_m``, not the window's mean) and use the verified station whose front wheel
        W3 is nearest the middle of the tread (the configuration's own definition, applied to
        the statics): at the second step of the paper's staircase the dynamic robot surges
        50-60 mm forward as W3 passes the tread middle, and a window's mean ``x_A`` straddles
        the surge; the statics changes branch there within 10 mm (measured with the statics
        of 3782db7: pitch 27.4 deg at x_A = 1.04 m, 23.6 deg at 1.05 m). The window's stations
        are solved in order of ``x_A``, the rearmost from the statics' own start and each other
        from the verified one before it (a short quasi-static climb into the configuration):
        cold solves at single stations land on either of two equilibria at some of them.
    """
    from xxbot.description.terrain import tread_middles
    from xxbot.statics.equilibrium import solve_station
    from xxbot.statics.output import station_quantities

    robot, terrain = result.info.robot, result.info.terrain
    mids = tread_middles(terrain.polyline)
    out: dict[str, dict[str, Any]] = {}
    for ev in EVENTS:
        snap = result.snapshots.get(ev)
        if snap is None:
            continue
        k = EVENTS.index(ev) - 1
        x_mid = mids[k] if by_configuration and 0 <= k < len(mids) else None
        x0 = float(snap["x_m"] if x_mid is None else snap.get("x_event_m", snap["x_m"]))
        best = None
        # at a configuration the window's stations are solved from its rear end forwards, each
        # from the one before (the way the robot arrived): a cold solve at each lands on either
        # of two equilibria at some stations (measured at the third step of the paper's
        # staircase: at x_A = 1.2904 m spring 4 compressed to 0.096 m, 5 mm either side and
        # warm-started on its stop at 0.110 m)
        chained = x_mid is not None
        warm = None
        for dx in (sorted(offsets) if chained else offsets):
            x = x0 + float(dx)
            eq = solve_station(robot, terrain, x, warm)
            if chained and eq.audit.success:
                warm = eq.extras.get("warm")
            if not (eq.success or (eq.audit.success and eq.outcome == "spring_bottomed_out")):
                best = best or (math.inf, x, eq)
                continue
            if x_mid is None:
                best = (0.0, x, eq)
                break
            w3 = next(w for w in eq.to_dict()["wheels"] if w["name"] == "W3")
            miss = abs(float(w3["center_m"][0]) - x_mid)
            if best is None or miss < best[0]:
                best = (miss, x, eq)
        _, x, eq = best
        st = eq.to_dict()
        vals: dict[str, Any] = dict(station_quantities(st, terrain.polyline,
                                                       terrain.nosing_radius))
        # the equilibrium itself verified (a spring on its bump stop is a design verdict, not
        # a wrong equilibrium: its forces are still comparable)
        vals["_success"] = bool(eq.success or (eq.audit.success and eq.outcome
                                               == "spring_bottomed_out"))
        vals["_verified"] = bool(eq.audit.success)
        vals["_message"] = str(eq.message)
        vals["_pitch_deg"] = math.degrees(float(eq.q[2]))
        vals["_x_m"] = x
        springs = {sp["name"]: sp for sp in st["springs"]}
        for i in range(1, 5):
            sp = springs[f"S{i}"]
            vals[f"_L{i}_m"] = float(sp["length_m"])
            vals[f"_stop_force{i}_N"] = float(sp.get("stop_force_N") or 0.0)
        wheels = sum(float(w["ground_force_N"][1]) for w in st["wheels"]
                     if w["name"] in [f"W{i}" for i in range(3, 9)])
        edges = sum(float(e["force_N"][1]) for e in st.get("edges", []))
        vals["_N_wheels_N"] = wheels
        vals["_N_edges_N"] = edges
        vals["_Fz_N"] = wheels + edges
        out[ev] = vals
    return out


def comparison_table(result: SimulationResult, paper: Mapping[str, Mapping[str, Any]] | None,
                     statics: Mapping[str, Mapping[str, Any]] | None) -> str:
    """Fixed-width text: per configuration ``dyn`` (ours, MuJoCo), ``paper`` (Adams) and
    ``stat`` (our quasi-static solution at the same x_A) [N]."""
    w = 7
    head = f"{'[N]':<8}" + "".join(f"{e.replace('_', ' '):^{3 * w}}" for e in EVENTS)
    sub = f"{'':<8}" + "".join(f"{'dyn':>{w}}{'paper':>{w}}{'stat':>{w}}" for _ in EVENTS)
    lines = [head, sub]

    def cell(v: Any) -> str:
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return f"{'-':>{w}}"
        return f"{v:>{w}.0f}"

    rows = list(TABLE_ROWS) + [("pitch_deg", "pitch_deg")]
    for q, key in rows:
        line = f"{q:<8}"
        for e in EVENTS:
            snap = result.snapshots.get(e)
            dyn = snap.get(key) if snap else None
            pap = (paper or {}).get(q, {}).get(e) if q != "pitch_deg" else None
            st = (statics or {}).get(e, {})
            stv = st.get("_pitch_deg") if q == "pitch_deg" else st.get(q)
            if st.get("_success") is False:
                stv = None  # not a verified equilibrium: no number to compare with
            line += cell(dyn) + cell(pap) + cell(stv)
        lines.append(line)
    lines.append("t [s]   " + "".join(
        f"{(f'{result.events[e]:.2f}' if result.events.get(e) is not None else 'n/a'):^{3 * w}}"
        for e in EVENTS))
    lines.append("dyn: MuJoCo (mean over the snapshot window); paper: Adams, Tables 5-8; stat: "
                 "quasi-static solve_station at the snapshot's x_A")
    for e in EVENTS:
        st = (statics or {}).get(e)
        if st is None:
            continue
        if st.get("_success") is False:
            # a verified equilibrium the robot would not stay in (it tips) is not compared
            why = "verified, but not ok" if st.get("_verified") else "not verified"
            lines.append(f"stat {e}: {why} ({st.get('_message', '')})")
        else:
            x_snap = (result.snapshots.get(e) or {}).get("x_m")
            x_stat = st.get("_x_m")
            if x_snap is not None and x_stat is not None and abs(x_stat - x_snap) > 1e-9:
                lines.append(f"stat {e}: at x_A = {x_stat:.3f} m, the nearest station that "
                             f"verifies (snapshot x_A = {x_snap:.3f} m)")
    return "\n".join(lines)
