"""Frame sequences: patterns, ranges, discovery, gaps, streaming, broken frames."""

from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from iotest_helpers import gradient, srgb_decode_reference, write_codes_cv2
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.errors import InputError, SequenceError
from walkswap.io import (
    FrameSequence,
    format_frames,
    frame_path,
    open_sequence,
    parse_frame_range,
    write_image,
)

# --- frame ranges --------------------------------------------------------------------


@pytest.mark.parametrize("text,expected", [
    ("1001-1005", [1001, 1002, 1003, 1004, 1005]),
    ("1-10x2", [1, 3, 5, 7, 9]),
    ("1,3,5-7", [1, 3, 5, 6, 7]),
    ("7", [7]),
    (" 1 - 3 ", [1, 2, 3]),
    ("5-7,1-2", [1, 2, 5, 6, 7]),
    ("1-10y3", [2, 3, 5, 6, 8, 9]),
    ("3-1", [1, 2, 3]),
])
def test_parse_frame_range(text, expected):
    assert parse_frame_range(text) == expected


@pytest.mark.parametrize("text", ["", "  ", "abc", "1-", "1--", "1,,x", "1.5", "1-2x0.5",
                                  "1-99999999999"])
def test_parse_frame_range_junk(text):
    with pytest.raises(InputError):
        parse_frame_range(text)


def _ranges_text(frames: list[int]) -> str:
    """Build a range string by hand: consecutive runs as a-b."""
    parts, start = [], frames[0]
    for prev, cur in zip(frames, frames[1:] + [None]):
        if cur != prev + 1 if cur is not None else True:
            parts.append(str(start) if start == prev else f"{start}-{prev}")
            start = cur
    return ",".join(parts)


@given(st.lists(st.integers(0, 50000), min_size=1, max_size=40, unique=True))
def test_parse_frame_range_roundtrip(frames):
    frames = sorted(frames)
    assert parse_frame_range(_ranges_text(frames)) == frames


@given(st.integers(-100, 5000), st.integers(0, 300), st.integers(1, 17))
def test_parse_frame_range_step(start, length, step):
    assert parse_frame_range(f"{start}-{start + length}x{step}") == \
        list(range(start, start + length + 1, step))


def test_format_frames():
    assert format_frames([1005, 1006, 1007, 1010]) == "1005-1007, 1010"
    assert format_frames([3]) == "3"
    many = list(range(0, 100, 2))
    assert format_frames(many, limit=3) == "0, 2, 4, ... (50 frames in 50 runs)"


# --- output patterns ------------------------------------------------------------------


@pytest.mark.parametrize("pattern,frame,expected", [
    ("out/matte.####.png", 1001, "out/matte.1001.png"),
    ("out/matte.%04d.png", 1001, "out/matte.1001.png"),
    ("out/matte.@@@@.png", 7, "out/matte.0007.png"),
    ("m.####.exr", 7, "m.0007.exr"),
    ("m.#.exr", 7, "m.7.exr"),
    ("m.@.exr", 1234, "m.1234.exr"),
    ("m.%06d.exr", 42, "m.000042.exr"),
    ("m.%d.exr", 42, "m.42.exr"),
    ("m.####.exr", 12345, "m.12345.exr"),
    ("v002/plate_####.tif", 5, "v002/plate_0005.tif"),
])
def test_frame_path(pattern, frame, expected):
    assert frame_path(pattern, frame) == expected


def test_frame_path_needs_placeholder():
    with pytest.raises(InputError, match="no frame number placeholder"):
        frame_path("out/matte.png", 1)
    with pytest.raises(InputError, match="no frame number placeholder"):
        frame_path("out/matte.1001.png", 1)
    with pytest.raises(TypeError, match="frame must be an int"):
        frame_path("m.####.png", 1.0)


# --- discovery ------------------------------------------------------------------------


def _touch(d: Path, names):
    for n in names:
        (d / n).write_bytes(b"")


