"""Tracks file: PoseTrack, JSON read/write, schema, upgrades, golden files."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from walkswap.camera import Camera, CameraSetup, WalkLine
from walkswap.errors import InputError, SchemaVersionError
from walkswap.tracks import (AXES, JOINT_NAMES, PARAM_NAMES, SCHEMA_NAME, SCHEMA_VERSION,
                             UNITS, UPGRADES, PoseTrack, dumps_tracks, load_schema,
                             read_tracks, upgrade_tracks_dict, validate_tracks_dict,
                             write_tracks)
from walkswap.tracks.io import _json_path, track_from_dict, track_to_dict

GOLDEN = Path(__file__).resolve().parent / "golden"
GOLDEN_V1 = GOLDEN / "tracks-v1.json"
GOLDEN_V2 = GOLDEN / "tracks-v2.json"
GOLDEN_V3 = GOLDEN / "tracks-v3.json"
GOLDEN_V0 = GOLDEN / "tracks-v0.json"
H = 1.75

# Tolerances of the writer's rounding (docs/tracks-schema.md): half a unit in
# the last kept decimal, plus float slack.
TOL_M, TOL_DEG, TOL_PX, TOL_SCORE = 5.1e-7, 5.1e-5, 5.1e-4, 5.1e-7


def golden_dict() -> dict:
    """The current version's golden file."""
    return json.loads(GOLDEN_V3.read_text(encoding="utf-8"))


def strict_loads(text: str):
    def refuse(name):
        raise AssertionError(f"non-standard JSON constant {name} in output")

    return json.loads(text, parse_constant=refuse)


