"""Temporal-mean clean plate: an example walkswap background-model plugin.

Pass 1 takes each pixel's mean and standard deviation over the shot; pass 2
averages again, keeping only the samples within ``clip`` standard
deviations of the first mean, which rejects the walker wherever they cover
a pixel for less than about a third of the shot.  Non-finite samples (NaN
or infinite pixels of a damaged EXR) are left out of both passes.  It is an
example: the built-in ``histogram-mode`` is more robust.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from walkswap.options import Option, validate_options

__all__ = ["TemporalMeanBackground"]


class TemporalMeanBackground:
    """Clean plate from the per-pixel temporal mean, optionally sigma-clipped.

    Options
    -------
    clip : float, default 1.5
        The second pass keeps samples within this many standard deviations
        of the first mean; 0 gives the plain mean in one pass.
    """

    name: ClassVar[str] = "temporal-mean"
    api_version: ClassVar[int] = 1
    options: ClassVar[dict] = {
        "clip": Option(1.5, float, "second pass keeps samples within this many standard "
                       "deviations of the first mean; 0: plain mean, one pass",
                       min=0.0, max=10.0),
    }

    def __init__(self, **options) -> None:
        # Raises PluginError naming this plugin for an unknown or ill-typed option.
        self.config = validate_options(self.options, options, plugin=self.name)
        self.passes = 2 if self.config["clip"] > 0 else 1
        self._pass = 0
        self._mean = self._limit = None     # (H, W, 3) from pass 1
        self._sum = self._sq = None         # (H, W, 3) float64 running sums
        self._count = None                  # (H, W, 3) samples summed per value

    def begin_pass(self, index: int) -> None:
        if index == 1:
            n = np.maximum(self._count, 1)
            self._mean = self._sum / n
            std = np.sqrt(np.maximum(self._sq / n - self._mean ** 2, 0.0))
            self._limit = self.config["clip"] * std
        self._pass = index
        self._sum = self._sq = self._count = None

    def update(self, frame: np.ndarray) -> None:
        """Add one (H, W, 3) float32 linear frame to the running sums."""
        if self._sum is None:
            self._sum = np.zeros(frame.shape, np.float64)
            self._sq = np.zeros(frame.shape, np.float64)
            self._count = np.zeros(frame.shape, np.int64)
        keep = np.isfinite(frame)
        if self._pass == 1:
            # All three channels of a sample must be near the first mean.
            near = np.abs(np.where(keep, frame, 0.0) - self._mean) <= self._limit
            keep &= np.all(near | ~keep, axis=2, keepdims=True)
        sample = np.where(keep, frame, 0.0)
        self._sum += sample
        self._sq += np.square(sample, dtype=np.float64)
        self._count += keep

    def background(self) -> np.ndarray:
        """The (H, W, 3) float32 linear plate, after the last pass."""
        mean = self._sum / np.maximum(self._count, 1)
        if self._pass == 1:
            # Where every sample was rejected, keep the first-pass mean.
            mean = np.where(self._count > 0, mean, self._mean)
        # A value with no finite sample in the whole shot stays 0: the plate must be finite.
        return mean.astype(np.float32)
