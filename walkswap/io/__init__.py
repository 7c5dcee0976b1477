"""Frame-sequence and image I/O: patterns, ranges, OpenImageIO read/write, movies.

The public names are re-exported here; :mod:`walkswap.io.atomic` stays its
own module (``from walkswap.io.atomic import atomic_path``).
"""

from walkswap.io import atomic
from walkswap.io.atomic import atomic_path, atomic_write_bytes, atomic_write_text
from walkswap.io.color import LINEAR_COLORSPACE, SRGB_COLORSPACE, linear_to_srgb, srgb_to_linear
from walkswap.io.images import EXR_COMPRESSIONS, read_header, read_image, read_rgb, write_image
from walkswap.io.layers import read_layers, write_layers
from walkswap.io.movie import MOVIE_EXTENSIONS
from walkswap.io.sequence import (
    FrameSequence,
    format_frames,
    frame_path,
    has_frame_placeholder,
    open_sequence,
    parse_frame_range,
)

__all__ = [
    "atomic",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "srgb_to_linear",
    "linear_to_srgb",
    "LINEAR_COLORSPACE",
    "SRGB_COLORSPACE",
    "read_image",
    "read_rgb",
    "read_header",
    "write_image",
    "EXR_COMPRESSIONS",
    "write_layers",
    "read_layers",
    "MOVIE_EXTENSIONS",
    "FrameSequence",
    "open_sequence",
    "frame_path",
    "parse_frame_range",
    "format_frames",
    "has_frame_placeholder",
]