def make_setup(estimated=False) -> CameraSetup:
    cam = Camera(width=1280, height=720, focal_px=1100.0, principal=(639.5, 359.5),
                 position=(0.0, 1.4, 6.0), look_at=(0.0, 0.9, 0.0))
    return CameraSetup(camera=cam, walk=WalkLine((-3.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
                       height_m=H, fps=25.0, estimated=estimated)


def make_body() -> dict:
    return {"height_m": H, "segments": {"thigh": 0.245 * H, "shank": 0.246 * H,
                                        "upper_arm": 0.186 * H, "forearm": 0.146 * H}}


def make_track(n=5, *, first=1001, rng=None, unfitted=(), partial=(), joints=True,
               **overrides) -> PoseTrack:
    """A valid track with random plausible values; ``unfitted`` rows all NaN."""
    rng = np.random.default_rng(0) if rng is None else rng
    frames = first + np.arange(n)
    params = np.column_stack([np.linspace(0.0, 0.04 * n, n)]
                             + [rng.uniform(-30, 30, n) for _ in range(2)]
                             + [rng.uniform(0, 40, n) for _ in range(2)]
                             + [rng.uniform(-30, 30, n) for _ in range(2)]
                             + [rng.uniform(0, 60, n) for _ in range(2)])
    scores = rng.uniform(0.2, 1.0, n)
    reasons = [None] * n
    stance = ["left" if i % 2 else "right" for i in range(n)]
    for i in unfitted:
        params[i] = np.nan
        scores[i] = 0.0
        reasons[i] = "no person"
        stance[i] = None
    for i, j in partial:
        params[i, j] = np.nan
        reasons[i] = f"{PARAM_NAMES[j]} hidden"
    j3 = j2 = None
    if joints:
        setup = make_setup()
        j3 = {}
        for k, name in enumerate(JOINT_NAMES):
            pts = np.column_stack([-3 + params[:, 0] + 0.01 * k,
                                   np.full(n, 0.1 * k), rng.uniform(-0.2, 0.2, n)])
            pts[list(unfitted)] = np.nan
            j3[name] = pts
        j2 = {name: setup.camera.project(p) for name, p in j3.items()}
    kw = dict(frames=frames, params=params, scores=scores, stance=stance, reasons=reasons,
              setup=make_setup(), body=make_body(),
              gait={"period_frames": 32.0,
                    "footholds": [{"foot": "left", "frame_on": first, "frame_off": first + 1,
                                   "position": [-2.5, 0.0, 0.0875]}]},
              joints3d=j3, joints2d=j2,
              source={"pattern": "plate.%04d.exr", "first_frame": first,
                      "last_frame": first + n - 1, "width": 1280, "height": 720, "fps": 25.0},
              matcher={"name": "stepwise", "options": {"w_model": 1.0}, "version": 1})
    kw.update(overrides)
    return PoseTrack(**kw)


def assert_tracks_close(a: PoseTrack, b: PoseTrack):
    assert_array_equal(a.frames, b.frames)
    assert_array_equal(np.isnan(a.params), np.isnan(b.params))
    assert_allclose(a.params[:, 0], b.params[:, 0], atol=TOL_M, rtol=0)
    assert_allclose(a.params[:, 1:], b.params[:, 1:], atol=TOL_DEG, rtol=0)
    assert_allclose(a.scores, b.scores, atol=TOL_SCORE, rtol=0)
    assert a.stance == b.stance
    assert a.reasons == b.reasons
    assert a.camera_estimated == b.camera_estimated
    assert a.setup.to_dict() == b.setup.to_dict()
    for name, tol in (("joints3d", TOL_M), ("joints2d", TOL_PX)):
        ja, jb = getattr(a, name), getattr(b, name)
        assert (ja is None) == (jb is None)
        if ja is not None:
            assert list(ja) == list(jb)
            for k in ja:
                assert_array_equal(np.isnan(ja[k]), np.isnan(jb[k]))
                assert_allclose(ja[k], jb[k], atol=tol, rtol=0)
    assert a.source == b.source
    assert a.matcher == b.matcher
    assert a.extensions == b.extensions
    assert a.extra == b.extra


# -- golden files -------------------------------------------------------------------
def test_golden_v1_reads_known_values():
    t = read_tracks(GOLDEN_V1)
    assert_array_equal(t.frames, [1001, 1002, 1003])
    assert_allclose(t.params[0], [0.5, 12.0, -10.5, 15.0, 20.25, 18.0, -14.0, 5.0, 12.5])
    assert_allclose(t.param("knee_l")[:2], [5.0, 35.0])
    assert np.all(np.isnan(t.params[2]))
    assert t.stance == ("left", "right", None)
    assert t.reasons == (None, None, "person leaving the frame")
    assert_allclose(t.scores, [0.91, 0.87, 0.0])
    assert_array_equal(t.fitted, [True, True, False])
    assert t.frame_index(1002) == 1
    assert t.camera_estimated is False and t.setup.estimated is False
    assert t.setup.camera.focal_px == 1100.0
    assert_allclose(t.setup.camera.principal, [639.5, 359.5])
    assert_allclose(t.setup.walk.direction, [1.0, 0.0, 0.0])
    assert t.setup.height_m == 1.75 and t.setup.fps == 25.0
    assert t.body["height_m"] == 1.75
    assert_allclose(t.body["segments"]["thigh"], 0.42875)
    assert_allclose(t.body["segments"]["shank"], 0.4305)
    assert_allclose(t.body["radii"]["thigh_radius"], 0.0875)
    assert t.gait["period_frames"] == 32.5
    assert [(f["foot"], f["frame_on"], f["frame_off"]) for f in t.gait["footholds"]] == \
        [("left", 1001, 1002), ("right", 1002, 1003)]
    assert t.source == {"pattern": "plate.%04d.exr", "first_frame": 1001, "last_frame": 1003,
                        "width": 1280, "height": 720, "fps": 25.0}
    assert t.matcher == {"name": "stepwise", "options": {"w_model": 1.0, "w_spline": 0.05},
                         "version": 1}
    assert t.extensions == {"com.example.notes": {"artist": "jd", "tags": ["golden", "v1"],
                                                  "take": 3}}
    assert t.summary["warnings"] == ["frame 1003: person leaving the frame"]
    assert list(t.joints3d) == list(JOINT_NAMES)
    # the left hip sits 0.05 H to the walker's left, which is -z for a walk along +x
    assert_allclose(t.joints3d["hip_l"][0] - t.joints3d["pelvis"][0], [0, 0, -0.0875],
                    atol=2e-6)
    assert np.all(np.isnan(t.joints3d["head"][2])) and np.all(np.isnan(t.joints2d["head"][2]))


def test_golden_v1_follows_body_model_and_camera_conventions():
    # The golden joints were computed from docs/body-model.md and the OpenCV
    # projection by hand; these checks pin the conventions the file states.
    t = read_tracks(GOLDEN_V1)
    cam = t.setup.camera
    for name in JOINT_NAMES:
        assert_allclose(cam.project(t.joints3d[name][:2]), t.joints2d[name][:2], atol=2e-3)
    pelvis = t.joints3d["pelvis"][:2]
    assert_allclose(pelvis[:, [0, 2]], t.setup.walk.point_at(t.param("position")[:2])[:, [0, 2]],
                    atol=1e-6)
    for i, side in enumerate(["l", "r"]):  # stance foot on the floor: ankle at 0.039 H
        assert t.stance[i][0] == side
        assert_allclose(t.joints3d[f"ankle_{side}"][i, 1], 0.039 * H, atol=2e-6)
    thigh = np.linalg.norm(t.joints3d["knee_l"][:2] - t.joints3d["hip_l"][:2], axis=1)
    assert_allclose(thigh, t.body["segments"]["thigh"], atol=2e-6)


@pytest.mark.parametrize("version, golden", [(1, GOLDEN_V1), (2, GOLDEN_V2), (3, GOLDEN_V3)])
def test_golden_files_validate_against_their_shipped_schema(version, golden):
    import jsonschema

    schema = load_schema(version)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(schema)
    doc = json.loads(golden.read_text(encoding="utf-8"))
    assert doc["version"] == version
    jsonschema.Draft202012Validator(schema).validate(doc)
    validate_tracks_dict(upgrade_tracks_dict(doc), path=golden)


def test_golden_v2_reads_the_visibility_fields():
    t = read_tracks(GOLDEN_V2)
    assert_allclose(t.visible_fraction, [1.0, 0.6125, np.nan])
    assert t.flags == ((), ("partly_outside",), ())
    assert t.reasons == (None, None, "person leaving the frame")
    v1 = read_tracks(GOLDEN_V1)
    assert v1.visible_fraction is None and v1.flags is None
    assert_allclose(t.params, v1.params)


def test_version_1_has_no_visibility_fields_and_version_2_types_them():
    f1 = load_schema(1)["$defs"]["frame"]["properties"]
    f2 = load_schema(2)["$defs"]["frame"]["properties"]
    assert "visible_fraction" not in f1 and "flags" not in f1
    assert set(f2) - set(f1) == {"visible_fraction", "flags"}
    d = golden_dict()
    d["frames"][0]["visible_fraction"] = 1.2
    with pytest.raises(InputError, match=r"frames\[0\]\.visible_fraction"):
        validate_tracks_dict(d)
    d = golden_dict()
    del d["frames"][1]["flags"]
    with pytest.raises(InputError, match="flags must be given in every frame or in none"):
        validate_tracks_dict(d)


def test_schema_constants_match_the_writer():
    props = load_schema(SCHEMA_VERSION)["properties"]
    assert props["schema"]["const"] == SCHEMA_NAME
    assert props["version"]["const"] == SCHEMA_VERSION
    assert {k: v["const"] for k, v in props["units"]["properties"].items()} == UNITS
    assert {k: v["const"] for k, v in props["axes"]["properties"].items()} == AXES
    frame = load_schema(SCHEMA_VERSION)["$defs"]["frame"]["properties"]["params"]
    assert tuple(frame["required"]) == PARAM_NAMES


def test_golden_v3_rewrites_to_the_same_data(tmp_path):
    out = tmp_path / "again.json"
    write_tracks(out, read_tracks(GOLDEN_V3))
    again, golden = strict_loads(out.read_text()), golden_dict()
    again.pop("generator")
    golden.pop("generator")
    assert again == golden


def test_golden_v2_rewrites_as_version_3_with_the_same_data(tmp_path):
    out = tmp_path / "again.json"
    write_tracks(out, read_tracks(GOLDEN_V2))
    again = strict_loads(out.read_text())
    golden = json.loads(GOLDEN_V2.read_text(encoding="utf-8"))
    assert again.pop("version") == 3 and golden.pop("version") == 2
    again.pop("generator")
    golden.pop("generator")
    assert again == golden


def test_golden_v3_joints_follow_its_fitted_body():
    # version 3's body section: the walker's proportions and trunk lean; the
    # joints of the golden file are the forward kinematics of that body
    from walkswap.body.kinematics import forward_kinematics
    from walkswap.body.model import BodyModel

    t = read_tracks(GOLDEN_V3)
    assert t.body["proportions"]["leg"] == 0.96 and t.body["lean_deg"] == 3.0
    body = BodyModel.from_tracks_body(t.body, t.setup.height_m)
    assert body.thigh_length == pytest.approx(t.body["segments"]["thigh"], abs=TOL_M)
    assert body.torso_length == pytest.approx(t.body["segments"]["torso"], abs=TOL_M)
    ok = np.all(np.isfinite(t.params), axis=1)
    pose = forward_kinematics(body, t.setup.walk, t.params[ok])
    for k, name in enumerate(JOINT_NAMES):
        assert_allclose(t.joints3d[name][ok], pose.joints[:, k], atol=TOL_M)
    # the shoulders lean forward of the pelvis by torso x tan(lean)
    fwd = (t.joints3d["neck"][ok] - t.joints3d["pelvis"][ok]) @ t.setup.walk.forward
    assert_allclose(fwd, body.torso_length * math.tan(math.radians(3.0)), atol=2 * TOL_M)
    # a version-2 file is the standard body, upright
    v2 = BodyModel.from_tracks_body(read_tracks(GOLDEN_V2).body, 1.75)
    assert v2.proportions == () and v2.lean_deg == 0.0


def test_body_proportions_outside_the_bounds_are_refused(tmp_path):
    p = tmp_path / "bad.json"
    d = golden_dict()
    d["body"]["proportions"]["leg"] = 1.2
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bad\.json: .*thigh_length would be 1\.200"):
        read_tracks(p)
    d = golden_dict()
    d["body"]["lean_deg"] = 30.0
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"bad\.json: .*lean_deg"):
        read_tracks(p)


def test_golden_v1_rewrites_as_version_3_with_the_same_data(tmp_path):
    out = tmp_path / "again.json"
    write_tracks(out, read_tracks(GOLDEN_V1))
    again = strict_loads(out.read_text())
    golden = json.loads(GOLDEN_V1.read_text(encoding="utf-8"))
    assert again.pop("version") == 3 and golden.pop("version") == 1
    again.pop("generator")
    golden.pop("generator")
    assert again == golden


def test_golden_v0_is_upgraded():
    t = read_tracks(GOLDEN_V0)
    assert_array_equal(t.frames, [1, 2, 3])
    # version 0 listed params in its own param_names order (hips first)
    assert_allclose(t.params[0], [1.25, -11.0, 9.0, 12.0, 16.0, 20.0, -15.0, 4.0, 30.0])
    assert np.all(np.isnan(t.params[1]))
    assert_allclose(t.params[2], [1.31, -9.0, 7.5, np.nan, 14.0, 17.5, -12.0, 6.5, 22.0])
    assert t.stance == ("left", None, "right")
    assert t.reasons == (None, "no person", "left elbow hidden")
    assert t.camera_estimated is True and t.setup.estimated is True
    assert_allclose(t.setup.walk.direction, np.array([2.0, 0.0, -1.0]) / math.sqrt(5))
    assert t.source == {"pattern": "walk.####.png", "first_frame": 1, "last_frame": 3,
                        "width": 640, "height": 360, "fps": 24.0}
    assert t.body == {"height_m": 1.62, "segments": {"thigh": 0.3969, "shank": 0.39852,
                                                     "upper_arm": 0.30132, "forearm": 0.23652}}
    assert t.gait == {"period_frames": 30.0, "footholds": [
        {"foot": "right", "frame_on": 1, "frame_off": 2, "position": [-1.1, 0.0, 0.55]}]}
    assert t.matcher == {"name": "global", "options": {}, "version": None}
    assert t.joints3d is None and t.joints2d is None


def test_upgrade_leaves_input_alone_and_sets_version():
    d0 = json.loads(GOLDEN_V0.read_text())
    before = json.dumps(d0, sort_keys=True)
    d1 = upgrade_tracks_dict(d0)
    assert d1["version"] == SCHEMA_VERSION == 3 and json.dumps(d0, sort_keys=True) == before
    validate_tracks_dict(d1)
    assert set(UPGRADES) == {0, 1, 2}
    current = golden_dict()
    assert upgrade_tracks_dict(current) is current


def test_broken_version0_file_names_the_upgrade(tmp_path):
    d0 = json.loads(GOLDEN_V0.read_text())
    del d0["param_names"]
    p = tmp_path / "old.json"
    p.write_text(json.dumps(d0))
    with pytest.raises(InputError, match=r"old\.json: cannot upgrade tracks version 0 to 1: "
                                         r"missing field 'param_names'"):
        read_tracks(p)


def test_unknown_older_version_is_an_input_error(tmp_path):
    d = golden_dict()
    d["version"] = -1
    p = tmp_path / "ancient.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=r"tracks version -1 is unknown; this walkswap reads "
                                         r"versions 0 to 3"):
        read_tracks(p)


