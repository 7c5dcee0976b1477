"""Nuke-ready EXR: layers of at most four channels, standard attributes, overscan kept.

Checked with the tools a compositor's pipeline uses: ``oiiotool --info -v``
(OpenImageIO) and ``exrheader`` (OpenEXR's own, Debian package ``openexr``);
``exrcheck`` where installed (Debian 12's ``openexr`` has none).
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import subprocess

import numpy as np
import pytest
from numpy.testing import assert_allclose

from walkswap.camera import Camera
from walkswap.io import exrmeta

OIIOTOOL = shutil.which("oiiotool")
EXRHEADER = shutil.which("exrheader")
EXRCHECK = shutil.which("exrcheck")
need_oiiotool = pytest.mark.skipif(OIIOTOOL is None, reason="oiiotool is not installed "
                                   "(Debian package openimageio-tools)")
need_exrheader = pytest.mark.skipif(EXRHEADER is None, reason="exrheader is not installed "
                                    "(Debian package openexr)")

# a shot with 8 pixels of overscan on every side of a 192x108 display window
W, H, PAD, N_FRAMES, FIRST, FPS = 192, 108, 8, 16, 1001, 24.0
TC_HOUR = 1   # the input frames carry time code 01:00:00:00 + their index


# -- parsing the tools' output ------------------------------------------------------

def oiio_info(path) -> str:
    return subprocess.run([OIIOTOOL, "--info", "-v", str(path)], capture_output=True,
                          text=True, check=True).stdout


def exr_header(path) -> dict:
    """``exrheader``'s attributes: name -> (type, text of the value)."""
    text = subprocess.run([EXRHEADER, str(path)], capture_output=True, text=True,
                          check=True).stdout
    attrs, name = {}, None
    for line in text.splitlines():
        m = re.match(r"^(\S+) \(type (\w+)\):\s*(.*)$", line)
        if m:
            name = m.group(1)
            attrs[name] = (m.group(2), m.group(3))
        elif name is not None and line.startswith(" "):
            typ, value = attrs[name]
            attrs[name] = (typ, (value + "\n" + line.strip()).strip())
    return attrs


def exr_channels(header: dict) -> list[str]:
    return [line.split(",")[0].strip() for line in header["channels"][1].splitlines()
            if line.strip()]


def exr_matrix(header: dict, name: str) -> np.ndarray:
    typ, text = header[name]
    assert typ == "m44f", (name, typ)
    return np.array([float(v) for v in re.findall(r"[-+0-9.eE]+", text)]).reshape(4, 4)


def stored_matrix(path, name) -> np.ndarray:
    """A matrix attribute as stored (float32), read through OpenImageIO.

    ``exrheader`` prints six significant digits, too few for a 1e-6 check.
    """
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    try:
        return np.array(inp.spec().getattribute(name), np.float64).reshape(4, 4)
    finally:
        inp.close()


def nuke_layers(channels) -> dict:
    """Channels per Nuke layer: ``a.b`` in layer ``a``, unprefixed in ``rgba``."""
    layers: dict[str, list[str]] = {}
    for c in channels:
        layers.setdefault(c.rsplit(".", 1)[0] if "." in c else "rgba", []).append(c)
    return layers


# -- the camera matrices: OpenEXR's conventions, checked against projection -----------

CAM = Camera(width=W, height=H, focal_px=170.0, principal=[97.0, 51.5],
             position=[0.4, 1.5, 6.0], look_at=[-0.2, 0.9, 0.0])


def test_world_to_camera_is_openexr_camera_space():
    m = exrmeta.world_to_camera(CAM)
    row = lambda p: np.append(p, 1.0) @ m   # noqa: E731 - Imath: a point is a row vector
    # the camera sits at the origin and looks down +z; the world's up is up (+y)
    assert_allclose(row(CAM.position), [0, 0, 0, 1], atol=1e-12)
    dist = np.linalg.norm(CAM.look_at - CAM.position)
    assert_allclose(row(CAM.look_at), [0, 0, dist, 1], atol=1e-12)
    above = row(CAM.look_at + [0, 1, 0])
    assert above[1] > 0.9 and above[2] > 0
    # a point to the image's right (larger pixel x) has positive camera x
    right = CAM.unproject_to_plane([[CAM.principal[0] + 40, 100.0]])[0]
    assert row(right)[0] > 0
    # an orthonormal rotation, left-handed (det -1 against the world's right-handed axes)
    assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(m[:3, :3]) == pytest.approx(-1.0)


