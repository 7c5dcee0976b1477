"""Movie files as plates: OpenCV decoding, numbering from 1, errors."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from iotest_helpers import srgb_encode_reference

from walkswap.errors import InputError, SequenceError
from walkswap.io import open_sequence

LEVELS = [20, 60, 100, 140, 180, 220]  # grey code value of frame 1, 2, ...


@pytest.fixture
def movie(tmp_path):
    path = tmp_path / "walk.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 24, (64, 48))
    assert writer.isOpened()
    for level in LEVELS:
        frame = np.full((48, 64, 3), level, np.uint8)
        frame[:, :8] = (0, 0, 255)  # a red stripe (BGR) to check the channel order
        writer.write(frame)
    writer.release()
    return path


def _level(img):
    """Mean sRGB code value of the grey part of a decoded (linear) frame."""
    return float(srgb_encode_reference(img[:, 16:]).mean() * 255)


def test_movie_frames_numbered_from_one(movie):
    seq = open_sequence(movie)
    assert seq.is_movie and seq.pattern == str(movie)
    assert seq.frames == tuple(range(1, len(LEVELS) + 1))
    assert seq.resolution == (64, 48)
    assert seq.path(3) == str(movie)
    got = list(seq)
    assert [f for f, _ in got] == list(range(1, 7))
    for (f, img), level in zip(got, LEVELS):
        assert img.shape == (48, 64, 3) and img.dtype == np.float32
        assert abs(_level(img) - level) < 6, (f, _level(img))  # MJPG is lossy
        red = img[:, 1:6].reshape(-1, 3).mean(axis=0)
        assert red[0] > 0.7 and red[1] < 0.1 and red[2] < 0.1  # RGB, not BGR


def test_movie_random_access_and_subset(movie):
    seq = open_sequence(movie, frames="2-5x2")
    assert seq.frames == (2, 4)
    assert [abs(_level(img) - LEVELS[f - 1]) < 6 for f, img in seq] == [True, True]
    full = open_sequence(movie)
    # Out of order: forwards, backwards (reopens), forwards again.
    for f in (5, 2, 6, 1):
        assert abs(_level(full.read(f)) - LEVELS[f - 1]) < 6


def test_movie_range_outside(movie):
    with pytest.raises(SequenceError, match=r"outside the frames in the movie \(1-6\)"):
        open_sequence(movie, frames="5-9")


def test_garbage_movie(tmp_path):
    bad = tmp_path / "junk.mp4"
    bad.write_bytes(b"this is not a movie" * 50)
    with pytest.raises(InputError, match="cannot open movie") as err:
        open_sequence(bad)
    assert err.value.path == str(bad)


def test_missing_movie(tmp_path):
    with pytest.raises(InputError, match="movie file does not exist"):
        open_sequence(tmp_path / "nope.mov")
