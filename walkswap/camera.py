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

__all__ = ["Camera", "WalkLine", "CameraSetup", "CameraEstimate", "load_camera_yaml",
           "save_camera_file", "estimate_camera_from_walker", "WORLD_UP"]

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


def load_camera_yaml(path) -> CameraSetup:
    """Read a camera YAML file (format in the module docstring).

    :func:`walkswap.camera_files.load_camera_file` reads this and the other
    camera formats (Nuke ``.chan``, USD).
    """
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

#: Field of view along the image's *long* side assumed when no focal length
#: is given and the walk does not show it (degrees): a phone's main camera
#: filming video, a webcam, a camcorder at its wide end; the same lens in
#: portrait and in landscape.
DEFAULT_HFOV_DEG = 60.0
#: Standard deviation of the natural log of that assumed focal length (0.25
#: covers 48-73 degrees at one sigma).
FOCAL_PRIOR_LOG_STD = 0.25
#: Camera height the simple fallback estimate assumes for a side-on walk (metres).
DEFAULT_CAMERA_HEIGHT_M = 1.5
#: Subject height assumed when neither the file nor the user gives one (metres).
DEFAULT_SUBJECT_HEIGHT_M = 1.70
#: Relative spread of adult walkers' heights around that assumption.
SUBJECT_HEIGHT_REL_STD = 0.05
#: An estimate whose pitch or relative height is more uncertain than this (one
#: standard deviation) is flagged unreliable: errors of that size visibly
#: misplace the body in depth and height.
UNRELIABLE_PITCH_STD_DEG = 4.0
UNRELIABLE_HEIGHT_REL_STD = 0.10
#: Standing height over the head top's mean height while walking.
_WALK_HEAD_FACTOR = 1.01


#: Rows of the silhouette, as fractions of its height from the top, whose
#: median column is the upper body's axis point (the chest, below the
#: shoulders and above the swinging hands).
AXIS_BAND = (0.22, 0.40)


def matte_walker_points(mattes, *, min_area: int = 50, band: float = 0.04):
    """Foot, head and upper-body axis points of each matte.

    Parameters
    ----------
    mattes : (N, H, W) array_like of bool
    min_area : int
        Frames with fewer matte pixels are invalid.
    band : float
        Fraction of the silhouette height averaged at the head top.

    Returns
    -------
    foot_px, head_px : (N, 2) ndarray
        Pixel coordinates (u, v) of the lowest point (the mean column of the
        two lowest rows, at the lowest row's bottom edge) and of the head top
        (the mean column of the top ``band``, at the top row's top edge);
        NaN where invalid.
    axis_px : (N, 2) ndarray
        The median column of the matte over the rows :data:`AXIS_BAND` of
        the silhouette (the chest), at the middle of those rows: with the
        head point it gives the direction of the upper body, which does not
        jump between the feet.
    valid : (N,) ndarray of bool
        The matte has a person that does not touch the image border.
    """
    m = np.asarray(mattes)
    n, h, w = m.shape
    foot = np.full((n, 2), np.nan)
    head = np.full((n, 2), np.nan)
    axis = np.full((n, 2), np.nan)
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
        tall = bottom + 1 - top
        a0 = top + int(round(AXIS_BAND[0] * tall))
        a1 = max(a0 + 1, top + int(round(AXIS_BAND[1] * tall)))
        ys, xs = np.nonzero(m[i, a0:a1])
        if xs.size:
            axis[i] = (float(np.median(xs)), 0.5 * (a0 + a1 - 1))
        cols = np.flatnonzero(m[i].any(axis=0))
        valid[i] = top > 0 and bottom < h - 1 and cols[0] > 0 and cols[-1] < w - 1
    return foot, head, axis, valid


def matte_extremes(mattes, *, min_area: int = 50, band: float = 0.04):
    """Foot (lowest) and head (highest) image points of each matte.

    :func:`matte_walker_points` without the axis point.

    Returns
    -------
    foot_px, head_px : (N, 2) ndarray
        Pixel coordinates (u, v); NaN where invalid.
    valid : (N,) ndarray of bool
        The matte has a person that does not touch the top or bottom border.
    """
    foot, head, _, valid = matte_walker_points(mattes, min_area=min_area, band=band)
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


