"""Splitting a shot's mattes into walkers (walkswap.match.walkers)."""

import numpy as np
import pytest

from walkswap.match.walkers import Walker, find_walkers, walker_mattes

H, W = 120, 320


def _person(mask, cx, *, top=20, height=80, width=16, split=False):
    """A walker-shaped blob: head, torso, two legs; optionally broken at the knees."""
    x0 = int(round(cx - width / 2))
    head = top + height // 8
    mask[top:head, x0 + width // 4:x0 + 3 * width // 4] = True
    hips = top + height // 2
    mask[head:hips, x0:x0 + width] = True
    legs_from = hips + (height // 8 if split else 0)
    mask[legs_from:top + height, x0:x0 + width // 3] = True
    mask[legs_from:top + height, x0 + 2 * width // 3:x0 + width] = True


def _shot(n, people):
    """people: list of (first_index, last_index, x_at_first, pixels_per_frame, kwargs)."""
    mattes = np.zeros((n, H, W), dtype=bool)
    truth = []
    for first, last, x, v, kw in people:
        cols = {}
        for i in range(first, last + 1):
            cx = x + v * (i - first)
            _person(mattes[i], cx, **kw)
            cols[i] = cx
        truth.append(cols)
    return mattes, truth


def test_two_walkers_one_after_another_get_one_walker_each():
    frames = np.arange(1001, 1061)
    mattes, truth = _shot(60, [(2, 30, 20, 8, {}), (28, 57, 300, -8, {})])
    walkers = find_walkers(mattes, frames)
    assert [w.id for w in walkers] == [1, 2]
    assert (walkers[0].first, walkers[0].last) == (1003, 1031)
    assert (walkers[1].first, walkers[1].last) == (1029, 1058)
    for walker, cols in zip(walkers, truth):
        for frame, (x0, x1) in zip(walker.frames, walker.columns):
            cx = cols[int(frame) - 1001]
            assert x0 <= cx <= x1                         # the blob holds this walker
            assert x1 - x0 <= 20                          # and not the other one


def test_each_walker_matte_holds_only_that_walker():
    frames = np.arange(1, 41)
    # side by side, never overlapping (crossing walkers are one blob: not handled)
    mattes, _ = _shot(40, [(0, 39, 20, 2, {}), (0, 39, 300, -2, {"width": 20})])
    walkers = find_walkers(mattes, frames)
    assert len(walkers) == 2
    for walker, centre_at_0 in zip(walkers, (20, 300)):
        own = walker_mattes(mattes, frames, walker)
        assert own.shape == (40, H, W)
        for k in range(40):
            cols = np.flatnonzero(own[k].any(axis=0))
            cx = centre_at_0 + (2 if centre_at_0 == 20 else -2) * k
            assert abs(cols.mean() - cx) < 3
            # the other walker's pixels are gone, this one's are all there
            expect = np.zeros((H, W), dtype=bool)
            _person(expect, cx, width=16 if centre_at_0 == 20 else 20)
            assert np.array_equal(own[k], expect)


def test_a_matte_broken_at_the_knees_is_still_one_walker():
    mattes, _ = _shot(30, [(0, 29, 30, 6, {"split": True})])
    walkers = find_walkers(mattes, np.arange(30))
    assert len(walkers) == 1 and len(walkers[0].frames) == 30


def test_a_walker_cut_in_two_by_a_pillar_stays_whole():
    mattes, truth = _shot(40, [(0, 39, 20, 6, {})])
    mattes[:, :, 120:128] = False               # a thin pillar in front of the walk
    walkers = find_walkers(mattes, np.arange(40))
    assert len(walkers) == 1
    own = walker_mattes(mattes, np.arange(40), walkers[0])
    assert np.array_equal(own, mattes)          # both halves kept in every frame


def test_a_walker_hidden_behind_a_wide_pillar_keeps_its_number():
    mattes, _ = _shot(50, [(0, 49, 20, 6, {})])
    mattes[:, :, 140:200] = False               # wider than the walker: hidden for frames
    walkers = find_walkers(mattes, np.arange(50))
    assert len(walkers) == 1
    assert (walkers[0].first, walkers[0].last) == (0, 49)


def test_static_blobs_and_short_noise_are_not_walkers():
    mattes, _ = _shot(40, [(0, 39, 30, 6, {})])
    mattes[:, 10:60, 280:300] = True            # a ghost in the plate: never moves
    mattes[5:9, 90:100, 150:160] = True         # four frames of something
    walkers = find_walkers(mattes, np.arange(40))
    assert len(walkers) == 1
    assert walkers[0].columns[:, 1].max() < 280


def test_a_walker_lost_behind_an_occluder_keeps_its_number():
    mattes, _ = _shot(50, [(0, 49, 20, 6, {})])
    mattes[20:25] = False                       # hidden for five frames
    walkers = find_walkers(mattes, np.arange(50))
    assert len(walkers) == 1
    w = walkers[0]
    assert len(w.frames) == 50
    empty = w.columns[:, 1] <= w.columns[:, 0]
    assert np.array_equal(np.flatnonzero(empty), np.arange(20, 25))
    assert not walker_mattes(mattes, np.arange(50), w)[20:25].any()


def test_no_one_walking_gives_no_walkers():
    assert find_walkers(np.zeros((20, H, W), dtype=bool), np.arange(20)) == []


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="mattes must be"):
        find_walkers(np.zeros((5, H, W), dtype=bool), np.arange(4))
    with pytest.raises(ValueError, match="column ranges"):
        Walker(id=1, frames=[1, 2], columns=[[0, 1]])


def test_walker_output_names():
    from walkswap.match.walkers import walker_path

    assert walker_path("out/shot.tracks.json", 1, 1) == "out/shot.tracks.json"
    assert walker_path("out/shot.tracks.json", 2, 3) == "out/shot.tracks.w2.json"
    assert walker_path("out/walker{walker}.json", 3, 3) == "out/walker3.json"
    assert walker_path("out/walker{walker}.json", 1, 1) == "out/walker1.json"
