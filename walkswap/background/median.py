"""Temporal-median clean plate, streamed through the same per-pixel histogram.

The median of a pixel's values over time is read off its temporal histogram
(see :mod:`walkswap.background.histogram` for the binning, memory and speed
notes): the median bin is the one holding the ``ceil(T/2)``-th smallest of
the ``T`` samples (the lower median when ``T`` is even).  With
``refine="mean"`` a second pass replaces the bin by the mean of the samples
in it, which approximates the median of those samples to well within the
bin width.

The median and the mode agree wherever a pixel shows its background most of
the time.  They differ where it does not: for a background that flickers
between values or drifts with the light, the mode picks the most frequent
bin and the median the middle one.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from walkswap.background.histogram import _CHUNK, _TemporalHistogramModel

__all__ = ["MedianBackground"]


class MedianBackground(_TemporalHistogramModel):
    """Clean plate from the per-pixel temporal median (streamed, histogram based).

    Options
    -------
    bins : int, default 32
        Histogram bins per channel, 8..255.
    range_max : float, default 1.0
        Linear value at the top of the binned range; brighter values share
        the top bin.
    refine : {"mean", "center"}, default "mean"
        ``"mean"``: a second pass replaces the median bin by the mean of the
        samples in it.  ``"center"``: one pass, the bin centre.
    threads : int, default 1
        Worker threads for the numpy counting and refining stripes (cv2's
        own threading follows ``cv2.setNumThreads``).
    """

    name: ClassVar[str] = "median"

    def _select_bins(self, total: int) -> np.ndarray:
        rank = (total + 1) // 2
        held1 = self._held1.astype(np.int32)
        held2 = self._held2.astype(np.int32)
        winner = np.where(held1 >= held2, self._hot1.reshape(-1), self._hot2.reshape(-1))
        # A bin with a strict majority of the samples always contains the
        # median sample, whatever lies below it.
        unsure = np.flatnonzero(2 * np.maximum(held1, held2) <= total)
        del held1, held2
        for start in range(0, unsure.size, _CHUNK):
            idx = unsure[start:start + _CHUNK]
            below_or_at = np.cumsum(self._full_rows(idx), axis=1)
            winner[idx] = np.argmax(below_or_at >= rank, axis=1)
        return winner.astype(np.uint8, copy=False)
