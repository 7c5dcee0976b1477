"""Pinhole camera, ground plane and walking line.

Conventions (docs/design.md §8, §10): world metres, right-handed, y up, ground
plane y = 0.  Inside the code the camera follows OpenCV: camera x right,
y down, z forward; ``X_cam = R @ (X_world - C)``.  Conversion to OpenGL
happens only inside the renderer.

The camera file (``samples/camera.yaml``)::

    camera:
      width: 1280
      height: 720
      focal_px: 1100.0
      principal: [640.0, 360.0]
      position: [0.0, 1.4, 6.0]
      look_at: [0.0, 0.9, 0.0]
    walk:                 # optional
      origin: [-3.0, 0.0, 0.0]
      direction: [1.0, 0.0, 0.0]
    subject:              # optional
      height_m: 1.75
    fps: 25
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from walkswap.errors import InputError
from walkswap.validate import HEIGHT_RANGE_M, check_height_m

__all__ = ["Camera", "WalkLine", "CameraSetup", "load_camera_file",
           "save_camera_file", "WORLD_UP"]

WORLD_UP = np.array([0.0, 1.0, 0.0])


#: Coordinates beyond this many metres are not a camera set-up but a typo.
_MAX_COORD = 1.0e6


def _vec(value, n, name):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name}: expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(np.abs(arr) > _MAX_COORD):
        raise ValueError(f"{name}: expected {n} finite numbers of at most {_MAX_COORD:g}, "
                         f"got {value!r}")
    return arr


@dataclass(frozen=True, eq=False)
class Camera:
    """A fixed pinhole camera with square pixels and no lens distortion.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    focal_px : float
        Focal length in pixels (fx = fy).
    principal : (2,) array_like
        Principal point (cx, cy) in pixels.
    position : (3,) array_like
        Camera centre in world metres.
    look_at : (3,) array_like
        A world point on the optical axis; the image's up is world +y.
    """

    width: int
    height: int
    focal_px: float
    principal: np.ndarray
    position: np.ndarray
    look_at: np.ndarray

    def __post_init__(self):
        try:
            w, h, f = int(self.width), int(self.height), float(self.focal_px)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"width, height, focal_px: expected numbers, got "
                             f"{self.width!r}, {self.height!r}, {self.focal_px!r}") from None
        if not (0 < w <= 1_000_000 and 0 < h <= 1_000_000):
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not (math.isfinite(f) and 0 < f < 1e9):
            raise ValueError(f"focal_px must be positive, got {self.focal_px!r}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "focal_px", float(self.focal_px))
        object.__setattr__(self, "principal", _vec(self.principal, 2, "principal"))
        object.__setattr__(self, "position", _vec(self.position, 3, "position"))
        object.__setattr__(self, "look_at", _vec(self.look_at, 3, "look_at"))
        fwd = self.look_at - self.position
        if np.linalg.norm(fwd) < 1e-9:
            raise ValueError("look_at must differ from position")
        if np.linalg.norm(np.cross(fwd, WORLD_UP)) < 1e-9 * np.linalg.norm(fwd):
            raise ValueError("camera looks straight up or down; the image up is undefined")

    # -- geometry -----------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix."""
        f = self.focal_px
        cx, cy = self.principal
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])

    @property
    def R(self) -> np.ndarray:
        """(3, 3) world-to-camera rotation (rows: camera x right, y down, z forward)."""
        fwd = self.look_at - self.position
        fwd = fwd / np.linalg.norm(fwd)
        right = np.cross(fwd, WORLD_UP)
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        return np.stack([right, down, fwd])

    @property
    def t(self) -> np.ndarray:
        """(3,) translation so that ``X_cam = R @ X + t``."""
        return -self.R @ self.position

    def to_camera(self, points) -> np.ndarray:
        """World points ``(..., 3)`` to camera coordinates ``(..., 3)``."""
        pts = np.asarray(points, dtype=float)
        return (pts - self.position) @ self.R.T

    def project(self, points) -> np.ndarray:
        """Project world points ``(..., 3)`` to pixels ``(..., 2)``.

        Points behind the camera give non-finite coordinates.
        """
        pc = self.to_camera(points)
        z = pc[..., 2:3]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = pc[..., :2] / np.where(z > 1e-9, z, np.nan)
        return uv * self.focal_px + self.principal

    def depth(self, points) -> np.ndarray:
        """Distance along the optical axis ``(...)`` of world points ``(..., 3)``."""
        return self.to_camera(points)[..., 2]

    def ray(self, pixels) -> np.ndarray:
        """Unit world directions ``(..., 3)`` of the rays through pixels ``(..., 2)``."""
        px = np.asarray(pixels, dtype=float)
        d = np.concatenate([(px - self.principal) / self.focal_px,
                            np.ones(px.shape[:-1] + (1,))], axis=-1)
        d = d @ self.R  # camera -> world (R is orthonormal)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def unproject_to_plane(self, pixels, height: float = 0.0) -> np.ndarray:
        """Intersect pixel rays with the horizontal plane ``y = height``.

        Returns world points ``(..., 3)``; NaN where the ray does not hit the
        plane in front of the camera.
        """
        d = self.ray(pixels)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (height - self.position[1]) / d[..., 1]
        s = np.where(s > 0, s, np.nan)
        return self.position + d * s[..., None]

    def scaled(self, factor: float) -> "Camera":
        """The same camera for an image resized by ``factor``."""
        return Camera(width=max(1, round(self.width * factor)),
                      height=max(1, round(self.height * factor)),
                      focal_px=self.focal_px * factor,
                      principal=(self.principal + 0.5) * factor - 0.5,
                      position=self.position, look_at=self.look_at)

    def to_dict(self) -> dict:
        return {"width": self.width, "height": self.height,
                "focal_px": self.focal_px,
                "principal": [float(v) for v in self.principal],
                "position": [float(v) for v in self.position],
                "look_at": [float(v) for v in self.look_at]}

    @classmethod
    def from_dict(cls, d: dict) -> "Camera":
        return cls(width=d["width"], height=d["height"], focal_px=d["focal_px"],
                   principal=d["principal"], position=d["position"],
                   look_at=d["look_at"])


