"""Movie files (.mp4, .avi, .mov, .mkv) as frame sources, through OpenCV.

Frames are numbered from 1 in decode order.  Decoding is sequential: a
cursor moves forward with ``grab()`` (which skips the colour conversion of
frames nobody asked for) and only reopens the file to go backwards, because
``CAP_PROP_POS_FRAMES`` seeking is inexact for inter-frame codecs.

cv2 is imported on first use, so image-only work does not pay for it.
"""

from __future__ import annotations

import os

import numpy as np

from walkswap.errors import InputError, SequenceError
from walkswap.io.color import srgb_decode_lut

__all__ = ["MOVIE_EXTENSIONS", "is_movie_path", "probe_movie", "MovieCursor", "decode_frame"]

#: Extensions handed to OpenCV's decoder instead of OpenImageIO.
MOVIE_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv")


def is_movie_path(path) -> bool:
    """True if ``path`` has a movie extension (case-insensitive)."""
    return os.path.splitext(os.fspath(path))[1].lower() in MOVIE_EXTENSIONS


def _cv2():
    import cv2  # noqa: PLC0415 - heavy import, only for movies

    return cv2


def _open_capture(path):
    cv2 = _cv2()
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise InputError("movie file does not exist", path=path)
    cap = cv2.VideoCapture(path, cv2.CAP_FFMPEG)
    if not cap.isOpened():
        cap.release()
        cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        cap.release()
        raise InputError("cannot open movie (not a movie file, or a codec OpenCV lacks)", path=path)
    return cap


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
    """Open a movie, decode its first frame, and return ``(n_frames, width, height)``.

    The frame count comes from the container; where it has none, frames are
    counted by grabbing through the file.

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
        ok, img = cap.read()
        if not ok or img is None:
            raise InputError("cannot decode the first frame of the movie", path=path)
        height, width = img.shape[:2]
        n = int(round(cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        if n <= 0:
            n = 1
            while cap.grab():
                n += 1
        return n, int(width), int(height)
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
