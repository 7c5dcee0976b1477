"""Difference matte: where a frame differs from the clean plate, the walker is.

A pixel belongs to the person where the colour distance between the frame
and the clean plate exceeds a threshold ``T_d`` (docs/design.md §2).  The
raw matte is noisy: the person's colour matches the background in places
(holes), sensor noise and compression make speckles, and a walker who
lingered leaves a ghost in the plate.  Morphology, hole filling and keeping
the walker's connected component(s) clean it up; the matcher must stay
robust to what remains.

Distances are measured in a perceptual domain, ``perceptual(x)``: a gamma-2
curve with a linear toe, close to sRGB below 1 and unbounded above, so one
threshold works for a linear EXR plate and for a decoded 8/16-bit PNG plate
alike (both arrive as scene-linear float32) and bright highlights do not
dominate.  The distance is the largest per-channel difference, so a change
of hue at equal brightness counts as much as a change of brightness.

Real footage needs more than one threshold (``method="adaptive"``, the
default of :class:`MatteOptions`, see docs/matte.md): the threshold is set
per pixel in units of that pixel's noise (from the background model, see
:func:`walkswap.background.plate_noise`), each frame's global gain and
offset are fitted against the plate first (flicker, auto-exposure), weak
but spatially coherent evidence is grown from confident seeds
(hysteresis, helped by the previous frame's matte), and shadows (darker
than the plate with its chromaticity) and floor reflections (a dimmer,
vertically mirrored copy of the legs below the contact line) are taken
out.  :func:`compute_matte` keeps the plain difference matte unless given
options; :func:`iter_mattes` runs the adaptive matte over a shot.

The module returns arrays; writing them (8-bit PNG, or ``matte.A`` in an
EXR) is the caller's business (see :mod:`walkswap.io`).
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from walkswap import _jit
from walkswap.errors import InputError

__all__ = [
    "DEFAULT_THRESHOLD",
    "MatteOptions",
    "MatteState",
    "noise_path",
    "read_noise",
    "write_noise",
    "perceptual",
    "colour_distance",
    "auto_threshold",
    "compute_matte",
    "iter_mattes",
]

#: Default ``T_d`` in perceptual units (about 20 sRGB code values at mid-grey).
DEFAULT_THRESHOLD = 0.08

# Toe of the perceptual curve, chosen so that its slope at 0 is 12.92, sRGB's.
_TOE = 0.001625
_TOE_ROOT = np.sqrt(_TOE)
_SCALE = 1.0 / (np.sqrt(1.0 + _TOE) - _TOE_ROOT)

# "auto": T_d = _AUTO_K x the median distance.  For Gaussian noise of
# deviation s per channel the median of the largest of three |differences|
# is 1.27 s, so T_d lands near 10 s; the margin over the ~5 s that Gaussian
# noise needs is for compressed footage, whose noise has heavier tails, and
# keeps soft shadows out (walking.avi).  The walker, a minority of the
# pixels, barely moves the median.
_AUTO_K = 8.0
_AUTO_FLOOR = 0.02
_AUTO_SAMPLES = 1 << 16


def perceptual(x: np.ndarray) -> np.ndarray:
    """Map scene-linear values to the perceptual domain distances are measured in.

    ``p(x) = (sqrt(max(x, 0) + c) - sqrt(c)) / (sqrt(1 + c) - sqrt(c))`` with
    ``c = 0.001625``: 0 at black, 1 at linear 1, slope 12.92 at 0 (like sRGB).

    Parameters
    ----------
    x : ndarray
        Linear values, any shape.

    Returns
    -------
    ndarray of float32
        Same shape.
    """
    x = np.asarray(x, dtype=np.float32)
    p = np.sqrt(np.maximum(x, 0.0) + np.float32(_TOE))
    p -= np.float32(_TOE_ROOT)
    p *= np.float32(_SCALE)
    return p


def _check_image(arr, argname: str) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InputError(f"{argname}: expected an (H, W, 3) image, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.floating):
        raise InputError(f"{argname}: expected float32 scene-linear pixels, got dtype {arr.dtype}")
    return arr


def _roots(image: np.ndarray) -> np.ndarray:
    """``sqrt(max(x, 0) + c)`` of an (H, W, 3) image as an (H, W*3) float32 array."""
    x = np.ascontiguousarray(image, dtype=np.float32)
    flat = x.reshape(x.shape[0], -1)
    # numpy's maximum keeps NaN (cv2.max turns it into 0 on its SIMD path),
    # so a broken pixel stays NaN and never exceeds the threshold; cv2 does
    # the rest, several times faster than numpy's sqrt.
    out = np.maximum(flat, np.float32(0.0))
    cv2.add(out, _TOE, dst=out)
    cv2.sqrt(out, dst=out)
    return out


def _median(x: np.ndarray, *, skip_nan: bool = False):
    """``np.median(x)`` of a float array, the same value, several times faster.

    numpy partitions around both middle elements of an even-sized array at
    once, which costs about ten times a partition around one: here the
    upper middle is partitioned into place and the lower one is the largest
    value left of it; their mean is taken as numpy takes it (the sum in the
    array's type, then halved).  Any NaN gives NaN, as numpy's does, unless
    ``skip_nan``: then the median of the other values (NaN if none).
    """
    y = np.ravel(x)
    if skip_nan:
        y = y[~np.isnan(y)]
    n = y.size
    if n == 0:
        return y.dtype.type(np.nan)
    k = n // 2
    part = np.partition(y, k)
    if np.isnan(part[k:]).any():
        return y.dtype.type(np.nan)
    hi = part[k]
    if n % 2:
        return hi
    return y.dtype.type((part[:k].max() + hi) / 2)


def _noise_level(absdiff: np.ndarray):
    """A channel's noise level from its absolute perceptual differences from
    the plate (every second row and column): their median over the pixels
    where the plate is finite, / 0.6745 (the median |x| of a unit normal)."""
    return _median(absdiff, skip_nan=True) / 0.6745


def _max3(x: np.ndarray, *, planar: bool = False) -> np.ndarray:
    """``x.max(axis=2)`` of an (H, W, 3) array (``x.max(axis=0)`` of a (3, H, W)
    one where ``planar``), the same values: strided maxima beat
    ndarray.max(axis=2) by ~30x on a 3-long axis."""
    c = (x[0], x[1], x[2]) if planar else (x[..., 0], x[..., 1], x[..., 2])
    out = np.maximum(c[0], c[1])
    np.maximum(out, c[2], out=out)
    return out


def _sum3(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``(a + b) + c``: numpy's sum over a 3-long last axis, in its order (the same bits)."""
    out = a + b
    out += c
    return out


def _dot3(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``np.sum(x * y, axis=2)`` of (H, W, 3) arrays, the same bits, without the
    slow reduction over a 3-long axis."""
    return _sum3(x[..., 0] * y[..., 0], x[..., 1] * y[..., 1], x[..., 2] * y[..., 2])


def _rms3(x: np.ndarray, *, planar: bool = False) -> np.ndarray:
    """``sqrt(mean(x * x, axis=2))`` of an (H, W, 3) float32 array (axis 0 of a
    (3, H, W) one where ``planar``), summed in the same order as numpy's
    reduction (the same bits), several times faster."""
    c = (x[0], x[1], x[2]) if planar else (x[..., 0], x[..., 1], x[..., 2])
    out = c[0] * c[0]
    out += c[1] * c[1]
    out += c[2] * c[2]
    out /= np.float32(3)
    return np.sqrt(out, out=out)


def _raw_distance(frame: np.ndarray, plate_roots: np.ndarray) -> np.ndarray:
    """Distance in root units (perceptual units / _SCALE), (H, W) float32; NaN stays NaN."""
    diff = cv2.absdiff(_roots(frame), plate_roots).reshape(frame.shape)
    return _max3(diff)


def _distance_to(frame: np.ndarray, plate_roots: np.ndarray) -> np.ndarray:
    dist = _raw_distance(frame, plate_roots)
    dist *= np.float32(_SCALE)
    # A NaN pixel in the frame (a broken EXR) is not evidence of a person.
    np.nan_to_num(dist, copy=False, nan=0.0, posinf=0.0)
    return dist


def colour_distance(frame: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """Largest per-channel perceptual difference between a frame and the plate.

    Parameters
    ----------
    frame, plate : (H, W, 3) ndarray of float32
        Scene-linear images of the same size.

    Returns
    -------
    distance : (H, W) ndarray of float32
        ``max_c |p(frame_c) - p(plate_c)|`` (:func:`perceptual` units; NaN
        pixels give 0).
    """
    frame = _check_image(frame, "frame")
    plate = _check_image(plate, "plate")
    if frame.shape != plate.shape:
        raise InputError(f"frame shape {frame.shape} differs from plate shape {plate.shape}")
    return _distance_to(frame, _roots(plate))


def auto_threshold(distance: np.ndarray) -> float:
    """Estimate ``T_d`` from the noise level of a distance image.

    Parameters
    ----------
    distance : (H, W) ndarray
        Output of :func:`colour_distance`.

    Returns
    -------
    float
        ``max(0.02, 8 * median(distance))``; the median is taken over a
        regular subsample of at most 65536 pixels.

    Notes
    -----
    The median is dominated by the background (the walker covers a minority
    of the pixels), and for per-channel Gaussian noise of deviation ``s`` it
    is about ``1.27 s``, so the threshold sits near ``10 s``.  The floor keeps a
    noise-free render from turning antialiasing and plate rounding into matte.
    """
    d = np.asarray(distance)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"distance: expected a non-empty (H, W) array, got shape {d.shape}")
    step = max(1, int(np.sqrt(d.size / _AUTO_SAMPLES)))
    sample = d[::step, ::step]
    return float(max(_AUTO_FLOOR, _AUTO_K * float(np.median(sample))))


@dataclass(frozen=True)
class MatteOptions:
    """Settings of the difference matte (one object for a whole shot).

    Parameters
    ----------
    threshold : float, "auto" or None
        ``T_d`` in :func:`perceptual` units.  None uses
        :data:`DEFAULT_THRESHOLD`; ``"auto"`` estimates it per frame from the
        frame's own noise (:func:`auto_threshold`).
    open_px : int
        Half-size ``r`` of the square opening that removes speckles and
        anything thinner than ``2r + 1`` pixels (0 = none).
    close_px : int
        Radius in pixels of the round closing that mends cracks (0 = none).
    fill_holes_frac : float
        Holes (background enclosed by the matte) smaller than this fraction
        of the kept matte's area are filled: they are where the person's
        colour matches the background.  Larger ones (between an arm and the
        body) stay open.  0 fills none.
    min_area_frac : float
        Components smaller than this fraction of the frame are dropped.
    keep : {"walker", "all"}
        ``"walker"``: the largest component plus every component whose
        bounding box comes within ``near_frac`` of its height of the largest
        one's (a walker split by a pillar keeps both halves).  ``"all"``: every
        component of at least ``min_area_frac``.
    near_frac : float
        See ``keep``.
    method : {"adaptive", "difference"}
        ``"adaptive"`` (default): the real-conditions matte below, where
        ``threshold`` is only the floor of a seed's difference (default
        0.03).  ``"difference"``: one threshold ``T_d`` for every pixel
        (the options from here on are ignored).
    noise_k : float
        Adaptive: a pixel is a confident *seed* where some channel differs
        from the plate by more than ``noise_k`` times that pixel's noise
        (and by at least the floor).
    grow_k : float
        Adaptive: weaker evidence joins a seed's region where the difference,
        averaged over a ``(2 smooth_px + 1)`` square, exceeds ``grow_k``
        times the noise of such an average (measured on the frame itself, so
        that correlated, compressed noise is not taken for a walker), and
        the pixel's own difference exceeds 1.5 times its noise.
    smooth_px : int
        Adaptive: radius of that averaging square (0 = per pixel).
    noise_floor : float
        Adaptive: the least noise (perceptual units) assumed for a pixel, so
        that a noise-free render or a flat 8-bit plate is not infinitely
        sensitive.
    gain : bool
        Adaptive: fit each frame's gain and offset per channel against the
        plate on likely background pixels (a robust, iterated fit) before
        differencing.
    shadows : bool
        Adaptive: remove shadows: pixels whose colour (averaged over the
        smoothing square) is the plate's scaled by a factor in
        ``shadow_range`` with the plate's chromaticity (within
        ``shadow_chroma``), after Cucchiara et al. 2003.  Faint ones (at
        least 0.75 of the plate) go wherever they are (a walker darkens the
        wall beside them); darker ones only on the ground, from a little
        above the feet down.  The lower bound keeps dark clothing: a dark
        garment is much darker than a shadow.
    shadow_range : tuple of float
        Adaptive: (lowest, highest) brightness ratio, linear, of a shadow.
        A shadow region must also hold pixels at most 0.8 times as bright
        as the plate (its core): a faint darkening alone, with no darker
        core, is as likely low-contrast clothing.
    shadow_chroma : float
        Adaptive: largest chromaticity change of a shadow, as a fraction of
        its brightness.
    reflections : bool
        Adaptive: find the contact line (where the matte below mirrors the
        matte above, dimmer) and remove the mirrored copy below it.
    temporal : bool
        Adaptive (in :func:`iter_mattes`): weak evidence next to the
        previous frame's matte seeds a region too, so low-contrast clothing
        found in one frame stays in the next.
    """

    threshold: float | str | None = None
    open_px: int = 1
    close_px: int = 2
    fill_holes_frac: float = 0.02
    min_area_frac: float = 0.0005
    keep: str = "walker"
    near_frac: float = 0.25
    method: str = "adaptive"
    noise_k: float = 5.0
    grow_k: float = 4.0
    smooth_px: int = 2
    noise_floor: float = 0.004
    gain: bool = True
    shadows: bool = True
    shadow_range: tuple = (0.3, 0.95)
    shadow_chroma: float = 0.03
    reflections: bool = True
    temporal: bool = True

    def __post_init__(self):
        t = self.threshold
        if isinstance(t, str):
            if t != "auto":
                raise InputError(f"threshold: expected a number, 'auto' or None, got {t!r}")
        elif t is not None:
            if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(t) or t <= 0:
                raise InputError(f"threshold: expected a positive number, 'auto' or None, "
                                 f"got {t!r}")
            object.__setattr__(self, "threshold", float(t))
        for name in ("open_px", "close_px"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise InputError(f"{name}: expected a non-negative integer, got {v!r}")
            object.__setattr__(self, name, int(v))
        for name in ("fill_holes_frac", "min_area_frac", "near_frac"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(v) or v < 0:
                raise InputError(f"{name}: expected a non-negative number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if self.keep not in ("walker", "all"):
            raise InputError(f"keep: expected 'walker' or 'all', got {self.keep!r}")
        if self.method not in ("adaptive", "difference"):
            raise InputError(f"method: expected 'adaptive' or 'difference', got {self.method!r}")
        for name in ("noise_k", "grow_k", "noise_floor", "shadow_chroma"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not np.isfinite(v) or v <= 0:
                raise InputError(f"{name}: expected a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        v = self.smooth_px
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 <= v <= 16:
            raise InputError(f"smooth_px: expected an integer from 0 to 16, got {v!r}")
        object.__setattr__(self, "smooth_px", int(v))
        for name in ("gain", "shadows", "reflections", "temporal"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise InputError(f"{name}: expected true or false, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        r = self.shadow_range
        try:
            lo, hi = (float(x) for x in r)
        except (TypeError, ValueError):
            raise InputError(f"shadow_range: expected two numbers [low, high], got {r!r}") \
                from None
        if not 0 < lo < hi < 1:
            raise InputError(f"shadow_range: expected 0 < low < high < 1, got {r!r}")
        object.__setattr__(self, "shadow_range", (lo, hi))

    def threshold_for(self, distance: np.ndarray) -> float:
        """The ``T_d`` to use on one frame's distance image."""
        if self.threshold is None:
            return DEFAULT_THRESHOLD
        if self.threshold == "auto":
            return auto_threshold(distance)
        return float(self.threshold)


