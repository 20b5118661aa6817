"""Robot files: exact round trip, and every bad value an InputError naming the field."""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from decimal import Decimal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from xxbot.description.io import (
    default_robot,
    load_robot,
    robot_from_dict,
    robot_to_dict,
    save_robot,
)
from xxbot.description.robot import Robot
from xxbot.errors import InputError

ROBOT = default_robot()
DATA = robot_to_dict(ROBOT)


def _leaves(node, prefix=()):
    """(path tuple, value) of every numeric leaf of a robot dict."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, prefix + (i,))
    elif isinstance(node, int | float) and not isinstance(node, bool):
        yield prefix, node


LEAVES = [p for p, _ in _leaves(DATA)]


def _set(data, path, value):
    node = data
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value


def _field(path):
    """How the error names a leaf: dotted keys, [i] for indices of a list of points."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def test_save_load_is_exact(tmp_path):
    f = save_robot(ROBOT, tmp_path / "r.toml")
    assert load_robot(f) == ROBOT
    # saving what was loaded writes the same text
    g = save_robot(load_robot(f), tmp_path / "g.toml")
    assert f.read_text() == g.read_text()


def test_packaged_file_values_are_kept_verbatim(tmp_path):
    """A file written by hand is saved back with the same numbers (shortest decimals)."""
    from importlib import resources

    original = tomllib.loads(resources.files("xxbot.data").joinpath("xxbot.toml").read_text(),
                             parse_float=Decimal)
    saved = tomllib.loads(save_robot(ROBOT, tmp_path / "r.toml").read_text(),
                          parse_float=Decimal)
    for path, _value in _leaves(robot_to_dict(ROBOT)):
        a, b = original, saved
        try:
            for p in path:
                a = a[p]
        except (KeyError, IndexError):
            continue  # defaulted field, not in the hand-written file
        for p in path:
            b = b[p]
        assert Decimal(a) == Decimal(b), path


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(0.9, 1.1), min_size=6, max_size=6))
def test_round_trip_exact_for_computed_si_values(tmp_path_factory, f):
    """SI values that are not short decimals in mm (e.g. results of a computation) survive a
    save/load bit for bit."""
    r = ROBOT.with_values(**{
        "springs.S2.stiffness": ROBOT.spring("S2").stiffness * f[0],
        "springs.S3.preload": ROBOT.spring("S3").preload * f[1],
        "bodies.SF.cog": (ROBOT.body("SF").cog[0] * f[2], ROBOT.body("SF").cog[1] * f[3]),
        "bodies.FSA.mass": ROBOT.body("FSA").mass * f[4],
        "track.width": ROBOT.track.width * f[5],
        "bodies.BFF.design_angle": ROBOT.body("BFF").design_angle * f[0],
    })
    path = tmp_path_factory.mktemp("rt") / "r.toml"
    assert load_robot(save_robot(r, path)) == r
    # the float dictionary is exact to the last bits
    back = robot_from_dict(robot_to_dict(r))
    assert back.spring("S2").stiffness == pytest.approx(r.spring("S2").stiffness, rel=1e-15)
    assert np.allclose(back.body("SF").cog, r.body("SF").cog, rtol=1e-15, atol=0)


def test_saved_file_is_editable(tmp_path):
    text = save_robot(ROBOT, tmp_path / "r.toml").read_text()
    # the first stiffness in the file is S1's
    text, n = re.subn(r"stiffness_N_per_mm = [0-9.eE+-]+", "stiffness_N_per_mm = 18.5", text,
                      count=1)
    assert n == 1
    (tmp_path / "e.toml").write_text(text)
    r = load_robot(tmp_path / "e.toml")
    assert r.spring("S1").stiffness == 18500.0


def test_spring_anchor_on_the_pivot_is_refused():
    data = copy.deepcopy(DATA)
    pivot = data["bodies"]["RSA"]["pivot_mm"]
    length = ROBOT.spring("S2").design_length * 1e3
    data["springs"]["S2"]["anchor_b_mm"] = list(pivot)
    data["springs"]["S2"]["anchor_a_mm"] = [pivot[0], pivot[1] + length]
    with pytest.raises(InputError) as exc:
        robot_from_dict(data)
    assert exc.value.field == "springs.S2.anchor_b_mm"
    assert "pivot" in str(exc.value)


