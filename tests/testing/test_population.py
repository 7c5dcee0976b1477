"""The population generator: seeded, within its ranges, not the body model, and its
ground truth consistent with its pixels and with the matcher's conventions."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from walkswap.errors import InputError
from walkswap.testing import motion as M
from walkswap.testing.population import (
    BASE_RATIOS, CLOTHING_STYLES, HAIR_STYLES, RATIO_SPREAD, VERTICAL_CHAIN, draw_spec,
    frozen_mean_rmse, nine_angles, population_shot, population_specs)

MOCAP = (Path(__file__).resolve().parents[2] / ".." / "shared" / "realdata" / "mocap"
         / "cmu_02_01_walk.bvh")
UP = np.array([0.0, 1.0, 0.0])


def _small(spec, **kw):
    """The spec at 640x360 with 20 frames (keeps the tests fast)."""
    kw.setdefault("n_frames", 20)
    return dataclasses.replace(spec, width=640, height=360, **kw)


@pytest.fixture(scope="module")
def curves_shot():
    """An analytic-gait walker, 30° to the image plane, behind a pillar."""
    spec = _small(draw_spec(5, 0, sources=("curves",)), direction_deg=30.0, reverse=False,
                  occluder=True, occluded_share=0.2, n_frames=24)
    with population_shot(spec) as shot:
        yield shot


@pytest.fixture(scope="module")
def mocap_shot(shared):
    bvh = shared("realdata", "mocap", "cmu_02_01_walk.bvh")
    spec = _small(draw_spec(5, 1, sources=("mocap",)), direction_deg=10.0, reverse=True,
                  occluder=False, occluded_share=0.0, mirrored=True, n_frames=60)
    with population_shot(spec, bvh_path=bvh) as shot:
        yield shot


# -- the specs ------------------------------------------------------------------

def test_specs_are_seeded_and_independent_of_the_count():
    a = population_specs(6, seed=3)
    b = population_specs(9, seed=3)
    assert [s.to_dict() for s in a] == [s.to_dict() for s in b[:6]]
    c = population_specs(6, seed=4)
    assert all(x.to_dict() != y.to_dict() for x, y in zip(a, c))


def test_ranges_are_respected_and_covered():
    specs = population_specs(300, seed=0)
    h = np.array([s.skeleton.height_m for s in specs])
    assert h.min() >= 1.50 and h.max() <= 1.95 and h.max() - h.min() > 0.35
    girth = np.array([s.skeleton.girth for s in specs])
    assert girth.min() >= 0.85 and girth.max() <= 1.3
    f = np.array([[s.skeleton.factors[k] for k in BASE_RATIOS] for s in specs])
    assert f.min() >= 1 - RATIO_SPREAD and f.max() <= 1 + RATIO_SPREAD
    # each ratio varies on its own, not all together
    corr = np.corrcoef(f.T)
    assert np.max(np.abs(corr - np.eye(len(BASE_RATIOS)))) < 0.3
    cad = np.array([s.cadence_spm for s in specs])
    assert cad.min() >= 90 and cad.max() <= 125
    el = np.array([s.elbow_mean_deg for s in specs])
    assert el.min() >= 5 and el.max() <= 50
    d = np.array([s.direction_deg for s in specs])
    assert d.min() >= 0 and d.max() <= 45
    ch = np.array([s.camera_height_m for s in specs])
    assert ch.min() >= 0.8 and ch.max() <= 2.0
    assert all(640 <= s.width <= 1280 and s.height * 16 == s.width * 9 for s in specs)
    occ = [s.occluded_share for s in specs if s.occluder]
    assert 0.1 * len(specs) < len(occ) < 0.6 * len(specs)
    assert min(occ) >= 0.10 and max(occ) <= 0.30
    assert {s.clothing for s in specs} == set(CLOTHING_STYLES)
    assert {s.hair for s in specs} == set(HAIR_STYLES)
    for flag in ("camera_given", "reverse", "mirrored"):
        values = {getattr(s, flag) for s in specs}
        assert values == {True, False}, flag
    assert {s.matte for s in specs} == {"true", "stages"}
    assert {s.source for s in specs} == {"curves", "mocap"}
    assert {s.source for s in population_specs(20, seed=0, sources=("curves",))} == {"curves"}


def test_stature_is_the_drawn_height():
    for s in population_specs(20, seed=1):
        sk = s.skeleton
        chain = sum(sk.lengths[k] for k in VERTICAL_CHAIN)
        assert chain == pytest.approx(sk.height_m)


def test_skeleton_is_not_the_body_model():
    from walkswap.body import BodyModel

    body = BodyModel(height_m=1.0)
    ours = {"thigh": body.thigh_length, "shank": body.shank_length,
            "upper_arm": body.upper_arm_length, "forearm": body.forearm_length,
            "hip_half_width": body.hip_joint_offset,
            "shoulder_half_width": body.shoulder_width / 2}
    # the base proportions differ from the body model's by 4 % or more per segment
    for k, v in ours.items():
        assert abs(BASE_RATIOS[k] / v - 1) >= 0.04, k
    # and every drawn walker's proportions differ from them (and from each other)
    seen = []
    for s in population_specs(30, seed=2):
        r = s.skeleton.ratios
        rel = np.array([r[k] / v - 1 for k, v in ours.items()])
        assert np.max(np.abs(rel)) > 0.05
        seen.append([r[k] for k in ours])
    assert np.all(np.std(seen, axis=0) > 0.01 * np.mean(seen, axis=0))


def test_argument_checks():
    with pytest.raises(ValueError, match="sources"):
        draw_spec(0, 0, sources=("dance",))
    with pytest.raises(ValueError, match="non-negative"):
        draw_spec(-1, 0)


# -- the truth --------------------------------------------------------------------

def test_truth_is_reproducible_and_only_the_seed_changes_it():
    spec = _small(draw_spec(7, 2, sources=("curves",)), n_frames=6, occluder=False,
                  occluded_share=0.0)
    with population_shot(spec) as a, population_shot(spec) as b:
        assert np.array_equal(a.params, b.params)
        assert all(np.array_equal(a.joints3d[k], b.joints3d[k]) for k in a.joints3d)
        f = a.frame_numbers[3]
        assert np.array_equal(a.shot.true_matte(f), b.shot.true_matte(f))
        # the same pixels but for the GL rasteriser's last bits
        d = np.abs(a.shot.render_frame(f) - b.shot.render_frame(f))
        assert d.mean() < 1e-4 and d.max() < 0.05, (d.mean(), d.max())
    other = _small(draw_spec(8, 2, sources=("curves",)), n_frames=6, occluder=False,
                   occluded_share=0.0)
    with population_shot(other) as c:
        assert c.spec.skeleton != spec.skeleton
        assert not np.allclose(c.params[:, 1:], a.params[:, 1:])


def test_projected_joints_land_inside_the_true_matte(curves_shot):
    shot = curves_shot
    uv = shot.joints2d
    occ = shot.shot.occluder_mask
    hits = total = 0
    for i, f in enumerate(shot.frame_numbers):
        m = shot.true_mattes()[i]
        for name in M.JOINT_NAMES:
            u, v = np.round(uv[name][i]).astype(int)
            assert 0 <= u < m.shape[1] and 0 <= v < m.shape[0]
            if occ[v, u]:
                continue  # behind the pillar
            # the joint or a pixel next to it is the walker's
            total += 1
            hits += bool(m[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2].any())
    assert total > 0.7 * len(shot.frame_numbers) * len(M.JOINT_NAMES)
    assert hits == total


def test_pillar_hides_about_its_share(curves_shot):
    shot = curves_shot
    assert shot.occluded_share == pytest.approx(0.2, abs=0.06)
    pel = shot.joints2d["pelvis"]
    occ = shot.shot.occluder_mask
    hidden = [occ[int(round(p[1])), int(round(p[0]))] for p in pel]
    assert np.mean(hidden) == pytest.approx(shot.occluded_share, abs=0.1)
    # where the pelvis is behind the pillar, the matte has lost much of the walker
    area = shot.true_mattes().sum(axis=(1, 2))
    assert area[np.array(hidden)].mean() < 0.8 * area[~np.array(hidden)].mean()


def test_nine_angles_follow_the_schema_conventions(curves_shot):
    """Each limb's sagittal projection points along -cos θ u + sin θ f (tracks schema)."""
    shot = curves_shot
    J, p = shot.joints3d, shot.params
    f = shot.setup.walk.forward

    def check(a, b, theta):
        v = J[b] - J[a]
        proj = np.stack([v @ f, v @ UP], axis=1)
        proj /= np.linalg.norm(proj, axis=1, keepdims=True)
        th = np.radians(theta)
        np.testing.assert_allclose(proj, np.stack([np.sin(th), -np.cos(th)], axis=1),
                                   atol=1e-9)

    for s, k in (("l", 0), ("r", 1)):
        check(f"hip_{s}", f"knee_{s}", p[:, 5 + k])
        check(f"shoulder_{s}", f"elbow_{s}", p[:, 1 + k])
        knee = p[:, 7 + k]
        bent = knee > 0  # clipped at 0 where the projection over-extends
        shank = p[:, 5 + k] - knee
        v = J[f"ankle_{s}"][bent] - J[f"knee_{s}"][bent]
        th = np.radians(shank[bent])
        proj = np.stack([v @ f, v @ UP], axis=1)
        proj /= np.linalg.norm(proj, axis=1, keepdims=True)
        np.testing.assert_allclose(proj, np.stack([np.sin(th), -np.cos(th)], axis=1),
                                   atol=1e-9)
    # the position is the pelvis along the walking line
    q = (J["pelvis"] - shot.setup.walk.origin) @ f
    np.testing.assert_allclose(p[:, 0], q, atol=1e-12)
    np.testing.assert_allclose(p[:, 1:], nine_angles(J, f), atol=1e-12)


