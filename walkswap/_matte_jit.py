"""Compiled (numba) loops of the adaptive matte's per-pixel front end.

Imported on the first adaptive matte, never at ``import walkswap``, and
compiled once (``cache=True`` keeps the machine code beside this file, or
in numba's user cache where that is read-only).  :class:`walkswap.matte.MatteState`
falls back to its numpy path where numba is missing or ``WALKSWAP_NO_JIT=1``;
the two give the same bits (the tests compare them).

The numpy path makes about twenty passes over the frame's ``H*W*3`` values
before any decision (the perceptual curve of frame and gain-corrected plate,
the curve's slope there, the noise carried through the gain, the difference
and its ratio to the noise), each bound by memory bandwidth.  Here each
channel plane goes through three loops that LLVM turns into SIMD code (a
loop reading more than two arrays is not vectorised: numba's arrays may
alias, and LLVM gives up on the run-time checks; the summaries over the
channels read their three planes from one (3, H*W) array), with every float32
operation of the numpy path in the same order and numpy's NaN rules
(``np.maximum`` keeps a NaN; ``nan_to_num`` maps NaN and +inf to 0 and -inf
to the most negative float32).  No fused multiply-adds: numpy rounds the
product and the sum separately, and numba without ``fastmath`` does too.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["abs_max", "difference", "noise", "ratio", "rms_abs_max"]

_ZERO = np.float32(0.0)
_INF = np.float32(np.inf)
_NEG_MAX = np.float32(np.finfo(np.float32).min)


@numba.njit(cache=True, nogil=True, inline="always")
def _npmax(a, b):
    # np.maximum(a, b): a NaN on either side is the result.
    return a if (a != a or a >= b) else b


@numba.njit(cache=True, nogil=True, inline="always")
def _clean(x):
    # np.nan_to_num(x, nan=0.0, posinf=0.0): -inf becomes the most negative float32.
    y = _ZERO if (x != x or x == _INF) else x
    return _NEG_MAX if y == -_INF else y


@numba.njit(cache=True, nogil=True, error_model="numpy")
def difference(frame, plate, gain, offset, toe, toe_root, scale, out):
    """``out = p(nan_to_num(frame)) - p(plate * gain + offset)``, one channel plane.

    ``p`` is :func:`walkswap.matte.perceptual` with its constants ``toe``,
    ``toe_root`` and ``scale`` (float32).
    """
    for j in range(frame.size):
        x = _clean(frame[j])
        t = x if x > _ZERO else _ZERO
        pf = (np.sqrt(t + toe) - toe_root) * scale
        pl = plate[j] * gain + offset
        out[j] = pf - (np.sqrt(_npmax(pl, _ZERO) + toe) - toe_root) * scale


@numba.njit(cache=True, nogil=True, error_model="numpy")
def noise(sigma_p, plate, gain, offset, toe, half_scale, out):
    """``out = sigma_p * gain * slope(plate * gain + offset)``, one channel plane
    (the numerator of the noise carried through the gain; ``slope`` is
    :func:`walkswap.matte._slope`, ``half_scale`` its constant)."""
    for j in range(sigma_p.size):
        pl = plate[j] * gain + offset
        out[j] = sigma_p[j] * gain * (half_scale / np.sqrt(_npmax(pl, _ZERO) + toe))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def ratio(num, den, floor, out):
    """``out = max(num / den, floor)`` (np.maximum's NaN rule); ``floor`` None-like
    values are not allowed: pass the noise floor, or -inf for a plain ratio."""
    for j in range(num.size):
        out[j] = _npmax(num[j] / den[j], floor)


@numba.njit(cache=True, nogil=True, inline="always")
def _abs_max3(a, b, c):
    # np.maximum(np.maximum(|a|, |b|), |c|) with np.maximum's NaN rule
    return _npmax(_npmax(abs(a), abs(b)), abs(c))


@numba.njit(cache=True, nogil=True, error_model="numpy")
def rms_abs_max(x, rms, big):
    """Over the channels of ``x`` (3, N): ``rms`` = :func:`walkswap.matte._rms3`
    (the squares summed in channel order, then / 3, then the root) and
    ``big`` = :func:`walkswap.matte._max3` of ``|x|``, in one pass."""
    three = np.float32(3.0)
    for j in range(x.shape[1]):
        a, b, c = x[0, j], x[1, j], x[2, j]
        s = a * a
        s += b * b
        s += c * c
        rms[j] = np.sqrt(s / three)
        big[j] = _abs_max3(a, b, c)


@numba.njit(cache=True, nogil=True, error_model="numpy")
def abs_max(x, big):
    """``big`` = :func:`walkswap.matte._max3` of ``|x|`` over the channels of ``x`` (3, N)."""
    for j in range(x.shape[1]):
        big[j] = _abs_max3(x[0, j], x[1, j], x[2, j])