@pytest.mark.parametrize(
    "path, value, field, words",
    [
        (("springs", "S1", "stiffness_N_per_mm"), -3.0, "springs.S1.stiffness_N_per_mm",
         "must be > 0, got -3"),
        (("wheels", "W3", "radius_mm"), -60.0, "wheels.W3.radius_mm", "must be > 0, got -60"),
        (("wheels", "W3", "radius_mm"), "abc", "wheels.W3.radius_mm", "must be a number"),
        (("wheels", "W3", "center_mm"), [1.0, 2.0, 3.0], "wheels.W3.center_mm", "point"),
        (("track", "width_mm"), float("nan"), "track.width_mm", "finite"),
        (("bodies", "SF", "mass_kg"), 0.0, "bodies.SF.mass_kg", "> 0"),
        (("springs", "S2", "min_length_mm"), 200.0, "springs.S2.min_length_mm", "shorter"),
        (("springs", "S2", "max_length_mm"), 400.0, "springs.S2.max_length_mm",
         "cannot be reached"),
        (("springs", "S2", "min_length_mm"), 50.0, "springs.S2.min_length_mm",
         "cannot be reached"),
        (("track", "nominal_length_mm"), 2500.0, "track.nominal_length_mm", "too short"),
        (("track", "nominal_length_mm"), 3100.0, "track.nominal_length_mm", "too long"),
        (("wheels", "W5", "center_mm"), [600.0, -310.0], "wheels.W5.center_mm", "overlaps W4"),
        (("bodies", "FSA", "outline_mm"), [[1.0, 2.0]], "bodies.FSA.outline_mm", "3 points"),
        (("bodies", "BFR", "pivot_mm"), [500.0, -175.0], "bodies.BFR.pivot_mm", "share one"),
        (("wheels", "W4", "center_mm"), [560.0, -175.0], "wheels.W4.center_mm", "pivot"),
        (("wheels", "W3", "body"), "SF", "wheels.W3.body", "carried by FSA"),
        (("gravity_m_per_s2",), -9.8, "gravity_m_per_s2", "> 0"),
        (("name",), "", "name", "non-empty"),
        (("track",), 3, "track", "table"),
    ],
)
def test_bad_values_name_the_field(path, value, field, words):
    data = copy.deepcopy(DATA)
    _set(data, path, value)
    with pytest.raises(InputError) as exc:
        robot_from_dict(data)
    assert exc.value.field == field
    assert words in str(exc.value)
    assert str(exc.value).startswith(field + ": ")


@pytest.mark.parametrize(
    "table, key, field",
    [((), "colour", "colour"), (("track",), "lenght_mm", "track.lenght_mm"),
     (("springs", "S1"), "stiffnes_N_per_mm", "springs.S1.stiffnes_N_per_mm"),
     (("bodies", "SF"), "pivot", "bodies.SF.pivot")],
)
def test_unknown_keys_are_errors_listing_the_allowed_ones(table, key, field):
    data = copy.deepcopy(DATA)
    node = data
    for p in table:
        node = node[p]
    node[key] = 1.0
    with pytest.raises(InputError, match="unknown key; expected one of") as exc:
        robot_from_dict(data)
    assert exc.value.field == field


@pytest.mark.parametrize("kind, name", [("wheels", "W3"), ("springs", "S4"), ("bodies", "RSA")])
def test_missing_component(kind, name):
    data = copy.deepcopy(DATA)
    del data[kind][name]
    with pytest.raises(InputError, match=f"missing {name}") as exc:
        robot_from_dict(data)
    assert exc.value.field == kind


def test_missing_field_and_unknown_component():
    data = copy.deepcopy(DATA)
    del data["springs"]["S1"]["preload_N"]
    with pytest.raises(InputError, match="required field is missing") as exc:
        robot_from_dict(data)
    assert exc.value.field == "springs.S1.preload_N"
    data = copy.deepcopy(DATA)
    data["wheels"]["W9"] = data["wheels"]["W8"]
    with pytest.raises(InputError, match="expected one of W1") as exc:
        robot_from_dict(data)
    assert exc.value.field == "wheels.W9"


