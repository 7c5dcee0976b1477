"""glTF export (walkswap.tracks.gltf): loads in trimesh, one animation, FK matches."""

from __future__ import annotations

import base64
import json
import struct

import numpy as np
import pytest
from export_helpers import (BLENDER_DUMP_POSES, FIRST, FPS, N_FRAMES, build_track,
                            run_blender, standard_track)
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.tracks.bvh import SKELETON
from walkswap.tracks.gltf import write_gltf

TOL_M = 1e-3
JOINTS = [name for name, _ in SKELETON]
_COMPONENTS = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPES = {5126: np.float32, 5125: np.uint32, 5123: np.uint16}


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


def node_world_matrices(doc, data, k):
    """World matrix (4x4) of every node index at animation key ``k``: the nodes'
    TRS with the animated rotations and translations of that key."""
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

    return {i: resolve(i) for i in range(len(doc["nodes"]))}


def node_world_positions(doc, data, k):
    """World position of every node (by name) at animation key ``k``."""
    world = node_world_matrices(doc, data, k)
    return {doc["nodes"][i]["name"]: m[:3, 3] for i, m in world.items()}


@pytest.fixture(scope="module")
def glb(tmp_path_factory):
    path = tmp_path_factory.mktemp("gltf") / "walk.glb"
    write_gltf(path, standard_track("side"))
    return path


def test_trimesh_loads_it_with_the_meshes(glb):
    import trimesh

    scene = trimesh.load(glb)
    assert isinstance(scene, trimesh.Scene)
    # one skinned mesh: a box (or the head's sphere) for every joint, in the bind pose
    assert len(scene.geometry) == 1
    assert all(len(g.faces) > 0 for g in scene.geometry.values())
    # at the first frame the stick figure stands on the floor, about H tall
    lo, hi = scene.bounds
    assert lo[1] == pytest.approx(-0.01 * 1.75, abs=0.02)   # toe boxes' half thickness
    assert 1.6 < hi[1] < 1.76


def test_one_animation_with_the_frame_times(glb):
    doc, data = parse_glb(glb)
    assert doc["asset"]["version"] == "2.0"
    assert [n["name"] for n in doc["nodes"]] == JOINTS + ["walker"]
    (anim,) = doc["animations"]
    inputs = {s["input"] for s in anim["samplers"]}
    assert len(inputs) == 1
    t_acc = doc["accessors"][inputs.pop()]
    assert t_acc["count"] == N_FRAMES
    # keys at the plate's frame numbers: time = frame / fps
    assert t_acc["min"][0] == pytest.approx(FIRST / FPS)
    assert t_acc["max"][0] == pytest.approx((FIRST + N_FRAMES - 1) / FPS)
    assert_allclose(accessor(doc, data, anim["samplers"][0]["input"]),
                    (FIRST + np.arange(N_FRAMES)) / FPS, rtol=1e-6)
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
    assert t_acc["max"][0] == pytest.approx((FIRST + N_FRAMES - 2) / FPS)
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


def _skin_matrices(doc, data, k):
    """Joint world matrix at key ``k`` times its inverse bind matrix, per joint."""
    world = node_world_matrices(doc, data, k)
    (skin,) = doc["skins"]
    ibm = accessor(doc, data, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
    return [world[j] @ ibm[n] for n, j in enumerate(skin["joints"])]


def test_skin_binds_the_bone_boxes_to_the_joints(glb):
    """Skinning the mesh at every key puts each bone's box on the tracked bone."""
    doc, data = parse_glb(glb)
    (skin,) = doc["skins"]
    assert skin["joints"] == list(range(len(JOINTS))) and skin["skeleton"] == 0
    walker = doc["nodes"][-1]
    assert walker["skin"] == 0 and "children" not in walker
    assert len(doc["nodes"]) - 1 in doc["scenes"][0]["nodes"]
    attrs = doc["meshes"][walker["mesh"]]["primitives"][0]["attributes"]
    verts = accessor(doc, data, attrs["POSITION"]).astype(float)
    joints = accessor(doc, data, attrs["JOINTS_0"])
    weights = accessor(doc, data, attrs["WEIGHTS_0"])
    assert_array_equal(weights[:, 0], 1.0) and np.all(weights[:, 1:] == 0)
    bound = joints[:, 0]
    # the bind pose is the first frame: the inverse bind matrices undo the static pose
    for m in _skin_matrices(doc, data, 0):
        assert_allclose(m, np.eye(4), atol=1e-5)
    track = standard_track("side")
    thickness = 0.02 * 1.75
    for k in (0, 7, N_FRAMES - 1):
        mats = _skin_matrices(doc, data, k)
        for parent, child in (("hip_l", "knee_l"), ("knee_r", "ankle_r"),
                              ("shoulder_l", "elbow_l"), ("elbow_r", "wrist_r")):
            j = JOINTS.index(parent)
            v = verts[bound == j] @ mats[j][:3, :3].T + mats[j][:3, 3]
            a = track.joints3d[parent][k]
            b = track.joints3d[child][k]
            u = (b - a) / np.linalg.norm(b - a)
            along = (v - a) @ u
            off = np.linalg.norm((v - a) - along[:, None] * u, axis=1)
            assert along.min() > -1e-3 and along.max() < np.linalg.norm(b - a) + 1e-3
            assert off.max() < thickness, (parent, k, off.max())


_BLENDER_SCRIPT = """
import json
import numpy
numpy.bool = bool  # Blender 3.4's glTF importer uses np.bool, gone in numpy 1.24
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.context.scene.render.fps = {fps}
bpy.context.scene.render.fps_base = 1.0
bpy.ops.import_scene.gltf(filepath={path!r})
arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
out = {{"armatures": len(arms), "meshes": [], "frames": {{}}}}
arm = arms[0]
out["bones"] = [b.name for b in arm.data.bones]
out["frame_range"] = list(arm.animation_data.action.frame_range)
for o in bpy.data.objects:
    if o.type == 'MESH':
        out["meshes"].append([o.name, o.parent.name if o.parent else None,
                              [m.type for m in o.modifiers]])
""" + BLENDER_DUMP_POSES


@pytest.mark.slow
def test_blender_imports_an_armature_at_the_plate_frames(tmp_path):
    track = standard_track("diagonal")
    path, out = tmp_path / "walk.glb", tmp_path / "blender.json"
    write_gltf(path, track)
    frames = [FIRST, FIRST + 7, FIRST + N_FRAMES - 1]
    script = _BLENDER_SCRIPT.format(path=str(path), fps=int(FPS), frames=frames, out=str(out))
    got = run_blender(script, out)
    assert got["armatures"] == 1
    assert sorted(got["bones"]) == sorted(JOINTS)
    assert got["frame_range"] == [FIRST, FIRST + N_FRAMES - 1]
    # the bone boxes are one mesh deformed by the armature
    ((_name, parent, modifiers),) = got["meshes"]
    assert "ARMATURE" in modifiers
    for f in frames:
        k = track.frame_index(f)
        bones = got["frames"][str(f)]
        # glTF's +Y up becomes Blender's +Z up: (x, y, z) -> (x, -z, y)
        for name in ("pelvis", "knee_l", "ankle_r", "wrist_l", "head"):
            x, y, z = track.joints3d[name][k]
            assert_allclose(bones[name], [x, -z, y], atol=1e-3, err_msg=f"{name} frame {f}")
