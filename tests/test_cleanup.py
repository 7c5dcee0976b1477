"""walkswap.cleanup: where the composite takes the clean plate instead of the shot's frame.

A synthetic frame with a known clean plate: a walker (its matte given), its
shadow on the floor (darker plate, not in the matte), a hand beside a pillar
the rest of the body is behind (in the fitted body's silhouette, not in the
matte), a tree moving far from the walker, and sensor noise everywhere.
"""

import cv2
import numpy as np
import pytest

from walkswap.cleanup import CLEANUP_GROW, background_frame, cleanup_matte, plate_gain

H, W = 360, 640


def _scene(seed=0):
    rng = np.random.default_rng(seed)
    # a textured, smooth plate
    plate = cv2.GaussianBlur(rng.random((H, W, 3)).astype(np.float32), (0, 0), 6) * 0.5 + 0.2
    frame = plate + rng.normal(0, 0.004, plate.shape).astype(np.float32)
    walker = np.zeros((H, W), np.uint8)
    cv2.ellipse(walker, (300, 200), (22, 90), 0, 0, 360, 1, -1)
    walker = walker.astype(bool)
    frame[walker] = (0.08, 0.07, 0.06)
    # its shadow: the floor darkened to 45 %, to the right of the feet
    shadow = np.zeros((H, W), np.uint8)
    cv2.ellipse(shadow, (360, 292), (70, 8), 0, 0, 360, 1, -1)
    shadow = shadow.astype(bool) & ~walker
    frame[shadow] = plate[shadow] * 0.45
    # a hand beside a pillar: seen in the frame, in the body, not in the matte
    hand = np.zeros((H, W), bool)
    hand[150:166, 340:352] = True
    frame[hand] = (0.7, 0.5, 0.4)
    body = walker.copy()
    body[150:166, 322:352] = True                     # the arm, behind the pillar
    # a tree moving in the wind, far from the walker
    tree = np.zeros((H, W), bool)
    tree[20:120, 520:600] = True
    frame[tree] = plate[tree] * 1.3
    return frame, plate, walker, shadow, hand, body, tree


def test_covers_the_walker_its_shadow_and_what_touches_its_body():
    frame, plate, walker, shadow, hand, body, tree = _scene()
    c = cleanup_matte(frame, plate, walker, body)
    assert c.dtype == np.float32 and c.shape == (H, W)
    assert c.min() >= 0.0 and c.max() <= 1.0
    assert np.all(c[walker] == 1.0)
    assert np.mean(c[shadow] == 1.0) > 0.99
    assert np.all(c[hand] == 1.0)
    # the tree, and the frame away from the walker, keep the shot's pixels
    assert np.all(c[tree] == 0.0)
    assert np.mean(c == 0.0) > 0.85
    # without the body, the hand beside the pillar is not the walker's
    c2 = cleanup_matte(frame, plate, walker)
    assert np.all(c2[hand] == 0.0)


def test_the_edge_is_grown_and_feathered():
    frame, plate, walker, _shadow, _hand, _body, _tree = _scene(1)
    c = cleanup_matte(frame, plate, walker)
    grow = max(2, round(CLEANUP_GROW * 181))
    near = cv2.dilate(walker.astype(np.uint8), np.ones((2 * grow - 1,) * 2, np.uint8)) > 0
    assert np.all(c[near & ~walker] == 1.0)
    ramp = (c > 0) & (c < 1)
    assert ramp.sum() > 100
    # no step larger than a third between neighbours on the ramp
    assert np.abs(np.diff(c, axis=1)).max() <= 0.35
    far = cv2.dilate(walker.astype(np.uint8), np.ones((8 * grow,) * 2, np.uint8)) == 0
    # (the shadow's region reaches further: only look above the floor)
    assert np.all(c[:250][far[:250]] == 0.0)


