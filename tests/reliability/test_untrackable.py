"""Clips in which no walker can be tracked end with one clear line, exit status 2, no output.

Also: FFmpeg's own log lines (``moov atom not found``) never reach the
terminal, and a plate built from a handful of frames warns that the walker
will be in it.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from walkswap.cli import main
from walkswap.io import write_image

from cli_checks import user_error

REPO = Path(__file__).resolve().parents[2]


def _frames(tmp_path, n, blob_frames=(), *, size=(48, 64), seed=0):
    """A static, slightly noisy room; a dark blob walks right in ``blob_frames``."""
    rng = np.random.default_rng(seed)
    h, w = size
    yy, xx = np.mgrid[0:h, 0:w]
    room = np.stack([0.2 + 0.3 * xx / w, 0.3 + 0.2 * yy / h, np.full((h, w), 0.35)], -1)
    folder = tmp_path / "shot"
    folder.mkdir(exist_ok=True)
    for i in range(n):
        img = room + rng.normal(0, 0.002, room.shape)
        if i in blob_frames:
            x0 = 6 + 5 * i
            img[14:40, x0:x0 + 8] = 0.02
        write_image(str(folder / f"shot.{1001 + i:04d}.png"), img.astype(np.float32))
    return str(folder / "shot.####.png")


def test_no_moving_person(tmp_path, capsys):
    pattern = _frames(tmp_path, 12)
    out = tmp_path / "t.json"
    line = user_error(main(["-q", "track", pattern, "-o", str(out)]), capsys, pattern,
                      output=out)
    assert "no moving person" in line


def test_walker_in_too_few_frames(tmp_path, capsys):
    pattern = _frames(tmp_path, 14, blob_frames=range(5, 9))
    out = tmp_path / "t.json"
    line = user_error(main(["-q", "track", pattern, "-o", str(out)]), capsys, pattern,
                      output=out)
    assert "too short to track" in line and "4 frame(s)" in line and "1006-1009" in line


def test_plate_from_few_frames_warns(tmp_path, capsys):
    pattern = _frames(tmp_path, 5, blob_frames=(2,))
    plate = tmp_path / "plate.exr"
    assert main(["-q", "plate", pattern, "-o", str(plate)]) == 0
    err = capsys.readouterr().err
    assert "only 5 frame(s)" in err and "the walker will be in it" in err
    assert plate.exists()


def test_plate_from_enough_frames_does_not_warn(tmp_path, capsys):
    pattern = _frames(tmp_path, 10, blob_frames=(2,))
    assert main(["-q", "plate", pattern, "-o", str(tmp_path / "plate.exr")]) == 0
    assert capsys.readouterr().err == ""


@pytest.fixture
def truncated_mp4(tmp_path):
    """An mp4 cut in half: its moov atom (written last) is gone."""
    import cv2

    path = tmp_path / "whole.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (64, 48))
    if not writer.isOpened():
        pytest.skip("OpenCV here cannot write mp4")
    rng = np.random.default_rng(1)
    for _ in range(30):
        writer.write(rng.integers(0, 255, (48, 64, 3), dtype=np.uint8))
    writer.release()
    data = path.read_bytes()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) // 2])
    return cut


def test_truncated_movie_is_one_line_without_ffmpeg_logs(truncated_mp4, tmp_path):
    # a subprocess: FFmpeg writes to file descriptor 2, which capsys does not see
    out = tmp_path / "t.json"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop("OPENCV_FFMPEG_LOGLEVEL", None)
    env.pop("OPENCV_LOG_LEVEL", None)
    proc = subprocess.run([sys.executable, "-m", "walkswap.cli", "-q", "track",
                           str(truncated_mp4), "-o", str(out)],
                          capture_output=True, text=True, env=env, timeout=120)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("walkswap: error: ") and str(truncated_mp4) in lines[0]
    assert "truncated" in lines[0] and "moov" not in proc.stderr
    assert not out.exists()