def test_motion_leaves_the_sagittal_plane(curves_shot):
    """Hip abduction, pelvis yaw and an inward arm swing: no nine-parameter model fits."""
    J = curves_shot.joints3d
    left = curves_shot.setup.walk.left
    for a, b in (("hip_l", "knee_l"), ("shoulder_l", "elbow_l"), ("elbow_r", "wrist_r")):
        v = J[b] - J[a]
        side = (v @ left) / np.linalg.norm(v, axis=1)
        assert np.ptp(np.degrees(np.arcsin(side))) > 2.0, (a, b)
    hips = J["hip_l"] - J["hip_r"]
    assert np.ptp(hips @ curves_shot.setup.walk.forward) > 0.01  # the pelvis turns
    assert np.ptp(J["pelvis"] @ left) > 0.002                    # and sways


def test_planted_foot_stays_and_footholds_match_the_stance(curves_shot):
    shot = curves_shot
    J = shot.joints3d
    ah = shot.spec.skeleton.lengths["ankle_height"]
    for fh in shot.footholds:
        i0 = shot.frame_numbers.index(fh["frame_on"])
        i1 = shot.frame_numbers.index(fh["frame_off"]) + 1
        ank = J["ankle_l" if fh["foot"] == "left" else "ankle_r"][i0:i1]
        assert all(s == fh["foot"] for s in shot.stance[i0:i1])
        # on the ground at the ankle height, within a few mm of the foothold
        assert np.all(np.abs(ank[:, 1] - ah) < 0.01)
        d = np.linalg.norm(ank[:, [0, 2]] - np.array(fh["position"])[[0, 2]], axis=1)
        assert d.max() < 0.02
    feet = [fh["foot"] for fh in shot.footholds]
    assert all(a != b for a, b in zip(feet, feet[1:]))


