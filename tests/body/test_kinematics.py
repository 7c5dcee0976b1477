import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.body import (BodyModel, forward_kinematics, from_sagittal, joint_index,
                           leg_ik, pelvis_height, to_sagittal)
from walkswap.camera import WalkLine

H = 1.8
BODY = BodyModel(H)
SIDE = WalkLine([1.0, 0.0, 2.0], [1.0, 0.0, 0.0])      # forward +x, left = up × f = -z
DIAG = WalkLine([0.0, 0.0, 0.0], [3.0, 0.0, 4.0])      # forward (0.6, 0, 0.8)


def J(pose, name):
    return pose.joints[:, joint_index(name)]


def test_standing_pose_matches_hand_computed_joints():
    pose = forward_kinematics(BODY, SIDE, np.zeros(9))
    assert pose.joints.shape == (1, 15, 3)
    assert_allclose(pose.pelvis_height, [0.530 * H])
    assert_allclose(J(pose, "pelvis")[0], [1.0, 0.530 * H, 2.0])
    # left is up × forward = (0,1,0) × (1,0,0) = (0,0,-1)
    assert_allclose(J(pose, "hip_l")[0], [1.0, 0.530 * H, 2.0 - 0.05 * H])
    assert_allclose(J(pose, "hip_r")[0], [1.0, 0.530 * H, 2.0 + 0.05 * H])
    assert_allclose(J(pose, "knee_l")[0], [1.0, 0.285 * H, 2.0 - 0.05 * H])
    assert_allclose(J(pose, "ankle_l")[0], [1.0, 0.039 * H, 2.0 - 0.05 * H])
    assert_allclose(J(pose, "shoulder_r")[0], [1.0, 0.818 * H, 2.0 + 0.1295 * H])
    assert_allclose(J(pose, "elbow_r")[0, 1], (0.818 - 0.186) * H)
    assert_allclose(J(pose, "wrist_r")[0, 1], (0.818 - 0.186 - 0.146) * H)
    assert_allclose(J(pose, "neck")[0], [1.0, 0.818 * H, 2.0])
    assert_allclose(J(pose, "head")[0, 1] + BODY.head_radius, H)
    assert pose.stance[0] == 0  # a tie goes to the left leg


def test_hip_flexion_of_90_degrees_puts_the_knee_forward_at_hip_height():
    q = np.zeros(9)
    q[0] = 0.5
    q[5] = 90.0  # hip_l
    pose = forward_kinematics(BODY, SIDE, q)
    # the right leg is straight, so the pelvis stays at hip height
    assert_allclose(pose.pelvis_height, [0.530 * H])
    hip = J(pose, "hip_l")[0]
    assert_allclose(J(pose, "knee_l")[0], hip + [0.245 * H, 0.0, 0.0], atol=1e-12)
    # shank straight on: ankle further forward
    assert_allclose(J(pose, "ankle_l")[0], hip + [0.491 * H, 0.0, 0.0], atol=1e-12)
    # with a 90° knee the shank hangs down from the knee
    q[7] = 90.0
    pose = forward_kinematics(BODY, SIDE, q)
    assert_allclose(J(pose, "ankle_l")[0], hip + [0.245 * H, -0.246 * H, 0.0], atol=1e-12)
    assert pose.stance[0] == 1


def test_elbow_flexion_bends_the_forearm_forwards():
    q = np.zeros(9)
    q[3] = 90.0  # elbow_l
    pose = forward_kinematics(BODY, DIAG, q)
    f = DIAG.forward
    assert_allclose(J(pose, "wrist_l")[0] - J(pose, "elbow_l")[0], 0.146 * H * f, atol=1e-12)


def test_pelvis_height_rule_and_stance_leg():
    # left thigh forward 30°, knee 0; right thigh back 20°, knee 40°
    q = np.array([0.0, 0, 0, 0, 0, 30.0, -20.0, 0.0, 40.0])
    pose = forward_kinematics(BODY, DIAG, q)
    drop_l = 0.245 * H * np.cos(np.radians(30)) + 0.246 * H * np.cos(np.radians(30))
    drop_r = 0.245 * H * np.cos(np.radians(20)) + 0.246 * H * np.cos(np.radians(60))
    assert drop_l > drop_r
    assert_allclose(pose.pelvis_height, [0.039 * H + drop_l])
    assert pose.stance[0] == 0
    # the stance ankle is on the floor, the other above it
    assert_allclose(J(pose, "ankle_l")[0, 1], 0.039 * H, atol=1e-12)
    assert J(pose, "ankle_r")[0, 1] > 0.039 * H
    h, st = pelvis_height(BODY, [[30.0, -20.0]], [[0.0, 40.0]])
    assert_allclose(h, pose.pelvis_height)
    assert st[0] == 0