def test_validate_wants_an_upgraded_dict():
    with pytest.raises(InputError, match="must be upgraded"):
        validate_tracks_dict(json.loads(GOLDEN_V0.read_text()))


def test_newer_version_is_rejected(tmp_path):
    d = golden_dict()
    d["version"] = 4
    d["something_new"] = {"a": 1}
    p = tmp_path / "future.tracks.json"
    p.write_text(json.dumps(d))
    with pytest.raises(SchemaVersionError) as info:
        read_tracks(p)
    msg = str(info.value)
    assert msg.startswith(str(p) + ": ")
    assert "written by a newer walkswap (tracks version 4)" in msg
    assert "reads up to version 3" in msg and "upgrade walkswap" in msg
    assert isinstance(info.value, InputError)  # the CLI's one-line handling applies


# -- round trips ---------------------------------------------------------------------
def test_round_trip_preserves_values_and_nan_rows(tmp_path):
    t = make_track(8, unfitted=[2, 7], partial=[(4, 3), (5, 0)],
                   extensions={"matcher.stepwise": {"candidates": 1234, "phase": [0.1, 0.2]}},
                   summary={"warnings": ["frames 1003, 1008: no person"]})
    p = tmp_path / "t.tracks.json"
    write_tracks(p, t)
    text = p.read_text(encoding="utf-8")
    d = strict_loads(text)
    assert d["frames"][2]["params"] is None
    assert d["frames"][4]["params"]["elbow_l"] is None
    assert d["frames"][5]["params"]["position"] is None
    assert d["frames"][2]["joints3d"]["head"] is None
    assert d["summary"]["frames"] == 8 and d["summary"]["frames_fitted"] == 4
    assert_allclose(d["summary"]["mean_score"], np.mean(t.scores), atol=TOL_SCORE)
    assert d["summary"]["warnings"] == ["frames 1003, 1008: no person"]
    back = read_tracks(p)
    assert_tracks_close(t, back)
    assert np.all(np.isnan(back.params[[2, 7]]))
    assert np.isnan(back.params[4, 3]) and np.isnan(back.params[5, 0])
    assert back.scores[2] == 0 and back.reasons[7] == "no person"


