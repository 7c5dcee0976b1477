"""PoseTrack: the tracked walk of one person, as the tracks file holds it.

Units and conventions are those of the file (docs/tracks-schema.md,
docs/design.md §3 and §10): metres and degrees, right-handed world with y up,
frames numbered as in the plate.  Parameter order is :data:`PARAM_NAMES`,
the order of ``walkswap.body.PARAM_NAMES`` (docs/body-model.md).
"""

from __future__ import annotations

import copy
import math
import numbers
import re
from dataclasses import dataclass, field, replace

import numpy as np

from walkswap.camera import CameraSetup

__all__ = ["SCHEMA_NAME", "SCHEMA_VERSION", "PARAM_NAMES", "JOINT_NAMES",
           "STANCES", "FRAME_FLAGS", "REQUIRED_SEGMENTS", "SOURCE_KEYS", "SUMMARY_KEYS", "PoseTrack"]

SCHEMA_NAME = "walkswap.tracks"
SCHEMA_VERSION = 3

# Defined here rather than imported from walkswap.body: the order is part of
# the file format, which must not move if the code does.  A test checks that
# the two agree.
PARAM_NAMES = ("position", "shoulder_l", "shoulder_r", "elbow_l", "elbow_r",
               "hip_l", "hip_r", "knee_l", "knee_r")

#: The standard joints of docs/body-model.md.  A track may hold others
#: (e.g. ``toe_l``); these are the ones every walkswap stage knows.
JOINT_NAMES = ("pelvis", "hip_l", "hip_r", "knee_l", "knee_r", "ankle_l", "ankle_r",
               "shoulder_l", "shoulder_r", "elbow_l", "elbow_r", "wrist_l", "wrist_r",
               "neck", "head")

STANCES = ("left", "right")

#: Per-frame flags walkswap writes (``PoseTrack.flags``; a file may hold others).
#: ``partly_outside``: part of the fitted body is past the image border (see
#: ``visible_fraction``); the pose is fitted to the part in the picture.
FRAME_FLAGS = ("partly_outside",)

_FLEXIONS = ("elbow_l", "elbow_r", "knee_l", "knee_r")

#: Segment lengths every track must give (the avatar's leg normalisation and
#: the BVH export need them).
REQUIRED_SEGMENTS = ("thigh", "shank", "upper_arm", "forearm")

SOURCE_KEYS = ("pattern", "first_frame", "last_frame", "width", "height", "fps")

#: Summary entries the writer computes from the data; they override the
#: caller's values of the same name.
SUMMARY_KEYS = ("frames", "frames_fitted", "mean_score")

_KNOWN_TOP = frozenset({"schema", "version", "generator", "units", "axes", "source",
                        "camera", "body", "gait", "matcher", "summary", "extensions",
                        "frames", "walker"})


def _is_int(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, numbers.Integral):
        return True
    return isinstance(value, numbers.Real) and math.isfinite(value) and float(value).is_integer()


def _positive(value, name, *, allow_none=False):
    if value is None and allow_none:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: expected a positive number, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}")
    return value


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _points(value, n, width, name) -> np.ndarray:
    arr = np.array(value, dtype=np.float64, copy=True)
    if arr.shape != (n, width):
        raise ValueError(f"{name}: expected shape ({n}, {width}), got {arr.shape}")
    return _frozen(arr)


