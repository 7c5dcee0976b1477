"""Atomic file writes: write to a temporary name beside the target, then rename.

A reader (or a compositor watching the folder) never sees a half-written
file.  A killed process leaves at most a hidden ``.NAME.tmp-XXXXXXXX.EXT``
beside its target; :func:`remove_stale_temporaries` is how the next run of
the same stage clears the ones of its own outputs.
"""

from __future__ import annotations

import contextlib
import os
import tempfile

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "TMP_MARK",
           "remove_stale_temporaries"]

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


def remove_stale_temporaries(paths) -> list[str]:
    """Remove the temporaries that a killed :func:`atomic_path` left beside ``paths``.

    Only files named as :func:`atomic_path` names the temporaries of exactly
    these targets (``.{name}.tmp-*``, in the target's own folder) are
    removed; nothing else in the folders is touched.  Call it where no write
    to these targets can be in progress (a stage about to write them).

    Parameters
    ----------
    paths : iterable of str or os.PathLike
        Target files (existing or not).

    Returns
    -------
    list of str
        The temporaries removed.
    """
    wanted: dict[str, set[str]] = {}
    for p in paths:
        directory, base = os.path.split(os.path.abspath(os.fspath(p)))
        wanted.setdefault(directory, set()).add(base)
    removed = []
    for directory, bases in wanted.items():
        try:
            names = os.listdir(directory)
        except OSError:
            continue
        for name in names:
            if not name.startswith(".") or TMP_MARK not in name:
                continue
            # ".{base}.tmp-{random}{ext}": a base may itself hold ".tmp-",
            # so try every split
            start = 0
            while (at := name.find(TMP_MARK, start)) >= 0:
                if name[1:at] in bases:
                    path = os.path.join(directory, name)
                    with contextlib.suppress(FileNotFoundError, IsADirectoryError,
                                             PermissionError):
                        if os.path.isfile(path) and not os.path.islink(path):
                            os.unlink(path)
                            removed.append(path)
                    break
                start = at + 1
    return sorted(removed)
