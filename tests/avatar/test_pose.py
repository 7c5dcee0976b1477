"""Posing and leg normalisation: every avatar joint lands on the tracked joint."""

from __future__ import annotations

import numpy as np
import pytest
from avatar_helpers import (H, LENGTH_FACTOR, expected_points, synthetic_track,
                            write_capsule_rig)
from numpy.testing import assert_allclose

from walkswap.avatar.pose import pose_avatar, posed_joints, segment_length, tracked_points
from walkswap.avatar.rig import load_rig
from walkswap.body import BodyModel


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    return load_rig(write_capsule_rig(tmp_path_factory.mktemp("rig")))


def test_every_avatar_joint_lands_on_the_tracked_joint(rig):
    track = synthetic_track()
    checked = 0
    for i in range(len(track.frames)):
        expected = expected_points(track, i)
        for part, joints in posed_joints(rig, track, i).items():
            assert len(joints) == 2, part  # pivot and segment end
            for name, p in joints.items():
                assert_allclose(p, expected[name], atol=1e-3, err_msg=f"{part} {name} row {i}")
                checked += 1
    assert checked == len(track.frames) * 2 * len(rig.parts)


def test_segments_are_rescaled_to_the_tracked_lengths(rig):
    track = synthetic_track()
    segs = track.body["segments"]
    b = BodyModel(H)
    # the rig is modelled short; the track's lengths are the body model's
    assert_allclose(rig.parts["thigh_l"].length, LENGTH_FACTOR * b.thigh_length)
    for part, key in (("thigh_l", "thigh"), ("shank_r", "shank"), ("upper_arm_l", "upper_arm"),
                      ("forearm_r", "forearm"), ("torso", "torso")):
        assert_allclose(segment_length(track, part), segs[key], atol=1e-9)
        m = dict((p.name, m) for p, m in pose_avatar(rig, track, 3))[part]
        p = rig.parts[part]
        # the mesh's extent along its axis grows by tracked / modelled length
        axis_world = m[:3, :3] @ p.axis
        assert_allclose(np.linalg.norm(axis_world), segs[key] / p.length, rtol=1e-9)
        # and its girth (the lateral axis) is unchanged: axial scaling
        assert_allclose(np.linalg.norm(m[:3, :3] @ [1.0, 0.0, 0.0]), 1.0, rtol=1e-9)


def test_parts_rotate_about_the_lateral_axis_only(rig):
    track = synthetic_track()
    left = track.setup.walk.left
    for part, m in pose_avatar(rig, track, 7):
        # the mesh's +x stays the walker's left: no twist, no roll
        x = m[:3, :3] @ [1.0, 0.0, 0.0]
        assert_allclose(x / np.linalg.norm(x), left, atol=1e-9, err_msg=part.name)


def test_unfitted_frame_poses_nothing(rig):
    import dataclasses

    track = synthetic_track()
    params = np.array(track.params)
    params[2] = np.nan
    reasons = list(track.reasons)
    reasons[2] = "no person"
    scores = np.array(track.scores)
    scores[2] = 0.0
    gappy = dataclasses.replace(track, params=params, reasons=tuple(reasons), scores=scores)
    assert pose_avatar(rig, gappy, 2) == []
    assert tracked_points(gappy, 2) is None
    assert len(pose_avatar(rig, gappy, 3)) == len(rig.parts)
    with pytest.raises(IndexError, match="frame_index"):
        pose_avatar(rig, gappy, len(track.frames))