@dataclass(frozen=True, eq=False)
class CameraEstimate:
    """A camera estimated from the walker alone, with its uncertainty.

    The estimate is scale-free: the walker's images fix the camera height
    only *relative* to the walker's height (``height_ratio``).  Metres
    follow from whichever of the two is known (given by the user) or, when
    neither is, from the assumed walker height
    (:data:`DEFAULT_SUBJECT_HEIGHT_M`, ± :data:`SUBJECT_HEIGHT_REL_STD`),
    and their standard deviations include that assumption.

    Attributes
    ----------
    focal_px, focal_std_px : float
        Focal length in pixels and its standard deviation (0 when given).
    focal_source : str
        ``"given"`` (by the user), ``"estimated"`` (observed in the walk) or
        ``"assumed"`` (the walk does not show it: the default lens,
        :data:`DEFAULT_HFOV_DEG` along the long side, with its spread).
    pitch_deg, pitch_std_deg : float
        Elevation of the optical axis, degrees; negative looking down.  The
        floor's tilt against the camera.
    height_ratio, height_ratio_std : float
        Camera height over the walker's standing height.
    camera_height_m, camera_height_std_m : float
        Camera height above the floor, metres.
    subject_height_m, subject_height_std_m : float
        The walker's standing height (given, assumed, or from a given camera
        height), metres.
    subject_height_source : str
        ``"given"``, ``"assumed"`` or ``"from camera height"``.
    horizon_v : float
        Image row of the horizon (vanishing line of the floor), pixels.
    frames_used : int
        Frames with the walker fully in view that entered the fit.
    walker_px : float
        Median image height of the walker, pixels.
    residual_px : float
        Robust RMS distance between the measured head points and the fitted
        walk, pixels.
    method : str
        ``"walker fit"`` (the fit below) or ``"simple"`` (too few frames:
        the older two-line construction).
    reliable : bool
        False when the estimate should not be trusted (see ``reasons``).
    reasons : tuple of str
        Why not, or what was assumed, one line each.
    """

    focal_px: float
    focal_std_px: float
    focal_source: str
    pitch_deg: float
    pitch_std_deg: float
    height_ratio: float
    height_ratio_std: float
    camera_height_m: float
    camera_height_std_m: float
    subject_height_m: float
    subject_height_std_m: float
    subject_height_source: str
    horizon_v: float
    frames_used: int
    walker_px: float
    residual_px: float
    method: str
    reliable: bool
    reasons: tuple = ()

    def to_dict(self) -> dict:
        """Plain JSON-able mapping (numbers rounded for the tracks file)."""
        d = {}
        for k in self.__dataclass_fields__:
            v = getattr(self, k)
            if isinstance(v, float):
                v = round(v, 4) if math.isfinite(v) else None
            elif isinstance(v, tuple):
                v = list(v)
            d[k] = v
        return d

    def summary_line(self) -> str:
        """One line for the user and the tracks' warnings."""
        f = (f"focal {self.focal_px:.0f} px ({self.focal_source}"
             + (f", ± {self.focal_std_px:.0f}" if self.focal_std_px > 0 else "") + ")")
        return (f"camera estimated from the walker: {f}, height "
                f"{self.camera_height_m:.2f} ± {self.camera_height_std_m:.2f} m, pitch "
                f"{self.pitch_deg:+.1f} ± {self.pitch_std_deg:.1f} deg"
                f"{'' if self.reliable else ' (UNRELIABLE)'}; "
                f"give --camera for metric accuracy")


def default_focal_px(width: int, height: int) -> float:
    """The assumed focal length: :data:`DEFAULT_HFOV_DEG` along the long side."""
    return 0.5 * max(width, height) / math.tan(math.radians(DEFAULT_HFOV_DEG) / 2)


def _huber_line(x, y, iters=20):
    """Robust straight line ``y = a x + b`` (Huber IRLS); returns a, b."""
    w = np.ones_like(x)
    a = b = 0.0
    for _ in range(iters):
        A = np.stack([x, np.ones_like(x)], axis=1) * np.sqrt(w)[:, None]
        a, b = np.linalg.lstsq(A, y * np.sqrt(w), rcond=None)[0]
        r = y - (a * x + b)
        s = 1.4826 * np.median(np.abs(r - np.median(r))) + 1e-12
        k = 1.345 * s
        w = np.where(np.abs(r) <= k, 1.0, k / np.maximum(np.abs(r), 1e-300))
    return float(a), float(b)


