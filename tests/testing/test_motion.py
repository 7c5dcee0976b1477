"""Ground-truth motion: gait curves, body-model kinematics, BVH reading, mocap."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.camera import WalkLine
from walkswap.errors import InputError
from walkswap.testing import motion as M

H = 1.75
WALK_X = WalkLine(origin=(0.0, 0.0, 0.0), direction=(1.0, 0.0, 0.0))
MOCAP = (Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata" / "mocap"
         / "cmu_02_01_walk.bvh")


def mocap_path():
    if not MOCAP.is_file():
        pytest.skip("real material not available: ../shared/realdata/mocap/"
                    "cmu_02_01_walk.bvh is absent")
    return MOCAP


def one_cycle(cadence_spm=120.0, fps=100.0):
    """Curves sampled so one gait cycle is exactly 100 frames (cadence 120 = 1 cycle/s)."""
    return M.walking_curves(401, fps=fps, cadence_spm=cadence_spm, height_m=H)


# -- forward kinematics against hand-computed poses -------------------------

def test_standing_pose_has_the_body_model_heights():
    p = np.zeros((1, 9))
    p[0, 0] = 2.0
    j = M.forward_kinematics(p, height_m=H, walk=WALK_X)
    # left = up x forward = y x x = -z
    assert_allclose(j["pelvis"][0], [2.0, 0.530 * H, 0.0], atol=1e-12)
    assert_allclose(j["hip_l"][0], [2.0, 0.530 * H, -0.05 * H], atol=1e-12)
    assert_allclose(j["knee_r"][0], [2.0, 0.285 * H, 0.05 * H], atol=1e-12)
    assert_allclose(j["ankle_l"][0], [2.0, 0.039 * H, -0.05 * H], atol=1e-12)
    assert_allclose(j["toe_l"][0], [2.0 + 0.110 * H, 0.0, -0.05 * H], atol=1e-12)
    assert_allclose(j["shoulder_r"][0], [2.0, 0.818 * H, 0.1295 * H], atol=1e-12)
    assert_allclose(j["wrist_l"][0], [2.0, (0.818 - 0.186 - 0.146) * H, -0.1295 * H],
                    atol=1e-12)
    assert_allclose(j["neck"][0], [2.0, 0.818 * H, 0.0], atol=1e-12)
    assert_allclose(j["head"][0], [2.0, (0.818 + 0.117) * H, 0.0], atol=1e-12)
    assert set(j) == set(M.JOINT_NAMES)


def test_bent_leg_and_arm():
    # left hip flexed 90 and knee 90: thigh horizontal forward, shank hanging
    # down; the right leg straight is the stance leg and sets the pelvis height
    p = np.zeros((1, 9))
    p[0, [5, 7]] = 90.0
    p[0, 1] = 90.0  # left upper arm horizontal forward
    p[0, 3] = 90.0  # elbow flexed 90: forearm pointing up
    j = M.forward_kinematics(p, height_m=H, walk=WALK_X)
    hip = j["hip_l"][0]
    assert_allclose(hip[1], 0.530 * H)
    assert_allclose(j["knee_l"][0], hip + [0.245 * H, 0, 0], atol=1e-12)
    assert_allclose(j["ankle_l"][0], hip + [0.245 * H, -0.246 * H, 0], atol=1e-12)
    sh = j["shoulder_l"][0]
    assert_allclose(j["elbow_l"][0], sh + [0.186 * H, 0, 0], atol=1e-12)
    assert_allclose(j["wrist_l"][0], sh + [0.186 * H, 0.146 * H, 0], atol=1e-12)
    assert M.stance_from_params(p, height_m=H) == ("right",)


def test_walk_direction_rotates_the_body():
    walk = WalkLine(origin=(1.0, 0.0, 2.0), direction=(0.0, 0.0, -1.0))
    p = np.zeros((1, 9))
    p[0, 0] = 0.5
    p[0, 5] = 30.0
    j = M.forward_kinematics(p, height_m=H, walk=walk)
    # forward = -z, left = y x (-z) = -x
    assert_allclose(j["pelvis"][0, [0, 2]], [1.0, 1.5], atol=1e-12)
    assert_allclose(j["hip_l"][0, 0], 1.0 - 0.05 * H, atol=1e-12)
    knee_offset = j["knee_l"][0] - j["hip_l"][0]
    assert_allclose(knee_offset, [0.0, -0.245 * H * math.cos(math.radians(30)),
                                  -0.245 * H * math.sin(math.radians(30))], atol=1e-12)


def test_position_from_angles_plants_the_stance_foot():
    # the left leg (straight) sweeps from +20 to -20 deg while the right knee
    # is bent 60 deg (so the left leg stays the stance leg): the body advances
    # by the leg's sweep, (thigh + shank) * (sin 20 - sin -20)
    m = 201
    a = np.zeros((m, 8))
    a[:, 4] = np.linspace(20, -20, m)
    a[:, 5] = 10.0
    a[:, 7] = 60.0
    q = M.position_from_angles(a, height_m=H, q_start=1.0)
    assert_allclose(q[-1] - q[0], 0.491 * H * 2 * math.sin(math.radians(20)), rtol=1e-12)
    p = np.concatenate([q[:, None], a], axis=1)
    j = M.forward_kinematics(p, height_m=H, walk=WALK_X)
    assert set(M.stance_from_params(p, height_m=H)) == {"left"}
    assert_allclose(j["ankle_l"], np.broadcast_to(j["ankle_l"][0], (m, 3)), atol=1e-12)


def test_footholds_from_joints():
    ankle_l = np.array([[0, 0.07, 0], [0, 0.07, 0], [1, 0.2, 0], [1.5, 0.07, 0.1]])
    ankle_r = np.array([[5, 0.2, 0], [0.7, 0.07, 0.2], [0.7, 0.07, 0.2], [0.7, 0.2, 0.2]])
    got = M.footholds_from_joints({"ankle_l": ankle_l, "ankle_r": ankle_r},
                                  ["left", "right", "right", "left"], [10, 11, 12, 13])
    assert got == [
        {"foot": "left", "frame_on": 10, "frame_off": 10, "position": [0.0, 0.0, 0.0]},
        {"foot": "right", "frame_on": 11, "frame_off": 12, "position": [0.7, 0.0, 0.2]},
        {"foot": "left", "frame_on": 13, "frame_off": 13, "position": [1.5, 0.0, 0.1]},
    ]


def test_dominant_period_of_a_known_signal():
    t = np.arange(500)
    x = np.sin(2 * np.pi * t / 37.5) + 0.3 * np.sin(4 * np.pi * t / 37.5 + 1)
    assert abs(M.dominant_period(x) - 37.5) < 0.2


def test_params_checks():
    with pytest.raises(ValueError, match="params"):
        M.forward_kinematics(np.zeros((3, 8)), height_m=H, walk=WALK_X)
    with pytest.raises(ValueError, match="height_m"):
        M.stance_from_params(np.zeros((3, 9)), height_m=-1)
    with pytest.raises(ValueError, match="n_frames"):
        M.walking_curves(0, fps=25, height_m=H)
    with pytest.raises(ValueError, match="fps"):
        M.walking_curves(10, fps=0, height_m=H)


# -- analytic gait curves ---------------------------------------------------

def test_curve_ranges_are_textbook_gait():
    p = one_cycle()
    c = p[100:200]  # one whole cycle starting at left heel strike
    hip, knee = c[:, 5], c[:, 7]
    assert 23 <= hip.max() <= 30 and -13 <= hip.min() <= -7
    assert 30 <= hip.max() - hip.min() <= 40
    # knee: a small stance peak in the first 30 % and the swing peak near 70-80 %
    assert 12 <= knee[:30].max() <= 20
    assert 55 <= knee.max() <= 70 and 65 <= np.argmax(knee) <= 80
    assert knee.min() >= 0 and knee.min() <= 6
    shoulder, elbow = c[:, 1], c[:, 3]
    assert 12 <= shoulder.max() <= 22 and -22 <= shoulder.min() <= -12
    assert elbow.min() >= 8 and 25 <= elbow.max() <= 35


def test_left_and_right_are_half_a_cycle_apart():
    p = one_cycle()
    for left, right in ((5, 6), (7, 8), (1, 2), (3, 4)):
        assert_allclose(p[50:350, right], p[100:400, left], atol=1e-9)
        assert_allclose(p[:300, left], p[100:400, left], atol=1e-9)  # and periodic


def test_arms_swing_against_the_same_side_leg():
    c = one_cycle()[100:200]
    assert np.corrcoef(c[:, 1], c[:, 5])[0, 1] < -0.8
    assert np.corrcoef(c[:, 2], c[:, 6])[0, 1] < -0.8


def test_curves_are_not_simple_sinusoids():
    c = one_cycle()[100:200]
    knee = c[:, 7] - c[:, 7].mean()
    spectrum = np.abs(np.fft.rfft(knee)) ** 2
    assert spectrum[1] / spectrum.sum() < 0.8
    # the hip extends through the long stance and flexes in the short swing:
    # from its minimum to its maximum takes well under half a cycle
    hip = c[:, 5]
    rise = (np.argmax(hip) - np.argmin(hip)) % 100
    assert 25 <= rise <= 42
    # the knee flexes twice per cycle (loading response and swing)
    knee = c[:, 7]
    peaks = [i for i in range(100) if knee[i] > knee[i - 1] and knee[i] >= knee[(i + 1) % 100]]
    assert len(peaks) == 2


@pytest.mark.parametrize("cadence", [90.0, 110.0, 130.0])
def test_cadence_and_speed(cadence):
    fps = 50.0
    p = M.walking_curves(400, fps=fps, cadence_spm=cadence, height_m=H)
    period_s = M.dominant_period(p[:, 5]) / fps
    assert_allclose(120.0 / period_s, cadence, rtol=0.01)
    speed = np.diff(p[:, 0]) * fps
    assert speed.min() > 0.5 * speed.mean()  # never stands still
    # the textbook angles give a stride of ~0.68 H: 1.09 m/s at 110 spm for 1.75 m
    assert_allclose(speed.mean(), 0.68 * H * cadence / 120.0, rtol=0.05)
    assert 0.8 < speed.mean() / (cadence / 110.0) < 1.4


def test_stride_is_reached():
    fps = 25.0
    p = M.walking_curves(221, fps=fps, cadence_spm=110.0, height_m=H, stride_m=1.45)
    cycles = (len(p) - 1) / fps * 110.0 / 120.0
    # mean advance per cycle over whole cycles (221 frames = 8.8 s = 8.07 cycles)
    assert_allclose((p[-1, 0] - p[0, 0]) / cycles, 1.45, rtol=0.02)
    with pytest.raises(ValueError, match="stride_m"):
        M.walking_curves(50, fps=fps, height_m=H, stride_m=9.0)


def test_rng_gives_a_small_asymmetry_and_phase_shifts():
    base = M.walking_curves(200, fps=25, height_m=H)
    a = M.walking_curves(200, fps=25, height_m=H, rng=np.random.default_rng(3))
    b = M.walking_curves(200, fps=25, height_m=H, rng=np.random.default_rng(3))
    assert_allclose(a, b)
    diff = np.abs(a[:, 1:] - base[:, 1:])
    assert 0.1 < diff.max() < 8.0
    shifted = M.walking_curves(200, fps=25, height_m=H, phase=0.5)
    assert_allclose(shifted[:, 5], base[:, 6], atol=1e-9)


def test_curves_keep_the_stance_foot_planted():
    p = M.walking_curves(150, fps=25, height_m=H)
    j = M.forward_kinematics(p, height_m=H, walk=WALK_X)
    stance = M.stance_from_params(p, height_m=H)
    footholds = M.footholds_from_joints(j, stance, range(150))
    assert len(footholds) >= 9
    for a, b in zip(footholds, footholds[1:]):
        assert a["foot"] != b["foot"]
        assert b["position"][0] > a["position"][0] + 0.3  # steps forward
    for fh in footholds:
        side = "ankle_l" if fh["foot"] == "left" else "ankle_r"
        ankle = j[side][fh["frame_on"]:fh["frame_off"] + 1]
        assert np.abs(ankle[:, [0, 2]] - ankle[0, [0, 2]]).max() < 0.01
        assert_allclose(ankle[:, 1], 0.039 * H, atol=1e-9)


# -- BVH ----------------------------------------------------------------------

TINY_BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Arm
  {
    OFFSET 0 2 0
    CHANNELS 2 Zrotation Xrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 0 0 0 0 0
0 0 0 90 0 0 90 90
"""


