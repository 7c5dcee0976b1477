"""Histogram-mode clean plate: the most frequent value of every pixel over time.

For each pixel and channel the model keeps a histogram of the values it took
over the shot.  The background is what the pixel shows most of the time, so
the peak bin (the mode) is the background bin; a second pass over the shot
then replaces the bin by the mean of the samples that fell into it, which
gives sub-bin accuracy without keeping any samples.  A walker that never
stands still covers a pixel for a few frames only, so it never wins the vote;
one who lingers at a spot for more than the time the background is visible
there does, and leaves a ghost in the plate (use a shot where the walker
keeps moving, or a longer one).

Binning
-------
Values are binned per channel in a gamma-2 domain, which is close to how
8-bit sRGB spends its codes, so one bin count suits EXR and PNG plates
alike: with ``bins`` = B and ``range_max`` = M, bin ``k`` holds linear values
in ``[M (k/B)^2, M ((k+1)/B)^2)``.  Values below 0 fall into bin 0, values
above M (HDR highlights) into the top bin; the refinement averages the
original linear samples, so a highlight's true value survives.  NaN samples
vote for an end bin (which one depends on cv2's code path) but are never
averaged; a pixel whose refined mean is not finite (no finite sample in its
bin, or an infinite one) falls back to its bin centre.

The default of 32 bins (a bin is about 7 sRGB code values wide at mid-grey)
was chosen over 64 by measurement: on the synthetic test shot with sensor
noise, 64 bins spread each pixel's background over more bins, which costs
speed (more samples outside the hot bins, below) and accuracy (the mean of a
narrow bin is biased towards its centre) and doubles the memory.

Ties between bins (a pixel that shows two values equally often) go to the
lower bin.

Noise
-----
The refining pass also gathers, per value, the samples within 1.5 bin
widths of the chosen bin's centre (sum, sum of squares, count); their
spread, corrected for the truncation by a truncated-normal model, is the
pixel's noise, :meth:`noise` (what the adaptive matte's threshold is
measured in, see :mod:`walkswap.matte`).  It costs three more (H, W*3)
accumulators during the second pass and the (H, W, 3) float32 result.

Speed and memory
----------------
The histogram is a ``(H*W*3, bins)`` uint16 array (~400 MB at 1080p with 32
bins; at most 65535 frames per shot).  Incrementing it for every sample
would cost a random memory access per value per frame, so two "hot" bins
per value are counted in small dense arrays instead (a compare and an add
per frame); only samples outside both hot bins (walker, noise tails) are
scattered into the histogram.  Frames are quantised on arrival and counted
in batches, stripe by stripe, so a stripe's histogram rows stay in cache
while the batch's scattered samples land in them.  After each batch,
values whose hot bins caught fewer than a quarter of the batch get the two
fullest bins of their histogram as new hot bins.  The counts are exact
whatever the hot bins are: hot bins only decide how fast a sample is
counted.  Besides the histogram the model holds a few (H, W*3) arrays and
at most 64 MB of quantised frames; 300 frames of 1080p peak at well under
1 GB of RSS (benchmarks/bench_plate.py).

Compiled kernels
----------------
Where numba is installed (a dependency of walkswap) the same algorithm runs
as compiled loops (:mod:`walkswap.background._histogram_jit`): one pass per
frame quantises into the batch, one pass per batch and stripe counts (the
hot bins swap with a bin that outgrows them, so there is no re-heating),
and one pass per frame of the second pass quantises again and sums.  numba
is imported when the first plate is built, not with walkswap, and its
machine code is cached on disk, so only the very first plate compiles.
The plate is bit for bit the numpy path's: the model checks, once, that the
compiled quantiser bins the values around every bin edge as cv2 does, and
falls back to numpy otherwise (or where ``WALKSWAP_NO_JIT=1``).  NaN
samples vote for bin 0 on the compiled path (cv2's vector loop does the
same; its scalar loop, for the last few values of a frame, the top bin).
"""

from __future__ import annotations

import functools
from typing import ClassVar

import cv2
import numpy as np

