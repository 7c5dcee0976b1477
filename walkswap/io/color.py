"""sRGB transfer functions and the lookup tables used to decode integer images.

walkswap works in scene-linear Rec.709 by default; 8/16-bit files (PNG,
TIFF, JPEG, movies) hold sRGB-encoded code values.  Other colour spaces go
through OpenColorIO (:mod:`walkswap.io.colour_management`); these exact
curves stay the path for the default case.  The functions here are
the exact piecewise sRGB curves of IEC 61966-2-1 (not the 2.2 power
approximation).
"""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "srgb_to_linear",
    "linear_to_srgb",
    "srgb_decode_lut",
    "linear_to_srgb_codes",
    "LINEAR_COLORSPACE",
    "SRGB_COLORSPACE",
]

#: OpenImageIO 3 colour interop ids written as ``oiio:ColorSpace``.
LINEAR_COLORSPACE = "lin_rec709_scene"
SRGB_COLORSPACE = "srgb_rec709_scene"

# Breakpoints of the piecewise sRGB curve (IEC 61966-2-1).
_DECODE_KNEE = 0.04045
_ENCODE_KNEE = 0.0031308


def _as_float(x) -> np.ndarray:
    x = np.asarray(x)
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    return x


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """Decode sRGB-encoded values to linear light (the sRGB EOTF).

    Parameters
    ----------
    x : ndarray
        Encoded values, nominally in [0, 1]; any shape.  Values below 0
        follow the linear segment, values above 1 the power segment.

    Returns
    -------
    ndarray
        Linear values, same shape; float32 stays float32, other input
        becomes float64.
    """
    x = _as_float(x)
    lin = x / 12.92
    # np.maximum keeps the power branch away from negative bases (NaN warnings).
    pw = ((np.maximum(x, _DECODE_KNEE) + 0.055) / 1.055) ** 2.4
    return np.where(x <= _DECODE_KNEE, lin, pw).astype(x.dtype, copy=False)


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """Encode linear values with the sRGB inverse EOTF.

    Parameters
    ----------
    x : ndarray
        Linear values, nominally in [0, 1]; any shape.

    Returns
    -------
    ndarray
        Encoded values, same shape and float dtype rules as
        :func:`srgb_to_linear`.
    """
    x = _as_float(x)
    lin = x * 12.92
    pw = 1.055 * np.maximum(x, _ENCODE_KNEE) ** (1.0 / 2.4) - 0.055
    return np.where(x <= _ENCODE_KNEE, lin, pw).astype(x.dtype, copy=False)


@functools.lru_cache(maxsize=4)
def srgb_decode_lut(bits: int) -> np.ndarray:
    """Lookup table from ``bits``-bit sRGB code values to linear float32.

    Parameters
    ----------
    bits : {8, 16}
        Bit depth of the code values.

    Returns
    -------
    (2**bits,) float32 ndarray
        Read-only; ``lut[code]`` is the linear value of ``code``.
    """
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits!r}")
    top = (1 << bits) - 1
    lut = srgb_to_linear(np.arange(top + 1, dtype=np.float64) / top).astype(np.float32)
    lut.setflags(write=False)
    return lut


@functools.lru_cache(maxsize=8)
def gamma_decode_lut(bits: int, gamma: float) -> np.ndarray:
    """Lookup table for a pure power-law encoding (``linear = code**gamma``)."""
    top = (1 << bits) - 1
    lut = ((np.arange(top + 1, dtype=np.float64) / top) ** gamma).astype(np.float32)
    lut.setflags(write=False)
    return lut


_ENCODE_BINS = 1 << 16


@functools.lru_cache(maxsize=1)
def _srgb8_encode_tables() -> tuple[np.ndarray, np.ndarray]:
    """8-bit codes at the two ends of each of ``_ENCODE_BINS`` bins of [0, 1]."""
    edges = np.arange(_ENCODE_BINS + 1, dtype=np.float64) / _ENCODE_BINS
    codes = np.rint(linear_to_srgb(edges) * 255.0).astype(np.uint8)
    return codes[:-1], codes[1:]


def linear_to_srgb_codes(x: np.ndarray, bits: int) -> np.ndarray:
    """Quantise linear values to ``bits``-bit sRGB code values.

    Exactly ``rint(linear_to_srgb(clip(x, 0, 1)) * (2**bits - 1))`` (NaN to
    0), computed in float64.  For 8 bits a bin table settles almost every
    pixel without a power function; only pixels in the bins a code boundary
    falls into (about 0.4 %) are evaluated exactly, which makes writing a PNG
    frame about ten times faster.

    Parameters
    ----------
    x : ndarray
        Linear values, any shape.
    bits : {8, 16}

    Returns
    -------
    ndarray of uint8 (8 bits) or uint16 (16 bits), same shape as ``x``.
    """
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits!r}")
    v = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float32), nan=0.0), 0.0, 1.0)
    if bits == 16:
        return np.rint(linear_to_srgb(v.astype(np.float64)) * 65535.0).astype(np.uint16)
    lo, hi = _srgb8_encode_tables()
    idx = np.minimum((v * np.float32(_ENCODE_BINS)).astype(np.int32), _ENCODE_BINS - 1)
    codes = lo[idx]
    ambiguous = lo[idx] != hi[idx]
    if ambiguous.any():
        exact = linear_to_srgb(v[ambiguous].astype(np.float64)) * 255.0
        codes[ambiguous] = np.rint(exact).astype(np.uint8)
    return codes
