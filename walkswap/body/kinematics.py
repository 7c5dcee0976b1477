"""Forward and inverse kinematics of the standard body (docs/body-model.md).

Everything is vectorised over leading axes: the matcher poses thousands of
candidate parameter rows at once.

Sagittal coordinates are ``(forward, height)``: the distance along the
walking line from its origin and the height above the ground (metres).  All
limb rotations happen in planes parallel to the sagittal plane, so the leg
inverse kinematics is planar.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from walkswap.body.model import JOINT_NAMES, PARAM_NAMES, BodyModel
from walkswap.camera import WORLD_UP, WalkLine

__all__ = ["Pose", "forward_kinematics", "joint_index", "leg_ik", "LegIK",
           "to_sagittal", "from_sagittal", "pelvis_height"]

_JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}


def joint_index(name: str) -> int:
    """Index of joint ``name`` in :data:`JOINT_NAMES` (and in ``Pose.joints``)."""
    try:
        return _JOINT_INDEX[name]
    except KeyError:
        raise ValueError(f"name: unknown joint {name!r}; expected one of {JOINT_NAMES}") from None


@dataclass(frozen=True, eq=False)
class Pose:
    """Posed joints of N parameter rows.

    Attributes
    ----------
    joints : (N, J, 3) ndarray
        World joint positions (m), J = 15 in :data:`JOINT_NAMES` order.
    pelvis_height : (N,) ndarray
        Pelvis height above the ground (m), from the pelvis height rule.
    stance : (N,) ndarray of int
        Stance leg: 0 = left, 1 = right (the leg with the lower ankle; a tie,
        e.g. standing or double support, gives 0).
    """

    joints: np.ndarray
    pelvis_height: np.ndarray
    stance: np.ndarray

    def joint(self, name: str) -> np.ndarray:
        """(N, 3) positions of joint ``name``."""
        return self.joints[:, joint_index(name)]


def _as_params(params, name="params") -> np.ndarray:
    q = np.asarray(params, dtype=float)
    if q.ndim == 1:
        q = q[None]
    if q.ndim != 2 or q.shape[1] != len(PARAM_NAMES):
        raise ValueError(f"{name}: expected shape (N, 9) or (9,), got {np.shape(params)}")
    return q


def _check_body(body):
    if not isinstance(body, BodyModel):
        raise TypeError(f"body: expected a BodyModel, got {type(body).__name__}")


def pelvis_height(body: BodyModel, hip, knee, *, degrees: bool = True):
    """Pelvis height rule for legs with angles ``hip``, ``knee`` ``(..., 2)``.

    Parameters
    ----------
    body : BodyModel
    hip, knee : (..., 2) array_like
        ``[left, right]`` thigh angles from vertical and knee flexions.
    degrees : bool
        Angles in degrees (default) or radians.

    Returns
    -------
    height : (...) ndarray
        ``ankle_height + max_leg(thigh cos(hip) + shank cos(hip − knee))`` (m).
    stance : (...) ndarray of int
        The leg attaining the maximum (0 = left, 1 = right).
    """
    hip = np.asarray(hip, dtype=float)
    knee = np.asarray(knee, dtype=float)
    if degrees:
        hip, knee = np.radians(hip), np.radians(knee)
    drop = body.thigh_length * np.cos(hip) + body.shank_length * np.cos(hip - knee)
    stance = np.argmax(drop, axis=-1)
    return body.ankle_height + np.max(drop, axis=-1), stance


def forward_kinematics(body: BodyModel, walk: WalkLine, params, *,
                       degrees: bool = True) -> Pose:
    """Pose the standard body.

    Parameters
    ----------
    body : BodyModel
    walk : WalkLine
        The walking line; its ``direction`` is the body's forward axis.
    params : (N, 9) or (9,) array_like
        Rows of the nine parameters in :data:`PARAM_NAMES` order: position
        along the line (m), then angles (degrees, or radians when
        ``degrees=False``).
    degrees : bool
        Unit of the eight angles.

    Returns
    -------
    Pose
        With N rows (N = 1 for a single (9,) row).
    """
    _check_body(body)
    if not isinstance(walk, WalkLine):
        raise TypeError(f"walk: expected a WalkLine, got {type(walk).__name__}")
    q = _as_params(params)
    ang = np.radians(q[:, 1:]) if degrees else q[:, 1:]
    sh = ang[:, 0:2]
    el = ang[:, 2:4]
    hip = ang[:, 4:6]
    kn = ang[:, 6:8]

    f = walk.forward
    u = WORLD_UP
    lat = walk.left

    def direction(theta):
        # d(θ) = −cos θ·u + sin θ·f, for theta (N, 2) -> (N, 2, 3)
        return (-np.cos(theta)[..., None] * u + np.sin(theta)[..., None] * f)

    y_pelvis, stance = pelvis_height(body, hip, kn, degrees=False)
    n = q.shape[0]
    side = np.array([1.0, -1.0])[:, None] * lat  # (2, 3): left, right
    pelvis = walk.origin + q[:, 0:1] * f + y_pelvis[:, None] * u  # (N, 3)
    hips = pelvis[:, None, :] + body.hip_joint_offset * side  # (N, 2, 3)
    knees = hips + body.thigh_length * direction(hip)
    ankles = knees + body.shank_length * direction(hip - kn)
    shoulders = (pelvis[:, None, :] + body.torso_length * u + body.torso_shear * f
                 + 0.5 * body.shoulder_width * side)
    elbows = shoulders + body.upper_arm_length * direction(sh)
    wrists = elbows + body.forearm_length * direction(sh + el)
    neck = shoulders.mean(axis=1)
    head = neck + body.neck_to_head * u

    joints = np.empty((n, len(JOINT_NAMES), 3))
    joints[:, 0] = pelvis
    joints[:, 1:3] = hips
    joints[:, 3:5] = knees
    joints[:, 5:7] = ankles
    joints[:, 7:9] = shoulders
    joints[:, 9:11] = elbows
    joints[:, 11:13] = wrists
    joints[:, 13] = neck
    joints[:, 14] = head
    return Pose(joints=joints, pelvis_height=y_pelvis, stance=stance.astype(int))


def to_sagittal(walk: WalkLine, points) -> np.ndarray:
    """World points ``(..., 3)`` to sagittal ``(..., 2)``: (forward, height) in m.

    The lateral component is dropped.
    """
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (3,):
        raise ValueError(f"points: expected shape (..., 3), got {p.shape}")
    fwd = (p - walk.origin) @ walk.forward
    return np.stack([fwd, p[..., 1]], axis=-1)


def from_sagittal(walk: WalkLine, points, *, lateral=0.0) -> np.ndarray:
    """Sagittal ``(..., 2)`` (forward, height) to world points ``(..., 3)``.

    Parameters
    ----------
    walk : WalkLine
    points : (..., 2) array_like
    lateral : float or (...) array_like
        Offset to the walker's left (m), e.g. ``± body.hip_joint_offset``.
    """
    s = np.asarray(points, dtype=float)
    if s.shape[-1:] != (2,):
        raise ValueError(f"points: expected shape (..., 2), got {s.shape}")
    lat = np.asarray(lateral, dtype=float)[..., None]
    return (walk.origin + s[..., 0:1] * walk.forward + s[..., 1:2] * WORLD_UP
            + lat * walk.left)


class LegIK(NamedTuple):
    """Result of :func:`leg_ik`.

    Attributes
    ----------
    hip : (...) ndarray
        Thigh angle from vertical, forward positive (degrees or radians).
    knee : (...) ndarray
        Knee flexion, ``0 ≤ knee ≤ 180°``.
    reachable : (...) ndarray of bool
        False where the ankle target is farther than the leg's reach (the
        leg is then fully extended, pointing at the target) or closer than
        ``|thigh − shank|`` (knee fully folded).
    """

    hip: np.ndarray
    knee: np.ndarray
    reachable: np.ndarray


def leg_ik(body: BodyModel, hip_point, ankle_point, *, walk: WalkLine | None = None,
           degrees: bool = True, tol: float = 1e-9) -> LegIK:
    """Two-link inverse kinematics of a leg in the sagittal plane.

    Parameters
    ----------
    body : BodyModel
    hip_point, ankle_point : (..., 2) or (..., 3) array_like
        Hip joint and ankle target, either sagittal (forward, height) or world
        points (then ``walk`` is required and the lateral part is ignored).
        They broadcast against each other.
    walk : WalkLine, optional
        Needed for world points.
    degrees : bool
        Return degrees (default) or radians.
    tol : float
        Reach tolerance (m) below which a target just past full extension
        still counts as reachable (round-off).

    Returns
    -------
    LegIK
        ``(hip, knee, reachable)``.  The knee always bends forward (knee
        flexion ≥ 0 bends the shank backwards, docs/body-model.md), which
        is the anatomical one of the two solutions.  An out-of-reach target
        gives the fully extended leg (``knee = 0``) pointing at it.
    """
    _check_body(body)
    hp = np.asarray(hip_point, dtype=float)
    ap = np.asarray(ankle_point, dtype=float)
    if hp.shape[-1:] != ap.shape[-1:] or hp.shape[-1] not in (2, 3):
        raise ValueError("hip_point, ankle_point: expected matching (..., 2) sagittal or "
                         f"(..., 3) world points, got {hp.shape} and {ap.shape}")
    if hp.shape[-1] == 3:
        if walk is None:
            raise ValueError("walk: required for world (..., 3) points")
        hp, ap = to_sagittal(walk, hp), to_sagittal(walk, ap)
    v = ap - hp
    l1, l2 = body.thigh_length, body.shank_length
    dist = np.hypot(v[..., 0], v[..., 1])
    # direction of hip→ankle, as an angle from vertical-down, forward positive
    alpha = np.arctan2(v[..., 0], -v[..., 1])
    cos_k = (dist * dist - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    reachable = (dist <= l1 + l2 + tol) & (dist >= abs(l1 - l2) - tol)
    knee = np.arccos(np.clip(cos_k, -1.0, 1.0))
    hip = alpha + np.arctan2(l2 * np.sin(knee), l1 + l2 * np.cos(knee))
    if degrees:
        hip, knee = np.degrees(hip), np.degrees(knee)
    return LegIK(hip=hip, knee=knee, reachable=reachable)