class _WalkerModel:
    """The head and foot points of a straight walk seen by a level-rolled camera.

    Units: the walker's head top while walking is 1.  The camera is at
    ``(0, r, 0)`` tilted down by ``theta`` about its x axis, looking along
    -z (the conventions of :class:`Camera`).  The walker's ground point at
    normalised time ``tau`` is ``o + s(tau) d`` with a cubic ``s`` and a
    horizontal unit ``d`` at heading ``phi``; the head top is 1 above it and
    ``lam`` ahead along the travel (the upper body leans forward about
    the pelvis at height ``_PELVIS``).  The matte's head point is the top of
    the head's round outline, the image of the head's centre (``_HEAD_R``
    below the top) raised by the head's radius: a tilted camera sees the
    crown itself off the body's line, by up to a few pixels that vary
    across the picture and would bend the vertical vanishing point.  The
    foot point is ``e_i`` along ``d``
    from it (which foot is lowest in the picture: zero mean, spread
    ``_E_STD``).  The axis point (:func:`matte_walker_points`) lies on the
    image of the upper body's line, pelvis to head top; only its column
    counts.
    """

    _E_STD = 0.22
    _LAM_STD = 0.06
    _LOGR_STD = 1.5
    _PELVIS = 0.53
    _HEAD_R = 0.067  # half the head's height (a head is about 1/7.5 of the stature)
    _EBAR_STD = 0.15
    _CBAR_STD = 0.06
    NG = 12  # logf, theta, logr, x0, z0, phi, a1, a2, a3, lam, ebar, cbar

    def __init__(self, foot, head, axis, tau, cx, cy, sigma, sigma_axis, *, logf0, logf_std,
                 focal_fixed):
        self.foot, self.head, self.tau = foot, head, tau
        self.axis_ok = np.all(np.isfinite(axis), axis=1)
        self.axis = np.where(self.axis_ok[:, None], axis, 0.0)
        self.cx, self.cy, self.sigma, self.sigma_axis = cx, cy, sigma, sigma_axis
        self.logf0, self.logf_std, self.focal_fixed = logf0, logf_std, focal_fixed
        self.n = len(tau)

    def points(self, p):
        logf, th, logr, x0, z0, phi, a1, a2, a3, lam, ebar, cbar = p[:self.NG]
        e = p[self.NG:]
        t = self.tau
        s = a1 * t + a2 * t * t + a3 * t ** 3
        d = np.array([math.cos(phi), 0.0, math.sin(phi)])
        g = np.stack([x0 + s * d[0], np.zeros_like(s), z0 + s * d[2]], axis=1)
        travel = 1.0 if a1 >= 0 else -1.0
        # the head's centre, on the upper body's line (pelvis to head top)
        k = (1.0 - self._HEAD_R - self._PELVIS) / (1.0 - self._PELVIS)
        head = g + np.array([0.0, 1.0 - self._HEAD_R, 0.0]) + (k * lam * travel) * d
        side = np.array([-d[2], 0.0, d[0]])
        foot = g + (ebar + e)[:, None] * d + cbar * side
        self._pelvis = g + np.array([0.0, self._PELVIS, 0.0])
        return head, foot

    def project(self, p, pts, radius=0.0):
        """Image points of ``pts``; with ``radius``, the top of a ball's outline."""
        f, th, r = math.exp(p[0]), p[1], math.exp(p[2])
        x, y, z = pts[:, 0], pts[:, 1] - r, pts[:, 2]
        c, s = math.cos(th), math.sin(th)
        yc = -y * c + z * s
        zc = -y * s - z * c
        zc = np.where(zc > 1e-3, zc, 1e-3)
        return np.stack([self.cx + f * x / zc, self.cy + f * (yc - radius) / zc], axis=1)

    def residuals(self, p):
        head, foot = self.points(p)
        # the matte's head top is the top of the head's round outline: above
        # the centre's image, not the image of the point on the crown (which
        # a tilted camera sees off the body's line)
        uh = self.project(p, head, self._HEAD_R)
        rh = (uh - self.head) / self.sigma[0]
        rf = (self.project(p, foot) - self.foot) / self.sigma[1]
        hc = self.project(p, head)
        up = self.project(p, self._pelvis)
        dv = hc[:, 1] - up[:, 1]
        dv = np.where(np.abs(dv) > 1e-6, dv, 1e-6)
        ua = up[:, 0] + (hc[:, 0] - up[:, 0]) * (self.axis[:, 1] - up[:, 1]) / dv
        ra = np.where(self.axis_ok, (ua - self.axis[:, 0]) / self.sigma_axis, 0.0)
        re = p[self.NG:] / self._E_STD
        prior = [p[9] / self._LAM_STD, (p[2] - math.log(0.9)) / self._LOGR_STD,
                 p[10] / self._EBAR_STD, p[11] / self._CBAR_STD]
        if not self.focal_fixed:
            prior.append((p[0] - self.logf0) / self.logf_std)
        return np.concatenate([rh.ravel(), rf.ravel(), ra, re, prior])

    def loss(self, z):
        """Soft-L1 (scale 2 sigma) on the measurements, quadratic on the priors."""
        c = 4.0
        rho = np.empty((3, z.size))
        rho[0], rho[1], rho[2] = z, 1.0, 0.0
        zd = z[:self.n_data] / c
        t = np.sqrt(1.0 + zd)
        rho[0, :self.n_data] = c * 2.0 * (t - 1.0)
        rho[1, :self.n_data] = 1.0 / t
        rho[2, :self.n_data] = -0.5 / (c * t ** 3)
        return rho

    def sparsity(self):
        """Which parameters each residual depends on (globals, own frame's e)."""
        n, ng = self.n, self.NG
        s = np.zeros((6 * n + (4 if self.focal_fixed else 5), ng + n), dtype=bool)
        s[:5 * n, :ng] = True
        rows = np.arange(n)
        s[2 * n + 2 * rows, ng + rows] = True
        s[2 * n + 2 * rows + 1, ng + rows] = True
        s[5 * n + rows, ng + rows] = True
        s[6 * n, 9] = True
        s[6 * n + 1, 2] = True
        s[6 * n + 2, 10] = True
        s[6 * n + 3, 11] = True
        if not self.focal_fixed:
            s[6 * n + 4, 0] = True
        return s

    @property
    def n_data(self):
        return 6 * self.n

    def initial(self, f):
        """A start from the vertical vanishing point and a level-camera horizon."""
        fp, hp, t = self.foot, self.head, self.tau
        L = np.maximum(fp[:, 1] - hp[:, 1], 1.0)
        # head-foot lines meet at the vertical vanishing point (cx, cy + 1/w)
        ok = self.axis_ok & (self.axis[:, 1] - hp[:, 1] > 1.0)
        if ok.sum() >= 5:
            ap = self.axis[ok]
            w, _ = _huber_line(ap[:, 0] - self.cx,
                               (hp[ok, 0] - ap[:, 0]) / (ap[:, 1] - hp[ok, 1]))
        else:
            w, _ = _huber_line(fp[:, 0] - self.cx, (hp[:, 0] - fp[:, 0]) / L)
        th = float(np.clip(math.atan(w * f), -0.7, 0.7))
        v_hor = self.cy - f * math.tan(th)
        r = float(np.clip(np.median((fp[:, 1] - v_hor) / L), 0.2, 3.0))
        # the feet on the floor of that camera
        c, s = math.cos(th), math.sin(th)
        dx = (fp[:, 0] - self.cx) / f
        dy = (fp[:, 1] - self.cy) / f
        # camera (x right, y down, z fwd) to world: right=(1,0,0), down=(0,-c,s), fwd=(0,-s,-c)
        wy = -c * dy - s
        wz = s * dy - c
        ok = wy < -1e-6
        if ok.sum() < 3:
            raise ValueError("feet above the horizon")
        k = -r / wy[ok]
        gx, gz = dx[ok] * k, wz[ok] * k
        xz = np.stack([gx, gz], axis=1)
        mean = xz.mean(axis=0)
        _, _, vt = np.linalg.svd(xz - mean, full_matrices=False)
        d = vt[0]
        sc = (xz - mean) @ d
        a3, a2, a1, a0 = np.polynomial.polynomial.polyfit(t[ok], sc, 3)[::-1]
        o = mean + a0 * d
        p = np.zeros(self.NG + self.n)
        p[:self.NG] = [math.log(f), th, math.log(r), o[0], o[1], math.atan2(d[1], d[0]),
                       a1, a2, a3, 0.0, 0.0, 0.0]
        return p


