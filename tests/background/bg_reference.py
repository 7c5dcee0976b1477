"""Brute-force reference for the histogram models: every sample held in memory.

An independent implementation of the documented algorithm (bins from
``bin_edges``, lowest bin on ties, mean of the samples in the chosen bin),
used as the oracle for randomised tests of the streaming models.
"""

from __future__ import annotations

import numpy as np

from walkswap.background.histogram import bin_edges


def reference_bins(samples: np.ndarray, bins: int, range_max: float = 1.0) -> np.ndarray:
    """Bin index of every sample, (T, ...) float -> (T, ...) int."""
    edges = bin_edges(bins, range_max)
    idx = np.searchsorted(edges[1:-1], samples.astype(np.float64), side="right")
    return np.where(np.isnan(samples), bins - 1, idx)


def reference_plate(samples: np.ndarray, *, bins: int, statistic: str,
                    range_max: float = 1.0) -> np.ndarray:
    """Plate of ``samples`` (T, H, W, 3) with the "mode" or lower-"median" bin."""
    t = samples.shape[0]
    flat = samples.reshape(t, -1)
    q = reference_bins(flat, bins, range_max)
    out = np.empty(flat.shape[1], np.float64)
    for i in range(flat.shape[1]):
        counts = np.bincount(q[:, i], minlength=bins)
        if statistic == "mode":
            chosen = int(np.argmax(counts))
        else:
            chosen = int(np.searchsorted(np.cumsum(counts), (t + 1) // 2))
        inside = flat[q[:, i] == chosen, i]
        inside = inside[np.isfinite(inside)]
        out[i] = inside.mean()
    return out.reshape(samples.shape[1:])
