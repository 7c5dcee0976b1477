"""The preview movie: the composite as an H.264 MP4, through ``ffmpeg``.

Frames go to an ``ffmpeg`` subprocess as raw 8-bit sRGB RGB on its standard
input (no temporary image files), and come out as H.264 (libx264,
``yuv420p``, constant quality ``crf``) tagged BT.709 with the sRGB transfer,
at the shot's frame rate.  yuv420p needs even dimensions: an odd width or
height is padded by repeating the last column or row.

The movie is written under a temporary name beside the target and renamed
only once ffmpeg has finished cleanly, so a killed or failed encode never
leaves a ``preview.mp4`` behind.  The encode is bit-exact (``-fflags
+bitexact``, no creation time, no encoder version string): the same frames
give the same file, which keeps resumed runs byte-identical.

Where ``ffmpeg`` is not on ``PATH`` the preview is skipped with one warning
line, not an error: the frame outputs are what a facility needs, the movie
is a convenience.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np

from walkswap.errors import InputError

__all__ = ["find_ffmpeg", "PreviewWriter", "write_preview", "preview_codes",
           "MISSING_FFMPEG", "DEFAULT_CRF"]

#: libx264 constant-rate factor: 18 is visually lossless for review.
DEFAULT_CRF = 18
#: The one line shown where ffmpeg is missing.
MISSING_FFMPEG = ("warning: ffmpeg is not on PATH: no preview movie (install ffmpeg with "
                  "libx264, e.g. the Debian package ffmpeg)")


def _stderr_line(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def find_ffmpeg() -> str | None:
    """The ``ffmpeg`` executable on ``PATH``, or None."""
    return shutil.which("ffmpeg")


def preview_codes(frame) -> np.ndarray:
    """A frame as (H, W, 3) uint8 sRGB codes, exactly as the composite PNG stores it.

    Parameters
    ----------
    frame : (H, W, 3) float ndarray or uint8 ndarray
        Scene-linear RGB (encoded with the sRGB curve, clipped to 0..1), or
        codes already.
    """
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] < 3:
        raise ValueError(f"frame: expected (H, W, 3), got shape {arr.shape}")
    arr = arr[..., :3]
    if arr.dtype == np.uint8:
        return arr
    from walkswap.io.color import linear_to_srgb_codes

    return linear_to_srgb_codes(arr, 8)


class PreviewWriter:
    """Stream frames into an H.264 MP4 (a context manager).

    Parameters
    ----------
    path : str or os.PathLike
        Target movie (``.mp4``).  Its folder must exist.
    width, height : int
        Frame size in pixels; the movie is rounded up to even sizes.
    fps : float
        Frame rate of the shot.
    crf : int
        libx264 constant-rate factor (0 lossless … 51; default 18).
    preset : str
        libx264 speed preset (``ultrafast`` … ``veryslow``; default ``fast``).
    ffmpeg : str, optional
        The executable; default :func:`find_ffmpeg`.

    Raises
    ------
    InputError
        ffmpeg is missing, or cannot be started.

    Notes
    -----
    :meth:`write` frames in order, then :meth:`close` (the ``with`` block
    does this) waits for ffmpeg and renames the movie into place; an
    exception inside the block (or :meth:`abort`) kills ffmpeg and removes
    the temporary file.
    """

    def __init__(self, path, *, width: int, height: int, fps: float, crf: int = DEFAULT_CRF,
                 preset: str = "fast", ffmpeg: str | None = None):
        import tempfile

        from walkswap.io.atomic import TMP_MARK

        self.path = os.fspath(path)
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"width, height: expected positive sizes, got {width}x{height}")
        fps = float(fps)
        if not (np.isfinite(fps) and fps > 0):
            raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
        crf = int(crf)
        if not 0 <= crf <= 51:
            raise ValueError(f"crf: expected 0 to 51, got {crf!r}")
        exe = ffmpeg or find_ffmpeg()
        if exe is None:
            raise InputError(MISSING_FFMPEG.removeprefix("warning: "), path=self.path)
        self.width, self.height = width, height
        self.out_width, self.out_height = width + width % 2, height + height % 2
        self.frames = 0
        directory = os.path.dirname(os.path.abspath(self.path))
        base = os.path.basename(self.path)
        self._tmp = None
        try:
            fd, self._tmp = tempfile.mkstemp(prefix=f".{base}{TMP_MARK}", suffix=".mp4",
                                             dir=directory)
        except OSError as exc:
            raise InputError(f"cannot write the preview movie: {exc.strerror or exc}",
                             path=self.path) from None
        os.close(fd)
        # ffmpeg's stderr goes to a file, not a pipe: a chatty encoder must not
        # fill a pipe nobody reads and stall the frames going in.
        self._log = tempfile.TemporaryFile()
        cmd = [exe, "-hide_banner", "-nostdin", "-loglevel", "error", "-y",
               "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{self.out_width}x{self.out_height}",
               "-framerate", _rate(fps), "-i", "pipe:0",
               "-an", "-vf", "scale=out_color_matrix=bt709:out_range=tv:flags=bicubic",
               "-c:v", "libx264", "-preset", preset, "-crf", str(crf), "-pix_fmt", "yuv420p",
               "-colorspace", "bt709", "-color_primaries", "bt709",
               "-color_trc", "iec61966-2-1", "-color_range", "tv",
               "-map_metadata", "-1", "-fflags", "+bitexact", "-flags:v", "+bitexact",
               "-movflags", "+faststart", "-f", "mp4", self._tmp]
        try:
            self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                          stderr=self._log)
        except OSError as exc:
            self._cleanup()
            raise InputError(f"cannot start ffmpeg ({exe}): {exc.strerror or exc}",
                             path=self.path) from None

    def write(self, frame) -> None:
        """Append one frame: (H, W, 3) linear float or uint8 sRGB codes, the writer's size."""
        codes = preview_codes(frame)
        if codes.shape[:2] != (self.height, self.width):
            self.abort()
            raise ValueError(f"frame: expected {self.width}x{self.height}, got "
                             f"{codes.shape[1]}x{codes.shape[0]}")
        if (self.out_width, self.out_height) != (self.width, self.height):
            codes = np.pad(codes, ((0, self.out_height - self.height),
                                   (0, self.out_width - self.width), (0, 0)), mode="edge")
        try:
            self._proc.stdin.write(np.ascontiguousarray(codes).tobytes())
        except (BrokenPipeError, OSError):
            message = self._failure("stopped taking frames")
            self.abort()
            raise InputError(message, path=self.path) from None
        self.frames += 1

    def close(self) -> str:
        """Finish the movie and rename it into place; returns its path."""
        if self._proc is None:
            raise ValueError("the preview writer is already closed")
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        rc = self._proc.wait()
        if rc != 0 or self.frames == 0:
            message = self._failure(f"exited with status {rc}" if rc else "got no frames")
            self.abort()
            raise InputError(message, path=self.path)
        self._proc = None
        os.chmod(self._tmp, 0o666 & ~_umask())
        os.replace(self._tmp, self.path)
        self._tmp = None
        self._log.close()
        return self.path

    def abort(self) -> None:
        """Stop ffmpeg and remove the temporary movie; the target is left untouched."""
        if self._proc is not None:
            proc, self._proc = self._proc, None
            if proc.poll() is None:
                proc.kill()
            try:
                proc.stdin.close()
            except OSError:
                pass
            proc.wait()
        self._cleanup()

    def _failure(self, what: str) -> str:
        try:
            self._log.seek(0)
            text = self._log.read().decode(errors="replace").strip().splitlines()
        except (OSError, ValueError):
            text = []
        return f"ffmpeg {what}" + (f": {text[-1]}" if text else "")

    def _cleanup(self) -> None:
        if self._tmp is not None:
            try:
                os.unlink(self._tmp)
            except OSError:
                pass
            self._tmp = None
        self._log.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _rate(fps: float) -> str:
    """ffmpeg's rate text: exact for the NTSC rates (23.976 = 24000/1001)."""
    for base in (24, 30, 60, 120):
        if abs(fps - base * 1000 / 1001) < 5e-4:
            return f"{base * 1000}/1001"
    return f"{fps:.6g}"