def test_period_and_frozen_baseline(curves_shot):
    shot = curves_shot
    assert shot.period_frames == pytest.approx(120.0 / shot.spec.cadence_spm * 25.0)
    fz = frozen_mean_rmse(shot.params)
    d = shot.params[:, 7:9] - shot.params[:, 7:9].mean(axis=0)
    assert fz["knees"] == pytest.approx(np.sqrt(np.mean(d ** 2)))
    assert 5.0 < fz["knees"] < 40.0


@pytest.mark.realdata
def test_mocap_shot_is_retargeted_mirrored_and_time_scaled(mocap_shot, shared):
    shot = mocap_shot
    J = shot.joints3d
    # this skeleton's lengths, not the take's or the body model's
    L = shot.spec.skeleton.lengths
    for a, b, seg in (("hip_l", "knee_l", "thigh"), ("elbow_r", "wrist_r", "forearm")):
        np.testing.assert_allclose(np.linalg.norm(J[b] - J[a], axis=1), L[seg], rtol=1e-9)
    # the walk recedes right to left on the image, as the spec says
    uv = shot.joints2d["pelvis"]
    assert uv[-1, 0] < uv[0, 0]
    # the gait cycle runs at the drawn cadence
    per = M.dominant_period(shot.params[:, 5] - shot.params[:, 6], min_samples=8)
    assert per == pytest.approx(shot.period_frames, rel=0.12)
    # mirrored: the unmirrored take gives the same motion with left and right exchanged
    spec = dataclasses.replace(shot.spec, mirrored=False)
    bvh = shared("realdata", "mocap", "cmu_02_01_walk.bvh")
    with population_shot(spec, bvh_path=bvh) as plain:
        a, b = shot.params[:, 1:], plain.params[:, 1:]
        swapped = b[:, [1, 0, 3, 2, 5, 4, 7, 6]]
        assert np.abs(a - swapped).mean() < 0.5 * np.abs(a - b).mean()


def test_missing_take_is_an_input_error(tmp_path):
    spec = _small(draw_spec(0, 0), source="mocap", n_frames=4)
    with pytest.raises(InputError, match="mocap"):
        population_shot(spec, bvh_path=tmp_path / "none.bvh")


@pytest.mark.slow
def test_stage_mattes_and_estimated_camera(curves_shot):
    """The matcher's inputs: noisy stage mattes near the true ones; a camera estimated."""
    shot = dataclasses.replace(curves_shot, spec=dataclasses.replace(
        curves_shot.spec, matte="stages", camera_given=False))
    true = curves_shot.true_mattes()
    got = shot.input_mattes()
    inter = np.logical_and(got, true).sum()
    union = np.logical_or(got, true).sum()
    assert 0.6 < inter / union < 1.0
    setup, notes = shot.matcher_setup(got)
    assert setup.estimated and any("camera estimated" in n for n in notes)
    given = dataclasses.replace(curves_shot, spec=dataclasses.replace(
        curves_shot.spec, camera_given=True))
    setup, notes = given.matcher_setup()
    assert setup is curves_shot.setup and notes == []
