"""Bounded fuzzing of the readers: every outcome is a result or a WalkswapError.

Corrupted image frames go through ``read_rgb``, random YAML-like documents
through ``parse_camera_dict``, mutated golden tracks files through
``validate_tracks_dict`` / ``read_tracks``.  Seeds are fixed and the runs are
bounded in count and time, so CI sees the same inputs on every run.
"""

from __future__ import annotations

import copy
import json
import math
import time
import traceback
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from walkswap.camera import CameraSetup, parse_camera_dict
from walkswap.errors import InputError, WalkswapError
from walkswap.io import read_rgb, write_image
from walkswap.tracks.io import read_tracks, validate_tracks_dict
from walkswap.tracks.model import PoseTrack

GOLDEN = Path(__file__).resolve().parents[1] / "tracks" / "golden" / "tracks-v3.json"

#: Time budget per fuzz loop (seconds); the count bound usually ends it first.
TIME_BUDGET_S = 4.0

FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow])


def _why(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1]
    return f"{type(exc).__name__}: {exc} (at {last.name}:{last.lineno})"


# -- corrupted frame files ----------------------------------------------------------


def _mutate(data: bytes, rng: np.random.Generator) -> tuple[str, bytes]:
    """One random corruption: bit flips, a truncation or an insertion."""
    b = bytearray(data)
    kind = int(rng.integers(3))
    if kind == 0:
        spots = [int(rng.integers(len(b))) for _ in range(int(rng.integers(1, 8)))]
        for j in spots:
            b[j] ^= 1 << int(rng.integers(8))
        return f"flip bytes {spots}", bytes(b)
    if kind == 1:
        n = int(rng.integers(0, len(b)))
        return f"truncate to {n} bytes", bytes(b[:n])
    j = int(rng.integers(len(b)))
    junk = rng.bytes(int(rng.integers(1, 32)))
    b[j:j] = junk
    return f"insert {junk!r} at {j}", bytes(b)


def _fuzz_frames(tmp_path, ext: str, *, count: int = 300, seed: int = 1234):
    rng = np.random.default_rng(seed)
    img = rng.uniform(0.0, 1.0, (12, 16, 3)).astype(np.float32)
    good = tmp_path / f"good.{ext}"
    write_image(good, img)
    data = good.read_bytes()
    bad = []
    outcomes = {"read": 0, "error": 0}
    t0 = time.monotonic()
    for i in range(count):
        if time.monotonic() - t0 > TIME_BUDGET_S:
            break
        what, blob = _mutate(data, rng)
        path = tmp_path / f"case{i}.{ext}"
        path.write_bytes(blob)
        try:
            out = read_rgb(path, frame=i)
        except WalkswapError as exc:
            outcomes["error"] += 1
            assert str(path) in str(exc) and f"frame {i}" in str(exc), str(exc)
        except Exception as exc:  # noqa: BLE001 - the point of the test
            bad.append(f"case {i} ({what}): {_why(exc)}")
        else:
            outcomes["read"] += 1
            assert out.dtype == np.float32 and out.ndim == 3 and out.shape[2] == 3, \
                f"case {i} ({what}): got {out.dtype} {out.shape}"
        path.unlink()
    assert sum(outcomes.values()) + len(bad) >= 50, "fuzz loop ran too few cases"
    assert not bad, f"{len(bad)} {ext} input(s) raised a non-walkswap error:\n" + \
        "\n".join(bad[:10])
    return outcomes


def test_fuzz_corrupted_png(tmp_path):
    outcomes = _fuzz_frames(tmp_path, "png")
    assert outcomes["error"] > 0


def test_fuzz_corrupted_exr(tmp_path):
    outcomes = _fuzz_frames(tmp_path, "exr")
    assert outcomes["error"] > 0


def test_non_utf8_byte_in_exr_header(tmp_path):
    # Deterministic companion of the fuzz run: a lone 0xED (a UTF-8 lead byte
    # without its continuation) written over each header byte in turn.
    good = tmp_path / "good.exr"
    write_image(good, np.zeros((4, 5, 3), np.float32))
    data = good.read_bytes()
    bad = []
    for j in range(8, min(len(data), 320)):
        b = bytearray(data)
        b[j] = 0xED
        path = tmp_path / "case.exr"
        path.write_bytes(bytes(b))
        try:
            read_rgb(path, frame=5)
        except WalkswapError:
            pass
        except Exception as exc:  # noqa: BLE001
            bad.append(f"byte {j}: {_why(exc)}")
    assert not bad, "\n".join(bad[:5])


# -- camera files -------------------------------------------------------------------

_CAMERA_FIELDS = ["camera", "walk", "subject", "fps", "width", "height", "focal_px",
                  "principal", "position", "look_at", "origin", "direction", "height_m"]
_keys = st.one_of(st.sampled_from(_CAMERA_FIELDS), st.text(max_size=6))
# What YAML can produce: YAML has .nan/.inf and arbitrarily large integers.
_scalars = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-10**6, max_value=10**6),
    st.sampled_from([0, -1, 2**63, 10**400, -10**400]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8))