@dataclass(frozen=True, eq=False)
class WalkLine:
    """A straight walking line on the ground plane.

    Parameters
    ----------
    origin : (3,) array_like
        Ground point (y = 0) where the body position q0 is 0.
    direction : (3,) array_like
        Horizontal direction of the walk; normalised here.
    """

    origin: np.ndarray
    direction: np.ndarray

    def __post_init__(self):
        o = _vec(self.origin, 3, "walk.origin").copy()
        d = _vec(self.direction, 3, "walk.direction").copy()
        d[1] = 0.0
        n = np.linalg.norm(d)
        if n < 1e-9:
            raise ValueError("walk.direction must have a horizontal component")
        o[1] = 0.0
        object.__setattr__(self, "origin", o)
        object.__setattr__(self, "direction", d / n)
        left = np.cross(WORLD_UP, d / n)
        left.setflags(write=False)
        object.__setattr__(self, "_left", left)

    @property
    def forward(self) -> np.ndarray:
        """Unit walking direction (3,)."""
        return self.direction

    @property
    def left(self) -> np.ndarray:
        """Unit vector to the walker's left (3,): ``up × forward``."""
        try:
            return self._left
        except AttributeError:  # unpickled from an older walkswap
            return np.cross(WORLD_UP, self.direction)

    def point_at(self, position) -> np.ndarray:
        """Ground points ``(..., 3)`` at distances ``position (...)`` along the line."""
        q = np.asarray(position, dtype=float)[..., None]
        return self.origin + q * self.direction

    def to_dict(self) -> dict:
        return {"origin": [float(v) for v in self.origin],
                "direction": [float(v) for v in self.direction]}


@dataclass(frozen=True, eq=False)
class CameraSetup:
    """Everything a camera file holds: camera, optional walk line, height, fps."""

    camera: Camera
    walk: WalkLine | None = None
    height_m: float | None = None
    fps: float = 25.0
    estimated: bool = False
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"camera": self.camera.to_dict()}
        if self.walk is not None:
            d["walk"] = self.walk.to_dict()
        if self.height_m is not None:
            d["subject"] = {"height_m": float(self.height_m)}
        d["fps"] = float(self.fps)
        return d


