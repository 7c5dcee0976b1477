"""Model-guided matte refinement (walkswap.matte_refine) against the true matte."""

import cv2
import numpy as np
import pytest

from walkswap.matte_refine import refine_matte


def _f(pred, truth):
    tp = np.sum(pred & truth)
    p = tp / max(1, pred.sum())
    r = tp / max(1, truth.sum())
    return p, r, 2 * p * r / max(1e-9, p + r)


@pytest.fixture(scope="module")
def shot():
    from walkswap.testing import synthetic_walker

    with synthetic_walker(n_frames=12, width=640, height=360, seed=3) as s:
        frames = {f: img for f, img in s.frames()}
        truth = {f: s.true_matte(f) for f in frames}
        yield frames, truth


def _degrade(truth):
    """A difference matte with a real footage's faults: a hole where the
    trousers match the floor, and a hard shadow joined to the feet."""
    rows = np.flatnonzero(truth.any(axis=1))
    cols = np.flatnonzero(truth.any(axis=0))
    top, bottom = rows[0], rows[-1]
    h = bottom - top + 1
    bad = truth.copy()
    bad[top + int(0.55 * h):top + int(0.75 * h)] = False          # the trousers are gone
    y0 = bottom - int(0.04 * h)
    bad[y0:bottom + 1, cols[-1]:min(truth.shape[1], cols[-1] + int(0.6 * h))] = True   # shadow
    return bad


def _imperfect_model(truth):
    """The fitted model is never the person: a pixel or two off and rounder."""
    m = np.roll(truth, 2, axis=1)
    return cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)


def test_refinement_fills_holes_and_cuts_the_shadow(shot):
    frames, truth = shot
    before, after = [], []
    for f, img in list(frames.items())[2:10]:
        t = truth[f]
        bad = _degrade(t)
        out = refine_matte(img, bad, _imperfect_model(t))
        before.append(_f(bad, t))
        after.append(_f(out, t))
    before, after = np.array(before), np.array(after)
    # the faulty matte really is faulty
    assert before[:, 2].mean() < 0.85
    # the refined one is close to the truth: precision and recall both
    assert after[:, 0].mean() >= 0.93
    assert after[:, 1].mean() >= 0.93
    assert after[:, 2].mean() >= before[:, 2].mean() + 0.08


def test_a_good_matte_is_not_damaged(shot):
    frames, truth = shot
    for f, img in list(frames.items())[4:7]:
        t = truth[f]
        out = refine_matte(img, t, _imperfect_model(t))
        assert _f(out, t)[2] >= 0.97


def test_a_frame_without_a_model_keeps_its_matte(shot):
    frames, truth = shot
    f, img = next(iter(frames.items()))
    bad = _degrade(truth[f])
    out = refine_matte(img, bad, np.zeros_like(bad))
    assert np.array_equal(out, bad)


def test_shapes_must_agree():
    with pytest.raises(ValueError, match="same size"):
        refine_matte(np.zeros((10, 10, 3), np.float32), np.zeros((10, 9), bool),
                     np.zeros((10, 9), bool))


def test_a_matte_piece_far_from_the_body_is_left_alone(shot):
    """Another person entering the picture, not fitted yet, stays in the matte."""
    frames, truth = shot
    f, img = list(frames.items())[5]
    t = truth[f]
    other = np.zeros_like(t)
    other[40:120, 600:630] = True                  # far right, nowhere near the walker
    assert not (other & cv2.dilate(t.astype(np.uint8), np.ones((61, 61), np.uint8)).astype(bool)).any()
    out = refine_matte(img, t | other, _imperfect_model(t))
    assert np.array_equal(out & other, other)
    assert _f(out & ~other, t)[2] >= 0.97


def test_wide_disk_dilation_is_opencvs():
    from walkswap.matte_refine import _dilate_disk, _disk

    rng = np.random.default_rng(11)
    for _ in range(25):
        h, w = rng.integers(1, 90, 2)
        mask = (rng.random((h, w)) < rng.choice([0.002, 0.02, 0.3])).astype(np.uint8)
        for radius in (3, 12, 13, 29, 44, 100):
            assert np.array_equal(_dilate_disk(mask, radius), cv2.dilate(mask, _disk(radius)))


def test_the_result_does_not_depend_on_the_frame_around_the_body(shot):
    """The refinement works in a box around the model: the same walker in a
    larger frame (more of the same floor around it) gets the same matte, and
    one cut off at the frame's edge still gets a good one."""
    frames, truth = shot
    f, img = list(frames.items())[6]
    t = truth[f]
    bad = _degrade(t)
    model = _imperfect_model(t)
    out = refine_matte(img, bad, model)
    pad = ((40, 30), (50, 70))
    big = refine_matte(np.pad(img, pad + ((0, 0),), mode="edge"), np.pad(bad, pad),
                       np.pad(model, pad))
    assert np.array_equal(big[40:-30, 50:-70], out) and not big[:40].any()
    # the frame cut just inside the walker's box: half a band of it beyond the edge
    cols = np.flatnonzero(t.any(axis=0))
    cut = (cols[0] + cols[-1]) // 2 + 5
    part = refine_matte(img[:, :cut], bad[:, :cut], model[:, :cut])
    p, r, _ = _f(part, t[:, :cut])
    assert p >= 0.9 and r >= 0.9