@dataclass(frozen=True, eq=False, kw_only=True)
class PoseTrack:
    """The pose of one walker over a shot, with everything needed to use it.

    All arrays are copied and made read-only.  Rows are frames, in increasing
    plate frame number (gaps allowed).

    Parameters
    ----------
    frames : (N,) array_like of int
        Plate frame numbers, strictly increasing, inside the source range.
    params : (N, 9) array_like of float
        Pose parameters in :data:`PARAM_NAMES` order: ``position`` in metres
        along the walking line, the eight angles in degrees (docs/design.md §3).
        NaN where not fitted (a whole row for a frame that could not be
        fitted).  Infinite values, and negative elbow or knee flexions, are
        rejected.
    scores : (N,) array_like of float
        Fit score in [0, 1]; 0 for a frame whose row is all NaN.
    stance : sequence of {"left", "right", None}, optional
        Stance leg per frame; None where unknown.  Default: all None.
    reasons : sequence of str or None, optional
        Why a frame is not (fully) fitted, e.g. ``"no person"``; None for a
        good frame.  Required (a non-empty string) for a frame whose row is
        all NaN.  Default: all None.
    setup : CameraSetup
        Camera, walking line (required: ``position`` is measured along it),
        subject height and fps, as in the camera file.
    camera_estimated : bool, optional
        Whether the camera was estimated from the shot (True) or given.
        Default: ``setup.estimated``; ``setup`` is stored with this flag.
    body : dict
        ``{"height_m": float, "segments": {name: metres}, "radii": {name: metres}}``;
        ``segments`` (lengths and widths) must contain :data:`REQUIRED_SEGMENTS`,
        ``radii`` (primitive radii and half-widths) is optional.
    gait : dict
        ``{"period_frames": float or None, "footholds": [{"foot": "left" | "right",
        "frame_on": int, "frame_off": int, "position": [x, y, z]}, ...]}``;
        foothold positions in world metres, ``frame_off >= frame_on``.
    joints3d : dict of str to (N, 3) array_like, optional
        World joint positions in metres; NaN rows where not fitted.
    joints2d : dict of str to (N, 2) array_like, optional
        Plate pixel positions ``(u, v)``: u right, v down, pixel centres at
        integer coordinates (OpenCV); NaN where not fitted or behind the camera.
    source : dict
        ``{"pattern": str or None, "first_frame": int, "last_frame": int,
        "width": int, "height": int, "fps": float}`` of the plate.
    matcher : dict
        ``{"name": str, "options": dict, "version": str, int or None}``.
    summary : dict, optional
        Free-form summary (``warnings``: list of str, ``message``: str, ...).
        The writer adds :data:`SUMMARY_KEYS` computed from the data.
    extensions : dict, optional
        Plugin and tool data, kept verbatim through a round trip; keys should
        be namespaced (``"matcher.stepwise"``, ``"com.studio.tool"``).
    extra : dict, optional
        Unknown top-level entries of a file read with this version, kept so
        that they survive a round trip.  New data belongs in ``extensions``.
    visible_fraction : (N,) array_like of float, optional
        Per frame, the share of the fitted body's silhouette inside the
        picture (1: wholly in view; 0.4: 60 % past the image border); NaN
        where not fitted.  None: not recorded (version-1 files).
    flags : sequence of sequence of str, optional
        Per frame, the conditions of a fitted frame worth knowing, as names
        (:data:`FRAME_FLAGS`: ``"partly_outside"``, ...); ``()`` for none.
        None: not recorded.
    walker : dict, optional
        Which walker of the shot the track follows, where several walk
        through one after another: ``{"index": k, "count": n, "first_frame":
        int, "last_frame": int}`` (``k`` from 1, in the order they appear).
        None: the shot's only walker (or not recorded).
    """

    frames: np.ndarray
    params: np.ndarray
    scores: np.ndarray
    setup: CameraSetup
    body: dict
    gait: dict
    source: dict
    matcher: dict
    stance: tuple | None = None
    reasons: tuple | None = None
    camera_estimated: bool | None = None
    joints3d: dict | None = None
    joints2d: dict | None = None
    summary: dict = field(default_factory=dict)
    extensions: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    visible_fraction: np.ndarray | None = None
    flags: tuple | None = None
    walker: dict | None = None

    def __post_init__(self):
        def set_(name, value):  # the dataclass is frozen; normalise through object
            object.__setattr__(self, name, value)

        frames = np.asarray(self.frames)
        if frames.ndim != 1 or frames.size == 0:
            raise ValueError(f"frames: expected a non-empty 1-D array, got shape {frames.shape}")
        if frames.dtype.kind not in "iu":
            if frames.dtype.kind != "f" or not all(_is_int(f) for f in frames.tolist()):
                raise ValueError(f"frames: expected integer frame numbers, got {frames.dtype}")
        frames = np.array(frames, dtype=np.int64, copy=True)
        if np.any(np.diff(frames) <= 0):
            i = int(np.argmax(np.diff(frames) <= 0))
            raise ValueError(f"frames: must be strictly increasing; frame {frames[i + 1]} "
                             f"follows {frames[i]}")
        n = frames.size
        set_("frames", _frozen(frames))

        params = np.array(self.params, dtype=np.float64, copy=True)
        if params.shape != (n, len(PARAM_NAMES)):
            raise ValueError(f"params: expected shape ({n}, {len(PARAM_NAMES)}), "
                             f"got {params.shape}")
        if np.any(np.isinf(params)):
            raise ValueError("params: infinite values; use NaN for unfitted values")
        for name in _FLEXIONS:
            col = params[:, PARAM_NAMES.index(name)]
            if np.any(col < 0):
                i = int(np.argmax(col < 0))
                raise ValueError(f"params: {name} is a flexion and must be >= 0, got "
                                 f"{col[i]} at frame {frames[i]}")
        set_("params", _frozen(params))

        scores = np.array(self.scores, dtype=np.float64, copy=True)
        if scores.shape != (n,):
            raise ValueError(f"scores: expected shape ({n},), got {scores.shape}")
        if not np.all((scores >= 0) & (scores <= 1)):
            raise ValueError("scores: expected finite values in [0, 1]")
        set_("scores", _frozen(scores))

        stance = (None,) * n if self.stance is None else tuple(self.stance)
        if len(stance) != n:
            raise ValueError(f"stance: expected {n} entries, got {len(stance)}")
        for s in stance:
            if s is not None and s not in STANCES:
                raise ValueError(f"stance: expected 'left', 'right' or None, got {s!r}")
        set_("stance", stance)

        reasons = (None,) * n if self.reasons is None else tuple(self.reasons)
        if len(reasons) != n:
            raise ValueError(f"reasons: expected {n} entries, got {len(reasons)}")
        for r in reasons:
            if r is not None and not isinstance(r, str):
                raise ValueError(f"reasons: expected str or None, got {r!r}")
        set_("reasons", reasons)

        if self.visible_fraction is not None:
            vf = np.array(self.visible_fraction, dtype=np.float64, copy=True)
            if vf.shape != (n,):
                raise ValueError(f"visible_fraction: expected shape ({n},), got {vf.shape}")
            if np.any(np.isinf(vf)) or np.any((vf < 0) | (vf > 1)):
                raise ValueError("visible_fraction: expected values in [0, 1] (NaN where "
                                 "unknown)")
            set_("visible_fraction", _frozen(vf))
        if self.flags is not None:
            flags = tuple(tuple(f) for f in self.flags)
            if len(flags) != n:
                raise ValueError(f"flags: expected {n} entries, got {len(flags)}")
            for row in flags:
                for name in row:
                    _check_name(name, "flags")
                if len(set(row)) != len(row):
                    raise ValueError(f"flags: a frame lists a flag twice: {list(row)}")
            set_("flags", flags)

        if self.walker is not None:
            set_("walker", _check_walker(self.walker))

        unfitted = np.all(np.isnan(params), axis=1)
        for i in np.flatnonzero(unfitted):
            if scores[i] != 0:
                raise ValueError(f"frame {frames[i]}: all params are NaN, so the score "
                                 f"must be 0, got {scores[i]}")
            if not reasons[i]:
                raise ValueError(f"frame {frames[i]}: all params are NaN; reasons must "
                                 f"say why (e.g. 'no person')")

        if not isinstance(self.setup, CameraSetup):
            raise ValueError(f"setup: expected a CameraSetup, got {type(self.setup).__name__}")
        if self.setup.walk is None:
            raise ValueError("setup.walk: a track needs the walking line "
                             "(position is measured along it)")
        estimated = self.setup.estimated if self.camera_estimated is None \
            else self.camera_estimated
        if not isinstance(estimated, (bool, np.bool_)):
            raise ValueError(f"camera_estimated: expected a bool, got {estimated!r}")
        estimated = bool(estimated)
        set_("camera_estimated", estimated)
        if self.setup.estimated != estimated:
            set_("setup", replace(self.setup, estimated=estimated))

        set_("body", _check_body(self.body))
        set_("gait", _check_gait(self.gait))
        set_("source", _check_source(self.source, frames))
        set_("matcher", _check_matcher(self.matcher))

        for name, width in (("joints3d", 3), ("joints2d", 2)):
            joints = getattr(self, name)
            if joints is None:
                continue
            if not isinstance(joints, dict):
                raise ValueError(f"{name}: expected a dict of joint name to array or None")
            checked = {}
            for jname, pts in joints.items():
                _check_name(jname, f"{name} joint name")
                checked[jname] = _points(pts, n, width, f"{name}[{jname!r}]")
            set_(name, checked)

        for name in ("summary", "extensions", "extra"):
            value = getattr(self, name)
            if not isinstance(value, dict):
                raise ValueError(f"{name}: expected a dict, got {type(value).__name__}")
            set_(name, copy.deepcopy(value))
        warnings = self.summary.get("warnings", [])
        if not isinstance(warnings, list) or not all(isinstance(w, str) for w in warnings):
            raise ValueError("summary['warnings']: expected a list of str")
        if not isinstance(self.summary.get("message", ""), str):
            raise ValueError("summary['message']: expected a str")
        if not all(isinstance(k, str) and k for k in self.extra):
            raise ValueError("extra: keys must be non-empty str")
        clash = sorted(set(self.extra) & _KNOWN_TOP)
        if clash:
            raise ValueError(f"extra: keys {clash} are fields of the tracks file")

    # -- access -------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.frames.size)

    @property
    def fitted(self) -> np.ndarray:
        """(N,) bool: frames whose nine parameters are all known."""
        return np.all(np.isfinite(self.params), axis=1)

    def param(self, name: str) -> np.ndarray:
        """The (N,) series of one parameter (metres or degrees), read-only.

        Parameters
        ----------
        name : str
            One of :data:`PARAM_NAMES`.
        """
        try:
            i = PARAM_NAMES.index(name)
        except ValueError:
            raise KeyError(f"unknown parameter {name!r}; expected one of "
                           f"{', '.join(PARAM_NAMES)}") from None
        return self.params[:, i]

    def frame_index(self, frame: int) -> int:
        """Row of plate frame ``frame``; KeyError if the track does not hold it."""
        if not _is_int(frame):
            raise KeyError(f"frame: expected an integer frame number, got {frame!r}")
        i = int(np.searchsorted(self.frames, int(frame)))
        if i < self.frames.size and self.frames[i] == int(frame):
            return i
        raise KeyError(f"frame {frame} is not in the track "
                       f"(frames {self.frames[0]}-{self.frames[-1]}, {self.frames.size} rows)")


