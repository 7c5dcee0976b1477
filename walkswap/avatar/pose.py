"""Posing the avatar from a track, with leg normalisation (docs/design.md §7).

Every part is scaled so that its segment is as long as the tracked body's
(``track.body["segments"]``; the standard body model for the avatar-only
points) and placed so that its pivot lies on the tracked joint and its axis
points along the tracked bone.  The body model has no twist: each limb
moves in a plane parallel to the sagittal plane, so a part only rotates
about the walker's lateral axis.  A part's world matrix is::

    M = T(joint) · B · Rx(θ) · S · T(−pivot)

with ``B = [left, up, forward]`` (mesh axes to world), ``Rx(θ)`` the rotation
about the lateral axis taking the part's axis to the bone's direction, and
``S`` the scale (along the axis, or uniform).
"""

from __future__ import annotations

import numpy as np

from walkswap.body import BodyModel
from walkswap.body.kinematics import forward_kinematics
from walkswap.body.model import JOINT_NAMES
from walkswap.camera import WORLD_UP

__all__ = ["tracked_points", "segment_length", "part_transforms", "pose_avatar",
           "posed_joints"]

# part-name prefix -> key of track.body["segments"]
_SEGMENT_KEYS = {"torso": "torso", "head": "neck_to_head", "upper_arm": "upper_arm",
                 "forearm": "forearm", "thigh": "thigh", "shank": "shank"}


def _body(track) -> BodyModel:
    return BodyModel.from_tracks_body(track.body, track.setup.height_m)


def _row(track, frame_index: int) -> np.ndarray:
    n = len(track.frames)
    i = int(frame_index)
    if not -n <= i < n:
        raise IndexError(f"frame_index: {frame_index} is out of range for a track of "
                         f"{n} frames")
    return np.asarray(track.params[i], dtype=float)


def tracked_points(track, frame_index: int) -> dict | None:
    """World positions (m) of the tracked joints and the avatar-only points.

    Parameters
    ----------
    track : PoseTrack
    frame_index : int
        Row of the track (0 .. N−1), not the plate frame number.

    Returns
    -------
    dict of str to (3,) ndarray or None
        The joints of docs/body-model.md (forward kinematics of the row with
        the track's fitted body, ``BodyModel.from_tracks_body``, and ``track.setup.walk``), plus
        ``toe_l/r`` (ankle − 0.039 H·up + 0.110 H·forward) and ``hand_l/r``
        (the wrist continued along the forearm by ``hand_reach``).  None for
        an unfitted (NaN) row.
    """
    q = _row(track, frame_index)
    if not np.all(np.isfinite(q)):
        return None
    body = _body(track)
    walk = track.setup.walk
    joints = forward_kinematics(body, walk, q).joints[0]
    pts = {name: joints[k] for k, name in enumerate(JOINT_NAMES)}
    f = np.asarray(walk.forward, float)
    for s in "lr":
        pts[f"toe_{s}"] = (pts[f"ankle_{s}"] - body.ankle_height * WORLD_UP
                           + body.toe_forward * f)
        fore = pts[f"wrist_{s}"] - pts[f"elbow_{s}"]
        pts[f"hand_{s}"] = pts[f"wrist_{s}"] + fore * (body.hand_reach / np.linalg.norm(fore))
    return pts


def segment_length(track, part_name: str) -> float:
    """The tracked body's length (m) of a part's segment.

    From ``track.body["segments"]`` where it records it (thigh, shank,
    upper_arm, forearm, torso, neck_to_head), else from the standard body of
    the track's height (the hands' reach, the ankle-to-toe distance and the
    hip-joint spacing of the pelvis).
    """
    body = _body(track)
    segs = (track.body or {}).get("segments", {})
    prefix = part_name[:-2] if part_name[-2:] in ("_l", "_r") else part_name
    key = _SEGMENT_KEYS.get(prefix)
    if key is not None and key in segs:
        return float(segs[key])
    fallback = {"torso": body.torso_length, "head": body.neck_to_head,
                "upper_arm": body.upper_arm_length, "forearm": body.forearm_length,
                "thigh": body.thigh_length, "shank": body.shank_length,
                "hand": body.hand_reach,
                "foot": float(np.hypot(body.ankle_height, body.toe_forward)),
                "pelvis": 2.0 * float(segs.get("hip_joint_offset", body.hip_joint_offset))}
    return float(fallback[prefix])


