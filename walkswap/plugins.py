"""Entry-point plugin registry for background models and matchers.

walkswap's built-ins are registered in its own ``pyproject.toml`` under the
same entry-point groups as third-party plugins, so there is one way to be
found.  Listing reads only the entry-point metadata; a plugin's module is
imported when the plugin is selected (or when ``walkswap plugins`` asks for
its details), and a plugin that fails to import or breaks its protocol is
reported instead of breaking every command.
"""

from __future__ import annotations

import difflib
import inspect
import numbers
import os
import traceback
import weakref
from dataclasses import dataclass, field
from importlib import metadata

from walkswap.errors import PluginError, WalkswapError

__all__ = ["GROUPS", "API_VERSIONS", "PluginInfo", "list_plugins", "load_plugin",
           "create_plugin", "describe_plugins", "validate_plugin_class",
           "parse_option_strings", "plugin_identity", "plugin_fault", "call_plugin"]

#: kind -> entry-point group
GROUPS = {
    "background": "walkswap.background_models",
    "matcher": "walkswap.matchers",
}

#: kind -> plugin API versions this walkswap can drive
API_VERSIONS = {"background": (1,), "matcher": (1,)}

#: plugin class -> how it was registered, for error messages (filled by loading; a
#: class registered under two names is named by the one loaded last)
_LOADED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: kind -> methods a plugin class must provide
_REQUIRED_METHODS = {
    "background": ("update", "background"),
    "matcher": ("fit",),
}


@dataclass
class PluginInfo:
    """What the registry knows of one plugin."""

    kind: str
    name: str
    target: str                    # "module:attribute"
    distribution: str | None
    version: str | None
    error: str | None = None       # load or validation error, one line
    obj: type | None = field(default=None, repr=False)

    @property
    def options(self) -> dict:
        opts = getattr(self.obj, "options", None)
        return dict(opts) if isinstance(opts, dict) else {}


def _check_kind(kind: str) -> str:
    if kind not in GROUPS:
        raise ValueError(f"kind must be one of {sorted(GROUPS)}, got {kind!r}")
    return GROUPS[kind]


def _all_entry_points(kind: str) -> list[metadata.EntryPoint]:
    group = _check_kind(kind)
    return sorted(metadata.entry_points(group=group),
                  key=lambda e: (e.name, getattr(e.dist, "name", "") or ""))


def _entry_points(kind: str) -> list[metadata.EntryPoint]:
    # One entry per name: walkswap's own wins, else the first distribution by
    # name; describe_plugins reports the others as shadowed.
    seen: dict[str, metadata.EntryPoint] = {}
    for ep in _all_entry_points(kind):
        dist = getattr(getattr(ep, "dist", None), "name", None)
        if ep.name not in seen or dist == "walkswap":
            seen[ep.name] = ep
    return list(seen.values())


def _info(kind: str, ep: metadata.EntryPoint) -> PluginInfo:
    dist = getattr(ep, "dist", None)
    return PluginInfo(kind=kind, name=ep.name, target=ep.value,
                      distribution=getattr(dist, "name", None),
                      version=getattr(dist, "version", None))


def list_plugins(kind: str | None = None) -> list[PluginInfo]:
    """List plugins from entry-point metadata, importing nothing.

    Parameters
    ----------
    kind : {"background", "matcher"}, optional
        Restrict to one kind; default lists both.
    """
    kinds = [kind] if kind is not None else list(GROUPS)
    return [_info(k, ep) for k in kinds for ep in _entry_points(k)]


