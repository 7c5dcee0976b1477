"""Smoothing and peak picking of a 1-D evidence curve (the foothold histogram).

The stepwise matcher smooths its contact evidence with a Gaussian and takes
its peaks a step apart.  SciPy's ``gaussian_filter1d`` and ``find_peaks``
do exactly this, but importing ``scipy.signal`` costs about 0.5-0.9 s (it
pulls in ``scipy.stats``), more than a third of ``walkswap track`` on a
short shot.  These two functions are the same algorithms for the one case
the matcher uses (tests/match/test_peaks.py compares them with SciPy's on
random curves): the smoothing to rounding, the peaks exactly.
"""

from __future__ import annotations

import numpy as np


def gaussian_smooth(x, sigma: float, *, truncate: float = 4.0) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter1d(x, sigma)`` of a 1-D array (mode ``reflect``).

    The kernel is SciPy's: radius ``int(truncate * sigma + 0.5)``, weights
    ``exp(-x^2 / (2 sigma^2))`` normalised to sum 1; the edges reflect
    about the outer samples' edge (``d c b a | a b c d | d c b a``).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"x: expected a 1-D array, got shape {x.shape}")
    if sigma <= 0 or x.size == 0:
        return x.copy()
    radius = int(truncate * float(sigma) + 0.5)
    k = np.arange(-radius, radius + 1, dtype=np.float64)
    w = np.exp(-0.5 / (float(sigma) * float(sigma)) * k * k)
    w /= w.sum()
    # 'symmetric' repeats the edge sample: SciPy's 'reflect'; np.pad reflects
    # again where the radius is longer than the curve, as SciPy does
    padded = np.pad(x, radius, mode="symmetric")
    return np.convolve(padded, w, mode="valid")


def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of the local maxima (a flat top counts once, at its middle; not the ends)."""
    n = x.size
    if n < 3:
        return np.zeros(0, dtype=np.intp)
    # runs of equal values: a run is a peak when both neighbours are lower
    change = np.flatnonzero(np.diff(x) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [n])) - 1          # inclusive
    inner = (starts > 0) & (ends < n - 1)
    starts, ends = starts[inner], ends[inner]
    peak = (x[starts - 1] < x[starts]) & (x[ends + 1] < x[ends])
    return ((starts[peak] + ends[peak]) // 2).astype(np.intp)


def find_peaks(x, *, distance: float | None = None, height: float | None = None) -> np.ndarray:
    """``scipy.signal.find_peaks(x, distance=..., height=...)[0]`` of a 1-D array.

    Local maxima (a plateau counts once, at its middle index, rounded down;
    the first and last samples never), those lower than ``height`` dropped,
    then, highest first, every smaller peak closer than ``distance`` samples
    to a kept one removed (ties in height ordered as SciPy orders them, by
    ``np.argsort``).  Returns the kept peaks' indices in increasing order.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1:
        raise ValueError(f"x: expected a 1-D array, got shape {x.shape}")
    if distance is not None and distance < 1:
        raise ValueError("distance: must be at least 1")
    peaks = _local_maxima(x)
    if height is not None:
        peaks = peaks[x[peaks] >= height]
    if distance is None or peaks.size < 2:
        return peaks
    gap = int(np.ceil(distance))
    keep = np.ones(peaks.size, dtype=bool)
    for i in np.argsort(x[peaks])[::-1]:
        if not keep[i]:
            continue
        k = i - 1
        while k >= 0 and peaks[i] - peaks[k] < gap:
            keep[k] = False
            k -= 1
        k = i + 1
        while k < peaks.size and peaks[k] - peaks[i] < gap:
            keep[k] = False
            k += 1
    return peaks[keep]