def _placeholder(style: str, pad: int) -> str:
    return {"hash": "#" * pad, "at": "@" * pad, "printf": f"%0{pad}d"}[style]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(style=st.sampled_from(["hash", "at", "printf"]),
       pad=st.integers(1, 6),
       prefix=st.sampled_from(["shot.", "plate_", "a.b.", "v2/take.", ""]),
       ext=st.sampled_from([".exr", ".png"]),
       frames=st.lists(st.integers(0, 30000), min_size=1, max_size=12, unique=True))
def test_discovery_roundtrip(style, pad, prefix, ext, frames):
    frames = sorted(frames)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sub = root / os.path.dirname(prefix)
        sub.mkdir(parents=True, exist_ok=True)
        base = os.path.basename(prefix)
        _touch(sub, [f"{base}{str(f).zfill(pad)}{ext}" for f in frames])
        # Decoys: more padding than the pattern, another extension, a temp file.
        _touch(sub, [f"{base}0{str(frames[0]).zfill(pad)}{ext}",
                     f"{base}{str(frames[0]).zfill(pad)}.jpg",
                     f".{base}{str(frames[0]).zfill(pad)}{ext}.tmp-x{ext}"])
        pattern = str(root / f"{prefix}{_placeholder(style, pad)}{ext}")

        seq = open_sequence(pattern, allow_gaps=True)
        assert seq.frames == tuple(frames)
        assert len(seq) == len(frames)
        assert not seq.is_movie and seq.pattern == pattern
        for f in frames:
            assert seq.path(f) == str(sub / f"{base}{str(f).zfill(pad)}{ext}")
            assert frame_path(pattern, f) == seq.path(f)

        missing = sorted(set(range(frames[0], frames[-1] + 1)) - set(frames))
        if missing:
            with pytest.raises(SequenceError, match="missing frames") as err:
                open_sequence(pattern)
            assert str(missing[0]) in str(err.value)
        else:
            assert open_sequence(pattern).frames == tuple(frames)


def test_gap_names_missing_frames(tmp_path):
    have = [1001, 1002, 1003, 1004, 1008, 1009, 1011]
    _touch(tmp_path, [f"shot.{f}.exr" for f in have])
    pattern = str(tmp_path / "shot.####.exr")
    with pytest.raises(SequenceError) as err:
        open_sequence(pattern)
    assert str(err.value).startswith(f"{pattern}: missing frames 1005-1007, 1010 ")
    assert open_sequence(pattern, allow_gaps=True).frames == tuple(have)


def test_all_pattern_styles_agree(tmp_path):
    _touch(tmp_path, [f"p.{f:04d}.png" for f in range(1, 6)])
    for p in ("p.####.png", "p.@@@@.png", "p.%04d.png"):
        assert open_sequence(tmp_path / p).frames == (1, 2, 3, 4, 5)


def test_explicit_range_subset(tmp_path):
    _touch(tmp_path, [f"s.{f}.exr" for f in range(1001, 1021)])
    pattern = str(tmp_path / "s.####.exr")
    assert open_sequence(pattern, frames="1005-1010").frames == tuple(range(1005, 1011))
    assert open_sequence(pattern, frames="1001-1020x5").frames == (1001, 1006, 1011, 1016)
    assert open_sequence(pattern, frames=[1003, 1001]).frames == (1001, 1003)
    embedded = str(tmp_path / "s.1002-1004####.exr")
    assert open_sequence(embedded).frames == (1002, 1003, 1004)
    with pytest.raises(InputError, match="either in the pattern or as frames"):
        open_sequence(embedded, frames="1002")


def test_requested_range_outside_disk(tmp_path):
    _touch(tmp_path, [f"s.{f}.exr" for f in range(1001, 1011)])
    pattern = str(tmp_path / "s.####.exr")
    with pytest.raises(SequenceError, match=r"requested frames 995-1000 are outside .*1001-1010"):
        open_sequence(pattern, frames="995-1005")
    with pytest.raises(SequenceError, match="outside"):
        open_sequence(pattern, frames="1010-1012", allow_gaps=True)


