"""Writers of a quasi-static climb: ``climb.json`` (the contract) and ``climb.csv`` (one row a
station).

Both writers take either a :class:`~xxbot.statics.result.ClimbResult` (anything with a
``to_dict()``) or the dictionary itself, in the format of ``shared/contracts/climb.schema.json``:
SI units, X forward, Z up, forces *on* the robot. Everything here reads only that dictionary, so
a ``climb.json`` written earlier can be re-tabulated without re-running the solver
(:func:`read_climb_json`).

Files are written atomically: to a temporary file in the target folder, then renamed over the
target (``os.replace``), so a reader never sees a half-written file and an interrupted run leaves
the previous file intact.

CSV columns (units in the names; paper notation in brackets):

* ``s_m``, ``success``, ``outcome``, ``message``, ``snap_through`` -- the station (the X of
  the sprocket centre A, see :mod:`xxbot.statics.result`) and its verdict;
* ``pitch_deg`` -- ``theta1`` in degrees, positive nose-up;
* ``x_A_m, z_A_m, theta1_rad .. theta7_rad`` -- the 9 DOFs (paper Table 2, our sign convention);
* ``cog_x_m, cog_z_m`` -- the centre of gravity;
* ``N1_N .. N8_N`` -- magnitude of the terrain force on each wheel (through the track), and
  ``N1_z_N .. N8_z_N`` its vertical component (the paper's N_i for the ground wheels W3..W8,
  eqs. 21-22; the sprocket W1 and the idler W2 carry a force only when they meet a nosing or
  a riser);
* ``NC1_N, NC1_z_N, ...`` -- magnitude and vertical component of the reaction of the step edge
  (nosing) of step k, numbered from where the sweep starts (the paper's N_Ci, eqs. 19-22);
  ``edges_other_N`` sums reactions at edges that are not a nosing of the terrain;
* ``S1_length_m, S1_force_N, ..`` -- spring lengths and forces, compression positive (eq. 10,
  the paper's F_el,i);
* ``T_up_N, T_down_N, track_length_m`` -- belt tension upstream / downstream of the sprocket
  and the track length;
* ``drive_torque_Nm`` (the paper's C, eq. 18), ``traction_x_N, traction_z_N``,
  ``friction_required`` (traction over the sum of normal forces), ``stability_margin_m``,
  ``clearance_m``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from xxbot.errors import InputError
from xxbot.files import atomic_write_text

GROUND_WHEELS: tuple[str, ...] = ("W3", "W4", "W5", "W6", "W7", "W8")
#: Every wheel: the sprocket W1 and the idler W2 may touch a nosing or a riser too.
ALL_WHEELS: tuple[str, ...] = ("W1", "W2", *GROUND_WHEELS)
SPRINGS: tuple[str, ...] = ("S1", "S2", "S3", "S4")
DOF_KEYS: tuple[str, ...] = (
    "x_A_m",
    "z_A_m",
    "theta1_rad",
    "theta2_rad",
    "theta3_rad",
    "theta4_rad",
    "theta5_rad",
    "theta6_rad",
    "theta7_rad",
)
#: Tolerance for matching a reported edge point to a terrain corner [m].
EDGE_MATCH_TOL = 2e-3


# ---------------------------------------------------------------------------- access
def climb_dict(result: Any) -> dict[str, Any]:
    """The climb as a ``climb.json`` dictionary.

    Parameters
    ----------
    result
        A :class:`~xxbot.statics.result.ClimbResult` (or any object with ``to_dict()``) or an
        already built dictionary.

    Raises
    ------
    InputError
        When ``result`` is neither.
    """
    if isinstance(result, Mapping):
        return dict(result)
    to_dict = getattr(result, "to_dict", None)
    if to_dict is None:
        raise InputError("result", f"expected a ClimbResult or a dict, got {type(result).__name__}")
    return to_dict()


def _convex_vertices(polyline: Sequence[Sequence[float]]) -> list[int]:
    p = np.asarray(polyline, dtype=float).reshape(-1, 2)
    out: list[int] = []
    for i in range(1, len(p) - 1):
        a, b = p[i] - p[i - 1], p[i + 1] - p[i]
        cross = a[0] * b[1] - a[1] * b[0]
        scale = float(np.linalg.norm(a) * np.linalg.norm(b))
        if scale > 0 and cross < -1e-9 * scale:
            out.append(i)
    return out


def terrain_corners(polyline: Sequence[Sequence[float]]) -> list[tuple[float, float]]:
    """The convex corners (step edges, nosings) of a terrain polyline, in polyline order.

    A vertex is convex when the terrain turns clockwise there (seen with X forward, Z up): the
    ground falls away on the far side, as at the nosing of a step climbed in +X (vertical up,
    then horizontal) or of a step descended in +X (horizontal, then vertical down). They are the
    terrain's C1, C2, ... (:attr:`xxbot.description.terrain.Terrain.corners`).

    Parameters
    ----------
    polyline
        Terrain vertices ``[[x, z], ...]`` [m], X non-decreasing.
    """
    p = np.asarray(polyline, dtype=float).reshape(-1, 2)
    return [(float(p[i, 0]), float(p[i, 1])) for i in _convex_vertices(p)]


def edge_names(
    edges: Sequence[Mapping[str, Any]],
    polyline: Sequence[Sequence[float]],
    nosing_radius: float = 0.0,
) -> list[str | None]:
    """Name each reported edge ``C<k>`` after the terrain corner it sits on (k from 1, in
    polyline order), or ``None`` when it is no convex corner of the terrain.

    The edge's ``corner_index`` (index of the corner vertex in the polyline) is used when the
    station has it; otherwise the nearest convex corner within :data:`EDGE_MATCH_TOL` plus
    ``nosing_radius`` [m] (on a rounded nosing the contact lies on the arc, not at the vertex).
    """
    convex = _convex_vertices(polyline)
    corners = terrain_corners(polyline)
    names: list[str | None] = []
    tol = EDGE_MATCH_TOL + float(nosing_radius)
    for e in edges:
        ci = e.get("corner_index")
        if ci is not None:
            names.append(f"C{convex.index(int(ci)) + 1}" if int(ci) in convex else None)
            continue
        x, z = (float(v) for v in e["point_m"])
        best, best_d = None, tol
        for k, (cx, cz) in enumerate(corners):
            d = math.hypot(x - cx, z - cz)
            if d <= best_d:
                best, best_d = f"C{k + 1}", d
        names.append(best)
    return names


# ---------------------------------------------------------------------------- rows
def station_row(
    station: Mapping[str, Any],
    polyline: Sequence[Sequence[float]],
    nosing_radius: float = 0.0,
) -> dict[str, Any]:
    """One station of a ``climb.json`` dictionary flattened to a CSV row (see module doc)."""
    d = station["dofs"]
    row: dict[str, Any] = {
        "s_m": station["s_m"],
        "success": bool(station["success"]),
        "outcome": station.get("outcome", "ok" if station["success"] else "failed"),
        "message": station.get("message", ""),
        "snap_through": station.get("jump") is not None,
        "pitch_deg": math.degrees(d["theta1_rad"]),
    }
    for k in DOF_KEYS:
        row[k] = d[k]
    row["cog_x_m"], row["cog_z_m"] = station["cog_m"]
    wheels = {w["name"]: w for w in station["wheels"]}
    for name in ALL_WHEELS:
        f = wheels[name]["ground_force_N"] if name in wheels else (0.0, 0.0)
        row[f"N{name[1:]}_N"] = math.hypot(f[0], f[1])
        row[f"N{name[1:]}_z_N"] = f[1]
    edges = station.get("edges", [])
    names = edge_names(edges, polyline, nosing_radius)
    for k in range(len(terrain_corners(polyline))):
        row[f"NC{k + 1}_N"] = 0.0
        row[f"NC{k + 1}_z_N"] = 0.0
    row["edges_other_N"] = 0.0
    for e, name in zip(edges, names, strict=True):
        fx, fz = e["force_N"]
        if name is None:
            row["edges_other_N"] += math.hypot(fx, fz)
        else:
            row[f"N{name}_N"] += math.hypot(fx, fz)
            row[f"N{name}_z_N"] += fz
    springs = {s["name"]: s for s in station["springs"]}
    for name in SPRINGS:
        row[f"{name}_length_m"] = springs[name]["length_m"]
        row[f"{name}_force_N"] = springs[name]["force_N"]
    tr = station["track"]
    row["T_up_N"] = tr["tension_up_N"]
    row["T_down_N"] = tr["tension_down_N"]
    row["track_length_m"] = tr["length_m"]
    row["drive_torque_Nm"] = station["drive_torque_Nm"]
    row["traction_x_N"], row["traction_z_N"] = station["traction"]["force_N"]
    row["friction_required"] = station["friction_required"]
    row["stability_margin_m"] = station["stability_margin_m"]
    row["clearance_m"] = station["clearance_m"]
    return row


def climb_rows(data: Mapping[str, Any]) -> list[dict[str, Any]]:
    """All stations of a ``climb.json`` dictionary as CSV rows (same keys in every row)."""
    poly = data["terrain"]["polyline_m"]
    r = nosing_radius(data)
    return [station_row(st, poly, r) for st in data["stations"]]


def nosing_radius(data: Mapping[str, Any]) -> float:
    """The terrain's nosing radius [m] (the optional ``terrain.nosing_radius_m``; 0 if absent)."""
    return float(data["terrain"].get("nosing_radius_m", 0.0) or 0.0)