def validate_plugin_class(kind: str, obj, name: str) -> None:
    """Check that ``obj`` fulfils the plugin contract of ``kind``.

    Raises
    ------
    PluginError
        Naming the plugin and what is wrong.
    """
    _check_kind(kind)
    if not inspect.isclass(obj):
        raise PluginError(f"entry point must name a class, got {type(obj).__name__}",
                          plugin=name)
    declared = getattr(obj, "name", None)
    if not isinstance(declared, str) or not declared:
        raise PluginError("class has no string attribute 'name'", plugin=name)
    api = getattr(obj, "api_version", None)
    if not isinstance(api, int) or isinstance(api, bool):
        raise PluginError("class has no integer attribute 'api_version'", plugin=name)
    if api not in API_VERSIONS[kind]:
        supported = ", ".join(str(v) for v in API_VERSIONS[kind])
        raise PluginError(f"plugin API version {api} is not supported "
                          f"(this walkswap drives {kind} API {supported})", plugin=name)
    opts = getattr(obj, "options", None)
    if opts is not None and not isinstance(opts, dict):
        raise PluginError("attribute 'options' must be a dict of Option", plugin=name)
    for method in _REQUIRED_METHODS[kind]:
        if not callable(getattr(obj, method, None)):
            raise PluginError(f"class lacks the method {method}() of the {kind} protocol",
                              plugin=name)
    passes = inspect.getattr_static(obj, "passes", None) if kind == "background" else None
    if passes is not None:
        # The command line sizes its progress bar from the class before any
        # instance exists; a per-instance count belongs in __init__.
        if isinstance(passes, bool) or not isinstance(passes, numbers.Integral) or passes < 1:
            raise PluginError(f"class attribute 'passes' must be a positive integer, got "
                              f"{passes!r} (set a per-instance count in __init__)", plugin=name)


def _load(kind: str, ep: metadata.EntryPoint):
    try:
        obj = ep.load()
    except Exception as exc:  # a broken plugin must not break walkswap
        last = traceback.extract_tb(exc.__traceback__)[-1:] or None
        where = f" ({last[0].filename}:{last[0].lineno})" if last else ""
        raise PluginError(f"failed to import {ep.value}: {type(exc).__name__}: {exc}{where}",
                          plugin=ep.name) from exc
    validate_plugin_class(kind, obj, ep.name)
    _LOADED[obj] = _info(kind, ep)
    return obj


