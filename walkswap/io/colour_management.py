"""Colour management through OpenColorIO: the config, colour-space names, processors.

The config is ``$OCIO`` where it is set, else OCIO's built-in studio config
(``ocio://studio-config-latest``); it is loaded once per process.  Pixels in
memory are in the *working space*, a scene-linear colour space
(``lin_rec709_scene`` by default; ``ACEScg`` for an ACES show).  Files are
decoded from their *input* colour space into the working space when read
(:func:`walkswap.io.images.read_rgb`) and encoded into an *output* colour
space (EXR) or through a display and view (PNG, the preview movie) when
written.  Names are OCIO colour-space names or any of their aliases (the
studio config knows the interop ids ``lin_ap1_scene``, ``srgb_rec709_scene``
... as aliases); files are tagged with the colour space's interop id where
it has one (``oiio:ColorSpace``, the EXR ``colorInteropID``) and with the
EXR ``chromaticities`` of its primaries.

The exact sRGB curves and lookup tables of :mod:`walkswap.io.color` stay the
path for the default case (sRGB or scene-linear Rec.709 files, working space
``lin_rec709_scene``), so results without colour settings do not change; an
integer file whose transform is channel by channel (a log or gamma curve with
the working space's primaries) is decoded through a lookup table built with
OCIO's processor, other transforms run OCIO's CPU processor on every pixel.
See docs/compositing.md, "Colour management".
"""

from __future__ import annotations

import difflib
import functools
import os
from dataclasses import dataclass

import numpy as np

from walkswap.errors import InputError

__all__ = [
    "DEFAULT_CONFIG",
    "DEFAULT_WORKING",
    "ColourSettings",
    "get_config",
    "config_label",
    "resolve_colorspace",
    "check_working",
    "check_display_view",
    "is_default",
    "same_colorspace",
    "tag_of",
    "chromaticities_of",
    "convert",
    "decode_codes",
    "encode_codes",
]

#: OCIO's built-in studio config, used where ``$OCIO`` is not set.
DEFAULT_CONFIG = "ocio://studio-config-latest"
#: The default working space (scene-linear Rec.709, sRGB primaries).
DEFAULT_WORKING = "lin_rec709_scene"
_SRGB = "srgb_rec709_scene"

# Primaries and white (x, y) of the colour spaces an interop id names,
# in the order of the OpenEXR ``chromaticities`` attribute.
_PRIMARIES = {
    "rec709": (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290),
    "ap1": (0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767),
    "ap0": (0.7347, 0.2653, 0.0, 1.0, 0.0001, -0.077, 0.32168, 0.33767),
    "p3d65": (0.680, 0.320, 0.265, 0.690, 0.150, 0.060, 0.3127, 0.3290),
    "rec2020": (0.708, 0.292, 0.170, 0.797, 0.131, 0.046, 0.3127, 0.3290),
    "adobergb": (0.64, 0.33, 0.21, 0.71, 0.15, 0.06, 0.3127, 0.3290),
}


@dataclass(frozen=True)
class ColourSettings:
    """A job's colour settings (OCIO names as given; validated by the job file).

    Attributes
    ----------
    input : str or None
        The plate's colour space; None: each file's own tag, else sRGB for
        8/16-bit files and scene-linear Rec.709 for float ones.
    working : str
        The scene-linear working space.
    output : str or None
        The EXRs' colour space; None: the working space.
    display, view : str or None
        The display and view the PNG composite and the preview are encoded
        for; None (both): the plain sRGB encoding of scene-linear Rec.709
        (no tone mapping), as walkswap has always written.
    """

    input: str | None = None
    working: str = DEFAULT_WORKING
    output: str | None = None
    display: str | None = None
    view: str | None = None

    @property
    def exr_colorspace(self) -> str:
        return self.output or self.working

    @property
    def is_default(self) -> bool:
        """No colour setting that changes a pixel or a tag from walkswap's defaults."""
        return (self.input is None and is_default(self.working)
                and (self.output is None or is_default(self.output))
                and self.display is None and self.view is None)


# -- the config -------------------------------------------------------------------------

def _config_source() -> str:
    return os.environ.get("OCIO") or DEFAULT_CONFIG


def config_label() -> str:
    """How messages name the config: ``$OCIO (FILE)`` or the built-in studio config."""
    source = _config_source()
    if source == DEFAULT_CONFIG:
        return f"the OCIO config {DEFAULT_CONFIG}"
    return f"the OCIO config $OCIO={source}"


@functools.lru_cache(maxsize=4)
def _load_config(source: str):
    import PyOpenColorIO as ocio  # noqa: PLC0415 - only colour-managed work needs it

    try:
        return ocio.Config.CreateFromFile(source)
    except ocio.Exception as exc:
        raise InputError(f"cannot load the OCIO config: {' '.join(str(exc).split())}",
                         path=source) from None


def get_config():
    """The OCIO config: ``$OCIO`` where set, else :data:`DEFAULT_CONFIG` (loaded once)."""
    return _load_config(_config_source())


def _names(config) -> list[str]:
    return list(config.getColorSpaceNames())