# -- field checks (ValueError naming the field) -----------------------------
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")


def _check_name(name, what):
    # the schema's "name" pattern: safe as a BVH joint, a Nuke knob, a key
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"{what}: {name!r} is not a valid name (a letter or '_', then "
                         f"letters, digits, '_', '.', '-')")
    return name


def _check_body(body) -> dict:
    if not isinstance(body, dict):
        raise ValueError(f"body: expected a dict, got {type(body).__name__}")
    unknown = sorted(set(body) - {"height_m", "segments", "radii", "proportions", "lean_deg"})
    if unknown:
        raise ValueError(f"body: unknown key(s) {unknown}; expected height_m, segments, radii, "
                         f"proportions, lean_deg")
    out = {"height_m": _positive(body.get("height_m"), "body.height_m")}
    segments = body.get("segments")
    if not isinstance(segments, dict):
        raise ValueError("body.segments: expected a dict of name to metres")
    missing = [s for s in REQUIRED_SEGMENTS if s not in segments]
    if missing:
        raise ValueError(f"body.segments: missing {missing}")
    out["segments"] = {_check_name(k, "body.segments"): _positive(v, f"body.segments.{k}")
                       for k, v in segments.items()}
    if body.get("radii") is not None:
        radii = body["radii"]
        if not isinstance(radii, dict):
            raise ValueError("body.radii: expected a dict of part name to metres")
        out["radii"] = {_check_name(k, "body.radii"): _positive(v, f"body.radii.{k}")
                        for k, v in radii.items()}
    if body.get("proportions") is not None:
        from walkswap.body.model import proportions_problem

        props = body["proportions"]
        why = (f"expected a dict of factor name to number, got {type(props).__name__}"
               if not isinstance(props, dict) else proportions_problem(props))
        if why is not None:
            raise ValueError(f"body.proportions: {why}")
        out["proportions"] = {k: float(v) for k, v in props.items()}
    if body.get("lean_deg") is not None:
        lean = body["lean_deg"]
        if isinstance(lean, bool) or not isinstance(lean, (int, float)) or not abs(lean) <= 15:
            raise ValueError(f"body.lean_deg: expected a number from -15 to 15, got {lean!r}")
        out["lean_deg"] = float(lean)
    return out