def test_world_to_ndc_reproduces_the_projection():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(-2, 2, 50), rng.uniform(0, 2, 50), rng.uniform(-3, 2, 50)])
    m = exrmeta.world_to_ndc(CAM)
    h = np.column_stack([pts, np.ones(len(pts))]) @ m
    ndc = h[:, :2] / h[:, 3:]
    # NDC 0..1 over the display window's edges; pixel centres at integer coordinates
    assert_allclose(ndc * [W, H] - 0.5, CAM.project(pts), atol=1e-9)
    assert_allclose(h[:, 2] / h[:, 3], 1.0 / CAM.depth(pts), rtol=1e-12)
    # the window's corners
    corner = CAM.unproject_to_plane([[-0.5, H - 0.5]])[0]
    hc = np.append(corner, 1.0) @ m
    assert_allclose(hc[:2] / hc[3], [0.0, 1.0], atol=1e-9)
    # for a display window of twice the size: the same NDC
    m2 = exrmeta.world_to_ndc(CAM, 2 * W, 2 * H)
    h2 = np.column_stack([pts, np.ones(len(pts))]) @ m2
    assert_allclose(h2[:, :2] / h2[:, 3:], ndc, atol=1e-9)


@pytest.mark.parametrize(("fps", "rational"), [(25, (25, 1)), (24.0, (24, 1)),
                                               (23.976, (24000, 1001)), (29.97, (30000, 1001)),
                                               (59.94, (60000, 1001)), (12.5, (25, 2))])
def test_frames_per_second_rational(fps, rational):
    assert exrmeta.frames_per_second(fps) == rational


def test_timecode_of_frame():
    assert exrmeta.timecode_of_frame(0, 25) == "00:00:00:00"
    assert exrmeta.timecode_of_frame(1001, 25) == "00:00:40:01"    # 40 s + 1 frame
    assert exrmeta.timecode_of_frame(25 * 3600 + 24, 25) == "01:00:00:24"
    assert exrmeta.timecode_of_frame(1799, 29.97) == "00:00:59:29"  # 30 a second, non-drop
    assert exrmeta.timecode_of_frame(24 * 3600 * 24, 24) == "00:00:00:00"   # wraps at 24 h


# -- both writers store the same typed header -----------------------------------------

ATTRS = {"worldToCamera": exrmeta.world_to_camera(CAM), "worldToNDC": exrmeta.world_to_ndc(CAM),
         "framesPerSecond": (24000, 1001), "timeCode": "10:20:30:12",
         "chromaticities": exrmeta.REC709_CHROMATICITIES, "owner": "a compositor",
         "software": "walkswap test", "walkswap/score": 0.75, "walkswap/stance": "left",
         "walkswap/frame": 1001}


