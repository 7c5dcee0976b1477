"""Reading ahead on threads: order, errors where they belong, nothing left running."""

from __future__ import annotations

import threading
import time

import pytest

from walkswap.io.prefetch import read_ahead, reader_threads


def _slow_square(started):
    def fn(x):
        started.append(x)
        time.sleep(0.002 * (x % 3))          # finish out of order
        return x * x
    return fn


@pytest.mark.parametrize("workers", [1, 2, 3])
def test_results_come_in_order(workers):
    started = []
    assert list(read_ahead(_slow_square(started), range(25), workers=workers)) == \
        [x * x for x in range(25)]
    assert sorted(started) == list(range(25))


def test_reads_run_on_several_threads_and_stay_within_depth():
    names, lock = set(), threading.Lock()
    running, most = [0], [0]

    def fn(x):
        with lock:
            names.add(threading.current_thread().name)
            running[0] += 1
            most[0] = max(most[0], running[0])
        time.sleep(0.01)
        with lock:
            running[0] -= 1
        return x

    calls = []
    gen = read_ahead(lambda x: (calls.append(x), fn(x))[1], range(12), workers=2, depth=3)
    first = next(gen)
    time.sleep(0.1)          # the caller is busy: the reads stop 3 items ahead
    assert first == 0 and len(names) == 2
    assert len(calls) == 4 and most[0] == 2
    assert list(gen) == list(range(1, 12))


def test_an_error_comes_after_the_earlier_items_and_stops_the_rest():
    started = []

    def fn(x):
        started.append(x)
        if x == 4:
            raise ValueError("bad frame 4")
        return x

    got = []
    with pytest.raises(ValueError, match="bad frame 4"):
        for v in read_ahead(fn, range(100), workers=2, depth=3):
            got.append(v)
    assert got == [0, 1, 2, 3]
    assert max(started) < 4 + 3 + 2          # not the whole sequence


def test_closing_early_cancels_the_reads_not_started():
    started = []
    gen = read_ahead(_slow_square(started), range(1000), workers=2, depth=4)
    assert next(gen) == 0
    gen.close()
    count = len(started)
    time.sleep(0.05)
    assert len(started) == count < 20
    assert not [t for t in threading.enumerate() if t.name.startswith("walkswap-read")]


def test_reader_threads_is_bounded():
    assert 1 <= reader_threads() <= 4
