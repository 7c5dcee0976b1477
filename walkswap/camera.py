"""Pinhole camera, ground plane and walking line.

Conventions (DESIGN.md §8, §10): world metres, right-handed, y up, ground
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

__all__ = ["Camera", "WalkLine", "CameraSetup", "load_camera_file",
           "save_camera_file", "WORLD_UP"]

WORLD_UP = np.array([0.0, 1.0, 0.0])


def _vec(value, n, name):
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected {n} finite numbers, got {value!r}")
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
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        if not (math.isfinite(float(self.focal_px)) and float(self.focal_px) > 0):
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

    @property
    def forward(self) -> np.ndarray:
        """Unit walking direction (3,)."""
        return self.direction

    @property
    def left(self) -> np.ndarray:
        """Unit vector to the walker's left (3,): ``up × forward``."""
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
    except (TypeError, ValueError) as exc:
        raise InputError(f"camera: {exc}", path=path) from None
    walk = None
    if data.get("walk") is not None:
        w = data["walk"]
        if not isinstance(w, dict) or set(w) != {"origin", "direction"}:
            raise InputError("walk: expected 'origin' and 'direction'", path=path)
        try:
            walk = WalkLine(w["origin"], w["direction"])
        except (TypeError, ValueError) as exc:
            raise InputError(f"walk: {exc}", path=path) from None
    height = None
    if data.get("subject") is not None:
        s = data["subject"]
        if not isinstance(s, dict) or "height_m" not in s:
            raise InputError("subject: expected 'height_m'", path=path)
        try:
            height = float(s["height_m"])
        except (TypeError, ValueError):
            raise InputError(f"subject.height_m: expected a number, got {s['height_m']!r}",
                             path=path) from None
        if not (0.3 < height < 3.0):
            raise InputError(f"subject.height_m: {height} m is not a plausible height",
                             path=path)
    fps = data.get("fps", 25.0)
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise InputError(f"fps: expected a number, got {fps!r}", path=path) from None
    if not fps > 0:
        raise InputError(f"fps: must be positive, got {fps}", path=path)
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