def test_bad_files(tmp_path):
    with pytest.raises(InputError, match="no such robot file"):
        load_robot(tmp_path / "nope.toml")
    (tmp_path / "bad.toml").write_text("name = [")
    with pytest.raises(InputError, match="not valid TOML") as exc:
        load_robot(tmp_path / "bad.toml")
    assert exc.value.field == "robot"
    (tmp_path / "binary.toml").write_bytes(bytes(range(256)))  # a UnicodeDecodeError before
    with pytest.raises(InputError, match="not a UTF-8 text") as exc:
        load_robot(tmp_path / "binary.toml")
    assert exc.value.field == "robot"
    with pytest.raises(InputError, match="not a regular file"):
        load_robot(tmp_path)


def test_a_name_beyond_ascii_round_trips(tmp_path):
    """Robot files are written and read as UTF-8 (TOML's encoding; both used the locale's)."""
    path = tmp_path / "r.toml"
    save_robot(dataclasses.replace(default_robot(), name="XXbot réglé"), path)
    assert "réglé".encode() in path.read_bytes()
    assert load_robot(path).name == "XXbot réglé"


junk = st.one_of(
    st.text(max_size=5), st.none(), st.booleans(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.lists(st.floats(-1e3, 1e3), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(),
                                                                max_size=2),
)


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(LEAVES), junk)
def test_any_junk_in_any_field_is_an_input_error(path, value):
    """Whatever value replaces whatever number of the file, the result is a robot or an
    InputError (never another exception); a value that is not a number names its field."""
    data = copy.deepcopy(DATA)
    _set(data, path, value)
    try:
        r = robot_from_dict(data)
    except InputError as exc:
        # a numeric string is a number (robot_from_dict): the robot it makes may be wrong
        # elsewhere (two arms on one pivot names the other arm), not at this field
        if value is None or isinstance(value, dict) or (
                isinstance(value, str) and not _numeric(value)) or isinstance(value, list) and (
                not isinstance(path[-1], int)):
            # a type error is reported at the field itself (or a parent, for a point's item)
            assert _field(path).startswith(exc.field) or exc.field.startswith(
                _field(path[:-1])), (exc.field, path)
        return
    assert isinstance(r, Robot)


@settings(max_examples=100, deadline=None)
@given(st.sampled_from([p for p in LEAVES if p[-1] in ("radius_mm", "mass_kg", "width_mm",
                                                       "thickness_mm", "stiffness_N_per_mm",
                                                       "min_length_mm", "max_length_mm")
                        and p != ("track", "mass_kg")]),  # a massless track is allowed
       st.floats(max_value=0.0, allow_nan=False))
def test_non_positive_sizes_are_rejected(path, value):
    data = copy.deepcopy(DATA)
    _set(data, path, value)
    with pytest.raises(InputError) as exc:
        robot_from_dict(data)
    assert exc.value.field == _field(path)


@settings(max_examples=50, deadline=None)
@given(st.sampled_from(["S1", "S2", "S3", "S4"]), st.floats(1.0, 400.0),
       st.floats(1.0, 400.0))
def test_min_length_above_max_length_is_rejected(spring, lo, hi):
    data = copy.deepcopy(DATA)
    data["springs"][spring]["min_length_mm"] = max(lo, hi)
    data["springs"][spring]["max_length_mm"] = min(lo, hi)
    with pytest.raises(InputError) as exc:
        robot_from_dict(data)
    assert exc.value.field.startswith(f"springs.{spring}")


def test_integers_and_strings_of_numbers_are_numbers():
    data = copy.deepcopy(DATA)
    data["wheels"]["W3"]["radius_mm"] = 60
    data["springs"]["S1"]["preload_N"] = "150.0"
    r = robot_from_dict(data)
    assert r.wheel("W3").radius == 0.06 and r.spring("S1").preload == 150.0
    assert math.isclose(r.spring("S1").preload, ROBOT.spring("S1").preload)