def test_partial_nan_points_and_infinities_become_null(tmp_path):
    t = make_track(3)
    j2 = dict(t.joints2d)
    j2["head"] = np.array([[np.nan, 12.0], [np.inf, -np.inf], [1.0, 2.0]])
    t = make_track(3, joints2d=j2)
    p = tmp_path / "t.json"
    write_tracks(p, t)
    text = p.read_text()
    assert "NaN" not in text and "Infinity" not in text
    d = strict_loads(text)
    assert d["frames"][0]["joints2d"]["head"] == [None, 12.0]
    assert d["frames"][1]["joints2d"]["head"] is None
    back = read_tracks(p).joints2d["head"]
    assert_allclose(back, [[np.nan, 12.0], [np.nan, np.nan], [1.0, 2.0]])


def test_rounding_and_stable_layout(tmp_path):
    t = make_track(2, joints=False)
    params = t.params.copy()
    params[0, 0] = 1.23456789
    params[0, 5] = 12.3456789
    params[1, 1] = -1e-7  # rounds to zero, written without a sign
    t = make_track(2, joints=False, params=params)
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    write_tracks(a, t)
    write_tracks(b, read_tracks(a))
    assert a.read_bytes() == b.read_bytes()
    d = strict_loads(a.read_text())
    assert d["frames"][0]["params"]["position"] == 1.234568
    assert d["frames"][0]["params"]["hip_l"] == 12.3457
    assert '"shoulder_l": 0.0' in a.read_text()
    assert '"position": [0.0, 1.4, 6.0]' in a.read_text()  # short arrays on one line
    assert a.read_text().endswith("}\n")