def test_background_is_the_frame_bit_for_bit_outside_and_the_plate_inside():
    frame, plate, walker, shadow, _hand, body, _tree = _scene(2)
    c = cleanup_matte(frame, plate, walker, body)
    gain = plate_gain(frame, plate, c)
    np.testing.assert_allclose(gain, 1.0, atol=2e-3)      # no exposure change here
    bg = background_frame(frame, plate, c, gain)
    np.testing.assert_array_equal(bg[c == 0], frame[c == 0])
    np.testing.assert_array_equal(bg[c == 1], (plate * gain)[c == 1])
    mid = (c > 0) & (c < 1)
    expect = frame * (1 - c[..., None]) + plate * gain * c[..., None]
    np.testing.assert_allclose(bg[mid], expect[mid], atol=1e-6)
    # the walker and its shadow are gone from the background
    gone = walker | shadow
    assert np.abs(bg[gone] - plate[gone]).max() < 0.003


@pytest.mark.parametrize("exposure", [0.96, 1.04])
def test_the_patch_follows_the_frames_exposure(exposure):
    """A frame 4 % darker or lighter than the plate (a phone's auto exposure): the
    patch is the plate at the frame's exposure, not the still plate's."""
    frame, plate, walker, shadow, _hand, body, _tree = _scene(7)
    true_bg = plate * np.float32(exposure)
    frame = frame * np.float32(exposure)
    c = cleanup_matte(frame, plate, walker, body)
    assert np.all(c[walker] == 1.0) and np.mean(c[shadow] == 1.0) > 0.99
    np.testing.assert_allclose(plate_gain(frame, plate, c), exposure, rtol=2e-3)
    bg = background_frame(frame, plate, c)
    inside = c == 1
    assert np.abs(bg[inside] - true_bg[inside]).mean() < 0.002
    assert np.abs(bg[inside] - true_bg[inside]).mean() < \
        0.1 * np.abs(plate[inside] - true_bg[inside]).mean()


def test_no_walker_no_cleanup():
    frame, plate, *_ = _scene(3)
    assert cleanup_matte(frame, plate, np.zeros((H, W), bool)) is None
    np.testing.assert_array_equal(background_frame(frame, plate, None), frame)


def test_a_speck_in_the_matte_far_from_the_walker_is_not_cleaned_up():
    frame, plate, walker, *_ = _scene(4)
    matte = walker.copy()
    matte[30:34, 40:44] = True            # a leaf the matte took, 4 px tall
    c = cleanup_matte(frame, plate, matte)
    assert np.all(c[25:40, 35:50] == 0.0)
    assert np.all(c[walker] == 1.0)


def test_sizes_must_agree():
    frame, plate, walker, *_ = _scene(5)
    with pytest.raises(ValueError, match="same size"):
        cleanup_matte(frame, plate, walker[:-1])


def test_with_the_bodies_only_their_walkers_and_newcomers_at_the_border():
    """Given the fitted bodies, the matte's components that hold one, or touch the
    picture's border where a replaced walker comes in (not fitted yet), are
    cleaned up; a tall leaf in the wind the matte took is not."""
    frame, plate, walker, _shadow, _hand, body, _tree = _scene(6)
    matte = walker.copy()
    leaf = np.zeros((H, W), bool)
    cv2.ellipse(leaf.view(np.uint8), (120, 80), (25, 60), 0, 0, 360, 1, -1)
    matte |= leaf
    frame[leaf] = plate[leaf] * 0.6
    newcomer = np.zeros((H, W), bool)
    newcomer[110:290, 0:18] = True            # half a walker at the left border
    matte |= newcomer
    frame[newcomer] = (0.1, 0.1, 0.1)
    # where a replaced walker comes in (the pipeline: near its first fitted body)
    coming = [(0, 90, 80, 310)]
    c = cleanup_matte(frame, plate, matte, body, border=coming)
    assert np.all(c[walker] == 1.0) and np.all(c[newcomer] == 1.0)
    assert np.all(c[leaf] == 0.0)
    # no body fitted in the frame: still the newcomer, not the leaf
    c = cleanup_matte(frame, plate, matte & ~walker, np.zeros((H, W), bool), border=coming)
    assert np.all(c[newcomer] == 1.0) and np.all(c[leaf] == 0.0)
    # coming in, the matte may not have it at all: what differs from the plate
    # at the border inside the box is taken
    c = cleanup_matte(frame, plate, np.zeros((H, W), bool), np.zeros((H, W), bool),
                      border=coming)
    assert np.all(c[newcomer] == 1.0) and np.all(c[leaf] == 0.0)
    assert np.mean(c == 0.0) > 0.85
    # elsewhere (no box, or a box at the other border) a person at the border
    # is someone else: left to the frame
    for border in ((), [(560, 90, 640, 310)]):
        c = cleanup_matte(frame, plate, matte, body, border=border)
        assert np.all(c[walker] == 1.0) and np.all(c[newcomer] == 0.0)
    # and without the bodies, every tall component (the leaf too)
    c = cleanup_matte(frame, plate, matte)
    assert np.all(c[leaf] == 1.0)


