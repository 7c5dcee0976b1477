"""The job file: one YAML file that describes a whole ``walkswap run``.

:func:`load_job` reads and validates it into frozen dataclasses.  Every
mistake raises :class:`~walkswap.errors.InputError` naming the job file and
the key path, e.g. ``job.yaml: matcher.options.refine_sweep: unknown key;
did you mean 'refine_sweeps'?``.  Relative paths in the file resolve
against the job file's folder.  See docs/jobfile.md.
"""

from __future__ import annotations

import difflib
import math
import os
from dataclasses import dataclass, field

from walkswap.errors import InputError, WalkswapError
from walkswap.validate import check_focal_px, check_height_m, check_output_folder, parse_threshold

__all__ = ["PASSES", "FORMATS", "DEPTH_FORMATS", "OVER_CHOICES", "OCCLUSION_MODES", "Job",
           "InputSection", "CameraSection", "BackgroundSection", "MatteSection",
           "MatcherSection", "AvatarSection", "OcclusionSection", "ShadowSection",
           "OutputSection", "ColorSection", "RunSection", "load_job", "parse_job"]

#: Passes that can go into the multichannel EXR.
PASSES = ("composite", "cleanplate", "cleanup", "matte", "avatar", "occlusion", "shadow")
#: Output formats: the passes EXR and the composite PNG.
FORMATS = ("exr", "png")
#: Storage of the passes' depth channel (``output.depth``).
DEPTH_FORMATS = ("float", "half")
#: What the composite lays the avatar over (``output.over``): the shot's
#: own frame with the walker cleaned up from the clean plate, or the clean
#: plate everywhere.
OVER_CHOICES = ("plate", "cleanplate")
OCCLUSION_MODES = ("none", "given", "estimated")

_SECTIONS = ("input", "camera", "background", "matte", "matcher", "avatar", "occlusion",
             "shadow", "output", "color", "run")


@dataclass(frozen=True)
class InputSection:
    """The shot: ``spec`` is a frame pattern or movie file (absolute or job-relative)."""

    spec: str
    is_movie: bool = False
    frames: object = None          # fileseq range text, a list of ints, or None (all)
    allow_gaps: bool = False
    #: The plate's OCIO colour space (config name); None: each file's tag,
    #: else sRGB for 8/16-bit files and movies, scene-linear Rec.709 for float.
    colorspace: str | None = None


@dataclass(frozen=True)
class CameraSection:
    """A camera file, or estimation from the shot (``file`` None)."""

    file: str | None = None
    focal_px: float | None = None
    height_m: float | None = None
    fps: float | None = None

    @property
    def estimate(self) -> bool:
        return self.file is None


@dataclass(frozen=True)
class BackgroundSection:
    """Background-model plugin and its validated options (defaults merged)."""

    model: str = "histogram-mode"
    options: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MatteSection:
    """Matte options (walkswap.matte.MatteOptions; docs/matte.md).

    ``threshold``: a number in (0, 1), ``"auto"``, or None: the difference
    matte's ``T_d`` (default 0.08), the adaptive matte's seed floor (0.03).
    ``refine``: after tracking, refine each frame's matte with the fitted
    body as a prior (:func:`walkswap.matte_refine.refine_matte`); the passes'
    ``matte.A`` is then the refined matte.
    """

    threshold: float | str | None = None
    method: str = "adaptive"
    noise_k: float = 5.0
    grow_k: float = 4.0
    gain: bool = True
    shadows: bool = True
    reflections: bool = True
    temporal: bool = True
    refine: bool = True

    def options(self):
        """The section as :class:`walkswap.matte.MatteOptions`."""
        from walkswap.matte import MatteOptions

        return MatteOptions(threshold=self.threshold, method=self.method,
                            noise_k=self.noise_k, grow_k=self.grow_k, gain=self.gain,
                            shadows=self.shadows, reflections=self.reflections,
                            temporal=self.temporal)


@dataclass(frozen=True)
class MatcherSection:
    """Matcher plugin and its validated options (defaults merged)."""

    name: str = "stepwise"
    options: dict = field(default_factory=dict)
    #: Which walker to track where several walk through one after another
    #: (1 = the first to appear); None: the first, with a note.
    walker: int | None = None


@dataclass(frozen=True)
class AvatarSection:
    """The avatar's rig file."""

    rig: str


