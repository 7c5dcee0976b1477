"""Difference matte: distances, thresholds and clean-up on hand-made frames."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.errors import InputError
from walkswap.io.color import linear_to_srgb, srgb_to_linear
from walkswap.matte import (
    DEFAULT_THRESHOLD,
    MatteOptions,
    auto_threshold,
    colour_distance,
    compute_matte,
    iter_mattes,
    perceptual,
)


def textured(h=120, w=160, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.05, 0.8, (h, w, 3)).astype(np.float32)


def test_perceptual_curve_is_srgb_like():
    assert_allclose(perceptual(np.array([0.0, 1.0])), [0.0, 1.0], atol=1e-6)
    slope = perceptual(np.array([1e-6]))[0] / 1e-6
    assert_allclose(slope, 12.92, rtol=0.01)
    x = np.linspace(0.0, 16.0, 1000)
    assert np.all(np.diff(perceptual(x)) > 0)
    # Within 0.07 of sRGB's code value over the LDR range.
    mid = np.linspace(0.0, 1.0, 101)
    assert np.abs(perceptual(mid) - linear_to_srgb(mid)).max() < 0.07
    assert_allclose(perceptual(np.array([-0.5])), [0.0], atol=1e-7)


def test_distance_is_the_largest_channel_difference():
    plate = np.full((2, 3, 3), 0.2, np.float32)
    frame = plate.copy()
    frame[1, 2] = (0.2, 0.5, 0.3)
    dist = colour_distance(frame, plate)
    expected = np.zeros((2, 3), np.float32)
    expected[1, 2] = perceptual(np.array([0.5]))[0] - perceptual(np.array([0.2]))[0]
    assert_allclose(dist, expected, atol=1e-6)


def test_threshold_separates_just_below_from_just_above():
    plate = np.full((20, 20, 3), 0.18, np.float32)
    p0 = perceptual(np.array([0.18]))[0]

    def linear_for(p):  # invert perceptual() numerically
        grid = np.linspace(0.0, 1.0, 200001)
        return np.interp(p, perceptual(grid), grid)

    frame = plate.copy()
    frame[:, :10] = linear_for(p0 + 0.9 * DEFAULT_THRESHOLD)
    frame[:, 10:] = linear_for(p0 + 1.1 * DEFAULT_THRESHOLD)
    matte = compute_matte(frame, plate, open_px=0, close_px=0, min_area_frac=0)
    assert not matte[:, :10].any()
    assert matte[:, 10:].all()


def walker_frame(plate, box=(30, 90, 60, 80), colour=(0.95, 0.0, 0.9)):
    # No pixel of textured() comes within the threshold of this colour.
    frame = plate.copy()
    y0, y1, x0, x1 = box
    frame[y0:y1, x0:x1] = colour
    truth = np.zeros(plate.shape[:2], bool)
    truth[y0:y1, x0:x1] = True
    return frame, truth


def test_walker_box_is_recovered():
    plate = textured()
    frame, truth = walker_frame(plate)
    matte = compute_matte(frame, plate)
    assert_array_equal(matte, truth)


def test_speckles_are_opened_away():
    plate = textured()
    frame, truth = walker_frame(plate)
    rng = np.random.default_rng(1)
    ys, xs = rng.integers(0, 120, 40), rng.integers(0, 160, 40)
    frame[ys, xs] = 1.0 - frame[ys, xs]
    matte = compute_matte(frame, plate, keep="all", min_area_frac=0)
    assert_array_equal(matte, truth)


def test_walker_split_by_a_pillar_keeps_both_halves():
    plate = textured(seed=2)
    frame, truth = walker_frame(plate, box=(20, 100, 50, 90))
    frame[:, 66:74] = plate[:, 66:74]  # a pillar in front of the walker
    truth[:, 66:74] = False
    far, far_truth = walker_frame(plate, box=(5, 15, 140, 155))  # a small far blob
    frame[5:15, 140:155] = far[5:15, 140:155]
    matte = compute_matte(frame, plate)
    assert_array_equal(matte, truth)
    everything = compute_matte(frame, plate, keep="all")
    assert_array_equal(everything, truth | far_truth)


def test_small_holes_are_filled_and_large_ones_kept():
    plate = textured(seed=3)
    frame, truth = walker_frame(plate, box=(10, 110, 40, 100))
    frame[50:53, 60:63] = plate[50:53, 60:63]  # 9 px where the colours match
    frame[20:60, 70:90] = plate[20:60, 70:90]  # 800 px gap, e.g. arm and body
    truth[20:60, 70:90] = False
    matte = compute_matte(frame, plate, close_px=0)
    assert_array_equal(matte, truth)


def test_empty_scene_gives_an_empty_matte():
    plate = textured()
    rng = np.random.default_rng(4)
    frame = plate + np.float32(0.004) * rng.standard_normal(plate.shape, dtype=np.float32)
    assert not compute_matte(frame, plate).any()
    assert not compute_matte(frame, plate, threshold="auto").any()


def test_auto_threshold_follows_the_noise():
    rng = np.random.default_rng(5)
    plate = np.full((200, 200, 3), 0.2, np.float32)
    c = 0.001625  # perceptual(x) = (sqrt(x + c) - sqrt(c)) / (sqrt(1 + c) - sqrt(c))
    unit = np.sqrt(1 + c) - np.sqrt(c)
    for sigma in (0.005, 0.02):
        # A frame whose perceptual values carry Gaussian noise of deviation sigma.
        p = perceptual(plate) + sigma * rng.standard_normal(plate.shape)
        frame = ((p * unit + np.sqrt(c)) ** 2 - c).astype(np.float32)
        dist = colour_distance(frame, plate)
        # The median of the largest of three |N(0, s)| is 1.27 s.
        assert_allclose(np.median(dist), 1.27 * sigma, rtol=0.05)
        assert_allclose(auto_threshold(dist), max(0.02, 8 * 1.27 * sigma), rtol=0.05)


def test_fixed_and_auto_thresholds_find_a_walker_in_noise():
    rng = np.random.default_rng(6)
    plate = textured(200, 200, seed=6)
    frame, truth = walker_frame(plate, box=(40, 160, 80, 120))
    frame += np.float32(0.01) * rng.standard_normal(frame.shape, dtype=np.float32)
    for threshold in (None, "auto"):
        matte = compute_matte(frame, plate, threshold=threshold)
        assert np.count_nonzero(matte & truth) >= 0.99 * truth.sum()
        assert np.count_nonzero(matte & ~truth) <= 0.01 * truth.sum()


def test_png_and_exr_inputs_give_the_same_matte():
    plate = textured(seed=7)
    frame, truth = walker_frame(plate, colour=(0.3, 0.35, 0.25))

    def via_8bit(img):
        return srgb_to_linear(np.round(linear_to_srgb(img) * 255) / 255).astype(np.float32)

    exr = compute_matte(frame, plate)
    png = compute_matte(via_8bit(frame), via_8bit(plate))
    assert_array_equal(exr, truth)
    assert_array_equal(png, truth)


def test_nan_pixels_are_not_matte():
    plate = textured()
    frame, truth = walker_frame(plate)
    frame[0:5, 0:5] = np.nan
    matte, dist = compute_matte(frame, plate, return_distance=True, keep="all")
    assert_array_equal(matte, truth)
    assert np.all(dist[0:5, 0:5] == 0)


def test_iter_mattes_streams_with_frame_numbers():
    plate = textured()
    frames = [walker_frame(plate, box=(30, 90, 10 + 20 * i, 30 + 20 * i)) for i in range(4)]
    out = list(iter_mattes(((1001 + i, f) for i, (f, _) in enumerate(frames)), plate))
    assert [n for n, _ in out] == [1001, 1002, 1003, 1004]
    for (_, matte), (_, truth) in zip(out, frames):
        assert_array_equal(matte, truth)
    with pytest.raises(InputError, match="frame 7: frame shape"):
        list(iter_mattes([(7, plate[:10])], plate))


@pytest.mark.parametrize("kwargs, message", [
    ({"threshold": "otsu"}, "threshold: expected a number, 'auto' or None"),
    ({"threshold": -1.0}, "threshold: expected a positive number"),
    ({"open_px": 1.5}, "open_px: expected a non-negative integer"),
    ({"keep": "largest"}, "keep: expected 'walker' or 'all'"),
    ({"min_area_frac": -0.1}, "min_area_frac: expected a non-negative number"),
])
def test_bad_options_name_the_argument(kwargs, message):
    with pytest.raises(InputError, match=message):
        MatteOptions(**kwargs)


def test_bad_images_name_the_argument():
    plate = textured()
    with pytest.raises(InputError, match="frame: expected an \\(H, W, 3\\) image"):
        compute_matte(plate[..., 0], plate)
    with pytest.raises(InputError, match="plate: expected float32"):
        compute_matte(plate, (plate * 255).astype(np.uint8))
    with pytest.raises(InputError, match="differs from plate shape"):
        compute_matte(plate[:10], plate)


def test_channel_reductions_equal_numpys_bit_for_bit():
    """The adaptive matte's fast per-pixel max and RMS over the 3 channels give
    exactly numpy's ``max(axis=2)`` and ``sqrt(mean(x * x, axis=2))``."""
    from walkswap.matte import _max3, _rms3

    rng = np.random.default_rng(7)
    x = (rng.standard_normal((37, 53, 3)) * rng.uniform(0.01, 100.0, (37, 53, 1))) \
        .astype(np.float32)
    x[0, 0] = [np.inf, -1.0, 2.0]
    assert np.array_equal(_max3(x), x.max(axis=2))
    assert np.array_equal(_max3(np.abs(x)), np.abs(x).max(axis=2))
    ref = np.sqrt(np.mean(x * x, axis=2))
    got = _rms3(x)
    assert got.dtype == ref.dtype == np.float32
    assert np.array_equal(got, ref)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_fast_median_is_numpys(dtype):
    """matte._median gives np.median's value and type: odd and even sizes,
    ties, NaN (the result is NaN) and infinities, strided views."""
    from walkswap.matte import _median

    rng = np.random.default_rng(7)
    for trial in range(400):
        n = int(rng.integers(1, 60)) if trial % 2 else int(rng.integers(500, 5000))
        x = rng.standard_normal(n).astype(dtype)
        if trial % 5 == 0:
            x = np.round(x * 2).astype(dtype)                       # many ties
        if trial % 7 == 0:
            x[rng.integers(0, n, max(1, n // 9))] = np.nan
        if trial % 11 == 0:
            x[rng.integers(0, n, max(1, n // 9))] = rng.choice([np.inf, -np.inf])
        want, got = np.median(x), _median(x)
        assert type(got) is type(want), (n, trial)
        np.testing.assert_array_equal(got, want, err_msg=f"n={n} trial={trial}")
    img = rng.random((37, 52)).astype(dtype)
    assert _median(img[::2, ::2]) == np.median(img[::2, ::2])
