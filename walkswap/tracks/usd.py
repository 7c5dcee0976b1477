"""USD export of a :class:`~walkswap.tracks.PoseTrack`: UsdSkel skeleton, animation, avatar, camera.

Needs ``usd-core`` (``pip install 'walkswap[usd]'``); without it
:func:`write_usd` raises an :class:`~walkswap.errors.InputError` saying so.

The stage (``.usda`` text, ``.usd``/``.usdc`` binary)::

    /Walk                      Xform, the default prim
        Walker                 SkelRoot
            Skeleton           Skeleton: the BVH/glTF export's joints
                Anim           SkelAnimation: per-frame translations, rotations
            Bones              Mesh: a box per bone, rigidly bound (weight 1)
            Avatar/<part>      Mesh per avatar part, rigidly bound (with ``avatar``)
        Camera                 Camera: the camera the track was made with

- Units and axes: metres (``metersPerUnit = 1``), +Y up (``upAxis = Y``),
  walkswap's world unchanged; the skeleton's rest frame faces +Z with the
  walker's left on +X (docs/export.md).
- Time: one sample per exported frame at the **plate's frame numbers**
  (``startTimeCode`` = the first frame, e.g. 1001), ``timeCodesPerSecond``
  and ``framesPerSecond`` = the plate's fps.
- Joints: ``joints`` are paths (``pelvis/hip_l/knee_l``); ``restTransforms``
  (local) and ``bindTransforms`` (skeleton space) are the first frame's
  pose, so the bound mesh's points are that pose; ``SkelAnimation`` holds
  every joint's local translation and rotation at every frame, scales 1.
  The skeleton space is the world (the SkelRoot has no transform), so
  ``ComputeJointSkelTransforms`` gives world joint positions.
- Avatar (``avatar=``, a rig file or :class:`~walkswap.avatar.Rig`): each
  part's meshes, posed and scaled as walkswap's renderer poses them at the
  first fitted frame, are one ``Mesh`` bound rigidly (constant joint index,
  weight 1) to the joint its part turns about (``thigh_l`` → ``hip_l``,
  ``shank_l`` → ``knee_l``, ``foot_l`` → ``ankle_l``, ``upper_arm_l`` →
  ``shoulder_l``, ``forearm_l`` → ``elbow_l``, ``hand_l`` → ``wrist_l``,
  ``torso`` → ``spine``, ``head`` → ``head``, ``pelvis`` → ``pelvis``), with
  the part's base colour as ``displayColor``; skinned, every frame's points
  are the renderer's pose of that frame (the avatar's parts move rigidly
  with the skeleton's joints).
- Camera: USD's camera looks down its −Z with +Y up (as Nuke's); its
  transform is the camera-to-world matrix, ``focalLength`` over
  ``verticalAperture`` is walkswap's ``focal_px`` over the image height,
  with a 36-unit horizontal aperture (a full-frame back in mm), and the
  principal point's offset from the image centre is the aperture offset.
"""

from __future__ import annotations

import os

import numpy as np

from walkswap.errors import InputError
from walkswap.io.usd_camera import USD_MISSING
from walkswap.tracks.bvh import SkeletonMotion, skeleton_motion

__all__ = ["write_usd", "USD_EXTENSIONS", "USD_MISSING", "PART_JOINTS"]

USD_EXTENSIONS = (".usda", ".usd", ".usdc")
#: Horizontal film back of the exported camera (scene tenths, read as mm).
_APERTURE_H = 36.0


def _pxr():
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt
    except ImportError:
        raise InputError(USD_MISSING) from None
    return Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt


def _quat(m: SkeletonMotion) -> np.ndarray:
    """(F, J, 4) local rotations ``[w, x, y, z]`` (the glTF export's, reordered)."""
    from walkswap.tracks.gltf import _quat_mul, _quat_x

    heading = np.array([0.0, np.sin(np.radians(m.heading_deg) / 2), 0.0,
                        np.cos(np.radians(m.heading_deg) / 2)])
    q = _quat_x(m.lateral_deg)
    q[:, 0] = _quat_mul(heading[None], q[:, 0])
    return q[..., [3, 0, 1, 2]]


def _locals(m: SkeletonMotion, quats: np.ndarray):
    """(F, J, 3) local translations: the root's animated position, the others' offsets."""
    t = np.broadcast_to(m.offsets, quats.shape[:2] + (3,)).copy()
    t[:, 0] = m.root_position
    return t


def _matrix(q, t) -> np.ndarray:
    """(4, 4) column-vector matrix of rotation ``q = [w, x, y, z]`` then translation ``t``."""
    from scipy.spatial.transform import Rotation

    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    out[:3, 3] = t
    return out


def _gf(Gf, mat: np.ndarray):
    """USD's row-vector Matrix4d of a column-vector matrix."""
    return Gf.Matrix4d(*[float(v) for v in mat.T.reshape(16)])


