"""Multichannel (layered) EXR files: the composite plus named passes.

Channels are named ``layer.channel`` (``cleanplate.R``, ``matte.A``,
``depth.Z``) so Nuke, Natron and Blender show them as layers; the
unprefixed ``R, G, B, A`` are the main image.  A layer holds at most four
channels (:data:`MAX_LAYER_CHANNELS`, Nuke's limit).  OpenImageIO does not
keep the channel order of an EXR (the format stores channels sorted by
name), so reading goes by name, never by position.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import numpy as np

from walkswap.errors import SequenceError
from walkswap.io.images import _as_hwc, _open, _read_pixels, write_exr_planes

__all__ = ["write_layers", "read_layers", "order_channels", "layer_of", "MAX_LAYER_CHANNELS"]

_MAIN_ORDER = ("R", "G", "B", "A")

#: Channels one layer may hold: a Nuke layer has at most four.
MAX_LAYER_CHANNELS = 4


def layer_of(name: str) -> str:
    """The layer a channel belongs to as Nuke names it.

    ``"cleanplate.R"`` -> ``"cleanplate"``; unprefixed channels are the main
    layer ``"rgba"``, except ``Z``, which Nuke reads into ``depth``.
    """
    if "." in name:
        return name.rsplit(".", 1)[0]
    return "depth" if name == "Z" else "rgba"


def order_channels(names) -> list[str]:
    """Channel order written by :func:`write_layers`.

    Unprefixed ``R, G, B, A`` first (in that order), then other unprefixed
    channels, then the layers in the order their first channel appears, each
    layer's channels in the given order.

    Parameters
    ----------
    names : iterable of str
        Full channel names.

    Returns
    -------
    list of str
    """
    names = list(names)
    main = [n for n in _MAIN_ORDER if n in names]
    main += [n for n in names if "." not in n and n not in _MAIN_ORDER]
    layers: dict[str, list[str]] = {}
    for n in names:
        if "." in n:
            layers.setdefault(n.rsplit(".", 1)[0], []).append(n)
    return main + [n for chans in layers.values() for n in chans]


def _as_plane(plane, argname: str) -> np.ndarray:
    """A (H, W) float32 plane; a float32 view is passed on as it is, not copied."""
    arr = np.asarray(plane)
    if arr.ndim == 2 and arr.dtype == np.float32 and arr.size:
        return arr
    hwc = _as_hwc(arr, argname)  # converts bool/uint8/float, or raises
    if arr.ndim != 2:
        raise ValueError(f"{argname} must be (H, W), got shape {arr.shape}")
    return hwc[:, :, 0]


def write_layers(path, layers: Mapping[str, np.ndarray], *, compression: str = "zip",
                 half: bool = True, depth_channels_float: bool = True,
                 colorspace: str | None = None, working: str | None = None, origin=(0, 0),
                 display_window=None, attributes=None) -> None:
    """Write several passes as one multichannel EXR, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target ``.exr`` file.
    layers : mapping of str to (H, W) ndarray
        Full channel name -> plane, e.g. ``{"R": .., "G": .., "B": .., "A": ..,
        "cleanplate.R": .., "matte.A": .., "depth.Z": ..}``.  Float (linear),
        bool or uint8 (0-255) planes, all the same shape: the data window.
        Alpha is written as given (EXR alpha is premultiplied: premultiply
        before calling).  At most four channels per layer
        (:func:`layer_of`).
    compression : str
        One of :data:`walkswap.io.images.EXR_COMPRESSIONS`.
    half : bool
        Store channels as half (default) or float.
    depth_channels_float : bool
        Store ``Z`` channels (``Z``, ``*.Z``) as float32 even when ``half``;
        depth in metres does not fit half precision.
    colorspace, working : str, optional
        The file's OCIO colour space and the working space the planes are in
        (see :func:`walkswap.io.images.write_exr_planes`: each layer's
        ``R, G, B`` are converted; default scene-linear Rec.709).
    origin : (int, int)
        Pixel position of the planes' first pixel (the data window's corner).
    display_window : (int, int, int, int), optional
        ``(x, y, width, height)``; default the data window.  A plate with
        overscan has a data window larger than its display window.
    attributes : mapping, optional
        Header attributes (see :func:`walkswap.io.images.write_exr_planes`).

    Raises
    ------
    InputError
        Unknown compression, missing/unwritable directory, failed write.
    ValueError, TypeError
        Empty mapping, bad channel names, more than four channels in a
        layer, planes that are not 2-D or differ in shape.
    """
    path = os.fspath(path)
    if not isinstance(layers, Mapping) or not layers:
        raise ValueError("layers must be a non-empty mapping of channel name to (H, W) array")
    shape = None
    planes = {}
    for name, plane in layers.items():
        if not isinstance(name, str) or not name or name.startswith(".") or name.endswith(".") \
                or ".." in name:
            raise ValueError(f"layers: invalid channel name {name!r}")
        arr = _as_plane(plane, f"layers[{name!r}]")
        if shape is None:
            shape = arr.shape
        elif arr.shape != shape:
            raise ValueError(f"layers[{name!r}] has shape {arr.shape}, expected {shape} "
                             "like the first channel")
        planes[name] = arr
    per_layer: dict[str, list[str]] = {}
    for name in planes:
        per_layer.setdefault(layer_of(name), []).append(name)
    for layer, chans in per_layer.items():
        if len(chans) > MAX_LAYER_CHANNELS:
            raise ValueError(f"layers: layer {layer!r} has {len(chans)} channels "
                             f"({', '.join(chans)}); a layer holds at most "
                             f"{MAX_LAYER_CHANNELS} (put depth in depth.Z)")
    names = order_channels(planes)
    write_exr_planes(path, [planes[n] for n in names], names, compression=compression,
                     half=bool(half), depth_float=bool(depth_channels_float),
                     colorspace=colorspace, working=working, origin=origin,
                     display_window=display_window, attributes=attributes)


def read_layers(path, *, window: str | tuple = "display") -> dict[str, np.ndarray]:
    """Read every channel of an image by name.

    Parameters
    ----------
    path : str or os.PathLike
        A (multichannel, possibly multi-part) EXR, or any image.
    window : {"display", "full"} or (x, y, width, height)
        The display window (default) or the union of the data and display
        windows, overscan kept (:data:`walkswap.io.images.READ_WINDOWS`).

    Returns
    -------
    dict of str to (H, W) float32 ndarray
        Channel name -> plane, in the order OpenImageIO reports them.  In a
        multi-part EXR, a channel name that repeats in a later part is
        prefixed with that part's name.

    Raises
    ------
    SequenceError
        Unreadable file, or parts of different sizes.
    """
    path = os.fspath(path)
    inp = _open(path, None)
    out: dict[str, np.ndarray] = {}
    try:
        subimage = 0
        size = None
        while True:
            spec = inp.spec()
            pixels = _read_pixels(inp, spec, path, None, 0, spec.nchannels, subimage=subimage,
                                  window=window)
            if size is None:
                size = pixels.shape[:2]
            elif pixels.shape[:2] != size:
                raise SequenceError(f"part {subimage} is {pixels.shape[1]}x{pixels.shape[0]}, "
                                    f"part 0 is {size[1]}x{size[0]}", path=path)
            part = spec.get_string_attribute("oiio:subimagename", "") or f"part{subimage}"
            for i, name in enumerate(spec.channelnames):
                key = name if name not in out else f"{part}.{name}"
                out[key] = np.ascontiguousarray(pixels[:, :, i])
            subimage += 1
            if not inp.seek_subimage(subimage, 0):
                inp.geterror()  # seeking past the last part is how the loop ends
                break
    finally:
        inp.close()
    return out

