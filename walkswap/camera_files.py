"""Camera files of every format walkswap reads: its own YAML, Nuke ``.chan``, USD.

One entry point, :func:`load_camera_file`, chosen by the file's extension.
It sits above :mod:`walkswap.camera` and the format modules
(:mod:`walkswap.io.chan`, :mod:`walkswap.io.usd_camera`), which build
walkswap's :class:`~walkswap.camera.Camera`, so the imports stay one-way.
"""

from __future__ import annotations

import os

from walkswap.camera import CameraSetup, load_camera_yaml

__all__ = ["load_camera_file", "CAMERA_EXTENSIONS"]

#: Extensions of the camera files walkswap reads (anything else is read as YAML).
CAMERA_EXTENSIONS = (".yaml", ".yml", ".chan", ".usda", ".usd", ".usdc")


def load_camera_file(path, *, width=None, height=None, pixel_aspect=1.0) -> CameraSetup:
    """Read a camera YAML file, a Nuke ``.chan`` or a USD stage's first camera.

    Parameters
    ----------
    path : str or os.PathLike
    width, height : int, optional
        The plate's size, for a ``.chan`` or USD file only (they carry no
        image size; see :mod:`walkswap.io.chan`, :mod:`walkswap.io.usd_camera`).
    pixel_aspect : float
        The plate's pixel aspect ratio (a ``.chan`` or USD camera refuses
        anything but 1).

    Returns
    -------
    CameraSetup
    """
    path = os.fspath(path)
    low = path.lower()
    if low.endswith(".chan"):
        from walkswap.io.chan import load_chan_setup

        return load_chan_setup(path, width=width, height=height, pixel_aspect=pixel_aspect)
    if low.endswith((".usda", ".usd", ".usdc")):
        from walkswap.io.usd_camera import load_usd_camera_setup

        return load_usd_camera_setup(path, width=width, height=height,
                                     pixel_aspect=pixel_aspect)
    return load_camera_yaml(path)
