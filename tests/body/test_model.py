import pytest
from numpy.testing import assert_allclose

from walkswap.body import JOINT_NAMES, PARAM_NAMES, BodyModel


def test_parameter_and_joint_order_follow_the_contract():
    assert PARAM_NAMES == ("position", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
                           "hip_l", "hip_r", "knee_l", "knee_r")
    assert JOINT_NAMES == ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l",
                           "ankle_r", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
                           "wrist_l", "wrist_r", "neck", "head")


def test_dimensions_are_fractions_of_height():
    b = BodyModel(2.0)
    assert_allclose(b.hip_height, 1.06)
    assert_allclose(b.shoulder_height, 1.636)
    assert_allclose(b.thigh_length, 0.49)
    assert_allclose(b.shank_length, 0.492)
    assert_allclose(b.upper_arm_length, 0.372)
    assert_allclose(b.forearm_length, 0.292)
    assert_allclose(b.shoulder_width, 0.518)
    assert_allclose(b.head_radius, 0.13)
    assert_allclose(b.torso_half_width, 0.18)
    assert_allclose(b.torso_half_depth, 0.12)
    # ankle height is what the legs leave below the hip
    assert_allclose(b.ankle_height, b.hip_height - b.thigh_length - b.shank_length)
    # head top at H: neck at shoulder height, head centre 0.117 H above, radius 0.065 H
    assert_allclose(b.shoulder_height + b.neck_to_head + b.head_radius, b.height_m)


@pytest.mark.parametrize("bad", [0.2, 3.5, float("nan"), "tall", None])
def test_implausible_height_is_rejected(bad):
    with pytest.raises(ValueError, match="height_m"):
        BodyModel(bad)


def test_dict_round_trip_and_segment_lengths():
    b = BodyModel(1.75)
    d = b.to_dict()
    assert d["height_m"] == 1.75
    assert_allclose(d["segments"]["thigh_length"], 0.245 * 1.75)
    assert_allclose(d["segments"]["torso_length"], (0.818 - 0.530) * 1.75)
    assert BodyModel.from_dict(d) == b
    with pytest.raises(ValueError, match="height_m"):
        BodyModel.from_dict({"segments": {}})