def climb_columns(data: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Column arrays of :func:`climb_rows` (numbers as float arrays, ``message`` as object)."""
    rows = climb_rows(data)
    if not rows:
        return {}
    cols: dict[str, np.ndarray] = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        if key in ("message", "outcome"):
            cols[key] = np.array(vals, dtype=object)
        elif key in ("success", "snap_through"):
            cols[key] = np.array(vals, dtype=bool)
        else:
            cols[key] = np.array(vals, dtype=float)
    return cols


# ---------------------------------------------------------------------------- writers
def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _non_finite(obj: Any, where: str = "") -> tuple[Any, list[str]]:
    """``obj`` with every NaN/inf replaced by ``None``, and the JSON pointers replaced."""
    if isinstance(obj, float):
        return (obj, []) if math.isfinite(obj) else (None, [where or "/"])
    if isinstance(obj, Mapping):
        out, bad = {}, []
        for k, v in obj.items():
            out[k], b = _non_finite(v, f"{where}/{k}")
            bad += b
        return out, bad
    if isinstance(obj, (list, tuple)):
        items, bad = [], []
        for i, v in enumerate(obj):
            item, b = _non_finite(v, f"{where}/{i}")
            items.append(item)
            bad += b
        return items, bad
    return obj, []


def write_climb_json(result: Any, path: str | Path, *, strict: bool = False) -> Path:
    """Write the climb as ``climb.json`` (schema ``climb.schema.json``), atomically.

    JSON has no NaN or infinity. A non-finite number is written as ``null`` and its JSON
    pointer listed under the top-level key ``non_finite_replaced`` (so the file stays valid JSON
    and says what was lost; a required number replaced so no longer validates against the
    schema, which is the honest outcome). With ``strict`` it is an error instead.

    Raises
    ------
    ValueError
        With ``strict``, when the dictionary holds a NaN or an infinity.
    """
    data = json.loads(json.dumps(climb_dict(result), default=_json_default))
    data, bad = _non_finite(data)
    if bad:
        if strict:
            raise ValueError(f"non-finite number at {', '.join(bad[:5])}")
        data["non_finite_replaced"] = bad
    return atomic_write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")


def read_climb_json(path: str | Path) -> dict[str, Any]:
    """Read a ``climb.json`` back as a dictionary."""
    path = Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(str(path), "no such file") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"not valid JSON: {exc}") from None


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.10g}"
    return str(v)


def rows_to_csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None = None) -> str:
    """CSV text of ``rows`` (booleans as 0/1, floats with 10 significant digits)."""
    buf = io.StringIO()
    cols = list(columns) if columns is not None else (list(rows[0]) if rows else [])
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_fmt(r.get(c, "")) for c in cols])
    return buf.getvalue()


def write_climb_csv(result: Any, path: str | Path) -> Path:
    """Write ``climb.csv``: one row a station, the columns of the module docstring, atomically."""
    return atomic_write_text(path, rows_to_csv(climb_rows(climb_dict(result))))


def station_quantities(
    station: Mapping[str, Any],
    polyline: Sequence[Sequence[float]],
    nosing_radius: float = 0.0,
) -> dict[str, float | None]:
    """The quantities of Tables 5-8 at one station [N].

    ``F_el1..4``: spring forces S1..S4 (compression positive, eq. 10); ``N3..N8``: vertical
    component of the terrain force on each ground wheel; ``N_C1..3``: vertical component of the
    reaction of the nosing of step 1..3 (``None`` when that nosing does not touch the track);
    ``T_up``, ``T_down``: belt tension upstream / downstream of the sprocket.
    """
    q: dict[str, float | None] = {}
    springs = {s["name"]: s for s in station["springs"]}
    for i in range(1, 5):
        q[f"F_el{i}"] = float(springs[f"S{i}"]["force_N"])
    wheels = {w["name"]: w for w in station["wheels"]}
    for i in range(3, 9):
        q[f"N{i}"] = float(wheels[f"W{i}"]["ground_force_N"][1])
    names = edge_names(station.get("edges", []), polyline, nosing_radius)
    for i in range(1, 4):
        q[f"N_C{i}"] = None
    for e, n in zip(station.get("edges", []), names, strict=True):
        if n is None or n not in ("C1", "C2", "C3"):
            continue
        key = f"N_C{n[1:]}"
        q[key] = (q[key] or 0.0) + float(e["force_N"][1])
    q["T_up"] = float(station["track"]["tension_up_N"])
    q["T_down"] = float(station["track"]["tension_down_N"])
    return q
