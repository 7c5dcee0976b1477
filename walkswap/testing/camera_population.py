"""Random phone-style cameras watching a walker: mattes with ground truth.

:func:`random_walker_shot` draws a camera (portrait or landscape, height,
pitch, lens), a walker (height, trunk lean, gait) and a straight walk at an
angle to the image plane, and rasterises the walker's silhouette into mattes
with the imperfections of a real matte: a ragged outline, hair, and in some
frames a contact shadow or floor reflection joined below the feet.

The walker is a skeleton driven by the analytic gait curves of
:mod:`walkswap.testing.motion` (independent of :mod:`walkswap.body`), drawn
as capsules, a disc head and flat feet with OpenCV; it is *not* the
matcher's body model.  It is cheap (no OpenGL), so a population of cameras
can be tested in seconds: the camera estimate of :mod:`walkswap.camera` is
fed the mattes exactly as the pipeline feeds it.

Conventions: the camera has zero roll and its principal point at the image
centre (what the estimator assumes); ``pitch_deg`` is the elevation of the
optical axis, negative looking down; ``walk_angle_deg`` is the angle between
the walking direction and the image plane (0 = side-on).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from walkswap.camera import Camera, WalkLine, WORLD_UP
from walkswap.testing import motion as _motion

__all__ = ["WalkerShot", "random_walker_shot", "draw_skeleton_matte"]


@dataclass(frozen=True, eq=False)
class WalkerShot:
    """A drawn camera, walker and walk with its mattes.

    ``camera`` is the true camera, ``walk`` the true walking line,
    ``height_m`` the walker's standing height, ``mattes`` (N, H, W) bool.
    """

    camera: Camera
    walk: WalkLine
    height_m: float
    pitch_deg: float
    walk_angle_deg: float
    fps: float
    mattes: np.ndarray
    shadow_frames: np.ndarray

    @property
    def camera_height_m(self) -> float:
        return float(self.camera.position[1])

    @property
    def portrait(self) -> bool:
        return self.camera.height > self.camera.width


# (joint a, joint b, width as a fraction of H)
_LIMBS = (("hip_l", "knee_l", 0.085), ("hip_r", "knee_r", 0.085),
          ("knee_l", "ankle_l", 0.060), ("knee_r", "ankle_r", 0.060),
          ("shoulder_l", "elbow_l", 0.055), ("shoulder_r", "elbow_r", 0.055),
          ("elbow_l", "wrist_l", 0.045), ("elbow_r", "wrist_r", 0.045),
          ("pelvis", "neck", 0.165), ("neck", "head", 0.065))
_HEAD_RADIUS = 0.065  # the head top is at H when standing straight
_UPPER = ("neck", "head", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
          "wrist_l", "wrist_r")


def _lean(joints, walk, lean_deg):
    """Tilt the upper body forward about the pelvis by ``lean_deg``."""
    a = math.radians(lean_deg)
    f, u = walk.forward, WORLD_UP
    out = dict(joints)
    for name in _UPPER:
        d = joints[name] - joints["pelvis"]
        du, df = d @ u, d @ f
        rest = d - np.outer(du, u) - np.outer(df, f)
        out[name] = (joints["pelvis"] + rest + np.outer(du * math.cos(a) - df * math.sin(a), u)
                     + np.outer(du * math.sin(a) + df * math.cos(a), f))
    return out


def draw_skeleton_matte(camera: Camera, joints, walk: WalkLine, height_m: float, i: int):
    """The silhouette of frame ``i`` of ``joints`` (dict of (N, 3)) as a bool image."""
    import cv2

    H = height_m
    img = np.zeros((camera.height, camera.width), np.uint8)
    shift = 4
    s = float(1 << shift)

    def px(p):
        return np.round(camera.project(p) * s).astype(np.int64)

    def radius(p, w):
        return max(1, int(round(camera.focal_px * w * H / 2 / camera.depth(p) * s)))

    for a, b, w in _LIMBS:
        pa, pb = joints[a][i], joints[b][i]
        r = radius(0.5 * (pa + pb), w)
        cv2.line(img, tuple(px(pa)), tuple(px(pb)), 1, thickness=max(1, int(2 * r / s)),
                 lineType=cv2.LINE_8, shift=shift)
    head = joints["head"][i]
    cv2.circle(img, tuple(px(head)), radius(head, 2 * _HEAD_RADIUS), 1, -1, shift=shift)
    for side in ("l", "r"):
        cv2.circle(img, tuple(px(joints[f"wrist_{side}"][i])),
                   radius(joints[f"wrist_{side}"][i], 0.045), 1, -1, shift=shift)
        ankle, toe = joints[f"ankle_{side}"][i], joints[f"toe_{side}"][i]
        f, u = walk.forward, WORLD_UP
        ah = _motion.SEGMENTS["ankle_height"] * H
        poly = np.array([ankle - ah * u - 0.035 * H * f, toe, toe + 0.03 * H * u,
                         ankle + 0.02 * H * u - 0.035 * H * f])
        cv2.fillConvexPoly(img, px(poly).reshape(-1, 1, 2).astype(np.int32), 1, shift=shift)
    return img.astype(bool)


def _in_view(camera, pts, margin=2):
    uv = camera.project(pts)
    return bool(np.all(np.isfinite(uv)) and np.all(uv[..., 0] > margin)
                and np.all(uv[..., 0] < camera.width - 1 - margin)
                and np.all(uv[..., 1] > margin)
                and np.all(uv[..., 1] < camera.height - 1 - margin))


def random_walker_shot(rng, *, long_side: int = 640, n_frames: int = 75,
                       camera_height=(0.8, 2.2), pitch_deg=(-25.0, 10.0),
                       walk_angle_deg=(0.0, 60.0), walker_height=(1.5, 1.95),
                       hfov_long_deg=(50.0, 72.0), shadow_share: float = 0.15,
                       portrait: bool | None = None) -> WalkerShot:
    """Draw one camera, walker and walk; render its mattes.

    Parameters
    ----------
    rng : numpy.random.Generator
    long_side : int
        Image size along the long side (the short side is 9/16 of it).
    n_frames : int
        Frames of the shot; the walker is fully in view in at least 60 % of
        them (the draw is repeated until so).
    camera_height, pitch_deg, walk_angle_deg, walker_height, hfov_long_deg : (lo, hi)
        Uniform ranges: camera height (m), elevation of the optical axis
        (degrees, negative looking down), angle of the walk to the image
        plane (degrees), standing height (m), field of view along the long
        image side (degrees).
    shadow_share : float
        Share of frames with a contact shadow or reflection joined below the
        feet (2-8 % of the walker's image height).
    portrait : bool, optional
        Force the orientation; drawn 50/50 when None.
    """
    short = int(round(long_side * 9 / 16))
    for _attempt in range(500):
        por = bool(rng.random() < 0.5) if portrait is None else bool(portrait)
        w, h = (short, long_side) if por else (long_side, short)
        hfov = math.radians(rng.uniform(*hfov_long_deg))
        f = 0.5 * long_side / math.tan(hfov / 2)
        cam_h = rng.uniform(*camera_height)
        pitch = rng.uniform(*pitch_deg)
        H = rng.uniform(*walker_height)
        angle = rng.uniform(*walk_angle_deg)
        fps = float(rng.choice([25.0, 30.0]))
        # the walker's image height: a quarter to two thirds of the frame
        frac = rng.uniform(0.25, 0.65)
        dist = f * H / (frac * h)
        elev = math.radians(pitch)
        position = np.array([0.0, cam_h, 0.0])
        look_at = position + np.array([0.0, math.sin(elev), -math.cos(elev)])
        cam = Camera(width=w, height=h, focal_px=f, principal=((w - 1) / 2, (h - 1) / 2),
                     position=position, look_at=look_at)
        # the walk passes through a ground point at that distance, off-centre
        lateral = rng.uniform(-0.15, 0.15) * dist * w / f
        centre = np.array([lateral, 0.0, -dist])
        a = math.radians(angle) * rng.choice([-1.0, 1.0])
        heading = rng.choice([-1.0, 1.0])
        direction = heading * np.array([math.cos(a), 0.0, math.sin(a)])
        cadence = rng.uniform(95.0, 120.0)
        params = _motion.walking_curves(n_frames, fps=fps, cadence_spm=cadence, height_m=H,
                                        phase=rng.random(), rng=rng)
        q = params[:, 0]
        origin = centre - direction * 0.5 * (q[0] + q[-1])
        walk = WalkLine(origin, direction)
        joints = _motion.forward_kinematics(params, height_m=H, walk=walk)
        joints = _lean(joints, walk, rng.uniform(0.0, 5.0))
        top = joints["head"] + _HEAD_RADIUS * H * WORLD_UP
        inside = np.array([_in_view(cam, np.stack([top[i], joints["toe_l"][i],
                                                   joints["toe_r"][i],
                                                   joints["ankle_l"][i] - 0.04 * H * walk.forward,
                                                   joints["ankle_r"][i] - 0.04 * H * walk.forward,
                                                   joints["wrist_l"][i], joints["wrist_r"][i]]),
                                    margin=6) for i in range(n_frames)])
        if inside.mean() < 0.6 or np.any(cam.depth(joints["pelvis"]) < 1.0):
            continue
        break
    else:  # pragma: no cover - the ranges above always admit a shot
        raise RuntimeError("no feasible shot drawn")
    import cv2

    mattes = np.zeros((n_frames, h, w), dtype=bool)
    shadows = rng.random(n_frames) < shadow_share
    for i in range(n_frames):
        m = draw_skeleton_matte(cam, joints, walk, H, i).astype(np.uint8)
        # a ragged outline: 1 px grown or shrunk, plus a few hair/cloth bumps
        op = rng.integers(3)
        k = np.ones((3, 3), np.uint8)
        if op == 1:
            m = cv2.dilate(m, k)
        elif op == 2:
            m = cv2.erode(m, k)
        ys, xs = np.nonzero(m)
        if ys.size == 0:
            mattes[i] = m.astype(bool)
            continue
        tall = ys.max() - ys.min() + 1
        for _ in range(int(rng.integers(0, 3))):
            j = int(rng.integers(ys.size))
            cv2.circle(m, (int(xs[j]), int(ys[j])), int(rng.integers(1, 3)), 1, -1)
        if shadows[i]:
            # a flat blob under the lowest point: a contact shadow or reflection
            y0 = ys.max()
            low = xs[ys >= y0 - 2]
            cx_ = int(np.round(low.mean()))
            depth = max(2, int(round(rng.uniform(0.02, 0.08) * tall)))
            half = max(3, int(round(rng.uniform(0.05, 0.15) * tall)))
            cv2.ellipse(m, (cx_, int(y0)), (half, depth), 0, 0, 360, 1, -1)
        mattes[i] = m.astype(bool)
    return WalkerShot(camera=cam, walk=walk, height_m=float(H), pitch_deg=float(pitch),
                      walk_angle_deg=float(angle), fps=fps, mattes=mattes,
                      shadow_frames=np.flatnonzero(shadows))