def _fit_walker(fp, hp, ap, frames, width, height, *, focal_px):
    """Fit :class:`_WalkerModel`; returns (params, covariance of (logf, theta, logr), info)."""
    from scipy.optimize import least_squares

    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    L = float(np.median(fp[:, 1] - hp[:, 1]))
    sigma = 1.0 + 0.015 * L
    span = max(frames[-1] - frames[0], 1)
    tau = 2.0 * (frames - frames[0]) / span - 1.0
    f0 = float(focal_px) if focal_px else default_focal_px(width, height)
    model = _WalkerModel(fp, hp, ap, tau, cx, cy, np.full((2, 2), sigma), 1.0 + 0.008 * L,
                         logf0=math.log(f0),
                         logf_std=FOCAL_PRIOR_LOG_STD, focal_fixed=bool(focal_px))
    starts = [f0]
    best = None
    for fs in starts:
        try:
            p0 = model.initial(fs)
        except (ValueError, np.linalg.LinAlgError):
            continue
        lo = np.full(p0.shape, -np.inf)
        hi = np.full(p0.shape, np.inf)
        lo[1], hi[1] = -1.2, 1.2        # |tilt| < 69 deg
        lo[2], hi[2] = math.log(0.05), math.log(10.0)
        lo[0], hi[0] = math.log(0.1 * max(width, height)), math.log(10.0 * max(width, height))
        p0 = np.clip(p0, lo + 1e-9, hi - 1e-9)
        x_scale = np.ones_like(p0)
        if focal_px:
            lo[0], hi[0] = p0[0] - 1e-9, p0[0] + 1e-9
        try:
            res = least_squares(model.residuals, p0, bounds=(lo, hi), loss=model.loss,
                                x_scale=x_scale, max_nfev=100,
                                jac_sparsity=model.sparsity(), tr_solver="lsmr")
        except (ValueError, np.linalg.LinAlgError) as exc:
            continue
        # the noise of each kind of point from its residuals, and fit again
        n = model.n
        rr = res.fun
        scale = []
        for blk, sg in ((rr[:2 * n].reshape(-1, 2), model.sigma[0]),
                        (rr[2 * n:4 * n].reshape(-1, 2), model.sigma[1])):
            mad = 1.4826 * np.median(np.abs(blk - np.median(blk, axis=0)), axis=0)
            scale.append(np.maximum(mad * sg, 0.5))
        ra = rr[4 * n:5 * n][model.axis_ok]
        if ra.size > 3:
            model.sigma_axis = max(1.4826 * float(np.median(np.abs(ra - np.median(ra))))
                                   * model.sigma_axis, 0.5)
        model.sigma = np.array(scale)
        try:
            res = least_squares(model.residuals, res.x, bounds=(lo, hi), loss=model.loss,
                                x_scale=x_scale, max_nfev=100,
                                jac_sparsity=model.sparsity(), tr_solver="lsmr")
        except (ValueError, np.linalg.LinAlgError):
            continue
        if best is None or res.cost < best.cost:
            best = res
    if best is None:
        raise ValueError("the fit did not start")
    p = best.x
    J = best.jac.toarray() if hasattr(best.jac, "toarray") else np.asarray(best.jac)
    nd = model.n_data
    r = best.fun
    rh = r[:2 * model.n].reshape(-1, 2)
    # residual scale in units of sigma (robust), and the serial correlation of
    # the head residuals (gait, bob) that makes neighbouring frames one sample
    mad = 1.4826 * np.median(np.abs(rh - np.median(rh, axis=0)), axis=0)
    s2 = float(max(np.mean(mad ** 2), 1e-4))
    rho = []
    for k in range(2):
        a = rh[:, k] - rh[:, k].mean()
        den = float(a @ a)
        if den > 0 and len(a) > 3:
            rho.append(float(a[1:] @ a[:-1]) / den)
    rho = float(np.clip(np.mean(rho), 0.0, 0.95)) if rho else 0.0
    infl = (1 + rho) / (1 - rho)
    Jd, Jp = J[:nd], J[nd:]
    info = Jd.T @ Jd / (s2 * infl) + Jp.T @ Jp
    if focal_px:
        info[0, 0] += 1e12
    cov = np.linalg.pinv(info)[:3, :3]
    head, _ = model.points(p)
    g = head - np.array([0.0, 1.0 - model._HEAD_R, 0.0])
    dist = float(np.median(np.hypot(g[:, 0], g[:, 2])))
    return p, cov, {"sigma": sigma, "s2": s2, "infl": infl, "walker_px": L,
                    "residual_px": float(math.sqrt(np.mean((mad * model.sigma[0]) ** 2))),
                    "distance": dist, "f0": f0, "model": model}