@need_exrheader
@pytest.mark.parametrize("writer", ["openexr", "oiio"])
def test_writers_store_standard_attribute_types(tmp_path, monkeypatch, writer):
    from walkswap.io import images, write_layers

    if writer == "openexr" and images._openexr() is None:
        pytest.skip("the OpenEXR bindings are not installed")
    if writer == "oiio":
        monkeypatch.setattr(images, "_openexr", lambda: None)
    planes = {c: np.full((12, 20), 0.5, np.float32) for c in ("R", "G", "B", "A", "depth.Z")}
    path = tmp_path / "a.exr"
    write_layers(path, planes, origin=(-3, -2), display_window=(0, 0, 14, 8), attributes=ATTRS)
    hdr = exr_header(path)
    assert hdr["framesPerSecond"] == ("rational", "24000/1001 (23.976)")
    assert hdr["timeCode"][0] == "timecode" and "time 10:20:30:12" in hdr["timeCode"][1]
    assert hdr["chromaticities"][0] == "chromaticities"
    assert "red   (0.64 0.33)" in hdr["chromaticities"][1]
    assert "white (0.3127 0.329)" in hdr["chromaticities"][1]
    for name in ("worldToCamera", "worldToNDC"):
        assert_allclose(exr_matrix(hdr, name), ATTRS[name], rtol=1e-5, atol=1e-6)  # printed
        assert_allclose(stored_matrix(path, name), ATTRS[name], rtol=1e-6, atol=1e-6)
    assert hdr["owner"] == ("string", '"a compositor"')
    assert hdr["walkswap/score"] == ("float", "0.75")
    assert hdr["walkswap/stance"] == ("string", '"left"')
    assert hdr["walkswap/frame"] == ("int", "1001")
    assert hdr["dataWindow"] == ("box2i", "(-3 -2) - (16 9)")
    assert hdr["displayWindow"] == ("box2i", "(0 0) - (13 7)")


def test_write_layers_refuses_a_layer_of_five_channels(tmp_path):
    from walkswap.io import write_layers

    planes = {f"avatar.{c}": np.zeros((2, 2), np.float32) for c in "RGBAZ"}
    with pytest.raises(ValueError, match="layer 'avatar' has 5 channels"):
        write_layers(tmp_path / "a.exr", planes)


def test_bad_attribute_is_one_clear_error(tmp_path):
    from walkswap.errors import InputError
    from walkswap.io import write_layers

    with pytest.raises(InputError, match="worldToCamera: expected m44f"):
        write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2))},
                     attributes={"worldToCamera": np.eye(3)})
    with pytest.raises(InputError, match="timeCode"):
        write_layers(tmp_path / "a.exr", {"R": np.zeros((2, 2))},
                     attributes={"timeCode": "25:00:00:00"})


# -- a run on a plate with overscan ---------------------------------------------------

@pytest.fixture(scope="module")
def overscan_run(tmp_path_factory):
    from walkswap.avatar import default_rig_path
    from walkswap.camera import save_camera_file
    from walkswap.io import write_image
    from walkswap.pipeline import run_job
    from walkswap.testing import synthetic_walker

    root = tmp_path_factory.mktemp("overscan")
    (root / "frames").mkdir()
    # the scene rendered over the display window and its overscan; the
    # camera file describes the display window (its principal point moves)
    with synthetic_walker(n_frames=N_FRAMES, width=W + 2 * PAD, height=H + 2 * PAD, seed=2,
                          fps=FPS, first_frame=FIRST) as shot:
        background = shot.plate
        for i, (f, img) in enumerate(shot.frames()):
            write_image(root / "frames" / f"shot.{f:04d}.exr", img, origin=(-PAD, -PAD),
                        display_window=(0, 0, W, H),
                        attributes={"timeCode": f"{TC_HOUR:02d}:00:00:{i:02d}"})
        cam = shot.camera
        display_cam = Camera(width=W, height=H, focal_px=cam.focal_px,
                             principal=cam.principal - PAD, position=cam.position,
                             look_at=cam.look_at)
        setup = dataclasses.replace(shot.setup, camera=display_cam)
    save_camera_file(setup, root / "camera.yaml")
    job = root / "job.yaml"
    job.write_text(f"input:\n  pattern: frames/shot.####.exr\ncamera:\n  file: camera.yaml\n"
                   f"avatar:\n  rig: {default_rig_path()}\n"
                   f"output:\n  dir: out\n  preview: false\n  render: true\n")
    run_job(job, progress=False, log=lambda _text: None)
    return root / "out", background, display_cam


def _frame(i):
    return FIRST + i


