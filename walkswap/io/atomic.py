"""Atomic file writes: write to a temporary name beside the target, then rename.

A reader (or a compositor watching the folder) never sees a half-written
file, and a killed process leaves at most a ``.tmp-*`` file that the next
run ignores and overwrites.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "TMP_MARK"]

TMP_MARK = ".tmp-"


@contextlib.contextmanager
def atomic_path(path, *, suffix: str | None = None):
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    The temporary name keeps the extension of ``path`` (or ``suffix``) so
    format-sniffing writers such as OpenImageIO pick the right plugin.  On
    an exception the temporary file is removed and the target untouched.
    """
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    base = os.path.basename(path)
    ext = suffix if suffix is not None else os.path.splitext(base)[1]
    fd, tmp = tempfile.mkstemp(prefix=f".{base}{TMP_MARK}", suffix=ext, dir=directory)
    os.close(fd)
    # mkstemp makes the file private (0600); outputs are for other accounts
    # too (compositors, render farm), so give them the umask's usual mode.
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (fsynced before the rename)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))
