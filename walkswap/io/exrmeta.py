"""The standard EXR header attributes walkswap writes into its render and passes.

Nuke, Houdini and Blender read a shot's camera and timing from these
(docs/compositing.md): ``framesPerSecond`` (rational), ``timeCode``
(SMPTE, from the input file or made from the frame number), ``chromaticities``,
``worldToCamera`` and ``worldToNDC`` (Imath ``M44f``), ``owner`` and
``software``, plus walkswap's own ``walkswap/frame``, ``walkswap/score`` and
``walkswap/stance`` per frame.

Matrix convention: OpenEXR (and Imath, RenderMan, Nuke) multiply a point as
a **row vector**, ``p' = [x, y, z, 1] @ M``, so the translation is the
bottom row.  The arrays returned here are in that layout, as stored in the
file: ``world_to_camera(cam).T`` is the usual column-vector matrix.
OpenEXR's camera space is left-handed: x right, y up, z forward (the
direction the camera looks); walkswap's (OpenCV's) has y down, so the
second axis is flipped.  NDC: x right, y down, (0, 0) the upper left and
(1, 1) the lower right corner of the display window (pixel edges, not
centres); the third coordinate after the divide is ``1 / depth``.
"""

from __future__ import annotations

import fractions
import getpass
import math
import os

import numpy as np

__all__ = [
    "world_to_camera",
    "world_to_ndc",
    "frames_per_second",
    "timecode_of_frame",
    "read_timecode",
    "chromaticities_of",
    "REC709_CHROMATICITIES",
    "software",
    "owner",
    "frame_attributes",
]

#: Rec.709 primaries, D65 white: (red x, y, green x, y, blue x, y, white x, y).
REC709_CHROMATICITIES = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)

# OpenCV camera (y down) -> OpenEXR camera (y up)
_FLIP_Y = np.diag([1.0, -1.0, 1.0, 1.0])


def _extrinsic(camera) -> np.ndarray:
    """(4, 4) column-vector world -> OpenCV camera matrix."""
    m = np.eye(4)
    m[:3, :3] = camera.R
    m[:3, 3] = camera.t
    return m


def world_to_camera(camera) -> np.ndarray:
    """The ``worldToCamera`` matrix of a :class:`walkswap.camera.Camera`.

    Returns
    -------
    (4, 4) float64 ndarray
        Imath layout (row vectors): ``[X, Y, Z, 1] @ M`` is the point in
        OpenEXR camera space (x right, y up, z forward, metres).
    """
    return (_FLIP_Y @ _extrinsic(camera)).T


def world_to_ndc(camera, width: int | None = None, height: int | None = None) -> np.ndarray:
    """The ``worldToNDC`` matrix of a camera for a display window of ``width`` x ``height``.

    Parameters
    ----------
    camera : walkswap.camera.Camera
    width, height : int, optional
        The display window in pixels; default the camera's own size (a
        camera for another size is scaled to it).

    Returns
    -------
    (4, 4) float64 ndarray
        Imath layout: ``h = [X, Y, Z, 1] @ M``; ``h[:2] / h[3]`` is the
        point in NDC (0..1 over the display window, y down), ``h[2] / h[3]``
        is 1 / depth.
    """
    w = camera.width if width is None else int(width)
    h = camera.height if height is None else int(height)
    if (w, h) != (camera.width, camera.height):
        camera = camera.scaled(w / camera.width)
    f = camera.focal_px
    cx, cy = camera.principal
    # pixel centres are at integer coordinates: the window's edge is at -0.5
    ndc = np.array([[f / w, 0.0, (cx + 0.5) / w, 0.0],
                    [0.0, f / h, (cy + 0.5) / h, 0.0],
                    [0.0, 0.0, 0.0, 1.0],
                    [0.0, 0.0, 1.0, 0.0]])
    return (ndc @ _extrinsic(camera)).T


def frames_per_second(fps: float) -> tuple[int, int]:
    """``framesPerSecond`` as a rational: 25 -> (25, 1), 23.976 -> (24000, 1001)."""
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    n = round(fps * 1.001)
    if abs(fps - n * 1000 / 1001) < 5e-4 and abs(fps - round(fps)) > 5e-4:
        return (n * 1000, 1001)   # the NTSC rates
    r = fractions.Fraction(fps).limit_denominator(1000)
    return (r.numerator, r.denominator)