@pytest.mark.slow
@need_oiiotool
@need_exrheader
@pytest.mark.parametrize("kind", ["passes", "render"])
def test_layers_have_at_most_four_channels(overscan_run, kind):
    out, _bg, _cam = overscan_run
    path = out / ("passes/walkswap.1005.exr" if kind == "passes" else "render/avatar.1005.exr")
    channels = exr_channels(exr_header(path))
    info = oiio_info(path)
    listed = re.search(r"channel list: (.*)", info).group(1)
    assert sorted(re.sub(r" \(\w+\)", "", listed).split(", ")) == sorted(channels)
    layers = nuke_layers(channels)
    assert max(len(v) for v in layers.values()) <= 4, layers
    assert "depth.Z" in channels and not any(c.endswith(".Z") and c != "depth.Z"
                                             for c in channels)
    if kind == "passes":
        assert layers == {"rgba": ["A", "B", "G", "R"], "avatar": [f"avatar.{c}" for c in "ABGR"],
                          "cleanplate": [f"cleanplate.{c}" for c in "BGR"],
                          "cleanup": ["cleanup.A"],
                          "depth": ["depth.Z"], "matte": ["matte.A"],
                          "occlusion": ["occlusion.A"], "shadow": ["shadow.A"]}
    else:
        assert layers == {"rgba": ["A", "B", "G", "R"], "depth": ["depth.Z"]}


@pytest.mark.slow
@need_oiiotool
@need_exrheader
@pytest.mark.parametrize("kind", ["passes", "render"])
def test_standard_attributes_present_and_right(overscan_run, kind):
    from walkswap.tracks import read_tracks

    out, _bg, cam = overscan_run
    i = 5
    frame = _frame(i)
    path = out / (f"passes/walkswap.{frame}.exr" if kind == "passes"
                  else f"render/avatar.{frame}.exr")
    info = oiio_info(path)
    for attr in ("framesPerSecond: 24/1 (24)", f"smpte:TimeCode: {TC_HOUR:02d}:00:00:{i:02d}",
                 "chromaticities: 0.64, 0.33, 0.3, 0.6, 0.15, 0.06, 0.3127, 0.329",
                 "worldToCamera: ", "worldToNDC: ", "software: \"walkswap ",
                 f"walkswap/frame: {frame}", "walkswap/score: ", "walkswap/stance: "):
        assert attr in info, (attr, info)
    assert re.search(r"Copyright: |owner: ", info)   # OpenImageIO shows owner as Copyright
    hdr = exr_header(path)
    assert hdr["framesPerSecond"][0] == "rational"
    assert hdr["timeCode"][0] == "timecode"
    assert "owner" in hdr and "software" in hdr
    # the camera is the one of the camera file, in Imath's row-vector layout
    for name, want in (("worldToCamera", exrmeta.world_to_camera(cam)),
                       ("worldToNDC", exrmeta.world_to_ndc(cam))):
        assert_allclose(exr_matrix(hdr, name), want, rtol=1e-5, atol=1e-6)
        assert_allclose(stored_matrix(path, name), want, rtol=1e-6, atol=1e-6)
    track = read_tracks(out / "tracks.json")
    row = list(track.frames).index(frame)
    score = float(re.search(r"walkswap/score: ([-+0-9.e]+)", info).group(1))
    assert score == pytest.approx(track.scores[row], abs=1e-6)
    stance = re.search(r'walkswap/stance: "(\w+)"', info).group(1)
    assert stance == (track.stance[row] or "none")


