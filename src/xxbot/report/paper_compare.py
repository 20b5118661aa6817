"""The four configurations of the paper's Tables 5-8 (Figure 6), found in a climb, and the side by
side comparison of our quasi-static forces with the paper's MSC Adams values.

Events (docs/climb.md, "The four configurations"). They are computed from a station's state
only, so any climb (any staircase, any sweep step) gives them:

* **flat ground** (Figure 6a, Table 5): the *last* station before the robot first touches the
  staircase, i.e. the last station of the leading run of stations at which every loaded contact
  (wheel contact points and step edges) lies on the starting floor.
* **k-th step**, k = 1, 2, 3 (Figures 6b-d, Tables 6-8): the station at which the centre of the
  front ground wheel W3 is nearest, in X, to the middle of the k-th tread (the k-th horizontal
  run of the terrain after the starting floor, in the direction of travel; the top landing
  counts as a tread, its "middle" taken half a run from its nosing). In words: the front wheel
  has climbed the k-th riser and stands over the k-th tread.

Only verified stations (``success``) are candidates (see :func:`find_events`).

The paper's step-edge reactions N_C1, N_C2, N_C3 are read as the reactions of the nosings of
steps 1, 2, 3 (numbered from the floor), and its N_i and N_Ci are *vertical* forces; we report
the vertical components of our contact forces (which are normal to the track, or to the terrain
under a wheel). ``T_up`` / ``T_down`` are the belt tensions upstream / downstream of the
sprocket (the schema's ``tension_up_N`` / ``tension_down_N``).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.description.terrain import tread_middle, treads
from xxbot.errors import InputError
from xxbot.files import atomic_write_text
from xxbot.statics.output import nosing_radius, station_quantities

#: The configurations of Tables 5-8, in order, with their column names in paper_tables.csv.
EVENTS: tuple[str, ...] = ("flat_ground", "first_step", "second_step", "third_step")
EVENT_LABELS: Mapping[str, str] = {
    "flat_ground": "flat ground",
    "first_step": "first step",
    "second_step": "second step",
    "third_step": "third step",
}
#: Quantities of Tables 5-8, in the paper's order.
QUANTITIES: tuple[str, ...] = (
    "F_el1", "F_el2", "F_el3", "F_el4",
    "N3", "N4", "N5", "N6", "N7", "N8",
    "N_C1", "N_C2", "N_C3",
    "T_up", "T_down",
)  # fmt: skip
#: Tolerance on "lies on the starting floor" [m].
FLOOR_TOL = 1e-3
#: A contact force below this is "not loaded" [N].
LOAD_TOL = 1e-6


# ---------------------------------------------------------------------------- events
def _w3_x(station: Mapping[str, Any]) -> float:
    for w in station["wheels"]:
        if w["name"] == "W3":
            return float(w["center_m"][0])
    raise InputError("stations.wheels", "no wheel W3 in the station")


def _on_floor(station: Mapping[str, Any], floor_z: float, x_first_riser: float,
              sign: float = 1.0) -> bool:
    for w in station["wheels"]:
        f = w["ground_force_N"]
        if math.hypot(f[0], f[1]) <= LOAD_TOL or w.get("contact_point_m") is None:
            continue
        x, z = w["contact_point_m"]
        if abs(z - floor_z) > FLOOR_TOL or sign * x > x_first_riser - FLOOR_TOL:
            return False
    return all(math.hypot(*e["force_N"]) <= LOAD_TOL for e in station.get("edges", []))


def find_events(data: Mapping[str, Any], verified_only: bool = True) -> dict[str, int | None]:
    """Station index of each configuration of Tables 5-8 (see the module docstring).

    Parameters
    ----------
    data
        A ``climb.json`` dictionary.
    verified_only
        Only verified stations (``success``) are candidates: the flat-ground configuration is
        the last verified station of the leading on-the-floor run; a k-th step configuration is
        the verified station whose W3 centre is nearest to the tread's middle, provided that W3
        centre is over that tread.

    Returns
    -------
    dict
        ``{"flat_ground": i, "first_step": j, ...}``; ``None`` where the climb has no such
        station (a staircase with fewer steps, a sweep that never gets there, or no verified
        station there).
    """
    stations = data["stations"]
    poly = np.asarray(data["terrain"]["polyline_m"], dtype=float)
    # rear first, X is the robot's forward, against the travel: the events are found with X
    # reflected (sign -1), so that "after the starting floor" is in the direction of travel
    sign = -1.0 if data.get("travel") == "rear_first" else 1.0
    if sign < 0:
        poly = poly[::-1] * np.array([-1.0, 1.0])
    out: dict[str, int | None] = dict.fromkeys(EVENTS)
    if not stations:
        return out
    ok = np.array([bool(st["success"]) or not verified_only for st in stations])
    floor_z = float(poly[0, 1])
    # First X where the terrain leaves the starting floor level.
    off = np.nonzero(np.abs(poly[:, 1] - floor_z) > FLOOR_TOL)[0]
    x_first_riser = float(poly[off[0] - 1, 0]) if len(off) else math.inf
    flat = None
    for i, st in enumerate(stations):
        if _on_floor(st, floor_z, x_first_riser, sign):
            if ok[i]:
                flat = i
        else:
            break
    out["flat_ground"] = flat
    tr = treads(poly)
    xs = sign * np.array([_w3_x(st) for st in stations])
    for k, name in enumerate(EVENTS[1:]):
        xm = tread_middle(tr, k)
        if xm is None:
            continue
        cand = np.nonzero(ok & (xs > tr[k][0]) & (xs < tr[k][1]))[0]
        if len(cand) == 0:
            continue
        out[name] = int(cand[np.argmin(np.abs(xs[cand] - xm))])
    return out


# ---------------------------------------------------------------------------- quantities
# ---------------------------------------------------------------------------- paper
def default_paper_tables_path(start: str | Path | None = None) -> Path | None:
    """``shared/reference/paper_tables.csv`` beside the repository (``../shared`` from the repo
    root, found by walking up from ``start`` or this file), or ``None``."""
    here = Path(start) if start is not None else Path(__file__).resolve()
    for parent in [here, *here.parents]:
        cand = parent / "shared" / "reference" / "paper_tables.csv"
        if cand.is_file():
            return cand
        cand = parent.parent / "shared" / "reference" / "paper_tables.csv"
        if cand.is_file():
            return cand
    return None


def load_paper_tables(path: str | Path) -> dict[str, dict[str, float | None]]:
    """Read ``paper_tables.csv`` (Tables 5-8): ``{quantity: {configuration: value or None}}``.

    Lines starting with ``#`` are comments; an empty cell is a quantity that does not exist in
    that configuration.
    """
    path = Path(path)
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines()
                 if ln.strip() and not ln.lstrip().startswith("#")]
    except OSError as exc:
        raise InputError(str(path), f"cannot read the paper tables: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(str(path), "cannot read the paper tables: not a UTF-8 text file") \
            from None
    reader = csv.DictReader(lines)
    missing = [c for c in ("quantity", *EVENTS) if c not in (reader.fieldnames or [])]
    if missing:
        raise InputError(str(path), f"missing columns {', '.join(missing)}")
    out: dict[str, dict[str, float | None]] = {}
    for row in reader:
        values: dict[str, float | None] = {}
        for e in EVENTS:
            cell = row[e]
            if cell in ("", None):
                values[e] = None
                continue
            try:
                values[e] = float(cell)
            except ValueError:
                raise InputError(str(path), f"{row['quantity']} in {e}: not a number: "
                                 f"{cell!r}") from None
        out[row["quantity"]] = values
    return out


@dataclass
class Comparison:
    """Tables 5-8 side by side with our values at the same configurations.

    Attributes
    ----------
    events
        Station index of each configuration (``None`` when absent).
    s
        Station coordinate of each configuration [m] (``None`` when absent).
    ours, paper
        ``{quantity: {configuration: value or None}}`` [N].
    """

    events: dict[str, int | None]
    s: dict[str, float | None]
    ours: dict[str, dict[str, float | None]]
    paper: dict[str, dict[str, float | None]] = field(default_factory=dict)

    def diff(self, quantity: str, event: str) -> float | None:
        """Ours minus the paper's [N]; ``None`` unless both exist (a missing edge counts as 0
        when the other side has it)."""
        a = self.ours.get(quantity, {}).get(event)
        b = self.paper.get(quantity, {}).get(event)
        if a is None and b is None:
            return None
        if self.events.get(event) is None or quantity not in self.paper:
            return None
        return (a or 0.0) - (b or 0.0)

    def rows(self) -> list[dict[str, Any]]:
        """One row a quantity: ``<event>_ours``, ``<event>_paper``, ``<event>_diff`` columns."""
        rows = []
        for qn in QUANTITIES:
            row: dict[str, Any] = {"quantity": qn}
            for e in EVENTS:
                row[f"{e}_ours"] = self.ours.get(qn, {}).get(e)
                row[f"{e}_paper"] = self.paper.get(qn, {}).get(e)
                row[f"{e}_diff"] = self.diff(qn, e)
            rows.append(row)
        return rows

    def to_csv(self) -> str:
        """CSV text (empty cell: the quantity does not exist there), values in N."""
        rows = self.rows()
        cols = list(rows[0])
        lines = [",".join(cols)]
        for r in rows:
            lines.append(",".join("" if r[c] is None else
                                  (f"{r[c]:.2f}" if isinstance(r[c], float) else str(r[c]))
                                  for c in cols))
        return "\n".join(lines) + "\n"

    def to_markdown(self) -> str:
        """Markdown table: per configuration ``ours``, ``paper``, ``ours - paper`` [N]."""
        head = ["quantity"]
        for e in EVENTS:
            lab = EVENT_LABELS[e]
            head += [f"{lab}: ours", "paper", "diff"]
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for r in self.rows():
            cells = [r["quantity"]]
            for e in EVENTS:
                cells += [_cell(r[f"{e}_ours"]), _cell(r[f"{e}_paper"]),
                          _cell(r[f"{e}_diff"], signed=True)]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines.append("Stations: " + ", ".join(
            f"{EVENT_LABELS[e]} s = {self.s[e]:.3f} m" if self.s[e] is not None
            else f"{EVENT_LABELS[e]}: not reached" for e in EVENTS))
        return "\n".join(lines) + "\n"

    def to_text(self) -> str:
        """Fixed-width text for the terminal."""
        w = 8
        head = f"{'[N]':<8}" + "".join(f"{EVENT_LABELS[e]:^{3 * w}}" for e in EVENTS)
        sub = f"{'':<8}" + "".join(f"{'ours':>{w}}{'paper':>{w}}{'diff':>{w}}" for _ in EVENTS)
        lines = [head, sub]
        for r in self.rows():
            line = f"{r['quantity']:<8}"
            for e in EVENTS:
                line += (f"{_cell(r[f'{e}_ours'], dash='-'):>{w}}"
                         f"{_cell(r[f'{e}_paper'], dash='-'):>{w}}"
                         f"{_cell(r[f'{e}_diff'], signed=True, dash='-'):>{w}}")
            lines.append(line)
        lines.append("s [m]   " + "".join(
            f"{(f'{self.s[e]:.3f}' if self.s[e] is not None else 'n/a'):^{3 * w}}"
            for e in EVENTS))
        return "\n".join(lines)

    def write(self, out_dir: str | Path, stem: str = "paper_comparison") -> list[Path]:
        """Write ``<stem>.csv`` and ``<stem>.md`` into ``out_dir`` (atomically)."""
        out_dir = Path(out_dir)
        return [atomic_write_text(out_dir / f"{stem}.csv", self.to_csv()),
                atomic_write_text(out_dir / f"{stem}.md", self.to_markdown())]


def _cell(v: float | None, signed: bool = False, dash: str = "") -> str:
    if v is None:
        return dash
    return f"{v:+.0f}" if signed else f"{v:.0f}"


def compare_with_paper(
    data: Mapping[str, Any], paper: Mapping[str, Mapping[str, float | None]] | None = None
) -> Comparison:
    """Our values at the four configurations of Tables 5-8, beside the paper's.

    Parameters
    ----------
    data
        A ``climb.json`` dictionary (an ascent of a staircase; any other terrain gives whatever
        configurations exist, the rest ``None``).
    paper
        :func:`load_paper_tables` output; ``None`` leaves the paper columns empty.
    """
    events = find_events(data)
    poly = data["terrain"]["polyline_m"]
    ours: dict[str, dict[str, float | None]] = {q: {} for q in QUANTITIES}
    s: dict[str, float | None] = {}
    for e, i in events.items():
        if i is None:
            s[e] = None
            for qn in QUANTITIES:
                ours[qn][e] = None
            continue
        st = data["stations"][i]
        s[e] = float(st["s_m"])
        vals = station_quantities(st, poly, nosing_radius(data))
        for qn in QUANTITIES:
            ours[qn][e] = vals[qn]
    return Comparison(events=events, s=s, ours=ours,
                      paper={k: dict(v) for k, v in (paper or {}).items()})
