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


def test_proportions_scale_the_segments_and_keep_the_head_top_at_h():
    std = BodyModel(1.8)
    b = std.with_proportions({"leg": 0.96, "thigh_share": 1.02, "torso": 1.06, "arm": 1.04,
                              "upper_arm_share": 0.98, "shoulder_width": 0.94,
                              "hip_width": 1.1})
    assert_allclose(b.thigh_length + b.shank_length,
                    0.96 * (std.thigh_length + std.shank_length))
    assert_allclose(b.thigh_length / (b.thigh_length + b.shank_length),
                    1.02 * std.thigh_length / (std.thigh_length + std.shank_length))
    assert_allclose(b.hip_height, b.ankle_height + b.thigh_length + b.shank_length)
    assert_allclose(b.torso_length, 1.06 * std.torso_length)
    assert_allclose(b.upper_arm_length + b.forearm_length,
                    1.04 * (std.upper_arm_length + std.forearm_length))
    assert_allclose(b.shoulder_width, 0.94 * std.shoulder_width)
    assert_allclose(b.hip_joint_offset, 1.1 * std.hip_joint_offset)
    assert_allclose(b.shoulder_height + b.neck_to_head + b.head_radius, 1.8)
    assert b.ankle_height == std.ankle_height and b.head_radius == std.head_radius
    # standard factors are not stored: the standard body is equal to itself
    assert std.with_proportions({"leg": 1.0}) == std and std.proportions == ()
    assert BodyModel.from_dict(b.to_dict()) == b


@pytest.mark.parametrize("props, match", [
    ({"leg": 1.2}, "thigh_length would be 1.200"),
    ({"torso": 0.85}, "would be"),
    ({"leg": 1.06, "torso": 1.06}, "neck_to_head"),   # the head top would rise past H
    ({"wingspan": 1.0}, "unknown proportions"),
    ({"arm": -1.0}, "positive number"),
])
def test_proportions_outside_the_anthropometric_bounds_are_refused(props, match):
    with pytest.raises(ValueError, match=match):
        BodyModel(1.7, proportions=tuple(props.items()))


def test_trunk_lean_shears_the_shoulders_forward():
    import math

    b = BodyModel(1.7, lean_deg=5.0)
    assert_allclose(b.torso_shear, b.torso_length * math.tan(math.radians(5.0)))
    assert BodyModel(1.7).torso_shear == 0.0
    assert BodyModel.from_dict(b.to_dict()) == b
    with pytest.raises(ValueError, match="lean_deg"):
        BodyModel(1.7, lean_deg=20.0)


@pytest.mark.parametrize("girth", [0.7, 1.0, 1.4, 1.9])
def test_a_planted_foot_stands_on_the_floor_at_any_girth(girth):
    # the foot capsule's underside: ankle height - axis drop - radius
    body = BodyModel(1.7, girth=girth)
    assert body.ankle_height - body.foot_drop - body.foot_radius == pytest.approx(0.0, abs=1e-12)
    assert body.foot_radius == pytest.approx(0.020 * 1.7 * girth)
    # the standard body's foot is the one the table gives
    assert BodyModel(1.7).foot_drop == pytest.approx(0.019 * 1.7)
