"""Frame sequences: patterns, frame ranges, discovery on disk, streaming reads.

Patterns and ranges are parsed by :mod:`fileseq`, the VFX standard, with the
``HASH1`` pad style so that every ``#`` or ``@`` stands for one digit
(``name.####.exr`` is 4-padded, as in Nuke) and ``%04d`` is printf-style.
Padding is the *minimum* width: frame 10000 of ``name.####.exr`` is
``name.10000.exr``, and ``name.01001.exr`` is not part of it.

A movie file is a sequence too, numbered from 1; a single image file is a
one-frame sequence numbered by the number in its name (``plate.1001.exr`` is
frame 1001), or 1.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import fileseq
import numpy as np

from walkswap.errors import InputError, SequenceError
from walkswap.io.images import full_window, read_header, read_mask, read_rgb
from walkswap.io.movie import MovieCursor, is_movie_path, probe_movie, probe_movie_info

__all__ = [
    "FrameSequence",
    "open_sequence",
    "frame_path",
    "parse_frame_range",
    "format_frames",
    "has_frame_placeholder",
]

_PAD_STYLE = fileseq.PAD_STYLE_HASH1


def _fileseq(pattern: str) -> fileseq.FileSequence:
    try:
        return fileseq.FileSequence(pattern, pad_style=_PAD_STYLE)
    except (fileseq.ParseException, fileseq.FileSeqException, ValueError) as exc:
        raise InputError(f"cannot parse the pattern: {exc}", path=pattern) from None


@functools.lru_cache(maxsize=256)
def _pattern(pattern: str) -> tuple:
    """``(padding, FileSequence)`` of a pattern, parsed once per process.

    fileseq's parser takes about 2 ms a pattern; the stages name every
    frame's files through :func:`frame_path` (a frame's passes, PNG and
    matte). The sequence returned is only read (``frame``, ``padding``).
    """
    seq = _fileseq(pattern)
    return seq.padding(), seq


def has_frame_placeholder(pattern) -> bool:
    """True if ``pattern`` holds a frame placeholder (``####``, ``@@@@``, ``%04d``).

    A concrete file name such as ``plate.1001.exr`` has none.
    """
    pattern = os.fspath(pattern)
    pad = _pattern(pattern)[0]
    # fileseq also reports the padding of a concrete frame number; only a
    # placeholder actually written in the name counts.
    return bool(pad) and pad in os.path.basename(pattern)


def frame_path(pattern, frame: int) -> str:
    """Concrete file name of ``frame`` for an (output) pattern.

    Parameters
    ----------
    pattern : str or os.PathLike
        Pattern with ``#``/``@`` (one digit each) or ``%0Nd`` placeholder,
        e.g. ``out/matte.####.png``.
    frame : int
        Frame number.

    Returns
    -------
    str
        e.g. ``out/matte.1001.png``.

    Raises
    ------
    InputError
        The pattern holds no frame placeholder (every frame would overwrite
        the same file).
    """
    pattern = os.fspath(pattern)
    frame = _check_frame_number(frame, "frame")
    if not has_frame_placeholder(pattern):
        raise InputError("output pattern has no frame number placeholder "
                         "(use name.####.ext or name.%04d.ext)", path=pattern)
    return _pattern(pattern)[1].frame(frame)


def _check_frame_number(frame, argname: str) -> int:
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)):
        raise TypeError(f"{argname} must be an int, got {frame!r}")
    return int(frame)


def parse_frame_range(text: str) -> list[int]:
    """Parse a frame range such as ``1001-1120``, ``1-10x2`` or ``1,3,5-7``.

    Parameters
    ----------
    text : str
        fileseq frame-range syntax: comma-separated frames and ranges, with
        ``xN`` (every N-th), ``yN`` (all but every N-th) and ``:N`` (stagger)
        steps; spaces are ignored.

    Returns
    -------
    list of int
        The frames, ascending, without duplicates.

    Raises
    ------
    InputError
        Empty text, junk, or sub-frames (non-integer frames).
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    compact = "".join(text.split())
    if not compact:
        raise InputError("empty frame range")
    try:
        frameset = fileseq.FrameSet(compact)
        frames = list(frameset)
    except fileseq.MaxSizeException as exc:
        raise InputError(f"frame range {text!r} is too large: {exc}") from None
    except (fileseq.ParseException, ValueError, TypeError):
        # fileseq's message is a dump of its regular expression; ours says what to type.
        raise InputError(f"invalid frame range {text!r} (expected e.g. 1001-1120, 1-10x2, "
                         "1,3,5-7)") from None
    if not frames:
        raise InputError(f"frame range {text!r} holds no frames")
    if any(int(f) != f for f in frames):
        raise InputError(f"frame range {text!r} holds sub-frames; frames must be whole numbers")
    return sorted({int(f) for f in frames})


def _runs(frames: Sequence[int]) -> list[tuple[int, int]]:
    runs: list[tuple[int, int]] = []
    for f in frames:
        if runs and f == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], f)
        elif not runs or f > runs[-1][1]:
            runs.append((f, f))
    return runs


