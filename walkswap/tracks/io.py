"""Read, write, validate and upgrade tracks files (``walkswap.tracks`` JSON).

The format is documented in docs/tracks-schema.md and described by the JSON
Schema ``walkswap/tracks/schemas/tracks-<version>.json`` shipped with the
package.  Reading goes: parse strict JSON, check the ``schema`` name, reject
a newer ``version``, run the registered :data:`UPGRADES` from older versions,
validate against the schema and a few rules a schema cannot express (frames
increasing, a foot lifting off after it touches down, the same joint names
in every frame), then build
a :class:`~walkswap.tracks.model.PoseTrack`.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import numbers
import os
from collections.abc import Callable
from importlib import resources
from types import MappingProxyType

import numpy as np

from walkswap.errors import InputError, SchemaVersionError
from walkswap.tracks.model import (PARAM_NAMES, SCHEMA_NAME, SCHEMA_VERSION, SUMMARY_KEYS,
                                   PoseTrack, _KNOWN_TOP)

__all__ = ["read_tracks", "write_tracks", "validate_tracks_dict", "upgrade_tracks_dict",
           "dumps_tracks", "load_schema", "UPGRADES", "UNITS", "AXES", "DECIMALS",
           "track_to_dict", "track_from_dict"]

#: Units stated in every file.
UNITS = MappingProxyType({"length": "metre", "angle": "degree", "image": "pixel",
                          "time": "frame"})

#: Axes and angle conventions stated in every file (docs/design.md §3, §10).
AXES = MappingProxyType({
    "world": "right-handed",
    "up": "+y",
    "ground": "y = 0",
    "camera": "OpenCV: x right, y down, z forward",
    "image": ("u right, v down, pixel centres at integer coordinates, "
              "(0, 0) is the centre of the top-left pixel"),
    "body": "forward = walking direction, up = +y, left = up x forward",
    "angles": ("about the walker's left axis; shoulder and hip: limb from vertical, "
               "forward positive; elbow and knee: flexion >= 0, knee bends the shank back, "
               "elbow bends the forearm forward"),
})

#: Decimal places the writer keeps: 1e-6 m for lengths, 1e-4 deg for angles,
#: 1e-3 px for image positions, 1e-6 for scores, 1e-4 frames for the period.
#: Far below what a silhouette fit can resolve, and short enough to diff.
DECIMALS = MappingProxyType({"length": 6, "angle": 4, "pixel": 3, "score": 6, "period": 4,
                             "fraction": 4})

_INDENT = " "


# -- schema -------------------------------------------------------------------
@functools.cache
def _schema_text(version: int) -> str:
    return (resources.files("walkswap.tracks") / "schemas" / f"tracks-{version}.json"
            ).read_text(encoding="utf-8")


def load_schema(version: int = SCHEMA_VERSION) -> dict:
    """The JSON Schema (draft 2020-12) of tracks-file ``version``, as a new dict.

    Version 0 (the pre-release layout) has no schema file.
    """
    if isinstance(version, bool) or not isinstance(version, int) or not (
            1 <= version <= SCHEMA_VERSION):
        raise ValueError(f"version: no schema file for tracks version {version!r} "
                         f"(have 1 to {SCHEMA_VERSION})")
    return json.loads(_schema_text(version))


def _inline_refs(node, defs):
    # jsonschema resolves every "$ref" on every visit; with one frame object
    # per plate frame that doubles the validation time.  The schema's refs are
    # all plain local ones without siblings, so substituting them is exact.
    if isinstance(node, dict):
        if set(node) == {"$ref"} and node["$ref"].startswith("#/$defs/"):
            return _inline_refs(defs[node["$ref"][len("#/$defs/"):]], defs)
        return {k: _inline_refs(v, defs) for k, v in node.items() if k != "$defs"}
    if isinstance(node, list):
        return [_inline_refs(v, defs) for v in node]
    return node


@functools.cache
def _validator():
    import jsonschema

    schema = load_schema(SCHEMA_VERSION)
    cls = jsonschema.validators.validator_for(schema)
    return cls(_inline_refs(schema, schema.get("$defs", {})))


# -- upgrades -----------------------------------------------------------------
def _upgrade_0_to_1(d: dict) -> dict:
    """Pre-release layout (version 0) to version 1.

    Version 0 kept ``params`` as a flat list in the order of a top-level
    ``param_names``, stance as ``"L"``/``"R"``, the plate as ``sequence``
    (``frames: [first, last]``, ``size: [w, h]``), body and gait fields at
    the top level, the matcher as a bare name, and had no joints, units,
    axes, summary or extensions.
    """
    names = list(d["param_names"])
    if sorted(names) != sorted(PARAM_NAMES):
        raise ValueError(f"param_names {names} are not the nine parameters")
    stances = {"L": "left", "R": "right", None: None}
    seq = d["sequence"]
    frames = []
    for f in d["frames"]:
        row = f["params"]
        if row is None:
            params = None
        else:
            if len(row) != len(names):
                raise ValueError(f"frame {f['frame']}: {len(row)} params for "
                                 f"{len(names)} param_names")
            by_name = dict(zip(names, row))
            params = {name: by_name[name] for name in PARAM_NAMES}
        frames.append({"frame": f["frame"], "params": params,
                       "stance": stances[f.get("stance")], "score": f["score"],
                       "reason": f.get("reason")})
    return {
        "schema": SCHEMA_NAME,
        "version": 1,
        "generator": {"name": "walkswap", "version": str(d.get("walkswap_version", "pre-release"))},
        "units": dict(UNITS),
        "axes": dict(AXES),
        "source": {"pattern": seq["pattern"], "first_frame": seq["frames"][0],
                   "last_frame": seq["frames"][1], "width": seq["size"][0],
                   "height": seq["size"][1], "fps": seq["fps"]},
        "camera": {**d["camera"], "estimated": bool(d.get("camera_estimated", False))},
        "body": {"height_m": d["height_m"], "segments": d["segments"]},
        "gait": {"period_frames": d.get("period_frames"),
                 "footholds": [{"foot": stances[fh["foot"]], "frame_on": fh["on"],
                                "frame_off": fh["off"], "position": fh["position"]}
                               for fh in d.get("footholds", [])]},
        "matcher": {"name": d["matcher"], "options": {}, "version": None},
        "summary": {},
        "extensions": {},
        "frames": frames,
    }


def _upgrade_1_to_2(d: dict) -> dict:
    """Version 1 to version 2: nothing to change.

    Version 2 adds two optional per-frame fields, ``visible_fraction`` (the
    share of the fitted body inside the picture) and ``flags`` (e.g.
    ``["partly_outside"]``), and the optional top-level ``walker`` (which
    walker of several); a version-1 file has none of them and reads as a
    track without them (``PoseTrack.visible_fraction``, ``flags`` and
    ``walker`` None).
    """
    return d


def _upgrade_2_to_3(d: dict) -> dict:
    """Version 2 to version 3: nothing to change.

    Version 3 adds the optional ``body.proportions`` (the walker's fitted
    proportions as factors on the standard body) and ``body.lean_deg`` (the
    trunk's lean); a version-2 file has neither and reads as the standard
    body, upright.
    """
    return d


#: ``UPGRADES[k]`` turns a version-``k`` mapping into a version-``k + 1`` one.
#: It gets a deep copy and may change it; the version number is set after it.
UPGRADES: dict[int, Callable[[dict], dict]] = {0: _upgrade_0_to_1, 1: _upgrade_1_to_2,
                                                 2: _upgrade_2_to_3}


def _header_version(d, path) -> int:
    if not isinstance(d, dict):
        raise InputError(f"not a walkswap tracks file: expected a JSON object, got "
                         f"{_json_type(d)}", path=path)
    name = d.get("schema")
    if name != SCHEMA_NAME:
        got = "no 'schema' field" if "schema" not in d else f"'schema' is {name!r}"
        raise InputError(f"not a walkswap tracks file: {got}, expected {SCHEMA_NAME!r}",
                         path=path)
    version = d.get("version")
    if isinstance(version, bool) or not isinstance(version, int):
        raise InputError(f"version: expected an integer, got {version!r}", path=path)
    if version > SCHEMA_VERSION:
        raise SchemaVersionError(
            f"written by a newer walkswap (tracks version {version}); this walkswap reads "
            f"up to version {SCHEMA_VERSION} — upgrade walkswap", path=path)
    return version


def upgrade_tracks_dict(d: dict, *, path=None) -> dict:
    """Bring a tracks mapping of any older version up to :data:`SCHEMA_VERSION`.

    A current-version mapping is returned as it is (not copied); an older one
    is deep-copied and passed through ``UPGRADES[k]`` for each step.

    Raises
    ------
    SchemaVersionError
        The mapping comes from a newer walkswap.
    InputError
        Not a tracks mapping, an unknown old version, or an upgrade failed
        on malformed old data.
    """
    version = _header_version(d, path)
    if version == SCHEMA_VERSION:
        return d
    if version not in UPGRADES:
        raise InputError(f"tracks version {version} is unknown; this walkswap reads "
                         f"versions {min(UPGRADES, default=SCHEMA_VERSION)} to "
                         f"{SCHEMA_VERSION}", path=path)
    d = copy.deepcopy(d)
    while version < SCHEMA_VERSION:
        step = UPGRADES.get(version)
        if step is None:
            raise InputError(f"no upgrade from tracks version {version} to {version + 1}",
                             path=path)
        try:
            d = step(d)
        except (KeyError, IndexError, TypeError, ValueError, AttributeError) as exc:
            detail = f"missing field {exc}" if isinstance(exc, KeyError) else str(exc)
            raise InputError(f"cannot upgrade tracks version {version} to {version + 1}: "
                             f"{detail}", path=path) from None
        version += 1
        d["version"] = version
    return d


# -- validation -----------------------------------------------------------------
class _NonFinite:
    """Stands in for NaN/Infinity while parsing, so validation can say where it was."""

    def __init__(self, text):
        self.text = text

    def __repr__(self):
        return self.text


def _json_path(parts) -> str:
    out = ""
    for p in parts:
        if isinstance(p, int):
            out += f"[{p}]"
        elif isinstance(p, str) and p.isidentifier():
            out += f".{p}" if out else p
        else:
            out += f"[{json.dumps(p)}]"
    return out


def _json_type(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, numbers.Number):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    if isinstance(value, dict):
        return "object"
    return type(value).__name__


def _short(value) -> str:
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    if value is None:
        return "null"
    text = json.dumps(value) if not isinstance(value, _NonFinite) else repr(value)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{_json_type(value)} {text}"


def _frame_of(d, parts):
    parts = list(parts)
    if len(parts) >= 2 and parts[0] == "frames" and isinstance(parts[1], int):
        try:
            frame = d["frames"][parts[1]]["frame"]
        except (KeyError, IndexError, TypeError):
            return None
        if isinstance(frame, int) and not isinstance(frame, bool):
            return frame
    return None


def _fail(d, parts, message, path):
    where = _json_path(parts)
    raise InputError(f"{where}: {message}" if where else message, path=path,
                     frame=_frame_of(d, parts))


def _describe(error) -> str:
    v, value, inst = error.validator, error.validator_value, error.instance
    if v == "type":
        types = [value] if isinstance(value, str) else list(value)
        return f"expected {' or '.join(types)}, got {_short(inst)}"
    if v == "required":
        missing = [k for k in value if k not in inst]
        return f"missing field(s) {', '.join(repr(k) for k in missing)}"
    if v == "additionalProperties" and value is False:
        known = set(error.schema.get("properties", {}))
        extra = sorted(k for k in inst if k not in known)
        return (f"unknown field(s) {', '.join(repr(k) for k in extra)}; expected "
                f"{', '.join(sorted(known))}")
    if v == "const":
        return f"expected {json.dumps(value)}, got {_short(inst)}"
    if v == "enum":
        return f"expected one of {', '.join(json.dumps(x) for x in value)}, got {_short(inst)}"
    if v in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        op = {"minimum": ">=", "maximum": "<=", "exclusiveMinimum": ">",
              "exclusiveMaximum": "<"}[v]
        return f"must be {op} {value}, got {inst}"
    if v in ("minItems", "maxItems"):
        lo, hi = error.schema.get("minItems"), error.schema.get("maxItems")
        if lo == hi:
            return f"expected {lo} item(s), got {len(inst)}"
        return (f"expected {'at least' if v == 'minItems' else 'at most'} {value} item(s), "
                f"got {len(inst)}")
    if v == "minLength":
        return "must not be empty"
    if v == "pattern":
        return f"{inst!r} is not a valid name (letters, digits, '_', '.', '-')"
    return error.message


def _find_nonfinite(obj, parts):
    if isinstance(obj, _NonFinite) or (isinstance(obj, float) and not math.isfinite(obj)):
        return parts
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, list):
        items = enumerate(obj)
    else:
        return None
    for k, v in items:
        found = _find_nonfinite(v, parts + [k])
        if found is not None:
            return found
    return None


def validate_tracks_dict(d, *, path=None) -> None:
    """Check a current-version tracks mapping against the schema and the rules.

    Parameters
    ----------
    d : dict
        A parsed tracks file of version :data:`SCHEMA_VERSION` (older ones:
        :func:`upgrade_tracks_dict` first).
    path : str or os.PathLike, optional
        The file, named in errors.

    Raises
    ------
    InputError
        The first problem, with its JSON path (``frames[3].params.hip_l:
        expected number or null, got string "x"``) and the number of further
        problems the schema found.
    SchemaVersionError
        ``d`` comes from a newer walkswap.
    """
    import jsonschema

    version = _header_version(d, path)
    if version < SCHEMA_VERSION:
        raise InputError(f"tracks version {version} must be upgraded to {SCHEMA_VERSION} "
                         f"first (upgrade_tracks_dict)", path=path)
    bad = _find_nonfinite(d, [])
    if bad is not None:
        _fail(d, bad, "NaN or Infinity is not valid JSON; write null for a missing value",
              path)
    errors = list(_validator().iter_errors(d))
    if errors:
        best = jsonschema.exceptions.best_match(errors)
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        _fail(d, best.absolute_path, _describe(best) + more, path)
    _check_rules(d, path)


def _check_rules(d, path):
    """What the schema cannot say: order, ranges, consistency across frames."""
    from walkswap.camera import parse_camera_dict

    src = d["source"]
    if src["last_frame"] < src["first_frame"]:
        _fail(d, ["source", "last_frame"], f"{src['last_frame']} is before first_frame "
              f"{src['first_frame']}", path)
    cam = {k: v for k, v in d["camera"].items() if k != "estimated"}
    try:
        parse_camera_dict(cam, path="camera")
    except InputError as exc:
        raise InputError(f"camera: {exc.message}", path=path) from None
    for i, fh in enumerate(d["gait"]["footholds"]):
        if fh["frame_off"] < fh["frame_on"]:
            _fail(d, ["gait", "footholds", i, "frame_off"], f"{fh['frame_off']} is before "
                  f"frame_on {fh['frame_on']}", path)
    frames = d["frames"]
    first = frames[0]
    for i, f in enumerate(frames):
        if i and f["frame"] <= frames[i - 1]["frame"]:
            _fail(d, ["frames", i, "frame"], f"frames must increase; {f['frame']} follows "
                  f"{frames[i - 1]['frame']}", path)
        if not src["first_frame"] <= f["frame"] <= src["last_frame"]:
            _fail(d, ["frames", i, "frame"], f"outside the source range "
                  f"{src['first_frame']}-{src['last_frame']}", path)
        p = f["params"]
        if p is None or all(v is None for v in p.values()):
            if f["score"] != 0:
                _fail(d, ["frames", i, "score"], f"must be 0 for a frame without params, "
                      f"got {f['score']}", path)
            if not f["reason"]:
                _fail(d, ["frames", i, "reason"], "a frame without params must say why "
                      "(e.g. \"no person\")", path)
        for key in ("visible_fraction", "flags"):
            if (key in f) != (key in first):
                _fail(d, ["frames", i], f"{key} must be given in every frame or in none "
                      f"(frames[0] {'has' if key in first else 'has not'} it)", path)
        for key in ("joints3d", "joints2d"):
            if (key in f) != (key in first):
                _fail(d, ["frames", i], f"{key} must be given in every frame or in none "
                      f"(frames[0] {'has' if key in first else 'has not'} it)", path)
            if key in f and set(f[key]) != set(first[key]):
                missing = sorted(set(first[key]) - set(f[key]))
                extra = sorted(set(f[key]) - set(first[key]))
                _fail(d, ["frames", i, key], f"joint names differ from frames[0] "
                      f"(missing {missing}, extra {extra})", path)


# -- dict <-> PoseTrack -----------------------------------------------------------
def _rounded(values, decimals):
    """Nested lists of ``values`` rounded to ``decimals``; non-finite -> None."""
    arr = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(arr)
    # + 0.0 turns -0.0 into 0.0 so that tiny negatives do not print as "-0.0"
    out = np.where(finite, np.round(np.where(finite, arr, 0.0), decimals) + 0.0, np.nan)
    lst = out.tolist()

    def clean(x):
        if isinstance(x, list):
            return [clean(v) for v in x]
        return None if math.isnan(x) else x

    return clean(lst)


def _num(value, decimals):
    if value is None:
        return None
    return _rounded(float(value), decimals)


def _jsonable(obj, where: str):
    """Plain JSON data from ``obj`` (numpy scalars/arrays allowed); NaN -> None."""
    if obj is None or isinstance(obj, (str, bool)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, numbers.Integral):
        return int(obj)
    if isinstance(obj, numbers.Real):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist(), where)
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: key {k!r} is not a string; JSON keys must be")
            out[k] = _jsonable(v, f"{where}[{k!r}]")
        return out
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    raise TypeError(f"{where}: a {type(obj).__name__} cannot be written as JSON")


def track_to_dict(track: PoseTrack) -> dict:
    """The tracks-file mapping of ``track`` (version :data:`SCHEMA_VERSION`), JSON-ready.

    Floats are rounded as documented in docs/tracks-schema.md and every NaN
    becomes None; the result needs no custom encoder.
    """
    import walkswap

    L, A, P = DECIMALS["length"], DECIMALS["angle"], DECIMALS["pixel"]
    n = len(track)
    param_rows = [[pos] + angles for (pos,), angles in
                  zip(_rounded(track.params[:, :1], L), _rounded(track.params[:, 1:], A))]
    scores = _rounded(track.scores, DECIMALS["score"])
    j3 = {k: _rounded(v, L) for k, v in (track.joints3d or {}).items()}
    j2 = {k: _rounded(v, P) for k, v in (track.joints2d or {}).items()}
    vis = None if track.visible_fraction is None else \
        _rounded(track.visible_fraction, DECIMALS["fraction"])

    def point(p):
        return None if all(c is None for c in p) else p

    frames = []
    for i in range(n):
        row = param_rows[i]
        f = {"frame": int(track.frames[i]),
             "params": None if all(v is None for v in row) else dict(zip(PARAM_NAMES, row)),
             "stance": track.stance[i],
             "score": scores[i],
             "reason": track.reasons[i]}
        if vis is not None:
            f["visible_fraction"] = vis[i]
        if track.flags is not None:
            f["flags"] = list(track.flags[i])
        if track.joints3d is not None:
            f["joints3d"] = {k: point(v[i]) for k, v in j3.items()}
        if track.joints2d is not None:
            f["joints2d"] = {k: point(v[i]) for k, v in j2.items()}
        frames.append(f)

    body = {"height_m": _num(track.body["height_m"], L),
            "segments": {k: _num(v, L) for k, v in track.body["segments"].items()}}
    if "radii" in track.body:
        body["radii"] = {k: _num(v, L) for k, v in track.body["radii"].items()}
    if "proportions" in track.body:
        body["proportions"] = {k: _num(v, DECIMALS["fraction"])
                               for k, v in track.body["proportions"].items()}
    if "lean_deg" in track.body:
        body["lean_deg"] = _num(track.body["lean_deg"], A)
    gait = {"period_frames": _num(track.gait["period_frames"], DECIMALS["period"]),
            "footholds": [{"foot": fh["foot"], "frame_on": fh["frame_on"],
                           "frame_off": fh["frame_off"],
                           "position": _rounded(fh["position"], L)}
                          for fh in track.gait["footholds"]]}
    computed = {"frames": n, "frames_fitted": int(np.count_nonzero(track.fitted)),
                "mean_score": _num(np.mean(track.scores), DECIMALS["score"])}
    summary = _jsonable(track.summary, "summary")
    summary = {**computed, **{k: v for k, v in summary.items() if k not in SUMMARY_KEYS}}

    out = {
        "schema": SCHEMA_NAME,
        "version": SCHEMA_VERSION,
        "generator": {"name": "walkswap", "version": walkswap.__version__},
        "units": dict(UNITS),
        "axes": dict(AXES),
        "source": dict(track.source),
        "camera": {**track.setup.to_dict(), "estimated": track.camera_estimated},
        "body": body,
        "gait": gait,
        "matcher": {"name": track.matcher["name"],
                    "options": _jsonable(track.matcher["options"], "matcher.options"),
                    "version": track.matcher["version"]},
        "summary": summary,
        "extensions": _jsonable(track.extensions, "extensions"),
    }
    if track.walker is not None:
        out["walker"] = dict(track.walker)
    for k, v in track.extra.items():
        out[k] = _jsonable(v, k)
    out["frames"] = frames
    return out


def _nan(v):
    return np.nan if v is None else v


def track_from_dict(d, *, path=None) -> PoseTrack:
    """Build a :class:`PoseTrack` from a tracks-file mapping of any supported version.

    Older versions are upgraded, the result is validated against the schema;
    errors are :class:`~walkswap.errors.InputError` naming ``path`` (or
    :class:`~walkswap.errors.SchemaVersionError` for a newer version).
    """
    from walkswap.camera import parse_camera_dict

    d = upgrade_tracks_dict(d, path=path)
    if _checked_entry(d) is None:       # a file this process wrote or read is valid
        validate_tracks_dict(d, path=path)
        _remember(d, None)
    rows = d["frames"]
    n = len(rows)
    params = np.full((n, len(PARAM_NAMES)), np.nan)
    for i, f in enumerate(rows):
        if f["params"] is not None:
            params[i] = [_nan(f["params"][name]) for name in PARAM_NAMES]

    def joints(key, width):
        if key not in rows[0]:
            return None
        out = {}
        for name in rows[0][key]:
            pts = np.full((n, width), np.nan)
            for i, f in enumerate(rows):
                p = f[key][name]
                if p is not None:
                    pts[i] = [_nan(c) for c in p]
            out[name] = pts
        return out

    cam = {k: v for k, v in d["camera"].items() if k != "estimated"}
    # optional per-frame fields of version 2: all frames or none
    vis = flags = None
    if any("visible_fraction" in f for f in rows):
        vis = np.array([_nan(f.get("visible_fraction")) for f in rows], dtype=np.float64)
    if any("flags" in f for f in rows):
        flags = tuple(tuple(f.get("flags", ())) for f in rows)
    try:
        return PoseTrack(
            frames=np.array([int(f["frame"]) for f in rows], dtype=np.int64),
            params=params,
            scores=np.array([f["score"] for f in rows], dtype=np.float64),
            stance=tuple(f["stance"] for f in rows),
            reasons=tuple(f["reason"] for f in rows),
            setup=parse_camera_dict(cam, path=path),
            camera_estimated=d["camera"]["estimated"],
            body=d["body"],
            gait=d["gait"],
            joints3d=joints("joints3d", 3),
            joints2d=joints("joints2d", 2),
            source=d["source"],
            matcher=d["matcher"],
            summary=d.get("summary", {}),
            extensions=d.get("extensions", {}),
            extra={k: v for k, v in d.items() if k not in _KNOWN_TOP},
            visible_fraction=vis,
            flags=flags,
            walker=d.get("walker"),
        )
    except ValueError as exc:  # a rule the schema and _check_rules did not cover
        raise InputError(str(exc), path=path) from None


# -- files ------------------------------------------------------------------------
def _format(obj, level=0) -> str:
    # Objects one entry per line (diffs show which value changed), arrays of
    # plain values on one line (a point or a list of warnings reads as one).
    pad = _INDENT * (level + 1)
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [f"{pad}{json.dumps(k, ensure_ascii=False)}: {_format(v, level + 1)}"
                 for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + _INDENT * level + "}"
    if isinstance(obj, list):
        if not obj:
            return "[]"
        if not any(isinstance(v, (dict, list)) for v in obj):
            return "[" + ", ".join(_format(v, level + 1) for v in obj) + "]"
        items = [pad + _format(v, level + 1) for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + _INDENT * level + "]"
    return json.dumps(obj, allow_nan=False, ensure_ascii=False)


def dumps_tracks(d: dict) -> str:
    """The file text of a tracks mapping: strict JSON, stable layout, final newline."""
    return _format(d) + "\n"


#: The last few mappings found valid (:func:`checked_text`, :func:`track_from_dict`),
#: each with its file text once that was made (else None).
_CHECKED: list = []
_CHECKED_KEEP = 4


def _checked_entry(d: dict):
    for entry in _CHECKED:
        if entry[0] == d:
            return entry
    return None


def _remember(d: dict, text) -> list:
    # a copy: the caller's mapping may change after this
    entry = [copy.deepcopy(d), text]
    _CHECKED.insert(0, entry)
    del _CHECKED[_CHECKED_KEEP:]
    return entry


def checked_text(d: dict) -> str:
    """:func:`validate_tracks_dict` and :func:`dumps_tracks` of ``d``, remembered.

    ``fit_track`` checks that its track makes a valid file, the command then
    writes that track, and the pipeline's later stages read it back: the
    schema check of a long track takes a few tenths of a second, so a
    mapping equal to one of the last few found valid is not checked again
    (its text is the same too).  Raises what :func:`validate_tracks_dict`
    raises.
    """
    entry = _checked_entry(d)
    if entry is None:
        validate_tracks_dict(d)
        entry = _remember(d, None)
    if entry[1] is None:
        entry[1] = dumps_tracks(d)
    return entry[1]


def write_tracks(path, track: PoseTrack) -> None:
    """Write ``track`` to ``path`` as a version-:data:`SCHEMA_VERSION` tracks file.

    The text is built and validated in full before anything touches the
    disk, then written atomically: on any error the target is left as it
    was and no temporary file remains.

    Parameters
    ----------
    path : str or os.PathLike
        Target file (conventionally ``*.tracks.json``).
    track : PoseTrack
        The track.  Floats are rounded (:data:`DECIMALS`), NaN written as null.

    Raises
    ------
    TypeError
        ``track.extensions``/``summary``/``matcher.options``/``extra`` hold
        something JSON cannot represent; the message names where.
    ValueError
        The track breaks a rule of the format that ``PoseTrack`` does not
        check itself (e.g. a camera ``fps`` of 0); nothing is written.
    InputError
        The file cannot be written (missing folder, no permission).
    """
    from walkswap.io.atomic import atomic_write_text

    if not isinstance(track, PoseTrack):
        raise TypeError(f"track: expected a PoseTrack, got {type(track).__name__}")
    path = os.fspath(path)
    d = track_to_dict(track)
    # A file this walkswap writes must be one it reads back; a track that
    # does not make one is a programming error, not bad input.
    try:
        text = checked_text(d)
    except InputError as exc:
        raise ValueError(f"{path}: the track does not make a valid tracks file: "
                         f"{exc}") from None
    try:
        atomic_write_text(path, text)
    except OSError as exc:
        raise InputError(f"cannot write tracks file: {exc.strerror or exc}", path=path) from None


def read_tracks(path) -> PoseTrack:
    """Read a tracks file of this or an older version.

    Raises
    ------
    InputError
        Missing or unreadable file, invalid JSON (with line and column), not a
        tracks file, or a schema violation (with the JSON path).
    SchemaVersionError
        The file was written by a newer walkswap.
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise InputError("tracks file not found", path=path) from None
    except OSError as exc:
        raise InputError(f"cannot read tracks file: {exc.strerror or exc}", path=path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    try:
        data = json.loads(text, parse_constant=_NonFinite)
    except json.JSONDecodeError as exc:
        raise InputError(f"invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}",
                         path=path) from None
    except RecursionError:
        raise InputError("invalid JSON: nested too deeply", path=path) from None
    return track_from_dict(data, path=path)