@pytest.mark.slow
@need_oiiotool
@need_exrheader
def test_overscan_kept_through_plate_and_passes(overscan_run):
    from walkswap.io import read_layers, read_rgb

    out, background, _cam = overscan_run
    for path in (out / "cleanplate.exr", out / "passes" / "walkswap.1007.exr"):
        info = oiio_info(path)
        assert re.search(rf":\s+{W + 2 * PAD} x\s+{H + 2 * PAD}, ", info), info
        assert f"pixel data origin: x={-PAD}, y={-PAD}" in info
        assert f"full/display size: {W} x {H}" in info
        assert "full/display origin: 0, 0" in info
        hdr = exr_header(path)
        assert hdr["dataWindow"][1] == f"({-PAD} {-PAD}) - ({W + PAD - 1} {H + PAD - 1})"
        assert hdr["displayWindow"][1] == f"(0 0) - ({W - 1} {H - 1})"
    # the overscan holds the scene: the clean plate there is the true background
    plate = read_rgb(out / "cleanplate.exr", window="full")
    assert plate.shape == (H + 2 * PAD, W + 2 * PAD, 3)
    ring = np.ones(plate.shape[:2], bool)
    ring[PAD:-PAD, PAD:-PAD] = False
    assert np.mean(np.abs(plate[ring] - background[ring])) < 0.01
    layers = read_layers(out / "passes" / "walkswap.1007.exr", window="full")
    comp = np.stack([layers[c] for c in "RGB"], axis=-1)
    # the composite's overscan is the shot's own frame's (the walker is in
    # the display window): the input EXR's half values, exactly
    frame = read_rgb(out.parent / "frames" / "shot.1007.exr", window="full")
    np.testing.assert_array_equal(comp[ring], frame[ring])
    assert np.all(layers["cleanup.A"][ring] == 0)
    assert_allclose(layers["A"][ring], 1.0)
    assert np.all(np.isinf(layers["depth.Z"][ring]))
    assert np.all(layers["avatar.A"][ring] == 0)
    # the display window as before: the avatar is in it
    assert (read_layers(out / "passes" / "walkswap.1007.exr")["avatar.A"] > 0.99).sum() > 20


@pytest.mark.slow
@pytest.mark.skipif(EXRCHECK is None, reason="exrcheck is not installed (Debian 12's openexr "
                    "package has no exrcheck; newer ones do)")