def test_requested_range_with_gap(tmp_path):
    _touch(tmp_path, [f"s.{f:04d}.exr" for f in (1, 2, 3, 6, 7)])
    pattern = str(tmp_path / "s.####.exr")
    with pytest.raises(SequenceError, match="missing frames 4-5"):
        open_sequence(pattern, frames="2-7")
    assert open_sequence(pattern, frames="2-7", allow_gaps=True).frames == (2, 3, 6, 7)
    # A gap outside the requested frames does not matter.
    assert open_sequence(pattern, frames="1-3").frames == (1, 2, 3)


def test_no_match_and_bad_range(tmp_path):
    pattern = str(tmp_path / "none.####.exr")
    with pytest.raises(InputError, match="no file matches the pattern") as err:
        open_sequence(pattern)
    assert err.value.path == pattern
    _touch(tmp_path, ["a.0001.exr"])
    with pytest.raises(InputError, match="invalid frame range") as err:
        open_sequence(tmp_path / "a.####.exr", frames="one-two")
    assert err.value.path == str(tmp_path / "a.####.exr")


def test_single_image_file(tmp_path):
    write_image(tmp_path / "plate.1001.exr", gradient(4, 6))
    write_image(tmp_path / "still.png", gradient(4, 6))
    seq = open_sequence(tmp_path / "plate.1001.exr")
    assert seq.frames == (1001,)
    assert seq.path(1001) == str(tmp_path / "plate.1001.exr")
    assert seq.resolution == (6, 4)
    assert open_sequence(tmp_path / "still.png").frames == (1,)
    with pytest.raises(InputError, match="no such file"):
        open_sequence(tmp_path / "other.png")


# --- reading frames -------------------------------------------------------------------


def _png_plate(d: Path, frames, h=6, w=8):
    """PNG frames whose code values encode the frame number; returns codes per frame."""
    codes = {}
    for f in frames:
        c = np.zeros((h, w, 3), np.uint16)
        c[..., 0] = f % 65536
        c[..., 1] = np.arange(w)[None, :] * 1000
        c[..., 2] = np.arange(h)[:, None] * 5000
        write_codes_cv2(d / f"plate.{f:04d}.png", c)
        codes[f] = c
    return codes


def test_read_and_iterate(tmp_path):
    codes = _png_plate(tmp_path, range(1001, 1006))
    seq = open_sequence(tmp_path / "plate.####.png")
    assert seq.resolution == (8, 6)
    got = list(seq)
    assert [f for f, _ in got] == list(range(1001, 1006))
    for f, img in got:
        assert img.dtype == np.float32 and img.shape == (6, 8, 3)
        assert_allclose(img, srgb_decode_reference(codes[f], 65535), rtol=1e-6, atol=1e-9)
    assert_array_equal(seq.read(1003), got[2][1])
    with pytest.raises(SequenceError, match="not in the sequence") as err:
        seq.read(999)
    assert err.value.frame == 999


def test_a_fresh_sequence_names_its_files_from_several_threads_at_once(tmp_path, monkeypatch):
    # the frames are read on threads (Sequence.__iter__, stream_mattes): a
    # thread must never see the pattern's parser half set up by another
    import threading

    import walkswap.io.sequence as sequence_mod

    _png_plate(tmp_path, range(1001, 1004))
    seq = open_sequence(tmp_path / "plate.####.png")
    inside, release = threading.Event(), threading.Event()
    real = sequence_mod._fileseq

    calls = []

    def slow(pattern):
        calls.append(pattern)
        if len(calls) == 2:            # the first caller stops half-way: the
            inside.set()               # placeholder test done, the parser not yet
            release.wait(5)
        return real(pattern)

    monkeypatch.setattr(sequence_mod, "_fileseq", slow)
    sequence_mod._pattern.cache_clear()      # the placeholder test parses afresh
    seq._cache.placeholder = seq._cache.fileseq = None
    got = {}
    worker = threading.Thread(target=lambda: got.setdefault("a", seq.path(1002)))
    worker.start()
    assert inside.wait(5)
    try:                               # the main thread asks while the other parses
        assert seq.path(1003).endswith("plate.1003.png")
    finally:
        release.set()
    worker.join(5)
    assert got["a"].endswith("plate.1002.png")


