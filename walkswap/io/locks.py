"""File locks for an output folder that several processes (and machines) share.

``walkswap run`` takes an exclusive lock on a frame range of a stage while
it writes that range, and on the manifest while it updates it (see
docs/farm.md, "Shared storage and the manifest").  The locks are POSIX
record locks (``fcntl.lockf``) on byte ranges of a lock file: byte ``f``
stands for frame ``f``, so chunks of disjoint frame ranges lock disjoint
bytes and run at once, while overlapping ones wait for each other.  POSIX
record locks work on local file systems and on NFS (v3 through the lock
manager, v4 natively); Linux's ``flock`` on NFS is emulated with them
anyway, and record locks are the ones that take a byte range.

Limits: the lock is held by the process, so threads of one process are
kept apart by a process-local lock as well (one lock file at a time per
path in a process); a lock is released when its process dies (a killed
chunk never blocks the folder); storage without working locks (some FUSE
and object-store mounts, NFS mounted with ``nolock``) gives no protection.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import threading

__all__ = ["range_lock"]

_local = threading.Lock()
_held: dict[str, threading.Lock] = {}


def _thread_lock(path: str) -> threading.Lock:
    with _local:
        return _held.setdefault(path, threading.Lock())


@contextlib.contextmanager
def range_lock(path, first=None, last=None, *, on_wait=None, wait=True):
    """Hold an exclusive lock on ``[first, last]`` (bytes = frames) of lock file ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The lock file (made, with its folder, if missing; never removed).
    first, last : int, optional
        The range, inclusive; None for the whole file (every range).
    on_wait : callable, optional
        Called once, without arguments, when the lock is held by another
        process and this one is about to wait for it.
    wait : bool
        False: do not wait; the context then yields False when the lock is
        held elsewhere (and True when it got it).
    """
    path = os.path.abspath(os.fspath(path))
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if first is None:
        start, length = 0, 0           # 0: to the end of the file, however far
    else:
        start, length = int(first), int(last) - int(first) + 1
    tlock = _thread_lock(path)
    if not tlock.acquire(blocking=wait):
        yield False
        return
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            try:
                fcntl.lockf(fd, fcntl.LOCK_EX | fcntl.LOCK_NB, length, start, os.SEEK_SET)
            except OSError:
                if not wait:
                    yield False
                    return
                if on_wait is not None:
                    on_wait()
                fcntl.lockf(fd, fcntl.LOCK_EX, length, start, os.SEEK_SET)
            try:
                yield True
            finally:
                fcntl.lockf(fd, fcntl.LOCK_UN, length, start, os.SEEK_SET)
        finally:
            os.close(fd)
    finally:
        tlock.release()
