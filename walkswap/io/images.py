"""Read and write single images through OpenImageIO.

Everything walkswap holds in memory is scene-linear float32.  On the way in,
8/16-bit files (PNG, TIFF, JPEG) are decoded from sRGB through a lookup
table; float files (EXR half/float, float TIFF) are kept as stored.  On the
way out, EXR is written linear (half by default), PNG sRGB-encoded.  Alpha is
never encoded: it is coverage, not light.  Other colour spaces (a file's
OCIO tag, an input colour space, a working space other than Rec.709, an
output display/view) go through :mod:`walkswap.io.colour_management`.

OpenImageIO reports failures through return values and ``geterror()``, not
exceptions, so every call below checks both and turns a failure into a
:class:`~walkswap.errors.SequenceError` (reading) or
:class:`~walkswap.errors.InputError` (writing) naming the file.
"""

from __future__ import annotations

import contextlib
import fractions
import functools
import os
from collections.abc import Sequence

import numpy as np
import OpenImageIO as oiio

from walkswap._cpu import available_cores
from walkswap.errors import InputError, SequenceError
from walkswap.io import colour_management as cm
from walkswap.io import decode_cache
from walkswap.io.atomic import atomic_path
from walkswap.io.color import (
    LINEAR_COLORSPACE,
    SRGB_COLORSPACE,
    gamma_decode_lut,
    linear_to_srgb_codes,
    srgb_decode_lut,
    srgb_to_linear,
)

__all__ = [
    "read_image",
    "read_rgb",
    "read_header",
    "write_image",
    "EXR_COMPRESSIONS",
    "PNG_COMPRESSION_LEVEL",
]

#: Compressions accepted for EXR output (optionally ``name:level``, e.g. ``dwaa:45``).
EXR_COMPRESSIONS = ("none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab")

#: zlib level for PNG output.  OpenImageIO's default (6) is several times
#: slower for little gain on plates; 1 with the SUB filter is the sweet spot.
PNG_COMPRESSION_LEVEL = 1
_PNG_FILTER_SUB = 0x10  # libpng PNG_FILTER_SUB

_FLOAT_FORMATS = ("half", "float", "double")
_ALPHA_NAMES = frozenset({"a", "alpha"})
_DEPTH_NAMES = frozenset({"z", "depth", "zback"})
_DEFAULT_NAMES = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}



def _error_text(geterror) -> str:
    """OpenImageIO's error text; a corrupt header can make it undecodable."""
    try:
        return geterror().strip()
    except UnicodeDecodeError:
        return "corrupt file (error message not readable)"

def _leaf(name: str) -> str:
    """Channel name without its layer prefix, lower case (``"matte.A"`` -> ``"a"``)."""
    return name.rsplit(".", 1)[-1].lower()


def _is_alpha(name: str) -> bool:
    return _leaf(name) in _ALPHA_NAMES


def _is_depth(name: str) -> bool:
    return _leaf(name) in _DEPTH_NAMES


def _is_colour(name: str) -> bool:
    return not (_is_alpha(name) or _is_depth(name))


@functools.lru_cache(maxsize=1)
def _color_config():
    return oiio.ColorConfig()


@functools.lru_cache(maxsize=64)
def _transfer_of(colorspace: str, gamma: float) -> tuple[str, float]:
    """How integer code values of a file tagged ``colorspace`` map to linear.

    Returns ``("linear", 1)``, ``("srgb", 0)`` or ``("gamma", g)``.  Untagged
    files are taken as sRGB, which is what PNG/JPEG/TIFF from cameras and
    paint packages are.
    """
    if not colorspace:
        return ("srgb", 0.0)
    cfg = _color_config()
    try:
        if cfg.isData(colorspace) or cfg.isColorSpaceLinear(colorspace):
            return ("linear", 1.0)
        if cfg.equivalent(colorspace, LINEAR_COLORSPACE):
            return ("linear", 1.0)
        if cfg.equivalent(colorspace, SRGB_COLORSPACE):
            return ("srgb", 0.0)
    finally:
        cfg.geterror()  # clear an "unknown colour space" message, if any
    if gamma > 0:
        return ("gamma", float(gamma))
    return ("srgb", 0.0)


# ---------------------------------------------------------------------------
# reading


def _fail(message: str, path, frame) -> SequenceError:
    return SequenceError(message, path=path, frame=frame)


# Keep straight (unassociated) alpha as stored: OpenImageIO would otherwise
# premultiply PNG/TIFF colour by alpha on read, changing the RGB values.
_READ_CONFIG = oiio.ImageSpec()
_READ_CONFIG.attribute("oiio:UnassociatedAlpha", 1)


def _open(path, frame) -> oiio.ImageInput:
    path = os.fspath(path)
    try:
        size = os.path.getsize(path)
    except FileNotFoundError:
        raise _fail("file does not exist", path, frame) from None
    except OSError as exc:
        raise _fail(f"cannot read file: {exc.strerror or exc}", path, frame) from None
    if size == 0:
        raise _fail("empty file (0 bytes), not an image", path, frame)
    inp = oiio.ImageInput.open(path, _READ_CONFIG)
    if inp is None:
        msg = _error_text(oiio.geterror) or "unknown error"
        raise _fail(f"not a readable image: {msg}", path, frame)
    return inp


def read_header(path, *, frame: int | None = None) -> dict:
    """Read an image's header only (no pixels).

    Parameters
    ----------
    path : str or os.PathLike
        Image file.
    frame : int, optional
        Frame number, used in error messages only.

    Returns
    -------
    dict
        ``width``, ``height`` (display window, pixels), ``channels``
        (list of names), ``format`` (OpenImageIO type name, e.g.
        ``"half"``, ``"uint8"``), ``data_window`` and ``display_window``
        (``(x, y, width, height)`` in pixel coordinates; they differ in an
        EXR with overscan or a bounding box).

    Raises
    ------
    SequenceError
        The file is missing, empty or not an image.
    """
    inp = _open(path, frame)
    try:
        spec = inp.spec()
        return {
            "width": int(spec.full_width),
            "height": int(spec.full_height),
            "channels": list(spec.channelnames),
            "format": str(spec.format),
            "data_window": (int(spec.x), int(spec.y), int(spec.width), int(spec.height)),
            "display_window": (int(spec.full_x), int(spec.full_y), int(spec.full_width),
                               int(spec.full_height)),
        }
    finally:
        inp.close()