def _format_runs(runs: Sequence[tuple[int, int]], limit: int) -> str:
    parts = [str(a) if a == b else f"{a}-{b}" for a, b in runs[:limit]]
    text = ", ".join(parts)
    if len(runs) > limit:
        total = sum(b - a + 1 for a, b in runs)
        text += f", ... ({total} frames in {len(runs)} runs)"
    return text


def format_frames(frames: Sequence[int], *, limit: int = 20) -> str:
    """Compact text for sorted frames: ``[1005, 1006, 1007, 1010]`` -> ``"1005-1007, 1010"``.

    At most ``limit`` runs are listed, then a count of the rest.
    """
    return _format_runs(_runs(sorted(frames)), limit)


def _missing_runs(have: Sequence[int]) -> list[tuple[int, int]]:
    """Gaps between consecutive sorted frames, as inclusive runs (no big lists)."""
    return [(a + 1, b - 1) for a, b in zip(have, have[1:]) if b - a > 1]


class _Cache:
    """Per-sequence mutable state behind the frozen dataclass (not pickled)."""

    def __init__(self):
        self.resolution: tuple[int, int] | None = None
        self.cursor: MovieCursor | None = None
        self.fileseq: fileseq.FileSequence | None = None
        self.placeholder: bool | None = None
        self.fps: float | None = None
        self.fps_known = False
        self.windows: tuple | None = None
        self.header: dict | None = None

    def __getstate__(self):
        return {"resolution": self.resolution, "fps": self.fps, "fps_known": self.fps_known,
                "windows": self.windows}

    def __setstate__(self, state):
        self.__init__()
        self.resolution = state.get("resolution")
        self.windows = state.get("windows")
        self.fps = state.get("fps")
        self.fps_known = bool(state.get("fps_known", False))


