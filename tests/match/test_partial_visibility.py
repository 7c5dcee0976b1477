"""A walker entering and leaving the picture is fitted wherever >= 30 % of the body is in it.

Synthetic portrait shot, narrow enough that the walker walks in from beyond
the left border and out past the right one.  Ground truth: the true motion,
and each frame's true visible share, drawn by a camera whose image extends
the plate's on every side (an independent view past the border).
"""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.body.model import BodyModel
from walkswap.body.raster import SilhouetteRasterizer
from walkswap.camera import Camera

pytestmark = pytest.mark.slow

W, H = 126, 224
CAM = Camera(width=W, height=H, focal_px=490.0, principal=(W / 2, H / 2),
             position=(0.0, 1.3, 6.0), look_at=(0.0, 0.9, 0.0))


@pytest.fixture(scope="module")
def entering_leaving():
    from walkswap.match.track import fit_track
    from walkswap.testing import synthetic_walker

    with synthetic_walker(n_frames=70, width=W, height=H, camera=CAM, seed=2,
                          antialias=1) as shot:
        mattes = np.stack([shot.true_matte(f) for f in shot.frame_numbers])
        truth = {"params": np.array(shot.params), "joints3d": dict(shot.joints3d),
                 "setup": shot.setup}
    pad = 200
    big = Camera(width=W + 2 * pad, height=H + 2 * pad, focal_px=CAM.focal_px,
                 principal=(W / 2 + pad, H / 2 + pad), position=CAM.position,
                 look_at=CAM.position + CAM.R[2])
    raster = SilhouetteRasterizer(big, BodyModel(truth["setup"].height_m),
                                  truth["setup"].walk, scale=1.0)
    visible = []
    for q in truth["params"]:
        sil = raster.render(q)
        visible.append(sil[pad:pad + H, pad:pad + W].sum() / max(sil.sum(), 1))
    truth["visible"] = np.array(visible)
    track = fit_track(mattes, shot.frame_numbers, truth["setup"])
    return track, truth, mattes


def test_the_shot_really_enters_and_leaves(entering_leaving):
    _track, truth, mattes = entering_leaving
    vis = truth["visible"]
    assert vis[0] == 0 and vis[-1] == 0 and np.any(vis == 1.0)
    partial = (vis >= 0.3) & (vis < 0.95)
    assert partial[:35].sum() >= 3 and partial[35:].sum() >= 3
    assert not mattes[0].any() and not mattes[-1].any()


def test_every_frame_with_30_percent_in_view_is_fitted(entering_leaving):
    track, truth, _mattes = entering_leaving
    need = truth["visible"] >= 0.3
    assert track.fitted[need].all(), track.frames[need & ~track.fitted]


def test_frames_without_the_walker_are_no_person(entering_leaving):
    track, _truth, mattes = entering_leaving
    empty = ~mattes.reshape(len(mattes), -1).any(axis=1)
    assert empty.sum() >= 10
    assert all(track.reasons[i] == "no person" for i in np.flatnonzero(empty))
    assert not track.fitted[empty].any()


def test_visible_fraction_and_flag_follow_the_truth(entering_leaving):
    track, truth, _mattes = entering_leaving
    ok = track.fitted
    assert track.visible_fraction is not None
    assert np.all(np.isnan(track.visible_fraction[~ok]))
    err = np.abs(track.visible_fraction[ok] - truth["visible"][ok])
    # The truth is the standard (girth 1) body's share, the track's its fitted
    # body's (girth 1.15 here): the bodies alone differ by up to 0.03 at the
    # border.  Measured: max 0.131, mean 0.018 (0.089 and 0.013 with OpenCV's
    # polygon fill before): the leaving frames are fitted 3-4 cm behind the
    # truth (2-3 cm before).  Not the position step's doing: with the true
    # limbs each leaving frame's best position is within 1 cm; with the
    # fitted limbs (the leaving legs' phase, issue 12) it is 2.5-3.5 cm back.
    assert np.max(err) < 0.15 and np.mean(err) < 0.02
    for i in np.flatnonzero(ok):
        if truth["visible"][i] < 0.9:
            assert "partly_outside" in track.flags[i], track.frames[i]
        if truth["visible"][i] == 1.0 and track.visible_fraction[i] >= 0.995:
            assert "partly_outside" not in track.flags[i]
    # a partly visible frame is a fitted pose, not a reason to refuse it
    partial = ok & (truth["visible"] < 0.9)
    assert all(track.reasons[i] is None for i in np.flatnonzero(partial))


def test_joints_of_partly_visible_frames_stay_close_to_the_truth(entering_leaving):
    track, truth, _mattes = entering_leaving
    vis = truth["visible"]
    names = [k for k in track.joints3d if k in truth["joints3d"]]

    def error(i):
        return np.mean([np.linalg.norm(track.joints3d[k][i] - truth["joints3d"][k][i])
                        for k in names])

    partial = np.flatnonzero(track.fitted & (vis >= 0.3) & (vis < 0.95))
    whole = np.flatnonzero(track.fitted & (vis == 1.0))
    e_part = np.array([error(i) for i in partial])
    e_whole = np.array([error(i) for i in whole])
    # 1.75 m walker: a mean joint error of a few cm where the body is cut
    assert e_part.mean() < 0.05 and e_part.max() < 0.08, e_part
    assert e_whole.mean() < 0.03
