"""Helpers for the I/O tests: reference formulas and files made by writers other than walkswap."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import OpenImageIO as oiio


def srgb_decode_reference(code, top):
    """The sRGB EOTF written out independently of walkswap.io.color (float64)."""
    v = np.asarray(code, dtype=np.float64) / top
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def srgb_encode_reference(lin):
    lin = np.clip(np.asarray(lin, dtype=np.float64), 0.0, 1.0)
    return np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1 / 2.4) - 0.055)


def write_codes_cv2(path: Path, rgb_codes: np.ndarray) -> None:
    """Write integer RGB(A) code values with OpenCV (which wants BGR order)."""
    arr = np.asarray(rgb_codes)
    if arr.ndim == 3 and arr.shape[2] >= 3:
        arr = np.concatenate([arr[:, :, 2::-1], arr[:, :, 3:]], axis=2)
    assert cv2.imwrite(str(path), arr), path


def write_exr_oiio(path: Path, pixels: np.ndarray, names, fmt=oiio.HALF) -> None:
    """Write an EXR straight through OpenImageIO (bypassing walkswap)."""
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    spec.channelnames = tuple(names)
    out = oiio.ImageOutput.create(str(path))
    assert out is not None
    assert out.open(str(path), spec), out.geterror()
    assert out.write_image(pixels), out.geterror()
    assert out.close()


def gradient(h: int = 12, w: int = 16, c: int = 3) -> np.ndarray:
    """A smooth float32 image in (0, 1) with different values per channel."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    chans = [(xx / w * 0.8 + 0.1) * (0.5 + 0.5 * k / max(c, 1)) + yy / h * 0.05 * k
             for k in range(c)]
    return np.clip(np.stack(chans, axis=-1), 0.0, 1.0).astype(np.float32)
