"""glTF 2.0 export of a :class:`~walkswap.tracks.PoseTrack`: a skinned, animated skeleton.

The skeleton is the BVH export's (:data:`walkswap.tracks.bvh.SKELETON`,
docs/export.md): one node per joint, ``translation`` = the rest offset from
the parent, with one animation that drives every joint's ``rotation``
(quaternions, LINEAR) and the root's ``translation``.  The joints are a
glTF ``skin`` (joints, inverse bind matrices, the root as ``skeleton``), so
Blender, Maya and game engines import an armature; one mesh node, bound to
the skin, holds a small box along each bone (a sphere for the head), every
vertex rigidly bound (weight 1) to its bone's joint.  The bind pose is the
first frame's pose, which is also the nodes' static TRS.

Units and axes are glTF's own, which are walkswap's: metres, right-handed,
+Y up; the rest pose faces +Z (glTF's "front") with the walker's left on +X.
Key times are the plate's frame numbers over the fps (``frame / fps``
seconds), so an importer whose scene runs at the plate's fps puts the keys
on the plate's frames (1001 on, not 0); ``extras`` on the animation and the
scene record ``first_frame``, ``last_frame``, ``frame_step`` and ``fps``.

trimesh (installed) writes meshes and scenes but no animations, so the
JSON and the binary buffer are assembled here.
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct

import numpy as np

import walkswap
from walkswap.io.atomic import atomic_write_bytes
from walkswap.tracks.bvh import SKELETON, SkeletonMotion, skeleton_motion

__all__ = ["write_gltf", "gltf_document", "GLTF_EXTENSIONS"]

GLTF_EXTENSIONS = (".glb", ".gltf")

_FLOAT = 5126
_UINT32 = 5125
_UINT16 = 5123
_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963


def _quat_x(deg: np.ndarray) -> np.ndarray:
    """(..., 4) quaternions ``[x, y, z, w]`` of rotations about +X by ``deg``."""
    half = np.radians(deg) / 2.0
    q = np.zeros(np.shape(deg) + (4,))
    q[..., 0] = np.sin(half)
    q[..., 3] = np.cos(half)
    return q


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of ``[x, y, z, w]`` quaternions (rotate by b, then a)."""
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=-1)


def _bone_meshes(m: SkeletonMotion, height_m: float, head_radius: float) -> dict:
    """Joint index -> trimesh mesh in the joint's own frame (metres)."""
    import trimesh

    children = {j: [c for c, p in enumerate(m.parents) if p == j] for j in range(len(m.names))}
    thickness = 0.02 * height_m
    head = [name for name, _ in SKELETON].index("head")  # whatever the naming
    meshes = {}
    for j in range(len(m.names)):
        parts = []
        targets = [m.offsets[c] for c in children[j]]
        if j in m.end_sites and j != head:
            targets.append(m.end_sites[j])
        for v in targets:
            length = float(np.linalg.norm(v))
            if length < 1e-9:
                continue
            tf = trimesh.geometry.align_vectors([0.0, 1.0, 0.0], v / length)
            tf[:3, 3] = 0.5 * v
            parts.append(trimesh.creation.box(extents=(thickness, length, thickness),
                                              transform=tf))
        if j == head:
            parts.append(trimesh.creation.icosphere(subdivisions=2, radius=head_radius))
        if parts:
            meshes[j] = trimesh.util.concatenate(parts)
    return meshes