from walkswap import _jit
from walkswap.background.base import API_VERSION, Option, validate_options
from walkswap.errors import InputError, PluginError

__all__ = ["HistogramModeBackground", "bin_edges", "bin_centres"]

# Codes of this many bytes are buffered before counting (per shot, at most
# _MAX_BATCH frames): counting stripe by stripe over a batch keeps a stripe's
# histogram rows in cache while the batch's misses land in them.
_BATCH_BYTES = 64 << 20
_MAX_BATCH = 32
# Histogram bytes per stripe (about the L2 cache of one core).
_STRIPE_BYTES = 2 << 20
# Values re-heated or resolved per numpy call, to bound temporary memory.
_CHUNK = 1 << 18
_MAX_FRAMES = int(np.iinfo(np.uint16).max)
# Histogram bytes per stripe of the compiled counter (about the L2 of a core).
_JIT_STRIPE_BYTES = 256 << 10
#: Environment variable that, set to 1, keeps the models on their numpy path.
NO_JIT_ENV = _jit.NO_JIT_ENV


@functools.lru_cache(maxsize=1)
def _load_jit():
    """The compiled kernels (:mod:`walkswap.background._histogram_jit`), or None.

    Imported on the first plate, not with the package (see :mod:`walkswap._jit`);
    None where numba is missing, fails to load, or ``WALKSWAP_NO_JIT=1``: the
    models then run their numpy path.
    """
    return _jit.load("walkswap.background._histogram_jit")


# Half-width, in bins, of the window whose samples give a pixel's noise.
_NOISE_HALF_BINS = 1.5


def _truncation_table():
    """``(ratio, t)``: var / h^2 of N(0, 1) truncated to [-t, t] (h = t), increasing ratio."""
    from math import erf, exp, pi, sqrt

    t = np.geomspace(0.3, 8.0, 400)
    phi = np.array([exp(-v * v / 2) / sqrt(2 * pi) for v in t])
    mass = np.array([erf(v / sqrt(2)) for v in t])
    var = 1.0 - 2.0 * t * phi / mass
    ratio = var / (t * t)
    return ratio[::-1], t[::-1]


_TRUNC_RATIO, _TRUNC_T = _truncation_table()


def _window_sigma(sums, squares, taken, half) -> np.ndarray:
    """Standard deviation of the noise from the samples within +-half of a centre.

    The samples' variance within the window underestimates the noise's
    (the tails are cut off); for a normal distribution centred in the window
    ``var_window / half^2`` is a known decreasing function of ``half / sigma``,
    inverted here by table.  A spread that fills the window (noise much wider
    than it) is capped at ``sigma = half / 0.3``; no sample gives 0.
    """
    n = np.maximum(taken.astype(np.float32), 1.0)
    mean = sums / n
    var = np.maximum(squares / n - mean * mean, 0.0)
    # n / (n - 1): the unbiased variance.
    var *= n / np.maximum(n - 1.0, 1.0)
    h = np.maximum(half, np.float32(1e-12))
    ratio = var / (h * h)
    t = np.interp(ratio.ravel(), _TRUNC_RATIO, _TRUNC_T).reshape(ratio.shape)
    sigma = (h / t).astype(np.float32)
    sigma[(taken < 2) | (var <= 0)] = 0.0
    return sigma


def bin_edges(bins: int, range_max: float = 1.0) -> np.ndarray:
    """Lower linear edges of the histogram bins.

    Parameters
    ----------
    bins : int
        Number of bins B.
    range_max : float
        Linear value at the top of the binned range.

    Returns
    -------
    edges : (B + 1,) ndarray of float64
        ``edges[k]`` is the lowest linear value of bin ``k``; bin 0 also takes
        everything below 0 and bin B-1 everything from ``edges[B-1]`` up
        (``edges[B]`` = ``range_max`` only closes the nominal range).
    """
    k = np.arange(bins + 1, dtype=np.float64)
    return range_max * (k / bins) ** 2


def bin_centres(bins: int, range_max: float = 1.0) -> np.ndarray:
    """Linear value at the middle (in the gamma-2 domain) of each bin, (B,) float64."""
    k = np.arange(bins, dtype=np.float64) + 0.5
    return range_max * (k / bins) ** 2


