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

from walkswap.errors import InputError, PluginError, SequenceError, WalkswapError
from walkswap.options import Option
from walkswap.options import validate_options as _validate

__all__ = [
    "API_VERSION",
    "BackgroundModel",
    "Option",
    "validate_options",
    "build_plate",
]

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
    """

    name: str
    api_version: int
    options: ClassVar[dict[str, Option]]

    def __init__(self, **options) -> None: ...

    def update(self, frame: np.ndarray) -> None:
        """Take one (H, W, 3) float32 scene-linear frame; frames come in shot order."""

    def background(self) -> np.ndarray:
        """After the last pass: the (H, W, 3) float32 scene-linear clean plate."""


def _model_name(model) -> str:
    return str(getattr(model, "name", type(model).__name__))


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


def _call(model, what: str, fn, *args, frame=None):
    # A third-party model's own bug becomes a PluginError naming it (the CLI
    # prints one line); our errors pass through with their context intact.
    try:
        return fn(*args)
    except WalkswapError:
        raise
    except Exception as exc:
        raise PluginError(f"{what} failed: {type(exc).__name__}: {exc}",
                          plugin=_model_name(model), frame=frame) from exc


def build_plate(model, frames: Callable[[], Iterable[tuple[int, np.ndarray]]], *,
                progress: Callable[[int], None] | None = None) -> np.ndarray:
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
        Called as ``progress(frame_number)`` after each frame is processed;
        with a two-pass model every frame is reported once per pass
        (``model.passes`` tells how many).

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
        The model fails, or returns a plate of the wrong shape or with
        non-finite values; the message names the model.
    """
    name = _model_name(model)
    passes = getattr(model, "passes", 1)
    if isinstance(passes, bool) or not isinstance(passes, (int, np.integer)) or passes < 1:
        raise PluginError(f"'passes' must be a positive integer, got {passes!r}", plugin=name)
    begin = getattr(model, "begin_pass", None)
    shape = None
    first_count = None
    for index in range(int(passes)):
        if begin is not None:
            _call(model, f"begin_pass({index})", begin, index)
        count = 0
        for number, frame in frames():
            arr = _check_frame(frame, number, shape)
            shape = arr.shape
            _call(model, "update", model.update, arr, frame=number)
            count += 1
            if progress is not None:
                progress(number)
        if count == 0:
            raise InputError(f"background model {name!r}: the shot has no frames")
        if first_count is None:
            first_count = count
        elif count != first_count:
            raise SequenceError(f"pass {index + 1} of background model {name!r} saw {count} "
                                f"frames, pass 1 saw {first_count}")
    plate = _call(model, "background", model.background)
    plate = np.asarray(plate)
    if plate.shape != shape:
        raise PluginError(f"background() returned shape {plate.shape}, expected {shape}",
                          plugin=name)
    if not np.issubdtype(plate.dtype, np.floating):
        raise PluginError(f"background() returned dtype {plate.dtype}, expected float32",
                          plugin=name)
    plate = plate.astype(np.float32, copy=False)
    if not np.all(np.isfinite(plate)):
        bad = int(np.count_nonzero(~np.isfinite(plate)))
        raise PluginError(f"background() returned {bad} non-finite values", plugin=name)
    return plate
