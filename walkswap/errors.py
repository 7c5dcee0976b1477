"""One exception tree for walkswap.

Every error a user can cause derives from :class:`WalkswapError`; the CLI
catches it, prints one line and exits with status 2.  Each error carries the
file, the frame and the plugin where they are known, and ``str(err)`` puts
them first, e.g. ``plate.%04d.exr frame 1012: expected 3 channels, got 4``.
"""

from __future__ import annotations

import os

__all__ = [
    "WalkswapError",
    "InputError",
    "SequenceError",
    "PluginError",
    "MatchError",
    "RenderError",
    "SchemaVersionError",
]


class WalkswapError(Exception):
    """Base of every error walkswap raises on purpose.

    Parameters
    ----------
    message : str
        What is wrong, without the file/frame prefix.
    path : str or os.PathLike, optional
        The file (or sequence pattern) concerned.
    frame : int, optional
        The frame number in the plate's numbering.
    plugin : str, optional
        The plugin concerned.
    """

    def __init__(self, message: str, *, path=None, frame: int | None = None,
                 plugin: str | None = None):
        # One line: library messages (OpenImageIO's) may span several.
        self.message = "; ".join(part.strip() for part in str(message).splitlines()
                                 if part.strip())
        self.path = os.fspath(path) if path is not None else None
        self.frame = frame
        self.plugin = plugin
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = []
        if self.plugin is not None:
            where.append(f"plugin {self.plugin!r}")
        if self.path is not None:
            where.append(self.path)
        if self.frame is not None:
            where.append(f"frame {self.frame}")
        if where:
            return f"{' '.join(where)}: {self.message}"
        return self.message

    def __reduce__(self):
        return (_rebuild, (type(self), self.message, self.path, self.frame, self.plugin))


def _rebuild(cls, message, path, frame, plugin):
    return cls(message, path=path, frame=frame, plugin=plugin)


class InputError(WalkswapError):
    """A user-supplied file or option is missing, unreadable or invalid."""


class SequenceError(InputError):
    """A frame sequence is malformed: gaps, mixed sizes, corrupt frames."""


class PluginError(WalkswapError):
    """A plugin cannot be found, imported, validated, or misbehaved."""


class MatchError(WalkswapError):
    """The matcher cannot run at all (a single unfittable frame is data, not an error)."""


class RenderError(WalkswapError):
    """Rendering failed, e.g. no EGL context could be created."""


class SchemaVersionError(InputError):
    """A file was written by a newer walkswap than this one."""
