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

from walkswap.errors import PluginError

__all__ = ["Option", "validate_options"]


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

    def convert(self, value, *, plugin: str, name: str):
        """Check and convert ``value``; PluginError naming plugin and option."""
        kind = self.type
        if value is None and self.default is None:
            return None
        try:
            if kind is bool:
                if isinstance(value, str) and value.lower() in ("true", "yes", "on", "1"):
                    value = True
                elif isinstance(value, str) and value.lower() in ("false", "no", "off", "0"):
                    value = False
                if not isinstance(value, bool):
                    raise TypeError
            elif kind is int:
                if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                    raise TypeError
                value = int(value)
            elif kind is float:
                if isinstance(value, bool):
                    raise TypeError
                value = float(value)
                if not math.isfinite(value):
                    raise ValueError
            elif kind is str:
                if not isinstance(value, str):
                    raise TypeError
            else:
                value = kind(value)
        except (TypeError, ValueError):
            raise PluginError(f"option {name!r}: expected {kind.__name__}, got {value!r}",
                              plugin=plugin) from None
        if self.choices is not None and value not in self.choices:
            raise PluginError(f"option {name!r}: expected one of {list(self.choices)}, "
                              f"got {value!r}", plugin=plugin)
        if self.min is not None and value < self.min:
            raise PluginError(f"option {name!r}: must be ≥ {self.min}, got {value!r}",
                              plugin=plugin)
        if self.max is not None and value > self.max:
            raise PluginError(f"option {name!r}: must be ≤ {self.max}, got {value!r}",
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
    out = {}
    for name, opt in declared.items():
        value = given.get(name, opt.default)
        out[name] = opt.convert(value, plugin=plugin, name=name) if name in given else value
    return out