def _kernel(shape: int, radius: int) -> np.ndarray:
    return cv2.getStructuringElement(shape, (2 * radius + 1, 2 * radius + 1))


def _keep_components(mask: np.ndarray, opts: MatteOptions, frame_px: int) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros(mask.shape, bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    big = np.flatnonzero(areas >= opts.min_area_frac * frame_px) + 1
    if big.size == 0:
        return np.zeros(mask.shape, bool)
    if opts.keep == "walker":
        main = big[np.argmax(stats[big, cv2.CC_STAT_AREA])]
        x0, y0, w0, h0 = (stats[main, i] for i in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP,
                                                   cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
        x = stats[big, cv2.CC_STAT_LEFT]
        y = stats[big, cv2.CC_STAT_TOP]
        w = stats[big, cv2.CC_STAT_WIDTH]
        h = stats[big, cv2.CC_STAT_HEIGHT]
        # Gap between bounding boxes along each axis (0 where they overlap).
        gap_x = np.maximum(0, np.maximum(x - (x0 + w0), x0 - (x + w)))
        gap_y = np.maximum(0, np.maximum(y - (y0 + h0), y0 - (y + h)))
        big = big[np.maximum(gap_x, gap_y) <= opts.near_frac * h0]
    # One cv2.compare per kept label beats a lookup through the int32 label
    # image; a frame keeps few components.
    kept = np.zeros(mask.shape, np.uint8)
    for label in big.tolist():
        kept |= cv2.compare(labels, label, cv2.CMP_EQ)
    return kept > 0


def _fill_holes(mask: np.ndarray, max_area: float) -> np.ndarray:
    if max_area < 1:
        return mask
    # Holes lie inside the matte's bounding box: label the background there
    # only, with a one-pixel frame of background so that the outside is one
    # component touching the border.
    ys, xs = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    y0, y1, x0, x1 = ys[0], ys[-1] + 1, xs[0], xs[-1] + 1
    inverse = np.ones((y1 - y0 + 2, x1 - x0 + 2), np.uint8)
    inverse[1:-1, 1:-1] = ~mask[y0:y1, x0:x1]
    n, labels, stats, _ = cv2.connectedComponentsWithStats(inverse, connectivity=4)
    h, w = inverse.shape
    left, top = stats[:, cv2.CC_STAT_LEFT], stats[:, cv2.CC_STAT_TOP]
    right = left + stats[:, cv2.CC_STAT_WIDTH]
    bottom = top + stats[:, cv2.CC_STAT_HEIGHT]
    enclosed = (left > 0) & (top > 0) & (right < w) & (bottom < h)
    small = enclosed & (stats[:, cv2.CC_STAT_AREA] <= max_area)
    small[0] = False  # label 0 is the matte itself in the inverse image
    if not small.any():
        return mask
    out = mask.copy()
    out[y0:y1, x0:x1] |= small[labels[1:-1, 1:-1]]
    return out


def _clean(raw: np.ndarray, opts: MatteOptions) -> np.ndarray:
    # Cleaned in the box around the pixels, wide enough that the closing's
    # dilation and erosion never reach its edge: the same result.
    box = _box_of(raw, opts.open_px + 2 * opts.close_px + 2)
    if box is None:
        return np.zeros(raw.shape, bool)
    y0, y1, x0, x1 = box
    out = np.zeros(raw.shape, bool)
    out[y0:y1, x0:x1] = _clean_box(raw[y0:y1, x0:x1], opts, raw.size)
    return out


def _clean_box(raw: np.ndarray, opts: MatteOptions, frame_px: int) -> np.ndarray:
    mask = raw.astype(np.uint8)
    # A square opening removes whatever is thinner than 2r+1 pixels and
    # keeps corners (feet, shoulders); a round closing mends cracks without
    # adding corners of its own.
    if opts.open_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _kernel(cv2.MORPH_RECT, opts.open_px))
    if opts.close_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                                _kernel(cv2.MORPH_ELLIPSE, opts.close_px))
    kept = _keep_components(mask, opts, frame_px)
    if opts.fill_holes_frac > 0 and kept.any():
        kept = _fill_holes(kept, opts.fill_holes_frac * np.count_nonzero(kept))
    return kept


