"""Robot files: human-editable TOML with the unit in every field name (mm, deg, kg, N).

The file is parsed by a pydantic schema (unknown or misspelt keys, wrong types and missing
fields are errors naming the field), then converted to SI and built into a validated
:class:`~xxbot.description.robot.Robot` (physical checks: positive radii, spring ranges,
track long enough, ...). Every failure is an :class:`~xxbot.errors.InputError`.
"""

from __future__ import annotations

import json
import math
import tomllib
from decimal import Decimal, localcontext
from fractions import Fraction
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ConfigDict, ValidationError

from xxbot.description.robot import (
    BODY_NAMES,
    SPRING_BODIES,
    SPRING_NAMES,
    WHEEL_BODY,
    WHEEL_NAMES,
    Body,
    Robot,
    Spring,
    Track,
    Wheel,
)
from xxbot.errors import InputError
from xxbot.files import atomic_write_text

MM = 1e-3

#: Name of the packaged default design (the XXbot of the paper, as documented in
#: docs/default-design.md).
DEFAULT_ROBOT = "xxbot"

# Exact unit conversions. A file value ``x`` (a decimal from the TOML text, or a float) becomes
# the SI value ``float(Fraction(x) * factor)``: the exact product, rounded once. Every double is
# the image of some short decimal under this map, so saving writes, for each SI value, the
# shortest decimal that maps back to exactly that value: load(save(robot)) == robot, bit for bit.
_F_MM = Fraction(1, 1000)
_F_DEG = Fraction(math.pi) / 180
_F_N_PER_MM = Fraction(1000)
_F_ONE = Fraction(1)


def _to_si(x: Any, factor: Fraction) -> float:
    f = Fraction(x) * factor
    try:
        return float(f)
    except OverflowError:  # beyond the float range: infinite (rejected by the field's check)
        return math.inf if f > 0 else -math.inf


def _shortest(v: float, factor: Fraction) -> Decimal:
    """Shortest decimal ``d`` with ``_to_si(d, factor) == v``."""
    if v == 0.0:
        return Decimal(0)
    exact = Fraction(v) / factor
    with localcontext() as ctx:
        ctx.prec = 80
        d_exact = Decimal(exact.numerator) / Decimal(exact.denominator)
        for digits in range(1, 40):
            ctx.prec = digits
            d = +d_exact  # rounded to ``digits`` significant digits
            if _to_si(d, factor) == v:
                return d.normalize() if d == d.to_integral_value() else d
    return d_exact  # not reached for finite doubles


def _file_value(v: float, factor: Fraction) -> Decimal:
    d = _shortest(v, factor)
    # TOML floats need a decimal point or an exponent; keep integers readable ("140.0").
    if d == d.to_integral_value() and abs(d) < Decimal("1e15"):
        return d.quantize(Decimal("1.0"))
    return d


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, arbitrary_types_allowed=True)


Num = Decimal
Pt = tuple[Decimal, Decimal]


class _TrackModel(_Strict):
    nominal_length_mm: Num
    width_mm: Num
    thickness_mm: Num
    mass_kg: Num
    grouser_height_mm: Num = Decimal(0)
    grouser_pitch_mm: Num = Decimal(100)


class _BodyModel(_Strict):
    mass_kg: Num
    cog_mm: Pt
    pivot_mm: Pt | None = None
    design_angle_deg: Num = Decimal(0)
    outline_mm: list[Pt] = []
    rotation_range_deg: Pt | None = None


class _WheelModel(_Strict):
    center_mm: Pt
    radius_mm: Num
    body: str | None = None


class _SpringModel(_Strict):
    anchor_a_mm: Pt
    anchor_b_mm: Pt
    max_length_mm: Num
    min_length_mm: Num
    preload_N: Num
    stiffness_N_per_mm: Num
    damping_N_s_per_m: Num = Decimal(0)
    body_a: str | None = None
    body_b: str | None = None


