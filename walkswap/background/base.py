"""The background-model contract and the driver that runs a model over a shot.

A background model turns the frames of a fixed-camera shot into a clean
plate: the scene without the walker.  Models are plugins (entry-point group
``walkswap.background_models``); walkswap's own models are found through the
same group.  A model is a class that follows :class:`BackgroundModel`:

* it declares its options as a ``ClassVar`` dict of :class:`Option` and
  checks what it is given with :func:`validate_options`;
* it streams: :meth:`~BackgroundModel.update` sees one frame at a time, in
  order, and the model keeps bounded state (never the whole shot);
* it may need several passes over the shot (``passes = 2`` for a model that
  first finds a value and then refines it); :func:`build_plate` re-opens the
  frame stream for every pass and calls ``begin_pass(i)`` before pass ``i``.

Frames handed to a model are (H, W, 3) float32 scene-linear RGB, the same
for EXR (values may exceed 1 or dip below 0) and for decoded 8/16-bit files.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from walkswap.errors import InputError, SequenceError
from walkswap.options import Option
from walkswap.options import validate_options as _validate
from walkswap.plugins import call_plugin, plugin_fault, plugin_identity

__all__ = [
    "API_VERSION",
    "BackgroundModel",
    "Option",
    "validate_options",
    "build_plate",
    "PLATE_MIN_FRAMES",
    "few_frames_warning",
    "plate_noise",
    "build_partial",
    "can_partial",
]

#: A clean plate from fewer frames than this keeps the walker: a pixel's
#: background value is its most frequent one, and over a short shot the
#: walker covers some pixels in most of the frames.
PLATE_MIN_FRAMES = 10


def few_frames_warning(n_frames: int) -> str | None:
    """The warning for a plate built from ``n_frames`` frames, or None when enough."""
    if n_frames >= PLATE_MIN_FRAMES:
        return None
    return (f"warning: the clean plate is built from only {n_frames} frame(s) (fewer than "
            f"{PLATE_MIN_FRAMES}): the walker will be in it, and the matte will miss them "
            f"where they overlap their own trace; use a longer shot")

#: Version of the background-model contract described here.
API_VERSION = 1

def validate_options(cls, options: dict, plugin_name: str) -> dict:
    """Validate a background model's options against ``cls.options``.

    The background models' form of :func:`walkswap.options.validate_options`
    (one implementation for every plugin kind): it takes the plugin class.

    Raises
    ------
    PluginError
        An unknown option (with the closest known name, if any), a value of
        the wrong type, outside its range, or not among its choices.
    """
    return _validate(getattr(cls, "options", {}) or {}, options, plugin=plugin_name)


@runtime_checkable
class BackgroundModel(Protocol):
    """What walkswap expects of a background-model plugin (``api_version`` 1).

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"histogram-mode"``.
    api_version : int
        The contract version the plugin was written for (:data:`API_VERSION`).
    options : dict of str to Option
        Class-level declaration of the accepted options and their defaults.

    Notes
    -----
    The constructor takes the options as keyword arguments and raises
    :class:`~walkswap.errors.PluginError` (with ``plugin=name``) naming an
    unknown or ill-typed option; :func:`validate_options` does that.

    Two optional members make a multi-pass model (they are not part of the
    ``isinstance`` check, so a one-pass model may leave them out):

    ``passes : int``
        How many times the model wants to see the shot (default 1).
    ``begin_pass(index: int) -> None``
        Called before pass ``index`` (0-based), before its first ``update``.

    A third optional member gives the matte a per-pixel noise model
    (:func:`plate_noise` reads it; a model without it gets the matte's
    fallback, a noise level estimated from each frame):

    ``noise() -> ndarray or None``
        After ``background()``: the (H, W, 3) float32 standard deviation, in
        linear units, of the background's values around the plate, per
        pixel and channel (how far a frame may stray from the plate where
        nothing moved), or None when the model has none.
    """

    name: str
    api_version: int
    options: ClassVar[dict[str, Option]]

    def __init__(self, **options) -> None: ...

    def update(self, frame: np.ndarray) -> None:
        """Take one (H, W, 3) float32 scene-linear frame; frames come in shot order."""

    def background(self) -> np.ndarray:
        """After the last pass: the (H, W, 3) float32 scene-linear clean plate."""


def _check_frame(frame, number, shape) -> np.ndarray:
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise SequenceError(f"expected an (H, W, 3) frame, got shape {arr.shape}", frame=number)
    if shape is not None and arr.shape != shape:
        raise SequenceError(f"frame size {arr.shape[1]}x{arr.shape[0]} differs from the first "
                            f"frame's {shape[1]}x{shape[0]}", frame=number)
    if arr.dtype != np.float32:
        if not np.issubdtype(arr.dtype, np.floating):
            # Integer code values are sRGB-encoded, not linear: decoding is io's job.
            raise SequenceError(f"expected float32 scene-linear pixels, got dtype {arr.dtype}",
                                frame=number)
        arr = arr.astype(np.float32)
    return arr


def _check_plate(model, plate, shape) -> np.ndarray:
    """The plate ``background()`` returned, as float32, or a PluginError naming the model."""
    what = "background()"
    if plate is None or isinstance(plate, (str, bytes, dict)):
        raise plugin_fault(model, f"{what} returned {type(plate).__name__}, expected an "
                                  f"(H, W, 3) float32 array")
    try:
        plate = np.asarray(plate)
    except (TypeError, ValueError) as exc:  # ragged nested lists and the like
        raise plugin_fault(model, f"{what} returned {type(plate).__name__}, not an array: "
                                  f"{exc}") from None
    if plate.shape != shape:
        raise plugin_fault(model, f"{what} returned shape {plate.shape}, expected {shape}, "
                                  f"the frames' shape")
    if not np.issubdtype(plate.dtype, np.floating):
        raise plugin_fault(model, f"{what} returned dtype {plate.dtype}, expected float32")
    plate = plate.astype(np.float32, copy=False)
    finite = np.isfinite(plate)
    if not finite.all():
        y, x = (int(v) for v in np.argwhere(~finite.all(axis=2))[0])
        kinds = [k for k, test in (("NaN", np.isnan), ("infinite", np.isinf))
                 if test(plate).any()]
        raise plugin_fault(model, f"{what} returned {int(finite.size - finite.sum())} "
                                  f"non-finite values ({' and '.join(kinds)}; the first at "
                                  f"x={x}, y={y}); a plate must be finite")
    return plate


def build_plate(model, frames: Callable[[], Iterable[tuple[int, np.ndarray]]], *,
                progress: Callable[[int, int | None], None] | None = None,
                partials=None) -> np.ndarray:
    """Run a background model over a shot and return its clean plate.

    Parameters
    ----------
    model : BackgroundModel
        A freshly constructed model.
    frames : callable
        ``frames()`` returns an iterable of ``(frame_number, frame)`` with
        frames (H, W, 3) float32 scene-linear, in shot order.  It is called
        once per pass, and every pass must yield the same frames.
    progress : callable, optional
        The progress protocol (:mod:`walkswap.progress`): called as
        ``progress(done, total)`` after each frame is processed, ``done``
        counting the frames of every pass so far; ``total`` is None during
        the first pass (the stream's length is not known yet) and
        ``passes * frames`` afterwards.
    partials : list of dict, optional
        The partial statistics of chunks that cover the shot
        (:func:`build_partial`): merged into the model in place of its first
        pass; its later passes (if any) run over ``frames()``.

    Returns
    -------
    plate : (H, W, 3) ndarray of float32
        The clean plate, scene-linear.

    Raises
    ------
    InputError
        The stream yields no frames.
    SequenceError
        A frame has the wrong shape or dtype, or a later pass yields a
        different number of frames than the first.
    PluginError
        The model fails: any exception other than a
        :class:`~walkswap.errors.WalkswapError` raised by ``begin_pass``,
        ``update`` or ``background`` (the original is the ``__cause__``;
        for ``update`` the message names the frame), or ``background``
        returns something other than a finite floating-point array of the
        frames' shape.  The message names the model by its entry-point name
        and distribution (:func:`walkswap.plugins.call_plugin`).  A
        ``WalkswapError`` the model raises itself passes through, with the
        model's name and the frame filled in where it has none.
    """
    name = plugin_identity(model)[0]
    passes = _passes(model)
    begin = getattr(model, "begin_pass", None)
    shape = None
    first_count = None
    done = 0
    start = 0
    if partials is not None:
        parts = list(partials)
        if not parts:
            raise InputError(f"background model {name!r}: no partial statistics to merge")
        call_plugin(model, "merge_partials", model.merge_partials, parts)
        shape = tuple(int(v) for v in parts[0]["shape"])
        first_count = int(sum(int(p["frames"]) for p in parts))
        done = first_count
        start = 1
    for index in range(start, int(passes)):
        if begin is not None:
            call_plugin(model, f"begin_pass({index})", begin, index)
        count = 0
        for number, frame in frames():
            arr = _check_frame(frame, number, shape)
            shape = arr.shape
            # update() returns nothing: the model's state is only seen in the
            # plate, so a failure here is the one thing to pin to a frame.
            call_plugin(model, "update", model.update, arr, frame=number)
            count += 1
            done += 1
            if progress is not None:
                progress(done, None if first_count is None else int(passes) * first_count)
        if count == 0:
            raise InputError(f"background model {name!r}: the shot has no frames")
        if first_count is None:
            first_count = count
        elif count != first_count:
            raise SequenceError(f"pass {index + 1} of background model {name!r} saw {count} "
                                f"frames, pass 1 saw {first_count}")
    plate = call_plugin(model, "background", model.background)
    return _check_plate(model, plate, shape)


def _passes(model) -> int:
    passes = call_plugin(model, "passes", getattr, model, "passes", 1)
    if isinstance(passes, bool) or not isinstance(passes, (int, np.integer)) or passes < 1:
        raise plugin_fault(model, f"'passes' must be a positive integer, got {passes!r}")
    return int(passes)


def can_partial(model) -> bool:
    """Whether a model gives partial statistics of a frame range (map-reduce plates).

    Such a model has two more members: ``partial() -> dict`` of arrays after
    its first pass over some frames (with ``"frames"``, how many, and
    ``"shape"``, the frames' shape), and ``merge_partials(parts)``, which
    makes it the model that has seen all their frames in its first pass;
    any later passes then run over the whole shot (:func:`build_plate`
    with ``partials=``).  The merge must equal a first pass over all the
    frames exactly (walkswap's histogram models: the counts add).
    """
    return callable(getattr(model, "partial", None)) and \
        callable(getattr(model, "merge_partials", None))


def build_partial(model, frames: Iterable[tuple[int, np.ndarray]], *,
                  progress: Callable[[int, int | None], None] | None = None) -> dict:
    """The first pass of a model over some of a shot's frames: its partial statistics.

    Parameters
    ----------
    model : BackgroundModel
        A freshly constructed model with ``partial`` (:func:`can_partial`).
    frames : iterable
        ``(frame_number, frame)`` of the chunk, in shot order.
    progress : callable, optional
        ``progress(done, total)`` in frames.

    Returns
    -------
    dict of str to ndarray
        What ``model.partial()`` returns; :func:`build_plate` merges a list of them.

    Raises
    ------
    InputError
        No frames.
    SequenceError, PluginError
        As :func:`build_plate`.
    """
    name = plugin_identity(model)[0]
    _passes(model)
    begin = getattr(model, "begin_pass", None)
    if begin is not None:
        call_plugin(model, "begin_pass(0)", begin, 0)
    shape = None
    count = 0
    for number, frame in frames:
        arr = _check_frame(frame, number, shape)
        shape = arr.shape
        call_plugin(model, "update", model.update, arr, frame=number)
        count += 1
        if progress is not None:
            progress(count, None)
    if count == 0:
        raise InputError(f"background model {name!r}: the chunk has no frames")
    part = call_plugin(model, "partial", model.partial)
    if not isinstance(part, dict) or int(part.get("frames", -1)) != count:
        raise plugin_fault(model, f"partial() must return a dict with 'frames' = {count}")
    return part


def plate_noise(model, shape=None) -> np.ndarray | None:
    """A model's per-pixel noise (its optional ``noise()``), checked; None if it has none.

    Parameters
    ----------
    model : BackgroundModel
        A model whose :meth:`~BackgroundModel.background` has been called.
    shape : tuple, optional
        The plate's shape, which the noise must have ((H, W, 3); (H, W) is
        broadcast to the three channels).

    Returns
    -------
    (H, W, 3) ndarray of float32 or None

    Raises
    ------
    PluginError
        ``noise()`` fails or returns something other than a finite,
        non-negative array of the plate's shape.
    """
    method = getattr(model, "noise", None)
    if method is None or not callable(method):
        return None
    noise = call_plugin(model, "noise", method)
    if noise is None:
        return None
    try:
        noise = np.asarray(noise, dtype=np.float32)
    except (TypeError, ValueError) as exc:
        raise plugin_fault(model, f"noise() returned {type(noise).__name__}, not an array: "
                                  f"{exc}") from None
    if noise.ndim == 2:
        noise = np.repeat(noise[..., None], 3, axis=2)
    if shape is not None and noise.shape != tuple(shape):
        raise plugin_fault(model, f"noise() returned shape {noise.shape}, expected {tuple(shape)}, "
                                  f"the plate's shape")
    if noise.ndim != 3 or noise.shape[2] != 3:
        raise plugin_fault(model, f"noise() returned shape {noise.shape}, expected (H, W, 3)")
    if not np.all(np.isfinite(noise)) or np.any(noise < 0):
        raise plugin_fault(model, "noise() returned negative or non-finite values")
    return noise
