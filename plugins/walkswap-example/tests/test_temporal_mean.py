"""Tests of the example plugin: hand-made shots, and walkswap's conformance suite."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.background import build_plate
from walkswap.errors import PluginError
from walkswap.plugins import validate_plugin_class
from walkswap.testing.conformance import background_model_tests
from walkswap_example import TemporalMeanBackground


def shot(n=24, h=8, w=12, seed=0):
    """Grey background (0.18) with noise; a 0.9 square, 2 px wide, crossing it."""
    rng = np.random.default_rng(seed)
    frames = []
    for i in range(n):
        f = 0.18 + rng.normal(0.0, 0.005, (h, w, 3)).astype(np.float32)
        f[2:5, i % w:i % w + 2] = 0.9
        frames.append((1001 + i, f))
    return frames


def test_contract():
    validate_plugin_class("background", TemporalMeanBackground, "temporal-mean")


def test_clipped_mean_removes_the_walker():
    frames = shot()
    plate = build_plate(TemporalMeanBackground(), lambda: iter(frames))
    assert plate.shape == (8, 12, 3) and plate.dtype == np.float32
    assert_allclose(plate, 0.18, atol=0.01)


def test_plain_mean_keeps_a_ghost():
    frames = shot()
    model = TemporalMeanBackground(clip=0)
    assert model.passes == 1
    plate = build_plate(model, lambda: iter(frames))
    # Rows 2-4 of column 5 are covered in 4 of the 24 frames (i = 4, 5, 16, 17).
    assert_allclose(plate[3, 5], 0.18 + 4 / 24 * (0.9 - 0.18), atol=0.01)


def test_nan_samples_are_left_out():
    frames = [(n, np.full((2, 3, 3), v, np.float32)) for n, v in ((1, 0.2), (2, 0.4), (3, 0.6))]
    frames[1][1][0, 0] = np.nan
    plate = build_plate(TemporalMeanBackground(clip=0), lambda: iter(frames))
    assert_allclose(plate[0, 0], (0.2 + 0.6) / 2, rtol=1e-6)
    assert_allclose(plate[1, 2], 0.4, rtol=1e-6)


def test_bad_options_name_the_plugin():
    with pytest.raises(PluginError, match="temporal-mean.*'clip'"):
        TemporalMeanBackground(clip=-1.0)
    with pytest.raises(PluginError, match="did you mean 'clip'"):
        TemporalMeanBackground(clpi=1.0)


@pytest.mark.parametrize("name, check", background_model_tests(TemporalMeanBackground))
def test_conformance(name, check):
    check()
