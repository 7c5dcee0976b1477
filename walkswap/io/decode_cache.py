"""A run's decoded frames kept on disk, for the stages that read the shot again.

``walkswap run`` reads the shot's frames in five passes: the plate's two,
the matte, the refined matte and the composite.  An 8-bit 1280x720 PNG
takes about 21 ms to decode (inflating and undoing the row filters), while
its 2.7 MB of codes read back from the page cache in about 1 ms.  So a
whole run (``walkswap run`` without ``--stage``) decodes each frame of an
integer-coded shot (PNG, TIFF, JPEG, ...) once, keeps what the decoder
returned -- the codes, before any colour decoding -- in
``OUTPUT/.walkswap-cache/decoded/``, reads them back in the later passes,
and removes the folder when it has finished.  The pixels are the same
bytes either way: only the decoding is skipped.

A cached frame is named by the hash of its file's path, size, modification
time and inode and of what was read (subimage, channels, bit depth): a
frame changed on disk is decoded afresh, and one whose cached file is not
exactly the expected size (a disk that filled up) is decoded again.  Files
are written under a temporary name and renamed, so threads and worker
processes can fill the cache side by side.  A run that fails leaves the
folder for the rerun; the next whole run removes it when it finishes.

Float images (EXR) are not cached: their decoding costs about as much as
reading their half floats back would.  Nor is a shot whose codes would
take more than :data:`LIMIT_BYTES`, or more than half the free space of the
output's disk (``run.decode_cache`` in the job file switches the cache
off, or on whatever the size).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile

import numpy as np

__all__ = ["DecodeCache", "FOLDER", "LIMIT_BYTES", "active", "current", "shot_bytes",
           "folder_for", "remove"]

#: The cache's folder, relative to the job's output folder.
FOLDER = os.path.join(".walkswap-cache", "decoded")
#: ``run.decode_cache: auto`` caches a shot whose codes take at most this
#: many bytes (4 GiB: 1080p 8-bit holds about 690 frames, 4K about 160).
LIMIT_BYTES = 4 << 30

_ACTIVE: DecodeCache | None = None


class DecodeCache:
    """Decoded codes in one folder, by the hash of the frame's file and what was read."""

    def __init__(self, folder):
        self.folder = os.fspath(folder)

    def key(self, path, subimage: int, chbegin: int, chend: int, bits: int) -> str | None:
        """The name of a frame's codes here; None where the file cannot be stat'ed."""
        try:
            st = os.stat(path)
        except OSError:
            return None
        text = (f"{os.path.abspath(os.fspath(path))}|{st.st_size}|{st.st_mtime_ns}|"
                f"{st.st_ino}|{subimage}|{chbegin}|{chend}|{bits}")
        return hashlib.sha1(text.encode("utf-8", "surrogateescape")).hexdigest()

    def _path(self, key: str) -> str:
        return os.path.join(self.folder, key + ".raw")

    def load(self, key: str, shape: tuple, dtype) -> np.ndarray | None:
        """The codes stored under ``key``, or None (none, or not of ``shape`` and ``dtype``)."""
        dtype = np.dtype(dtype)
        try:
            with open(self._path(key), "rb") as fh:
                data = np.fromfile(fh, dtype=dtype)
        except OSError:
            return None
        if data.size != int(np.prod(shape)):
            return None
        return data.reshape(shape)

    def save(self, key: str, data: np.ndarray) -> None:
        """Store ``data`` under ``key`` (atomically); a full disk only loses the entry."""
        target = self._path(key)
        try:
            os.makedirs(self.folder, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=self.folder)
        except OSError:
            return
        try:
            with os.fdopen(fd, "wb") as fh:
                np.ascontiguousarray(data).tofile(fh)
            os.replace(tmp, target)
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def current() -> DecodeCache | None:
    """The cache the frames read now go through, or None."""
    return _ACTIVE


@contextlib.contextmanager
def active(folder):
    """Read frames through the cache in ``folder`` inside the block (None: no cache)."""
    global _ACTIVE
    before = _ACTIVE
    _ACTIVE = DecodeCache(folder) if folder is not None else None
    try:
        yield _ACTIVE
    finally:
        _ACTIVE = before


def shot_bytes(seq) -> int | None:
    """The bytes a sequence's codes take in the cache; None where it is not cached.

    A movie, or a shot of float images, is not cached.
    """
    header = seq.header
    if header is None:
        return None
    size = {"uint8": 1, "uint16": 2}.get(str(header["format"]))
    if size is None:
        return None
    _x, _y, w, h = header["data_window"]
    return int(w) * int(h) * min(4, len(header["channels"])) * size * len(seq.frames)


def folder_for(output_dir, seq, setting="auto") -> str | None:
    """Where a whole run of a shot keeps its decoded frames, or None (not cached).

    ``setting`` is the job's ``run.decode_cache``: ``"auto"`` caches where
    the codes take at most :data:`LIMIT_BYTES`, True whatever their size,
    False never; a movie or a shot of float images is never cached.
    """
    if setting is False:
        return None
    size = shot_bytes(seq)
    if size is None or (setting == "auto" and size > LIMIT_BYTES):
        return None
    if setting == "auto" and _free_bytes(output_dir) < 2 * size:
        return None     # the run's own outputs come first
    return os.path.join(os.fspath(output_dir), FOLDER)


def _free_bytes(folder) -> float:
    """Free bytes on the disk of ``folder`` (or of its nearest existing parent)."""
    import shutil

    path = os.path.abspath(os.fspath(folder))
    while not os.path.exists(path) and os.path.dirname(path) != path:
        path = os.path.dirname(path)
    try:
        return float(shutil.disk_usage(path).free)
    except OSError:
        return 0.0


def remove(output_dir) -> None:
    """Remove a run's decoded frames (and the cache folder, where nothing else is in it)."""
    import shutil

    folder = os.path.join(os.fspath(output_dir), FOLDER)
    shutil.rmtree(folder, ignore_errors=True)
    with contextlib.suppress(OSError):
        os.rmdir(os.path.dirname(folder))