_CAMERA_KEYS = {"width", "height", "focal_px", "principal", "position", "look_at"}
_TOP_KEYS = {"camera", "walk", "subject", "fps"}


def parse_camera_dict(data, path="<camera>") -> CameraSetup:
    """Validate a camera-file mapping and build a :class:`CameraSetup`."""
    if not isinstance(data, dict):
        raise InputError("expected a mapping with a 'camera' section", path=path)
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise InputError(f"unknown key(s) {sorted(unknown)}; expected {sorted(_TOP_KEYS)}",
                         path=path)
    cam = data.get("camera")
    if not isinstance(cam, dict):
        raise InputError("missing 'camera' section", path=path)
    missing = _CAMERA_KEYS - set(cam)
    if missing:
        raise InputError(f"camera: missing field(s) {sorted(missing)}", path=path)
    extra = set(cam) - _CAMERA_KEYS
    if extra:
        raise InputError(f"camera: unknown field(s) {sorted(extra)}", path=path)
    try:
        camera = Camera.from_dict(cam)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"camera: {exc}", path=path) from None
    walk = None
    if data.get("walk") is not None:
        w = data["walk"]
        if not isinstance(w, dict) or set(w) != {"origin", "direction"}:
            raise InputError("walk: expected 'origin' and 'direction'", path=path)
        try:
            walk = WalkLine(w["origin"], w["direction"])
        except (TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"walk: {exc}", path=path) from None
    height = None
    if data.get("subject") is not None:
        s = data["subject"]
        if not isinstance(s, dict) or "height_m" not in s:
            raise InputError("subject: expected 'height_m'", path=path)
        try:
            height = float(s["height_m"])
        except (TypeError, ValueError, OverflowError):
            raise InputError(f"subject.height_m: expected a number, got {s['height_m']!r}",
                             path=path) from None
        check_height_m(height, key="subject.height_m", path=path)
    fps = data.get("fps", 25.0)
    try:
        fps = float(fps)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"fps: expected a number, got {fps!r}", path=path) from None
    if not (math.isfinite(fps) and 0 < fps < 10000):
        raise InputError(f"fps: must be a positive frame rate, got {fps}", path=path)
    return CameraSetup(camera=camera, walk=walk, height_m=height, fps=fps)


