"""Checks of user settings shared by the command line and the job file.

One function per concept, so that ``walkswap track --height-m`` and a job
file's ``camera.height_m`` refuse the same values with the same words.
Every check raises :class:`~walkswap.errors.InputError` whose message
starts with ``key`` (the option or the job file's key path, e.g.
``--height-m`` or ``camera.height_m``) and names ``path`` (the job file,
or the file concerned) where given.

This module sits on the lowest floor (docs/design.md §11): it imports
nothing of walkswap but :mod:`walkswap.errors`.
"""

from __future__ import annotations

import math
import numbers
import os

from walkswap.errors import InputError

__all__ = ["HEIGHT_RANGE_M", "check_height_m", "check_focal_px", "check_fps", "parse_threshold",
           "check_output_folder", "check_output_parent", "check_output_file", "plugin_passes"]

#: Plausible subject heights in metres (exclusive bounds).
HEIGHT_RANGE_M = (0.3, 3.0)


def _fail(key, message, path=None):
    raise InputError(f"{key}: {message}" if key else message, path=path)


def _number(value, key, path):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(key, f"expected a number, got {value!r}", path)
    value = float(value)
    if not math.isfinite(value):
        _fail(key, f"expected a finite number, got {value}", path)
    return value


def check_height_m(value, *, key="--height-m", path=None) -> float | None:
    """The subject height in metres, or None; refuses implausible heights.

    Raises
    ------
    InputError
        Not a finite number, or outside :data:`HEIGHT_RANGE_M`.
    """
    if value is None:
        return None
    value = _number(value, key, path)
    lo, hi = HEIGHT_RANGE_M
    if not lo < value < hi:
        _fail(key, f"{value:g} m is not a plausible height", path)
    return value


def check_focal_px(value, *, camera_file=None, key="--focal-px", path=None) -> float | None:
    """The focal length in pixels for a shot without a camera file, or None.

    Raises
    ------
    InputError
        Not positive, or given together with a camera file (which gives
        the focal length); the message then names the camera file unless
        ``path`` is given.
    """
    if value is None:
        return None
    value = _number(value, key, path)
    if not value > 0:
        _fail(key, f"must be positive, got {value:g}", path)
    if camera_file:
        _fail(key, "is for shots without a camera file; the camera file gives the focal "
                   "length", path if path is not None else os.fspath(camera_file))
    return value


def check_fps(value, *, key="--fps", path=None) -> float | None:
    """A frame rate that overrides the shot's own, or None.

    Raises
    ------
    InputError
        Not a number in (0, 1000).
    """
    if value is None:
        return None
    value = _number(value, key, path)
    if not 0 < value < 1000:
        _fail(key, f"expected a frame rate above 0, got {value:g}", path)
    return value


def parse_threshold(value, *, key="--threshold", path=None):
    """The matte threshold ``T_d``: None (the default), ``"auto"`` or a number in (0, 1).

    ``value`` may be text (the command line) or a number (the job file).

    Raises
    ------
    InputError
        Anything else, or a number outside (0, 1) (display units).
    """
    if value is None or value == "auto":
        return value
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            _fail(key, f"expected a number or 'auto', got {value!r}", path)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(key, f"expected a number or 'auto', got {value!r}", path)
    value = float(value)
    if not 0 < value < 1:
        _fail(key, f"must be between 0 and 1 (exclusive, display units), got {value:g}", path)
    return value


def check_output_folder(directory, *, create=False) -> str:
    """A folder outputs go into: it exists (made if ``create``) and is writable.

    Raises
    ------
    InputError
        Naming the folder: it cannot be made, does not exist, is a file, or
        is not writable.
    """
    d = os.fspath(directory)
    if create and not os.path.exists(d):
        try:
            os.makedirs(d, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the output folder: {exc.strerror or exc}",
                             path=d) from None
    if os.path.exists(d) and not os.path.isdir(d):
        raise InputError("output folder is a file, not a folder", path=d)
    if not os.path.isdir(d):
        raise InputError("output folder does not exist", path=d)
    if not os.access(d, os.W_OK):
        raise InputError("output folder is not writable", path=d)
    return d


def check_output_parent(path, *, create=False) -> str:
    """:func:`check_output_folder` of the folder an output file goes into."""
    return check_output_folder(os.path.dirname(os.path.abspath(os.fspath(path))),
                               create=create)


def check_output_file(path, *, exts=(".exr", ".png"), create=False) -> str:
    """An output file (or pattern) of a supported format whose folder is writable.

    Checked before the long work, so a run does not fail at its end.
    """
    path = os.fspath(path)
    if not path.lower().endswith(tuple(exts)):
        raise InputError(f"unsupported output format; use one of {', '.join(exts)}", path=path)
    check_output_parent(path, create=create)
    return path


def plugin_passes(model) -> int:
    """How many passes a background model (class or instance) makes over the shot.

    For sizing progress displays only: a value that is not a positive
    integer counts as 1 here, and :func:`walkswap.background.build_plate`
    refuses it, naming the plugin.
    """
    try:
        passes = getattr(model, "passes", 1)
    except Exception:       # noqa: BLE001 - a plugin's property; build_plate reports it
        return 1
    if isinstance(passes, bool) or not isinstance(passes, numbers.Integral) or passes < 1:
        return 1
    return int(passes)
