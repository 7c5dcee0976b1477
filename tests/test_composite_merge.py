"""Several walkers' avatars and shadows as one (walkswap.composite.merge_by_depth/merge_shadows)."""

import numpy as np
import pytest

from walkswap.composite import merge_by_depth, merge_shadows


def _layer(rgb, alpha, depth, where):
    rgba = np.zeros((2, 3, 4), np.float32)
    z = np.full((2, 3), np.inf, np.float32)
    rgba[where] = [c * alpha for c in rgb] + [alpha]
    z[where] = depth
    return rgba, z


def test_the_nearer_avatar_is_drawn_over_the_farther():
    red = _layer((1, 0, 0), 0.5, 3.0, (slice(None), slice(0, 2)))
    blue = _layer((0, 0, 1), 1.0, 5.0, (slice(None), slice(1, 3)))
    rgba, z = merge_by_depth([blue, red])
    # column 0: red alone; column 2: blue alone; column 1: half red over blue
    np.testing.assert_allclose(rgba[0, 0], [0.5, 0, 0, 0.5])
    np.testing.assert_allclose(rgba[0, 2], [0, 0, 1, 1])
    np.testing.assert_allclose(rgba[0, 1], [0.5, 0, 0.5, 1.0])
    np.testing.assert_array_equal(z[0], [3.0, 3.0, 5.0])
    # the order the layers come in does not matter
    again, z2 = merge_by_depth([red, blue])
    np.testing.assert_allclose(again, rgba)
    np.testing.assert_array_equal(z2, z)


def test_one_avatar_and_one_shadow_come_back_as_they_are():
    rng = np.random.default_rng(0)
    rgba = rng.random((4, 5, 4)).astype(np.float32)
    z = rng.random((4, 5)).astype(np.float32)
    out, out_z = merge_by_depth([(rgba, z)])
    assert np.array_equal(out, rgba) and np.array_equal(out_z, z)
    shadow = rng.random((4, 5)).astype(np.float32) * 0.7
    assert np.array_equal(merge_shadows([shadow]), shadow)
    assert merge_shadows([None, None]) is None


def test_shadows_combine_like_two_filters():
    a = np.full((2, 2), 0.5, np.float32)
    b = np.full((2, 2), 0.2, np.float32)
    np.testing.assert_allclose(merge_shadows([a, None, b]), 1 - (1 - 0.5) * (1 - 0.2))


def test_layers_of_another_size_are_refused():
    with pytest.raises(ValueError, match="differ in size"):
        merge_by_depth([_layer((1, 0, 0), 1, 1, (0, 0)),
                        (np.zeros((3, 3, 4), np.float32), np.zeros((3, 3), np.float32))])
    with pytest.raises(ValueError, match="at least one"):
        merge_by_depth([])