def test_bvh_forward_kinematics_by_hand(tmp_path):
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY_BVH)
    bvh = M.read_bvh(path)      # walkswap.tracks.bvh's reader, as mocap_motion uses it
    assert bvh.names == ("Hips", "Arm")
    assert bvh.parents == (-1, 0)
    assert_allclose(bvh.end_sites["Arm"], [1, 0, 0])
    assert bvh.frame_time == 0.5 and bvh.n_frames == 2
    pos = bvh.trajectories()    # every frame at once (mocap_motion's forward kinematics)
    ends = [bvh.world_positions(k, end_sites=True)["Arm.end"] for k in (0, 1)]
    assert_allclose(pos["Hips"], [[1, 2, 3], [0, 0, 0]], atol=1e-12)
    # frame 0: no rotation
    assert_allclose(pos["Arm"][0], [1, 4, 3], atol=1e-12)
    assert_allclose(ends[0], [2, 4, 3], atol=1e-12)
    # frame 1: root Rz(90) maps the arm offset (0,2,0) to (-2,0,0); the arm's
    # own Rz(90) Rx(90) (left to right as listed) maps (1,0,0) to (0,1,0),
    # then the root's Rz(90) to (-1,0,0)
    assert_allclose(pos["Arm"][1], [-2, 0, 0], atol=1e-12)
    assert_allclose(ends[1], [-3, 0, 0], atol=1e-12)