@st.composite
def json_values(draw):
    scalars = (st.none() | st.booleans() | st.integers(-2**53, 2**53)
               | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8))
    return draw(st.recursive(scalars, lambda c: st.lists(c, max_size=4)
                             | st.dictionaries(st.text(max_size=8), c, max_size=4),
                             max_leaves=12))


@st.composite
def random_tracks(draw):
    n = draw(st.integers(1, 12))
    gaps = draw(st.lists(st.integers(1, 3), min_size=n, max_size=n))
    first = draw(st.integers(-5, 2000))
    frames = first + np.cumsum(gaps) - gaps[0]
    finite = st.floats(-1e4, 1e4, allow_nan=False)
    params = np.array(draw(st.lists(st.lists(finite, min_size=9, max_size=9),
                                    min_size=n, max_size=n)), dtype=float)
    params[:, [3, 4, 7, 8]] = np.abs(params[:, [3, 4, 7, 8]])
    nan_mask = np.array(draw(st.lists(st.lists(st.booleans(), min_size=9, max_size=9),
                                      min_size=n, max_size=n)))
    dead = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    params[nan_mask] = np.nan
    params[dead] = np.nan
    all_nan = np.all(np.isnan(params), axis=1)
    scores = np.array(draw(st.lists(st.floats(0, 1), min_size=n, max_size=n)))
    scores[all_nan] = 0.0
    reasons = [draw(st.text(min_size=1, max_size=20)) if a
               else draw(st.none() | st.text(max_size=20)) for a in all_nan]
    stance = draw(st.lists(st.sampled_from(["left", "right", None]), min_size=n, max_size=n))
    joints = None
    if draw(st.booleans()):
        names = draw(st.lists(st.from_regex(r"[a-z_][a-z0-9_]{0,6}", fullmatch=True),
                              min_size=1, max_size=4, unique=True))
        pts = st.lists(st.floats(-100, 100) | st.just(float("nan")), min_size=3, max_size=3)
        joints = {k: np.array(draw(st.lists(pts, min_size=n, max_size=n))) for k in names}
    extensions = draw(st.dictionaries(st.text(min_size=1, max_size=12), json_values(),
                                      max_size=3))
    extra = draw(st.dictionaries(st.from_regex(r"x_[a-z]{1,5}", fullmatch=True),
                                 json_values(), max_size=2))
    return make_track(n, first=first, frames=frames, params=params, scores=scores,
                      reasons=reasons, stance=stance, joints3d=joints, joints2d=None,
                      extensions=extensions, extra=extra,
                      camera_estimated=draw(st.booleans()),
                      source={"pattern": draw(st.none() | st.just("p.####.exr")),
                              "first_frame": int(frames[0]), "last_frame": int(frames[-1]),
                              "width": 64, "height": 48, "fps": 24.0})


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(track=random_tracks())
def test_hypothesis_round_trip(tmp_path_factory, track):
    p = tmp_path_factory.mktemp("rt") / "t.tracks.json"
    write_tracks(p, track)
    strict_loads(p.read_text(encoding="utf-8"))
    back = read_tracks(p)
    assert_tracks_close(track, back)
    assert back.extensions == track.extensions


def test_unknown_top_level_keys_survive(tmp_path):
    d = golden_dict()
    d["studio_pipeline_id"] = {"shot": "sq010_sh020", "rev": 4}
    p = tmp_path / "extra.json"
    p.write_text(json.dumps(d))
    t = read_tracks(p)
    assert t.extra == {"studio_pipeline_id": {"shot": "sq010_sh020", "rev": 4}}
    out = tmp_path / "out.json"
    write_tracks(out, t)
    assert strict_loads(out.read_text())["studio_pipeline_id"] == {"shot": "sq010_sh020",
                                                                    "rev": 4}


def test_to_and_from_json_dict():
    t = make_track(4, unfitted=[1])
    d = track_to_dict(t)
    strict_loads(json.dumps(d, allow_nan=False))
    assert_tracks_close(t, track_from_dict(d))


# -- reading errors ------------------------------------------------------------------
def test_missing_file(tmp_path):
    p = tmp_path / "nope.tracks.json"
    with pytest.raises(InputError, match=r"nope\.tracks\.json: tracks file not found"):
        read_tracks(p)