def test_forward_kinematics_is_vectorised_and_radians_work():
    rng = np.random.default_rng(1)
    q = rng.uniform(-40, 40, (50, 9))
    q[:, 7:9] = np.abs(q[:, 7:9])
    many = forward_kinematics(BODY, DIAG, q)
    for i in (0, 17, 49):
        one = forward_kinematics(BODY, DIAG, q[i])
        assert_allclose(many.joints[i], one.joints[0])
    qr = q.copy()
    qr[:, 1:] = np.radians(qr[:, 1:])
    assert_allclose(forward_kinematics(BODY, DIAG, qr, degrees=False).joints, many.joints)
    # every stance ankle touches the floor
    idx = np.where(many.stance == 0, joint_index("ankle_l"), joint_index("ankle_r"))
    assert_allclose(many.joints[np.arange(50), idx, 1], 0.039 * H, atol=1e-12)


def test_bad_params_are_rejected():
    with pytest.raises(ValueError, match="params"):
        forward_kinematics(BODY, SIDE, np.zeros(8))
    with pytest.raises(ValueError, match="joint"):
        joint_index("toe")


def test_sagittal_round_trip():
    pts = np.array([[0.6, 1.0, 0.8], [3.0, 0.5, 4.0]])
    s = to_sagittal(DIAG, pts)
    assert_allclose(s, [[1.0, 1.0], [5.0, 0.5]])
    assert_allclose(from_sagittal(DIAG, s), pts)
    back = from_sagittal(DIAG, [[2.0, 0.0]], lateral=1.0)
    assert_allclose(back, [[1.2 + 0.8, 0.0, 1.6 - 0.6]])  # left = up × f = (0.8, 0, -0.6)


def test_leg_ik_round_trip_fk_ik_fk():
    rng = np.random.default_rng(2)
    n = 500
    q = np.zeros((n, 9))
    q[:, 0] = rng.uniform(-2, 2, n)
    q[:, 5:7] = rng.uniform(-60, 80, (n, 2))
    q[:, 7:9] = rng.uniform(0.5, 120, (n, 2))
    pose = forward_kinematics(BODY, DIAG, q)
    for side, (hj, aj) in enumerate((("hip_l", "ankle_l"), ("hip_r", "ankle_r"))):
        ik = leg_ik(BODY, J(pose, hj), J(pose, aj), walk=DIAG)
        assert ik.reachable.all()
        assert_allclose(ik.hip, q[:, 5 + side], atol=1e-6)
        assert_allclose(ik.knee, q[:, 7 + side], atol=1e-6)
        q2 = q.copy()
        q2[:, 5 + side], q2[:, 7 + side] = ik.hip, ik.knee
        assert np.max(np.abs(forward_kinematics(BODY, DIAG, q2).joints - pose.joints)) <= 1e-6


def test_leg_ik_picks_the_knee_forward_solution():
    # hip at 0.9 m, ankle straight below at 0.6 m: knee bends, knee ahead of the line
    ik = leg_ik(BODY, [0.0, 0.9], [0.0, 0.3])
    assert ik.reachable and ik.knee > 0 and ik.hip > 0
    knee_x = BODY.thigh_length * np.sin(np.radians(ik.hip))
    assert knee_x > 0


def test_unreachable_target_gives_extended_leg_pointing_at_it():
    target = np.array([[1.0, 0.2], [0.0, 0.9 - 2.0]])
    ik = leg_ik(BODY, [[0.0, 0.9], [0.0, 0.9]], target)
    assert not ik.reachable.any()
    assert_allclose(ik.knee, [0.0, 0.0])
    assert_allclose(ik.hip, [np.degrees(np.arctan2(1.0, 0.7)), 0.0])
    # a target inside |thigh − shank| cannot be reached either
    tiny = leg_ik(BODY, [0.0, 0.9], [0.0, 0.9])
    assert not tiny.reachable
    assert_allclose(tiny.knee, 180.0)


def test_leg_ik_world_points_need_the_walk_line():
    with pytest.raises(ValueError, match="walk"):
        leg_ik(BODY, [0.0, 0.9, 0.0], [0.0, 0.1, 0.0])
