"""Movie files (.mp4, .avi, .mov, .mkv) as frame sources, through OpenCV.

Frames are numbered from 1 in decode order.  Decoding is sequential: a
cursor moves forward with ``grab()`` (which skips the colour conversion of
frames nobody asked for) and only reopens the file to go backwards, because
``CAP_PROP_POS_FRAMES`` seeking is inexact for inter-frame codecs.

cv2 is imported on first use, so image-only work does not pay for it.

FFmpeg's and OpenCV's own log lines (``moov atom not found`` for a
truncated mp4, ``VIDEOIO(FFMPEG): backend is generally available but ...``)
never reach the terminal: walkswap says what is wrong in one line of its
own.  The FFmpeg log level is set through ``OPENCV_FFMPEG_LOGLEVEL`` (read
once, when OpenCV first opens a movie; a value the user set is kept), and
standard error's file descriptor is pointed at the null device while the
decoder opens and reads, for a process that opened a movie before.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys

import numpy as np

from walkswap.errors import InputError, SequenceError
from walkswap.io.color import srgb_decode_lut

__all__ = ["MOVIE_EXTENSIONS", "STANDARD_RATES", "is_movie_path", "probe_movie",
           "probe_movie_info", "movie_fps",
           "MovieCursor", "decode_frame"]

#: Extensions handed to OpenCV's decoder instead of OpenImageIO.
MOVIE_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")


def is_movie_path(path) -> bool:
    """True if ``path`` has a movie extension (case-insensitive)."""
    return os.path.splitext(os.fspath(path))[1].lower() in MOVIE_EXTENSIONS


#: Nominal frame rates a container's average rate is snapped to when it is
#: within 0.5 % of one (a phone's variable-rate 30 fps clip averages 29.99).
STANDARD_RATES = (24000 / 1001, 24.0, 25.0, 30000 / 1001, 30.0, 48.0, 50.0, 60000 / 1001,
                  60.0, 100.0, 120.0)

_QUIET = False


def _cv2():
    import cv2  # noqa: PLC0415 - heavy import, only for movies

    global _QUIET
    if not _QUIET:
        # Before the first capture opens: OpenCV reads this once.
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")      # AV_LOG_QUIET
        if "OPENCV_LOG_LEVEL" not in os.environ:
            with contextlib.suppress(AttributeError):
                cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        _QUIET = True
    return cv2


@contextlib.contextmanager
def _native_stderr_silenced():
    """Point file descriptor 2 at the null device for the duration (C libraries' logs)."""
    try:
        sys.stderr.flush()
    except (AttributeError, OSError, ValueError):
        pass
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 2)
        finally:
            os.close(null)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _open_capture(path):
    cv2 = _cv2()
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError("movie file does not exist", path=path)
    with _native_stderr_silenced():
        cap = cv2.VideoCapture(path, cv2.CAP_FFMPEG)
        if not cap.isOpened():
            cap.release()
            cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        cap.release()
        size = os.path.getsize(path)
        what = ("empty file" if size == 0 else
                "not a movie file, a truncated or damaged one, or a codec OpenCV lacks")
        raise InputError(f"cannot open movie ({what})", path=path)
    return cap


def _snap_rate(fps) -> float | None:
    """A container's frame rate, snapped to :data:`STANDARD_RATES`; None if unknown."""
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(fps) and 0.5 < fps < 1000.0):
        return None
    near = min(STANDARD_RATES, key=lambda r: abs(r - fps))
    if abs(near - fps) <= 0.005 * near:
        return float(near)
    return round(fps, 3)


def movie_fps(path) -> float | None:
    """The movie's own frame rate (frames per second), or None where the container has none.

    The container's average rate, snapped to a nominal rate
    (:data:`STANDARD_RATES`) within 0.5 %: a phone clip averaging 29.993
    fps is 30.

    Raises
    ------
    InputError
        The file is missing or cannot be opened.
    """
    cv2 = _cv2()
    cap = _open_capture(path)
    try:
        return _snap_rate(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()


def decode_frame(bgr: np.ndarray, path, frame: int) -> np.ndarray:
    """Convert one OpenCV frame (BGR, 8 or 16 bit, sRGB-encoded) to (H, W, 3) float32 linear RGB."""
    if bgr.ndim == 2:
        bgr = bgr[:, :, None].repeat(3, axis=2)
    if bgr.ndim != 3 or bgr.shape[2] not in (3, 4):
        raise SequenceError(f"decoder returned shape {bgr.shape}, expected 3 channels",
                            path=path, frame=frame)
    if bgr.dtype == np.uint8:
        lut = srgb_decode_lut(8)
    elif bgr.dtype == np.uint16:
        lut = srgb_decode_lut(16)
    else:
        raise SequenceError(f"decoder returned dtype {bgr.dtype}, expected uint8/uint16",
                            path=path, frame=frame)
    return lut[bgr[:, :, 2::-1]]


def probe_movie(path) -> tuple[int, int, int]:
    """``(n_frames, width, height)`` of a movie (see :func:`probe_movie_info`)."""
    n, w, h, _fps = probe_movie_info(path)
    return n, w, h


def probe_movie_info(path) -> tuple[int, int, int, float | None]:
    """Open a movie, decode its first frame, and return ``(n_frames, width, height, fps)``.

    The frame count comes from the container; where it has none, frames are
    counted by grabbing through the file.  ``fps`` is the container's rate
    as :func:`movie_fps` gives it (None where it has none).

    Raises
    ------
    InputError
        The file is missing, cannot be opened, or its first frame cannot be
        decoded.
    """
    cv2 = _cv2()
    path = os.fspath(path)
    cap = _open_capture(path)
    try:
        with _native_stderr_silenced():
            ok, img = cap.read()
        if not ok or img is None:
            raise InputError("cannot decode the first frame of the movie", path=path)
        height, width = img.shape[:2]
        n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        if n <= 0:
            n = 1
            with _native_stderr_silenced():
                while cap.grab():
                    n += 1
        return n, int(width), int(height), _snap_rate(cap.get(cv2.CAP_PROP_FPS))
    finally:
        cap.release()


class MovieCursor:
    """Sequential frame reader over one movie (not thread-safe).

    Parameters
    ----------
    path : str or os.PathLike
        Movie file.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self._cap = None
        self._next = 1  # number of the frame the next read() returns

    def close(self) -> None:
        """Release the decoder (reopened on the next read)."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def read(self, frame: int) -> np.ndarray:
        """Decode frame ``frame`` (numbered from 1) as (H, W, 3) float32 linear RGB."""
        if frame < 1:
            raise SequenceError("movie frames are numbered from 1", path=self.path, frame=frame)
        if self._cap is None or frame < self._next:
            self.close()
            self._cap = _open_capture(self.path)
            self._next = 1
        with _native_stderr_silenced():
            while self._next < frame:
                if not self._cap.grab():
                    ended = self._next - 1
                    self.close()
                    raise SequenceError(f"movie ended after frame {ended}",
                                        path=self.path, frame=frame)
                self._next += 1
            ok, img = self._cap.read()
        if not ok or img is None:
            ended = self._next - 1
            self.close()
            raise SequenceError(f"cannot decode movie frame (movie ended after frame {ended}?)",
                                path=self.path, frame=frame)
        self._next += 1
        return decode_frame(img, self.path, frame)

    def __getstate__(self):
        return {"path": self.path}

    def __setstate__(self, state):
        self.__init__(state["path"])
