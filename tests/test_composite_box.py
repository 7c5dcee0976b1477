"""composite_frame works only in the box of the avatar and its shadow: the
result is the documented formula over the whole frame, and the plate itself
(bit for bit) wherever neither reaches."""

import numpy as np

from walkswap.composite import composite_frame


def _formula(plate, av, occ, shadow):
    """docs/compositing.md, per pixel, over the whole frame (float64)."""
    p = plate.astype(np.float64)
    base = p * (1.0 - np.clip(shadow, 0, 1))[..., None]
    rgb = av[..., :3] + base * (1.0 - av[..., 3:4])
    o = occ.astype(np.float64)[..., None]
    return p * o + rgb * (1.0 - o)


def test_composite_is_the_formula_and_the_plate_outside_the_box():
    rng = np.random.default_rng(5)
    h, w = 90, 160
    plate = rng.random((h, w, 3), dtype=np.float32)
    av = np.zeros((h, w, 4), np.float32)
    a = rng.random((30, 20, 1), dtype=np.float32)
    av[20:50, 70:90, 3:] = a
    av[20:50, 70:90, :3] = a * rng.random((30, 20, 3), dtype=np.float32)   # premultiplied
    shadow = np.zeros((h, w), np.float32)
    shadow[48:56, 60:100] = 0.6 * rng.random((8, 40), dtype=np.float32)
    occ = np.zeros((h, w), bool)
    occ[:, 80:84] = True                    # a pillar through the avatar and beyond it
    out = composite_frame(plate, av, occ, shadow=shadow)
    assert out.dtype == np.float32 and out.shape == (h, w, 4)
    assert np.all(out[..., 3] == 1.0)
    np.testing.assert_allclose(out[..., :3], _formula(plate, av, occ, shadow), atol=1e-6)
    touched = np.zeros((h, w), bool)
    touched[20:56, 60:100] = True
    assert np.array_equal(out[~touched][:, :3], plate[~touched])
    # no avatar and no shadow: the plate, opaque
    empty = composite_frame(plate, np.zeros_like(av), occ, shadow=np.zeros_like(shadow))
    assert np.array_equal(empty[..., :3], plate) and np.all(empty[..., 3] == 1.0)
    # the avatar alone at the frame's corner (the box reaches the edges)
    corner = np.zeros_like(av)
    corner[-5:, -7:] = (0.1, 0.2, 0.3, 0.5)
    got = composite_frame(plate, corner)
    np.testing.assert_allclose(got[..., :3], _formula(plate, corner, np.zeros((h, w)),
                                                      np.zeros((h, w))), atol=1e-6)