class _RobotModel(_Strict):
    name: str = "robot"
    description: str = ""
    gravity_m_per_s2: Num = Decimal("9.80665")
    track: _TrackModel
    bodies: dict[str, _BodyModel]
    wheels: dict[str, _WheelModel]
    springs: dict[str, _SpringModel]


_MODEL_AT = {"track": _TrackModel, "bodies": _BodyModel, "wheels": _WheelModel,
             "springs": _SpringModel}


def _allowed_keys(loc: tuple[Any, ...]) -> list[str]:
    """Field names allowed where an unknown key ``loc`` was found."""
    parent = loc[:-1]
    if not parent:
        model: type[BaseModel] = _RobotModel
    elif parent[0] == "track" and len(parent) == 1:
        model = _TrackModel
    elif parent[0] in ("bodies", "wheels", "springs") and len(parent) == 2:
        model = _MODEL_AT[str(parent[0])]
    else:
        return []
    return list(model.model_fields)


def _message(err: dict[str, Any]) -> tuple[str, str]:
    """(field, reason) of a pydantic error, worded for a robot-file author."""
    loc = tuple(err.get("loc", ()))
    field = ""
    for p in loc:
        field += f"[{p}]" if isinstance(p, int) else (f".{p}" if field else str(p))
    kind = err.get("type", "")
    got = err.get("input")
    if kind == "missing":
        return field or "robot", "required field is missing"
    if kind == "extra_forbidden":
        allowed = _allowed_keys(loc)
        hint = f"; expected one of {', '.join(allowed)}" if allowed else ""
        return field, f"unknown key{hint}"
    if kind in ("decimal_parsing", "decimal_type", "float_parsing", "float_type"):
        return field, f"must be a number, got {got!r}"
    if kind == "finite_number":
        return field, f"must be finite, got {got!r}"
    if kind in ("tuple_type", "too_short", "too_long") and field.endswith("_mm") or (
            kind in ("too_short", "too_long") and isinstance(loc[-1] if loc else None, int)):
        return field, f"must be a point [x, z] of two numbers, got {got!r}"
    if kind in ("string_type",):
        return field, f"must be a string, got {got!r}"
    if kind in ("dict_type", "model_type"):
        return field or "robot", f"must be a table, got {got!r}"
    if kind in ("list_type", "tuple_type"):
        return field, f"must be a list, got {got!r}"
    return field or "robot", f"{err.get('msg', 'invalid')[:1].lower()}{err.get('msg', '')[1:]}"


def _pt(p: tuple[Any, Any] | None, factor: Fraction = _F_MM) -> tuple[float, float] | None:
    return None if p is None else (_to_si(p[0], factor), _to_si(p[1], factor))


