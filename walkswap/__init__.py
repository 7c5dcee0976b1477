"""walkswap: replace a walking person in a fixed-camera shot with a CG character."""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("walkswap")
except _metadata.PackageNotFoundError:  # running from a source tree
    __version__ = "0.1.0.dev0"

__all__ = ["__version__"]