def resolve_colorspace(name: str, *, what: str = "colour space", path=None) -> str:
    """The config's name of colour space ``name`` (a name or an alias).

    Raises
    ------
    InputError
        One line naming ``what`` (a job key or CLI option), the name and the
        config, with the closest names.
    """
    if not isinstance(name, str) or not name.strip():
        raise InputError(f"{what}: expected a colour space name, got {name!r}", path=path)
    cs = get_config().getColorSpace(name)
    if cs is None:
        close = difflib.get_close_matches(name, _names(get_config()), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise InputError(f"{what}: unknown colour space {name!r} in {config_label()}{hint}",
                         path=path)
    return cs.getName()


def check_working(name: str, *, what: str = "working colour space", path=None) -> str:
    """Resolve a working space and check that it is scene-linear."""
    import PyOpenColorIO as ocio  # noqa: PLC0415

    resolved = resolve_colorspace(name, what=what, path=path)
    config = get_config()
    cs = config.getColorSpace(resolved)
    if cs.isData() or not config.isColorSpaceLinear(resolved, ocio.REFERENCE_SPACE_SCENE):
        raise InputError(f"{what}: {name!r} is not a scene-linear colour space (the working "
                         "space must be, e.g. lin_rec709_scene or ACEScg)", path=path)
    return resolved


def check_display_view(display: str | None, view: str | None, *, what: str = "output",
                       path=None) -> tuple[str, str]:
    """Resolve a display and a view (either may be None: the config's defaults)."""
    config = get_config()
    displays = list(config.getDisplays())
    display = display or config.getDefaultDisplay()
    if display not in displays:
        close = [d for d in displays if display.lower() in d.lower()][:2] \
            or difflib.get_close_matches(display, displays, n=2, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise InputError(f"{what}.display: unknown display {display!r} in {config_label()}"
                         f"{hint}", path=path)
    views = list(config.getViews(display))
    view = view or config.getDefaultView(display)
    if view not in views:
        raise InputError(f"{what}.view: {view!r} is not a view of display {display!r} in "
                         f"{config_label()} (views: {', '.join(views)})", path=path)
    return display, view


# -- names, tags --------------------------------------------------------------------------

def _resolved(name: str | None) -> str | None:
    if name is None:
        return None
    cs = get_config().getColorSpace(name)
    return cs.getName() if cs is not None else None


def _canonical(name: str) -> str:
    """The config's name for ``name``, or ``name`` itself where the config lacks it."""
    return _canonical_in(_config_source(), name)


# The caches below are keyed by the config's source too: a process that
# changes $OCIO gets the new config's answers.
@functools.lru_cache(maxsize=256)
def _canonical_in(_source: str, name: str) -> str:
    return _resolved(name) or name


def same_colorspace(a: str | None, b: str | None) -> bool:
    """Whether two names denote the same colour space of the config."""
    if a is None or b is None:
        return a is b
    return a == b or _canonical(a) == _canonical(b)


def is_default(name: str | None) -> bool:
    """Whether ``name`` is the default working space (scene-linear Rec.709)."""
    return name is None or name == DEFAULT_WORKING or same_colorspace(name, DEFAULT_WORKING)


def is_srgb(name: str | None) -> bool:
    """Whether ``name`` is the sRGB-encoded Rec.709 colour space."""
    return name is not None and (name == _SRGB or same_colorspace(name, _SRGB))


def tag_of(name: str) -> str:
    """What files are tagged with: the colour space's interop id, else its OCIO name."""
    if name in (DEFAULT_WORKING, _SRGB):
        return name
    return _tag_in(_config_source(), name)


@functools.lru_cache(maxsize=256)
def _tag_in(_source: str, name: str) -> str:
    cs = get_config().getColorSpace(name)
    if cs is None:
        return name
    interop = cs.getInteropID() if hasattr(cs, "getInteropID") else ""
    if interop:
        return interop
    for alias in cs.getAliases():     # configs before OCIO 2.5 list interop ids as aliases
        if _primaries_token(alias) is not None:
            return alias
    return cs.getName()


def _primaries_token(interop: str) -> str | None:
    """``lin_ap1_scene`` -> ``ap1``; None where the id names no known primaries."""
    parts = interop.removeprefix("ocio:").split("_")
    if len(parts) == 3 and parts[2] in ("scene", "display") and parts[1] in _PRIMARIES:
        return parts[1]
    return None


def chromaticities_of(name: str | None) -> tuple[float, ...] | None:
    """The OpenEXR ``chromaticities`` of a colour space's primaries, or None where unknown.

    Known for the colour spaces whose interop id names Rec.709, ACES AP0/AP1,
    P3-D65, Rec.2020 or AdobeRGB primaries (``lin_ap1_scene`` ->
    AP1 with the ACES white).
    """
    if name is None:
        return None
    token = _primaries_token(tag_of(name) if name not in _PRIMARIES else name)
    return _PRIMARIES[token] if token is not None else None


# -- processors --------------------------------------------------------------------------

def _cpu(src: str, dst: str):
    """OCIO's CPU processor from ``src`` to ``dst`` (a colour space, or ``display|view``),
    or None where it changes nothing."""
    return _cpu_in(_config_source(), src, dst)


@functools.lru_cache(maxsize=64)
def _cpu_in(_source: str, src: str, dst: str):
    import PyOpenColorIO as ocio  # noqa: PLC0415

    config = get_config()
    if "|" in dst:
        display, view = dst.split("|", 1)
        transform = ocio.DisplayViewTransform(src=src, display=display, view=view)
        processor = config.getProcessor(transform)
    else:
        if same_colorspace(src, dst):
            return None
        processor = config.getProcessor(src, dst)
    if processor.isNoOp():
        return None
    return processor.getDefaultCPUProcessor()


def convert(rgb: np.ndarray, src: str, dst: str) -> np.ndarray:
    """Pixels ``(..., 3)`` converted from colour space ``src`` to ``dst`` (float32).

    ``dst`` may be ``"DISPLAY|VIEW"`` for a display/view transform.  The input
    is not modified; where the transform changes nothing it is returned as
    float32 (a copy only where needed).
    """
    cpu = _cpu(_canonical(src), dst if "|" in dst else _canonical(dst))
    arr = np.asarray(rgb, dtype=np.float32)
    if cpu is None:
        return arr
    out = np.ascontiguousarray(arr.reshape(-1, 3)).copy()
    cpu.applyRGB(out)
    return out.reshape(arr.shape)


def _decode_lut(src: str, dst: str, bits: int) -> np.ndarray | None:
    """Per-channel lookup table ``(2**bits, 3)`` for integer codes in ``src``, or None
    where the transform mixes channels (a change of primaries)."""
    return _decode_lut_in(_config_source(), src, dst, bits)


@functools.lru_cache(maxsize=16)
def _decode_lut_in(_source: str, src: str, dst: str, bits: int) -> np.ndarray | None:
    top = (1 << bits) - 1
    ramp = np.arange(top + 1, dtype=np.float32) / np.float32(top)
    lut = convert(np.repeat(ramp[:, None], 3, axis=1), src, dst)
    # channel by channel: each channel's output must not depend on the others
    rng = np.random.default_rng(0)
    codes = rng.integers(0, top + 1, size=(4096, 3))
    probe = convert(ramp[codes], src, dst)
    expected = lut[codes, [0, 1, 2]]
    if not np.allclose(probe, expected, rtol=1e-6, atol=1e-7):
        return None
    lut = np.ascontiguousarray(lut)
    lut.setflags(write=False)
    return lut


def decode_codes(data: np.ndarray, bits: int | None, src: str, dst: str) -> np.ndarray:
    """Colour pixels ``(H, W, 3)`` read from a file in ``src`` converted to ``dst``.

    Parameters
    ----------
    data : ndarray
        uint8/uint16 codes (``bits`` 8 or 16), or float values (``bits`` None;
        other integer types as values normalised to 0..1).
    bits : {8, 16} or None
    src, dst : str
        OCIO colour spaces.

    Returns
    -------
    (H, W, 3) float32 ndarray
        Through a per-channel lookup table built with OCIO's processor where
        the transform allows it (integer codes, no change of primaries), else
        OCIO's processor on every pixel.
    """
    if bits in (8, 16):
        lut = _decode_lut(_canonical(src), _canonical(dst), bits)
        if lut is not None:
            return np.stack([lut[data[..., c], c] for c in range(3)], axis=-1)
        data = data.astype(np.float32) * np.float32(1.0 / ((1 << bits) - 1))
    return np.ascontiguousarray(convert(data, src, dst), dtype=np.float32)


def encode_codes(rgb: np.ndarray, src: str, *, colorspace: str | None = None,
                 display: str | None = None, view: str | None = None,
                 bits: int = 8) -> np.ndarray:
    """Working-space pixels ``(..., 3)`` as ``bits``-bit codes of an encoded image.

    Through ``display``/``view`` where given (either may be None: the
    config's defaults when the other is given), else into ``colorspace``
    (default sRGB-encoded Rec.709).  Clipped to 0..1, NaN to 0, rounded.
    """
    if display is not None or view is not None:
        display, view = check_display_view(display, view)
        dst = f"{display}|{view}"
    else:
        dst = colorspace or _SRGB
    vals = convert(rgb, src, dst)
    top = (1 << bits) - 1
    vals = np.clip(np.nan_to_num(vals, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)
    return np.rint(vals * np.float32(top)).astype(np.uint8 if bits == 8 else np.uint16)


def display_tag(display: str | None, view: str | None, colorspace: str | None = None) -> str:
    """The tag of an image encoded by :func:`encode_codes` with these settings."""
    if display is None and view is None:
        return tag_of(colorspace or _SRGB)
    display, view = check_display_view(display, view)
    config = get_config()
    name = config.getDisplayViewColorSpaceName(display, view)
    if not name or name.startswith("<"):
        name = display                  # the display's own colour space (studio config)
    return tag_of(name) if config.getColorSpace(name) is not None else name
