"""Compiled (numba) scoring loop of :class:`walkswap.body.raster.SilhouetteRasterizer`.

Imported on the first score, never at ``import walkswap``, and compiled once
(``cache=True`` keeps the machine code beside this file, or in numba's user
cache where that is read-only).  The rasterizer falls back to its numpy path
(:func:`walkswap.body.raster.row_spans` and :func:`walkswap.body.raster.span_counts`)
where numba is missing or ``WALKSWAP_NO_JIT=1``; the two give the same
counts (the tests compare them).

The rule is the numpy path's: a pixel of row ``y`` belongs to a convex
outline where its centre ``(x, y)`` lies in the outline's span
``[left, right)`` on that row, the span's ends being the crossings of the
edges that the row meets (an edge from ``ya`` to ``yb`` meets the rows
``min ≤ y < max``).  The crossing is computed with the same float64
operations in the same order as numpy does (no fused multiply-adds: numba
without ``fastmath`` rounds each product and sum), and a minimum or maximum
does not depend on the order it is taken in, so the spans are the same
integers on both paths.  The union of a candidate's outlines is counted row
by row: its spans sorted by their first column, each counting only past the
columns the earlier ones covered.  No image buffer is drawn.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["score"]


@numba.njit(cache=True, nogil=True, inline="always")
def _column(x, w):
    # ceil(clip(x, -1, w + 1)), the first pixel centre at or right of x
    if x < -1.0:
        x = -1.0
    elif x > w + 1.0:
        x = w + 1.0
    return int(np.ceil(x))


@numba.njit(cache=True, nogil=True)
def score(polys, skip, which, mattes, out):
    """Model area and overlap of each candidate's silhouette against its matte.

    Parameters
    ----------
    polys : (K, P, V, 2) float64 ndarray
        P convex outlines of V vertices per candidate, pixel coordinates
        (pixel centres on integers), finite for every candidate not skipped.
    skip : (K,) bool ndarray
        Candidates that draw nothing (part of the body behind the camera).
    which : (K,) int64 ndarray
        Index into ``mattes`` of each candidate's matte.
    mattes : (N, h, w) uint8 ndarray
        0 or 1.
    out : (K, 3) int64 ndarray
        Column 0 receives ``|S∩M|`` and column 2 ``|M|``; column 1 is left
        alone.
    """
    k_all, p_all, v_all = polys.shape[0], polys.shape[1], polys.shape[2]
    h, w = mattes.shape[1], mattes.shape[2]
    left = np.empty(h)
    right = np.empty(h)
    count = np.zeros(h, np.int64)        # spans on each row so far
    a = np.empty((h, p_all), np.int64)   # their first and last columns, sorted by the first
    b = np.empty((h, p_all), np.int64)
    for k in range(k_all):
        if skip[k]:
            out[k, 0] = 0
            out[k, 2] = 0
            continue
        m = mattes[which[k]]
        y_first, y_last = h, -1
        for p in range(p_all):
            # the rows of the outline: ceil(min y) .. ceil(max y) - 1, in the image
            ymin, ymax = polys[k, p, 0, 1], polys[k, p, 0, 1]
            for v in range(1, v_all):
                yv = polys[k, p, v, 1]
                ymin = min(ymin, yv)
                ymax = max(ymax, yv)
            lo = max(np.ceil(ymin), 0.0)
            hi = min(np.ceil(ymax) - 1.0, h - 1.0)
            if hi < lo:
                continue
            r_lo, r_hi = int(lo), int(hi)
            for y in range(r_lo, r_hi + 1):
                left[y] = np.inf
                right[y] = -np.inf
            # rows new to this candidate start with no spans (a gap between
            # outlines included)
            if y_last < 0:
                y_first, y_last = r_lo, r_lo - 1
            for y in range(r_lo, y_first):
                count[y] = 0
            for y in range(y_last + 1, r_hi + 1):
                count[y] = 0
            y_first = min(y_first, r_lo)
            y_last = max(y_last, r_hi)
            for v in range(v_all):
                xa, ya = polys[k, p, v, 0], polys[k, p, v, 1]
                u = v + 1 if v + 1 < v_all else 0
                xb, yb = polys[k, p, u, 0], polys[k, p, u, 1]
                e_lo = max(np.ceil(min(ya, yb)), lo)
                e_hi = min(np.ceil(max(ya, yb)) - 1.0, hi)
                for y in range(int(e_lo), int(e_hi) + 1):
                    x = xa + (y - ya) * (xb - xa) / (yb - ya)
                    if x < left[y]:
                        left[y] = x
                    if x > right[y]:
                        right[y] = x
            for y in range(r_lo, r_hi + 1):
                c0 = max(_column(left[y], w), 0)
                c1 = min(_column(right[y], w) - 1, w - 1)
                if c1 >= c0:
                    # insertion sort by the first column
                    j = count[y]
                    while j > 0 and a[y, j - 1] > c0:
                        a[y, j] = a[y, j - 1]
                        b[y, j] = b[y, j - 1]
                        j -= 1
                    a[y, j] = c0
                    b[y, j] = c1
                    count[y] += 1
        area = 0
        overlap = 0
        for y in range(y_first, y_last + 1):
            end = -1
            row = m[y]
            for j in range(count[y]):
                c0 = max(a[y, j], end + 1)
                c1 = b[y, j]
                if c1 >= c0:
                    area += c1 - c0 + 1
                    for x in range(c0, c1 + 1):
                        overlap += row[x]
                    end = c1
        out[k, 0] = overlap
        out[k, 2] = area
