"""`walkswap track` end to end on a small synthetic shot written to disk."""

import numpy as np
import pytest

from walkswap.cli import main


@pytest.fixture(scope="module")
def small_shot(tmp_path_factory):
    from walkswap.testing import synthetic_walker

    d = tmp_path_factory.mktemp("shot")
    shot = synthetic_walker(n_frames=40, width=320, height=180, seed=4)
    paths = shot.write(str(d), fmt="png")
    return d, shot, paths


def test_track_with_matte_and_camera(small_shot, tmp_path):
    from walkswap.testing.scoring import score_motion
    from walkswap.tracks import read_tracks

    d, shot, _ = small_shot
    out = tmp_path / "tracks.json"
    code = main(["track", str(d / "frames" / "shot.####.png"),
                 "--matte", str(d / "truth" / "matte.####.png"),
                 "--camera", str(d / "camera.yaml"), "-o", str(out), "--qc",
                 str(tmp_path / "qc"), "-q"])
    assert code == 0
    track = read_tracks(out)
    assert list(track.frames) == list(shot.frame_numbers)
    assert not track.camera_estimated
    assert np.all(np.isfinite(track.params))
    s = score_motion(track.params, shot.params)
    assert s["rmse"]["hips"] < 8 and s["identity_switches"] == 0
    qc = sorted(p.name for p in (tmp_path / "qc").iterdir())
    assert "params.png" in qc and f"qc.{shot.frame_numbers[0]:04d}.png" in qc


def test_track_estimates_camera_without_file(small_shot, tmp_path, capsys):
    from walkswap.tracks import read_tracks

    d, shot, _ = small_shot
    out = tmp_path / "tracks.json"
    code = main(["track", str(d / "frames" / "shot.####.png"),
                 "--matte", str(d / "truth" / "matte.####.png"), "-o", str(out),
                 "--height-m", "1.75"])
    assert code == 0
    assert "camera estimated" in capsys.readouterr().out
    track = read_tracks(out)
    assert track.camera_estimated
    assert any("camera estimated" in w for w in track.summary["warnings"])


def test_track_unknown_matcher(small_shot, tmp_path, capsys):
    d, _, _ = small_shot
    code = main(["track", str(d / "frames" / "shot.####.png"), "-o",
                 str(tmp_path / "t.json"), "--matcher", "stepwize"])
    err = capsys.readouterr().err
    assert code == 2 and "did you mean 'stepwise'" in err
    assert not (tmp_path / "t.json").exists()


def test_track_bad_option(small_shot, tmp_path, capsys):
    d, _, _ = small_shot
    code = main(["track", str(d / "frames" / "shot.####.png"), "-o",
                 str(tmp_path / "t.json"), "--option", "refine_sweep=3"])
    err = capsys.readouterr().err
    assert code == 2 and "refine_sweeps" in err


def test_track_missing_matte(small_shot, tmp_path, capsys):
    d, _, _ = small_shot
    code = main(["track", str(d / "frames" / "shot.####.png"), "--matte",
                 str(tmp_path / "nope.####.png"), "-o", str(tmp_path / "t.json")])
    assert code == 2 and "nope" in capsys.readouterr().err


def test_track_missing_camera_file(small_shot, tmp_path, capsys):
    d, _, _ = small_shot
    code = main(["track", str(d / "frames" / "shot.####.png"), "--matte",
                 str(d / "truth" / "matte.####.png"), "--camera", str(tmp_path / "c.yaml"),
                 "-o", str(tmp_path / "t.json")])
    assert code == 2 and "camera file not found" in capsys.readouterr().err


def test_export_bvh_and_gltf(small_shot, tmp_path, capsys):
    from walkswap.tracks.bvh import read_bvh

    d, shot, _ = small_shot
    tracks = tmp_path / "tracks.json"
    assert main(["track", str(d / "frames" / "shot.####.png"), "--matte",
                 str(d / "truth" / "matte.####.png"), "--camera", str(d / "camera.yaml"),
                 "-o", str(tracks), "-q"]) == 0
    assert main(["export", str(tracks), "-o", str(tmp_path / "walk.bvh")]) == 0
    assert "BVH frame 0 is plate frame 1001" in capsys.readouterr().out
    bvh = read_bvh(str(tmp_path / "walk.bvh"))
    assert bvh.n_frames == len(shot.frame_numbers)
    assert bvh.frame_time == pytest.approx(1 / 25)
    assert main(["export", str(tracks), "-o", str(tmp_path / "walk.glb"), "-q"]) == 0
    assert (tmp_path / "walk.glb").stat().st_size > 1000
    assert main(["export", str(tracks), "-o", str(tmp_path / "walk.fbx")]) == 2
    assert "extension" in capsys.readouterr().err


def test_render_default_avatar(small_shot, tmp_path, capsys):
    from walkswap.avatar import default_rig_path
    from walkswap.io import read_layers

    d, shot, _ = small_shot
    tracks = tmp_path / "tracks.json"
    assert main(["track", str(d / "frames" / "shot.####.png"), "--matte",
                 str(d / "truth" / "matte.####.png"), "--camera", str(d / "camera.yaml"),
                 "-o", str(tracks), "-q"]) == 0
    rig = default_rig_path()
    out = tmp_path / "avatar.####.exr"
    assert main(["render", str(tracks), "--avatar", str(rig), "-o", str(out),
                 "--frames", "1010-1012", "-q"]) == 0
    layers = read_layers(str(tmp_path / "avatar.1011.exr"))
    alpha = layers["A"]
    assert alpha.shape == (180, 320) and alpha.max() > 0.99
    # the avatar stands where the walker's matte is
    from walkswap.io import read_rgb

    matte = read_rgb(str(d / "truth" / "matte.1011.png"))[..., 0] > 0.5
    covered = (alpha > 0.5) & matte
    assert covered.sum() > 0.5 * matte.sum()
    assert main(["render", str(tracks), "--avatar", str(rig), "-o",
                 str(tmp_path / "a.####.exr"), "--resolution", "100x100"]) == 2