def _check_gait(gait) -> dict:
    if not isinstance(gait, dict):
        raise ValueError(f"gait: expected a dict, got {type(gait).__name__}")
    unknown = sorted(set(gait) - {"period_frames", "footholds"})
    if unknown:
        raise ValueError(f"gait: unknown key(s) {unknown}; expected period_frames, footholds")
    period = _positive(gait.get("period_frames"), "gait.period_frames", allow_none=True)
    footholds = []
    for i, fh in enumerate(gait.get("footholds") or []):
        name = f"gait.footholds[{i}]"
        if not isinstance(fh, dict) or set(fh) != {"foot", "frame_on", "frame_off", "position"}:
            raise ValueError(f"{name}: expected a dict with foot, frame_on, frame_off, position")
        if fh["foot"] not in STANCES:
            raise ValueError(f"{name}.foot: expected 'left' or 'right', got {fh['foot']!r}")
        for key in ("frame_on", "frame_off"):
            if not _is_int(fh[key]):
                raise ValueError(f"{name}.{key}: expected a frame number, got {fh[key]!r}")
        if int(fh["frame_off"]) < int(fh["frame_on"]):
            raise ValueError(f"{name}: frame_off {fh['frame_off']} is before "
                             f"frame_on {fh['frame_on']}")
        pos = np.asarray(fh["position"], dtype=np.float64)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"{name}.position: expected 3 finite numbers, got {fh['position']!r}")
        footholds.append({"foot": fh["foot"], "frame_on": int(fh["frame_on"]),
                          "frame_off": int(fh["frame_off"]),
                          "position": [float(v) for v in pos]})
    return {"period_frames": period, "footholds": footholds}