def test_invalid_json_names_line_and_column(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{\n "schema": "walkswap.tracks",\n "version": 1,,\n}\n')
    with pytest.raises(InputError, match=r"broken\.json: invalid JSON at line 3, column 15"):
        read_tracks(p)


def test_nan_literal_is_rejected_with_its_path(tmp_path):
    text = GOLDEN_V1.read_text().replace('"score": 0.87', '"score": NaN')
    assert "NaN" in text
    p = tmp_path / "nan.json"
    p.write_text(text)
    with pytest.raises(InputError, match=r"nan\.json frame 1002: frames\[1\]\.score: NaN or "
                                         r"Infinity is not valid JSON"):
        read_tracks(p)


def test_wrong_schema_name(tmp_path):
    p = tmp_path / "otio.json"
    p.write_text(json.dumps({"OTIO_SCHEMA": "Timeline.1"}))
    with pytest.raises(InputError, match=r"otio\.json: not a walkswap tracks file: no 'schema' "
                                         r"field, expected 'walkswap\.tracks'"):
        read_tracks(p)
    p.write_text(json.dumps({"schema": "walkswap.job", "version": 1}))
    with pytest.raises(InputError, match=r"'schema' is 'walkswap\.job'"):
        read_tracks(p)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["frames"][3 - 1].__setitem__("params", {**dict.fromkeys(PARAM_NAMES, 1.0),
                                                         "hip_l": "x"}),
     r"frame 1003: frames\[2\]\.params\.hip_l: expected number or null, got string \"x\""),
    (lambda d: d["frames"][0]["params"].__setitem__("knee_r", -2.0),
     r"frames\[0\]\.params\.knee_r: must be >= 0, got -2\.0"),
    (lambda d: d["frames"][1].__setitem__("stance", "L"),
     r"frames\[1\]\.stance: expected one of \"left\", \"right\", null"),
    (lambda d: d["frames"][0]["joints2d"].__setitem__("head", [1.0]),
     r"frames\[0\]\.joints2d\.head: expected 2 item\(s\), got 1"),
    (lambda d: d["frames"][0].__setitem__("scroe", 1),
     r"frames\[0\]: unknown field\(s\) 'scroe'"),
    (lambda d: d["body"]["segments"].pop("shank"),
     r"body\.segments: missing field\(s\) 'shank'"),
    (lambda d: d["units"].__setitem__("length", "feet"),
     r"units\.length: expected \"metre\", got string \"feet\""),
    (lambda d: d.pop("camera"), r": missing field\(s\) 'camera'"),
    (lambda d: d["camera"].pop("estimated"), r"camera: missing field\(s\) 'estimated'"),
    (lambda d: d["camera"]["walk"].__setitem__("direction", [0.0, 1.0, 0.0]),
     r"camera: walk: .*horizontal component"),
    (lambda d: d["frames"][1].__setitem__("frame", 1001),
     r"frames\[1\]\.frame: frames must increase; 1001 follows 1001"),
    (lambda d: d["frames"][2].__setitem__("frame", 1004),
     r"frames\[2\]\.frame: outside the source range 1001-1003"),
    (lambda d: d["frames"][2].__setitem__("score", 0.5),
     r"frames\[2\]\.score: must be 0 for a frame without params"),
    (lambda d: d["frames"][2].__setitem__("reason", None),
     r"frames\[2\]\.reason: a frame without params must say why"),
    (lambda d: d["frames"][1]["joints3d"].pop("neck"),
     r"frames\[1\]\.joints3d: joint names differ from frames\[0\] \(missing \['neck'\]"),
    (lambda d: d["frames"][1].pop("joints2d"),
     r"frames\[1\]: joints2d must be given in every frame or in none"),
    (lambda d: d["gait"]["footholds"][1].__setitem__("frame_off", 1000),
     r"gait\.footholds\[1\]\.frame_off: 1000 is before frame_on 1002"),
])
def test_schema_failures_name_the_json_path(tmp_path, edit, message):
    d = golden_dict()
    edit(d)
    p = tmp_path / "bad.tracks.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InputError, match=message) as info:
        read_tracks(p)
    assert str(info.value).startswith(str(p))
    with pytest.raises(InputError, match=message):
        validate_tracks_dict(d, path=p)


def test_many_problems_are_counted(tmp_path):
    d = golden_dict()
    d["frames"][0]["score"] = "high"
    d["frames"][1]["score"] = "low"
    with pytest.raises(InputError, match=r"and 1 more problem"):
        validate_tracks_dict(d)


# -- writing -------------------------------------------------------------------------
def test_failed_serialisation_leaves_no_file(tmp_path):
    p = tmp_path / "t.tracks.json"
    bad = make_track(3, extensions={"plugin": {"handle": object()}})
    with pytest.raises(TypeError, match=r"extensions\['plugin'\]\['handle'\]: a object"):
        write_tracks(p, bad)
    assert list(tmp_path.iterdir()) == []
    write_tracks(p, make_track(3))
    before = p.read_bytes()
    with pytest.raises(TypeError):
        write_tracks(p, bad)
    assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["t.tracks.json"]


def test_numpy_values_in_free_form_data_are_written_plainly(tmp_path):
    t = make_track(2, extensions={"m": {"arr": np.array([1.5, np.nan]), "k": np.int64(3),
                                        "ok": np.bool_(True)}},
                   matcher={"name": "stepwise", "options": {"w": np.float32(0.5)},
                            "version": "1.2"})
    p = tmp_path / "t.json"
    write_tracks(p, t)
    back = read_tracks(p)
    assert back.extensions == {"m": {"arr": [1.5, None], "k": 3, "ok": True}}
    assert back.matcher == {"name": "stepwise", "options": {"w": 0.5}, "version": "1.2"}