def _read_pixels(inp, spec, path, frame, chbegin: int, chend: int, *,
                 subimage: int = 0, transfer: tuple[str, float] | None = None,
                 raw: bool = False, window: str | tuple = "display",
                 cache: bool = False) -> np.ndarray:
    """Pixels of channels ``[chbegin, chend)`` as float32 (H, W, C) linear.

    ``transfer`` overrides the decoding the file's tag implies (see
    :func:`_transfer_of`); ``raw`` returns the values as stored instead:
    uint8/uint16 codes for 8/16-bit files, float32 otherwise (other integer
    types normalised to 0..1), for OCIO to decode.  ``window``: see
    :data:`READ_WINDOWS`.  ``cache``: integer codes go through the run's
    decode cache where one is active (:mod:`walkswap.io.decode_cache`).
    """
    names = list(spec.channelnames)[chbegin:chend]
    fmt = str(spec.format)
    bits = {"uint8": 8, "uint16": 16}.get(fmt)
    if raw:
        transfer = ("linear", 1.0)
    elif transfer is None:
        transfer = ("linear", 1.0)
        if fmt not in _FLOAT_FORMATS:
            transfer = _transfer_of(spec.get_string_attribute("oiio:ColorSpace", ""),
                                    spec.get_float_attribute("oiio:Gamma", 0.0))
    elif fmt in _FLOAT_FORMATS:
        transfer = ("linear", 1.0)
    native = bits is not None and (transfer[0] != "linear" or raw)
    req = {8: oiio.UINT8, 16: oiio.UINT16}[bits] if native else oiio.FLOAT
    expected = (spec.height, spec.width, chend - chbegin)
    store = key = data = None
    if cache and native:
        store = decode_cache.current()
        key = store.key(path, subimage, chbegin, chend, bits) if store is not None else None
        if key is not None:
            data = store.load(key, expected, np.uint8 if bits == 8 else np.uint16)
    if data is None:
        data = inp.read_image(subimage, 0, chbegin, chend, req)
        if data is None or inp.has_error:
            msg = _error_text(inp.geterror) or "unknown error"
            raise _fail(f"cannot decode image: {msg}", path, frame)
        data = np.asarray(data)
        if data.ndim == 2:
            data = data[:, :, None]
        if data.shape != expected:
            raise _fail(f"decoder returned shape {data.shape}, expected {expected}", path,
                        frame)
        if key is not None:
            store.save(key, data)

    colour = [i for i, n in enumerate(names) if _is_colour(n)]
    if raw:
        return _to_display_window(data if native else np.ascontiguousarray(
            data, dtype=np.float32), spec, path, frame)
    if native:
        top = float((1 << bits) - 1)
        if transfer[0] == "srgb":
            lut = srgb_decode_lut(bits)
        else:
            lut = gamma_decode_lut(bits, transfer[1])
        if len(colour) == len(names):
            if bits == 8 and data.shape[2] <= 4:
                import cv2  # noqa: PLC0415

                # OpenCV's table look-up: numpy's values, in half the time
                out = cv2.LUT(np.ascontiguousarray(data), lut)
                out = out.reshape(data.shape)
            else:
                out = lut[data]
        else:
            out = data.astype(np.float32) * np.float32(1.0 / top)
            for i in colour:
                out[:, :, i] = lut[data[:, :, i]]
    else:
        out = np.ascontiguousarray(data, dtype=np.float32)
        if fmt not in _FLOAT_FORMATS and transfer[0] != "linear" and colour:
            # Rare integer types (uint32, int16...) read as normalised float.
            if transfer[0] == "srgb":
                out[:, :, colour] = srgb_to_linear(out[:, :, colour])
            else:
                out[:, :, colour] = np.power(np.maximum(out[:, :, colour], 0), transfer[1])
    return _to_display_window(out, spec, path, frame, window=window)


#: What a reader returns of an EXR whose data window differs from its display
#: window: ``"display"`` (the display window, zeros where there is no data)
#: or ``"full"`` (the union of both windows: overscan kept).  A reader also
#: takes an ``(x, y, width, height)`` box of its own (a sequence read into
#: its first frame's window).
READ_WINDOWS = ("display", "full")


def full_window(data_window, display_window) -> tuple[int, int, int, int]:
    """The union ``(x, y, width, height)`` of a data and a display window."""
    dx, dy, dw, dh = data_window
    fx, fy, fw, fh = display_window
    x0, y0 = min(dx, fx), min(dy, fy)
    return (x0, y0, max(dx + dw, fx + fw) - x0, max(dy + dh, fy + fh) - y0)


def _to_display_window(pixels: np.ndarray, spec, path, frame, *,
                       window: str | tuple = "display") -> np.ndarray:
    """Place a data window (EXR bounding box) inside the display window (or the union)."""
    box = (spec.full_x, spec.full_y, spec.full_width, spec.full_height)
    if window == "full":
        box = full_window((spec.x, spec.y, spec.width, spec.height), box)
    elif window != "display":
        try:
            box = tuple(int(v) for v in window)
        except (TypeError, ValueError):
            box = ()
        if len(box) != 4:
            raise ValueError(f"window must be one of {READ_WINDOWS} or (x, y, width, "
                             f"height), got {window!r}")
    if (spec.x, spec.y, spec.width, spec.height) == box:
        return pixels
    bx, by, fw, fh = box
    if fw <= 0 or fh <= 0:
        raise _fail(f"invalid display window {fw}x{fh}", path, frame)
    out = np.zeros((fh, fw, pixels.shape[2]), pixels.dtype)
    x0, y0 = spec.x - bx, spec.y - by
    sx0, sy0 = max(0, -x0), max(0, -y0)
    dx0, dy0 = max(0, x0), max(0, y0)
    w = min(spec.width - sx0, fw - dx0)
    h = min(spec.height - sy0, fh - dy0)
    if w > 0 and h > 0:
        out[dy0:dy0 + h, dx0:dx0 + w] = pixels[sy0:sy0 + h, sx0:sx0 + w]
    return out