class _Buffer:
    """The binary buffer with its bufferViews and accessors."""

    def __init__(self):
        self.data = bytearray()
        self.views = []
        self.accessors = []

    def add(self, array: np.ndarray, *, kind: str, component: int, target=None,
            minmax: bool = False) -> int:
        raw = np.ascontiguousarray(array).tobytes()
        while len(self.data) % 4:
            self.data.append(0)
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data.extend(raw)
        self.views.append(view)
        acc = {"bufferView": len(self.views) - 1, "componentType": component,
               "count": int(array.shape[0]), "type": kind}
        if minmax:
            flat = array.reshape(array.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def gltf_document(track, *, naming: str = "walkswap", meshes: bool = True):
    """The glTF JSON document and its binary buffer for ``track``.

    Parameters
    ----------
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint (node) names, as for BVH (:func:`walkswap.tracks.bvh.skeleton_motion`).
    meshes : bool
        Add the skinned mesh of bone boxes (default True; the skin is always there).

    Returns
    -------
    doc : dict
        The glTF JSON; ``doc["buffers"][0]`` has ``byteLength`` and no ``uri``.
    data : bytes
        The binary buffer.
    motion : SkeletonMotion
        The resampled motion that was written.
    """
    m = skeleton_motion(track, naming=naming)
    buf = _Buffer()
    n_j = len(m.names)
    children = {j: [c for c, p in enumerate(m.parents) if p == j] for j in range(n_j)}

    heading = np.array([0.0, math.sin(math.radians(m.heading_deg) / 2), 0.0,
                        math.cos(math.radians(m.heading_deg) / 2)])
    rotations = _quat_x(m.lateral_deg)  # (F, J, 4)
    rotations[:, 0] = _quat_mul(heading[None], rotations[:, 0])

    nodes = []
    bind = _static_world(m, rotations[0])
    for j in range(n_j):
        node = {"name": m.names[j],
                "translation": [float(v) for v in (m.root_position[0] if j == 0
                                                   else m.offsets[j])],
                "rotation": [float(v) for v in rotations[0, j]]}
        if children[j]:
            node["children"] = children[j]
        nodes.append(node)

    # the skin: every joint, bound at the first frame's pose
    ibm = np.stack([np.linalg.inv(bind[j]).T.reshape(16) for j in range(n_j)])
    skins = [{"name": "walkswap", "joints": list(range(n_j)), "skeleton": 0,
              "inverseBindMatrices": buf.add(ibm.astype(np.float32), kind="MAT4",
                                             component=_FLOAT)}]
    scene_nodes = [0]
    mesh_list = []
    if meshes:
        radius = (track.body.get("radii") or {}).get("head_radius",
                                                     0.065 * track.body["height_m"])
        verts, faces, joints = [], [], []
        n = 0
        for j, mesh in sorted(_bone_meshes(m, track.body["height_m"], radius).items()):
            v = np.asarray(mesh.vertices, float)
            verts.append(v @ bind[j][:3, :3].T + bind[j][:3, 3])
            faces.append(np.asarray(mesh.faces, np.int64) + n)
            joints.append(np.full(len(v), j))
            n += len(v)
        joints = np.concatenate(joints)
        j4 = np.zeros((n, 4), np.uint16)
        j4[:, 0] = joints
        w4 = np.zeros((n, 4), np.float32)
        w4[:, 0] = 1.0
        attributes = {
            "POSITION": buf.add(np.concatenate(verts).astype(np.float32), kind="VEC3",
                                component=_FLOAT, target=_ARRAY_BUFFER, minmax=True),
            "JOINTS_0": buf.add(j4, kind="VEC4", component=_UINT16, target=_ARRAY_BUFFER),
            "WEIGHTS_0": buf.add(w4, kind="VEC4", component=_FLOAT, target=_ARRAY_BUFFER)}
        idx = buf.add(np.concatenate(faces).astype(np.uint32).reshape(-1), kind="SCALAR",
                      component=_UINT32, target=_ELEMENT_ARRAY_BUFFER)
        mesh_list.append({"name": "bones", "primitives": [{"attributes": attributes,
                                                           "indices": idx, "mode": 4}]})
        # a skinned mesh's node sits at the scene root (its own transform is unused)
        nodes.append({"name": "walker", "mesh": 0, "skin": 0})
        scene_nodes.append(len(nodes) - 1)

    times = (m.frames / m.fps).astype(np.float32)
    t_acc = buf.add(times, kind="SCALAR", component=_FLOAT, minmax=True)
    samplers, channels = [], []
    root_t = buf.add(m.root_position.astype(np.float32), kind="VEC3", component=_FLOAT)
    samplers.append({"input": t_acc, "output": root_t, "interpolation": "LINEAR"})
    channels.append({"sampler": 0, "target": {"node": 0, "path": "translation"}})
    for j in range(n_j):
        out = buf.add(rotations[:, j].astype(np.float32), kind="VEC4", component=_FLOAT)
        samplers.append({"input": t_acc, "output": out, "interpolation": "LINEAR"})
        channels.append({"sampler": len(samplers) - 1,
                         "target": {"node": j, "path": "rotation"}})

    timing = {"first_frame": int(m.frames[0]), "last_frame": int(m.frames[-1]),
              "frame_step": int(m.frame_step), "fps": float(m.fps),
              "time": "frame / fps"}
    doc = {
        "asset": {"version": "2.0", "generator": f"walkswap {walkswap.__version__}"},
        "scene": 0,
        "scenes": [{"name": "walkswap", "nodes": scene_nodes, "extras": dict(timing)}],
        "nodes": nodes,
        "skins": skins,
        "animations": [{"name": "walk", "samplers": samplers, "channels": channels,
                        "extras": dict(timing)}],
        "buffers": [{"byteLength": 0}],
        "bufferViews": buf.views,
        "accessors": buf.accessors,
    }
    if mesh_list:
        doc["meshes"] = mesh_list
    while len(buf.data) % 4:
        buf.data.append(0)
    doc["buffers"][0]["byteLength"] = len(buf.data)
    return doc, bytes(buf.data), m


def _static_world(m: SkeletonMotion, rotations: np.ndarray) -> list:
    """(4, 4) world matrix of every joint with the given rotations, the root at frame 0."""
    from scipy.spatial.transform import Rotation

    world = []
    for j in range(len(m.names)):
        local = np.eye(4)
        local[:3, :3] = Rotation.from_quat(rotations[j]).as_matrix()  # [x, y, z, w]
        local[:3, 3] = m.root_position[0] if j == 0 else m.offsets[j]
        world.append(local if m.parents[j] < 0 else world[m.parents[j]] @ local)
    return world


def _glb(doc: dict, data: bytes) -> bytes:
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    data = data + b"\0" * (-len(data) % 4)
    total = 12 + 8 + len(js) + 8 + len(data)
    return (struct.pack("<III", 0x46546C67, 2, total)
            + struct.pack("<II", len(js), 0x4E4F534A) + js
            + struct.pack("<II", len(data), 0x004E4942) + data)


def write_gltf(path, track, *, naming: str = "walkswap", meshes: bool = True):
    """Write ``track`` as an animated glTF 2.0 skeleton, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.glb`` (binary, one file) or ``.gltf`` (JSON with the buffer
        embedded as a base64 data URI, one file).
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint (node) names, see :func:`walkswap.tracks.bvh.skeleton_motion`.
    meshes : bool
        Add the skinned mesh of bone boxes (default True; the skin is always there).

    Returns
    -------
    SkeletonMotion
        What was written (key ``k`` is at time ``frames[k] / fps``).
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in GLTF_EXTENSIONS:
        raise ValueError(f"path: expected a .glb or .gltf file, got {os.fspath(path)!r}")
    doc, data, motion = gltf_document(track, naming=naming, meshes=meshes)
    if ext == ".glb":
        payload = _glb(doc, data)
    else:
        doc["buffers"][0]["uri"] = ("data:application/octet-stream;base64,"
                                    + base64.b64encode(data).decode("ascii"))
        payload = (json.dumps(doc, indent=1) + "\n").encode("utf-8")
    atomic_write_bytes(path, payload)
    return motion
