"""Compiled (numba) kernels of the histogram models.

Imported only when a histogram plate is built (never at ``import walkswap``)
and compiled once: ``cache=True`` keeps the machine code beside this file
(or in numba's user cache where that is read-only), so a rerun loads it
instead of compiling.  :mod:`walkswap.background.histogram` falls back to
its numpy path where numba is missing or its quantiser disagrees with the
numpy one; both give the same plate (the tests compare them).

Per frame the model makes one fused pass per stage:

* :func:`quantise` (pass 0): bin of every value, into the batch buffer;
* :func:`count` (pass 0, per batch): stripe by stripe, every frame of the
  batch tests its values against their two hot bins and counts the hits;
  a sample outside both (the walker, noise tails) increments its histogram
  cell, and if that bin now outnumbers the weaker hot bin the two swap.  So
  the hot bins stay two fullest bins without re-heating, and the counts are
  exact.  A stripe's histogram rows stay in cache over the batch; counting
  each frame over the whole histogram instead measured about twice as slow
  (every miss a random access into a ~180 MB array at 720p);
* :func:`accumulate` (pass 1): quantise again, and add the samples that fall
  in their chosen bin to the per-value sum (the same float32 additions, in
  the same order, as the numpy path makes, so the same bits).

State per value ``i`` (a pixel's channel, ``H*W*3`` of them) is the numpy
path's: ``hot1[i], hot2[i]`` the hot bins, ``held1[i], held2[i]`` their
counts, ``counts[i]`` the histogram row with 0 at the hot bins.  Another
per-value statistic of the chosen bin (a sum of squares for a noise
estimate, say) is one more accumulator array in :func:`accumulate`.

Every kernel takes flat, C-contiguous arrays and loops over slices of them:
numba vectorises those loops (indexing the whole arrays with an offset
measured five times slower).
"""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

__all__ = ["quantise", "init_hot", "count", "winner_counts", "accumulate"]

_ZERO = np.float32(0.0)
_HALF = np.float32(-0.5)


@intrinsic
def _fma32(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's fma, a vfmadd where the CPU has one)."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        f32 = ir.FloatType()
        fn = cgutils.get_or_insert_function(builder.module,
                                            ir.FunctionType(f32, [f32, f32, f32]),
                                            "llvm.fma.f32")
        return builder.call(fn, args)

    return sig, codegen


@numba.njit(cache=True, nogil=True, inline="always")
def _bin(v, alpha, ftop):
    # The numpy path's quantiser (cv2.max, cv2.sqrt, cv2.convertScaleAbs with
    # beta -0.5, cv2.min) written out: rint(|sqrt(max(v, 0)) * alpha - 0.5|),
    # at most the top bin, with the multiply-add fused as cv2's vector loop
    # fuses it.  NaN fails ``v > 0`` and lands in bin 0, as in that loop.
    # The model checks that both agree around every bin edge before it uses
    # this one.
    t = v if v > _ZERO else _ZERO
    return np.uint8(min(np.rint(np.abs(_fma32(np.sqrt(t), alpha, _HALF))), ftop))


@numba.njit(cache=True, nogil=True)
def quantise(x, out, alpha, top):
    """Bin of every value of ``x`` (float32) into ``out`` (uint8)."""
    ftop = np.float32(top)
    for j in range(x.size):
        out[j] = _bin(x[j], alpha, ftop)


@numba.njit(cache=True, nogil=True)
def init_hot(x, q, hot1, hot2, alpha, top):
    """Hot bins from the first frame: its bin, and the neighbour it leans to."""
    for j in range(x.size):
        v = x[j]
        t = v if v > _ZERO else _ZERO
        b = np.int64(q[j])
        up = np.sqrt(t) * alpha - b >= 0.5
        hot1[j] = b
        if (up and b < top) or b == 0:
            hot2[j] = b + 1
        else:
            hot2[j] = b - 1


@numba.njit(cache=True, nogil=True)
def count(batch, nframes, start, stop, hot1, hot2, held1, held2, counts, stripe):
    """Count values ``[start, stop)`` of ``batch[:nframes]`` (frames x values, bins).

    ``hot1``, ``hot2``, ``held1``, ``held2`` (values) and ``counts`` (values x
    bins) are the whole state; ``stripe`` values are counted over every frame
    of the batch before the next ones, so that their rows stay in cache.
    """
    mark = np.zeros((stripe + 15) // 8 * 8, np.uint8)
    words = mark.view(np.uint64)
    for s in range(start, stop, stripe):
        e = min(stop, s + stripe)
        m = e - s
        h1 = hot1[s:e]
        h2 = hot2[s:e]
        c1 = held1[s:e]
        c2 = held2[s:e]
        rows = counts[s:e]
        for k in range(nframes):
            qs = batch[k, s:e]
            bad = np.uint8(0)
            for j in range(m):
                q = qs[j]
                a1 = np.uint8(q == h1[j])
                a2 = np.uint8(q == h2[j])
                c1[j] += a1
                c2[j] += a2
                b = np.uint8(1) ^ (a1 | a2)
                mark[j] = b
                bad |= b
            if bad == 0:
                continue
            # the misses, a few per cent: skip eight clean values at a time
            for w in range((m + 7) // 8):
                if words[w] == 0:
                    continue
                for j in range(8 * w, min(8 * w + 8, m)):
                    if mark[j] == 0:
                        continue
                    q = qs[j]
                    c = rows[j, q] + 1
                    if c1[j] < c2[j]:
                        if c > c1[j]:
                            rows[j, h1[j]] = c1[j]
                            rows[j, q] = 0
                            h1[j] = q
                            c1[j] = c
                            continue
                    elif c > c2[j]:
                        rows[j, h2[j]] = c2[j]
                        rows[j, q] = 0
                        h2[j] = q
                        c2[j] = c
                        continue
                    rows[j, q] = c


@numba.njit(cache=True, nogil=True)
def winner_counts(winner, hot1, hot2, held1, held2, counts, out):
    """How many samples each value's chosen bin holds (uint16 ``out``)."""
    for j in range(winner.size):
        w = winner[j]
        if w == hot1[j]:
            out[j] = held1[j]
        elif w == hot2[j]:
            out[j] = held2[j]
        else:
            out[j] = counts[j, w]


@numba.njit(cache=True, nogil=True)
def accumulate(x, winner, sums, taken, alpha, top):
    """Pass 1: add every sample that falls in its chosen bin to ``sums``.

    ``taken`` starts as the chosen bins' counts; a NaN sample was counted
    (in bin 0) but is not averaged, so it is taken off again.
    """
    ftop = np.float32(top)
    nan = False
    for j in range(x.size):
        v = x[j]
        inside = (_bin(v, alpha, ftop) == winner[j]) and (v == v)
        sums[j] += v if inside else _ZERO
        nan |= v != v
    if nan:
        for j in range(x.size):
            if x[j] != x[j] and winner[j] == 0:
                taken[j] -= 1


@numba.njit(cache=True, nogil=True)
def accumulate_window(x, lower, upper, centre, nsum, nsq, ntaken):
    """Pass 1: the samples within each value's noise window, about its centre.

    The same statistics as the numpy path's ``cv2.inRange`` over
    ``[lower, upper]`` (inclusive; NaN never inside): the sum and the sum of
    squares of ``x - centre`` and the count, for the per-pixel noise
    (:func:`walkswap.background.histogram._window_sigma`).
    """
    for j in range(x.size):
        v = x[j]
        if v >= lower[j] and v <= upper[j]:
            d = v - centre[j]
            nsum[j] += d
            nsq[j] += d * d
            ntaken[j] += 1