def robot_from_dict(data: dict[str, Any]) -> Robot:
    """Build a validated robot from the robot-file dictionary (mm, deg, kg, N).

    Numbers may be floats, ints, :class:`~decimal.Decimal` or numeric strings; they are
    converted to SI exactly (one rounding). Any problem is an :class:`InputError` naming the
    field, e.g. ``springs.S1.stiffness_N_per_mm: must be > 0, got -3``.
    """
    if not isinstance(data, dict):
        raise InputError("robot", f"must be a table of fields, got {type(data).__name__}")
    try:
        m = _RobotModel.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        field, reason = _message(errors[0])
        if len(errors) > 1:
            reason += f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})"
        raise InputError(field, reason) from None
    for kind, names, got in (("bodies", BODY_NAMES, m.bodies), ("wheels", WHEEL_NAMES, m.wheels),
                             ("springs", SPRING_NAMES, m.springs)):
        unknown = [k for k in got if k not in names]
        if unknown:
            raise InputError(f"{kind}.{unknown[0]}",
                             f"unknown name; expected one of {', '.join(names)}")
    bodies = tuple(
        Body(name=n, mass=_to_si(b.mass_kg, _F_ONE), cog=_pt(b.cog_mm), pivot=_pt(b.pivot_mm),
             design_angle=_to_si(b.design_angle_deg, _F_DEG),
             outline=tuple(_pt(p) for p in b.outline_mm),
             rotation_range=_pt(b.rotation_range_deg, _F_DEG))
        for n, b in m.bodies.items()
    )
    wheels = tuple(
        Wheel(name=n, body=w.body or WHEEL_BODY[n], center=_pt(w.center_mm),
              radius=_to_si(w.radius_mm, _F_MM))
        for n, w in m.wheels.items()
    )
    springs = tuple(
        Spring(name=n, body_a=s.body_a or SPRING_BODIES[n][0], anchor_a=_pt(s.anchor_a_mm),
               body_b=s.body_b or SPRING_BODIES[n][1], anchor_b=_pt(s.anchor_b_mm),
               max_length=_to_si(s.max_length_mm, _F_MM),
               min_length=_to_si(s.min_length_mm, _F_MM),
               preload=_to_si(s.preload_N, _F_ONE),
               stiffness=_to_si(s.stiffness_N_per_mm, _F_N_PER_MM),
               damping=_to_si(s.damping_N_s_per_m, _F_ONE))
        for n, s in m.springs.items()
    )
    t = m.track
    track = Track(nominal_length=_to_si(t.nominal_length_mm, _F_MM),
                  width=_to_si(t.width_mm, _F_MM), thickness=_to_si(t.thickness_mm, _F_MM),
                  mass=_to_si(t.mass_kg, _F_ONE),
                  grouser_height=_to_si(t.grouser_height_mm, _F_MM),
                  grouser_pitch=_to_si(t.grouser_pitch_mm, _F_MM))
    return Robot(name=m.name, description=m.description, bodies=bodies, wheels=wheels,
                 springs=springs, track=track, gravity=_to_si(m.gravity_m_per_s2, _F_ONE))


def robot_to_dict(robot: Robot, *, exact: bool = False) -> dict[str, Any]:
    """The robot-file dictionary of ``robot`` (mm, deg, kg, N); inverse of
    :func:`robot_from_dict`.

    Parameters
    ----------
    exact
        ``False`` (default): numbers are floats (for editing and parameter sweeps); each is the
        float of the shortest decimal that converts back to the robot's SI value, so
        ``robot_from_dict(robot_to_dict(r))`` reproduces ``r`` except, rarely, by one unit in
        the last place of a value that no float in file units maps to. ``True``: numbers are
        :class:`~decimal.Decimal` and the round trip is exact (what :func:`save_robot` writes).
    """
    num = (lambda v, f: _file_value(v, f)) if exact else (lambda v, f: float(_file_value(v, f)))

    def mm(p: tuple[float, float]) -> list[Any]:
        return [num(p[0], _F_MM), num(p[1], _F_MM)]

    out: dict[str, Any] = {"name": robot.name, "description": robot.description,
                           "gravity_m_per_s2": num(robot.gravity, _F_ONE)}
    t = robot.track
    out["track"] = {"nominal_length_mm": num(t.nominal_length, _F_MM),
                    "width_mm": num(t.width, _F_MM), "thickness_mm": num(t.thickness, _F_MM),
                    "mass_kg": num(t.mass, _F_ONE),
                    "grouser_height_mm": num(t.grouser_height, _F_MM),
                    "grouser_pitch_mm": num(t.grouser_pitch, _F_MM)}
    out["bodies"] = {}
    for b in robot.bodies:
        d: dict[str, Any] = {"mass_kg": num(b.mass, _F_ONE), "cog_mm": mm(b.cog)}
        if b.pivot is not None:
            d["pivot_mm"] = mm(b.pivot)
            d["design_angle_deg"] = num(b.design_angle, _F_DEG)
        d["outline_mm"] = [mm(p) for p in b.outline]
        if b.rotation_range is not None:
            d["rotation_range_deg"] = [num(v, _F_DEG) for v in b.rotation_range]
        out["bodies"][b.name] = d
    out["wheels"] = {w.name: {"center_mm": mm(w.center), "radius_mm": num(w.radius, _F_MM)}
                     for w in robot.wheels}
    out["springs"] = {
        s.name: {"anchor_a_mm": mm(s.anchor_a), "anchor_b_mm": mm(s.anchor_b),
                 "max_length_mm": num(s.max_length, _F_MM),
                 "min_length_mm": num(s.min_length, _F_MM), "preload_N": num(s.preload, _F_ONE),
                 "stiffness_N_per_mm": num(s.stiffness, _F_N_PER_MM),
                 "damping_N_s_per_m": num(s.damping, _F_ONE)}
        for s in robot.springs
    }
    return out