class _TemporalHistogramModel:
    """Shared engine of the histogram-mode and median models.

    Subclasses set ``name`` and implement :meth:`_select_bins`, which turns
    the finished histogram into one bin per value.
    """

    name: ClassVar[str] = "histogram"
    api_version: ClassVar[int] = API_VERSION
    options: ClassVar[dict[str, Option]] = {
        "bins": Option(32, int, "histogram bins per channel (memory: H*W*3*bins*2 bytes)",
                       min=8, max=255),
        "range_max": Option(1.0, float, "linear value at the top bin; brighter values share it",
                            min=1e-6),
        "refine": Option("mean", str, "'mean': second pass averaging the samples in the chosen "
                         "bin; 'center': one pass, bin centre", choices=("mean", "center")),
        "threads": Option(1, int, "worker threads for counting and refining", min=1, max=64),
    }

    def __init__(self, **options) -> None:
        opts = validate_options(type(self), options, self.name)
        self.bins: int = opts["bins"]
        self.range_max: float = opts["range_max"]
        self.refine: str = opts["refine"]
        self.threads: int = opts["threads"]
        self.passes: int = 2 if self.refine == "mean" else 1
        # q = round(sqrt(x) * alpha - 0.5) = floor(B * sqrt(x / M)), see _quantize.
        self._alpha = self.bins / np.sqrt(self.range_max)
        self._centres = bin_centres(self.bins, self.range_max).astype(np.float32)
        self._pool = None
        self._jit = None
        self._reset()

    # -- state -------------------------------------------------------------
    def _reset(self) -> None:
        self._noise = None
        self._pass = 0
        self._shape = None
        self._n = [0, 0]
        self._winner = None
        self._plate = None

    def _allocate(self, shape) -> None:
        h, w, _ = shape
        self._shape = shape
        rows, cols = h, w * 3
        n = rows * cols
        # np.zeros maps untouched pages lazily: only bins that ever receive a
        # scattered sample cost resident memory.
        self._counts = np.zeros((n, self.bins), np.uint16)
        self._counts_flat = self._counts.reshape(-1)
        self._hot1 = np.empty((rows, cols), np.uint8)
        self._hot2 = np.empty((rows, cols), np.uint8)
        self._jit = self._pick_jit()
        if self._jit is None:
            self._pend1 = np.zeros((rows, cols), np.uint8)
            self._pend2 = np.zeros((rows, cols), np.uint8)
        self._held1 = np.zeros(n, np.uint16)
        self._held2 = np.zeros(n, np.uint16)
        batch = int(np.clip(_BATCH_BYTES // n, 1, _MAX_BATCH))
        self._batch = np.empty((batch, rows, cols), np.uint8)
        self._nbatch = 0
        self._tmp = np.empty((rows, cols), np.float32)
        self._q = np.empty((rows, cols), np.uint8)
        step = max(1, _STRIPE_BYTES // (cols * self.bins * 2))
        self._stripes = [(r, min(r + step, rows)) for r in range(0, rows, step)]
        if self.threads > 1 and len(self._stripes) > 1:
            from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

            self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix=self.name)

    def _pick_jit(self):
        """The compiled kernels if they bin exactly as :meth:`_quantize` does, else None.

        Checked once per model on the float32 values around every bin edge
        (and negatives, zero, huge and infinite values), so that the two
        paths cannot give different plates on any machine.
        """
        jit = _load_jit()
        if jit is None:
            return None
        nominal = bin_edges(self.bins, self.range_max).astype(np.float32)[1:]
        around = (nominal.view(np.int32)[:, None] + np.arange(-64, 65, dtype=np.int32))
        special = np.array([0.0, -0.0, -1.0, -np.inf, np.inf, 3e38, 1e-30, self.range_max * 4],
                           np.float32)
        probe = np.concatenate([around.view(np.float32).ravel(), special])
        # Padding keeps the probe off cv2's scalar tail loop, as in a frame.
        padded = np.concatenate([probe, np.zeros(64, np.float32)])[None, :]
        expected = self._quantize(padded, np.empty(padded.shape, np.uint8),
                                  np.empty(padded.shape, np.float32))[0, :probe.size]
        got = np.empty(probe.size, np.uint8)
        jit.quantise(probe, got, np.float32(self._alpha), self.bins - 1)
        return jit if np.array_equal(got, expected) else None

    def _flat_stripes(self):
        cols = self._shape[1] * 3
        return [(r0 * cols, r1 * cols) for r0, r1 in self._stripes]

    def _map_stripes(self, fn, stripes) -> None:
        if self._pool is None:
            for r0, r1 in stripes:
                fn(r0, r1)
            return
        # numpy and cv2 drop the GIL inside these calls, so stripes run in
        # parallel; list() re-raises a worker's exception here.
        groups = [stripes[i::self.threads] for i in range(self.threads)]
        groups = [g for g in groups if g]
        list(self._pool.map(lambda group: [fn(r0, r1) for r0, r1 in group], groups))

    def _close_pool(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def _as_rows(self, frame: np.ndarray) -> np.ndarray:
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise InputError(f"expected an (H, W, 3) frame, got shape {frame.shape}",
                             plugin=self.name)
        if self._shape is not None and frame.shape != self._shape:
            raise InputError(f"frame shape {frame.shape} differs from the first frame's "
                             f"{self._shape}", plugin=self.name)
        frame = np.ascontiguousarray(frame, dtype=np.float32)
        return frame.reshape(frame.shape[0], frame.shape[1] * 3)

    def _quantize(self, x: np.ndarray, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
        """Bin of every value of ``x`` (rows, W*3) float32 into ``out`` uint8."""
        # Four vectorised cv2 passes.  max() sends negatives to 0; min() puts
        # everything above range_max (saturated to 255) in the top bin.  NaN
        # ends in bin 0 or the top bin depending on cv2's SIMD or scalar path.
        cv2.max(x, 0.0, dst=tmp)
        cv2.sqrt(tmp, dst=tmp)
        cv2.convertScaleAbs(tmp, dst=out, alpha=self._alpha, beta=-0.5)
        cv2.min(out, self.bins - 1, dst=out)
        return out

    # -- protocol ----------------------------------------------------------
    def begin_pass(self, index: int) -> None:
        """Start pass ``index``: 0 resets the model, 1 fixes the bins and starts refining."""
        if index == 0:
            self._close_pool()
            self._reset()
            return
        if index != 1 or self.passes < 2:
            raise PluginError(f"has no pass {index}", plugin=self.name)
        if self._pass != 0 or self._n[0] == 0:
            raise PluginError("begin_pass(1) needs a finished first pass", plugin=self.name)
        self._finish_counting()
        rows, cols = self._winner.shape
        self._sums = np.zeros((rows, cols), np.float32)
        self._pass = 1
        # The noise window: 1.5 bin widths either side of the chosen bin's
        # centre; the spread of the samples in it gives the pixel's noise.
        widths = np.diff(bin_edges(self.bins, self.range_max))
        self._ncentre = self._centres.astype(np.float32)[self._winner]
        half = (_NOISE_HALF_BINS * widths).astype(np.float32)[self._winner]
        self._nlower = self._ncentre - half
        self._nupper = self._ncentre + half
        self._nhalf = half
        self._nsum = np.zeros((rows, cols), np.float32)
        self._nsq = np.zeros((rows, cols), np.float32)
        self._ntaken = np.zeros((rows, cols), np.uint16)
        if self._jit is not None:
            # the chosen bins' counts, less the NaN samples as pass 1 meets them
            self._taken = self._winner_count
            del self._winner_count
            return
        # The refining pass tests each value against its chosen bin's linear
        # interval with one inRange (cheaper than re-quantising); the end
        # bins are open so that negatives and highlights stay in them.
        lower, upper = self._bin_bounds()
        self._lower = lower[self._winner]
        self._upper = upper[self._winner]
        self._taken = np.zeros((rows, cols), np.uint16)

    def update(self, frame: np.ndarray) -> None:
        """Count (pass 0) or average (pass 1) one (H, W, 3) float32 linear frame."""
        if self._shape is None:
            self._allocate(np.shape(frame))
        x = self._as_rows(frame)
        if self._pass == 0:
            self._count(x)
        elif self._jit is not None:
            self._map_stripes(lambda a, b: self._accumulate_jit(x.reshape(-1), a, b),
                              self._flat_stripes())
        else:
            self._map_stripes(lambda r0, r1: self._accumulate(x, r0, r1), self._stripes)
        self._n[self._pass] += 1

    def background(self) -> np.ndarray:
        """The (H, W, 3) float32 linear clean plate, after the last pass."""
        if self._plate is not None:
            return self._plate
        if self._n[0] == 0:
            raise PluginError("background() called before any frame", plugin=self.name)
        if self.passes == 1:
            self._finish_counting()
            plate = self._centres[self._winner]
        else:
            if self._pass != 1:
                raise PluginError("needs its second pass before background() "
                                  "(run it with build_plate)", plugin=self.name)
            if self._n[1] != self._n[0]:
                raise InputError(f"second pass saw {self._n[1]} frames, the first {self._n[0]}",
                                 plugin=self.name)
            with np.errstate(invalid="ignore", divide="ignore"):
                plate = self._sums / self._taken
            fallback = ~np.isfinite(plate)
            plate[fallback] = self._centres[self._winner[fallback]]
            del self._sums, self._taken
            self._lower = self._upper = None
            self._noise = _window_sigma(self._nsum, self._nsq, self._ntaken, self._nhalf)
            self._noise = self._noise.reshape(self._shape)
            del self._nsum, self._nsq, self._ntaken, self._nlower, self._nupper
            del self._ncentre, self._nhalf
        self._close_pool()
        self._plate = plate.reshape(self._shape).astype(np.float32, copy=False)
        return self._plate

    # -- map-reduce: partial counts of a frame range, merged ------------------
    def partial(self) -> dict:
        """After the first pass over some frames: their histogram, for :meth:`merge_partials`.

        Returns ``counts`` ((H*W*3, bins) uint16, every sample counted in
        its bin), ``frames`` (how many) and ``shape`` ((H, W, 3)).  Counts
        add exactly, so the merge of the partials of a shot's chunks is the
        first pass over the whole shot.
        """
        if self._pass != 0 or self._n[0] == 0 or self._winner is not None:
            raise PluginError("partial() needs a first pass over some frames", plugin=self.name)
        self._count_batch(check=False)
        n = self._counts.shape[0]
        full = np.empty((n, self.bins), np.uint16)
        for start in range(0, n, _CHUNK):
            idx = np.arange(start, min(start + _CHUNK, n))
            full[idx] = self._full_rows(idx)
        self._close_pool()
        return {"counts": full, "frames": np.int64(self._n[0]),
                "shape": np.asarray(self._shape, np.int64),
                "bins": np.int64(self.bins), "range_max": np.float64(self.range_max)}

    def merge_partials(self, parts) -> None:
        """Become the model whose first pass saw the frames of all ``parts``.

        The counts are added; the hot bins are set to each value's two
        fullest bins (which the counting keeps anyway), so the bins chosen
        from here on are those of a first pass over the whole shot.
        """
        parts = list(parts)
        shape = tuple(int(v) for v in parts[0]["shape"])
        for part in parts:
            if tuple(int(v) for v in part["shape"]) != shape:
                raise InputError(f"partials of frames of different sizes: {shape} and "
                                 f"{tuple(part['shape'])}", plugin=self.name)
            if int(part["bins"]) != self.bins or float(part["range_max"]) != self.range_max:
                raise InputError("partials made with other bins or range_max than the model's",
                                 plugin=self.name)
        total = sum(int(p["frames"]) for p in parts)
        if total > _MAX_FRAMES:
            raise InputError(f"shots longer than {_MAX_FRAMES} frames are not supported",
                             plugin=self.name)
        self._close_pool()
        self._reset()
        self._allocate(shape)
        n = self._counts.shape[0]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            rows = np.zeros((stop - start, self.bins), np.uint32)
            for part in parts:
                rows += part["counts"][start:stop]
            self._counts[start:stop] = rows.astype(np.uint16)
        self._hot1.fill(0)
        self._hot2.fill(1)
        self._held1.fill(0)
        self._held2.fill(0)
        for start in range(0, n, _CHUNK):
            self._reheat(np.arange(start, min(start + _CHUNK, n)))
        self._n[0] = total

    # -- pass 0: counting --------------------------------------------------
    def _count(self, x: np.ndarray) -> None:
        if self._n[0] >= _MAX_FRAMES:
            raise InputError(f"shots longer than {_MAX_FRAMES} frames are not supported",
                             plugin=self.name)
        if self._jit is not None:
            q = self._batch[self._nbatch]
            self._map_stripes(lambda a, b: self._jit.quantise(
                x.reshape(-1)[a:b], q.reshape(-1)[a:b], np.float32(self._alpha), self.bins - 1),
                self._flat_stripes())
            if self._n[0] == 0:
                self._jit.init_hot(x.reshape(-1), q.reshape(-1), self._hot1.reshape(-1),
                                   self._hot2.reshape(-1), np.float32(self._alpha),
                                   self.bins - 1)
        else:
            q = self._quantize(x, self._batch[self._nbatch], self._tmp)
        if self._n[0] == 0 and self._jit is None:
            self._init_hot(x, q)
        self._nbatch += 1
        if self._nbatch == len(self._batch):
            self._count_batch(check=True)

    def _init_hot(self, x: np.ndarray, q: np.ndarray) -> None:
        # Second hot bin: the neighbour on the side the first sample leans to,
        # where sensor noise will spill.
        pos = np.sqrt(np.maximum(x, 0.0)) * np.float32(self._alpha)
        up = (pos - q) >= 0.5
        hot2 = q.astype(np.int16) + np.where(up, 1, -1).astype(np.int16)
        hot2[hot2 < 0] = 1
        hot2[hot2 > self.bins - 1] = self.bins - 2
        self._hot1[...] = q
        self._hot2[...] = hot2

    def _count_stripe(self, r0: int, r1: int) -> None:
        hot1, hot2 = self._hot1[r0:r1], self._hot2[r0:r1]
        pend1, pend2 = self._pend1[r0:r1], self._pend2[r0:r1]
        hit1 = np.empty(hot1.shape, np.bool_)
        hit2 = np.empty(hot1.shape, np.bool_)
        base = r0 * hot1.shape[1]
        for q in self._batch[:self._nbatch, r0:r1]:
            np.equal(q, hot1, out=hit1)
            np.add(pend1, hit1.view(np.uint8), out=pend1)
            np.equal(q, hot2, out=hit2)
            np.add(pend2, hit2.view(np.uint8), out=pend2)
            np.logical_or(hit1, hit2, out=hit1)
            np.logical_not(hit1, out=hit1)
            miss = np.flatnonzero(hit1)
            if miss.size:
                # flatnonzero is sorted and each value owns a histogram row,
                # so the indices are unique and plain fancy += is exact.
                self._counts_flat[(miss + base) * self.bins + q.reshape(-1)[miss]] += 1

    def _count_batch_jit(self, a: int, b: int) -> None:
        batch = self._batch.reshape(len(self._batch), -1)
        stripe = max(64, _JIT_STRIPE_BYTES // (2 * self.bins))
        self._jit.count(batch, self._nbatch, a, b, self._hot1.reshape(-1),
                        self._hot2.reshape(-1), self._held1, self._held2, self._counts, stripe)

    def _count_batch(self, *, check: bool) -> None:
        if self._nbatch == 0:
            return
        if self._jit is not None:
            # The compiled counter keeps the hot bins on the two fullest bins
            # as it goes (see _histogram_jit.count): nothing to re-heat.
            self._map_stripes(self._count_batch_jit, self._flat_stripes())
            self._nbatch = 0
            return
        self._map_stripes(self._count_stripe, self._stripes)
        pend1 = self._pend1.reshape(-1)
        pend2 = self._pend2.reshape(-1)
        self._held1 += pend1
        self._held2 += pend2
        if check:
            # Hot bins catching under a quarter of the batch were picked on
            # the walker or have drifted; noise spread over a few bins stays.
            stale = np.flatnonzero((pend1 + pend2).astype(np.int32) * 4 < self._nbatch)
        self._pend1.fill(0)
        self._pend2.fill(0)
        self._nbatch = 0
        if check:
            for start in range(0, stale.size, _CHUNK):
                self._reheat(stale[start:start + _CHUNK])

    def _full_rows(self, idx: np.ndarray) -> np.ndarray:
        """Complete histograms (hot counts added back) of values ``idx``, (k, B) int32."""
        rows = self._counts[idx].astype(np.int32)
        r = np.arange(idx.size)
        rows[r, self._hot1.reshape(-1)[idx]] += self._held1[idx]
        rows[r, self._hot2.reshape(-1)[idx]] += self._held2[idx]
        return rows

    def _reheat(self, idx: np.ndarray) -> None:
        rows = self._full_rows(idx)
        r = np.arange(idx.size)
        new1 = np.argmax(rows, axis=1)
        count1 = rows[r, new1].copy()
        rows[r, new1] = -1
        new2 = np.argmax(rows, axis=1)
        count2 = rows[r, new2].copy()
        lonely = count2 <= 0
        if lonely.any():
            nb = new1[lonely] + 1
            nb[nb > self.bins - 1] = self.bins - 2
            new2[lonely] = nb
            count2[lonely] = 0
        rows[r, new1] = 0
        rows[r, new2] = 0
        self._counts[idx] = rows.astype(np.uint16)
        self._hot1.reshape(-1)[idx] = new1
        self._hot2.reshape(-1)[idx] = new2
        self._held1[idx] = count1
        self._held2[idx] = count2

    def _finish_counting(self) -> None:
        if self._winner is not None:
            return
        self._count_batch(check=False)
        winner = self._select_bins(self._n[0])
        self._winner = winner.reshape(self._hot1.shape)
        if self._jit is not None and self.passes > 1:
            taken = np.empty(winner.size, np.uint16)
            self._jit.winner_counts(winner, self._hot1.reshape(-1), self._hot2.reshape(-1),
                                    self._held1, self._held2, self._counts, taken)
            self._winner_count = taken.reshape(self._hot1.shape)
        # The histogram is no longer needed: free ~all of the model's memory.
        del self._counts, self._counts_flat, self._batch
        if self._jit is None:
            del self._pend1, self._pend2
        del self._held1, self._held2, self._hot1, self._hot2

    def _select_bins(self, total: int) -> np.ndarray:
        """One bin per value from the finished histogram, (H*W*3,) uint8."""
        raise NotImplementedError

    # -- pass 1: refining --------------------------------------------------
    def _bin_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Inclusive float32 bounds ``(lower, upper)`` of every bin, for cv2.inRange.

        The bounds are read off the quantiser itself (the float32 values
        around each nominal edge, quantised as frames are), so a sample is
        averaged in the refining pass exactly when it was counted in its bin.
        """
        nominal = bin_edges(self.bins, self.range_max).astype(np.float32)[1:-1]
        steps = np.arange(-64, 65, dtype=np.int32)
        around = (nominal.view(np.int32)[:, None] + steps).view(np.float32)
        # Padding keeps the candidates off cv2's scalar tail loop, as in a frame.
        probe = np.concatenate([around.ravel(), np.zeros(64, np.float32)])[None, :]
        codes = self._quantize(probe, np.empty(probe.shape, np.uint8),
                               np.empty(probe.shape, np.float32))
        codes = codes[0, :around.size].reshape(around.shape).astype(np.int32)
        k = np.arange(1, self.bins)[:, None]
        flips = codes >= k
        first = np.where(flips.any(axis=1), np.argmax(flips, axis=1), steps.size // 2)
        lower = np.empty(self.bins, np.float32)
        lower[0] = -np.inf
        lower[1:] = around[np.arange(self.bins - 1), first]
        upper = np.empty(self.bins, np.float32)
        upper[:-1] = np.nextafter(lower[1:], np.float32(-np.inf))
        upper[-1] = np.inf
        return lower, upper

    def _accumulate_jit(self, x: np.ndarray, a: int, b: int) -> None:
        self._jit.accumulate(x[a:b], self._winner.reshape(-1)[a:b], self._sums.reshape(-1)[a:b],
                             self._taken.reshape(-1)[a:b], np.float32(self._alpha), self.bins - 1)
        self._jit.accumulate_window(x[a:b], self._nlower.reshape(-1)[a:b],
                                    self._nupper.reshape(-1)[a:b],
                                    self._ncentre.reshape(-1)[a:b], self._nsum.reshape(-1)[a:b],
                                    self._nsq.reshape(-1)[a:b], self._ntaken.reshape(-1)[a:b])

    def _accumulate(self, x: np.ndarray, r0: int, r1: int) -> None:
        xs = x[r0:r1]
        inbin = cv2.inRange(xs, self._lower[r0:r1], self._upper[r0:r1])
        # cv2.add with a mask copies only masked sums; cv2.accumulate would
        # multiply by the mask and let a NaN elsewhere in the frame through.
        cv2.add(self._sums[r0:r1], xs, dst=self._sums[r0:r1], mask=inbin)
        cv2.add(self._taken[r0:r1], 1, dst=self._taken[r0:r1], mask=inbin)
        inwin = cv2.inRange(xs, self._nlower[r0:r1], self._nupper[r0:r1])
        d = cv2.subtract(xs, self._ncentre[r0:r1])
        cv2.add(self._nsum[r0:r1], d, dst=self._nsum[r0:r1], mask=inwin)
        cv2.add(self._nsq[r0:r1], cv2.multiply(d, d), dst=self._nsq[r0:r1], mask=inwin)
        cv2.add(self._ntaken[r0:r1], 1, dst=self._ntaken[r0:r1], mask=inwin)


    def noise(self) -> np.ndarray | None:
        """Per-pixel noise of the background: (H, W, 3) float32 linear standard deviations.

        From the second pass: the spread of the samples within 1.5 bin widths
        of the chosen bin's centre, corrected for that truncation (a
        truncated-normal model).  None for a one-pass model
        (``refine="center"``) or before :meth:`background`.
        """
        return getattr(self, "_noise", None)


class HistogramModeBackground(_TemporalHistogramModel):
    """Clean plate from the per-pixel temporal histogram mode (walkswap's default).

    Options
    -------
    bins : int, default 32
        Histogram bins per channel, 8..255.
    range_max : float, default 1.0
        Linear value at the top of the binned range; brighter values share
        the top bin (the refined plate keeps their real value).
    refine : {"mean", "center"}, default "mean"
        ``"mean"``: a second pass replaces the peak bin by the mean of the
        samples in it.  ``"center"``: one pass, the bin centre.
    threads : int, default 1
        Worker threads for the counting and refining stripes (compiled or
        numpy; cv2's own threading follows ``cv2.setNumThreads``).

    Examples
    --------
    >>> model = HistogramModeBackground(bins=32)
    >>> plate = build_plate(model, lambda: sequence.frames())  # doctest: +SKIP
    """

    name: ClassVar[str] = "histogram-mode"

    def _select_bins(self, total: int) -> np.ndarray:
        held1 = self._held1.astype(np.int32)
        held2 = self._held2.astype(np.int32)
        hot1 = self._hot1.reshape(-1)
        hot2 = self._hot2.reshape(-1)
        best = np.maximum(held1, held2)
        winner = np.where(held1 > held2, hot1, np.where(held2 > held1, hot2,
                                                        np.minimum(hot1, hot2)))
        # A hot bin holding more than all other samples together is the mode
        # without looking at the rest of the row.
        unsure = np.flatnonzero(best <= total - held1 - held2)
        del held1, held2, best
        for start in range(0, unsure.size, _CHUNK):
            idx = unsure[start:start + _CHUNK]
            winner[idx] = np.argmax(self._full_rows(idx), axis=1)
        return winner.astype(np.uint8, copy=False)