def _matte(frame, plate_roots, opts, return_distance):
    # The offset sqrt(c) and the scale of perceptual() cancel or move into
    # the threshold, so the per-frame work is three cv2 passes and a maximum.
    if opts.threshold == "auto" or return_distance:
        dist = _distance_to(frame, plate_roots)
        raw = dist > opts.threshold_for(dist)
    else:
        dist = _raw_distance(frame, plate_roots)
        raw = dist > np.float32(opts.threshold_for(dist) / _SCALE)
    matte = _clean(raw, opts)
    return (matte, dist) if return_distance else matte


def compute_matte(frame: np.ndarray, plate: np.ndarray, *, threshold=None, open_px: int = 1,
                  close_px: int = 2, fill_holes_frac: float = 0.02,
                  min_area_frac: float = 0.0005, keep: str = "walker", near_frac: float = 0.25,
                  return_distance: bool = False, options: MatteOptions | None = None,
                  noise: np.ndarray | None = None):
    """The walker's matte in one frame.

    Parameters
    ----------
    frame, plate : (H, W, 3) ndarray of float32
        The frame and the clean plate, scene-linear, same size.
    threshold, open_px, close_px, fill_holes_frac, min_area_frac, keep, near_frac
        See :class:`MatteOptions`; these make the plain difference matte
        (``method="difference"``).  Ignored when ``options`` is given.
    return_distance : bool
        Also return the soft distance image (for debugging and tuning).
    options : MatteOptions, optional
        All the options (``MatteOptions()`` is the adaptive matte, here one
        frame without the previous frame's help).
    noise : (H, W, 3) ndarray, optional
        Adaptive matte: per-pixel noise of the background, linear standard
        deviations (:func:`walkswap.background.plate_noise`).

    Returns
    -------
    matte : (H, W) ndarray of bool
        True on the walker.
    distance : (H, W) ndarray of float32
        Only with ``return_distance``: :func:`colour_distance`.

    Raises
    ------
    InputError
        Images of the wrong shape or dtype, or invalid options.
    """
    if options is None:
        opts = MatteOptions(threshold=threshold, open_px=open_px, close_px=close_px,
                            fill_holes_frac=fill_holes_frac, min_area_frac=min_area_frac,
                            keep=keep, near_frac=near_frac, method="difference")
    elif not isinstance(options, MatteOptions):
        raise InputError(f"options: expected MatteOptions, got {type(options).__name__}")
    else:
        opts = options
    frame = _check_image(frame, "frame")
    plate = _check_image(plate, "plate")
    if frame.shape != plate.shape:
        raise InputError(f"frame shape {frame.shape} differs from plate shape {plate.shape}")
    if opts.method == "adaptive":
        matte = MatteState(plate, noise=noise, options=opts).matte(frame)
        if return_distance:
            return matte, _distance_to(frame, _roots(plate))
        return matte
    return _matte(frame, _roots(plate), opts, return_distance)