def load_robot(path: str | Path | None = None) -> Robot:
    """Load a robot file; ``None`` loads the packaged default design (the XXbot)."""
    if path is None:
        text = resources.files("xxbot.data").joinpath(f"{DEFAULT_ROBOT}.toml").read_text(
            encoding="utf-8")
        source = f"<default {DEFAULT_ROBOT}>"
    else:
        p = Path(path)
        if not p.is_file():
            raise InputError("robot", f"no such robot file: {p}" if not p.exists()
                             else f"not a regular file: {p}")
        try:
            text = p.read_text(encoding="utf-8")  # TOML is UTF-8
        except UnicodeDecodeError:
            raise InputError("robot", f"{p} is not a UTF-8 text (TOML) file") from None
        except OSError as exc:
            raise InputError("robot", f"cannot read {p}: {exc.strerror or exc}") from None
        source = str(p)
    try:
        data = tomllib.loads(text, parse_float=Decimal)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("robot", f"{source} is not valid TOML: {exc}") from None
    return robot_from_dict(data)


def default_robot() -> Robot:
    """The packaged default XXbot design."""
    return load_robot(None)


def save_robot(robot: Robot, path: str | Path) -> Path:
    """Write ``robot`` as an editable TOML robot file."""
    header = ("# xxbot robot file. Coordinates: subframe frame at the design configuration,\n"
              "# origin at the sprocket centre A, X forward, Z up. Units in the field names.\n")
    return atomic_write_text(path, header + dumps_robot_dict(robot_to_dict(robot, exact=True)))


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, Decimal | float | int):
        text = str(v)
        if isinstance(v, Decimal) and "." not in text and "e" not in text.lower():
            text += ".0"
        return text
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to a robot file")


def dumps_robot_dict(data: dict[str, Any]) -> str:
    """TOML text of a robot-file dictionary, laid out for editing: one table per component,
    points as inline ``[x, z]`` arrays, the outline one point per line. (The same data as
    ``tomli_w.dumps``; checked by loading it back.)"""
    out: list[str] = []
    for k, v in data.items():
        if not isinstance(v, dict):
            out.append(f"{k} = {_toml_value(v)}")
    for k, v in data.items():
        if not isinstance(v, dict):
            continue
        nested = all(isinstance(x, dict) for x in v.values()) and v
        tables = v.items() if nested else [(None, v)]
        for name, table in tables:
            out.append("")
            out.append(f"[{k}.{name}]" if name is not None else f"[{k}]")
            for key, val in table.items():
                if key == "outline_mm" and val:
                    out.append(f"{key} = [")
                    out.extend(f"    {_toml_value(pt)}," for pt in val)
                    out.append("]")
                else:
                    out.append(f"{key} = {_toml_value(val)}")
    text = "\n".join(out) + "\n"
    if tomllib.loads(text, parse_float=Decimal) != tomllib.loads(tomli_w.dumps(data),
                                                                  parse_float=Decimal):
        return tomli_w.dumps(data)  # pragma: no cover - the layout above lost something
    return text
