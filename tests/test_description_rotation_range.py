"""Hinge stops of the arms (``rotation_range_deg``): parsing, round trip, bad input."""

import math
import tomllib
from importlib import resources

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from xxbot.description.io import robot_from_dict, robot_to_dict
from xxbot.errors import InputError
from xxbot.kinematics.forward import Kinematics, arm_rotations


def _data() -> dict:
    return tomllib.loads(resources.files("xxbot.data").joinpath("xxbot.toml").read_text())


def test_range_is_read_in_degrees_and_round_trips() -> None:
    d = _data()
    d["bodies"]["BFF"]["rotation_range_deg"] = [-20.0, 25.0]
    robot = robot_from_dict(d)
    lo, hi = robot.body("BFF").rotation_range
    assert lo == pytest.approx(math.radians(-20.0)) and hi == pytest.approx(math.radians(25.0))
    assert robot_from_dict(robot_to_dict(robot)) == robot


# subnormal degrees underflow to 0 rad (a bound of 5e-324 deg is 0 in SI): not drawn
@given(lo=st.floats(-170, 170, allow_subnormal=False),
       hi=st.floats(-170, 170, allow_subnormal=False))
def test_design_pose_must_lie_inside(lo: float, hi: float) -> None:
    d = _data()
    d["bodies"]["BRF"]["rotation_range_deg"] = [lo, hi]
    if lo <= 0 <= hi and lo < hi:
        assert robot_from_dict(d).body("BRF").rotation_range is not None
    else:
        with pytest.raises(InputError, match=r"bodies\.BRF\.rotation_range_deg"):
            robot_from_dict(d)


def test_subframe_has_no_hinge() -> None:
    d = _data()
    d["bodies"]["SF"]["rotation_range_deg"] = [-1.0, 1.0]
    with pytest.raises(InputError, match=r"bodies\.SF\.rotation_range_deg"):
        robot_from_dict(d)


def test_arm_rotation_is_relative_to_the_subframe() -> None:
    robot = robot_from_dict(_data())
    kin = Kinematics(robot)
    q = robot.design_dofs.copy()
    assert np.allclose(arm_rotations(kin, q), 0.0)
    q[2] += 0.3  # pitch the subframe, arms keep their absolute angles
    assert np.allclose(arm_rotations(kin, q), -0.3)
