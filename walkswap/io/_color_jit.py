"""Compiled (numba) 8-bit sRGB encoding of :func:`walkswap.io.color.linear_to_srgb_codes`.

Imported on the first encoding, never at ``import walkswap``, and compiled
once (``cache=True``).  The numpy path makes five passes over the values
(``fmax``, two table gathers, a compare, an add); this is one, with the same
tables and the same rule, so the same codes (the tests compare them):
a value that is not above zero (negative, either zero, NaN) is code 0, any
other value with bit pattern ``u`` has the code ``codes[u >> 16] +
(u >= thresholds[u >> 16])`` (+inf and everything from 1 up are 255).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["srgb8_codes"]


@numba.njit(cache=True, nogil=True)
def srgb8_codes(values, bits, codes, thresholds, out):
    """``out[i, j]`` = the 8-bit sRGB code of ``values[i, j]`` (2-D float32, any
    strides; ``bits`` its uint32 view), by the tables of
    ``walkswap.io.color._srgb8_encode_tables``."""
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if values[i, j] > np.float32(0.0):
                u = bits[i, j]
                b = u >> np.uint32(16)
                out[i, j] = codes[b] + np.uint8(1 if u >= thresholds[b] else 0)
            else:
                out[i, j] = 0