def timecode_of_frame(frame: int, fps: float) -> str:
    """Non-drop-frame SMPTE time code ``HH:MM:SS:FF`` of a frame number.

    Frame ``n`` is ``n`` frames after 00:00:00:00 at the nominal rate
    (``round(fps)`` frames a second: 30 for 29.97); hours wrap at 24.
    """
    nominal = max(1, round(float(fps)))
    n = int(frame) % (24 * 3600 * nominal)
    ff = n % nominal
    s = n // nominal
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{ff:02d}"


def _unbcd(v: int) -> int:
    return (v >> 4) * 10 + (v & 0xF)


def read_timecode(path) -> str | None:
    """The SMPTE time code ``HH:MM:SS:FF`` an image file carries (EXR, DPX), or None."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(os.fspath(path))
    if inp is None:
        oiio.geterror()
        return None
    try:
        tc = inp.spec().getattribute("smpte:TimeCode")
    finally:
        inp.close()
    if not tc:
        return None
    packed = int(tc[0]) if isinstance(tc, (tuple, list)) else int(tc)
    hh, mm = _unbcd((packed >> 24) & 0x3F), _unbcd((packed >> 16) & 0x7F)
    ss, ff = _unbcd((packed >> 8) & 0x7F), _unbcd(packed & 0x3F)
    return f"{hh:02d}:{mm:02d}:{ss:02d}:{ff:02d}"


def chromaticities_of(colorspace: str | None) -> tuple[float, ...] | None:
    """The ``chromaticities`` of an output colour space (default scene-linear
    Rec.709), or None where its primaries are not known
    (:func:`walkswap.io.colour_management.chromaticities_of`)."""
    from walkswap.io import colour_management as cm
    from walkswap.io.color import LINEAR_COLORSPACE

    return cm.chromaticities_of(colorspace or LINEAR_COLORSPACE)


def software() -> str:
    """``software``: ``walkswap <version>``."""
    import walkswap

    return f"walkswap {walkswap.__version__}"


def owner() -> str:
    """``owner``: ``$WALKSWAP_OWNER``, else the user running walkswap."""
    name = os.environ.get("WALKSWAP_OWNER")
    if name is not None:
        return name
    try:
        return getpass.getuser()
    except (KeyError, OSError):   # no user name (a container without passwd entry)
        return ""


def frame_attributes(frame: int, *, fps: float, camera=None, display=None, timecode=None,
                     walkers=(), colorspace=None) -> dict:
    """The header attributes of one output frame.

    Parameters
    ----------
    frame : int
        Plate frame number.
    fps : float
        The shot's frame rate.
    camera : walkswap.camera.Camera, optional
        The camera the avatar was rendered through (``worldToCamera``,
        ``worldToNDC``).
    display : (int, int), optional
        ``(width, height)`` of the display window, for ``worldToNDC``;
        default the camera's size.
    timecode : str, optional
        The input frame's own time code; default made from ``frame`` and ``fps``.
    walkers : sequence of (PoseTrack, int)
        Each walker's track and its row for this frame: ``walkswap/score``
        and ``walkswap/stance`` of the first, ``walkswap/wN/score`` ... of
        the others (N the walker's number).  The stance is ``left``, ``right`` or ``none``.
    colorspace : str, optional
        The file's colour space, for ``chromaticities``.

    Returns
    -------
    dict
        For ``attributes=`` of :func:`walkswap.io.write_layers`.
    """
    attrs = {"framesPerSecond": frames_per_second(fps),
             "timeCode": timecode or timecode_of_frame(frame, fps),
             "owner": owner(), "software": software(), "walkswap/frame": int(frame)}
    chroma = chromaticities_of(colorspace)
    if chroma is not None:
        attrs["chromaticities"] = chroma
    if camera is not None:
        w, h = (None, None) if display is None else display
        attrs["worldToCamera"] = world_to_camera(camera)
        attrs["worldToNDC"] = world_to_ndc(camera, w, h)
    for k, (track, row) in enumerate(walkers):
        number = (track.walker or {}).get("index", k + 1) if k else 1
        prefix = "walkswap/" if k == 0 else f"walkswap/w{int(number)}/"
        attrs[prefix + "score"] = float(track.scores[row])
        attrs[prefix + "stance"] = track.stance[row] or "none"
    return attrs
