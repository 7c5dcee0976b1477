"""walkswap.preview: the H.264 preview movie through ffmpeg, decoded back with OpenCV."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from walkswap.errors import InputError
from walkswap.preview import MISSING_FFMPEG, PreviewWriter, preview_codes, write_preview

needs_ffmpeg = pytest.mark.skipif(shutil.which("ffmpeg") is None,
                                  reason="ffmpeg is not installed (Debian package ffmpeg)")


def _frames(n=12, width=160, height=90):
    """Linear frames a camera could give: smooth shading, fine texture, a moving square."""
    rng = np.random.default_rng(4)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    base = np.stack([0.05 + 0.5 * x / width, 0.1 + 0.4 * y / height,
                     0.3 + 0.2 * np.sin(x / 9.0) * np.cos(y / 7.0)], axis=-1)
    base *= 1.0 + 0.05 * rng.standard_normal((height, width, 1)).astype(np.float32)
    out = []
    for i in range(n):
        f = base.copy()
        x0 = 10 + 8 * i
        f[30:60, x0:x0 + 25] = (0.6, 0.15, 0.05)
        out.append(np.clip(f, 0, 1).astype(np.float32))
    return out


def _decode(path):
    import cv2

    cap = cv2.VideoCapture(str(path))
    try:
        fps = cap.get(cv2.CAP_PROP_FPS)
        frames = []
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            frames.append(bgr[..., ::-1].astype(int))
    finally:
        cap.release()
    return frames, fps


@needs_ffmpeg
def test_movie_decodes_to_the_frames(tmp_path):
    frames = _frames()
    path = tmp_path / "preview.mp4"
    assert write_preview(path, frames, fps=25) == str(path)
    decoded, fps = _decode(path)
    assert len(decoded) == len(frames)
    assert decoded[0].shape == (90, 160, 3)
    assert fps == pytest.approx(25.0)
    for i in (0, 5, 11):
        codes = preview_codes(frames[i]).astype(int)
        # H.264 at crf 18 with 4:2:0 chroma: a code or two on average, more
        # only at the square's coloured edges
        assert np.abs(decoded[i] - codes).mean() < 3.0
        assert np.percentile(np.abs(decoded[i] - codes), 99) < 25
    # the square moved: frames are in order, not repeated
    assert np.abs(decoded[11] - decoded[0]).mean() > 3.0
    # nothing but the movie in the folder (the temporary name is gone)
    assert [p.name for p in tmp_path.iterdir()] == ["preview.mp4"]


@needs_ffmpeg
def test_odd_size_is_padded_and_ntsc_rate_is_exact(tmp_path):
    frames = [f[:89, :159] for f in _frames(n=4)]
    path = tmp_path / "odd.mp4"
    write_preview(path, frames, fps=24000 / 1001)
    decoded, fps = _decode(path)
    assert len(decoded) == 4 and decoded[0].shape == (90, 160, 3)
    assert fps == pytest.approx(24000 / 1001, abs=1e-3)
    codes = preview_codes(frames[2]).astype(int)
    assert np.abs(decoded[2][:89, :159] - codes).mean() < 3.0


@needs_ffmpeg
def test_same_frames_same_bytes(tmp_path):
    frames = _frames(n=6)
    a, b = tmp_path / "a.mp4", tmp_path / "b.mp4"
    write_preview(a, frames, fps=25)
    # uint8 codes in give the same movie as the linear frames they encode
    write_preview(b, [preview_codes(f) for f in frames], fps=25)
    assert a.read_bytes() == b.read_bytes()


@needs_ffmpeg
def test_killed_ffmpeg_leaves_no_movie(tmp_path):
    frames = _frames(n=3)
    path = tmp_path / "preview.mp4"
    writer = PreviewWriter(path, width=160, height=90, fps=25)
    writer.write(frames[0])
    writer._proc.kill()            # ffmpeg dies mid-stream
    writer._proc.wait()
    with pytest.raises(InputError) as info:
        for _ in range(200):       # the pipe fills or breaks, then close() sees the status
            writer.write(frames[1])
        writer.close()
    assert "ffmpeg" in str(info.value)
    assert list(tmp_path.iterdir()) == []


@needs_ffmpeg
def test_error_inside_the_block_leaves_no_movie(tmp_path):
    path = tmp_path / "preview.mp4"
    with pytest.raises(RuntimeError):
        with PreviewWriter(path, width=160, height=90, fps=25) as writer:
            writer.write(_frames(n=1)[0])
            raise RuntimeError("the compositor failed")
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ValueError, match="expected 160x90"):
        with PreviewWriter(path, width=160, height=90, fps=25) as writer:
            writer.write(np.zeros((90, 150, 3), np.float32))
    assert list(tmp_path.iterdir()) == []


def test_missing_ffmpeg_warns_once_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    path = tmp_path / "preview.mp4"
    assert write_preview(path, _frames(n=2), fps=25) is None
    err = capsys.readouterr().err
    assert err == MISSING_FFMPEG + "\n"
    assert err.startswith("warning: ffmpeg is not on PATH")
    assert list(tmp_path.iterdir()) == []
    lines = []
    assert write_preview(path, _frames(n=2), fps=25, warn=lines.append) is None
    assert lines == [MISSING_FFMPEG]
    with pytest.raises(InputError, match="ffmpeg is not on PATH"):
        PreviewWriter(path, width=16, height=16, fps=25)


def test_argument_checks(tmp_path):
    with pytest.raises(ValueError, match="fps"):
        PreviewWriter(tmp_path / "x.mp4", width=16, height=16, fps=0)
    with pytest.raises(ValueError, match="crf"):
        PreviewWriter(tmp_path / "x.mp4", width=16, height=16, fps=25, crf=60)
    with pytest.raises(ValueError, match="frame"):
        preview_codes(np.zeros((4, 4)))
    # codes are the composite PNG's: the exact sRGB curve, rounded
    assert preview_codes(np.array([[[0.0, 0.2158605, 1.0]]], np.float32)).tolist() == \
        [[[0, 128, 255]]]
