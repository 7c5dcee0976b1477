"""Rendering the avatar: silhouette against the standard model, depth, alpha, errors."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from avatar_helpers import H, synthetic_track, write_capsule_rig
from numpy.testing import assert_allclose

from walkswap.avatar import gl
from walkswap.avatar.pose import part_transforms
from walkswap.avatar.render import AvatarRenderer, render_avatar, render_sequence
from walkswap.avatar.rig import default_rig_path, load_rig
from walkswap.body import BodyModel
from walkswap.body.raster import SilhouetteRasterizer
from walkswap.errors import InputError, RenderError

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def rig_path(tmp_path_factory):
    return write_capsule_rig(tmp_path_factory.mktemp("rig"))


@pytest.fixture(scope="module")
def rendered(rig_path):
    """Every frame of the synthetic track, rendered with the capsule rig."""
    track = synthetic_track()
    renderer = AvatarRenderer(load_rig(rig_path), track)
    return track, [renderer.render(i) for i in range(len(track.frames))]


def test_silhouette_covers_the_standard_model(rendered):
    track, frames = rendered
    model = SilhouetteRasterizer(track.setup.camera, BodyModel(H), track.setup.walk, scale=1.0)
    ious = []
    for i, (rgba, _depth) in enumerate(frames):
        assert rgba.shape == (180, 320, 4) and rgba.dtype == np.float32
        a = rgba[..., 3] > 0.5
        m = model.render(track.params[i]).astype(bool)
        ious.append((a & m).sum() / (a | m).sum())
    assert min(ious) >= 0.9, np.round(ious, 3)


def test_depth_is_finite_exactly_where_alpha_and_in_range(rendered):
    track, frames = rendered
    cam = track.setup.camera
    r_head = BodyModel(H).head_radius
    for i, (rgba, depth) in enumerate(frames):
        alpha = rgba[..., 3]
        assert depth.dtype == np.float32
        np.testing.assert_array_equal(np.isfinite(depth), alpha > 0)
        assert np.all(depth[~np.isfinite(depth)] == np.inf)
        walker = float(cam.depth(track.joints3d["pelvis"][i]))
        z = depth[alpha > 0]
        assert z.min() > walker - 1.0 and z.max() < walker + 1.0
        # distance along the optical axis: the ray through the pixel at the
        # head's centre meets the head sphere at a hand-computed depth
        c = np.asarray(track.joints3d["head"][i])
        px = np.round(cam.project(c)).astype(int)
        ray = cam.ray(px.astype(float))
        oc = cam.position - c
        b = ray @ oc
        t = -b - np.sqrt(b * b - (oc @ oc - r_head ** 2))
        assert_allclose(depth[px[1], px[0]], cam.depth(cam.position + t * ray), atol=5e-3)


def test_rgba_is_premultiplied_and_antialiased(rendered):
    _track, frames = rendered
    for rgba, _depth in frames:
        a = rgba[..., 3]
        # premultiplied: no colour where nothing is covered.  Scene-linear
        # colour is not bounded by alpha: a grazing highlight's sub-sample
        # can be brighter than 1 (the lights' sum bounds it, here < 2)
        assert np.all(rgba[..., :3][a == 0] == 0)
        assert np.all(rgba[..., :3] <= 2.0 * rgba[..., 3:4])
        assert np.all(rgba >= 0) and np.all(a <= 1)
        # 2x2 supersampling: edge pixels carry quarter steps of coverage
        edge = (a > 0) & (a < 1)
        assert edge.sum() > 50
        assert_allclose(np.unique(a) * 4, np.round(np.unique(a) * 4), atol=1e-6)


def test_cropped_render_equals_the_full_frame_render(rig_path):
    track = synthetic_track()
    rig = load_rig(rig_path)
    full = AvatarRenderer(rig, track, crop=False)
    cropped = AvatarRenderer(rig, track)
    W, H = track.setup.camera.width, track.setup.camera.height
    for i in (0, 9, 17):
        (ra, da), (rb, db) = full.render(i), cropped.render(i)
        x0, y0, x1, y1 = cropped._region(part_transforms(rig, track, i))
        assert (x1 - x0) * (y1 - y0) < 0.5 * W * H  # it did draw a crop
        outside = np.ones((H, W), bool)
        outside[y0:y1, x0:x1] = False
        assert not ra[outside].any()  # and the avatar is all inside it
        avatar = (ra[..., 3] > 0) | (rb[..., 3] > 0)
        # the off-centre projection rounds differently: a few edge samples flip
        differ = np.abs(ra - rb).max(axis=-1) > 1e-3
        assert differ.sum() <= max(3, 0.005 * avatar.sum()), differ.sum()
        assert (np.isfinite(da) != np.isfinite(db)).sum() <= max(2, 0.002 * avatar.sum())
        both = np.isfinite(da) & np.isfinite(db)
        assert_allclose(db[both], da[both], atol=1e-3)


def test_render_without_depth_gives_the_same_rgba(rig_path):
    track = synthetic_track()
    renderer = AvatarRenderer(load_rig(rig_path), track, width=160)
    rgba, depth = renderer.render(3)
    rgba2, none = renderer.render(3, depth=False)
    assert none is None
    np.testing.assert_array_equal(rgba2, rgba)
    assert np.isfinite(depth).sum() == (rgba[..., 3] > 0).sum() > 100


def test_avatar_out_of_view_renders_empty(rig_path):
    import dataclasses

    from walkswap.camera import Camera

    track = synthetic_track()
    cam = track.setup.camera
    # the same camera turned round: the walker is behind it
    away = Camera(width=cam.width, height=cam.height, focal_px=cam.focal_px,
                  principal=cam.principal, position=cam.position,
                  look_at=2 * cam.position - cam.look_at)
    turned = dataclasses.replace(track, setup=dataclasses.replace(track.setup, camera=away))
    rgba, depth = render_avatar(load_rig(rig_path), turned, 2)
    assert not rgba.any() and np.all(np.isinf(depth))


def test_unfitted_frame_renders_empty(rig_path):
    import dataclasses

    track = synthetic_track()
    params = np.array(track.params)
    params[0] = np.nan
    scores = np.array(track.scores)
    scores[0] = 0.0
    gappy = dataclasses.replace(track, params=params, scores=scores,
                                reasons=("no person",) + tuple(track.reasons[1:]))
    rgba, depth = render_avatar(load_rig(rig_path), gappy, 0, width=160)
    assert rgba.shape == (90, 160, 4) and not rgba.any() and np.all(np.isinf(depth))


def test_render_sequence_writes_exr_layers_and_png(rig_path, tmp_path):
    from walkswap.io import read_image, read_layers

    track = synthetic_track()
    rig = load_rig(rig_path)
    frames = [int(track.frames[0]), int(track.frames[5])]
    exr = render_sequence(rig, track, tmp_path / "avatar.####.exr", frames=frames, width=160)
    assert [Path(p).name for p in exr] == [f"avatar.{f}.exr" for f in frames]
    layers = read_layers(exr[1])
    assert set(layers) == {"R", "G", "B", "A", "depth.Z"}
    rgba, depth = render_avatar(rig, track, 5, width=160)
    assert_allclose(layers["A"], rgba[..., 3], atol=1e-3)
    assert_allclose(layers["depth.Z"][rgba[..., 3] > 0], depth[rgba[..., 3] > 0], rtol=1e-6)
    png = render_sequence(rig, track, tmp_path / "avatar.%04d.png", frames=frames[:1],
                          width=160)
    pixels, names = read_image(png[0])
    assert names == ["R", "G", "B", "A"]
    ref, _ = render_avatar(rig, track, 0, width=160)
    assert_allclose(pixels[..., 3], ref[..., 3], atol=1 / 255 + 1e-6)
    with pytest.raises(InputError, match="not in the track"):
        render_sequence(rig, track, tmp_path / "avatar.####.exr", frames=[5])


def test_render_error_names_the_egl_packages(rig_path, monkeypatch):
    track = synthetic_track()
    rig = load_rig(rig_path)
    # no pyrender / PyOpenGL at all
    monkeypatch.setitem(sys.modules, "pyrender", None)
    with pytest.raises(RenderError) as err:
        render_avatar(rig, track, 0)
    msg = str(err.value)
    assert "libegl1 libegl-mesa0 libgl1-mesa-dri" in msg and "PYOPENGL_PLATFORM=egl" in msg
    assert "\n" not in msg
    monkeypatch.undo()

    # pyrender imports but no EGL context can be made; the shared renderer
    # is set aside, not deleted (deleting it would end EGL for the process)
    class NoEGL:
        def __init__(self, *args, **kwargs):
            raise RuntimeError("eglInitialize failed")

    import pyrender

    monkeypatch.setitem(gl._GL, "renderer", None)
    monkeypatch.setattr(pyrender, "OffscreenRenderer", NoEGL)
    with pytest.raises(RenderError, match="eglInitialize failed.*libegl1 libegl-mesa0 "
                                          "libgl1-mesa-dri.*PYOPENGL_PLATFORM=egl"):
        render_avatar(rig, track, 0)


def _edit_rig(rig_path, tmp_path, edit):
    data = yaml.safe_load(rig_path.read_text())
    edit(data["parts"])
    # mesh paths are relative to the rig file: keep it beside the meshes
    path = rig_path.parent / f"edited_{tmp_path.name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("edit, part, key, words", [
    (lambda p: p["thigh_l"].update(mesh="meshes/thigh.obj"), "thigh_l", "mesh",
     "file not found: meshes/thigh.obj"),
    (lambda p: p["shank_r"].update(parent="knee_r"), "shank_r", "parent", "unknown parent"),
    (lambda p: p["forearm_l"].pop("pivot"), "forearm_l", "pivot", "missing"),
    (lambda p: p["torso"].pop("mesh"), "torso", "mesh", "missing"),
    (lambda p: p["upper_arm_r"].update(length=-0.3), "upper_arm_r", "length",
     "positive length"),
    (lambda p: p["thigh_r"].update(length="long"), "thigh_r", "length", "positive length"),
    (lambda p: p["head"].update(axis=[1, 0, 0]), "head", "axis", "y-z plane"),
    (lambda p: p["head"].update(color=[2, 0, 0]), "head", "color", "[0, 1]"),
    (lambda p: p["head"].update(colour=[1, 0, 0]), "head", "colour", "unknown key"),
])
def test_rig_errors_name_file_part_and_key(rig_path, tmp_path, edit, part, key, words):
    path = _edit_rig(rig_path, tmp_path, edit)
    with pytest.raises(InputError) as err:
        load_rig(path)
    msg = str(err.value)
    assert msg.startswith(str(path))
    assert f"part {part!r}" in msg and f"key {key!r}" in msg and words in msg, msg


def test_rig_missing_part_and_bad_yaml(rig_path, tmp_path):
    path = _edit_rig(rig_path, tmp_path, lambda p: p.pop("shank_l"))
    with pytest.raises(InputError, match="part 'shank_l': missing"):
        load_rig(path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("parts: [unclosed\n")
    with pytest.raises(InputError, match="bad.yaml: not valid YAML"):
        load_rig(bad)
    with pytest.raises(InputError, match="cannot read the rig file"):
        load_rig(tmp_path / "absent.yaml")


def test_default_avatar_loads_and_renders():
    path = Path(default_rig_path())
    rig = load_rig(path)
    assert {"head", "torso", "pelvis", "foot_l", "hand_r"} <= set(rig.parts)
    size = sum(f.stat().st_size for f in path.parent.rglob("*") if f.is_file())
    assert size < 1_000_000
    track = synthetic_track()
    rgba, depth = render_avatar(rig, track, 4, width=320)
    assert (rgba[..., 3] > 0.5).sum() > 500
    np.testing.assert_array_equal(np.isfinite(depth), rgba[..., 3] > 0)


_RENDER_ONE = """
import sys
import numpy as np
from walkswap.avatar.render import AvatarRenderer
from walkswap.avatar.rig import default_rig_path, load_rig
from walkswap.avatar.rig import default_rig_path
from walkswap.tracks import read_tracks
track = read_tracks(sys.argv[1])
r = AvatarRenderer(load_rig(default_rig_path()), track, width=1280, height=720)
rows = [int(x) for x in sys.argv[3].split(",")]
out = {k: r.render(k)[0] for k in rows}
np.save(sys.argv[2], np.stack([out[k] for k in (9, 10, 11, 12)]))
"""


def test_frames_render_identically_in_every_process(tmp_path):
    """A frame's pixels depend on nothing but the frame: not on the process
    (pyrender iterates its lights and meshes as sets) nor on the frames
    rendered before it -- a resumed run must equal an uninterrupted one."""
    import os
    import subprocess

    from walkswap.tracks import write_tracks

    tracks = tmp_path / "tracks.json"
    write_tracks(tracks, synthetic_track())
    script = tmp_path / "render_one.py"
    script.write_text(_RENDER_ONE)
    images = []
    for i, (seed, rows) in enumerate((("1", "0,5,9,10,11,12"), ("2", "9,10,11,12"),
                                      ("3", "3,9,10,11,12"), ("4", "9,10,11,12"))):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        out = tmp_path / f"frame{i}.npy"
        subprocess.run([sys.executable, str(script), str(tracks), str(out), rows], env=env,
                       check=True, timeout=120)
        images.append(np.load(out))
    assert images[0][..., 3].max() > 0.5              # the avatar is in the frame
    for other in images[1:]:
        assert np.array_equal(images[0], other)