def test_write_tracks_checks_its_argument(tmp_path):
    with pytest.raises(TypeError, match="track: expected a PoseTrack"):
        write_tracks(tmp_path / "x.json", {"frames": []})


# -- PoseTrack ------------------------------------------------------------------------
def test_param_and_frame_index():
    t = make_track(4, frames=np.array([10, 12, 13, 20]),
                   source={"pattern": None, "first_frame": 1, "last_frame": 30,
                           "width": 1280, "height": 720, "fps": 25.0})
    assert_array_equal(t.param("hip_r"), t.params[:, 6])
    assert t.frame_index(13) == 2 and t.frame_index(20) == 3
    with pytest.raises(KeyError, match="frame 11 is not in the track"):
        t.frame_index(11)
    with pytest.raises(KeyError, match="unknown parameter 'hip'"):
        t.param("hip")
    assert len(t) == 4
    with pytest.raises(ValueError):
        t.params[0, 0] = 1.0  # read-only


def test_arrays_are_copied():
    params = make_track(3).params.copy()
    t = make_track(3, params=params)
    params[0, 0] = 99.0
    assert t.params[0, 0] != 99.0


def test_camera_estimated_defaults_to_setup_and_overrides_it():
    assert make_track(2, setup=make_setup(estimated=True)).camera_estimated is True
    t = make_track(2, setup=make_setup(estimated=True), camera_estimated=False)
    assert t.camera_estimated is False and t.setup.estimated is False


@pytest.mark.parametrize("overrides, message", [
    ({"params": np.zeros((3, 8))}, r"params: expected shape \(3, 9\)"),
    ({"params": np.full((3, 9), np.inf)}, "params: infinite"),
    ({"scores": np.array([0.5, 1.5, 0.5])}, r"scores: expected finite values in \[0, 1\]"),
    ({"stance": ["left", "L", None]}, "stance: expected 'left', 'right' or None"),
    ({"frames": np.array([3, 2, 4])}, "frames: must be strictly increasing"),
    ({"frames": np.array([1.5, 2, 3])}, "frames: expected integer frame numbers"),
    ({"setup": CameraSetup(camera=make_setup().camera)}, "setup.walk: a track needs"),
    ({"body": {"height_m": 1.7, "segments": {"thigh": 0.4}}}, "body.segments: missing"),
    ({"gait": {"period_frames": -3.0, "footholds": []}}, "gait.period_frames"),
    ({"matcher": {"name": "x"}}, "matcher: expected a dict with name, options, version"),
    ({"source": {"pattern": None, "first_frame": 1, "last_frame": 2, "width": 1,
                 "height": 1, "fps": 25.0}}, "outside the source range"),
    ({"extra": {"frames": []}}, r"extra: keys \['frames'\] are fields"),
])
def test_post_init_checks_name_the_argument(overrides, message):
    with pytest.raises(ValueError, match=message):
        make_track(3, joints=False, **overrides)


def test_unfitted_rows_need_score_zero_and_a_reason():
    params = make_track(2).params.copy()
    params[1] = np.nan
    with pytest.raises(ValueError, match="frame 1002: all params are NaN, so the score"):
        make_track(2, joints=False, params=params, scores=[0.5, 0.5])
    with pytest.raises(ValueError, match="reasons must say why"):
        make_track(2, joints=False, params=params, scores=[0.5, 0.0])


def test_negative_flexion_is_rejected():
    params = make_track(2).params.copy()
    params[1, PARAM_NAMES.index("knee_l")] = -1.0
    with pytest.raises(ValueError, match="knee_l is a flexion and must be >= 0"):
        make_track(2, joints=False, params=params)


def test_param_names_agree_with_the_body_model():
    body = pytest.importorskip("walkswap.body")
    if not hasattr(body, "PARAM_NAMES"):
        pytest.skip("walkswap.body does not define PARAM_NAMES yet")
    assert tuple(body.PARAM_NAMES) == PARAM_NAMES


def test_dumps_tracks_is_strict_json():
    text = dumps_tracks(track_to_dict(make_track(3, unfitted=[0])))
    strict_loads(text)
    with pytest.raises(ValueError):
        dumps_tracks({"x": float("nan")})


@pytest.mark.parametrize("edit", [
    lambda d: d["frames"][1]["params"].__setitem__("hip_l", "x"),
    lambda d: d["frames"][0]["joints3d"].__setitem__("head", [1.0, 2.0]),
    lambda d: d["camera"]["camera"].__setitem__("principal", [1.0]),
    lambda d: d["gait"]["footholds"][0].__setitem__("foot", "L"),
])
def test_reader_agrees_with_the_shipped_schema_file(edit):
    import jsonschema

    d = golden_dict()
    edit(d)
    raw = jsonschema.Draft202012Validator(load_schema(SCHEMA_VERSION))
    expected = {tuple(e.absolute_path) for e in raw.iter_errors(d)}
    assert expected
    with pytest.raises(InputError) as info:
        validate_tracks_dict(d)
    assert any(f": {_json_path(p)}: " in f": {info.value}" for p in expected)


def test_load_schema_returns_a_fresh_copy():
    load_schema()["properties"].clear()
    assert "frames" in load_schema()["properties"]
    with pytest.raises(ValueError, match="no schema file for tracks version 0"):
        load_schema(0)


