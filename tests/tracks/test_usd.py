"""USD export (walkswap.tracks.usd), read back with Pixar's own pxr.Usd / UsdSkel."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from export_helpers import FIRST, FPS, N_FRAMES, standard_track
from numpy.testing import assert_allclose

from walkswap.tracks.bvh import SKELETON

JOINTS = [name for name, _ in SKELETON]
TOL_M = 1e-3


def _pxr():
    return pytest.importorskip("pxr", reason="usd-core (pxr) is not installed")


@pytest.fixture(scope="module")
def usda(tmp_path_factory):
    _pxr()
    from walkswap.tracks.usd import write_usd

    path = tmp_path_factory.mktemp("usd") / "walk.usda"
    write_usd(path, standard_track("diagonal"))
    return path


def test_stage_timing_is_the_plates(usda):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(usda))
    assert stage.GetStartTimeCode() == FIRST
    assert stage.GetEndTimeCode() == FIRST + N_FRAMES - 1
    assert stage.GetTimeCodesPerSecond() == FPS and stage.GetFramesPerSecond() == FPS
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    anim = stage.GetPrimAtPath("/Walk/Walker/Skeleton/Anim")
    for name in ("translations", "rotations"):
        assert anim.GetAttribute(name).GetTimeSamples() == \
            list(range(FIRST, FIRST + N_FRAMES))


def test_joint_transforms_reproduce_the_tracked_joints(usda):
    from pxr import Usd, UsdGeom, UsdSkel

    track = standard_track("diagonal")
    stage = Usd.Stage.Open(str(usda))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Walk/Walker"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Walker/Skeleton")))
    assert query
    names = [str(j).split("/")[-1] for j in query.GetJointOrder()]
    assert names == JOINTS
    for k, f in enumerate(track.frames):
        xf = query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(int(f))))
        for j, name in enumerate(names):
            if name == "spine":
                continue  # not a walkswap joint
            assert_allclose(np.array(xf[j].ExtractTranslation()), track.joints3d[name][k],
                            atol=TOL_M, err_msg=f"{name} frame {f}")


def test_bones_mesh_is_bound_and_follows_the_skeleton(usda):
    from pxr import Usd, UsdSkel

    track = standard_track("diagonal")
    stage = Usd.Stage.Open(str(usda))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Walk/Walker"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    ((binding),) = bindings
    assert binding.GetSkeleton().GetPath() == "/Walk/Walker/Skeleton"
    (skinning,) = binding.GetSkinningTargets()
    assert skinning.GetPrim().GetPath() == "/Walk/Walker/Bones"
    query = cache.GetSkelQuery(binding.GetSkeleton())
    mesh = skinning.GetPrim()
    rest = np.array(mesh.GetAttribute("points").Get())
    indices = np.array(skinning.GetJointIndicesPrimvar().Get())
    k = 9
    f = int(track.frames[k])
    xforms = query.ComputeSkinningTransforms(Usd.TimeCode(f))
    points = _vt_points(rest)
    assert skinning.ComputeSkinnedPoints(xforms, points, Usd.TimeCode(f))
    points = np.array(points)
    assert np.abs(points - rest).max() > 0.05  # it moved from the bind pose
    # the thigh's box lies along the tracked thigh at that frame
    j = JOINTS.index("hip_r")
    a, b = track.joints3d["hip_r"][k], track.joints3d["knee_r"][k]
    u = (b - a) / np.linalg.norm(b - a)
    v = points[indices == j] - a
    along = v @ u
    off = np.linalg.norm(v - along[:, None] * u, axis=1)
    assert along.min() > -1e-3 and along.max() < np.linalg.norm(b - a) + 1e-3
    assert off.max() < 0.02 * 1.75


def _vt_points(points):
    from pxr import Gf, Vt

    return Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in points])


@pytest.mark.parametrize("principal", [None, (170.0, 80.0)])
def test_camera_projects_like_the_tracked_camera(tmp_path, principal):
    _pxr()
    from pxr import Gf, Usd, UsdGeom

    from walkswap.tracks.usd import write_usd

    track = standard_track("side")
    cam = track.setup.camera
    if principal is not None:  # an off-centre principal point: the aperture offset
        cam = replace(cam, principal=np.array(principal))
        track = replace(track, setup=replace(track.setup, camera=cam))
    path = tmp_path / "walk.usdc"
    write_usd(path, track, meshes=False)
    stage = Usd.Stage.Open(str(path))
    gcam = UsdGeom.Camera(stage.GetPrimAtPath("/Walk/Camera")).GetCamera(Usd.TimeCode(FIRST))
    frustum = gcam.frustum
    view_proj = frustum.ComputeViewMatrix() * frustum.ComputeProjectionMatrix()
    for name in ("head", "ankle_l", "wrist_r"):
        p = track.joints3d[name][3]
        ndc = view_proj.Transform(Gf.Vec3d(*map(float, p)))
        # NDC [-1, 1] over the image's edges, +y up; OpenCV pixel centres at i
        u = (ndc[0] + 1) / 2 * cam.width - 0.5
        v = (1 - ndc[1]) / 2 * cam.height - 0.5
        assert_allclose([u, v], cam.project(p), atol=1e-3, err_msg=name)


def test_missing_usd_core_is_one_line(tmp_path, monkeypatch, capsys):
    from walkswap.cli import main
    from walkswap.tracks import write_tracks

    tracks = tmp_path / "t.json"
    write_tracks(tracks, standard_track("side"))
    monkeypatch.setitem(sys.modules, "pxr", None)  # import pxr fails as if not installed
    code = main(["export", str(tracks), "--format", "usd", "-o", str(tmp_path / "w.usda")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "usd-core" in err and "walkswap[usd]" in err
    assert not (tmp_path / "w.usda").exists()


def test_cli_writes_usd(tmp_path, capsys):
    _pxr()
    from pxr import Usd

    from walkswap.cli import main
    from walkswap.tracks import write_tracks

    tracks = tmp_path / "t.json"
    write_tracks(tracks, standard_track("side"))
    out = tmp_path / "walk.usda"
    assert main(["export", str(tracks), "-o", str(out)]) == 0
    assert f"plate {FIRST}-{FIRST + N_FRAMES - 1}" in capsys.readouterr().out
    stage = Usd.Stage.Open(str(out))
    assert stage.GetDefaultPrim().GetPath() == "/Walk"
    assert [p.name for p in tmp_path.iterdir() if ".part" in p.name] == []


def test_avatar_parts_follow_the_renderers_pose(tmp_path):
    """Skinned with UsdSkel, the bound avatar's points are walkswap's own posing."""
    _pxr()
    sys.path.insert(0, str(Path(__file__).parents[1] / "avatar"))  # the avatar tests' rig
    from avatar_helpers import write_capsule_rig
    from pxr import Usd, UsdSkel

    from walkswap.avatar import load_rig
    from walkswap.avatar.pose import part_transforms
    from walkswap.tracks.usd import write_usd

    track = standard_track("diagonal")
    rig = load_rig(write_capsule_rig(tmp_path / "rig", height_m=1.75))
    path = tmp_path / "walk.usdc"
    write_usd(path, track, avatar=rig, meshes=False)
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Walk/Walker"))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    query = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/Walk/Walker/Skeleton")))
    parts = {p.name: p for p in rig}
    for k in (0, 11, N_FRAMES - 1):
        f = Usd.TimeCode(int(track.frames[k]))
        xforms = query.ComputeSkinningTransforms(f)
        for part, rigid, local in part_transforms(rig, track, k):
            prim = stage.GetPrimAtPath(f"/Walk/Walker/Avatar/{part.name}")
            skinning = cache.GetSkinningQuery(prim)
            points = _vt_points(np.array(prim.GetAttribute("points").Get()))
            assert skinning.ComputeSkinnedPoints(xforms, points, f)
            want = np.concatenate([np.asarray(p.vertices) for p in parts[part.name].meshes])
            want = want @ (rigid @ local)[:3, :3].T + (rigid @ local)[:3, 3]
            assert_allclose(np.array(points), want, atol=TOL_M, err_msg=f"{part.name} {k}")


def test_cli_binds_the_default_avatar(tmp_path):
    _pxr()
    from pxr import Usd

    from walkswap.cli import main
    from walkswap.demo import default_avatar_path
    from walkswap.tracks import write_tracks

    tracks = tmp_path / "t.json"
    write_tracks(tracks, standard_track("side"))
    out = tmp_path / "walk.usd"
    assert main(["export", str(tracks), "-o", str(out), "--avatar", default_avatar_path(),
                 "-q"]) == 0
    stage = Usd.Stage.Open(str(out))
    avatar = stage.GetPrimAtPath("/Walk/Walker/Avatar")
    names = {c.GetName() for c in avatar.GetChildren()}
    assert {"head", "torso", "thigh_l", "foot_r", "hand_l"} <= names
    assert main(["export", str(tracks), "-o", str(tmp_path / "w.bvh"), "--avatar",
                 default_avatar_path(), "-q"]) == 2


@pytest.mark.parametrize("principal", [None, (170.0, 80.0)])
def test_usd_camera_imports_back(tmp_path, principal):
    """--camera walk.usda: the exported camera comes back as the same walkswap camera."""
    _pxr()
    from walkswap.camera_files import load_camera_file
    from walkswap.tracks.usd import write_usd

    track = standard_track("diagonal")
    cam = track.setup.camera
    if principal is not None:
        cam = replace(cam, principal=np.array(principal))
        track = replace(track, setup=replace(track.setup, camera=cam))
    path = tmp_path / "walk.usda"
    write_usd(path, track, meshes=False)
    setup = load_camera_file(path, width=cam.width, height=cam.height)
    got = setup.camera
    assert setup.fps == FPS
    assert_allclose(got.position, cam.position, atol=1e-9)
    assert_allclose(got.R, cam.R, atol=1e-7)
    assert_allclose(got.focal_px, cam.focal_px, rtol=1e-6)
    assert_allclose(got.principal, cam.principal, atol=1e-4)


def test_usd_camera_refusals(tmp_path):
    _pxr()
    from pxr import Gf, Usd, UsdGeom

    from walkswap.camera_files import load_camera_file
    from walkswap.errors import InputError

    def stage(name, edit):
        path = tmp_path / name
        st = Usd.Stage.CreateNew(str(path))
        st.SetStartTimeCode(1001)
        st.SetEndTimeCode(1010)
        c = UsdGeom.Camera.Define(st, "/cam")
        c.CreateHorizontalApertureAttr(36.0)
        c.CreateVerticalApertureAttr(20.25)
        c.CreateFocalLengthAttr(35.0)
        edit(c)
        st.GetRootLayer().Save()
        return path

    rolled = stage("rolled.usda", lambda c: c.AddRotateXYZOp().Set(Gf.Vec3f(-5, 10, 4)))
    moving = stage("moving.usda", lambda c: (c.AddTranslateOp().Set(Gf.Vec3d(0, 1, 5), 1001),
                                             c.GetPrim().GetAttribute("xformOp:translate")
                                             .Set(Gf.Vec3d(1, 1, 5), 1010)))
    level = stage("level.usda", lambda c: c.AddRotateXYZOp().Set(Gf.Vec3f(-5, 10, 0)))
    for path, words in ((rolled, ["/cam", "roll"]), (moving, ["/cam", "moves", "1001"]),
                        (level, ["/cam", "square pixels"])):
        with pytest.raises(InputError) as info:
            load_camera_file(path, width=320, height=240)  # 36 x 20.25 is 16:9, not 4:3
        msg = str(info.value)
        assert path.name in msg and "\n" not in msg
        for w in words:
            assert w in msg, msg
    ok = load_camera_file(level, width=320, height=180).camera
    assert_allclose(ok.focal_px, 35.0 / 20.25 * 180, rtol=1e-6)