def _estimate_camera_simple(width, height, fp, hp, *, f, subject_height_m):
    """The older construction: feet line and head line meet on the horizon."""
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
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
        v_horizon = foot_v - DEFAULT_CAMERA_HEIGHT_M / subject_height_m * (foot_v - head_v)
    ratio = (foot_v - v_horizon) / max(foot_v - head_v, 1e-6)
    tilt = math.atan2(cy - v_horizon, f)
    return ratio, tilt, v_horizon


def estimate_camera_from_walker(width: int, height: int, foot_px, head_px, valid, *,
                                focal_px: float | None = None,
                                subject_height_m: float | None = None,
                                camera_height_m: float | None = None,
                                axis_px=None):
    """Camera and its uncertainty from the head and foot points of a straight walk.

    The walker is a vertical segment of constant height moving along a
    straight line on a flat floor.  Its head-foot lines meet at the vertical
    vanishing point, the lines through its heads and through its feet meet
    on the horizon (Lv, Zhao & Nevatia 2006; Krahnstoever & Mendonça 2005);
    with zero roll and the principal point at the image centre, the two
    vanishing points fix the tilt and, where both are seen, the focal
    length (they are orthogonal: ``(v_vp - cy)(cy - v_horizon) = f²``).
    Rather than intersecting lines, one model of the whole walk (camera
    focal, tilt and height; the walk's line and a smooth cubic progress
    along it; a forward lean) is fitted to all head and foot points with a
    robust loss, so single frames with a shadow or reflection below the
    feet, or a missing head top, count little; the foot point's jumps
    between the feet are an along-the-walk nuisance per frame.  Where the
    walk does not show the focal length (a level camera, a side-on walk),
    the prior (:data:`DEFAULT_HFOV_DEG` along the long side, log-std
    :data:`FOCAL_PRIOR_LOG_STD`) decides it, and its spread goes into the
    reported uncertainty.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    foot_px, head_px : (N, 2) array_like
        Foot and head points per frame (:func:`matte_extremes`).
    valid : (N,) array_like of bool
        Frames to use, in time order.
    focal_px : float, optional
        A known focal length: it is kept, not estimated.
    subject_height_m : float, optional
        The walker's standing height, when known.
    camera_height_m : float, optional
        The camera's height above the floor, when known (and the walker's
        height is not): the walker's height follows from it.
    axis_px : (N, 2) array_like, optional
        Upper-body axis points (:func:`matte_walker_points`); they make the
        vertical vanishing point much sharper than the foot points, which
        jump between the feet.

    Returns
    -------
    camera : Camera
        At ``(0, height, 0)`` looking along -z, tilted; world axes
        camera-relative.
    estimate : CameraEstimate

    Raises
    ------
    InputError
        The walker is fully in view in fewer than 3 frames.
    """
    fp_all = np.asarray(foot_px, dtype=float)
    ap_all = (np.full(fp_all.shape, np.nan) if axis_px is None
              else np.asarray(axis_px, dtype=float))
    hp_all = np.asarray(head_px, dtype=float)
    valid = np.asarray(valid, dtype=bool) & np.all(np.isfinite(fp_all), axis=1) \
        & np.all(np.isfinite(hp_all), axis=1)
    idx = np.flatnonzero(valid)
    if len(idx) < 3:
        raise InputError("cannot estimate a camera: the person is fully visible in fewer "
                         "than 3 frames; give a camera file")
    if len(idx) > 120:  # enough for the fit, and bounded in time
        idx = idx[np.round(np.linspace(0, len(idx) - 1, 120)).astype(int)]
    fp, hp, ap = fp_all[idx], hp_all[idx], ap_all[idx]
    keep = fp[:, 1] - hp[:, 1] > 2.0
    idx, fp, hp, ap = idx[keep], fp[keep], hp[keep], ap[keep]
    if len(idx) < 3:
        raise InputError("cannot estimate a camera: the person is fully visible in fewer "
                         "than 3 frames; give a camera file")
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    reasons = []
    reliable = True
    walker_px = float(np.median(fp[:, 1] - hp[:, 1]))
    f_prior = float(focal_px) if focal_px else default_focal_px(width, height)
    method = "walker fit"
    fit = None
    if len(idx) >= 8:
        try:
            fit = _fit_walker(fp, hp, ap, idx.astype(float), width, height, focal_px=focal_px)
        except (ValueError, np.linalg.LinAlgError):
            fit = None
    if fit is not None:
        p, cov, info = fit
        f = math.exp(p[0])
        th = float(p[1])
        ratio_walk = math.exp(p[2])
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        logf_sd, th_sd, logr_sd = float(sd[0]), float(sd[1]), float(sd[2])
        residual_px = info["residual_px"]
        distance = info["distance"]
        implausible = not (0.1 < ratio_walk < 5.0 and abs(th) < 1.1
                           and 0.15 < f / max(width, height) < 8.0)
        if implausible:
            fit = None
    if fit is None:
        method = "simple"
        f = f_prior
        ratio_walk, th, v_h = _estimate_camera_simple(
            width, height, fp, hp, f=f,
            subject_height_m=subject_height_m or DEFAULT_SUBJECT_HEIGHT_M)
        logf_sd = 0.0 if focal_px else FOCAL_PRIOR_LOG_STD
        th_sd, logr_sd = math.radians(10.0), 0.3
        residual_px = float("nan")
        distance = f * 1.0 / max(walker_px, 1e-6)
        reliable = False
        reasons.append(f"too few usable frames ({len(idx)}) for the walker fit; "
                       "the simple two-line estimate is used")
    if focal_px:
        f = float(focal_px)  # exactly as given, not the fit's rounding of it
        source, f_sd = "given", 0.0
    elif logf_sd > 0.6 * FOCAL_PRIOR_LOG_STD:
        source, f_sd = "assumed", f * logf_sd
        reasons.append(f"the walk does not show the focal length (a level camera or a "
                       f"side-on walk): {f:.0f} px assumed ({DEFAULT_HFOV_DEG:.0f} deg along "
                       f"the long side); give --focal-px if known")
    else:
        source, f_sd = "estimated", f * logf_sd
    # metric scale: from the walker's height, or from the camera's
    ratio = ratio_walk / _WALK_HEAD_FACTOR  # camera height / standing height
    if subject_height_m:
        H, H_rel, H_src = float(subject_height_m), 0.0, "given"
        cam_h, cam_rel = ratio * H, logr_sd
    elif camera_height_m:
        cam_h, cam_rel = float(camera_height_m), 0.0
        H, H_rel, H_src = cam_h / ratio, logr_sd, "from camera height"
    else:
        H, H_rel, H_src = DEFAULT_SUBJECT_HEIGHT_M, SUBJECT_HEIGHT_REL_STD, "assumed"
        cam_h, cam_rel = ratio * H, math.hypot(logr_sd, SUBJECT_HEIGHT_REL_STD)
    if walker_px < 60:
        reliable = False
        reasons.append(f"the walker is small in the picture ({walker_px:.0f} px tall)")
    if len(idx) < 15:
        reliable = False
        reasons.append(f"the walker is fully in view in only {len(idx)} frames")
    if math.degrees(th_sd) > UNRELIABLE_PITCH_STD_DEG:
        reliable = False
        reasons.append(f"the camera tilt is uncertain (± {math.degrees(th_sd):.1f} deg)")
    if logr_sd > UNRELIABLE_HEIGHT_REL_STD:
        reliable = False
        reasons.append(f"the camera height relative to the walker is uncertain "
                       f"(± {100 * logr_sd:.0f} %)")
    if math.isfinite(residual_px) and residual_px > 0.05 * walker_px:
        reliable = False
        reasons.append("the head and foot points do not fit one straight walk on a flat "
                       f"floor (residual {residual_px:.1f} px): turns, stops, occlusions, "
                       "or a matte that is not the walker")
    estimate = CameraEstimate(
        focal_px=float(f), focal_std_px=float(f_sd), focal_source=source,
        pitch_deg=-math.degrees(th), pitch_std_deg=math.degrees(th_sd),
        height_ratio=float(ratio), height_ratio_std=float(ratio * logr_sd),
        camera_height_m=float(cam_h), camera_height_std_m=float(cam_h * cam_rel),
        subject_height_m=float(H), subject_height_std_m=float(H * H_rel),
        subject_height_source=H_src,
        horizon_v=float(cy - f * math.tan(th)), frames_used=int(len(idx)),
        walker_px=walker_px, residual_px=float(residual_px), method=method,
        reliable=bool(reliable), reasons=tuple(reasons))
    position = np.array([0.0, cam_h, 0.0])
    dist = max(distance * H / _WALK_HEAD_FACTOR, 0.1)
    look_at = position + np.array([0.0, -math.sin(th), -math.cos(th)]) * dist
    camera = Camera(width=width, height=height, focal_px=f, principal=[cx, cy],
                    position=position, look_at=look_at)
    return camera, estimate


