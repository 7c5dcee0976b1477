"""The run's decode cache: frames decoded once, read back exactly, never stale."""

from __future__ import annotations

import os

import numpy as np
import pytest
from iotest_helpers import srgb_decode_reference, write_codes_cv2, write_exr_oiio

from walkswap.io import decode_cache as dc
from walkswap.io import open_sequence


def _codes(rng, h=24, w=32, top=255, dtype=np.uint8):
    return rng.integers(0, top + 1, size=(h, w, 3)).astype(dtype)


def _cached(folder):
    return sorted(p for p in os.listdir(folder) if p.endswith(".raw")) if os.path.isdir(
        folder) else []


@pytest.mark.parametrize("top,dtype", [(255, np.uint8), (65535, np.uint16)])
def test_a_cached_frame_reads_back_as_the_decoded_one(tmp_path, rng, top, dtype):
    codes = {f: _codes(rng, top=top, dtype=dtype) for f in (1, 2, 3)}
    for f, c in codes.items():
        write_codes_cv2(tmp_path / f"shot.{f:04d}.png", c)
    seq = open_sequence(str(tmp_path / "shot.####.png"))
    folder = tmp_path / "cache"
    with dc.active(folder):
        first = {f: seq.read(f) for f in seq.frames}
        assert len(_cached(folder)) == 3
        again = {f: seq.read(f) for f in seq.frames}
    for f in seq.frames:
        truth = srgb_decode_reference(codes[f], top)
        assert np.abs(first[f] - truth).max() < 1e-6
        assert np.array_equal(again[f], first[f])
        assert np.array_equal(seq.read(f), first[f])        # no cache: decoded again


def test_the_later_reads_come_from_the_cache(tmp_path, rng):
    write_codes_cv2(tmp_path / "shot.0001.png", _codes(rng))
    seq = open_sequence(str(tmp_path / "shot.####.png"))
    folder = tmp_path / "cache"
    with dc.active(folder):
        seq.read(1)
        (entry,) = _cached(folder)
        # what is cached is the decoder's codes: change them and the read follows
        with open(folder / entry, "r+b") as fh:
            fh.write(bytes([255]) * 9)
        got = seq.read(1)
    assert np.allclose(got[0, :3], 1.0)


def test_a_frame_changed_on_disk_is_decoded_afresh(tmp_path, rng):
    path = tmp_path / "shot.0001.png"
    write_codes_cv2(path, _codes(rng))
    seq = open_sequence(str(tmp_path / "shot.####.png"))
    folder = tmp_path / "cache"
    with dc.active(folder):
        seq.read(1)
        new = _codes(rng)
        write_codes_cv2(path, new)
        st = os.stat(path)
        os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10_000_000))
        got = seq.read(1)
    assert np.abs(got - srgb_decode_reference(new, 255)).max() < 1e-6


def test_a_short_entry_is_decoded_again(tmp_path, rng):
    codes = _codes(rng)
    write_codes_cv2(tmp_path / "shot.0001.png", codes)
    seq = open_sequence(str(tmp_path / "shot.####.png"))
    folder = tmp_path / "cache"
    with dc.active(folder):
        seq.read(1)
        (entry,) = _cached(folder)
        with open(folder / entry, "r+b") as fh:      # a disk that filled up
            fh.truncate(100)
        got = seq.read(1)
    assert np.abs(got - srgb_decode_reference(codes, 255)).max() < 1e-6


def test_float_frames_and_no_active_cache_write_nothing(tmp_path, rng):
    write_exr_oiio(tmp_path / "shot.0001.exr", rng.random((8, 10, 3)), ["R", "G", "B"])
    write_codes_cv2(tmp_path / "png.0001.png", _codes(rng))
    folder = tmp_path / "cache"
    with dc.active(folder):
        open_sequence(str(tmp_path / "shot.####.exr")).read(1)
    assert _cached(folder) == []
    open_sequence(str(tmp_path / "png.####.png")).read(1)
    assert _cached(folder) == []
    assert dc.current() is None


def test_which_shots_a_run_caches(tmp_path, rng, monkeypatch):
    for f in (1, 2):
        write_codes_cv2(tmp_path / f"shot.{f:04d}.png", _codes(rng, h=10, w=20))
    write_exr_oiio(tmp_path / "f.0001.exr", rng.random((8, 10, 3)), ["R", "G", "B"])
    seq = open_sequence(str(tmp_path / "shot.####.png"))
    assert dc.shot_bytes(seq) == 2 * 10 * 20 * 3
    out = tmp_path / "out"
    assert dc.folder_for(out, seq) == os.path.join(str(out), dc.FOLDER)
    assert dc.folder_for(out, seq, False) is None
    assert dc.folder_for(out, open_sequence(str(tmp_path / "f.####.exr")), True) is None
    monkeypatch.setattr(dc, "_free_bytes", lambda _f: 2 * 1200 - 1)   # a nearly full disk
    assert dc.folder_for(out, seq) is None
    monkeypatch.setattr(dc, "_free_bytes", lambda _f: 1e12)
    monkeypatch.setattr(dc, "LIMIT_BYTES", 1000)         # too large for auto
    assert dc.folder_for(out, seq) is None
    assert dc.folder_for(out, seq, True) is not None
    # removing it leaves the output folder's other files
    with dc.active(dc.folder_for(out, seq, True)):
        seq.read(1)
    (out / "keep.txt").write_text("x")
    dc.remove(out)
    assert sorted(os.listdir(out)) == ["keep.txt"]