@dataclass(frozen=True, eq=False)
class FrameSequence:
    """An input plate: image files on disk, one image, or a movie.

    Build one with :func:`open_sequence`, which discovers the frames.

    Parameters
    ----------
    pattern : str
        As the user gave it: ``shot.####.exr``, ``shot.%04d.exr``, a single
        image file, or a movie file.
    frames : tuple of int
        Frame numbers, strictly ascending (movies: from 1).
    is_movie : bool
        Frames come from a movie through OpenCV.
    colorspace : str or None
        The frames' OCIO colour space; None: each file's own tag, else sRGB
        for 8/16-bit files and movies, scene-linear Rec.709 for float files.
    working : str or None
        The working space :meth:`read` returns (None: ``lin_rec709_scene``).

    Notes
    -----
    Reads are not thread-safe for movies (one decoder cursor per sequence).
    """

    pattern: str
    frames: tuple[int, ...]
    is_movie: bool = False
    colorspace: str | None = None
    working: str | None = None
    _cache: _Cache = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not isinstance(self.pattern, str) or not self.pattern:
            raise TypeError(f"pattern must be a non-empty str, got {self.pattern!r}")
        try:
            frames = tuple(_check_frame_number(f, "frames") for f in self.frames)
        except TypeError:
            raise TypeError(f"frames must be a sequence of ints, got {self.frames!r}") from None
        if not frames:
            raise ValueError("frames must not be empty")
        if any(b <= a for a, b in zip(frames, frames[1:])):
            raise ValueError("frames must be strictly ascending")
        if self.is_movie and frames[0] < 1:
            raise ValueError("movie frames are numbered from 1")
        if not self.is_movie and not has_frame_placeholder(self.pattern) and len(frames) != 1:
            raise ValueError(f"pattern {self.pattern!r} names a single file but "
                             f"{len(frames)} frames were given")
        object.__setattr__(self, "frames", frames)
        object.__setattr__(self, "is_movie", bool(self.is_movie))
        object.__setattr__(self, "_cache", _Cache())

    def __len__(self) -> int:
        return len(self.frames)

    def _check_member(self, frame: int) -> int:
        frame = _check_frame_number(frame, "frame")
        lo, hi = 0, len(self.frames)
        while lo < hi:  # frames are sorted: bisect instead of building a set
            mid = (lo + hi) // 2
            if self.frames[mid] < frame:
                lo = mid + 1
            else:
                hi = mid
        if lo == len(self.frames) or self.frames[lo] != frame:
            raise SequenceError(f"frame is not in the sequence (frames "
                                f"{format_frames(self.frames, limit=5)})",
                                path=self.pattern, frame=frame)
        return frame

    def path(self, frame: int) -> str:
        """File holding ``frame`` (for a movie or single image: that file)."""
        frame = self._check_member(frame)
        cache = self._cache
        if cache.placeholder is None:
            # the pattern's parser first: a reading thread may look at once
            placeholder = not self.is_movie and has_frame_placeholder(self.pattern)
            cache.fileseq = _fileseq(self.pattern) if placeholder else None
            cache.placeholder = placeholder
        if not cache.placeholder:
            return self.pattern
        return cache.fileseq.frame(frame)

    @property
    def resolution(self) -> tuple[int, int]:
        """``(width, height)`` in pixels of the first frame (header only)."""
        if self._cache.resolution is None:
            if self.is_movie:
                _, w, h = probe_movie(self.pattern)
            else:
                w, h = self.header["width"], self.header["height"]
            self._cache.resolution = (w, h)
        return self._cache.resolution

    @property
    def windows(self) -> tuple[tuple[int, int, int, int], tuple[int, int, int, int]]:
        """``(data_window, display_window)`` of the first frame, each ``(x, y, w, h)``.

        They differ in an EXR with overscan (data larger than display) or a
        bounding box; a movie's are both its frame.
        """
        if self._cache.windows is None:
            if self.is_movie:
                w, h = self.resolution
                self._cache.windows = ((0, 0, w, h), (0, 0, w, h))
            else:
                self._cache.windows = (tuple(self.header["data_window"]),
                                       tuple(self.header["display_window"]))
        return self._cache.windows

    @property
    def header(self) -> dict | None:
        """The first frame's header (:func:`walkswap.io.images.read_header`); None for a movie."""
        if self.is_movie:
            return None
        if self._cache.header is None:
            first = self.frames[0]
            self._cache.header = read_header(self.path(first), frame=first)
        return self._cache.header

    @property
    def full_window(self) -> tuple[int, int, int, int]:
        """The union of the first frame's data and display windows: the overscan kept."""
        return full_window(*self.windows)

    def read_full(self, frame: int) -> np.ndarray:
        """One frame as :meth:`read`, over :attr:`full_window` instead of the display window.

        Every frame is read into the first frame's window (zeros where a
        frame has no data), so that the frames have one size.
        """
        box = self.full_window
        if box == self.windows[1]:
            return self.read(frame)
        frame = self._check_member(frame)
        path = self.path(frame)
        return self._check_finite(read_rgb(path, frame=frame, colorspace=self.colorspace,
                                           working=self.working, window=box), path, frame)

    @property
    def fps(self) -> float | None:
        """The movie's own frame rate (:func:`walkswap.io.movie.movie_fps`); None for
        image files, which carry none, and for a movie whose container has none."""
        if not self.is_movie:
            return None
        if not self._cache.fps_known:
            self._cache.fps = probe_movie_info(self.pattern)[3]
            self._cache.fps_known = True
        return self._cache.fps

    def _check_size(self, image: np.ndarray, path: str, frame: int) -> np.ndarray:
        w, h = self.resolution
        if image.shape[:2] != (h, w):
            raise SequenceError(f"resolution {image.shape[1]}x{image.shape[0]} differs from "
                                f"{w}x{h} of the first frame ({self.frames[0]})",
                                path=path, frame=frame)
        return image

    def read(self, frame: int) -> np.ndarray:
        """Read one frame as (H, W, 3) float32 scene-linear RGB.

        Raises
        ------
        SequenceError
            The frame is not in the sequence; its file is missing, empty,
            corrupt or not an image; it has a channel layout other than
            grey/RGB(A); or its resolution differs from the first frame's.
            The message names the file and the frame.
        """
        frame = self._check_member(frame)
        if self.is_movie:
            if self._cache.cursor is None:
                self._cache.cursor = MovieCursor(self.pattern)
            return self._movie_colour(self._check_size(self._cache.cursor.read(frame),
                                                       self.pattern, frame))
        path = self.path(frame)
        image = read_rgb(path, frame=frame, colorspace=self.colorspace, working=self.working)
        return self._check_finite(self._check_size(image, path, frame), path, frame)

    def _movie_colour(self, image: np.ndarray) -> np.ndarray:
        """A movie frame (decoded as sRGB) in the sequence's colour settings."""
        from walkswap.io import colour_management as cm

        if self.colorspace is None or cm.is_srgb(self.colorspace):
            if cm.is_default(self.working):
                return image
            return cm.convert(image, cm.DEFAULT_WORKING, self.working)
        from walkswap.io.color import linear_to_srgb_codes

        # the decoder's 8-bit codes again (exact: the decoding was a lookup table)
        return cm.decode_codes(linear_to_srgb_codes(image, 8), 8, self.colorspace,
                               self.working or cm.DEFAULT_WORKING)

    def read_mask(self, frame: int, *, threshold: float = 0.5) -> np.ndarray:
        """Read one frame of a matte sequence as an (H, W) bool mask.

        The first channel's stored value above ``threshold`` (no colour
        decoding: see :func:`walkswap.io.images.read_mask`); a movie's frames
        are decoded as by :meth:`read`.  Errors as for :meth:`read`.
        """
        frame = self._check_member(frame)
        if self.is_movie:
            return self.read(frame)[..., 0] > threshold
        path = self.path(frame)
        return self._check_size(read_mask(path, frame=frame, threshold=threshold), path, frame)

    @staticmethod
    def _check_finite(image, path, frame):
        # NaN/Inf pixels (a broken render) would silently poison the plate
        # statistics and the matte: refuse the frame and say how many.
        if not np.isfinite(image).all():
            bad = int(np.count_nonzero(~np.isfinite(image).all(axis=-1)))
            raise SequenceError(f"{bad} pixel(s) are NaN or infinite; fix the render or "
                                f"leave the frame out with --frames", path=path, frame=frame)
        return image

    def iter_full(self) -> Iterator[tuple[int, np.ndarray]]:
        """Stream ``(frame, image)`` as :meth:`__iter__`, each image read over
        :attr:`full_window` (:meth:`read_full`; image files only)."""
        yield from self._read_ahead(self.read_full)

    def _read_ahead(self, read) -> Iterator[tuple[int, np.ndarray]]:
        # two frames ahead on two threads; errors in frame order
        from walkswap.io.prefetch import read_ahead, reader_threads

        images = read_ahead(read, self.frames, workers=min(2, reader_threads()), depth=2)
        try:
            yield from zip(self.frames, images)
        finally:
            images.close()

    def __iter__(self) -> Iterator[tuple[int, np.ndarray]]:
        """Stream ``(frame, image)`` in frame order; a movie is decoded sequentially.

        Image files are read up to two frames ahead, on two threads, while
        the caller works on the current one (the decoders release the GIL);
        errors still come in frame order (see :func:`walkswap.io.prefetch.read_ahead`).
        """
        if not self.is_movie:
            yield from self._read_ahead(self.read)
            return
        with MovieCursor(self.pattern) as cursor:
            for f in self.frames:
                yield f, self._movie_colour(self._check_size(cursor.read(f), self.pattern, f))


