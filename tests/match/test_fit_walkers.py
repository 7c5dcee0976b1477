"""Two walkers one after another in one shot: one track each (fit_walkers)."""

from types import SimpleNamespace

import numpy as np
import pytest

from walkswap.errors import InputError
from walkswap.testing.scoring import score_motion

pytestmark = pytest.mark.slow

N, DELAY = 40, 34


@pytest.fixture(scope="module")
def two_walkers(make_case):
    case = make_case(n_frames=N, width=640, height=360, direction_deg=0.0,
                      motion="curves", seed=5)
    # the second walker walks the same line DELAY frames later: while the
    # first leaves on the right, the second enters on the left
    total = N + DELAY
    mattes = np.zeros((total,) + case.mattes.shape[1:], dtype=bool)
    mattes[:N] |= case.mattes
    mattes[DELAY:] |= case.mattes
    seq = SimpleNamespace(frames=list(range(1001, 1001 + total)), pattern="two.####.exr",
                          fps=25.0)
    return case, seq, mattes


def test_each_walker_gets_its_own_track(two_walkers):
    from walkswap.match.track import fit_walkers

    case, seq, mattes = two_walkers
    tracks = fit_walkers(seq, mattes=mattes, camera=case.setup)
    assert [t.walker["index"] for t in tracks] == [1, 2]
    assert all(t.walker["count"] == 2 for t in tracks)
    frames = np.array(seq.frames)
    for track, start in zip(tracks, (0, DELAY)):
        assert len(track.frames) == len(frames)          # each track spans the shot
        fitted = np.flatnonzero(track.fitted)
        # fitted only where this walker is, and in most of its frames
        assert fitted.min() >= start and fitted.max() < start + N
        assert len(fitted) >= 0.85 * N
        own = track.params[start:start + N]
        score = score_motion(own, case.params)
        assert score["rmse"]["position"] < 0.10
        assert score["rmse"]["hips"] < 8.0 and score["rmse"]["knees"] < 10.0
        assert score["identity_switches"] == 0


def test_the_walker_asked_for_and_a_walker_that_is_not_there(two_walkers):
    from walkswap.match.track import fit_shot

    case, seq, mattes = two_walkers
    second = fit_shot(seq, mattes=mattes, camera=case.setup, walker=2)
    assert second.walker == {"index": 2, "count": 2,
                                                   "first_frame": 1001 + DELAY,
                                                   "last_frame": 1000 + DELAY + N}
    assert any("2 walkers" in w for w in second.summary["warnings"])
    with pytest.raises(InputError, match=r"walker 3: the shot holds 2 walker\(s\)"):
        fit_shot(seq, mattes=mattes, camera=case.setup, walker=3)
