"""glTF export (walkswap.tracks.gltf): loads in trimesh, one animation, FK matches."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from export_helpers import FIRST, FPS, N_FRAMES, build_track, standard_track
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.tracks.bvh import SKELETON
from walkswap.tracks.gltf import write_gltf

TOL_M = 1e-3
JOINTS = [name for name, _ in SKELETON]
_COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}
_DTYPES = {5126: np.float32, 5125: np.uint32}


def parse_glb(path):
    """The JSON document and binary chunk of a .glb, checking the container."""
    raw = path.read_bytes()
    magic, version, length = struct.unpack_from("<III", raw, 0)
    assert (magic, version, length) == (0x46546C67, 2, len(raw))
    js_len, js_type = struct.unpack_from("<II", raw, 12)
    assert js_type == 0x4E4F534A and js_len % 4 == 0
    doc = json.loads(raw[20:20 + js_len])
    bin_len, bin_type = struct.unpack_from("<II", raw, 20 + js_len)
    assert bin_type == 0x004E4942
    data = raw[28 + js_len:28 + js_len + bin_len]
    assert len(data) == bin_len == doc["buffers"][0]["byteLength"]
    return doc, data


def accessor(doc, data, index):
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    width = _COMPONENTS[acc["type"]]
    arr = np.frombuffer(data, dtype=_DTYPES[acc["componentType"]],
                        count=acc["count"] * width,
                        offset=view["byteOffset"] + acc.get("byteOffset", 0))
    return arr.reshape(acc["count"], width) if width > 1 else arr


def quat_matrix(q):
    """Rotation matrix of a unit quaternion [x, y, z, w] (glTF order)."""
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def node_world_positions(doc, data, k):
    """World position of every node at animation key ``k``: the nodes' TRS with
    the animated rotations and translations of that key."""
    (anim,) = doc["animations"]
    trs = {i: {"t": np.array(n.get("translation", [0, 0, 0]), float),
               "r": np.array(n.get("rotation", [0, 0, 0, 1]), float)}
           for i, n in enumerate(doc["nodes"])}
    for ch in anim["channels"]:
        out = accessor(doc, data, anim["samplers"][ch["sampler"]]["output"])
        trs[ch["target"]["node"]]["t" if ch["target"]["path"] == "translation" else "r"] = \
            out[k].astype(float)
    parent = {c: i for i, n in enumerate(doc["nodes"]) for c in n.get("children", [])}
    world = {}

    def resolve(i):
        if i not in world:
            m = np.eye(4)
            m[:3, :3] = quat_matrix(trs[i]["r"])
            m[:3, 3] = trs[i]["t"]
            world[i] = m if i not in parent else resolve(parent[i]) @ m
        return world[i]

    return {doc["nodes"][i]["name"]: resolve(i)[:3, 3] for i in range(len(doc["nodes"]))}


@pytest.fixture(scope="module")
def glb(tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / "walk.glb"
    write_gltf(path, standard_track("side"))
    return path


def test_trimesh_loads_it_with_the_meshes(glb):
    import trimesh

    scene = trimesh.load(glb)
    assert isinstance(scene, trimesh.Scene)
    # a box (or the head's sphere) for every joint of the skeleton
    assert len(scene.geometry) == len(JOINTS)
    assert all(len(g.faces) > 0 for g in scene.geometry.values())
    # at the first frame the stick figure stands on the floor, about H tall
    lo, hi = scene.bounds
    assert lo[1] == pytest.approx(-0.01 * 1.75, abs=0.02)   # toe boxes' half thickness
    assert 1.6 < hi[1] < 1.76


def test_one_animation_with_the_frame_times(glb):
    doc, data = parse_glb(glb)
    assert doc["asset"]["version"] == "2.0"
    assert [n["name"] for n in doc["nodes"]] == JOINTS
    (anim,) = doc["animations"]
    inputs = {s["input"] for s in anim["samplers"]}
    assert len(inputs) == 1
    t_acc = doc["accessors"][inputs.pop()]
    assert t_acc["count"] == N_FRAMES
    assert t_acc["min"] == [0.0]
    assert t_acc["max"][0] == pytest.approx((N_FRAMES - 1) / FPS)
    assert_allclose(accessor(doc, data, anim["samplers"][0]["input"]),
                    np.arange(N_FRAMES) / FPS, rtol=1e-6)
    assert all(s["interpolation"] == "LINEAR" for s in anim["samplers"])
    targets = sorted((c["target"]["node"], c["target"]["path"]) for c in anim["channels"])
    assert targets == sorted([(0, "translation")] + [(j, "rotation")
                                                     for j in range(len(JOINTS))])
    assert anim["extras"]["first_frame"] == FIRST
    assert anim["extras"]["fps"] == FPS
    for s in anim["samplers"]:
        assert doc["accessors"][s["output"]]["count"] == N_FRAMES


@pytest.mark.parametrize("kind", ["side", "diagonal"])
def test_node_fk_reproduces_the_joints(kind, tmp_path):
    track = standard_track(kind)
    path = tmp_path / "walk.glb"
    write_gltf(path, track)
    doc, data = parse_glb(path)
    for k in range(N_FRAMES):
        world = node_world_positions(doc, data, k)
        for name in JOINTS:
            if name == "spine":
                continue  # not a walkswap joint
            assert_allclose(world[name], track.joints3d[name][k], atol=TOL_M,
                            err_msg=f"{kind} walk, {name}, key {k}")


def test_static_pose_is_the_first_frame(glb):
    # a viewer that ignores the animation shows frame 0
    doc, data = parse_glb(glb)
    doc_static = dict(doc, animations=[{"channels": [], "samplers": []}])
    static = node_world_positions(doc_static, data, 0)
    track = standard_track("side")
    for name in ("knee_l", "wrist_r", "head"):
        assert_allclose(static[name], track.joints3d[name][0], atol=TOL_M)


def test_gltf_text_variant_embeds_the_buffer(tmp_path):
    import trimesh

    track = build_track(rows=np.arange(0, N_FRAMES, 2))   # every 2nd frame
    path = tmp_path / "walk.gltf"
    write_gltf(path, track, meshes=False)
    doc = json.loads(path.read_text(encoding="utf-8"))
    uri = doc["buffers"][0]["uri"]
    assert uri.startswith("data:application/octet-stream;base64,")
    data = base64.b64decode(uri.split(",", 1)[1])
    assert len(data) == doc["buffers"][0]["byteLength"]
    assert "meshes" not in doc
    (anim,) = doc["animations"]
    t_acc = doc["accessors"][anim["samplers"][0]["input"]]
    assert t_acc["count"] == N_FRAMES // 2
    assert t_acc["max"][0] == pytest.approx((N_FRAMES - 2) / FPS)
    assert anim["extras"]["frame_step"] == 2
    world = node_world_positions(doc, data, 4)
    assert_allclose(world["ankle_r"], track.joints3d["ankle_r"][4], atol=TOL_M)
    trimesh.load(path)  # a scene without meshes still loads


def test_mocap_names_and_bad_extension(tmp_path):
    track = standard_track("side")
    path = tmp_path / "walk.glb"
    write_gltf(path, track, naming="mocap")
    doc, _ = parse_glb(path)
    assert doc["nodes"][0]["name"] == "Hips"
    with pytest.raises(ValueError, match="glb or .gltf"):
        write_gltf(tmp_path / "walk.fbx", track)
    assert_array_equal(sorted(p.name for p in tmp_path.iterdir()), ["walk.glb"])