@dataclass(frozen=True)
class OcclusionSection:
    """``none``, ``given`` (``mask`` image or ``polygons`` in plate pixels) or ``estimated``."""

    mode: str = "estimated"
    mask: str | None = None
    polygons: tuple = ()


@dataclass(frozen=True)
class ShadowSection:
    """The contact shadow under the avatar (walkswap.shadow.ShadowOptions, metres)."""

    enabled: bool = True
    strength: float = 0.6
    radius_m: float = 0.05
    spread: float = 1.0
    falloff_m: float = 0.25

    def options(self):
        """The shape as :class:`walkswap.shadow.ShadowOptions`."""
        from walkswap.shadow import ShadowOptions

        return ShadowOptions(strength=self.strength, radius_m=self.radius_m,
                             spread=self.spread, falloff_m=self.falloff_m)


@dataclass(frozen=True)
class OutputSection:
    """Output folder and what goes into it.

    ``preview``: write ``preview.mp4`` (H.264 through ffmpeg) of the composite.
    ``render``: also write the avatar alone, ``render/avatar.####.exr`` (the
    render stage); without it the composite renders the avatar frame by
    frame itself (the passes carry it) and no render files are written.
    ``depth``: storage of the passes' ``depth.Z``, ``"float"`` or ``"half"``
    (half rounds depth to within about 2 mm at 4-8 m; it saves 6 % of an
    uncompressed file, no writing time).  ``compression``: the passes' EXR
    compression, ``piz`` by default (lossless, the fastest to write of the
    compressions; docs/compositing.md has the measured trade-off).
    ``over``: what the avatar is laid over: ``"plate"``, the shot's own
    frame with only the walker's region (its shadow and reflection
    included) taken from the clean plate (:mod:`walkswap.cleanup`), or
    ``"cleanplate"``, the still clean plate in every frame.
    """

    dir: str
    passes: tuple = PASSES
    formats: tuple = FORMATS
    compression: str = "piz"
    depth: str = "float"
    qc: bool = False
    preview: bool = True
    render: bool = False
    over: str = "plate"
    #: The EXRs' OCIO colour space; None: the working space.
    colorspace: str | None = None
    #: The display and view the PNG composite and the preview are encoded
    #: for; None (both): the plain sRGB encoding (no tone mapping).
    display: str | None = None
    view: str | None = None


@dataclass(frozen=True)
class ColorSection:
    """Colour management (docs/compositing.md): the scene-linear working space."""

    working: str = "lin_rec709_scene"


@dataclass(frozen=True)
class RunSection:
    """How ``walkswap run`` runs the job here: nothing of it goes into the stages' keys.

    ``jobs``: worker processes for the frame chunks (``--jobs``); None: one
    per core this process may use.  ``decode_cache``: ``"auto"`` (a whole
    run keeps the decoded frames of an integer-coded shot for its later
    stages where they fit :data:`walkswap.io.decode_cache.LIMIT_BYTES`),
    True (whatever their size) or False (every stage decodes the frames).
    """

    jobs: int | None = None
    decode_cache: bool | str = "auto"


@dataclass(frozen=True)
class Job:
    """A validated job file.

    Attributes
    ----------
    path : str
        The job file as given.
    root : str
        Its folder (absolute): relative paths in the file resolve here.
    """

    path: str
    root: str
    input: InputSection
    camera: CameraSection
    background: BackgroundSection
    matte: MatteSection
    matcher: MatcherSection
    avatar: AvatarSection
    occlusion: OcclusionSection
    output: OutputSection
    shadow: ShadowSection = ShadowSection()
    color: ColorSection = ColorSection()
    run: RunSection = RunSection()

    @property
    def colour(self):
        """The job's colour settings as :class:`walkswap.io.colour_management.ColourSettings`."""
        from walkswap.io.colour_management import ColourSettings

        return ColourSettings(input=self.input.colorspace, working=self.color.working,
                              output=self.output.colorspace, display=self.output.display,
                              view=self.output.view)


# -- checking helpers ---------------------------------------------------------------

