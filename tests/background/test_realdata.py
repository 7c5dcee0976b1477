"""The plate and mattes of a real walk (../shared/realdata/walking/walking.avi).

320x240 MJPEG, 156 frames, one walker in frames 35-115 walking right to
left, about 137 px tall; no ground-truth masks, so the checks are what a
compositor would look at: the plate matches the walker-free frames, the
walker-free frames give empty mattes, and the mattes of the walk are one
person-sized blob moving right to left.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from walkswap.background import HistogramModeBackground, MedianBackground, build_plate
from walkswap.io.color import linear_to_srgb
from walkswap.matte import MatteOptions, iter_mattes

pytestmark = pytest.mark.realdata

SHARED = Path(__file__).resolve().parents[2] / ".." / "shared"
MOVIE = SHARED / "realdata" / "walking" / "walking.avi"


@pytest.fixture(scope="module")
def walk():
    if not MOVIE.exists():
        pytest.skip("real material not available: ../shared/realdata/walking/walking.avi")
    from walkswap.io.movie import MovieCursor, probe_movie

    n, _, _ = probe_movie(MOVIE)
    with MovieCursor(MOVIE) as cursor:
        return [(i, cursor.read(i)) for i in range(1, n + 1)]


@pytest.fixture(scope="module")
def plate(walk):
    return build_plate(HistogramModeBackground(), lambda: iter(walk))


def walker_free_mean(walk):
    return np.mean([f for i, f in walk if i < 30 or i > 120], axis=0)


@pytest.mark.parametrize("model_cls", [HistogramModeBackground, MedianBackground])
def test_plate_shows_no_trace_of_the_walker(walk, model_cls):
    plate = build_plate(model_cls(), lambda: iter(walk))
    reference = walker_free_mean(walk)
    # The walker's path: where some frame of the walk differs strongly from
    # the walker-free background.
    during = np.stack([f for i, f in walk if 35 <= i <= 115])
    path = (np.abs(linear_to_srgb(during) - linear_to_srgb(reference)).max(axis=(0, 3)) > 0.2)
    assert path.mean() > 0.05
    err = linear_to_srgb(plate)[path] - linear_to_srgb(reference)[path]
    assert 10 * np.log10(1.0 / np.mean(err ** 2)) >= 42.0
    assert np.abs(err).max() < 0.05  # under 13 code values anywhere on the path


@pytest.mark.parametrize("threshold", [None, "auto"])
def test_mattes_follow_one_walker(walk, plate, threshold):
    mattes = dict(iter_mattes(iter(walk), plate, MatteOptions(threshold=threshold)))
    empty = [i for i in mattes if i < 30 or i > 125]
    assert all(mattes[i].mean() < 0.001 for i in empty)
    centres = []
    for i in range(50, 101, 5):
        ys, xs = np.nonzero(mattes[i])
        assert 125 <= ys.max() - ys.min() + 1 <= 160, i  # the walker is ~137 px tall
        assert xs.max() - xs.min() + 1 < 100, i
        centres.append(xs.mean())
    assert np.all(np.diff(centres) < 0)  # right to left
