"""Nuke ``.chan`` cameras in and out.

A ``.chan`` file (Nuke's Camera node: *Import chan file* / *Export chan
file*; 3DEqualizer, PFTrack and SynthEyes write it too) is plain text, one
line per frame::

    # frame  tx   ty   tz    rx     ry    rz   vfov
    1001     0.0  1.4  6.0  -4.76   0.0   0.0  36.2

- translate in scene units, taken as metres;
- rotate in degrees, Nuke's default rotation order **ZXY**: the camera is
  rolled about its Z axis first, then tilted about X, then panned about Y,
  so its camera-to-world rotation is ``Ry(ry) @ Rx(rx) @ Rz(rz)`` (column
  vectors);
- the vertical field of view in degrees.

Axes: Nuke's world is right-handed with Y up, as walkswap's, so positions
carry over unchanged; Nuke's camera looks down its −Z with +Y up and +X to
the right, while walkswap's camera follows OpenCV (x right, y down, z
forward): ``right = R[:, 0]``, ``down = −R[:, 1]``, ``forward = −R[:, 2]``.

walkswap tracks fixed-camera shots with a camera whose image up is world
+Y and whose pixels are square (:class:`walkswap.camera.Camera`), so

- a camera that moves or zooms between frames is refused, naming the
  first frame where it changes;
- a camera with roll (its X axis leaves the horizontal; ``rz`` non-zero
  for a level camera) is refused with the roll angle;
- the principal point is the image centre (``.chan`` has no lens shift)
  and the focal length in pixels is ``height / 2 / tan(vfov / 2)``: the
  file has no image size, which comes from the plate;
- a plate with non-square pixels is refused (``.chan`` gives a vertical
  field of view only).

:func:`write_chan` writes the camera walkswap used, one line per plate
frame, so that the CG department renders through the same camera.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from walkswap.errors import InputError

__all__ = ["ChanCamera", "read_chan", "load_chan_setup", "nuke_rotation", "chan_values",
           "write_chan", "format_chan", "write_track_chan", "CameraExport",
           "plate_pixel_aspect"]

#: Rows that differ by less than this (scene units, degrees) are the same camera.
_STATIC_TOL = 1e-6
#: Roll below this many degrees is rounding, not roll.
_ROLL_TOL_DEG = 1e-6
_UP = np.array([0.0, 1.0, 0.0])


def _rot(axis: str, deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def nuke_rotation(rotate_deg) -> np.ndarray:
    """Camera-to-world rotation of Nuke's ``rotate`` (degrees, order ZXY)."""
    rx, ry, rz = (float(v) for v in rotate_deg)
    return _rot("y", ry) @ _rot("x", rx) @ _rot("z", rz)


@dataclass(frozen=True)
class ChanCamera:
    """A static camera read from a ``.chan`` file.

    Attributes
    ----------
    path : str
    frames : tuple of int
        The frame numbers of the file's lines.
    translate : (3,) tuple
        Camera centre (metres).
    rotate : (3,) tuple
        ``rx, ry, rz`` in degrees, rotation order ZXY.
    vfov_deg : float
        Vertical field of view in degrees.
    """

    path: str
    frames: tuple
    translate: tuple
    rotate: tuple
    vfov_deg: float

    def to_camera(self, width: int, height: int, *, pixel_aspect: float = 1.0):
        """The walkswap :class:`~walkswap.camera.Camera` for a plate of this size.

        Raises
        ------
        InputError
            Roll, non-square pixels, or a camera looking straight up or down.
        """
        from walkswap.camera import Camera

        where = f"frame {self.frames[0]}"
        if not math.isclose(float(pixel_aspect), 1.0, abs_tol=1e-6):
            raise InputError(f"{where}: the plate has non-square pixels (pixel aspect "
                             f"{float(pixel_aspect):g}); a .chan camera gives a vertical field "
                             f"of view only and walkswap's camera has square pixels: "
                             f"desqueeze the plate first", path=self.path)
        R = nuke_rotation(self.rotate)
        right, up, back = R[:, 0], R[:, 1], R[:, 2]
        forward = -back
        if np.linalg.norm(np.cross(forward, _UP)) < 1e-9:
            raise InputError(f"{where}: the camera looks straight up or down; walkswap needs "
                             f"the image up along world +Y", path=self.path)
        roll = math.degrees(math.asin(float(np.clip(right @ _UP, -1.0, 1.0))))
        if abs(roll) > _ROLL_TOL_DEG or up @ _UP <= 0:
            raise InputError(f"{where}: the camera has {roll:.4g} degrees of roll "
                             f"(rotate {', '.join(f'{v:g}' for v in self.rotate)}); walkswap's "
                             f"camera keeps the image up along world +Y: level the solve "
                             f"(rz = 0) before importing it", path=self.path)
        w, h = int(width), int(height)
        focal = (h / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)
        position = np.asarray(self.translate, float)
        return Camera(width=w, height=h, focal_px=focal,
                      principal=((w - 1) / 2.0, (h - 1) / 2.0),
                      position=position, look_at=position + forward)