def _rot_x(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _local(part, track) -> np.ndarray:
    """``S · T(−pivot)``: mesh coordinates to the scaled part frame at its pivot."""
    m = np.eye(4)
    if part.scaling != "none" and part.length is not None:
        s = segment_length(track, part.name) / part.length
        if part.scaling == "uniform":
            m[:3, :3] *= s
        else:
            a = part.axis
            m[:3, :3] += (s - 1.0) * np.outer(a, a)
    m[:3, 3] = -m[:3, :3] @ part.pivot
    return m


def part_transforms(rig, track, frame_index: int) -> list | None:
    """Each part's rigid world pose and its scaling, separately.

    Returns
    -------
    list of (RigPart, (4, 4) ndarray, (4, 4) ndarray) or None
        ``(part, rigid, local)`` with ``rigid = T(joint) · B · Rx(θ)`` (a
        rotation and a translation) and ``local = S · T(−pivot)`` (constant
        over a track); the part's world matrix is ``rigid @ local``.  None for
        an unfitted row.
    """
    pts = tracked_points(track, frame_index)
    if pts is None:
        return None
    walk = track.setup.walk
    basis = np.stack([walk.left, WORLD_UP, walk.forward], axis=1)  # mesh axes -> world
    out = []
    for part in rig:
        spec = part.spec
        rigid = np.eye(4)
        rot = basis
        if spec.end_joint is not None:
            d = basis.T @ (pts[spec.end_joint] - pts[spec.pivot_joint])  # in body axes
            a = part.axis
            theta = np.arctan2(d[2], d[1]) - np.arctan2(a[2], a[1])
            rot = basis @ _rot_x(theta)
        rigid[:3, :3] = rot
        rigid[:3, 3] = pts[spec.pivot_joint]
        out.append((part, rigid, _local(part, track)))
    return out


def pose_avatar(rig, track, frame_index: int) -> list:
    """World matrices of the avatar's parts at one track row.

    Parameters
    ----------
    rig : Rig
    track : PoseTrack
    frame_index : int
        Row of the track (0 .. N−1), not the plate frame number.

    Returns
    -------
    list of (RigPart, (4, 4) ndarray)
        Mesh coordinates to world metres, in the rig's part order.  Empty for
        an unfitted (NaN) row: there is nothing to draw.
    """
    poses = part_transforms(rig, track, frame_index)
    if poses is None:
        return []
    return [(part, rigid @ local) for part, rigid, local in poses]


def posed_joints(rig, track, frame_index: int) -> dict:
    """World positions of the posed avatar's own joints.

    Returns
    -------
    dict of str to dict of str to (3,) ndarray
        Per part: its pivot under the name of the joint it is placed on and
        its segment end (pivot + length · axis in mesh coordinates) under the
        end point's name; for the pelvis with a ``length``, its two hip
        joints (pivot ± length / 2 along the mesh's x axis).  Empty for an
        unfitted row.
    """
    out = {}
    for part, m in pose_avatar(rig, track, frame_index):
        spec = part.spec
        pts = {spec.pivot_joint: part.pivot}
        if part.length is not None:
            if spec.end_joint is not None:
                pts[spec.end_joint] = part.pivot + part.length * part.axis
            else:
                half = np.array([0.5 * part.length, 0.0, 0.0])
                pts.update({"hip_l": part.pivot + half, "hip_r": part.pivot - half})
        out[part.name] = {k: m[:3, :3] @ v + m[:3, 3] for k, v in pts.items()}
    return out