def load_plugin(kind: str, name: str):
    """Import, validate and return the plugin class ``name`` of ``kind``.

    Raises
    ------
    PluginError
        If no plugin has that name (the message lists the available ones),
        or it fails to import, or it breaks the protocol.
    """
    eps = {ep.name: ep for ep in _entry_points(kind)}
    if name not in eps:
        available = ", ".join(sorted(eps)) or "none"
        close = difflib.get_close_matches(name, list(eps), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise PluginError(f"unknown {kind} plugin {name!r}{hint} (available: {available})",
                          plugin=name)
    return _load(kind, eps[name])


def create_plugin(kind: str, name: str, options: dict | None = None):
    """Load the plugin class ``name`` of ``kind`` and construct it with ``options``.

    Parameters
    ----------
    kind : {"background", "matcher"}
    name : str
        Entry-point name.
    options : dict, optional
        Keyword arguments of the constructor (the plugin validates them).

    Returns
    -------
    object
        The plugin instance.

    Raises
    ------
    PluginError
        As :func:`load_plugin`; or the constructor failed: its own
        :class:`~walkswap.errors.WalkswapError` (a bad option), or any other
        exception wrapped with the plugin's name (the original is the
        ``__cause__``).
    """
    cls = load_plugin(kind, name)
    return call_plugin(cls, "__init__()", cls, **(options or {}))


def plugin_identity(obj) -> tuple[str, str | None]:
    """The name and the origin by which error messages name a plugin.

    Parameters
    ----------
    obj : object
        A plugin instance or class.

    Returns
    -------
    name : str
        The entry-point name the class was loaded under (what the user
        typed); for a class the registry did not load, its ``name``
        attribute, else the class name.
    origin : str or None
        ``"DISTRIBUTION VERSION"`` where the registry knows it.
    """
    cls = obj if inspect.isclass(obj) else type(obj)
    try:
        info = _LOADED.get(cls)
    except TypeError:   # a class that cannot be weakly referenced
        info = None
    if info is not None:
        origin = " ".join(v for v in (info.distribution, info.version) if v) or None
        return info.name, origin
    name = getattr(obj, "name", None)
    return (name if isinstance(name, str) and name else cls.__name__), None


def plugin_fault(obj, message: str, *, frame: int | None = None,
                 at: str | None = None) -> PluginError:
    """A :class:`PluginError` for a plugin that misbehaved, naming it and its distribution.

    Parameters
    ----------
    obj : object
        The plugin instance or class.
    message : str
        What it did wrong, e.g. ``"update() failed: ValueError: ..."``.
    frame : int, optional
        The plate frame number it was working on.
    at : str, optional
        Where in the plugin's code, ``"file.py:LINE"``.
    """
    name, origin = plugin_identity(obj)
    notes = [n for n in (at, origin and f"distribution {origin}") if n]
    suffix = f" ({'; '.join(notes)})" if notes else ""
    return PluginError(f"{message}{suffix}", plugin=name, frame=frame)


_MAX_CAUSE = 300


def _where(exc: BaseException, obj) -> str | None:
    """``file.py:LINE`` of the innermost traceback entry in the plugin's own module."""
    cls = obj if inspect.isclass(obj) else type(obj)
    try:
        source = inspect.getsourcefile(cls)
    except (TypeError, OSError):
        source = None
    if not source:
        return None
    source = os.path.normcase(os.path.abspath(source))
    for entry in reversed(traceback.extract_tb(exc.__traceback__)):
        if os.path.normcase(os.path.abspath(entry.filename)) == source:
            return f"{os.path.basename(entry.filename)}:{entry.lineno}"
    return None


def call_plugin(obj, what: str, fn, *args, frame: int | None = None, **kwargs):
    """Call ``fn(*args, **kwargs)``, plugin code, so that any failure names the plugin.

    Parameters
    ----------
    obj : object
        The plugin instance (or class) ``fn`` belongs to.
    what : str
        The call, for the message: ``"update()"``, ``"fit()"``.
    fn : callable
    frame : int, optional
        The plate frame number the call works on.

    Returns
    -------
    object
        What ``fn`` returns.

    Raises
    ------
    WalkswapError
        One the plugin raised itself passes through, with the plugin's name
        and the frame filled in where it left them out.
    PluginError
        Any other exception, as ``plugin 'NAME' frame N: WHAT failed:
        TYPE: MESSAGE (file.py:LINE; distribution DIST VERSION)``; the
        original is the ``__cause__`` (``--debug`` shows it).
    """
    try:
        return fn(*args, **kwargs)
    except WalkswapError as exc:
        # The plugin's own message for the user; complete its context only.
        if exc.plugin is None:
            exc.plugin = plugin_identity(obj)[0]
        if exc.frame is None and frame is not None:
            exc.frame = frame
        raise
    except Exception as exc:  # a plugin's bug must not become walkswap's traceback
        text = " ".join(str(exc).split())
        if len(text) > _MAX_CAUSE:
            text = text[:_MAX_CAUSE - 3] + "..."
        cause = f"{type(exc).__name__}: {text}" if text else type(exc).__name__
        raise plugin_fault(obj, f"{what} failed: {cause}", frame=frame,
                           at=_where(exc, obj)) from exc


def describe_plugins(kind: str | None = None) -> list[PluginInfo]:
    """Like :func:`list_plugins`, but import each one and record errors."""
    infos = []
    kinds = [kind] if kind is not None else list(GROUPS)
    for k in kinds:
        def key(ep):
            return (ep.name, ep.value, getattr(getattr(ep, "dist", None), "name", None))

        chosen = {ep.name: key(ep) for ep in _entry_points(k)}
        seen = set()
        for ep in _all_entry_points(k):
            info = _info(k, ep)
            if key(ep) in seen:
                continue
            seen.add(key(ep))
            winner = chosen[ep.name]
            if key(ep) != winner:
                info.error = (f"shadowed: another distribution ({winner[2] or '?'}) "
                              f"registers the name {ep.name!r}")
                infos.append(info)
                continue
            try:
                info.obj = _load(k, ep)
            except PluginError as exc:
                info.error = exc.message
            infos.append(info)
    return infos


def parse_option_strings(items, *, plugin: str | None = None) -> dict:
    """Parse ``["key=value", ...]`` from the command line; values are YAML scalars."""
    import yaml

    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise PluginError(f"option {item!r}: expected key=value", plugin=plugin)
        try:
            parsed = yaml.safe_load(value) if value.strip() else ""
        except yaml.YAMLError:
            parsed = value
        if isinstance(parsed, str):
            # YAML 1.1 reads "1e1" as text; a number is meant
            for kind in (int, float):
                try:
                    parsed = kind(parsed)
                    break
                except ValueError:
                    pass
        out[key] = parsed
    return out