@pytest.mark.parametrize("flicker", [0.0, 0.04])
def test_a_rendered_shadow_and_reflection_are_cleaned_up(flicker):
    """walkswap.testing.conditions renders a contact shadow, a hard cast shadow and
    a floor reflection under its walker (none of them in its true matte) and
    may flicker the exposure: the cleanup matte covers the shadows and what of
    the reflection shows above the noise, the patch follows the exposure, and
    the rest of the frame is the frame's."""
    from walkswap.testing.conditions import condition_shot

    shot = condition_shot(n_frames=12, width=256, height=192, noise=2 / 255,
                          flicker=flicker, shadow=True, reflection=True, seed=8)
    shadow_cov, refl_cov, left, rest, err, moved = [], [], [], [], [], []
    for i, (_n, frame) in enumerate(shot.frames()):
        walker = shot.true_matte(i)
        if walker.sum() < 200:
            continue
        c = cleanup_matte(frame, shot.plate, walker)
        true_bg = shot.plate * np.float32(shot.gains[i])
        shadow, refl = shot.shadow_mask(i), shot.reflection_mask(i)
        shadow_cov.append(np.mean(c[shadow] == 1.0))
        refl_cov.append(np.mean(c[refl] == 1.0))
        # what is left of the reflection: its mean change to the floor (the
        # noise averages out over its pixels), in linear code values
        missed = refl & (c < 1.0)
        if missed.sum() > 20:
            left.append(255 * np.abs((frame - true_bg)[missed].mean(axis=0)).max())
        rest.append(np.mean(c == 0.0))
        bg = background_frame(frame, shot.plate, c)
        inside = c == 1.0
        err.append(np.abs(bg[inside] - true_bg[inside]).mean())
        moved.append(np.abs(shot.plate[inside] - true_bg[inside]).mean())
    assert len(shadow_cov) >= 8
    assert np.min(shadow_cov) > 0.95, shadow_cov
    assert np.mean(refl_cov) > 0.5, refl_cov
    # the reflection's faint tail (the generator marks every pixel it changes
    # by one code value or more) stays: about 3 code values on average
    assert not left or max(left) < 4.5, left
    assert np.min(rest) > 0.6, rest
    # the patch is the background at the frame's exposure: within the noise
    assert np.max(err) < 0.004, err
    if flicker:
        assert np.mean(err) < 0.3 * np.mean(moved)


@pytest.mark.parametrize("over, refine, expect", [
    ("plate", True, ("plate", "matte", "refine", "occlusion", "render")),
    ("plate", False, ("plate", "matte", "occlusion", "render")),
    ("cleanplate", True, ("plate", "occlusion", "render")),
])
def test_the_preview_follows_the_mattes_the_cleanup_uses(over, refine, expect):
    """Over the shot's frames the composite's pixels (and so the preview movie)
    depend on the matte the cleanup matte grows from: a chunked run that
    redoes the mattes must redo the movie."""
    from types import SimpleNamespace

    from walkswap.pipeline import _preview_inputs

    run = SimpleNamespace(job=SimpleNamespace(output=SimpleNamespace(over=over),
                                              matte=SimpleNamespace(refine=refine)))
    assert _preview_inputs(run) == expect