def _check_source(source, frames) -> dict:
    if not isinstance(source, dict):
        raise ValueError(f"source: expected a dict, got {type(source).__name__}")
    if set(source) != set(SOURCE_KEYS):
        raise ValueError(f"source: expected keys {list(SOURCE_KEYS)}, got {sorted(source)}")
    pattern = source["pattern"]
    if pattern is not None and not isinstance(pattern, str):
        raise ValueError(f"source.pattern: expected a str or None, got {pattern!r}")
    for key in ("first_frame", "last_frame", "width", "height"):
        if not _is_int(source[key]):
            raise ValueError(f"source.{key}: expected an integer, got {source[key]!r}")
    first, last = int(source["first_frame"]), int(source["last_frame"])
    if last < first:
        raise ValueError(f"source: last_frame {last} is before first_frame {first}")
    if frames[0] < first or frames[-1] > last:
        raise ValueError(f"frames {frames[0]}-{frames[-1]} are outside the source range "
                         f"{first}-{last}")
    w, h = int(source["width"]), int(source["height"])
    if w <= 0 or h <= 0:
        raise ValueError(f"source: size must be positive, got {w}x{h}")
    return {"pattern": pattern, "first_frame": first, "last_frame": last,
            "width": w, "height": h, "fps": _positive(source["fps"], "source.fps")}


def _check_walker(walker) -> dict:
    keys = ("index", "count", "first_frame", "last_frame")
    if not isinstance(walker, dict) or set(walker) != set(keys):
        raise ValueError(f"walker: expected a dict with {', '.join(keys)}")
    if not all(_is_int(walker[k]) for k in keys):
        raise ValueError(f"walker: expected integers, got {walker!r}")
    out = {k: int(walker[k]) for k in keys}
    if not 1 <= out["index"] <= out["count"]:
        raise ValueError(f"walker: index {out['index']} is not in 1..{out['count']}")
    if out["last_frame"] < out["first_frame"]:
        raise ValueError("walker: last_frame is before first_frame")
    return out


def _check_matcher(matcher) -> dict:
    if not isinstance(matcher, dict) or set(matcher) != {"name", "options", "version"}:
        raise ValueError("matcher: expected a dict with name, options, version")
    if not isinstance(matcher["name"], str) or not matcher["name"]:
        raise ValueError(f"matcher.name: expected a non-empty str, got {matcher['name']!r}")
    if not isinstance(matcher["options"], dict):
        raise ValueError("matcher.options: expected a dict")
    version = matcher["version"]
    if version is not None and not isinstance(version, str) and not (
            _is_int(version) and isinstance(version, numbers.Integral)):
        raise ValueError(f"matcher.version: expected a str, int or None, got {version!r}")
    if isinstance(version, numbers.Integral):
        version = int(version)
    return {"name": matcher["name"], "options": copy.deepcopy(matcher["options"]),
            "version": version}
