"""Nuke .chan cameras: the axes and rotation order, refusals, and import -> track -> export."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.camera_files import load_camera_file
from walkswap.errors import InputError
from walkswap.io.chan import read_chan

W, H = 320, 180


def _write(path, rows):
    path.write_text("".join("\t".join(f"{v:.12g}" for v in row) + "\n" for row in rows))
    return path


def _focal(vfov_deg, height=H):
    return (height / 2) / math.tan(math.radians(vfov_deg) / 2)


def test_pan_tilt_and_fov_follow_nuke(tmp_path):
    # ry = +90: Nuke's camera (looking down -Z) pans left onto -X; its right
    # becomes -Z.  rx = +10 tilts it up.
    cam = load_camera_file(_write(tmp_path / "c.chan", [[1001, 0, 1, 0, 10, 90, 0, 40]]),
                           width=W, height=H).camera
    centre = np.array([(W - 1) / 2, (H - 1) / 2])
    ahead = np.array([-5.0, 1.0 + 5.0 * math.tan(math.radians(10)), 0.0])
    assert_allclose(cam.project(ahead), centre, atol=1e-9)
    assert cam.project(ahead + [0, 0, -0.5])[0] > centre[0] + 10  # -Z is to the right
    assert cam.project(ahead + [0, 0.5, 0])[1] < centre[1] - 10   # +Y is up the image
    assert_allclose(cam.focal_px, _focal(40))
    assert_allclose(cam.position, [0, 1, 0])


def test_static_per_frame_file_and_comments(tmp_path):
    rows = [[f, 0.5, 1.4, 6.0, -4.0, 2.0, 0.0, 35.0] for f in range(1001, 1011)]
    p = tmp_path / "c.chan"
    p.write_text("# frame tx ty tz rx ry rz vfov\n" + "".join(
        " ".join(f"{v:g}" for v in r) + "\n" for r in rows))
    chan = read_chan(p)
    assert chan.frames == tuple(range(1001, 1011))
    assert chan.rotate == (-4.0, 2.0, 0.0) and chan.vfov_deg == 35.0


@pytest.mark.parametrize("rows, words", [
    ([[1001, 0, 1.4, 6, -4, 2, 3.0, 35]], ["frame 1001", "roll", "rz = 0"]),
    ([[1001, 0, 1.4, 6, -4, 2, 0, 35], [1002, 0.1, 1.4, 6, -4, 2, 0, 35]],
     ["line 2", "frame 1002", "translate", "fixed-camera"]),
    ([[1001, 0, 1.4, 6, -4, 2, 0, 35], [1002, 0, 1.4, 6, -4, 2, 0, 36]],
     ["frame 1002", "field of view"]),
    ([[1001, 0, 1.4, 6, -4, 2, 0]], ["line 1", "8 columns"]),
    ([[1001, 0, 1.4, 6, -4, 2, 0, 190]], ["frame 1001", "field of view", "(0, 180)"]),
])
def test_refusals_name_file_line_and_frame(tmp_path, rows, words):
    p = _write(tmp_path / "bad.chan", rows)
    with pytest.raises(InputError) as info:
        load_camera_file(p, width=W, height=H)
    msg = str(info.value)
    assert "bad.chan" in msg and "\n" not in msg
    for w in words:
        assert w in msg, msg


def test_non_square_pixels_are_refused(tmp_path):
    p = _write(tmp_path / "c.chan", [[1, 0, 1.4, 6, -4, 2, 0, 35]])
    with pytest.raises(InputError, match="non-square pixels .*pixel aspect 2"):
        load_camera_file(p, width=W, height=H, pixel_aspect=2.0)


def test_cli_refuses_a_rolled_camera_in_one_line(tmp_path, capsys):
    from walkswap.cli import main
    from walkswap.testing import synthetic_walker

    shot = synthetic_walker(n_frames=3, width=160, height=90, seed=1)
    shot.write(str(tmp_path), fmt="png")
    p = _write(tmp_path / "rolled.chan", [[1001, 0, 1.4, 6, -4, 2, 5.0, 35]])
    code = main(["track", str(tmp_path / "frames" / "shot.####.png"), "--matte",
                 str(tmp_path / "truth" / "matte.####.png"), "--camera", str(p),
                 "-o", str(tmp_path / "t.json"), "-q"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "rolled.chan" in err and "roll" in err and "Traceback" not in err


# the matchmove's camera: 6.5 m from the walk, panned 3 degrees, tilted down 5.5
CHAN = (0.3, 1.45, 6.5, -5.5, 3.0, 0.0, 33.0)


@pytest.mark.slow
def test_chan_import_track_export_round_trips(tmp_path, capsys):
    from walkswap.camera import Camera, CameraSetup, WalkLine
    from walkswap.cli import main
    from walkswap.testing import synthetic_walker
    from walkswap.testing.scoring import score_motion
    from walkswap.tracks import read_tracks

    tx, ty, tz, rx, ry, _rz, vfov = CHAN
    # the camera Nuke means, built here from the angles directly: looking
    # down -Z, tilted by rx about X, then panned by ry about Y
    a, b = math.radians(rx), math.radians(ry)
    forward = np.array([-math.sin(b) * math.cos(a), math.sin(a), -math.cos(b) * math.cos(a)])
    truth = Camera(width=W, height=H, focal_px=_focal(vfov),
                   principal=((W - 1) / 2, (H - 1) / 2), position=(tx, ty, tz),
                   look_at=np.array([tx, ty, tz]) + 7.0 * forward)
    setup = CameraSetup(camera=truth, walk=WalkLine((-1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
                        height_m=1.75, fps=25.0)
    shot = synthetic_walker(n_frames=24, width=W, height=H, camera=setup, seed=3)
    shot.write(str(tmp_path), fmt="png")
    frames = list(shot.frame_numbers)
    chan_in = _write(tmp_path / "matchmove.chan", [[f, *CHAN] for f in frames])

    tracks = tmp_path / "tracks.json"
    assert main(["track", str(tmp_path / "frames" / "shot.####.png"), "--matte",
                 str(tmp_path / "truth" / "matte.####.png"), "--camera", str(chan_in),
                 "--height-m", "1.75", "-o", str(tracks), "-q"]) == 0
    track = read_tracks(tracks)
    assert not track.camera_estimated
    cam = track.setup.camera
    assert_allclose(cam.position, truth.position, atol=1e-9)
    assert_allclose(cam.R, truth.R, atol=1e-9)
    assert_allclose(cam.focal_px, truth.focal_px, rtol=1e-12)
    # the imported camera is the one the shot was rendered with: the walk tracks
    s = score_motion(track.params, shot.params)
    assert s["rmse"]["hips"] < 8, s

    chan_out = tmp_path / "out.chan"
    assert main(["export", str(tracks), "--format", "chan", "-o", str(chan_out)]) == 0
    assert "plate 1001-1024" in capsys.readouterr().out
    rows = np.loadtxt(chan_out)
    assert rows.shape == (len(frames), 8)
    assert_allclose(rows[:, 0], frames)
    assert_allclose(rows[:, 1:], np.tile(CHAN, (len(frames), 1)), atol=1e-6)


def test_job_file_accepts_a_chan_and_refuses_a_rolled_one(tmp_path):
    from walkswap.jobfile import load_job
    from walkswap.testing import synthetic_walker

    synthetic_walker(n_frames=2, width=160, height=90, seed=1).write(tmp_path / "shot",
                                                                      fmt="png")
    _write(tmp_path / "good.chan", [[1001, 0, 1.4, 6, -4, 2, 0, 35]])
    _write(tmp_path / "rolled.chan", [[1001, 0, 1.4, 6, -4, 2, 5, 35]])
    job = tmp_path / "job.yaml"
    job.write_text("input: {pattern: shot/frames/shot.####.png}\ncamera: {file: good.chan}\n")
    assert load_job(job).camera.file.endswith("good.chan")
    job.write_text("input: {pattern: shot/frames/shot.####.png}\ncamera: {file: rolled.chan}\n")
    with pytest.raises(InputError, match="camera.file: .*rolled.chan.*roll"):
        load_job(job)