def _joint_paths(m: SkeletonMotion) -> list[str]:
    paths = []
    for j, name in enumerate(m.names):
        p = m.parents[j]
        paths.append(name if p < 0 else f"{paths[p]}/{name}")
    return paths


#: Avatar part -> the export skeleton's joint it moves with.
PART_JOINTS = {"pelvis": "pelvis", "torso": "spine", "head": "head",
               **{f"{part}_{s}": f"{joint}_{s}" for s in "lr" for part, joint in (
                   ("thigh", "hip"), ("shank", "knee"), ("foot", "ankle"),
                   ("upper_arm", "shoulder"), ("forearm", "elbow"), ("hand", "wrist"))}}


def write_usd(path, track, *, naming: str = "walkswap", meshes: bool = True,
              camera: bool = True, avatar=None) -> SkeletonMotion:
    """Write ``track`` as a USD stage with a UsdSkel skeleton, its animation and the camera.

    Parameters
    ----------
    path : str or os.PathLike
        ``.usda`` (text), ``.usd`` or ``.usdc`` (binary crate).
    track : PoseTrack
    naming : {"walkswap", "mocap"}
        Joint names, as for BVH (:func:`walkswap.tracks.bvh.skeleton_motion`).
    meshes : bool
        Add the bone boxes bound to the skeleton (default True).
    camera : bool
        Add the tracked camera (default True).
    avatar : str, os.PathLike or Rig, optional
        A rig (docs/avatar.md) whose parts are bound to the skeleton, as
        ``/Walk/Walker/Avatar``.

    Returns
    -------
    SkeletonMotion
        What was written (time code ``frames[k]`` holds key ``k``).

    Raises
    ------
    InputError
        usd-core is not installed, or the track has no fitted frame.
    """
    Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = os.fspath(path)
    if avatar is not None and not hasattr(avatar, "parts"):
        from walkswap.avatar import load_rig

        avatar = load_rig(avatar)
    ext = os.path.splitext(path)[1].lower()
    if ext not in USD_EXTENSIONS:
        raise ValueError(f"path: expected a .usda, .usd or .usdc file, got {path!r}")
    m = skeleton_motion(track, naming=naming)
    quats = _quat(m)
    trans = _locals(m, quats)
    n_j = len(m.names)
    local0 = [_matrix(quats[0, j], trans[0, j]) for j in range(n_j)]
    world0 = []
    for j in range(n_j):
        world0.append(local0[j] if m.parents[j] < 0 else world0[m.parents[j]] @ local0[j])

    tmp = f"{path}.part{ext}"
    stage = Usd.Stage.CreateNew(tmp)
    try:
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        frames = [int(f) for f in m.frames]
        stage.SetStartTimeCode(frames[0])
        stage.SetEndTimeCode(frames[-1])
        stage.SetTimeCodesPerSecond(m.fps)
        stage.SetFramesPerSecond(m.fps)
        root = UsdGeom.Xform.Define(stage, "/Walk")
        stage.SetDefaultPrim(root.GetPrim())
        root.GetPrim().SetCustomDataByKey("walkswap", {
            "first_frame": frames[0], "last_frame": frames[-1],
            "frame_step": int(m.frame_step), "fps": float(m.fps)})
        UsdSkel.Root.Define(stage, "/Walk/Walker")
        skel = UsdSkel.Skeleton.Define(stage, "/Walk/Walker/Skeleton")
        joints = _joint_paths(m)
        skel.CreateJointsAttr(Vt.TokenArray(joints))
        skel.CreateJointNamesAttr(Vt.TokenArray(list(m.names)))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray([_gf(Gf, x) for x in local0]))
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray([_gf(Gf, x) for x in world0]))
        anim = UsdSkel.Animation.Define(stage, "/Walk/Walker/Skeleton/Anim")
        anim.CreateJointsAttr(Vt.TokenArray(joints))
        t_attr = anim.CreateTranslationsAttr()
        r_attr = anim.CreateRotationsAttr()
        anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * n_j))
        for k, f in enumerate(frames):
            t_attr.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, v)) for v in trans[k]]), f)
            r_attr.Set(Vt.QuatfArray([Gf.Quatf(float(q[0]), float(q[1]), float(q[2]),
                                               float(q[3])) for q in quats[k]]), f)
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets(
            [anim.GetPath()])
        if meshes:
            _bound_bones(stage, Gf, UsdGeom, UsdSkel, Vt, m, track, world0, skel)
        if avatar is not None:
            _bound_avatar(stage, Gf, UsdGeom, UsdSkel, Vt, m, track, quats, trans, world0,
                          skel, avatar)
        if camera:
            _camera(stage, Gf, UsdGeom, track.setup.camera)
        stage.GetRootLayer().Save()
        del stage
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return m


