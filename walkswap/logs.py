"""Logging: the ``walkswap`` logger, and the console and file handlers of the CLI.

Everything walkswap tells a user goes through the standard :mod:`logging`
logger ``walkswap``: stage and result lines at INFO, details at DEBUG
(``-v``), warnings at WARNING, and the progress lines of
:class:`walkswap.progress.Progress` at INFO on ``walkswap.progress``.
:func:`configured` is what the CLI sets up for one command:

- the console: INFO and DEBUG lines on standard output (as before logging:
  ``wrote ...``, ``plate: done (1.2 s)``), warnings, errors and progress
  lines on standard error; ``-q`` leaves only warnings and errors, ``-v``
  adds DEBUG.  A progress line is not repeated on a terminal where the bar
  shows it.
- ``--log-file PATH``: every line (INFO, or DEBUG with ``-v``; ``-q`` does
  not apply) with a time stamp and level, appended to the file.

Library calls made without a handler on the ``walkswap`` logger (a script
calling :func:`walkswap.pipeline.run_job`) print their INFO and WARNING
lines as they always did (:func:`info`, :func:`warning`); an application
that wants them in its own logging adds a handler to ``walkswap``.
"""

from __future__ import annotations

import contextlib
import logging
import sys

from walkswap.errors import InputError

__all__ = ["logger", "PROGRESS_LOGGER", "configured", "is_configured", "info", "warning",
           "debug"]

logger = logging.getLogger("walkswap")
#: The logger of the progress lines (a child of ``walkswap``).
PROGRESS_LOGGER = "walkswap.progress"

#: The log file's line: ``2026-12-17 10:42:29,123 INFO    plate: done (1.2 s)``.
FILE_FORMAT = "%(asctime)s %(levelname)-7s %(message)s"


class _Console(logging.Handler):
    """Standard output for INFO and DEBUG, standard error for the rest and for progress.

    The streams are looked up at each line, so a redirected ``sys.stdout``
    (pytest's capture, a caller's ``redirect_stdout``) is followed.
    """

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "walkswap_bar", False):
            return          # the terminal's progress bar shows it already
        try:
            to_err = (record.levelno >= logging.WARNING
                      or record.name.startswith(PROGRESS_LOGGER))
            stream = sys.stderr if to_err else sys.stdout
            text = record.getMessage()
            if record.levelno < logging.INFO:
                text = f"debug: {text}"
            stream.write(text + "\n")
            stream.flush()
        except BrokenPipeError:
            raise
        except Exception:       # pragma: no cover - logging's own policy
            self.handleError(record)


def is_configured() -> bool:
    """Whether the ``walkswap`` logger has handlers (the CLI's, or an application's)."""
    return bool(logger.handlers)


def info(text: str) -> None:
    """An INFO line: through the logger where configured, else printed on stdout."""
    if is_configured():
        logger.info(text)
    else:
        print(text, flush=True)


def warning(text: str) -> None:
    """A WARNING line: through the logger where configured, else printed on stderr."""
    if is_configured():
        logger.warning(text)
    else:
        print(text, file=sys.stderr, flush=True)


def debug(text: str) -> None:
    """A DEBUG line (only where the logger is configured with ``-v``)."""
    logger.debug(text)


@contextlib.contextmanager
def configured(*, verbose: int = 0, quiet: bool = False, log_file=None):
    """The CLI's logging for the duration of one command; undone afterwards.

    Parameters
    ----------
    verbose : int
        ``-v`` count: 1 or more adds DEBUG lines (console and file).
    quiet : bool
        Console: warnings and errors only.
    log_file : str or os.PathLike, optional
        Append every line to this file too (INFO, or DEBUG with ``verbose``).

    Raises
    ------
    InputError
        The log file cannot be opened for writing.
    """
    level = logging.DEBUG if verbose else logging.INFO
    console = _Console()
    console.setLevel(logging.WARNING if quiet else level)
    handlers = [console]
    if log_file is not None:
        try:
            fh = logging.FileHandler(log_file, mode="a", encoding="utf-8")
        except OSError as exc:
            raise InputError(f"cannot write the log file: {exc.strerror or exc}",
                             path=log_file) from None
        fh.setLevel(level)
        fh.setFormatter(logging.Formatter(FILE_FORMAT))
        handlers.append(fh)
    saved = (logger.level, logger.propagate, list(logger.handlers))
    logger.setLevel(level)
    logger.propagate = False        # the application's root handlers would repeat the lines
    for h in handlers:
        logger.addHandler(h)
    try:
        yield logger
    finally:
        for h in handlers:
            logger.removeHandler(h)
            h.close()
        logger.setLevel(saved[0])
        logger.propagate = saved[1]
        for h in saved[2]:
            if h not in logger.handlers:
                logger.addHandler(h)