def test_the_documented_example_is_a_valid_file():
    doc = Path(__file__).resolve().parents[2] / "docs" / "tracks-schema.md"
    if not doc.exists():
        pytest.skip("docs/tracks-schema.md is not in this tree")
    text = doc.read_text(encoding="utf-8")
    example = text.split("```json\n", 1)[1].split("```", 1)[0]
    t = track_from_dict(strict_loads(example), path="docs example")
    assert_array_equal(t.frames, [1001, 1003])
    assert t.reasons[1] == "person leaving the frame"


def test_names_and_summary_entries_are_checked_at_construction():
    t = make_track(2)
    with pytest.raises(ValueError, match="joints3d joint name: 'left hand' is not a valid name"):
        make_track(2, joints3d={"left hand": t.joints3d["head"]})
    with pytest.raises(ValueError, match=r"summary\['warnings'\]: expected a list of str"):
        make_track(2, summary={"warnings": "oops"})


def test_a_track_the_format_refuses_is_not_written(tmp_path):
    t = make_track(2)
    # CameraSetup does not check fps itself; the format does
    object.__setattr__(t.setup, "fps", 0.0)
    p = tmp_path / "t.json"
    with pytest.raises(ValueError, match=r"t\.json: the track does not make a valid tracks "
                                         r"file: camera\.fps: must be > 0"):
        write_tracks(p, t)
    assert not p.exists() and list(tmp_path.iterdir()) == []


def test_golden_joints_match_the_body_module():
    # The golden joints were computed independently from docs/body-model.md;
    # walkswap.body's kinematics must give the same skeleton.
    body = pytest.importorskip("walkswap.body")
    if not all(hasattr(body, n) for n in ("BodyModel", "forward_kinematics", "JOINT_NAMES")):
        pytest.skip("walkswap.body has no BodyModel/forward_kinematics yet")
    assert tuple(body.JOINT_NAMES) == JOINT_NAMES
    t = read_tracks(GOLDEN_V1)
    model = body.BodyModel(t.body["height_m"])
    pose = body.forward_kinematics(model, t.setup.walk, t.params[:2])
    for k, name in enumerate(JOINT_NAMES):
        assert_allclose(pose.joints[:, k], t.joints3d[name][:2], atol=2e-6)
    segments = model.segment_lengths()
    for ours, theirs in (("thigh", "thigh_length"), ("shank", "shank_length"),
                         ("upper_arm", "upper_arm_length"), ("forearm", "forearm_length")):
        assert_allclose(t.body["segments"][ours], segments[theirs], atol=1e-6)


def test_unwritable_target_is_an_input_error(tmp_path):
    p = tmp_path / "no" / "such" / "dir" / "t.json"
    with pytest.raises(InputError, match=r"t\.json: cannot write tracks file"):
        write_tracks(p, make_track(2))


def test_checked_text_checks_once_and_never_a_changed_mapping(monkeypatch):
    import walkswap.tracks.io as tio

    calls = []
    real = tio.validate_tracks_dict
    monkeypatch.setattr(tio, "validate_tracks_dict", lambda d, **k: (calls.append(1),
                                                                     real(d, **k)))
    monkeypatch.setattr(tio, "_CHECKED", [])
    d = track_to_dict(make_track(6))
    text = tio.checked_text(d)
    assert text == tio.dumps_tracks(d) and len(calls) == 1
    # an equal mapping (a fresh one, as write_tracks builds) is not checked again
    assert tio.checked_text(track_to_dict(make_track(6))) == text and len(calls) == 1
    # the caller's mapping changed after the check: checked again, and refused
    d["frames"][2]["frame"] = d["frames"][1]["frame"]
    with pytest.raises(InputError, match="frames must increase"):
        tio.checked_text(d)
    assert len(calls) == 2


def test_write_tracks_after_fit_track_writes_what_it_would_alone(tmp_path, monkeypatch):
    import walkswap.tracks.io as tio

    track = make_track(8, unfitted=(3,))
    monkeypatch.setattr(tio, "_CHECKED", [])
    write_tracks(tmp_path / "a.json", track)
    tio.checked_text(track_to_dict(track))          # what fit_track does
    write_tracks(tmp_path / "b.json", track)
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_reading_a_file_back_is_checked_once_and_a_changed_one_again(tmp_path, monkeypatch):
    import walkswap.tracks.io as tio

    calls = []
    real = tio.validate_tracks_dict
    monkeypatch.setattr(tio, "validate_tracks_dict", lambda d, **k: (calls.append(1),
                                                                     real(d, **k)))
    monkeypatch.setattr(tio, "_CHECKED", [])
    track = make_track(7, unfitted=(2,))
    write_tracks(tmp_path / "t.json", track)
    assert len(calls) == 1
    back = read_tracks(tmp_path / "t.json")          # what was written: not again
    assert len(calls) == 1
    assert_tracks_close(back, track)
    # the same file edited by hand into an invalid one is checked, and refused
    d = json.loads((tmp_path / "t.json").read_text())
    d["frames"][3]["frame"] = d["frames"][2]["frame"]
    (tmp_path / "t.json").write_text(json.dumps(d))
    with pytest.raises(InputError, match="frames must increase"):
        read_tracks(tmp_path / "t.json")
    assert len(calls) == 2
