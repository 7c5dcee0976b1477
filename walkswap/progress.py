"""Progress reporting: one protocol, and a small display for the command line.

The protocol, used by every stage function, the background driver, the
renderer and the matcher plugins alike: a progress callback is called as
``progress(done, total)``, ``done`` the units of work finished so far (an
int that only grows) and ``total`` the units expected, or None where not
known (the caller's display keeps the total it was given).  A stage made
of several phases reports them on one scale with :func:`chained`.

:class:`Progress` is such a callback that draws a bar on stderr, only when
stderr is a terminal and ``--quiet`` is not given; otherwise it is silent,
so logs and CI output stay clean.
"""

from __future__ import annotations

import sys
import time

__all__ = ["Progress", "chained"]


class Progress:
    """Progress bar ``label [#####.....] 42/100 12.3 fr/s ETA 5s``.

    Parameters
    ----------
    label : str
        What is being done (``"plate"``, ``"matte"``).
    total : int, optional
        Number of steps; unknown totals show a counter only.
    enabled : bool, optional
        Default: stderr is a terminal.
    """

    def __init__(self, label: str, total: int | None = None, *, enabled: bool | None = None,
                 stream=None):
        self.label = label
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.count = 0
        self._start = time.monotonic()
        self._last = 0.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def update(self, n: int = 1) -> None:
        self.count += n
        now = time.monotonic()
        if self.enabled and (now - self._last > 0.1 or self.count == self.total):
            self._last = now
            self._draw(now)

    def __call__(self, done: int, total: int | None = None) -> None:
        """The progress protocol: ``done`` so far of ``total`` (None: the total as it is)."""
        if total is not None:
            self.total = total
        self.update(done - self.count)

    def _draw(self, now: float) -> None:
        elapsed = max(now - self._start, 1e-9)
        rate = self.count / elapsed
        if self.total:
            frac = min(self.count / self.total, 1.0)
            width = 28
            bar = "#" * int(frac * width) + "." * (width - int(frac * width))
            eta = (self.total - self.count) / rate if rate > 0 else 0.0
            text = (f"\r{self.label:<8} [{bar}] {self.count}/{self.total} "
                    f"{rate:5.1f} fr/s ETA {eta:4.0f}s")
        else:
            text = f"\r{self.label:<8} {self.count} {rate:5.1f} fr/s"
        self.stream.write(text)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self._draw(time.monotonic())
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False


def chained(progress, start: int, total: int | None = None):
    """A callback for one phase of a longer job: reports ``start + done`` of ``total``.

    Returns None where ``progress`` is None, so a phase can pass it on as is.
    ``total`` is the whole job's; None keeps whatever total ``progress`` has.
    """
    if progress is None:
        return None

    def report(done, _phase_total=None):
        progress(start + done, total)

    return report