def _requested_frames(frames, spec: str) -> list[int] | None:
    if frames is None:
        return None
    if isinstance(frames, str):
        try:
            return parse_frame_range(frames)
        except InputError as exc:
            raise InputError(exc.message, path=spec) from None
    try:
        req = sorted({_check_frame_number(f, "frames") for f in frames})
    except TypeError:
        raise TypeError(f"frames must be a range string or a sequence of ints, got {frames!r}") \
            from None
    if not req:
        raise InputError("the requested frame list is empty", path=spec)
    return req


def _select(spec: str, have: list[int], requested: list[int] | None, allow_gaps: bool,
            what: str = "on disk") -> tuple[int, ...]:
    """Frames to use, from those present (sorted) and those requested."""
    first, last = have[0], have[-1]
    if requested is None:
        gaps = _missing_runs(have)
        if gaps and not allow_gaps:
            raise SequenceError(f"missing frames {_format_runs(gaps, 20)} (frames {what} span "
                                f"{first}-{last}; --allow-gaps skips them)", path=spec)
        return tuple(have)
    outside = [f for f in requested if f < first or f > last]
    if outside:
        raise SequenceError(f"requested frames {format_frames(outside)} are outside the frames "
                            f"{what} ({first}-{last})", path=spec)
    present = set(have)
    missing = [f for f in requested if f not in present]
    if missing and not allow_gaps:
        raise SequenceError(f"missing frames {format_frames(missing)} "
                            "(--allow-gaps skips them)", path=spec)
    return tuple(f for f in requested if f in present)