def estimate_camera(width: int, height: int, foot_px, head_px, valid, *,
                    focal_px: float | None = None,
                    subject_height_m: float = DEFAULT_SUBJECT_HEIGHT_M) -> Camera:
    """A usable camera from a straight walk when no camera file is given.

    The camera of :func:`estimate_camera_from_walker` for a walker of
    ``subject_height_m``; use that function for the uncertainty.
    """
    camera, _ = estimate_camera_from_walker(width, height, foot_px, head_px, valid,
                                            focal_px=focal_px,
                                            subject_height_m=subject_height_m)
    return camera


def complete_setup(setup: CameraSetup | None, mattes, *, width: int, height: int,
                   height_m: float | None = None, focal_px: float | None = None,
                   fps: float | None = None, camera_height_m: float | None = None):
    """Fill in what the camera file does not give, from the matte.

    Parameters
    ----------
    setup : CameraSetup or None
        From the camera file; None estimates the camera from the walker.
    mattes : (N, H, W) array_like of bool
    width, height : int
        Frame size.
    height_m : float, optional
        The walker's height (wins over the file's).
    focal_px : float, optional
        A known focal length for the estimated camera.
    fps : float, optional
        Frame rate (wins over the file's).
    camera_height_m : float, optional
        A known camera height for the estimated camera; with no ``height_m``
        the walker's height is then estimated from it.

    Returns
    -------
    setup : CameraSetup
        With camera, walking line and subject height; ``estimated`` is True
        when the camera itself was estimated, and then
        ``extra["camera_estimate"]`` holds :meth:`CameraEstimate.to_dict`.
    notes : list of str
        One line for each estimated quantity, for the user and the tracks.
    """
    notes = []
    foot, head, axis, valid = matte_walker_points(mattes)
    if setup is None:
        camera, est = estimate_camera_from_walker(width, height, foot, head, valid,
                                                  focal_px=focal_px, subject_height_m=height_m,
                                                  camera_height_m=camera_height_m, axis_px=axis)
        notes.append(est.summary_line())
        if est.subject_height_source == "assumed":
            notes.append(f"subject height assumed {est.subject_height_m:.2f} m")
        elif est.subject_height_source == "from camera height":
            notes.append(f"subject height estimated {est.subject_height_m:.2f} ± "
                         f"{est.subject_height_std_m:.2f} m from the camera height "
                         f"{est.camera_height_m:.2f} m")
        prefix = "camera estimate unreliable: " if not est.reliable else "camera estimate: "
        notes.extend(prefix + r for r in est.reasons)
        setup = CameraSetup(camera=camera, walk=None, height_m=est.subject_height_m,
                            fps=fps or 25.0, estimated=True,
                            extra={"camera_estimate": est.to_dict()})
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
