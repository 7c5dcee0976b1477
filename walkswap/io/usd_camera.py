"""A camera from a USD file (``--camera shot.usda``), e.g. a matchmove's or walkswap's own export.

Needs ``usd-core`` (``pip install 'walkswap[usd]'``).  The first
``UsdGeom.Camera`` of the stage (depth first; ``/Walk/Camera`` in walkswap's
own export) is read at the stage's start time code:

- USD's camera looks down its −Z with +Y up, like Nuke's: walkswap's
  (OpenCV) right, down, forward are its +X, −Y, −Z in the world;
- ``focal_px = focalLength / verticalAperture × height`` (the plate's
  size, as for ``.chan``); the aperture offsets move the principal point
  off the image centre (the inverse of :mod:`walkswap.tracks.usd`);
- the stage's ``framesPerSecond``, where given, is the set-up's fps
  (``--fps`` overrides it);
- refused with one line: a camera that moves or zooms over the stage's
  time range, roll, a camera looking straight up or down, an aperture whose
  aspect ratio is not the plate's (non-square pixels), an orthographic
  camera, or a stage without a camera.
"""

from __future__ import annotations

import math
import os

import numpy as np

from walkswap.errors import InputError

#: The one line for a machine without usd-core (USD camera import and export).
USD_MISSING = ("USD export needs the usd-core package (pxr): pip install 'walkswap[usd]' "
               "(or pip install usd-core)")

__all__ = ["load_usd_camera_setup", "USD_CAMERA_EXTENSIONS"]

USD_CAMERA_EXTENSIONS = (".usda", ".usd", ".usdc")
_UP = np.array([0.0, 1.0, 0.0])


def _numbers(gcam):
    m = np.array(gcam.transform, dtype=float)  # row vectors: rows are the camera's axes
    return np.concatenate([m.reshape(-1), [gcam.focalLength, gcam.horizontalAperture,
                                           gcam.verticalAperture, gcam.horizontalApertureOffset,
                                           gcam.verticalApertureOffset]])


def load_usd_camera_setup(path, *, width=None, height=None, pixel_aspect: float = 1.0):
    """A :class:`~walkswap.camera.CameraSetup` from the first camera of a USD stage.

    ``width`` and ``height`` are the plate's; without them the file is only
    checked and the camera is built for a 1000-pixel-high image of the
    aperture's aspect.
    """
    from walkswap.camera import Camera, CameraSetup

    path = os.fspath(path)
    try:
        from pxr import Usd, UsdGeom
    except ImportError:
        raise InputError(USD_MISSING, path=path) from None
    if not os.path.exists(path):
        raise InputError("camera file not found", path=path)
    try:
        stage = Usd.Stage.Open(path)
    except Exception as exc:  # pxr raises Tf errors of its own kind
        raise InputError(f"cannot open as USD: {str(exc).strip().splitlines()[-1]}",
                         path=path) from None
    prim = next((p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)), None)
    if prim is None:
        raise InputError("no UsdGeom.Camera in the stage", path=path)
    where = f"camera {prim.GetPath()}"
    usd_cam = UsdGeom.Camera(prim)
    start, end = stage.GetStartTimeCode(), stage.GetEndTimeCode()
    t0 = Usd.TimeCode(start) if stage.HasAuthoredTimeCodeRange() else Usd.TimeCode.Default()
    gcam = usd_cam.GetCamera(t0)
    if stage.HasAuthoredTimeCodeRange():
        for t in np.unique(np.linspace(start, end, 9).round()):
            diff = np.abs(_numbers(usd_cam.GetCamera(Usd.TimeCode(float(t)))) - _numbers(gcam))
            if diff.max() > 1e-6 * max(1.0, np.abs(_numbers(gcam)).max()):
                raise InputError(f"{where}: moves or zooms between time codes {start:g} and "
                                 f"{t:g}; walkswap tracks fixed-camera shots (give a static "
                                 f"camera)", path=path)
    if str(usd_cam.GetProjectionAttr().Get()) != "perspective":
        raise InputError(f"{where}: not a perspective camera", path=path)
    m = np.array(gcam.transform, dtype=float)
    right, up, back, position = m[0, :3], m[1, :3], m[2, :3], m[3, :3]
    scale = np.linalg.norm(right)
    right, up, back = right / scale, up / np.linalg.norm(up), back / np.linalg.norm(back)
    forward = -back
    if np.linalg.norm(np.cross(forward, _UP)) < 1e-9:
        raise InputError(f"{where}: looks straight up or down; walkswap needs the image up "
                         f"along world +Y", path=path)
    roll = math.degrees(math.asin(float(np.clip(right @ _UP, -1.0, 1.0))))
    if abs(roll) > 1e-6 or up @ _UP <= 0:
        raise InputError(f"{where}: has {roll:.4g} degrees of roll; walkswap's camera keeps "
                         f"the image up along world +Y: level the camera first", path=path)
    h_ap, v_ap = float(gcam.horizontalAperture), float(gcam.verticalAperture)
    if width is None or height is None:
        height = 1000
        width = max(1, round(height * h_ap / v_ap))
    w, h = int(width), int(height)
    if not math.isclose(float(pixel_aspect), 1.0, abs_tol=1e-6) or \
            abs((h_ap / v_ap) / (w / h) - 1.0) > 1e-3:
        raise InputError(f"{where}: the aperture ({h_ap:g} x {v_ap:g}) and the plate "
                         f"({w}x{h}, pixel aspect {float(pixel_aspect):g}) do not give square "
                         f"pixels; walkswap's camera has square pixels", path=path)
    focal = float(gcam.focalLength) / v_ap * h
    cx = (w - 1) / 2.0 - float(gcam.horizontalApertureOffset) / h_ap * w
    cy = (h - 1) / 2.0 + float(gcam.verticalApertureOffset) / v_ap * h
    camera = Camera(width=w, height=h, focal_px=focal, principal=(cx, cy), position=position,
                    look_at=position + forward)
    layer = stage.GetRootLayer()
    fps = float(layer.framesPerSecond) if layer.HasFramesPerSecond() else 25.0
    return CameraSetup(camera=camera, fps=fps, extra={"usd": path})