def _discover(spec: str, seq: fileseq.FileSequence) -> list[int]:
    bare = f"{seq.dirname()}{seq.basename()}{seq.padding()}{seq.extension()}"
    try:
        found = fileseq.findSequenceOnDisk(bare, strictPadding=True, pad_style=_PAD_STYLE)
    except fileseq.FileSeqException as exc:
        if "no sequence found" in str(exc).lower():
            raise InputError("no file matches the pattern", path=spec) from None
        raise InputError(f"cannot list the sequence: {exc}", path=spec) from None
    frameset = found.frameSet()
    frames = sorted(int(f) for f in frameset) if frameset is not None else []
    if not frames:
        raise InputError("no file matches the pattern", path=spec)
    return frames


def open_sequence(spec, *, frames: str | Sequence[int] | None = None,
                  allow_gaps: bool = False, colorspace: str | None = None,
                  working: str | None = None) -> FrameSequence:
    """Find the frames of a plate on disk.

    Parameters
    ----------
    spec : str or os.PathLike
        ``name.####.ext`` / ``name.@@@@.ext`` (one digit per character),
        ``name.%04d.ext``, optionally with a fileseq range in it
        (``name.1001-1120####.exr``); a movie file (.mp4 .avi .mov .mkv,
        frames numbered from 1); or a single image file.
    frames : str or sequence of int, optional
        Frames to use (``"1001-1120"``, ``"1-10x2"``, a list); default all
        frames found.
    allow_gaps : bool
        Skip missing frames instead of failing.
    colorspace, working : str, optional
        The frames' OCIO colour space (default: each file's tag, else sRGB
        for 8/16-bit and scene-linear Rec.709 for float) and the working
        space :meth:`FrameSequence.read` returns; see
        :mod:`walkswap.io.colour_management`.

    Returns
    -------
    FrameSequence

    Raises
    ------
    InputError
        No file matches; the movie cannot be opened; bad range text; an
        unknown colour space, or a working space that is not scene-linear.
    SequenceError
        Missing frames (``missing frames 1005-1007, 1010``) unless
        ``allow_gaps``; requested frames outside the frames on disk.
    """
    spec = os.fspath(spec)
    if not isinstance(spec, str) or not spec:
        raise TypeError(f"spec must be a non-empty path or pattern, got {spec!r}")
    requested = _requested_frames(frames, spec)
    from walkswap.io import colour_management as cm

    colour = {}
    if colorspace is not None:
        colour["colorspace"] = cm.resolve_colorspace(colorspace, what="input colour space")
    if working is not None and not cm.is_default(working):
        colour["working"] = cm.check_working(working)

    if is_movie_path(spec) and not has_frame_placeholder(spec):
        n, w, h, fps = probe_movie_info(spec)
        chosen = _select(spec, list(range(1, n + 1)), requested, allow_gaps, "in the movie")
        seq = FrameSequence(pattern=spec, frames=chosen, is_movie=True, **colour)
        seq._cache.resolution = (w, h)
        seq._cache.fps, seq._cache.fps_known = fps, True
        return seq

    if has_frame_placeholder(spec):
        fs = _fileseq(spec)
        embedded = fs.frameSet()
        if embedded is not None:
            if requested is not None:
                raise InputError("give the frame range either in the pattern or as frames, "
                                 "not both", path=spec)
            requested = parse_frame_range(str(embedded))
        have = _discover(spec, fs)
        return FrameSequence(pattern=spec, frames=_select(spec, have, requested, allow_gaps),
                             **colour)

    if not os.path.isfile(spec):
        raise InputError("no such file (and no frame placeholder such as #### or %04d "
                         "in the name)", path=spec)
    number = _fileseq(spec).frameSet()
    frame = int(number[0]) if number is not None and len(number) == 1 else 1
    chosen = _select(spec, [frame], requested, allow_gaps, "in the file name")
    return FrameSequence(pattern=spec, frames=chosen, **colour)