def read_image(path, *, frame: int | None = None,
               window: str | tuple = "display") -> tuple[np.ndarray, list[str]]:
    """Read all channels of an image (first subimage) as linear float32.

    Parameters
    ----------
    path : str or os.PathLike
        Image file in any format OpenImageIO reads (EXR, PNG, TIFF, JPEG...).
    frame : int, optional
        Frame number, used in error messages only.
    window : {"display", "full"} or (x, y, width, height)
        Which window of an EXR to return (see :data:`READ_WINDOWS`).

    Returns
    -------
    image : (H, W, C) float32 ndarray
        Scene-linear values.  8/16-bit colour channels are decoded from sRGB
        (or from the linear/gamma encoding the file is tagged with); alpha
        and depth channels are only normalised to [0, 1]; float files are
        returned as stored.  An EXR data window is placed inside its display
        window (zeros outside); with ``window="full"`` inside the union of
        both windows, so that overscan is kept (see :data:`READ_WINDOWS`).
    channels : list of str
        Channel names in the order of the last axis, as the file names them
        (OpenImageIO puts R, G, B, A first; do not rely on the file's order).

    Raises
    ------
    SequenceError
        The file is missing, empty, truncated or not an image.
    """
    inp = _open(path, frame)
    try:
        spec = inp.spec()
        pixels = _read_pixels(inp, spec, os.fspath(path), frame, 0, spec.nchannels,
                              window=window)
        return pixels, list(spec.channelnames)
    finally:
        inp.close()


def _rgb_channels(names: Sequence[str]) -> list[int] | None:
    """Indices of the R, G, B channels (grey replicated), or None."""
    lower = [n.lower() for n in names]
    for triple in (("r", "g", "b"), ("red", "green", "blue")):
        if all(c in lower for c in triple):
            return [lower.index(c) for c in triple]
    n = len(names)
    if n == 1 or (n == 2 and _is_alpha(names[1])):
        return [0, 0, 0]
    if "y" in lower and all(c in ("y", "a", "alpha") for c in lower):
        return [lower.index("y")] * 3
    if n == 3 and not any(_is_alpha(x) or _is_depth(x) for x in names):
        return [0, 1, 2]
    if n == 4 and _is_alpha(names[3]):
        return [0, 1, 2]
    return None


def _tag_colorspace(tag: str) -> str | None:
    """The OCIO colour space a file's tag names, where walkswap's own decoding
    (:func:`_transfer_of`) would not decode it correctly; else None.

    Untagged files, tags the OCIO config does not know and tags of
    Rec.709-primaries sRGB, gamma and linear spaces keep the decoding
    walkswap has always done, so their results do not change.
    """
    if not tag or tag in (LINEAR_COLORSPACE, SRGB_COLORSPACE):
        return None
    try:
        tag.encode("utf-8")
    except UnicodeEncodeError:      # a corrupt header's bytes: no colour space
        return None
    cs = cm.get_config().getColorSpace(tag)
    if cs is None or cs.isData():
        return None
    name = cs.getName()
    interop = cm.tag_of(name).removeprefix("ocio:")
    if cm.chromaticities_of(name) == cm.chromaticities_of(LINEAR_COLORSPACE) \
            and interop.split("_")[0] in ("lin", "srgb", "g18", "g22", "g24"):
        return None
    return name


def _source_colorspace(colorspace, spec, fmt) -> str | None:
    """The file's colour space for OCIO (explicit, else from its tag), or None:
    walkswap's own decoding to scene-linear Rec.709."""
    if colorspace is not None:
        return cm.resolve_colorspace(colorspace, what="input colour space")
    return _tag_colorspace(spec.get_string_attribute("oiio:ColorSpace", ""))


def read_rgb(path, *, frame: int | None = None, colorspace: str | None = None,
             working: str | None = None, window: str | tuple = "display") -> np.ndarray:
    """Read an image as (H, W, 3) float32 scene-linear RGB.

    Grey images are replicated to three channels; RGBA drops alpha; in a
    multichannel EXR the unprefixed ``R, G, B`` channels are taken by name.

    Parameters
    ----------
    path : str or os.PathLike
        Image file.
    frame : int, optional
        Frame number, used in error messages only.
    colorspace : str, optional
        The file's OCIO colour space (name or alias); default its own tag
        where the OCIO config knows it, else sRGB for 8/16-bit files and
        scene-linear Rec.709 for float ones.
    working : str, optional
        The working space the pixels are returned in (default
        ``lin_rec709_scene``); see :mod:`walkswap.io.colour_management`.
    window : {"display", "full"} or (x, y, width, height)
        The display window, or the union of the data and display windows
        (overscan kept), as for :func:`read_image`.

    Returns
    -------
    (H, W, 3) float32 ndarray
        Scene-linear RGB in the working space (see :func:`read_image` for
        the default decoding rules).

    Raises
    ------
    SequenceError
        Unreadable file, or a channel layout that is not grey, grey+alpha,
        RGB or RGBA (``expected 3 channels, got N``).
    InputError
        ``colorspace`` is not a colour space of the OCIO config.
    """
    inp = _open(path, frame)
    try:
        spec = inp.spec()
        names = list(spec.channelnames)
        idx = _rgb_channels(names)
        if idx is None:
            raise _fail(f"expected 3 channels, got {len(names)} ({', '.join(names)})",
                        os.fspath(path), frame)
        lo, hi = min(idx), max(idx) + 1
        fmt = str(spec.format)
        bits = {"uint8": 8, "uint16": 16}.get(fmt)
        work = working or LINEAR_COLORSPACE
        src = _source_colorspace(colorspace, spec, fmt)
        transfer = None
        if src is not None and cm.is_default(work):
            # walkswap's exact curves and LUTs where they are the transform
            if cm.is_default(src):
                transfer = ("linear", 1.0)
            elif bits is not None and cm.is_srgb(src):
                transfer = ("srgb", 0.0)
        managed = src is not None and transfer is None
        pixels = _read_pixels(inp, spec, os.fspath(path), frame, lo, hi, transfer=transfer,
                              raw=managed, window=window, cache=True)
    finally:
        inp.close()
    sel = [i - lo for i in idx]
    if not (sel == [0, 1, 2] and pixels.shape[2] == 3):
        pixels = np.ascontiguousarray(pixels[:, :, sel])
    if managed:
        return cm.decode_codes(pixels, bits if pixels.dtype != np.float32 else None, src, work)
    if not cm.is_default(work):
        return cm.convert(pixels, LINEAR_COLORSPACE, work)
    return pixels


