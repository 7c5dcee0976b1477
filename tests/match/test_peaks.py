"""The matcher's own smoothing and peak picking against SciPy's (the reference)."""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.match.peaks import find_peaks, gaussian_smooth

ndimage = pytest.importorskip("scipy.ndimage")
signal = pytest.importorskip("scipy.signal")


def _curves():
    rng = np.random.default_rng(11)
    for n in (1, 2, 3, 5, 17, 60, 250, 400):
        yield rng.random(n)
        # histogram-like: integer counts with flat runs and zeros
        yield rng.poisson(rng.uniform(0.2, 6.0), n).astype(float)
        # footholds: bumps a step apart on a low floor
        t = np.arange(n)
        yield sum(rng.uniform(3, 9) * np.exp(-0.5 * ((t - c) / rng.uniform(2, 6)) ** 2)
                  for c in rng.uniform(0, n, 6)) + rng.poisson(0.3, n)


@pytest.mark.parametrize("sigma", [0.7, 2.0, 4.0, 9.5])
def test_gaussian_smooth_is_scipys(sigma):
    for x in _curves():
        np.testing.assert_allclose(gaussian_smooth(x, sigma),
                                   ndimage.gaussian_filter1d(x, sigma), rtol=1e-12, atol=1e-12)


def test_find_peaks_is_scipys():
    checked = 0
    for x in _curves():
        for smooth in (None, 4.0):
            y = x if smooth is None else ndimage.gaussian_filter1d(x, smooth)
            for distance in (None, 1, 2.5, 7, 40):
                for height in (None, 0.15 * y.max() if y.size else None):
                    want, _ = signal.find_peaks(y, distance=distance, height=height)
                    got = find_peaks(y, distance=distance, height=height)
                    np.testing.assert_array_equal(got, want)
                    checked += want.size
    assert checked > 100          # the curves do have peaks to compare


def test_find_peaks_plateaus_and_ends():
    # a flat top counts once at its middle (rounded down); the ends never
    x = np.array([5, 1, 3, 3, 3, 3, 0, 2, 2, 0, 4, 4])
    np.testing.assert_array_equal(find_peaks(x), [3, 7])
    # the higher of two close peaks wins; a far one stays
    x = np.array([0, 2, 0, 5, 0, 0, 0, 0, 3, 0], dtype=float)
    np.testing.assert_array_equal(find_peaks(x, distance=3), [3, 8])
    np.testing.assert_array_equal(find_peaks(x, height=2.5), [3, 8])
    with pytest.raises(ValueError):
        find_peaks(x, distance=0.5)
