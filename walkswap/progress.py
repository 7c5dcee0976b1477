"""Progress reporting: one protocol, a bar for the terminal and lines for the logs.

The protocol, used by every stage function, the background driver, the
renderer and the matcher plugins alike: a progress callback is called as
``progress(done, total)``, ``done`` the units of work finished so far (an
int that only grows) and ``total`` the units expected, or None where not
known (the caller's display keeps the total it was given).  A stage made
of several phases reports them on one scale with :func:`chained`.

:class:`Progress` is such a callback.  On a terminal (stderr a tty, no
``--quiet``) it draws a bar on stderr.  Where the ``walkswap`` logger is
configured (the CLI, :func:`walkswap.logs.configured`) it also logs a line
at a steady interval, every 10 % of the total or every 30 s, whichever
comes first: ``matte: 40/100 (40%), 12.3 frames/s, ETA 5s``, so a farm's
log (standard error off a terminal, or ``--log-file``) shows how far a
stage has got; on the terminal the bar stands for those lines.
"""

from __future__ import annotations

import logging
import sys
import time

from walkswap.logs import PROGRESS_LOGGER, is_configured

__all__ = ["Progress", "chained", "LINE_INTERVAL_S", "LINE_FRACTION"]

#: A progress line at least this often (seconds) ...
LINE_INTERVAL_S = 30.0
#: ... and at every such fraction of the total.
LINE_FRACTION = 0.1

_log = logging.getLogger(PROGRESS_LOGGER)


def _duration(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds}s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes}m{seconds:02d}s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours}h{minutes:02d}m"


class Progress:
    """Progress bar ``label [#####.....] 42/100 12.3 fr/s ETA 5s``.

    Parameters
    ----------
    label : str
        What is being done (``"plate"``, ``"matte"``).
    total : int, optional
        Number of steps; unknown totals show a counter only.
    enabled : bool, optional
        Draw the bar; default: stderr is a terminal.
    stream : file, optional
        Where the bar goes (default stderr).
    clock : callable, optional
        Seconds, for the rate, the ETA and the line interval (default
        :func:`time.monotonic`; tests pass a fake one).
    lines : bool, optional
        Log progress lines; default: the ``walkswap`` logger is configured.
    """

    def __init__(self, label: str, total: int | None = None, *, enabled: bool | None = None,
                 stream=None, clock=time.monotonic, lines: bool | None = None):
        self.label = label
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = enabled
        self.lines = is_configured() if lines is None else lines
        self.count = 0
        self._clock = clock
        self._start = clock()
        self._last = 0.0
        self._line_at = self._start     # time of the last progress line
        self._line_count = 0            # count at the last progress line
        self._bar = bool(enabled)       # the bar stands for the lines on the terminal

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def update(self, n: int = 1) -> None:
        self.count += n
        now = self._clock()
        if self.enabled and (now - self._last > 0.1 or self.count == self.total):
            self._last = now
            self._draw(now)
        if self.lines and self._line_due(now):
            self._line(now)

    def _line_due(self, now: float) -> bool:
        if self.count <= self._line_count:
            return False
        if now - self._line_at >= LINE_INTERVAL_S:
            return True
        if self.total:
            step = max(1, int(self.total * LINE_FRACTION))
            return self.count // step > self._line_count // step or self.count >= self.total
        return False

    def _line(self, now: float) -> None:
        """One progress line: done, rate and ETA (INFO on ``walkswap.progress``)."""
        elapsed = max(now - self._start, 1e-9)
        rate = self.count / elapsed
        if self.total:
            pct = 100.0 * min(self.count / self.total, 1.0)
            text = f"{self.label}: {self.count}/{self.total} ({pct:.0f}%), {rate:.2f} frames/s"
            if self.count < self.total:
                eta = (self.total - self.count) / rate if rate > 0 else float("inf")
                text += f", ETA {_duration(eta)}" if eta != float("inf") else ", ETA ?"
            else:
                text += f", {_duration(elapsed)}"
        else:
            text = f"{self.label}: {self.count} done, {rate:.2f} frames/s, {_duration(elapsed)}"
        self._line_at, self._line_count = now, self.count
        _log.info(text, extra={"walkswap_bar": self._bar})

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
        now = self._clock()
        if self.enabled:
            self._draw(now)
            self.stream.write("\n")
            self.stream.flush()
            self.enabled = False
        if self.lines and self.count > self._line_count:
            self._line(now)      # where the last lines were, and how long it took
        self.lines = False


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