def write_preview(path, frames, *, fps: float, crf: int = DEFAULT_CRF, preset: str = "fast",
                  warn=_stderr_line) -> str | None:
    """Write frames as an H.264 preview movie, or warn and skip without ffmpeg.

    Parameters
    ----------
    path : str or os.PathLike
        Target ``.mp4``.
    frames : iterable of (H, W, 3) ndarray
        Linear float RGB or uint8 sRGB codes, all the same size, in order.
    fps : float
        Frame rate.
    crf, preset
        As for :class:`PreviewWriter`.
    warn : callable
        Receives the one warning line where ffmpeg is missing (default: standard error).

    Returns
    -------
    str or None
        The movie's path, or None where ffmpeg is missing (nothing written).

    Raises
    ------
    InputError
        ffmpeg failed (the message ends with its last error line); no movie is left.
    ValueError
        No frames, or frames of different sizes.
    """
    exe = find_ffmpeg()
    if exe is None:
        warn(MISSING_FFMPEG)
        return None
    it = iter(frames)
    try:
        first = next(it)
    except StopIteration:
        raise ValueError("frames: no frames to write") from None
    h, w = np.shape(first)[:2]
    with PreviewWriter(path, width=w, height=h, fps=fps, crf=crf, preset=preset,
                       ffmpeg=exe) as writer:
        writer.write(first)
        for frame in it:
            writer.write(frame)
    return os.fspath(path)