def read_mask(path, *, frame: int | None = None, threshold: float = 0.5) -> np.ndarray:
    """Read a matte as an (H, W) bool mask: its first channel above ``threshold``.

    A matte is coverage, not colour: the stored values are compared as they
    are (8/16-bit codes scaled to 0..1, float as stored), with no sRGB or
    gamma decoding, so an antialiased 8-bit matte splits at code 128.  The
    first channel is the grey or red one (walkswap writes mattes as grey).
    About five times faster than :func:`read_rgb` for an 8-bit PNG: one
    channel, read in its own integer type.

    Raises
    ------
    SequenceError
        Unreadable file; NaN in a float matte.
    """
    inp = _open(path, frame)
    try:
        spec = inp.spec()
        fmt = str(spec.format)
        bits = {"uint8": 8, "uint16": 16}.get(fmt)
        req = {8: oiio.UINT8, 16: oiio.UINT16}[bits] if bits else oiio.FLOAT
        data = inp.read_image(0, 0, 0, 1, req)
        if data is None or inp.has_error:
            msg = _error_text(inp.geterror) or "unknown error"
            raise _fail(f"cannot decode image: {msg}", os.fspath(path), frame)
    finally:
        inp.close()
    data = np.asarray(data)
    if data.ndim == 3:
        data = data[:, :, 0]
    if data.shape != (spec.height, spec.width):
        raise _fail(f"decoder returned shape {data.shape}, expected "
                    f"{(spec.height, spec.width)}", os.fspath(path), frame)
    if bits:
        mask = data > threshold * ((1 << bits) - 1)
    else:
        if np.isnan(data).any():
            raise _fail(f"{int(np.isnan(data).sum())} matte pixel(s) are NaN",
                        os.fspath(path), frame)
        mask = data > threshold
    if (spec.x, spec.y, spec.width, spec.height) != (spec.full_x, spec.full_y,
                                                     spec.full_width, spec.full_height):
        mask = _to_display_window(mask[:, :, None].astype(np.float32), spec,
                                  os.fspath(path), frame)[:, :, 0] > 0.5
    return mask


# ---------------------------------------------------------------------------
# writing


@functools.lru_cache(maxsize=1)
def _file_mode() -> int:
    """Mode for new files: 0o666 less the umask (mkstemp would leave 0o600)."""
    umask = 0o022
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    umask = int(line.split()[1], 8)
                    break
    except (OSError, ValueError):
        pass
    return 0o666 & ~umask