def load_camera_file(path) -> CameraSetup:
    """Read a camera YAML file (format in the module docstring)."""
    import yaml

    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError:
        raise InputError("camera file not found", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read camera file: {exc.strerror}", path=path) from None
    except yaml.YAMLError as exc:
        raise InputError(f"invalid YAML: {exc}", path=path) from None
    return parse_camera_dict(data, path=path)


def save_camera_file(setup: CameraSetup, path) -> None:
    """Write a camera YAML file atomically."""
    import yaml
    from walkswap.io.atomic import atomic_write_text

    atomic_write_text(path, yaml.safe_dump(setup.to_dict(), sort_keys=False))


# -- estimation from the matte ---------------------------------------------------

#: Horizontal field of view assumed when no focal length is known (degrees).
DEFAULT_HFOV_DEG = 50.0
#: Camera height assumed for a side-on walk with no camera file (metres).
DEFAULT_CAMERA_HEIGHT_M = 1.5
#: Subject height assumed when neither the file nor the user gives one (metres).
DEFAULT_SUBJECT_HEIGHT_M = 1.70


def matte_extremes(mattes, *, min_area: int = 50, band: float = 0.04):
    """Foot (lowest) and head (highest) image points of each matte.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    min_area : int
        Frames with fewer matte pixels are invalid.
    band : float
        Fraction of the silhouette height averaged at the top and bottom.

    Returns
    -------
    foot_px, head_px : (N, 2) ndarray
        Pixel coordinates (u, v); NaN where invalid.
    valid : (N,) ndarray of bool
        The matte has a person that does not touch the top or bottom border.
    """
    m = np.asarray(mattes)
    n, h, w = m.shape
    foot = np.full((n, 2), np.nan)
    head = np.full((n, 2), np.nan)
    valid = np.zeros(n, dtype=bool)
    for i in range(n):
        rows = np.flatnonzero(m[i].any(axis=1))
        if rows.size == 0 or m[i].sum() < min_area:
            continue
        top, bottom = rows[0], rows[-1]
        k = max(1, int(round((bottom - top + 1) * band)))
        # The lowest rows give the ground contact; their mean column is the
        # contact point (a wide band would drift along a slanted sole).
        xs = np.flatnonzero(m[i, max(bottom - 1, 0):bottom + 1].any(axis=0))
        foot[i] = (xs.mean(), bottom + 0.5)
        ys, xs = np.nonzero(m[i, top:top + k])
        head[i] = (xs.mean(), top - 0.5)
        cols = np.flatnonzero(m[i].any(axis=0))
        valid[i] = top > 0 and bottom < h - 1 and cols[0] > 0 and cols[-1] < w - 1
    return foot, head, valid


def estimate_walk_line(camera: Camera, foot_px, valid) -> WalkLine:
    """Fit the walking line to the feet's ground points (least squares)."""
    pts = camera.unproject_to_plane(np.asarray(foot_px)[valid], 0.0)
    ok = np.all(np.isfinite(pts), axis=1)
    pts = pts[ok]
    if len(pts) < 3:
        raise InputError("cannot estimate the walking line: the person's feet are visible "
                         "on the ground in fewer than 3 frames")
    xz = pts[:, [0, 2]]
    mean = xz.mean(axis=0)
    _, _, vt = np.linalg.svd(xz - mean, full_matrices=False)
    d = vt[0]
    # Orient along the direction of travel.
    t = (xz - mean) @ d
    order = np.arange(len(t))
    if np.polyfit(order, t, 1)[0] < 0:
        d = -d
    t = (xz - mean) @ d
    origin2 = mean + d * t.min()
    return WalkLine(origin=[origin2[0], 0.0, origin2[1]], direction=[d[0], 0.0, d[1]])


def estimate_height(camera: Camera, foot_px, head_px, valid) -> float:
    """Subject height from the feet's ground points and the head-top rays.

    The head top is taken on the vertical through the foot's ground point;
    the median over frames is returned (metres).  Walking lowers the head a
    little against standing height; the bias (~1 %) is compensated.
    """
    foot_px = np.asarray(foot_px)[valid]
    head_px = np.asarray(head_px)[valid]
    g = camera.unproject_to_plane(foot_px, 0.0)
    d = camera.ray(head_px)
    c = camera.position
    heights = []
    for gi, di in zip(g, d):
        if not np.all(np.isfinite(gi)):
            continue
        # closest point between the ray c + s d and the vertical line gi + h up
        a = np.array([[di @ di, -di @ WORLD_UP], [di @ WORLD_UP, -1.0]])
        b = np.array([(gi - c) @ di, (gi - c) @ WORLD_UP])
        try:
            s, hgt = np.linalg.solve(a, b)
        except np.linalg.LinAlgError:
            continue
        if s > 0 and HEIGHT_RANGE_M[0] < hgt < HEIGHT_RANGE_M[1]:
            heights.append(hgt)
    if len(heights) < 3:
        raise InputError("cannot estimate the subject height from the matte; "
                         "give it with --height-m or in the camera file")
    return float(np.median(heights) * 1.01)


def estimate_camera(width: int, height: int, foot_px, head_px, valid, *,
                    focal_px: float | None = None,
                    subject_height_m: float = DEFAULT_SUBJECT_HEIGHT_M) -> Camera:
    """A usable camera from a straight walk when no camera file is given.

    The focal length defaults to a 50° horizontal field of view.  The
    horizon comes from the vanishing point of the feet line and the head
    line (they meet where the walk recedes); for a walk parallel to the image
    plane the lines are parallel and a camera height of 1.5 m is assumed.
    The camera height then follows from the subject height.
    """
    f = float(focal_px) if focal_px else 0.5 * width / math.tan(math.radians(DEFAULT_HFOV_DEG) / 2)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    fp = np.asarray(foot_px)[valid]
    hp = np.asarray(head_px)[valid]
    if len(fp) < 3:
        raise InputError("cannot estimate a camera: the person is fully visible in fewer "
                         "than 3 frames; give a camera file")
    # Lines v = a u + b through the feet and the heads.
    af, bf = np.polyfit(fp[:, 0], fp[:, 1], 1)
    ah, bh = np.polyfit(hp[:, 0], hp[:, 1], 1)
    span = np.ptp(fp[:, 0])
    v_horizon = None
    if abs(af - ah) * max(span, 1.0) > 2.0:  # lines converge noticeably within the walk
        u_vp = (bh - bf) / (af - ah)
        v_horizon = af * u_vp + bf
    foot_v = float(np.median(fp[:, 1]))
    head_v = float(np.median(hp[:, 1]))
    if v_horizon is None or not (foot_v - 20 * height < v_horizon < foot_v):
        # h_c / H = (v_f - v_0) / (v_f - v_h) for a level camera, solved for v_0
        v_horizon = foot_v - DEFAULT_CAMERA_HEIGHT_M / subject_height_m * (foot_v - head_v)
    cam_h = subject_height_m * (foot_v - v_horizon) / max(foot_v - head_v, 1e-6)
    tilt = math.atan2(cy - v_horizon, f)  # positive: looking down
    # Distance to the walker from its image height.
    dist = f * subject_height_m / max(foot_v - head_v, 1e-6)
    position = np.array([0.0, cam_h, 0.0])
    look_at = position + np.array([0.0, -math.sin(tilt), -math.cos(tilt)]) * dist
    return Camera(width=width, height=height, focal_px=f, principal=[cx, cy],
                  position=position, look_at=look_at)


def complete_setup(setup: CameraSetup | None, mattes, *, width: int, height: int,
                   height_m: float | None = None, focal_px: float | None = None,
                   fps: float | None = None):
    """Fill in what the camera file does not give, from the matte.

    Returns
    -------
    setup : CameraSetup
        With camera, walking line and subject height; ``estimated`` is True
        when the camera itself was estimated.
    notes : list of str
        One line for each estimated quantity, for the user and the tracks.
    """
    notes = []
    foot, head, valid = matte_extremes(mattes)
    if setup is None:
        h_m = height_m or DEFAULT_SUBJECT_HEIGHT_M
        camera = estimate_camera(width, height, foot, head, valid, focal_px=focal_px,
                                 subject_height_m=h_m)
        notes.append(f"camera estimated from the sequence (focal {camera.focal_px:.0f} px"
                     f"{' given' if focal_px else ' assumed'}, height "
                     f"{camera.position[1]:.2f} m); give --camera for metric accuracy")
        if height_m is None:
            notes.append(f"subject height assumed {h_m:.2f} m")
        setup = CameraSetup(camera=camera, walk=None, height_m=h_m,
                            fps=fps or 25.0, estimated=True)
    else:
        if (setup.camera.width, setup.camera.height) != (width, height):
            raise InputError(f"camera is {setup.camera.width}x{setup.camera.height} but the "
                             f"frames are {width}x{height}")
        if fps is not None:
            setup = CameraSetup(setup.camera, setup.walk, setup.height_m, fps,
                                setup.estimated, setup.extra)
    if height_m is not None:
        setup = CameraSetup(setup.camera, setup.walk, float(height_m), setup.fps,
                            setup.estimated, setup.extra)
    if setup.walk is None:
        walk = estimate_walk_line(setup.camera, foot, valid)
        notes.append("walking line estimated from the feet")
        setup = CameraSetup(setup.camera, walk, setup.height_m, setup.fps,
                            setup.estimated, setup.extra)
    if setup.height_m is None:
        h = estimate_height(setup.camera, foot, head, valid)
        notes.append(f"subject height estimated {h:.2f} m")
        setup = CameraSetup(setup.camera, setup.walk, h, setup.fps,
                            setup.estimated, setup.extra)
    return setup, notes