def test_iterating_reads_ahead_and_keeps_frame_order_and_errors(tmp_path):
    _png_plate(tmp_path, range(1001, 1009))
    (tmp_path / "plate.1005.png").write_bytes(b"not a png")
    seq = open_sequence(tmp_path / "plate.####.png")
    seen = []
    with pytest.raises(SequenceError) as err:
        for f, _img in seq:
            seen.append(f)
    assert seen == [1001, 1002, 1003, 1004] and err.value.frame == 1005


def test_exr_sequence_stays_linear(tmp_path):
    imgs = {f: gradient(4, 5) * f for f in (1, 2, 3)}
    for f, im in imgs.items():
        write_image(tmp_path / f"lin.{f:04d}.exr", im)
    seq = open_sequence(tmp_path / "lin.%04d.exr")
    for f, im in seq:
        assert_allclose(im, imgs[f], rtol=2.0 ** -10)


@pytest.mark.parametrize("kind", ["zero", "text", "truncated", "corrupt"])
def test_broken_frame_names_file_and_frame(tmp_path, kind):
    _png_plate(tmp_path, [1, 2, 3])
    bad = tmp_path / "plate.0002.png"
    data = bad.read_bytes()
    if kind == "zero":
        bad.write_bytes(b"")
    elif kind == "text":
        bad.write_text("not an image\n" * 10)
    elif kind == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    else:
        bad.write_bytes(data[:60] + b"\xff" * 40 + data[100:])
    seq = open_sequence(tmp_path / "plate.####.png")
    with pytest.raises(SequenceError) as err:
        seq.read(2)
    assert str(err.value).startswith(f"{bad} frame 2: ")
    assert err.value.frame == 2
    with pytest.raises(SequenceError, match="frame 2"):
        for _ in seq:
            pass


def test_mixed_resolution_named(tmp_path):
    _png_plate(tmp_path, [10, 11])
    _png_plate(tmp_path, [12], h=7, w=8)
    seq = open_sequence(tmp_path / "plate.####.png")
    seq.read(11)
    msg = r"resolution 8x7 differs from 8x6 of the first frame \(10\)"
    with pytest.raises(SequenceError, match=msg) as err:
        seq.read(12)
    assert err.value.frame == 12 and err.value.path.endswith("plate.0012.png")


def test_wrong_channel_count_in_sequence(tmp_path):
    # (PNG cannot name channels: a 2-channel PNG is grey + alpha, which is fine.)
    write_image(tmp_path / "plate.0001.exr", np.zeros((6, 8, 3), np.float32))
    write_image(tmp_path / "plate.0002.exr", np.zeros((6, 8, 2), np.float32), channels=["U", "V"])
    seq = open_sequence(tmp_path / "plate.####.exr")
    with pytest.raises(SequenceError, match="plate.0002.exr frame 2: expected 3 channels, got 2"):
        seq.read(2)


def test_frame_sequence_validation_and_pickle(tmp_path):
    with pytest.raises(ValueError, match="strictly ascending"):
        FrameSequence(pattern="a.####.exr", frames=(2, 1), is_movie=False)
    with pytest.raises(ValueError, match="must not be empty"):
        FrameSequence(pattern="a.####.exr", frames=(), is_movie=False)
    with pytest.raises(TypeError, match="frames must be a sequence of ints"):
        FrameSequence(pattern="a.####.exr", frames=(1.5,), is_movie=False)
    _png_plate(tmp_path, [1, 2])
    seq = FrameSequence(pattern=str(tmp_path / "plate.####.png"), frames=[1, 2], is_movie=False)
    assert seq.frames == (1, 2)
    assert seq.resolution == (8, 6)
    clone = pickle.loads(pickle.dumps(seq))
    assert clone.frames == seq.frames and clone.resolution == (8, 6)
    assert_array_equal(clone.read(2), seq.read(2))
