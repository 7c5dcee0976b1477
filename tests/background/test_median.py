"""Median background: hand-made answers (the oracle tests are in test_histogram)."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose

from walkswap.background import MedianBackground, build_plate


def stream(values, shape=(3, 4)):
    frames = [np.full(shape + (3,), v, np.float32) for v in values]
    return lambda: enumerate(frames)


def test_median_differs_from_the_mode():
    # Mode: 0.7 (4 of 10).  Median: the 5th smallest sample is 0.3.
    values = [0.1] * 3 + [0.3] * 3 + [0.7] * 4
    plate = build_plate(MedianBackground(), stream(values))
    assert_allclose(plate, 0.3, rtol=1e-6)


def test_seven_a_three_b_gives_a():
    plate = build_plate(MedianBackground(), stream([0.7, 0.3, 0.3, 0.3, 0.7, 0.3, 0.3, 0.3, 0.7,
                                                    0.3]))
    assert_allclose(plate, 0.3, rtol=1e-6)


def test_even_count_takes_the_lower_median():
    plate = build_plate(MedianBackground(), stream([0.7, 0.3] * 5))
    assert_allclose(plate, 0.3, rtol=1e-6)


def test_refined_to_the_mean_of_the_median_bin():
    # Bin 17 of 32 is [0.2822, 0.3164): it holds the 3rd of 5 samples.
    values = [0.1, 0.29, 0.30, 0.31, 0.8]
    plate = build_plate(MedianBackground(), stream(values))
    assert_allclose(plate, np.mean([0.29, 0.30, 0.31]), rtol=1e-6)


def test_one_pass_gives_the_bin_centre():
    plate = build_plate(MedianBackground(refine="center"), stream([0.1, 0.3, 0.8]))
    assert_allclose(plate, (17.5 / 32) ** 2, rtol=1e-6)
