"""walkswap: replace a walking person in a fixed-camera shot with a CG character."""

__all__ = ["__version__"]


def __getattr__(name):
    # The version is looked up in the installed metadata on first use only:
    # importlib.metadata is slow to import, and `walkswap --help` needs none.
    if name == "__version__":
        from importlib import metadata

        try:
            version = metadata.version("walkswap")
        except metadata.PackageNotFoundError:  # running from a source tree
            version = "0.1.0.dev0"
        globals()["__version__"] = version
        return version
    raise AttributeError(f"module 'walkswap' has no attribute {name!r}")