def test_bvh_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        M.read_bvh(tmp_path / "missing.bvh")
    bad = tmp_path / "bad.bvh"
    bad.write_text(TINY_BVH.replace("Frames: 2", "Frames: 5"))
    with pytest.raises(InputError, match="bad.bvh.*expected 5 frames"):
        M.read_bvh(bad)
    bad.write_text("hello")
    with pytest.raises(InputError, match="bad.bvh.*expected 'HIERARCHY', got 'hello'"):
        M.read_bvh(bad)


def test_mocap_needs_the_cmu_skeleton(tmp_path):
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY_BVH)
    with pytest.raises(InputError, match="CMU skeleton"):
        M.mocap_motion(path, fps=25, height_m=H)


# -- real mocap -------------------------------------------------------------------

@pytest.mark.realdata
def test_mocap_gait_facts():
    fps = 60.0
    p = M.mocap_motion(mocap_path(), fps=fps, height_m=H)
    assert 160 <= len(p) <= 180  # 2.85 s at 60 fps
    for hip, knee in ((5, 7), (6, 8)):
        assert 30 <= p[:, hip].max() - p[:, hip].min() <= 50
        assert 50 <= p[:, knee].max() <= 75
    period = M.dominant_period(p[:, 5] - p[:, 6]) / fps
    assert 90 <= 120.0 / period <= 130  # cadence, steps per minute
    # left and right in anti-phase
    assert np.corrcoef(p[:, 5], p[:, 6])[0, 1] < -0.5
    half = int(round(period * fps / 2))
    n = len(p) - half
    assert np.corrcoef(p[:n, 5], p[half:half + n, 6])[0, 1] > 0.8
    # the arms swing against the same-side leg
    assert np.corrcoef(p[:, 2], p[:, 6])[0, 1] < -0.3
    assert np.all(p[:, 3:5] >= 0) and np.all(p[:, 7:9] >= 0)


