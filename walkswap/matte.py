"""Difference matte: where a frame differs from the clean plate, the walker is.

A pixel belongs to the person where the colour distance between the frame
and the clean plate exceeds a threshold ``T_d`` (DESIGN.md section 2).  The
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

The module returns arrays; writing them (8-bit PNG, or ``matte.A`` in an
EXR) is the caller's business (see :mod:`walkswap.io`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from walkswap.errors import InputError

__all__ = [
    "DEFAULT_THRESHOLD",
    "MatteOptions",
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


def _raw_distance(frame: np.ndarray, plate_roots: np.ndarray) -> np.ndarray:
    """Distance in root units (perceptual units / _SCALE), (H, W) float32; NaN stays NaN."""
    diff = cv2.absdiff(_roots(frame), plate_roots).reshape(frame.shape)
    # Strided maxima beat ndarray.max(axis=2) by ~30x on a 3-long axis.
    dist = np.maximum(diff[..., 0], diff[..., 1])
    np.maximum(dist, diff[..., 2], out=dist)
    return dist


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
    """

    threshold: float | str | None = None
    open_px: int = 1
    close_px: int = 2
    fill_holes_frac: float = 0.02
    min_area_frac: float = 0.0005
    keep: str = "walker"
    near_frac: float = 0.25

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

    def threshold_for(self, distance: np.ndarray) -> float:
        """The ``T_d`` to use on one frame's distance image."""
        if self.threshold is None:
            return DEFAULT_THRESHOLD
        if self.threshold == "auto":
            return auto_threshold(distance)
        return float(self.threshold)


def _kernel(shape: int, radius: int) -> np.ndarray:
    return cv2.getStructuringElement(shape, (2 * radius + 1, 2 * radius + 1))


def _keep_components(mask: np.ndarray, opts: MatteOptions) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return np.zeros(mask.shape, bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    big = np.flatnonzero(areas >= opts.min_area_frac * mask.size) + 1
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
    mask = raw.astype(np.uint8)
    # A square opening removes whatever is thinner than 2r+1 pixels and
    # keeps corners (feet, shoulders); a round closing mends cracks without
    # adding corners of its own.
    if opts.open_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _kernel(cv2.MORPH_RECT, opts.open_px))
    if opts.close_px:
        mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                                _kernel(cv2.MORPH_ELLIPSE, opts.close_px))
    kept = _keep_components(mask, opts)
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
                  return_distance: bool = False):
    """The walker's matte in one frame.

    Parameters
    ----------
    frame, plate : (H, W, 3) ndarray of float32
        The frame and the clean plate, scene-linear, same size.
    threshold, open_px, close_px, fill_holes_frac, min_area_frac, keep, near_frac
        See :class:`MatteOptions`.
    return_distance : bool
        Also return the soft distance image (for debugging and tuning).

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
    opts = MatteOptions(threshold=threshold, open_px=open_px, close_px=close_px,
                        fill_holes_frac=fill_holes_frac, min_area_frac=min_area_frac,
                        keep=keep, near_frac=near_frac)
    frame = _check_image(frame, "frame")
    plate = _check_image(plate, "plate")
    if frame.shape != plate.shape:
        raise InputError(f"frame shape {frame.shape} differs from plate shape {plate.shape}")
    return _matte(frame, _roots(plate), opts, return_distance)


def iter_mattes(frames: Iterable[tuple[int, np.ndarray]], plate: np.ndarray,
                options: MatteOptions | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """Stream the mattes of a shot.

    Parameters
    ----------
    frames : iterable of (int, ndarray)
        ``(frame_number, frame)`` with (H, W, 3) float32 scene-linear frames.
    plate : (H, W, 3) ndarray of float32
        The clean plate.
    options : MatteOptions, optional
        Defaults to ``MatteOptions()``.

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
    for number, frame in frames:
        frame = np.asarray(frame)
        if frame.shape != plate.shape:
            raise InputError(f"frame shape {frame.shape} differs from plate shape {plate.shape}",
                             frame=number)
        yield number, _matte(_check_image(frame, "frame"), plate_roots, opts, False)


# -- the matte stage: a shot's mattes written, read back, or computed in memory ------------
#
# (Appended below the matte algorithm and independent of its internals: these
# only call compute_matte.)

__all__ += ["write_mattes", "read_mattes", "compute_mattes"]


def write_mattes(seq, plate, pattern, *, threshold=None, progress=None) -> dict:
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

    written = {}
    total = len(seq)
    kwargs = {} if threshold is None else {"threshold": threshold}
    for frame, image in seq:
        if image.shape[:2] != plate.shape[:2]:
            raise InputError(f"frame is {image.shape[1]}x{image.shape[0]} but the plate is "
                             f"{plate.shape[1]}x{plate.shape[0]}", path=seq.path(frame),
                             frame=frame)
        matte = compute_matte(image, plate, **kwargs)
        path = frame_path(pattern, frame)
        if path.lower().endswith(".exr"):
            write_image(path, matte.astype("float32"), channels=["matte.A"])
        else:
            write_image(path, matte.astype("float32"), bit_depth=8)
        written[frame] = path
        if progress is not None:
            progress(len(written), total)
    return written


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
    from walkswap.io import open_sequence

    mseq = open_sequence(pattern, frames=list(seq.frames))
    out = None
    for i, frame in enumerate(mseq.frames):
        mask = mseq.read_mask(frame)
        if out is None:
            out = np.zeros((len(seq),) + mask.shape, dtype=bool)
        if mask.shape != out.shape[1:]:
            raise InputError(f"matte is {mask.shape[1]}x{mask.shape[0]}, expected "
                             f"{out.shape[2]}x{out.shape[1]}", path=mseq.path(frame), frame=frame)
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
    from walkswap.background import build_plate
    from walkswap.plugins import create_plugin
    from walkswap.progress import chained
    from walkswap.validate import plugin_passes

    instance = create_plugin("background", model)
    n = len(seq)
    plate_steps = n * plugin_passes(instance)
    total = plate_steps + n
    plate = build_plate(instance, lambda: iter(seq),
                        progress=chained(progress, 0, total))
    out = None
    for i, (_frame, image) in enumerate(seq):
        m = compute_matte(image, plate)
        if out is None:
            out = np.zeros((n,) + m.shape, dtype=bool)
        out[i] = m
        if progress is not None:
            progress(plate_steps + i + 1, total)
    return plate, out
