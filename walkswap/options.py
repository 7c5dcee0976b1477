"""Plugin options: declared with :class:`Option`, validated with :func:`validate_options`.

A plugin declares ``options = {"name": Option(default, type, help, ...)}``;
the job file and ``--option key=value`` give values; validation merges the
defaults, converts and range-checks, and names the plugin and the option in
every error (with a "did you mean" for a misspelt name).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from walkswap.errors import PluginError

__all__ = ["Option", "validate_options"]

_TYPE_NAMES = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


@dataclass(frozen=True)
class Option:
    """One documented plugin option.

    Parameters
    ----------
    default : object
        Value when not given.
    type : type
        ``int``, ``float``, ``bool`` or ``str``.
    help : str
        One line for ``walkswap plugins`` and the docs.
    choices : tuple, optional
        Allowed values.
    min, max : float, optional
        Inclusive bounds for numbers.
    """

    default: Any
    type: type = str
    help: str = ""
    choices: tuple | None = None
    min: float | None = None
    max: float | None = None

    def __post_init__(self):
        if self.type not in _TYPE_NAMES:
            raise TypeError(f"Option type must be one of int, float, str, bool; "
                            f"got {self.type!r}")
        if self.choices is not None:
            object.__setattr__(self, "choices", tuple(self.choices))

    def convert(self, value, *, plugin: str, name: str):
        """Check ``value`` and return it converted; PluginError naming plugin and option.

        Strict on purpose: an ``int`` is accepted for a ``float`` option, but
        a bool is never a number and a string is never converted (the command
        line and the job file already give typed YAML values).
        """
        want = self.type
        if value is None and self.default is None:
            return None
        if want is float:
            ok = isinstance(value, (int, float, np.integer, np.floating)) \
                and not isinstance(value, (bool, np.bool_))
            value = float(value) if ok else value
            if ok and not math.isfinite(value):
                raise PluginError(f"option {name!r} must be finite, got {value!r}",
                                  plugin=plugin)
        elif want is int:
            ok = isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))
            value = int(value) if ok else value
        else:
            ok = isinstance(value, want)
        if not ok:
            raise PluginError(f"option {name!r} must be {_TYPE_NAMES[want]}, got {value!r}",
                              plugin=plugin)
        if self.choices is not None and value not in self.choices:
            allowed = ", ".join(repr(c) for c in self.choices)
            raise PluginError(f"option {name!r} must be one of {allowed}; got {value!r}",
                              plugin=plugin)
        if self.min is not None and value < self.min:
            raise PluginError(f"option {name!r} must be >= {self.min}, got {value!r}",
                              plugin=plugin)
        if self.max is not None and value > self.max:
            raise PluginError(f"option {name!r} must be <= {self.max}, got {value!r}",
                              plugin=plugin)
        return value


def validate_options(declared: dict, given: dict | None, *, plugin: str) -> dict:
    """Merge ``given`` over the defaults of ``declared`` and validate.

    Returns
    -------
    dict
        Every declared option with its value.
    """
    given = dict(given or {})
    unknown = [k for k in given if k not in declared]
    if unknown:
        k = unknown[0]
        close = difflib.get_close_matches(k, list(declared), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        known = ", ".join(sorted(declared)) or "none"
        raise PluginError(f"unknown option {k!r}{hint} (options: {known})", plugin=plugin)
    out = {name: opt.default for name, opt in declared.items()}
    for name, value in given.items():
        out[name] = declared[name].convert(value, plugin=plugin, name=name)
    return out