@pytest.mark.realdata
def test_mocap_position_keeps_feet_planted_and_matches_the_take():
    fps = 25.0
    stance_q = M.mocap_motion(mocap_path(), fps=fps, height_m=H)
    root_q = M.mocap_motion(mocap_path(), fps=fps, height_m=H, position="root")
    assert_allclose(stance_q[:, 1:], root_q[:, 1:], atol=1e-9)
    speed_stance = stance_q[-1, 0] / (len(stance_q) - 1) * fps
    speed_root = root_q[-1, 0] / (len(root_q) - 1) * fps
    # the real walker's root is 1.2-1.4 m/s; the body model has no foot roll
    # and no double support, so the planted-foot position is a little slower
    assert 1.1 <= speed_root <= 1.5
    assert 0.7 <= speed_stance / speed_root <= 1.05
    assert np.all(np.diff(stance_q[:, 0]) > 0)
    j = M.forward_kinematics(stance_q, height_m=H, walk=WALK_X)
    stance = M.stance_from_params(stance_q, height_m=H)
    for fh in M.footholds_from_joints(j, stance, range(len(stance))):
        side = "ankle_l" if fh["foot"] == "left" else "ankle_r"
        ankle = j[side][fh["frame_on"]:fh["frame_off"] + 1]
        assert np.abs(ankle[:, [0, 2]] - ankle[0, [0, 2]]).max() < 0.01


@pytest.mark.realdata
def test_mocap_extension_repeats_whole_cycles_smoothly():
    fps = 25.0
    short = M.mocap_motion(mocap_path(), fps=fps, height_m=H)
    long = M.mocap_motion(mocap_path(), fps=fps, height_m=H, n_frames=200)  # 8 s > 2.9 s
    assert_allclose(long[:len(short) - 1, 1:], short[:-1, 1:], atol=1e-9)
    step_orig = np.abs(np.diff(short[:, 1:], axis=0)).max(axis=0)
    step_long = np.abs(np.diff(long[:, 1:], axis=0)).max(axis=0)
    assert np.all(step_long <= 1.3 * step_orig + 1.0)
    # still periodic walking with the take's cadence
    period = M.dominant_period(long[:, 5] - long[:, 6]) / fps
    assert 90 <= 120.0 / period <= 130
    assert np.all(np.diff(long[:, 0]) > 0)


@pytest.mark.realdata
def test_mocap_cadence_and_window():
    path = mocap_path()
    fps = 50.0
    fast = M.mocap_motion(path, fps=fps, height_m=H, cadence_spm=130.0, n_frames=300)
    period = M.dominant_period(fast[:, 5] - fast[:, 6]) / fps
    assert_allclose(120.0 / period, 130.0, rtol=0.03)
    late = M.mocap_motion(path, fps=fps, height_m=H, start_s=1.0, n_frames=20)
    full = M.mocap_motion(path, fps=fps, height_m=H)
    assert_allclose(late[:, 1:], full[50:70, 1:], atol=1e-9)
    with pytest.raises(ValueError, match="start_s"):
        M.mocap_motion(path, fps=fps, height_m=H, start_s=10.0)
