"""GLB parts: the mannequin sample avatar, scene flattening, materials, bad files."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from avatar_helpers import (H, LENGTH_FACTOR, expected_points, synthetic_track,
                            write_capsule_rig)
from numpy.testing import assert_allclose

from walkswap.avatar.pose import posed_joints
from walkswap.avatar.render import AvatarRenderer
from walkswap.avatar.rig import PART_ORDER, load_rig
from walkswap.body import BodyModel
from walkswap.errors import InputError, WalkswapError

REPO = Path(__file__).resolve().parents[2]
MANNEQUIN = REPO / "samples" / "avatars" / "mannequin" / "rig.yaml"
# The mannequin's albedos as designed (samples/avatars/make_glb_avatar.py),
# linear RGB: beech limbs and walnut joints.
BEECH = np.array([0.56, 0.36, 0.19])
WALNUT = np.array([0.10, 0.05, 0.025])
#: Only ambient light of 1: a pixel's linear colour is then its albedo.
ALBEDO_ONLY = {"ambient": 1.0, "lights": []}


def _srgb_to_linear(c):
    c = np.asarray(c, float) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _straight(rgba):
    a = rgba[..., 3]
    full = a > 0.999
    return rgba[full][:, :3] / a[full][:, None]


@pytest.fixture(scope="module")
def mannequin():
    if not MANNEQUIN.is_file():
        pytest.fail("samples/avatars/mannequin is missing: run "
                    "samples/avatars/make_glb_avatar.py")
    return load_rig(MANNEQUIN)


def test_mannequin_loads_every_part_from_glb(mannequin):
    assert mannequin.name == "mannequin"
    assert list(mannequin.parts) == list(PART_ORDER)  # all 15, hands, feet, pelvis too
    for part in mannequin:
        assert part.mesh_path.endswith(".glb")
        assert len(part.mesh.faces) > 0 and np.all(np.isfinite(part.mesh.vertices))
        assert len(part.mesh.faces) == sum(len(p.faces) for p in part.pieces)
        for piece in part.pieces:
            assert len(piece.faces) > 0
    # the GLB scenes hold several meshes with their own materials
    torso = mannequin.parts["torso"]
    assert len(torso.pieces) == 4
    mats = {p.visual.material.name for p in torso.pieces}
    assert mats == {"beech-grain", "walnut"}
    assert any(p.visual.material.baseColorTexture is not None for p in torso.pieces)
    assert mannequin.parts["hand_l"].pieces[0].visual.kind == "vertex"
    size = sum(f.stat().st_size for f in MANNEQUIN.parent.rglob("*") if f.is_file())
    assert size < 200_000


def test_mannequin_joints_land_on_the_tracked_joints(mannequin):
    # modelled for 1.80 m, tracked at 1.75 m: only normalisation makes it fit
    track = synthetic_track()
    for i in range(0, len(track.frames), 3):
        expected = expected_points(track, i)
        joints = posed_joints(mannequin, track, i)
        assert set(joints) == set(PART_ORDER)
        for part, pts in joints.items():
            for name, p in pts.items():
                assert_allclose(p, expected[name], atol=1e-3, err_msg=f"{part} {name} row {i}")


def test_mannequin_renders_in_its_own_materials(mannequin):
    track = synthetic_track()
    rgba, depth = AvatarRenderer(mannequin, track, width=640, lights=ALBEDO_ONLY).render(5)
    np.testing.assert_array_equal(np.isfinite(depth), rgba[..., 3] > 0)
    rgb = _straight(rgba)
    assert len(rgb) > 1500
    near = lambda c, tol: (np.abs(rgb - c).max(axis=1) < tol).mean()  # noqa: E731
    # the plain beech limbs (a base-colour factor) and the walnut joints
    assert near(BEECH, 0.012) > 0.25
    assert near(WALNUT, 0.006) > 0.02
    # nothing in the renderer's fallback grey (0.6) of a mesh without material
    assert near(np.array([0.6, 0.6, 0.6]), 0.08) == 0.0
    # the grain texture: beech-hued pixels that are not the plain factor
    hue = rgb / rgb.sum(axis=1, keepdims=True)
    beech_hue = np.abs(hue - BEECH / BEECH.sum()).max(axis=1) < 0.03
    assert (beech_hue & (np.abs(rgb - BEECH).max(axis=1) > 0.03)).mean() > 0.1


def _glb(scene_meshes) -> bytes:
    scene = trimesh.Scene()
    for name, mesh, transform in scene_meshes:
        scene.add_geometry(mesh, geom_name=name, node_name=name, transform=transform)
    return scene.export(file_type="glb")


def _translation(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _swap_part(rig_path, part, mesh_name, data: bytes):
    (rig_path.parent / mesh_name).write_bytes(data)
    rig = yaml.safe_load(rig_path.read_text())
    rig["parts"][part]["mesh"] = mesh_name
    rig["parts"][part].pop("color", None)
    rig_path.write_text(yaml.safe_dump(rig))


def test_glb_scene_is_flattened_with_transforms_and_materials(tmp_path):
    rig_path = write_capsule_rig(tmp_path)
    # the torso: a textured box placed by its node's transform, plus a plain
    # red box at the origin (a second material in the same file)
    tall = LENGTH_FACTOR * BodyModel(H).torso_length
    tex = np.zeros((4, 4, 3), np.uint8)
    tex[...] = (200, 120, 60)
    from PIL import Image

    front = trimesh.creation.box(extents=(0.30, tall, 0.20))
    front.visual = trimesh.visual.TextureVisuals(
        uv=np.full((len(front.vertices), 2), 0.5),
        material=trimesh.visual.material.PBRMaterial(
            baseColorFactor=[1.0, 0.5, 1.0, 1.0], baseColorTexture=Image.fromarray(tex),
            metallicFactor=0.0, roughnessFactor=0.8))
    red = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    red.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[0.8, 0.1, 0.1, 1.0], metallicFactor=0.0, roughnessFactor=0.8))
    _swap_part(rig_path, "torso", "meshes/torso.glb",
               _glb([("front", front, _translation(0.0, tall / 2, 0.0)),
                     ("red", red, np.eye(4))]))
    rig = load_rig(rig_path)
    torso = rig.parts["torso"]
    assert len(torso.pieces) == 2 and len(torso.mesh.faces) == 24
    centres = sorted(tuple(np.round(p.bounds.mean(axis=0), 6)) for p in torso.pieces)
    assert_allclose(centres, [(0.0, 0.0, 0.0), (0.0, tall / 2, 0.0)], atol=1e-6)
    assert_allclose(torso.mesh.bounds, [[-0.15, -0.025, -0.1], [0.15, tall, 0.1]], atol=1e-6)

    track = synthetic_track()
    rgba, _depth = AvatarRenderer(rig, track, width=640, lights=ALBEDO_ONLY).render(4)
    rgb = _straight(rgba)
    # texture (sRGB) times the base-colour factor (linear), as glTF defines it
    expected = _srgb_to_linear([200, 120, 60]) * [1.0, 0.5, 1.0]
    torso_px = np.abs(rgb - expected).max(axis=1) < 0.01
    assert torso_px.sum() > 300, np.unique(np.round(rgb, 2), axis=0)[:10]
    # the rest of the capsule rig keeps its rig-file grey
    assert (np.abs(rgb - 0.6).max(axis=1) < 0.01).sum() > 300


def _empty_glb() -> bytes:
    doc = json.dumps({"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
                      "nodes": [{"name": "nothing"}]}).encode()
    doc += b" " * (-len(doc) % 4)
    return (b"glTF" + struct.pack("<II", 2, 12 + 8 + len(doc))
            + struct.pack("<I", len(doc)) + b"JSON" + doc)


@pytest.mark.parametrize("content, words", [
    (b"glTF\x02\x00\x00\x00 this is not a GLB at all", "cannot load mesh meshes/thigh_l.glb"),
    (b"", "meshes/thigh_l.glb is an empty file"),
    (None, "mesh meshes/thigh_l.glb holds no triangles"),
])
def test_corrupt_glb_names_rig_part_and_file(mannequin, tmp_path, content, words):
    copy = tmp_path / "mannequin"
    shutil.copytree(MANNEQUIN.parent, copy)
    (copy / "meshes" / "thigh_l.glb").write_bytes(_empty_glb() if content is None else content)
    with pytest.raises(InputError) as err:
        load_rig(copy / "rig.yaml")
    assert isinstance(err.value, WalkswapError)
    msg = str(err.value)
    assert msg.startswith(str(copy / "rig.yaml"))
    assert "part 'thigh_l'" in msg and "key 'mesh'" in msg and words in msg, msg
    assert "\n" not in msg
