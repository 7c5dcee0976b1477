import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.body import (BodyModel, Foothold, StepPlan, arm_swing, elbow_function,
                           estimate_gait_period, fit_periodic, forward_kinematics,
                           joint_index, limb_phase, min_jerk, swing_foot_trajectory)
from walkswap.camera import WalkLine

BODY = BodyModel(1.75)
WALK = WalkLine([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
MOCAP = Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata" / "mocap" / \
    "cmu_02_01_walk.bvh"


# -- gait period --------------------------------------------------------------------
@pytest.mark.parametrize("cycle_s", [0.8, 1.1, 1.45])
def test_gait_period_of_a_noisy_width_signal(cycle_s):
    fps = 25.0
    rng = np.random.default_rng(int(cycle_s * 100))
    t = np.arange(150) / fps
    step = cycle_s / 2
    # width: twice per cycle, left and right steps slightly different
    w = (40 + 12 * np.abs(np.sin(np.pi * t / step)) + 2 * np.sin(2 * np.pi * t / cycle_s)
         + rng.normal(0, 1.5, t.size))
    g = estimate_gait_period(w, fps=fps)
    assert abs(g.cycle_frames - cycle_s * fps) <= 0.02 * cycle_s * fps
    assert_allclose(g.step_frames, g.cycle_frames / 2)
    assert g.confidence > 0.5


def test_gait_period_survives_missing_frames():
    fps = 30.0
    rng = np.random.default_rng(7)
    t = np.arange(200) / fps
    knee = 30 + 25 * np.cos(2 * np.pi * t / 1.2) + rng.normal(0, 2, t.size)
    knee[20:45] = np.nan           # person hidden
    knee[rng.choice(200, 25, replace=False)] = np.nan
    g = estimate_gait_period(knee, fps=fps, signal_kind="cycle")
    assert abs(g.cycle_frames - 36.0) <= 0.7
    cycle, conf = g               # unpacks as (cycle_frames, confidence)
    assert conf > 0.7


def test_gait_period_without_periodicity_reports_none():
    g = estimate_gait_period(np.full(100, 3.0), fps=25.0)
    assert math.isnan(g.cycle_frames) and g.confidence == 0.0
    g = estimate_gait_period(np.full(100, np.nan), fps=25.0)
    assert math.isnan(g.cycle_frames)
    with pytest.raises(ValueError, match="fps"):
        estimate_gait_period(np.zeros(10), fps=0)
    with pytest.raises(ValueError, match="signal_kind"):
        estimate_gait_period(np.zeros(10), fps=25, signal_kind="steps")


# -- periodic walking functions ---------------------------------------------------------
def test_limb_phases_put_arms_in_anti_phase_to_the_same_side_leg():
    ph = np.array([0.0, 1.0])
    assert_allclose(limb_phase(ph, limb="leg_r") - limb_phase(ph, limb="leg_l"), np.pi)
    assert_allclose(limb_phase(ph, limb="arm_l") - limb_phase(ph, limb="leg_l"), np.pi)
    assert_allclose(limb_phase(ph, limb="arm_r"), limb_phase(ph, limb="leg_l"))
    with pytest.raises(ValueError, match="limb"):
        limb_phase(ph, limb="tail")


def test_arm_swing_and_elbow_functions_are_smooth_periodic():
    ph = np.linspace(0, 2 * np.pi, 9)
    a = arm_swing(ph, amplitude_deg=20, offset_deg=-5)
    assert_allclose(a[[0, 2, 4, 8]], [15.0, -5.0, -25.0, 15.0], atol=1e-12)
    a2 = arm_swing(ph, amplitude_deg=20, offset_deg=-5, harmonics=[(3.0, 0.0)])
    assert_allclose(a2 - a, 3.0 * np.cos(2 * ph), atol=1e-12)
    e = elbow_function(ph, mean_deg=30, amplitude_deg=15)
    assert e.min() >= 15.0 - 1e-12 and e.max() <= 45.0 + 1e-12
    with pytest.raises(ValueError, match="mean_deg"):
        elbow_function(ph, mean_deg=10, amplitude_deg=15)


def test_fit_periodic_recovers_known_coefficients_with_nans():
    ph = np.linspace(0, 6 * np.pi, 200)
    v = 4.0 + 10.0 * np.cos(ph + 0.3) + 2.0 * np.cos(2 * ph)
    v[::17] = np.nan
    fit = fit_periodic(ph, v, harmonics=2)
    assert_allclose([fit.offset, fit.amplitude, fit.phase_shift], [4.0, 10.0, 0.3], atol=1e-9)
    assert fit.residual_rms < 1e-9
    assert_allclose(arm_swing(ph, **fit.arm_swing_kwargs()), fit(ph), atol=1e-9)


# -- swing foot --------------------------------------------------------------------------
def test_swing_foot_trajectory_ends_clearance_and_zero_velocity():
    t = np.linspace(0, 1, 201)
    start, end = np.array([0.2, 0.07]), np.array([1.5, 0.07])
    p = swing_foot_trajectory(t, start, end, clearance_m=0.08)
    assert_allclose(p[0], start)
    assert_allclose(p[-1], end)
    assert_allclose(p[100], [0.85, 0.15])
    assert np.all(np.diff(p[:, 0]) >= 0)
    v = np.gradient(p, t, axis=0)
    assert_allclose(v[0], [0, 0], atol=0.05)
    assert_allclose(v[-1], [0, 0], atol=0.05)
    assert np.all(p[:, 1] >= 0.07 - 1e-12)
    assert_allclose(min_jerk([0.0, 0.5, 1.0]), [0.0, 0.5, 1.0])
    with pytest.raises(ValueError, match="t"):
        swing_foot_trajectory([1.5], start, end, clearance_m=0.1)


# -- step plans --------------------------------------------------------------------------
def regular_plan(n_steps=8):
    return StepPlan.regular(first_foot=0, first_position=0.0, step_length=0.7,
                            first_frame_on=0.0, cycle_frames=28.0, n_steps=n_steps)


def test_step_plan_validates_alternation_and_timing():
    with pytest.raises(ValueError, match="alternate"):
        StepPlan((Foothold(0, 0.0, 0, 16), Foothold(0, 0.7, 14, 30)))
    with pytest.raises(ValueError, match="frame_on"):
        StepPlan((Foothold(0, 0.0, 10, 16), Foothold(1, 0.7, 5, 30)))
    with pytest.raises(ValueError, match="lifted off"):
        StepPlan((Foothold(0, 0.0, 0, 40), Foothold(1, 0.7, 14, 30), Foothold(0, 1.4, 28, 50)))
    with pytest.raises(ValueError, match="frame_off"):
        Foothold(0, 0.0, 10, 5)
    plan = regular_plan(4)
    assert [h.foot for h in plan.footholds] == [0, 1, 0, 1]
    # 10 % double support: each foot stands for 60 % of the 28-frame cycle
    assert_allclose(plan.footholds[1].frame_on, 14.0)
    assert_allclose(plan.footholds[0].frame_off, 16.8)
    assert StepPlan.from_dict(plan.to_dict()).footholds == plan.footholds


def test_step_plan_legs_plant_the_stance_foot_and_keep_the_pelvis_rule():
    plan = regular_plan()
    frames = np.arange(0.0, 98.0)
    # constant speed: one step (0.7 m) per 14 frames, over the first foot mid-stance
    q0 = (frames - 8.4) * 0.05
    sol = plan.solve(BODY, q0, frames)
    assert sol.angles.shape == (98, 4)
    params = np.zeros((98, 9))
    params[:, 0] = q0
    params[:, 5:9] = sol.angles
    pose = forward_kinematics(BODY, WALK, params)
    ok = sol.reachable.all(axis=1)
    # out of reach only briefly (leg straight at the ends of a swing), and barely
    assert ok.mean() > 0.6
    assert sol.shortfall.max() < 0.05
    assert_allclose(sol.shortfall[sol.reachable], 0.0, atol=1e-9)
    # forward kinematics reproduces the pelvis height the plan asked for
    assert_allclose(pose.pelvis_height[ok], sol.pelvis_height[ok], atol=1e-9)
    ankles = pose.joints[:, [joint_index("ankle_l"), joint_index("ankle_r")]]
    for h in plan.footholds:
        if h.frame_off > frames[-1]:
            continue
        inside = (frames >= h.frame_on) & (frames <= h.frame_off) & ok
        flat = inside & (np.abs(ankles[:, h.foot, 1] - BODY.ankle_height) < 1e-9)
        # a planted, unrolled foot does not slide
        assert_allclose(ankles[flat, h.foot, 0], h.position, atol=1e-9)
        assert flat.sum() >= 6
    # no foot ever goes through the floor, and the stance leg is the lower one
    assert np.all(ankles[:, :, 1] >= BODY.ankle_height - 1e-9)
    low = np.argmin(ankles[:, :, 1], axis=1)
    differ = np.abs(ankles[:, 0, 1] - ankles[:, 1, 1]) > 1e-6
    assert np.array_equal(pose.stance[differ], low[differ])
    # no jumps: sampled 100 times finer, the changes shrink (a jump would not);
    # the knee near full extension changes like sqrt(time), hence the margin
    fine = np.arange(0.0, 98.0, 0.01)
    sol_f = plan.solve(BODY, (fine - 8.4) * 0.05, fine)
    assert np.max(np.abs(np.diff(sol_f.angles, axis=0))) < 3.5
    assert np.max(np.abs(np.diff(sol_f.pelvis_height))) < 5e-4
    # knees bend forward, and the swing knee flexes well beyond the stance knee
    assert np.all(sol.angles[:, 2:] >= 0)
    assert sol.angles[:, 2].max() > 40.0


def test_step_plan_identity_follows_step_order():
    plan = regular_plan()
    frames = np.array([10.0])  # left planted (0..16.8), right swinging (−2.8..14)
    sol = plan.solve(BODY, np.array([0.3]), frames)
    assert sol.planted[0].tolist() == [True, False]
    assert sol.stance[0] == 0


# -- real gait (CMU 02_01, 120 fps) -----------------------------------------------------
@pytest.fixture(scope="module")
def mocap():
    if not MOCAP.is_file():
        pytest.skip("../shared/realdata/mocap/cmu_02_01_walk.bvh is absent")
    from walkswap.tracks.bvh import read_bvh

    bvh = read_bvh(MOCAP)
    pos, fps = bvh.trajectories(), 1.0 / bvh.frame_time

    def angle(a, b):  # sagittal angle from vertical, forward (+Z) positive
        v = pos[b] - pos[a]
        return np.degrees(np.arctan2(v[:, 2], -v[:, 1]))

    hip_l, hip_r = angle("LeftUpLeg", "LeftLeg"), angle("RightUpLeg", "RightLeg")
    return {"pos": pos, "fps": fps, "hip_l": hip_l, "hip_r": hip_r,
            "knee_l": hip_l - angle("LeftLeg", "LeftFoot"),
            "knee_r": hip_r - angle("RightLeg", "RightFoot"),
            "shoulder_l": angle("LeftArm", "LeftForeArm"),
            "shoulder_r": angle("RightArm", "RightForeArm")}


@pytest.mark.realdata
def test_mocap_gait_cycle_from_knee_and_from_feet_spread(mocap):
    fps = mocap["fps"]
    for name in ("knee_l", "knee_r"):
        g = estimate_gait_period(mocap[name], fps=fps, signal_kind="cycle")
        assert 1.0 <= g.cycle_frames / fps <= 1.2
        assert g.confidence > 0.8
    # the feet's forward spread opens and closes once per step (like the width)
    pos = mocap["pos"]
    spread = np.abs(pos["LeftFoot"][:, 2] - pos["RightFoot"][:, 2])
    g = estimate_gait_period(spread, fps=fps, signal_kind="width")
    g_knee = estimate_gait_period(mocap["knee_l"], fps=fps, signal_kind="cycle")
    assert abs(g.cycle_frames - g_knee.cycle_frames) <= 0.03 * g_knee.cycle_frames


@pytest.mark.realdata
def test_mocap_arm_swing_fits_with_small_residual(mocap):
    fps = mocap["fps"]
    g = estimate_gait_period(mocap["knee_l"], fps=fps, signal_kind="cycle")
    frames = np.arange(mocap["hip_l"].size)
    raw = 2 * np.pi * frames / g.cycle_frames
    # gait phase 0 where the left thigh is most forward
    phase = raw + fit_periodic(raw, mocap["hip_l"]).phase_shift
    for side, limb in (("shoulder_l", "arm_l"), ("shoulder_r", "arm_r")):
        fit = fit_periodic(limb_phase(phase, limb=limb), mocap[side], harmonics=2)
        # anti-phase to the same-side leg: the fitted shift stays small
        assert abs(fit.phase_shift) < 0.6
        assert fit.residual_rms < 0.35 * np.std(mocap[side])
        assert fit.residual_rms < 3.0


@pytest.mark.realdata
def test_mocap_leg_angles_follow_from_footholds(mocap):
    """Footholds and pelvis track of the real walk give walking legs."""
    pos, fps = mocap["pos"], mocap["fps"]
    body = BodyModel(1.70)
    units = body.leg_length / (np.linalg.norm(pos["LeftLeg"][0] - pos["LeftUpLeg"][0])
                               + np.linalg.norm(pos["LeftFoot"][0] - pos["LeftLeg"][0]))
    footholds = []
    for foot, name in ((0, "LeftFoot"), (1, "RightFoot")):
        z = pos[name][:, 2] * units
        still = np.gradient(z) * fps < 0.3            # m/s
        edges = np.flatnonzero(np.diff(np.r_[0, still.astype(int), 0]))
        spans = []
        for a, b in zip(edges[::2], edges[1::2] - 1):
            if spans and a - spans[-1][1] < 8:       # a velocity blip inside one stance
                spans[-1][1] = b
            else:
                spans.append([a, b])
        for a, b in spans:
            if b - a > 10:
                footholds.append(Foothold(foot, float(np.median(z[a:b + 1])), a, b))
    plan = StepPlan(tuple(sorted(footholds, key=lambda h: h.frame_on)))
    assert [h.foot for h in plan.footholds] == [0, 1, 0, 1, 0]
    frames = np.arange(pos["Hips"].shape[0], dtype=float)
    sol = plan.solve(body, pos["Hips"][:, 2] * units, frames)
    sel = slice(20, 320)
    for k, name in enumerate(("hip_l", "hip_r", "knee_l", "knee_r")):
        ours, real = sol.angles[sel, k], mocap[name][sel]
        assert np.corrcoef(ours, real)[0, 1] > (0.95 if k < 2 else 0.8), name
        assert np.sqrt(np.mean((ours - real) ** 2)) < (7.0 if k < 2 else 20.0), name
