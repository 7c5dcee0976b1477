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
import sys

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


#: The 8-bit encoder's table is indexed by the upper 16 bits of a float32
#: in 0..1 (sign, exponent and 7 mantissa bits: a bin of 65536 consecutive
#: floats); no bin holds more than one code boundary (checked when built).
_ENCODE_SHIFT = 16
_LITTLE_ENDIAN = sys.byteorder == "little"


def _srgb8_code(bits: np.ndarray) -> np.ndarray:
    """The exact 8-bit code of float32 values given by their bit patterns."""
    v = np.asarray(bits, np.uint32).view(np.float32).astype(np.float64)
    return np.rint(linear_to_srgb(v) * 255.0).astype(np.int64)


@functools.lru_cache(maxsize=1)
def _srgb8_encode_tables() -> tuple[np.ndarray, np.ndarray]:
    """The bins' first codes and their boundaries: ``(codes, thresholds)``.

    A float32 ``v >= 0`` (or -0.0) with bit pattern ``u`` and bin ``b = u >>
    16`` has the code ``codes[b] + (u >= thresholds[b])``: ``thresholds[b]``
    is the bit pattern of the smallest float of the bin with the next code
    (found by bisection over the float32 bit patterns, which are ordered as
    the non-negative values are), or ``0xFFFFFFFF`` where the whole bin has
    one code.
    """
    one = int(np.float32(1.0).view(np.uint32))
    ks = np.arange(1, 256)
    # bisection, all codes at once: the smallest pattern whose code is >= k
    lo = np.zeros(ks.size, np.int64)
    hi = np.full(ks.size, one, np.int64)
    while np.any(lo < hi):
        mid = (lo + hi) // 2
        ge = _srgb8_code(mid.astype(np.uint32)) >= ks
        hi = np.where(ge, mid, hi)
        lo = np.where(ge, lo, mid + 1)
    first = lo.astype(np.uint32)                 # first[k - 1]: where code k starts
    last = one >> _ENCODE_SHIFT                  # the bin of 1.0
    starts = np.arange(last + 1, dtype=np.int64) << _ENCODE_SHIFT
    ends = np.minimum(starts + (1 << _ENCODE_SHIFT) - 1, one)
    start_codes = np.searchsorted(first, starts, side="right")
    end_codes = np.searchsorted(first, ends, side="right")
    if np.any(end_codes - start_codes > 1):      # pragma: no cover - a property of sRGB
        raise AssertionError("an sRGB encoding bin holds two code boundaries")
    # every upper half-word has an entry: above 1 (to +inf) code 255, and
    # the sign bit (-0.0, which fmax may return) code 0
    codes = np.zeros(1 << 16, np.int64)
    codes[:last + 1] = start_codes
    codes[last + 1:0x8000] = 255
    thresholds = np.full(1 << 16, 0xFFFFFFFF, np.uint32)
    split = np.flatnonzero(end_codes > start_codes)
    thresholds[split] = first[start_codes[split]]
    codes = codes.astype(np.uint8)
    codes.setflags(write=False)
    thresholds.setflags(write=False)
    return codes, thresholds


@functools.lru_cache(maxsize=1)
def _load_jit():
    """The compiled encoder (:mod:`walkswap.io._color_jit`), or None (numba
    missing or failing, or ``WALKSWAP_NO_JIT=1``: see :mod:`walkswap._jit`)."""
    from walkswap import _jit  # noqa: PLC0415

    return _jit.load("walkswap.io._color_jit")


def linear_to_srgb_codes(x: np.ndarray, bits: int) -> np.ndarray:
    """Quantise linear values to ``bits``-bit sRGB code values.

    Exactly ``rint(linear_to_srgb(clip(x, 0, 1)) * (2**bits - 1))`` (NaN to
    0), computed in float64.  For 8 bits no power function is evaluated per
    pixel: the float32 value's bit pattern is looked up in a table of code
    boundaries (:func:`_srgb8_encode_tables`), the same codes for about a
    fifth of the time of the curve; in one compiled pass where numba is
    there (:mod:`walkswap.io._color_jit`, about 4x faster again, 5 ms for a
    1280x720 RGB frame).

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
    x = np.asarray(x, dtype=np.float32)
    if bits == 16:
        v = np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0)
        return np.rint(linear_to_srgb(v.astype(np.float64)) * 65535.0).astype(np.uint16)
    codes, thresholds = _srgb8_encode_tables()
    jit = _load_jit()
    if jit is not None and x.size:
        # one compiled pass, the same codes (walkswap.io._color_jit); rows of
        # the last axis, a view where the strides allow (an image's RGB of RGBA)
        rows = x.reshape(-1, x.shape[-1] if x.ndim else 1)
        out = np.empty(rows.shape, np.uint8)
        jit.srgb8_codes(rows, rows.view(np.uint32), codes, thresholds, out)
        return out.reshape(x.shape)
    # fmax takes the number where the other operand is NaN: NaN -> 0 (as
    # nan_to_num), negative -> 0; above 1 and +inf are code 255 in the table
    v = np.fmax(x, np.float32(0.0)).reshape(-1)
    u = v.view(np.uint32)
    if _LITTLE_ENDIAN:
        high = v.view(np.uint16)[1::2]           # the upper half of each float: no shift
    else:                                        # pragma: no cover
        high = (u >> _ENCODE_SHIFT).astype(np.uint16)
    out = np.take(codes, high)
    out += u >= np.take(thresholds, high)
    out = out.reshape(x.shape)
    return out