def _bound_bones(stage, Gf, UsdGeom, UsdSkel, Vt, m, track, world0, skel):
    """A box per bone (the glTF export's), each vertex bound with weight 1 to its joint."""
    from walkswap.tracks.gltf import _bone_meshes

    radius = (track.body.get("radii") or {}).get("head_radius", 0.065 * track.body["height_m"])
    points, counts, indices, joint_of = [], [], [], []
    n = 0
    for j, mesh in sorted(_bone_meshes(m, track.body["height_m"], radius).items()):
        v = np.asarray(mesh.vertices, float) @ world0[j][:3, :3].T + world0[j][:3, 3]
        points.append(v)
        f = np.asarray(mesh.faces, np.int64)
        counts.append(np.full(len(f), 3))
        indices.append((f + n).reshape(-1))
        joint_of.append(np.full(len(v), j))
        n += len(v)
    pts = np.concatenate(points)
    mesh = UsdGeom.Mesh.Define(stage, "/Walk/Walker/Bones")
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in pts]))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in np.concatenate(counts)]))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in np.concatenate(indices)]))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, pts.min(axis=0))),
                                         Gf.Vec3f(*map(float, pts.max(axis=0)))]))
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set(
        Vt.IntArray([int(j) for j in np.concatenate(joint_of)]))
    binding.CreateJointWeightsPrimvar(False, 1).Set(Vt.FloatArray([1.0] * len(pts)))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def _world(m, quats, trans, k) -> list:
    """(4, 4) world matrix of every joint at key ``k``."""
    out = []
    for j in range(len(m.names)):
        local = _matrix(quats[k, j], trans[k, j])
        out.append(local if m.parents[j] < 0 else out[m.parents[j]] @ local)
    return out


def _bound_avatar(stage, Gf, UsdGeom, UsdSkel, Vt, m, track, quats, trans, world0, skel, rig):
    """The rig's parts, posed at the first fitted frame, rigidly bound to their joints."""
    from walkswap.avatar.pose import part_transforms
    from walkswap.avatar.render import _look
    from walkswap.tracks.bvh import SKELETON

    order = [name for name, _ in SKELETON]
    grid = {int(f): k for k, f in enumerate(m.frames)}
    posed = None
    for row, frame in enumerate(track.frames):
        posed = part_transforms(rig, track, row)
        if posed is not None:
            key = grid[int(frame)]
            break
    if posed is None:
        return
    # the skeleton at that key, and back to the bind pose (the first key)
    at = _world(m, quats, trans, key)
    UsdGeom.Scope.Define(stage, "/Walk/Walker/Avatar")
    for part, rigid, local in posed:
        j = order.index(PART_JOINTS[part.name])
        to_bind = world0[j] @ np.linalg.inv(at[j]) @ rigid @ local
        points, counts, indices = [], [], []
        n = 0
        for piece in part.meshes:
            v = np.asarray(piece.vertices, float)
            points.append(v @ to_bind[:3, :3].T + to_bind[:3, 3])
            f = np.asarray(piece.faces, np.int64)
            counts.append(np.full(len(f), 3))
            indices.append((f + n).reshape(-1))
            n += len(v)
        if not n:
            continue
        pts = np.concatenate(points)
        mesh = UsdGeom.Mesh.Define(stage, f"/Walk/Walker/Avatar/{part.name}")
        mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in pts]))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([int(c) for c in np.concatenate(counts)]))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in
                                                      np.concatenate(indices)]))
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, pts.min(axis=0))),
                                             Gf.Vec3f(*map(float, pts.max(axis=0)))]))
        colour = _look(part, part.meshes[0]).base[:3]
        mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, colour))]))
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([j]))
        binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))


def _camera(stage, Gf, UsdGeom, cam):
    """The walkswap camera as a USD camera (−Z forward, +Y up)."""
    R = cam.R  # rows: right, down, forward (OpenCV)
    c2w = np.eye(4)
    c2w[:3, 0], c2w[:3, 1], c2w[:3, 2] = R[0], -R[1], -R[2]
    c2w[:3, 3] = cam.position
    usd_cam = UsdGeom.Camera.Define(stage, "/Walk/Camera")
    usd_cam.AddTransformOp().Set(_gf(Gf, c2w))
    mm_per_px = _APERTURE_H / cam.width
    usd_cam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    usd_cam.CreateHorizontalApertureAttr(_APERTURE_H)
    usd_cam.CreateVerticalApertureAttr(cam.height * mm_per_px)
    usd_cam.CreateFocalLengthAttr(cam.focal_px * mm_per_px)
    cx, cy = cam.principal
    # the aperture offset moves the film window off the optical axis: a
    # principal point right of (below) the image centre is a window moved
    # left (up) of the axis
    usd_cam.CreateHorizontalApertureOffsetAttr(-(cx - (cam.width - 1) / 2.0) * mm_per_px)
    usd_cam.CreateVerticalApertureOffsetAttr((cy - (cam.height - 1) / 2.0) * mm_per_px)
    usd_cam.CreateClippingRangeAttr(Gf.Vec2f(0.05, 1000.0))
