"""Reading ahead: the next frames decoded on threads while the current one is used.

Image decoders (OpenImageIO's PNG, EXR) release the GIL, so two threads read
a matte sequence in about half the time of one (benchmarks/bench_track_cli.py),
and a stage that reads while it computes overlaps the two.
"""

from __future__ import annotations

import collections
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

from walkswap._cpu import available_cores

__all__ = ["read_ahead", "reader_threads"]

T = TypeVar("T")
R = TypeVar("R")

#: Most reading threads one stream uses (decoding is memory-bound past this).
MAX_READERS = 4


def reader_threads() -> int:
    """Threads to read ahead with: the cores this process may run on, at most
    :data:`MAX_READERS`."""
    return min(MAX_READERS, available_cores())


def read_ahead(fn: Callable[[T], R], items: Iterable[T], *, workers: int | None = None,
               depth: int | None = None) -> Iterator[R]:
    """``fn(item)`` of every item, in order, computed up to ``depth`` items ahead.

    Parameters
    ----------
    fn : callable
        Reads one item (a frame number); must be safe to call from several
        threads at once (reading different files is).
    items : iterable
    workers : int, optional
        Threads (default :func:`reader_threads`); 1 reads in the caller's
        thread, one item at a time.
    depth : int, optional
        Items read ahead of the one being used (default twice ``workers``):
        what bounds the memory held.

    Yields
    ------
    ``fn(item)`` for each item, in the order of ``items``.  An error of
    ``fn`` is raised where its item would have been yielded, after every
    earlier item; items read ahead of it are dropped.  Closing the
    generator early cancels the reads not started and waits for those
    running.
    """
    workers = reader_threads() if workers is None else max(1, int(workers))
    items = iter(items)
    if workers == 1:
        yield from map(fn, items)
        return
    from concurrent.futures import ThreadPoolExecutor  # noqa: PLC0415

    depth = max(1, 2 * workers if depth is None else int(depth))
    pool = ThreadPoolExecutor(workers, thread_name_prefix="walkswap-read")
    pending = collections.deque()
    try:
        for item in items:
            pending.append(pool.submit(fn, item))
            if len(pending) > depth:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
