"""BVH export (walkswap.tracks.bvh): reader, conventions, round trip, real clients."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from export_helpers import (BLENDER_DUMP_POSES, DIAGONAL_DEG, FIRST, FPS, H, N_FRAMES,
                            build_track, run_blender, standard_track, walker_shot)
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.errors import InputError
from walkswap.tracks import PARAM_NAMES
from walkswap.tracks.bvh import (JOINT_CHANNELS, MOCAP_NAMES, ROOT_CHANNELS, SKELETON,
                                 read_bvh, skeleton_motion, track_to_bvh, write_bvh)

TOL_DEG = 0.01        # joint angles written vs. the params
TOL_ROOT_CM = 0.01    # 0.1 mm
TOL_JOINT_CM = 0.1    # 1 mm
CHECKED_JOINTS = ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
                  "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r",
                  "neck", "head")


def P(track, name):
    return track.params[:, PARAM_NAMES.index(name)]


# -- the reader, on hand-built files ---------------------------------------------

TWO_JOINTS = """HIERARCHY
ROOT base
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT tip
  {
    OFFSET 0 0 2
    CHANNELS 3 Xrotation Yrotation Zrotation
    End Site
    {
      OFFSET 0 3 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
10 20 30 90 0 90 90 0 0
1 2 3 0 0 0 0 0 0
"""


def test_reader_parses_the_hierarchy():
    b = read_bvh(TWO_JOINTS)
    assert b.names == ("base", "tip")
    assert b.parents == (-1, 0)
    assert b.channels == (ROOT_CHANNELS, ("Xrotation", "Yrotation", "Zrotation"))
    assert_allclose(b.offsets, [[0, 0, 0], [0, 0, 2]])
    assert_allclose(b.end_sites["tip"], [0, 3, 0])
    assert b.n_frames == 2
    assert b.frame_time == pytest.approx(0.04)
    assert_allclose(b.channel_values("tip")["Xrotation"], [90, 0])
    assert_allclose(b.channel_values("base")["Yposition"], [20, 2])


def test_reader_fk_applies_channels_left_to_right():
    b = read_bvh(TWO_JOINTS)
    # Frame 0 by hand: the root turns by Rz(90)·Ry(90).  Ry(90) takes the
    # tip's offset (0, 0, 2) to (2, 0, 0), Rz(90) that to (0, 2, 0): the tip
    # is at (10, 22, 30).  (The other order, Ry·Rz, would give (12, 20, 30).)
    # The tip's own Rx(90) turns its end site (0, 3, 0) into (0, 0, 3), which
    # the root's rotation takes to (0, 3, 0): the end site is at (10, 25, 30).
    w = b.world_positions(0, end_sites=True)
    assert_allclose(w["base"], [10, 20, 30], atol=1e-12)
    assert_allclose(w["tip"], [10, 22, 30], atol=1e-12)
    assert_allclose(w["tip.end"], [10, 25, 30], atol=1e-12)
    # Frame 1: no rotation, offsets add to the position.
    w = b.world_positions(1, end_sites=True)
    assert_allclose(w["tip"], [1, 2, 5], atol=1e-12)
    assert_allclose(w["tip.end"], [1, 5, 5], atol=1e-12)
    assert "tip.end" not in b.world_positions(1)
    with pytest.raises(IndexError, match="frame_index"):
        b.world_positions(2)


def test_reader_reads_files_and_names_them_in_errors(tmp_path):
    path = tmp_path / "two.bvh"
    path.write_text(TWO_JOINTS, encoding="utf-8")
    assert read_bvh(path).names == ("base", "tip")
    with pytest.raises(InputError, match="not found") as info:
        read_bvh(tmp_path / "missing.bvh")
    assert "missing.bvh" in str(info.value)
    bad = tmp_path / "short.bvh"
    bad.write_text(TWO_JOINTS.rsplit("\n", 2)[0] + "\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"expected 2 frames of 9 values \(18\), got 9"):
        read_bvh(bad)
    bad.write_text(TWO_JOINTS.replace("Xrotation Yrotation Zrotation", "Xrotation Yrotation "
                                      "Wrotation"), encoding="utf-8")
    with pytest.raises(InputError, match="unknown channel"):
        read_bvh(bad)


# -- the exported file -------------------------------------------------------------

def test_header_units_and_layout():
    track = standard_track("side")
    b = read_bvh(track_to_bvh(track))
    assert b.names == tuple(name for name, _ in SKELETON)
    assert b.parents[0] == -1
    assert b.channels[0] == ROOT_CHANNELS
    assert all(c == JOINT_CHANNELS for c in b.channels[1:])
    assert b.n_frames == N_FRAMES
    assert b.frame_time == pytest.approx(1 / FPS)
    # centimetres: offsets from docs/body-model.md's fractions of H = 1.75 m
    off = dict(zip(b.names, b.offsets))
    assert_allclose(off["pelvis"], [0, 0, 0])
    assert_allclose(off["hip_l"], [0.050 * H * 100, 0, 0])
    assert_allclose(off["hip_r"], [-0.050 * H * 100, 0, 0])
    assert_allclose(off["knee_l"], [0, -0.245 * H * 100, 0])
    assert_allclose(off["ankle_r"], [0, -0.246 * H * 100, 0])
    assert_allclose(off["elbow_l"], [0, -0.186 * H * 100, 0])
    assert_allclose(off["wrist_r"], [0, -0.146 * H * 100, 0])
    assert_allclose(off["head"], [0, 0.117 * H * 100, 0])
    assert_allclose(off["spine"][1] + off["shoulder_l"][1], (0.818 - 0.530) * H * 100)
    assert_allclose(off["shoulder_l"][0], 0.259 / 2 * H * 100)
    assert_allclose(b.end_sites["ankle_l"], [0, -0.039 * H * 100, 0.110 * H * 100])


@pytest.mark.parametrize("kind", ["side", "diagonal"])
def test_channel_values_round_trip(kind):
    track = standard_track(kind)
    b = read_bvh(track_to_bvh(track))
    for side in "lr":
        hip, knee = P(track, f"hip_{side}"), P(track, f"knee_{side}")
        # flexion about the walker's left axis (+X): forward is negative
        assert_allclose(b.channel_values(f"hip_{side}")["Xrotation"], -hip, atol=TOL_DEG)
        assert_allclose(b.channel_values(f"knee_{side}")["Xrotation"], knee, atol=TOL_DEG)
        assert_allclose(b.channel_values(f"ankle_{side}")["Xrotation"], hip - knee,
                        atol=TOL_DEG)
        assert_allclose(b.channel_values(f"shoulder_{side}")["Xrotation"],
                        -P(track, f"shoulder_{side}"), atol=TOL_DEG)
        assert_allclose(b.channel_values(f"elbow_{side}")["Xrotation"],
                        -P(track, f"elbow_{side}"), atol=TOL_DEG)
    for name in b.names[1:]:
        ch = b.channel_values(name)
        assert_array_equal(ch["Zrotation"], 0.0)
        assert_array_equal(ch["Yrotation"], 0.0)
    root = b.channel_values("pelvis")
    # heading: rest facing +Z turned onto the walk; +X is 90°, the diagonal
    # walk (cos 35°, 0, -sin 35°) is 90° + 35°
    heading = 90.0 if kind == "side" else 90.0 + DIAGONAL_DEG
    assert_allclose(root["Yrotation"], heading, atol=1e-6)
    assert_array_equal(root["Zrotation"], 0.0)
    assert_array_equal(root["Xrotation"], 0.0)
    pos = np.stack([root["Xposition"], root["Yposition"], root["Zposition"]], axis=1)
    assert_allclose(pos, track.joints3d["pelvis"] * 100, atol=TOL_ROOT_CM)


@pytest.mark.parametrize("kind", ["side", "diagonal"])
def test_bvh_forward_kinematics_reproduces_the_joints(kind):
    track = standard_track(kind)
    b = read_bvh(track_to_bvh(track))
    for k in range(b.n_frames):
        w = b.world_positions(k)
        for name in CHECKED_JOINTS:
            assert_allclose(w[name], track.joints3d[name][k] * 100, atol=TOL_JOINT_CM,
                            err_msg=f"{kind} walk, {name}, BVH frame {k}")


def test_foot_end_site_is_the_flat_toe():
    # the synthetic shot's own toe (ground truth, docs/body-model.md): the
    # ankle's rotation keeps the foot flat whatever the leg does
    shot = walker_shot()
    b = read_bvh(track_to_bvh(standard_track("side")))
    for k in range(b.n_frames):
        w = b.world_positions(k, end_sites=True)
        assert_allclose(w["ankle_l.end"], shot.joints3d["toe_l"][k] * 100, atol=TOL_JOINT_CM)
        assert_allclose(w["ankle_r.end"], shot.joints3d["toe_r"][k] * 100, atol=TOL_JOINT_CM)


def test_mocap_names():
    track = standard_track("diagonal")
    b = read_bvh(track_to_bvh(track, naming="mocap"))
    assert b.names[:4] == ("Hips", "LeftUpLeg", "LeftLeg", "LeftFoot")
    assert set(b.names) == set(MOCAP_NAMES.values())
    w = b.world_positions(7)
    assert_allclose(w["LeftLeg"], track.joints3d["knee_l"][7] * 100, atol=TOL_JOINT_CM)
    assert_allclose(w["RightHand"], track.joints3d["wrist_r"][7] * 100, atol=TOL_JOINT_CM)
    with pytest.raises(ValueError, match="naming"):
        track_to_bvh(track, naming="maya")


def test_write_bvh_writes_atomically_and_reports_frames(tmp_path):
    track = standard_track("side")
    path = tmp_path / "shot.bvh"
    motion = write_bvh(path, track)
    assert path.read_text(encoding="utf-8") == track_to_bvh(track)
    assert motion.frames[0] == FIRST and motion.n_frames == N_FRAMES
    assert [p.name for p in tmp_path.iterdir()] == ["shot.bvh"]


def test_golden_tracks_file_exports_its_joints():
    # the version-1 golden file: joints3d as written there, third frame unfitted
    from pathlib import Path

    from walkswap.tracks import read_tracks

    track = read_tracks(Path(__file__).resolve().parent / "golden" / "tracks-v1.json")
    b = read_bvh(track_to_bvh(track))
    assert b.n_frames == 3
    for k in (0, 1):
        w = b.world_positions(k)
        for name in ("pelvis", "head"):
            assert_allclose(w[name], track.joints3d[name][k] * 100, atol=TOL_JOINT_CM)
    assert_array_equal(b.motion[2], b.motion[1])


def test_missing_optional_segments_use_the_standard_body():
    good = standard_track("side")
    segs = {k: good.body["segments"][k] for k in ("thigh", "shank", "upper_arm", "forearm")}
    track = replace(good, body={"height_m": H, "segments": segs})
    b = read_bvh(track_to_bvh(track))
    w = b.world_positions(5)
    for name in ("shoulder_r", "wrist_l", "head", "ankle_l"):
        assert_allclose(w[name], good.joints3d[name][5] * 100, atol=TOL_JOINT_CM)


# -- unfitted frames and gaps --------------------------------------------------------

def test_unfitted_frames_hold_the_last_fitted_pose():
    good = standard_track("side")
    params = np.array(good.params)
    params[[0, 1, 8, 9, 10]] = np.nan      # leading and middle unfitted frames
    params[14, PARAM_NAMES.index("elbow_l")] = np.nan   # a hidden elbow
    scores = np.where(np.all(np.isnan(params), axis=1), 0.0, 1.0)
    reasons = tuple("no person" if s == 0 else None for s in scores)
    track = replace(good, params=params, scores=scores, reasons=reasons)
    b = read_bvh(track_to_bvh(track))
    assert b.n_frames == N_FRAMES
    m = b.motion
    assert_array_equal(m[0], m[2])
    assert_array_equal(m[1], m[2])
    for k in (8, 9, 10):
        assert_array_equal(m[k], m[7])
    # frame 14: only the left elbow holds frame 13's value
    cols = {name: i for i, name in enumerate(b.names)}
    elbow = 6 + 3 * (cols["elbow_l"] - 1) + 1        # its Xrotation column
    assert m[14, elbow] == m[13, elbow]
    assert_allclose(m[14, elbow], -good.params[13, PARAM_NAMES.index("elbow_l")],
                    atol=TOL_DEG)
    other = np.ones(m.shape[1], bool)
    other[elbow] = False
    assert_array_equal(m[14, other], read_bvh(track_to_bvh(good)).motion[14, other])
    # a held frame is the fitted pose it holds, joints and all
    w = b.world_positions(9)
    for name in CHECKED_JOINTS:
        assert_allclose(w[name], good.joints3d[name][7] * 100, atol=TOL_JOINT_CM)
    assert skeleton_motion(track).held.tolist() == [k in (0, 1, 8, 9, 10, 14)
                                                    for k in range(N_FRAMES)]


def test_regular_frame_step_sets_the_frame_time():
    track = build_track(rows=np.arange(0, N_FRAMES, 2))   # tracked on every 2nd frame
    b = read_bvh(track_to_bvh(track))
    assert b.n_frames == N_FRAMES // 2
    assert b.frame_time == pytest.approx(2 / FPS)
    assert_allclose(b.world_positions(3)["knee_r"], track.joints3d["knee_r"][3] * 100,
                    atol=TOL_JOINT_CM)


def test_missing_frames_are_filled_on_the_frame_grid():
    rows = [0, 1, 2, 5, 6, 7]                          # plate frames 1004, 1005 missing
    track = build_track(rows=rows)
    motion = skeleton_motion(track)
    assert_array_equal(motion.frames, np.arange(FIRST, FIRST + 8))
    assert motion.held.tolist() == [False] * 3 + [True] * 2 + [False] * 3
    b = read_bvh(track_to_bvh(track))
    assert b.n_frames == 8 and b.frame_time == pytest.approx(1 / FPS)
    assert_array_equal(b.motion[3], b.motion[2])
    assert_array_equal(b.motion[4], b.motion[2])
    assert_allclose(b.world_positions(5)["ankle_l"], track.joints3d["ankle_l"][3] * 100,
                    atol=TOL_JOINT_CM)


def test_a_track_with_nothing_fitted_is_refused():
    good = standard_track("side")
    n = len(good)
    track = replace(good, params=np.full((n, 9), np.nan), scores=np.zeros(n),
                    reasons=("no person",) * n)
    with pytest.raises(InputError, match="no fitted frame"):
        track_to_bvh(track)


# -- other readers -------------------------------------------------------------------

def test_bvhio_agrees(tmp_path):
    bvhio = pytest.importorskip("bvhio", reason="bvhio is not installed (optional check)")
    track = standard_track("diagonal")
    path = tmp_path / "walk.bvh"
    write_bvh(path, track)
    if not hasattr(bvhio, "readAsHierarchy"):
        pytest.skip("this bvhio has no readAsHierarchy()")
    root = bvhio.readAsHierarchy(str(path))
    for k in (0, 11):
        root.loadPose(k)
        for joint, _index, _depth in root.layout():
            expected = track.joints3d[joint.Name][k] * 100
            assert_allclose(np.array(joint.PositionWorld), expected, atol=TOL_JOINT_CM,
                            err_msg=f"bvhio {joint.Name} frame {k}")


_BLENDER_SCRIPT = """
import builtins, bpy, json
# Debian's Blender 3.4 BVH importer opens the file with mode 'rU', which
# Python 3.11 removed: drop the 'U'
_open = builtins.open
def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", "") or "r", *args, **kwargs)
builtins.open = _open_without_u
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_anim.bvh(filepath={bvh!r}, global_scale=0.01, frame_start={first},
                        use_fps_scale=False, rotate_mode='NATIVE',
                        axis_forward='-Z', axis_up='Y')
arm = [o for o in bpy.data.objects if o.type == 'ARMATURE'][0]
out = {{"frame_range": list(arm.animation_data.action.frame_range), "frames": {{}}}}
""" + BLENDER_DUMP_POSES


@pytest.mark.slow
def test_blender_imports_the_bvh(tmp_path):
    track = standard_track("diagonal")
    bvh, out = tmp_path / "walk.bvh", tmp_path / "blender.json"
    write_bvh(bvh, track)
    frames = [FIRST, FIRST + 7, FIRST + N_FRAMES - 1]
    script = _BLENDER_SCRIPT.format(bvh=str(bvh), first=FIRST, frames=frames, out=str(out))
    got = run_blender(script, out)
    assert got["frame_range"] == [FIRST, FIRST + N_FRAMES - 1]
    walk = track.setup.walk
    for f in frames:
        k = track.frame_index(f)
        bones = got["frames"][str(f)]
        # Blender's axes from forward -Z, up Y: file (x, y, z) -> (x, -z, y)
        for name in ("knee_l", "ankle_r", "wrist_l", "head"):
            x, y, z = track.joints3d[name][k]
            assert_allclose(bones[name], [x, -z, y], atol=1e-3, err_msg=f"{name} frame {f}")
        # the left thigh's rotation at this frame: its angle from vertical in
        # the walking plane is the hip parameter
        thigh = np.subtract(bones["knee_l"], bones["hip_l"])
        thigh = np.array([thigh[0], thigh[2], -thigh[1]])        # back to walkswap axes
        angle = math.degrees(math.atan2(thigh @ walk.forward, -thigh[1]))
        assert angle == pytest.approx(P(track, "hip_l")[k], abs=0.05)
