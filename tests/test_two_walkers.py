"""Two people walking one after another: ../shared/realdata/outdoor/two_walkers.mp4.

A portrait phone clip (720x1280, 30 fps, 211 frames): the first walker
crosses in frames 28-112, the second in 113-201 (trees in the wind, hard
sun shadows).  No ground truth: the checks are that each walker gets a
track of its own, fitted where it is in the matte.
"""

import numpy as np
import pytest

pytestmark = [pytest.mark.realdata, pytest.mark.slow]


@pytest.fixture(scope="module")
def clip(shared):
    from walkswap.matte import compute_mattes
    from walkswap.io import open_sequence

    seq = open_sequence(str(shared("realdata", "outdoor", "two_walkers.mp4")))
    _plate, mattes = compute_mattes(seq)
    return seq, mattes


def test_each_walker_gets_a_track(clip):
    from walkswap.match.track import fit_walkers

    seq, mattes = clip
    assert seq.fps == 30.0
    spans = []
    for k, track in enumerate(fit_walkers(seq, mattes=mattes), start=1):
        w = track.walker
        assert w["index"] == k and w["count"] == 2
        rows = (track.frames >= w["first_frame"]) & (track.frames <= w["last_frame"])
        assert rows.sum() >= 60                       # about 3 s of walk each
        assert track.fitted[rows].mean() >= 0.9
        assert not track.fitted[~rows].any()          # the other walker is not this one
        assert track.setup.fps == 30.0
        spans.append((w["first_frame"], w["last_frame"]))
    (a0, a1), (b0, b1) = spans
    assert a1 < b0 + 5 and 20 <= a0 <= 35 and 190 <= b1 <= 205