_docs = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(_keys, inner, max_size=6)),
    max_leaves=25)


def _valid_camera_dict() -> dict:
    return {"camera": {"width": 1280, "height": 720, "focal_px": 1100.0,
                       "principal": [640.0, 360.0], "position": [0.0, 1.4, 6.0],
                       "look_at": [0.0, 0.9, 0.0]},
            "walk": {"origin": [-3.0, 0.0, 0.0], "direction": [1.0, 0.0, 0.0]},
            "subject": {"height_m": 1.75}, "fps": 25}


def _check_camera(doc):
    try:
        out = parse_camera_dict(doc, path="cam.yaml")
    except InputError as exc:
        assert str(exc).startswith("cam.yaml: ") and "\n" not in str(exc)
        return None
    assert isinstance(out, CameraSetup)
    return out


@FUZZ
@given(doc=_docs)
def test_fuzz_camera_documents(doc):
    _check_camera(doc)


_SLOTS = ([("camera", k) for k in ("width", "height", "focal_px", "principal", "position",
                                    "look_at")]
          + [("walk", "origin"), ("walk", "direction"), ("subject", "height_m"), ("fps", None)])
_values = st.one_of(_scalars, _docs, st.lists(_scalars, min_size=2, max_size=3))


def _with_field(slot, value) -> dict:
    doc = _valid_camera_dict()
    section, key = slot
    if key is None:
        doc[section] = value
    else:
        doc[section][key] = value
    return doc


@FUZZ
@given(slot=st.sampled_from(_SLOTS), value=_values)
@example(slot=("fps", None), value=10**400)
def test_fuzz_camera_fields_of_a_valid_file(slot, value):
    # Random values in an otherwise valid file reach the deeper checks.
    _check_camera(_with_field(slot, value))


@FUZZ
@given(slot=st.sampled_from(_SLOTS), value=_values.filter(lambda v: not _has_overflow(v)))
def test_fuzz_camera_fields_in_float_range(slot, value):
    # The part of the space that works today, so a regression there still fails.
    _check_camera(_with_field(slot, value))


def _has_overflow(obj) -> bool:
    if isinstance(obj, dict):
        return any(_has_overflow(v) for v in obj.values())
    if isinstance(obj, list):
        return any(_has_overflow(v) for v in obj)
    if isinstance(obj, bool):
        return False
    if isinstance(obj, (int, float)):
        # Finite but huge coordinates overflow numpy.linalg.norm (a RuntimeWarning).
        return not (abs(obj) <= 1e6 or (isinstance(obj, float) and math.isnan(obj)))
    return False


# -- tracks files ---------------------------------------------------------------------


def _golden() -> dict:
    return json.loads(GOLDEN.read_text(encoding="utf-8"))


def _paths(obj, prefix=()):
    """Every (path) to a node of a JSON document."""
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


_GOLDEN_PATHS = [p for p in _paths(_golden()) if p]
_replacements = st.one_of(
    st.none(), st.booleans(), st.text(max_size=5),
    st.sampled_from([0, -1, 1e308, -1e308, 10**30, 2**63, 1.5, "NaN", [], {}]),
    st.floats(allow_nan=False, allow_infinity=False),
    st.lists(st.integers(), max_size=3))
_mutations = st.lists(
    st.tuples(st.sampled_from(_GOLDEN_PATHS),
              st.sampled_from(["delete", "replace", "nonfinite"]), _replacements),
    min_size=1, max_size=4)


def _apply(doc, mutations):
    for path, op, value in mutations:
        parent = doc
        try:
            for k in path[:-1]:
                parent = parent[k]
            key = path[-1]
            parent[key]  # noqa: B018 - the path may be gone after an earlier mutation
        except (KeyError, IndexError, TypeError):
            continue
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = copy.deepcopy(value)
        else:
            parent[key] = float("nan") if isinstance(value, bool) else float("inf")
    return doc


def _check_tracks_dict(doc):
    try:
        validate_tracks_dict(doc, path="t.json")
    except WalkswapError as exc:
        assert str(exc).startswith("t.json") and "\n" not in str(exc)


def test_golden_tracks_file_is_valid():
    validate_tracks_dict(_golden())
    assert isinstance(read_tracks(GOLDEN), PoseTrack)


@FUZZ
@given(mutations=_mutations)
def test_fuzz_tracks_dict(mutations):
    _check_tracks_dict(_apply(_golden(), mutations))


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(mutations=_mutations)
def test_fuzz_tracks_file(mutations, tmp_path_factory):
    doc = _apply(_golden(), mutations)
    path = tmp_path_factory.mktemp("t") / "tracks.json"
    # allow_nan: write NaN/Infinity tokens as a careless writer would.
    path.write_text(json.dumps(doc, allow_nan=True), encoding="utf-8")
    try:
        out = read_tracks(path)
    except WalkswapError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
    else:
        assert isinstance(out, PoseTrack)