def iter_mattes(frames: Iterable[tuple[int, np.ndarray]], plate: np.ndarray,
                options: MatteOptions | None = None, *,
                noise: np.ndarray | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """Stream the mattes of a shot.

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        ``(frame_number, frame)`` with (H, W, 3) float32 scene-linear frames.
    plate : (H, W, 3) ndarray of float32
        The clean plate.
    options : MatteOptions, optional
        Defaults to ``MatteOptions()`` (the adaptive matte).
    noise : (H, W, 3) ndarray, optional
        Per-pixel background noise, linear standard deviations
        (:func:`walkswap.background.plate_noise`); without it the adaptive
        matte estimates one noise level per frame and channel.

    Yields
    ------
    frame_number : int
    matte : (H, W) ndarray of bool

    Raises
    ------
    InputError
        A frame whose size differs from the plate's (naming the frame).
    """
    opts = options if options is not None else MatteOptions()
    if not isinstance(opts, MatteOptions):
        raise InputError(f"options: expected MatteOptions, got {type(opts).__name__}")
    plate = _check_image(plate, "plate")
    plate_roots = _roots(plate)
    state = MatteState(plate, noise=noise, options=opts) if opts.method == "adaptive" else None
    for number, frame in frames:
        frame = np.asarray(frame)
        if frame.shape != plate.shape:
            raise InputError(f"frame shape {frame.shape} differs from plate shape {plate.shape}",
                             frame=number)
        frame = _check_image(frame, "frame")
        if state is not None:
            yield number, state.matte(frame)
        else:
            yield number, _matte(frame, plate_roots, opts, False)


# --------------------------------------------------------------------------
# The adaptive matte: per-pixel noise, gain, hysteresis, shadows, reflections

# Median of sqrt(chi2_3 / 3): the RMS over three channels of unit Gaussian noise.
_RMS3_MEDIAN = 0.8880
# Seed floor (perceptual units) where `threshold` is None or "auto".
_SEED_FLOOR = 0.03
# A pixel joining a seed's region must itself differ by this many noise units (RMS).
_GROW_PIXEL_K = 1.5
# ... and one within smooth_px of that region's edge, this many.
_EDGE_PIXEL_K = 2.0
# Gain fit: pixels on a grid of about this many, inlier bound in noise units.
_GAIN_SAMPLES = 1 << 14
_GAIN_INLIER_K = 3.0
# Shadows lie on the ground: only the lower part of the walker's region is tested.
_SHADOW_FROM = 0.55
# A shadow region must hold a core at most this bright (relative to the plate):
# a faint, plate-coloured darkening alone is as likely low-contrast clothing.
_SHADOW_CORE = 0.8
# A faint shadow (at least this bright) is removed wherever it lies: a walker
# lit by the room's lights darkens the wall beside and behind them.
_SHADOW_FAINT = 0.75
# ... and lies no higher than this fraction of the walker's height above the feet.
_SHADOW_ABOVE_FEET = 0.04
# Reflections: the blend weight of a mirrored pixel, and the search below the matte.
_REFLECT_RHO = (0.03, 0.8)
_REFLECT_SEARCH = 0.45


def _slope(linear: np.ndarray) -> np.ndarray:
    """d perceptual / d linear at ``linear`` (float32)."""
    return (np.float32(_SCALE) * np.float32(0.5)
            / np.sqrt(np.maximum(linear, 0.0) + np.float32(_TOE))).astype(np.float32)


def _box(img: np.ndarray, r: int) -> np.ndarray:
    if r <= 0:
        return img
    return cv2.blur(img, (2 * r + 1, 2 * r + 1), borderType=cv2.BORDER_REFLECT)


def _gain_step(h: int, w: int) -> int:
    """The sampling step of :func:`_fit_gain` on an ``h`` x ``w`` frame."""
    return max(1, int(np.ceil(np.sqrt(h * w / _GAIN_SAMPLES))))


def _fit_gain(frame, plate, sigma_lin, valid):
    """Per-channel ``frame ~ a * plate + b`` on likely-background pixels; (a, b) float32 (3,)."""
    step = _gain_step(*frame.shape[:2])
    return _fit_gain_samples(frame[::step, ::step], plate[::step, ::step],
                             sigma_lin[::step, ::step], valid[::step, ::step])


def _fit_gain_samples(frame, plate, sigma_lin, valid):
    """:func:`_fit_gain` on the sampled pixels (every ``_gain_step``-th row and column)."""
    # Channels first, (3, n): every reduction below runs along the fast
    # axis (over (n, 3) rows numpy sums three values at a time, ~10x slower).
    def planes(x):
        return np.ascontiguousarray(x.reshape(-1, 3).T, dtype=np.float64)

    f, p, s = planes(frame), planes(plate), planes(sigma_lin)
    ok = valid.reshape(-1) & np.all(np.isfinite(f), axis=0)
    a = np.ones(3)
    b = np.zeros(3)
    # Start from the median ratio (a large exposure change puts every pixel
    # outside a first inlier bound), then iterate least squares on inliers.
    bright = ok & np.all(p > 0.02, axis=0)
    if np.count_nonzero(bright) >= 50:
        ratio = np.compress(bright, f, axis=1) / np.compress(bright, p, axis=1)
        a = np.array([_median(row) for row in ratio])
    for it in range(3):
        r = (f - (a[:, None] * p + b[:, None])) / s
        k = _GAIN_INLIER_K * (2.0 if it == 0 else 1.0)
        inl = ok & np.all(np.abs(r) <= k, axis=0)
        n = np.count_nonzero(inl)
        if n < 50:
            return np.ones(3, np.float32), np.zeros(3, np.float32)
        # (compress keeps the rows contiguous; p[:, inl] would not)
        pc, fc = np.compress(inl, p, axis=1), np.compress(inl, f, axis=1)
        mp, mf = pc.mean(axis=1), fc.mean(axis=1)
        dp = pc - mp[:, None]
        var = (dp * dp).mean(axis=1)
        cov = (dp * (fc - mf[:, None])).mean(axis=1)
        # Too little range of plate values for an offset: gain alone.
        flat = var < 0.02 ** 2
        a = np.where(flat, (pc * fc).sum(axis=1) / np.maximum((pc * pc).sum(axis=1), 1e-12),
                     cov / np.maximum(var, 1e-12))
        b = np.where(flat, 0.0, mf - a * mp)
    a = np.clip(a, 0.25, 4.0)
    return a.astype(np.float32), b.astype(np.float32)


def _box_of(mask: np.ndarray, margin: int = 0):
    """``(y0, y1, x0, x1)`` around ``mask``'s pixels, ``margin`` wider and clipped to
    the image, its start rounded down to even (OpenCV labels 2x2 blocks: a crop
    keeps their alignment); None if empty."""
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    if w == 0 or h == 0:
        return None
    rows, cols = mask.shape
    y0, x0 = max(0, y - margin), max(0, x - margin)
    return (y0 - y0 % 2, min(rows, y + h + margin), x0 - x0 % 2,
            min(cols, x + w + margin))


def _hysteresis(strong: np.ndarray, weak: np.ndarray, min_seed: int) -> np.ndarray:
    """Connected regions of ``weak | strong`` holding at least ``min_seed`` strong pixels."""
    region = weak | strong
    out = np.zeros(strong.shape, bool)
    box = _box_of(region)
    if box is None:
        return out
    # Labelled in the box around the region only: the same components.
    y0, y1, x0, x1 = box
    n, labels = cv2.connectedComponents(region[y0:y1, x0:x1].view(np.uint8), connectivity=8)
    if n <= 1:
        return out
    counts = np.bincount(labels[strong[y0:y1, x0:x1]], minlength=n)
    keep = counts >= max(1, min_seed)
    keep[0] = False
    out[y0:y1, x0:x1] = keep[labels]
    return out


def _main_box(mask: np.ndarray):
    """Rows and columns (y0, y1, x0, x1) of the largest component of ``mask``; None if empty."""
    box = _box_of(mask)
    if box is None:
        return None
    by, _, bx, _ = box
    n, labels, stats, _ = cv2.connectedComponentsWithStats(
        np.ascontiguousarray(mask[box[0]:box[1], box[2]:box[3]]).view(np.uint8), connectivity=8)
    if n <= 1:
        return None
    i = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h = (int(stats[i, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP,
                                              cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT))
    return by + y, by + y + h, bx + x, bx + x + w


def _shadow_pixels(frame, plate, sigma_lin, opts, r):
    """Shadow tests (after Cucchiara et al. 2003) on frame and plate averaged over ``r``.

    Returns ``(shade, core, faint)``: the pixel is the plate darkened to a
    ratio within ``shadow_range`` with the plate's chromaticity; the same at
    most 0.8 times as bright; the same at least 0.75 times as bright.
    """
    f = _box(frame.astype(np.float32), r)
    p = _box(plate.astype(np.float32), r)
    pp = np.einsum("ijc,ijc->ij", p, p) + np.float32(1e-8)
    ratio = np.einsum("ijc,ijc->ij", f, p) / pp
    resid = f - ratio[..., None] * p
    err = np.sqrt(np.einsum("ijc,ijc->ij", resid, resid))
    size = ratio * np.sqrt(pp)
    noise = np.sqrt(np.einsum("ijc,ijc->ij", sigma_lin, sigma_lin)) / np.float32(2 * r + 1)
    lo, hi = opts.shadow_range
    shade = (ratio >= lo) & (ratio <= hi) & (err <= opts.shadow_chroma * size + noise)
    return shade, shade & (ratio <= _SHADOW_CORE), shade & (ratio >= _SHADOW_FAINT)


def _reflection_pixels(region, mask, r, neutral=None, shadow_lo=0.3):
    """Pixels of ``mask`` below the contact line that mirror the matte above it, dimmer.

    ``region(y0, y1, x0, x1)`` gives the frame, the (gain-corrected) plate and
    the linear noise there (:meth:`_Front.region`).  Returns ``(removed,
    contact_row)``; ``removed`` is all False (and the row None) where no line
    explains a reflection.
    """
    box = _main_box(mask)
    removed = np.zeros(mask.shape, bool)
    if box is None:
        return removed, None
    y0, y1, x0, x1 = box
    height = y1 - y0
    if height < 12:
        return removed, None
    m = mask[y0:y1, x0:x1]
    frame, plate, sigma_lin = region(y0, y1, x0, x1)
    # Averaged over the smoothing square: a low-contrast leg's noisy
    # difference must not pass for a dimmer copy of itself.
    f = _box(frame.astype(np.float32), r)
    p = _box(plate.astype(np.float32), r)
    d = f - p
    s = np.sqrt(_dot3(sigma_lin, sigma_lin)) / np.float32(2 * r + 1)
    dn = np.sqrt(_dot3(d, d))
    # The per-pixel sums that do not depend on the line (the same values as
    # summed for the rows each line takes).
    p_p = _dot3(p, p)
    f_f = _dot3(f, f)
    f_p = _dot3(f, p)
    # channel planes: the sums below take rows of each (no 3-long last axis)
    fc = [np.ascontiguousarray(f[..., k]) for k in range(3)]
    pc = [np.ascontiguousarray(p[..., k]) for k in range(3)]
    lo_rho, hi_rho = _REFLECT_RHO

    def explain(c):
        """(explained, unexplained) masks of the rows below line ``c`` (box rows)."""
        rows = np.arange(c + 1, height)
        src = 2 * c - rows
        ok = src >= 0
        rows, src = rows[ok], src[ok]
        if rows.size == 0:
            return None
        here = m[rows]
        # The floor here, dimmed by a shadow (a), plus the mirrored colour
        # (rho): f = a p + rho m, fitted per pixel by least squares.
        pm = [c[rows] for c in pc]
        mm = [c[src] for c in fc]
        fr = [c[rows] for c in fc]
        spp = p_p[rows]
        smm = np.maximum(f_f[src], 1e-10)
        spm = _sum3(pm[0] * mm[0], pm[1] * mm[1], pm[2] * mm[2])
        sfp = f_p[rows]
        sfm = _sum3(fr[0] * mm[0], fr[1] * mm[1], fr[2] * mm[2])
        det = spp * smm - spm * spm
        ok_det = det > 1e-6 * spp * smm
        det = np.where(ok_det, det, 1.0)
        a_sh = (smm * sfp - spm * sfm) / det
        rho = (spp * sfm - spm * sfp) / det
        e = [fr[k] - a_sh * pm[k] - rho * mm[k] for k in range(3)]
        en = np.sqrt(_sum3(e[0] * e[0], e[1] * e[1], e[2] * e[2]))
        # Dimmer by more than the noise of rho: a copy of the same colour is
        # the walker itself.
        margin = 2.0 * s[rows] / np.sqrt(smm)
        good = (m[src] & here & ok_det & (rho >= lo_rho) & (rho + margin <= hi_rho)
                & (a_sh >= shadow_lo * (1.0 - rho)) & (a_sh + rho <= 1.1)
                & (en <= 0.35 * dn[rows] + 2.5 * s[rows]))
        bad = here & ~good
        if neutral is not None:
            bad &= ~neutral[y0:y1, x0:x1][rows]
        return rows, good, bad

    best, best_c = 0, None
    step = max(1, height // 30)
    first = max(1, int(height * (1.0 - _REFLECT_SEARCH)))

    def score(c):
        out = explain(c)
        if out is None:
            return -1
        _, good, bad = out
        return int(np.count_nonzero(good)) - int(np.count_nonzero(bad))

    cands = list(range(first, height - 1, step))
    scores = [score(c) for c in cands]
    if not scores:
        return removed, None
    k = int(np.argmax(scores))
    best, best_c = scores[k], cands[k]
    if step > 1:
        for c in range(max(first, best_c - step + 1), min(height - 1, best_c + step)):
            sc = score(c)
            if sc > best:
                best, best_c = sc, c
    if best_c is None or best < max(20, 0.01 * np.count_nonzero(m)):
        return removed, None
    rows, good, _ = explain(best_c)
    removed[y0 + rows, x0:x1] = good
    return removed, y0 + best_c


def _refine_edge(mask, frame, plate, sigma_lin):
    """Move the matte's edge to where the walker covers half a pixel.

    An edge pixel is ``alpha * F + (1 - alpha) * B`` in linear light, with
    ``B`` its plate colour and ``F`` the walker's colour, read off the
    nearby inside pixels (their mean); it is in the matte where the
    projected ``alpha`` is at least 0.5.  Only pixels within one pixel of the
    edge change, and only where ``F`` differs from ``B`` by over 4 noise
    units (elsewhere alpha would be noise).
    """
    inner = cv2.erode(mask.astype(np.uint8), _kernel(cv2.MORPH_RECT, 1))
    outer = cv2.dilate(mask.astype(np.uint8), _kernel(cv2.MORPH_RECT, 1))
    ring = (outer > 0) & (inner == 0)
    w = inner.astype(np.float32)
    k = (7, 7)
    count = cv2.blur(w, k)
    fg = cv2.blur(frame * w[..., None], k) / np.maximum(count, 1e-6)[..., None]
    span = fg - plate
    ss = np.einsum("ijc,ijc->ij", span, span)
    alpha = np.einsum("ijc,ijc->ij", frame - plate, span) / np.maximum(ss, 1e-12)
    sure = ss > 16.0 * np.einsum("ijc,ijc->ij", sigma_lin, sigma_lin)
    decide = ring & (count > 0.05) & sure
    out = mask.copy()
    out[decide] = alpha[decide] >= 0.5
    return out


# Rows/columns around the matte's box that _refine_edge reads: the ring one
# pixel outside it, the 7x7 average (3) around that, and one to spare.
_EDGE_MARGIN = 6


@dataclass
class _Front:
    """What :meth:`MatteState.matte` decides on, per pixel, and where it looks closer.

    ``z`` is the difference from the gain-corrected plate in units of its
    noise (H, W, 3), ``zr`` and ``absz`` its root mean square and largest
    magnitude over the channels, ``adelta`` the largest perceptual
    difference, ``finite`` the pixels where frame and plate are finite
    (``z`` is (3, H, W) where ``planar``).
    ``region(y0, y1, x0, x1)`` gives the frame (NaN as 0), the gain-corrected
    plate and the linear noise in a box: whole-frame arrays sliced on the
    numpy path, computed for the box alone on the compiled one (the same
    values).
    """

    z: np.ndarray
    zr: np.ndarray
    absz: np.ndarray
    adelta: np.ndarray
    finite: np.ndarray
    gain: np.ndarray
    offset: np.ndarray
    region: object
    planar: bool = False  # z (3, H, W) rather than (H, W, 3)


def _front_numpy(frame, plate, valid, noise, opts) -> _Front:
    """The front end in numpy (the reference; also where no noise model is given)."""
    f = np.nan_to_num(frame.astype(np.float32, copy=False), nan=0.0, posinf=0.0)
    finite = np.all(np.isfinite(frame), axis=2) & valid
    pp = perceptual(plate)
    pf = perceptual(f)
    slope = _slope(plate)
    if noise is not None:
        sigma_p = noise * slope
    else:
        # One level per channel: the median |difference| of a normal is
        # 0.674 s (over the pixels where the plate is finite: a plate's NaN
        # pixel would make the level NaN, and the matte empty).
        absd = np.abs(pf - pp)[::2, ::2]
        med = np.array([_noise_level(absd[..., c]) for c in range(3)], np.float32)
        sigma_p = np.broadcast_to(med, plate.shape)
    sigma_p = np.maximum(sigma_p, np.float32(opts.noise_floor))
    sigma_lin = sigma_p / slope
    gain, offset = np.ones(3, np.float32), np.zeros(3, np.float32)
    if opts.gain:
        gain, offset = _fit_gain(f, plate, sigma_lin, finite)
        plate = plate * gain + offset
        pp = perceptual(plate)
        sigma_p = sigma_p * gain * _slope(plate) / slope
        sigma_p = np.maximum(sigma_p, np.float32(opts.noise_floor))
        sigma_lin = sigma_p / _slope(plate)
    delta = pf - pp
    delta[~finite] = 0.0
    z = delta / sigma_p
    zr = _rms3(z)

    def region(y0, y1, x0, x1):
        return f[y0:y1, x0:x1], plate[y0:y1, x0:x1], sigma_lin[y0:y1, x0:x1]

    return _Front(z=z, zr=zr, absz=_max3(np.abs(z)), adelta=_max3(np.abs(delta)),
                  finite=finite, gain=gain, offset=offset, region=region)


class _ShotArrays:
    """A shot's per-pixel constants for the compiled front end (made once per state).

    Channel planes, (3, H*W) each: the compiled loops read one plane at a time;
    :meth:`box` gives a part of them as (rows, cols, 3) for the numpy steps.
    """

    def __init__(self, plate, noise, noise_floor):
        self.plate = np.ascontiguousarray(plate, dtype=np.float32)
        self.floor = np.float32(noise_floor)
        self.shape = self.plate.shape[:2]
        slope = _slope(self.plate)

        def planes(x):
            return np.ascontiguousarray(np.moveaxis(x, 2, 0)).reshape(3, -1)

        self.plate_planes = planes(self.plate)
        self.slope_planes = planes(slope)
        # Without a noise model each frame has its own level (frame_sigma).
        self.sigma_planes = None if noise is None else \
            planes(np.maximum(noise * slope, self.floor))

    def frame_sigma(self, jit, frame_planes, k) -> np.ndarray:
        """The numpy path's noise of a frame without a noise model, (3, H*W):
        one :func:`_noise_level` per channel of the difference from the plate
        (not gain-corrected), at least the floor."""
        n = frame_planes[0].size
        d0 = np.empty(n, np.float32)
        sigma = np.empty((3, n), np.float32)
        one, zero = np.float32(1.0), np.float32(0.0)
        for c, plane in enumerate(frame_planes):
            jit.difference(plane.reshape(-1), self.plate_planes[c], one, zero,
                           k["toe"], k["toe_root"], k["scale"], d0)
            level = _noise_level(np.abs(d0.reshape(self.shape)[::2, ::2]))
            sigma[c] = np.maximum(level, self.floor)
        return sigma

    def box(self, planes, rows, cols):
        """``planes`` (3, H*W) at ``[rows, cols]`` as an (h, w, 3) view: the same values."""
        return np.moveaxis(planes.reshape(3, *self.shape)[:, rows, cols], 0, 2)

    def sigma_lin(self, sigma_planes, rows, cols):
        """The linear noise before the gain, ``sigma_p / slope``, at ``[rows, cols]``."""
        return self.box(sigma_planes, rows, cols) / self.box(self.slope_planes, rows, cols)


_F32 = {name: np.float32(v) for name, v in
        (("toe", _TOE), ("toe_root", _TOE_ROOT), ("scale", _SCALE))}
_F32["half_scale"] = _F32["scale"] * np.float32(0.5)
_NO_FLOOR = np.float32(-np.inf)


def _front_jit(jit, frame, shot: _ShotArrays, valid, opts) -> _Front:
    """:func:`_front_numpy` (with a noise model) in compiled loops; the same bits."""
    frame = np.ascontiguousarray(frame, dtype=np.float32)
    h, w, _ = frame.shape
    n = h * w
    k = _F32
    planes = cv2.split(frame)
    sigma_p = shot.sigma_planes if shot.sigma_planes is not None \
        else shot.frame_sigma(jit, planes, k)
    gain, offset = np.ones(3, np.float32), np.zeros(3, np.float32)
    if opts.gain:
        step = _gain_step(h, w)
        sample = frame[::step, ::step]
        ok = np.all(np.isfinite(sample), axis=2) & valid[::step, ::step]
        sample = np.nan_to_num(sample, nan=0.0, posinf=0.0)
        every = slice(None, None, step)
        gain, offset = _fit_gain_samples(sample, shot.plate[every, every],
                                         shot.sigma_lin(sigma_p, every, every), ok)
    d = np.empty((3, h, w), np.float32)
    z = np.empty((3, h, w), np.float32)
    sigma = np.empty((3, n), np.float32) if opts.gain else sigma_p
    num = np.empty(n, np.float32)
    for c, plane in enumerate(planes):
        dc = d[c].reshape(-1)
        jit.difference(plane.reshape(-1), shot.plate_planes[c], gain[c], offset[c],
                       k["toe"], k["toe_root"], k["scale"], dc)
        if opts.gain:
            # sigma_p * gain * slope(plate') / slope(plate), at least the floor.
            jit.noise(sigma_p[c], shot.plate_planes[c], gain[c], offset[c],
                      k["toe"], k["half_scale"], num)
            jit.ratio(num, shot.slope_planes[c], shot.floor, sigma[c])
        jit.ratio(dc, sigma[c], _NO_FLOOR, z[c].reshape(-1))
    # A finite sum means finite values (a NaN or inf would carry through it;
    # an overflow only sends a finite frame down the exact test).
    with np.errstate(invalid="ignore", over="ignore"):
        total = frame.sum(dtype=np.float32)
    if np.isfinite(total):
        finite = valid.copy()
    else:
        finite = np.all(np.isfinite(frame), axis=2) & valid
    bad = ~finite
    if bad.any():
        # delta = 0 there: z = 0 / sigma_p (NaN where the plate is NaN).
        d[:, bad] = 0.0
        z[:, bad] = np.float32(0.0) / sigma.reshape(3, h, w)[:, bad]
    # root mean square and largest magnitude over the channels, one pass each
    zr = np.empty((h, w), np.float32)
    absz = np.empty((h, w), np.float32)
    adelta = np.empty((h, w), np.float32)
    jit.rms_abs_max(z.reshape(3, n), zr.reshape(-1), absz.reshape(-1))
    jit.abs_max(d.reshape(3, n), adelta.reshape(-1))

    last = {}

    def compute(y0, y1, x0, x1):
        # The numpy path's operations on the box alone.
        rows, cols = slice(y0, y1), slice(x0, x1)
        f = np.nan_to_num(frame[rows, cols], nan=0.0, posinf=0.0)
        plate = shot.plate[rows, cols]
        if not opts.gain:
            return f, plate, shot.sigma_lin(sigma_p, rows, cols)
        plate = plate * gain + offset
        slope_g = _slope(plate)
        sigma_r = (shot.box(sigma_p, rows, cols) * gain * slope_g
                   / shot.box(shot.slope_planes, rows, cols))
        sigma_r = np.maximum(sigma_r, shot.floor)
        return f, plate, sigma_r / slope_g

    def region(y0, y1, x0, x1):
        # pixel by pixel: a box inside the last one asked for is a part of it
        # (the frame's shadow, reflection and edge steps ask for nested boxes)
        box = last.get("box")
        if box is None or not (box[0] <= y0 and y1 <= box[1] and box[2] <= x0
                               and x1 <= box[3]):
            last["box"], last["arrays"] = (y0, y1, x0, x1), compute(y0, y1, x0, x1)
            box = last["box"]
        r, c = slice(y0 - box[0], y1 - box[0]), slice(x0 - box[2], x1 - box[2])
        return tuple(a[r, c] for a in last["arrays"])

    return _Front(z=z, zr=zr, absz=absz, adelta=adelta, finite=finite, gain=gain,
                  offset=offset, region=region, planar=True)


@functools.lru_cache(maxsize=1)
def _load_jit():
    """The compiled front end (:mod:`walkswap._matte_jit`), or None.

    None where numba is missing or fails to load, or where ``WALKSWAP_NO_JIT=1``
    (see :mod:`walkswap._jit`); the matte then runs its numpy path.
    """
    return _jit.load("walkswap._matte_jit")


class MatteState:
    """The adaptive matte of a shot, frame after frame (see :class:`MatteOptions`).

    Parameters
    ----------
    plate : (H, W, 3) ndarray of float32
        The clean plate, scene-linear.
    noise : (H, W, 3) ndarray, optional
        Per-pixel noise of the background, linear standard deviations
        (:func:`walkswap.background.plate_noise`).  Without it each frame's
        noise level is estimated per channel from the frame itself (the
        median absolute difference from the plate), the same for every pixel.
    options : MatteOptions, optional

    Attributes
    ----------
    last : dict
        After :meth:`matte`: ``gain`` and ``offset`` (per channel), ``contact_row``
        (None when no reflection was found), ``shadow_px`` and ``reflection_px``
        (pixels removed).
    """

    def __init__(self, plate, *, noise=None, options: MatteOptions | None = None):
        self.options = options if options is not None else MatteOptions()
        self.plate = _check_image(plate, "plate").astype(np.float32, copy=False)
        if noise is not None:
            noise = np.asarray(noise, dtype=np.float32)
            if noise.ndim == 2:
                noise = np.repeat(noise[..., None], 3, axis=2)
            if noise.shape != self.plate.shape:
                raise InputError(f"noise: shape {noise.shape} differs from the plate's "
                                 f"{self.plate.shape}")
            if not np.all(np.isfinite(noise)) or np.any(noise < 0):
                raise InputError("noise: expected finite, non-negative standard deviations")
        self.noise = noise
        self.valid = np.all(np.isfinite(self.plate), axis=2)
        self.prev = None
        self.last = {}
        self._roots = None
        self._shot = None

    def reset(self) -> None:
        """Forget the previous frame (at a cut, or before re-running)."""
        self.prev = None

    def _front(self, frame) -> "_Front":
        """The per-pixel front end of :meth:`matte` (compiled where it can be)."""
        opts = self.options
        jit = _load_jit() if frame.dtype == np.float32 else None
        if jit is None:
            return _front_numpy(frame, self.plate, self.valid, self.noise, opts)
        if self._shot is None:
            self._shot = _ShotArrays(self.plate, self.noise, opts.noise_floor)
        return _front_jit(jit, frame, self._shot, self.valid, opts)

    def matte(self, frame: np.ndarray) -> np.ndarray:
        """The matte of the next frame, (H, W) bool (``method="difference"``: the plain one)."""
        opts = self.options
        frame = _check_image(frame, "frame")
        if frame.shape != self.plate.shape:
            raise InputError(f"frame shape {frame.shape} differs from plate shape "
                             f"{self.plate.shape}")
        if opts.method == "difference":
            if self._roots is None:
                self._roots = _roots(self.plate)
            return _matte(frame, self._roots, opts, False)
        fr = self._front(frame)
        z, zr, finite = fr.z, fr.zr, fr.finite
        gain, offset = fr.gain, fr.offset
        # The noise model may be too optimistic for this frame (a compressed
        # frame, a model without noise): never below what the frame shows.
        zr_scale = max(1.0, float(_median(zr[::2, ::2])) / _RMS3_MEDIAN)
        z /= zr_scale
        zr /= zr_scale
        r = opts.smooth_px
        if fr.planar:
            # cv2's box filter treats channels apart: a plane at a time, the same values.
            zsr = _rms3([_box(plane, r) for plane in z], planar=True)
        else:
            zsr = _rms3(_box(z, r))
        zs_scale = max(float(_median(zsr[::2, ::2])) / _RMS3_MEDIAN, 1.0 / (2 * r + 1))
        zsr /= zs_scale
        t = opts.threshold
        floor = _SEED_FLOOR if t is None or t == "auto" else float(t)
        # max |z / s| over the channels is max |z| / s, bit for bit (division
        # by a positive number is monotone in every rounding).
        strong = (fr.absz / np.float32(zr_scale) > opts.noise_k) & (fr.adelta > floor) & finite
        if opts.open_px:
            strong = cv2.morphologyEx(strong.astype(np.uint8), cv2.MORPH_OPEN,
                                      _kernel(cv2.MORPH_RECT, opts.open_px)) > 0
        weak = (zsr > opts.grow_k) & (zr > _GROW_PIXEL_K) & finite
        # Twice the grow level, averaged, is as sure as a seed.
        strong |= (zsr > 2.0 * opts.grow_k) & weak
        if r:
            # The average blurs the region's edge inwards: pixels within the
            # averaging radius of it that differ on their own join it too.
            edge = cv2.dilate(weak.astype(np.uint8), _kernel(cv2.MORPH_ELLIPSE, r)) > 0
            weak |= edge & (zr > _EDGE_PIXEL_K) & finite
        if opts.temporal and self.prev is not None:
            near = cv2.dilate(self.prev.astype(np.uint8),
                              _kernel(cv2.MORPH_ELLIPSE, max(2, r + 1))) > 0
            strong = strong | (near & weak)
        min_seed = max(4, int(2e-5 * strong.size))
        cand = _hysteresis(strong, weak, min_seed)
        info = {"gain": gain.tolist(), "offset": offset.tolist(), "contact_row": None,
                "shadow_px": 0, "reflection_px": 0}
        shade = core = None
        if opts.shadows and cand.any():
            # Only the candidate's pixels are tested: the box around them,
            # with the averaging radius around it (the same values as over
            # the whole frame: a box filter reads no further).
            rs = max(2, r)
            y0, y1, x0, x1 = _box_of(cand, rs)
            shade, core, faint = (np.zeros(cand.shape, bool) for _ in range(3))
            tests = _shadow_pixels(*fr.region(y0, y1, x0, x1), opts, rs)
            for full, part in zip((shade, core, faint), tests):
                full[y0:y1, x0:x1] = part
        contact = None
        if opts.reflections and cand.any():
            # Shadow-like pixels below the line neither explain nor refute a
            # reflection (the floor under the walker is often both).
            refl, contact = _reflection_pixels(fr.region, cand, max(1, r),
                                               neutral=shade, shadow_lo=opts.shadow_range[0])
            if contact is not None:
                info["reflection_px"] = int(np.count_nonzero(refl))
                info["contact_row"] = int(contact)
                cand &= ~refl
                # What the reflection held up below the line goes with it.
                cand = _hysteresis(strong & cand, cand, min_seed)
        if shade is not None and cand.any():
            shadow = np.zeros(cand.shape, bool)
            y0, y1 = _main_box(cand)[:2]
            # First the lower part of the region; then only from a little
            # above the feet (the contact line, or the lowest rows that are
            # not shadow): shadows lie on the ground, and clothing of the
            # floor's colour above the feet stays.
            for first in (True, False):
                if first:
                    start = y0 + _SHADOW_FROM * (y1 - y0)
                else:
                    if contact is not None:
                        feet = contact
                    else:
                        # The shoes may be apart from the rest after the first pass.
                        per_row = np.count_nonzero(cand & ~shadow, axis=1)
                        rows = np.flatnonzero(per_row >= 3)
                        if rows.size == 0:
                            break
                        feet = rows[-1]
                    start = feet - _SHADOW_ABOVE_FEET * (feet - y0)
                band = np.zeros(cand.shape, bool)
                band[max(0, int(start)):] = True
                shadow = _hysteresis(band & cand & core, band & cand & shade, min_seed)
            shadow |= cand & faint
            if shadow.any():
                info["shadow_px"] = int(np.count_nonzero(shadow))
                cand = _hysteresis(strong & cand & ~shadow, cand & ~shadow, min_seed)
        matte = _clean(cand, opts)
        if matte.any():
            # Only the edge moves: the matte's box and the 7x7 average's reach around it.
            y0, y1, x0, x1 = _box_of(matte, _EDGE_MARGIN)
            matte[y0:y1, x0:x1] = _refine_edge(matte[y0:y1, x0:x1],
                                               *fr.region(y0, y1, x0, x1))
        self.prev = matte
        self.last = info
        return matte


# --------------------------------------------------------------------------
# The noise file beside a plate: written by the plate stage
# (walkswap.background.plate), read here.

from walkswap.background.plate import noise_path, read_noise, write_noise  # noqa: E402


# -- the matte stage: a shot's mattes written, read back, or computed in memory ------------
#
# (Below the matte algorithm: these run a MatteState over a shot.)

__all__ += ["write_mattes", "read_mattes", "stream_mattes", "compute_mattes", "matte_frames"]


def write_mattes(seq, plate, pattern, *, threshold=None, options=None, noise=None,
                 frames=None, progress=None) -> dict:
    """Compute and write the matte of every frame of ``seq`` against ``plate``.

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The shot.
    plate : (H, W, 3) float32 ndarray
        The clean plate, the frames' size.
    pattern : str
        Output pattern with a frame placeholder: ``.png`` (8-bit) or
        ``.exr`` (one ``matte.A`` channel).
    threshold : float or "auto", optional
        ``T_d`` (see :func:`compute_matte`); default :data:`DEFAULT_THRESHOLD`.
    options : MatteOptions, optional
        The matte's options (win over ``threshold``); default: adaptive.
    noise : (H, W, 3) float32 ndarray, optional
        The background model's per-pixel noise (:func:`read_noise`).
    frames : iterable of int, optional
        Only these frames of ``seq`` (a chunk); their mattes are those of
        the whole shot (:func:`matte_frames`).
    progress : callable, optional
        ``progress(done, total)`` in frames.

    Returns
    -------
    dict
        Frame number -> the file written.

    Raises
    ------
    InputError
        A frame whose size differs from the plate's, naming file and frame.
    """
    from walkswap.io import frame_path, write_image

    if options is None:
        options = MatteOptions(threshold=threshold)
    state = MatteState(plate, noise=noise, options=options)
    written = {}
    frames = None if frames is None else list(frames)
    total = len(seq) if frames is None else len(frames)
    for frame, matte in matte_frames(seq, state, frames=frames):
        path = frame_path(pattern, frame)
        if path.lower().endswith(".exr"):
            write_image(path, matte.astype("float32"), channels=["matte.A"])
        else:
            write_image(path, matte.astype("float32"), bit_depth=8)
        written[frame] = path
        if progress is not None:
            progress(len(written), total)
    return written


#: The temporal chain of the matte (``temporal``: the previous frame's matte
#: seeds weak evidence) restarts every this many frames of a shot, counted
#: from its first frame ...
MATTE_SEGMENT = 32
#: ... after this many frames before the restart are run again to warm it up
#: (their mattes are not kept).  So the matte of a frame depends only on the
#: frames from its segment's start (less the warm-up), and a chunk of frames
#: computed alone (``walkswap run JOB --stage matte --frames A-B``) gives
#: the mattes of a whole-shot run bit for bit; the warm-up costs
#: MATTE_WARMUP / MATTE_SEGMENT (6 %) of the matte's time.
MATTE_WARMUP = 2


def matte_frames(seq, state, *, frames=None):
    """Run ``state`` (a :class:`MatteState`) over a shot; yield ``(frame, matte)``.

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The whole shot (its frame positions define the temporal segments).
    state : MatteState
    frames : iterable of int, optional
        The frames wanted (of ``seq``); default all.  Only the frames from
        the first wanted one's segment start (less the warm-up) to the last
        wanted one are read.

    Raises
    ------
    InputError
        A frame whose size differs from the plate's, naming file and frame.
    """
    import collections

    from walkswap.io.sequence import FrameSequence

    shot = list(seq.frames)
    if frames is None:
        wanted = set(shot)
    else:
        wanted = set(frames)
        unknown = sorted(wanted.difference(shot))
        if unknown:
            raise InputError(f"frame {unknown[0]} is not in the shot", path=seq.pattern,
                             frame=unknown[0])
    positions = [i for i, f in enumerate(shot) if f in wanted]
    if not positions:
        return
    temporal = state.options.temporal and state.options.method != "difference"
    seg, warm = MATTE_SEGMENT, MATTE_WARMUP
    first = positions[0]
    if temporal:
        first = max(0, first - first % seg - warm)
    last = positions[-1]
    part = seq if (first, last) == (0, len(shot) - 1) else FrameSequence(
        pattern=seq.pattern, frames=shot[first:last + 1], is_movie=seq.is_movie)
    recent = collections.deque(maxlen=warm)
    plate = state.plate
    state.reset()
    for pos, (frame, image) in enumerate(part, first):
        if image.shape[:2] != plate.shape[:2]:
            raise InputError(f"frame is {image.shape[1]}x{image.shape[0]} but the plate is "
                             f"{plate.shape[1]}x{plate.shape[0]}", path=seq.path(frame),
                             frame=frame)
        if temporal and pos % seg == 0 and pos > 0:
            state.reset()
            for old in recent:
                state.matte(old)
        matte = state.matte(image)
        if temporal:
            recent.append(image)
        if frame in wanted:
            yield frame, matte


def stream_mattes(seq, pattern):
    """The matte of every frame of ``seq``, one frame at a time (see :func:`read_mattes`).

    Yields
    ------
    (H, W) bool ndarray
        In the order of ``seq.frames``; every one the size of the first.

    Raises
    ------
    InputError
        A missing matte frame, or one of another size than the first,
        naming file and frame.
    """
    from walkswap.io import open_sequence
    from walkswap.io.prefetch import read_ahead

    mseq = open_sequence(pattern, frames=list(seq.frames))
    shape = None
    # a movie decodes in order on one thread; files are read a few frames ahead
    masks = read_ahead(mseq.read_mask, mseq.frames, workers=1 if mseq.is_movie else None)
    try:
        for frame, mask in zip(mseq.frames, masks):
            if shape is None:
                shape = mask.shape
            if mask.shape != shape:
                raise InputError(f"matte is {mask.shape[1]}x{mask.shape[0]}, expected "
                                 f"{shape[1]}x{shape[0]}", path=mseq.path(frame), frame=frame)
            yield mask
    finally:
        masks.close()           # no reads left running behind an error or an early stop


def read_mattes(seq, pattern, *, progress=None) -> np.ndarray:
    """Read the matte of every frame of ``seq`` from a matte sequence.

    Parameters
    ----------
    seq : walkswap.io.Sequence
        The shot: its frame numbers are read.
    pattern : str
        The matte sequence (pattern or movie).
    progress : callable, optional
        ``progress(done, total)`` in frames.

    Returns
    -------
    (N, H, W) bool ndarray

    Raises
    ------
    InputError
        A missing matte frame, or one of another size than the first,
        naming file and frame.
    """
    out = None
    for i, mask in enumerate(stream_mattes(seq, pattern)):
        if out is None:
            out = np.zeros((len(seq),) + mask.shape, dtype=bool)
        out[i] = mask
        if progress is not None:
            progress(i + 1, len(seq))
    return out


def compute_mattes(seq, *, model="histogram-mode", progress=None):
    """Clean plate and mattes in memory, for a track without a matte sequence.

    Parameters
    ----------
    seq : walkswap.io.Sequence
    model : str
        Background model plugin for the plate.
    progress : callable, optional
        ``progress(done, total)`` over the model's passes and the mattes.

    Returns
    -------
    plate : (H, W, 3) float32 ndarray
    mattes : (N, H, W) bool ndarray
    """
    from walkswap.background import build_plate, plate_noise
    from walkswap.plugins import create_plugin
    from walkswap.progress import chained
    from walkswap.validate import plugin_passes

    instance = create_plugin("background", model)
    n = len(seq)
    plate_steps = n * plugin_passes(instance)
    total = plate_steps + n
    plate = build_plate(instance, lambda: iter(seq),
                        progress=chained(progress, 0, total))
    state = MatteState(plate, noise=plate_noise(instance, plate.shape))
    out = None
    for i, (_frame, m) in enumerate(matte_frames(seq, state)):
        if out is None:
            out = np.zeros((n,) + m.shape, dtype=bool)
        out[i] = m
        if progress is not None:
            progress(plate_steps + i + 1, total)
    return plate, out
