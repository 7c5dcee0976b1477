"""Atomic writes: the temporaries a killed writer leaves, and their removal."""

from __future__ import annotations

import os

import pytest

from walkswap.io.atomic import TMP_MARK, atomic_path, remove_stale_temporaries


# Open atomic_path contexts that never exit, as in a process killed mid-write
# (closing one would clean up after it).
_DEAD_WRITERS = []


def _stale_temp_of(path) -> str:
    """The temporary that atomic_path makes for ``path``, left behind as by a SIGKILL."""
    gen = atomic_path(path)
    _DEAD_WRITERS.append(gen)
    tmp = gen.__enter__()
    with open(tmp, "wb") as fh:
        fh.write(b"partial")
    return tmp


def test_only_the_given_targets_temporaries_are_removed(tmp_path):
    (tmp_path / "passes").mkdir()
    mine = [_stale_temp_of(tmp_path / "passes" / f"walkswap.{f}.exr") for f in (1001, 1002)]
    other_frame = _stale_temp_of(tmp_path / "passes" / "walkswap.1003.exr")  # not asked for
    other_dir = _stale_temp_of(tmp_path / "walkswap.1001.exr")               # another folder
    keep = [tmp_path / "passes" / n for n in (".walkswap.1001.exr.bak", "walkswap.1001.exr",
                                              f".notes{TMP_MARK}x.txt",
                                              f"walkswap.1002.exr{TMP_MARK}x.exr")]
    for p in keep:
        p.write_bytes(b"x")
    (tmp_path / "passes" / f".walkswap.1002.exr{TMP_MARK}dir").mkdir()  # not a file
    targets = [tmp_path / "passes" / f"walkswap.{f}.exr" for f in (1001, 1002)]
    removed = remove_stale_temporaries(targets)
    assert removed == sorted(mine)
    assert not any(os.path.exists(p) for p in mine)
    assert all(os.path.exists(p) for p in [other_frame, other_dir, *keep])
    assert (tmp_path / "passes" / f".walkswap.1002.exr{TMP_MARK}dir").is_dir()
    assert remove_stale_temporaries(targets) == []


def test_missing_folder_and_names_holding_the_mark(tmp_path):
    assert remove_stale_temporaries([tmp_path / "nope" / "a.exr"]) == []
    odd = tmp_path / f"a{TMP_MARK}b.exr"      # a target whose own name holds ".tmp-"
    tmp = _stale_temp_of(odd)
    assert os.path.basename(tmp).startswith(f".a{TMP_MARK}b.exr{TMP_MARK}")
    assert remove_stale_temporaries([tmp_path / "a.exr"]) == []
    assert remove_stale_temporaries([odd]) == [tmp]


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="no symbolic links here")
def test_a_link_is_not_followed(tmp_path):
    target = tmp_path / "elsewhere.txt"
    target.write_text("keep")
    link = tmp_path / f".a.exr{TMP_MARK}abcdefgh.exr"
    link.symlink_to(target)
    assert remove_stale_temporaries([tmp_path / "a.exr"]) == []
    assert target.read_text() == "keep"
