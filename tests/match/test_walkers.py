"""Several walkers one after another: found in order, one matte (and track) each."""

from __future__ import annotations

import numpy as np
import pytest

from walkswap.errors import InputError
from walkswap.match.walkers import find_walkers, select_walker, walker_mattes

H, W = 96, 128


def _two_walkers(n=44):
    """Walker A crosses right to left in rows 3-24, walker B in rows 20-41 (both in
    view in rows 20-24: A leaving on the left, B entering on the right), and a small
    flicker of leaves in the top corner in rows 0-5."""
    m = np.zeros((n, H, W), bool)
    truth = {"A": [], "B": []}
    for i in range(n):
        if 3 <= i <= 24:
            x = int(W - 6 * (i - 3))
            m[i, 30:80, max(0, x - 10):min(W, x + 10)] = True
            truth["A"].append(i)
        if 20 <= i <= 41:
            x = int(W + 4 - 6 * (i - 20))
            m[i, 28:82, max(0, x - 11):min(W, x + 11)] = True
            truth["B"].append(i)
        if i <= 5:
            m[i, 2:5, 2:6] = True
    return m, truth


def test_walkers_one_after_another_are_found_in_order():
    m, truth = _two_walkers()
    walkers = find_walkers(m)
    assert [w.index for w in walkers] == [1, 2]
    a, b = walkers
    # every frame of each walker, a frame or two at the borders aside
    assert set(a.rows) <= set(truth["A"]) and len(a.rows) >= len(truth["A"]) - 2
    assert set(b.rows) <= set(truth["B"]) and len(b.rows) >= len(truth["B"]) - 2
    assert a.first < b.first


def test_walker_mattes_keep_one_walker():
    m, truth = _two_walkers()
    a, b = find_walkers(m)
    only_b = walker_mattes(m, b)
    assert not only_b[truth["A"][0]:truth["B"][0]].any()     # A alone in view
    row = 22                                                  # both in view
    assert m[row, :, :20].any() and not only_b[row, :, :20].any()
    assert only_b[row].sum() == m[row, :, 60:].sum()
    assert not only_b[:3].any()                               # the leaves are nobody


def test_select_walker_records_which_one():
    m, _truth = _two_walkers()
    frames = list(range(1001, 1001 + len(m)))
    mattes, info, notes = select_walker(m, frames, 2, path="shot.mov")
    assert info["index"] == 2 and info["count"] == 2
    assert 1020 <= info["first_frame"] <= 1022 and 1040 <= info["last_frame"] <= 1042
    assert "walker 2 of 2" in notes[0]
    _m, info1, notes1 = select_walker(m, frames, None)
    assert info1["index"] == 1 and "--walker" in notes1[0]
    with pytest.raises(InputError, match=r"shot\.mov: walker 3: the shot has 2 walker\(s\)"):
        select_walker(m, frames, 3, path="shot.mov")


def test_a_single_walker_is_left_alone():
    m, _truth = _two_walkers()
    m[18:] = False
    mattes, info, notes = select_walker(m, list(range(len(m))), None)
    assert mattes is m or np.array_equal(mattes, m)
    assert info is None and notes == []


def test_the_walker_survives_the_tracks_file(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tracks"))
    from test_tracks import make_track

    from walkswap.tracks import read_tracks, write_tracks

    info = {"index": 2, "count": 2, "first_frame": 1001, "last_frame": 1004}
    t = make_track(5, walker=info)
    write_tracks(tmp_path / "t.json", t)
    assert read_tracks(tmp_path / "t.json").walker == info
    with pytest.raises(ValueError, match="walker: index 3 is not in 1..2"):
        make_track(5, walker={**info, "index": 3})


def test_job_and_cli_check_the_walker_number(tmp_path, capsys):
    from walkswap.cli import main
    from walkswap.jobfile import parse_job

    with pytest.raises(InputError, match="matcher.walker"):
        parse_job({"input": {"pattern": str(tmp_path / "x.####.png")},
                       "matcher": {"walker": 0}}, path=str(tmp_path / "job.yaml"))
    from walkswap.io import write_image

    write_image(str(tmp_path / "x.0001.png"), np.zeros((8, 8, 3), np.float32))
    rc = main(["-q", "track", str(tmp_path / "x.####.png"), "--walker", "0",
               "-o", str(tmp_path / "t.json")])
    assert rc == 2 and "--walker: walkers are numbered from 1" in capsys.readouterr().err