class _Checker:
    """Raises InputError naming the job file and the key path."""

    def __init__(self, label: str, root: str):
        self.label = label
        self.root = root

    def fail(self, key: str, message: str):
        raise InputError(f"{key}: {message}" if key else message, path=self.label)

    def mapping(self, value, key, allowed=None) -> dict:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(key, f"expected a mapping, got {_describe(value)}")
        for k in value:
            if not isinstance(k, str):
                self.fail(key, f"keys must be strings, got {k!r}")
        if allowed is not None:
            self.keys(value, allowed, key)
        return value

    def keys(self, mapping, allowed, key) -> None:
        for k in mapping:
            if k not in allowed:
                close = difflib.get_close_matches(k, list(allowed), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else \
                    f" (expected some of: {', '.join(allowed)})"
                self.fail(_join(key, k), f"unknown key{hint}")

    def string(self, value, key, *, choices=None) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f"expected a non-empty string, got {_describe(value)}")
        if choices is not None and value not in choices:
            close = difflib.get_close_matches(value, list(choices), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            self.fail(key, f"expected one of {', '.join(choices)}, got {value!r}{hint}")
        return value

    def boolean(self, value, key) -> bool:
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {_describe(value)}")
        return value

    def number(self, value, key, *, positive=False, lo=None, hi=None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"expected a number, got {_describe(value)}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, f"expected a finite number, got {value}")
        if positive and not value > 0:
            self.fail(key, f"must be positive, got {value:g}")
        if lo is not None and not value > lo or hi is not None and not value < hi:
            self.fail(key, f"must be between {lo:g} and {hi:g} (exclusive), got {value:g}")
        return value

    def path(self, value, key, *, must_exist=True) -> str:
        value = self.string(value, key)
        resolved = os.path.normpath(os.path.join(self.root, os.path.expanduser(value)))
        if must_exist and not os.path.exists(resolved):
            self.fail(key, f"file not found: {value}")
        return resolved


def _join(key, sub) -> str:
    return f"{key}.{sub}" if key else str(sub)


def _describe(value) -> str:
    if value is None:
        return "nothing (null)"
    kind = {bool: "a boolean", int: "a number", float: "a number", str: "a string",
            list: "a list", dict: "a mapping"}.get(type(value), type(value).__name__)
    text = repr(value)
    return f"{kind} {text if len(text) <= 40 else text[:37] + '...'}"


# -- sections -----------------------------------------------------------------------

def _input(c: _Checker, raw) -> InputSection:
    if isinstance(raw, str):
        raw = {"pattern": raw}
    if raw is None:
        c.fail("input", "missing: give input.pattern (a frame pattern) or input.movie")
    raw = c.mapping(raw, "input", ("pattern", "movie", "frames", "allow_gaps", "colorspace"))
    given = [k for k in ("pattern", "movie") if k in raw]
    if len(given) != 1:
        c.fail("input", "give exactly one of 'pattern' (frame pattern) and 'movie'"
               + (", not both" if len(given) > 1 else ""))
    key = f"input.{given[0]}"
    spec = c.path(raw[given[0]], key, must_exist=False)
    frames = raw.get("frames")
    if frames is not None:
        if isinstance(frames, bool) or not isinstance(frames, (str, int, list)):
            c.fail("input.frames", "expected a range such as '1001-1120' or a list of frame "
                                   f"numbers, got {_describe(frames)}")
        if isinstance(frames, int):
            frames = [frames]
        if isinstance(frames, list) and not all(isinstance(f, int) and not isinstance(f, bool)
                                                for f in frames):
            c.fail("input.frames", "expected a list of integer frame numbers")
    allow_gaps = c.boolean(raw.get("allow_gaps", False), "input.allow_gaps")
    colorspace = None
    if raw.get("colorspace") is not None:
        colorspace = _colorspace(c, raw["colorspace"], "input.colorspace")
    from walkswap.io import open_sequence
    from walkswap.io.movie import is_movie_path

    is_movie = given[0] == "movie"
    if is_movie and not is_movie_path(spec):
        c.fail(key, f"not a movie file (.mp4, .avi, .mov, .mkv): {raw[given[0]]}")
    try:
        seq = open_sequence(spec, allow_gaps=True)
    except WalkswapError as exc:
        c.fail(key, exc.message + f" ({raw[given[0]]})")
    if frames is not None or not allow_gaps:
        try:
            open_sequence(spec, frames=frames, allow_gaps=allow_gaps)
        except WalkswapError as exc:
            from walkswap.io import format_frames

            have = format_frames(seq.frames, limit=5)
            note = "" if have in exc.message else f" (the shot has frames {have})"
            c.fail("input.frames" if frames is not None else key, exc.message + note)
    return InputSection(spec=spec, is_movie=is_movie,
                        frames=tuple(frames) if isinstance(frames, list) else frames,
                        allow_gaps=allow_gaps, colorspace=colorspace)


def _colorspace(c: _Checker, value, key: str, *, working: bool = False) -> str:
    """An OCIO colour-space name (or alias) as the config names it."""
    from walkswap.io import colour_management as cm

    c.string(value, key)
    try:
        return (cm.check_working if working else cm.resolve_colorspace)(value, what=key)
    except InputError as exc:
        c.fail("", exc.message)


def _color(c: _Checker, raw) -> ColorSection:
    raw = c.mapping(raw, "color", ("working",))
    if raw.get("working") is None:
        return ColorSection()
    return ColorSection(working=_colorspace(c, raw["working"], "color.working", working=True))


def _camera(c: _Checker, raw) -> CameraSection:
    if isinstance(raw, str):
        raw = {"file": raw}
    raw = c.mapping(raw, "camera", ("file", "estimate", "focal_px", "height_m", "fps"))
    file = None
    if "file" in raw:
        file = c.path(raw["file"], "camera.file")
    estimate = c.boolean(raw.get("estimate", file is None), "camera.estimate")
    if estimate and file is not None:
        c.fail("camera", "give either 'file' or 'estimate: true', not both")
    if not estimate and file is None:
        c.fail("camera", "'estimate: false' needs a camera 'file'")
    focal = height = fps = None
    if raw.get("focal_px") is not None:
        focal = check_focal_px(c.number(raw["focal_px"], "camera.focal_px"), camera_file=file,
                               key="camera.focal_px", path=c.label)
    if raw.get("height_m") is not None:
        height = check_height_m(c.number(raw["height_m"], "camera.height_m"),
                                key="camera.height_m", path=c.label)
    if raw.get("fps") is not None:
        fps = c.number(raw["fps"], "camera.fps", positive=True)
    if file is not None:
        from walkswap.camera_files import load_camera_file

        try:
            load_camera_file(file)
        except WalkswapError as exc:
            c.fail("camera.file", str(exc))
    return CameraSection(file=file, focal_px=focal, height_m=height, fps=fps)


def _plugin_section(c: _Checker, raw, section, kind, name_key, default, extra=()):
    raw = c.mapping(raw, section, (name_key, "options") + tuple(extra))
    name = c.string(raw.get(name_key, default), f"{section}.{name_key}")
    given = c.mapping(raw.get("options"), f"{section}.options")
    from walkswap.options import validate_options
    from walkswap.plugins import load_plugin

    try:
        cls = load_plugin(kind, name)
    except WalkswapError as exc:
        c.fail(f"{section}.{name_key}", exc.message)
    declared = getattr(cls, "options", None) or {}
    c.keys(given, list(declared), f"{section}.options")
    try:
        options = validate_options(declared, {}, plugin=name)
    except WalkswapError as exc:
        c.fail(f"{section}.options", exc.message)
    for key, value in given.items():
        try:
            options.update({key: validate_options(declared, {key: value}, plugin=name)[key]})
        except WalkswapError as exc:
            c.fail(f"{section}.options.{key}", exc.message)
    return name, options


def _matte(c: _Checker, raw) -> MatteSection:
    raw = c.mapping(raw, "matte", ("threshold", "method", "noise_k", "grow_k", "gain",
                                   "shadows", "reflections", "temporal", "refine"))
    t = parse_threshold(raw.get("threshold"), key="matte.threshold", path=c.label)
    d = MatteSection()
    kw = {k: c.number(raw[k], f"matte.{k}", positive=True) for k in ("noise_k", "grow_k")
          if k in raw}
    kw.update({k: c.boolean(raw[k], f"matte.{k}") for k in ("gain", "shadows", "reflections",
                                                            "temporal", "refine") if k in raw})
    method = c.string(raw.get("method", d.method), "matte.method",
                      choices=("adaptive", "difference"))
    return MatteSection(threshold=t, method=method, **kw)


def _avatar(c: _Checker, raw) -> AvatarSection:
    raw = c.mapping(raw, "avatar", ("rig",))
    if raw.get("rig") is None:
        from walkswap.avatar.rig import default_rig_path

        try:
            return AvatarSection(rig=default_rig_path())
        except WalkswapError as exc:
            c.fail("avatar.rig", str(exc))
    return AvatarSection(rig=c.path(raw["rig"], "avatar.rig"))


def _occlusion(c: _Checker, raw) -> OcclusionSection:
    raw = c.mapping(raw, "occlusion", ("mode", "mask", "polygons"))
    mode = c.string(raw.get("mode", "estimated"), "occlusion.mode", choices=OCCLUSION_MODES)
    extra = [k for k in ("mask", "polygons") if k in raw]
    if mode != "given":
        if extra:
            c.fail(f"occlusion.{extra[0]}", f"only used with mode 'given', not {mode!r}")
        return OcclusionSection(mode=mode)
    if len(extra) != 1:
        c.fail("occlusion", "mode 'given' needs exactly one of 'mask' (an image) and "
                            "'polygons'")
    if extra[0] == "mask":
        return OcclusionSection(mode=mode, mask=c.path(raw["mask"], "occlusion.mask"))
    polys = raw["polygons"]
    if not isinstance(polys, list) or not polys:
        c.fail("occlusion.polygons", "expected a list of polygons [[x, y], ...], got "
                                     f"{_describe(polys)}")
    out = []
    for i, poly in enumerate(polys):
        key = f"occlusion.polygons[{i}]"
        if not isinstance(poly, list) or len(poly) < 3:
            c.fail(key, "expected a list of at least 3 [x, y] points")
        pts = []
        for j, pt in enumerate(poly):
            if not isinstance(pt, list) or len(pt) != 2:
                c.fail(f"{key}[{j}]", f"expected an [x, y] point, got {_describe(pt)}")
            pts.append(tuple(c.number(v, f"{key}[{j}]") for v in pt))
        out.append(tuple(pts))
    return OcclusionSection(mode=mode, polygons=tuple(out))


def _shadow(c: _Checker, raw) -> ShadowSection:
    if isinstance(raw, bool):
        raw = {"enabled": raw}
    raw = c.mapping(raw, "shadow", ("enabled", "strength", "radius_m", "spread", "falloff_m"))
    default = ShadowSection()
    enabled = c.boolean(raw.get("enabled", default.enabled), "shadow.enabled")
    limits = {"strength": (0.0, 1.0), "radius_m": (0.001, 1.0), "spread": (0.0, 5.0),
              "falloff_m": (0.005, 2.0)}
    values = {}
    for key, (lo, hi) in limits.items():
        value = c.number(raw.get(key, getattr(default, key)), f"shadow.{key}")
        if not lo <= value <= hi:
            c.fail(f"shadow.{key}", f"must be between {lo:g} and {hi:g}, got {value:g}")
        values[key] = value
    return ShadowSection(enabled=enabled, **values)


def _output(c: _Checker, raw) -> OutputSection:
    raw = c.mapping(raw, "output", ("dir", "passes", "formats", "compression", "depth",
                                    "qc", "preview", "render", "over", "colorspace",
                                    "display", "view"))
    directory = c.path(raw.get("dir", "walkswap-out"), "output.dir", must_exist=False)
    if os.path.exists(directory):       # made at run time where missing
        try:
            check_output_folder(directory)
        except InputError as exc:
            c.fail("output.dir", f"{exc.message}: {raw.get('dir')}")

    def subset(key, allowed, default):
        value = raw.get(key, list(default))
        if isinstance(value, str):
            value = [value]
        if not isinstance(value, list) or not value:
            c.fail(f"output.{key}", f"expected a non-empty list of {', '.join(allowed)}")
        for i, v in enumerate(value):
            c.string(v, f"output.{key}[{i}]", choices=allowed)
        return tuple(a for a in allowed if a in value)

    passes = subset("passes", PASSES, PASSES)
    formats = subset("formats", FORMATS, FORMATS)
    compression = c.string(raw.get("compression", "piz"), "output.compression").lower()
    from walkswap.io import EXR_COMPRESSIONS

    base, _, level = compression.partition(":")
    if base not in EXR_COMPRESSIONS or (level and not level.isdigit()):
        c.fail("output.compression", f"unknown EXR compression {compression!r}; choose one "
                                     f"of {', '.join(EXR_COMPRESSIONS)} (optionally "
                                     "name:level)")
    depth = c.string(raw.get("depth", "float"), "output.depth", choices=DEPTH_FORMATS)
    qc = c.boolean(raw.get("qc", False), "output.qc")
    render = c.boolean(raw.get("render", False), "output.render")
    over = c.string(raw.get("over", "plate"), "output.over", choices=OVER_CHOICES)
    # the preview is made from the composite frames, so by default only
    # where they are written
    has_composite = "png" in formats or ("exr" in formats and "composite" in passes)
    preview = c.boolean(raw.get("preview", has_composite), "output.preview")
    if preview and not has_composite:
        c.fail("output.preview", "needs the composite frames: add png to output.formats or "
                                 "composite to output.passes (with exr), or set preview: false")
    colorspace = display = view = None
    if raw.get("colorspace") is not None:
        colorspace = _colorspace(c, raw["colorspace"], "output.colorspace")
    if raw.get("display") is not None or raw.get("view") is not None:
        from walkswap.io import colour_management as cm

        for key in ("display", "view"):
            if raw.get(key) is not None:
                c.string(raw[key], f"output.{key}")
        try:
            display, view = cm.check_display_view(raw.get("display"), raw.get("view"),
                                                   what="output")
        except InputError as exc:
            c.fail("", exc.message)
    return OutputSection(dir=directory, passes=passes, formats=formats,
                         compression=compression, depth=depth, qc=qc, preview=preview,
                         render=render, over=over,
                         colorspace=colorspace, display=display, view=view)


def _run(c: _Checker, raw) -> RunSection:
    raw = c.mapping(raw, "run", ("jobs", "decode_cache"))
    jobs = raw.get("jobs")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        c.fail("run.jobs", f"expected a number of worker processes from 1, got "
                           f"{_describe(jobs)}")
    cache = raw.get("decode_cache", "auto")
    if cache != "auto" and not isinstance(cache, bool):
        c.fail("run.decode_cache", f"expected auto, true or false, got {_describe(cache)}")
    return RunSection(jobs=jobs, decode_cache=cache)


# -- entry points ---------------------------------------------------------------------

def parse_job(data, *, path="job.yaml", root=None) -> Job:
    """Validate an already parsed job mapping.

    Parameters
    ----------
    data : dict
        The YAML document.
    path : str
        How to name the job file in errors.
    root : str, optional
        Folder that relative paths resolve against; default ``path``'s folder.

    Raises
    ------
    InputError
        Naming ``path`` and the key path.
    """
    label = os.fspath(path)
    root = os.path.abspath(root if root is not None else os.path.dirname(os.path.abspath(label)))
    c = _Checker(label, root)
    if not isinstance(data, dict):
        c.fail("", f"expected a mapping with the sections {', '.join(_SECTIONS)}; got "
                   f"{_describe(data)}")
    c.mapping(data, "", _SECTIONS)
    bg_model, bg_options = _plugin_section(c, data.get("background"), "background",
                                           "background", "model", "histogram-mode")
    m_name, m_options = _plugin_section(c, data.get("matcher"), "matcher", "matcher", "name",
                                        "stepwise", extra=("walker",))
    m_walker = (data.get("matcher") or {}).get("walker")
    if m_walker is not None and (isinstance(m_walker, bool) or not isinstance(m_walker, int)
                                 or m_walker < 1):
        c.fail("matcher.walker", f"expected a walker number from 1, got {_describe(m_walker)}")
    return Job(path=label, root=root,
               input=_input(c, data.get("input")),
               camera=_camera(c, data.get("camera")),
               background=BackgroundSection(model=bg_model, options=bg_options),
               matte=_matte(c, data.get("matte")),
               matcher=MatcherSection(name=m_name, options=m_options, walker=m_walker),
               avatar=_avatar(c, data.get("avatar")),
               occlusion=_occlusion(c, data.get("occlusion")),
               shadow=_shadow(c, data.get("shadow")),
               output=_output(c, data.get("output")),
               color=_color(c, data.get("color")),
               run=_run(c, data.get("run")))


def load_job(path) -> Job:
    """Read and validate a job file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML job file.

    Returns
    -------
    Job

    Raises
    ------
    InputError
        Unreadable file, invalid YAML (with line and column), unknown keys
        (with a "did you mean"), wrong types, impossible values, missing
        input files; the message names the file and the key path.
    """
    import yaml

    label = os.fspath(path)
    try:
        with open(label, encoding="utf-8") as fh:
            text = fh.read()
    except OSError as exc:
        raise InputError(f"cannot read the job file: {exc.strerror or exc}", path=label) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"invalid YAML{where}: {problem}", path=label) from None
    return parse_job(data, path=label)