def _as_hwc(image, argname: str = "image") -> np.ndarray:
    """Validate an image argument and return it as (H, W, C) float32."""
    arr = np.asarray(image)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.float32)
    elif arr.dtype == np.uint8:
        arr = arr.astype(np.float32) / np.float32(255.0)
    elif np.issubdtype(arr.dtype, np.floating):
        arr = arr.astype(np.float32, copy=False)
    else:
        raise TypeError(f"{argname} must be float, bool or uint8, got dtype {arr.dtype}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[0] < 1 or arr.shape[1] < 1 or arr.shape[2] < 1:
        raise ValueError(f"{argname} must have shape (H, W) or (H, W, C), got {np.shape(image)}")
    return np.ascontiguousarray(arr)


def _channel_names(channels, nchannels: int, argname: str = "channels") -> list[str]:
    if channels is None:
        if nchannels not in _DEFAULT_NAMES:
            raise ValueError(f"{argname} must be given for an image with {nchannels} channels")
        return list(_DEFAULT_NAMES[nchannels])
    if isinstance(channels, str):
        raise TypeError(f"{argname} must be a sequence of channel names, not a string")
    names = list(channels)
    if len(names) != nchannels:
        raise ValueError(f"{argname} has {len(names)} names for an image with {nchannels} channels")
    for n in names:
        if not isinstance(n, str) or not n or n.startswith(".") or n.endswith("."):
            raise ValueError(f"{argname}: invalid channel name {n!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"{argname}: duplicate channel names in {names}")
    return names


def _check_compression(compression, path) -> str:
    if not isinstance(compression, str):
        raise InputError(f"EXR compression must be a string, got {compression!r}", path=path)
    base, _, level = compression.lower().partition(":")
    if base not in EXR_COMPRESSIONS or (level and not level.isdigit()):
        raise InputError(f"unknown EXR compression {compression!r}; choose one of "
                         f"{', '.join(EXR_COMPRESSIONS)} (optionally name:level)", path=path)
    return compression.lower()


@contextlib.contextmanager
def _image_file(path):
    """The temporary name an image of ``path`` is written to, renamed onto it at
    the end of the block (:func:`walkswap.io.atomic.atomic_path`) with the
    file mode set.  A missing folder, or an OS error in the block (a full
    disk), is one :class:`InputError` naming ``path``."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise InputError(f"output directory {directory} does not exist", path=path)
    try:
        with atomic_path(path) as tmp:
            yield tmp
            os.chmod(tmp, _file_mode())
    except OSError as exc:
        raise InputError(f"cannot write image: {exc.strerror or exc}", path=path) from exc


def _write_atomic(path, spec: oiio.ImageSpec, pixels: np.ndarray) -> None:
    """Write ``pixels`` with ``spec`` to a temporary name, then rename onto ``path``."""
    path = os.fspath(path)
    with _image_file(path) as tmp:
        out = oiio.ImageOutput.create(tmp)
        if out is None:
            raise InputError(f"cannot write image: {_error_text(oiio.geterror)}", path=path)
        try:
            ok = out.open(tmp, spec)
            ok = ok and out.write_image(pixels)
        finally:
            closed = out.close()
        if not (ok and closed) or out.has_error:
            msg = (_error_text(out.geterror) or _error_text(oiio.geterror)
                   or "unknown error")
            raise InputError(f"cannot write image: {msg}", path=path)


#: Standard EXR attributes with a type of their own, and the value each takes
#: in ``attributes=`` (:func:`write_exr_planes`).  Any other name takes a
#: str, int or float (a walkswap attribute: ``walkswap/score``).
EXR_TYPED_ATTRIBUTES = {
    "worldToCamera": "m44f: (4, 4) array, Imath layout (a point is a row vector: p @ M)",
    "worldToNDC": "m44f: (4, 4) array, Imath layout",
    "framesPerSecond": "rational: (numerator, denominator) ints",
    "timeCode": "timecode: 'HH:MM:SS:FF'",
    "chromaticities": "chromaticities: 8 floats (red, green, blue, white x, y)",
}


def _exr_attributes(attributes, path) -> list[tuple[str, str, object]]:
    """``attributes=`` checked: ``(name, kind, value)`` with the value in a plain form."""
    out = []
    for name, value in (attributes or {}).items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"attributes: invalid name {name!r}")
        try:
            if name in ("worldToCamera", "worldToNDC"):
                m = np.asarray(value, dtype=np.float64)
                if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                    raise ValueError("a finite (4, 4) matrix")
                out.append((name, "m44f", tuple(float(v) for v in m.ravel())))
            elif name == "framesPerSecond":
                num, den = (int(v) for v in value)
                if num <= 0 or den <= 0:
                    raise ValueError("positive ints")
                out.append((name, "rational", (num, den)))
            elif name == "timeCode":
                out.append((name, "timecode", _timecode_fields(value)))
            elif name == "chromaticities":
                c = tuple(float(v) for v in value)
                if len(c) != 8:
                    raise ValueError("8 floats")
                out.append((name, "chromaticities", c))
            elif isinstance(value, str):
                out.append((name, "string", value))
            elif isinstance(value, (bool, np.bool_, int, np.integer)):
                out.append((name, "int", int(value)))
            elif isinstance(value, (float, np.floating)):
                out.append((name, "float", float(value)))
            else:
                raise TypeError("a str, int or float")
        except (TypeError, ValueError) as exc:
            want = EXR_TYPED_ATTRIBUTES.get(name, "a str, int or float")
            raise InputError(f"EXR attribute {name}: expected {want}, got {value!r} ({exc})",
                             path=path) from None
    return out


def _timecode_fields(value) -> tuple[int, int, int, int]:
    hh, mm, ss, ff = (int(v) for v in str(value).replace(";", ":").split(":"))
    if not (0 <= hh < 24 and 0 <= mm < 60 and 0 <= ss < 60 and 0 <= ff < 100):
        raise ValueError("hours < 24, minutes and seconds < 60, frames < 100")
    return hh, mm, ss, ff


def _bcd(v: int) -> int:
    return ((v // 10) << 4) | (v % 10)


def _oiio_attributes(spec: oiio.ImageSpec, attributes) -> None:
    for name, kind, value in attributes:
        if kind == "m44f":
            spec.attribute(name, oiio.TypeMatrix, value)
        elif kind == "rational":
            spec.attribute(name, oiio.TypeRational, value)
        elif kind == "timecode":
            hh, mm, ss, ff = value
            packed = (_bcd(hh) << 24) | (_bcd(mm) << 16) | (_bcd(ss) << 8) | _bcd(ff)
            spec.attribute("smpte:TimeCode", oiio.TypeTimeCode, (packed, 0))
        elif kind == "chromaticities":
            spec.attribute(name, oiio.TypeDesc("float[8]"), value)
        else:
            spec.attribute(name, value)


def _openexr_attributes(exr, header: dict, attributes) -> None:
    for name, kind, value in attributes:
        if kind == "m44f":
            header[name] = np.asarray(value, np.float32).reshape(4, 4)
        elif kind == "timecode":
            tc = exr.TimeCode()
            tc.hours, tc.minutes, tc.seconds, tc.frame = value
            header[name] = tc
        elif kind == "rational":
            # a Fraction is stored as a rational (a tuple of ints would be a V2i)
            header[name] = fractions.Fraction(*value)
        else:       # chromaticities as 8 floats, str, int, float
            header[name] = value


def _windows(shape, origin, display_window, path) -> tuple[tuple, tuple]:
    """``((x, y, w, h) data window, (x, y, w, h) display window)`` of planes of ``shape``."""
    h, w = shape
    try:
        ox, oy = (int(v) for v in origin)
        display = (ox, oy, w, h) if display_window is None \
            else tuple(int(v) for v in display_window)
    except (TypeError, ValueError):
        raise InputError(f"EXR windows: origin must be (x, y) and display_window "
                         f"(x, y, width, height), got {origin!r}, {display_window!r}",
                         path=path) from None
    if len(display) != 4 or display[2] < 1 or display[3] < 1:
        raise InputError(f"EXR display window must be (x, y, width, height) with a positive "
                         f"size, got {display_window!r}", path=path)
    return (ox, oy, w, h), display


def _exr_spec(width: int, height: int, names: Sequence[str], *, compression: str, half: bool,
              float_channels: Sequence[bool], colorspace: str,
              chromaticities: tuple | None = None, windows=None,
              attributes=()) -> oiio.ImageSpec:
    base = oiio.HALF if half and not all(float_channels) else oiio.FLOAT
    spec = oiio.ImageSpec(width, height, len(names), base)
    if windows is not None:
        (spec.x, spec.y, _w, _h), display = windows
        spec.full_x, spec.full_y, spec.full_width, spec.full_height = display
    spec.channelnames = tuple(names)
    if base == oiio.HALF and any(float_channels):
        spec.channelformats = tuple(oiio.FLOAT if f else oiio.HALF for f in float_channels)
    spec.alpha_channel = names.index("A") if "A" in names else -1
    spec.z_channel = names.index("Z") if "Z" in names else -1
    spec.attribute("compression", compression)
    spec.attribute("oiio:ColorSpace", colorspace)
    if chromaticities is not None:
        spec.attribute("chromaticities", oiio.TypeDesc("float[8]"), tuple(chromaticities))
    # No write-time stamp: a rerun writes the same bytes (resumed runs are
    # checked against uninterrupted ones); the file's mtime says when.
    spec.attribute("DateTime", "")
    _oiio_attributes(spec, attributes)
    return spec


#: Threads OpenEXR compresses one file with (``None``: the cores this
#: process may run on).  A caller that writes several files at once (a pool
#: of frame workers) sets it lower; the bytes written do not depend on it.
EXR_THREADS: int | None = None

_OPENEXR_COMPRESSIONS = {
    "none": "NO_COMPRESSION", "rle": "RLE_COMPRESSION", "zips": "ZIPS_COMPRESSION",
    "zip": "ZIP_COMPRESSION", "piz": "PIZ_COMPRESSION", "pxr24": "PXR24_COMPRESSION",
    "b44": "B44_COMPRESSION", "b44a": "B44A_COMPRESSION", "dwaa": "DWAA_COMPRESSION",
    "dwab": "DWAB_COMPRESSION",
}


@functools.lru_cache(maxsize=1)
def _openexr():
    """The ``OpenEXR`` Python bindings (3.x), or None where they are not installed."""
    try:
        import OpenEXR  # noqa: PLC0415 - only EXR writing needs it
    except ImportError:
        return None
    if not hasattr(OpenEXR, "File"):  # the 1.x/2.x bindings have another API
        return None
    return OpenEXR


def _exr_threads() -> int:
    if EXR_THREADS is not None:
        return max(0, int(EXR_THREADS))
    return available_cores()


def _exr_writer(compression: str, colorspace: str) -> str:
    """``"openexr"`` where the bindings can write this file as OpenImageIO would, else ``"oiio"``.

    The bindings write the whole multichannel frame in one call, half and
    float channels side by side, compressed in OpenEXR's threads: 2-4x
    faster than OpenImageIO's writer for the passes (docs/compositing.md).
    A compression level (``zip:4``) goes through OpenImageIO, which knows
    how to store it.  The colour space is stored as ``colorInteropID`` by
    both (what OpenImageIO reads back as ``oiio:ColorSpace``).
    """
    if _openexr() is None or ":" in compression:
        return "oiio"
    return "openexr"


def _to_half(plane: np.ndarray) -> np.ndarray:
    """A float32 (H, W) plane as a contiguous float16 array, rounded to nearest even.

    The bits of numpy's ``astype(np.float16)`` and of OpenImageIO's
    conversion (-0, subnormals, overflow to inf, NaN stays NaN), about 20
    times faster than numpy's cast, which does not vectorise.
    """
    import cv2  # noqa: PLC0415

    plane = np.asarray(plane, dtype=np.float32)
    if plane.ndim == 2 and plane.shape[0] and plane.shape[1]:
        return cv2.multiply(plane, 1.0, dtype=cv2.CV_16F)
    with np.errstate(over="ignore"):
        return np.ascontiguousarray(plane, dtype=np.float16)


def _from_half(plane: np.ndarray) -> np.ndarray:
    """A float16 (H, W) plane as float32: numpy's values (the conversion is
    exact; only a NaN's payload may differ), about five times faster than
    numpy's cast."""
    import cv2  # noqa: PLC0415

    plane = np.asarray(plane, dtype=np.float16)
    if plane.ndim == 2 and plane.shape[0] and plane.shape[1]:
        return cv2.multiply(plane, 1.0, dtype=cv2.CV_32F)
    return plane.astype(np.float32)


def _write_openexr(path, planes: Sequence[np.ndarray], names: Sequence[str], *,
                   compression: str, half: bool, float_channels: Sequence[bool],
                   colorspace: str, chromaticities: tuple | None = None, windows=None,
                   attributes=()) -> None:
    """Write (H, W) float32 planes as one scanline EXR with the OpenEXR bindings, atomically."""
    exr = _openexr()
    path = os.fspath(path)
    channels = {}
    for name, plane, as_float in zip(names, planes, float_channels):
        if as_float or not half:
            channels[name] = np.ascontiguousarray(plane, dtype=np.float32)
        else:
            channels[name] = _to_half(plane)
    header = {"compression": getattr(exr.Compression, _OPENEXR_COMPRESSIONS[compression]),
              "type": exr.scanlineimage,
              # what OpenImageIO writes for oiio:ColorSpace (and reads back as it)
              "colorInteropID": colorspace}
    if chromaticities is not None:
        header["chromaticities"] = tuple(float(v) for v in chromaticities)
    if windows is not None:
        (dx, dy, dw, dh), (fx, fy, fw, fh) = windows
        header["dataWindow"] = ((dx, dy), (dx + dw - 1, dy + dh - 1))
        header["displayWindow"] = ((fx, fy), (fx + fw - 1, fy + fh - 1))
    _openexr_attributes(exr, header, attributes)
    try:
        with _image_file(path) as tmp, exr.File(header, channels, _exr_threads()) as out, \
                open(tmp, "wb", buffering=1 << 20) as fh:
            # Through a Python file: the bindings' own file writer does
            # not report a failed write (a full disk), Python's does.
            out.write(fh)
    except (RuntimeError, ValueError, TypeError) as exc:
        raise InputError(f"cannot write image: {' '.join(str(exc).split()) or exc}",
                         path=path) from exc


def _convert_planes(planes: Sequence[np.ndarray], names: Sequence[str], src: str,
                    dst: str) -> list[np.ndarray]:
    """Each layer's ``R, G, B`` planes converted from ``src`` to ``dst`` (OCIO)."""
    planes = list(planes)
    index = {n: i for i, n in enumerate(names)}
    for name in names:
        prefix, _, leaf = name.rpartition(".")
        if leaf != "R":
            continue
        dot = f"{prefix}." if prefix else ""
        rgb = [index.get(f"{dot}{c}") for c in "RGB"]
        if None in rgb:
            continue
        out = cm.convert(np.stack([planes[i] for i in rgb], axis=-1), src, dst)
        for k, i in enumerate(rgb):
            planes[i] = np.ascontiguousarray(out[..., k])
    return planes


def write_exr_planes(path, planes: Sequence[np.ndarray], names: Sequence[str], *,
                     compression: str = "zip", half: bool = True, depth_float: bool = True,
                     colorspace: str | None = None, working: str | None = None,
                     origin=(0, 0), display_window=None, attributes=None) -> None:
    """Write (H, W) float32 planes, one per channel name, as one EXR, atomically.

    Colour and alpha are stored as half (``half``), depth channels (``Z``,
    ``*.Z``) as float where ``depth_float``; the whole frame goes to the
    file in one call.  Used by :func:`write_image` and
    :func:`walkswap.io.write_layers`.

    ``colorspace`` is the file's OCIO colour space (default: ``working``,
    else ``lin_rec709_scene``); where ``working`` is given and differs, each
    layer's ``R, G, B`` are converted from it (alpha and depth as they are).
    The file is tagged with the colour space's interop id
    (``colorInteropID``, read as ``oiio:ColorSpace``) and the
    ``chromaticities`` of its primaries where they are known (an explicit
    ``chromaticities`` in ``attributes`` is dropped for them: the tag and
    the primaries always agree).

    ``origin`` is the pixel position ``(x, y)`` of the planes' first pixel
    (the data window's corner) and ``display_window`` ``(x, y, width,
    height)`` the display window (default: the data window), so that a
    plate's overscan is written as it came.  ``attributes`` maps header
    attribute names to values (:data:`EXR_TYPED_ATTRIBUTES` for the
    standard ones with types of their own); both writers store the same
    header types.
    """
    path_s = os.fspath(path)
    comp = _check_compression(compression, path_s)
    cs = colorspace or working or LINEAR_COLORSPACE
    if working is not None and not cm.same_colorspace(working, cs):
        planes = _convert_planes(planes, names, working, cs)
    chroma = cm.chromaticities_of(cs)
    tag = cm.tag_of(cs)
    floats = [bool(depth_float) and _is_depth(n) for n in names]
    windows = None
    if tuple(origin) != (0, 0) or display_window is not None:
        windows = _windows(planes[0].shape, origin, display_window, path_s)
    attrs = [a for a in _exr_attributes(attributes, path_s) if a[0] != "chromaticities"]
    if _exr_writer(comp, tag) == "openexr":
        _write_openexr(path, planes, names, compression=comp, half=half, float_channels=floats,
                       colorspace=tag, chromaticities=chroma, windows=windows, attributes=attrs)
        return
    h, w = planes[0].shape
    pixels = np.stack(planes, axis=-1) if len(planes) > 1 else planes[0][:, :, None]
    spec = _exr_spec(w, h, names, compression=comp, half=half, float_channels=floats,
                     colorspace=tag, chromaticities=chroma, windows=windows, attributes=attrs)
    _write_atomic(path, spec, np.ascontiguousarray(pixels, dtype=np.float32))


def write_exr(path, pixels: np.ndarray, names: Sequence[str], *, compression: str = "zip",
              half: bool = True, depth_float: bool = True, colorspace: str | None = None,
              working: str | None = None, origin=(0, 0), display_window=None,
              attributes=None) -> None:
    """Write a (H, W, C) float32 array as one EXR (see :func:`write_exr_planes`)."""
    write_exr_planes(path, [pixels[:, :, i] for i in range(pixels.shape[2])], names,
                     compression=compression, half=half, depth_float=depth_float,
                     colorspace=colorspace, working=working, origin=origin,
                     display_window=display_window, attributes=attributes)


def _unit(values: np.ndarray) -> np.ndarray:
    """float32 values clipped to 0..1 with NaN as 0: ``clip(nan_to_num(v, nan=0,
    posinf=1, neginf=0), 0, 1)`` in two passes (fmax/fmin take the number
    where the other operand is NaN) instead of nan_to_num's six."""
    out = np.fmax(values, np.float32(0.0))
    return np.fmin(out, np.float32(1.0), out=out)


def _write_png(path, pixels: np.ndarray, names: list[str], *, bit_depth: int,
               colorspace: str | None, working: str | None = None, display: str | None = None,
               view: str | None = None) -> None:
    if bit_depth not in (8, 16):
        raise InputError(f"PNG bit depth must be 8 or 16, got {bit_depth!r}", path=path)
    c = pixels.shape[2]
    if c > 4:
        raise ValueError(f"image: PNG holds at most 4 channels, got {c}")
    rgb = _rgb_channels(names) if c >= 3 else None
    managed = display is not None or view is not None or not cm.is_default(working)
    if managed and rgb == [0, 1, 2]:
        # through OCIO: the working space to the display/view or colour space
        top = (1 << bit_depth) - 1
        codes = np.rint(_unit(pixels) * np.float32(top)).astype(
            np.uint8 if bit_depth == 8 else np.uint16)
        codes[..., :3] = cm.encode_codes(pixels[..., :3], working or LINEAR_COLORSPACE,
                                         colorspace=colorspace, display=display, view=view,
                                         bits=bit_depth)
        _write_png_codes(path, codes, names, tag=cm.display_tag(display, view, colorspace))
        return
    if colorspace is None:
        # A single channel is a matte (data), not light: store it as is and
        # tag it linear, so reading it back does not sRGB-decode it.
        encode = c > 1
        tag = SRGB_COLORSPACE if encode else LINEAR_COLORSPACE
    else:
        encode = _transfer_of(colorspace, 0.0)[0] == "srgb"
        tag = colorspace
    top = (1 << bit_depth) - 1
    dtype = np.uint8 if bit_depth == 8 else np.uint16
    colour = [i for i, n in enumerate(names) if _is_colour(n)] if encode else []
    if len(colour) == c:
        codes = linear_to_srgb_codes(pixels, bit_depth)
    else:
        codes = np.rint(_unit(pixels) * np.float32(top)).astype(dtype)
        for i in colour:
            codes[:, :, i] = linear_to_srgb_codes(pixels[:, :, i], bit_depth)
    _write_png_codes(path, codes, names, tag=tag)


def _png_spec(w: int, h: int, names: list[str], dtype, tag: str) -> oiio.ImageSpec:
    spec = oiio.ImageSpec(w, h, len(names), oiio.UINT8 if dtype == np.uint8 else oiio.UINT16)
    spec.channelnames = tuple(names)
    spec.alpha_channel = next((i for i, n in enumerate(names) if _is_alpha(n)), -1)
    spec.attribute("oiio:ColorSpace", tag)
    # PNG alpha is straight; the values are written as given, not un-premultiplied.
    spec.attribute("oiio:UnassociatedAlpha", 1)
    spec.attribute("png:compressionLevel", PNG_COMPRESSION_LEVEL)
    spec.attribute("png:filter", _PNG_FILTER_SUB)
    return spec


def _write_png_codes(path, codes: np.ndarray, names: list[str], *, tag: str) -> None:
    h, w = codes.shape[:2]
    if codes.dtype == np.uint8 and names == ["R", "G", "B"]:
        _write_rgb8_png(path, codes, tag)
        return
    _write_atomic(path, _png_spec(w, h, names, codes.dtype, tag), codes)


def _png_chunks(data: bytes) -> list[tuple[bytes, bytes]]:
    """A PNG file's chunks, ``(type, whole chunk's bytes)`` in order."""
    import struct

    out, i = [], 8
    while i + 8 <= len(data):
        (n,) = struct.unpack(">I", data[i:i + 4])
        out.append((data[i + 4:i + 8], data[i:i + 12 + n]))
        i += 12 + n
    return out


@functools.lru_cache(maxsize=8)
def _png_tag_chunks(tag: str) -> bytes:
    """The chunks OpenImageIO writes between IHDR and the pixels for an RGB PNG
    tagged ``tag`` (``sRGB``, ``gAMA``, ``cHRM``... as its writer sets them)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        probe = os.path.join(tmp, "tag.png")
        _write_atomic(probe, _png_spec(1, 1, ["R", "G", "B"], np.uint8, tag),
                      np.zeros((1, 1, 3), np.uint8))
        with open(probe, "rb") as fh:
            chunks = _png_chunks(fh.read())
    return b"".join(raw for kind, raw in chunks if kind not in (b"IHDR", b"IDAT", b"IEND"))


def _write_rgb8_png(path, codes: np.ndarray, tag: str) -> None:
    """An 8-bit RGB PNG (a composite, a QC image), atomically: zlib's Huffman-only
    coding of the SUB filter's residues, with OpenImageIO's colour chunks.

    For a photographic frame (grain, noise) that finds almost no repeated
    strings for deflate's matching to use: on a 1280x720 composite of
    bench_run's shot, median 65 ms against 78 ms for OpenImageIO's writer
    (deflate level 1, the best it offers), and 15 % smaller (docs/sequences.md).
    The pixels and the tags read back as OpenImageIO's file's.
    """
    import cv2  # noqa: PLC0415

    path = os.fspath(path)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(codes, cv2.COLOR_RGB2BGR), [
        cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_STRATEGY,
        cv2.IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv2.IMWRITE_PNG_FILTER,
        cv2.IMWRITE_PNG_FILTER_SUB])
    if not ok:
        raise InputError("cannot write image: the PNG encoder failed", path=path)
    data = memoryview(buf).cast("B")
    head = 8 + 25                       # the signature and IHDR (13 bytes of data)
    if bytes(data[12:16]) != b"IHDR" or bytes(data[8:12]) != b"\x00\x00\x00\x0d":
        raise InputError("cannot write image: the PNG encoder wrote no header", path=path)
    tags = _png_tag_chunks(tag)
    with _image_file(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data[:head])
        fh.write(tags)
        fh.write(data[head:])


def write_srgb_png(path, codes: np.ndarray) -> None:
    """Write (H, W, 3) uint8 sRGB codes as an 8-bit RGB PNG, atomically.

    The file :func:`write_image` writes of linear RGB whose codes
    (:func:`walkswap.io.color.linear_to_srgb_codes`) these are, byte for
    byte: for a caller that needs the codes anyway (the composite's
    preview movie) and so encodes once.
    """
    codes = np.asarray(codes)
    if codes.dtype != np.uint8 or codes.ndim != 3 or codes.shape[2] != 3:
        raise ValueError(f"codes: expected (H, W, 3) uint8, got {codes.dtype} {codes.shape}")
    _write_png_codes(os.fspath(path), np.ascontiguousarray(codes), ["R", "G", "B"],
                     tag=SRGB_COLORSPACE)


def write_image(path, image: np.ndarray, *, channels: Sequence[str] | None = None,
                bit_depth: int = 8, compression: str = "zip", half: bool = True,
                colorspace: str | None = None, working: str | None = None,
                display: str | None = None, view: str | None = None, origin=(0, 0),
                display_window=None, attributes=None) -> None:
    """Write one image atomically as EXR or PNG.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; ``.exr`` or ``.png``.  The image is written to a
        temporary name beside it and renamed into place.
    image : (H, W) or (H, W, C) ndarray
        Scene-linear float values; bool (0/1) or uint8 (0-255, divided by
        255) are accepted for mattes.
    channels : sequence of str, optional
        Channel names; default ``Y`` / ``Y,A`` / ``R,G,B`` / ``R,G,B,A`` for
        1-4 channels.  A channel named ``A`` (or ``*.A``) is alpha.
    bit_depth : {8, 16}
        PNG only.
    compression : str
        EXR only: one of :data:`EXR_COMPRESSIONS`, optionally ``name:level``.
    half : bool
        EXR only: half (default) or full float; channels named ``Z`` are
        always float.
    colorspace : str, optional
        ``oiio:ColorSpace`` to tag the file with.  Default: ``lin_rec709_scene``
        for EXR and single-channel PNG (mattes are data, stored unencoded),
        ``srgb_rec709_scene`` for colour PNG, whose colour channels (not alpha)
        are sRGB-encoded.  A PNG tagged with a non-sRGB space is written with
        the values as given, unless ``working``, ``display`` or ``view`` is
        given.
    working : str, optional
        The OCIO working space the pixels are in (default
        ``lin_rec709_scene``).  EXR: converted into ``colorspace`` (default
        the working space).  PNG: encoded into ``colorspace`` (default
        sRGB-encoded Rec.709) or through ``display``/``view``.
    display, view : str, optional
        PNG only: an OCIO display and view to encode the colour for (either
        may be left out: the config's default); the file is tagged with the
        display's colour space.
    origin, display_window, attributes
        EXR only: the data window's corner, the display window and header
        attributes (see :func:`write_exr_planes`).

    Raises
    ------
    InputError
        Unsupported format, unknown compression or bit depth, missing or
        unwritable directory, or a failed write (OpenImageIO's message).  No
        target or temporary file is left behind.
    """
    path = os.fspath(path)
    pixels = _as_hwc(image)
    names = _channel_names(channels, pixels.shape[2])
    ext = os.path.splitext(path)[1].lower()
    if ext == ".exr":
        write_exr(path, pixels, names, compression=compression, half=bool(half),
                  colorspace=colorspace, working=working, origin=origin,
                  display_window=display_window, attributes=attributes)
    elif ext == ".png":
        _write_png(path, pixels, names, bit_depth=bit_depth, colorspace=colorspace,
                   working=working, display=display, view=view)
    else:
        raise InputError(f"unsupported output format {ext or '(none)'!r}; use .exr or .png",
                         path=path)