def test_exrcheck_accepts_the_files(overscan_run):
    out, _bg, _cam = overscan_run
    for path in (out / "cleanplate.exr", out / "passes" / "walkswap.1003.exr",
                 out / "render" / "avatar.1003.exr"):
        done = subprocess.run([EXRCHECK, str(path)], capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr


def test_camera_recipe_in_the_docs_rebuilds_the_camera(tmp_path):
    """The numpy recipe of docs/compositing.md, run on the matrices as stored in a file."""
    from pathlib import Path

    from walkswap.io import write_layers

    doc = (Path(__file__).resolve().parents[1] / "docs" / "compositing.md").read_text()
    code = re.search(r"```python\n(import numpy as np\n\ndef camera_from_exr.*?)```", doc,
                     re.S).group(1)
    namespace: dict = {}
    exec(compile(code, "docs/compositing.md", "exec"), namespace)   # noqa: S102
    path = tmp_path / "a.exr"
    write_layers(path, {"R": np.zeros((H, W), np.float32)}, attributes=ATTRS)
    position, right, up, forward, focal_px, principal, nuke = namespace["camera_from_exr"](
        stored_matrix(path, "worldToCamera"), stored_matrix(path, "worldToNDC"), W, H)
    assert_allclose(position, CAM.position, atol=1e-5)
    assert_allclose(forward, (CAM.look_at - CAM.position) / np.linalg.norm(
        CAM.look_at - CAM.position), atol=1e-6)
    assert_allclose(right, CAM.R[0], atol=1e-6)
    assert_allclose(up, -CAM.R[1], atol=1e-6)
    assert focal_px == pytest.approx(CAM.focal_px, rel=1e-6)
    assert_allclose(principal, CAM.principal, atol=1e-4)
    # Nuke's camera looks down its -z: the look-at point is in front of it
    dist = np.linalg.norm(CAM.look_at - CAM.position)
    assert_allclose((nuke @ [0, 0, -dist, 1])[:3], CAM.look_at, atol=1e-5)


@pytest.mark.slow
@need_exrheader
def test_render_without_an_input_makes_the_time_code_from_the_frame(overscan_run, tmp_path):
    from walkswap.avatar import default_rig_path, load_rig, render_sequence
    from walkswap.tracks import read_tracks

    out, _bg, cam = overscan_run
    track = read_tracks(out / "tracks.json")
    # walkswap render: no input file, a render at half the plate's size
    path, = render_sequence(load_rig(default_rig_path()), track, tmp_path / "a.####.exr",
                            frames=[1003], width=W // 2)
    hdr = exr_header(path)
    assert "time 00:00:41:19" in hdr["timeCode"][1]     # 1003 frames at 24 fps
    assert hdr["framesPerSecond"][1] == "24/1 (24)"
    assert hdr["displayWindow"][1] == f"(0 0) - ({W // 2 - 1} {H // 2 - 1})"
    # NDC is relative to the display window: the same matrix for any size
    assert_allclose(stored_matrix(path, "worldToNDC"), exrmeta.world_to_ndc(cam),
                    rtol=1e-6, atol=1e-6)


def test_read_windows(tmp_path):
    from walkswap.io import read_header, read_image, write_image

    img = np.arange(6 * 10 * 3, dtype=np.float32).reshape(6, 10, 3)
    # overscan: the data window (-2, -1, 10, 6) around a 6x4 display window
    write_image(tmp_path / "o.exr", img, origin=(-2, -1), display_window=(0, 0, 6, 4),
                half=False)
    assert read_header(tmp_path / "o.exr")["data_window"] == (-2, -1, 10, 6)
    assert read_header(tmp_path / "o.exr")["display_window"] == (0, 0, 6, 4)
    shown, _ = read_image(tmp_path / "o.exr")
    assert_allclose(shown, img[1:5, 2:8])
    full, _ = read_image(tmp_path / "o.exr", window="full")
    assert_allclose(full, img)
    box, _ = read_image(tmp_path / "o.exr", window=(-3, -1, 12, 6))
    assert_allclose(box[:, 1:11], img)
    assert np.all(box[:, [0, 11]] == 0)
    # a bounding box inside the display window: "full" is the display window
    write_image(tmp_path / "b.exr", img[:2, :3], origin=(1, 1), display_window=(0, 0, 6, 4),
                half=False)
    full, _ = read_image(tmp_path / "b.exr", window="full")
    assert full.shape == (4, 6, 3)
    assert_allclose(full[1:3, 1:4], img[:2, :3])
    assert full.sum() == pytest.approx(img[:2, :3].sum())


BLENDER_SOCKETS = """
import bpy, json
out = {}
for name, path in %r:
    node = bpy.context.scene.node_tree.nodes.new("CompositorNodeImage")
    node.image = bpy.data.images.load(path)
    out[name] = {"type": node.image.type, "sockets": [s.name for s in node.outputs]}
json.dump(out, open(%r, "w"))
"""


def test_blender_opens_passes_and_render_as_multilayer(tmp_path):
    """Blender's compositor (Debian's Blender, headless): one Image-node socket per layer."""
    import json

    from walkswap.composite import pass_layers
    from walkswap.io import write_layers

    blender = shutil.which("blender")
    if blender is None:
        pytest.skip("Blender is not installed (no 'blender' on PATH)")
    h, w = 12, 16
    comp = np.full((h, w, 4), 0.5, np.float32)
    depth = np.full((h, w), 3.0, np.float32)
    passes = pass_layers(composite=comp, cleanplate=comp[..., :3], cleanup=depth * 0,
                         matte=depth * 0, avatar_rgba=comp, avatar_z=depth,
                         occlusion=depth * 0, shadow=depth * 0)
    write_layers(tmp_path / "passes.exr", passes)
    write_layers(tmp_path / "render.exr", {**{c: comp[..., i] for i, c in enumerate("RGBA")},
                                           "depth.Z": depth})
    files = [(k, str(tmp_path / f"{k}.exr")) for k in ("passes", "render")]
    script = "import bpy\nbpy.context.scene.use_nodes = True\n" + BLENDER_SOCKETS % (
        files, str(tmp_path / "out.json"))
    proc = subprocess.run([blender, "-b", "--factory-startup", "--python-exit-code", "1",
                           "--python-expr", script], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    seen = json.loads((tmp_path / "out.json").read_text())
    assert seen["passes"]["type"] == seen["render"]["type"] == "MULTILAYER"
    assert seen["passes"]["sockets"] == ["Combined", "Alpha", "avatar", "cleanplate",
                                         "cleanup", "depth", "matte", "occlusion", "shadow"]
    assert seen["render"]["sockets"] == ["Combined", "Alpha", "depth"]
