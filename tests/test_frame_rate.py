"""A movie's own frame rate reaches the tracks, the BVH, the glTF and the preview.

The shot is a synthetic walk written as a 30 fps movie; its camera file says
25 fps, which the movie's own rate must beat.  ``--fps`` overrides both.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
from fractions import Fraction

import numpy as np
import pytest

from walkswap.io.movie import _snap_rate

HAVE_FFPROBE = shutil.which("ffmpeg") is not None and shutil.which("ffprobe") is not None


@pytest.mark.parametrize("measured, nominal", [(29.992892679459842, 30.0),
                                               (29.97003, 30000 / 1001),
                                               (25.0, 25.0), (23.976, 24000 / 1001),
                                               (59.9, 60000 / 1001), (12.5, 12.5),
                                               (0.0, None), (float("nan"), None)])
def test_container_rates_snap_to_nominal_rates(measured, nominal):
    got = _snap_rate(measured)
    if nominal is None:
        assert got is None
    else:
        assert got == pytest.approx(nominal, rel=1e-9)


def test_image_sequences_have_no_rate_of_their_own(tmp_path):
    from walkswap.io import open_sequence, write_image

    for f in (1, 2):
        write_image(str(tmp_path / f"s.{f:04d}.png"), np.zeros((8, 8, 3), np.float32))
    assert open_sequence(str(tmp_path / "s.####.png")).fps is None


@pytest.fixture(scope="module")
def movie_shot(tmp_path_factory):
    """A 30 fps MJPEG movie of a synthetic walk and a camera file that says 25 fps."""
    import cv2

    from walkswap.camera import save_camera_file
    from walkswap.io.color import linear_to_srgb
    from walkswap.testing import synthetic_walker

    root = tmp_path_factory.mktemp("fps")
    shot = synthetic_walker(n_frames=30, width=320, height=180, fps=30.0, seed=3)
    path = root / "walk.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (320, 180))
    for _f, img in shot.frames():
        code = np.clip(np.rint(linear_to_srgb(np.clip(img, 0, 1)) * 255), 0, 255)
        writer.write(code.astype(np.uint8)[:, :, ::-1])
    writer.release()
    camera = root / "camera.yaml"
    save_camera_file(dataclasses.replace(shot.setup, fps=25.0), str(camera))
    shot.close()
    return root, path, camera


def test_movie_reports_its_own_rate(movie_shot):
    from walkswap.io import open_sequence

    _root, path, _camera = movie_shot
    assert open_sequence(str(path)).fps == 30.0


@pytest.mark.slow
def test_movie_rate_reaches_tracks_bvh_gltf_and_preview(movie_shot):
    from walkswap.demo import default_avatar_path
    from walkswap.pipeline import run_job
    from walkswap.tracks import read_tracks
    from walkswap.tracks.gltf import write_gltf

    root, path, camera = movie_shot
    job = root / "job.yaml"
    job.write_text(f"input:\n  movie: {path}\ncamera:\n  file: {camera}\n"
                   f"avatar:\n  rig: {default_avatar_path()}\n"
                   f"output:\n  dir: {root / 'out'}\n  formats: [png]\n")
    run_job(str(job), progress=False)
    out = root / "out"
    track = read_tracks(out / "tracks.json")
    raw = json.loads((out / "tracks.json").read_text())
    assert raw["source"]["fps"] == 30.0 and raw["camera"]["fps"] == 30.0
    assert track.setup.fps == 30.0
    bvh = (out / "tracks.bvh").read_text().splitlines()
    frame_time = next(line for line in bvh if line.startswith("Frame Time:"))
    assert float(frame_time.split(":")[1]) == pytest.approx(1 / 30, abs=1e-7)
    motion = write_gltf(str(root / "walk.glb"), track)
    assert motion.fps == 30.0
    if HAVE_FFPROBE:
        probe = subprocess.run(
            ["ffprobe", "-v", "error", "-select_streams", "v:0", "-show_entries",
             "stream=r_frame_rate,nb_frames", "-of", "json", str(out / "preview.mp4")],
            capture_output=True, text=True, check=True)
        stream = json.loads(probe.stdout)["streams"][0]
        assert Fraction(stream["r_frame_rate"]) == 30
        assert int(stream["nb_frames"]) == 30


@pytest.mark.slow
def test_fps_option_overrides_the_movie_rate(movie_shot, tmp_path):
    from walkswap.cli import main
    from walkswap.tracks import read_tracks

    root, path, camera = movie_shot
    out = tmp_path / "t.json"
    rc = main(["-q", "track", str(path), "--camera", str(camera), "--fps", "24",
               "-o", str(out)])
    assert rc == 0
    assert read_tracks(out).setup.fps == 24.0
    assert json.loads(out.read_text())["source"]["fps"] == 24.0
    assert main(["-q", "track", str(path), "--fps", "0", "-o", str(out)]) == 2
    assert os.path.getsize(out) > 0