def _numbers(line: str, path: str, lineno: int) -> list[float]:
    try:
        values = [float(tok) for tok in line.split()]
    except ValueError:
        raise InputError(f"line {lineno}: expected numbers (frame tx ty tz rx ry rz vfov), "
                         f"got {line.strip()[:60]!r}", path=path) from None
    if len(values) != 8:
        raise InputError(f"line {lineno}: expected 8 columns (frame tx ty tz rx ry rz vfov), "
                         f"got {len(values)}", path=path)
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"line {lineno}: non-finite number", path=path)
    return values


def read_chan(path) -> ChanCamera:
    """Read a ``.chan`` file; every line must give the same camera.

    Raises
    ------
    InputError
        Unreadable file, malformed line, a field of view outside (0, 180),
        or a camera that moves or zooms.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read()
    except FileNotFoundError:
        raise InputError("camera file not found", path=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read camera file: {getattr(exc, 'strerror', None) or exc}",
                         path=path) from None
    rows = []
    for lineno, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0]
        if line.strip():
            rows.append((lineno, _numbers(line, path, lineno)))
    if not rows:
        raise InputError("no camera lines (expected: frame tx ty tz rx ry rz vfov)", path=path)
    frames = []
    for lineno, v in rows:
        if v[0] != round(v[0]):
            raise InputError(f"line {lineno}: frame {v[0]:g} is not a whole number", path=path)
        frames.append(int(round(v[0])))
        if not 0.0 < v[7] < 180.0:
            raise InputError(f"line {lineno} (frame {frames[-1]}): vertical field of view "
                             f"{v[7]:g} degrees is outside (0, 180)", path=path)
    first = np.asarray(rows[0][1][1:])
    for (lineno, v), frame in zip(rows[1:], frames[1:]):
        diff = np.abs(np.asarray(v[1:]) - first)
        if diff.max() > _STATIC_TOL * max(1.0, np.abs(first).max()):
            what = [name for name, d in zip(("translate", "translate", "translate", "rotate",
                                             "rotate", "rotate", "field of view"), diff)
                    if d > _STATIC_TOL]
            raise InputError(f"line {lineno} (frame {frame}): the camera's "
                             f"{'/'.join(dict.fromkeys(what))} changes from frame {frames[0]}; "
                             f"walkswap tracks fixed-camera shots (give a static camera)",
                             path=path)
    v = rows[0][1]
    return ChanCamera(path=path, frames=tuple(frames), translate=tuple(v[1:4]),
                      rotate=tuple(v[4:7]), vfov_deg=float(v[7]))


def load_chan_setup(path, *, width=None, height=None, pixel_aspect: float = 1.0):
    """A :class:`~walkswap.camera.CameraSetup` from a ``.chan`` file.

    Parameters
    ----------
    path : str or os.PathLike
    width, height : int, optional
        The plate's size (a ``.chan`` file has none).  Without them the file
        is only checked (roll, static camera) and the camera is built for a
        1000-pixel-high square image: give the plate's size for a camera to
        track with.
    pixel_aspect : float
        The plate's pixel aspect ratio; anything but 1 is refused.
    """
    from walkswap.camera import CameraSetup

    chan = read_chan(path)
    if width is None or height is None:
        width = height = 1000
    camera = chan.to_camera(width, height, pixel_aspect=pixel_aspect)
    return CameraSetup(camera=camera, extra={"chan": os.fspath(path)})


def chan_values(camera) -> tuple[tuple, tuple, float]:
    """``(translate, rotate, vfov_deg)`` of a walkswap camera in Nuke's terms.

    The inverse of :meth:`ChanCamera.to_camera`: ``rz`` is 0 (walkswap's
    camera has no roll), ``rx`` the tilt (negative looking down), ``ry`` the
    pan.
    """
    forward = camera.R[2]
    back = -forward
    rx = math.degrees(math.asin(float(np.clip(-back[1], -1.0, 1.0))))
    ry = math.degrees(math.atan2(float(back[0]), float(back[2])))
    vfov = math.degrees(2.0 * math.atan((camera.height / 2.0) / camera.focal_px))
    return (tuple(float(v) for v in camera.position), (rx, ry, 0.0), vfov)


def format_chan(camera, frames) -> str:
    """The ``.chan`` text for ``camera`` held over ``frames``."""
    (tx, ty, tz), (rx, ry, rz), vfov = chan_values(camera)
    lines = [f"{int(f)}\t{tx:.10g}\t{ty:.10g}\t{tz:.10g}\t{rx:.10g}\t{ry:.10g}\t{rz:.10g}\t"
             f"{vfov:.10g}" for f in frames]
    return "\n".join(lines) + "\n"


def write_chan(path, camera, frames) -> list[str]:
    """Write ``camera`` as a ``.chan`` file, one line per plate frame.

    Returns
    -------
    list of str
        Notes for the user (a principal point off the image centre, which
        ``.chan`` cannot carry).
    """
    from walkswap.io.atomic import atomic_write_text

    notes = []
    centre = np.array([(camera.width - 1) / 2.0, (camera.height - 1) / 2.0])
    off = np.abs(np.asarray(camera.principal) - centre).max()
    if off > 0.5:
        notes.append(f"the principal point is {off:.1f} px off the image centre; .chan has no "
                     f"lens shift (set the Camera's win_translate in Nuke)")
    atomic_write_text(path, format_chan(camera, frames))
    return notes


def plate_pixel_aspect(path) -> float:
    """The pixel aspect ratio in an image file's header (1 where none is given)."""
    import OpenImageIO as oiio

    from walkswap.io.movie import MOVIE_EXTENSIONS

    path = os.fspath(path)
    if path.lower().endswith(tuple(MOVIE_EXTENSIONS)):
        return 1.0
    inp = oiio.ImageInput.open(path)
    if inp is None:
        oiio.geterror()  # unreadable here: the plate reader reports it
        return 1.0
    try:
        return float(inp.spec().get_float_attribute("PixelAspectRatio", 1.0))
    finally:
        inp.close()


@dataclass(frozen=True, eq=False)
class CameraExport:
    """What :func:`write_track_chan` wrote (the attributes ``walkswap export`` reports)."""

    frames: np.ndarray
    fps: float
    frame_step: int
    notes: tuple = ()

    @property
    def n_frames(self) -> int:
        return int(self.frames.size)


def write_track_chan(path, track, *, naming=None) -> CameraExport:
    """Write the camera a track was made with as ``.chan``, one line per tracked frame.

    ``naming`` is accepted for symmetry with the motion exporters and ignored.
    The camera is the one in the tracks file: given (a camera file or a
    ``.chan``) or estimated from the shot.
    """
    frames = np.asarray(track.frames, dtype=np.int64)
    step = int(np.gcd.reduce(np.diff(frames))) if frames.size > 1 else 1
    notes = write_chan(path, track.setup.camera, frames)
    if track.camera_estimated:
        notes = ["the camera was estimated from the shot (no camera file given)", *notes]
    return CameraExport(frames=frames, fps=float(track.setup.fps), frame_step=step,
                        notes=tuple(notes))
